"""ElasticArmModel: rigid links plus joint springs, and EspTerms, the record of one ESP evaluation.

:class:`ElasticArmModel` checks its inputs, picks the backend and calls it:
the compiled kernels of :mod:`seds_drake.kernels.esp` on the plant's
:class:`~seds_drake.arm.dynamics.ChainDynamics`, or
:class:`~seds_drake.control.esp.plant_backend.PlantBackend` (:mod:`seds_drake.control.esp`,
"Backends").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from pydrake.multibody.plant import MultibodyPlant

from seds_drake.arm.dynamics import ChainDynamics, gravity_kernel
from seds_drake.arm.springs import JointSprings
from seds_drake.control.esp.damping import ModalDamping, as_damping, damping_arguments
from seds_drake.control.esp.plant_backend import PlantBackend
from seds_drake.core.validation import as_array, as_vector
from seds_drake.kernels import esp as _kernels

__all__ = ["BACKENDS", "DEFAULT_STEP_S", "ElasticArmModel", "EspTerms"]

#: Default finite-difference step along the motion, seconds.
DEFAULT_STEP_S = 1e-5

#: Backends of ElasticArmModel: "auto" picks "compiled" where it applies, else "plant".
BACKENDS = ("auto", "compiled", "plant")


@dataclass(frozen=True)
class EspTerms:
    """Everything one ESP evaluation computes; each attribute is an array of shape (n,).

    Attributes
    ----------
    q_ddot, q_dddot : link acceleration q'' and jerk q''' from the model (tau_ext = 0).
    n, n_dot, n_ddot : n (2.4) and its first two time derivatives.
    q_tilde, q_tilde_dot, q_tilde_ddot : tracking errors q~, q~', q~''.
    eta, eta_dot : the transformed motor coordinate and its velocity.
    A, A_dot : diagonal of A and of its time derivative.
    a, a_dot : a and its time derivative (theta' = A eta' + a, (2.5)).
    spring_torque : psi(theta - q).
    u : motor torque (2.8)-(2.9).
    """

    q_ddot: np.ndarray
    q_dddot: np.ndarray
    n: np.ndarray
    n_dot: np.ndarray
    n_ddot: np.ndarray
    q_tilde: np.ndarray
    q_tilde_dot: np.ndarray
    q_tilde_ddot: np.ndarray
    eta: np.ndarray
    eta_dot: np.ndarray
    A: np.ndarray
    A_dot: np.ndarray
    a: np.ndarray
    a_dot: np.ndarray
    spring_torque: np.ndarray
    u: np.ndarray


class ElasticArmModel:
    """Rigid links of a MultibodyPlant plus decoupled joint springs: q'', q''', n and derivatives.

    Parameters
    ----------
    plant : MultibodyPlant
        A finalized plant with n positions = n velocities (revolute joints);
        a private context of it is used for the plant backend.
    springs : JointSprings
        One spring per joint (``springs.n == plant.num_velocities()``).
    step : float
        Finite-difference step along the motion, seconds (> 0).
    backend : {"auto", "compiled", "plant"}
        ``"compiled"``: one compiled kernel per evaluation on the plant's
        :class:`~seds_drake.arm.dynamics.ChainDynamics` (the plant a serial
        chain of revolute joints, else ValueError);
        ``"plant"``: pydrake calls on the plant; ``"auto"`` (default): the
        compiled backend where it applies, else the plant's
        (:mod:`seds_drake.control.esp`, "Backends").

    Attributes
    ----------
    backend : str
        The backend in use, ``"compiled"`` or ``"plant"``.
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        springs: JointSprings,
        step: float = DEFAULT_STEP_S,
        backend: str = "auto",
    ):
        if not plant.is_finalized():
            raise ValueError("plant must be finalized")
        n = plant.num_velocities()
        if plant.num_positions() != n:
            raise ValueError(
                f"plant must have as many positions as velocities, got {plant.num_positions()}, {n}"
            )
        if not isinstance(springs, JointSprings):
            raise ValueError(f"springs must be a JointSprings, got {type(springs).__name__}")
        if springs.n != n:
            raise ValueError(f"springs has {springs.n} joints, the plant {n}")
        if not (np.isfinite(step) and step > 0.0):
            raise ValueError(f"finite-difference step must be > 0, got {step!r}")
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        self.plant = plant
        self.springs = springs
        self.n = n
        self.step = float(step)
        self._zeros = np.zeros(n)
        chain = None
        if backend != "plant":
            try:
                chain = ChainDynamics(plant)
            except ValueError as error:
                if backend == "compiled":
                    raise ValueError(
                        f"the compiled backend does not apply to this plant: {error}"
                    ) from None
        self.backend = "plant" if chain is None else "compiled"
        # The compiled backend's first kernel arguments, or the plant backend (one is None).
        self._packed = None if chain is None else chain.packed()
        self._plant_backend = PlantBackend(plant, springs, self.step) if chain is None else None

    @property
    def chain_arguments(self) -> tuple | None:
        """The compiled backend's first kernel arguments (``ChainDynamics.packed()``), or None
        on the plant backend.  The ESP law hands them to its compiled call."""
        return self._packed

    @property
    def plant_backend(self) -> PlantBackend | None:
        """The plant backend (None on the compiled backend)."""
        return self._plant_backend

    def not_positive_definite_error(self, status: int, q, v, q_ddot) -> ValueError:
        """The plant backend's error for a kernel status (the state where M was not SPD)."""
        at = q
        if status != _kernels.NOT_PD_CENTER:
            s, h = (1.0 if status == _kernels.NOT_PD_PLUS else -1.0), self.step
            at = q + s * h * v + 0.5 * h * h * q_ddot
        return ValueError(f"mass matrix is not positive definite at q = {at}")

    def validate_state(self, q, v, theta, theta_dot) -> tuple[np.ndarray, ...]:
        """Check shapes (n,) and finiteness of link and motor state; returns float arrays."""
        n = self.n
        return (
            as_vector(q, n, "link position q"),
            as_vector(v, n, "link velocity q'"),
            as_vector(theta, n, "motor position theta"),
            as_vector(theta_dot, n, "motor velocity theta'"),
        )

    def link_acceleration_and_jerk(
        self, q: ArrayLike, v: ArrayLike, theta: ArrayLike, theta_dot: ArrayLike
    ) -> tuple[np.ndarray, np.ndarray]:
        """q'' of (2.1a) with tau_ext = 0, and its time derivative q''' from the model.

        q''' = M^-1 (psi' - d/dt[M q'' + C q' + g]|_{q'' frozen}),
        psi' = kappa(theta - q)(theta' - q').

        Parameters
        ----------
        q, v, theta, theta_dot : array of shape (n,)
            Link and motor state.

        Returns
        -------
        q_ddot, q_dddot : ndarray of shape (n,)
        """
        q, v, theta, theta_dot = self.validate_state(q, v, theta, theta_dot)
        if self._packed is None:
            return self._plant_backend.link_acceleration_and_jerk(q, v, theta, theta_dot)
        out = np.empty((2, self.n))
        status = _kernels.acceleration_and_jerk(
            *self._packed, *self.springs.packed(), self.step, q, v, theta, theta_dot, out
        )
        if status != _kernels.OK:
            raise self.not_positive_definite_error(status, q, v, out[0])
        return out[0], out[1]

    def terms(self, q, v, theta, theta_dot, references, damping):
        """q'', q''', n (2.4), n', n'' and psi in one pass, for already validated inputs.

        Parameters
        ----------
        q, v, theta, theta_dot : ndarray of shape (n,)
            Link and motor state.
        references : ndarray of shape (4, n)
            q_d', q_d'', q_d''', q_d'''' (n does not depend on q_d itself).
        damping : ndarray of shape (n,) or ModalDamping
            Diagonal of a constant link-side damping D, Nm s/rad, or D(q).

        Returns
        -------
        q_ddot, q_dddot, n, n_dot, n_ddot, psi : ndarray of shape (n,)
            psi is the spring torque psi(theta - q).
        """
        if self._packed is None:
            return self._plant_backend.terms(
                q, v, theta, theta_dot, references, damping, self.springs.evaluate(theta - q)
            )
        out = np.empty((_kernels.ROWS, self.n))
        status = _kernels.terms(
            *self._packed,
            *self.springs.packed(),
            *damping_arguments(damping),
            self.step,
            q,
            v,
            theta,
            theta_dot,
            references,
            out,
        )
        if status != _kernels.OK:
            raise self.not_positive_definite_error(status, q, v, out[_kernels.Q_DDOT])
        k = _kernels
        return tuple(out[[k.Q_DDOT, k.Q_DDDOT, k.N, k.N_DOT, k.N_DDOT, k.PSI]])

    def n_and_derivatives(
        self,
        q: ArrayLike,
        v: ArrayLike,
        theta: ArrayLike,
        theta_dot: ArrayLike,
        references: ArrayLike,
        damping: ArrayLike | ModalDamping,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """n (2.4), n' and n'' along the model's motion from the state (q, q', theta, theta').

        Parameters
        ----------
        q, v, theta, theta_dot : array of shape (n,)
            Link and motor state.
        references : array of shape (4, n)
            q_d', q_d'', q_d''', q_d''''.
        damping : float, array of shape (n,) or ModalDamping
            Diagonal of a constant D, Nm s/rad (>= 0), or D(q).

        Returns
        -------
        n, n_dot, n_ddot : ndarray of shape (n,)
        """
        q, v, theta, theta_dot = self.validate_state(q, v, theta, theta_dot)
        references = as_array(references, "joint references", (4, self.n))
        damping = as_damping(damping, self.n)
        return self.terms(q, v, theta, theta_dot, references, damping)[2:5]

    def gravity(self, q: ArrayLike) -> np.ndarray:
        """g(q), Nm: the generalized gravity torque the springs must carry at rest (shape (n,))."""
        q = as_vector(q, self.n, "link position q")
        if self._packed is None:
            return self._plant_backend.gravity(q)
        params, dof, gravity = self._packed
        return gravity_kernel(params, dof, gravity, q)
