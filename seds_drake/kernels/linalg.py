"""Small dense linear algebra as compiled loops: Cholesky, triangular solves, Jacobi eigen, modal D.

The ESP kernels (:mod:`seds_drake.kernels.esp`) factor the mass matrix and
build the modal link damping D = 2 zeta (M # K) (:class:`seds_drake.control.esp.ModalDamping`)
several times per evaluation, on n x n matrices with n = 5..7, where a LAPACK
call from compiled code is not available and numpy's would cost more than
the arithmetic.  So the Cholesky factor, the triangular solves and the
products are written out; the symmetric eigen-decomposition behind D is a
cyclic Jacobi solver, which gives the small eigenvalues (whose square roots
D needs) to high relative accuracy, and converges in two or three sweeps
when started from the eigenvectors of a nearby matrix.

References: :func:`numpy.linalg.cholesky`, :func:`numpy.linalg.solve`,
:func:`numpy.linalg.eigh` and :meth:`seds_drake.control.esp.ModalDamping.matrix`.
"""

from __future__ import annotations

import math

import numpy as np

from seds_drake.kernels import jit

__all__ = [
    "all_finite",
    "cholesky",
    "cholesky_solve",
    "congruence",
    "jacobi_eigen",
    "modal_damping",
    "product",
    "product_nt",
    "product_tn",
    "rotate",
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
def congruence(s, basis, out):
    """``basis^T s basis`` of the symmetric ``s`` into ``out`` (symmetric, both triangles)."""
    n = s.shape[0]
    half = np.empty((n, n))  # s basis
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for k in range(n):
                acc += s[i, k] * basis[k, j]
            half[i, j] = acc
    for i in range(n):
        for j in range(i + 1):
            acc = 0.0
            for k in range(n):
                acc += basis[k, i] * half[k, j]
            out[i, j] = acc
            out[j, i] = acc


@jit
def rotate(a, vectors, p, q):
    """One Jacobi rotation: zero a_pq of the symmetric ``a`` and rotate columns p, q of ``vectors``.

    Rutishauser's form, as in Numerical Recipes' jacobi; the branches skip a
    square root where it would not change the rounded result.
    """
    n = a.shape[0]
    apq = a[p, q]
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
    a = np.empty((n, n))
    congruence(s, basis, a)
    vectors = basis.copy()
    eps = 2.220446049250313e-16
    for _ in range(100):
        rotated = False
        for p in range(n - 1):
            for q in range(p + 1, n):
                if abs(a[p, q]) <= eps * math.sqrt(abs(a[p, p] * a[q, q])):
                    continue
                rotated = True
                rotate(a, vectors, p, q)
        if not rotated:
            break
    values = np.empty(n)
    for k in range(n):
        values[k] = a[k, k]
    return values, vectors


#: modal_damping rotates until every |a_pq| <= MODAL_TOLERANCE sqrt(a_pp a_qq); the first-order
#: square root of what is left is then exact to about n MODAL_TOLERANCE^2 of each eigenvalue's.
MODAL_TOLERANCE = 1e-9


@jit
def modal_damping(mass, sqrt_k, twice_ratio, basis, d, vectors):
    """D = 2 zeta (M # K) into ``d``; the eigenvectors of K^-1/2 M K^-1/2 into ``vectors``.

    The geometric mean is symmetric, M # K = K # M = K^1/2 (K^-1/2 M K^-1/2)^1/2
    K^1/2, and K = diag(sqrt_k)^2 is diagonal, so D needs the square root of
    N = K^-1/2 M K^-1/2 and no factor of M.  Jacobi rotations (started from
    ``basis``: the identity, or the eigenvectors of a nearby N, from which one
    or two sweeps suffice) bring a = V^T N V to within MODAL_TOLERANCE of
    diagonal, relative to its diagonal; then
    a^1/2 = Sigma + X + O(X^2), Sigma = diag(sqrt(a_pp)),
    X_pq = a_pq / (sqrt(a_pp) + sqrt(a_qq)) (the first-order term of the
    square root, from Sigma X + X Sigma = a - Sigma^2), whose remainder is
    below n MODAL_TOLERANCE^2 of each sqrt(a_pp): the small eigenvalues keep
    their relative accuracy, as with the rotations run to round-off.
    Returns False (``d``, ``vectors`` undefined) when M is not positive definite.
    """
    n = mass.shape[0]
    scaled = np.empty((n, n))  # N = K^-1/2 M K^-1/2
    for i in range(n):
        for j in range(n):
            scaled[i, j] = mass[i, j] / (sqrt_k[i] * sqrt_k[j])
    a = np.empty((n, n))
    congruence(scaled, basis, a)
    for i in range(n):
        for j in range(n):
            vectors[i, j] = basis[i, j]
    tolerance2 = MODAL_TOLERANCE * MODAL_TOLERANCE
    for _ in range(100):
        rotated = False
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = a[p, q]
                if apq * apq <= tolerance2 * abs(a[p, p] * a[q, q]):
                    continue
                rotated = True
                rotate(a, vectors, p, q)
        if not rotated:
            break
    sigma = np.empty(n)
    for p in range(n):
        if not a[p, p] > 0.0:  # also catches NaN
            return False
        sigma[p] = math.sqrt(a[p, p])
    for p in range(n):
        a[p, p] = sigma[p]
        for q in range(p + 1, n):
            x = a[p, q] / (sigma[p] + sigma[q])
            a[p, q] = x
            a[q, p] = x
    # D = 2 zeta K^1/2 V a^1/2 V^T K^1/2
    half = np.empty((n, n))  # V a^1/2
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for k in range(n):
                acc += vectors[i, k] * a[k, j]
            half[i, j] = acc
    for i in range(n):
        for j in range(i + 1):
            acc = 0.0
            for k in range(n):
                acc += half[i, k] * vectors[j, k]
            value = twice_ratio * sqrt_k[i] * acc * sqrt_k[j]
            d[i, j] = value
            d[j, i] = value
    return True
