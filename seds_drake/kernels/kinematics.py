"""The TCP pose and Jacobian of a serial chain, and their time derivatives, as compiled loops.

:func:`tcp_kinematics` gives the TCP pose and spatial Jacobian from the
chain's packed parameters (:mod:`seds_drake.kernels.chain`), the same
quantities as Drake's ``CalcPoseInWorld`` and ``CalcJacobianSpatialVelocity``
(its reference); :func:`rotation_to_quaternion` the quaternion of a rotation
matrix as Drake's ``RotationMatrix.ToQuaternion`` (w >= 0).

:func:`serial_derivatives` is the recursion of ``method="serial"`` of
:class:`seds_drake.arm.kinematics.TcpKinematics` (whose module docstring derives
it): the joint axes and points on them propagated as truncated Taylor
series, from the Jacobian alone.  Its reference is
``TcpKinematics._serial_numpy``, the same recursion in numpy.
"""

from __future__ import annotations

import numpy as np

from seds_drake.kernels import cache_keyed_on, chain, jit
from seds_drake.kernels.chain import joint_rotations

__all__ = ["rotation_to_quaternion", "serial_derivatives", "tcp_from_rotations", "tcp_kinematics"]


@jit
def serial_derivatives(J0, chain, qd, K, binom):
    """``[J, J', ..., J^(K)]`` as an array of shape (K + 1, 6, n).

    ``J0`` (6, n) is the Jacobian, ``chain`` (c,) the velocity indices of the
    chain's joints root first, ``qd`` (>= K, n) the link derivatives
    ``q', q'', ...`` and ``binom`` (4, 4) the binomial coefficients.  The
    same recursion as ``TcpKinematics._serial_numpy``, in a frame with its
    origin at the TCP.
    """
    n = J0.shape[1]
    c = chain.shape[0]
    out = np.zeros((K + 1, 6, n))
    out[0] = J0
    if K == 0:
        return out
    a = np.zeros((K + 1, c, 3))  # world joint axes and their derivatives
    pts = np.zeros((K + 1, c + 1, 3))  # points on the axes; row c is the TCP
    w = np.zeros((K, c, 3))  # derivatives of a_i q_i'
    om = np.zeros((K, c + 1, 3))  # Omega_i^(k) = sum_{j<i} w_j^(k)
    for i in range(c):
        col = chain[i]
        for r in range(3):
            a[0, i, r] = J0[r, col]
        # o_i - p_E = a_i x J_trans,i
        t0, t1, t2 = J0[3, col], J0[4, col], J0[5, col]
        pts[0, i, 0] = a[0, i, 1] * t2 - a[0, i, 2] * t1
        pts[0, i, 1] = a[0, i, 2] * t0 - a[0, i, 0] * t2
        pts[0, i, 2] = a[0, i, 0] * t1 - a[0, i, 1] * t0
    for k in range(K):
        for i in range(c):
            col = chain[i]
            for r in range(3):
                acc = 0.0
                for m in range(k + 1):
                    acc += binom[k, m] * a[m, i, r] * qd[k - m, col]
                w[k, i, r] = acc
        for r in range(3):
            om[k, 0, r] = 0.0
        for i in range(c):
            for r in range(3):
                om[k, i + 1, r] = om[k, i, r] + w[k, i, r]
        # S_i = sum_{j<i} sum_m C(k, m) w_j^(m) x o_j^(k-m), accumulated along the chain
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        for i in range(c + 1):
            p0 = 0.0
            p1 = 0.0
            p2 = 0.0
            a0 = 0.0
            a1 = 0.0
            a2 = 0.0
            for m in range(k + 1):
                b = binom[k, m]
                x0, x1, x2 = om[m, i, 0], om[m, i, 1], om[m, i, 2]
                y0, y1, y2 = pts[k - m, i, 0], pts[k - m, i, 1], pts[k - m, i, 2]
                p0 += b * (x1 * y2 - x2 * y1)
                p1 += b * (x2 * y0 - x0 * y2)
                p2 += b * (x0 * y1 - x1 * y0)
                if i < c:
                    y0, y1, y2 = a[k - m, i, 0], a[k - m, i, 1], a[k - m, i, 2]
                    a0 += b * (x1 * y2 - x2 * y1)
                    a1 += b * (x2 * y0 - x0 * y2)
                    a2 += b * (x0 * y1 - x1 * y0)
            # p_i^(k+1) = sum_m C(k, m) Omega_i^(m) x p_i^(k-m) - S_i^(k)
            pts[k + 1, i, 0] = p0 - s0
            pts[k + 1, i, 1] = p1 - s1
            pts[k + 1, i, 2] = p2 - s2
            if i < c:
                a[k + 1, i, 0] = a0
                a[k + 1, i, 1] = a1
                a[k + 1, i, 2] = a2
                for m in range(k + 1):
                    b = binom[k, m]
                    x0, x1, x2 = w[m, i, 0], w[m, i, 1], w[m, i, 2]
                    y0, y1, y2 = pts[k - m, i, 0], pts[k - m, i, 1], pts[k - m, i, 2]
                    s0 += b * (x1 * y2 - x2 * y1)
                    s1 += b * (x2 * y0 - x0 * y2)
                    s2 += b * (x0 * y1 - x1 * y0)
    for k in range(1, K + 1):
        for i in range(c):
            col = chain[i]
            for r in range(3):
                out[k, r, col] = a[k, i, r]
            # J_trans,i^(k) = sum_m C(k, m) a_i^(m) x (p_E - o_i)^(k-m)
            t0 = 0.0
            t1 = 0.0
            t2 = 0.0
            for m in range(k + 1):
                b = binom[k, m]
                x0, x1, x2 = a[m, i, 0], a[m, i, 1], a[m, i, 2]
                y0 = pts[k - m, c, 0] - pts[k - m, i, 0]
                y1 = pts[k - m, c, 1] - pts[k - m, i, 1]
                y2 = pts[k - m, c, 2] - pts[k - m, i, 2]
                t0 += b * (x1 * y2 - x2 * y1)
                t1 += b * (x2 * y0 - x0 * y2)
                t2 += b * (x0 * y1 - x1 * y0)
            out[k, 3, col] = t0
            out[k, 4, col] = t1
            out[k, 5, col] = t2
    return out


# Parameter columns of the chain rows (seds_drake.kernels.chain.PARAM_COLUMNS).
_R = 0
_P = 9
_AX = 12


@jit
def tcp_kinematics(params, dof, q, R_LT, p_LT, J, p_E, R_WT):
    """TCP pose and spatial Jacobian of a serial revolute chain at q.

    ``params``/``dof`` as in :mod:`seds_drake.kernels.chain` (rows root
    first, each joint's frame pose in the previous moving frame);
    ``R_LT`` (3, 3) and ``p_LT`` (3,) the TCP frame in the last moving frame.
    Writes ``J`` (6, n) (rows [angular; translational], world frame, the TCP
    origin; columns at ``dof``), ``p_E`` (3,) and ``R_WT`` (3, 3).
    """
    R = joint_rotations(params, dof, q)
    tcp_from_rotations(params, dof, R, R_LT, p_LT, J, p_E, R_WT)


@jit
def tcp_from_rotations(params, dof, R, R_LT, p_LT, J, p_E, R_WT):
    """:func:`tcp_kinematics` from the joint rotations ``R = joint_rotations(params, dof, q)``."""
    n = params.shape[0]
    work = np.zeros(2 * 9 + 3 + 6 * n)
    Rw = work[0:9].reshape((3, 3))
    Rn = work[9:18].reshape((3, 3))
    o = work[18:21]
    axes = work[21 : 21 + 3 * n].reshape((n, 3))
    origins = work[21 + 3 * n :].reshape((n, 3))
    for r in range(3):
        Rw[r, r] = 1.0
    for i in range(n):
        # o_i = o_{i-1} + R_W,M(i-1) p_PF; the joint origin is on the axis.
        for r in range(3):
            acc = 0.0
            for c in range(3):
                acc += Rw[r, c] * params[i, _P + c]
            origins[i, r] = o[r] + acc
        for r in range(3):
            for c in range(3):
                acc = 0.0
                for k in range(3):
                    acc += Rw[r, k] * R[i, k, c]
                Rn[r, c] = acc
        Rw, Rn = Rn, Rw
        for r in range(3):
            o[r] = origins[i, r]
            acc = 0.0
            for c in range(3):
                acc += Rw[r, c] * params[i, _AX + c]
            axes[i, r] = acc
    for r in range(3):
        acc = 0.0
        for c in range(3):
            acc += Rw[r, c] * p_LT[c]
        p_E[r] = o[r] + acc
        for c in range(3):
            acc = 0.0
            for k in range(3):
                acc += Rw[r, k] * R_LT[k, c]
            R_WT[r, c] = acc
    for j in range(J.shape[1]):
        for r in range(6):
            J[r, j] = 0.0
    for i in range(n):
        col = dof[i]
        a0, a1, a2 = axes[i, 0], axes[i, 1], axes[i, 2]
        l0 = p_E[0] - origins[i, 0]
        l1 = p_E[1] - origins[i, 1]
        l2 = p_E[2] - origins[i, 2]
        J[0, col] = a0
        J[1, col] = a1
        J[2, col] = a2
        J[3, col] = a1 * l2 - a2 * l1
        J[4, col] = a2 * l0 - a0 * l2
        J[5, col] = a0 * l1 - a1 * l0


@jit
def rotation_to_quaternion(R, out):
    """Unit quaternion (w, x, y, z) with w >= 0 of the rotation matrix R into ``out`` (4,)."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr >= R[0, 0] and tr >= R[1, 1] and tr >= R[2, 2]:
        s = np.sqrt(1.0 + tr) * 2.0
        w = 0.25 * s
        x = (R[2, 1] - R[1, 2]) / s
        y = (R[0, 2] - R[2, 0]) / s
        z = (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] >= R[1, 1] and R[0, 0] >= R[2, 2]:
        s = np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2]) * 2.0
        w = (R[2, 1] - R[1, 2]) / s
        x = 0.25 * s
        y = (R[0, 1] + R[1, 0]) / s
        z = (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] >= R[2, 2]:
        s = np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2]) * 2.0
        w = (R[0, 2] - R[2, 0]) / s
        x = (R[0, 1] + R[1, 0]) / s
        y = 0.25 * s
        z = (R[1, 2] + R[2, 1]) / s
    else:
        s = np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1]) * 2.0
        w = (R[1, 0] - R[0, 1]) / s
        x = (R[0, 2] + R[2, 0]) / s
        y = (R[1, 2] + R[2, 1]) / s
        z = 0.25 * s
    norm = np.sqrt(w * w + x * x + y * y + z * z)
    if w < 0.0:
        norm = -norm
    out[0] = w / norm
    out[1] = x / norm
    out[2] = y / norm
    out[3] = z / norm


# The cache of this kernel holds the machine code of the chain's joint rotations.
cache_keyed_on((tcp_kinematics,), chain)
