"""Rollouts of a learned DS (Euler / RK4) and the streamline plot."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from scipy.linalg import expm  # noqa: E402

from seds_drake.ds.rollout import plot_streamlines, rollout  # noqa: E402
from seds_drake.ds.seds import SEDS, random_stable_seds  # noqa: E402


def _starts(model: SEDS, n: int, seed: int) -> np.ndarray:
    """Uniform starts in a box twice the extent of the Gaussians' means around their centre."""
    d = model.n_features_in_
    mu = model.means_[:, :d]
    centre = 0.5 * (mu.min(0) + mu.max(0))
    half = np.maximum(0.5 * (mu.max(0) - mu.min(0)), 0.5)
    return np.random.default_rng(seed).uniform(centre - 2 * half, centre + 2 * half, size=(n, d))


@pytest.mark.parametrize(
    "K,d,method,dt", [(5, 2, "euler", 1e-2), (15, 3, "euler", 1e-2), (35, 3, "rk4", 5e-2)]
)
def test_stable_models_converge_from_1000_starts(K, d, method, dt):
    model = random_stable_seds(K, d, np.random.default_rng(K * d), attractor=np.full(d, 0.25))
    assert model.stability_margin() < 0
    x0 = _starts(model, 1000, seed=K)
    res = rollout(model, x0, dt=dt, t_max=60.0, method=method, tol=1e-3, record_every=50)
    assert res.converged.all(), int((~res.converged).sum())
    assert (res.steps_to_converge > 0).all()
    assert np.linalg.norm(res.final - model.attractor_, axis=1).max() <= 1e-3


def test_converge_with_thesis_euler_step():
    model = random_stable_seds(35, 3, np.random.default_rng(3))
    res = rollout(
        model, _starts(model, 1000, seed=1), dt=1e-3, t_max=60.0, tol=1e-3, record_every=1000
    )
    assert res.converged.all()


def test_lyapunov_distance_decreases_along_rk4_rollouts():
    model = random_stable_seds(10, 3, np.random.default_rng(5))
    res = rollout(model, _starts(model, 200, seed=2), dt=1e-2, n_steps=300, method="rk4")
    dist = np.linalg.norm(res.x - model.attractor_, axis=-1)  # (M, T)
    assert (np.diff(dist, axis=1) <= 1e-12).all()


def test_linear_model_matches_matrix_exponential_with_expected_orders():
    model = random_stable_seds(1, 2, np.random.default_rng(6))
    A = model.A_[0]
    x0 = np.array([[1.0, -0.5], [-0.3, 0.8]])
    exact = x0 @ expm(A * 1.0).T
    errs = {}
    for method in ("euler", "rk4"):
        errs[method] = []
        for dt in (0.02, 0.01):
            res = rollout(model, x0, dt=dt, n_steps=round(1.0 / dt), method=method)
            assert res.t[-1] == pytest.approx(1.0)
            errs[method].append(np.abs(res.final - exact).max())
    assert 1.8 < errs["euler"][0] / errs["euler"][1] < 2.2  # first order
    assert 14.0 < errs["rk4"][0] / errs["rk4"][1] < 18.0  # fourth order
    assert errs["rk4"][1] < 1e-8


def test_scale_speeds_up_the_flow():
    model = random_stable_seds(4, 2, np.random.default_rng(7))
    x0 = np.array([1.0, 0.5])
    slow = rollout(model, x0, dt=1e-3, n_steps=2000, method="rk4")
    fast = rollout(model, x0, dt=1e-3, n_steps=1000, method="rk4", scale=2.0)
    np.testing.assert_allclose(fast.final, slow.final, atol=1e-9)


def test_shapes_recording_and_freezing():
    model = random_stable_seds(3, 3, np.random.default_rng(8))
    x0 = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])  # the second starts at the attractor
    fixed = rollout(model, x0, dt=1e-2, n_steps=25, record_every=10)
    assert fixed.x.shape == (2, 4, 3)  # steps 0, 10, 20, 25
    np.testing.assert_allclose(fixed.t, [0.0, 0.1, 0.2, 0.25])
    assert fixed.steps_to_converge[1] == 0 and fixed.converged[1]
    full = rollout(model, x0, dt=1e-2, n_steps=25)
    np.testing.assert_array_equal(full.x[:, [0, 10, 20, 25]], fixed.x)
    # Euler recursion by hand
    x = x0.copy()
    for _ in range(25):
        x = x + 1e-2 * model.predict(x)
    np.testing.assert_allclose(full.final, x, rtol=1e-13, atol=1e-15)
    free = rollout(model, x0[0], dt=1e-2, t_max=30.0, tol=1e-2)
    assert free.x.ndim == 2 and isinstance(free.converged, bool) and free.converged
    k = free.steps_to_converge
    assert np.linalg.norm(free.x[k] - model.attractor_) <= 1e-2 < np.linalg.norm(free.x[k - 1])
    assert len(free.t) == k + 1  # stops once every point is within tol
    capped = rollout(model, x0[0], dt=1e-2, t_max=0.05, tol=1e-9)
    assert not capped.converged and capped.steps_to_converge == -1 and len(capped.t) == 6


def test_rollout_validation():
    model = random_stable_seds(2, 2, np.random.default_rng(9))
    with pytest.raises(ValueError, match="x0"):
        rollout(model, np.zeros(3))
    with pytest.raises(ValueError, match="NaN"):
        rollout(model, np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="method"):
        rollout(model, np.zeros(2), method="midpoint")
    with pytest.raises(ValueError, match="dt"):
        rollout(model, np.zeros(2), dt=0.0)
    with pytest.raises(ValueError, match="n_steps"):
        rollout(model, np.zeros(2), n_steps=-1)
    with pytest.raises(ValueError, match="attractor"):
        rollout(SEDS(), np.zeros(2))


def test_plot_streamlines_draws_flow_and_demonstrations():
    model = random_stable_seds(6, 2, np.random.default_rng(10))
    demos = [rollout(model, np.array([1.5, 1.0]), dt=1e-2, n_steps=200).x]
    fig, ax = plt.subplots()
    out = plot_streamlines(model, ax=ax, demonstrations=demos, resolution=30)
    assert out is ax
    assert len(ax.collections) >= 1  # the streamlines
    assert len(ax.lines) == 2  # one demonstration and the attractor marker
    x0, x1 = ax.get_xlim()
    assert x0 < model.means_[:, 0].min() and x1 > model.means_[:, 0].max()
    plt.close(fig)
    with pytest.raises(ValueError, match="2-D"):
        plot_streamlines(random_stable_seds(2, 3, 0))
    with pytest.raises(ValueError, match="bounds"):
        plot_streamlines(model, bounds=(1.0, 0.0, 0.0, 1.0))
