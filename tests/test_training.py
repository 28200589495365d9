"""Tests of SEDS training (seds_drake.training): gradients, constraints, feasibility, fallback."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from seds_drake.ds.rollout import rollout
from seds_drake.ds.seds import SEDS, random_stable_seds
from seds_drake.training import fit as fit_module
from seds_drake.training import solve as solve_module
from seds_drake.training.bounds import (
    BETA_OVER_ALPHA,
    EigenvalueBounds,
    _clip_into_bounds,
    eigenvalue_bound_constraint,
)
from seds_drake.training.fit import FitSettings, fit_seds
from seds_drake.training.gmm import GaussianMixtureParams, fit_initial_gmm
from seds_drake.training.initialisation import (
    feasible_start,
    fit_stable_regressions,
    initial_theta,
    make_feasible,
    project_stable,
)
from seds_drake.training.objectives import likelihood_objective, mse_objective
from seds_drake.training.parameters import (
    DEFAULT_MARGIN,
    _chol_from_vech,
    _chol_vech,
    _offsets,
    block_size,
    model_stability_margin,
    pack_parameters,
    stable_matrix,
    unpack_parameters,
)
from seds_drake.training.solve import _autodiff_wrap, _is_identity_seed, solve_program


def _fd_jacobian(f, x, h=1e-6):
    cols = [
        (np.atleast_1d(f(x + h * e)) - np.atleast_1d(f(x - h * e))) / (2 * h)
        for e in np.eye(x.size)
    ]
    return np.squeeze(np.stack(cols, axis=-1))


def _demo_data(dim=2, n_demos=3, n_per=60, seed=0, attractor=None):
    """Trajectories of a random stable SEDS: data a SEDS can fit, with known starts."""
    model = random_stable_seds(3, dim, rng=seed, attractor=attractor)
    rng = np.random.default_rng(seed)
    x_star = model.attractor_
    starts = x_star + rng.uniform(-1.0, 1.0, size=(n_demos, dim))
    ro = rollout(model, starts, dt=0.02, n_steps=n_per)
    x = ro.x.reshape(-1, dim)
    v = model.predict(x)
    return x, v + 0.01 * rng.normal(size=v.shape), starts, x_star


MARGIN = 0.01


def _random_factors(k, d, rng):
    """Random parameterisation factors: B, C with diagonals away from zero."""
    def tri(strict=False, diag=None):
        M = np.tril(0.4 * rng.normal(size=(k, d, d)), -1 if strict else 0)
        if diag is not None:
            M[:, np.arange(d), np.arange(d)] = diag + 0.3 * rng.random((k, d))
        return M

    return (rng.dirichlet(np.ones(k)), 0.5 * rng.normal(size=(k, d)), tri(diag=0.8), tri(),
            tri(strict=True), tri(diag=0.7))


def _random_theta(k, d, seed=0):
    """A random mixture whose Gaussians all overlap the random data (no responsibility ~ 0)."""
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(80, d))
    v = rng.normal(size=(80, d))
    theta = pack_parameters(*_random_factors(k, d, rng))
    return theta, x, v


# ---------------------------------------------------------------- packing


def test_pack_unpack_round_trip_and_implicit_constraints():
    rng = np.random.default_rng(1)
    k, d = 4, 3
    priors, m, B, R, S, C = _random_factors(k, d, rng)
    theta = pack_parameters(priors, m, B, R, S, C)
    assert theta.shape == (k * block_size(d),) and block_size(3) == 25
    u = unpack_parameters(theta, k, d, MARGIN)
    np.testing.assert_allclose(u.priors, priors, rtol=1e-12)
    for name, M in (("B", B), ("R", R), ("S", S), ("C", C)):
        np.testing.assert_allclose(getattr(u, name), M)
    np.testing.assert_allclose(pack_parameters(u.priors, u.m, u.B, u.R, u.S, u.C), theta)
    # the joint covariance is SPD and its blocks give back A (4.5) and the Schur complement
    assert np.linalg.eigvalsh(u.sigma).min() > 0
    sxx, syx = u.sigma[:, :d, :d], u.sigma[:, d:, :d]
    for i in range(k):
        A = syx[i] @ np.linalg.inv(sxx[i])
        np.testing.assert_allclose(u.A[i], A, rtol=1e-9, atol=1e-12)
        schur = u.sigma[i, d:, d:] - syx[i] @ np.linalg.solve(sxx[i], syx[i].T)
        np.testing.assert_allclose(schur, C[i] @ C[i].T, rtol=1e-9, atol=1e-12)
        # velocity mean from b_k = -A_k x*: mu_dx = A (mu_x - x*)
        np.testing.assert_allclose(u.means[i, d:], A @ m[i], rtol=1e-9, atol=1e-12)
    # log-priors are recovered by softmax: a shift of all of them changes nothing
    shifted = theta.reshape(k, -1).copy()
    shifted[:, 0] += 3.0
    np.testing.assert_allclose(unpack_parameters(shifted.ravel(), k, d, MARGIN).priors, priors)


def test_stability_holds_by_construction_for_any_parameters():
    rng = np.random.default_rng(2)
    for d in (2, 3):
        theta = 5.0 * rng.normal(size=50 * block_size(d))  # wild values, 50 Gaussians
        u = unpack_parameters(theta, 50, d, MARGIN)
        lam = np.linalg.eigvalsh(u.A + np.swapaxes(u.A, 1, 2))
        assert lam.max() <= -MARGIN * (1 - 1e-12)
        assert model_stability_margin(u.A) < 0
    # and every A whose symmetric part is <= -margin/2 is reached (through initial_theta)
    A = np.array([[[-2.0, 3.0], [-1.0, -1.5]]])
    assert np.linalg.eigvalsh(A[0] + A[0].T).max() < -MARGIN
    sxx = np.array([[[0.5, 0.1], [0.1, 0.3]]])
    lam = 0.2 * np.eye(2)[None]
    cov = np.block([[sxx, sxx @ np.swapaxes(A, 1, 2)], [A @ sxx, A @ sxx @ A[0].T + lam]])
    gmm = GaussianMixtureParams(np.ones(1), np.zeros((1, 4)), cov)
    u = unpack_parameters(initial_theta(gmm, np.zeros(2), MARGIN), 1, 2, MARGIN)
    np.testing.assert_allclose(u.A, A, atol=1e-12)
    np.testing.assert_allclose(u.sigma, cov, atol=1e-12)


def test_unpack_rejects_bad_theta():
    with pytest.raises(ValueError, match="shape"):
        unpack_parameters(np.zeros(5), 2, 2, MARGIN)
    theta = np.full(2 * block_size(2), np.nan)
    with pytest.raises(ValueError, match="NaN"):
        unpack_parameters(theta, 2, 2, MARGIN)
    with pytest.raises(ValueError, match="triangular"):
        pack_parameters(np.ones(1), np.zeros((1, 2)), np.ones((1, 2, 2)), np.eye(2)[None],
                        np.zeros((1, 2, 2)), np.eye(2)[None])


# ---------------------------------------------------------------- gradients


@pytest.mark.parametrize("objective", ["likelihood", "mse"])
@pytest.mark.parametrize("dim", [2, 3])
def test_objective_gradient_matches_central_differences(objective, dim):
    fun = likelihood_objective if objective == "likelihood" else mse_objective
    theta, x, v = _random_theta(3, dim, seed=dim)
    value, grad = fun(theta, x, v, 3, MARGIN)
    num = _fd_jacobian(lambda t: fun(t, x, v, 3, MARGIN)[0], theta)
    assert np.isfinite(value)
    np.testing.assert_allclose(grad, num, rtol=1e-5, atol=1e-6 * np.abs(num).max())


def test_likelihood_value_matches_scipy_mixture_density():
    from scipy.stats import multivariate_normal

    theta, x, v = _random_theta(3, 2, seed=5)
    u = unpack_parameters(theta, 3, 2, MARGIN)
    z = np.hstack([x, v])
    dens = sum(
        u.priors[i] * multivariate_normal(u.means[i], u.sigma[i]).pdf(z) for i in range(3)
    )
    value, _ = likelihood_objective(theta, x, v, 3, MARGIN)
    np.testing.assert_allclose(value, -np.mean(np.log(dens)), rtol=1e-10)


def test_mse_value_matches_a_loop_over_points():
    theta, x, v = _random_theta(3, 2, seed=6)
    u = unpack_parameters(theta, 3, 2, MARGIN)
    err = 0.0
    for xn, vn in zip(x, v, strict=True):
        dens = np.array(
            [
                u.priors[i]
                * np.exp(-0.5 * (xn - u.m[i]) @ np.linalg.solve(u.sigma[i, :2, :2], xn - u.m[i]))
                / np.sqrt(np.linalg.det(2 * np.pi * u.sigma[i, :2, :2]))
                for i in range(3)
            ]
        )
        h = dens / dens.sum()
        f = sum(h[i] * u.A[i] @ xn for i in range(3))
        err += np.sum((f - vn) ** 2)
    value, _ = mse_objective(theta, x, v, 3, MARGIN)
    np.testing.assert_allclose(value, err / len(x), rtol=1e-10)


@pytest.mark.parametrize("dim", [2, 3])
def test_eigenvalue_bound_constraint_values_and_jacobian(dim):
    theta, _, _ = _random_theta(2, dim, seed=8)
    p = block_size(dim)
    vech_b = theta[p:][_offsets(dim)["B"]]  # second Gaussian's B
    lam, jac = eigenvalue_bound_constraint(vech_b)
    u = unpack_parameters(theta, 2, dim, MARGIN)
    np.testing.assert_allclose(lam, np.linalg.eigvalsh(u.sigma[1, :dim, :dim]), rtol=1e-10)
    num = _fd_jacobian(lambda t: eigenvalue_bound_constraint(t)[0], vech_b)
    np.testing.assert_allclose(jac, num, rtol=1e-6, atol=1e-8)


def test_eigenvalue_bounds_value_object():
    b = EigenvalueBounds.from_alpha(1e-3)
    assert BETA_OVER_ALPHA == 100.0 and b.as_tuple() == (1e-3, 100.0 * 1e-3)
    assert EigenvalueBounds.coerce((1e-3, 0.1)) == b and EigenvalueBounds.coerce(b) is b
    assert EigenvalueBounds.coerce(None) is None
    np.testing.assert_allclose(b.scaled(0.5).as_tuple(), (4e-3, 0.4))  # eigenvalues / sx^2
    lam = np.array([1e-4, 0.05, 1.0])
    inside = b.clip(lam, 0.0)
    np.testing.assert_array_equal(inside, [1e-3, 0.05, 0.1])
    assert b.violation(inside) <= 0
    np.testing.assert_allclose(b.violation(lam), (1.0 - 0.1) / 0.1)
    b.check(inside)
    with pytest.raises(RuntimeError, match="bounds"):
        b.check(lam)
    lo, hi = b.program_limits(3)
    assert lo.shape == hi.shape == (3,) and np.all(lo > b.alpha) and np.all(hi < b.beta)
    start_lo, start_hi = b.inset(1e-3)
    assert lo[0] < start_lo and start_hi < hi[0]  # the feasible start is inside the limits
    with pytest.raises(ValueError, match="pair"):
        EigenvalueBounds.coerce(1.0)
    with pytest.raises(ValueError, match="alpha < beta"):
        EigenvalueBounds(0.1, 1e-3)
    from seds_drake.core import constants

    assert constants.EIGENVALUE_UPPER_M2 == EigenvalueBounds.from_alpha(
        constants.EIGENVALUE_LOWER_M2).beta


def test_fit_settings_validate_once_and_scale():
    s = FitSettings(n_components=3, eigenvalue_bounds=(0.02, 2.0), margin=0.01, n_restarts=2,
                    random_state=4)
    assert s.eigenvalue_bounds == EigenvalueBounds(0.02, 2.0) and s.seeds() == [4, 5]
    scaled = s.scaled(2.0, 0.5)
    np.testing.assert_allclose(scaled.margin, 0.01 * 2.0 / 0.5)
    np.testing.assert_allclose(scaled.eigenvalue_bounds.as_tuple(), (0.005, 0.5))
    assert scaled.n_components == 3 and scaled.solver_options == {}
    with pytest.raises(ValueError, match="unknown solver"):
        FitSettings(solver="fmincon")
    # it rejects rather than converts (its docstring's promise)
    for field, value, message in (("n_components", 2.5, "n_components must be an integer"),
                                  ("max_iterations", "10", "max_iterations must be an integer"),
                                  ("verbose", 1, "verbose must be true or false"),
                                  ("tol", -1.0, "tol"), ("solver_options", [], "solver_options")):
        with pytest.raises(ValueError, match=message):
            FitSettings(**{field: value})
    assert FitSettings(solver_options=None).solver_options == {}


def test_fit_seds_takes_bounds_as_a_pair_or_an_object():
    x, v, _, _ = _demo_data(dim=2, seed=7)
    kw = dict(n_components=2, solver="nlopt", max_iterations=20)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        pair = fit_seds(x, v, eigenvalue_bounds=(0.02, 2.0), **kw)
        obj = fit_seds(x, v, eigenvalue_bounds=EigenvalueBounds(0.02, 2.0), **kw)
    np.testing.assert_array_equal(obj.covariances, pair.covariances)
    assert obj.info.eigenvalue_bounds == pair.info.eigenvalue_bounds == (0.02, 2.0)


# ---------------------------------------------------------------- feasible start


def test_make_feasible_gives_stable_bounded_positive_definite_mixture():
    x, v, _, _ = _demo_data(dim=3, seed=2, attractor=[0.5, -0.2, 0.1])
    x_star = np.array([0.5, -0.2, 0.1])
    gmm = fit_initial_gmm(x, v, 4)
    bounds = (0.05, 5.0)
    g = make_feasible(gmm, x_star, margin=0.01, eigenvalue_bounds=bounds, x=x, x_dot=v)
    d = 3
    assert np.all(np.linalg.eigvalsh(g.covariances) > 0)
    A = np.linalg.solve(g.covariances[:, :d, :d], g.covariances[:, :d, d:]).transpose(0, 2, 1)
    assert model_stability_margin(A) <= -0.02 + 1e-12
    lam = np.linalg.eigvalsh(g.covariances[:, :d, :d])
    assert lam.min() >= bounds[0] and lam.max() <= bounds[1]
    # attractor constraint (4.17b a): mu_dx = A (mu_x - x*)
    b = g.means[:, d:] - np.einsum("kij,kj->ki", A, g.means[:, :d])
    np.testing.assert_allclose(b, -A @ x_star, atol=1e-10)
    np.testing.assert_allclose(g.priors.sum(), 1.0)


def test_project_stable_is_the_nearest_matrix_of_the_set():
    rng = np.random.default_rng(7)
    A = rng.normal(size=(5, 3, 3))
    P = project_stable(A, -0.1)
    assert np.linalg.eigvalsh(P + P.transpose(0, 2, 1)).max() <= -0.2 + 1e-12
    np.testing.assert_allclose(project_stable(P, -0.1), P, atol=1e-12)  # idempotent
    # brute force: no random member of the set is closer than the projection
    for i in range(5):
        d_best = np.linalg.norm(A[i] - P[i])
        for _ in range(300):
            Q = project_stable(P[i] + 0.3 * rng.normal(size=(3, 3)), -0.1)
            assert np.linalg.norm(A[i] - Q) >= d_best - 1e-12
    with pytest.raises(ValueError, match="square"):
        project_stable(np.ones((2, 3)), -0.1)


def _stable_lsq_reference(x, v, w, sym_max, joint):
    """Same convex problems solved by L-BFGS over the stable-by-construction parameterisation."""
    from scipy.optimize import minimize

    n, d = x.shape
    k = w.shape[1]
    rows, cols = np.tril_indices(d)
    srows, scols = np.tril_indices(d, -1)
    nr, ns = len(rows), len(srows)

    def mats(p):
        p = p.reshape(k, nr + ns)
        R = np.zeros((k, d, d))
        S = np.zeros((k, d, d))
        R[:, rows, cols] = p[:, :nr]
        S[:, srows, scols] = p[:, nr:]
        return stable_matrix(R, S, -2.0 * sym_max)

    def cost(p):
        A = mats(p)
        pred = np.einsum("kij,nj->nki", A, x)  # (N, K, d)
        if joint:
            res = np.einsum("nk,nki->ni", w, pred) - v
            return np.sum(res**2) / n
        return np.sum(w[:, :, None] * (pred - v[:, None, :]) ** 2) / n

    p0 = np.tile(np.concatenate([np.eye(d)[rows, cols], np.zeros(ns)]), k)
    best = min((minimize(cost, p0 + 0.1 * j * np.random.default_rng(j).normal(size=p0.size),
                         method="L-BFGS-B", options={"maxiter": 5000, "gtol": 1e-12})
                for j in range(3)), key=lambda r: r.fun)
    return mats(best.x), best.fun


@pytest.mark.parametrize("joint", [False, True])
def test_fit_stable_regressions_matches_an_independent_solver(joint):
    rng = np.random.default_rng(11)
    n, d, k = 120, 2, 3
    x = rng.normal(size=(n, d))
    # velocities of an unstable linear field: the constraint is active
    v = x @ np.array([[0.5, 1.0], [-1.5, -0.8]]).T + 0.05 * rng.normal(size=(n, d))
    w = rng.dirichlet(np.ones(k), size=n)
    A = fit_stable_regressions(x, v, w, -0.05, joint=joint, ridge=0.0, tol=1e-13,
                               max_iterations=20000)
    assert np.linalg.eigvalsh(A + A.transpose(0, 2, 1)).max() <= -0.1 + 1e-10
    A_ref, c_ref = _stable_lsq_reference(x, v, w, -0.05, joint)
    pred = np.einsum("kij,nj->nki", A, x)
    if joint:
        c = np.sum((np.einsum("nk,nki->ni", w, pred) - v) ** 2) / n
    else:
        c = np.sum(w[:, :, None] * (pred - v[:, None, :]) ** 2) / n
    assert c <= c_ref + 1e-7
    if not joint:  # strictly convex per Gaussian: the minimiser is unique
        np.testing.assert_allclose(A, A_ref, atol=1e-3)


def test_fit_stable_regressions_is_weighted_least_squares_when_unconstrained():
    rng = np.random.default_rng(12)
    x = rng.normal(size=(200, 3))
    A_true = -np.eye(3) + 0.3 * np.array([[0, 1, 0], [-1, 0, 0], [0, 0, 0.0]])
    v = x @ A_true.T + 0.01 * rng.normal(size=x.shape)
    w = rng.random((200, 2))
    A = fit_stable_regressions(x, v, w, -0.01, ridge=0.0, tol=1e-14, max_iterations=20000)
    for i in range(2):
        wx = x * w[:, i : i + 1]
        A_ls = np.linalg.solve(wx.T @ x, wx.T @ v).T
        np.testing.assert_allclose(A[i], A_ls, atol=1e-8)
    with pytest.raises(ValueError, match="weights"):
        fit_stable_regressions(x, v, -w, -0.01)


def test_refit_start_predicts_far_better_than_the_projected_em_start():
    # Data of a field with an offset per region (as reaching data): EM's A_k are unstable.
    x, v, _, _ = _demo_data(dim=2, seed=6)
    gmm = fit_initial_gmm(x, v, 4)
    err = {}
    for reg in ("project", "local", "joint"):
        g = make_feasible(gmm, np.zeros(2), margin=0.01, x=x, x_dot=v, regression=reg)
        model = SEDS.from_gmm(g.priors, g.means, g.covariances)
        assert model.stability_margin() < 0
        err[reg] = np.mean(np.sum((model.predict(x) - v) ** 2, axis=1))
    # measured: project 0.27, local and joint 0.0016 (mean |v|^2 0.32)
    assert max(err["local"], err["joint"]) < 0.1 * err["project"]
    theta = feasible_start(x, v, 4, 0, objective="mse", margin=0.01)
    value = mse_objective(theta, x, v, 4, 0.01)[0]
    assert value <= min(err["local"], err["joint"]) * (1 + 1e-9)
    with pytest.raises(ValueError, match="regression"):
        make_feasible(gmm, np.zeros(2), regression="nearest")


# ---------------------------------------------------------------- training


@pytest.mark.parametrize("solver", ["nlopt", "ipopt", "snopt", "em"])
def test_trained_model_is_stable_bounded_and_rollouts_converge(solver):
    x_star = np.array([0.3, -0.4])
    x, v, starts, _ = _demo_data(dim=2, seed=3, attractor=x_star)
    bounds = (0.02, 2.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = fit_seds(
            x, v, n_components=3, eigenvalue_bounds=bounds, solver=solver, max_iterations=150,
            attractor=x_star,
        )
    info = res.info.restarts[0]
    assert info.objective <= info.initial_objective + 1e-12
    lam = np.linalg.eigvalsh(res.covariances[:, :2, :2])
    assert lam.min() >= bounds[0] * (1 - 1e-9) and lam.max() <= bounds[1] * (1 + 1e-9)
    model = SEDS.from_gmm(res.priors, res.means, res.covariances, attractor=x_star)
    assert model.stability_margin() < 0
    assert model.attractor_residual() < 1e-9
    np.testing.assert_allclose(res.info.stability_margin, model.stability_margin(), rtol=1e-9)
    ro = rollout(model, starts, dt=0.01, t_max=60.0, tol=1e-3)
    assert np.all(ro.converged)
    # the fit is useful: every solver reaches 4.5e-4 of predicting zero velocity
    assert np.mean((model.predict(x) - v) ** 2) < 1e-3 * np.mean(v**2)


def test_mse_objective_training_is_stable():
    x, v, _, _ = _demo_data(dim=2, seed=4)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # SLSQP's evaluation limit
        res = fit_seds(x, v, n_components=2, objective="mse", solver="nlopt", max_iterations=200)
    model = SEDS.from_gmm(res.priors, res.means, res.covariances)
    assert model.stability_margin() < 0
    info = res.info.restarts[0]
    assert info.objective < info.initial_objective
    # the MSE fit reaches 2.3e-4 of predicting zero velocity (the start: 0.037)
    assert np.mean(np.sum((model.predict(x) - v) ** 2, axis=1)) < 5e-4 * np.mean(np.sum(v**2, 1))


def test_restarts_keep_the_best_and_parallel_matches_serial():
    x, v, _, _ = _demo_data(dim=2, seed=5)
    kw = dict(n_components=2, solver="nlopt", max_iterations=60, n_restarts=2, random_state=3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        serial = fit_seds(x, v, **kw)
        par = fit_seds(x, v, n_jobs=2, **kw)
    objs = [r.objective for r in serial.info.restarts]
    assert serial.info.best_restart == int(np.argmin(objs))
    assert [r.seed for r in serial.info.restarts] == [3, 4]
    np.testing.assert_allclose(par.covariances, serial.covariances, rtol=1e-8, atol=1e-12)


def test_seds_fit_uses_fit_seds():
    x, v, _, _ = _demo_data(dim=2, seed=6)
    model = SEDS(2, solver="nlopt", max_iterations=100).fit(x, v)
    assert model.stability_margin() < 0
    assert model.fit_info_ is not None and len(model.fit_info_.restarts) == 1


def test_the_snopt_finish_never_loses_to_em_and_keeps_the_certificate():
    # em+snopt: EM, then SNOPT on the Drake program warm-started at EM's result.
    # Its reference is EM's own result from the same start (same seed).
    x, v, _, _ = _demo_data(dim=2, seed=6)
    bounds = (0.02, 2.0)
    kw = dict(n_components=2, eigenvalue_bounds=bounds, max_iterations=60)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        em = fit_seds(x, v, solver="em", **kw)
        finished = fit_seds(x, v, solver="em+snopt", **kw)
    r = finished.info.restarts[0]
    assert finished.info.solver == r.solver == "em+snopt" and em.info.solver == "em"
    np.testing.assert_allclose(r.details["em"]["objective"], em.info.objective, rtol=1e-12)
    assert finished.info.objective <= em.info.objective
    assert r.details["em"]["kkt_error"] == pytest.approx(em.info.kkt_error, rel=1e-9)
    model = SEDS.from_gmm(finished.priors, finished.means, finished.covariances)
    assert model.is_stable()
    lam = np.linalg.eigvalsh(finished.covariances[:, :2, :2])
    assert lam.min() >= bounds[0] * (1 - 1e-9) and lam.max() <= bounds[1] * (1 + 1e-9)
    with pytest.raises(ValueError, match="em\\+snopt solver maximises the likelihood"):
        FitSettings(solver="em+snopt", objective="mse")


# ---------------------------------------------------------------- fallback


def test_early_stop_warns_and_returns_a_feasible_model():
    x, v, _, _ = _demo_data(dim=2, seed=7)
    with pytest.warns(RuntimeWarning, match="restart 1"):
        res = fit_seds(
            x, v, n_components=3, solver="nlopt", max_iterations=1, eigenvalue_bounds=(0.02, 2.0)
        )
    assert res.info.restarts[0].fallback
    model = SEDS.from_gmm(res.priors, res.means, res.covariances)
    assert model.stability_margin() < 0


def test_failed_solver_returning_garbage_falls_back_to_best_feasible(monkeypatch):
    class _Details:
        status = -1

    class _Result:
        def __init__(self, n):
            self.n = n

        def is_success(self):
            return False

        def GetSolution(self, z):
            # an unstable, unbounded point: large random parameters
            return np.random.default_rng(0).normal(scale=50.0, size=len(z))

        def get_solver_details(self):
            return _Details()

    class _FailingSolver:
        def Solve(self, prog, x0, opts):
            return _Result(len(x0))

    monkeypatch.setattr(
        solve_module, "_solver_and_options", lambda *a, **k: (_FailingSolver(), None)
    )
    x, v, _, _ = _demo_data(dim=2, seed=8)
    with pytest.warns(RuntimeWarning, match="infeasible"):
        res = fit_seds(x, v, n_components=2, solver="nlopt", eigenvalue_bounds=(0.02, 2.0))
    info = res.info.restarts[0]
    assert info.success is False
    # nothing better than the start was seen: the feasible initial point comes back
    np.testing.assert_allclose(info.objective, info.initial_objective)
    model = SEDS.from_gmm(res.priors, res.means, res.covariances)
    assert model.stability_margin() < 0
    lam = np.linalg.eigvalsh(res.covariances[:, :2, :2])
    assert lam.min() >= 0.02 * (1 - 1e-9) and lam.max() <= 2.0 * (1 + 1e-9)


def test_restarts_report_velocity_mse_and_warn_when_much_worse_than_the_start(monkeypatch):
    x, v, _, _ = _demo_data(dim=2, seed=9)
    real_solve = solve_program

    def worse_solve(theta0, xi, xi_dot, k, **kw):
        theta, info = real_solve(theta0, xi, xi_dot, k, **kw)
        # a feasible, stable point that predicts badly: every A_k 50 times too fast
        blocks = theta0.reshape(k, -1).copy()
        blocks[:, _offsets(2)["R"]] *= np.sqrt(50.0)
        return blocks.ravel(), info

    kw = dict(n_components=2, solver="nlopt", max_iterations=30)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # the honest run must not warn
        good = fit_seds(x, v, **{**kw, "max_iterations": 300})
    r = good.info.restarts[0]
    model = SEDS.from_gmm(good.priors, good.means, good.covariances)
    # the reported MSE is the training-data velocity MSE (4.44) in data units
    np.testing.assert_allclose(r.mse, np.mean(np.sum((model.predict(x) - v) ** 2, 1)),
                               rtol=1e-8)
    assert r.mse <= 1.25 * r.initial_mse and good.info.mse == r.mse
    monkeypatch.setattr(fit_module, "solve_program", worse_solve)
    with pytest.warns(RuntimeWarning, match="times the feasible start"):
        bad = fit_seds(x, v, **kw)
    assert bad.info.mse > bad.info.initial_mse


# ---------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(n_components=0), "n_components"),
        (dict(n_components=500), "exceeds"),
        (dict(n_components=2, eigenvalue_bounds=(1.0, 1.0)), "alpha < beta"),
        (dict(n_components=2, eigenvalue_bounds=(2.0, 1.0)), "alpha < beta"),
        (dict(n_components=2, eigenvalue_bounds=(0.0, 1.0)), "alpha must be > 0"),
        (dict(n_components=2, eigenvalue_bounds=(-1.0, 1.0)), "alpha must be > 0"),
        (dict(n_components=2, solver="fmincon"), "unknown solver"),
        (dict(n_components=2, objective="l1"), "unknown objective"),
        (dict(n_components=2, n_restarts=0), "n_restarts"),
        (dict(n_components=2, attractor=[0.0]), "attractor"),
    ],
)
def test_bad_hyperparameters_raise(kwargs, match):
    x, v, _, _ = _demo_data(dim=2, n_demos=2, n_per=20)
    with pytest.raises(ValueError, match=match):
        fit_seds(x, v, **kwargs)


def test_bad_data_raise():
    x, v, _, _ = _demo_data(dim=2, n_demos=2, n_per=20)
    bad = x.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        fit_seds(bad, v, n_components=2)
    with pytest.raises(ValueError, match="same shape"):
        fit_seds(x[:-1], v, n_components=2)


def test_infeasible_result_just_outside_the_bounds_is_clipped_into_them(monkeypatch):
    d = 2
    bounds = (0.02, 2.0)

    class _Result:
        def __init__(self, x0):
            # the start with every Sigma_xx scaled past the upper bound
            blocks = np.array(x0).reshape(-1, block_size(d))
            sl = _offsets(d)["B"]
            B = _chol_from_vech(blocks[:, sl], d) * 30.0
            blocks[:, sl] = _chol_vech(B)
            self.x = blocks.ravel()

        def is_success(self):
            return False

        def GetSolution(self, z):
            return self.x

        def get_solver_details(self):
            return type("D", (), {"status": -1})()

    class _Solver:
        def Solve(self, prog, x0, opts):
            return _Result(x0)

    monkeypatch.setattr(solve_module, "_solver_and_options", lambda *a, **k: (_Solver(), None))
    x, v, _, _ = _demo_data(dim=2, seed=9)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RuntimeWarning)
        res = fit_seds(x, v, n_components=2, solver="nlopt", eigenvalue_bounds=bounds)
    info = res.info.restarts[0]
    lam = np.linalg.eigvalsh(res.covariances[:, :2, :2])
    assert lam.min() >= bounds[0] and lam.max() <= bounds[1]
    assert SEDS.from_gmm(res.priors, res.means, res.covariances).stability_margin() < 0
    assert "infeasible" in info.fallback
    # the clipped point: every Sigma_xx eigenvalue in the bounds, eigenvectors and
    # all other parameters unchanged
    theta = _Result(initial_theta(make_feasible(fit_initial_gmm(x, v, 2), np.zeros(2),
                                                eigenvalue_bounds=bounds), np.zeros(2),
                                  DEFAULT_MARGIN)).x
    clipped = _clip_into_bounds(theta, 2, d, bounds)
    u0 = unpack_parameters(theta, 2, d, DEFAULT_MARGIN)
    u1 = unpack_parameters(clipped, 2, d, DEFAULT_MARGIN)
    for s0, s1 in zip(u0.sigma_xx, u1.sigma_xx, strict=True):
        l0, v0 = np.linalg.eigh(s0)
        l1 = np.linalg.eigvalsh(s1)
        assert l1.min() >= bounds[0] and l1.max() <= bounds[1]
        np.testing.assert_allclose(s1, (v0 * np.clip(l0, *bounds)) @ v0.T, rtol=1e-4, atol=1e-9)
    np.testing.assert_allclose(u1.A, u0.A)
    np.testing.assert_allclose(u1.lam, u0.lam)
    assert any("restart 1" in str(w.message) for w in caught)


def test_autodiff_wrapper_identity_seed_shortcut_matches_the_full_chain():
    from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

    theta, x, v = _random_theta(2, 2, seed=10)

    def fun(t):
        return likelihood_objective(t, x, v, 2, MARGIN)

    seeded = InitializeAutoDiff(theta).ravel()
    assert _is_identity_seed(seeded)
    M = np.random.default_rng(0).normal(size=(theta.size, 3))
    other = InitializeAutoDiff(theta, M).ravel()  # gradients wrt 3 other variables
    assert not _is_identity_seed(other)
    for z in (seeded, other):
        fast = _autodiff_wrap(fun, scalar=True, assume_seed=True)(z)
        full = _autodiff_wrap(fun, scalar=True)(z)
        np.testing.assert_allclose(fast.derivatives(), full.derivatives(), rtol=1e-12)
        np.testing.assert_allclose(full.derivatives(), fun(theta)[1] @ ExtractGradient(z))
    assert _autodiff_wrap(fun, scalar=True)(theta) == fun(theta)[0]


# ---------------------------------------------------------------- quality (issue: K >= 10)


def _synthetic():
    from seds_drake.data import preprocess, synthetic_reaching

    return preprocess(synthetic_reaching())


def _velocity_errors(model, x, v):
    err = np.linalg.norm(model.predict(x) - v, axis=1)
    return float(np.mean(err**2)), float(np.quantile(err, 0.9))


# Predicting zero velocity has MSE 0.030 m^2/s^2 and a 90 % error quantile of
# 0.23 m/s on the synthetic set; the default fits reach 0.0035-0.0040 and
# 0.09-0.11 (the largest error, 0.2-0.28 m/s, is about the top speed, 0.26 m/s,
# so it cannot tell a fit from zero).


def test_k10_default_training_on_a_synthetic_subsample_predicts_well():
    # Before the re-fitted start this setting gave velocity MSE ~0.4 and errors
    # of 5 m/s (data speeds <= 0.26 m/s); the projected-EM start alone had 1.35.
    ds = _synthetic()
    x, v = ds.x[::10], ds.x_dot[::10]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # iteration limit
        model = SEDS(n_components=10, max_iterations=150).fit(x, v)
    assert model.stability_margin() < 0
    mse_all, q90_all = _velocity_errors(model, ds.x, ds.x_dot)
    assert mse_all < 0.005 and q90_all < 0.13
    np.testing.assert_allclose(model.fit_info_.mse, _velocity_errors(model, x, v)[0],
                               rtol=1e-8)


@pytest.mark.parametrize("bounds", [None, (1e-3, 1e-1)])
def test_k10_default_training_on_the_synthetic_set_predicts_well(bounds):
    ds = _synthetic()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        model = SEDS(n_components=10, eigenvalue_bounds=bounds).fit(ds.x, ds.x_dot)
    assert model.stability_margin() < 0
    mse_all, q90_all = _velocity_errors(model, ds.x, ds.x_dot)
    assert mse_all < 0.0045 and q90_all < 0.13
