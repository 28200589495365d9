"""random-starts --signals: each simulated run's logged signals, and the smallest singular value
of the TCP's position Jacobian along it, checked against a finite-difference Jacobian."""

from __future__ import annotations

import numpy as np
import pytest
from seds_drake.diagrams.arm import make_arm_plant
from seds_drake.diagrams.reaching import ReachingConfig
from seds_drake.diagrams.studies import random_start_study


def _tcp_position(arm, context, q):
    arm.plant.SetPositions(context, q)
    return arm.plant.CalcPointsPositions(
        context, arm.tcp_frame, np.zeros(3), arm.plant.world_frame()).ravel()


def _sigma_min_by_differences(arm, q, h=1e-6):
    """The smallest singular value of the central-difference Jacobian of the TCP position."""
    context = arm.plant.CreateDefaultContext()
    columns = []
    for i in range(len(q)):
        step = np.zeros(len(q))
        step[i] = h
        columns.append((_tcp_position(arm, context, q + step)
                        - _tcp_position(arm, context, q - step)) / (2 * h))
    return np.linalg.svd(np.column_stack(columns), compute_uv=False)[-1]


def test_the_signals_of_each_simulated_run(seds_model, tmp_path):
    config = ReachingConfig(scale=2.0, reference_orders=3)
    runs = tmp_path / "runs.jsonl"
    with pytest.warns(UserWarning, match="no start region"):
        summary = random_start_study(seds_model, config=config, duration=0.2, indices=[256, 3],
                                     out=runs, signals_dir=tmp_path / "signals")
    assert sorted(p.name for p in (tmp_path / "signals").iterdir()) == [
        "run_256.npz", "run_3.npz"]
    record = {r["index"]: r for r in summary["runs"]}[256]
    arm = make_arm_plant(5)[0]
    with np.load(tmp_path / "signals" / "run_256.npz", allow_pickle=False) as npz:
        link_state, t = npz["link_state"], npz["t"]
        sigma = npz["task_sigma_min"]
        assert np.array_equal(npz["lower_limits_rad"], arm.plant.GetPositionLowerLimits())
        assert npz["motor_velocity_reference"].shape == (len(t), 5)
    np.testing.assert_allclose(link_state[0, :5], record["q0"], atol=1e-9)
    assert sigma.shape == t.shape and np.all(sigma > 0)
    for i in (0, len(t) // 2, len(t) - 1):
        assert sigma[i] == pytest.approx(_sigma_min_by_differences(arm, link_state[i, :5]),
                                         rel=1e-6)
    # Resumed from the run log: nothing is simulated again, so no signals are written, and the
    # folder is not part of the runs' keys.
    with pytest.warns(UserWarning, match="no start region"):
        again = random_start_study(seds_model, config=config, duration=0.2, indices=[256, 3],
                                   out=runs, signals_dir=tmp_path / "again")
    assert again["runs"] == summary["runs"]
    assert not (tmp_path / "again").exists()
