"""Small dense linear algebra as compiled loops: Cholesky, triangular solves, Jacobi eigen, modal D.

The ESP kernels (:mod:`seds_drake.kernels.esp`) factor the mass matrix and
build the modal link damping D = 2 zeta (M # K) (:class:`seds_drake.esp.ModalDamping`)
several times per evaluation, on n x n matrices with n = 5..7, where a LAPACK
call from compiled code is not available and numpy's would cost more than
the arithmetic.  So the Cholesky factor, the triangular solves and the
products are written out; the symmetric eigen-decomposition behind D is a
cyclic Jacobi solver, which gives the small eigenvalues (whose square roots
D needs) to high relative accuracy, and converges in two or three sweeps
when started from the eigenvectors of a nearby matrix.

References: :func:`numpy.linalg.cholesky`, :func:`numpy.linalg.solve`,
:func:`numpy.linalg.eigh` and :meth:`seds_drake.esp.ModalDamping.matrix`.
"""

from __future__ import annotations

import math

import numpy as np

from seds_drake.kernels import jit

__all__ = [
    "all_finite",
    "cholesky",
    "cholesky_solve",
    "jacobi_eigen",
    "modal_damping",
    "modal_from_eigen",
    "modal_inner",
    "product",
    "product_nt",
    "product_tn",
]


@jit
def all_finite(x):
    """True if no entry of the 1-D array ``x`` is NaN or infinite."""
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            return False
    return True


@jit
def product(a, b, out):
    """``a @ b`` into ``out`` (a: (r, p), b: (p, c), out: (r, c)), summed over p in order."""
    for i in range(a.shape[0]):
        for j in range(b.shape[1]):
            acc = 0.0
            for k in range(a.shape[1]):
                acc += a[i, k] * b[k, j]
            out[i, j] = acc


@jit
def product_tn(a, b, out):
    """``a.T @ b`` into ``out`` (a: (p, r), b: (p, c), out: (r, c))."""
    for i in range(a.shape[1]):
        for j in range(b.shape[1]):
            acc = 0.0
            for k in range(a.shape[0]):
                acc += a[k, i] * b[k, j]
            out[i, j] = acc


@jit
def product_nt(a, b, out):
    """``a @ b.T`` into ``out`` (a: (r, p), b: (c, p), out: (r, c))."""
    for i in range(a.shape[0]):
        for j in range(b.shape[0]):
            acc = 0.0
            for k in range(a.shape[1]):
                acc += a[i, k] * b[j, k]
            out[i, j] = acc


@jit
def cholesky(m, upper):
    """Upper Cholesky factor U (M = U^T U, zeros below) into ``upper``; False if not SPD."""
    n = m.shape[0]
    for j in range(n):
        for i in range(j):
            upper[j, i] = 0.0
        d = m[j, j]
        for k in range(j):
            d -= upper[k, j] * upper[k, j]
        if not d > 0.0:  # also catches NaN
            return False
        r = math.sqrt(d)
        upper[j, j] = r
        for i in range(j + 1, n):
            acc = m[j, i]
            for k in range(j):
                acc -= upper[k, j] * upper[k, i]
            upper[j, i] = acc / r
    return True


@jit
def cholesky_solve(upper, b, out):
    """x with U^T U x = b into ``out`` (``out`` may not alias ``b``)."""
    n = b.shape[0]
    for i in range(n):
        acc = b[i]
        for k in range(i):
            acc -= upper[k, i] * out[k]
        out[i] = acc / upper[i, i]
    for i in range(n - 1, -1, -1):
        acc = out[i]
        for k in range(i + 1, n):
            acc -= upper[i, k] * out[k]
        out[i] = acc / upper[i, i]


@jit
def modal_inner(upper, sqrt_k):
    """U^-T K U^-1 = (K^1/2 U^-1)^T (K^1/2 U^-1) from the Cholesky factor U, shape (n, n)."""
    n = upper.shape[0]
    inv = np.zeros((n, n))  # U^-1, upper triangular
    for j in range(n):
        inv[j, j] = 1.0 / upper[j, j]
        for i in range(j - 1, -1, -1):
            acc = 0.0
            for k in range(i + 1, j + 1):
                acc += upper[i, k] * inv[k, j]
            inv[i, j] = -acc / upper[i, i]
    factor = np.empty((n, n))  # K^1/2 U^-1
    for i in range(n):
        for j in range(n):
            factor[i, j] = sqrt_k[i] * inv[i, j]
    inner = np.empty((n, n))
    for i in range(n):
        for j in range(i + 1):
            acc = 0.0
            for k in range(n):
                acc += factor[k, i] * factor[k, j]
            inner[i, j] = acc
            inner[j, i] = acc
    return inner


@jit
def modal_from_eigen(upper, values, vectors, twice_ratio):
    """D = 2 zeta U^T V diag(sqrt(max(w, 0))) V^T U from the eigenpairs (w, V) of U^-T K U^-1."""
    n = upper.shape[0]
    roots = np.empty(n)
    for k in range(n):
        roots[k] = math.sqrt(max(values[k], 0.0))
    root = np.empty((n, n))  # V diag(sqrt(w)) V^T
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for k in range(n):
                acc += vectors[i, k] * roots[k] * vectors[j, k]
            root[i, j] = acc
    left = np.empty((n, n))  # U^T root
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for k in range(i + 1):
                acc += upper[k, i] * root[k, j]
            left[i, j] = acc
    out = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for k in range(j + 1):
                acc += left[i, k] * upper[k, j]
            out[i, j] = twice_ratio * acc
    return out


@jit
def jacobi_eigen(s, basis):
    """Eigenvalues (n,) and eigenvectors (n, n) of the symmetric s by cyclic Jacobi rotations.

    The rotations diagonalize ``basis^T s basis`` (``basis`` orthogonal:
    the identity, or the eigenvectors of a nearby matrix, from which they
    converge quadratically in two or three sweeps).  A rotation is skipped
    once |a_pq| <= eps sqrt(|a_pp a_qq|), the criterion that gives the
    eigenvalues of a positive definite s to high relative accuracy
    (Demmel and Veselic 1992): the small ones too, whose square roots D
    needs.
    """
    n = s.shape[0]
    half = np.empty((n, n))  # s basis
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for k in range(n):
                acc += s[i, k] * basis[k, j]
            half[i, j] = acc
    a = np.empty((n, n))  # basis^T s basis
    for i in range(n):
        for j in range(i + 1):
            acc = 0.0
            for k in range(n):
                acc += basis[k, i] * half[k, j]
            a[i, j] = acc
            a[j, i] = acc
    vectors = basis.copy()
    eps = 2.220446049250313e-16
    for _ in range(100):
        rotated = False
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = a[p, q]
                if abs(apq) <= eps * math.sqrt(abs(a[p, p] * a[q, q])):
                    continue
                rotated = True
                # The rotation that zeroes a_pq (Rutishauser's form, as in
                # Numerical Recipes' jacobi); the branches skip a square root
                # where it would not change the rounded result.
                theta = (a[q, q] - a[p, p]) / (2.0 * apq)
                theta2 = theta * theta
                if theta2 + 1.0 == theta2:
                    t = 0.5 / theta
                else:
                    t = 1.0 / (abs(theta) + math.sqrt(theta2 + 1.0))
                    if theta < 0.0:
                        t = -t
                t2 = t * t
                c = 1.0 if t2 + 1.0 == 1.0 else 1.0 / math.sqrt(t2 + 1.0)
                sn = t * c
                tau = sn / (1.0 + c)
                a[p, p] -= t * apq
                a[q, q] += t * apq
                a[p, q] = 0.0
                a[q, p] = 0.0
                for k in range(n):
                    if k != p and k != q:
                        akp = a[k, p]
                        akq = a[k, q]
                        a[k, p] = a[p, k] = akp - sn * (akq + tau * akp)
                        a[k, q] = a[q, k] = akq + sn * (akp - tau * akq)
                for k in range(n):
                    vkp = vectors[k, p]
                    vkq = vectors[k, q]
                    vectors[k, p] = vkp - sn * (vkq + tau * vkp)
                    vectors[k, q] = vkq + sn * (vkp - tau * vkq)
        if not rotated:
            break
    values = np.empty(n)
    for k in range(n):
        values[k] = a[k, k]
    return values, vectors


@jit
def modal_damping(upper, sqrt_k, twice_ratio, basis):
    """D = 2 zeta U^T (U^-T K U^-1)^1/2 U from the Cholesky factor U, and the eigenvectors.

    :meth:`ModalDamping.matrix_from_cholesky` in loops, with the Jacobi
    eigensolver started from ``basis`` (:func:`jacobi_eigen`); returns
    D (n, n) and the eigenvectors of U^-T K U^-1 (n, n).
    """
    values, vectors = jacobi_eigen(modal_inner(upper, sqrt_k), basis)
    return modal_from_eigen(upper, values, vectors, twice_ratio), vectors
