"""Training SEDS: the program (4.17) solved with Drake's MathematicalProgram.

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
eigenvalues of ``B_k B_k^T`` remain, each bound to its own B_k, with the
gradient (4.37).

The objectives are written batched over the K Gaussians as (K, N, d) arrays
and batched matrix products (no Python loop over components).
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from seds_drake.gmm import GaussianMixtureParams, fit_initial_gmm, validate_xy

OBJECTIVES = ("likelihood", "mse")
SOLVERS = ("ipopt", "snopt", "nlopt")
#: Solver used when none is named (chosen by ``seds-drake bench training``).
DEFAULT_SOLVER = "ipopt"

#: Default stability margin: every eigenvalue of A_k + A_k^T <= -margin [1/s].
DEFAULT_MARGIN = 1e-3
# Eigenvalue bounds are solved slightly tighter than required so that a
# solver result within its own feasibility tolerance still passes the check.
_TIGHTEN = 1e-6
_LOG_2PI = math.log(2.0 * math.pi)
# A restart warns when its training velocity MSE exceeds this factor times the
# feasible start's.  The start's A_k are least-squares fits, so a likelihood
# solve routinely ends a few per cent above it (K = 10 on a tenth of the
# synthetic set: 0.00387 -> 0.00398 m^2/s^2); a blow-up is a factor of 100.
_MSE_GUARD = 1.25


# --------------------------------------------------------------------------
# Parameter packing
# --------------------------------------------------------------------------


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


def _tri_from_vech(v: np.ndarray, d: int, strict: bool = False) -> np.ndarray:
    """(K, n) row-major (strict) lower triangles -> (K, d, d) matrices."""
    out = np.zeros((v.shape[0], d, d))
    rows, cols = np.tril_indices(d, -1 if strict else 0)
    out[:, rows, cols] = v
    return out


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


def _vech(M: np.ndarray, strict: bool = False) -> np.ndarray:
    """(K, d, d) -> (K, n) row-major (strict) lower triangles."""
    d = M.shape[-1]
    rows, cols = np.tril_indices(d, -1 if strict else 0)
    return M[..., rows, cols]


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


# --------------------------------------------------------------------------
# Objectives with analytic gradients
# --------------------------------------------------------------------------


def _check_data(xi, xi_dot):
    xi = np.asarray(xi, dtype=float)
    xi_dot = np.asarray(xi_dot, dtype=float)
    if xi.ndim != 2 or xi.shape != xi_dot.shape:
        raise ValueError(f"xi and xi_dot must both be (N, d); got {xi.shape} and {xi_dot.shape}")
    return xi, xi_dot


def _grad_from_factors(n_comp, d, g_p, g_m, g_B, g_A, g_C, R, B, C) -> np.ndarray:
    """Assemble the theta gradient; dA/dR and dA/dS by the chain rule of :func:`stable_matrix`.

    <G, dA> with dA = -(dR R^T + R dR^T) + dS - dS^T gives
    dR: -(G + G^T) R and dS: G - G^T.
    """
    g_R = -(g_A + np.swapaxes(g_A, 1, 2)) @ R
    g_S = g_A - np.swapaxes(g_A, 1, 2)
    blocks = np.concatenate(
        [g_p[:, None], g_m, _chol_grad(g_B, B), _vech(g_R), _vech(g_S, strict=True),
         _chol_grad(g_C, C)],
        axis=1,
    )
    return blocks.ravel()


def _outer_flat(z: np.ndarray) -> np.ndarray:
    """Row-wise outer products z_n z_n^T flattened: (N, D) -> (N, D*D)."""
    return (z[:, :, None] * z[:, None, :]).reshape(len(z), -1)


def _inv_tri(L: np.ndarray):
    """Inverse (K, d, d) of lower-triangular factors and log|det L| (K,)."""
    diag = np.diagonal(L, axis1=1, axis2=2)
    return np.linalg.inv(L), np.sum(np.log(np.abs(diag)), axis=1)


def _log_priors(log_priors: np.ndarray) -> np.ndarray:
    top = log_priors.max()
    return log_priors - (top + np.log(np.sum(np.exp(log_priors - top))))


def _softmax_rows(a: np.ndarray):
    """Row-wise softmax and log-sum-exp of a (N, K) array."""
    amax = a.max(axis=1, keepdims=True)
    # Clipping keeps exp out of the denormal range (slow, and below 1e-130 anyway).
    s = np.exp(np.maximum(a - amax, -300.0))
    tot = s.sum(axis=1, keepdims=True)
    s /= tot
    return s, (amax + np.log(tot)).ravel()


def _sandwich(M: np.ndarray) -> np.ndarray:
    """Symmetric part of a batch (K, D, D)."""
    return 0.5 * (M + np.swapaxes(M, 1, 2))


class _Data:
    """Training data with the products every evaluation reuses (attractor at the origin).

    Each Gaussian's log-density term is a quadratic in z = (xi, xi_dot),
    ``-1/2 z^T Q_k z + z^T q_k + c_k``, so evaluating all of them is one
    (N, D^2) x (D^2, K) product with the row-wise outer products of z, and the
    weighted scatters of the gradient are the transposed product: the work
    is three dense matrix products over the data for any K.
    """

    def __init__(self, xi, xi_dot):
        xi, xi_dot = _check_data(xi, xi_dot)
        self.xi, self.xi_dot = xi, xi_dot
        self.n, self.d = xi.shape
        self.z = np.hstack([xi, xi_dot])
        self.zz = _outer_flat(self.z)
        self.xx = _outer_flat(xi)


def _position_logits(data: _Data, m, B, with_velocity_block: np.ndarray | None = None):
    """(N, K) log N(xi | m_k, B_k B_k^T), or with an added velocity quadratic block.

    ``with_velocity_block`` (K, 2d, 2d) adds -1/2 z^T Q z with z = (xi, xi_dot).
    Returns logits and the precisions P = (B B^T)^-1 (K, d, d).
    """
    k, d = m.shape
    Binv, logdet = _inv_tri(B)
    P = np.swapaxes(Binv, 1, 2) @ Binv
    pm = np.einsum("kij,kj->ki", P, m)
    const = -0.5 * np.sum(pm * m, axis=1) - logdet - 0.5 * d * _LOG_2PI
    if with_velocity_block is None:
        quad = data.xx @ P.reshape(k, -1).T
    else:
        Q = with_velocity_block.copy()
        Q[:, :d, :d] += P
        quad = data.zz @ Q.reshape(k, -1).T
    return const - 0.5 * quad + data.xi @ pm.T, P


def _position_grads(G: np.ndarray, gx: np.ndarray, G0: np.ndarray, m, B, P):
    """Gradients wrt m and B of sum_n w_nk log N(xi_n | m_k, B_k B_k^T) from weighted sums.

    ``G = sum_n w xi xi^T`` (K, d, d), ``gx = sum_n w xi`` (K, d), ``G0 = sum_n w`` (K,).
    With the weighted scatter ``E = G - gx m^T - m gx^T + G0 m m^T``:
    d/dm = P (gx - G0 m) and d/dB = P E P B - G0 diag(1/B_ii) (through (4.36)).
    """
    mm = np.einsum("ki,kj->kij", m, m)
    gm_ = np.einsum("ki,kj->kij", gx, m)
    E = G - gm_ - np.swapaxes(gm_, 1, 2) + G0[:, None, None] * mm
    g_m = np.einsum("kij,kj->ki", P, gx - G0[:, None] * m)
    g_B = P @ E @ P @ B
    idx = np.arange(m.shape[1])
    g_B[:, idx, idx] -= G0[:, None] / B[:, idx, idx]
    return g_m, g_B


def likelihood_objective(
    theta, xi, xi_dot, n_components: int, margin: float = DEFAULT_MARGIN, *,
    _data: _Data | None = None,
) -> tuple[float, np.ndarray]:
    """Negative mean log-likelihood (4.17a) and its analytic gradient wrt theta.

    ``J = -1/N sum_n log sum_k pi_k N(xi_n | m_k, B_k B_k^T) N(xi_dot_n | A_k xi_n, C_k C_k^T)``,
    which equals (4.17a) for the joint GMM with ``mu_dx^k = A_k m_k``.  With
    responsibilities r_nk and weights w = -r/N, the weighted scatters
    ``G = sum_n w z z^T`` give every gradient in closed form: for the position
    part see :func:`_position_grads`; for the velocity part, with
    ``Lambda^-1 = (C C^T)^-1`` and ``E = G_vv - A G_xv - G_vx A^T + A G_xx A^T``,
    d/dA = Lambda^-1 (G_vx - A G_xx) and d/dC = Lambda^-1 E Lambda^-1 C - G0 diag(1/C_ii).

    Parameters
    ----------
    theta : array of shape (K * block_size(d),)
    xi, xi_dot : arrays of shape (N, d), positions relative to the attractor and velocities
    n_components : int
    margin : float
        Stability margin of the parameterisation.

    Returns
    -------
    value : float
    grad : array of shape (K * block_size(d),)
    """
    data = _Data(xi, xi_dot) if _data is None else _data
    n, d = data.n, data.d
    log_priors, m, B, R, S, C = _split(theta, n_components, d, margin)
    k = len(m)
    lp = _log_priors(log_priors)
    A = stable_matrix(R, S, margin)
    Cinv, logdet_c = _inv_tri(C)
    Li = np.swapaxes(Cinv, 1, 2) @ Cinv  # Lambda^-1
    LiA = Li @ A
    Qv = np.block([[np.swapaxes(A, 1, 2) @ LiA, -np.swapaxes(LiA, 1, 2)], [-LiA, Li]])
    logits, P = _position_logits(data, m, B, Qv)
    logits += lp - logdet_c - 0.5 * d * _LOG_2PI
    r, lse = _softmax_rows(logits)
    value = -float(np.mean(lse))
    w = r * (-1.0 / n)  # dJ / d(log-density term), (N, K)
    G = (w.T @ data.zz).reshape(k, 2 * d, 2 * d)
    gx = w.T @ data.xi
    G0 = w.sum(axis=0)
    g_p = G0 + np.exp(lp)  # the weights sum to -1
    g_m, g_B = _position_grads(G[:, :d, :d], gx, G0, m, B, P)
    Gxx, Gvx, Gvv = G[:, :d, :d], G[:, d:, :d], G[:, d:, d:]
    AGxx = A @ Gxx
    AGxv = A @ np.swapaxes(Gvx, 1, 2)
    E = Gvv - AGxv - np.swapaxes(AGxv, 1, 2) + AGxx @ np.swapaxes(A, 1, 2)
    g_A = Li @ (Gvx - AGxx)
    g_C = Li @ E @ Li @ C
    idx = np.arange(d)
    g_C[:, idx, idx] -= G0[:, None] / C[:, idx, idx]
    return value, _grad_from_factors(k, d, g_p, g_m, g_B, g_A, g_C, R, B, C)


def mse_objective(
    theta, xi, xi_dot, n_components: int, margin: float = DEFAULT_MARGIN, *,
    _data: _Data | None = None,
) -> tuple[float, np.ndarray]:
    """Mean squared velocity error of the SEDS (4.4) and its analytic gradient wrt theta.

    ``J = 1/N sum_n ||f(xi_n) - xi_dot_n||^2`` with ``f(xi) = sum_k h_k(xi) A_k xi``
    (4.4)-(4.5), ``h_k`` the position-GMM weights.  Lambda_k does not enter
    f, so the gradient wrt C_k is zero.

    Parameters and returns as :func:`likelihood_objective`.
    """
    data = _Data(xi, xi_dot) if _data is None else _data
    n, d = data.n, data.d
    log_priors, m, B, R, S, C = _split(theta, n_components, d, margin)
    k = len(m)
    lp = _log_priors(log_priors)
    A = stable_matrix(R, S, margin)
    logits, P = _position_logits(data, m, B)
    h, _ = _softmax_rows(logits + lp)  # (N, K)
    axi = (data.xi @ A.reshape(k * d, d).T).reshape(n, k, d)  # A_k xi_n
    f = np.einsum("nk,nkd->nd", h, axi)
    res = f - data.xi_dot
    value = float(np.mean(np.sum(res * res, axis=1)))
    gf = res * (2.0 / n)  # dJ/df_n
    gfx = (gf[:, :, None] * data.xi[:, None, :]).reshape(n, d * d)  # gf_n xi_n^T
    g_A = (h.T @ gfx).reshape(k, d, d)
    c = gfx @ A.reshape(k, d * d).T  # gf_n^T A_k xi_n, (N, K)
    om = h * (c - np.sum(h * c, axis=1, keepdims=True))  # dJ / d(logit)
    G = (om.T @ data.xx).reshape(k, d, d)
    gx = om.T @ data.xi
    G0 = om.sum(axis=0)
    g_p = G0 - np.exp(lp) * G0.sum()
    g_m, g_B = _position_grads(G, gx, G0, m, B, P)
    return value, _grad_from_factors(k, d, g_p, g_m, g_B, g_A, np.zeros_like(C), R, B, C)


# --------------------------------------------------------------------------
# Per-Gaussian constraint with analytic gradient
# --------------------------------------------------------------------------


def _dim_from_vech(n: int) -> int:
    d = int(round((math.sqrt(8 * n + 1) - 1) / 2))
    if d * (d + 1) // 2 != n:
        raise ValueError(f"{n} is not the length of a lower triangle")
    return d


def eigenvalue_bound_constraint(vech_b) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues of Sigma_xx = B B^T for one Gaussian and their Jacobian, (4.33)-(4.37).

    The constraints are ``alpha <= lambda_i <= beta``; the gradient is (4.37),
    ``d lambda_i / d B_mn = v_i^T (J_mn B^T + B J_mn^T) v_i = 2 (v_i v_i^T B)_mn``,
    times ``B_mm`` for the log-stored diagonal entries.

    Parameters
    ----------
    vech_b : array of shape (d(d+1)/2,)
        Row-major lower triangle of B = chol(Sigma_xx), its diagonal stored
        as logarithms (as in the decision vector).

    Returns
    -------
    values : array of shape (d,), ascending eigenvalues
    jacobian : array of shape (d, d(d+1)/2)
    """
    vech_b = np.asarray(vech_b, dtype=float)
    if vech_b.ndim != 1 or not np.all(np.isfinite(vech_b)):
        raise ValueError("vech_b must be a finite 1-D array")
    return _eig_bound_values(vech_b, _dim_from_vech(vech_b.size))


def _eig_bound_values(vech_b: np.ndarray, d: int) -> tuple[np.ndarray, np.ndarray]:
    # Called once per Gaussian per solver iteration: tiny arrays, so the
    # numpy call overhead, not the arithmetic, is what costs.
    rows, cols = np.tril_indices(d)
    diag = rows == cols
    B = np.zeros((d, d))
    B[rows, cols] = np.where(diag, np.exp(vech_b), vech_b)
    lam, V = np.linalg.eigh(B @ B.T)
    # d lambda_i / d B = 2 v_i v_i^T B, read at the stored entries
    VB = V.T @ B  # row i: v_i^T B
    jac = 2.0 * V.T[:, rows] * VB[:, cols]
    jac[:, diag] *= B[rows[diag], cols[diag]]
    return lam, jac


def model_stability_margin(A) -> float:
    """max_k max eig(A_k + A_k^T): negative means (4.6b) holds for every Gaussian.

    Parameters
    ----------
    A : array of shape (K, d, d)
    """
    A = np.asarray(A, dtype=float)
    return float(np.max(np.linalg.eigvalsh(A + np.swapaxes(A, 1, 2))))


# --------------------------------------------------------------------------
# Feasible initial point (4.1.2)
# --------------------------------------------------------------------------


def make_feasible(
    gmm: GaussianMixtureParams,
    attractor,
    *,
    margin: float = DEFAULT_MARGIN,
    eigenvalue_bounds: tuple[float, float] | None = None,
    min_eigenvalue: float = 1e-10,
    x=None,
    x_dot=None,
    regression: str = "local",
) -> GaussianMixtureParams:
    """Turn an EM mixture into a point that satisfies every constraint of (4.17).

    Thesis 4.1.2 makes the EM result feasible by forcing a stable A_k; here,
    for every Gaussian:

    1. eigenvalues of Sigma_xx are clipped into [alpha, beta] (or floored at
       ``min_eigenvalue`` relative to the largest when there are no bounds);
    2. A_k = Sigma_dx,x Sigma_xx^-1 is replaced by the nearest matrix (in
       Frobenius norm) whose symmetric part has every eigenvalue <= -margin:
       its skew part is kept and the symmetric part's eigenvalues are clipped;
    3. Sigma_dx,x = A_k Sigma_xx and Sigma_dx,dx = A_k Sigma_xx A_k^T + Lambda_k,
       with Lambda_k the EM conditional covariance of x_dot given x (floored
       to positive definite), so the joint covariance is positive definite
       and the regression noise of EM is kept;
    4. mu_dx = A_k (mu_x - x*), i.e. b_k = -A_k x* (4.17b a).

    With the data ``x, x_dot`` given, step 2 is replaced by a re-fit: EM's
    A_k is fitted together with a free offset b_k, and on reaching data
    nearly every EM A_k is unstable (the offsets carry the motion), so its
    projection predicts nonsense (on the synthetic set at K = 10 the
    projected start has velocity MSE 1.35 m^2/s^2 against 0.004 after the
    re-fit).  Instead the A_k are the stable matrices that best explain
    the data, by :func:`fit_stable_regressions` with the position weights
    h_k(x) of the clipped mixture (``regression="local"``: each Gaussian's
    own weighted regression; ``"joint"``: the velocity MSE of the whole
    GMR prediction (4.4)-(4.5); ``"project"``: the projection above).
    Lambda_k is then re-estimated for the new A_k: the h_k-weighted
    covariance of the residuals ``x_dot - A_k (x - x*)`` (the M-step for
    Lambda_k with A_k fixed).

    Parameters
    ----------
    gmm : GaussianMixtureParams with means (K, 2d) and covariances (K, 2d, 2d)
    attractor : array of shape (d,)
    margin : float > 0
        Required stability margin; the point gets eig(A_k + A_k^T) <= -4 margin,
        strictly inside the set the parameterisation reaches.
    eigenvalue_bounds : (alpha, beta) or None
    x, x_dot : arrays of shape (N, d) or None
        The data the mixture was fitted to.
    regression : {"local", "joint", "project"}
        How A_k is made stable when the data are given (see above).

    Returns
    -------
    GaussianMixtureParams, feasible.
    """
    if regression not in ("local", "joint", "project"):
        raise ValueError(f"unknown regression {regression!r}; choose local, joint or project")
    means = np.asarray(gmm.means, dtype=float)
    cov = np.asarray(gmm.covariances, dtype=float)
    k, big = means.shape
    d = big // 2
    x_star = np.asarray(attractor, dtype=float).reshape(d)
    resp = None
    xs = vs = None
    if x is not None:
        xs, vs = validate_xy(x, x_dot)
        if xs.shape[1] != d:
            raise ValueError(f"x must have {d} columns, got {xs.shape[1]}")
        xs = xs - x_star
        zc = np.hstack([xs, vs])
        logn = np.stack(
            [_joint_logpdf(zc, np.concatenate([means[i, :d] - x_star, means[i, d:]]), cov[i])
             for i in range(k)], axis=1)
        resp, _ = _softmax_rows(np.log(np.maximum(gmm.priors, 1e-300)) + logn)
    new_cov = np.empty_like(cov)
    new_means = np.empty_like(means)
    sxx_all = np.empty((k, d, d))
    A_all = np.empty((k, d, d))
    for i in range(k):
        sxx = 0.5 * (cov[i, :d, :d] + cov[i, :d, :d].T)
        lam, V = np.linalg.eigh(sxx)
        if eigenvalue_bounds is None:
            lo, hi = max(min_eigenvalue * max(lam.max(), 1e-300), 1e-300), np.inf
        else:
            alpha, beta = eigenvalue_bounds
            # Strictly inside the bounds so the start is an interior point.
            span = beta - alpha
            lo, hi = alpha + 1e-3 * span, beta - 1e-3 * span
        lam = np.clip(lam, lo, hi)
        sxx_new = (V * lam) @ V.T
        sxx_all[i] = 0.5 * (sxx_new + sxx_new.T)
        A_all[i] = project_stable(cov[i, d:, :d] @ np.linalg.inv(sxx), -2.0 * margin)
    h = None
    if xs is not None:
        # Position weights h_k(x) of the clipped mixture: what the GMR (4.4) uses.
        logits, _ = _position_logits(
            _Data(xs, vs), means[:, :d] - x_star, np.linalg.cholesky(sxx_all))
        h, _ = _softmax_rows(logits + np.log(np.maximum(gmm.priors, 1e-300)))
        if regression != "project":
            A_all = fit_stable_regressions(
                xs, vs, h, -2.0 * margin, joint=regression == "joint", reference=A_all)
    for i in range(k):
        sxx_new, A_new = sxx_all[i], A_all[i]
        sxx = 0.5 * (cov[i, :d, :d] + cov[i, :d, :d].T)
        cond = cov[i, d:, d:] - cov[i, d:, :d] @ np.linalg.solve(sxx, cov[i, :d, d:])
        w = None
        if h is not None:
            w = resp[:, i] if regression == "project" else h[:, i]
        if w is not None and w.sum() > 0:
            e = vs - xs @ A_new.T
            cond = (e * w[:, None]).T @ e / w.sum()
        cond = 0.5 * (cond + cond.T)
        lc, Vc = np.linalg.eigh(cond)
        floor = max(1e-8 * max(lc.max(), 0.0), 1e-12 * max(np.abs(cov[i, d:, d:]).max(), 1e-300))
        cond = (Vc * np.maximum(lc, floor)) @ Vc.T
        syx = A_new @ sxx_new
        syy = A_new @ sxx_new @ A_new.T + cond
        c = np.block([[sxx_new, syx.T], [syx, syy]])
        new_cov[i] = 0.5 * (c + c.T)
        new_means[i, :d] = means[i, :d]
        new_means[i, d:] = A_new @ (means[i, :d] - x_star)
    priors = np.asarray(gmm.priors, dtype=float)
    priors = np.maximum(priors, 1e-12)
    return GaussianMixtureParams(priors=priors / priors.sum(), means=new_means, covariances=new_cov)


def project_stable(A, sym_max: float) -> np.ndarray:
    """Nearest matrix (Frobenius) to A whose symmetric part has every eigenvalue <= sym_max.

    The skew part is kept and the symmetric part's eigenvalues are clipped;
    with ``sym_max = -margin / 2`` the result satisfies (4.6b) with margin.

    Parameters
    ----------
    A : array of shape (..., d, d)
    sym_max : float

    Returns
    -------
    array of shape (..., d, d)
    """
    A = np.asarray(A, dtype=float)
    if A.ndim < 2 or A.shape[-1] != A.shape[-2] or not np.all(np.isfinite(A)):
        raise ValueError(f"A must be finite square matrices (..., d, d); got shape {A.shape}")
    At = np.swapaxes(A, -1, -2)
    ls, Vs = np.linalg.eigh(0.5 * (A + At))
    return 0.5 * (A - At) + (Vs * np.minimum(ls, sym_max)[..., None, :]) @ np.swapaxes(Vs, -1, -2)


def fit_stable_regressions(
    xi, xi_dot, weights, sym_max: float, *, joint: bool = False, reference=None,
    ridge: float = 1e-3, max_iterations: int = 3000, tol: float = 1e-10,
) -> np.ndarray:
    """Stable A_k that best explain the velocities: a small convex program solved by FISTA.

    ``local`` (``joint=False``): for every Gaussian independently,
    ``min_A 1/N sum_n w_nk ||xi_dot_n - A xi_n||^2``; ``joint``: the
    velocity MSE of the mixture prediction ``f(xi) = sum_k w_nk A_k xi``
    (4.4)-(4.5) with the weights fixed.  Both subject to
    ``eig((A_k + A_k^T)/2) <= sym_max`` (4.6b), a convex set with the
    closed-form projection :func:`project_stable`, plus a small ridge
    ``ridge * mean(diag(Gram)) ||A_k - reference_k||^2`` so that Gaussians
    with almost no weight keep a defined answer.  Accelerated projected
    gradient with a per-Gaussian step (local) or one global step (joint).

    Parameters
    ----------
    xi, xi_dot : arrays of shape (N, d), attractor at the origin
    weights : array of shape (N, K), nonnegative
    sym_max : float
        Upper bound on the eigenvalues of the symmetric part of every A_k.
    joint : bool
    reference : array of shape (K, d, d) or None
        Ridge target and start (the projection of zero when None).
    ridge : float >= 0
    max_iterations : int
    tol : float
        Stop when the relative change of the iterate falls below it.

    Returns
    -------
    A : array of shape (K, d, d), every one with eig((A + A^T)/2) <= sym_max.
    """
    xi, xi_dot = _check_data(xi, xi_dot)
    w = np.asarray(weights, dtype=float)
    n, d = xi.shape
    if w.ndim != 2 or w.shape[0] != n or not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ValueError(f"weights must be a finite nonnegative ({n}, K) array; got {w.shape}")
    k = w.shape[1]
    if reference is None:
        reference = project_stable(np.zeros((k, d, d)), sym_max)
    ref = np.asarray(reference, dtype=float)
    if ref.shape != (k, d, d):
        raise ValueError(f"reference must have shape ({k}, {d}, {d}); got {ref.shape}")
    if not ridge >= 0:
        raise ValueError(f"ridge must be >= 0, got {ridge}")
    # Unknown: A_k^T stacked, (K, d, d); the prediction for point n is sum_k w_nk A_k xi_n.
    if joint:
        phi = (w[:, :, None] * xi[:, None, :]).reshape(n, k * d)
        gram = phi.T @ phi / n  # (Kd, Kd)
        cross = (phi.T @ xi_dot / n).reshape(k, d, d)
        lam = ridge * float(np.mean(np.diag(gram))) + 1e-15
        step = np.full(k, 1.0 / (np.linalg.eigvalsh(gram).max() + lam))
    else:
        gram_k = np.einsum("nk,ni,nj->kij", w, xi, xi) / n  # (K, d, d)
        cross = np.einsum("nk,ni,nj->kij", w, xi, xi_dot) / n
        lam = ridge * np.mean(np.trace(gram_k, axis1=1, axis2=2)) / d + 1e-15
        step = 1.0 / (np.linalg.eigvalsh(gram_k).max(axis=1) + lam)
    ref_t = np.swapaxes(ref, 1, 2)

    def grad(Wt):
        if joint:
            g = (gram @ Wt.reshape(k * d, d)).reshape(k, d, d)
        else:
            g = gram_k @ Wt
        return g - cross + lam * (Wt - ref_t)

    W = np.swapaxes(project_stable(ref, sym_max), 1, 2)
    Y, t = W.copy(), 1.0
    for _ in range(int(max_iterations)):
        # The constraint set is invariant under transposition, so the
        # projection acts on A_k^T directly.
        W_new = project_stable(Y - step[:, None, None] * grad(Y), sym_max)
        t_new = 0.5 * (1.0 + math.sqrt(1.0 + 4.0 * t * t))
        Y = W_new + ((t - 1.0) / t_new) * (W_new - W)
        change = np.linalg.norm(W_new - W) / max(np.linalg.norm(W_new), 1e-300)
        W, t = W_new, t_new
        if change < tol:
            break
    return np.swapaxes(W, 1, 2)


def _joint_logpdf(z: np.ndarray, mu: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """log N(z_n | mu, sigma) for rows z (N, D)."""
    L = np.linalg.cholesky(sigma)
    y = np.linalg.solve(L, (z - mu).T)
    return -0.5 * np.sum(y * y, axis=0) - np.sum(np.log(np.diag(L))) - 0.5 * len(mu) * _LOG_2PI


def initial_theta(gmm: GaussianMixtureParams, attractor, margin: float) -> np.ndarray:
    """Decision vector of a feasible joint GMM (e.g. from :func:`make_feasible`).

    B = chol(Sigma_xx), A = Sigma_dx,x Sigma_xx^-1 split into
    R = chol(-(A + A^T)/2 - margin/2 I) and S = strict lower triangle of the
    skew part (A - A^T)/2, C = chol(Sigma_dxdx - A Sigma_xx A^T).

    Parameters
    ----------
    gmm : GaussianMixtureParams with means (K, 2d), covariances (K, 2d, 2d)
    attractor : array of shape (d,)
    margin : float
        Stability margin of the parameterisation; every eig(A + A^T) of the
        mixture must be < -margin.

    Returns
    -------
    theta : array of shape (K * block_size(d),)
    """
    cov = np.asarray(gmm.covariances, dtype=float)
    d = cov.shape[-1] // 2
    x_star = np.asarray(attractor, dtype=float).reshape(d)
    sxx = cov[:, :d, :d]
    A = np.swapaxes(np.linalg.solve(sxx, cov[:, :d, d:]), 1, 2)
    sym = 0.5 * (A + np.swapaxes(A, 1, 2))
    rr = -sym - 0.5 * margin * np.eye(d)
    if np.linalg.eigvalsh(rr).min() <= 0:
        raise ValueError("the mixture's A_k do not satisfy eig(A + A^T) < -margin")
    R = np.linalg.cholesky(rr)
    S = np.tril(0.5 * (A - np.swapaxes(A, 1, 2)), -1)
    lam = cov[:, d:, d:] - A @ sxx @ np.swapaxes(A, 1, 2)
    C = np.linalg.cholesky(0.5 * (lam + np.swapaxes(lam, 1, 2)))
    B = np.linalg.cholesky(sxx)
    return pack_parameters(gmm.priors, gmm.means[:, :d] - x_star, B, R, S, C)


# --------------------------------------------------------------------------
# The program
# --------------------------------------------------------------------------


@dataclass
class TrainingResult:
    """A trained SEDS mixture in data coordinates.

    Attributes
    ----------
    priors : (K,)
    means : (K, 2d) joint means; velocity means equal A_k (mu_x^k - x*)
    covariances : (K, 2d, 2d)
    attractor : (d,)
    info : dict
        ``restarts`` (list of per-restart dicts: seed, objective,
        initial_objective, mse and initial_mse (training-data velocity MSE
        (4.44) of the result and of the feasible start, data units), status,
        success, iterations, evaluations, time_s, constraint_violation,
        stability_margin, fallback), ``best_restart``, ``objective``, ``mse``,
        ``initial_mse`` (of the best restart), ``stability_margin``,
        ``time_s``, ``solver``.
    """

    priors: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    attractor: np.ndarray
    info: dict = field(default_factory=dict)


def _validate(x, x_dot, n_components, objective, eigenvalue_bounds, solver, n_restarts,
              max_iterations, tol, attractor, margin):
    x, x_dot = validate_xy(x, x_dot)
    n, d = x.shape
    if isinstance(n_components, bool) or not isinstance(n_components, (int, np.integer)):
        raise ValueError(f"n_components must be an integer, got {n_components!r}")
    if n_components < 1:
        raise ValueError(f"n_components must be >= 1, got {n_components}")
    if n_components > n:
        raise ValueError(f"n_components={n_components} exceeds the number of points ({n})")
    if objective not in OBJECTIVES:
        raise ValueError(f"unknown objective {objective!r}; choose one of {OBJECTIVES}")
    if solver not in SOLVERS:
        raise ValueError(f"unknown solver {solver!r}; choose one of {SOLVERS}")
    if eigenvalue_bounds is not None:
        try:
            alpha, beta = (float(v) for v in eigenvalue_bounds)
        except (TypeError, ValueError) as err:
            raise ValueError("eigenvalue_bounds must be None or a pair (alpha, beta)") from err
        if not (np.isfinite(alpha) and np.isfinite(beta)):
            raise ValueError("eigenvalue bounds must be finite")
        if alpha <= 0:
            raise ValueError(f"eigenvalue lower bound alpha must be > 0, got {alpha}")
        if alpha >= beta:
            raise ValueError(f"eigenvalue bounds need alpha < beta, got alpha={alpha}, beta={beta}")
        eigenvalue_bounds = (alpha, beta)
    if int(n_restarts) < 1:
        raise ValueError(f"n_restarts must be >= 1, got {n_restarts}")
    if int(max_iterations) < 1:
        raise ValueError(f"max_iterations must be >= 1, got {max_iterations}")
    if not (tol > 0):
        raise ValueError(f"tol must be > 0, got {tol}")
    if not (margin > 0):
        raise ValueError(f"margin must be > 0, got {margin}")
    if attractor is None:
        attractor = np.zeros(d)
    attractor = np.asarray(attractor, dtype=float)
    if attractor.shape != (d,) or not np.all(np.isfinite(attractor)):
        raise ValueError(f"attractor must be a finite array of shape ({d},), got {attractor.shape}")
    return x, x_dot, eigenvalue_bounds, attractor


class _Tracker:
    """Cost wrapper: counts evaluations, logs progress, remembers the best feasible iterate."""

    def __init__(self, fun, check, verbose, label, log_every_s=2.0):
        self.fun = fun
        self.check = check  # theta -> max violation (<= 0 feasible)
        self.verbose = verbose
        self.label = label
        self.log_every_s = log_every_s
        self.n_eval = 0
        self.best_theta = None
        self.best_value = np.inf
        self.last_violation = np.nan
        self.t_objective = 0.0  # seconds in the numpy objective + gradient
        self.t0 = time.perf_counter()
        self.t_log = self.t0

    def offer(self, theta, value):
        viol = self.check(theta)
        self.last_violation = viol
        if viol <= 0 and value < self.best_value:
            self.best_value = value
            self.best_theta = np.array(theta, copy=True)
        return viol

    def __call__(self, theta):
        t = time.perf_counter()
        value, grad = self.fun(theta)
        self.t_objective += time.perf_counter() - t
        self.n_eval += 1
        if np.isfinite(value):
            viol = self.offer(theta, value)
        else:
            viol = np.nan
        if self.verbose:
            now = time.perf_counter()
            if now - self.t_log >= self.log_every_s:
                self.t_log = now
                print(
                    f"  {self.label} eval {self.n_eval:5d}  objective {value: .6e}  "
                    f"violation {max(viol, 0.0):.2e}  best feasible {self.best_value: .6e}  "
                    f"{now - self.t0:6.1f} s",
                    flush=True,
                )
        return value, grad


def _is_identity_seed(z) -> bool:
    """True if the AutoDiff vector z carries the unit gradient seed d z_i / d z_j = delta_ij.

    Drake's solvers seed the variables bound to an evaluator this way; checking
    the first, middle and last entries costs O(n), whereas ``ExtractGradient``
    builds the n x n matrix (3 ms at n = 875, a third of the wrapping cost).
    """
    n = z.size
    for i in {0, n // 2, n - 1}:
        g = z.flat[i].derivatives()
        if g.shape != (n,) or g[i] != 1.0 or np.count_nonzero(g) != 1:
            return False
    return True


def _autodiff_wrap(fun_vg, scalar: bool, assume_seed: bool = False):
    """Adapt ``theta -> (value, jacobian)`` to a MathematicalProgram callback.

    Drake calls it with AutoDiffXd arrays when it needs gradients; the value
    and Jacobian are computed in numpy and chained with the incoming
    gradient (the fast pattern in ARCHITECTURE.md).  With ``assume_seed``
    the chain is skipped when the incoming gradient is the unit seed
    (checked by :func:`_is_identity_seed`), which is what the solvers pass.
    """
    from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

    def f(z):
        if z.dtype == object:
            zv = ExtractValue(z).ravel()
            val, jac = fun_vg(zv)
            if assume_seed and _is_identity_seed(z):
                chained = np.atleast_2d(jac)
            else:
                chained = np.atleast_2d(jac) @ ExtractGradient(z)
            if scalar:
                return InitializeAutoDiff(np.array([val]), chained)[0, 0]
            return InitializeAutoDiff(np.asarray(val), chained).ravel()
        val, _ = fun_vg(np.asarray(z, dtype=float))
        return val if scalar else np.asarray(val)

    return f


def _solver_and_options(solver: str, max_iterations: int, tol: float, n_vars: int,
                        extra: dict | None = None):
    """The solver object and its options; ``extra`` overrides or adds options by name."""
    from pydrake.solvers import IpoptSolver, NloptSolver, SnoptSolver, SolverOptions

    opts = SolverOptions()
    if solver == "ipopt":
        s = IpoptSolver()
        values = {
            "max_iter": int(max_iterations),
            "tol": float(tol),
            "constr_viol_tol": 1e-9,
            # The default acceptable_* stop after 15 iterations at 1e-6 relative
            # progress; the L-BFGS iterates still improve the objective there.
            "acceptable_tol": float(tol),
            "acceptable_iter": 50,
            "print_level": 0,
            "mu_strategy": "adaptive",
            "limited_memory_max_history": 20,
            # Scaling the L-BFGS start by s^T y / s^T s (instead of the default
            # s^T y / y^T y) took the line search from ~7 trial points per
            # iteration to ~1 and the K = 35 objective from 2.9 to 1.0 in
            # the same 1500 iterations (seds-drake bench training).
            "limited_memory_initialization": "scalar2",
        }
    elif solver == "snopt":
        s = SnoptSolver()
        values = {
            "Major iterations limit": int(max_iterations),
            "Iterations limit": int(max(10000, 50 * max_iterations)),
            "Major optimality tolerance": float(max(tol, 1e-12)),
            "Major feasibility tolerance": 1e-9,
            # The default limits (500) stall problems with ~1000 free variables.
            "Superbasics limit": int(n_vars + 1),
            "Reduced Hessian dimension": int(min(n_vars + 1, 200)),
            "Hessian updates": 20,
        }
    else:
        s = NloptSolver()
        values = {
            NloptSolver.AlgorithmName(): "LD_SLSQP",
            NloptSolver.MaxEvalName(): int(max_iterations),
            NloptSolver.XRelativeToleranceName(): float(tol),
            NloptSolver.ConstraintToleranceName(): 1e-9,
        }
    values.update(extra or {})
    sid = s.solver_id()
    for name, value in values.items():
        opts.SetOption(sid, name, value)
    return s, opts


def _status(solver: str, result) -> tuple[str, int | None]:
    details = result.get_solver_details()
    if solver == "ipopt":
        return f"ipopt status {details.status} ({details.ConvertStatusToString()})", None
    if solver == "snopt":
        return f"snopt info {details.info}", None
    return f"nlopt status {details.status}", None


def solve_program(
    theta0: np.ndarray,
    xi: np.ndarray,
    xi_dot: np.ndarray,
    n_components: int,
    *,
    objective: str = "likelihood",
    eigenvalue_bounds: tuple[float, float] | None = None,
    solver: str = DEFAULT_SOLVER,
    max_iterations: int = 1000,
    tol: float = 1e-8,
    margin: float = DEFAULT_MARGIN,
    solver_options: dict | None = None,
    verbose: bool = False,
    label: str = "",
) -> tuple[np.ndarray, dict]:
    """Solve (4.17), optionally with (4.33)-(4.34), from a feasible ``theta0``; never infeasible.

    The cost is one evaluator bound to all variables (the log-sum-exp couples
    the Gaussians); each Gaussian's eigenvalue bounds are one evaluator bound
    to its own vech(B_k).

    Parameters
    ----------
    theta0 : array of shape (K * block_size(d),), feasible
    xi, xi_dot : arrays of shape (N, d), attractor at the origin
    solver_options : dict or None
        Solver options by name, overriding the defaults of this module.

    Returns
    -------
    theta : array of shape (K * block_size(d),), feasible
    info : dict with objective, initial_objective, status, success, evaluations,
        time_s, constraint_violation, stability_margin, fallback.
    """
    from pydrake.solvers import MathematicalProgram

    xi, xi_dot = _check_data(xi, xi_dot)
    d = xi.shape[1]
    k = int(n_components)
    p = block_size(d)
    o = _offsets(d)
    obj = likelihood_objective if objective == "likelihood" else mse_objective
    data = _Data(xi, xi_dot)

    def fun(th):
        return obj(th, xi, xi_dot, k, margin, _data=data)

    bounds = eigenvalue_bounds

    def violation(theta):
        # Stability holds by construction (eig(A + A^T) <= -margin); checked
        # anyway so that nothing unstable can be returned.
        _, _, B, R, S, _ = _split(theta, k, d, margin)
        v = model_stability_margin(stable_matrix(R, S, margin)) + 0.5 * margin
        if bounds is not None:
            lam = np.linalg.eigvalsh(B @ np.swapaxes(B, 1, 2))
            v = max(v, (bounds[0] - lam.min()) / bounds[0], (lam.max() - bounds[1]) / bounds[1])
        return v

    tracker = _Tracker(fun, violation, verbose, label)
    v0, _ = tracker(theta0)
    if tracker.best_theta is None:
        raise ValueError("the initial point is not feasible")

    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(k * p, "theta")
    cost = _autodiff_wrap(tracker, scalar=True, assume_seed=True)
    t_cost = [0.0]

    def timed_cost(zz):
        t = time.perf_counter()
        out = cost(zz)
        t_cost[0] += time.perf_counter() - t
        return out

    prog.AddCost(timed_cost, z)
    if bounds is not None:
        alpha, beta = bounds
        span = beta - alpha
        lo = np.full(d, alpha + _TIGHTEN * span)
        hi = np.full(d, beta - _TIGHTEN * span)
        wrapped = _autodiff_wrap(lambda vb: _eig_bound_values(vb, d), scalar=False)
        for i in range(k):
            prog.AddConstraint(wrapped, lo, hi, z[i * p : (i + 1) * p][o["B"]])
    prog.SetInitialGuess(z, theta0)
    s, opts = _solver_and_options(solver, max_iterations, tol, k * p, solver_options)
    t0 = time.perf_counter()
    result = s.Solve(prog, theta0, opts)
    elapsed = time.perf_counter() - t0
    status, iterations = _status(solver, result)
    theta = np.asarray(result.GetSolution(z), dtype=float)
    ok = bool(result.is_success())
    value, viol = np.inf, np.inf
    if np.all(np.isfinite(theta)):
        try:
            value, _ = fun(theta)
            viol = violation(theta)
        except (ValueError, np.linalg.LinAlgError):
            value, viol = np.inf, np.inf
    feasible = bool(np.isfinite(value) and viol <= 0)
    fallback = None
    if not feasible:
        fallback = (
            f"solver result infeasible (violation {viol:.3g}); best feasible iterate returned"
        )
        repaired = _clip_into_bounds(theta, k, d, bounds) if np.isfinite(value) else None
        if repaired is not None:
            # An interior-point iterate stopped early is typically just outside
            # the eigenvalue bounds; clipping Sigma_xx's eigenvalues into them
            # is a feasible point close to it.
            rv = fun(repaired)[0]
            if violation(repaired) <= 0 and rv < tracker.best_value:
                tracker.best_theta, tracker.best_value = repaired, rv
                fallback = (
                    f"solver result infeasible (violation {viol:.3g}); its Sigma_xx "
                    "eigenvalues clipped into the bounds"
                )
    elif not ok:
        fallback = "solver stopped early; best of its result and the feasible iterates returned"
    if not feasible or tracker.best_value < value:
        # A feasible iterate seen on the way (at worst the initial point) is better.
        theta, value = tracker.best_theta, tracker.best_value
        viol = violation(theta)
    u = unpack_parameters(theta, k, d, margin)
    info = {
        "objective": float(value),
        "initial_objective": float(v0),
        "status": status,
        "success": ok,
        "iterations": iterations,
        "evaluations": tracker.n_eval,
        "time_s": elapsed,
        # Where the solve time went: numpy objective + gradient, the whole cost
        # callback (adds AutoDiff wrapping and the feasibility check), the rest
        # is the solver and the constraints.
        "time_objective_s": tracker.t_objective,
        "time_cost_callback_s": t_cost[0],
        "constraint_violation": float(max(viol, 0.0)),
        "stability_margin": model_stability_margin(u.A),
        "fallback": fallback,
    }
    return theta, info


def _clip_into_bounds(theta, k: int, d: int, bounds) -> np.ndarray | None:
    """theta with every Sigma_xx^k's eigenvalues clipped into (alpha, beta), or None."""
    if bounds is None:
        return None
    alpha, beta = bounds
    span = beta - alpha
    blocks = np.array(theta, dtype=float).reshape(k, -1)
    o = _offsets(d)
    B = _chol_from_vech(blocks[:, o["B"]], d)
    lam, V = np.linalg.eigh(B @ np.swapaxes(B, 1, 2))
    lam = np.clip(lam, alpha + 10 * _TIGHTEN * span, beta - 10 * _TIGHTEN * span)
    sxx = (V * lam[:, None, :]) @ np.swapaxes(V, 1, 2)
    blocks[:, o["B"]] = _chol_vech(np.linalg.cholesky(0.5 * (sxx + np.swapaxes(sxx, 1, 2))))
    return blocks.ravel()


def feasible_start(
    xi, xi_dot, n_components: int, seed: int, *, objective: str = "likelihood",
    margin: float = DEFAULT_MARGIN, eigenvalue_bounds: tuple[float, float] | None = None,
) -> np.ndarray:
    """Feasible decision vector from k-means -> EM (4.1.2), the better of two A_k re-fits.

    Both :func:`make_feasible` re-fits (``"local"``, each Gaussian's own
    stable regression, and ``"joint"``, the stable A_k of least GMR
    velocity error) are built and the one with the lower value of the
    objective to be optimised is returned: on the synthetic set the local
    one starts the likelihood lower (K = 35: 0.71 against 2.98), the joint
    one the MSE (0.0016 against 0.0026 m^2/s^2).

    Parameters
    ----------
    xi, xi_dot : arrays of shape (N, d), attractor at the origin
    n_components : int
    seed : int
        Seed of k-means / EM.
    objective : {"likelihood", "mse"}
    margin : float
    eigenvalue_bounds : (alpha, beta) or None

    Returns
    -------
    theta : array of shape (K * block_size(d),)
    """
    if objective not in OBJECTIVES:
        raise ValueError(f"unknown objective {objective!r}; choose one of {OBJECTIVES}")
    xi, xi_dot = _check_data(xi, xi_dot)
    k = int(n_components)
    origin = np.zeros(xi.shape[1])
    gmm = fit_initial_gmm(xi, xi_dot, k, random_state=seed)
    obj = likelihood_objective if objective == "likelihood" else mse_objective
    data = _Data(xi, xi_dot)
    best, best_value = None, np.inf
    for regression in ("local", "joint"):
        g = make_feasible(gmm, origin, margin=margin, eigenvalue_bounds=eigenvalue_bounds,
                          x=xi, x_dot=xi_dot, regression=regression)
        theta = initial_theta(g, origin, margin)
        value = obj(theta, xi, xi_dot, k, margin, _data=data)[0]
        if best is None or value < best_value:
            best, best_value = theta, value
    return best


def _one_restart(xi, xi_dot, seed, params) -> tuple[np.ndarray, dict]:
    """One initialisation + solve on scaled data (attractor at the origin), BLAS on one thread.

    The objective's matrix products are small ((N, D^2) x (D^2, K)); with
    the default BLAS threads they spin against each other and against any
    other load: K = 10 on the synthetic set, 200 IPOPT iterations, with the
    machine's two cores otherwise busy took 63.6 s with the default threads
    and 7.6 s on one (235 against 7 ms per objective evaluation).
    """
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        return _one_restart_unlimited(xi, xi_dot, seed, params)


def _one_restart_unlimited(xi, xi_dot, seed, params) -> tuple[np.ndarray, dict]:
    t0 = time.perf_counter()
    theta0 = feasible_start(
        xi, xi_dot, params["n_components"], seed, objective=params["objective"],
        margin=params["margin"], eigenvalue_bounds=params["eigenvalue_bounds"],
    )
    if params["verbose"]:
        print(f"restart {params['index'] + 1}/{params['n_restarts']} (seed {seed})", flush=True)
    theta, info = solve_program(
        theta0,
        xi,
        xi_dot,
        params["n_components"],
        objective=params["objective"],
        eigenvalue_bounds=params["eigenvalue_bounds"],
        solver=params["solver"],
        max_iterations=params["max_iterations"],
        tol=params["tol"],
        margin=params["margin"],
        solver_options=params["solver_options"],
        verbose=params["verbose"],
        label=f"[restart {params['index'] + 1}]",
    )
    # Quality guard: the likelihood (4.17a) does not measure the GMR velocity
    # error directly, so every restart is also scored by the training-data
    # velocity MSE (4.44), in data units (the program's velocities are / sv).
    k = params["n_components"]
    to_data = params["velocity_scale"] ** 2
    info["mse"] = mse_objective(theta, xi, xi_dot, k, params["margin"])[0] * to_data
    info["initial_mse"] = mse_objective(theta0, xi, xi_dot, k, params["margin"])[0] * to_data
    info["seed"] = int(seed)
    info["time_s"] = time.perf_counter() - t0
    return theta, info


def data_scales(xi, xi_dot) -> tuple[float, float]:
    """Scalar position and velocity scales (RMS per coordinate) used to condition the program.

    Only one scalar per signal is used: a common positive factor on A_k
    keeps the sign of every eigenvalue of A_k + A_k^T, whereas a
    per-coordinate scaling would not preserve (4.6b).
    """
    sx = float(np.sqrt(np.mean(np.square(xi))))
    sv = float(np.sqrt(np.mean(np.square(xi_dot))))
    if not (sx > 0 and sv > 0):
        raise ValueError("positions and velocities must not all be zero")
    return sx, sv


def fit_seds(
    x,
    x_dot,
    *,
    n_components: int = 5,
    objective: str = "likelihood",
    eigenvalue_bounds: tuple[float, float] | None = None,
    solver: str = DEFAULT_SOLVER,
    n_restarts: int = 1,
    max_iterations: int = 1000,
    tol: float = 1e-8,
    random_state: int | None = 0,
    n_jobs: int = 1,
    verbose: bool = False,
    attractor=None,
    margin: float = DEFAULT_MARGIN,
    solver_options: dict | None = None,
) -> TrainingResult:
    """Fit a globally stable SEDS to demonstrations, (4.17) with optional (4.33)-(4.34).

    Each restart starts from k-means -> EM (seeded ``random_state + r``) made
    feasible by :func:`feasible_start` (stable A_k re-fitted to the data),
    then solves the program; the restart with the lowest objective wins.
    Every restart is also scored by its training-data velocity MSE, and one
    that ends with an MSE more than 1.25 times its feasible start's warns.  A solver
    failure or early stop returns
    the best feasible iterate of that restart with a warning; the returned
    mixture always has ``max_k max eig(A_k + A_k^T) <= -margin < 0`` and, with
    bounds, every eigenvalue of Sigma_xx^k in [alpha, beta].

    Parameters
    ----------
    x, x_dot : arrays of shape (N, d)
        Positions and velocities of the demonstrations.
    n_components : int
        K, 1 <= K <= N.
    objective : {"likelihood", "mse"}
        Negative log-likelihood (4.17a) or mean squared velocity error.
    eigenvalue_bounds : (alpha, beta) or None
        Bounds on the eigenvalues of every Sigma_xx, data units squared;
        0 < alpha < beta.  The thesis uses alpha = 1e-3 m^2, beta = 100 alpha.
    solver : {"ipopt", "nlopt", "snopt"}
        IPOPT (limited-memory BFGS) is the default: on ``seds-drake bench
        training`` (synthetic set with alpha = 1e-3, and LASA Angle) no
        solver gave a blow-up model at K = 5..35 from the re-fitted start,
        and IPOPT reached the lowest objective at K >= 25 on both, with
        cheap iterations (K = 35, 1000 iterations: 25 s; NLopt's dense
        SLSQP 340 ms per iteration).  At small K SLSQP converges in a few
        seconds; pass ``solver="nlopt"`` there.
    n_restarts : int
        Number of initialisations; the best is kept (the thesis used 4).
    max_iterations : int
        Solver iteration limit (IPOPT iterations, SNOPT major iterations,
        NLopt evaluations).  IPOPT rarely meets ``tol`` before it: the
        likelihood keeps improving slowly, and without eigenvalue bounds it
        is unbounded below (covariances collapse onto the demonstrations),
        so the limit is what sets the training time.
    tol : float
        Optimality tolerance of the solver.
    random_state : int or None
        Seed of the first restart; restart r uses ``random_state + r``.
    n_jobs : int
        Restarts run in parallel with joblib when != 1.
    verbose : bool
        Print restarts and a periodic log of objective, constraint violation
        and elapsed time.
    attractor : array of shape (d,) or None
        x*; the origin when None.
    margin : float
        Stability margin: eig(A_k + A_k^T) <= -margin [1/s], built into the
        parameterisation (on the scaled data it is margin * sx / sv, which is
        the same condition in data units).
    solver_options : dict or None
        Solver options by name (e.g. ``{"limited_memory_max_history": 30}``
        for IPOPT), overriding this module's defaults.

    Returns
    -------
    TrainingResult
    """
    x, x_dot, eigenvalue_bounds, attractor = _validate(
        x, x_dot, n_components, objective, eigenvalue_bounds, solver, n_restarts,
        max_iterations, tol, attractor, margin,
    )
    d = x.shape[1]
    k = int(n_components)
    base = 0 if random_state is None else int(random_state)
    if random_state is None:
        base = int(np.random.default_rng().integers(2**31 - 1))
    params = {
        "n_components": k,
        "objective": objective,
        "eigenvalue_bounds": eigenvalue_bounds,
        "solver": solver,
        "max_iterations": int(max_iterations),
        "tol": float(tol),
        "margin": float(margin),
        "verbose": bool(verbose),
        "n_restarts": int(n_restarts),
        "solver_options": dict(solver_options or {}),
        "velocity_scale": 1.0,
    }
    seeds = [base + r for r in range(int(n_restarts))]
    t0 = time.perf_counter()
    # The program is solved on data scaled to unit RMS: positions by sx,
    # velocities by sv.  Then A_k scales by sx/sv, the margin likewise, and
    # covariance eigenvalues by 1/sx^2.
    xi = x - attractor
    sx, sv = data_scales(xi, x_dot)
    params["margin"] = float(margin) * sx / sv
    params["velocity_scale"] = sv
    if eigenvalue_bounds is not None:
        params["eigenvalue_bounds"] = (eigenvalue_bounds[0] / sx**2, eigenvalue_bounds[1] / sx**2)
    xi_s, v_s = xi / sx, x_dot / sv
    if n_jobs != 1 and len(seeds) > 1:
        from joblib import Parallel, delayed

        outs = Parallel(n_jobs=n_jobs)(
            delayed(_one_restart)(xi_s, v_s, s, {**params, "index": r})
            for r, s in enumerate(seeds)
        )
    else:
        outs = [
            _one_restart(xi_s, v_s, s, {**params, "index": r})
            for r, s in enumerate(seeds)
        ]
    infos = [o[1] for o in outs]
    for r, info in enumerate(infos):
        if info["fallback"]:
            warnings.warn(
                f"SEDS training restart {r + 1} (seed {info['seed']}, {solver}): "
                f"{info['status']}; {info['fallback']}",
                RuntimeWarning,
                stacklevel=2,
            )
        if info["mse"] > _MSE_GUARD * info["initial_mse"]:
            warnings.warn(
                f"SEDS training restart {r + 1} (seed {info['seed']}, {solver}, {objective}): "
                f"training velocity MSE {info['mse']:.4g} is more than {_MSE_GUARD:g} times "
                f"the feasible start's {info['initial_mse']:.4g}; the model may predict badly "
                "between Gaussians",
                RuntimeWarning,
                stacklevel=2,
            )
    best = int(np.argmin([i["objective"] for i in infos]))
    theta = outs[best][0]
    u = unpack_parameters(theta, k, d, params["margin"])
    scale = np.concatenate([np.full(d, sx), np.full(d, sv)])
    means = u.means * scale
    means[:, :d] += attractor
    covariances = u.sigma * scale[:, None] * scale[None, :]
    A = u.A * (sv / sx)
    margin_now = model_stability_margin(A)
    # The program's guarantee, checked once more on what leaves this function.
    if not margin_now < 0:
        raise RuntimeError(f"internal error: trained model not stable (margin {margin_now})")
    if eigenvalue_bounds is not None:
        lam = np.linalg.eigvalsh(covariances[:, :d, :d])
        alpha, beta = eigenvalue_bounds
        if lam.min() < alpha * (1 - 1e-9) or lam.max() > beta * (1 + 1e-9):
            raise RuntimeError("internal error: eigenvalue bounds violated after training")
    if verbose:
        print(
            f"best restart {best + 1}/{len(seeds)}: objective {infos[best]['objective']:.6e}, "
            f"stability margin {margin_now:.3e}, total {time.perf_counter() - t0:.1f} s",
            flush=True,
        )
    info = {
        "restarts": infos,
        "best_restart": best,
        "objective": infos[best]["objective"],
        "mse": infos[best]["mse"],
        "initial_mse": infos[best]["initial_mse"],
        "stability_margin": margin_now,
        "time_s": time.perf_counter() - t0,
        "solver": solver,
        "objective_kind": objective,
        "eigenvalue_bounds": eigenvalue_bounds,
        "n_points": int(len(x)),
        "scales": (sx, sv),
    }
    return TrainingResult(
        priors=u.priors.copy(), means=means, covariances=covariances, attractor=attractor,
        info=info,
    )
