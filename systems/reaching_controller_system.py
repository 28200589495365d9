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
  :class:`seds_drake.reaching_controller.ReachingController`, computed once
  per ``control_period`` by a periodic discrete update (and at
  initialization) and held in between, as a real-time controller does.
- ``signals``: the row of everything the tick computed
  (:class:`~seds_drake.reaching_controller.SignalLayout`, the torque first:
  TCP pose and velocity, q'', q''', Cartesian and joint references,
  saturation flags, the link and motor state it saw).

One LeafSystem holds the tick; a multiplexer gathers its inputs into one port
and a demultiplexer takes the torque out of its state, both in C++.  So a tick
costs one Python call, one port evaluation and one compiled kernel, which
writes straight into the discrete state, and evaluating the outputs (the
drive at every integrator stage, a logger) calls no Python at all.  The tick
also guards the run: a link speed above the controller's ``max_joint_speed``
raises :class:`~seds_drake.reaching_controller.LinkSpeedExceeded`, which
stops the simulation.
"""

from __future__ import annotations

import math

from pydrake.systems.framework import Context, Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import Demultiplexer, Multiplexer

from seds_drake.reaching_controller import ReachingController

__all__ = ["AddReachingController", "ReachingControllerSystem"]


class _ControllerTick(LeafSystem):
    """The periodic tick: packed inputs in, the signal row (torque first) as discrete state."""

    def __init__(self, controller: ReachingController, control_period: float) -> None:
        super().__init__()
        self.controller = controller
        size = sum(size for _, size in controller.input_names())
        self._inputs = self.DeclareVectorInputPort("inputs", size)
        state = self.DeclareDiscreteState(controller.layout.size)
        self.DeclarePeriodicDiscreteUpdateEvent(control_period, 0.0, self._update)
        self.DeclareInitializationDiscreteUpdateEvent(self._update)
        self.DeclareStateOutputPort("signals", state)

    def _update(self, context: Context, discrete_state) -> None:
        # The kernel writes the torque and the signals into the state vector itself; a
        # non-finite input, a link speed above the limit or a non-finite torque raises
        # (a failed EventStatus from a Python update crashes pydrake 1.51).
        self.controller.tick(
            context.get_time(),
            self._inputs.Eval(context),
            discrete_state.get_mutable_vector(0).get_mutable_value(),
        )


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
        if not isinstance(controller, ReachingController):
            raise ValueError(
                f"controller must be a ReachingController, got {type(controller).__name__}"
            )
        if not (math.isfinite(control_period) and control_period > 0):
            raise ValueError(f"control_period must be > 0 s, got {control_period!r}")
        self.controller = controller
        self.control_period = float(control_period)
        self.n = n = controller.n
        names = controller.input_names()
        builder = DiagramBuilder()
        tick = builder.AddNamedSystem("tick", _ControllerTick(controller, self.control_period))
        mux = builder.AddNamedSystem(
            "inputs", Multiplexer([2 * n, 2 * n, *[s for _, s in names[4:]]])
        )
        builder.Connect(mux.get_output_port(), tick.get_input_port())
        builder.ExportInput(mux.get_input_port(0), "link_state")
        builder.ExportInput(mux.get_input_port(1), "motor_state")
        builder.ExportInput(mux.get_input_port(2), "target_position")
        if controller.pose:
            builder.ExportInput(mux.get_input_port(3), "target_orientation")
        size = controller.layout.size
        torque = controller.layout.slices["motor_torque"]
        split = builder.AddNamedSystem("torque", Demultiplexer([torque.stop, size - torque.stop]))
        builder.Connect(tick.get_output_port(), split.get_input_port())
        builder.ExportOutput(split.get_output_port(0), "motor_torque")
        builder.ExportOutput(tick.get_output_port(), "signals")
        builder.BuildInto(self)
        if torque.start != 0:  # pragma: no cover - SignalLayout puts the torque first
            raise RuntimeError("the signal layout must start with the motor torque")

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


def AddReachingController(  # noqa: N802
    builder: DiagramBuilder,
    arm_plant,
    drive,
    controller: ReachingController,
    control_period: float,
    name: str = "reaching_controller",
) -> ReachingControllerSystem:
    """Add a ReachingControllerSystem wired to ``arm_plant``'s state and ``drive``.

    ``drive`` is the motor side (ElasticDrive or ElasticJoints): its
    ``motor_state`` feeds the controller and the controller's
    ``motor_torque`` feeds it.  The target inputs are left to the caller.
    """
    system = builder.AddNamedSystem(name, ReachingControllerSystem(controller, control_period))
    builder.Connect(arm_plant.plant.get_state_output_port(), system.get_link_state_input_port())
    builder.Connect(drive.get_motor_state_output_port(), system.get_motor_state_input_port())
    builder.Connect(system.get_motor_torque_output_port(), drive.get_motor_torque_input_port())
    return system
