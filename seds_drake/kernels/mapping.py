"""The DLS inverse derivatives and the Cartesian-to-joint mapping as compiled loops (5.1)-(5.5).

The math of :mod:`seds_drake.control.reference_mapping` (whose module docstring
derives it) on (3..6, 5..7) matrices: ``Z = J J^T + eps I`` is factored once
by Cholesky and ``W = Z^-1`` formed from the factor; every order reuses W.
The kernels read the task rows ``r0 .. r0 + m`` of a stack of Jacobian
derivatives (all six rows of the spatial Jacobian), so that a caller need
not copy them out.  Their references are ``reference_mapping._pinv_derivatives_numpy``
and ``reference_mapping._map_numpy``.
"""

from __future__ import annotations

import numpy as np

from seds_drake.kernels import jit

__all__ = ["dls_inverse_derivatives", "map_references"]


@jit
def dls_inverse_derivatives(J, r0, m, order, epsilon, binom):
    """``[J#, J#', ...]`` (order, n, m) from rows ``r0 .. r0 + m`` of ``J`` (>= order, R, n).

    The loops of ``reference_mapping._pinv_derivatives_numpy``, (5.4)-(5.5): ``Z^(k)``,
    ``W = Z^-1`` through one Cholesky factor, ``W^(k)``, then ``J#^(k)``.
    """
    n = J.shape[2]
    Z = np.zeros((order, m, m))
    for k in range(order):
        # Z and Z' come out symmetric bit for bit (their terms pair up, and a sum of two
        # commutes), so their upper triangles are copied; from Z'' on a sum has three terms.
        symmetric = k < 2
        for l in range(k + 1):
            b = binom[k, l]
            for i in range(m):
                for j in range(i + 1 if symmetric else m):
                    acc = 0.0
                    for c in range(n):
                        acc += J[l, r0 + i, c] * J[k - l, r0 + j, c]
                    Z[k, i, j] += b * acc
        if symmetric:
            for i in range(m):
                for j in range(i + 1, m):
                    Z[k, i, j] = Z[k, j, i]
    for i in range(m):
        Z[0, i, i] += epsilon
    # Cholesky Z0 = L L^T, then W0 = L^-T L^-1 (symmetric).
    L = np.zeros((m, m))
    for j in range(m):
        d = Z[0, j, j]
        for c in range(j):
            d -= L[j, c] * L[j, c]
        d = np.sqrt(d)
        L[j, j] = d
        for i in range(j + 1, m):
            acc = Z[0, i, j]
            for c in range(j):
                acc -= L[i, c] * L[j, c]
            L[i, j] = acc / d
    Li = np.zeros((m, m))
    for j in range(m):
        Li[j, j] = 1.0 / L[j, j]
        for i in range(j + 1, m):
            acc = 0.0
            for c in range(j, i):
                acc -= L[i, c] * Li[c, j]
            Li[i, j] = acc / L[i, i]
    W = np.zeros((order, m, m))
    for i in range(m):
        for j in range(i + 1):
            acc = 0.0
            for c in range(i, m):
                acc += Li[c, i] * Li[c, j]
            W[0, i, j] = acc
            W[0, j, i] = acc
    # W^(k) = -W sum_{l=1..k} C(k, l) Z^(l) W^(k-l)  (5.4 and beyond)
    # (as rank-one updates along c, whose inner loops run along contiguous rows)
    T = np.zeros((m, m))
    for k in range(1, order):
        T[:, :] = 0.0
        for l in range(1, k + 1):
            b = binom[k, l]
            for i in range(m):
                for c in range(m):
                    x = b * Z[l, i, c]
                    for j in range(m):
                        T[i, j] += x * W[k - l, c, j]
        for i in range(m):
            for c in range(m):
                x = W[0, i, c]
                for j in range(m):
                    W[k, i, j] -= x * T[c, j]
    # J#^(k) = sum_l C(k, l) J^(l)^T W^(k-l)  (5.5)
    # (as rank-one updates along c, whose inner loops run along contiguous rows)
    P = np.zeros((order, n, m))
    for k in range(order):
        for l in range(k + 1):
            b = binom[k, l]
            for c in range(m):
                for i in range(n):
                    x = b * J[l, r0 + c, i]
                    for j in range(m):
                        P[k, i, j] += x * W[k - l, c, j]
    return P


@jit
def map_references(J, r0, x, null, has_null, epsilon, derivative_form, binom, weights, weighted):
    """Joint references (order, n): the loops of ``reference_mapping._map_numpy``, (5.1) and (5.3).

    ``J`` (>= order, R, n) holds ``J^(k)`` whose rows ``r0 .. r0 + m`` are the
    task's, ``x`` (order, m) the Cartesian references, ``null`` (order, n)
    the null-space ones (used if ``has_null``); with ``weighted`` the
    null-space projector is built from the weighted inverse,
    ``W = diag(weights)`` held constant
    (:func:`seds_drake.control.reference_mapping.weighted_dls_inverse`).
    """
    order, m = x.shape
    n = J.shape[2]
    # The thesis form's task part needs J# alone; its derivatives are needed by the
    # derivative form, and by the null-space projector when that is not weighted.
    n_pinv = order if (derivative_form or (has_null and not weighted)) else 1
    P = dls_inverse_derivatives(J, r0, m, n_pinv, epsilon, binom)
    PN = P
    if weighted and has_null:
        # W J^T (J W J^T + eps I)^-1 = S (J S)# with S = W^1/2, order by order.
        scaled = np.zeros((order, J.shape[1], n))
        for k in range(order):
            for c in range(n):
                root = np.sqrt(weights[c])
                for r in range(J.shape[1]):
                    scaled[k, r, c] = J[k, r, c] * root
        PN = dls_inverse_derivatives(scaled, r0, m, order, epsilon, binom)
        for k in range(order):
            for c in range(n):
                root = np.sqrt(weights[c])
                for r in range(m):
                    PN[k, c, r] *= root
    out = np.zeros((order, n))
    rhs = np.zeros(m)
    for k in range(order):
        if derivative_form:
            # q^(k+1) = sum_i C(k, i) J#^(i) x^(k-i)
            for i in range(k + 1):
                b = binom[k, i]
                for r in range(n):
                    acc = 0.0
                    for c in range(m):
                        acc += P[i, r, c] * x[k - i, c]
                    out[k, r] += b * acc
        else:
            # (5.1): q^(k+1) = J# (x^(k+1) - sum_{i>=1} C(k, i) J^(i) q^(k+1-i))
            for c in range(m):
                rhs[c] = x[k, c]
            for i in range(1, k + 1):
                b = binom[k, i]
                for c in range(m):
                    acc = 0.0
                    for r in range(n):
                        acc += J[i, r0 + c, r] * out[k - i, r]
                    rhs[c] -= b * acc
            for r in range(n):
                acc = 0.0
                for c in range(m):
                    acc += P[0, r, c] * rhs[c]
                out[k, r] = acc
    if not has_null:
        return out
    # d^k/dt^k (N q'_null) = sum_i C(k, i) N^(i) q_null^(k-i) with N = I - J# J and
    # N^(i) = -sum_l C(i, l) J#^(l) J^(i-l) (5.3), as products with vectors: the J^(j)
    # q_null^(p) first (m-vectors, j + p < order), then J#^(l) times their sums.
    jy = np.zeros((order, order, m))
    for j in range(order):
        for p in range(order - j):
            for c in range(m):
                acc = 0.0
                for s in range(n):
                    acc += J[j, r0 + c, s] * null[p, s]
                jy[j, p, c] = acc
    y = np.zeros(m)
    for k in range(order):
        for r in range(n):
            out[k, r] += null[k, r]  # the identity in N
        for l in range(k + 1):
            # sum over i = l..k of C(k, i) C(i, l) J^(i-l) q_null^(k-i), then times J#^(l)
            for c in range(m):
                acc = 0.0
                for i in range(l, k + 1):
                    acc += binom[k, i] * binom[i, l] * jy[i - l, k - i, c]
                y[c] = acc
            for r in range(n):
                acc = 0.0
                for c in range(m):
                    acc += PN[l, r, c] * y[c]
                out[k, r] -= acc
    return out
