"""The speed limit's time scaling at one point, as compiled loops.

:func:`time_scaling` maps the derivatives ``y', .., y^(order)`` of the scaled
SEDS flow ``y' = F(y)`` at one point to those of the limited flow
``xi' = sigma F``, ``sigma = (1 + (|F|^2 / v_max^2)^p)^(-1/(2p))``, by the
Faa di Bruno composition that :mod:`seds_drake.ds.speed_limit` derives (whose
``time_scaled_derivatives`` is its reference).  :func:`point_derivatives`
evaluates the SEDS point kernel first, so that compiled callers get the
limited derivatives from the model's arrays (``SEDS._kernel_args``) in one
call.  :func:`joint_time_scaling` applies the same time scaling to a joint
reference curve, with the speed measured in units of per-joint limits.
:func:`bounded_time_scaling` and :func:`bounded_point_derivatives` are the
time scaling whose factor also bounds the frozen acceleration and jerk
(``seds_drake.ds.speed_limit.bounded_time_scaled_derivatives`` is their reference).
"""

from __future__ import annotations

import math

import numpy as np

from seds_drake.kernels import cache_keyed_on, jit
from seds_drake.kernels import seds as _seds
from seds_drake.kernels.seds import point_derivatives as seds_point_derivatives

__all__ = [
    "BINOM",
    "SHARPNESS",
    "bounded_point_derivatives",
    "bounded_time_scaling",
    "joint_time_scaling",
    "point_derivatives",
    "time_scaling",
]

#: The exponent p of the saturation (see :data:`seds_drake.ds.speed_limit.SHARPNESS`).
SHARPNESS = 2

#: C(n, j) for n, j <= 6: the SEDS recursion's table up to the flow's 6th derivative,
#: which the bounded flow's snap needs (the model's own table stops at snap).
BINOM = np.array([[math.comb(n, j) for j in range(7)] for n in range(7)], dtype=float)


@jit
def time_scaling(y, order, v_max, out):
    """Derivatives (order, d) of the limited flow into ``out`` from F's flow derivatives ``y``.

    ``out`` may be ``y`` itself (the orders are written from the highest down,
    each from the orders up to its own).  ``v_max`` = inf copies ``y``.
    """
    d = y.shape[1]
    if math.isinf(v_max):
        for n in range(order):
            for i in range(d):
                out[n, i] = y[n, i]
        return
    inv_v2 = 1.0 / (v_max * v_max)
    # dot products y^(a) . y^(b) / v_max^2 that z and its derivatives need
    d00 = 0.0
    d01 = 0.0
    d11 = 0.0
    d02 = 0.0
    d12 = 0.0
    d03 = 0.0
    for i in range(d):
        d00 += y[0, i] * y[0, i]
        if order > 1:
            d01 += y[0, i] * y[1, i]
        if order > 2:
            d11 += y[1, i] * y[1, i]
            d02 += y[0, i] * y[2, i]
        if order > 3:
            d12 += y[1, i] * y[2, i]
            d03 += y[0, i] * y[3, i]
    z0 = d00 * inv_v2
    z1 = 2.0 * d01 * inv_v2
    z2 = 2.0 * (d11 + d02) * inv_v2
    z3 = 2.0 * (3.0 * d12 + d03) * inv_v2
    # phi(z) = w^-a with w = 1 + z^p, and its z-derivatives up to the third
    p = SHARPNESS
    a = 0.5 / p
    w = 1.0 + z0**p
    u1 = p * z0 ** (p - 1)
    u2 = p * (p - 1) * z0 ** (p - 2) if p >= 2 else 0.0
    u3 = p * (p - 1) * (p - 2) * z0 ** (p - 3) if p >= 3 else 0.0
    g0 = w**-a
    g1 = -a * w ** (-a - 1.0)
    g2 = a * (a + 1.0) * w ** (-a - 2.0)
    g3 = -a * (a + 1.0) * (a + 2.0) * w ** (-a - 3.0)
    phi1 = g1 * u1
    phi2 = g2 * u1 * u1 + g1 * u2
    phi3 = g3 * u1 * u1 * u1 + 3.0 * g2 * u1 * u2 + g1 * u3
    # sigma and its derivatives along F's flow, then those of tau(t)
    s0 = g0
    s1 = phi1 * z1
    s2 = phi2 * z1 * z1 + phi1 * z2
    s3 = phi3 * z1 * z1 * z1 + 3.0 * phi2 * z1 * z2 + phi1 * z3
    t1 = s0
    t2 = s0 * s1
    t3 = s0 * (s1 * s1 + s0 * s2)
    t4 = s0 * (s1 * s1 * s1 + 4.0 * s0 * s1 * s2 + s0 * s0 * s3)
    for i in range(d):
        if order > 3:
            out[3, i] = (
                t1**4 * y[3, i]
                + 6.0 * t1 * t1 * t2 * y[2, i]
                + (4.0 * t1 * t3 + 3.0 * t2 * t2) * y[1, i]
                + t4 * y[0, i]
            )
        if order > 2:
            out[2, i] = t1**3 * y[2, i] + 3.0 * t1 * t2 * y[1, i] + t3 * y[0, i]
        if order > 1:
            out[1, i] = t1 * t1 * y[1, i] + t2 * y[0, i]
        out[0, i] = t1 * y[0, i]


@jit
def joint_time_scaling(y, order, limits, out):
    """Joint references (order, n) slowed by the time scaling of :func:`time_scaling`.

    ``y`` holds q', .., q^(order) of a joint reference curve; the speed is
    measured as ``|q' / limits|`` (per-joint limits, > 0), so that the slowed
    curve keeps ``sum_i (q'_i / limits_i)^2 < 1``.  ``out`` may be ``y``.
    """
    n = y.shape[1]
    scaled = np.empty((order, n))
    for k in range(order):
        for i in range(n):
            scaled[k, i] = y[k, i] / limits[i]
    time_scaling(scaled, order, 1.0, scaled)
    for k in range(order):
        for i in range(n):
            out[k, i] = scaled[k, i] * limits[i]


@jit
def point_derivatives(x, order, s, v_max, mu, prec, A, b, log_norm, binom, out):
    """Limited-flow derivatives of one point x (d,) into out (order, d).

    The arguments after ``v_max`` are those of
    :func:`seds_drake.kernels.seds.point_derivatives` (``SEDS._kernel_args``, then ``out``).
    """
    seds_point_derivatives(x, order, s, mu, prec, A, b, log_norm, binom, out)
    time_scaling(out, order, v_max, out)


@jit
def _series_power(f, alpha, k_max, u):
    """Taylor coefficients u[0..k_max] of ``f^alpha`` (f[0] > 0), by ``f u' = alpha f' u``."""
    u[0] = f[0] ** alpha
    for k in range(1, k_max + 1):
        acc = 0.0
        for j in range(1, k + 1):
            acc += (alpha * j - (k - j)) * f[j] * u[k - j]
        u[k] = acc / (k * f[0])


@jit
def bounded_time_scaling(y, order, v_max, a_max, j_max, out):
    """Derivatives (order, d) of the bounded flow into ``out`` from F's flow derivatives ``y``.

    ``y`` (m, d) holds the flow's first m derivatives, m = order (+1 with an
    acceleration bound, +2 with a jerk bound); sigma = ``w^(-1/4)`` with
    ``w = (|y1|/v)^4 + (|y2|/a)^2 + (1 + (|y3|/j)^2)^(2/3)`` (``y_n`` the n-th
    derivative), an infinite bound leaving its term out (1 for the jerk's).
    ``out`` must not be ``y``.
    """
    d = y.shape[1]
    k_max = order - 1
    fact = np.array([1.0, 1.0, 2.0, 6.0])
    limits = (v_max, a_max, j_max)
    # Taylor coefficients along the flow of |y_n|^2, n = 1, 2, 3 (rows of sq)
    sq = np.zeros((3, 4))
    for n in range(3):
        if math.isinf(limits[n]):
            continue
        for k in range(k_max + 1):
            acc = 0.0
            for i in range(k + 1):
                c = 1.0 / (fact[i] * fact[k - i])
                for m in range(d):
                    acc += c * y[n + i, m] * y[n + k - i, m]
            sq[n, k] = acc
    w = np.zeros(4)
    if not math.isinf(v_max):
        inv = 1.0 / (v_max * v_max)
        for k in range(k_max + 1):
            for i in range(k + 1):
                w[k] += sq[0, i] * sq[0, k - i] * inv * inv
    if not math.isinf(a_max):
        for k in range(k_max + 1):
            w[k] += sq[1, k] / (a_max * a_max)
    if not math.isinf(j_max):
        q = np.zeros(4)
        for k in range(k_max + 1):
            q[k] = sq[2, k] / (j_max * j_max)
        q[0] += 1.0
        p = np.zeros(4)
        _series_power(q, 2.0 / 3.0, k_max, p)
        for k in range(k_max + 1):
            w[k] += p[k]
    else:
        w[0] += 1.0
    series = np.zeros(4)
    _series_power(w, -0.25, k_max, series)
    s0 = series[0]
    s1 = series[1]
    s2 = 2.0 * series[2]
    s3 = 6.0 * series[3]
    t1 = s0
    t2 = s0 * s1
    t3 = s0 * (s1 * s1 + s0 * s2)
    t4 = s0 * (s1 * s1 * s1 + 4.0 * s0 * s1 * s2 + s0 * s0 * s3)
    for i in range(d):
        out[0, i] = t1 * y[0, i]
        if order > 1:
            out[1, i] = t1 * t1 * y[1, i] + t2 * y[0, i]
        if order > 2:
            out[2, i] = t1**3 * y[2, i] + 3.0 * t1 * t2 * y[1, i] + t3 * y[0, i]
        if order > 3:
            out[3, i] = (
                t1**4 * y[3, i]
                + 6.0 * t1 * t1 * t2 * y[2, i]
                + (4.0 * t1 * t3 + 3.0 * t2 * t2) * y[1, i]
                + t4 * y[0, i]
            )


@jit
def bounded_point_derivatives(
    x, order, s, v_max, a_max, j_max, mu, prec, A, b, log_norm, binom, out
):
    """Bounded-flow derivatives of one point x (d,) into out (order, d).

    The arguments after ``j_max`` are ``SEDS._kernel_args``; the recursion runs on
    :data:`BINOM` (``binom``, the model's table, stops at snap) for as many orders of
    the flow as the bounds need.  Infinite acceleration and jerk bounds give
    :func:`point_derivatives`.
    """
    d = x.shape[0]
    if math.isinf(a_max) and math.isinf(j_max):
        seds_point_derivatives(x, order, s, mu, prec, A, b, log_norm, BINOM, out)
        time_scaling(out, order, v_max, out)
        return
    m = order + 2 if not math.isinf(j_max) else order + 1
    flow = np.empty((m, d))
    seds_point_derivatives(x, m, s, mu, prec, A, b, log_norm, BINOM, flow)
    bounded_time_scaling(flow, order, v_max, a_max, j_max, out)


cache_keyed_on((point_derivatives, bounded_point_derivatives), _seds)
