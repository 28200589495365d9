"""Tests of SEDS training (seds_drake.training): gradients, constraints, feasibility, fallback."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from seds_drake import training as T
from seds_drake.gmm import fit_initial_gmm
from seds_drake.rollout import rollout
from seds_drake.seds import SEDS, random_stable_seds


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


def _random_theta(k, d, seed=0):
    """A random mixture whose Gaussians all overlap the random data (no responsibility ~ 0)."""
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(80, d))
    v = rng.normal(size=(80, d))
    M = 0.5 * rng.normal(size=(k, 2 * d, 2 * d))
    L = np.linalg.cholesky(M @ np.swapaxes(M, 1, 2) + np.eye(2 * d))
    theta = T.pack_parameters(rng.dirichlet(np.ones(k)), 0.5 * rng.normal(size=(k, d)), L)
    return theta, x, v


# ---------------------------------------------------------------- packing


def test_pack_unpack_round_trip_and_implicit_constraints():
    rng = np.random.default_rng(1)
    k, d = 4, 3
    priors = rng.dirichlet(np.ones(k))
    m = rng.normal(size=(k, d))
    M = rng.normal(size=(k, 2 * d, 2 * d))
    sigma = M @ np.swapaxes(M, 1, 2) + np.eye(2 * d)
    L = np.linalg.cholesky(sigma)
    theta = T.pack_parameters(priors, m, L)
    assert theta.shape == (k * T.block_size(d),)
    u = T.unpack_parameters(theta, k, d)
    np.testing.assert_allclose(u.priors, priors, rtol=1e-12)
    np.testing.assert_allclose(u.sigma, sigma, rtol=1e-12)
    np.testing.assert_allclose(u.m, m)
    # velocity mean from b_k = -A_k x*: mu_dx = A (mu_x - x*), A from the covariance blocks
    for i in range(k):
        A = sigma[i, d:, :d] @ np.linalg.inv(sigma[i, :d, :d])
        np.testing.assert_allclose(u.A[i], A, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(u.means[i, d:], A @ m[i], rtol=1e-9, atol=1e-12)
    # log-priors are recovered by softmax: a shift of all of them changes nothing
    shifted = theta.reshape(k, -1).copy()
    shifted[:, 0] += 3.0
    np.testing.assert_allclose(T.unpack_parameters(shifted.ravel(), k, d).priors, priors)


def test_unpack_rejects_bad_theta():
    with pytest.raises(ValueError, match="shape"):
        T.unpack_parameters(np.zeros(5), 2, 2)
    theta = np.full(2 * T.block_size(2), np.nan)
    with pytest.raises(ValueError, match="NaN"):
        T.unpack_parameters(theta, 2, 2)


# ---------------------------------------------------------------- gradients


@pytest.mark.parametrize("objective", ["likelihood", "mse"])
@pytest.mark.parametrize("dim", [2, 3])
def test_objective_gradient_matches_central_differences(objective, dim):
    fun = T.likelihood_objective if objective == "likelihood" else T.mse_objective
    theta, x, v = _random_theta(3, dim, seed=dim)
    value, grad = fun(theta, x, v, 3)
    num = _fd_jacobian(lambda t: fun(t, x, v, 3)[0], theta)
    assert np.isfinite(value)
    np.testing.assert_allclose(grad, num, rtol=1e-5, atol=1e-6 * np.abs(num).max())


def test_likelihood_value_matches_scipy_mixture_density():
    from scipy.stats import multivariate_normal

    theta, x, v = _random_theta(3, 2, seed=5)
    u = T.unpack_parameters(theta, 3, 2)
    z = np.hstack([x, v])
    dens = sum(
        u.priors[i] * multivariate_normal(u.means[i], u.sigma[i]).pdf(z) for i in range(3)
    )
    value, _ = T.likelihood_objective(theta, x, v, 3)
    np.testing.assert_allclose(value, -np.mean(np.log(dens)), rtol=1e-10)


def test_mse_value_matches_a_loop_over_points():
    theta, x, v = _random_theta(3, 2, seed=6)
    u = T.unpack_parameters(theta, 3, 2)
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
    value, _ = T.mse_objective(theta, x, v, 3)
    np.testing.assert_allclose(value, err / len(x), rtol=1e-10)


@pytest.mark.parametrize("dim", [2, 3])
def test_stability_constraint_values_and_jacobian(dim):
    theta, _, _ = _random_theta(2, dim, seed=7)
    p = T.block_size(dim)
    vech_l = theta[1 + dim : p]
    lam, jac = T.stability_constraint(vech_l)
    u = T.unpack_parameters(theta, 2, dim)
    np.testing.assert_allclose(lam, np.linalg.eigvalsh(u.A[0] + u.A[0].T), rtol=1e-10)
    num = _fd_jacobian(lambda t: T.stability_constraint(t)[0], vech_l)
    np.testing.assert_allclose(jac, num, rtol=1e-5, atol=1e-7)


@pytest.mark.parametrize("dim", [2, 3])
def test_eigenvalue_bound_constraint_values_and_jacobian(dim):
    theta, _, _ = _random_theta(2, dim, seed=8)
    p = T.block_size(dim)
    nb = dim * (dim + 1) // 2
    vech_b = theta[p + 1 + dim : p + 1 + dim + nb]  # second Gaussian's B
    lam, jac = T.eigenvalue_bound_constraint(vech_b)
    u = T.unpack_parameters(theta, 2, dim)
    np.testing.assert_allclose(lam, np.linalg.eigvalsh(u.sigma[1, :dim, :dim]), rtol=1e-10)
    num = _fd_jacobian(lambda t: T.eigenvalue_bound_constraint(t)[0], vech_b)
    np.testing.assert_allclose(jac, num, rtol=1e-6, atol=1e-8)


# ---------------------------------------------------------------- feasible start


def test_make_feasible_gives_stable_bounded_positive_definite_mixture():
    x, v, _, _ = _demo_data(dim=3, seed=2, attractor=[0.5, -0.2, 0.1])
    x_star = np.array([0.5, -0.2, 0.1])
    gmm = fit_initial_gmm(x, v, 4)
    bounds = (0.05, 5.0)
    g = T.make_feasible(gmm, x_star, margin=0.01, eigenvalue_bounds=bounds)
    d = 3
    assert np.all(np.linalg.eigvalsh(g.covariances) > 0)
    A = np.linalg.solve(g.covariances[:, :d, :d], g.covariances[:, :d, d:]).transpose(0, 2, 1)
    assert T.model_stability_margin(A) <= -0.02 + 1e-12
    lam = np.linalg.eigvalsh(g.covariances[:, :d, :d])
    assert lam.min() >= bounds[0] and lam.max() <= bounds[1]
    # attractor constraint (4.17b a): mu_dx = A (mu_x - x*)
    b = g.means[:, d:] - np.einsum("kij,kj->ki", A, g.means[:, :d])
    np.testing.assert_allclose(b, -A @ x_star, atol=1e-10)
    np.testing.assert_allclose(g.priors.sum(), 1.0)


# ---------------------------------------------------------------- training


@pytest.mark.parametrize("solver", ["nlopt", "ipopt", "snopt"])
def test_trained_model_is_stable_bounded_and_rollouts_converge(solver):
    x_star = np.array([0.3, -0.4])
    x, v, starts, _ = _demo_data(dim=2, seed=3, attractor=x_star)
    bounds = (0.02, 2.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = T.fit_seds(
            x, v, n_components=3, eigenvalue_bounds=bounds, solver=solver, max_iterations=150,
            attractor=x_star,
        )
    info = res.info["restarts"][0]
    assert info["objective"] <= info["initial_objective"] + 1e-12
    lam = np.linalg.eigvalsh(res.covariances[:, :2, :2])
    assert lam.min() >= bounds[0] * (1 - 1e-9) and lam.max() <= bounds[1] * (1 + 1e-9)
    model = SEDS.from_gmm(res.priors, res.means, res.covariances, attractor=x_star)
    assert model.stability_margin() < 0
    assert model.attractor_residual() < 1e-9
    np.testing.assert_allclose(res.info["stability_margin"], model.stability_margin(), rtol=1e-9)
    ro = rollout(model, starts, dt=0.01, t_max=60.0, tol=1e-3)
    assert np.all(ro.converged)
    # the fit is useful: better than predicting zero velocity
    assert np.mean((model.predict(x) - v) ** 2) < 0.5 * np.mean(v**2)


def test_mse_objective_training_is_stable():
    x, v, _, _ = _demo_data(dim=2, seed=4)
    res = T.fit_seds(x, v, n_components=2, objective="mse", solver="nlopt", max_iterations=200)
    model = SEDS.from_gmm(res.priors, res.means, res.covariances)
    assert model.stability_margin() < 0
    info = res.info["restarts"][0]
    assert info["objective"] < info["initial_objective"]


def test_restarts_keep_the_best_and_parallel_matches_serial():
    x, v, _, _ = _demo_data(dim=2, seed=5)
    kw = dict(n_components=2, solver="nlopt", max_iterations=60, n_restarts=2, random_state=3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        serial = T.fit_seds(x, v, **kw)
        par = T.fit_seds(x, v, n_jobs=2, **kw)
    objs = [r["objective"] for r in serial.info["restarts"]]
    assert serial.info["best_restart"] == int(np.argmin(objs))
    assert [r["seed"] for r in serial.info["restarts"]] == [3, 4]
    np.testing.assert_allclose(par.covariances, serial.covariances, rtol=1e-8, atol=1e-12)


def test_seds_fit_uses_fit_seds():
    x, v, _, _ = _demo_data(dim=2, seed=6)
    model = SEDS(2, solver="nlopt", max_iterations=100).fit(x, v)
    assert model.stability_margin() < 0
    assert "restarts" in model.fit_info_


# ---------------------------------------------------------------- fallback


def test_early_stop_warns_and_returns_a_feasible_model():
    x, v, _, _ = _demo_data(dim=2, seed=7)
    with pytest.warns(RuntimeWarning, match="restart 1"):
        res = T.fit_seds(
            x, v, n_components=3, solver="nlopt", max_iterations=1, eigenvalue_bounds=(0.02, 2.0)
        )
    assert res.info["restarts"][0]["fallback"]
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

    monkeypatch.setattr(T, "_solver_and_options", lambda *a, **k: (_FailingSolver(), None))
    x, v, _, _ = _demo_data(dim=2, seed=8)
    with pytest.warns(RuntimeWarning, match="infeasible"):
        res = T.fit_seds(x, v, n_components=2, solver="nlopt", eigenvalue_bounds=(0.02, 2.0))
    info = res.info["restarts"][0]
    assert info["success"] is False
    # nothing better than the start was seen: the feasible initial point comes back
    np.testing.assert_allclose(info["objective"], info["initial_objective"])
    model = SEDS.from_gmm(res.priors, res.means, res.covariances)
    assert model.stability_margin() < 0
    lam = np.linalg.eigvalsh(res.covariances[:, :2, :2])
    assert lam.min() >= 0.02 * (1 - 1e-9) and lam.max() <= 2.0 * (1 + 1e-9)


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
        T.fit_seds(x, v, **kwargs)


def test_bad_data_raise():
    x, v, _, _ = _demo_data(dim=2, n_demos=2, n_per=20)
    bad = x.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        T.fit_seds(bad, v, n_components=2)
    with pytest.raises(ValueError, match="same shape"):
        T.fit_seds(x[:-1], v, n_components=2)
