"""Training inputs that used to crash or mislead: each gets a fit or a clear ValueError up front."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from seds_drake.ds.seds import SEDS
from seds_drake.training import fit as fit_module
from seds_drake.training import fit_seds

SOLVERS = [None, "ipopt", "nlopt", "snopt"]  # None: the default


def _noise_free():
    """Exact exponential decays along three directions: x_dot = -x, no noise."""
    t = np.linspace(0, 5, 200)
    x = np.vstack([np.exp(-t)[:, None] * p for p in np.random.default_rng(0).normal(size=(3, 2))])
    return x, -x


def _duplicated():
    rng = np.random.default_rng(1)
    x = np.repeat(rng.normal(size=(30, 2)), 5, axis=0)
    return x, -x + 0.01 * rng.normal(size=x.shape)


@pytest.fixture
def no_work(monkeypatch):
    """Fail the test if training starts (k-means -> EM) before the input check."""

    def started(*args, **kwargs):
        raise AssertionError("training started before the input was checked")

    monkeypatch.setattr(fit_module, "fit_initial_gmm", started)
    monkeypatch.setattr(fit_module, "feasible_start", started)


@pytest.mark.parametrize("bounds", [None, (1e-3, 0.1)])
@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("data", [_noise_free, _duplicated])
def test_degenerate_data_train_without_crashing(data, solver, bounds):
    # Used to raise LinAlgError from likelihood_objective -> _inv_tri inside
    # IPOPT's callback: Lambda_k (and Sigma_xx on repeated points) collapse.
    x, v = data()
    chosen = {} if solver is None else {"solver": solver}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # early stops are reported
        res = fit_seds(x, v, n_components=3 if data is _duplicated else 2, max_iterations=200,
                       eigenvalue_bounds=bounds, **chosen)
    model = SEDS.from_gmm(res.priors, res.means, res.covariances)
    assert model.stability_margin() < 0
    if bounds is not None:
        lam = np.linalg.eigvalsh(res.covariances[:, :2, :2])
        assert lam.min() >= bounds[0] * (1 - 1e-9) and lam.max() <= bounds[1] * (1 + 1e-9)
    # the velocities are (nearly) linear in the positions: every fit finds that
    # (measured, relative to predicting zero: at most 3.5e-6 for the noise-free
    # data, 2e-4 with the noise)
    relative = np.mean((model.predict(x) - v) ** 2) / np.mean(v**2)
    assert relative < (1e-5 if data is _noise_free else 1e-3)
    assert res.info.status in ("solved", "iteration limit", "failed")


@pytest.mark.parametrize(
    "x",
    [np.ones((50, 2)), np.repeat(np.random.default_rng(2).normal(size=(2, 2)), 20, axis=0)],
    ids=["all rows equal", "two distinct rows"],
)
def test_data_without_spread_are_refused_before_any_work(x, no_work):
    with pytest.raises(ValueError, match="distinct position"):
        fit_seds(x, -x + 0.1, n_components=3)


def test_one_gaussian_needs_two_distinct_positions(no_work):
    x = np.ones((10, 3))
    with pytest.raises(ValueError, match="no spread"):
        fit_seds(x, -x, n_components=1)


@pytest.mark.parametrize(
    "margin, match",
    [
        (np.inf, "margin must be a finite number"),
        (np.nan, "margin must be a finite number"),
        (0.0, "margin must be > 0"),
        (1e6, r"margin=1e\+06 1/s is above what the data allow"),
    ],
)
def test_margins_are_checked_before_any_work(margin, match, no_work):
    # inf used to fail with an unrelated message from project_stable, and
    # 1e6 returned a model with training velocity MSE 1.3e11.
    x, v = _duplicated()
    with pytest.raises(ValueError, match=match):
        fit_seds(x, v, n_components=2, margin=margin)


def test_the_margin_limit_is_the_data_rate():
    x, v = _duplicated()
    rate = np.sqrt(np.mean(v**2)) / np.sqrt(np.mean(x**2))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = fit_seds(x, v, n_components=2, margin=0.9 * rate)
    assert res.info.stability_margin <= -0.9 * rate
    with pytest.raises(ValueError, match="above what the data allow"):
        fit_seds(x, v, n_components=2, margin=1.1 * rate)


@pytest.mark.parametrize(
    "solver, options, match",
    [
        ("ipopt", {"no_such_option": 1}, "no_such_option"),
        ("ipopt", {"max_iter": 2.5}, "max_iter"),
        ("nlopt", {"no_such_option": 1}, "not recognized"),
        (None, {"limited_memory_max_history": 30}, "em solver takes no solver_options"),
        ("ipopt", {3: 1}, "dict of option names"),
    ],
)
def test_bad_solver_options_fail_before_any_work(solver, options, match, no_work):
    x, v = _duplicated()
    with pytest.raises(ValueError, match=match):
        fit_seds(x, v, n_components=2, solver=solver, solver_options=options)


def test_good_solver_options_are_used():
    x, v = _duplicated()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = fit_seds(x, v, n_components=2, solver="ipopt", max_iterations=5,
                       solver_options={"limited_memory_max_history": 5})
    assert res.info.restarts[0].status == "iteration limit"


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(objective="mse", solver="em"), "em solver maximises the likelihood"),
        (dict(tol=0.0), "tol must be > 0"),
        (dict(max_iterations=0), "max_iterations must be >= 1"),
        (dict(n_components=2.5), "n_components must be an integer"),
        (dict(n_jobs=0), "n_jobs must not be 0"),
    ],
)
def test_bad_hyperparameters_fail_before_any_work(kwargs, match, no_work):
    x, v = _duplicated()
    with pytest.raises(ValueError, match=match):
        fit_seds(x, v, **{"n_components": 2, **kwargs})
