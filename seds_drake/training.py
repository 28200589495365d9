"""Training SEDS: the constrained program (4.17) solved with Drake's MathematicalProgram.

The decision vector holds, for every Gaussian k, one contiguous block
``[p_k, m_k, vech(L_k)]`` (thesis 4.1.2):

* ``p_k`` — log-prior; priors are recovered by softmax, so (4.17b d, e) hold
  implicitly;
* ``m_k`` (d,) — position mean relative to the attractor, ``m_k = mu_x^k - x*``;
* ``vech(L_k)`` (D(D+1)/2,) — the lower triangle (row-major) of the Cholesky
  factor of the full joint covariance ``Sigma^k = L_k L_k^T`` (D = 2d), so
  (4.17b c) holds implicitly.

The velocity mean is not a variable: ``mu_dx^k = A_k m_k`` with
``A_k = Sigma_dx,x^k (Sigma_xx^k)^-1``, i.e. ``b_k = -A_k x*`` and the attractor
constraint (4.17b a) holds implicitly.  Only (4.17b b), the stability
condition, and the optional eigenvalue bounds (4.33)-(4.34) remain as
explicit constraints, each bound only to its own Gaussian's variables.

Because the rows of ``L_k`` are stored row-major, the first d(d+1)/2 entries
of ``vech(L_k)`` are exactly ``B_k = chol(Sigma_xx^k)`` of (4.36).

The stability constraint is written on the eigenvalues of
``A_k + A_k^T`` (all d of them, each <= -margin) with the gradient from the
eigenvector formula ``d lambda_i = v_i^T dG v_i`` (the footnote to (4.35)).
Eigenvalues were chosen over principal minors because they are on the
scale of the quantity certified (``stability_margin``) and the same
machinery serves the covariance bounds; at repeated eigenvalues the
gradient of each one is not unique, but the feasible set {all lambda_i <= c}
is the same and the solvers cope.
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

#: Default stability margin: every eigenvalue of A_k + A_k^T <= -margin [1/s].
DEFAULT_MARGIN = 1e-3
# Constraints are solved slightly tighter than required so that a solver
# result within its own feasibility tolerance still passes the strict check.
_TIGHTEN = 1e-6


# --------------------------------------------------------------------------
# Parameter packing
# --------------------------------------------------------------------------


def block_size(dim: int) -> int:
    """Number of decision variables per Gaussian: 1 + d + D(D+1)/2 with D = 2d."""
    big = 2 * dim
    return 1 + dim + big * (big + 1) // 2


def _tril(dim2: int) -> tuple[np.ndarray, np.ndarray]:
    return np.tril_indices(dim2)


@dataclass(frozen=True)
class Unpacked:
    """The GMM described by a decision vector (attractor at the origin).

    Attributes
    ----------
    log_priors : (K,)
    priors : (K,) softmax of log_priors
    m : (K, d) position means relative to the attractor
    L : (K, D, D) lower-triangular factors, Sigma = L L^T
    sigma : (K, D, D)
    A : (K, d, d) A_k = Sigma_dx,x Sigma_xx^-1 (4.5)
    means : (K, D) joint means (m_k, A_k m_k)
    """

    log_priors: np.ndarray
    priors: np.ndarray
    m: np.ndarray
    L: np.ndarray
    sigma: np.ndarray
    A: np.ndarray
    means: np.ndarray


def unpack_parameters(theta, n_components: int, dim: int) -> Unpacked:
    """Decision vector -> GMM (4.1.2): softmax priors, Sigma = L L^T, mu_dx = A m.

    Parameters
    ----------
    theta : array of shape (K * block_size(d),)
    n_components : int
        K.
    dim : int
        d, the position dimension.

    Returns
    -------
    Unpacked
    """
    theta = np.asarray(theta, dtype=float)
    k, d = int(n_components), int(dim)
    big = 2 * d
    p = block_size(d)
    if theta.shape != (k * p,):
        raise ValueError(f"theta must have shape ({k * p},) for K={k}, d={d}; got {theta.shape}")
    if not np.all(np.isfinite(theta)):
        raise ValueError("theta contains NaN or infinite values")
    blocks = theta.reshape(k, p)
    log_priors = blocks[:, 0].copy()
    w = np.exp(log_priors - log_priors.max())
    priors = w / w.sum()
    m = blocks[:, 1 : 1 + d].copy()
    L = np.zeros((k, big, big))
    rows, cols = _tril(big)
    L[:, rows, cols] = blocks[:, 1 + d :]
    sigma = L @ np.swapaxes(L, 1, 2)
    sxx = sigma[:, :d, :d]
    syx = sigma[:, d:, :d]
    # A = Syx Sxx^-1  <=>  A^T = Sxx^-1 Sxy  (Sxx symmetric)
    A = np.swapaxes(np.linalg.solve(sxx, np.swapaxes(syx, 1, 2)), 1, 2)
    means = np.concatenate([m, np.einsum("kij,kj->ki", A, m)], axis=1)
    return Unpacked(log_priors, priors, m, L, sigma, A, means)


def pack_parameters(priors, m, L) -> np.ndarray:
    """GMM -> decision vector, the inverse of :func:`unpack_parameters`.

    Parameters
    ----------
    priors : array of shape (K,), positive
    m : array of shape (K, d), position means relative to the attractor
    L : array of shape (K, 2d, 2d), lower-triangular Cholesky factors

    Returns
    -------
    theta : array of shape (K * block_size(d),)
    """
    priors = np.asarray(priors, dtype=float)
    m = np.asarray(m, dtype=float)
    L = np.asarray(L, dtype=float)
    if priors.ndim != 1 or np.any(~np.isfinite(priors)) or np.any(priors <= 0):
        raise ValueError("priors must be a 1-D array of positive finite numbers")
    k = len(priors)
    if m.ndim != 2 or m.shape[0] != k:
        raise ValueError(f"m must have shape ({k}, d); got {m.shape}")
    d = m.shape[1]
    if L.shape != (k, 2 * d, 2 * d):
        raise ValueError(f"L must have shape ({k}, {2 * d}, {2 * d}); got {L.shape}")
    if not np.allclose(L, np.tril(L)):
        raise ValueError("L must be lower triangular")
    rows, cols = _tril(2 * d)
    blocks = np.concatenate(
        [np.log(priors)[:, None], m, L[:, rows, cols]], axis=1
    )
    return blocks.ravel()


def _sym_grad_to_L(G: np.ndarray, L: np.ndarray) -> np.ndarray:
    """Gradient wrt vech(L) of f with df = <G, dSigma>, Sigma = L L^T (4.36).

    G : (K, D, D), any (not necessarily symmetric) matrix gradient.
    Returns (K, D(D+1)/2).
    """
    GL = (G + np.swapaxes(G, 1, 2)) @ L
    rows, cols = _tril(L.shape[-1])
    return GL[:, rows, cols]


def _a_chain(gA: np.ndarray, A: np.ndarray, sxx_inv: np.ndarray, d: int) -> np.ndarray:
    """Matrix gradient wrt Sigma of f with df = <gA, dA>, A = Sigma_yx Sigma_xx^-1.

    dA = (dSigma_yx - A dSigma_xx) Sigma_xx^-1, hence
    dSigma_yx-block: gA Sigma_xx^-1 and dSigma_xx-block: -A^T gA Sigma_xx^-1.
    gA, A, sxx_inv : (K, d, d). Returns (K, 2d, 2d).
    """
    k = A.shape[0]
    G = np.zeros((k, 2 * d, 2 * d))
    t = gA @ sxx_inv
    G[:, d:, :d] = t
    G[:, :d, :d] = -np.swapaxes(A, 1, 2) @ t
    return G


# --------------------------------------------------------------------------
# Objectives with analytic gradients
# --------------------------------------------------------------------------


def _outer_flat(z: np.ndarray) -> np.ndarray:
    """Row-wise outer products z_n z_n^T flattened: (N, D) -> (N, D*D)."""
    return (z[:, :, None] * z[:, None, :]).reshape(len(z), -1)


def _gauss_terms(z: np.ndarray, zz: np.ndarray, mu: np.ndarray, L: np.ndarray):
    """log N(z_n | mu_k, L_k L_k^T) for all n, k, written as matrix products.

    The quadratic form is expanded, ``e^T P e = <z z^T, P> - 2 z^T P mu + mu^T P mu``,
    so that the work is three dense matrix products over the data instead of
    K batched solves (five times faster here for K = 35).

    Returns log_n (N, K), precisions P (K, D, D) and P mu (K, D).
    """
    big = L.shape[-1]
    Linv = np.linalg.inv(L)
    prec = np.swapaxes(Linv, 1, 2) @ Linv
    pmu = np.einsum("kij,kj->ki", prec, mu)
    # One (N, K) array: reductions over k then run along contiguous memory.
    quad = zz @ prec.reshape(len(L), -1).T
    quad -= 2.0 * (z @ pmu.T)
    logdet_half = np.sum(np.log(np.abs(np.diagonal(L, axis1=1, axis2=2))), axis=1)
    const = -0.5 * big * math.log(2 * math.pi) - logdet_half - 0.5 * np.sum(pmu * mu, axis=1)
    logn = const - 0.5 * quad
    return logn, prec, pmu


def _weighted_scatter(wts: np.ndarray, z: np.ndarray, zz: np.ndarray, mu: np.ndarray):
    """sum_n w_nk (z_n - mu_k)(z_n - mu_k)^T and sum_n w_nk (z_n - mu_k) for weights (N, K)."""
    k, big = mu.shape
    W = wts.sum(axis=0)
    m1 = wts.T @ z  # (K, D)
    C = (wts.T @ zz).reshape(k, big, big)
    scatter = (
        C
        - np.einsum("ki,kj->kij", m1, mu)
        - np.einsum("ki,kj->kij", mu, m1)
        + W[:, None, None] * np.einsum("ki,kj->kij", mu, mu)
    )
    return scatter, m1 - W[:, None] * mu, W


def _softmax_rows(a: np.ndarray):
    """Row-wise softmax and log-sum-exp of a (N, K) array."""
    amax = a.max(axis=1, keepdims=True)
    # Clipping keeps exp out of the denormal range (slow, and below 1e-130 anyway).
    s = np.exp(np.maximum(a - amax, -300.0))
    tot = s.sum(axis=1, keepdims=True)
    s /= tot
    return s, (amax + np.log(tot)).ravel()


def likelihood_objective(
    theta, xi, xi_dot, n_components: int, *, _outer: np.ndarray | None = None
) -> tuple[float, np.ndarray]:
    """Negative mean log-likelihood (4.17a) and its gradient wrt theta.

    ``J = -1/N sum_n log sum_k pi_k N((xi_n, xi_dot_n) | mu_k, Sigma_k)`` with
    ``mu_k = (m_k, A_k m_k)`` (attractor at the origin).  With responsibilities
    r_nk, e = z - mu and P = Sigma^-1 the gradient is
    ``dJ/dmu_k = -1/N P sum_n r_nk e_n``, ``dJ/dSigma_k = -1/(2N) (P S_k P - R_k P)``
    (S_k the r-weighted scatter), chained through ``mu_dx = A m`` and
    ``Sigma = L L^T`` (4.36).

    Parameters
    ----------
    theta : array of shape (K * block_size(d),)
    xi, xi_dot : arrays of shape (N, d), positions relative to the attractor and velocities
    n_components : int

    Returns
    -------
    value : float
    grad : array of shape (K * block_size(d),)
    """
    xi = np.asarray(xi, dtype=float)
    xi_dot = np.asarray(xi_dot, dtype=float)
    n, d = xi.shape
    u = unpack_parameters(theta, n_components, d)
    z = np.hstack([xi, xi_dot])
    zz = _outer_flat(z) if _outer is None else _outer
    logn, prec, _ = _gauss_terms(z, zz, u.means, u.L)
    r, lse = _softmax_rows(np.log(u.priors) + logn)
    value = -float(np.mean(lse))
    scatter, first, R = _weighted_scatter(r, z, zz, u.means)
    g_p = -(R / n - u.priors)
    g_mu = -np.einsum("kij,kj->ki", prec, first) / n
    G = -0.5 * (prec @ scatter @ prec - R[:, None, None] * prec) / n
    gx, gy = g_mu[:, :d], g_mu[:, d:]
    g_m = gx + np.einsum("kji,kj->ki", u.A, gy)  # mu_dx = A m
    gA = np.einsum("ki,kj->kij", gy, u.m)  # dJ/dA through mu_dx = A m
    sxx_inv = np.linalg.inv(u.sigma[:, :d, :d])
    G = G + _a_chain(gA, u.A, sxx_inv, d)
    g_L = _sym_grad_to_L(G, u.L)
    grad = np.concatenate([g_p[:, None], g_m, g_L], axis=1).ravel()
    return value, grad


def mse_objective(
    theta, xi, xi_dot, n_components: int, *, _outer: np.ndarray | None = None
) -> tuple[float, np.ndarray]:
    """Mean squared velocity error of the SEDS (4.4) and its gradient wrt theta.

    ``J = 1/N sum_n ||f(xi_n) - xi_dot_n||^2`` with ``f(xi) = sum_k h_k(xi) A_k xi``
    (4.4)-(4.5), attractor at the origin.  The velocity block of Sigma does not
    enter f, so its gradient is zero.

    Parameters and returns as :func:`likelihood_objective`.
    """
    xi = np.asarray(xi, dtype=float)
    xi_dot = np.asarray(xi_dot, dtype=float)
    n, d = xi.shape
    k = int(n_components)
    u = unpack_parameters(theta, k, d)
    xx = _outer_flat(xi) if _outer is None else _outer
    logn, sxx_inv, _ = _gauss_terms(xi, xx, u.m, u.L[:, :d, :d])
    h, _ = _softmax_rows(np.log(u.priors) + logn)  # (N, K)
    axi = (xi @ u.A.reshape(k * d, d).T).reshape(n, k, d)  # A_k xi_n
    f = np.einsum("nk,nki->ni", h, axi)
    res = f - xi_dot
    value = float(np.mean(np.sum(res * res, axis=1)))
    g = 2.0 * res / n  # dJ/df_n
    gx = (g[:, :, None] * xi[:, None, :]).reshape(n, d * d)  # g_n xi_n^T, flattened
    c = gx @ u.A.reshape(k, d * d).T  # g_n^T A_k xi_n, (N, K)
    om = h * (c - np.sum(h * c, axis=1, keepdims=True))  # dJ/da_nk through the softmax
    scatter, first, Om = _weighted_scatter(om, xi, xx, u.m)
    g_p = Om.copy()
    g_m = np.einsum("kij,kj->ki", sxx_inv, first)
    Gx = 0.5 * (sxx_inv @ scatter @ sxx_inv - Om[:, None, None] * sxx_inv)
    gA = (h.T @ gx).reshape(k, d, d)
    G = _a_chain(gA, u.A, sxx_inv, d)
    G[:, :d, :d] += Gx
    g_L = _sym_grad_to_L(G, u.L)
    grad = np.concatenate([g_p[:, None], g_m, g_L], axis=1).ravel()
    return value, grad


# --------------------------------------------------------------------------
# Per-Gaussian constraints with analytic gradients
# --------------------------------------------------------------------------


def _L_from_vech(vech_l: np.ndarray, big: int) -> np.ndarray:
    L = np.zeros((big, big))
    rows, cols = _tril(big)
    L[rows, cols] = vech_l
    return L


def _dim_from_vech(n: int) -> int:
    big = int(round((math.sqrt(8 * n + 1) - 1) / 2))
    if big * (big + 1) // 2 != n:
        raise ValueError(f"{n} is not the length of a lower triangle")
    return big


def stability_constraint(vech_l) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues of A + A^T for one Gaussian (4.6b / 4.17b b) and their Jacobian.

    The constraint is ``lambda_i(A + A^T) <= -margin`` for all i, with
    ``A = Sigma_dx,x Sigma_xx^-1`` and ``Sigma = L L^T``.  Gradient by the
    eigenvector formula ``d lambda_i = v_i^T (dA + dA^T) v_i = 2 v_i^T dA v_i``.

    Parameters
    ----------
    vech_l : array of shape (D(D+1)/2,)
        Row-major lower triangle of one Gaussian's Cholesky factor (D = 2d).

    Returns
    -------
    values : array of shape (d,), ascending eigenvalues
    jacobian : array of shape (d, D(D+1)/2)
    """
    vech_l = np.asarray(vech_l, dtype=float)
    big = _dim_from_vech(vech_l.size)
    if big % 2:
        raise ValueError("the joint dimension D = 2d must be even")
    d = big // 2
    L = _L_from_vech(vech_l, big)
    sigma = L @ L.T
    sxx_inv = np.linalg.inv(sigma[:d, :d])
    A = sigma[d:, :d] @ sxx_inv
    lam, V = np.linalg.eigh(A + A.T)
    # gA for eigenvalue i is 2 v_i v_i^T
    gA = 2.0 * np.einsum("ji,ki->ijk", V, V)
    G = _a_chain(gA, np.broadcast_to(A, (d, d, d)), np.broadcast_to(sxx_inv, (d, d, d)), d)
    jac = _sym_grad_to_L(G, np.broadcast_to(L, (d, big, big)))
    return lam, jac


def eigenvalue_bound_constraint(vech_b) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues of Sigma_xx = B B^T for one Gaussian and their Jacobian, (4.33)-(4.37).

    The constraints are ``alpha <= lambda_i <= beta``; the gradient is (4.37),
    ``d lambda_i / d B_mn = v_i^T (J_mn B^T + B J_mn^T) v_i = 2 (v_i v_i^T B)_mn``.

    Parameters
    ----------
    vech_b : array of shape (d(d+1)/2,)
        Row-major lower triangle of B = chol(Sigma_xx) (the first d(d+1)/2
        entries of the Gaussian's vech(L)).

    Returns
    -------
    values : array of shape (d,), ascending eigenvalues
    jacobian : array of shape (d, d(d+1)/2)
    """
    vech_b = np.asarray(vech_b, dtype=float)
    d = _dim_from_vech(vech_b.size)
    B = _L_from_vech(vech_b, d)
    lam, V = np.linalg.eigh(B @ B.T)
    G = np.einsum("ji,ki->ijk", V, V)  # v_i v_i^T
    jac = _sym_grad_to_L(G, np.broadcast_to(B, (d, d, d)))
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
) -> GaussianMixtureParams:
    """Turn an EM mixture into a point that satisfies every constraint of (4.17).

    Thesis 4.1.2 makes the EM result feasible by forcing a stable A_k; here,
    for every Gaussian:

    1. eigenvalues of Sigma_xx are clipped into [alpha, beta] (or floored at
       ``min_eigenvalue`` relative to the largest when there are no bounds);
    2. A_k = Sigma_dx,x Sigma_xx^-1 is replaced by the nearest matrix (in
       Frobenius norm) whose symmetric part has every eigenvalue <= -margin:
       its skew part is kept and the symmetric part's eigenvalues are clipped;
    3. Sigma_dx,x = A_k Sigma_xx and Sigma_dx,dx = A_k Sigma_xx A_k^T + S_k,
       with S_k the EM conditional covariance of x_dot given x (floored to
       positive definite), so the joint covariance is positive definite and
       the regression noise of EM is kept;
    4. mu_dx = A_k (mu_x - x*), i.e. b_k = -A_k x* (4.17b a).

    Parameters
    ----------
    gmm : GaussianMixtureParams with means (K, 2d) and covariances (K, 2d, 2d)
    attractor : array of shape (d,)
    margin : float > 0
        Required margin of the stability constraint; the point gets twice it.
    eigenvalue_bounds : (alpha, beta) or None

    Returns
    -------
    GaussianMixtureParams, feasible.
    """
    means = np.asarray(gmm.means, dtype=float)
    cov = np.asarray(gmm.covariances, dtype=float)
    k, big = means.shape
    d = big // 2
    x_star = np.asarray(attractor, dtype=float).reshape(d)
    new_cov = np.empty_like(cov)
    new_means = np.empty_like(means)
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
        sxx_new = 0.5 * (sxx_new + sxx_new.T)
        A = cov[i, d:, :d] @ np.linalg.inv(sxx)
        sym = 0.5 * (A + A.T)
        skew = 0.5 * (A - A.T)
        ls, Vs = np.linalg.eigh(sym)
        A_new = skew + (Vs * np.minimum(ls, -2.0 * margin)) @ Vs.T
        cond = cov[i, d:, d:] - cov[i, d:, :d] @ np.linalg.solve(sxx, cov[i, :d, d:])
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


def initial_theta(gmm: GaussianMixtureParams, attractor) -> np.ndarray:
    """Decision vector of a (feasible) joint GMM; velocity means are implied, not stored."""
    d = gmm.means.shape[1] // 2
    x_star = np.asarray(attractor, dtype=float).reshape(d)
    L = np.linalg.cholesky(gmm.covariances)
    return pack_parameters(gmm.priors, gmm.means[:, :d] - x_star, L)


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
        ``restarts`` (list of per-restart dicts: seed, objective, status,
        success, iterations, evaluations, time_s, constraint_violation,
        stability_margin, fallback), ``best_restart``, ``objective``,
        ``stability_margin``, ``time_s``, ``solver``.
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
        value, grad = self.fun(theta)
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


def _autodiff_wrap(fun_vg, scalar: bool):
    """Adapt ``theta -> (value, jacobian)`` to a MathematicalProgram callback.

    Drake calls it with AutoDiffXd arrays when it needs gradients; the value
    and Jacobian are computed in numpy and chained with the incoming
    gradient (the fast pattern in ARCHITECTURE.md).
    """
    from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

    def f(z):
        if z.dtype == object:
            zv = ExtractValue(z).ravel()
            val, jac = fun_vg(zv)
            dz = ExtractGradient(z)
            if scalar:
                out = InitializeAutoDiff(np.array([val]), (jac @ dz)[None, :])
                return out[0, 0]
            return InitializeAutoDiff(np.asarray(val), jac @ dz).ravel()
        val, _ = fun_vg(np.asarray(z, dtype=float))
        return val if scalar else np.asarray(val)

    return f


def _solver_and_options(solver: str, max_iterations: int, tol: float, n_vars: int):
    from pydrake.solvers import IpoptSolver, NloptSolver, SnoptSolver, SolverOptions

    opts = SolverOptions()
    if solver == "ipopt":
        s = IpoptSolver()
        sid = s.solver_id()
        opts.SetOption(sid, "max_iter", int(max_iterations))
        opts.SetOption(sid, "tol", float(tol))
        opts.SetOption(sid, "constr_viol_tol", 1e-9)
        opts.SetOption(sid, "acceptable_tol", max(float(tol), 1e-6))
        opts.SetOption(sid, "acceptable_iter", 10)
        opts.SetOption(sid, "print_level", 0)
        opts.SetOption(sid, "mu_strategy", "adaptive")
        # A longer L-BFGS memory than the default 6 keeps the curved
        # stability constraints from sending the iterates far outside.
        opts.SetOption(sid, "limited_memory_max_history", 30)
    elif solver == "snopt":
        s = SnoptSolver()
        sid = s.solver_id()
        opts.SetOption(sid, "Major iterations limit", int(max_iterations))
        opts.SetOption(sid, "Iterations limit", int(max(10000, 50 * max_iterations)))
        opts.SetOption(sid, "Major optimality tolerance", float(max(tol, 1e-12)))
        opts.SetOption(sid, "Major feasibility tolerance", 1e-9)
        # The defaults (500) stall problems with ~1000 free variables.
        opts.SetOption(sid, "Superbasics limit", int(n_vars + 1))
        opts.SetOption(sid, "Hessian updates", 20)
        opts.SetOption(sid, "Reduced Hessian dimension", int(min(n_vars + 1, 200)))
    else:
        s = NloptSolver()
        sid = s.solver_id()
        opts.SetOption(sid, NloptSolver.AlgorithmName(), "LD_SLSQP")
        opts.SetOption(sid, NloptSolver.MaxEvalName(), int(max_iterations))
        opts.SetOption(sid, NloptSolver.XRelativeToleranceName(), float(tol))
        opts.SetOption(sid, NloptSolver.ConstraintToleranceName(), 1e-9)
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
    solver: str = "ipopt",
    max_iterations: int = 1000,
    tol: float = 1e-8,
    margin: float = DEFAULT_MARGIN,
    verbose: bool = False,
    label: str = "",
) -> tuple[np.ndarray, dict]:
    """Solve (4.17) with (4.33)-(4.34) from a feasible ``theta0``; never returns infeasible.

    Parameters
    ----------
    theta0 : array of shape (K * block_size(d),), feasible
    xi, xi_dot : arrays of shape (N, d), attractor at the origin

    Returns
    -------
    theta : array of shape (K * block_size(d),), feasible
    info : dict with objective, status, success, evaluations, time_s,
        constraint_violation, stability_margin, fallback.
    """
    from pydrake.solvers import MathematicalProgram

    n, d = xi.shape
    k = int(n_components)
    p = block_size(d)
    big = 2 * d
    nl = big * (big + 1) // 2
    nb = d * (d + 1) // 2
    if objective == "likelihood":
        outer = _outer_flat(np.hstack([xi, xi_dot]))

        def fun(th, xi, xi_dot, k):
            return likelihood_objective(th, xi, xi_dot, k, _outer=outer)
    else:
        outer = _outer_flat(xi)

        def fun(th, xi, xi_dot, k):
            return mse_objective(th, xi, xi_dot, k, _outer=outer)
    req_margin = margin
    bounds = eigenvalue_bounds

    def violation(theta):
        u = unpack_parameters(theta, k, d)
        v = model_stability_margin(u.A) + req_margin
        if bounds is not None:
            lam = np.linalg.eigvalsh(u.sigma[:, :d, :d])
            v = max(v, (bounds[0] - lam.min()) / bounds[0], (lam.max() - bounds[1]) / bounds[1])
        return v

    tracker = _Tracker(lambda th: fun(th, xi, xi_dot, k), violation, verbose, label)
    v0, _ = tracker(theta0)
    if tracker.best_theta is None:
        raise RuntimeError("internal error: the initial point is not feasible")

    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(k * p, "theta")
    prog.AddCost(_autodiff_wrap(tracker, scalar=True), z)
    tight_margin = margin * (1 + 1e-3) + _TIGHTEN
    for i in range(k):
        blk = z[i * p : (i + 1) * p]
        lvars = blk[1 + d : 1 + d + nl]
        prog.AddConstraint(
            _autodiff_wrap(stability_constraint, scalar=False),
            np.full(d, -np.inf),
            np.full(d, -tight_margin),
            lvars,
        )
        if bounds is not None:
            alpha, beta = bounds
            span = beta - alpha
            prog.AddConstraint(
                _autodiff_wrap(eigenvalue_bound_constraint, scalar=False),
                np.full(d, alpha + _TIGHTEN * span),
                np.full(d, beta - _TIGHTEN * span),
                lvars[:nb],
            )
    prog.SetInitialGuess(z, theta0)
    s, opts = _solver_and_options(solver, max_iterations, tol, k * p)
    t0 = time.perf_counter()
    result = s.Solve(prog, theta0, opts)
    elapsed = time.perf_counter() - t0
    status, iterations = _status(solver, result)
    theta = np.asarray(result.GetSolution(z), dtype=float)
    ok = bool(result.is_success())
    value, viol = np.inf, np.inf
    if np.all(np.isfinite(theta)):
        value, _ = fun(theta, xi, xi_dot, k)
        viol = violation(theta)
    feasible = bool(np.isfinite(value) and viol <= 0)
    fallback = None
    if not feasible:
        fallback = (
            f"solver result infeasible (violation {viol:.3g}); "
            "best feasible iterate returned"
        )
    elif not ok:
        fallback = "solver stopped early; best of its result and the feasible iterates returned"
    if not feasible or tracker.best_value < value:
        # A feasible iterate seen on the way (at worst the initial point) is better.
        theta, value = tracker.best_theta, tracker.best_value
        viol = violation(theta)
    u = unpack_parameters(theta, k, d)
    info = {
        "objective": float(value),
        "initial_objective": float(v0),
        "status": status,
        "success": ok,
        "iterations": iterations,
        "evaluations": tracker.n_eval,
        "time_s": elapsed,
        "constraint_violation": float(max(viol, 0.0)),
        "stability_margin": model_stability_margin(u.A),
        "fallback": fallback,
    }
    return theta, info


def _one_restart(xi, xi_dot, seed, params) -> tuple[np.ndarray, dict]:
    """One initialisation + solve on scaled data (attractor at the origin)."""
    t0 = time.perf_counter()
    d = xi.shape[1]
    origin = np.zeros(d)
    gmm = fit_initial_gmm(xi, xi_dot, params["n_components"], random_state=seed)
    gmm = make_feasible(
        gmm, origin, margin=params["margin"], eigenvalue_bounds=params["eigenvalue_bounds"]
    )
    theta0 = initial_theta(gmm, origin)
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
        verbose=params["verbose"],
        label=f"[restart {params['index'] + 1}]",
    )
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
    solver: str = "nlopt",
    n_restarts: int = 1,
    max_iterations: int = 1000,
    tol: float = 1e-8,
    random_state: int | None = 0,
    n_jobs: int = 1,
    verbose: bool = False,
    attractor=None,
    margin: float = DEFAULT_MARGIN,
) -> TrainingResult:
    """Fit a globally stable SEDS to demonstrations, (4.17) with optional (4.33)-(4.34).

    Each restart starts from k-means -> EM (seeded ``random_state + r``) made
    feasible by :func:`make_feasible`, then solves the program; the restart
    with the lowest objective wins.  A solver failure or early stop returns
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
    solver : {"nlopt", "ipopt", "snopt"}
        NLopt's SLSQP is the default: on the benchmark (``seds-drake bench
        training``) it converged fastest and always feasibly; IPOPT (L-BFGS)
        and SNOPT wander outside the stability constraints on this problem.
    n_restarts : int
        Number of initialisations; the best is kept (the thesis used 4).
    max_iterations : int
        Solver iteration limit (SNOPT major iterations, NLopt evaluations).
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
        Stability margin: eig(A_k + A_k^T) <= -margin [1/s].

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
    }
    seeds = [base + r for r in range(int(n_restarts))]
    t0 = time.perf_counter()
    # The program is solved on data scaled to unit RMS: positions by sx,
    # velocities by sv.  Then A_k scales by sx/sv, the margin likewise, and
    # covariance eigenvalues by 1/sx^2.
    xi = x - attractor
    sx, sv = data_scales(xi, x_dot)
    params["margin"] = float(margin) * sx / sv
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
    best = int(np.argmin([i["objective"] for i in infos]))
    theta = outs[best][0]
    u = unpack_parameters(theta, k, d)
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
