"""The obstacle-modulated SEDS flow and its derivatives at one point, as compiled loops.

:func:`point_derivatives` is the Taylor-series recursion of
:mod:`seds_drake.ds.modulation` (``ModulatedSEDS.reference_derivatives`` is
its reference) for one point in model coordinates: the SEDS flow ``s f`` on a
series (the model's arrays ``SEDS._kernel_args``), the speed limit's time
scaling ``sigma F`` (``v_max`` = inf for none) and the modulation
``M_1 ... M_N`` of the obstacles packed by ``ObstacleField.packed``
(kind, centre, R, semi-axes, p, size).  A scalar series is a row of
normalised Taylor coefficients ``c_k = x^(k) / k!``; the ``s*`` helpers
compute the first ``n`` coefficients of products, quotients, real powers and
exponentials.
"""

from __future__ import annotations

import numpy as np

from seds_drake.kernels import jit
from seds_drake.kernels.speed_limit import SHARPNESS

__all__ = ["DEFAULT_GAMMA_CUTOFF", "SHARPNESS", "point_derivatives"]

#: Gamma at which an obstacle's modulation reaches exactly 0 (see seds_drake.ds.modulation).
DEFAULT_GAMMA_CUTOFF = 3.0


@jit
def smul(a, b, out, n):
    """First n coefficients of the product a b into out (out may not alias a or b)."""
    for k in range(n):
        acc = 0.0
        for j in range(k + 1):
            acc += a[j] * b[k - j]
        out[k] = acc


@jit
def sdiv(a, b, out, n):
    """First n coefficients of a / b into out (b[0] != 0; out may not alias b)."""
    for k in range(n):
        acc = a[k]
        for j in range(1, k + 1):
            acc -= b[j] * out[k - j]
        out[k] = acc / b[0]


@jit
def spow(a, alpha, out, n):
    """First n coefficients of a^alpha (a[0] > 0) into out."""
    out[0] = a[0] ** alpha
    for k in range(1, n):
        acc = 0.0
        for j in range(1, k + 1):
            acc += ((alpha + 1.0) * j - k) * a[j] * out[k - j]
        out[k] = acc / (k * a[0])


@jit
def sexp(a, out, n):
    """First n coefficients of exp(a) into out."""
    out[0] = np.exp(a[0])
    for k in range(1, n):
        acc = 0.0
        for j in range(1, k + 1):
            acc += j * a[j] * out[k - j]
        out[k] = acc / k


@jit
def sipow(a, m, out, n):
    """First n coefficients of a^m for an integer m >= 1 (a[0] may be 0) into out."""
    tmp = np.empty(n)
    for k in range(n):
        out[k] = a[k]
    for _ in range(m - 1):
        smul(out, a, tmp, n)
        for k in range(n):
            out[k] = tmp[k]


@jit
def seds_flow(X, n, s, mu, prec, A, b, log_norm, F):
    """The series of ``s f(xi(t))`` (first n coefficients, (n, d)) into F."""
    K, d = mu.shape
    E = np.empty((n, d))
    PE = np.empty((n, d))
    l = np.empty((K, n))
    for k in range(K):
        for j in range(n):
            for i in range(d):
                E[j, i] = X[j, i] - (mu[k, i] if j == 0 else 0.0)
        for j in range(n):
            for i in range(d):
                acc = 0.0
                for m in range(d):
                    acc += prec[k, i, m] * E[j, m]
                PE[j, i] = acc
        for j in range(n):
            acc = 0.0
            for a in range(j + 1):
                for i in range(d):
                    acc += E[a, i] * PE[j - a, i]
            l[k, j] = -0.5 * acc
        l[k, 0] += log_norm[k]
    ref = 0
    for k in range(1, K):
        if l[k, 0] > l[ref, 0]:
            ref = k
    w = np.empty((K, n))
    u = np.empty(n)
    tot = np.zeros(n)
    for k in range(K):
        for j in range(n):
            u[j] = l[k, j] - l[ref, j]
        sexp(u, w[k], n)
        for j in range(n):
            tot[j] += w[k, j]
    h = np.empty(n)
    Y = np.empty((n, d))
    for j in range(n):
        for i in range(d):
            F[j, i] = 0.0
    for k in range(K):
        sdiv(w[k], tot, h, n)
        for j in range(n):
            for i in range(d):
                acc = b[k, i] if j == 0 else 0.0
                for m in range(d):
                    acc += A[k, i, m] * X[j, m]
                Y[j, i] = acc
        for j in range(n):
            for i in range(d):
                acc = 0.0
                for a in range(j + 1):
                    acc += h[a] * Y[j - a, i]
                F[j, i] += s * acc


@jit
def speed_limit(F, n, v_max):
    """``F <- sigma F`` on series, sigma = (1 + (|F|^2 / v_max^2)^p)^(-1/(2p))."""
    if np.isinf(v_max):
        return
    d = F.shape[1]
    z = np.empty(n)
    for j in range(n):
        acc = 0.0
        for a in range(j + 1):
            for i in range(d):
                acc += F[a, i] * F[j - a, i]
        z[j] = acc / (v_max * v_max)
    zp = np.empty(n)
    sipow(z, SHARPNESS, zp, n)
    zp[0] += 1.0
    sigma = np.empty(n)
    spow(zp, -0.5 / SHARPNESS, sigma, n)
    G = np.empty((n, d))
    for j in range(n):
        for i in range(d):
            acc = 0.0
            for a in range(j + 1):
                acc += sigma[a] * F[j - a, i]
            G[j, i] = acc
    for j in range(n):
        for i in range(d):
            F[j, i] = G[j, i]


@jit
def norm_terms(U, V, kind, p, S, num, n):
    """``S = Gamma^(2p)`` of the scaled body series ``U = R^T r / a`` (n, 3) into S, and
    ``(1/2p) grad_U S . V`` into num (``V = R^T v / a``; pass V = U when only S is needed).
    """
    t = np.empty(n)
    t2 = np.empty(n)
    acc = np.empty(n)
    for j in range(n):
        S[j] = 0.0
        num[j] = 0.0
    if kind == 2:
        q = np.zeros(n)
        for c in range(2):
            smul(U[:, c], U[:, c], t, n)
            for j in range(n):
                q[j] += t[j]
        sipow(q, p, t, n)
        for j in range(n):
            S[j] += t[j]
        for c in range(2):
            smul(U[:, c], V[:, c], t, n)
            for j in range(n):
                acc[j] = t[j]
            if c == 0:
                for j in range(n):
                    t2[j] = acc[j]
            else:
                for j in range(n):
                    t2[j] += acc[j]
        if p > 1:
            sipow(q, p - 1, t, n)
            smul(t, t2, acc, n)
            for j in range(n):
                num[j] += acc[j]
        else:
            for j in range(n):
                num[j] += t2[j]
        first = 2
    else:
        first = 0
    for c in range(first, 3):
        sipow(U[:, c], 2 * p, t, n)
        for j in range(n):
            S[j] += t[j]
        sipow(U[:, c], 2 * p - 1, t, n)
        smul(t, V[:, c], t2, n)
        for j in range(n):
            num[j] += t2[j]


@jit
def modulate(X, F, n, kind, centre, rot, axes, power, size, attractor, rho, cutoff):
    """``F <- M(xi(t)) F`` on series (first n coefficients) for the packed obstacles."""
    N = kind.shape[0]
    if N == 0:
        return
    r = np.empty((N, n, 3))
    U = np.empty((n, 3))
    S = np.empty((N, n))
    gam = np.empty((N, n))
    num = np.empty(n)
    for o in range(N):
        for j in range(n):
            for i in range(3):
                r[o, j, i] = X[j, i] - (centre[o, i] if j == 0 else 0.0)
        for j in range(n):
            for i in range(3):
                acc = 0.0
                for m in range(3):
                    acc += r[o, j, m] * rot[o, m, i]
                U[j, i] = acc / axes[o, i]
        norm_terms(U, U, kind[o], power[o], S[o], num, n)
        spow(S[o], 0.5 / power[o], gam[o], n)
    d2 = np.zeros(n)
    for j in range(n):
        for a in range(j + 1):
            for i in range(3):
                ea = X[a, i] - (attractor[i] if a == 0 else 0.0)
                eb = X[j - a, i] - (attractor[i] if j - a == 0 else 0.0)
                d2[j] += ea * eb
    mus = np.empty((N, n))
    g1 = np.empty(n)
    gj = np.empty(n)
    den = np.empty(n)
    q = np.empty(n)
    w = np.empty(n)
    t1 = np.empty(n)
    t2 = np.empty(n)
    for o in range(N):
        for j in range(n):
            g1[j] = gam[o, j] - (1.0 if j == 0 else 0.0)
            w[j] = 1.0 if j == 0 else 0.0
        for m in range(N):
            if m == o:
                continue
            for j in range(n):
                gj[j] = gam[m, j] - (1.0 if j == 0 else 0.0)
                den[j] = g1[j] + gj[j]
            sdiv(gj, den, q, n)
            smul(w, q, t1, n)
            for j in range(n):
                w[j] = t1[j]
        # attractor factor d2 / (d2 + ((Gamma - 1) L)^2)
        for j in range(n):
            t1[j] = g1[j] * size[o]
        smul(t1, t1, t2, n)
        for j in range(n):
            den[j] = d2[j] + t2[j]
        sdiv(d2, den, q, n)
        smul(w, q, t1, n)  # w a
        # psi = 1 - S9(t), t = (Gamma - 1) / (cutoff - 1); 0 from t >= 1 on
        for j in range(n):
            q[j] = g1[j] / (cutoff - 1.0)
        if q[0] >= 1.0:
            for j in range(n):
                mus[o, j] = 0.0
            continue
        tq2 = np.empty(n)
        tq3 = np.empty(n)
        tq4 = np.empty(n)
        tq5 = np.empty(n)
        smul(q, q, tq2, n)
        smul(tq2, q, tq3, n)
        smul(tq2, tq2, tq4, n)
        smul(tq4, q, tq5, n)
        for j in range(n):
            den[j] = (
                (126.0 if j == 0 else 0.0)
                - 420.0 * q[j]
                + 540.0 * tq2[j]
                - 315.0 * tq3[j]
                + 70.0 * tq4[j]
            )
        smul(tq5, den, t2, n)
        for j in range(n):
            t2[j] = (1.0 if j == 0 else 0.0) - t2[j]  # psi
        smul(t1, t2, den, n)  # w a psi
        spow(S[o], -rho * 0.5 / power[o], t1, n)
        smul(den, t1, mus[o], n)
    V = np.empty((n, 3))
    mv = np.empty((n, 3))
    nd = np.empty(n)
    c = np.empty(n)
    for o in range(N - 1, -1, -1):
        for j in range(n):
            for i in range(3):
                acc = 0.0
                acc2 = 0.0
                for m in range(3):
                    acc += r[o, j, m] * rot[o, m, i]
                    acc2 += F[j, m] * rot[o, m, i]
                U[j, i] = acc / axes[o, i]
                V[j, i] = acc2 / axes[o, i]
        norm_terms(U, V, kind[o], power[o], q, num, n)
        sdiv(num, S[o], nd, n)  # (n . F) / Gamma
        smul(mus[o], nd, c, n)
        for i in range(3):
            smul(mus[o], F[:, i], t1, n)
            smul(c, r[o, :, i], t2, n)
            for j in range(n):
                mv[j, i] = F[j, i] + t1[j] - 2.0 * t2[j]
        for j in range(n):
            for i in range(3):
                F[j, i] = mv[j, i]


@jit
def point_derivatives(
    x, order, s, v_max, mu, prec, A, b, log_norm,
    kind, centre, rot, axes, power, size, attractor, rho, cutoff, out,
):  # fmt: skip
    """Velocity .. snap (order, 3) of the modulated flow at x (3,) into out."""
    d = x.shape[0]
    X = np.zeros((order + 1, d))
    F = np.empty((order, d))
    for i in range(d):
        X[0, i] = x[i]
    fact = 1.0
    for k in range(order):
        n = k + 1
        seds_flow(X, n, s, mu, prec, A, b, log_norm, F)
        speed_limit(F, n, v_max)
        modulate(X, F, n, kind, centre, rot, axes, power, size, attractor, rho, cutoff)
        for i in range(d):
            X[k + 1, i] = F[k, i] / (k + 1)
    for k in range(order):
        fact *= k + 1
        for i in range(d):
            out[k, i] = fact * X[k + 1, i]
