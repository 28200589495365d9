"""Running a reaching diagram: :class:`ReachingSimulation` (one simulator and context) and
:func:`simulate_reaching` (a run with events, from rest, to its logged signals).

Every setting of a run goes into the run's own Context: the start state, the
fixed inputs, the fast tick's speed guard (a Parameter) and its record (an
abstract state).  The diagram is not changed by a run, so two simulations of
one diagram, advanced in turn, give what each gives alone.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import Context, EventStatus
from seds_drake.diagrams.reaching.build import ReachingDiagram
from seds_drake.diagrams.reaching.config import MAX_JOINT_SPEED_RAD_S, Event
from seds_drake.diagrams.reaching.signals import logged_signals, tick_signals
from seds_drake.diagrams.workspace import solve_configuration

from seds_drake.core.validation import as_positive, as_vector


class ReachingDiverged(RuntimeError):
    """A closed-loop run left the arm's sane operating range (see ``max_joint_speed``)."""


@dataclass
class ReachingRun:
    """Logged signals of one run: ``t`` (T,) and ``signals[name]`` (T, size)."""

    t: np.ndarray
    signals: dict[str, np.ndarray]
    target_history: list[tuple[float, np.ndarray]]
    wall_time_s: float

    def __getitem__(self, name: str) -> np.ndarray:
        return self.signals[name]

    @property
    def final_target(self) -> np.ndarray:
        return self.target_history[-1][1]


def _start(arm, q0, target_position) -> tuple[np.ndarray, np.ndarray]:
    plant = arm.plant
    q0 = as_vector(q0, arm.n_dof, "q0")
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    beyond = np.flatnonzero((q0 < lower - 1e-9) | (q0 > upper + 1e-9))
    if beyond.size:
        joints = ", ".join(
            f"{arm.joint_names[i]} = {q0[i]:.3f} rad (limits {lower[i]:.3f}, {upper[i]:.3f})"
            for i in beyond
        )
        raise ValueError(f"q0 is beyond the joint limits: {joints}")
    return q0, as_vector(target_position, 3, "target_position")


class ReachingSimulation:
    """A reaching diagram at rest at ``q0``, in a Simulator and Context of its own, initialized.

    Parameters
    ----------
    reaching : ReachingDiagram
    q0 : array of shape (n,)
        Initial link angles, rad; the motors start at theta = q0 + psi^-1(g(q0)).
    target_position : array of shape (3,)
        World target, m.
    target_orientation : array of shape (4,), optional
        World target orientation (w, x, y, z); needed when orientation is tracked.
    max_joint_speed : float
        A link speed above this (rad/s) stops the run (:meth:`advance_to`
        raises :class:`ReachingDiverged`).

    Attributes
    ----------
    simulator : Simulator
    context : Context
        The simulator's root context: every state of the run.
    """

    def __init__(
        self,
        reaching: ReachingDiagram,
        q0,
        target_position,
        target_orientation=None,
        max_joint_speed: float = MAX_JOINT_SPEED_RAD_S,
    ) -> None:
        config = reaching.config
        arm = reaching.arm
        plant = arm.plant
        q0, target = _start(arm, q0, target_position)
        max_joint_speed = as_positive(max_joint_speed, "max_joint_speed", allow_inf=True)
        self.reaching = reaching
        diagram = reaching.diagram
        self.simulator = simulator = Simulator(diagram)
        self.context = context = simulator.get_mutable_context()
        plant_context = plant.GetMyMutableContextFromRoot(context)
        plant.SetPositions(plant_context, q0)
        plant.SetVelocities(plant_context, np.zeros(arm.n_dof))
        drive = reaching.drive
        theta0 = drive.equilibrium_motor_position(plant, q0)
        drive.set_motor_state(drive.GetMyMutableContextFromRoot(context), theta0)
        delay = reaching.actuation_delay
        if delay is not None:
            # Before the first delayed torque arrives the motors hold the start posture.
            hold = drive.springs.torque(theta0 - q0)
            delay_state = delay.GetMyMutableContextFromRoot(context).get_mutable_discrete_state(0)
            delay_state.SetFromVector(np.tile(hold, delay_state.size() // arm.n_dof))
        self.set_target(target)
        self.set_wrench(np.zeros(6))
        if config.orientation:
            if target_orientation is None:
                raise ValueError("target_orientation is needed when orientation is tracked")
            qt = np.asarray(target_orientation, dtype=float)
            reaching.input_port("target_orientation").FixValue(context, qt / np.linalg.norm(qt))
        ApplySimulatorConfig(config.simulator, simulator)
        if reaching.controller is not None:
            # The tick checks the link speed itself (no per-step Python monitor).
            reaching.controller.set_max_joint_speed(context, max_joint_speed)
        else:
            n_q = plant.num_positions()

            def monitor(root_context):
                v = plant.GetPositionsAndVelocities(plant.GetMyContextFromRoot(root_context))[n_q:]
                if not np.all(np.abs(v) < max_joint_speed):
                    return EventStatus.Failed(
                        diagram, f"a link speed exceeded {max_joint_speed} rad/s: {np.round(v, 2)}"
                    )
                return EventStatus.Succeeded()

            simulator.set_monitor(monitor)
        simulator.Initialize()

    def set_target(self, target_position) -> None:
        """Fix the ``target_position`` input (3,), world, m, from now on."""
        self.reaching.input_port("target_position").FixValue(self.context, target_position)

    def set_wrench(self, wrench) -> None:
        """Fix the ``external_wrench`` input (6,), [torque; force] at the TCP, from now on."""
        self.reaching.input_port("external_wrench").FixValue(self.context, wrench)

    def advance_to(self, t: float) -> None:
        """Advance to time ``t`` (s); a stopped run raises :class:`ReachingDiverged`."""
        try:
            self.simulator.AdvanceTo(t)
        except RuntimeError as err:
            t_now = self.context.get_time()
            raise ReachingDiverged(f"run stopped at t = {t_now:.3f} s: {err}") from err

    def signals(self, context: Context | None = None) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """The run's logged signals so far: times (T,) and name -> (T, size).

        ``context``: another root context of the diagram to read them from
        (a clone of :attr:`context`, say); default :attr:`context`.
        """
        context = self.context if context is None else context
        if self.reaching.controller is not None:
            return tick_signals(self.reaching, context)
        return logged_signals(self.reaching, context)


def simulate_reaching(
    reaching: ReachingDiagram,
    q0,
    target_position,
    duration: float,
    events: tuple[Event, ...] | list[Event] = (),
    target_orientation=None,
    progress=None,
    max_joint_speed: float = MAX_JOINT_SPEED_RAD_S,
) -> ReachingRun:
    """Run the diagram from rest at joint angles ``q0`` (motors in static equilibrium).

    Parameters
    ----------
    reaching : ReachingDiagram
    q0 : array of shape (n,)
        Initial link angles, rad; the motors start at theta = q0 + psi^-1(g(q0)).
    target_position : array of shape (3,)
        World target, m (can move by events).
    duration : float
        Simulated time, s.
    events : sequence of Event
    target_orientation : array of shape (4,), optional
        World target orientation (w, x, y, z) when orientation is tracked.
    progress : callable(t_now, duration), optional
        Called after each segment (for progress bars).
    max_joint_speed : float
        A link speed above this (rad/s) stops the run with :class:`ReachingDiverged`
        (an arm driven into a singular or folded configuration), instead of
        letting the integrator crawl on.
    """
    arm = reaching.arm
    q0, target = _start(arm, q0, target_position)
    duration = as_positive(duration, "duration")
    for event in events:
        if not isinstance(event, Event):
            raise ValueError(f"events must be Event objects, got {type(event).__name__}")
        event.validate()
    # A target out of reach would only be noticed when the arm runs away; say so first.
    targets = [target] + [np.asarray(e.value) for e in events if e.kind == "target"]
    for goal in targets:
        try:
            solve_configuration(arm, goal, q_guess=q0)
        except ValueError as err:
            raise ValueError(f"target {np.round(goal, 4)} is unreachable: {err}") from None
    run = ReachingSimulation(reaching, q0, target, target_orientation, max_joint_speed)
    history = [(0.0, target.copy())]
    breakpoints = sorted({e.time for e in events if e.time < duration} | {duration})
    start = time.perf_counter()
    pending = sorted(events, key=lambda e: e.time)
    for t_next in breakpoints:
        run.advance_to(t_next)
        for event in [e for e in pending if e.time <= t_next + 1e-12]:
            value = np.asarray(event.value, dtype=float)
            if event.kind == "target":
                run.set_target(value)
                history.append((event.time, value.copy()))
            else:
                run.set_wrench(value)
            pending.remove(event)
        if progress is not None:
            progress(t_next, duration)
    wall = time.perf_counter() - start
    t, signals = run.signals()
    return ReachingRun(t=t, signals=signals, target_history=history, wall_time_s=wall)
