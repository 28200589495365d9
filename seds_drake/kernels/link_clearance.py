"""The link-clearance velocity of :mod:`seds_drake.control.link_clearance` as compiled loops.

:func:`clearance_velocity` takes the chain's joint rotations (as the fast tick has them
from its link model), walks the chain once for the moving frames' world poses and
joint axes, and sums ``k phi(d) J_s^T n`` over the spheres and obstacles.  Its
reference is ``seds_drake.control.link_clearance.clearance_velocity`` on Drake's
point positions and Jacobians.
"""

from __future__ import annotations

import math

import numpy as np

from seds_drake.kernels import cache_keyed_on, jit
from seds_drake.kernels import chain as chain_kernels
from seds_drake.kernels.chain import joint_rotations

__all__ = ["clearance_derivatives", "clearance_velocity", "signed_distance"]

# Columns of seds_drake.control.link_clearance's tables.
_KIND, _CENTRE, _ROT, _HALF = 0, 1, 4, 13
_SPHERE, _BOX = 0, 1
_ROW, _POINT, _RADIUS = 0, 1, 4
# Chain parameter columns (seds_drake.kernels.chain).
_P = 9
_AX = 12


@jit
def signed_distance(row, p, grad):
    """Signed distance from ``p`` (3,) to the obstacle ``row``; its gradient into ``grad`` (3,)."""
    kind = int(row[_KIND])
    if kind == _SPHERE:
        dist = 0.0
        for i in range(3):
            grad[i] = p[i] - row[_CENTRE + i]
            dist += grad[i] * grad[i]
        dist = math.sqrt(dist)
        for i in range(3):
            grad[i] /= dist
        return dist - row[_HALF]
    y = np.empty(3)
    for i in range(3):
        acc = 0.0
        for r in range(3):
            acc += row[_ROT + 3 * r + i] * (p[r] - row[_CENTRE + r])
        y[i] = acc
    g = np.zeros(3)
    if kind == _BOX:
        q = np.empty(3)
        norm = 0.0
        for i in range(3):
            q[i] = abs(y[i]) - row[_HALF + i]
            out = max(q[i], 0.0)
            norm += out * out
        norm = math.sqrt(norm)
        if norm > 0.0:
            for i in range(3):
                s = -1.0 if y[i] < 0.0 else 1.0
                g[i] = s * max(q[i], 0.0) / norm
            d = norm
        else:
            best = 0
            for i in range(1, 3):
                if q[i] > q[best]:
                    best = i
            g[best] = -1.0 if y[best] < 0.0 else 1.0
            d = q[best]
    else:  # cylinder
        rho = math.sqrt(y[0] * y[0] + y[1] * y[1])
        r0, r1 = (y[0] / rho, y[1] / rho) if rho > 0.0 else (1.0, 0.0)
        sz = -1.0 if y[2] < 0.0 else 1.0
        qr = rho - row[_HALF]
        qz = abs(y[2]) - row[_HALF + 1]
        a = max(qr, 0.0)
        b = max(qz, 0.0)
        norm = math.sqrt(a * a + b * b)
        if norm > 0.0:
            g[0] = a * r0 / norm
            g[1] = a * r1 / norm
            g[2] = b * sz / norm
            d = norm
        elif qr >= qz:
            g[0], g[1] = r0, r1
            d = qr
        else:
            g[2] = sz
            d = qz
    for r in range(3):
        acc = 0.0
        for i in range(3):
            acc += row[_ROT + 3 * r + i] * g[i]
        grad[r] = acc
    return d


@jit
def clearance_velocity(params, dof, rotations, spheres, obstacles, gain, influence, out):
    """Add ``k sum_so phi(d_so) J_s^T n_so`` to ``out`` (n,); returns the smallest d_so.

    ``params``/``dof`` the chain (:mod:`seds_drake.kernels.chain`), ``rotations``
    its joint rotations at q (``chain.joint_rotations``), ``spheres`` (S, 5) and
    ``obstacles`` (N, 16) the tables of :mod:`seds_drake.control.link_clearance`.
    """
    n = params.shape[0]
    frames = np.empty((n, 3, 3))  # body i's frame; its parent's is frames[i - 1] (world: I)
    origins = np.empty((n, 3))
    axes = np.empty((n, 3))
    eye = np.eye(3)
    for i in range(n):
        Rw = eye if i == 0 else frames[i - 1]
        for r in range(3):
            acc = 0.0
            for c in range(3):
                acc += Rw[r, c] * params[i, _P + c]
            origins[i, r] = acc if i == 0 else origins[i - 1, r] + acc
        for r in range(3):
            for c in range(3):
                acc = 0.0
                for k in range(3):
                    acc += Rw[r, k] * rotations[i, k, c]
                frames[i, r, c] = acc
        for r in range(3):
            acc = 0.0
            for c in range(3):
                acc += frames[i, r, c] * params[i, _AX + c]
            axes[i, r] = acc
    p = np.empty(3)
    grad = np.empty(3)
    smallest = math.inf
    for s in range(spheres.shape[0]):
        b = int(spheres[s, _ROW])
        for r in range(3):
            acc = origins[b, r]
            for c in range(3):
                acc += frames[b, r, c] * spheres[s, _POINT + c]
            p[r] = acc
        for ob in range(obstacles.shape[0]):
            d = signed_distance(obstacles[ob], p, grad) - spheres[s, _RADIUS]
            smallest = min(smallest, d)
            if d >= influence:
                continue
            w = 1.0 - max(d, 0.0) / influence
            w = gain * w * w * w
            # J_s^T n: column j (j <= b) of J_s is a_j x (p - o_j); (a x l) . n = a . (l x n)
            for j in range(b + 1):
                l0 = p[0] - origins[j, 0]
                l1 = p[1] - origins[j, 1]
                l2 = p[2] - origins[j, 2]
                c0 = l1 * grad[2] - l2 * grad[1]
                c1 = l2 * grad[0] - l0 * grad[2]
                c2 = l0 * grad[1] - l1 * grad[0]
                out[dof[j]] += w * (axes[j, 0] * c0 + axes[j, 1] * c1 + axes[j, 2] * c2)
    return smallest


@jit
def clearance_derivatives(params, dof, q, rates, K, spheres, obstacles, gain, influence, h, out):
    """q'_c and its first K - 1 time derivatives along the measured motion into ``out`` (K, n).

    ``rates`` (3, n) = [q', q'', q''']; q'_c is evaluated on the polynomial
    ``q(t + tau) = q + q' tau + q'' tau^2 / 2 + q''' tau^3 / 6`` at ``tau = j h``,
    ``j = -2..2``, and differentiated by the five-point central stencils (O(h^4) for
    the first two derivatives, O(h^2) for the third).  Returns the smallest d_so at q.
    """
    n = q.shape[0]
    f = np.zeros((5, n))
    qs = np.empty(n)
    smallest = math.inf
    for j in range(5):
        tau = (j - 2) * h
        for i in range(n):
            qs[i] = q[i] + tau * (rates[0, i] + tau * (0.5 * rates[1, i]
                                                     + tau * rates[2, i] / 6.0))
        if j == 2:
            for i in range(n):
                qs[i] = q[i]
        d = clearance_velocity(params, dof, joint_rotations(params, dof, qs), spheres,
                               obstacles, gain, influence, f[j])
        if j == 2:
            smallest = d
    for i in range(n):
        out[0, i] = f[2, i]
        if K > 1:
            out[1, i] = (f[0, i] - 8.0 * f[1, i] + 8.0 * f[3, i] - f[4, i]) / (12.0 * h)
        if K > 2:
            out[2, i] = (-f[0, i] + 16.0 * f[1, i] - 30.0 * f[2, i] + 16.0 * f[3, i]
                         - f[4, i]) / (12.0 * h * h)
        if K > 3:
            out[3, i] = (-f[0, i] + 2.0 * f[1, i] - 2.0 * f[3, i] + f[4, i]) / (2.0 * h * h * h)
    return smallest


cache_keyed_on((clearance_derivatives,), chain_kernels)
