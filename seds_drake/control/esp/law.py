"""EspLaw, the ESP+ control law (2.8)-(2.9), and the motor angles that hold the links at rest."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from seds_drake.control.esp.damping import ModalDamping, as_damping, damping_arguments
from seds_drake.control.esp.model import ElasticArmModel, EspTerms
from seds_drake.core.validation import as_array, as_per_joint, as_vector
from seds_drake.kernels import esp as _kernels

__all__ = ["MODES", "EspLaw", "equilibrium_motor_position"]

#: Reference modes of the ESP controller.
MODES = ("velocity", "tracking")


class EspLaw:
    """The ESP+ control law (2.8)-(2.9) for a plant with decoupled joint springs.

    Parameters
    ----------
    model : ElasticArmModel
        Link dynamics and springs.
    motor_inertia : float or array of shape (n,)
        Diagonal of B, kg m^2 (> 0).
    damping : float, array of shape (n,) or ModalDamping
        Link-side damping D: a constant diagonal, Nm s/rad (>= 0), or D(q).
    kp, kd : float or array of shape (n,)
        Motor-side PD gains K_P (Nm/rad) and K_D (Nm s/rad), >= 0.
    mode : {"velocity", "tracking"}
        Reference mode (:mod:`seds_drake.control.esp`, "Reference modes").
    """

    def __init__(
        self,
        model: ElasticArmModel,
        motor_inertia: ArrayLike,
        damping: ArrayLike | ModalDamping,
        kp: ArrayLike,
        kd: ArrayLike,
        mode: str = "velocity",
    ):
        if not isinstance(model, ElasticArmModel):
            raise ValueError(f"model must be an ElasticArmModel, got {type(model).__name__}")
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        n = model.n
        self.model = model
        self.n = n
        self.mode = mode
        self.motor_inertia = as_per_joint(motor_inertia, n, "motor inertia B", positive=True)
        self.damping = as_damping(damping, n)
        self.kp = as_per_joint(kp, n, "K_P", nonnegative=True)
        self.kd = as_per_joint(kd, n, "K_D", nonnegative=True)
        self._zeros = np.zeros(n)  # q_d in velocity mode (the kernel ignores it)

    def _inputs(self, q, v, theta, theta_dot, q_d, references, validate: bool):
        """The checked inputs; q_d is None in velocity mode."""
        model, n = self.model, self.n
        if validate:
            q, v, theta, theta_dot = model.validate_state(q, v, theta, theta_dot)
            references = as_array(references, "joint references", (4, n))
        if self.mode == "tracking":
            if q_d is None:
                raise ValueError("tracking mode needs the joint position reference q_d")
            if validate:
                q_d = as_vector(q_d, n, "joint position reference q_d")
        else:
            q_d = None
        return q, v, theta, theta_dot, q_d, references

    def _compiled(self, q, v, theta, theta_dot, q_d, references, out: np.ndarray) -> np.ndarray:
        """The compiled law on checked inputs: every EspTerms field into ``out`` (ROWS, n)."""
        model = self.model
        status = _kernels.law(
            *model.chain_arguments,
            *model.springs.packed(),
            *damping_arguments(self.damping),
            model.step,
            self.motor_inertia,
            self.kp,
            self.kd,
            q_d is not None,
            q,
            v,
            theta,
            theta_dot,
            self._zeros if q_d is None else q_d,
            references,
            out,
        )
        if status != _kernels.OK:
            raise model.not_positive_definite_error(status, q, v, out[_kernels.Q_DDOT])
        return out

    def evaluate(
        self,
        q: ArrayLike,
        v: ArrayLike,
        theta: ArrayLike,
        theta_dot: ArrayLike,
        q_d: ArrayLike | None,
        references: ArrayLike,
        validate: bool = True,
    ) -> EspTerms:
        """All ESP terms and the motor torque u at one instant, (2.3)-(2.9).

        Parameters
        ----------
        q, v, theta, theta_dot : array of shape (n,)
            Measured link and motor state.
        q_d : array of shape (n,) or None
            Position reference (tracking mode); ignored in velocity mode.
        references : array of shape (4, n)
            q_d', q_d'', q_d''', q_d''''.
        validate : bool
            Check shapes and finiteness (a caller that has checked its
            float arrays of the right shapes, like EspController, skips it).

        Returns
        -------
        EspTerms
        """
        inputs = self._inputs(q, v, theta, theta_dot, q_d, references, validate)
        if self.model.chain_arguments is not None:
            out = self._compiled(*inputs, np.empty((_kernels.ROWS, self.n)))
            return EspTerms(*out[: len(_kernels.FIELDS)])
        return self._evaluate_plant(*inputs)

    def torque(
        self,
        q: ArrayLike,
        v: ArrayLike,
        theta: ArrayLike,
        theta_dot: ArrayLike,
        q_d: ArrayLike | None,
        references: ArrayLike,
        validate: bool = True,
    ) -> np.ndarray:
        """The motor torque u of :meth:`evaluate` alone (same arguments), Nm, shape (n,).

        The controller's hot path: on the compiled backend it skips building
        the EspTerms record.
        """
        inputs = self._inputs(q, v, theta, theta_dot, q_d, references, validate)
        if self.model.chain_arguments is not None:
            return self._compiled(*inputs, np.empty((_kernels.ROWS, self.n)))[_kernels.U]
        return self._evaluate_plant(*inputs).u

    def _evaluate_plant(self, q, v, theta, theta_dot, q_d, references) -> EspTerms:
        """:meth:`evaluate` on the plant backend, for checked inputs."""
        model, springs, n = self.model, self.model.springs, self.n
        q_tilde = np.zeros(n) if q_d is None else q - q_d
        spring = springs.evaluate(theta - q)
        q_ddot, q_dddot, n0, n_dot, n_ddot, psi = model.plant_backend.terms(
            q, v, theta, theta_dot, references, self.damping, spring
        )
        qd1, qd2 = references[0], references[1]
        _, kappa1, slope1 = spring
        kappa1_dot = slope1 * (theta_dot - v)
        psi2 = psi - n0  # psi(eta - q~), (2.3)
        phi2 = springs.deflection(psi2)  # eta - q~
        eta = q_tilde + phi2
        _, kappa2, slope2 = springs.evaluate(phi2)
        qt_dot = v - qd1
        qt_ddot = q_ddot - qd2
        A = kappa2 / kappa1
        r = n_dot - kappa2 * qt_dot
        a = v + r / kappa1
        eta_dot = (theta_dot - a) / A
        kappa2_dot = slope2 * (eta_dot - qt_dot)
        A_dot = (kappa2_dot * kappa1 - kappa2 * kappa1_dot) / kappa1**2
        r_dot = n_ddot - kappa2_dot * qt_dot - kappa2 * qt_ddot
        a_dot = q_ddot + r_dot / kappa1 - r * kappa1_dot / kappa1**2
        u = self.motor_inertia * a_dot + psi - (psi2 + self.kd * eta_dot + self.kp * eta) / A
        return EspTerms(
            q_ddot=q_ddot,
            q_dddot=q_dddot,
            n=n0,
            n_dot=n_dot,
            n_ddot=n_ddot,
            q_tilde=q_tilde,
            q_tilde_dot=qt_dot,
            q_tilde_ddot=qt_ddot,
            eta=eta,
            eta_dot=eta_dot,
            A=A,
            A_dot=A_dot,
            a=a,
            a_dot=a_dot,
            spring_torque=psi,
            u=u,
        )


def equilibrium_motor_position(model: ElasticArmModel, q: ArrayLike) -> np.ndarray:
    """Motor angles holding the links at rest at q under gravity: theta = q + psi^-1(g(q)).

    Parameters
    ----------
    model : ElasticArmModel
    q : array of shape (n,)
        Link position, rad.

    Returns
    -------
    ndarray of shape (n,)
    """
    q = as_vector(q, model.n, "link position q")
    return q + model.springs.deflection(model.gravity(q))
