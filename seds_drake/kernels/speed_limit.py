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
"""

from __future__ import annotations

import math

import numpy as np

from seds_drake.kernels import cache_keyed_on, jit
from seds_drake.kernels import seds as _seds
from seds_drake.kernels.seds import point_derivatives as seds_point_derivatives

__all__ = ["SHARPNESS", "joint_time_scaling", "point_derivatives", "time_scaling"]

#: The exponent p of the saturation (see :data:`seds_drake.ds.speed_limit.SHARPNESS`).
SHARPNESS = 2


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


cache_keyed_on((point_derivatives,), _seds)
