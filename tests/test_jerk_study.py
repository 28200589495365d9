"""Jerk studies: cube grid, spike ratios, slice; the jerk's split, maps, summary, command."""

from __future__ import annotations

import json

import numpy as np
import pytest

from seds_drake.ds.seds import SEDS, random_stable_seds
from seds_drake.ds.speed_limit import speed_limited_derivatives
from seds_drake.reporting import jerk_plots
from seds_drake.studies import jerk_study as J


def test_cube_grid_fills_the_cube():
    pts = J.cube_grid([1.0, 2.0, 3.0], 1e-3, 3)
    assert pts.shape == (27, 3)
    np.testing.assert_allclose(pts.min(axis=0), [1.0 - 5e-4, 2.0 - 5e-4, 3.0 - 5e-4])
    np.testing.assert_allclose(pts.max(axis=0), [1.0 + 5e-4, 2.0 + 5e-4, 3.0 + 5e-4])
    np.testing.assert_allclose(pts.mean(axis=0), [1.0, 2.0, 3.0])
    with pytest.raises(ValueError):
        J.cube_grid([0.0], -1.0)
    with pytest.raises(ValueError):
        J.cube_grid([0.0, 0.0], 1.0, 1)


def test_spike_ratios_match_a_point_by_point_computation():
    model = random_stable_seds(3, 2, rng=0)
    out = J.spike_ratios(model, edge=0.05, n_per_axis=4)
    for k, mu in enumerate(model.means_[:, :2]):
        pts = J.cube_grid(mu, 0.05, 4)
        jerk = [np.linalg.norm(model.derivatives(p, order=3)[2]) for p in pts]
        acc = [np.linalg.norm(model.derivatives(p, order=3)[1]) for p in pts]
        np.testing.assert_allclose(out["jerk_ratio_per_gaussian"][k], max(jerk) / min(jerk))
        np.testing.assert_allclose(out["acc_ratio_per_gaussian"][k], max(acc) / min(acc))
    assert out["jerk_ratio"] == max(out["jerk_ratio_per_gaussian"]) >= 1.0


def test_ill_conditioned_gaussian_spikes_more_than_a_round_one():
    # the thesis's cause (4.4.1): one Gaussian with a tiny Sigma_xx eigenvalue
    def model(small):
        cov = np.zeros((2, 4, 4))
        # different linear systems, so the mixing weights h_k shape the flow
        for k, (sxx, A) in enumerate(
            [
                (np.diag([0.2, 0.2]), -np.eye(2)),
                (np.diag([0.2, small]), np.array([[-3.0, 2.0], [-2.0, -3.0]])),
            ]
        ):
            cov[k, :2, :2] = sxx
            cov[k, 2:, :2] = A @ sxx
            cov[k, :2, 2:] = (A @ sxx).T
            cov[k, 2:, 2:] = A @ sxx @ A.T + 0.01 * np.eye(2)
        mx = np.array([[1.0, 0.0], [0.5, 0.5]])
        A_all = cov[:, 2:, :2] @ np.linalg.inv(cov[:, :2, :2])
        means = np.hstack([mx, np.einsum("kij,kj->ki", A_all, mx)])
        return SEDS.from_gmm(np.array([0.5, 0.5]), means, cov)

    sharp = J.spike_ratios(model(1e-5), edge=0.01)
    round_ = J.spike_ratios(model(0.2), edge=0.01)
    assert sharp["jerk_ratio"] > 10 * round_["jerk_ratio"]


def test_slice_and_png(tmp_path):
    model = random_stable_seds(2, 2, rng=1)
    u, v, j = J.jerk_slice(model, model.means_[0, :2], 0.2, n=11)
    assert j.shape == (11, 11) and np.all(j >= 0)
    direct = np.linalg.norm(model.derivatives(np.array([u[3], v[7]]), order=3)[2])
    np.testing.assert_allclose(j[7, 3], direct, rtol=1e-10)
    jerk_plots.plot_jerk_slices({"a": model, "b": model}, tmp_path / "j.png", 0.2, n=11)
    assert (tmp_path / "j.png").stat().st_size > 1000


# ----------------------------------------------------------------------------- jerk maps


def _demos(model, n=4, seed=3):
    """Short rollouts of the model's own flow, as stand-ins for demonstrations."""
    from seds_drake.ds.rollout import rollout

    d = model.n_features_in_
    x0 = np.random.default_rng(seed).uniform(-1.0, 1.0, size=(n, d))
    traj = rollout(model, x0, dt=0.02, n_steps=60, method="rk4").x
    return list(traj)


@pytest.mark.parametrize("K,d", [(1, 2), (4, 2), (10, 3)])
def test_jerk_split_adds_up_to_the_exact_derivatives(K, d):
    model = random_stable_seds(K, d, rng=K + d)
    x = np.random.default_rng(2).uniform(-1.5, 1.5, size=(50, d))
    split = J.jerk_split(model, x, scale=2.5)
    D = model.derivatives(x, order=3, scale=2.5)
    for got, exact in zip((split.velocity, split.acceleration, split.jerk), D, strict=True):
        np.testing.assert_allclose(got, exact, rtol=0, atol=1e-11 * np.abs(exact).max())
    parts = split.transitions_first + split.transitions_second
    np.testing.assert_allclose(split.transitions, parts)
    # the frozen-weight part: (s Abar)^2 xi' with Abar = sum_k h_k A_k
    Abar = np.einsum("nk,kij->nij", model.weights(x), model.A_)
    expected = 2.5**2 * np.einsum("nij,njk,nk->ni", Abar, Abar, D[0])
    np.testing.assert_allclose(split.mixture, expected, rtol=1e-10, atol=1e-14)
    if K == 1:  # one Gaussian: no transitions, the jerk is the linear system's
        np.testing.assert_allclose(split.transitions, 0.0, atol=1e-12 * np.abs(D[2]).max())


def test_principal_plane_spans_planar_points():
    rng = np.random.default_rng(0)
    basis = np.linalg.qr(rng.standard_normal((3, 2)))[0].T
    points = rng.standard_normal((50, 2)) * [3.0, 1.0] @ basis + [0.1, 0.2, 0.3]
    plane = J.principal_plane(points)
    np.testing.assert_allclose(plane @ plane.T, np.eye(2), atol=1e-12)
    # both directions lie in the points' plane, the first along their largest spread
    np.testing.assert_allclose(np.linalg.norm(plane @ basis.T, axis=1), 1.0, rtol=1e-12)
    assert abs(plane[0] @ basis[0]) > 0.99
    with pytest.raises(ValueError):
        J.principal_plane(np.zeros((1, 3)))
    with pytest.raises(ValueError):
        J.principal_plane(np.zeros((5, 1)))


def test_jerk_map_values_match_direct_computations():
    model = random_stable_seds(5, 3, rng=4)
    demos = _demos(model)
    jmap = J.jerk_map(model, demos, scale=3.0, max_speed=0.5, n=15, margin=0.1)
    shape = (len(jmap.v), len(jmap.u))
    assert max(shape) == 15
    for name in (
        "speed",
        "acceleration",
        "jerk",
        "mixture",
        "transitions",
        "data_distance",
        "gaussian_distance",
        "second_weight",
        "limited_speed",
        "limited_acceleration",
        "limited_jerk",
    ):
        assert getattr(jmap, name).shape == shape, name
    np.testing.assert_allclose(jmap.basis @ jmap.basis.T, np.eye(2), atol=1e-12)
    i, j = 4, 9
    point = jmap.origin + jmap.u[j] * jmap.basis[0] + jmap.v[i] * jmap.basis[1]
    D = model.derivatives(point, order=3, scale=3.0)
    for n, name in enumerate(("speed", "acceleration", "jerk")):
        assert getattr(jmap, name)[i, j] == pytest.approx(np.linalg.norm(D[n]), rel=1e-10)
    limited = speed_limited_derivatives(model, point, 3, 3.0, 0.5)
    assert jmap.limited_jerk[i, j] == pytest.approx(np.linalg.norm(limited[2]), rel=1e-10)
    assert jmap.limited_speed.max() < 0.5
    data = np.vstack(demos)
    assert jmap.data_distance[i, j] == pytest.approx(np.linalg.norm(data - point, axis=1).min())
    mahalanobis = [
        np.sqrt((point - mu[:3]) @ np.linalg.solve(S[:3, :3], point - mu[:3]))
        for mu, S in zip(model.means_, model.covariances_, strict=True)
    ]
    assert jmap.gaussian_distance[i, j] == pytest.approx(min(mahalanobis), rel=1e-10)
    assert jmap.second_weight[i, j] == pytest.approx(np.sort(model.weights(point))[-2])
    # the projections of the demonstrations and means
    np.testing.assert_allclose(jmap.demos[0], (demos[0] - jmap.origin) @ jmap.basis.T)
    assert jmap.means.shape == (5, 2) and jmap.attractor.shape == (2,)
    # the plane covers the projected demonstrations with the margin
    projected = np.vstack(jmap.demos)
    assert jmap.u[0] == pytest.approx(projected[:, 0].min() - 0.1)
    assert jmap.v[-1] == pytest.approx(projected[:, 1].max() + 0.1)
    unlimited = J.jerk_map(model, demos, scale=3.0, n=5)
    assert unlimited.limited_jerk is None and unlimited.max_speed is None
    with pytest.raises(ValueError, match="two"):
        J.jerk_map(model, demos[:1])
    with pytest.raises(ValueError, match="max_speed"):
        J.jerk_map(model, demos, max_speed=-1.0)
    with pytest.raises(ValueError, match="margin"):
        J.jerk_map(model, demos, margin=-0.1)


def test_jerk_map_summary_and_pictures(tmp_path):
    model = random_stable_seds(6, 3, rng=5)
    demos = _demos(model)
    jmap = J.jerk_map(model, demos, scale=5.0, max_speed=1.0, n=21)
    threshold = float(np.median(jmap.jerk))
    summary = J.jerk_map_summary(jmap, threshold)
    assert summary["max"]["jerk"] == jmap.jerk.max()
    assert summary["max"]["limited_speed"] < 1.0
    spikes = jmap.jerk > threshold
    assert summary["spikes"]["points"] == int(spikes.sum())
    share = jmap.transitions[spikes] / jmap.jerk[spikes]
    assert summary["spikes"]["transitions_share"]["median"] == pytest.approx(np.median(share))
    assert sum(band["points"] for band in summary["by_data_distance"]) == jmap.jerk.size
    first = summary["by_data_distance"][0]
    inside = jmap.data_distance < J.DISTANCE_BANDS_M[1]
    if inside.any():
        assert first["jerk"]["max"] == jmap.jerk[inside].max()
    json.dumps(summary)  # JSON types only
    split = J.jerk_split(model, np.vstack(demos), 5.0)
    worst = J.split_summary(split)
    assert worst["max"]["jerk"] == pytest.approx(np.linalg.norm(split.jerk, axis=1).max())
    jerk_plots.plot_jerk_map(jmap, tmp_path / "map.png")
    jerk_plots.plot_jerk_map(jmap, tmp_path / "limited.png", limited=True)
    assert (tmp_path / "map.png").stat().st_size > 1000
    assert (tmp_path / "limited.png").stat().st_size > 1000
    with pytest.raises(ValueError, match="speed-limited"):
        jerk_plots.plot_jerk_map(J.jerk_map(model, demos, n=5), tmp_path / "x.png", limited=True)


def test_study_jerk_map_command(tmp_path, capsys):
    from seds_drake.cli import main

    model_file = tmp_path / "m.npz"
    random_stable_seds(4, 3, rng=6, extent=0.2).save(model_file)
    out = tmp_path / "study"
    args = ["study", "jerk-map", "--model", str(model_file), "--scale", "5", "-n", "21"]
    assert main([*args, "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "on the demonstrations" in printed and "jerk_map.json" in printed
    results = json.loads((out / "jerk_map.json").read_text())
    assert results["max_speed"] == pytest.approx(5 * results["demonstrations_top_speed"])
    assert results["max"]["limited_speed"] < results["max_speed"]
    assert results["on_demonstrations"]["limited"]["max"]["velocity"] < results["max_speed"]
    for name in ("jerk_map.png", "jerk_map_limited.png"):
        assert (out / name).stat().st_size > 1000
    assert main([*args, "--max-speed", "none", "--out", str(tmp_path / "none")]) == 0
    assert json.loads((tmp_path / "none" / "jerk_map.json").read_text())["max_speed"] is None
    assert not (tmp_path / "none" / "jerk_map_limited.png").exists()
    assert main([*args, "--max-speed", "0.8", "--out", str(out)]) == 0
    assert json.loads((out / "jerk_map.json").read_text())["max_speed"] == 0.8
    assert main([*args, "--max-speed", "fast", "--out", str(out)]) == 2
    try:  # refused by the option's parser (exit status 2) or by the command (returns 2)
        code = main([*args[:-4], "--scale", "-1", "--out", str(out)])
    except SystemExit as err:
        code = err.code
    assert code == 2
