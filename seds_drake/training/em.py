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
of (4.17).  :func:`solve_em` stretches each step towards EM's next mixture
by a factor that grows while that lowers the objective (adaptive
over-relaxation, Salakhutdinov and Roweis 2003; the stretched point is
projected back onto the constraints) and takes EM's own step when it does
not.  The fit ends by EM's convergence test: a plain EM step lowered the
objective (the negative mean log-likelihood (4.17a), the same number as
:func:`~seds_drake.training.objectives.likelihood_objective`) by less than
``tol * max(1, |objective|)``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from seds_drake.training.bounds import EigenvalueBounds, program_violation
from seds_drake.training.objectives import _LOG_2PI, _check_data, _Data
from seds_drake.training.parameters import (
    DEFAULT_MARGIN,
    model_stability_margin,
    pack_parameters,
    unpack_parameters,
)
from seds_drake.training.regression import project_stable, stable_regressions

#: Default convergence tolerance of :func:`solve_em` (relative decrease of the objective).
DEFAULT_TOL = 1e-5

# The regressions keep eig((A + A^T)/2) this fraction below -margin/2, so that
# A = -(R R^T + margin/2 I) + (S - S^T) has a non-singular R.
_SYMMETRIC_INSET = 1e-6
# Without eigenvalue bounds, covariance eigenvalues are floored here (the
# program's units: data scaled to unit RMS), which keeps the likelihood
# bounded when data are noise free or repeat points.
_COVARIANCE_FLOOR = 1e-8
# ... and never below this fraction of a covariance's largest eigenvalue.
_CONDITION_FLOOR = 1e-12
# A Gaussian whose total responsibility falls below this keeps its parameters.
_MIN_WEIGHT = 1e-10
# Adaptive over-relaxation (Salakhutdinov and Roweis 2003): the step from the
# current mixture to EM's next one is stretched by omega, which grows by this
# factor after every step that lowers the objective and falls back to 1 (EM's
# own step) after one that does not.
_OVER_RELAXATION_GROWTH = 1.5
_OVER_RELAXATION_MAX = 16.0

#: Iterations every start of :func:`solve_em` runs before the best one goes on.
RACE_ITERATIONS = 20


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
    """(K, N) ``log pi_k + log N(xi_n | m_k, Sigma_xx^k) + log N(xi_dot_n | A_k xi_n, Lambda_k)``.

    The quadratic form in z = (xi, xi_dot) of each Gaussian, its linear
    term in xi and its constant are one weight row on ``data.features``,
    so all K N terms are one matrix product.  Gaussians are rows, so that
    the softmax over them runs along contiguous memory.
    """
    k, d = mix.m.shape
    P, logdet_p = _inverse_and_logdet(mix.sigma_xx)
    Li, logdet_l = _inverse_and_logdet(mix.lam)
    LiA = Li @ mix.A
    Q = np.empty((k, 2 * d, 2 * d))  # the precision of z, only its upper triangle is read
    Q[:, :d, :d] = np.swapaxes(mix.A, 1, 2) @ LiA + P
    Q[:, :d, d:] = -np.swapaxes(LiA, 1, 2)
    Q[:, d:, d:] = Li
    pm = np.einsum("kij,kj->ki", P, mix.m)
    const = (np.log(mix.priors) - 0.5 * np.sum(pm * mix.m, axis=1)
             - 0.5 * (logdet_p + logdet_l) - d * _LOG_2PI)
    i, j = data.pairs
    weights = np.empty((k, data.features.shape[1]))
    weights[:, :len(i)] = data.pair_weights * Q[:, i, j]
    weights[:, len(i):len(i) + d] = pm
    weights[:, -1] = const
    return weights @ data.features.T


def _responsibilities(logits: np.ndarray) -> tuple[np.ndarray, float]:
    """Softmax over the Gaussians (axis 0) of ``logits`` (K, N), in place; the mean log-sum-exp."""
    top = logits.max(axis=0)
    logits -= top
    # Clipping keeps exp out of the denormal range (slow, and below 1e-130 anyway).
    np.maximum(logits, -300.0, out=logits)
    np.exp(logits, out=logits)
    total = logits.sum(axis=0)
    logits /= total
    return logits, float(np.mean(top) + np.mean(np.log(total)))


def _clip_eigenvalues(S: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Symmetric S with its eigenvalues clipped into [lo, hi].

    The lower limit is at least 1e-12 of the largest eigenvalue, so that the
    result stays positive definite to round-off (a Cholesky factor exists).
    """
    lam, V = np.linalg.eigh(_symmetric(S))
    lo = np.maximum(lo, _CONDITION_FLOOR * lam[:, -1:])
    return _symmetric((V * np.clip(lam, lo, hi)[:, None, :]) @ np.swapaxes(V, 1, 2))


def _eigenvalue_limits(bounds: EigenvalueBounds | None) -> tuple[float, float]:
    """The interval EM keeps the eigenvalues of every Sigma_xx^k in."""
    if bounds is None:
        return _COVARIANCE_FLOOR, np.inf
    return bounds.inset(_SYMMETRIC_INSET)


def _sym_max(margin: float) -> float:
    """The bound EM keeps the eigenvalues of every (A_k + A_k^T)/2 under."""
    return -0.5 * margin * (1.0 + _SYMMETRIC_INSET)


def _over_relaxed(mix: Mixture, step_to: Mixture, omega: float, limits: tuple[float, float],
                  sym_max: float) -> Mixture:
    """``mix + omega (step_to - mix)``, projected back onto the constraints of (4.17).

    Log-priors, means and covariances move linearly; Sigma_xx is clipped
    into the eigenvalue limits, A onto the stable set (:func:`project_stable`)
    and Lambda above the floor, so the point is feasible for any omega.
    """
    def towards(a, b):
        return a + omega * (b - a)

    log_priors = towards(np.log(mix.priors), np.log(step_to.priors))
    priors = np.exp(log_priors - log_priors.max())
    return Mixture(
        priors / priors.sum(),
        towards(mix.m, step_to.m),
        _clip_eigenvalues(towards(mix.sigma_xx, step_to.sigma_xx), *limits),
        project_stable(towards(mix.A, step_to.A), sym_max),
        _clip_eigenvalues(towards(mix.lam, step_to.lam), _COVARIANCE_FLOOR, np.inf),
    )


def m_step(data: _Data, r: np.ndarray, mix: Mixture, margin: float,
           bounds: EigenvalueBounds | None, multipliers: np.ndarray | None = None) -> Mixture:
    """The constrained M-step: the maximiser of each block given the responsibilities r (K, N).

    ``mix`` supplies the regression metric (its Lambda_k), the start of the
    regressions and the parameters of Gaussians that have lost all their
    weight; ``multipliers`` (K, d, d) carries the regressions' ADMM
    multipliers from one M-step to the next (updated in place).
    """
    n, d = data.n, data.d
    k = r.shape[0]
    sums = r @ data.features  # sum_n r_nk (z_i z_j, xi, 1)
    nk = sums[:, -1]
    alive = nk > _MIN_WEIGHT * n
    w = np.where(alive, nk, 1.0)
    i, j = data.pairs
    G = np.empty((k, 2 * d, 2 * d))
    G[:, i, j] = sums[:, :len(i)]
    G[:, j, i] = sums[:, :len(i)]
    G /= w[:, None, None]
    m = sums[:, len(i):len(i) + d] / w[:, None]
    gxx, gvx, gvv = G[:, :d, :d], G[:, d:, :d], G[:, d:, d:]
    sigma = _clip_eigenvalues(gxx - np.einsum("ki,kj->kij", m, m), *_eigenvalue_limits(bounds))
    lam_inv, _ = _inverse_and_logdet(mix.lam)
    if multipliers is None:
        multipliers = np.zeros_like(mix.A)
    A = stable_regressions(mix.A, lam_inv, gxx, gvx, _sym_max(margin), multipliers)
    Agvx = A @ np.swapaxes(gvx, 1, 2)
    resid = gvv - Agvx - np.swapaxes(Agvx, 1, 2) + A @ gxx @ np.swapaxes(A, 1, 2)
    lam = _clip_eigenvalues(resid, _COVARIANCE_FLOOR, np.inf)
    priors = np.maximum(nk / n, 1e-300)
    keep = ~alive
    for new, old in ((m, mix.m), (sigma, mix.sigma_xx), (A, mix.A), (lam, mix.lam)):
        new[keep] = old[keep]
    return Mixture(priors / priors.sum(), m, sigma, A, lam)


class _Run:
    """One EM run: its mixture, responsibilities, objective and over-relaxation state."""

    def __init__(self, data: _Data, start: Mixture, margin: float,
                 bounds: EigenvalueBounds | None):
        self.data, self.margin, self.bounds = data, margin, bounds
        self.limits = _eigenvalue_limits(bounds)
        self.sym_max = _sym_max(margin)
        self.mix = start
        self.multipliers = np.zeros_like(start.A)
        self.omega = 1.0
        self.t_e = self.t_m = 0.0
        self.e_steps = self.rejected = 0
        self.r, self.value = self._e_step(start)
        self.values = [self.value]
        self.change = np.inf
        self.converged = False

    @property
    def iterations(self) -> int:
        return len(self.values) - 1

    def _e_step(self, mix: Mixture) -> tuple[np.ndarray, float]:
        t = time.perf_counter()
        r, mean_lse = _responsibilities(log_joint_densities(self.data, mix))
        self.t_e += time.perf_counter() - t
        self.e_steps += 1
        return r, -mean_lse

    def step(self, tol: float) -> None:
        """One EM iteration (over-relaxed when that lowers the objective)."""
        t = time.perf_counter()
        plain = m_step(self.data, self.r, self.mix, self.margin, self.bounds, self.multipliers)
        self.t_m += time.perf_counter() - t
        relaxed = self.omega > 1.0
        candidate = plain
        if relaxed:
            candidate = _over_relaxed(self.mix, plain, self.omega, self.limits, self.sym_max)
        r, value = self._e_step(candidate)
        if relaxed and not value < self.value:
            # The over-relaxed step did not lower the objective: take EM's.
            self.omega, self.rejected, relaxed = 1.0, self.rejected + 1, False
            candidate = plain
            r, value = self._e_step(plain)
        else:
            self.omega = min(self.omega * _OVER_RELAXATION_GROWTH, _OVER_RELAXATION_MAX)
        self.change = (self.value - value) / max(1.0, abs(value))
        self.mix, self.r, self.value = candidate, r, value
        self.values.append(value)
        # The test is EM's own: only a plain EM step that gains less than tol
        # ends the fit (a small over-relaxed gain makes the next step plain).
        self.converged = self.change <= tol and not relaxed
        if self.change <= tol and relaxed:
            self.omega = 1.0


def solve_em(
    start: Mixture | Sequence[Mixture],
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
    """Maximise the likelihood (4.17) by constrained EM from a feasible mixture (or several).

    With several starts, each runs for up to :data:`RACE_ITERATIONS`
    iterations and the one with the lowest objective then goes on alone:
    EM's local optimum depends on the start, and after that many
    iterations the order of the starts rarely changes any more.

    Parameters
    ----------
    start : Mixture or sequence of Mixture
        Feasible, e.g. :func:`start_from_gmm` or the feasible start of
        :func:`~seds_drake.training.initialisation.feasible_start`
        (``Mixture.from_theta``).
    xi, xi_dot : arrays of shape (N, d), attractor at the origin
    eigenvalue_bounds : EigenvalueBounds, (alpha, beta) or None
    max_iterations : int
        Largest number of EM iterations of the run that is kept (accepted
        steps; a rejected over-relaxed step costs one more E-step).
    tol : float
        Convergence test: a plain EM step decreased the objective by at most
        ``tol * max(1, |objective|)``.
    margin : float
        Stability margin: eig(A_k + A_k^T) <= -margin.
    verbose : bool
        Print the objective every 50 iterations.
    label : str
        Prefix of the log lines.

    Returns
    -------
    theta : array of shape (K * block_size(d),), feasible
    info : dict with objective, initial_objective (of the kept run's start),
        start (its index), status ("solved" or "iteration limit"),
        solver_status, success, iterations, evaluations and m_steps (E- and
        M-steps of all runs), rejected_over_relaxations, relative_change (the last
        iteration's decrease / max(1, |objective|)), tol, time_s,
        time_objective_s (E-steps, which evaluate the objective),
        time_m_step_s, constraint_violation, stability_margin, fallback.
    """
    xi, xi_dot = _check_data(xi, xi_dot)
    bounds = EigenvalueBounds.coerce(eigenvalue_bounds)
    data = _Data(xi, xi_dot)
    starts = [start] if isinstance(start, Mixture) else list(start)
    t0 = time.perf_counter()
    runs = [_Run(data, s, margin, bounds) for s in starts]
    if len(runs) > 1:
        for _ in range(min(RACE_ITERATIONS, int(max_iterations))):
            for run in runs:
                if not run.converged:
                    run.step(tol)
    index = int(np.argmin([run.value for run in runs]))
    run = runs[index]
    while not run.converged and run.iterations < max_iterations:
        run.step(tol)
        if verbose and run.iterations % 50 == 0:
            print(f"  {label} EM iteration {run.iterations:5d}  objective {run.value: .6e}  "
                  f"{time.perf_counter() - t0:6.1f} s", flush=True)
    theta = run.mix.to_theta(margin)
    if run.converged:
        detail = (f"em converged: relative objective change {run.change:.2g} <= tol {tol:g} "
                  f"after {run.iterations} iterations")
    else:
        detail = (f"em stopped at the iteration limit ({run.iterations}); last relative "
                  f"objective change {run.change:.2g} > tol {tol:g}")
    info = {
        "objective": run.value,
        "initial_objective": run.values[0],
        "start": index,
        "status": "solved" if run.converged else "iteration limit",
        "solver_status": detail,
        "success": run.converged,
        "iterations": run.iterations,
        "evaluations": sum(r.e_steps for r in runs),
        "m_steps": sum(r.iterations for r in runs),
        "rejected_over_relaxations": run.rejected,
        "relative_change": float(run.change),
        "tol": float(tol),
        "time_s": time.perf_counter() - t0,
        "time_objective_s": sum(r.t_e for r in runs),
        "time_m_step_s": sum(r.t_m for r in runs),
        "constraint_violation": max(
            program_violation(theta, len(run.mix.priors), data.d, margin, bounds), 0.0),
        "stability_margin": model_stability_margin(run.mix.A),
        "fallback": None if run.converged else (
            "iteration limit reached before the convergence test; the last (feasible) "
            "iterate returned"),
    }
    return theta, info


def start_from_gmm(gmm, xi, xi_dot, margin: float,
                   bounds: EigenvalueBounds | None) -> Mixture:
    """EM's own start: one constrained M-step from the responsibilities of the EM mixture.

    The regressions of that first step are fitted in the metric of EM's
    conditional covariances of xi_dot given xi, from EM's (generally
    unstable) A_k.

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
    logits = np.stack([np.log(max(gmm.priors[i], 1e-300))
                       + _joint_logpdf(data.z, gmm.means[i], cov[i]) for i in range(len(cov))])
    r, _ = _responsibilities(logits)
    sxx, svx, svv = cov[:, :d, :d], cov[:, d:, :d], cov[:, d:, d:]
    A = np.swapaxes(np.linalg.solve(sxx, np.swapaxes(svx, 1, 2)), 1, 2)
    lam = _clip_eigenvalues(svv - A @ np.swapaxes(svx, 1, 2), _COVARIANCE_FLOOR, np.inf)
    k = len(cov)
    seed = Mixture(np.full(k, 1.0 / k), np.zeros((k, d)), np.tile(np.eye(d), (k, 1, 1)), A, lam)
    return m_step(data, r, seed, margin, bounds)
