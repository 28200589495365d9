"""The arm's drive side: motors, joint springs, stops, friction and torque limits, as one model.

Between the controller's motor torque command ``u`` and the rigid links of
the MultibodyPlant sit, per joint (thesis (2.1b) and what a real arm adds):

    u_m      = clip(u, -u_max, u_max)                     motor torque limits (saturation)
    B theta'' = u_m - psi(theta - q) - tau_fm(theta')     motors behind the springs
    tau_link = psi(theta - q) + tau_stop(q, q') + tau_fl(q')

- ``psi``: the joint springs (:class:`~seds_drake.arm.springs.JointSprings`),
  linear or progressive ``(k0/a) sinh(a phi)``;
- ``tau_fm(theta') = d theta' + c tanh(theta'/w)``: optional motor friction
  (:class:`~seds_drake.arm.springs.MotorFriction`);
- ``tau_stop``: mechanical stops at the joint limits, a stiff one-sided spring
  with a Hunt-Crossley damper, ``-k d - c d q'`` for a penetration ``d > 0``
  beyond a limit, clipped so the stop never pulls (:func:`stop_torque`);
- ``tau_fl(q') = -d_l q' - c_l tanh(q'/w_l)``: optional unmodelled link
  friction (:func:`link_friction_torque`);
- ``u_max``: optional motor torque limits (the URDF's effort values).

:class:`DriveModel` holds these parameters; its numpy methods are the
reference.  For the C++ drive (:mod:`seds_drake.systems.elastic_drive`) the
model splits into what is linear, the motors (:meth:`DriveModel.motor_matrices`,
a ``LinearSystem``) and the torque limits (a ``Saturation``), and what is not,
the spring, stops and friction torques (:meth:`DriveModel.symbolic_torques`,
``pydrake.symbolic`` expressions that a ``SymbolicVectorSystem`` evaluates once
per integrator stage).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from seds_drake.arm.springs import JointSprings, MotorFriction
from seds_drake.core.validation import as_per_joint, as_positive

__all__ = [
    "DriveModel",
    "JointStopModel",
    "LinkFrictionModel",
    "link_friction_torque",
    "stop_torque",
]


def stop_torque(q, v, lower, upper, stiffness, damping) -> np.ndarray:
    """Mechanical stop torque (..., n), N m: zero inside ``[lower, upper]``.

    Beyond a limit by the penetration d > 0 the stop pushes back with
    ``k d + c d q'`` (Hunt-Crossley: the damping grows with the penetration,
    so the torque is continuous at contact), clipped at zero so that it never
    pulls the link into the stop.
    """
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    over = np.maximum(q - upper, 0.0)
    under = np.maximum(lower - q, 0.0)
    up = np.maximum(stiffness * over + damping * over * v, 0.0)
    down = np.maximum(stiffness * under - damping * under * v, 0.0)
    return down - up


def link_friction_torque(v, viscous, coulomb, smoothing: float) -> np.ndarray:
    """Link friction torque ``-d v - c tanh(v / w)`` (..., n), N m."""
    v = np.asarray(v, dtype=float)
    return -viscous * v - coulomb * np.tanh(v / smoothing)


@dataclass(frozen=True)
class JointStopModel:
    """Stops at ``lower``/``upper`` (rad; +-inf: none) with stiffness k (N m/rad, > 0) and
    Hunt-Crossley damping c (N m s/rad^2, >= 0), each of shape (n,)."""

    lower: np.ndarray
    upper: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray

    @classmethod
    def create(cls, lower, upper, stiffness, damping) -> JointStopModel:
        lower = np.asarray(lower, dtype=float)
        if lower.ndim != 1 or lower.size == 0:
            raise ValueError(f"lower limits must be a non-empty 1-D array, got {lower.shape}")
        n = lower.size
        upper = np.asarray(upper, dtype=float)
        if upper.shape != (n,) or np.any(np.isnan(lower)) or np.any(np.isnan(upper)):
            raise ValueError(f"limits must be two ({n},) arrays without NaN")
        if np.any(lower >= upper):
            raise ValueError(f"joint stops need lower < upper, got {lower} and {upper}")
        return cls(
            lower.copy(),
            upper.copy(),
            as_per_joint(stiffness, n, "stop stiffness", positive=True),
            as_per_joint(damping, n, "stop damping", nonnegative=True),
        )

    @property
    def n(self) -> int:
        return self.lower.size

    def torque(self, q, v) -> np.ndarray:
        return stop_torque(q, v, self.lower, self.upper, self.stiffness, self.damping)


@dataclass(frozen=True)
class LinkFrictionModel:
    """Link friction ``-d v - c tanh(v / w)``: d (N m s/rad), c (N m) of shape (n,), w (rad/s)."""

    viscous: np.ndarray
    coulomb: np.ndarray
    smoothing: float

    @classmethod
    def create(cls, viscous, coulomb, smoothing: float, n: int) -> LinkFrictionModel:
        return cls(
            as_per_joint(viscous, n, "link viscous friction", nonnegative=True),
            as_per_joint(coulomb, n, "link Coulomb friction", nonnegative=True),
            as_positive(smoothing, "link friction smoothing"),
        )

    def torque(self, v) -> np.ndarray:
        return link_friction_torque(v, self.viscous, self.coulomb, self.smoothing)


def _expression(value):
    from pydrake.symbolic import Expression

    return value if isinstance(value, Expression) else Expression(value)


class DriveModel:
    """Motors, springs, stops, friction and torque limits of an n-joint elastic arm (module doc).

    Parameters
    ----------
    springs : JointSprings
    motor_inertia : float or array of shape (n,)
        B, kg m^2 (> 0).
    motor_friction : MotorFriction, optional
    stops : JointStopModel, optional
    link_friction : LinkFrictionModel, optional
    torque_limits : float or array of shape (n,), optional
        Motor torque limits u_max, N m (> 0); None: unlimited.
    """

    def __init__(
        self,
        springs: JointSprings,
        motor_inertia: ArrayLike,
        motor_friction: MotorFriction | None = None,
        stops: JointStopModel | None = None,
        link_friction: LinkFrictionModel | None = None,
        torque_limits: ArrayLike | None = None,
    ) -> None:
        if not isinstance(springs, JointSprings):
            raise ValueError(f"springs must be a JointSprings, got {type(springs).__name__}")
        n = springs.n
        self.n = n
        self.springs = springs
        self.motor_inertia = as_per_joint(motor_inertia, n, "motor inertia B", positive=True)
        for name, part, kind in (
            ("motor_friction", motor_friction, MotorFriction),
            ("stops", stops, JointStopModel),
            ("link_friction", link_friction, LinkFrictionModel),
        ):
            if part is not None and not isinstance(part, kind):
                raise ValueError(f"{name} must be a {kind.__name__} or None")
        if motor_friction is not None and motor_friction.n != n:
            raise ValueError(f"motor_friction has {motor_friction.n} joints, expected {n}")
        if stops is not None and stops.n != n:
            raise ValueError(f"stops have {stops.n} joints, expected {n}")
        if link_friction is not None and link_friction.viscous.size != n:
            raise ValueError(f"link_friction has {link_friction.viscous.size} joints, expected {n}")
        self.motor_friction = motor_friction
        self.stops = stops
        self.link_friction = link_friction
        self.torque_limits = (
            None
            if torque_limits is None
            else as_per_joint(torque_limits, n, "torque limits", positive=True)
        )

    # -- the numpy reference -----------------------------------------------------------------

    def applied_torque(self, u) -> np.ndarray:
        """The motor torque that acts, ``clip(u, -u_max, u_max)``, N m."""
        u = np.asarray(u, dtype=float)
        if self.torque_limits is None:
            return u.copy()
        return np.clip(u, -self.torque_limits, self.torque_limits)

    def link_torque(self, q, v, theta) -> np.ndarray:
        """Generalized force on the links (n,), N m: spring + stops + link friction."""
        q = np.asarray(q, dtype=float)
        tau = self.springs.torque(np.asarray(theta, dtype=float) - q)
        if self.stops is not None:
            tau = tau + self.stops.torque(q, v)
        if self.link_friction is not None:
            tau = tau + self.link_friction.torque(v)
        return tau

    def motor_acceleration(self, q, theta, theta_dot, u) -> np.ndarray:
        """theta'' (n,) = (u_m - psi(theta - q) - tau_fm(theta')) / B, rad/s^2."""
        torque = self.applied_torque(u) - self.springs.torque(
            np.asarray(theta, dtype=float) - np.asarray(q, dtype=float)
        )
        if self.motor_friction is not None:
            torque = torque - self.motor_friction.torque(theta_dot)
        return torque / self.motor_inertia

    # -- symbolic -------------------------------------------------------------------------------

    def symbolic_torques(self):
        """The drive's nonlinear torques as ``pydrake.symbolic`` expressions.

        The motors themselves are linear, ``B theta'' = u_m - load``; what is
        nonlinear is the spring, the stops and the friction, written here.  The
        spring torque psi is in the link torque and in the motors' load; so
        that the ``sinh`` of a progressive spring is evaluated once, the load is
        not an output of its own but ``tau_link - rest``, with
        ``rest = tau_stop + tau_fl - tau_fm`` (the stops and friction alone:
        zero inside the stops without friction), which :meth:`motor_matrices`
        takes as its third input block.

        Returns
        -------
        inputs : array of Variable, shape (4n,)
            ``[theta; theta'; q; q']``, the motor and link states as the drive's
            multiplexer stacks them.
        outputs : array of Expression, shape (2n,)
            ``[tau_link; rest]``: the generalized force on the links
            (spring + stops + link friction) and ``tau_link - load``.
        """
        from pydrake.symbolic import Expression, MakeVectorVariable, if_then_else, sinh, tanh
        from pydrake.symbolic import max as sym_max

        n = self.n
        theta = MakeVectorVariable(n, "theta")
        theta_dot = MakeVectorVariable(n, "theta_dot")
        q = MakeVectorVariable(n, "q")
        v = MakeVectorVariable(n, "v")
        k0, a, linear = self.springs.packed()
        link, rest = [], []
        for i in range(n):
            phi = theta[i] - q[i]
            psi = k0[i] * phi if linear[i] else (k0[i] / a[i]) * sinh(a[i] * phi)
            other = Expression(0.0)
            if self.stops is not None:
                # if_then_else evaluates one branch: inside the limits (almost always)
                # the stop costs two comparisons.
                s = self.stops
                k, c = s.stiffness[i], s.damping[i]
                stop = Expression(0.0)
                if np.isfinite(s.lower[i]):
                    under = s.lower[i] - q[i]
                    push = sym_max(k * under - c * under * v[i], 0.0)
                    stop = if_then_else(q[i] < s.lower[i], push, stop)
                if np.isfinite(s.upper[i]):
                    over = q[i] - s.upper[i]
                    push = sym_max(k * over + c * over * v[i], 0.0)
                    stop = if_then_else(q[i] > s.upper[i], -push, stop)
                other = other + stop
            if self.link_friction is not None:
                f = self.link_friction
                other = other - f.viscous[i] * v[i] - f.coulomb[i] * tanh(v[i] / f.smoothing)
            link.append(_expression(psi + other))
            if self.motor_friction is not None:
                m = self.motor_friction
                other = other - (
                    m.viscous[i] * theta_dot[i] + m.coulomb[i] * tanh(theta_dot[i] / m.smoothing)
                )
            rest.append(_expression(other))
        inputs = np.concatenate([theta, theta_dot, q, v])
        return inputs, np.array(link + rest)

    def motor_matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """``(A, B)`` of the motors, ``x' = A x + B [u_m; tau_link; rest]``, x = [theta; theta'].

        ``B theta'' = u_m - load`` with ``load = tau_link - rest``
        (:meth:`symbolic_torques`).
        """
        n = self.n
        A = np.zeros((2 * n, 2 * n))
        A[:n, n:] = np.eye(n)
        B = np.zeros((2 * n, 3 * n))
        inverse = np.diag(1.0 / self.motor_inertia)
        B[n:, :n] = inverse
        B[n:, n : 2 * n] = -inverse
        B[n:, 2 * n :] = inverse
        return A, B
