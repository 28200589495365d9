"""The null-space PD's nominal posture of a run (``ReachingConfig.null_space_nominal``)."""

import numpy as np
import pytest
from seds_drake.diagrams.reaching import ReachingConfig, reaching_parameters
from seds_drake.diagrams.scenario_files import load_scenario
from seds_drake.diagrams.scenarios import get_scenario, run_scenario

from seds_drake.core import constants

CONTROL_PERIOD = 1e-3
POSTURE = [0.3, 0.6, -0.2, 0.9, 0.1]


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ([0.0, 0.5, 0.0, 0.5], "must be 5 finite joint angles"),
        ([0.0, 0.5, 0.0, float("nan"), 0.0], "must be 5 finite joint angles"),
        ("posture", "must be 5 finite joint angles"),
        ([-1.01, 0.5, 0.0, 0.5, 0.0], r"joint 1 at -1.01 rad is outside its limits \[-1, 3.1\]"),
        ([0.0, 0.5, 0.0, -0.1, 0.0], r"joint 4 at -0.1 rad is outside its limits \[0, 2.5\]"),
    ],
)
def test_a_bad_posture_is_refused_in_one_line(value, message):
    with pytest.raises(ValueError, match="null_space_nominal") as error:
        ReachingConfig(null_space_nominal=value)
    assert "\n" not in str(error.value)
    with pytest.raises(ValueError, match=message):
        ReachingConfig(null_space_nominal=value)


def test_the_posture_is_checked_against_the_arm_it_runs_on():
    config = ReachingConfig(null_space_nominal=POSTURE)
    with pytest.raises(ValueError, match="must be 7 finite joint angles"):
        config.replace(n_dof=7)
    seven = ReachingConfig(n_dof=7, null_space_nominal=POSTURE + [0.5, -0.5])
    with pytest.raises(ValueError, match="joint 7 at -0.7 rad"):
        seven.replace(null_space_nominal=POSTURE + [0.5, -0.7])


def test_the_posture_reaches_the_parameters_and_none_keeps_the_defaults():
    from seds_drake.diagrams.arm import make_arm_plant

    arm, _ = make_arm_plant(5)
    default = reaching_parameters(ReachingConfig(), arm).null_space
    np.testing.assert_array_equal(default[2], constants.NULL_SPACE_NOMINAL_5DOF_RAD)
    config = ReachingConfig(null_space_nominal=np.array(POSTURE))
    assert config.null_space_nominal == POSTURE  # kept as a plain list
    given = reaching_parameters(config, arm).null_space
    np.testing.assert_array_equal(given[2], POSTURE)
    np.testing.assert_array_equal(given[0], default[0])
    np.testing.assert_array_equal(given[1], default[1])
    assert config.json_value()["null_space_nominal"] == POSTURE
    assert "null_space_nominal" not in ReachingConfig().json_value()
    assert config != ReachingConfig() and config == ReachingConfig(null_space_nominal=POSTURE)


def test_the_scenario_yaml_key_sets_the_posture():
    scenario = load_scenario(scenario_text=f"{{config: {{null_space_nominal: {POSTURE}}}}}")
    assert scenario.config.null_space_nominal == POSTURE
    with pytest.raises(ValueError, match="null_space_nominal: joint 2 at 2.7 rad"):
        load_scenario(scenario_text="{config: {null_space_nominal: [0, 2.7, 0, 0.5, 0]}}")


def _tick_torques(run, fast: bool) -> dict[int, np.ndarray]:
    # As tests/test_reaching_controller.py: the modular logger at t holds the tick at t - T.
    times = run.t if fast else run.t - CONTROL_PERIOD
    return {
        round(t * 1e6): u for t, u in zip(times, run["motor_torque"], strict=True) if fast or t >= 0
    }


def test_both_controllers_pull_towards_the_given_posture(seds_model):
    torques = {}
    for controller, posture in (("fast", POSTURE), ("modular", POSTURE), ("fast", None)):
        scenario = get_scenario("fast_all")
        scenario.duration = 0.3
        scenario.config = scenario.config.replace(
            controller=controller, log_period=CONTROL_PERIOD, null_space_nominal=posture
        )
        run = run_scenario(scenario, seds_model).run
        torques[controller, posture is None] = _tick_torques(run, controller == "fast")
    fast, modular = torques["fast", False], torques["modular", False]
    default = torques["fast", True]
    common = sorted(set(fast) & set(modular))
    assert len(common) > 250
    scale = max(np.abs(modular[k]).max() for k in common)
    assert max(np.abs(fast[k] - modular[k]).max() for k in common) <= 1e-9 * scale
    # ... and the posture changes them (the test could not tell otherwise).
    assert max(np.abs(fast[k] - default[k]).max() for k in common) > 1e-3 * scale
