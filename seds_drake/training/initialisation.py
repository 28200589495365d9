"""The feasible start of the SEDS program (4.1.2): k-means -> EM, made to satisfy (4.17b).

EM's mixture is turned into a point of the feasible set (stable A_k re-fitted
to the data, Sigma_xx eigenvalues inside the bounds, the attractor
constraint (4.17b a)) and then into a decision vector.
"""

from __future__ import annotations

import numpy as np

from seds_drake.training.bounds import EigenvalueBounds
from seds_drake.training.gmm import GaussianMixtureParams, fit_initial_gmm, validate_xy
from seds_drake.training.objectives import (
    _LOG_2PI,
    _check_data,
    _Data,
    _position_logits,
    _softmax_rows,
    objective_function,
)
from seds_drake.training.parameters import DEFAULT_MARGIN, pack_parameters
from seds_drake.training.regression import fit_stable_regressions, project_stable

__all__ = [
    "feasible_start",
    "fit_stable_regressions",
    "initial_theta",
    "make_feasible",
    "project_stable",
]


def feasible_start(
    xi, xi_dot, n_components: int, seed: int, *, objective: str = "likelihood",
    margin: float = DEFAULT_MARGIN,
    eigenvalue_bounds: EigenvalueBounds | tuple[float, float] | None = None,
    regressions: tuple[str, ...] = ("local", "joint"),
    gmm: GaussianMixtureParams | None = None,
) -> np.ndarray:
    """Feasible decision vector from k-means -> EM (4.1.2), the better of the A_k re-fits.

    The :func:`make_feasible` re-fits named in ``regressions`` (by default
    ``"local"``, each Gaussian's own stable regression, and ``"joint"``, the
    stable A_k of least GMR velocity error) are built and the one with the
    lower value of the objective to be optimised is returned: on the
    synthetic set the local one starts the likelihood lower (K = 35: 0.71
    against 2.98), the joint one the MSE (0.0016 against 0.0026 m^2/s^2).

    Parameters
    ----------
    xi, xi_dot : arrays of shape (N, d), attractor at the origin
    n_components : int
    seed : int
        Seed of k-means / EM.
    objective : {"likelihood", "mse"}
    margin : float
    eigenvalue_bounds : EigenvalueBounds, (alpha, beta) or None
    regressions : tuple of {"local", "joint", "project"}
        The re-fits to compare.
    gmm : GaussianMixtureParams or None
        The EM mixture on (xi, xi_dot), fitted here (seeded ``seed``) when None.

    Returns
    -------
    theta : array of shape (K * block_size(d),)
    """
    obj = objective_function(objective)
    bounds = EigenvalueBounds.coerce(eigenvalue_bounds)
    xi, xi_dot = _check_data(xi, xi_dot)
    k = int(n_components)
    origin = np.zeros(xi.shape[1])
    if gmm is None:
        gmm = fit_initial_gmm(xi, xi_dot, k, random_state=seed)
    data = _Data(xi, xi_dot)
    best, best_value = None, np.inf
    for regression in regressions:
        g = make_feasible(gmm, origin, margin=margin, eigenvalue_bounds=bounds,
                          x=xi, x_dot=xi_dot, regression=regression)
        theta = initial_theta(g, origin, margin)
        value = obj(theta, xi, xi_dot, k, margin, _data=data)[0]
        if best is None or value < best_value:
            best, best_value = theta, value
    return best


def make_feasible(
    gmm: GaussianMixtureParams,
    attractor,
    *,
    margin: float = DEFAULT_MARGIN,
    eigenvalue_bounds: EigenvalueBounds | tuple[float, float] | None = None,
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
    eigenvalue_bounds : EigenvalueBounds, (alpha, beta) or None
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
    bounds = EigenvalueBounds.coerce(eigenvalue_bounds)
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
        if bounds is None:
            lam = np.clip(lam, max(min_eigenvalue * max(lam.max(), 1e-300), 1e-300), np.inf)
        else:
            lam = bounds.clip(lam)  # strictly inside: the start is an interior point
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
