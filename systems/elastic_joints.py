"""ElasticJoints: motor states, motor inertia and joint springs between motors and links, (2.1b).

::

                      +----------------+
    motor_torque ---->|                |----> spring_torque
    link_state ------>| ElasticJoints  |----> motor_state
                      +----------------+

Ports (n joints, SI units):

- ``motor_torque`` (n): motor torque u, Nm.
- ``link_state`` (2n): link positions q (rad) and velocities q' (rad/s), the
  plant's state output.
- ``spring_torque`` (n): psi(theta - q), Nm, into the plant's actuation input.
  It depends on the motor state and ``link_state`` only (not on
  ``motor_torque``), so the loop through the plant has no algebraic loop.
- ``motor_state`` (2n): motor positions theta (rad) and velocities theta' (rad/s).

Continuous state: theta, theta' with B theta'' = u - psi(theta - q) - tau_f(theta')
(tau_f: optional motor friction).  Rotor inertia stays out of the plant.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike
from pydrake.systems.framework import BasicVector, Context, DiagramBuilder, LeafSystem

from seds_drake import constants
from seds_drake.esp import ElasticArmModel, equilibrium_motor_position
from seds_drake.springs import JointSprings, MotorFriction, default_joint_springs


def _finite(value: np.ndarray, name: str) -> np.ndarray:
    # A sum is non-finite iff an entry is (or the values are absurdly large): cheap.
    if not math.isfinite(value.sum()):
        raise ValueError(f"ElasticJoints: input {name} is not finite: {value}")
    return value


class ElasticJoints(LeafSystem):
    """Motors behind joint springs, one per joint (thesis (2.1b)).

    Parameters
    ----------
    springs : JointSprings
        One spring per joint.
    motor_inertia : float or array of shape (n,)
        Reflected motor inertia B, kg m^2 (> 0).
    motor_friction : MotorFriction, optional
        Motor-side friction; None for none.
    """

    def __init__(
        self,
        springs: JointSprings,
        motor_inertia: ArrayLike,
        motor_friction: MotorFriction | None = None,
    ):
        super().__init__()
        if not isinstance(springs, JointSprings):
            raise ValueError(f"springs must be a JointSprings, got {type(springs).__name__}")
        n = springs.n
        inertia = np.asarray(motor_inertia, dtype=float)
        if inertia.ndim == 0:
            inertia = np.full(n, float(inertia))
        if inertia.shape != (n,):
            raise ValueError(f"motor inertia must have shape ({n},), got {inertia.shape}")
        if not np.all(np.isfinite(inertia)) or np.any(inertia <= 0.0):
            raise ValueError(f"motor inertia B must be finite and > 0 kg m^2, got {inertia}")
        if motor_friction is not None:
            if not isinstance(motor_friction, MotorFriction):
                raise ValueError("motor_friction must be a MotorFriction or None")
            if motor_friction.n != n:
                raise ValueError(f"motor_friction has {motor_friction.n} joints, expected {n}")
        self.n = n
        self.springs = springs
        self.motor_inertia = inertia
        self.motor_friction = motor_friction
        self._derivative = np.zeros(2 * n)
        self.DeclareContinuousState(n, n, 0)
        self._u_port = self.DeclareVectorInputPort("motor_torque", n)
        self._x_port = self.DeclareVectorInputPort("link_state", 2 * n)
        self._psi_port = self.DeclareVectorOutputPort(
            "spring_torque",
            n,
            self._calc_spring_torque,
            prerequisites_of_calc={
                self.all_state_ticket(),
                self._x_port.ticket(),
            },
        )
        self._motor_port = self.DeclareVectorOutputPort(
            "motor_state",
            2 * n,
            self._calc_motor_state,
            prerequisites_of_calc={self.all_state_ticket()},
        )

    # -- ports ------------------------------------------------------------------------------

    def get_motor_torque_input_port(self):
        return self._u_port

    def get_link_state_input_port(self):
        return self._x_port

    def get_spring_torque_output_port(self):
        return self._psi_port

    def get_motor_state_output_port(self):
        return self._motor_port

    # -- state helpers ----------------------------------------------------------------------

    def set_motor_state(
        self, context: Context, theta: ArrayLike, theta_dot: ArrayLike | None = None
    ):
        """Write theta (n,) and theta' (n,) into this system's context."""
        theta = np.asarray(theta, dtype=float)
        theta_dot = np.zeros(self.n) if theta_dot is None else np.asarray(theta_dot, dtype=float)
        if theta.shape != (self.n,) or theta_dot.shape != (self.n,):
            raise ValueError(f"motor state must be two arrays of shape ({self.n},)")
        _finite(np.r_[theta, theta_dot], "motor state")
        context.SetContinuousState(np.r_[theta, theta_dot])

    def equilibrium_motor_position(self, plant, q: ArrayLike) -> np.ndarray:
        """theta = q + psi^-1(g(q)): the arm rests at q under gravity (shape (n,))."""
        return equilibrium_motor_position(ElasticArmModel(plant, self.springs), q)

    # -- calcs ------------------------------------------------------------------------------

    def _link(self, context: Context) -> np.ndarray:
        return _finite(self._x_port.Eval(context), "link_state")

    def _calc_spring_torque(self, context: Context, output: BasicVector):
        theta = context.get_continuous_state_vector().CopyToVector()[: self.n]
        q = self._link(context)[: self.n]
        output.SetFromVector(self.springs.torque(theta - q))

    def _calc_motor_state(self, context: Context, output: BasicVector):
        output.SetFromVector(context.get_continuous_state_vector().CopyToVector())

    def DoCalcTimeDerivatives(self, context: Context, derivatives):  # noqa: N802
        theta_dot = context.get_continuous_state_vector().CopyToVector()[self.n :]
        out = self._derivative
        u = _finite(self._u_port.Eval(context), "motor_torque")
        # The spring torque is cached (the plant has usually evaluated it already).
        torque = u - self._psi_port.Eval(context)
        if self.motor_friction is not None:
            torque = torque - self.motor_friction.torque(theta_dot)
        out[: self.n] = theta_dot
        out[self.n :] = torque / self.motor_inertia
        derivatives.get_mutable_vector().SetFromVector(out)


def AddElasticJoints(  # noqa: N802
    builder: DiagramBuilder,
    arm_plant,
    springs: JointSprings | None = None,
    motor_inertia: ArrayLike | None = None,
    motor_friction: MotorFriction | None = None,
) -> ElasticJoints:
    """Add ElasticJoints for ``arm_plant`` (a :class:`seds_drake.diagrams.arm.ArmPlant`), wired.

    Connects the plant's state output -> ``link_state`` and ``spring_torque``
    -> the plant's actuation input.  Springs and B default to
    :mod:`seds_drake.constants` (progressive springs) for the arm's n_dof.
    """
    n = arm_plant.n_dof
    springs = default_joint_springs(n) if springs is None else springs
    if motor_inertia is None:
        motor_inertia = constants.MOTOR_INERTIA_KGM2[:n]
    joints = builder.AddSystem(ElasticJoints(springs, motor_inertia, motor_friction))
    joints.set_name("elastic_joints")
    plant = arm_plant.plant
    builder.Connect(plant.get_state_output_port(), joints.get_link_state_input_port())
    builder.Connect(joints.get_spring_torque_output_port(), plant.get_actuation_input_port())
    return joints
