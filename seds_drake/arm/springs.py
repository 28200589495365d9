"""Joint springs of the elastic-joint arm (psi, kappa, kappa', psi^-1) and motor-side friction.

The spring between motor angle theta and link angle q is decoupled per joint
(thesis (2.1): psi(theta - q) acts element-wise).  Two models:

- linear: psi(phi) = k phi;
- progressive (FSJ-like, stiffness rising with deflection; docs/design/esp.md):
  psi(phi) = (k0 / a) sinh(a phi), kappa(phi) = k0 cosh(a phi),
  kappa'(phi) = k0 a sinh(a phi), psi^-1(tau) = asinh(a tau / k0) / a.

Both are one class, :class:`JointSprings`, with a per-joint progression ``a``
(``a = 0`` is the linear spring); :class:`LinearSpring` and
:class:`ProgressiveSpring` are its two constructors.  All methods act on the
last axis (joints), so batches of shape (..., n) work.

Compiled code
-------------
The controller and the motor model evaluate the springs inside compiled
loops: ``spring_torque_kernel``, ``spring_terms_kernel`` and
``spring_deflection_kernel`` (compiled, from :mod:`seds_drake.kernels.springs`)
are scalar functions of
one joint's ``(k0, a, linear, x)`` with the same formulas as
:meth:`JointSprings.torque`, :meth:`JointSprings.evaluate` and
:meth:`JointSprings.deflection` (they agree to round-off: numpy's and the C
library's sinh may differ in the last bit); :meth:`JointSprings.packed`
gives their per-joint parameters.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from seds_drake.core.validation import as_array, as_int, as_per_joint, as_positive
from seds_drake.kernels.springs import spring_deflection as spring_deflection_kernel
from seds_drake.kernels.springs import spring_terms as spring_terms_kernel
from seds_drake.kernels.springs import spring_torque as spring_torque_kernel

_F64 = np.dtype(np.float64)

__all__ = [
    "JointSprings",
    "LinearSpring",
    "MotorFriction",
    "ProgressiveSpring",
    "default_joint_springs",
    "default_motor_friction",
    "spring_deflection_kernel",
    "spring_terms_kernel",
    "spring_torque_kernel",
]


def _read_only(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


class JointSprings:
    """Per-joint springs psi_i(phi_i) = (k0_i / a_i) sinh(a_i phi_i), linear where a_i = 0.

    Parameters
    ----------
    stiffness : float or array of shape (n,)
        Stiffness at zero deflection k0, Nm/rad; must be > 0.
    progression : float or array of shape (n,)
        Progression a, 1/rad; must be >= 0 (0: linear spring k0 phi).
    n : int, optional
        Number of joints; scalars are broadcast to it.  Without it, the
        longer of the two arrays sets n.
    """

    def __init__(self, stiffness: ArrayLike, progression: ArrayLike = 0.0, n: int | None = None):
        if n is None:
            n = max(np.size(stiffness), np.size(progression))
        n = as_int(n, "n", minimum=1)
        self.stiffness = _read_only(as_per_joint(stiffness, n, "stiffness", positive=True))
        self.progression = _read_only(
            as_per_joint(progression, n, "progression", nonnegative=True)
        )
        self._shape = (n,)
        self._linear = self.progression == 0.0
        self._all_linear = bool(np.all(self._linear))
        self._all_progressive = not bool(np.any(self._linear))
        self._zeros = np.zeros(n)
        # a where progressive, 1 where linear: keeps the formulas free of 0/0.
        self._a = np.where(self._linear, 1.0, self.progression)
        for array in (self._linear, self._a):
            array.setflags(write=False)

    def packed(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per-joint arguments ``(k0, a, linear)`` of the scalar spring kernels (read-only).

        ``k0`` (n,) Nm/rad; ``a`` (n,) 1/rad, with 1 in place of 0 for the
        linear springs; ``linear`` (n,) bool.
        """
        return self.stiffness, self._a, self._linear

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.stiffness.size

    def _joints(self, phi: ArrayLike, name: str) -> np.ndarray:
        """``phi`` as a float array of shape (..., n) (NaN passes through, as in numpy)."""
        # Called in every Calc of PythonElasticDrive and the ESP law: a float64 array of the
        # right shape is returned as is; anything else goes through the full rule.
        if type(phi) is np.ndarray and phi.dtype is _F64 and phi.shape[-1:] == self._shape:
            return phi
        return as_array(phi, name, (..., self.n), finite=False)

    def torque(self, phi: ArrayLike) -> np.ndarray:
        """Spring torque psi(phi), Nm, for deflections phi = theta - q of shape (..., n)."""
        phi = self._joints(phi, "deflection")
        a, k0 = self._a, self.stiffness
        if self._all_progressive:
            return k0 * np.sinh(a * phi) / a
        return np.where(self._linear, k0 * phi, k0 * np.sinh(a * phi) / a)

    def stiffness_at(self, phi: ArrayLike) -> np.ndarray:
        """Stiffness kappa(phi) = dpsi/dphi, Nm/rad, shape (..., n)."""
        phi = self._joints(phi, "deflection")
        if self._all_progressive:
            return self.stiffness * np.cosh(self._a * phi)
        return self.stiffness * np.where(self._linear, 1.0, np.cosh(self._a * phi))

    def stiffness_slope(self, phi: ArrayLike) -> np.ndarray:
        """kappa'(phi) = d kappa / d phi, Nm/rad^2, shape (..., n) (zero for linear springs)."""
        phi = self._joints(phi, "deflection")
        a = self._a
        return np.where(self._linear, 0.0, self.stiffness * a * np.sinh(a * phi))

    def deflection(self, tau: ArrayLike) -> np.ndarray:
        """Inverse psi^-1(tau), rad: the deflection at which the spring carries torque tau."""
        tau = self._joints(tau, "torque")
        a, k0 = self._a, self.stiffness
        if self._all_progressive:
            return np.arcsinh(a * tau / k0) / a
        return np.where(self._linear, tau / k0, np.arcsinh(a * tau / k0) / a)

    def evaluate(self, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """psi, kappa and kappa' at once for a float array phi of shape (n,) (no checks).

        The controller's hot path: one sinh and one cosh serve all three.
        """
        k0 = self.stiffness
        if self._all_linear:
            return k0 * phi, k0, self._zeros
        a = self._a
        sinh = np.sinh(a * phi)
        if self._all_progressive:
            return (k0 / a) * sinh, k0 * np.cosh(a * phi), (k0 * a) * sinh
        return (
            np.where(self._linear, k0 * phi, (k0 / a) * sinh),
            np.where(self._linear, k0, k0 * np.cosh(a * phi)),
            np.where(self._linear, 0.0, (k0 * a) * sinh),
        )

    def energy(self, phi: ArrayLike) -> np.ndarray:
        """Potential energy int_0^phi psi, J, per joint, shape (..., n)."""
        phi = self._joints(phi, "deflection")
        a, k0 = self._a, self.stiffness
        # 2 sinh^2(x/2) = cosh(x) - 1 without cancellation for small x.
        return np.where(
            self._linear, 0.5 * k0 * phi**2, 2.0 * k0 * np.sinh(0.5 * a * phi) ** 2 / a**2
        )

    def subset(self, n: int) -> JointSprings:
        """The springs of the first ``n`` joints (e.g. the 5-DoF arm)."""
        if not 1 <= n <= self.n:
            raise ValueError(f"subset size must be in 1..{self.n}, got {n}")
        return JointSprings(self.stiffness[:n], self.progression[:n])

    def __repr__(self) -> str:
        k0, a = self.stiffness.tolist(), self.progression.tolist()
        return f"JointSprings(stiffness={k0}, progression={a})"


def LinearSpring(stiffness: ArrayLike, n: int | None = None) -> JointSprings:  # noqa: N802
    """Linear springs psi(phi) = k phi, k > 0 in Nm/rad (scalar or one per joint)."""
    return JointSprings(stiffness, 0.0, n=n)


def ProgressiveSpring(k0: ArrayLike, a: ArrayLike, n: int | None = None) -> JointSprings:  # noqa: N802
    """Progressive springs psi(phi) = (k0/a) sinh(a phi), k0 > 0 Nm/rad, a > 0 1/rad."""
    if n is None:
        n = max(np.size(k0), np.size(a))
    n = as_int(n, "n", minimum=1)
    return JointSprings(k0, as_per_joint(a, n, "progression", positive=True), n=n)


def default_joint_springs(n_dof: int = 7, linear: bool = False) -> JointSprings:
    """The arm's springs from :mod:`seds_drake.core.constants` for the first ``n_dof`` joints.

    Parameters
    ----------
    n_dof : int
        Number of joints (7, or 5 for the arm with the wrist locked).
    linear : bool
        Linear springs k0 phi instead of the progressive (FSJ-like) ones.
    """
    from seds_drake.core import constants

    k0 = constants.SPRING_STIFFNESS_NM_PER_RAD
    if not 1 <= n_dof <= k0.size:
        raise ValueError(f"n_dof must be in 1..{k0.size}, got {n_dof!r}")
    if linear:
        return LinearSpring(k0[:n_dof])
    return ProgressiveSpring(k0[:n_dof], constants.SPRING_PROGRESSION_PER_RAD[:n_dof])


class MotorFriction:
    """Motor-side friction torque tau_f(theta') = d theta' + tau_c tanh(theta' / w), per joint.

    The Coulomb part is smoothed with tanh so the motor ODE stays smooth for
    the integrator.

    Parameters
    ----------
    viscous : float or array of shape (n,)
        Viscous coefficient d, Nm s/rad (>= 0).
    coulomb : float or array of shape (n,)
        Coulomb level tau_c, Nm (>= 0).
    smoothing : float
        Velocity scale w of the tanh, rad/s (> 0).
    n : int, optional
        Number of joints; scalars are broadcast to it.
    """

    def __init__(
        self,
        viscous: ArrayLike,
        coulomb: ArrayLike = 0.0,
        smoothing: float = 0.01,
        n: int | None = None,
    ):
        if n is None:
            n = max(np.size(viscous), np.size(coulomb))
        n = as_int(n, "n", minimum=1)
        self.viscous = _read_only(as_per_joint(viscous, n, "viscous friction", nonnegative=True))
        self.coulomb = _read_only(as_per_joint(coulomb, n, "Coulomb friction", nonnegative=True))
        self.smoothing = as_positive(smoothing, "friction smoothing")

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.viscous.size

    def torque(self, theta_dot: ArrayLike) -> np.ndarray:
        """Friction torque opposing the motor, Nm, for motor velocities of shape (..., n)."""
        theta_dot = np.asarray(theta_dot, dtype=float)
        return self.viscous * theta_dot + self.coulomb * np.tanh(theta_dot / self.smoothing)


def default_motor_friction(n_dof: int = 7) -> MotorFriction:
    """Motor friction defaults from :mod:`~seds_drake.core.constants` for ``n_dof`` joints."""
    from seds_drake.core import constants

    return MotorFriction(
        constants.MOTOR_VISCOUS_FRICTION_NMS_PER_RAD[:n_dof],
        constants.MOTOR_COULOMB_FRICTION_NM[:n_dof],
        constants.MOTOR_COULOMB_SMOOTHING_RAD_PER_S,
    )
