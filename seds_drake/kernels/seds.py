"""SEDS velocity and its time derivatives along the flow at one point, as compiled loops.

One point at a time, numpy's per-call overhead would dominate the
(v, a, j, s) recursion of :mod:`seds_drake.ds.seds` ((4.21)-(4.27), (4.32)),
which needs some 40 numpy calls.  :func:`point_derivatives` is the same
recursion as ``SEDS._derivs_batch`` (its reference) written as loops, on
the arrays that ``SEDS._kernel_args`` prepares: the Gaussians' means
``mu`` (K, d), precisions ``prec`` (K, d, d), ``A`` (K, d, d), ``b``
(K, d), log normalisers ``log_norm`` (K,) and the binomial table ``binom``.
"""

from __future__ import annotations

import numpy as np

from seds_drake.kernels import jit

__all__ = ["point_derivatives", "point_derivatives_with_buffers"]


@jit
def point_derivatives_with_buffers(
    x, order, s, mu, prec, A, b, log_norm, binom, out, pe, y, l, hs, us, dl, pd, ad
):
    """Derivatives of one point into ``out`` (order, d); see :mod:`seds_drake.ds.seds`.

    ``pe, y`` (K, d), ``l`` (K,), ``hs, us, dl`` (order, K), ``pd, ad``
    (order, K, d) are work buffers: P_k (xi - mu_k), A_k xi + b_k, l_k,
    h^(j), (log h)^(j), shifted l^(j), P_k xi^(j), A_k xi^(j).
    """
    K, d = mu.shape
    for k in range(K):
        q = 0.0
        for i in range(d):
            acc = 0.0
            for j in range(d):
                acc += prec[k, i, j] * (x[j] - mu[k, j])
            pe[k, i] = acc
            q += acc * (x[i] - mu[k, i])
            acc = b[k, i]
            for j in range(d):
                acc += A[k, i, j] * x[j]
            y[k, i] = acc
        l[k] = log_norm[k] - 0.5 * q
    ref = 0
    for k in range(1, K):
        if l[k] > l[ref]:
            ref = k
    tot = 0.0
    for k in range(K):
        hs[0, k] = np.exp(l[k] - l[ref])
        tot += hs[0, k]
    for k in range(K):
        hs[0, k] /= tot
    for i in range(d):
        acc = 0.0
        for k in range(K):
            acc += hs[0, k] * y[k, i]
        out[0, i] = s * acc
    for n in range(1, order):
        # P_k xi^(n) and A_k xi^(n) for the newest derivative
        for k in range(K):
            for i in range(d):
                acc_p = 0.0
                acc_a = 0.0
                for j in range(d):
                    acc_p += prec[k, i, j] * out[n - 1, j]
                    acc_a += A[k, i, j] * out[n - 1, j]
                pd[n, k, i] = acc_p
                ad[n, k, i] = acc_a
        for k in range(K):
            acc = 0.0
            for i in range(d):
                acc -= pe[k, i] * out[n - 1, i]
            for j in range(1, n):
                c = 0.5 * binom[n, j]
                for i in range(d):
                    acc -= c * out[j - 1, i] * pd[n - j, k, i]
            dl[n, k] = acc
        shift = dl[n, ref]
        big_l = 0.0
        for k in range(K):
            dl[n, k] -= shift
        for j in range(n):
            c = binom[n - 1, j]
            for k in range(K):
                big_l += c * hs[j, k] * dl[n - j, k]
        for k in range(K):
            us[n, k] = dl[n, k] - big_l
        for k in range(K):
            acc = 0.0
            for j in range(n):
                acc += binom[n - 1, j] * hs[j, k] * us[n - j, k]
            hs[n, k] = acc
        for i in range(d):
            acc = 0.0
            for k in range(K):
                acc += hs[n, k] * y[k, i]
                for j in range(n):
                    acc += binom[n, j] * hs[j, k] * ad[n - j, k, i]
            out[n, i] = s * acc


@jit
def point_derivatives(x, order, s, mu, prec, A, b, log_norm, binom, out):
    """Derivatives of one point x (d,) into out (order, d)."""
    K, d = mu.shape
    point_derivatives_with_buffers(
        x,
        order,
        s,
        mu,
        prec,
        A,
        b,
        log_norm,
        binom,
        out,
        np.empty((K, d)),
        np.empty((K, d)),
        np.empty(K),
        np.empty((order, K)),
        np.empty((order, K)),
        np.empty((order, K)),
        np.empty((order, K, d)),
        np.empty((order, K, d)),
    )
