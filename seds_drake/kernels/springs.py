"""Joint springs and motors as compiled loops: psi, kappa, kappa', psi^-1 and the motor ODE.

The scalar kernels take one joint's ``(k0, a, linear, x)``
(:meth:`seds_drake.arm.springs.JointSprings.packed`) and have the formulas of
:meth:`~seds_drake.arm.springs.JointSprings.torque`,
:meth:`~seds_drake.arm.springs.JointSprings.evaluate` and
:meth:`~seds_drake.arm.springs.JointSprings.deflection` (they agree to
round-off: numpy's and the C library's sinh may differ in the last bit).
:func:`joint_spring_torques` and :func:`motor_derivatives` are the two
calls of :class:`~seds_drake.systems.elastic_joints.PythonElasticDrive` (2.1b),
with the formulas of ``JointSprings.torque`` and
:meth:`~seds_drake.arm.springs.MotorFriction.torque`.
"""

from __future__ import annotations

import math
from math import asinh, cosh, sinh

from seds_drake.kernels import jit

__all__ = [
    "joint_spring_torques",
    "motor_derivatives",
    "spring_deflection",
    "spring_terms",
    "spring_torque",
]


@jit
def spring_torque(k0: float, a: float, linear: bool, phi: float) -> float:
    """psi(phi) of one joint, Nm, as :meth:`JointSprings.torque`."""
    if linear:
        return k0 * phi
    return k0 * sinh(a * phi) / a


@jit
def spring_terms(k0: float, a: float, linear: bool, phi: float):
    """psi(phi) (Nm), kappa(phi) (Nm/rad) and kappa'(phi) (Nm/rad^2) of one joint.

    The formulas of :meth:`JointSprings.evaluate`.
    """
    if linear:
        return k0 * phi, k0, 0.0
    s = sinh(a * phi)
    return (k0 / a) * s, k0 * cosh(a * phi), (k0 * a) * s


@jit
def spring_deflection(k0: float, a: float, linear: bool, tau: float) -> float:
    """psi^-1(tau) of one joint, rad, as :meth:`JointSprings.deflection`."""
    if linear:
        return tau / k0
    return asinh(a * tau / k0) / a


@jit
def joint_spring_torques(k0, a, linear, state, link, out):
    """psi(theta - q) into ``out`` (n,); False (and ``out`` untouched) if ``link`` is not finite.

    ``state`` is the motors' state (theta, theta'), ``link`` the link
    state (q, q'), both (2n,); ``k0, a, linear`` from :meth:`JointSprings.packed`.
    """
    for i in range(link.shape[0]):
        if not math.isfinite(link[i]):
            return False
    for i in range(out.shape[0]):
        out[i] = spring_torque(k0[i], a[i], linear[i], state[i] - link[i])
    return True


@jit
def motor_derivatives(state, u, psi, inertia, friction, viscous, coulomb, smoothing, out):
    """(theta', theta'') into ``out`` (2n,): theta'' = (u - psi - tau_f(theta')) / B.

    tau_f = viscous theta' + coulomb tanh(theta' / smoothing) if ``friction``.
    """
    n = u.shape[0]
    for i in range(n):
        theta_dot = state[n + i]
        torque = u[i] - psi[i]
        if friction:
            torque = torque - (
                viscous[i] * theta_dot + coulomb[i] * math.tanh(theta_dot / smoothing)
            )
        out[i] = theta_dot
        out[n + i] = torque / inertia[i]
