"""Constrained EM for the SEDS likelihood program (4.17) with the bounds (4.33)-(4.34).

Each joint Gaussian factorises (:mod:`seds_drake.training.parameters`) into
``N(xi | m_k, Sigma_xx^k) N(xi_dot | A_k xi, Lambda_k)``, so with the
responsibilities r_nk fixed the expected complete-data log-likelihood
splits into one small problem per parameter block, each solved exactly
with the constraints of the program (an ECM algorithm, Meng and Rubin
1993):

* ``pi_k = N_k / N`` (4.17b d, e);
* ``m_k`` the weighted mean of the positions;
* ``Sigma_xx^k`` the weighted covariance of the positions with its
  eigenvalues clipped into [alpha, beta]: the maximiser under (4.33)-(4.34);
* ``A_k`` the stable weighted regression of the velocities on the
  positions in the metric of the current ``Lambda_k^-1`` (4.6b, 4.17b b;
  :mod:`seds_drake.kernels.regression`);
* ``Lambda_k`` the weighted covariance of the residuals ``xi_dot - A_k xi``.

No step lowers the likelihood and every iterate satisfies every constraint
of (4.17), so the fit ends by its own convergence test: the objective (the
negative mean log-likelihood (4.17a), the same number as
:func:`~seds_drake.training.objectives.likelihood_objective`) decreased by
less than ``tol * max(1, |objective|)`` in the last iteration.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from seds_drake.training.bounds import EigenvalueBounds
from seds_drake.training.objectives import _LOG_2PI, _check_data, _Data, _softmax_rows
from seds_drake.training.parameters import DEFAULT_MARGIN, pack_parameters, unpack_parameters
from seds_drake.training.regression import stable_regressions

#: Default convergence tolerance of :func:`solve_em` (relative decrease of the objective).
DEFAULT_TOL = 1e-5

# The regressions keep eig((A + A^T)/2) this fraction below -margin/2, so that
# A = -(R R^T + margin/2 I) + (S - S^T) has a non-singular R.
_SYMMETRIC_INSET = 1e-6
# Without eigenvalue bounds, covariance eigenvalues are floored here (the
# program's units: data scaled to unit RMS), which keeps the likelihood
# bounded when data are noise free or repeat points.
_COVARIANCE_FLOOR = 1e-8
# A Gaussian whose total responsibility falls below this keeps its parameters.
_MIN_WEIGHT = 1e-10


@dataclass
class Mixture:
    """A feasible SEDS mixture in the program's units (attractor at the origin).

    Attributes
    ----------
    priors : (K,)
    m : (K, d) position means
    sigma_xx : (K, d, d) position covariances
    A : (K, d, d) stable regression matrices, eig(A + A^T) < -margin
    lam : (K, d, d) covariances of xi_dot given xi
    """

    priors: np.ndarray
    m: np.ndarray
    sigma_xx: np.ndarray
    A: np.ndarray
    lam: np.ndarray

    @classmethod
    def from_theta(cls, theta, n_components: int, dim: int, margin: float) -> Mixture:
        """The mixture of a decision vector (see :func:`.parameters.unpack_parameters`)."""
        u = unpack_parameters(theta, n_components, dim, margin)
        return cls(u.priors.copy(), u.m.copy(), u.sigma_xx.copy(), u.A.copy(), u.lam.copy())

    def to_theta(self, margin: float) -> np.ndarray:
        """The decision vector of this mixture: B, C Cholesky factors, R from -(A + A^T)/2."""
        d = self.m.shape[1]
        sym = 0.5 * (self.A + np.swapaxes(self.A, 1, 2))
        R = np.linalg.cholesky(-sym - 0.5 * margin * np.eye(d))
        S = np.tril(0.5 * (self.A - np.swapaxes(self.A, 1, 2)), -1)
        return pack_parameters(self.priors, self.m, np.linalg.cholesky(self.sigma_xx), R, S,
                               np.linalg.cholesky(self.lam))


def _symmetric(M: np.ndarray) -> np.ndarray:
    return 0.5 * (M + np.swapaxes(M, -1, -2))


def _inverse_and_logdet(S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverses (K, d, d) and log-determinants (K,) of SPD matrices via their Cholesky factors."""
    L = np.linalg.cholesky(S)
    Linv = np.linalg.inv(L)
    logdet = 2.0 * np.sum(np.log(np.diagonal(L, axis1=1, axis2=2)), axis=1)
    return np.swapaxes(Linv, 1, 2) @ Linv, logdet


def log_joint_densities(data: _Data, mix: Mixture) -> np.ndarray:
    """(N, K) ``log pi_k + log N(xi_n | m_k, Sigma_xx^k) + log N(xi_dot_n | A_k xi_n, Lambda_k)``.

    One (N, D^2) x (D^2, K) product, as in
    :func:`~seds_drake.training.objectives.likelihood_objective`.
    """
    k, d = mix.m.shape
    P, logdet_p = _inverse_and_logdet(mix.sigma_xx)
    Li, logdet_l = _inverse_and_logdet(mix.lam)
    LiA = Li @ mix.A
    At = np.swapaxes(mix.A, 1, 2)
    Q = np.block([[At @ LiA + P, -np.swapaxes(LiA, 1, 2)], [-LiA, Li]])
    pm = np.einsum("kij,kj->ki", P, mix.m)
    const = (np.log(mix.priors) - 0.5 * np.sum(pm * mix.m, axis=1)
             - 0.5 * (logdet_p + logdet_l) - d * _LOG_2PI)
    return const - 0.5 * (data.zz @ Q.reshape(k, -1).T) + data.xi @ pm.T


def _clip_eigenvalues(S: np.ndarray, lo: float, hi: float) -> np.ndarray:
    lam, V = np.linalg.eigh(_symmetric(S))
    return _symmetric((V * np.clip(lam, lo, hi)[:, None, :]) @ np.swapaxes(V, 1, 2))


def m_step(data: _Data, r: np.ndarray, mix: Mixture, margin: float,
           bounds: EigenvalueBounds | None, multipliers: np.ndarray | None = None) -> Mixture:
    """The constrained M-step: the maximiser of each block given the responsibilities r (N, K).

    ``mix`` supplies the regression metric (its Lambda_k), the start of the
    regressions and the parameters of Gaussians that have lost all their
    weight; ``multipliers`` (K, d, d) carries the regressions' ADMM
    multipliers from one M-step to the next (updated in place).
    """
    n, d = data.n, data.d
    k = r.shape[1]
    nk = r.sum(axis=0)
    alive = nk > _MIN_WEIGHT * n
    w = np.where(alive, nk, 1.0)
    G = (r.T @ data.zz).reshape(k, 2 * d, 2 * d) / w[:, None, None]
    m = (r.T @ data.xi) / w[:, None]
    gxx, gvx, gvv = G[:, :d, :d], G[:, d:, :d], G[:, d:, d:]
    if bounds is None:
        lo, hi = _COVARIANCE_FLOOR, np.inf
    else:
        lo, hi = bounds.inset(_SYMMETRIC_INSET)
    sigma = _clip_eigenvalues(gxx - np.einsum("ki,kj->kij", m, m), lo, hi)
    lam_inv, _ = _inverse_and_logdet(mix.lam)
    if multipliers is None:
        multipliers = np.zeros_like(mix.A)
    A = stable_regressions(mix.A, lam_inv, gxx, gvx, -0.5 * margin * (1.0 + _SYMMETRIC_INSET),
                           multipliers)
    Agvx = A @ np.swapaxes(gvx, 1, 2)
    resid = gvv - Agvx - np.swapaxes(Agvx, 1, 2) + A @ gxx @ np.swapaxes(A, 1, 2)
    lam = _clip_eigenvalues(resid, _COVARIANCE_FLOOR, np.inf)
    priors = np.maximum(nk / n, 1e-300)
    keep = ~alive
    for new, old in ((m, mix.m), (sigma, mix.sigma_xx), (A, mix.A), (lam, mix.lam)):
        new[keep] = old[keep]
    return Mixture(priors / priors.sum(), m, sigma, A, lam)


def start_from_responsibilities(data: _Data, r: np.ndarray, lam, A, margin: float,
                                bounds: EigenvalueBounds | None) -> Mixture:
    """The feasible mixture of one constrained M-step from given responsibilities (e.g. EM's).

    Parameters
    ----------
    data : training data
    r : array of shape (N, K), rows summing to 1
    lam, A : arrays of shape (K, d, d)
        Velocity-noise covariances (the metric of the first regressions)
        and regression matrices to start them from (they need not be stable).
    margin : float
    bounds : EigenvalueBounds or None
    """
    k, d = r.shape[1], data.d
    lam = _clip_eigenvalues(np.asarray(lam, dtype=float), _COVARIANCE_FLOOR, np.inf)
    seed = Mixture(np.full(k, 1.0 / k), np.zeros((k, d)), np.tile(np.eye(d), (k, 1, 1)),
                   np.asarray(A, dtype=float), lam)
    return m_step(data, r, seed, margin, bounds)


def solve_em(
    start: Mixture,
    xi: np.ndarray,
    xi_dot: np.ndarray,
    *,
    eigenvalue_bounds: EigenvalueBounds | tuple[float, float] | None = None,
    max_iterations: int = 1000,
    tol: float = DEFAULT_TOL,
    margin: float = DEFAULT_MARGIN,
    verbose: bool = False,
    label: str = "",
) -> tuple[np.ndarray, dict]:
    """Maximise the likelihood (4.17) by constrained EM from a feasible mixture.

    Parameters
    ----------
    start : Mixture
        Feasible (e.g. :func:`start_from_responsibilities` of EM's responsibilities).
    xi, xi_dot : arrays of shape (N, d), attractor at the origin
    eigenvalue_bounds : EigenvalueBounds, (alpha, beta) or None
    max_iterations : int
        Largest number of EM iterations.
    tol : float
        Convergence test: the objective decreased by at most
        ``tol * max(1, |objective|)`` in the last iteration.
    margin : float
        Stability margin: eig(A_k + A_k^T) <= -margin.
    verbose : bool
        Print the objective every 50 iterations.
    label : str
        Prefix of the log lines.

    Returns
    -------
    theta : array of shape (K * block_size(d),), feasible
    info : dict with objective, initial_objective, status ("solved" or
        "iteration limit"), solver_status, success, iterations, evaluations,
        relative_change (the last iteration's decrease / max(1, |objective|)),
        tol, time_s, time_objective_s (E-steps), constraint_violation,
        stability_margin, fallback.
    """
    xi, xi_dot = _check_data(xi, xi_dot)
    bounds = EigenvalueBounds.coerce(eigenvalue_bounds)
    data = _Data(xi, xi_dot)
    t0 = time.perf_counter()
    t_e = 0.0
    mix = start
    multipliers = np.zeros_like(mix.A)
    values = []
    change = np.inf
    converged = False
    for it in range(int(max_iterations) + 1):
        t = time.perf_counter()
        r, lse = _softmax_rows(log_joint_densities(data, mix))
        t_e += time.perf_counter() - t
        values.append(-float(np.mean(lse)))
        if it > 0:
            change = (values[-2] - values[-1]) / max(1.0, abs(values[-1]))
            converged = change <= tol
        if verbose and it % 50 == 0:
            print(f"  {label} EM iteration {it:5d}  objective {values[-1]: .6e}  "
                  f"{time.perf_counter() - t0:6.1f} s", flush=True)
        if converged or it == max_iterations:
            break
        mix = m_step(data, r, mix, margin, bounds, multipliers)
    from seds_drake.training.bounds import program_violation
    from seds_drake.training.parameters import model_stability_margin

    d = data.d
    theta = mix.to_theta(margin)
    iterations = len(values) - 1
    if converged:
        detail = (f"em converged: relative objective change {change:.2g} <= tol {tol:g} "
                  f"after {iterations} iterations")
    else:
        detail = (f"em stopped at the iteration limit ({iterations}); last relative "
                  f"objective change {change:.2g} > tol {tol:g}")
    info = {
        "objective": values[-1],
        "initial_objective": values[0],
        "status": "solved" if converged else "iteration limit",
        "solver_status": detail,
        "success": converged,
        "iterations": iterations,
        "evaluations": len(values),
        "relative_change": float(change),
        "tol": float(tol),
        "time_s": time.perf_counter() - t0,
        "time_objective_s": t_e,
        "constraint_violation": max(
            program_violation(theta, len(mix.priors), d, margin, bounds), 0.0),
        "stability_margin": model_stability_margin(mix.A),
        "fallback": None if converged else (
            "iteration limit reached before the convergence test; the last (feasible) "
            "iterate returned"),
    }
    return theta, info


def start_from_gmm(gmm, xi, xi_dot, margin: float,
                   bounds: EigenvalueBounds | None) -> Mixture:
    """The feasible start of :func:`solve_em`: one constrained M-step from EM's responsibilities.

    Parameters
    ----------
    gmm : GaussianMixtureParams
        k-means -> EM mixture on (xi, xi_dot), attractor at the origin (4.1.2).
    xi, xi_dot : arrays of shape (N, d)
    margin : float
    bounds : EigenvalueBounds or None
    """
    from seds_drake.training.initialisation import _joint_logpdf

    xi, xi_dot = _check_data(xi, xi_dot)
    data = _Data(xi, xi_dot)
    d = data.d
    cov = np.asarray(gmm.covariances, dtype=float)
    logn = np.stack([_joint_logpdf(data.z, gmm.means[i], cov[i]) for i in range(len(cov))],
                    axis=1)
    r, _ = _softmax_rows(np.log(np.maximum(gmm.priors, 1e-300)) + logn)
    sxx, svx, svv = cov[:, :d, :d], cov[:, d:, :d], cov[:, d:, d:]
    A = np.swapaxes(np.linalg.solve(sxx, np.swapaxes(svx, 1, 2)), 1, 2)
    lam = svv - A @ np.swapaxes(svx, 1, 2)
    return start_from_responsibilities(data, r, lam, A, margin, bounds)
