"""Tests of the constrained EM (seds_drake.training.em) and of the KKT error of a result."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from seds_drake.ds.rollout import rollout
from seds_drake.ds.seds import random_stable_seds
from seds_drake.training import em, regression
from seds_drake.training.bounds import EigenvalueBounds, program_violation
from seds_drake.training.initialisation import feasible_start
from seds_drake.training.objectives import _Data, likelihood_objective
from seds_drake.training.optimality import kkt_error
from seds_drake.training.parameters import block_size

MARGIN = 0.01


def _demo_data(dim=2, seed=0):
    """Noisy trajectories of a random stable SEDS (as tests/test_training.py)."""
    model = random_stable_seds(3, dim, rng=seed)
    rng = np.random.default_rng(seed)
    starts = rng.uniform(-1.0, 1.0, size=(3, dim))
    x = rollout(model, starts, dt=0.02, n_steps=60).x.reshape(-1, dim)
    v = model.predict(x)
    return x, v + 0.01 * rng.normal(size=v.shape)


def _start(x, v, k, bounds=None, margin=MARGIN):
    theta = feasible_start(x, v, k, 0, margin=margin, eigenvalue_bounds=bounds,
                           regressions=("local",))
    return em.Mixture.from_theta(theta, k, x.shape[1], margin)


def _feasible(mix: em.Mixture, margin: float, bounds: EigenvalueBounds | None) -> bool:
    theta = mix.to_theta(margin)
    return program_violation(theta, len(mix.priors), mix.m.shape[1], margin, bounds) <= 0


def test_mixture_and_decision_vector_round_trip():
    x, v = _demo_data(dim=3, seed=1)
    mix = _start(x, v, 3)
    back = em.Mixture.from_theta(mix.to_theta(MARGIN), 3, 3, MARGIN)
    for name in ("priors", "m", "sigma_xx", "A", "lam"):
        np.testing.assert_allclose(getattr(back, name), getattr(mix, name), rtol=1e-10,
                                   atol=1e-13)


@pytest.mark.parametrize("dim", [2, 3])
def test_log_joint_densities_are_the_likelihood_terms(dim):
    x, v = _demo_data(dim=dim, seed=2)
    mix = _start(x, v, 3)
    logits = em.log_joint_densities(_Data(x, v), mix)  # (K, N)
    z = np.hstack([x, v])
    means = np.hstack([mix.m, np.einsum("kij,kj->ki", mix.A, mix.m)])
    for k in range(3):
        A, sxx = mix.A[k], mix.sigma_xx[k]
        cov = np.block([[sxx, sxx @ A.T], [A @ sxx, A @ sxx @ A.T + mix.lam[k]]])
        expected = np.log(mix.priors[k]) + multivariate_normal(means[k], cov).logpdf(z)
        np.testing.assert_allclose(logits[k], expected, rtol=1e-9, atol=1e-9)
    r, mean_lse = em._responsibilities(logits.copy())
    np.testing.assert_allclose(r.sum(axis=0), 1.0)
    value = likelihood_objective(mix.to_theta(MARGIN), x, v, 3, MARGIN)[0]
    np.testing.assert_allclose(-mean_lse, value, rtol=1e-12)


def test_m_step_is_monotone_feasible_and_exact_where_closed_form():
    x, v = _demo_data(dim=2, seed=3)
    bounds = EigenvalueBounds(0.02, 2.0)
    data = _Data(x, v)
    mix = _start(x, v, 3, bounds)
    multipliers = np.zeros_like(mix.A)
    values = []
    for _ in range(30):
        r, mean_lse = em._responsibilities(em.log_joint_densities(data, mix))
        values.append(-mean_lse)
        new = em.m_step(data, r, mix, MARGIN, bounds, multipliers)
        # priors and means are the weighted ones (4.17b d, e), Sigma_xx the clipped scatter
        nk = r.sum(axis=1)
        np.testing.assert_allclose(new.priors, nk / nk.sum(), rtol=1e-12)
        np.testing.assert_allclose(new.m, (r @ x) / nk[:, None], rtol=1e-10, atol=1e-12)
        for k in range(3):
            dx = x - new.m[k]
            scatter = (r[k][:, None] * dx).T @ dx / nk[k]
            lam, V = np.linalg.eigh(scatter)
            clipped = (V * np.clip(lam, *bounds.inset(1e-6))) @ V.T
            np.testing.assert_allclose(new.sigma_xx[k], clipped, rtol=1e-9, atol=1e-12)
        assert _feasible(new, MARGIN, bounds)
        mix = new
    assert np.all(np.diff(values) <= 1e-12)  # EM never raises the objective
    assert values[-1] < values[0] - 0.1


def test_over_relaxed_point_is_feasible_for_any_factor():
    x, v = _demo_data(dim=3, seed=4)
    bounds = EigenvalueBounds(0.01, 1.0)
    data = _Data(x, v)
    mix = _start(x, v, 3, bounds)
    r, _ = em._responsibilities(em.log_joint_densities(data, mix))
    nxt = em.m_step(data, r, mix, MARGIN, bounds)
    limits = em._eigenvalue_limits(bounds)
    for omega in (1.0, 3.0, 16.0, 1e3):
        point = em._over_relaxed(mix, nxt, omega, limits, em._sym_max(MARGIN))
        assert _feasible(point, MARGIN, bounds)
        np.testing.assert_allclose(point.priors.sum(), 1.0)
    same = em._over_relaxed(mix, nxt, 1.0, limits, em._sym_max(MARGIN))
    np.testing.assert_allclose(same.A, nxt.A, atol=1e-12)


@pytest.mark.parametrize("bounds", [None, EigenvalueBounds(0.02, 2.0)])
def test_solve_em_converges_to_a_kkt_point(bounds):
    x, v = _demo_data(dim=2, seed=5)
    k = 3
    start = _start(x, v, k, bounds)
    theta, info = em.solve_em(start, x, v, eigenvalue_bounds=bounds, margin=MARGIN, tol=1e-10,
                              max_iterations=5000)
    assert info["status"] == "solved" and info["success"] and info["fallback"] is None
    assert info["relative_change"] <= 1e-10 and info["constraint_violation"] == 0.0
    assert info["objective"] < info["initial_objective"]
    assert info["stability_margin"] <= -MARGIN
    np.testing.assert_allclose(info["objective"], likelihood_objective(theta, x, v, k, MARGIN)[0],
                               rtol=1e-12)
    start_error = kkt_error(start.to_theta(MARGIN), x, v, k, MARGIN, bounds)
    error = kkt_error(theta, x, v, k, MARGIN, bounds)
    # measured: 1.7-4.7 at the start, 1e-5 at the end
    assert error < 1e-4 < 1e-2 < start_error


def test_solve_em_reports_the_iteration_limit():
    x, v = _demo_data(dim=2, seed=6)
    theta, info = em.solve_em(_start(x, v, 3), x, v, margin=MARGIN, tol=1e-14, max_iterations=3)
    assert info["status"] == "iteration limit" and not info["success"]
    assert info["iterations"] == 3 and "iteration limit" in info["fallback"]
    assert theta.shape == (3 * block_size(2),)


def test_kkt_error_counts_the_bound_multipliers():
    # At an EM solution with eigenvalues at the lower bound, the gradient with
    # respect to those B entries is held by the bounds: without them it is not.
    x, v = _demo_data(dim=2, seed=7)
    bounds = EigenvalueBounds(0.08, 8.0)
    theta, _ = em.solve_em(_start(x, v, 3, bounds), x, v, eigenvalue_bounds=bounds,
                           margin=MARGIN, tol=1e-11, max_iterations=5000)
    sigma = em.Mixture.from_theta(theta, 3, 2, MARGIN).sigma_xx
    assert np.linalg.eigvalsh(sigma).min() < bounds.alpha * 1.001  # a bound is active
    with_bounds = kkt_error(theta, x, v, 3, MARGIN, bounds)
    without = kkt_error(theta, x, v, 3, MARGIN, None)
    grad = likelihood_objective(theta, x, v, 3, MARGIN)[1]
    assert without == pytest.approx(np.abs(grad).max())
    assert with_bounds < 1e-3 * without


def test_numpy_regressions_match_the_compiled_ones():
    rng = np.random.default_rng(8)
    k, d = 5, 3
    m = rng.normal(size=(k, d, d))
    lam_inv = m @ np.swapaxes(m, 1, 2) + 0.1 * np.eye(d)
    g = rng.normal(size=(k, d, d))
    gxx = g @ np.swapaxes(g, 1, 2) + 0.1 * np.eye(d)
    gvx = (rng.normal(size=(k, d, d)) + np.eye(d)) @ gxx
    a0 = regression.project_stable(rng.normal(size=(k, d, d)), -0.2)
    mult_c = np.zeros((k, d, d))
    compiled = regression.stable_regressions(a0, lam_inv, gxx, gvx, -0.2, mult_c, n_iter=40,
                                             tol=0.0)
    mult_n = np.zeros((k, d, d))
    numpy = regression._stable_regressions_numpy(a0, lam_inv, gxx, gvx, -0.2, 40, 0.0, mult_n)
    np.testing.assert_allclose(numpy, compiled, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(mult_n, mult_c, rtol=1e-8, atol=1e-10)
