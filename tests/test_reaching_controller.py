"""The fast reaching loop against the modular one and the C++ drive against the Python reference.

- ReachingController (one compiled call per tick) and the modular diagram
  (one LeafSystem per module) give the same motor torques on full scenarios;
- SymbolicElasticDrive (symbolic, evaluated in C++) gives the spring torques, stop
  and friction torques and motor accelerations of PythonElasticDrive + JointStops
  + LinkFriction, and the same trajectories;
- the controller as a plain object: input checks, torque limits, saturation.
"""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder
from seds_drake.diagrams.arm import (
    add_arm_plant,
    joint_velocity_limits,
    make_arm_plant,
    motor_effort_limits,
)
from seds_drake.diagrams.reaching import ReachingConfig, reaching_controller
from seds_drake.diagrams.scenarios import CONVERGENCE_TOLERANCE_M, get_scenario, run_scenario
from seds_drake.systems.elastic_drive import (
    AddSymbolicElasticDrive,
    SymbolicElasticDrive,
    default_drive_model,
)
from seds_drake.systems.elastic_joints import PythonElasticDrive
from seds_drake.systems.joint_stops import default_joint_stops
from seds_drake.systems.link_friction import LinkFriction

from seds_drake.arm.springs import default_motor_friction
from seds_drake.core import constants
from seds_drake.data import synthetic_reaching
from seds_drake.ds.quatds import QuatDS

CONTROL_PERIOD = 1e-3


@pytest.fixture(scope="module")
def quat_model():
    return QuatDS(n_components=3).fit(synthetic_reaching())


def _tick_torques(run, fast: bool) -> dict[int, np.ndarray]:
    """Motor torque by the tick (in microseconds) that computed it.

    The fast loop logs each tick's signals at the tick; the modular logger at t
    holds the torque the EspController computed at t - T (Drake publishes
    before the update due at t).
    """
    times = run.t if fast else run.t - CONTROL_PERIOD
    return {
        round(t * 1e6): u for t, u in zip(times, run["motor_torque"], strict=True) if fast or t >= 0
    }


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "max_speed", "joint_speed_fraction"),
    [
        ("fast_all", None, None),
        ("push", None, None),
        ("perturb_x", None, None),
        ("pose_7dof", None, None),
        ("fast_all", 0.8, None),
        # limits well below the runs' peak joint speeds (2.9 and 1.1 rad/s), so that they act
        ("fast_all", None, 0.3),
        ("pose_7dof", None, 0.15),
    ],
)
def test_fast_and_modular_controllers_give_the_same_torques(
    name, max_speed, joint_speed_fraction, seds_model, quat_model
):
    torques, metrics = {}, {}
    for controller in ("fast", "modular"):
        scenario = get_scenario(name)
        scenario.config = scenario.config.replace(
            controller=controller,
            max_speed=max_speed,
            joint_speed_fraction=joint_speed_fraction,
            log_period=CONTROL_PERIOD,
        )
        result = run_scenario(scenario, seds_model, quat_model)
        torques[controller] = _tick_torques(result.run, controller == "fast")
        metrics[controller] = result.metrics
        if joint_speed_fraction is not None:
            # the joint references stay below the fraction of the URDF limits, the run converges
            arm, _ = make_arm_plant(scenario.config.n_dof)
            limits = joint_speed_fraction * joint_velocity_limits(arm)
            ratio = np.abs(result.run["joint_velocity_reference"]) / limits
            assert 0.8 < ratio.max() < 1.0, ratio.max()
            assert result.metrics["final_error_m"] < CONVERGENCE_TOLERANCE_M
    common = sorted(set(torques["fast"]) & set(torques["modular"]))
    assert len(common) > 0.95 * get_scenario(name).duration / CONTROL_PERIOD
    scale = max(np.abs(torques["modular"][k]).max() for k in common)
    worst = max(np.abs(torques["fast"][k] - torques["modular"][k]).max() for k in common)
    assert worst <= 1e-9 * scale, (worst, scale)
    # The fast loop logs at its ticks, the modular one 1 ms later: the arm moves in between.
    assert metrics["fast"]["final_error_m"] == pytest.approx(
        metrics["modular"]["final_error_m"], abs=1e-5
    )


def test_fast_loop_reaches_the_target(seds_model):
    result = run_scenario("fast_all", seds_model)
    m = result.metrics
    assert m["finite"]
    assert m["final_error_m"] < 0.05 * CONVERGENCE_TOLERANCE_M, m["final_error_m"]
    assert m["peak_tcp_speed_m_s"] > 0.5


def test_fixed_1ms_steps_are_accurate(seds_model):
    """The default fixed 1 ms RK3 steps against a quarter of the step and against error control."""
    finals = {}
    for name, changes in (
        ("default", {}),
        ("quarter", {"max_step_size": 2.5e-4}),
        ("error control", {"use_error_control": True}),
    ):
        scenario = get_scenario("fast_all")
        for key, value in changes.items():
            setattr(scenario.config.simulator, key, value)
        run = run_scenario(scenario, seds_model).run
        finals[name] = run["link_state"]
    for name in ("quarter", "error control"):
        assert finals[name].shape == finals["default"].shape
    n = finals["default"].shape[1] // 2
    assert np.abs(finals["quarter"][:, :n] - finals["default"][:, :n]).max() < 1e-5
    assert np.abs(finals["error control"][:, :n] - finals["default"][:, :n]).max() < 1e-7


def _drive_diagram(model, form):
    """The 5-DoF plant with the drive's systems added flat (AddSymbolicElasticDrive) or nested
    (SymbolicElasticDrive)."""
    builder = DiagramBuilder()
    arm = add_arm_plant(builder, 5)
    if form == "flat":
        drive = AddSymbolicElasticDrive(builder, arm, model)
    else:
        drive = builder.AddSystem(SymbolicElasticDrive(model))
        plant = arm.plant
        builder.Connect(plant.get_state_output_port(), drive.get_link_state_input_port())
        builder.Connect(drive.get_link_torque_output_port(), plant.get_actuation_input_port())
    builder.ExportInput(drive.get_motor_torque_input_port(), "u")
    return builder.Build(), arm, drive


def _evaluate(port, root_context):
    return port.Eval(port.get_system().GetMyContextFromRoot(root_context))


@pytest.mark.parametrize("form", ["flat", "diagram"])
def test_symbolic_drive_matches_the_python_systems(form):
    """Spring, stop and friction torques and motor accelerations to 1e-12 at random states."""
    n = 5
    arm, _ = make_arm_plant(n)
    limits = motor_effort_limits(arm)
    model = default_drive_model(
        arm, motor_friction=default_motor_friction(n), link_friction=1.0, torque_limits=limits
    )
    diagram, arm, drive = _drive_diagram(model, form)
    context = diagram.CreateDefaultContext()
    joints = PythonElasticDrive(model.springs, model.motor_inertia, model.motor_friction, limits)
    joints_context = joints.CreateDefaultContext()
    stops = default_joint_stops(arm)
    friction = LinkFriction(
        constants.LINK_VISCOUS_FRICTION_NMS_PER_RAD[:n], constants.LINK_COULOMB_FRICTION_NM[:n], n
    )
    plant = arm.plant
    low, high = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    rng = np.random.default_rng(0)
    saturated = 0
    for _ in range(20):
        q = rng.uniform(low - 0.1, high + 0.1)  # also inside the stops
        v = rng.normal(0, 1.0, n)
        theta = q + rng.normal(0, 0.1, n)
        theta_dot = rng.normal(0, 1.0, n)
        u = rng.normal(0, 250.0, n)  # some beyond the limits
        saturated += int(np.any(np.abs(u) > limits))
        plant.SetPositionsAndVelocities(plant.GetMyMutableContextFromRoot(context), np.r_[q, v])
        drive_context = drive.GetMyMutableContextFromRoot(context)
        drive.set_motor_state(drive_context, theta, theta_dot)
        diagram.GetInputPort("u").FixValue(context, u)
        link_torque = _evaluate(drive.get_link_torque_output_port(), context)
        expected = model.springs.torque(theta - q) + stops.torque(q, v) + friction.torque(v)
        np.testing.assert_allclose(link_torque, expected, rtol=1e-12, atol=1e-12)
        applied = _evaluate(drive.get_applied_motor_torque_output_port(), context)
        np.testing.assert_array_equal(applied, np.clip(u, -limits, limits))
        # Motor accelerations: the drive's derivatives against PythonElasticDrive'.
        motors_context = drive.motors.GetMyContextFromRoot(context)
        derivatives = drive.motors.AllocateTimeDerivatives()
        drive.motors.CalcTimeDerivatives(motors_context, derivatives)
        joints.set_motor_state(joints_context, theta, theta_dot)
        joints.get_motor_torque_input_port().FixValue(joints_context, u)
        joints.get_link_state_input_port().FixValue(joints_context, np.r_[q, v])
        reference = joints.AllocateTimeDerivatives()
        joints.CalcTimeDerivatives(joints_context, reference)
        np.testing.assert_allclose(
            derivatives.CopyToVector(), reference.CopyToVector(), rtol=1e-12, atol=1e-12
        )
    assert saturated > 5


def test_symbolic_and_python_drives_give_the_same_trajectories(seds_model):
    runs = {}
    for drive in ("symbolic", "python"):
        scenario = get_scenario("perturb_y")
        scenario.config = scenario.config.replace(drive=drive, link_friction=1.0)
        scenario.duration = 1.5
        runs[drive] = run_scenario(scenario, seds_model).run
    x_cpp, x_py = runs["symbolic"]["tcp_position"], runs["python"]["tcp_position"]
    assert x_cpp.shape == x_py.shape
    # Same model, different evaluation order: the integrator's accuracy (1e-4) bounds it.
    assert np.abs(x_cpp - x_py).max() < 1e-6


@pytest.fixture(scope="module")
def controller(seds_model):
    return reaching_controller(ReachingConfig(n_dof=5, scale=5.0), seds_model)


def _state(controller, seed=1):
    rng = np.random.default_rng(seed)
    q = np.deg2rad([10.0, 40.0, 5.0, 60.0, 3.0]) + rng.normal(0, 0.05, controller.n)
    v = rng.normal(0, 0.3, controller.n)
    return q, v, q + 0.01, v * 1.1, np.array([0.45, -0.3, 1.25])


def test_controller_step_is_a_plain_call(controller):
    q, v, theta, theta_dot, target = _state(controller)
    u = controller.step(0.3, q, v, theta, theta_dot, target)
    assert u.shape == (controller.n,) and np.all(np.isfinite(u))
    # The same inputs give the same torque (no hidden state between ticks).
    np.testing.assert_array_equal(controller.step(0.3, q, v, theta, theta_dot, target), u)
    for name in ("tcp_position", "joint_velocity_reference", "link_acceleration"):
        assert np.all(np.isfinite(controller.signal(name))), name


@pytest.mark.parametrize("name", ["q", "v", "theta", "theta_dot", "target"])
def test_controller_names_a_non_finite_input(controller, name):
    q, v, theta, theta_dot, target = _state(controller)
    values = {"q": q, "v": v, "theta": theta, "theta_dot": theta_dot, "target": target}
    values[name] = values[name].copy()
    values[name][0] = np.nan
    with pytest.raises(ValueError, match=f"^{name} contains NaN or infinite values"):
        controller.step(0.3, *values.values())


def test_pose_controller_needs_the_target_orientation(seds_model, quat_model):
    pose = reaching_controller(
        ReachingConfig(n_dof=7, scale=2.0, orientation=True), seds_model, quat_model
    )
    q = np.deg2rad([10.0, 40.0, 5.0, 60.0, 3.0, 5.0, 0.0])
    with pytest.raises(ValueError, match="target_orientation"):
        pose.step(0.3, q, np.zeros(7), q, np.zeros(7), np.array([0.45, -0.3, 1.25]))
    u = pose.step(0.3, q, np.zeros(7), q, np.zeros(7), [0.45, -0.3, 1.25], [1.0, 0, 0, 0])
    assert np.all(np.isfinite(u))


def test_torque_above_the_limit_is_clipped_and_flagged(seds_model):
    unlimited = reaching_controller(
        ReachingConfig(n_dof=5, scale=5.0, actuator_limits=False), seds_model
    )
    q, v, theta, theta_dot, target = _state(unlimited)
    theta = q + 0.3  # a large spring deflection asks for a large torque
    u_free = unlimited.step(0.5, q, v, theta, theta_dot, target)
    limited = reaching_controller(ReachingConfig(n_dof=5, scale=5.0), seds_model)
    limits = limited.settings.torque_limits
    assert np.any(np.abs(u_free) > limits), (u_free, limits)
    u = limited.step(0.5, q, v, theta, theta_dot, target)
    np.testing.assert_array_equal(u, np.clip(u_free, -limits, limits))
    np.testing.assert_array_equal(limited.signal("saturated"), np.abs(u_free) > limits)


def test_run_with_saturating_limits_still_converges(seds_model):
    """Motors weaker than the run's peak torque saturate and the arm still arrives."""
    result_free = run_scenario("fast_all", seds_model)
    arm, _ = make_arm_plant(5)
    ratio = np.abs(result_free.run["motor_torque"]).max(axis=0) / motor_effort_limits(arm)
    scale = 0.8 * ratio.max()  # the most loaded motor gets 80 % of the torque it used
    scenario = get_scenario("fast_all")
    scenario.config = scenario.config.replace(torque_limit_scale=scale)
    result = run_scenario(scenario, seds_model)
    weak = scale * motor_effort_limits(arm)
    saturated = result.run["saturated"]
    assert saturated.any(), "the weak motors never saturated"
    assert np.all(np.abs(result.run["motor_torque"]).max(axis=0) <= weak + 1e-12)
    assert result.metrics["finite"]
    assert result.metrics["final_error_m"] < 0.1 * CONVERGENCE_TOLERANCE_M, result.metrics


# -- the fidelity options: actuation delay, diagonal damping, softer springs -------------------


def _ticks_through_the_delay(seds_model, controller: str, ticks: int):
    """Torques each controller computed and the torques its motors got, at mid-tick times."""
    from pydrake.systems.analysis import Simulator
    from seds_drake.diagrams.reaching import build_reaching_diagram
    from seds_drake.diagrams.scenarios import DEFAULT_START_OFFSET
    from seds_drake.diagrams.workspace import robot_frame_origin, solve_configuration

    from seds_drake.data.synthetic import TARGET

    config = ReachingConfig(scale=5.0, controller=controller, actuation_delay_ticks=ticks)
    reaching = build_reaching_diagram(config, seds_model, log=False)
    target = np.asarray(TARGET) + robot_frame_origin(reaching.arm)
    q0 = solve_configuration(reaching.arm, target + np.asarray(DEFAULT_START_OFFSET))
    # The start state and the delay's buffer as simulate_reaching sets them, stepped by hand.
    simulator = Simulator(reaching.diagram)
    context = simulator.get_mutable_context()
    plant = reaching.arm.plant
    plant.SetPositions(plant.GetMyMutableContextFromRoot(context), q0)
    drive = reaching.drive
    theta0 = drive.equilibrium_motor_position(plant, q0)
    drive.set_motor_state(drive.GetMyMutableContextFromRoot(context), theta0)
    hold = drive.springs.torque(theta0 - q0)
    if ticks:
        delay = reaching.actuation_delay
        buffer = delay.GetMyMutableContextFromRoot(context).get_mutable_discrete_state(0)
        buffer.SetFromVector(np.tile(hold, buffer.size() // 5))
    reaching.input_port("target_position").FixValue(context, target)
    reaching.input_port("external_wrench").FixValue(context, np.zeros(6))
    simulator.Initialize()
    source = reaching.controller if controller == "fast" else reaching.esp_controller
    assert source is reaching.torque_source
    computed, applied = [], []
    for k in range(12):
        simulator.AdvanceTo((k + 0.5) * CONTROL_PERIOD)
        computed.append(_evaluate(source.get_motor_torque_output_port(), context))
        applied.append(_evaluate(drive.get_motor_torque_input_port(), context))
    return np.array(computed), np.array(applied), hold


@pytest.mark.parametrize("controller", ["fast", "modular"])
def test_a_one_tick_actuation_delay_applies_each_torque_one_tick_later(seds_model, controller):
    computed, applied, hold = _ticks_through_the_delay(seds_model, controller, 1)
    np.testing.assert_array_equal(applied[1:], computed[:-1])
    # The first tick gets the torque of the controller's initialization, at the same time.
    np.testing.assert_array_equal(applied[0], computed[0])
    assert np.abs(np.diff(computed, axis=0)).max() > 1e-6  # the torques do change per tick
    now, through, _ = _ticks_through_the_delay(seds_model, controller, 0)
    np.testing.assert_array_equal(through, now)


def test_two_ticks_of_delay_shift_by_two(seds_model):
    computed, applied, hold = _ticks_through_the_delay(seds_model, "fast", 2)
    np.testing.assert_array_equal(applied[2:], computed[:-2])
    np.testing.assert_allclose(applied[0], hold, rtol=1e-12)  # the buffer's start torque


@pytest.mark.parametrize("options", [
    {"link_damping": "diagonal"}, {"spring_stiffness_scale": 0.5}, {"actuation_delay_ticks": 1},
    # the null-space pull saturated, towards a posture 0.8 rad off in joint 1 (it saturates)
    {"null_space_max_speed": 0.3, "null_space_nominal": [0.8, 0.52, 0.3, 0.52, 0.0]},
])
def test_fidelity_options_give_the_same_torques_in_both_controllers(seds_model, options):
    torques = {}
    for controller in ("fast", "modular"):
        scenario = get_scenario("fast_all")
        scenario.duration = 0.3
        scenario.config = scenario.config.replace(
            controller=controller, log_period=CONTROL_PERIOD, **options
        )
        torques[controller] = _tick_torques(run_scenario(scenario, seds_model).run,
                                            controller == "fast")
    common = sorted(set(torques["fast"]) & set(torques["modular"]))
    assert len(common) > 250
    scale = max(np.abs(torques["modular"][k]).max() for k in common)
    worst = max(np.abs(torques["fast"][k] - torques["modular"][k]).max() for k in common)
    assert worst <= 1e-9 * scale, (worst, scale)


def test_diagonal_damping_is_the_constant_and_softer_springs_reach_both_models(seds_model):
    from seds_drake.diagrams.reaching import build_reaching_diagram

    from seds_drake.control.esp import ModalDamping

    diagonal = reaching_controller(ReachingConfig(link_damping="diagonal"), seds_model)
    np.testing.assert_array_equal(
        diagonal.settings.damping, constants.ESP_LINK_DAMPING_NMS_PER_RAD[:5]
    )
    assert isinstance(reaching_controller(ReachingConfig(), seds_model).settings.damping,
                      ModalDamping)
    soft = ReachingConfig(spring_stiffness_scale=0.25, link_damping="diagonal")
    model = reaching_controller(soft, seds_model)
    k0 = 0.25 * constants.SPRING_STIFFNESS_NM_PER_RAD[:5]
    np.testing.assert_allclose(model.settings.springs.stiffness, k0)
    np.testing.assert_allclose(model.settings.springs.progression,
                               constants.SPRING_PROGRESSION_PER_RAD[:5])
    # The constant diagonal keeps its damping ratios on the softer springs.
    np.testing.assert_allclose(model.settings.damping,
                               0.5 * constants.ESP_LINK_DAMPING_NMS_PER_RAD[:5])
    reaching = build_reaching_diagram(soft, seds_model, log=False)
    np.testing.assert_allclose(reaching.drive.springs.stiffness, k0)


def test_run_metrics_count_saturated_ticks_and_flag_speeds_above_the_limits(seds_model):
    """A run built to trip both: weak motors, and velocity limits below the run's peaks."""
    from seds_drake.diagrams.arm import joint_velocity_limits
    from seds_drake.diagrams.scenarios import summarize

    scenario = get_scenario("fast_velocity_only")
    scenario.config = scenario.config.replace(torque_limit_scale=0.01,
                                              log_period=CONTROL_PERIOD)
    result = run_scenario(scenario, seds_model)
    m = result.metrics
    flags = result.run["saturated"]
    # Logged at every tick, the flags sum to the exact count.
    assert m["saturated_ticks_per_joint"] == flags.sum(axis=0).astype(int).tolist()
    assert m["saturated_ticks"] == int(flags.sum()) > 10
    arm, _ = make_arm_plant(5)
    assert m["velocity_limits_rad_s"] == joint_velocity_limits(arm).tolist()
    n = 5
    peaks = np.abs(result.run["link_state"][:, n:]).max(axis=0)
    np.testing.assert_allclose(m["peak_link_speed_rad_s"], peaks)
    low = 0.5 * np.maximum(peaks, 1e-3)
    tripped = summarize(result.run, result.target_world, scenario.duration,
                        velocity_limits=low)
    assert tripped["velocity_limit_exceeded"] and all(tripped["link_speed_exceeded"])
    # At the default log period the count still covers every tick.
    scenario.config = scenario.config.replace(log_period=2 * CONTROL_PERIOD)
    again = run_scenario(scenario, seds_model).metrics
    assert again["saturated_ticks_per_joint"] == m["saturated_ticks_per_joint"]


def test_the_tick_record_grows_and_is_cleared_per_run(seds_model):
    from seds_drake.systems.reaching_controller_system import TickRecord

    record = TickRecord(3, capacity=2)
    for k in range(5):
        record.append(0.001 * k, np.full(3, float(k)))
    np.testing.assert_array_equal(record.times, 0.001 * np.arange(5))
    np.testing.assert_array_equal(record.rows[:, 0], np.arange(5.0))
    record.clear()
    assert record.count == 0 and record.rows.shape == (0, 3)
    # Two runs of one diagram: each run's signals are its own ticks, at the tick times.
    from seds_drake.diagrams.reaching import build_reaching_diagram, simulate_reaching
    from seds_drake.diagrams.scenarios import DEFAULT_START_OFFSET
    from seds_drake.diagrams.workspace import robot_frame_origin, solve_configuration

    from seds_drake.data.synthetic import TARGET

    reaching = build_reaching_diagram(ReachingConfig(scale=5.0, log_period=0.001), seds_model)
    target = np.asarray(TARGET) + robot_frame_origin(reaching.arm)
    q0 = solve_configuration(reaching.arm, target + np.asarray(DEFAULT_START_OFFSET))
    first = simulate_reaching(reaching, q0, target, 0.02)
    second = simulate_reaching(reaching, q0, target, 0.02)
    np.testing.assert_array_equal(first.t, 0.001 * np.arange(20))
    np.testing.assert_array_equal(second.t, first.t)
    np.testing.assert_array_equal(second["motor_torque"], first["motor_torque"])


def test_the_controller_as_one_system_gives_the_plain_step(controller):
    """ReachingControllerSystem (the parts in a Diagram of their own) at its initialization tick."""
    from seds_drake.systems.reaching_controller_system import ReachingControllerSystem

    system = ReachingControllerSystem(controller, 0.001)
    context = system.CreateDefaultContext()
    q, v, theta, theta_dot, target = _state(controller)
    system.get_link_state_input_port().FixValue(context, np.r_[q, v])
    system.get_motor_state_input_port().FixValue(context, np.r_[theta, theta_dot])
    system.get_target_position_input_port().FixValue(context, target)
    system.ExecuteInitializationEvents(context)
    u = system.get_motor_torque_output_port().Eval(context)
    np.testing.assert_array_equal(u, controller.step(0.0, q, v, theta, theta_dot, target))
    signals = system.get_signals_output_port().Eval(context)
    np.testing.assert_array_equal(signals, controller.signals)
    with pytest.raises(ValueError, match="no target_orientation"):
        system.get_target_orientation_input_port()
    # The speed guard is a Parameter of each context; the controller's own setting is kept.
    tight = context.Clone()
    guard = controller.max_joint_speed
    system.set_max_joint_speed(tight, 0.5 * np.abs(v).max())
    from seds_drake.control.reaching_controller import LinkSpeedExceeded

    with pytest.raises(LinkSpeedExceeded, match="link speed exceeded"):
        system.ExecuteInitializationEvents(tight)
    assert controller.max_joint_speed == guard == 20.0
    system.ExecuteInitializationEvents(context)
    np.testing.assert_array_equal(system.get_motor_torque_output_port().Eval(context), u)


def test_add_elastic_drive_names_a_bad_model_before_adding_anything():
    builder = DiagramBuilder()
    arm = add_arm_plant(builder, 5)
    before = len(builder.GetSystems())
    with pytest.raises(ValueError, match="model must be a DriveModel"):
        AddSymbolicElasticDrive(builder, arm, model="springs")
    other, _ = make_arm_plant(7)
    with pytest.raises(ValueError, match="the drive has 7 joints, the arm 5"):
        AddSymbolicElasticDrive(builder, arm, default_drive_model(other))
    assert len(builder.GetSystems()) == before
