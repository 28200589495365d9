"""The time scaling of a speed limit, with exact derivatives up to snap (the math of
:mod:`seds_drake.ds.speed_limit`).

The scaled motion generator ``F(xi) = s f(xi)`` (4.4) is slowed where it is
fast by a positive factor of its own speed,

    xi_dot = g(xi) = sigma(xi) F(xi),   sigma = phi(|F|^2 / v_max^2),
    phi(z) = (1 + z^p)^(-1/(2p)),  p = :data:`SHARPNESS`,

so ``|g| = |F| / (1 + (|F| / v_max)^(2p))^(1/(2p))``, a smooth minimum of
``|F|`` and ``v_max``: strictly below ``v_max`` everywhere, increasing with
``|F|``, and equal to ``|F|`` to within ``(|F| / v_max)^(2p) / (2p)``
relative where the model is slow.

Because sigma is a scalar, g moves along the same paths as F, only at
another pace: ``xi(t) = y(tau(t))`` with ``y' = F(y)`` and ``tau' = sigma(y(tau))``.
Every time derivative of ``xi`` therefore follows from the derivatives
``y^(m)`` of F's flow (:meth:`seds_drake.ds.seds.SEDS.derivatives`, exact up to
snap) by Faa di Bruno's formula,

    xi'    = tau' y'
    xi''   = tau'^2 y'' + tau'' y'
    xi'''  = tau'^3 y''' + 3 tau' tau'' y'' + tau''' y'
    xi'''' = tau'^4 y'''' + 6 tau'^2 tau'' y''' + (4 tau' tau''' + 3 tau''^2) y'' + tau'''' y',

with ``tau' = sigma``, ``tau'' = sigma sigma_1``,
``tau''' = sigma (sigma_1^2 + sigma sigma_2)`` and
``tau'''' = sigma (sigma_1^3 + 4 sigma sigma_1 sigma_2 + sigma^2 sigma_3)``, where
``sigma_k`` is the k-th derivative of sigma along F's flow (with respect to
tau).  Those need only the speed's square ``q = |y'|^2`` and its flow
derivatives ``q_1 = 2 y'.y''``, ``q_2 = 2 (y''.y'' + y'.y''')``,
``q_3 = 2 (3 y''.y''' + y'.y'''')`` and the chain rule through phi.  So the
n-th derivative of the limited flow needs F's derivatives up to order n: the
acceleration, jerk and snap are the exact time derivatives of g along its
own flow, not each order clipped on its own.

Stability: ``dV/dt = sigma dV/dt|_F`` for any Lyapunov function V of F, and
sigma > 0, so the limited flow keeps SEDS's Lyapunov function decreasing;
its paths are F's, so the attractor and its region of attraction are the
same; sigma = 1 - O(|F|^(2p)) near the attractor, so the linearisation there
is the same too (docs/design/speed-limit.md gives the argument).

For one point the composition runs as the compiled kernel
:func:`seds_drake.kernels.speed_limit.time_scaling` (and
:func:`~seds_drake.kernels.speed_limit.point_derivatives` fuses it with the
SEDS point kernel for compiled callers); the batched path here is their
reference.  :func:`joint_speed_limited_references` applies the same scaling to
the joint reference curve (a bound on the joint speeds instead of the TCP's).

:mod:`seds_drake.ds.speed_limit` applies it to a SEDS model
(:class:`~seds_drake.ds.speed_limit.SpeedLimitedSEDS`) and bounds the
acceleration and jerk too; it re-exports every public name here.
"""

from __future__ import annotations

import math

import numpy as np

from seds_drake.core.validation import as_array, as_positive
from seds_drake.kernels import speed_limit as _kernel

__all__ = [
    "SHARPNESS",
    "check_joint_speed_limits",
    "check_max_speed",
    "joint_speed_limited_references",
    "speed_factor",
    "time_scaled_derivatives",
]

#: The exponent p of the saturation ``phi(z) = (1 + z^p)^(-1/(2p))``.  p = 1 slows every
#: speed (by 11 % at half the limit), a large p bends sharply at the limit (and so adds jerk
#: there); p = 2 slows by less than 1.6 % below half the limit and by 16 % at the limit.
SHARPNESS = _kernel.SHARPNESS


def check_max_speed(max_speed) -> float:
    """``max_speed`` as a float in (0, inf]; None means no limit (inf).

    Raises
    ------
    ValueError
        If it is not a number > 0 (NaN, zero and negative values are errors).
    """
    if max_speed is None:
        return math.inf
    return as_positive(max_speed, "max_speed", allow_inf=True)


def speed_factor(speed, max_speed) -> np.ndarray:
    """The time-scaling factor ``sigma = (1 + (|v| / v_max)^(2p))^(-1/(2p))`` of a speed.

    Parameters
    ----------
    speed : array of any shape
        Speeds ``|F|`` of the scaled motion generator (m/s).
    max_speed : float > 0, inf or None
        The limit ``v_max`` (m/s); None or inf gives 1.

    Returns
    -------
    array of the shape of ``speed``, in (0, 1]
    """
    v_max = check_max_speed(max_speed)
    speed = np.asarray(speed, dtype=float)
    if math.isinf(v_max):
        return np.ones_like(speed)
    z = (speed / v_max) ** 2
    return (1.0 + z**SHARPNESS) ** (-0.5 / SHARPNESS)


def time_scaled_derivatives(flow_derivatives, max_speed) -> np.ndarray:
    """Derivatives of ``g = sigma F`` along its flow from those of F along F's flow.

    The Faa di Bruno composition of the module docstring, batched.

    Parameters
    ----------
    flow_derivatives : array of shape (order, N, d) or (order, d)
        ``y', y'', ...`` of the scaled flow ``y' = F(y)`` at the points, as
        returned by ``SEDS.derivatives(x, order, scale)``; order 1 to 4.
    max_speed : float > 0, inf or None
        ``v_max`` (m/s), the bound on ``|g|``; None or inf returns the input.

    Returns
    -------
    array of the shape of ``flow_derivatives``
        ``out[n - 1]`` is the n-th time derivative of xi along g's flow.
    """
    v_max = check_max_speed(max_speed)
    y = as_array(flow_derivatives, "flow_derivatives")
    if y.ndim not in (2, 3) or not 1 <= y.shape[0] <= 4:
        raise ValueError(
            f"flow_derivatives must have shape (order, N, d) or (order, d) with order 1..4, "
            f"got {y.shape}"
        )
    if math.isinf(v_max):
        return y.copy()
    order = y.shape[0]
    return compose_time_derivatives(y, _time_derivatives(y, order, v_max), order)


def compose_time_derivatives(y: np.ndarray, tau: list[np.ndarray], order: int) -> np.ndarray:
    """Derivatives of ``xi(t) = y(tau(t))`` from those of y and tau (Faa di Bruno), (order, .., d).

    ``y[n - 1]`` is the n-th derivative of the path in its own time, ``tau[n - 1]`` the n-th
    time derivative of the new time, each of the points' shape without the last axis.
    """
    t = [t_n[..., None] for t_n in tau]
    out = np.empty((order,) + y.shape[1:])
    out[0] = t[0] * y[0]
    if order > 1:
        out[1] = t[0] ** 2 * y[1] + t[1] * y[0]
    if order > 2:
        out[2] = t[0] ** 3 * y[2] + 3.0 * t[0] * t[1] * y[1] + t[2] * y[0]
    if order > 3:
        out[3] = (
            t[0] ** 4 * y[3]
            + 6.0 * t[0] ** 2 * t[1] * y[2]
            + (4.0 * t[0] * t[2] + 3.0 * t[1] ** 2) * y[1]
            + t[3] * y[0]
        )
    return out


def check_joint_speed_limits(limits, n: int) -> np.ndarray:
    """Per-joint speed limits (n,), rad/s, each > 0 and finite.

    Raises
    ------
    ValueError
        Naming the first joint whose limit is not a number > 0.
    """
    values = np.asarray(limits, dtype=float).ravel()
    if values.size == 1:
        values = np.full(n, float(values[0]))
    if values.shape != (n,):
        raise ValueError(f"joint speed limits must be one number or {n}, got {values.size}")
    bad = np.flatnonzero(~(np.isfinite(values) & (values > 0)))
    if bad.size:
        raise ValueError(
            f"joint speed limits must be finite numbers > 0 rad/s: joint {bad[0] + 1} "
            f"has {values[bad[0]]!r}"
        )
    return values


def joint_speed_limited_references(references, limits) -> np.ndarray:
    """Joint references slowed so that ``sum_i (q'_i / limits_i)^2`` stays below 1.

    The time scaling of the module docstring applied to a joint reference
    curve: ``references`` (order, n) or (order, N, n) holds its q', .., q^(order)
    (order 1 to 4), and the speed is measured in units of the per-joint
    ``limits`` (n,), rad/s.  So each joint's reference speed stays below its
    limit, and the slowed orders are the exact time derivatives of the slowed
    curve: ``q(t) = r(tau(t))`` with ``tau' = sigma``.  The batched path is the
    reference of :func:`seds_drake.kernels.speed_limit.joint_time_scaling`, which
    a single curve point (order, n) runs on.
    """
    refs = as_array(references, "references")
    if refs.ndim not in (2, 3) or not 1 <= refs.shape[0] <= 4:
        raise ValueError(
            f"references must have shape (order, n) or (order, N, n) with order 1..4, "
            f"got {refs.shape}"
        )
    limits = check_joint_speed_limits(limits, refs.shape[-1])
    if refs.ndim == 2:
        out = np.empty_like(refs)
        _kernel.joint_time_scaling(np.ascontiguousarray(refs), refs.shape[0], limits, out)
        return out
    return time_scaled_derivatives(refs / limits, 1.0) * limits


def _time_derivatives(y: np.ndarray, order: int, v_max: float) -> list[np.ndarray]:
    """``tau', ..., tau^(order)`` (each of shape y.shape[1:-1]) along g's flow."""
    inv_v2 = 1.0 / (v_max * v_max)

    def dot(a, b):
        return np.einsum("...i,...i->...", a, b) * inv_v2

    # z = q / v_max^2 and its derivatives along F's flow (dimensionless, per unit tau)
    z = [dot(y[0], y[0])]
    if order > 1:
        z.append(2.0 * dot(y[0], y[1]))
    if order > 2:
        z.append(2.0 * (dot(y[1], y[1]) + dot(y[0], y[2])))
    if order > 3:
        z.append(2.0 * (3.0 * dot(y[1], y[2]) + dot(y[0], y[3])))
    phi = _saturation_derivatives(z[0], order - 1)
    sigma = [phi[0]]
    if order > 1:
        sigma.append(phi[1] * z[1])
    if order > 2:
        sigma.append(phi[2] * z[1] ** 2 + phi[1] * z[2])
    if order > 3:
        sigma.append(phi[3] * z[1] ** 3 + 3.0 * phi[2] * z[1] * z[2] + phi[1] * z[3])
    return time_derivatives_of_factor(sigma, order)


def time_derivatives_of_factor(sigma: list[np.ndarray], order: int) -> list[np.ndarray]:
    """``tau', ..., tau^(order)`` of the new time, from ``tau' = sigma(y(tau))``.

    ``sigma[k]`` is the k-th derivative of the factor along the path in its own time;
    by the chain rule ``tau'' = sigma sigma'``, ``tau''' = sigma (sigma'^2 + sigma
    sigma'')`` and ``tau'''' = sigma (sigma'^3 + 4 sigma sigma' sigma'' + sigma^2 sigma''')``.
    """
    s0 = sigma[0]
    tau = [s0]
    if order > 1:
        tau.append(s0 * sigma[1])
    if order > 2:
        tau.append(s0 * (sigma[1] ** 2 + s0 * sigma[2]))
    if order > 3:
        tau.append(s0 * (sigma[1] ** 3 + 4.0 * s0 * sigma[1] * sigma[2] + s0**2 * sigma[3]))
    return tau


def _saturation_derivatives(z: np.ndarray, n: int) -> list[np.ndarray]:
    """``phi(z), phi'(z), ..., phi^(n)(z)`` for ``phi = (1 + z^p)^(-a)``, ``a = 1/(2p)``."""
    p = SHARPNESS
    a = 0.5 / p
    w = 1.0 + z**p
    # u = z^p and its derivatives (a falling factorial times a power; zero once it runs out)
    u = [None]
    for k in range(1, n + 1):
        coef = math.prod(range(p - k + 1, p + 1))
        u.append(coef * z ** (p - k) if coef else np.zeros_like(z))
    # g_k = d^k w^(-a) / dw^k = (-1)^k a (a+1) ... (a+k-1) w^(-a-k)
    g = [w**-a]
    c = 1.0
    for k in range(1, n + 1):
        c *= -(a + k - 1)
        g.append(c * w ** (-a - k))
    out = [g[0]]
    if n >= 1:
        out.append(g[1] * u[1])
    if n >= 2:
        out.append(g[2] * u[1] ** 2 + g[1] * u[2])
    if n >= 3:
        out.append(g[3] * u[1] ** 3 + 3.0 * g[2] * u[1] * u[2] + g[1] * u[3])
    return out
