"""The decision vector of the SEDS program (4.17): its layout, packing and unpacking.

Parameterisation (thesis 4.1.2, made stronger)
----------------------------------------------
Each joint Gaussian factorises exactly into a position Gaussian and a
linear-Gaussian regression of the velocity on the position::

    N((xi, xi_dot) | mu_k, Sigma_k) = N(xi | m_k, Sigma_xx^k) N(xi_dot | A_k xi, Lambda_k)

with ``A_k = Sigma_dx,x^k (Sigma_xx^k)^-1``, ``mu_dx^k = A_k m_k`` (that is
``b_k = -A_k x*``, (4.17b a), with the attractor at the origin) and the Schur
complement ``Lambda_k = Sigma_dxdx^k - A_k Sigma_xx^k A_k^T``, which is
positive definite iff ``Sigma_k`` is.  Conversely every (m_k, Sigma_xx^k,
A_k, Lambda_k) with SPD blocks is a valid joint Gaussian.  The decision
vector therefore holds, for every Gaussian k, one contiguous block
(:func:`block_size` entries)::

    [p_k, m_k (d), vech(B_k), vech(R_k), strict(S_k), vech(C_k)]

* ``p_k`` — log-prior; priors are the softmax, so (4.17b d, e) hold implicitly;
* ``m_k`` — position mean relative to the attractor;
* ``B_k`` lower triangular, ``Sigma_xx^k = B_k B_k^T`` (the B of (4.36));
* ``A_k = -(R_k R_k^T + margin/2 I) + (S_k - S_k^T)`` with ``R_k`` lower and
  ``S_k`` strictly lower triangular, so that
  ``A_k + A_k^T = -2 R_k R_k^T - margin I`` is negative definite with margin
  for *every* parameter value: the stability condition (4.6b, 4.17b b) holds
  by construction, and every A_k whose symmetric part has all eigenvalues
  <= -margin/2 is reachable;
* ``C_k`` lower triangular, ``Lambda_k = C_k C_k^T``, so Sigma_k is SPD
  (4.17b c).

``vech`` is the row-major lower triangle (``np.tril_indices``), ``strict`` the
row-major strict lower triangle.  The diagonals of B_k and C_k are stored as
logarithms: the factors are then the unique Cholesky factors, never
singular, and the log-determinant terms of the likelihood, whose curvature
in B_ii is 1/B_ii^2, become linear; this conditioning matters to the
quasi-Newton solvers.  Without eigenvalue bounds the program is
unconstrained; with bounds only the 2 d K constraints (4.33)-(4.34) on the
eigenvalues of ``B_k B_k^T`` remain (:mod:`seds_drake.training.bounds`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Default stability margin: every eigenvalue of A_k + A_k^T <= -margin [1/s].
DEFAULT_MARGIN = 1e-3


def _n_tri(dim: int) -> int:
    return dim * (dim + 1) // 2


def block_size(dim: int) -> int:
    """Decision variables per Gaussian: 1 + d + 3 d(d+1)/2 + d(d-1)/2."""
    d = int(dim)
    return 1 + d + 3 * _n_tri(d) + d * (d - 1) // 2


def _offsets(d: int) -> dict[str, slice]:
    """Slices of the parts of one Gaussian's block."""
    t, s = _n_tri(d), d * (d - 1) // 2
    o = {"p": slice(0, 1), "m": slice(1, 1 + d)}
    start = 1 + d
    for name, size in (("B", t), ("R", t), ("S", s), ("C", t)):
        o[name] = slice(start, start + size)
        start += size
    return o


def _dim_from_vech(n: int) -> int:
    """d from the length d(d+1)/2 of a lower triangle."""
    d = int(round((math.sqrt(8 * n + 1) - 1) / 2))
    if d * (d + 1) // 2 != n:
        raise ValueError(f"{n} is not the length of a lower triangle")
    return d


def _tri_from_vech(v: np.ndarray, d: int, strict: bool = False) -> np.ndarray:
    """(K, n) row-major (strict) lower triangles -> (K, d, d) matrices."""
    out = np.zeros((v.shape[0], d, d))
    rows, cols = np.tril_indices(d, -1 if strict else 0)
    out[:, rows, cols] = v
    return out


def _vech(M: np.ndarray, strict: bool = False) -> np.ndarray:
    """(K, d, d) -> (K, n) row-major (strict) lower triangles."""
    d = M.shape[-1]
    rows, cols = np.tril_indices(d, -1 if strict else 0)
    return M[..., rows, cols]


def _chol_from_vech(v: np.ndarray, d: int) -> np.ndarray:
    """(K, n) -> (K, d, d) Cholesky factors whose diagonal is stored as its logarithm."""
    L = _tri_from_vech(v, d)
    idx = np.arange(d)
    L[:, idx, idx] = np.exp(L[:, idx, idx])
    return L


def _chol_vech(L: np.ndarray) -> np.ndarray:
    """Inverse of :func:`_chol_from_vech`: (K, d, d) with positive diagonal -> (K, n)."""
    d = L.shape[-1]
    idx = np.arange(d)
    diag = L[..., idx, idx]
    if np.any(~(diag > 0)):
        raise ValueError("Cholesky factors B and C must have a positive diagonal")
    M = np.array(L, dtype=float, copy=True)
    M[..., idx, idx] = np.log(diag)
    return _vech(M)


def _chol_grad(G: np.ndarray, L: np.ndarray) -> np.ndarray:
    """Gradient (K, d, d) wrt L -> wrt the stored entries (log-diagonal chain dL_ii = L_ii)."""
    G = np.array(G, dtype=float, copy=True)
    idx = np.arange(L.shape[-1])
    G[..., idx, idx] *= L[..., idx, idx]
    return _vech(G)


def stable_matrix(R, S, margin: float) -> np.ndarray:
    """``A = -(R R^T + margin/2 I) + (S - S^T)``: eig(A + A^T) <= -margin for any R, S.

    Parameters
    ----------
    R : array of shape (K, d, d), lower triangular
    S : array of shape (K, d, d), strictly lower triangular
    margin : float >= 0

    Returns
    -------
    A : array of shape (K, d, d)
    """
    R = np.asarray(R, dtype=float)
    S = np.asarray(S, dtype=float)
    d = R.shape[-1]
    return -(R @ np.swapaxes(R, -1, -2) + 0.5 * margin * np.eye(d)) + (S - np.swapaxes(S, -1, -2))


def model_stability_margin(A) -> float:
    """max_k max eig(A_k + A_k^T): negative means (4.6b) holds for every Gaussian.

    Parameters
    ----------
    A : array of shape (K, d, d)
    """
    A = np.asarray(A, dtype=float)
    return float(np.max(np.linalg.eigvalsh(A + np.swapaxes(A, 1, 2))))


@dataclass(frozen=True)
class Unpacked:
    """The GMM described by a decision vector (attractor at the origin).

    Attributes
    ----------
    log_priors, priors : (K,), priors = softmax(log_priors)
    m : (K, d) position means relative to the attractor
    B, R, S, C : (K, d, d) the factors of the parameterisation
    A : (K, d, d) stable regression matrices
    sigma_xx : (K, d, d) = B B^T
    lam : (K, d, d) = C C^T, covariance of xi_dot given xi
    means : (K, 2d) joint means (m_k, A_k m_k)
    sigma : (K, 2d, 2d) joint covariances
    """

    log_priors: np.ndarray
    priors: np.ndarray
    m: np.ndarray
    B: np.ndarray
    R: np.ndarray
    S: np.ndarray
    C: np.ndarray
    A: np.ndarray
    sigma_xx: np.ndarray
    lam: np.ndarray
    means: np.ndarray
    sigma: np.ndarray


def _split(theta, n_components: int, dim: int, margin: float):
    """Validated theta -> (log_priors, m, B, R, S, C), the factors without their products."""
    theta = np.asarray(theta, dtype=float)
    k, d = int(n_components), int(dim)
    p = block_size(d)
    if theta.shape != (k * p,):
        raise ValueError(f"theta must have shape ({k * p},) for K={k}, d={d}; got {theta.shape}")
    if not np.all(np.isfinite(theta)):
        raise ValueError("theta contains NaN or infinite values")
    if not margin >= 0:
        raise ValueError(f"margin must be >= 0, got {margin}")
    blocks = theta.reshape(k, p)
    o = _offsets(d)
    log_priors = blocks[:, 0].copy()
    m = blocks[:, o["m"]].copy()
    B = _chol_from_vech(blocks[:, o["B"]], d)
    R = _tri_from_vech(blocks[:, o["R"]], d)
    S = _tri_from_vech(blocks[:, o["S"]], d, strict=True)
    C = _chol_from_vech(blocks[:, o["C"]], d)
    return log_priors, m, B, R, S, C


def unpack_parameters(theta, n_components: int, dim: int, margin: float) -> Unpacked:
    """Decision vector -> GMM: softmax priors, Sigma_xx = B B^T, stable A, Lambda = C C^T.

    Parameters
    ----------
    theta : array of shape (K * block_size(d),)
    n_components : int
        K.
    dim : int
        d, the position dimension.
    margin : float
        Stability margin built into A (eig(A + A^T) <= -margin).

    Returns
    -------
    Unpacked
    """
    log_priors, m, B, R, S, C = _split(theta, n_components, dim, margin)
    w = np.exp(log_priors - log_priors.max())
    priors = w / w.sum()
    A = stable_matrix(R, S, margin)
    sxx = B @ np.swapaxes(B, 1, 2)
    lam = C @ np.swapaxes(C, 1, 2)
    syx = A @ sxx
    syy = syx @ np.swapaxes(A, 1, 2) + lam
    sigma = np.block([[sxx, np.swapaxes(syx, 1, 2)], [syx, syy]])
    sigma = 0.5 * (sigma + np.swapaxes(sigma, 1, 2))
    means = np.concatenate([m, np.einsum("kij,kj->ki", A, m)], axis=1)
    return Unpacked(log_priors, priors, m, B, R, S, C, A, sxx, lam, means, sigma)


def pack_parameters(priors, m, B, R, S, C) -> np.ndarray:
    """Factors -> decision vector, the inverse of :func:`unpack_parameters`.

    Parameters
    ----------
    priors : array of shape (K,), positive
    m : array of shape (K, d), position means relative to the attractor
    B, R, C : arrays of shape (K, d, d), lower triangular
    S : array of shape (K, d, d), strictly lower triangular

    Returns
    -------
    theta : array of shape (K * block_size(d),)
    """
    priors = np.asarray(priors, dtype=float)
    m = np.asarray(m, dtype=float)
    if priors.ndim != 1 or np.any(~np.isfinite(priors)) or np.any(priors <= 0):
        raise ValueError("priors must be a 1-D array of positive finite numbers")
    k = len(priors)
    if m.ndim != 2 or m.shape[0] != k:
        raise ValueError(f"m must have shape ({k}, d); got {m.shape}")
    d = m.shape[1]
    mats = {}
    for name, M, strict in (("B", B, False), ("R", R, False), ("S", S, True), ("C", C, False)):
        M = np.asarray(M, dtype=float)
        if M.shape != (k, d, d):
            raise ValueError(f"{name} must have shape ({k}, {d}, {d}); got {M.shape}")
        if not np.allclose(M, np.tril(M, -1 if strict else 0)):
            kind = "strictly lower" if strict else "lower"
            raise ValueError(f"{name} must be {kind} triangular")
        mats[name] = _chol_vech(M) if name in "BC" else _vech(M, strict)
    blocks = np.concatenate(
        [np.log(priors)[:, None], m, mats["B"], mats["R"], mats["S"], mats["C"]], axis=1
    )
    if not np.all(np.isfinite(blocks)):
        raise ValueError("parameters contain NaN or infinite values")
    return blocks.ravel()


def pack_gradient(g_p, g_m, g_B, g_A, g_C, R, B, C) -> np.ndarray:
    """Gradients wrt the factors -> gradient wrt theta, by the chain rule of the layout.

    ``<G, dA>`` with ``dA = -(dR R^T + R dR^T) + dS - dS^T`` (:func:`stable_matrix`)
    gives dR: ``-(G + G^T) R`` and dS: ``G - G^T``; the log-stored diagonals
    of B and C add the factor ``L_ii``.

    Parameters
    ----------
    g_p : array of shape (K,), wrt the log-priors
    g_m : array of shape (K, d)
    g_B, g_A, g_C : arrays of shape (K, d, d), wrt B, A and C
    R, B, C : arrays of shape (K, d, d), the factors at the point

    Returns
    -------
    grad : array of shape (K * block_size(d),)
    """
    g_R = -(g_A + np.swapaxes(g_A, 1, 2)) @ R
    g_S = g_A - np.swapaxes(g_A, 1, 2)
    blocks = np.concatenate(
        [g_p[:, None], g_m, _chol_grad(g_B, B), _vech(g_R), _vech(g_S, strict=True),
         _chol_grad(g_C, C)],
        axis=1,
    )
    return blocks.ravel()
