"""ReachingControllerSystem: the whole control chain of the reaching diagram as one system.

::

                             ┌──────────────────────────┐
           link_state ──────►│                          ├──► motor_torque (n, N m)
          motor_state ──────►│ ReachingControllerSystem │
      target_position ──────►│                          ├──► signals (SignalLayout.size)
   target_orientation ──────►│   (pose task only)       │
                             └──────────────────────────┘

- ``link_state`` (2n): the plant's ``[q; q']``; ``motor_state`` (2n):
  ``[theta; theta']``; ``target_position`` (3, world, m);
  ``target_orientation`` (4, w x y z, world; declared for the pose task).
- ``motor_torque``: the ESP+ torque of
  :class:`seds_drake.control.reaching_controller.ReachingController`, computed once
  per ``control_period`` by a periodic discrete update (and at
  initialization) and held in between, as a real-time controller does.
- ``signals``: the row of everything the tick computed
  (:class:`~seds_drake.control.reaching_controller.SignalLayout`, the torque first:
  TCP pose and velocity, q'', q''', Cartesian and joint references,
  saturation flags, the link and motor state it saw).

One LeafSystem holds the tick; a multiplexer gathers its inputs into one port
and a demultiplexer takes the torque out of its state, both in C++.  So a tick
costs one Python call, one port evaluation and one compiled kernel, which
writes straight into the discrete state, and evaluating the outputs (the
drive at every integrator stage, a logger) calls no Python at all.  The tick
also guards the run: a link speed above ``max_joint_speed``, a numeric
Parameter of the tick (default: the controller's), raises
:class:`~seds_drake.control.reaching_controller.LinkSpeedExceeded`, which stops
the simulation.

Everything a run changes lives in the Context: the held torque and signal row
(discrete state), the speed guard (a Parameter) and, with ``record``, the
tick's :class:`TickRecord` (an abstract state).  So two simulators of one
diagram, or a cloned context, keep their own.

:func:`AddReachingController` adds the three systems to the caller's builder
itself (:class:`ReachingControllerParts`, the same ports), which spares the
drive's read of the torque at every integrator stage a level of diagram;
:class:`ReachingControllerSystem` is the same as one Diagram.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, Context, Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import Demultiplexer, Multiplexer

from seds_drake.control.reaching_controller import ReachingController
from seds_drake.core.validation import as_positive

__all__ = [
    "AddReachingController",
    "ReachingControllerParts",
    "ReachingControllerSystem",
    "TickRecord",
]


class TickRecord:
    """The signal rows a tick computed and their times, kept by the tick as it computes them.

    With ``record`` the tick holds one in an abstract state of its Context (a
    preallocated buffer that grows by doubling): each context, a clone (Drake
    deep-copies the value) or a simulator's, has its own, starting empty.  The
    periodic update appends to the context's record in place, which costs a
    row copy and no event; nothing reads the record during a run, so no
    cached value depends on it.  A logger at the control period would cost an
    event per tick.
    """

    def __init__(self, size: int, capacity: int = 4096) -> None:
        self.size = int(size)
        self._times = np.empty(capacity)
        self._rows = np.empty((capacity, self.size))
        self.count = 0

    def clear(self) -> None:
        self.count = 0

    def append(self, t: float, row: np.ndarray) -> None:
        k = self.count
        if k == self._times.shape[0]:  # double the capacity
            self._times = np.concatenate([self._times, np.empty_like(self._times)])
            self._rows = np.concatenate([self._rows, np.empty_like(self._rows)])
        self._times[k] = t
        self._rows[k] = row
        self.count = k + 1

    @property
    def times(self) -> np.ndarray:
        """The tick times, s (a view; shape (count,))."""
        return self._times[: self.count]

    @property
    def rows(self) -> np.ndarray:
        """The signal rows (a view; shape (count, size))."""
        return self._rows[: self.count]


class _ControllerTick(LeafSystem):
    """The periodic tick: packed inputs in, the signal row (torque first) as discrete state.

    Numeric parameter 0 is ``max_joint_speed`` (rad/s); abstract state 0, with
    ``record``, the context's :class:`TickRecord`.
    """

    def __init__(
        self, controller: ReachingController, control_period: float, record: bool = False
    ) -> None:
        super().__init__()
        self.controller = controller
        self._tick = controller.tick
        self.records = bool(record)
        size = sum(size for _, size in controller.input_names())
        self._inputs = self.DeclareVectorInputPort("inputs", size)
        state = self.DeclareDiscreteState(controller.layout.size)
        self.DeclareNumericParameter(BasicVector([controller.max_joint_speed]))
        if self.records:
            self.DeclareAbstractState(AbstractValue.Make(TickRecord(controller.layout.size)))
        self.DeclarePeriodicDiscreteUpdateEvent(control_period, 0.0, self._update)
        self.DeclareInitializationDiscreteUpdateEvent(self._update)
        self.DeclareStateOutputPort("signals", state)

    def _update(self, context: Context, discrete_state) -> None:
        # The kernel writes the torque and the signals into the state vector itself; a
        # non-finite input, a link speed above the limit or a non-finite torque raises
        # (a failed EventStatus from a Python update crashes pydrake 1.51).
        t = context.get_time()
        row = discrete_state.get_mutable_value(0)
        limit = context.get_numeric_parameter(0).GetAtIndex(0)
        self._tick(t, self._inputs.Eval(context), row, limit)
        if self.records:
            context.get_abstract_state(0).get_value().append(t, row)

    def set_max_joint_speed(self, context: Context, value: float) -> None:
        """Set the speed guard (rad/s, > 0, inf: off) in this system's ``context``."""
        value = as_positive(value, "max_joint_speed", allow_inf=True)
        context.get_mutable_numeric_parameter(0).SetAtIndex(0, value)

    def get_record(self, context: Context) -> TickRecord | None:
        """The :class:`TickRecord` of this system's ``context`` (None without ``record``)."""
        return context.get_abstract_state(0).get_value() if self.records else None


def _check(controller, control_period: float) -> float:
    if not isinstance(controller, ReachingController):
        raise ValueError(
            f"controller must be a ReachingController, got {type(controller).__name__}"
        )
    if not (math.isfinite(control_period) and control_period > 0):
        raise ValueError(f"control_period must be > 0 s, got {control_period!r}")
    return float(control_period)


class ReachingControllerParts:
    """The tick, its input multiplexer and its torque demultiplexer, added to a builder.

    The ports of :class:`ReachingControllerSystem`, on the systems themselves
    (named ``prefix + "tick"``, ``"inputs"`` and ``"torque"``).

    Parameters
    ----------
    builder : DiagramBuilder
    controller : ReachingController
    control_period : float
        Sampling period, s (> 0).
    prefix : str
    record : bool
        Keep every tick's signal row in the context (a :class:`TickRecord`,
        :meth:`get_record`).
    """

    def __init__(
        self,
        builder: DiagramBuilder,
        controller: ReachingController,
        control_period: float,
        prefix: str = "",
        record: bool = False,
    ) -> None:
        self.control_period = _check(controller, control_period)
        self.controller = controller
        self.n = n = controller.n
        names = controller.input_names()
        self.tick = builder.AddNamedSystem(
            f"{prefix}tick", _ControllerTick(controller, self.control_period, record)
        )
        self._mux = builder.AddNamedSystem(
            f"{prefix}inputs", Multiplexer([2 * n, 2 * n, *[s for _, s in names[4:]]])
        )
        builder.Connect(self._mux.get_output_port(), self.tick.get_input_port())
        size = controller.layout.size
        torque = controller.layout.slices["motor_torque"]
        if torque.start != 0:  # pragma: no cover - SignalLayout puts the torque first
            raise RuntimeError("the signal layout must start with the motor torque")
        self._split = builder.AddNamedSystem(
            f"{prefix}torque", Demultiplexer([torque.stop, size - torque.stop])
        )
        builder.Connect(self.tick.get_output_port(), self._split.get_input_port())

    def get_link_state_input_port(self):
        return self._mux.get_input_port(0)

    def get_motor_state_input_port(self):
        return self._mux.get_input_port(1)

    def get_target_position_input_port(self):
        return self._mux.get_input_port(2)

    def get_target_orientation_input_port(self):
        if not self.controller.pose:
            raise ValueError("the position task has no target_orientation input")
        return self._mux.get_input_port(3)

    def get_motor_torque_output_port(self):
        return self._split.get_output_port(0)

    def get_signals_output_port(self):
        return self.tick.get_output_port()

    # -- the context's --------------------------------------------------------------------------

    def set_max_joint_speed(self, root_context: Context, value: float) -> None:
        """Set the tick's speed guard (rad/s) in the diagram's ``root_context``."""
        self.tick.set_max_joint_speed(self.tick.GetMyMutableContextFromRoot(root_context), value)

    def get_record(self, root_context: Context) -> TickRecord | None:
        """The tick's :class:`TickRecord` in the diagram's ``root_context`` (None: not recorded)."""
        return self.tick.get_record(self.tick.GetMyContextFromRoot(root_context))


class ReachingControllerSystem(Diagram):
    """One control tick per period around a :class:`ReachingController` (module docstring).

    Parameters
    ----------
    controller : ReachingController
    control_period : float
        Sampling period, s (> 0).
    """

    def __init__(self, controller: ReachingController, control_period: float) -> None:
        super().__init__()
        self.control_period = _check(controller, control_period)
        self.controller = controller
        self.n = controller.n
        builder = DiagramBuilder()
        parts = ReachingControllerParts(builder, controller, self.control_period)
        self._parts = parts
        builder.ExportInput(parts.get_link_state_input_port(), "link_state")
        builder.ExportInput(parts.get_motor_state_input_port(), "motor_state")
        builder.ExportInput(parts.get_target_position_input_port(), "target_position")
        if controller.pose:
            builder.ExportInput(parts.get_target_orientation_input_port(), "target_orientation")
        builder.ExportOutput(parts.get_motor_torque_output_port(), "motor_torque")
        builder.ExportOutput(parts.get_signals_output_port(), "signals")
        builder.BuildInto(self)

    # -- ports ------------------------------------------------------------------------------

    def get_link_state_input_port(self):
        return self.GetInputPort("link_state")

    def get_motor_state_input_port(self):
        return self.GetInputPort("motor_state")

    def get_target_position_input_port(self):
        return self.GetInputPort("target_position")

    def get_target_orientation_input_port(self):
        if not self.controller.pose:
            raise ValueError("the position task has no target_orientation input")
        return self.GetInputPort("target_orientation")

    def get_motor_torque_output_port(self):
        return self.GetOutputPort("motor_torque")

    def get_signals_output_port(self):
        return self.GetOutputPort("signals")

    def set_max_joint_speed(self, context: Context, value: float) -> None:
        """Set the tick's speed guard (rad/s) in ``context`` (this Diagram's or a root's)."""
        self._parts.set_max_joint_speed(context, value)


def AddReachingController(  # noqa: N802
    builder: DiagramBuilder,
    arm_plant,
    drive,
    controller: ReachingController,
    control_period: float,
    name: str = "reaching_controller",
    record: bool = False,
) -> ReachingControllerParts:
    """Add the controller's systems (:class:`ReachingControllerParts`) wired to the arm and drive.

    They go into ``builder`` itself, named ``f"{name}_tick"`` and so on.
    ``drive`` is the motor side (SymbolicElasticDrive or PythonElasticDrive): its
    ``motor_state`` feeds the controller and the controller's
    ``motor_torque`` feeds it.  The target inputs are left to the caller.  With
    ``record`` the tick keeps its signal rows in the context (:class:`TickRecord`).
    """
    parts = ReachingControllerParts(
        builder, controller, control_period, prefix=f"{name}_", record=record
    )
    builder.Connect(arm_plant.plant.get_state_output_port(), parts.get_link_state_input_port())
    builder.Connect(drive.get_motor_state_output_port(), parts.get_motor_state_input_port())
    builder.Connect(parts.get_motor_torque_output_port(), drive.get_motor_torque_input_port())
    return parts
