"""Real-time factor of plant + PythonElasticDrive + EspController, and where the time goes.

Scenarios, each ``--duration`` seconds simulated (default 2 s), the
controller sampled at ``--control-period`` (default 1 ms, zero-order hold)
and the continuous plant + motor states integrated with fixed-step RK3 at
the same step (``--step``):

- ``hold``: tracking mode, q_d constant; the arm starts at rest with
  unloaded springs (motors at q) and must lift itself to the pose;
- ``track``: tracking mode, a 0.7 Hz sinusoid q_d(t) with all feed-forward
  derivatives up to snap;
- ``velocity``: velocity mode (the thesis's, q_d := q) with the same
  sinusoid's velocity ... snap references.

Reported per scenario: the best-of-``--repeats`` wall time and the real-time
factor (simulated / wall seconds), the tracking error, and the integrator's
accuracy: the largest link-angle difference to the same run at a quarter of
the step.  "Where the time goes" times the parts in isolation, in
microseconds per call (best of five blocks, at random states):

- the ESP law with the controller's default modal D(q) on the compiled
  backend: ``torque`` without input checks (what the controller calls once
  per control period) and ``evaluate`` with them (the EspTerms record);
  ``torque`` with a constant diagonal D; and ``evaluate`` on the plant
  backend (pydrake calls), the reference the compiled one replaces;
- the EspController's discrete update in the bench's diagram: its ports,
  input checks and the law (the reference source's outputs cached);
- the sinusoid joint reference source's five outputs at a new time (the
  controller evaluates them once per period);
- one PythonElasticDrive spring torque + time derivatives after a new motor
  state (what every integrator stage costs it; the state write is listed
  apart);
- one plant time-derivative evaluation, and a plant-only simulation with
  the same integrator (its real-time factor).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from seds_drake.core.constants import NULL_SPACE_NOMINAL_7DOF_RAD

SCENARIOS = ("hold", "track", "velocity")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--n-dof", type=int, choices=(5, 7), default=7, help="arm joints")
    parser.add_argument("--duration", type=float, default=2.0, help="simulated seconds")
    parser.add_argument("--control-period", type=float, default=1e-3, help="controller period, s")
    parser.add_argument("--step", type=float, default=1e-3, help="fixed RK3 step, s")
    parser.add_argument("--integrator", default="runge_kutta3", help="Drake integrator scheme")
    parser.add_argument("--repeats", type=int, default=3, help="timing repeats (best is kept)")
    parser.add_argument(
        "--no-accuracy", action="store_true", help="skip the quarter-step accuracy runs"
    )


def _build(scenario: str, n_dof: int, control_period: float):
    from pydrake.systems.framework import DiagramBuilder

    from seds_drake.diagrams.arm import SinusoidJointReference, add_arm_plant
    from seds_drake.systems.elastic_joints import AddPythonElasticDrive
    from seds_drake.systems.esp_controller import REFERENCE_PORTS, AddEspController

    builder = DiagramBuilder()
    arm = add_arm_plant(builder, n_dof=n_dof)
    joints = AddPythonElasticDrive(builder, arm)
    mode = "velocity" if scenario == "velocity" else "tracking"
    controller = AddEspController(builder, arm, joints, mode=mode, control_period=control_period)
    q0 = NULL_SPACE_NOMINAL_7DOF_RAD[:n_dof] + np.deg2rad([0, 0, 0, 30, 0, 0, 0])[:n_dof]
    amplitude = np.zeros(n_dof) if scenario == "hold" else np.full(n_dof, 0.1)
    reference = builder.AddSystem(SinusoidJointReference(q0, amplitude, 0.7))
    orders = (1, 2, 3, 4) if mode == "velocity" else (0, 1, 2, 3, 4)
    for order in orders:
        builder.Connect(
            reference.get_output_port_by_order(order),
            controller.GetInputPort(REFERENCE_PORTS[order]),
        )
    return builder.Build(), arm, joints, controller, reference


def _run_scenario(scenario: str, args, step: float, repeats: int):
    from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator

    best = np.inf
    for _ in range(repeats):
        diagram, arm, joints, _, reference = _build(scenario, args.n_dof, args.control_period)
        simulator = Simulator(diagram)
        context = simulator.get_mutable_context()
        plant_context = arm.plant.GetMyMutableContextFromRoot(context)
        q0 = reference.value(0.0, 0)
        arm.plant.SetPositions(plant_context, q0)
        joint_context = joints.GetMyMutableContextFromRoot(context)
        if scenario == "hold":
            joints.set_motor_state(joint_context, q0)  # unloaded springs: the arm sags first
        else:
            arm.plant.SetVelocities(plant_context, reference.value(0.0, 1))
            joints.set_motor_state(joint_context, joints.equilibrium_motor_position(arm.plant, q0))
        ResetIntegratorFromFlags(simulator, args.integrator, step)
        simulator.get_mutable_integrator().set_fixed_step_mode(True)
        simulator.Initialize()
        samples = np.arange(0.01, args.duration + 1e-9, 0.01)
        qs = np.empty((samples.size, args.n_dof))
        start = time.perf_counter()
        for i, t in enumerate(samples):
            simulator.AdvanceTo(t)
            qs[i] = arm.plant.GetPositions(plant_context)
        best = min(best, time.perf_counter() - start)
    desired = np.array([reference.value(t, 0) for t in samples])
    late = samples > 0.5
    if scenario == "velocity":
        # No position reference: report the velocity error instead.
        v = np.gradient(qs, samples, axis=0)
        v_d = np.array([reference.value(t, 1) for t in samples])
        error = float(np.sqrt(np.mean((v[late] - v_d[late]) ** 2)))
    else:
        error = float(np.sqrt(np.mean((qs[late] - desired[late]) ** 2)))
    return best, qs, error


def _time_parts(n_dof: int, calls: int = 100):
    from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from seds_drake.arm.springs import default_joint_springs
    from seds_drake.control.esp import ElasticArmModel, EspLaw, ModalDamping
    from seds_drake.core import constants
    from seds_drake.diagrams.arm import add_arm_plant, make_arm_plant
    from seds_drake.systems.elastic_joints import PythonElasticDrive

    arm, _ = make_arm_plant(n_dof)
    springs = default_joint_springs(n_dof)
    modal = ModalDamping.for_springs(springs, constants.ESP_LINK_DAMPING_RATIO)

    def law(backend: str, damping) -> EspLaw:
        return EspLaw(
            ElasticArmModel(arm.plant, springs, backend=backend),
            constants.MOTOR_INERTIA_KGM2[:n_dof],
            damping,
            constants.ESP_KP_NM_PER_RAD[:n_dof],
            constants.ESP_KD_NMS_PER_RAD[:n_dof],
            mode="tracking",
        )

    rng = np.random.default_rng(0)
    states = rng.uniform(-0.3, 0.3, (calls, 4, n_dof))
    refs = rng.uniform(-1.0, 1.0, (calls, 5, n_dof))

    def per_call(fn, blocks: int = 5):
        # Best of several blocks: the machine is shared, the minimum is the cost.
        times = []
        for _ in range(blocks):
            start = time.perf_counter()
            for i in range(calls):
                fn(i)
            times.append((time.perf_counter() - start) / calls * 1e6)
        return min(times)

    out = {}
    compiled = law("compiled", modal)
    if compiled.model.backend == "compiled":
        compiled.torque(*states[0], refs[0, 0], refs[0, 1:])  # load the kernels from numba's cache
        out["ESP law, compiled, modal D: torque, unchecked (us)"] = per_call(
            lambda i: compiled.torque(*states[i], refs[i, 0], refs[i, 1:], validate=False)
        )
        out["ESP law, compiled, modal D: evaluate, checked (us)"] = per_call(
            lambda i: compiled.evaluate(*states[i], refs[i, 0], refs[i, 1:])
        )
        diagonal = law("compiled", constants.ESP_LINK_DAMPING_NMS_PER_RAD[:n_dof])
        out["ESP law, compiled, constant D: torque, unchecked (us)"] = per_call(
            lambda i: diagonal.torque(*states[i], refs[i, 0], refs[i, 1:], validate=False)
        )
    plant_law = law("plant", modal)
    out["ESP law, plant backend, modal D: evaluate, checked (us)"] = per_call(
        lambda i: plant_law.evaluate(*states[i], refs[i, 0], refs[i, 1:]), blocks=2
    )
    # The controller's discrete update in the bench's diagram: its ports, input
    # checks and the law (the sources' outputs are cached: time does not advance).
    diagram, arm_in_diagram, joints_in_diagram, controller, reference = _build("track", n_dof, 1e-3)
    root = diagram.CreateDefaultContext()
    q0 = reference.value(0.0, 0)
    arm_in_diagram.plant.SetPositions(arm_in_diagram.plant.GetMyMutableContextFromRoot(root), q0)
    joints_in_diagram.set_motor_state(
        joints_in_diagram.GetMyMutableContextFromRoot(root),
        joints_in_diagram.equilibrium_motor_position(arm_in_diagram.plant, q0) + 0.01,
    )
    controller_context = controller.GetMyContextFromRoot(root)
    discrete = controller.AllocateDiscreteVariables()
    out["EspController update: ports, checks, law (us)"] = per_call(
        lambda i: controller._update(controller_context, discrete)
    )
    reference_context = reference.GetMyContextFromRoot(root)
    ports = [reference.get_output_port_by_order(order) for order in range(5)]

    def reference_call(i):
        root.SetTime(1e-3 * i)
        for port in ports:
            port.Eval(reference_context)

    out["joint reference source, 5 ports (us)"] = per_call(reference_call)
    joints = PythonElasticDrive(springs, constants.MOTOR_INERTIA_KGM2[:n_dof])
    jc = joints.CreateDefaultContext()
    joints.get_motor_torque_input_port().FixValue(jc, np.zeros(n_dof))
    joints.get_link_state_input_port().FixValue(jc, states[0, :2].ravel())
    spring_port = joints.get_spring_torque_output_port()
    motor_states = states[:, 2:].reshape(calls, -1)

    def joint_call(i):
        # A new motor state invalidates both, as an integrator stage does.
        jc.SetContinuousState(motor_states[i])
        spring_port.Eval(jc)
        joints.EvalTimeDerivatives(jc)

    out["ElasticJoints state write + spring torque + derivatives (us)"] = per_call(joint_call)
    out["  of which the state write (us)"] = per_call(
        lambda i: jc.SetContinuousState(motor_states[i])
    )
    plant = arm.plant
    pc = plant.CreateDefaultContext()
    actuation = plant.get_actuation_input_port()

    def plant_call(i):
        plant.SetPositionsAndVelocities(pc, states[i, :2].ravel())
        actuation.FixValue(pc, refs[i, 0])
        plant.EvalTimeDerivatives(pc)

    out["plant time derivatives (us)"] = per_call(plant_call)
    builder = DiagramBuilder()
    arm2 = add_arm_plant(builder, n_dof=n_dof)
    source = builder.AddSystem(ConstantVectorSource(np.zeros(n_dof)))
    builder.Connect(source.get_output_port(), arm2.plant.get_actuation_input_port())
    simulator = Simulator(builder.Build())
    ResetIntegratorFromFlags(simulator, "runge_kutta3", 1e-3)
    simulator.get_mutable_integrator().set_fixed_step_mode(True)
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(1.0)
    out["plant-only RK3 1 ms, real-time factor"] = 1.0 / (time.perf_counter() - start)
    return out


def run(args: argparse.Namespace) -> dict:
    if not (args.duration > 0 and args.step > 0 and args.control_period > 0):
        raise ValueError("duration, step and control period must be > 0")
    results = {
        "n_dof": args.n_dof,
        "duration_s": args.duration,
        "integrator": f"{args.integrator}, fixed step {args.step:g} s",
        "control_period_s": args.control_period,
        "scenarios": {},
    }
    print(
        f"ESP arm ({args.n_dof} DoF), {args.duration:g} s simulated, {args.integrator} fixed step "
        f"{args.step:g} s, controller every {args.control_period:g} s; BLAS pinned to 1 thread"
    )
    print(f"{'scenario':10s} {'wall s':>8s} {'RTF':>6s} {'RMS error':>11s} {'accuracy rad':>13s}")
    for scenario in SCENARIOS:
        wall, qs, error = _run_scenario(scenario, args, args.step, args.repeats)
        accuracy = None
        if not args.no_accuracy:
            _, qs_fine, _ = _run_scenario(scenario, args, args.step / 4.0, 1)
            accuracy = float(np.abs(qs - qs_fine).max())
        rtf = args.duration / wall
        unit = "rad/s" if scenario == "velocity" else "rad"
        results["scenarios"][scenario] = {
            "wall_s": wall,
            "real_time_factor": rtf,
            f"rms_error_{unit.replace('/', '_per_')}": error,
            "max_difference_to_quarter_step_rad": accuracy,
        }
        acc = "-" if accuracy is None else f"{accuracy:.1e}"
        print(f"{scenario:10s} {wall:8.3f} {rtf:6.2f} {error:9.2e} {unit:5s} {acc:>8s}")
    parts = _time_parts(args.n_dof)
    results["where_the_time_goes"] = parts
    print("where the time goes (per call):")
    for key, value in parts.items():
        print(f"  {key:62s} {value:8.1f}")
    return results
