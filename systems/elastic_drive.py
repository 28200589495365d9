"""SymbolicElasticDrive: the elastic drive (motors, springs, stops, friction, limits) in C++.

One of the drive's two implementations (``ReachingConfig.drive``): this one,
``"symbolic"``, the default, and the Python reference ``"python"``
(:class:`~seds_drake.systems.elastic_joints.PythonElasticDrive` with
:class:`~seds_drake.systems.joint_stops.JointStops` and
:class:`~seds_drake.systems.link_friction.LinkFriction`).

::

                          ┌──────────────┐
        motor_torque ────►│              ├──► link_torque           (n, N m)
          link_state ────►│ SymbolicElasticDrive ├──► motor_state           (2n, [theta; theta'])
                          │              ├──► applied_motor_torque  (n, N m, after the limits)
                          └──────────────┘

The model is :class:`seds_drake.arm.elastic_drive.DriveModel` (its docstring has
the formulas): ``link_torque = psi(theta - q) + tau_stop + tau_friction`` goes
into the plant's actuation input; the continuous state is the motors'
``[theta; theta']``.  Every part is a C++ system, so the integrator calls no
Python: the motors are a ``LinearSystem``, the torque limits a ``Saturation``,
and the nonlinear torques (spring, stops, friction) one ``SymbolicVectorSystem``
on the motor and link states ``[theta; theta'; q; q']``.  Splitting it so keeps
the symbolic part small and evaluated once per integrator stage, which is what
makes it cheap.  It gives the link torque and the stops' and friction's part,
so that a progressive spring's ``sinh`` is evaluated once (the motors' load is
their difference).
:func:`AddSymbolicElasticDrive` adds these systems to the caller's builder itself
(:class:`SymbolicElasticDriveParts`, with the same ports): a diagram level less for
each of the plant's reads of the link torque and the drive's reads of the
plant's state, three times per millisecond.  :class:`SymbolicElasticDrive` is the
same systems as one Diagram, for use on its own.
It is a drop-in for :class:`~seds_drake.systems.elastic_joints.PythonElasticDrive`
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
from pydrake.symbolic import Expression, Variable
from pydrake.systems.framework import Context, Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    Demultiplexer,
    LinearSystem,
    Multiplexer,
    PassThrough,
    Saturation,
    SymbolicVectorSystem,
)

from seds_drake.arm.elastic_drive import DriveModel, JointStopModel, LinkFrictionModel
from seds_drake.arm.springs import JointSprings, MotorFriction, default_joint_springs
from seds_drake.control.esp import ElasticArmModel, equilibrium_motor_position
from seds_drake.core import constants

__all__ = [
    "AddSymbolicElasticDrive",
    "SymbolicElasticDrive",
    "SymbolicElasticDriveParts",
    "default_drive_model",
]


class SymbolicElasticDriveParts:
    """The drive's C++ systems added to a builder, with the drive's ports and state.

    :class:`SymbolicElasticDrive` is these systems in a Diagram of their own;
    :func:`AddSymbolicElasticDrive` adds them to the caller's builder directly, which
    spares every port evaluation at every integrator stage a level of
    diagram.  The port getters and :meth:`set_motor_state` are the same for
    both; the motor state lives in the context of :attr:`motors`, which
    :meth:`GetMyMutableContextFromRoot` returns.

    Parameters
    ----------
    builder : DiagramBuilder
    model : DriveModel
    prefix : str
        Put before each system's name ("motors", "drive_state", "torques",
        "link_torque_and_rest", "motor_inputs", "applied_torque").
    """

    def __init__(self, builder: DiagramBuilder, model: DriveModel, prefix: str = "") -> None:
        if not isinstance(model, DriveModel):
            raise ValueError(f"model must be a DriveModel, got {type(model).__name__}")
        self.model = model
        self.n = n = model.n
        self.springs = model.springs
        self.motor_inertia = model.motor_inertia
        # The motors: linear, x = [theta; theta'], input [u_m; load], output x.
        A, B = model.motor_matrices()
        self._motors = builder.AddNamedSystem(
            f"{prefix}motors", LinearSystem(A, B, np.eye(2 * n), np.zeros((2 * n, 3 * n)))
        )
        self._gather = builder.AddNamedSystem(
            f"{prefix}drive_state", Multiplexer([2 * n, 2 * n])
        )
        inputs, torques = model.symbolic_torques()
        # The torques have no state; Drake needs one for a SymbolicVectorSystem in a
        # continuous diagram, so it carries one constant.
        rest = Variable("rest")
        nonlinear = builder.AddNamedSystem(
            f"{prefix}torques",
            SymbolicVectorSystem(
                state=[rest], input=inputs, dynamics=[Expression(0.0)], output=list(torques)
            ),
        )
        # [tau_link; rest]: the motors' load is tau_link - rest (DriveModel.symbolic_torques).
        self._split = builder.AddNamedSystem(
            f"{prefix}link_torque_and_rest", Demultiplexer([n, n])
        )
        motor_inputs = builder.AddNamedSystem(f"{prefix}motor_inputs", Multiplexer([n, n, n]))
        builder.Connect(self._motors.get_output_port(), self._gather.get_input_port(0))
        builder.Connect(self._gather.get_output_port(), nonlinear.get_input_port())
        builder.Connect(nonlinear.get_output_port(), self._split.get_input_port())
        builder.Connect(self._split.get_output_port(0), motor_inputs.get_input_port(1))
        builder.Connect(self._split.get_output_port(1), motor_inputs.get_input_port(2))
        builder.Connect(motor_inputs.get_output_port(), self._motors.get_input_port())
        if model.torque_limits is None:
            applied = PassThrough(n)
        else:
            applied = Saturation(-model.torque_limits, model.torque_limits)
        self._applied = builder.AddNamedSystem(f"{prefix}applied_torque", applied)
        builder.Connect(self._applied.get_output_port(), motor_inputs.get_input_port(0))

    @property
    def motors(self):
        """The motors' LinearSystem (its continuous state is [theta; theta'])."""
        return self._motors

    # -- ports ----------------------------------------------------------------------------

    def get_motor_torque_input_port(self):
        return self._applied.get_input_port()

    def get_link_state_input_port(self):
        return self._gather.get_input_port(1)

    def get_link_torque_output_port(self):
        return self._split.get_output_port(0)

    def get_motor_state_output_port(self):
        return self._motors.get_output_port()

    def get_applied_motor_torque_output_port(self):
        return self._applied.get_output_port()

    # -- state ------------------------------------------------------------------------------

    def GetMyMutableContextFromRoot(self, root_context: Context) -> Context:  # noqa: N802
        """The context of :attr:`motors` in the diagram's ``root_context``."""
        return self._motors.GetMyMutableContextFromRoot(root_context)

    def set_motor_state(
        self, context: Context, theta: ArrayLike, theta_dot: ArrayLike | None = None
    ) -> None:
        """Write theta (n,) and theta' (n,) into the motors' ``context``."""
        context.SetContinuousState(_motor_state(theta, theta_dot, self.n))

    def equilibrium_motor_position(self, plant, q: ArrayLike) -> np.ndarray:
        """theta = q + psi^-1(g(q)): the arm rests at q under gravity (shape (n,))."""
        return equilibrium_motor_position(ElasticArmModel(plant, self.model.springs), q)


def _motor_state(theta, theta_dot, n: int) -> np.ndarray:
    theta = np.asarray(theta, dtype=float)
    theta_dot = np.zeros(n) if theta_dot is None else np.asarray(theta_dot, dtype=float)
    if theta.shape != (n,) or theta_dot.shape != (n,):
        raise ValueError(f"motor state must be two arrays of shape ({n},)")
    if not (np.all(np.isfinite(theta)) and np.all(np.isfinite(theta_dot))):
        raise ValueError("SymbolicElasticDrive: motor state is not finite")
    return np.r_[theta, theta_dot]


class SymbolicElasticDrive(Diagram):
    """The drive side of an elastic-joint arm as one Diagram of C++ systems (module docstring).

    Parameters
    ----------
    model : DriveModel
    """

    def __init__(self, model: DriveModel) -> None:
        super().__init__()
        builder = DiagramBuilder()
        parts = SymbolicElasticDriveParts(builder, model)
        self._parts = parts
        self.model = model
        self.n = parts.n
        self.springs = parts.springs
        self.motor_inertia = parts.motor_inertia
        builder.ExportInput(parts.get_motor_torque_input_port(), "motor_torque")
        builder.ExportInput(parts.get_link_state_input_port(), "link_state")
        builder.ExportOutput(parts.get_link_torque_output_port(), "link_torque")
        builder.ExportOutput(parts.get_motor_state_output_port(), "motor_state")
        builder.ExportOutput(parts.get_applied_motor_torque_output_port(), "applied_motor_torque")
        builder.BuildInto(self)
        self.set_name("elastic_drive")

    @property
    def motors(self):
        """The motors' LinearSystem (its continuous state is [theta; theta'])."""
        return self._parts.motors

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
        inner = self.GetMutableSubsystemContext(self.motors, context)
        inner.SetContinuousState(_motor_state(theta, theta_dot, self.n))

    def equilibrium_motor_position(self, plant, q: ArrayLike) -> np.ndarray:
        """theta = q + psi^-1(g(q)): the arm rests at q under gravity (shape (n,))."""
        return self._parts.equilibrium_motor_position(plant, q)


def default_drive_model(
    arm_plant,
    springs: JointSprings | None = None,
    motor_inertia: ArrayLike | None = None,
    motor_friction: MotorFriction | None = None,
    joint_stops: bool = True,
    link_friction: float = 0.0,
    torque_limits: ArrayLike | None = None,
) -> DriveModel:
    """The drive of ``arm_plant`` (an ``ArmPlant``) with :mod:`seds_drake.core.constants` defaults.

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


def AddSymbolicElasticDrive(  # noqa: N802
    builder: DiagramBuilder, arm_plant, model: DriveModel | None = None, name: str = "elastic_drive"
) -> SymbolicElasticDriveParts:
    """Add the drive's systems (default model: :func:`default_drive_model`) wired to ``arm_plant``.

    They go into ``builder`` itself, named ``f"{name}_motors"`` and so on
    (:class:`SymbolicElasticDriveParts`; :class:`SymbolicElasticDrive` is the same as one
    System).  Connects the plant's state output -> ``link_state`` and
    ``link_torque`` -> the plant's actuation input.
    """
    model = model or default_drive_model(arm_plant)
    if not isinstance(model, DriveModel):
        raise ValueError(f"model must be a DriveModel, got {type(model).__name__}")
    if model.n != arm_plant.n_dof:  # checked before any system is added
        raise ValueError(f"the drive has {model.n} joints, the arm {arm_plant.n_dof}")
    drive = SymbolicElasticDriveParts(builder, model, prefix=f"{name}_")
    plant = arm_plant.plant
    builder.Connect(plant.get_state_output_port(), drive.get_link_state_input_port())
    builder.Connect(drive.get_link_torque_output_port(), plant.get_actuation_input_port())
    return drive
