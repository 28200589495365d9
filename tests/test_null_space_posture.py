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


# ----------------------------------------------------------------- the branch posture


@pytest.fixture(scope="module")
def arm_and_target():
    from seds_drake.diagrams.arm import make_arm_plant
    from seds_drake.diagrams.workspace import robot_frame_origin

    from seds_drake.data.synthetic import TARGET

    arm, _ = make_arm_plant(5)
    return arm, np.asarray(TARGET, dtype=float) + robot_frame_origin(arm)


def _start(arm, target, index):
    """The start configuration of random start ``index`` (seed 0, the synthetic set's box)."""
    from seds_drake.diagrams.studies import (
        START_MARGIN_M,
        demonstration_start_offsets,
        random_start_offsets,
        random_start_rng,
    )
    from seds_drake.diagrams.workspace import solve_configuration

    offset = random_start_offsets(
        1, random_start_rng(0, index), demonstration_start_offsets(), START_MARGIN_M
    )[0]
    return solve_configuration(arm, target + offset)


@pytest.mark.parametrize("index", [42, 316, 0, 1])
def test_the_branch_posture_is_on_the_target_inside_the_shrunk_limits_in_the_start_branch(
    arm_and_target, index
):
    from seds_drake.diagrams.postures import BRANCH_POSTURE_MARGIN_RAD, branch_posture
    from seds_drake.diagrams.workspace import solve_configuration, tcp_position

    arm, target = arm_and_target
    q0 = _start(arm, target, index)
    posture = branch_posture(arm, target, q0)
    assert np.linalg.norm(tcp_position(arm, posture) - target) < 2e-5
    plant = arm.plant
    lower = plant.GetPositionLowerLimits() + BRANCH_POSTURE_MARGIN_RAD
    upper = plant.GetPositionUpperLimits() - BRANCH_POSTURE_MARGIN_RAD
    assert np.all(posture >= lower) and np.all(posture <= upper)
    ReachingConfig(null_space_nominal=posture)  # a valid setting
    # A second solver (Drake's IK with the URDF limits, nearest q0 from q0) agrees up to the
    # margin; the default posture's solution is no nearer q0.
    reference = solve_configuration(arm, target, q_preferred=q0, q_guess=q0)
    default = solve_configuration(arm, target)
    # (solve_configuration's target box is 1e-4 m per axis, ten times this one's)
    assert np.linalg.norm(posture - q0) <= np.linalg.norm(default - q0) + 1e-3
    if index in (42, 316):  # stall starts: their branch (joint 2 high) meets the target on
        # joint 1's lower limit, the default posture's solution lies in the other branch
        assert posture[1] > 2.5 and default[1] < 1.0
        assert posture[0] == pytest.approx(lower[0], abs=1e-6)
        assert np.linalg.norm(posture - q0) < np.linalg.norm(default - q0) - 0.2
        if index == 42:
            assert np.abs(posture - reference).max() < 0.01
        else:  # from q0 alone the solver slides into the other branch, farther from q0
            assert reference[1] < 1.0
            assert np.linalg.norm(posture - q0) < np.linalg.norm(reference - q0) - 0.2
    else:  # an interior branch posture: the same solution as the other solver
        assert np.abs(posture - reference).max() < 1e-3


def test_no_branch_posture_is_one_clear_line(arm_and_target):
    from seds_drake.diagrams.postures import branch_posture

    arm, target = arm_and_target
    q0 = _start(arm, target, 42)
    # the stall start's branch reaches the target only within 2.3 mrad of joint 1's limit
    with pytest.raises(ValueError, match="no configuration reaches the TCP target") as error:
        branch_posture(arm, target, q0, margin=0.01)
    assert "\n" not in str(error.value)
    with pytest.raises(ValueError, match="no configuration reaches"):
        branch_posture(arm, target + np.array([2.0, 0.0, 0.0]), q0)
    with pytest.raises(ValueError, match="leaves joint 1 no range"):
        branch_posture(arm, target, q0, margin=3.0)
    with pytest.raises(ValueError, match="q_start must be 5 finite joint angles"):
        branch_posture(arm, target, q0[:3])
    with pytest.raises(ValueError, match="tcp_target must be a finite"):
        branch_posture(arm, [0.0, np.nan, 0.0], q0)


# ----------------------------------------------------------------- closed loop


def test_a_stall_start_reaches_the_target_with_the_branch_posture(seds_model):
    # Random start 42 at scale 5 with the demonstrations' speed limit (random-starts --scale 5
    # --max-speed demos): the default posture stalls it on joint 1's limit short of the target.
    from seds_drake.diagrams.studies import (
        RANDOM_START_JOINT_SPEED_FRACTION,
        demonstration_start_offsets,
        demonstrations_top_speed,
        random_start_run,
    )
    from seds_drake.diagrams.studies.model_file import ModelFile

    config = ReachingConfig(
        scale=5.0,
        max_speed=5.0 * demonstrations_top_speed(),
        joint_speed_fraction=RANDOM_START_JOINT_SPEED_FRACTION,
    )
    model, offsets = ModelFile.of(seds_model), demonstration_start_offsets()
    runs = {
        policy: random_start_run(model, config, 0, 42, 2.0, offsets, null_space_posture=policy)
        for policy in ("branch", "default")
    }
    branch, default = runs["branch"], runs["default"]
    assert branch["status"] == "converged" and branch["final_error_m"] < 1e-3
    assert branch["null_space_posture"] == "branch"
    assert branch["null_space_nominal_rad"][0] == pytest.approx(-0.999, abs=1e-6)
    assert default["status"] == "joint limit" and default["final_error_m"] > 5e-3
    assert default["null_space_nominal_rad"] == pytest.approx(
        constants.NULL_SPACE_NOMINAL_5DOF_RAD.tolist()
    )


def test_the_study_records_each_posture_and_its_policy(seds_model, tmp_path):
    from seds_drake.diagrams.studies import random_start_study

    config = ReachingConfig(scale=5.0)
    with pytest.warns(UserWarning, match="no start region"):
        summary = random_start_study(seds_model, config=config, duration=0.2, indices=[42, 3],
                                     out=tmp_path / "runs.jsonl")
    assert summary["null_space_posture"] == "branch"
    runs = {r["index"]: r for r in summary["runs"]}
    assert sorted(runs) == [3, 42]
    assert runs[42]["null_space_posture"] == "branch"
    assert runs[42]["null_space_nominal_rad"][0] == pytest.approx(-0.999, abs=1e-6)
    for bad, message in (({"null_space_posture": "nearest"}, "null_space_posture must be one of"),
                         ({"indices": [1, 1]}, "indices must be distinct integers >= 0"),
                         ({"indices": [-1]}, "indices must be distinct integers >= 0")):
        with pytest.raises(ValueError, match=message):
            random_start_study(seds_model, config=config, duration=0.2, **bad)


def test_a_start_without_a_branch_posture_runs_with_the_configuration_s(arm_and_target,
                                                                         monkeypatch):
    from seds_drake.diagrams.studies import random_starts

    arm, target = arm_and_target
    q0 = _start(arm, target, 42)

    def none(*args, **kwargs):
        raise ValueError("no configuration reaches the TCP target")

    monkeypatch.setattr(random_starts, "branch_posture", none)
    config = ReachingConfig(null_space_nominal=POSTURE)
    nominal, source = random_starts.run_posture(arm, config, target, q0, "branch")
    assert source == "default (no branch posture)" and nominal.tolist() == POSTURE
    nominal, source = random_starts.run_posture(arm, ReachingConfig(), target, q0, "default")
    assert source == "default"
    np.testing.assert_array_equal(nominal, constants.NULL_SPACE_NOMINAL_5DOF_RAD)
    assert random_starts.run_posture(arm, config.replace(null_space=False), target, q0,
                                     "branch") == (None, None)


SAME = "default (same branch)"


@pytest.mark.parametrize("index, source", [(42, "branch"), (316, "branch"), (0, SAME), (1, SAME)])
def test_other_branch_takes_the_branch_posture_only_for_a_start_in_another_branch(
    arm_and_target, index, source
):
    from seds_drake.diagrams.postures import branch_posture
    from seds_drake.diagrams.studies import random_starts
    from seds_drake.diagrams.workspace import solve_configuration

    arm, target = arm_and_target
    q0 = _start(arm, target, index)
    nominal, got = random_starts.run_posture(arm, ReachingConfig(), target, q0, "other-branch")
    assert got == source
    default = constants.NULL_SPACE_NOMINAL_5DOF_RAD
    own = solve_configuration(arm, target, q_preferred=default, q_guess=default)
    gap = np.abs(branch_posture(arm, target, q0) - own).max()
    if source == "branch":  # the stall starts' branch: joint 2 high, far from the default's
        assert gap > 2.0
        np.testing.assert_array_equal(nominal, branch_posture(arm, target, q0))
    else:
        assert gap < 0.5
        np.testing.assert_array_equal(nominal, default)
