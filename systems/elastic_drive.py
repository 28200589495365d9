"""ElasticDrive: motors, springs, stops, friction and torque limits evaluated in Drake's C++.

::

                          ┌──────────────┐
        motor_torque ────►│              ├──► link_torque           (n, N m)
          link_state ────►│ ElasticDrive ├──► motor_state           (2n, [theta; theta'])
                          │              ├──► applied_motor_torque  (n, N m, after the limits)
                          └──────────────┘

The model is :class:`seds_drake.elastic_drive.DriveModel` (its docstring has
the formulas): ``link_torque = psi(theta - q) + tau_stop + tau_friction`` goes
into the plant's actuation input; the continuous state is the motors'
``[theta; theta']``.  The formulas are ``pydrake.symbolic`` expressions in a
``SymbolicVectorSystem``, so the integrator evaluates them in C++ with no
Python call; a multiplexer and a demultiplexer (also C++) arrange the ports.
It is a drop-in for :class:`~seds_drake.systems.elastic_joints.ElasticJoints`
(plus :class:`~seds_drake.systems.joint_stops.JointStops` and
:class:`~seds_drake.systems.link_friction.LinkFriction`), which stay as the
Python reference; tests compare the two.

``link_torque`` depends on ``link_state`` and the motor state, not on
``motor_torque``, but Drake sees one symbolic output and reports direct
feedthrough from both inputs; the plant's state output has none to its
actuation input, so wiring it to the plant makes no algebraic loop.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from pydrake.symbolic import Expression
from pydrake.systems.framework import Context, Diagram, DiagramBuilder
from pydrake.systems.primitives import Demultiplexer, Multiplexer, SymbolicVectorSystem

from seds_drake import constants
from seds_drake.elastic_drive import DriveModel, JointStopModel, LinkFrictionModel
from seds_drake.esp import ElasticArmModel, equilibrium_motor_position
from seds_drake.springs import JointSprings, MotorFriction, default_joint_springs

__all__ = ["AddElasticDrive", "ElasticDrive", "default_drive_model"]


def _expression(value) -> Expression:
    return value if isinstance(value, Expression) else Expression(value)


class ElasticDrive(Diagram):
    """The drive side of an elastic-joint arm as C++ systems (module docstring).

    Parameters
    ----------
    model : DriveModel
    """

    def __init__(self, model: DriveModel) -> None:
        super().__init__()
        if not isinstance(model, DriveModel):
            raise ValueError(f"model must be a DriveModel, got {type(model).__name__}")
        self.model = model
        self.n = n = model.n
        self.springs = model.springs
        self.motor_inertia = model.motor_inertia
        state, inputs, dynamics, outputs = model.symbolic()
        builder = DiagramBuilder()
        self._symbolic = builder.AddNamedSystem(
            "drive_dynamics",
            SymbolicVectorSystem(
                state=state,
                input=inputs,
                dynamics=[_expression(e) for e in dynamics],
                output=[_expression(e) for e in outputs],
            ),
        )
        mux = builder.AddNamedSystem("drive_inputs", Multiplexer([n, 2 * n]))
        demux = builder.AddNamedSystem("drive_outputs", Demultiplexer([n, 2 * n, n]))
        builder.Connect(mux.get_output_port(), self._symbolic.get_input_port())
        builder.Connect(self._symbolic.get_output_port(), demux.get_input_port())
        builder.ExportInput(mux.get_input_port(0), "motor_torque")
        builder.ExportInput(mux.get_input_port(1), "link_state")
        builder.ExportOutput(demux.get_output_port(0), "link_torque")
        builder.ExportOutput(demux.get_output_port(1), "motor_state")
        builder.ExportOutput(demux.get_output_port(2), "applied_motor_torque")
        builder.BuildInto(self)
        self.set_name("elastic_drive")

    # -- ports ----------------------------------------------------------------------------

    def get_motor_torque_input_port(self):
        return self.GetInputPort("motor_torque")

    def get_link_state_input_port(self):
        return self.GetInputPort("link_state")

    def get_link_torque_output_port(self):
        return self.GetOutputPort("link_torque")

    def get_motor_state_output_port(self):
        return self.GetOutputPort("motor_state")

    def get_applied_motor_torque_output_port(self):
        return self.GetOutputPort("applied_motor_torque")

    # -- state ------------------------------------------------------------------------------

    def set_motor_state(
        self, context: Context, theta: ArrayLike, theta_dot: ArrayLike | None = None
    ) -> None:
        """Write theta (n,) and theta' (n,) into this system's own context."""
        theta = np.asarray(theta, dtype=float)
        theta_dot = np.zeros(self.n) if theta_dot is None else np.asarray(theta_dot, dtype=float)
        if theta.shape != (self.n,) or theta_dot.shape != (self.n,):
            raise ValueError(f"motor state must be two arrays of shape ({self.n},)")
        if not (np.all(np.isfinite(theta)) and np.all(np.isfinite(theta_dot))):
            raise ValueError("ElasticDrive: motor state is not finite")
        inner = self.GetMutableSubsystemContext(self._symbolic, context)
        inner.SetContinuousState(np.r_[theta, theta_dot])

    def equilibrium_motor_position(self, plant, q: ArrayLike) -> np.ndarray:
        """theta = q + psi^-1(g(q)): the arm rests at q under gravity (shape (n,))."""
        return equilibrium_motor_position(ElasticArmModel(plant, self.model.springs), q)


def default_drive_model(
    arm_plant,
    springs: JointSprings | None = None,
    motor_inertia: ArrayLike | None = None,
    motor_friction: MotorFriction | None = None,
    joint_stops: bool = True,
    link_friction: float = 0.0,
    torque_limits: ArrayLike | None = None,
) -> DriveModel:
    """The drive of ``arm_plant`` (an ``ArmPlant``) with :mod:`seds_drake.constants` defaults.

    ``joint_stops`` puts stops at the plant's joint limits; ``link_friction``
    is a multiple of the per-joint link friction defaults (0: none).
    """
    plant = arm_plant.plant
    n = arm_plant.n_dof
    springs = default_joint_springs(n) if springs is None else springs
    inertia = constants.MOTOR_INERTIA_KGM2[:n] if motor_inertia is None else motor_inertia
    stops = None
    if joint_stops:
        stops = JointStopModel.create(
            plant.GetPositionLowerLimits(),
            plant.GetPositionUpperLimits(),
            constants.JOINT_STOP_STIFFNESS_NM_PER_RAD[:n],
            constants.JOINT_STOP_DAMPING_NMS_PER_RAD2[:n],
        )
    friction = None
    if link_friction:
        friction = LinkFrictionModel.create(
            link_friction * constants.LINK_VISCOUS_FRICTION_NMS_PER_RAD[:n],
            link_friction * constants.LINK_COULOMB_FRICTION_NM[:n],
            constants.LINK_COULOMB_SMOOTHING_RAD_PER_S,
            n,
        )
    return DriveModel(springs, inertia, motor_friction, stops, friction, torque_limits)


def AddElasticDrive(  # noqa: N802
    builder: DiagramBuilder, arm_plant, model: DriveModel | None = None, name: str = "elastic_drive"
) -> ElasticDrive:
    """Add an ElasticDrive (default: :func:`default_drive_model`) wired to ``arm_plant``.

    Connects the plant's state output -> ``link_state`` and ``link_torque`` ->
    the plant's actuation input.
    """
    drive = builder.AddNamedSystem(name, ElasticDrive(model or default_drive_model(arm_plant)))
    if drive.n != arm_plant.n_dof:
        raise ValueError(f"the drive has {drive.n} joints, the arm {arm_plant.n_dof}")
    plant = arm_plant.plant
    builder.Connect(plant.get_state_output_port(), drive.get_link_state_input_port())
    builder.Connect(drive.get_link_torque_output_port(), plant.get_actuation_input_port())
    return drive
