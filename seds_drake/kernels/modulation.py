"""The obstacle-modulated SEDS flow and its derivatives at one point, as compiled loops.

:func:`point_derivatives` evaluates the Taylor series of the modulated flow of
:mod:`seds_drake.ds.modulation` for one point in model coordinates: the SEDS
flow ``F = s f`` on a series (the model's arrays ``SEDS._kernel_args``), the
modulation ``M_1 ... M_N`` of the obstacles packed by ``ObstacleField.packed``
(kind, centre, R, semi-axes, p, size), an obstacle whose grown margin holds the
point (Gamma < 1) applied last, by its margin map (``margin_map`` there), and
the speed limit's time scaling of the modulated flow, ``sigma(|M F|) M F``
(``v_max`` = inf for none), whose limit falls to ``v_surface`` near the
obstacles (``1 / v = (1 - near) / v_max + near / v_surface`` with
``near = 1 - prod_i (1 - psi_i)``; ``v_surface`` = inf for a constant limit).

Unlike its reference (``ModulatedSEDS.reference_derivatives``, which
re-evaluates the whole flow on the series truncated at each order), the
kernel works *online*: at step k it computes only coefficient k of every
intermediate series from the coefficients < k already stored, then
``xi_{k+1} = (M F)_k / (k + 1)``.  :func:`cmul`, :func:`cdiv`, :func:`cpow`
and :func:`cexp` give coefficient k of a product, quotient, real power and
exponential (normalised coefficients ``c_k = x^(k) / k!``, the coefficient
axis last so that every series is a contiguous row).
"""

from __future__ import annotations

import numpy as np

from seds_drake.kernels import jit
from seds_drake.kernels.speed_limit import SHARPNESS

__all__ = [
    "DEFAULT_GAMMA_CUTOFF",
    "MARGIN_BLEND",
    "MARGIN_OUT",
    "MARGIN_TANGENT",
    "cdiv",
    "cexp",
    "cmul",
    "cpow",
    "point_derivatives",
]

#: Gamma at which an obstacle's modulation reaches exactly 0 (see seds_drake.ds.modulation).
DEFAULT_GAMMA_CUTOFF = 3.0
#: Inside a grown margin (Gamma < 1): the cosine of (n, v) over which the normal velocity
#: blends from the reversing map (at and below the first) to the non-reversing one (from the
#: second on), ``MARGIN_OUT`` its gain and ``MARGIN_TANGENT`` the share of ``|n| |v|`` it keeps
#: for a tangent v (docs/design/obstacles.md, ``seds_drake.ds.modulation.margin_map``).
MARGIN_BLEND = (-0.5, -0.25)
MARGIN_OUT = 0.25
MARGIN_TANGENT = 0.25


@jit
def cmul(a, b, k):
    """Coefficient k of the product a b."""
    acc = 0.0
    for j in range(k + 1):
        acc += a[j] * b[k - j]
    return acc


@jit
def cdiv(a, b, q, k):
    """Coefficient k of q = a / b, from q's coefficients < k (b[0] != 0)."""
    acc = a[k]
    for j in range(1, k + 1):
        acc -= b[j] * q[k - j]
    return acc / b[0]


@jit
def cpow(a, alpha, p, k):
    """Coefficient k of p = a^alpha (a[0] > 0), from p's coefficients < k."""
    if k == 0:
        return a[0] ** alpha
    acc = 0.0
    for j in range(1, k + 1):
        acc += ((alpha + 1.0) * j - k) * a[j] * p[k - j]
    return acc / (k * a[0])


@jit
def cexp(a, e, k):
    """Coefficient k of e = exp(a), from e's coefficients < k."""
    if k == 0:
        return np.exp(a[0])
    acc = 0.0
    for j in range(1, k + 1):
        acc += j * a[j] * e[k - j]
    return acc / k


@jit
def point_derivatives(

    x, order, s, v_max, v_surface, mu, prec, A, b, log_norm,
    kind, centre, rot, axes, power, size, attractor, rho, cutoff, out,
):  # fmt: skip
    """Velocity .. snap (order, 3) of the modulated flow at x (3,) into out."""
    K, d = mu.shape
    N = kind.shape[0]
    n = order  # coefficients 0 .. order - 1 of every series of the flow
    P = 1
    for o in range(N):
        P = max(P, 2 * power[o])
    # ------------------------------------------------------------ work arrays
    X = np.zeros((d, n + 1))
    E = np.empty((K, d, n))
    PE = np.empty((K, d, n))
    l = np.empty((K, n))
    u = np.empty((K, n))
    w = np.empty((K, n))
    h = np.empty((K, n))
    Y = np.empty((K, d, n))
    tot = np.empty(n)
    F = np.empty((d, n))
    z = np.empty((SHARPNESS + 1, n))  # z^1 .. z^p
    wsl = np.empty(n)
    sig = np.empty(n)
    G = np.empty((d, n))
    r = np.empty((N, 3, n))
    U = np.empty((N, 3, P + 1, n))  # U^1 .. U^(2p) per body axis
    q = np.empty((N, P + 1, n))  # (U_1^2 + U_2^2)^m, cylinders
    S = np.empty((N, n))
    gam = np.empty((N, n))
    srho = np.empty((N, n))
    g1 = np.empty((N, n))
    g1sq = np.empty((N, n))
    ratio = np.empty((N, N, n))
    den = np.empty((N, N, n))
    wchain = np.empty((N, N + 1, n))
    d2 = np.empty(n)
    gl2 = np.empty((N, n))
    dena = np.empty((N, n))
    att = np.empty((N, n))
    t = np.empty((N, 6, n))  # t^1 .. t^5
    poly = np.empty((N, n))
    psi = np.empty((N, n))
    wa = np.empty((N, n))
    wap = np.empty((N, n))
    mus = np.empty((N, n))
    V = np.empty((N + 1, 3, n))  # V[N] = F (limited), V[o] = M_o V[o + 1]
    Vt = np.empty((N, 3, n))
    inner = np.empty((N, n))
    num = np.empty((N, n))
    nd = np.empty((N, n))
    c = np.empty((N, n))
    active = np.ones(N, dtype=np.bool_)
    # inside a grown margin (margin_map of seds_drake.ds.modulation)
    inside = np.zeros(N, dtype=np.bool_)
    seq = np.empty(N, dtype=np.int64)  # the order M_o are applied in, innermost first
    gb = np.empty((N, 3, n))  # grad S / (2p), body axes
    gg = np.empty((N, n))
    grho = np.empty((N, n))
    ee = np.empty((N, 4, n))  # e^1 .. e^3, e = 1 - Gamma^rho
    uu = np.empty((N, 5, n))  # u^1 .. u^4, u = 1 - w a
    den3 = np.empty((N, n))
    top3 = np.empty((N, n))
    dl = np.empty((N, n))
    lin = np.empty((N, n))
    vb = np.empty((N, 3, n))
    mnum = np.empty((N, n))
    vv = np.empty((N, n))
    PP = np.empty((N, n))
    rP = np.empty((N, n))
    cs = np.empty((N, n))
    tb = np.empty((N, 6, n))  # tb^1 .. tb^5
    bpoly = np.empty((N, n))
    beta = np.empty((N, n))
    omb = np.empty((N, n))
    QQ = np.empty((N, n))
    rq = np.empty((N, n))
    lnum = np.empty((N, n))
    nus = np.empty((N, n))
    opm = np.empty((N, n))
    top = np.empty((N, n))
    coef = np.empty((N, n))
    # the speed limit near the obstacles: prod_i (1 - psi_i), then 1 / v and 1 / v^2
    slow = not np.isinf(v_surface)
    far = np.empty((N + 1, n))
    omp = np.empty((N, n))
    iv = np.empty(n)
    iv2 = np.empty(n)
    vsq = np.empty(n)
    inv_m = 0.0 if np.isinf(v_max) else 1.0 / v_max
    inv_s = 1.0 / v_surface
    lo, hi = MARGIN_BLEND
    ref = 0
    inv_v2 = 0.0 if np.isinf(v_max) else 1.0 / (v_max * v_max)
    for i in range(d):
        X[i, 0] = x[i]
    for k in range(n):
        # ---------------------------------------------------- SEDS on the series
        for g in range(K):
            for i in range(d):
                E[g, i, k] = X[i, k] - (mu[g, i] if k == 0 else 0.0)
            for i in range(d):
                acc = 0.0
                for m in range(d):
                    acc += prec[g, i, m] * E[g, m, k]
                PE[g, i, k] = acc
            acc = 0.0
            for a in range(k + 1):
                for i in range(d):
                    acc += E[g, i, a] * PE[g, i, k - a]
            l[g, k] = -0.5 * acc + (log_norm[g] if k == 0 else 0.0)
        if k == 0:
            for g in range(1, K):
                if l[g, 0] > l[ref, 0]:
                    ref = g
        tot[k] = 0.0
        for g in range(K):
            u[g, k] = l[g, k] - l[ref, k]
            w[g, k] = cexp(u[g], w[g], k)
            tot[k] += w[g, k]
        for i in range(d):
            F[i, k] = 0.0
        for g in range(K):
            h[g, k] = cdiv(w[g], tot, h[g], k)
            for i in range(d):
                acc = b[g, i] if k == 0 else 0.0
                for m in range(d):
                    acc += A[g, i, m] * X[m, k]
                Y[g, i, k] = acc
            for i in range(d):
                F[i, k] += s * cmul(h[g], Y[g, i], k)
        for i in range(d):
            V[N, i, k] = F[i, k]
        # ------------------------------------------------- obstacles' Gamma
        for o in range(N):
            p = power[o]
            for i in range(3):
                r[o, i, k] = X[i, k] - (centre[o, i] if k == 0 else 0.0)
            for i in range(3):
                acc = 0.0
                for m in range(3):
                    acc += r[o, m, k] * rot[o, m, i]
                U[o, i, 1, k] = acc / axes[o, i]
                for m in range(2, 2 * p + 1):
                    U[o, i, m, k] = cmul(U[o, i, m - 1], U[o, i, 1], k)
            if kind[o] == 2:
                q[o, 1, k] = U[o, 0, 2, k] + U[o, 1, 2, k]
                for m in range(2, p + 1):
                    q[o, m, k] = cmul(q[o, m - 1], q[o, 1], k)
                S[o, k] = q[o, p, k] + U[o, 2, 2 * p, k]
            else:
                S[o, k] = U[o, 0, 2 * p, k] + U[o, 1, 2 * p, k] + U[o, 2, 2 * p, k]
            gam[o, k] = cpow(S[o], 0.5 / p, gam[o], k)
            srho[o, k] = cpow(S[o], -rho * 0.5 / p, srho[o], k)
            g1[o, k] = gam[o, k] - (1.0 if k == 0 else 0.0)
            g1sq[o, k] = cmul(g1[o], g1[o], k)
        acc = 0.0
        for a in range(k + 1):
            for i in range(3):
                ea = X[i, a] - (attractor[i] if a == 0 else 0.0)
                eb = X[i, k - a] - (attractor[i] if k - a == 0 else 0.0)
                acc += ea * eb
        d2[k] = acc
        # ------------------------------------------------ strengths mu_i
        for o in range(N):
            if k == 0:
                active[o] = g1[o, 0] / (cutoff - 1.0) < 1.0
            if not active[o]:
                mus[o, k] = 0.0
                psi[o, k] = 0.0
                continue
            wchain[o, 0, k] = 1.0 if k == 0 else 0.0
            m_at = 0
            for j in range(N):
                if j == o:
                    continue
                den[o, j, k] = g1sq[o, k] + g1sq[j, k]
                ratio[o, j, k] = cdiv(g1sq[j], den[o, j], ratio[o, j], k)
                wchain[o, m_at + 1, k] = cmul(wchain[o, m_at], ratio[o, j], k)
                m_at += 1
            gl2[o, k] = size[o] * size[o] * cmul(g1[o], g1[o], k)
            dena[o, k] = d2[k] + gl2[o, k]
            att[o, k] = cdiv(d2, dena[o], att[o], k)
            t[o, 1, k] = g1[o, k] / (cutoff - 1.0)
            for m in range(2, 6):
                t[o, m, k] = cmul(t[o, m - 1], t[o, 1], k)
            poly[o, k] = (
                (126.0 if k == 0 else 0.0)
                - 420.0 * t[o, 1, k]
                + 540.0 * t[o, 2, k]
                - 315.0 * t[o, 3, k]
                + 70.0 * t[o, 4, k]
            )
            if t[o, 1, 0] > 0.0:
                psi[o, k] = (1.0 if k == 0 else 0.0) - cmul(t[o, 5], poly[o], k)
            else:  # inside the grown surface
                psi[o, k] = 1.0 if k == 0 else 0.0
            wa[o, k] = cmul(wchain[o, m_at], att[o], k)
            wap[o, k] = cmul(wa[o], psi[o], k)
            mus[o, k] = cmul(wap[o], srho[o], k)
        # ----------------- inside a margin: the normal gain l_in (margin_map's terms of X)
        if k == 0:
            j = 0
            for o in range(N - 1, -1, -1):
                inside[o] = gam[o, 0] < 1.0
                if not inside[o]:
                    seq[j] = o
                    j += 1
            for o in range(N - 1, -1, -1):
                if inside[o]:
                    seq[j] = o
                    j += 1
        for o in range(N):
            if not inside[o]:
                continue
            p = power[o]
            for i in range(3):
                if kind[o] == 2 and i < 2:
                    if p > 1:
                        gb[o, i, k] = cmul(q[o, p - 1], U[o, i, 1], k) / axes[o, i]
                    else:
                        gb[o, i, k] = U[o, i, 1, k] / axes[o, i]
                else:
                    gb[o, i, k] = U[o, i, 2 * p - 1, k] / axes[o, i]
            acc = 0.0
            for i in range(3):
                acc += cmul(gb[o, i], gb[o, i], k)
            gg[o, k] = acc
            grho[o, k] = cpow(S[o], rho * 0.5 / p, grho[o], k)
            ee[o, 1, k] = (1.0 if k == 0 else 0.0) - grho[o, k]
            uu[o, 1, k] = (1.0 if k == 0 else 0.0) - wa[o, k]
            for m in range(2, 4):
                ee[o, m, k] = cmul(ee[o, m - 1], ee[o, 1], k)
            for m in range(2, 5):
                uu[o, m, k] = cmul(uu[o, m - 1], uu[o, 1], k)
            den3[o, k] = ee[o, 3, k] + uu[o, 3, k]
            top3[o, k] = cmul(srho[o], uu[o, 4], k)
            dl[o, k] = cdiv(top3[o], den3[o], dl[o], k)
            lin[o, k] = mus[o, k] - (1.0 if k == 0 else 0.0) + dl[o, k]
            opm[o, k] = mus[o, k] + (1.0 if k == 0 else 0.0)
        # ------------------------------------ M_1 ... M_N applied, innermost first
        for jj in range(N):
            o = seq[jj]
            at = N - 1 - jj  # V[at] = M_o V[at + 1]
            p = power[o]
            if inside[o]:
                for i in range(3):
                    acc = 0.0
                    for m in range(3):
                        acc += V[at + 1, m, k] * rot[o, m, i]
                    vb[o, i, k] = acc
                acc = 0.0
                acc2 = 0.0
                for i in range(3):
                    acc += cmul(gb[o, i], vb[o, i], k)
                    acc2 += cmul(V[at + 1, i], V[at + 1, i], k)
                mnum[o, k] = acc  # S (n . v) / Gamma
                vv[o, k] = acc2
                PP[o, k] = cmul(gg[o], vv[o], k)
                rP[o, k] = cpow(PP[o], -0.5, rP[o], k)
                cs[o, k] = cmul(mnum[o], rP[o], k)  # cos(n, v)
                tb[o, 1, k] = (cs[o, k] - (lo if k == 0 else 0.0)) / (hi - lo)
                for m in range(2, 6):
                    tb[o, m, k] = cmul(tb[o, m - 1], tb[o, 1], k)
                bpoly[o, k] = (
                    (126.0 if k == 0 else 0.0)
                    - 420.0 * tb[o, 1, k]
                    + 540.0 * tb[o, 2, k]
                    - 315.0 * tb[o, 3, k]
                    + 70.0 * tb[o, 4, k]
                )
                if tb[o, 1, 0] <= 0.0:
                    beta[o, k] = 0.0
                elif tb[o, 1, 0] >= 1.0:
                    beta[o, k] = 1.0 if k == 0 else 0.0
                else:
                    beta[o, k] = cmul(tb[o, 5], bpoly[o], k)
                omb[o, k] = (1.0 if k == 0 else 0.0) - beta[o, k]
                QQ[o, k] = cmul(mnum[o], mnum[o], k) + MARGIN_TANGENT * MARGIN_TANGENT * PP[o, k]
                rq[o, k] = cpow(QQ[o], 0.5, rq[o], k)
                lnum[o, k] = cmul(lin[o], mnum[o], k)
                nus[o, k] = MARGIN_OUT * cmul(beta[o], rq[o], k) - cmul(omb[o], lnum[o], k)
                top[o, k] = cmul(opm[o], mnum[o], k) - nus[o, k]
                coef[o, k] = cdiv(top[o], S[o], coef[o], k)  # ((1 + mu) s - nu) / Gamma
                for i in range(3):
                    scaled = cmul(mus[o], V[at + 1, i], k)
                    V[at, i, k] = V[at + 1, i, k] + scaled - cmul(coef[o], r[o, i], k)
                continue
            for i in range(3):
                acc = 0.0
                for m in range(3):
                    acc += V[at + 1, m, k] * rot[o, m, i]
                Vt[o, i, k] = acc / axes[o, i]
            if kind[o] == 2:
                inner[o, k] = cmul(U[o, 0, 1], Vt[o, 0], k) + cmul(U[o, 1, 1], Vt[o, 1], k)
                if p > 1:
                    acc = cmul(q[o, p - 1], inner[o], k)
                else:
                    acc = inner[o, k]
                num[o, k] = acc + cmul(U[o, 2, 2 * p - 1], Vt[o, 2], k)
            else:
                acc = 0.0
                for i in range(3):
                    acc += cmul(U[o, i, 2 * p - 1], Vt[o, i], k)
                num[o, k] = acc
            nd[o, k] = cdiv(num[o], S[o], nd[o], k)  # (n_o . V) / Gamma_o
            c[o, k] = cmul(mus[o], nd[o], k)
            for i in range(3):
                scaled = cmul(mus[o], V[at + 1, i], k)
                V[at, i, k] = V[at + 1, i, k] + scaled - 2.0 * cmul(c[o], r[o, i], k)
        # ------------------------- speed limit: a time scaling of the modulated flow
        if inv_v2 == 0.0 and not slow:
            for i in range(d):
                G[i, k] = V[0, i, k]
        else:
            acc = 0.0
            for i in range(d):
                acc += cmul(V[0, i], V[0, i], k)
            if slow:  # the limit v(xi) falls from v_max far away to v_surface near an obstacle
                far[0, k] = 1.0 if k == 0 else 0.0
                for o in range(N):
                    omp[o, k] = (1.0 if k == 0 else 0.0) - psi[o, k]
                    far[o + 1, k] = cmul(far[o], omp[o], k)
                iv[k] = -far[N, k] * (inv_s - inv_m) + (inv_s if k == 0 else 0.0)
                iv2[k] = cmul(iv, iv, k)
                vsq[k] = acc
                z[1, k] = cmul(vsq, iv2, k)
            else:
                z[1, k] = acc * inv_v2
            for m in range(2, SHARPNESS + 1):
                z[m, k] = cmul(z[m - 1], z[1], k)
            wsl[k] = z[SHARPNESS, k] + (1.0 if k == 0 else 0.0)
            sig[k] = cpow(wsl, -0.5 / SHARPNESS, sig, k)
            for i in range(d):
                G[i, k] = cmul(sig, V[0, i], k)
        for i in range(d):
            X[i, k + 1] = G[i, k] / (k + 1)
    fact = 1.0
    for k in range(order):
        fact *= k + 1
        for i in range(d):
            out[k, i] = fact * X[i, k + 1]
