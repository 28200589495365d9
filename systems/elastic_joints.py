"""PythonElasticDrive: the elastic drive's motors and joint springs as a Python LeafSystem, (2.1b).

The Python reference implementation of the drive (``ReachingConfig.drive =
"python"``): the motor states, motor inertia and joint springs between motors
and links; the stops and link friction are the separate
:class:`~seds_drake.systems.joint_stops.JointStops` and
:class:`~seds_drake.systems.link_friction.LinkFriction`.  The default
implementation is :class:`~seds_drake.systems.elastic_drive.SymbolicElasticDrive`,
all of it in C++.

::

                      +----------------+
    motor_torque ---->|                |----> spring_torque
    link_state ------>| PythonElasticDrive  |----> motor_state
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

Both run at every integrator stage.  The spring torque (with the
finiteness check of ``link_state``) and the motor accelerations are one
compiled call each (:mod:`seds_drake.kernels.springs`), on the same
formulas as :meth:`JointSprings.torque` and :meth:`MotorFriction.torque`;
``motor_state`` is the continuous state itself (a state output port, no
Python call).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike
from pydrake.systems.framework import (
    BasicVector,
    Context,
    ContinuousStateIndex,
    DiagramBuilder,
    LeafSystem,
)

from seds_drake.arm.springs import JointSprings, MotorFriction, default_joint_springs
from seds_drake.control.esp import ElasticArmModel, equilibrium_motor_position
from seds_drake.core import constants
from seds_drake.core.validation import as_per_joint
from seds_drake.kernels import springs as _kernels
from seds_drake.kernels.linalg import all_finite


def _finite(value: np.ndarray, name: str) -> np.ndarray:
    # A sum is non-finite iff an entry is (or the values are absurdly large): cheap.
    if not math.isfinite(value.sum()):
        raise ValueError(f"PythonElasticDrive: input {name} is not finite: {value}")
    return value


class PythonElasticDrive(LeafSystem):
    """Motors behind joint springs, one per joint (thesis (2.1b)).

    Parameters
    ----------
    springs : JointSprings
        One spring per joint.
    motor_inertia : float or array of shape (n,)
        Reflected motor inertia B, kg m^2 (> 0).
    motor_friction : MotorFriction, optional
        Motor-side friction; None for none.
    torque_limits : float or array of shape (n,), optional
        Motor torque limits u_max, Nm (> 0): the motor applies
        clip(u, -u_max, u_max), as a real motor saturates; None: unlimited.
    """

    def __init__(
        self,
        springs: JointSprings,
        motor_inertia: ArrayLike,
        motor_friction: MotorFriction | None = None,
        torque_limits: ArrayLike | None = None,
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
        self.torque_limits = (
            None
            if torque_limits is None
            else as_per_joint(torque_limits, n, "torque limits", positive=True)
        )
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
        self._motor_port = self.DeclareStateOutputPort("motor_state", ContinuousStateIndex(0))
        self._psi = np.zeros(n)
        self._no_friction = np.zeros(n)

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

    def _calc_spring_torque(self, context: Context, output: BasicVector):
        state = context.get_continuous_state_vector().value()  # theta, theta' (a view)
        link = self._x_port.Eval(context)
        k0, a, linear = self.springs.packed()
        if not _kernels.joint_spring_torques(k0, a, linear, state, link, self._psi):
            raise ValueError(f"PythonElasticDrive: input link_state is not finite: {link}")
        output.SetFromVector(self._psi)

    def DoCalcTimeDerivatives(self, context: Context, derivatives):  # noqa: N802
        state = context.get_continuous_state_vector().value()
        out = self._derivative
        u = self._u_port.Eval(context)
        if not all_finite(u):
            raise ValueError(f"PythonElasticDrive: input motor_torque is not finite: {u}")
        if self.torque_limits is not None:
            u = np.clip(u, -self.torque_limits, self.torque_limits)
        # The spring torque is cached (the plant has usually evaluated it already).
        psi = self._psi_port.Eval(context)
        friction = self.motor_friction
        if friction is None:
            zeros = self._no_friction
            _kernels.motor_derivatives(
                state, u, psi, self.motor_inertia, False, zeros, zeros, 1.0, out
            )
        else:
            _kernels.motor_derivatives(
                state,
                u,
                psi,
                self.motor_inertia,
                True,
                friction.viscous,
                friction.coulomb,
                friction.smoothing,
                out,
            )
        derivatives.SetFromVector(out)


def AddPythonElasticDrive(  # noqa: N802
    builder: DiagramBuilder,
    arm_plant,
    springs: JointSprings | None = None,
    motor_inertia: ArrayLike | None = None,
    motor_friction: MotorFriction | None = None,
    torque_limits: ArrayLike | None = None,
) -> PythonElasticDrive:
    """Add a PythonElasticDrive for ``arm_plant`` (a ``seds_drake.diagrams.arm.ArmPlant``), wired.

    Connects the plant's state output -> ``link_state`` and ``spring_torque``
    -> the plant's actuation input.  Springs and B default to
    :mod:`seds_drake.core.constants` (progressive springs) for the arm's n_dof.
    """
    n = arm_plant.n_dof
    springs = default_joint_springs(n) if springs is None else springs
    if motor_inertia is None:
        motor_inertia = constants.MOTOR_INERTIA_KGM2[:n]
    joints = builder.AddSystem(
        PythonElasticDrive(springs, motor_inertia, motor_friction, torque_limits)
    )
    joints.set_name("elastic_joints")
    plant = arm_plant.plant
    builder.Connect(plant.get_state_output_port(), joints.get_link_state_input_port())
    builder.Connect(joints.get_spring_torque_output_port(), plant.get_actuation_input_port())
    return joints
