"""The ``"plant"`` backend of ElasticArmModel: q'', q''', n, n', n'' by pydrake calls on a plant.

The formulas of :mod:`seds_drake.control.esp` evaluated on a private context of any
plant with as many positions as velocities: the mass matrix, the gravity
term and the inverse dynamics from pydrake, scipy's LAPACK Cholesky, and
C(q, v) w by polarization of the inverse dynamics.  It is the reference of
the ``"compiled"`` backend (:mod:`seds_drake.kernels.esp`).
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import MultibodyForces
from scipy.linalg import lapack

from seds_drake.arm.springs import JointSprings
from seds_drake.control.esp.damping import ModalDamping

__all__ = ["PlantBackend"]


class PlantBackend:
    """pydrake evaluations of the ESP model terms for validated inputs.

    Parameters
    ----------
    plant : MultibodyPlant
        A finalized plant with n positions = n velocities.
    springs : JointSprings
        One spring per joint.
    step : float
        Finite-difference step h along the motion, seconds.
    """

    def __init__(self, plant: MultibodyPlant, springs: JointSprings, step: float):
        self.plant = plant
        self.springs = springs
        self.n = plant.num_velocities()
        self.step = step
        self._context = plant.CreateDefaultContext()
        self._x = np.zeros(2 * self.n)
        self._no_forces = MultibodyForces(plant)
        self._zeros = np.zeros(self.n)

    # -- plant evaluations ----------------------------------------------------------------

    def _set(self, q: np.ndarray, v: np.ndarray) -> None:
        x = self._x
        x[: self.n] = q
        x[self.n :] = v
        self.plant.SetPositionsAndVelocities(self._context, x)

    def _gravity(self) -> np.ndarray:
        return -self.plant.CalcGravityGeneralizedForces(self._context)

    def _inverse_dynamics(self, v: np.ndarray, vdot: np.ndarray) -> np.ndarray:
        """M(q) vdot + C(q, v) v (no gravity) at the q set last."""
        self.plant.SetVelocities(self._context, v)
        return self.plant.CalcInverseDynamics(self._context, vdot, self._no_forces)

    def _coriolis_product(self, v: np.ndarray, w: np.ndarray, w_dot: np.ndarray) -> np.ndarray:
        """M(q) w_dot + C(q, v) w at the q set last, by polarization."""
        plus = self._inverse_dynamics(v + w, 2.0 * w_dot)
        minus = self._inverse_dynamics(v - w, -2.0 * w_dot)
        return 0.25 * (plus - minus)

    def _center(self, q, v, psi):
        """q'' at (q, v), the Cholesky factor of M(q) and g(q)."""
        self._set(q, v)
        g = self._gravity()
        m = self.plant.CalcMassMatrix(self._context)
        c = self.plant.CalcBiasTerm(self._context)
        chol = self._cholesky(m)
        q_ddot = lapack.dpotrs(chol, psi - c - g)[0]
        return q_ddot, chol, g

    def _side(self, q, v, q_ddot, s, qd1_s=None, qd2_s=None, damping=None):
        """At the stencil state S(s h): M q'' + C q' + g (q'' frozen) and n (2.4) there."""
        h = self.step
        v_s = v + s * h * q_ddot
        self._set(q + s * h * v + 0.5 * h * h * q_ddot, v_s)
        g = self._gravity()
        dynamics = self.plant.CalcInverseDynamics(self._context, q_ddot, self._no_forces) + g
        if qd1_s is None:
            return dynamics, None
        error = v_s - qd1_s
        if isinstance(damping, ModalDamping):
            upper = self._cholesky(self.plant.CalcMassMatrix(self._context))
            error = damping.matrix_from_cholesky(upper) @ error
        else:
            error = damping * error
        return dynamics, g - error + self._coriolis_product(v_s, qd1_s, qd2_s)

    def _cholesky(self, m: np.ndarray) -> np.ndarray:
        upper, info = lapack.dpotrf(m)
        if info != 0:
            raise ValueError(f"mass matrix is not positive definite at q = {self._x[: self.n]}")
        return upper

    # -- the model's terms ----------------------------------------------------------------

    def link_acceleration_and_jerk(self, q, v, theta, theta_dot) -> tuple[np.ndarray, np.ndarray]:
        """q'' and q''' of :meth:`ElasticArmModel.link_acceleration_and_jerk`."""
        phi = theta - q
        q_ddot, chol, _ = self._center(q, v, self.springs.torque(phi))
        plus = self._side(q, v, q_ddot, 1.0)[0]
        minus = self._side(q, v, q_ddot, -1.0)[0]
        psi_dot = self.springs.stiffness_at(phi) * (theta_dot - v)
        q_dddot = lapack.dpotrs(chol, psi_dot - (plus - minus) / (2.0 * self.step))[0]
        return q_ddot, q_dddot

    def terms(self, q, v, theta, theta_dot, references, damping, spring):
        """q'', q''', n, n', n'' and psi of :meth:`ElasticArmModel.terms`.

        ``spring`` is ``springs.evaluate(theta - q)``: psi, kappa, kappa'.
        """
        h = self.step
        qd1, qd2, qd3, qd4 = references
        psi, kappa, _ = spring
        q_ddot, chol, g = self._center(q, v, psi)
        if isinstance(damping, ModalDamping):
            damp = damping.matrix_from_cholesky(chol).__matmul__
        else:
            damp = damping.__mul__
        n0 = g - damp(v - qd1) + self._coriolis_product(v, qd1, qd2)
        # Reference derivatives at t +- h by Taylor expansion up to the snap.
        odd1, even1 = h * qd2 + h**3 / 6.0 * qd4, qd1 + 0.5 * h * h * qd3
        odd2, even2 = h * qd3, qd2 + 0.5 * h * h * qd4
        dyn, n_s = [], []
        for s in (1.0, -1.0):
            dynamics, n_side = self._side(
                q, v, q_ddot, s, even1 + s * odd1, even2 + s * odd2, damping
            )
            dyn.append(dynamics)
            n_s.append(n_side)
        psi_dot = kappa * (theta_dot - v)
        q_dddot = lapack.dpotrs(chol, psi_dot - (dyn[0] - dyn[1]) / (2.0 * h))[0]
        n_dot = (n_s[0] - n_s[1]) / (2.0 * h)
        # The stencil's q'(+-h) omits h^2/2 q'''; add its exact effect dn/dq' q'''.
        self._set(q, v)
        correction = -damp(q_dddot) + self._coriolis_product(q_dddot, qd1, self._zeros)
        n_ddot = (n_s[0] - 2.0 * n0 + n_s[1]) / (h * h) + correction
        return q_ddot, q_dddot, n0, n_dot, n_ddot, psi

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """g(q), Nm, shape (n,)."""
        self._set(q, self._zeros)
        return self._gravity()
