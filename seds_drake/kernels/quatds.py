"""QuatDS's body angular velocity at one unit quaternion (Algorithm 1) as a compiled loop.

For one quaternion, numpy's per-call overhead (some 40 calls) is most of
the cost of Algorithm 1.  :func:`angular_velocity_point` is the arithmetic
of ``QuatDS._omega_body_model`` (the batched numpy path, its reference) for
one point, on the arrays of a fitted :class:`seds_drake.ds.quatds.QuatDS`.
"""

from __future__ import annotations

import numpy as np

from seds_drake.kernels import jit

__all__ = ["angular_velocity_point", "angular_velocity_toward"]


@jit
def angular_velocity_point(
    q, shift, use_shift, world, att, means, chol_inv, log_norm, mats, dt, out
):
    """Algorithm 1 for one validated unit quaternion ``q`` (4,) into ``out`` (3,)."""
    if use_shift:
        qm0 = shift[0] * q[0] - shift[1] * q[1] - shift[2] * q[2] - shift[3] * q[3]
        qm1 = shift[0] * q[1] + shift[1] * q[0] + shift[2] * q[3] - shift[3] * q[2]
        qm2 = shift[0] * q[2] - shift[1] * q[3] + shift[2] * q[0] + shift[3] * q[1]
        qm3 = shift[0] * q[3] + shift[1] * q[2] - shift[2] * q[1] + shift[3] * q[0]
    else:
        qm0, qm1, qm2, qm3 = q[0], q[1], q[2], q[3]
    if qm0 * att[0] + qm1 * att[1] + qm2 * att[2] + qm3 * att[3] < 0.0:
        qm0, qm1, qm2, qm3 = -qm0, -qm1, -qm2, -qm3
    # e = att* o qm and x = log_1(e)
    ew = att[0] * qm0 + att[1] * qm1 + att[2] * qm2 + att[3] * qm3
    e1 = att[0] * qm1 - att[1] * qm0 - att[2] * qm3 + att[3] * qm2
    e2 = att[0] * qm2 + att[1] * qm3 - att[2] * qm0 - att[3] * qm1
    e3 = att[0] * qm3 - att[1] * qm2 + att[2] * qm1 - att[3] * qm0
    sn = np.sqrt(e1 * e1 + e2 * e2 + e3 * e3)
    sc = np.arctan2(sn, ew) / sn if sn > 1e-12 else 1.0
    x0, x1, x2 = e1 * sc, e2 * sc, e3 * sc
    # posteriors (4.42) in the log domain
    k_count = means.shape[0]
    lp = np.empty(k_count)
    best = -np.inf
    for k in range(k_count):
        m = means[k]
        rw = m[0] * qm0 + m[1] * qm1 + m[2] * qm2 + m[3] * qm3
        r1 = m[0] * qm1 - m[1] * qm0 - m[2] * qm3 + m[3] * qm2
        r2 = m[0] * qm2 + m[1] * qm3 - m[2] * qm0 - m[3] * qm1
        r3 = m[0] * qm3 - m[1] * qm2 + m[2] * qm1 - m[3] * qm0
        if rw < 0.0:
            rw, r1, r2, r3 = -rw, -r1, -r2, -r3
        rn = np.sqrt(r1 * r1 + r2 * r2 + r3 * r3)
        rs = np.arctan2(rn, rw) / rn if rn > 1e-12 else 1.0
        u0, u1, u2 = r1 * rs, r2 * rs, r3 * rs
        c = chol_inv[k]
        z0 = c[0, 0] * u0 + c[0, 1] * u1 + c[0, 2] * u2
        z1 = c[1, 0] * u0 + c[1, 1] * u1 + c[1, 2] * u2
        z2 = c[2, 0] * u0 + c[2, 1] * u1 + c[2, 2] * u2
        lp[k] = log_norm[k] - 0.5 * (z0 * z0 + z1 * z1 + z2 * z2)
        if lp[k] > best:
            best = lp[k]
    tot = 0.0
    for k in range(k_count):
        lp[k] = np.exp(lp[k] - best)
        tot += lp[k]
    # dt f (4.38)
    w0 = w1 = w2 = 0.0
    for k in range(k_count):
        g = lp[k] / tot * dt
        a = mats[k]
        w0 += g * (a[0, 0] * x0 + a[0, 1] * x1 + a[0, 2] * x2)
        w1 += g * (a[1, 0] * x0 + a[1, 1] * x1 + a[1, 2] * x2)
        w2 += g * (a[2, 0] * x0 + a[2, 1] * x1 + a[2, 2] * x2)
    # transport from 1 to e, back to the body basis at e, quat2rotvec(exp) (_omega_body_model)
    coef = (e1 * w0 + e2 * w1 + e3 * w2) / (1.0 + ew)
    vw = -coef * (1.0 + ew)
    v1, v2, v3 = w0 - coef * e1, w1 - coef * e2, w2 - coef * e3
    b0 = ew * v1 - vw * e1 - (e2 * v3 - e3 * v2)
    b1 = ew * v2 - vw * e2 - (e3 * v1 - e1 * v3)
    b2 = ew * v3 - vw * e3 - (e1 * v2 - e2 * v1)
    nb = np.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
    scale = 2.0 / dt
    if nb > 0.5 * np.pi:
        scale *= (nb - np.pi) / nb
    o0, o1, o2 = b0 * scale, b1 * scale, b2 * scale
    if world:
        # v + 2 w (u x v) + 2 u x (u x v) with q = (w, u)
        qw, u0, u1, u2 = q[0], q[1], q[2], q[3]
        t0 = 2.0 * (u1 * o2 - u2 * o1)
        t1 = 2.0 * (u2 * o0 - u0 * o2)
        t2 = 2.0 * (u0 * o1 - u1 * o0)
        o0, o1, o2 = (
            o0 + qw * t0 + (u1 * t2 - u2 * t1),
            o1 + qw * t1 + (u2 * t0 - u0 * t2),
            o2 + qw * t2 + (u0 * t1 - u1 * t0),
        )
    out[0], out[1], out[2] = o0, o1, o2


@jit
def angular_velocity_toward(
    q, target, use_target, world, att, means, chol_inv, log_norm, mats, dt, out
):
    """Algorithm 1 at ``q`` (4,) toward ``target`` (4,) (the attractor without ``use_target``).

    Both are normalised here; the model is evaluated at ``att o target* o q``
    (:mod:`seds_drake.ds.quatds`, "Arbitrary goals") by :func:`angular_velocity_point`.
    """
    norm = np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    qq = np.empty(4)
    for i in range(4):
        qq[i] = q[i] / norm
    shift = np.zeros(4)
    shift[0] = 1.0
    if use_target:
        tn = np.sqrt(
            target[0] * target[0]
            + target[1] * target[1]
            + target[2] * target[2]
            + target[3] * target[3]
        )
        tw, tx, ty, tz = target[0] / tn, -target[1] / tn, -target[2] / tn, -target[3] / tn
        shift[0] = att[0] * tw - att[1] * tx - att[2] * ty - att[3] * tz
        shift[1] = att[0] * tx + att[1] * tw + att[2] * tz - att[3] * ty
        shift[2] = att[0] * ty - att[1] * tz + att[2] * tw + att[3] * tx
        shift[3] = att[0] * tz + att[1] * ty - att[2] * tx + att[3] * tw
    angular_velocity_point(
        qq, shift, use_target, world, att, means, chol_inv, log_norm, mats, dt, out
    )
