"""ReachingConfig.joint_limit_weight_floor: the projector's joint weight at a limit, the same in
both controllers, keyed only when set, and random-starts' default."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from seds_drake.diagrams import studies
from seds_drake.diagrams.reaching import ReachingConfig, build_reaching_diagram
from seds_drake.diagrams.reaching.parameters import reaching_parameters
from seds_drake.diagrams.reaching.simulate import simulate_reaching
from seds_drake.diagrams.workspace import robot_frame_origin

from seds_drake.core import constants
from seds_drake.data.synthetic import TARGET

#: A start with the elbow 8 mrad under its upper limit (2.5 rad) and joint 1 0.22 rad above its
#: lower one (random start 256 of the free studies): the elbow's weight is in the band at once.
NEAR_LIMIT_Q0 = [-0.7804, 0.8978, 0.4614, 2.4921, 0.0]
CONTROL_PERIOD = 1e-3


def _torques(seds_model, **changes) -> dict[int, np.ndarray]:
    config = ReachingConfig(scale=2.0, reference_orders=3, log_period=CONTROL_PERIOD, **changes)
    reaching = build_reaching_diagram(config, seds_model)
    target = np.asarray(TARGET) + robot_frame_origin(reaching.arm)
    run = simulate_reaching(reaching, NEAR_LIMIT_Q0, target, 0.3)
    # As in test_reaching_controller: the modular logger at t holds the torque of t - T.
    fast = changes.get("controller", "fast") == "fast"
    times = run.t if fast else run.t - CONTROL_PERIOD
    return {
        round(t * 1e6): u
        for t, u in zip(times, run["motor_torque"], strict=True)
        if fast or t >= 0
    }


def _worst(a: dict, b: dict) -> tuple[float, float]:
    common = sorted(set(a) & set(b))
    assert len(common) > 250
    scale = max(np.abs(b[k]).max() for k in common)
    return max(np.abs(a[k] - b[k]).max() for k in common), scale


def test_fast_and_modular_agree_and_the_floor_acts(seds_model):
    fast = _torques(seds_model, joint_limit_weight_floor=0.1)
    modular = _torques(seds_model, joint_limit_weight_floor=0.1, controller="modular")
    worst, scale = _worst(fast, modular)
    assert worst <= 1e-9 * scale, (worst, scale)
    default = _torques(seds_model)
    gap, _ = _worst(fast, default)
    assert gap > 1e-3 * scale, gap  # a weight in the band: the floor changes the torques
    explicit = _torques(seds_model, joint_limit_weight_floor=constants.JOINT_LIMIT_WEIGHT_FLOOR)
    assert all(np.array_equal(explicit[k], default[k]) for k in default)  # None: the constant


@pytest.mark.parametrize("controller", ["fast", "modular"])
def test_the_floor_1_is_the_unweighted_projector(seds_model, controller):
    """random-starts' default floor: every weight is 1, the law without joint-limit weights."""
    floor_1 = _torques(seds_model, joint_limit_weight_floor=1.0, controller=controller)
    unweighted = _torques(seds_model, avoid_joint_limits=False, controller=controller)
    worst, scale = _worst(floor_1, unweighted)
    assert worst <= 1e-9 * scale, (worst, scale)
    weighted = _torques(seds_model, joint_limit_weight_floor=0.1, controller=controller)
    gap, _ = _worst(floor_1, weighted)
    assert gap > 1e-3 * scale, gap


def test_config_checks_it_and_keys_it_only_when_set():
    from seds_drake.diagrams.arm import make_arm_plant

    assert "joint_limit_weight_floor" not in ReachingConfig().json_value()
    assert ReachingConfig(joint_limit_weight_floor=0.1).json_value()[
        "joint_limit_weight_floor"
    ] == 0.1  # fmt: skip
    for bad in (0.0, -0.1, 1.5, float("nan")):
        with pytest.raises(ValueError, match="joint_limit_weight_floor"):
            ReachingConfig(joint_limit_weight_floor=bad)
    arm = make_arm_plant(5)[0]
    floor = reaching_parameters(ReachingConfig(joint_limit_weight_floor=0.3), arm).joint_limits[3]
    assert floor == 0.3
    assert reaching_parameters(ReachingConfig(), arm).joint_limits[3] == 0.01


def test_random_starts_default_and_option():
    import argparse

    from seds_drake.commands import random_starts as command

    assert command._base_config().joint_limit_weight_floor == 1.0
    assert studies.RANDOM_START_JOINT_LIMIT_WEIGHT_FLOOR == 1.0
    parser = argparse.ArgumentParser()
    command.register(parser.add_subparsers())
    args = parser.parse_args(["random-starts", "--model", "m.npz", "--joint-limit-floor", "0.3"])
    assert command._settings(args)[0].joint_limit_weight_floor == 0.3
    args = parser.parse_args(["random-starts", "--model", "m.npz"])
    assert command._settings(args)[0].joint_limit_weight_floor == 1.0
    args = parser.parse_args(["random-starts", "--model", "m.npz", "--obstacle-speed", "none"])
    assert command._settings(args)[0].obstacle_speed is None
    import seds_drake.diagrams.scenarios as scenarios_module

    layouts = Path(scenarios_module.__file__).with_name("obstacle_scenarios.yaml")
    shelf = ["--scenario-file", str(layouts), "--scenario-name", "shelf"]
    args = parser.parse_args(["random-starts", "--model", "m.npz", *shelf])
    assert command._settings(args)[0].obstacle_speed == studies.RANDOM_START_OBSTACLE_SPEED_M_S
    args = parser.parse_args(["random-starts", "--model", "m.npz"])
    assert command._settings(args)[0].obstacle_speed is None  # inert without obstacles
