"""Integration tests of the closed-loop reaching diagram and the thesis's scenarios (short runs)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from seds_drake.diagrams.reaching import (
    Event,
    ReachingConfig,
    build_reaching_diagram,
    simulate_reaching,
)
from seds_drake.diagrams.scenarios import (
    CONVERGENCE_TOLERANCE_M,
    SCENARIOS,
    get_scenario,
    grasp_closure,
    run_scenario,
)

from seds_drake.data import preprocess, synthetic_reaching
from seds_drake.data.synthetic import TARGET
from seds_drake.ds.seds import SEDS


@pytest.fixture(scope="module")
def fast_runs(seds_model):
    return {name: run_scenario(name, seds_model) for name in ("fast_velocity_only", "fast_all")}


def test_fast_reach_converges_without_nan(fast_runs):
    for name, result in fast_runs.items():
        m = result.metrics
        assert m["finite"], name
        # The runs end about 0.2 mm from the target; 1 mm leaves a margin a regression breaks.
        assert m["final_error_m"] < 1e-3, (name, m["final_error_m"])
        assert np.isfinite(m["convergence_time_s"]), name
        assert m["peak_tcp_speed_m_s"] > 0.5, (name, m["peak_tcp_speed_m_s"])


def test_full_references_overshoot_less_than_velocity_only(fast_runs):
    vel = max(fast_runs["fast_velocity_only"].metrics["overshoot_m"])
    full = max(fast_runs["fast_all"].metrics["overshoot_m"])
    assert full < vel, (full, vel)


def test_full_references_track_joint_velocity_better(fast_runs):
    vel = fast_runs["fast_velocity_only"].metrics
    full = fast_runs["fast_all"].metrics
    # About half the error of the velocity-only run in both (thesis Fig. 5.9).
    assert full["joint_velocity_rms_error_rad_s"] < 0.7 * vel["joint_velocity_rms_error_rad_s"]
    assert (full["joint_acceleration_rms_error_rad_s2"]
            < 0.75 * vel["joint_acceleration_rms_error_rad_s2"])


def test_target_moved_mid_run_is_reached(seds_model):
    result = run_scenario("perturb_z", seds_model)
    final_target = result.run.final_target
    assert not np.allclose(final_target, result.target_world)
    assert result.metrics["final_error_m"] < 2e-3  # about 0.5 mm


def test_push_is_rejected(seds_model):
    result = run_scenario("push", seds_model)
    run = result.run
    push_time = get_scenario("push").events[0].time
    err = np.linalg.norm(run["tcp_position"] - result.target_world, axis=1)
    after = run.t > push_time
    assert err[after].max() > 2 * err[run.t <= push_time][-1], "the push did not move the hand"
    assert err[after].max() > 5e-3  # a push of about 1.6 cm
    assert result.metrics["final_error_m"] < 2e-3  # back to about 0.5 mm


def test_steady_state_error_shrinks_with_scale_under_friction(seds_model):
    from seds_drake.diagrams.studies import steady_state_study

    rows = steady_state_study(seds_model, scales=(1.0, 5.0), reference_orders=(3,), duration=3.0)
    slow, fast = (r["steady_state_error_m"] for r in rows)
    assert all(r["finite"] for r in rows)
    assert fast < 0.5 * slow, (slow, fast)


def test_pose_reaching_on_the_7dof_arm_with_quatds(seds_model):
    from seds_drake.ds.quatds import QuatDS

    quat_model = QuatDS(n_components=3).fit(synthetic_reaching())
    result = run_scenario("pose_7dof", seds_model, quat_model)
    m = result.metrics
    assert m["finite"]
    assert m["final_error_m"] < 2e-3  # about 0.4 mm
    # From about 30 to 4.4 deg in 4 s (QuatDS moves at the demonstrations' pace).
    assert m["orientation_final_error_deg"] < 0.2 * m["orientation_start_error_deg"], m


def test_divergence_guard_stops_a_runaway_run(seds_model):
    from seds_drake.diagrams.reaching import ReachingDiverged

    reaching = build_reaching_diagram(ReachingConfig(), seds_model)
    q0 = np.array([0.0, 0.5, 0.0, 1.5, 0.0])
    with pytest.raises(ReachingDiverged, match="link speed exceeded"):
        # A guard far below normal reaching speeds must trip.
        simulate_reaching(reaching, q0, np.array([0.5, -0.3, 1.2]), 1.0, max_joint_speed=1e-3)


@pytest.fixture(scope="module")
def demo_model():
    """The demo's model: K = 10 with the default eigenvalue bounds."""
    from seds_drake.core import constants

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = preprocess(synthetic_reaching())
        bounds = (constants.EIGENVALUE_LOWER_M2, constants.EIGENVALUE_UPPER_M2)
        return SEDS(n_components=10, eigenvalue_bounds=bounds).fit(ds.x, ds.x_dot)


@pytest.mark.slow
def test_random_start_study_small(demo_model):
    """The demo's model reaches from random starts (the README has n = 200)."""
    from seds_drake.diagrams.studies import random_start_study

    result = random_start_study(demo_model, n=6, seed=0, duration=4.0)
    assert result["n_runs"] == 6 == len(result["final_errors_m"])
    assert result["converged"] + len(result["diverged"]) <= 6
    assert result["converged"] == 6, result
    assert result["worst_convergence_time_s"] > 0


@pytest.mark.slow
def test_scale5_random_starts_with_the_speed_limit_all_converge(demo_model):
    """Scale 5 from random starts, with the random starts' speed limit: within 5 mm, none
    stopped by a limit (docs/results/random_starts_scale5.json has n = 1000)."""
    from seds_drake.diagrams.studies import RANDOM_START_MAX_SPEED_M_S, random_start_study

    config = ReachingConfig(scale=5.0, reference_orders=3, max_speed=RANDOM_START_MAX_SPEED_M_S)
    result = random_start_study(demo_model, n=6, seed=0, config=config, duration=4.0)
    assert result["converged"] == 6, result["statuses"]
    assert result["stopped_by_limit"] == 0
    assert result["worst_final_error_m"] < 0.005
    limits = np.array(result["runs"][0]["limits"]["velocity_limits_rad_s"])
    assert np.all(np.array(result["peak_link_speed_rad_s"]) <= limits)
    assert np.all(np.array(result["peak_motor_speed_rad_s"]) <= limits)


#: Starts (5-DoF joint angles, rad) that once ended in a runaway or a stall: two
#: through the shoulder near q_2 = 90 deg (a light mode the constant diagonal link
#: damping over-damped beyond what the 1 kHz controller can follow), one folding
#: the elbow past its limit towards the folded singularity, one that drives
#: joint 1 into its stop (a weighted task inverse sent the task to nearly
#: singular joints there).
HARD_STARTS = (
    (-1.0, 1.1831, 0.3638, 1.9837, 0.0),
    (-0.5779, 1.9297, -0.3574, 1.2362, 0.0),
    (-0.5798, 0.2003, 0.7202, 1.5754, 0.0),
    (-0.7499, 0.5222, 0.0786, 1.4866, 0.0),
)


@pytest.mark.slow
@pytest.mark.parametrize(
    "q0", HARD_STARTS, ids=["shoulder-a", "shoulder-b", "elbow-stop", "joint1-stop"]
)
def test_hard_random_starts_converge(demo_model, q0):
    from seds_drake.diagrams.workspace import robot_frame_origin

    reaching = build_reaching_diagram(ReachingConfig(scale=2.0, reference_orders=3), demo_model)
    target = np.asarray(TARGET) + robot_frame_origin(reaching.arm)
    run = simulate_reaching(reaching, np.array(q0), target, 5.0)
    lower = reaching.arm.plant.GetPositionLowerLimits()
    upper = reaching.arm.plant.GetPositionUpperLimits()
    q = run["link_state"][:, :5]
    assert np.all(q > lower - 0.05) and np.all(q < upper + 0.05)  # the stops hold
    assert np.linalg.norm(run["tcp_position"][-1] - target) < CONVERGENCE_TOLERANCE_M


def test_grasp_closure_signal():
    np.testing.assert_allclose(grasp_closure([1.0, 0.15, 0.08, 0.01, 0.0]), [0, 0, 0.5, 1, 1])


def test_scenarios_are_valid_data():
    assert {"unscaled", "fast_velocity_only", "fast_all", "fast_snap", "push"} <= set(SCENARIOS)
    for s in SCENARIOS.values():
        assert s.duration > 0 and len(s.start_offset) == 3
    with pytest.raises(ValueError, match="unknown scenario"):
        get_scenario("nope")


def test_bad_configuration_and_inputs(seds_model):
    with pytest.raises(ValueError, match="reference_orders"):
        ReachingConfig(reference_orders=5)
    with pytest.raises(ValueError, match="7-DoF"):
        ReachingConfig(n_dof=5, orientation=True)
    with pytest.raises(ValueError, match="scale"):
        ReachingConfig(scale=0.0)
    with pytest.raises(ValueError, match="kind"):
        Event(0.1, "teleport", (0.0, 0.0, 0.0))
    reaching = build_reaching_diagram(ReachingConfig(), seds_model)
    with pytest.raises(ValueError, match="q0"):
        simulate_reaching(reaching, np.zeros(3), np.zeros(3), 0.1)
    with pytest.raises(ValueError, match="target_position"):
        simulate_reaching(reaching, np.zeros(5), [np.nan, 0, 0], 0.1)


def test_simulate_reaching_rejects_what_would_hang_or_run_away(seds_model):
    from seds_drake.diagrams.workspace import robot_frame_origin, solve_configuration

    reaching = build_reaching_diagram(ReachingConfig(), seds_model)
    target = np.asarray(TARGET) + robot_frame_origin(reaching.arm)
    q0 = solve_configuration(reaching.arm, target + np.array([-0.2, -0.3, 0.05]))
    with pytest.raises(ValueError, match="duration must be a finite number"):
        simulate_reaching(reaching, q0, target, float("inf"))
    with pytest.raises(ValueError, match="event's value must be finite"):
        Event(0.1, "target", (np.nan, 0.0, 0.0))
    with pytest.raises(ValueError, match="event time"):
        Event(float("inf"), "wrench", (0.0,) * 6)
    beyond = q0.copy()
    beyond[3] = reaching.arm.plant.GetPositionUpperLimits()[3] + 0.3
    with pytest.raises(
        ValueError, match="q0 is beyond the joint limits: " + reaching.arm.joint_names[3]
    ):
        simulate_reaching(reaching, beyond, target, 0.1)
    far = target + np.array([2.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="unreachable"):
        simulate_reaching(reaching, q0, far, 0.1)
    with pytest.raises(ValueError, match="unreachable"):
        simulate_reaching(reaching, q0, target, 0.1, events=[Event(0.05, "target", tuple(far))])
