"""The gating temperature of SEDS: h_k ~ (pi_k N_k)^beta, in every evaluation path and on file."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from seds_drake.ds.seds import SEDS, random_stable_seds
from seds_drake.training.fit import FitSettings


def _model(beta: float = 1.0, seed: int = 3) -> SEDS:
    base = random_stable_seds(6, 3, rng=seed)
    return SEDS.from_gmm(base.priors_, base.means_, base.covariances_, temperature=beta)


def _tempered_weights(model: SEDS, X: np.ndarray, beta: float) -> np.ndarray:
    """The reference: scipy's log-densities, times beta, normalised."""
    d = model.n_features_in_
    logs = np.stack([
        np.log(model.priors_[k])
        + multivariate_normal(model.means_[k, :d], model.covariances_[k, :d, :d]).logpdf(X)
        for k in range(model.n_components_)
    ], axis=1)
    t = beta * logs
    h = np.exp(t - t.max(axis=1, keepdims=True))
    return h / h.sum(axis=1, keepdims=True)


@pytest.fixture(scope="module")
def points() -> np.ndarray:
    return np.random.default_rng(0).normal(scale=0.6, size=(200, 3))


def test_default_is_the_untempered_model_bit_for_bit(points):
    plain = _model()
    explicit = _model(1.0)
    assert plain.temperature == 1.0
    np.testing.assert_array_equal(plain.derivatives(points, 4, 5.0),
                                  explicit.derivatives(points, 4, 5.0))
    for a, b in zip(plain.kernel_arrays(), explicit.kernel_arrays(), strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("beta", [0.5, 0.1])
def test_weights_velocity_and_density_against_scipy(points, beta):
    model = _model(beta)
    h = _tempered_weights(model, points, beta)
    np.testing.assert_allclose(model.weights(points), h, atol=1e-12)
    assert not np.allclose(h, _tempered_weights(model, points, 1.0), atol=1e-3)
    v = np.einsum("nk,kij,nj->ni", h, model.A_, points) + h @ model.b_
    np.testing.assert_allclose(model.predict(points, 2.0), 2.0 * v, atol=1e-12)
    np.testing.assert_allclose(model.derivatives(points, 1, 2.0)[0], 2.0 * v, atol=1e-12)
    np.testing.assert_allclose(model.predict(points[7]), v[7], atol=1e-12)
    # the position density stays the GMM's: the temperature is of the weights only
    np.testing.assert_allclose(model.log_density(points), _model().log_density(points),
                               rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("beta", [0.7, 0.2])
def test_derivatives_are_exact_along_the_tempered_flow(points, beta):
    """Order n + 1 against a central difference of order n along the tempered velocity."""
    model = _model(beta)
    s, eps = 1.5, 1e-6
    X = points[:40]
    der = model.derivatives(X, 4, s)
    v = der[0]
    for n in range(3):
        fd = (model.derivatives(X + eps * v, 4, s)[n]
              - model.derivatives(X - eps * v, 4, s)[n]) / (2 * eps)
        scale = np.abs(der[n + 1]).max()
        np.testing.assert_allclose(fd, der[n + 1], atol=1e-6 * scale)


def test_kernel_arrays_set_params_and_file(points, tmp_path):
    model = _model()
    model.set_params(temperature=0.25)
    mu, prec, A, b, log_norm, _ = model.kernel_arrays()
    np.testing.assert_allclose(prec, 0.25 * _model().kernel_arrays().precisions, rtol=1e-15)
    np.testing.assert_allclose(log_norm, 0.25 * _model().kernel_arrays().log_norm, rtol=1e-15)
    np.testing.assert_array_equal(model.derivatives(points, 3), _model(0.25).derivatives(points, 3))
    path = model.save(tmp_path / "m.npz")
    loaded = SEDS.load(path)
    assert loaded.temperature == 0.25
    np.testing.assert_array_equal(loaded.derivatives(points, 4, 5.0),
                                  model.derivatives(points, 4, 5.0))


@pytest.mark.parametrize("beta", [1.0, 0.3, 0.05])
def test_lyapunov_decrease_is_kept(beta):
    """dV/dt = xi^T f(xi) < 0 off the attractor at any temperature (the A_k conditions alone)."""
    model = _model(beta, seed=11)
    model.require_stable()
    X = np.random.default_rng(1).normal(scale=2.0, size=(5000, 3))
    assert np.all(np.einsum("ni,ni->n", X, model.predict(X)) < 0)
    np.testing.assert_allclose(model.predict(np.zeros(3)), 0.0, atol=1e-12)


@pytest.mark.parametrize("bad", [0.0, -0.5, 1.5, float("nan"), float("inf")])
def test_bad_temperature_is_refused(bad):
    with pytest.raises(ValueError, match="temperature"):
        FitSettings(temperature=bad)
    with pytest.raises(ValueError, match="temperature"):
        _model(bad)


def test_mse_objective_refuses_a_temperature():
    with pytest.raises(ValueError, match="temperature"):
        FitSettings(objective="mse", temperature=0.5)


def test_train_option_is_checked_when_parsed(capsys):
    from seds_drake.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["train", "--temperature", "2", "--out", "x.npz"])
    assert exc.value.code == 2
    assert "--temperature" in capsys.readouterr().err
