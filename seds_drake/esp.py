"""ESP control of elastic joints: the math of thesis 2.2, (2.1)-(2.10), on a MultibodyPlant.

Model (2.1), decoupled springs psi (see :mod:`seds_drake.springs`):

    M(q) q'' + C(q,q') q' + g(q) = psi(theta - q) + tau_ext
    B theta'' + psi(theta - q)   = u

ESP (Keppler et al. 2018, restated in design/ESP.md) introduces
q~ = q - q_d and eta by psi(theta - q) = psi(eta - q~) + n (2.3) with

    n = g(q) - D q~' + M(q) q_d'' + C(q,q') q_d'                              (2.4)

and applies

    u = B a' + psi(theta - q) - A^-T psi(eta - q~) - A^-T (K_D eta' + K_P eta)   (2.8)-(2.9)

    A = kappa(theta - q)^-1 kappa(eta - q~)
    a = q' + kappa(theta - q)^-1 (n' - kappa(eta - q~) q~')

(theta' = A eta' + a, theta'' = A eta'' + A' eta' + a', (2.5)), so that the
closed loop is (2.10).  Springs are decoupled, so A, a, kappa are diagonal.

How the time derivatives are computed
-------------------------------------
The link acceleration and jerk come from the model with tau_ext = 0:
q'' = M^-1 (psi - C q' - g) and q''' = M^-1 (psi' - d/dt[M q'' + C q' + g]|_{q'' frozen}),
psi' = kappa(theta - q)(theta' - q').  The time derivatives of the
configuration-dependent terms (M', C', g' and their second derivatives) are
taken by symmetric differences *along the Taylor-propagated motion*: the
state and the references are advanced by +-h with their known derivatives,
q(+-h) = q +- h q' + h^2/2 q'', q'(+-h) = q' +- h q'',
q_d'(+-h) = q_d' +- h q_d'' + h^2/2 q_d''' +- h^3/6 q_d'''', and so on, and

    n' = (n(+h) - n(-h)) / 2h,    n'' = (n(+h) - 2 n + n(-h)) / h^2 + dn/dq' q'''.

Each omitted Taylor term is odd where it would spoil the second difference
and even where it would spoil the first, so both are O(h^2) accurate, except
the even term h^2/2 q''' of q'(+-h): it is left out because q''' is computed
from these same states, and its exact effect on n'', dn/dq' q''' =
-D q''' + C(q, q''') q_d', is added back.  The errors are O(h^2): on random
states of the 7-DoF arm, against an exact forward-mode AutoDiff n' and a
finite difference of it, the default h = 1e-5 s gives relative errors of
~1e-8 (n') and ~4e-7 (n''); h = 1e-4 s gives 7e-7 and 4e-5.  One call costs
one mass matrix, three gravity and eleven inverse-dynamics evaluations of the
double plant, several times cheaper than AutoDiff in pydrake.

C(q,v) w comes from Drake's inverse dynamics ID(v, vdot) = M vdot + C(q,v) v
by polarization: M w' + C(q,v) w = [ID(v + w, 2 w') - ID(v - w, -2 w')] / 4,
exact because the Christoffel-consistent C(q,v) w is symmetric in v and w.

Link damping D
--------------
D is either a constant diagonal (ESP.md) or configuration dependent,
:class:`ModalDamping`: D(q) = 2 zeta (M(q) # K), the matrix geometric mean of
the link inertia and the spring stiffness K (at zero deflection), the matrix
analogue of 2 zeta sqrt(m k).  It gives every link mode of the spring-mass
system M q'' + K q = 0 the damping ratio zeta in every configuration: the
eigenvalues of D M^-1 are 2 zeta omega_i, with omega_i^2 the eigenvalues of
M^-1 K.  A constant diagonal D sized at one posture does not.  Where M has a
small eigenvalue in a direction that mixes joints (the shoulder near
q_2 = 90 deg, with joints 1 and 3 nearly aligned), D M^-1 grows to thousands
of 1/s.  ESP feeds that rate back through the motor velocity (n'' holds
-D q''', and q''' holds M^-1 kappa theta'), and a controller sampled at 1 kHz
cannot follow it: the motor torque flips sign every period and grows.  With
the modal D, D(q) is evaluated at every stencil state, so its time
derivatives enter n' and n'' like those of M, C and g.

Reference modes
---------------
``"tracking"``: q~ = q - q_d with an integrated reference q_d(t).
``"velocity"`` (the thesis's experiments, 5.2): the generator gives no
position, so q_d := q at every instant; then q~ = 0 (no proportional position
error), while q~' = q' - q_d' and q~'' = q'' - q_d'' keep the velocity and
acceleration errors.  n does not depend on q_d at all, so both modes share
n, n', n''; they differ only in eta = q~ + psi^-1(psi(theta - q) - n).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import MultibodyForces
from scipy.linalg import lapack

from seds_drake.springs import JointSprings

#: Reference modes of the ESP controller.
MODES = ("velocity", "tracking")

#: Default finite-difference step along the motion, seconds.
DEFAULT_STEP_S = 1e-5


def _finite(array: np.ndarray) -> bool:
    # A sum is non-finite iff an entry is (or the values are absurdly large): cheap.
    return math.isfinite(array.sum())


def _vector(value: ArrayLike, n: int, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {array.shape}")
    if not _finite(array):
        raise ValueError(f"{name} must be finite, got {array}")
    return array


def _positive_diagonal(value: ArrayLike, n: int, name: str, allow_zero: bool = False) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.ndim == 0:
        array = np.full(n, float(array))
    if array.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have shape ({n},), got {array.shape}")
    bad = (array < 0.0) if allow_zero else (array <= 0.0)
    if not np.all(np.isfinite(array)) or np.any(bad):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be finite and {bound}, got {array}")
    return array.copy()


def _references(references: ArrayLike, n: int) -> np.ndarray:
    references = np.asarray(references, dtype=float)
    if references.shape != (4, n):
        raise ValueError(f"references must have shape (4, {n}), got {references.shape}")
    if not _finite(references):
        raise ValueError("joint references must be finite")
    return references


class ModalDamping:
    """Link damping D(q) = 2 zeta (M(q) # K) that gives each link mode the damping ratio zeta.

    ``M # K = M^1/2 (M^-1/2 K M^-1/2)^1/2 M^1/2`` is the matrix geometric mean,
    the unique symmetric positive definite X with X M^-1 X = K; so
    D M^-1 D = 4 zeta^2 K, and for a diagonal M, D = 2 zeta sqrt(M K)
    elementwise (module docstring).

    Parameters
    ----------
    ratio : float
        Damping ratio zeta of every link mode (> 0).
    stiffness : array of shape (n,)
        Joint spring stiffness K (diagonal) the modes are measured against,
        Nm/rad (> 0); :meth:`for_springs` takes the springs' stiffness at
        zero deflection.
    """

    def __init__(self, ratio: float, stiffness: ArrayLike):
        ratio = float(ratio)
        if not (math.isfinite(ratio) and ratio > 0.0):
            raise ValueError(f"damping ratio must be finite and > 0, got {ratio!r}")
        stiffness = np.asarray(stiffness, dtype=float)
        if stiffness.ndim != 1 or stiffness.size == 0:
            raise ValueError(f"stiffness must be a non-empty 1-D array, got {stiffness.shape}")
        self.ratio = ratio
        self.stiffness = _positive_diagonal(stiffness, stiffness.size, "stiffness K")
        self.n = stiffness.size
        self._sqrt_k = np.sqrt(self.stiffness)

    @classmethod
    def for_springs(cls, springs: JointSprings, ratio: float) -> ModalDamping:
        """Modal damping against the springs' stiffness at zero deflection."""
        return cls(ratio, springs.stiffness_at(np.zeros(springs.n)))

    def matrix_from_cholesky(self, upper: np.ndarray) -> np.ndarray:
        """D from the upper Cholesky factor U of the mass matrix (M = U^T U), shape (n, n)."""
        # With L = U^T: M # K = L (L^-1 K L^-T)^1/2 L^T for any factor L of M.
        factor = self._sqrt_k[:, None] * lapack.dtrtri(upper)[0]  # K^1/2 U^-1
        values, vectors = np.linalg.eigh(factor.T @ factor)  # U^-T K U^-1
        root = (vectors * np.sqrt(np.maximum(values, 0.0))) @ vectors.T
        return (2.0 * self.ratio) * (upper.T @ root @ upper)

    def matrix(self, mass_matrix: ArrayLike) -> np.ndarray:
        """D for a mass matrix M (symmetric positive definite, shape (n, n)), Nm s/rad."""
        mass_matrix = np.asarray(mass_matrix, dtype=float)
        if mass_matrix.shape != (self.n, self.n):
            raise ValueError(
                f"mass matrix must have shape ({self.n}, {self.n}), got {mass_matrix.shape}"
            )
        upper, info = lapack.dpotrf(mass_matrix)
        if info != 0 or not _finite(upper):
            raise ValueError("mass matrix must be finite, symmetric and positive definite")
        return self.matrix_from_cholesky(np.triu(upper))

    def __repr__(self) -> str:
        return f"ModalDamping(ratio={self.ratio}, stiffness={self.stiffness.tolist()})"


def _damping(value, n: int):
    """A constant diagonal D as an array of shape (n,) (>= 0), or a ModalDamping for n joints."""
    if isinstance(value, ModalDamping):
        if value.n != n:
            raise ValueError(f"ModalDamping is for {value.n} joints, the arm has {n}")
        return value
    return _positive_diagonal(value, n, "link damping D", allow_zero=True)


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
        a private context of it is used for all evaluations.
    springs : JointSprings
        One spring per joint (``springs.n == plant.num_velocities()``).
    step : float
        Finite-difference step along the motion, seconds (> 0).
    """

    def __init__(self, plant: MultibodyPlant, springs: JointSprings, step: float = DEFAULT_STEP_S):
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
        self.plant = plant
        self.springs = springs
        self.n = n
        self.step = float(step)
        self._context = plant.CreateDefaultContext()
        self._x = np.zeros(2 * n)
        self._no_forces = MultibodyForces(plant)
        self._zeros = np.zeros(n)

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
        """M(q) w_dot + C(q, v) w at the q set last, by polarization (module docstring)."""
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

    # -- public math ----------------------------------------------------------------------

    def validate_state(self, q, v, theta, theta_dot) -> tuple[np.ndarray, ...]:
        """Check shapes (n,) and finiteness of link and motor state; returns float arrays."""
        n = self.n
        return (
            _vector(q, n, "link position q"),
            _vector(v, n, "link velocity q'"),
            _vector(theta, n, "motor position theta"),
            _vector(theta_dot, n, "motor velocity theta'"),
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
        phi = theta - q
        q_ddot, chol, _ = self._center(q, v, self.springs.torque(phi))
        plus = self._side(q, v, q_ddot, 1.0)[0]
        minus = self._side(q, v, q_ddot, -1.0)[0]
        psi_dot = self.springs.stiffness_at(phi) * (theta_dot - v)
        q_dddot = lapack.dpotrs(chol, psi_dot - (plus - minus) / (2.0 * self.step))[0]
        return q_ddot, q_dddot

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
        return self._terms(
            q, v, theta, theta_dot, references, damping, self.springs.evaluate(theta - q)
        )

    def _terms(self, q, v, theta, theta_dot, references, damping, spring):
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

    def n_and_derivatives(
        self,
        q: ArrayLike,
        v: ArrayLike,
        theta: ArrayLike,
        theta_dot: ArrayLike,
        references: ArrayLike,
        damping: ArrayLike,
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
        references = _references(references, self.n)
        damping = _damping(damping, self.n)
        return self.terms(q, v, theta, theta_dot, references, damping)[2:5]

    def gravity(self, q: ArrayLike) -> np.ndarray:
        """g(q), Nm: the generalized gravity torque the springs must carry at rest (shape (n,))."""
        q = _vector(q, self.n, "link position q")
        self._set(q, self._zeros)
        return self._gravity()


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
        Reference mode (module docstring).
    """

    def __init__(
        self,
        model: ElasticArmModel,
        motor_inertia: ArrayLike,
        damping: ArrayLike,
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
        self.motor_inertia = _positive_diagonal(motor_inertia, n, "motor inertia B")
        self.damping = _damping(damping, n)
        self.kp = _positive_diagonal(kp, n, "K_P", allow_zero=True)
        self.kd = _positive_diagonal(kd, n, "K_D", allow_zero=True)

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
        model, springs, n = self.model, self.model.springs, self.n
        if validate:
            q, v, theta, theta_dot = model.validate_state(q, v, theta, theta_dot)
            references = _references(references, n)
        if self.mode == "tracking":
            if q_d is None:
                raise ValueError("tracking mode needs the joint position reference q_d")
            q_tilde = q - (_vector(q_d, n, "joint position reference q_d") if validate else q_d)
        else:
            q_tilde = np.zeros(n)
        spring = springs.evaluate(theta - q)
        q_ddot, q_dddot, n0, n_dot, n_ddot, psi = model._terms(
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
    q = _vector(q, model.n, "link position q")
    return q + model.springs.deflection(model.gravity(q))
