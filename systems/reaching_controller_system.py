"""ReachingControllerSystem: the whole control chain of the reaching diagram as one LeafSystem.

::

                             ┌─────────────────────────┐
           link_state ──────►│                         ├──► motor_torque (n, N m)
          motor_state ──────►│ ReachingControllerSystem│
      target_position ──────►│                         ├──► signals (SignalLayout.size)
   target_orientation ──────►│   (pose task only)      │
                             └─────────────────────────┘

- ``link_state`` (2n): the plant's ``[q; q']``; ``motor_state`` (2n):
  ``[theta; theta']``; ``target_position`` (3, world, m);
  ``target_orientation`` (4, w x y z, world; declared for the pose task).
- ``motor_torque``: the ESP+ torque of
  :class:`seds_drake.reaching_controller.ReachingController`, computed once
  per ``control_period`` by a periodic discrete update (and at
  initialization) and held in between, as a real-time controller does.
- ``signals``: the row of everything the tick computed
  (:class:`~seds_drake.reaching_controller.SignalLayout`: TCP pose and
  velocity, q'', q''', Cartesian and joint references, saturation flags).

Both outputs are discrete state, so evaluating them (the plant's actuation at
every integrator stage, a logger) calls no Python.  The tick also guards the
run: a link speed above the controller's ``max_joint_speed`` fails the update
by raising :class:`~seds_drake.reaching_controller.LinkSpeedExceeded`,
which stops the simulation.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import Context, DiagramBuilder, LeafSystem

from seds_drake.reaching_controller import ReachingController

__all__ = ["AddReachingController", "ReachingControllerSystem"]


class ReachingControllerSystem(LeafSystem):
    """One LeafSystem around a :class:`ReachingController` (module docstring).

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
        n = controller.n
        self.n = n
        self._x = self.DeclareVectorInputPort("link_state", 2 * n)
        self._m = self.DeclareVectorInputPort("motor_state", 2 * n)
        self._target = self.DeclareVectorInputPort("target_position", 3)
        self._orientation = (
            self.DeclareVectorInputPort("target_orientation", 4) if controller.pose else None
        )
        torque = self.DeclareDiscreteState(n)
        signals = self.DeclareDiscreteState(controller.layout.size)
        self.DeclarePeriodicDiscreteUpdateEvent(self.control_period, 0.0, self._update)
        self.DeclareInitializationDiscreteUpdateEvent(self._update)
        self._u_port = self.DeclareStateOutputPort("motor_torque", torque)
        self._signals_port = self.DeclareStateOutputPort("signals", signals)

    def _update(self, context: Context, discrete_state) -> None:
        x = self._x.Eval(context)
        m = self._m.Eval(context)
        target = self._target.Eval(context)
        orientation = self._orientation.Eval(context) if self._orientation is not None else None
        if not math.isfinite(x.sum() + m.sum() + target.sum()):
            self._raise_not_finite(x, m, target)
        if orientation is not None:
            norm = math.sqrt(float(orientation @ orientation))
            if not abs(norm - 1.0) < 1e-6:
                raise ValueError(
                    f"ReachingControllerSystem: target_orientation must be a unit quaternion, "
                    f"got {orientation}"
                )
        # A link speed above the limit raises LinkSpeedExceeded from the tick, which stops
        # the simulation (a failed EventStatus from a Python update crashes pydrake 1.51).
        u = self.controller.tick(context.get_time(), x, m, target, orientation)
        discrete_state.get_mutable_vector(0).SetFromVector(u)
        discrete_state.get_mutable_vector(1).SetFromVector(self.controller.signals)

    @staticmethod
    def _raise_not_finite(x, m, target) -> None:
        bad = [
            name
            for name, value in (("link_state", x), ("motor_state", m), ("target_position", target))
            if not np.all(np.isfinite(value))
        ]
        raise ValueError(f"ReachingControllerSystem: input {bad} is not finite")

    # -- ports ------------------------------------------------------------------------------

    def get_link_state_input_port(self):
        return self._x

    def get_motor_state_input_port(self):
        return self._m

    def get_target_position_input_port(self):
        return self._target

    def get_target_orientation_input_port(self):
        if self._orientation is None:
            raise ValueError("the position task has no target_orientation input")
        return self._orientation

    def get_motor_torque_output_port(self):
        return self._u_port

    def get_signals_output_port(self):
        return self._signals_port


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
