"""SEDS velocity and its time derivatives along the flow at one point, as compiled loops.

One point at a time, numpy's per-call overhead would dominate the
(v, a, j, s) recursion of :mod:`seds_drake.ds.seds` ((4.21)-(4.27), (4.32)),
which needs some 40 numpy calls.  :func:`point_derivatives` is that
recursion written as loops, and :func:`batch_derivatives` runs it over the
rows of an array: the one production path of ``SEDS.derivatives``.  Their
independent reference is :func:`derivatives_numpy`, the recursion batched
with numpy (``tests/test_kernels.py`` compares them).  They take the arrays of
``SEDS.kernel_arrays()``: the Gaussians' means
``mu`` (K, d), precisions ``prec`` (K, d, d), ``A`` (K, d, d), ``b``
(K, d), log normalisers ``log_norm`` (K,) and the binomial table ``binom``.
"""

from __future__ import annotations

from math import comb

import numpy as np

from seds_drake.kernels import jit

__all__ = [
    "batch_derivatives",
    "derivatives_numpy",
    "point_derivatives",
    "point_derivatives_with_buffers",
]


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


@jit
def batch_derivatives(X, order, s, mu, prec, A, b, log_norm, binom, out):
    """Derivatives of every row of X (N, d) into out (N, order, d), one point at a time."""
    N, d = X.shape
    K = mu.shape[0]
    pe = np.empty((K, d))
    y = np.empty((K, d))
    l = np.empty(K)
    hs = np.empty((order, K))
    us = np.empty((order, K))
    dl = np.empty((order, K))
    pd = np.empty((order, K, d))
    ad = np.empty((order, K, d))
    for n in range(N):
        point_derivatives_with_buffers(
            X[n], order, s, mu, prec, A, b, log_norm, binom, out[n], pe, y, l, hs, us, dl, pd, ad
        )


def derivatives_numpy(X, order: int, s: float, mu, prec, A, b, log_norm) -> np.ndarray:
    """The reference of :func:`batch_derivatives`: the same recursion, batched with numpy.

    Written independently of the loops above (einsum over points and
    Gaussians, the log-weights from ``mu`` and ``prec`` directly), for the
    tests that compare the two and the benchmark of the numpy path.

    Parameters
    ----------
    X : array of shape (N, d), model coordinates
    order : int, 1..4
    s : float, the speed factor
    mu, prec, A, b, log_norm : the first five of ``SEDS.kernel_arrays()``

    Returns
    -------
    array of shape (order, N, d): velocity and the next ``order - 1`` time derivatives
    """
    X = np.asarray(X, dtype=float)
    N, d = X.shape
    out = np.empty((order, N, d))
    e = X[:, None, :] - mu[None, :, :]  # (N, K, d): xi - mu_k
    pe = np.einsum("kij,nkj->nki", prec, e)  # P_k (xi - mu_k)
    l = log_norm[None, :] - 0.5 * np.einsum("nki,nki->nk", e, pe)
    ref = l.argmax(axis=1)
    rows = np.arange(N)
    w = np.exp(l - l[rows, ref][:, None])
    h = w / w.sum(axis=1, keepdims=True)
    y = np.einsum("kij,nj->nki", A, X) + b[None]  # A_k xi + b_k
    hs = [h]  # h^(j)
    dls = [None]  # l^(j), shifted by the dominant Gaussian's
    us = [None]  # (log h)^(j)
    out[0] = s * np.einsum("nk,nki->ni", h, y)
    for n in range(1, order):
        # l_k^(n) = -(xi - mu_k)^T P_k xi^(n) - 1/2 sum_{j=1}^{n-1} C(n, j) xi^(j)^T P_k xi^(n-j)
        dl = -np.einsum("nki,ni->nk", pe, out[n - 1])
        for j in range(1, n):
            dl -= 0.5 * comb(n, j) * np.einsum(
                "ni,kij,nj->nk", out[j - 1], prec, out[n - j - 1])
        dl -= dl[rows, ref][:, None]
        dls.append(dl)
        big_l = sum(comb(n - 1, j) * np.einsum("nk,nk->n", hs[j], dls[n - j]) for j in range(n))
        us.append(dl - big_l[:, None])
        hs.append(sum(comb(n - 1, j) * hs[j] * us[n - j] for j in range(n)))
        # xi^(n+1) = s [sum_k h_k^(n) (A_k xi + b_k) + sum_{j<n} C(n, j) Abar_j xi^(n-j)]
        acc = np.einsum("nk,nki->ni", hs[n], y)
        for j in range(n):
            abar = np.einsum("nk,kij->nij", hs[j], A)
            acc += comb(n, j) * np.einsum("nij,nj->ni", abar, out[n - j - 1])
        out[n] = s * acc
    return out
