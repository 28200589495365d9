"""Closed-loop cost of the reaching diagram against the bare plant, and one controller tick's cost.

Every case runs ``--duration`` seconds of a scale-5 reach from the
comparison start, the controller at 1 kHz, the plant and motors integrated
as the reaching runs are (``default_simulator_config``: RK3, max step 1 ms).
Its verdict is a ratio measured in the same process: the wall time of the
closed loop divided by the wall time of the **bare plant** (the rigid
MultibodyPlant of the same arm with constant actuation, the same
integrator), so it holds on any machine.  Both times are of the simulation
itself (``Simulator.AdvanceTo`` after ``Initialize``); building the
simulator and setting the start stay outside either.  Each time is the
best of ``--repeats`` runs.

Cases: the 5-DoF arm with the velocity reference only, with velocity,
acceleration and jerk, and up to snap; the 7-DoF arm with velocity,
acceleration and jerk; the 7-DoF pose task (SEDS + QuatDS).  Each runs with
the fast controller (one compiled call per tick, the default) and, unless
``--no-modular``, with the modular diagram (one LeafSystem per module).

"Step latency" times single calls in the same process, in microseconds
(median of blocks): one ``ReachingController.step`` (with its input checks)
and one ``tick`` (packed, checked inputs, the system's call) against one
``CalcTimeDerivatives`` of the bare plant at a new state (the state write
subtracted); the ESP law alone; one time-derivative evaluation of the C++
drive at a new motor state.
"Loop parts" gives what the log costs (each tick records its signal row;
the fast case without it) and
what the per-tick divergence check costs.
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import numpy as np


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--model",
        type=Path,
        default=None,
        help="SEDS model file; default: train K=6 on the synthetic set",
    )
    parser.add_argument("--duration", type=float, default=2.0, help="simulated seconds per run")
    parser.add_argument("--repeats", type=int, default=5, help="runs per case (best is kept)")
    parser.add_argument("--no-modular", action="store_true", help="skip the modular diagram")


def _model(path: Path | None):
    from seds_drake.ds.seds import SEDS

    if path is not None:
        return SEDS.load(path)
    from seds_drake.data import preprocess, synthetic_reaching

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = preprocess(synthetic_reaching())
        return SEDS(n_components=6, eigenvalue_bounds=(1e-3, 1e-1)).fit(ds.x, ds.x_dot)


def _quatds():
    from seds_drake.data import synthetic_reaching
    from seds_drake.ds.quatds import QuatDS

    return QuatDS(n_components=3).fit(synthetic_reaching())


CASES = {
    # name: (n_dof, reference_orders, orientation)
    "5-DoF, velocity only": (5, 1, False),
    "5-DoF, vel+acc+jerk": (5, 3, False),
    "5-DoF, up to snap": (5, 4, False),
    "7-DoF, vel+acc+jerk": (7, 3, False),
    "7-DoF pose (+QuatDS)": (7, 3, True),
}


def _config(n_dof: int, orders: int, orientation: bool, controller: str):
    from seds_drake.diagrams.reaching import ReachingConfig

    return ReachingConfig(
        n_dof=n_dof,
        scale=5.0,
        reference_orders=orders,
        orientation=orientation,
        controller=controller,
    )


def _prepared(config, model, quatds, log: bool = True):
    """A reaching diagram and its start, built outside the timed part."""
    from seds_drake.data.synthetic import TARGET
    from seds_drake.diagrams.reaching import build_reaching_diagram
    from seds_drake.diagrams.scenarios import DEFAULT_START_OFFSET
    from seds_drake.diagrams.workspace import (
        robot_frame_origin,
        solve_configuration,
        tcp_orientation,
    )

    reaching = build_reaching_diagram(config, model, quatds, log=log)
    target = np.asarray(TARGET) + robot_frame_origin(reaching.arm)
    q0 = solve_configuration(reaching.arm, target + np.asarray(DEFAULT_START_OFFSET))
    orientation = None
    if config.orientation:
        orientation = tcp_orientation(reaching.arm, solve_configuration(reaching.arm, target))
    return reaching, q0, target, orientation


def _timed_run(prepared, duration: float) -> float:
    """Wall time of the simulation itself (``AdvanceTo``), as :func:`_bare_run` measures it.

    The run's set-up (the reachability check, the simulator, the initial
    state) and the reading of its logs stay outside, as the bare plant's do.
    """
    from seds_drake.diagrams.reaching import simulate_reaching

    reaching, q0, target, orientation = prepared
    run = simulate_reaching(reaching, q0, target, duration, target_orientation=orientation)
    return run.wall_time_s


def _bare_plant(n_dof: int):
    """The rigid arm with constant actuation: gravity compensation at the nominal pose."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from seds_drake.diagrams.arm import add_arm_plant
    from seds_drake.diagrams.workspace import nominal_configuration

    builder = DiagramBuilder()
    arm = add_arm_plant(builder, n_dof=n_dof)
    plant = arm.plant
    q0 = nominal_configuration(n_dof)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q0)
    tau = -plant.CalcGravityGeneralizedForces(context)
    source = builder.AddSystem(ConstantVectorSource(tau))
    builder.Connect(source.get_output_port(), plant.get_actuation_input_port())
    diagram = builder.Build()
    return diagram, plant, q0


def _bare_run(n_dof: int, duration: float) -> float:
    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

    from seds_drake.diagrams.reaching import default_simulator_config

    diagram, plant, q0 = _bare_plant(n_dof)
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    # At rest in its gravity-compensated pose: the integrator takes the loop's 1 ms steps,
    # so this is what integrating the arm alone costs per simulated second.
    plant.SetPositions(plant.GetMyMutableContextFromRoot(context), q0)
    ApplySimulatorConfig(default_simulator_config(), simulator)
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(duration)
    return time.perf_counter() - start


def _latency_row(name: str, n_dof: int, orders: int, orientation: bool, model, quatds) -> dict:
    """One controller tick against one time-derivative evaluation of the bare plant (us)."""
    from seds_drake.bench.timing import median_call_us
    from seds_drake.diagrams.arm import make_arm_plant
    from seds_drake.diagrams.reaching import reaching_controller
    from seds_drake.diagrams.workspace import nominal_configuration
    from seds_drake.systems.elastic_drive import SymbolicElasticDrive, default_drive_model

    rng = np.random.default_rng(0)
    config = _config(n_dof, orders, orientation, "fast")
    controller = reaching_controller(config, model, quatds if orientation else None)
    q = nominal_configuration(n_dof) + rng.normal(0, 0.05, n_dof)
    v = rng.normal(0, 0.3, n_dof)
    theta, theta_dot = q + 0.01, 1.1 * v
    target = np.array([0.45, -0.3, 1.25])
    goal = np.array([1.0, 0.0, 0.0, 0.0]) if orientation else None
    state = (0.5, q, v, theta, theta_dot, target, goal)
    controller.step(*state)
    checked = median_call_us(lambda i: controller.step(*state), 500, 5)
    inputs = np.concatenate([q, v, theta, theta_dot, target] + ([goal] if orientation else []))
    signals = np.zeros(controller.layout.size)
    unchecked = median_call_us(lambda i: controller.tick(0.5, inputs, signals), 500, 5)
    refs = np.zeros((4, n_dof))
    law = controller.law
    esp = median_call_us(
        lambda i: law.torque(q, v, theta, theta_dot, None, refs, validate=False), 500, 5
    )
    diagram, plant, _ = _bare_plant(n_dof)
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    states = [np.r_[q, v], np.r_[q + 1e-3, v]]  # a new state each call: nothing cached
    derivatives = diagram.AllocateTimeDerivatives()

    def plant_derivatives(i):
        plant.SetPositionsAndVelocities(plant_context, states[i % 2])
        diagram.CalcTimeDerivatives(context, derivatives)

    set_only = median_call_us(
        lambda i: plant.SetPositionsAndVelocities(plant_context, states[i % 2]), 500, 5
    )
    bare = max(median_call_us(plant_derivatives, 500, 5) - set_only, 0.0)
    arm, _ = make_arm_plant(n_dof)
    drive = SymbolicElasticDrive(default_drive_model(arm))
    drive_context = drive.CreateDefaultContext()
    drive.get_motor_torque_input_port().FixValue(drive_context, np.zeros(n_dof))
    drive.get_link_state_input_port().FixValue(drive_context, np.r_[q, v])
    drive_derivatives = drive.AllocateTimeDerivatives()
    drive.set_motor_state(drive_context, theta, theta_dot)
    # A new motor state each call: one entry of theta changed, through the mutable
    # accessor, which is what tells the drive's cached outputs that the state changed.
    state = drive_context.get_continuous_state_vector().CopyToVector()
    index = int(np.flatnonzero(state == theta[0])[0])
    values = [theta[0], theta[0] + 1e-3]

    def set_theta(i):
        drive_context.get_mutable_continuous_state_vector().SetAtIndex(index, values[i % 2])

    def drive_step(i):
        set_theta(i)
        drive.CalcTimeDerivatives(drive_context, drive_derivatives)

    drive_set = median_call_us(set_theta, 500, 5)
    drive_us = max(median_call_us(drive_step, 500, 5) - drive_set, 0.0)
    return {
        "case": name,
        "controller_step_us": checked,
        "controller_step_unchecked_us": unchecked,
        "esp_law_us": esp,
        "bare_plant_derivatives_us": bare,
        "drive_derivatives_us": drive_us,
        "step_over_plant_derivatives": checked / bare,
    }


def run(args: argparse.Namespace) -> dict:

    model = _model(args.model)
    quatds = _quatds()
    print(
        f"SEDS K={len(model.priors_)}; {args.duration} s simulated per run, best of {args.repeats};"
        " controller at 1 kHz, plant and motors RK3 (max step 1 ms)\n"
    )
    controllers = ("fast",) if args.no_modular else ("fast", "modular")
    head = f"{'case':<24}{'bare plant [s]':>15}"
    for c in controllers:
        head += f"{c + ' [s]':>13}{c + ' / bare':>16}{c + ' RTF':>13}"
    print(head)
    cases = {}
    for name, (n_dof, orders, orientation) in CASES.items():
        prepared = {
            controller: _prepared(_config(n_dof, orders, orientation, controller), model, quatds)
            for controller in controllers
        }
        for p in prepared.values():
            _timed_run(p, min(0.05, args.duration))  # compile and warm up
        # Bare plant and closed loops alternate, so that each ratio compares runs made
        # under the same load; the best of each is kept.
        bare_runs, walls = [], {c: [] for c in controllers}
        for _ in range(args.repeats):
            bare_runs.append(_bare_run(n_dof, args.duration))
            for controller, p in prepared.items():
                walls[controller].append(_timed_run(p, args.duration))
        bare = min(bare_runs)
        row = {"n_dof": n_dof, "bare_plant_wall_s": bare}
        line = f"{name:<24}{bare:>15.3f}"
        for controller in controllers:
            wall = min(walls[controller])
            row[controller] = {
                "wall_s": wall,
                "ratio_to_bare_plant": wall / bare,
                "real_time_factor": args.duration / wall,
            }
            line += f"{wall:>13.3f}{wall / bare:>16.2f}{args.duration / wall:>13.2f}"
        cases[name] = row
        print(line)
    # What the log and the divergence check cost (5-DoF, all references, fast).
    # The two diagrams alternate, as above, so that the share compares runs under one load.
    config = _config(5, 3, False, "fast")
    with_loggers = _prepared(config, model, quatds)
    unlogged = _prepared(config, model, quatds, log=False)
    runs = {"logged": [], "unlogged": []}
    for p in (with_loggers, unlogged):
        _timed_run(p, 0.05)
    for _ in range(args.repeats):
        runs["logged"].append(_timed_run(with_loggers, args.duration))
        runs["unlogged"].append(_timed_run(unlogged, args.duration))
    logged, wall_unlogged = min(runs["logged"]), min(runs["unlogged"])
    parts = {
        "fast_wall_s": logged,
        "fast_without_log_wall_s": wall_unlogged,
        "log_share_of_fast_loop": max(0.0, 1.0 - wall_unlogged / logged),
    }
    share = 100 * parts["log_share_of_fast_loop"]
    print(
        f"\nloop parts (5-DoF, vel+acc+jerk, fast): the log (each tick's row) costs {share:.1f} % "
        "of the loop; "
        "the divergence check is a loop over n link speeds inside the tick's kernel"
    )
    latency = [
        _latency_row(name, *spec, model, quatds) for name, spec in CASES.items() if spec[1] > 1
    ]
    print("\nstep latency [us] (median of blocks of 500 calls at one state):")
    print(
        f"{'case':<24}{'step':>8}{'unchecked':>11}{'ESP law':>9}{'plant derivs':>14}"
        f"{'drive derivs':>14}{'step / plant':>14}"
    )
    for r in latency:
        print(
            f"{r['case']:<24}{r['controller_step_us']:>8.1f}{r['controller_step_unchecked_us']:>11.1f}"
            f"{r['esp_law_us']:>9.1f}{r['bare_plant_derivatives_us']:>14.1f}"
            f"{r['drive_derivatives_us']:>14.1f}{r['step_over_plant_derivatives']:>14.2f}"
        )
    return {
        "duration_s": args.duration,
        "repeats": args.repeats,
        "seds_components": int(len(model.priors_)),
        "cases": cases,
        "loop_parts": parts,
        "step_latency": latency,
    }
