"""ReachingConfig.null_space_max_speed: the null-space pull saturated per joint, keyed only when
set, and random-starts' default (fast and modular torques: tests/test_reaching_controller.py)."""

from __future__ import annotations

import numpy as np
import pytest
from seds_drake.diagrams import studies
from seds_drake.diagrams.reaching import ReachingConfig
from seds_drake.diagrams.scenarios import get_scenario, run_scenario

#: A posture far from the scenario's start (joint 1 by 0.8 rad): the pull saturates.
FAR_POSTURE = [0.8, 0.52, 0.3, 0.52, 0.0]


def _run(seds_model, **changes):
    scenario = get_scenario("fast_all")
    scenario.duration = 0.3
    scenario.config = scenario.config.replace(log_period=1e-3,
                                              null_space_nominal=FAR_POSTURE, **changes)
    return run_scenario(scenario, seds_model).run


def test_it_acts_and_none_is_the_linear_pd(seds_model):
    linear = _run(seds_model)["joint_velocity_reference"]
    assert np.array_equal(_run(seds_model, null_space_max_speed=None)["joint_velocity_reference"],
                          linear)
    saturated = _run(seds_model, null_space_max_speed=0.3)["joint_velocity_reference"]
    assert np.abs(saturated - linear).max() > 0.05


def test_config_checks_it_and_keys_it_only_when_set():
    assert "null_space_max_speed" not in ReachingConfig().json_value()
    assert ReachingConfig(null_space_max_speed=1.0).json_value()["null_space_max_speed"] == 1.0
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="null_space_max_speed"):
            ReachingConfig(null_space_max_speed=bad)


def test_random_starts_default():
    from seds_drake.commands.random_starts import _base_config

    assert _base_config().null_space_max_speed == studies.RANDOM_START_NULL_SPACE_MAX_SPEED_RAD_S
