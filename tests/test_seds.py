"""SEDS model: GMR velocity, exact derivatives along the flow, stability, model files."""

from __future__ import annotations

import dataclasses
import types
import zipfile

import numpy as np
import pytest
from scipy.stats import multivariate_normal
from seds_reference import seds_derivatives
from sklearn.base import clone

from seds_drake.core.model_io import load_model, save_model
from seds_drake.ds import seds as seds_module
from seds_drake.ds.rollout import rollout
from seds_drake.ds.seds import SEDS, random_stable_seds
from seds_drake.training import FitSettings, RestartInfo, TrainingInfo

SIZES = [(K, d) for d in (2, 3) for K in (1, 2, 5, 15, 35)]


def _model(K: int, d: int, seed: int = 0, attractor=None) -> SEDS:
    return random_stable_seds(
        K, d, np.random.default_rng(1000 * K + 10 * d + seed), attractor=attractor
    )


def _gmr_loop(model: SEDS, x: np.ndarray) -> np.ndarray:
    """Second implementation: (4.3) written out per sample and per Gaussian."""
    d = model.n_features_in_
    out = np.zeros_like(x)
    for n, xn in enumerate(x):
        num = np.zeros(d)
        den = 0.0
        for k in range(len(model.priors_)):
            mu, S = model.means_[k], model.covariances_[k]
            w = model.priors_[k] * multivariate_normal(mu[:d], S[:d, :d]).pdf(xn)
            cond = mu[d:] + S[d:, :d] @ np.linalg.inv(S[:d, :d]) @ (xn - mu[:d])
            num += w * cond
            den += w
        out[n] = num / den
    return out


def _richardson(fun, x, direction, h):
    """4th-order central difference of fun along x + t * direction at t = 0."""
    hh = h[:, None] if np.ndim(h) else h
    return (
        8.0 * (fun(x + hh * direction) - fun(x - hh * direction))
        - (fun(x + 2 * hh * direction) - fun(x - 2 * hh * direction))
    ) / (12.0 * hh)


def _rel_err(approx, exact, floor):
    num = np.linalg.norm(approx - exact, axis=-1)
    den = np.maximum(np.linalg.norm(exact, axis=-1), floor)
    return num / den


# ---------------------------------------------------------------- velocity


@pytest.mark.parametrize("K,d", [(1, 2), (5, 3), (35, 3)])
def test_predict_matches_loop_gmr(K, d):
    model = _model(K, d, attractor=np.linspace(-0.3, 0.3, d))
    x = np.random.default_rng(1).uniform(-1.5, 1.5, size=(25, d))
    expected = _gmr_loop(model, x)
    np.testing.assert_allclose(model.predict(x), expected, rtol=1e-9, atol=1e-12)
    for xn, en in zip(x[:5], expected[:5], strict=True):
        np.testing.assert_allclose(model.predict(xn), en, rtol=1e-9, atol=1e-12)


def test_A_b_and_weights_closed_form():
    model = _model(6, 3)
    d = 3
    for k in range(6):
        S, mu = model.covariances_[k], model.means_[k]
        A = S[d:, :d] @ np.linalg.inv(S[:d, :d])
        np.testing.assert_allclose(model.A_[k], A, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(model.b_[k], mu[d:] - A @ mu[:d], rtol=1e-10, atol=1e-12)
    x = np.random.default_rng(2).uniform(-1, 1, size=(10, d))
    dens = np.stack(
        [
            model.priors_[k]
            * multivariate_normal(model.means_[k, :d], model.covariances_[k, :d, :d]).pdf(x)
            for k in range(6)
        ],
        axis=1,
    )
    np.testing.assert_allclose(model.weights(x), dens / dens.sum(1, keepdims=True), rtol=1e-10)
    np.testing.assert_allclose(model.log_density(x), np.log(dens.sum(1)), rtol=1e-12)


def test_velocity_is_first_derivative():
    model = _model(5, 3)
    x = np.random.default_rng(3).uniform(-1, 1, size=(7, 3))
    np.testing.assert_allclose(
        model.derivatives(x, order=1)[0], model.predict(x), rtol=1e-13, atol=1e-15
    )
    np.testing.assert_allclose(model.derivatives(x[0], order=1)[0], model.predict(x[0]), rtol=1e-14)


# ------------------------------------------------------------- derivatives


@pytest.mark.parametrize("K,d", SIZES)
def test_derivatives_match_finite_differences_along_flow(K, d):
    model = _model(K, d)
    rng = np.random.default_rng(4)
    x = rng.uniform(-1.5, 1.5, size=(40, d))
    s = 1.7
    D = model.derivatives(x, order=4, scale=s)
    v = D[0]
    # step: 1e-4 of the smallest Gaussian width, along the velocity direction
    h = 1e-4 * 0.1 / np.linalg.norm(v, axis=1)
    for n in range(1, 4):
        fd = _richardson(lambda z, n=n: model.derivatives(z, order=4, scale=s)[n - 1], x, v, h)
        scale_n = np.median(np.linalg.norm(D[n], axis=1))
        err = _rel_err(fd, D[n], floor=1e-3 * scale_n)
        assert err.max() <= 1e-6, (n + 1, err.max())


@pytest.mark.parametrize("K,d", [(1, 2), (5, 2), (15, 3), (35, 3)])
def test_single_point_paths_match_batch(K, d):
    model = _model(K, d)
    x = np.random.default_rng(5).uniform(-2, 2, size=(30, d))
    for order in (1, 2, 3, 4):
        batch = model.derivatives(x, order=order, scale=0.8)
        single = np.stack([model.derivatives(xn, order=order, scale=0.8) for xn in x], axis=1)
        numpy_batch = seds_derivatives(model, x, order, 0.8)  # the independent numpy recursion
        ref = np.abs(batch).max(axis=(1, 2), keepdims=True)
        assert np.abs(single - batch).max(axis=(1, 2)).max() <= 1e-12 * ref.max()
        np.testing.assert_allclose(numpy_batch / ref, batch / ref, atol=1e-12)


def test_derivatives_far_from_all_gaussians():
    model = _model(10, 3)
    rng = np.random.default_rng(6)
    direction = rng.standard_normal((20, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    # 20x the data extent: weights still mix smoothly; finite differences must agree
    x = 20.0 * direction
    D = model.derivatives(x, order=4)
    assert np.isfinite(D).all()
    h = 1e-6 * np.linalg.norm(x, axis=1) / np.linalg.norm(D[0], axis=1)
    for n in range(1, 4):
        fd = _richardson(lambda z, n=n: model.derivatives(z, order=4)[n - 1], x, D[0], h)
        err = _rel_err(fd, D[n], floor=1e-9 * np.abs(D[n]).max())
        assert err.max() <= 1e-6, (n + 1, err.max())
    # 1e4x the extent: a naive ratio of densities is 0/0 here; in the log domain one
    # Gaussian takes all the weight, so the flow is exactly its linear system.
    x = 1e4 * direction
    D = model.derivatives(x, order=4, scale=2.0)
    assert np.isfinite(D).all()
    k = model.weights(x).argmax(axis=1)
    A, b = model.A_[k], model.b_[k]
    v = 2.0 * (np.einsum("nij,nj->ni", A, x) + b)
    np.testing.assert_allclose(D[0], v, rtol=1e-12)
    for n in range(1, 4):
        expected = 2.0 * np.einsum("nij,nj->ni", A, D[n - 1])
        np.testing.assert_allclose(D[n], expected, rtol=1e-10)
    for xn, Dn in zip(x[:5], D.transpose(1, 0, 2)[:5], strict=True):
        np.testing.assert_allclose(model.derivatives(xn, order=4, scale=2.0), Dn, rtol=1e-10)


@pytest.mark.parametrize("K,d", [(3, 2), (35, 3)])
def test_derivatives_along_exact_rollouts(K, d):
    model = _model(K, d)
    x0 = np.random.default_rng(7).uniform(-1.5, 1.5, size=(4, d))
    # RK4 follows a flow modified at O(dt^4); 0.1 ms keeps that far below 1e-6 here.
    dt = 1e-4
    traj = rollout(model, x0, dt=dt, n_steps=2000, method="rk4").x  # (M, T, d)
    M, T, _ = traj.shape
    D = model.derivatives(traj.reshape(-1, d), order=4).reshape(4, M, T, d)
    # 5-point central stencil in time, O(dt^4)
    for n in range(1, 4):
        g = D[n - 1]
        fd = (g[:, :-4] - 8 * g[:, 1:-3] + 8 * g[:, 3:-1] - g[:, 4:]) / (12 * dt)
        exact = D[n][:, 2:-2]
        floor = 1e-3 * np.median(np.linalg.norm(exact, axis=-1))
        err = _rel_err(fd, exact, floor)
        assert err.max() <= 1e-6, (n + 1, err.max())


@pytest.mark.parametrize("s", [0.3, 5.0, 0.05])
def test_scaling_gives_s_power_n(s):
    model = _model(12, 3)
    x = np.random.default_rng(8).uniform(-1, 1, size=(20, 3))
    base = model.derivatives(x, order=4)
    scaled = model.derivatives(x, order=4, scale=s)
    for n in range(4):
        np.testing.assert_allclose(
            scaled[n], s ** (n + 1) * base[n], rtol=1e-12, atol=1e-14 * np.abs(scaled[n]).max()
        )
    one = model.derivatives(x[0], order=4, scale=s)
    np.testing.assert_allclose(one, s ** np.arange(1, 5)[:, None] * base[:, 0], rtol=1e-12)
    np.testing.assert_allclose(model.predict(x, scale=s), s * model.predict(x), rtol=1e-14)


def test_derivatives_shapes_and_validation():
    model = _model(4, 3)
    assert model.derivatives(np.zeros((5, 3)), order=2).shape == (2, 5, 3)
    assert model.derivatives(np.zeros(3), order=4).shape == (4, 3)
    assert model.predict(np.zeros(3)).shape == (3,)
    for bad in (0, 5, 2.0, True):
        with pytest.raises(ValueError, match="order"):
            model.derivatives(np.zeros(3), order=bad)
    with pytest.raises(ValueError, match="NaN"):
        model.predict(np.array([0.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match="NaN"):
        model.derivatives(np.array([[0.0, np.inf, 0.0]]))
    with pytest.raises(ValueError, match="shape"):
        model.predict(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="shape"):
        model.predict(np.zeros(2))
    with pytest.raises(ValueError, match="scale"):
        model.derivatives(np.zeros(3), scale=np.nan)
    with pytest.raises(ValueError, match="no parameters"):
        SEDS().predict(np.zeros(3))


def test_attractor_is_equilibrium():
    xs = np.array([0.2, -0.1, 0.4])
    model = _model(8, 3, attractor=xs)
    D = model.derivatives(xs, order=4)
    np.testing.assert_allclose(D, 0.0, atol=1e-12)


# --------------------------------------------------------------- stability


def test_stability_margin_brute_force_and_unstable_model():
    model = _model(9, 3)
    brute = max(np.linalg.eigvals(A + A.T).real.max() for A in model.A_)
    assert model.stability_margin() == pytest.approx(brute, rel=1e-12)
    assert model.stability_margin() < 0 and model.is_stable()
    assert model.attractor_residual() < 1e-12
    rep = model.stability()
    assert (
        rep.margin == model.stability_margin()
        and rep.attractor_residual == model.attractor_residual()
    )
    # flip one Gaussian's A (Sigma_vx -> -Sigma_vx keeps the joint matrix SPD): unstable
    cov = model.covariances_.copy()
    cov[0, 3:, :3] *= -1
    cov[0, :3, 3:] *= -1
    means = model.means_.copy()
    means[0, 3:] *= -1
    flipped = SEDS.from_gmm(model.priors_, means, cov)
    assert flipped.stability_margin() > 0 and not flipped.is_stable()
    # moving a velocity mean breaks b_k = -A_k xi*
    means = model.means_.copy()
    means[2, 3:] += 0.5
    shifted = SEDS.from_gmm(model.priors_, means, model.covariances_)
    assert shifted.attractor_residual() == pytest.approx(0.5, rel=1e-9)
    assert not shifted.is_stable()


def test_from_gmm_validation():
    model = _model(3, 2)
    p, m, c = model.priors_, model.means_, model.covariances_
    with pytest.raises(ValueError, match=r"means must have shape \(2, n\)"):
        SEDS.from_gmm(p[:2] / p[:2].sum(), m, c)
    with pytest.raises(ValueError, match="priors"):
        SEDS.from_gmm(p[None], m, c)
    with pytest.raises(ValueError, match="sum to 1"):
        SEDS.from_gmm(p * 2, m, c)
    with pytest.raises(ValueError, match="positive"):
        SEDS.from_gmm(np.array([1.2, -0.1, -0.1]), m, c)
    with pytest.raises(ValueError, match="means"):
        SEDS.from_gmm(p, m[:, :3], c)
    with pytest.raises(ValueError, match="covariances"):
        SEDS.from_gmm(p, m, c[:, :3, :3])
    bad = c.copy()
    bad[1, 0, 1] += 1.0
    with pytest.raises(ValueError, match="symmetric"):
        SEDS.from_gmm(p, m, bad)
    bad = c.copy()
    bad[2] = -bad[2]
    with pytest.raises(ValueError, match=r"positive definite.*\[2\]|\[2\].*positive definite"):
        SEDS.from_gmm(p, m, bad)
    bad = m.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        SEDS.from_gmm(p, bad, c)
    with pytest.raises(ValueError, match="attractor"):
        SEDS.from_gmm(p, m, c, attractor=np.zeros(3))


def test_random_stable_models_are_stable():
    for K in (1, 7, 35):
        for d in (2, 3):
            model = random_stable_seds(K, d, K + d)
            assert model.is_stable()
            assert np.linalg.eigvalsh(model.covariances_).min() > 0
    with pytest.raises(ValueError):
        random_stable_seds(0, 3)


# ------------------------------------------------------------------ params


def test_get_params_and_fit_delegates_to_training(monkeypatch):
    est = SEDS(7, objective="mse", eigenvalue_bounds=(1e-4, 1.0), n_restarts=2)
    params = est.get_params()
    assert params["n_components"] == 7 and params["eigenvalue_bounds"] == (1e-4, 1.0)
    assert set(params) == {f.name for f in dataclasses.fields(FitSettings)}
    assert SEDS(**params).get_params() == params
    assert clone(est).get_params() == params
    with pytest.raises(TypeError, match="unknown SEDS hyperparameter"):
        SEDS(n_component=3)
    with pytest.raises(ValueError):
        est.set_params(n_component=3)
    template = _model(7, 2)
    seen = {}

    def fake_fit_seds(x, x_dot, **kw):
        seen.update(kw, n=len(x))
        return types.SimpleNamespace(
            priors=template.priors_,
            means=template.means_,
            covariances=template.covariances_,
            info={"iterations": 3},
        )

    monkeypatch.setattr(seds_module, "fit_seds", fake_fit_seds)
    x = np.zeros((11, 2))
    assert est.fit(x, x) is est
    assert seen == {"settings": FitSettings(**params), "n": 11}
    np.testing.assert_array_equal(est.A_, template.A_)
    assert est.fit_info_ == {"iterations": 3}


def test_the_fitted_count_does_not_overwrite_the_hyperparameter():
    template = _model(4, 2)
    model = SEDS.from_gmm(template.priors_, template.means_, template.covariances_,
                          n_components=9)
    assert model.n_components == 9 and model.n_components_ == 4
    assert SEDS.from_gmm(template.priors_, template.means_, template.covariances_).n_components == 4


# ------------------------------------------------------------- model files


def _training_info() -> TrainingInfo:
    """A TrainingInfo with numpy scalars and arrays and an infinite entry, as a fit may leave."""
    restart = RestartInfo(
        seed=0, solver="em", objective=1.5, initial_objective=2.0, mse=0.1, initial_mse=0.2,
        status="solved", solver_status="em converged", success=True, iterations=3,
        evaluations=5, kkt_error=1e-3, time_s=0.1, time_solve_s=0.05, constraint_violation=0.0,
        stability_margin=-1e-3, fallback=None, details={"history": np.arange(3)},
    )
    return TrainingInfo(
        restarts=[restart], best_restart=0, solver="em", objective_kind="likelihood",
        objective=np.float64(1.5), status="solved", converged=True, kkt_error=1e-3,
        iterations=3, mse=0.1, initial_mse=0.2, stability_margin=-np.inf, time_s=0.2,
        eigenvalue_bounds=(1e-3, 2.0), n_points=10, scales=(1.0, 2.0),
    )


def _saved(tmp_path, model=None):
    model = model or _model(5, 3, attractor=np.array([0.1, 0.2, -0.3]))
    path = tmp_path / "m.npz"
    model.save(path)
    return model, path


def test_save_load_round_trip_exact(tmp_path):
    model = SEDS.from_gmm(
        *(lambda m: (m.priors_, m.means_, m.covariances_))(_model(6, 3)),
        attractor=np.zeros(3),
        n_components=6,
        objective="mse",
        eigenvalue_bounds=(1e-3, 2.0),
    )
    model.fit_info_ = _training_info()
    path = tmp_path / "sub" / "model.npz"
    model.save(path)
    back = SEDS.load(path)
    for name in ("priors_", "means_", "covariances_", "attractor_", "A_", "b_"):
        np.testing.assert_array_equal(getattr(back, name), getattr(model, name))
    assert back.get_params() == model.get_params()
    expected = _training_info()
    expected.objective, expected.restarts[0].details["history"] = 1.5, [0, 1, 2]
    expected.stability_margin = -np.inf
    assert isinstance(back.fit_info_.objective, float) and back.fit_info_ == expected
    x = np.random.default_rng(9).uniform(-1, 1, size=(10, 3))
    np.testing.assert_array_equal(back.derivatives(x, 4), model.derivatives(x, 4))
    back.save(tmp_path / "again.npz")
    again = SEDS.load(tmp_path / "again.npz")
    np.testing.assert_array_equal(again.covariances_, model.covariances_)


def _rewrite(path, **changes):
    """Rewrite a model file with some arrays changed (None deletes)."""
    _, arrays, meta = load_model(path, "SEDS", {1, 2})
    kind = changes.pop("__kind__", "SEDS")
    meta = changes.pop("__meta__", meta)
    for key, value in changes.items():
        if value is None:
            arrays.pop(key)
        else:
            arrays[key] = value
    save_model(path, kind, 1, arrays, meta)


def test_load_rejects_malformed_files(tmp_path):
    model, path = _saved(tmp_path)
    good = path.read_bytes()

    def fresh():
        path.write_bytes(good)
        return path

    # truncated archive
    path.write_bytes(good[: len(good) // 2])
    with pytest.raises(ValueError, match="not a readable model file"):
        SEDS.load(path)
    # another kind
    _rewrite(fresh(), __kind__="QuatDS")
    with pytest.raises(ValueError, match="QuatDS"):
        SEDS.load(path)
    # NaN entries
    means = model.means_.copy()
    means[1, 2] = np.nan
    _rewrite(fresh(), means=means)
    with pytest.raises(ValueError, match="NaN"):
        SEDS.load(path)
    # non-SPD covariance
    cov = model.covariances_.copy()
    cov[3] = -cov[3]
    _rewrite(fresh(), covariances=cov)
    with pytest.raises(ValueError, match="positive definite"):
        SEDS.load(path)
    # asymmetric covariance
    cov = model.covariances_.copy()
    cov[0, 0, 1] += 0.1
    _rewrite(fresh(), covariances=cov)
    with pytest.raises(ValueError, match="symmetric"):
        SEDS.load(path)
    # wrong shapes
    _rewrite(fresh(), covariances=model.covariances_[:, :4, :4])
    with pytest.raises(ValueError, match="covariances.*shape"):
        SEDS.load(path)
    _rewrite(fresh(), means=model.means_[:, :5])
    with pytest.raises(ValueError, match="even number"):
        SEDS.load(path)
    _rewrite(fresh(), attractor=np.zeros(2))
    with pytest.raises(ValueError, match="attractor.*shape"):
        SEDS.load(path)
    # missing array
    _rewrite(fresh(), priors=None)
    with pytest.raises(ValueError, match="missing array 'priors'"):
        SEDS.load(path)
    # priors not a distribution
    _rewrite(fresh(), priors=model.priors_ * 0.5)
    with pytest.raises(ValueError, match="sum to 1"):
        SEDS.load(path)
    # tampered metadata
    _rewrite(fresh(), __meta__={"params": {"evil": 1}})
    with pytest.raises(ValueError, match="params"):
        SEDS.load(path)
    # a pickled object array in place of the means
    fresh()
    with zipfile.ZipFile(path) as zf:
        members = {name: zf.read(name) for name in zf.namelist()}
    obj = tmp_path / "obj.npy"
    np.save(obj, np.array([{"x": 1}], dtype=object), allow_pickle=True)
    members["means.npy"] = obj.read_bytes()
    with zipfile.ZipFile(path, "w") as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    with pytest.raises(ValueError, match="pickle|readable"):
        SEDS.load(path)
    with pytest.raises(FileNotFoundError):
        SEDS.load(tmp_path / "nothing.npz")


# ------------------------------------------------------------ bad input, bad models


def _unstable(model):
    """``model`` with Gaussian 0's A flipped (Sigma_vx -> -Sigma_vx keeps the joint SPD)."""
    d = model.n_features_in_
    cov = model.covariances_.copy()
    cov[0, d:, :d] *= -1
    cov[0, :d, d:] *= -1
    means = model.means_.copy()
    means[0, d:] *= -1
    return SEDS.from_gmm(model.priors_, means, cov, attractor=model.attractor_)


def test_require_stable_names_the_failed_condition():
    model = _model(9, 3)
    assert model.require_stable() is model
    flipped = _unstable(model)
    lam = np.linalg.eigvalsh(flipped.A_[0] + flipped.A_[0].T)[-1]
    with pytest.raises(ValueError, match=rf"A_\[0\] \+ A_\[0\]\^T has eigenvalue {lam:.3g} >= 0"):
        flipped.require_stable()
    means = model.means_.copy()
    means[2, 3:] += 0.5
    shifted = SEDS.from_gmm(model.priors_, means, model.covariances_)
    with pytest.raises(ValueError, match=r"attractor residual .*b_\[2\].* = 0\.5"):
        shifted.require_stable()
    with pytest.raises(ValueError, match="no parameters"):
        SEDS().require_stable()


def test_load_rejects_an_unstable_model(tmp_path):
    path = tmp_path / "unstable.npz"
    _unstable(_model(5, 3)).save(path)
    with pytest.raises(ValueError, match=r"unstable\.npz.*not stable.*A_\[0\]"):
        SEDS.load(path)


@pytest.mark.parametrize("bad", [0.0, -1.5, -1e-9])
def test_scale_zero_or_negative_is_rejected(bad):
    model = _model(4, 3)
    x = np.zeros((2, 3)) + 0.1
    for call in (
        lambda: model.derivatives(x, scale=bad),
        lambda: model.derivatives(x[0], scale=bad),
        lambda: model.predict(x, scale=bad),
        lambda: model.predict(x[0], scale=bad),
    ):
        with pytest.raises(ValueError, match="scale must be a finite number > 0"):
            call()


@pytest.mark.filterwarnings("ignore:overflow:RuntimeWarning", "ignore:invalid:RuntimeWarning")
def test_huge_inputs_raise_instead_of_returning_nan():
    model = _model(10, 3)
    direction = np.array([0.6, -0.48, 0.64])
    far = 1e155 * direction
    # far but representable: finite (one Gaussian's linear system)
    assert np.isfinite(model.derivatives(1e150 * direction, order=4)).all()
    calls = {
        "derivatives": lambda x: model.derivatives(x, order=4),
        "predict": lambda x: model.predict(x),
        "weights": lambda x: model.weights(x),
        "log_density": lambda x: model.log_density(x),
    }
    for name, call in calls.items():
        with pytest.raises(ValueError, match=rf"SEDS\.{name}: .*x = \[6e\+154"):
            call(far)
        batch = np.vstack([np.zeros(3), far, -far])
        with pytest.raises(ValueError, match=rf"SEDS\.{name}: .*rows \[1, 2\] of x"):
            call(batch)


def test_model_file_hyperparameters_are_validated(tmp_path):
    _, path = _saved(tmp_path)
    good = path.read_bytes()
    _, _, meta = load_model(path, "SEDS", {1, 2})
    for key, value, message in (
        ("n_components", "five", "n_components must be an integer"),
        ("objective", "fastest", "objective"),
        ("solver", 3, "solver"),
        ("tol", -1.0, "tol must be > 0"),
        ("n_restarts", 0, "n_restarts must be >= 1"),
        ("max_iterations", 2.5, "max_iterations must be an integer"),
        ("eigenvalue_bounds", [2.0, 1.0], "alpha < beta"),
        ("random_state", "seed", "random_state must be an integer"),
        ("n_jobs", None, "n_jobs must be an integer"),
        ("verbose", "yes", "verbose must be true or false"),
    ):
        path.write_bytes(good)
        _rewrite(path, __meta__=dict(meta, params=dict(meta["params"], **{key: value})))
        with pytest.raises(ValueError, match=rf"m\.npz: metadata 'params' is invalid: .*{message}"):
            SEDS.load(path)
