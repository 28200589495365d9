"""Tests of the jerk-spike study: cube grid, ratios vs a direct computation, slice and PNG."""

from __future__ import annotations

import numpy as np
import pytest

from seds_drake import jerk_study as J
from seds_drake.seds import SEDS, random_stable_seds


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
        for k, (sxx, A) in enumerate([(np.diag([0.2, 0.2]), -np.eye(2)),
                                      (np.diag([0.2, small]), np.array([[-3.0, 2.0],
                                                                        [-2.0, -3.0]]))]):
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
    J.plot_jerk_slices({"a": model, "b": model}, tmp_path / "j.png", 0.2, n=11)
    assert (tmp_path / "j.png").stat().st_size > 1000
