"""ReachingConfig.max_acceleration / max_jerk in the fast tick and in the modular diagram.

- the fast tick (kernels.speed_limit.bounded_point_derivatives) and the modular diagram
  (SedsSystem with bounded_derivatives) give the same torques to 1e-9;
- unset bounds (None or inf) give today's speed-limited tick bit for bit;
- the sent TCP speed stays below max_speed, the motor velocity reference is logged.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from seds_drake.diagrams.reaching import ReachingConfig
from seds_drake.diagrams.scenarios import get_scenario, run_scenario

CONTROL_PERIOD = 1e-3
V, A, J = 1.32, 10.0, 300.0


def _run(seds_model, **changes):
    scenario = get_scenario("fast_all")
    scenario.config = scenario.config.replace(log_period=CONTROL_PERIOD, **changes)
    return run_scenario(scenario, seds_model).run


def _tick_torques(run, fast: bool) -> dict[int, np.ndarray]:
    # as tests/test_reaching_controller.py: the modular logger at t holds the tick at t - T
    times = run.t if fast else run.t - CONTROL_PERIOD
    return {round(t * 1e6): u for t, u in zip(times, run["motor_torque"], strict=True)
            if fast or t >= 0}


@pytest.mark.slow
def test_fast_and_modular_give_the_same_torques_with_the_bounds(seds_model):
    torques = {}
    for controller in ("fast", "modular"):
        run = _run(seds_model, controller=controller, max_speed=V, max_acceleration=A,
                   max_jerk=J)
        torques[controller] = _tick_torques(run, controller == "fast")
    common = sorted(set(torques["fast"]) & set(torques["modular"]))
    assert len(common) > 0.95 * get_scenario("fast_all").duration / CONTROL_PERIOD
    scale = max(np.abs(torques["modular"][k]).max() for k in common)
    worst = max(np.abs(torques["fast"][k] - torques["modular"][k]).max() for k in common)
    assert worst <= 1e-9 * scale, (worst, scale)


def test_unset_bounds_are_the_speed_limit_bit_for_bit_and_set_ones_act(seds_model):
    plain = _run(seds_model, max_speed=V)
    unset = _run(seds_model, max_speed=V, max_acceleration=math.inf, max_jerk=None)
    np.testing.assert_array_equal(plain["motor_torque"], unset["motor_torque"])
    bounded = _run(seds_model, max_speed=V, max_acceleration=A, max_jerk=J)
    assert not np.allclose(bounded["motor_torque"], plain["motor_torque"], atol=1e-6)
    speed = np.linalg.norm(bounded["cartesian_velocity"], axis=1)
    assert speed.max() < V
    acc = np.linalg.norm(bounded["cartesian_acceleration"], axis=1)
    acc_plain = np.linalg.norm(plain["cartesian_acceleration"], axis=1)
    assert acc.max() < acc_plain.max()  # measured, not a guarantee (speed-limit.md)
    # ESP's motor velocity reference a (2.5), logged per tick
    assert bounded["motor_velocity_reference"].shape == bounded["motor_torque"].shape
    assert np.all(np.isfinite(bounded["motor_velocity_reference"]))
    assert np.abs(bounded["motor_velocity_reference"]).max() > 0.1


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan")])
def test_bad_bounds_are_refused_naming_the_field(bad):
    for name in ("max_acceleration", "max_jerk"):
        with pytest.raises(ValueError, match=name):
            ReachingConfig(**{name: bad})
