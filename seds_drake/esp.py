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

Backends
--------
:class:`ElasticArmModel` computes all of the above in one of two ways
(``backend``; :attr:`ElasticArmModel.backend` says which is in use):

- ``"plant"``: pydrake calls on a private context of the plant, for any
  plant with as many positions as velocities.  One :meth:`ElasticArmModel.terms`
  call makes the 15 evaluations above (17 with the modal D's two more mass
  matrices) plus ~100 small numpy operations, scipy's LAPACK Cholesky and,
  for the modal D, numpy's eigh: one :meth:`EspLaw.evaluate` costs
  ~200 us with a constant D and ~280 us with the modal D on the 7-DoF arm.
- ``"compiled"``: the same formulas, the same step h and the same sequence
  of operations in one numba kernel per call (``_terms_py``, ``_law_py``,
  ``_acceleration_and_jerk_py`` of this module, compiled), on the
  rigid-body kernels of :mod:`seds_drake.dynamics`
  (:class:`~seds_drake.dynamics.ChainDynamics`, which reads the plant's
  default parameters once), for a serial chain of revolute joints.  The
  Cholesky factor, triangular solves and products are written out; the
  eigen-decomposition behind the modal D is cyclic Jacobi, which gives the
  small eigenvalues (whose square roots D needs) to high relative accuracy,
  started at the stencil states from the centre's eigenvectors (two or
  three sweeps).  It agrees with the plant backend to round-off: ~1e-14 of
  each quantity's scale for q'', n, psi, eta and A, ~1e-11 for q''', n',
  a, eta' and A'; n'' divides a second difference by h^2 = 1e-10, which
  turns round-off in n into ~1e-9 (constant D) to ~1e-6 (modal D, whose
  factors carry the condition number of M) of its scale in either
  backend, and a' and u inherit that through B a' (~1e-7).  Against the
  exact AutoDiff n' it is as accurate as the plant backend (its modal D
  more so).  Cost on the 7-DoF arm: ~31 us per :meth:`EspLaw.torque`
  without input checks (the controller's call) with the modal D (~22 us
  with 5 DoF, ~17 us with a constant D), ~45 us for :meth:`EspLaw.evaluate`
  with its input checks and the EspTerms record, ~14 us for
  :meth:`ElasticArmModel.link_acceleration_and_jerk` (~60 us on the plant
  backend).  The kernels are compiled once per machine (~15 s, numba's
  on-disk cache, which :func:`cache_keyed_on` also keys on the sources of
  :mod:`seds_drake.dynamics` and :mod:`seds_drake.springs`, whose compiled
  code they hold) and loaded in ~0.2 s by the first call in a process.
- ``"auto"`` (the default): ``"compiled"`` where it applies (numba
  installed and the plant a serial chain of revolute joints), else
  ``"plant"``.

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

import hashlib
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import MultibodyForces
from scipy.linalg import lapack

from seds_drake import dynamics as _dynamics
from seds_drake import springs as _springs
from seds_drake.dynamics import (
    ChainDynamics,
    gravity_kernel,
    rotated_inverse_dynamics_kernel,
    rotated_mass_matrix_kernel,
    rotations_kernel,
)
from seds_drake.springs import (
    JointSprings,
    spring_deflection_kernel,
    spring_terms_kernel,
    spring_torque_kernel,
)

try:  # pragma: no cover - exercised whenever numba is installed
    import numba as _numba
except ImportError:  # pragma: no cover
    _numba = None

#: Reference modes of the ESP controller.
MODES = ("velocity", "tracking")

#: Default finite-difference step along the motion, seconds.
DEFAULT_STEP_S = 1e-5

#: Backends of ElasticArmModel: "auto" picks "compiled" where it applies, else "plant".
BACKENDS = ("auto", "compiled", "plant")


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


def _damping_arguments(damping) -> tuple[bool, np.ndarray, float]:
    """The kernels' ``(modal, damping, twice_ratio)`` for a diagonal array or a ModalDamping."""
    if isinstance(damping, ModalDamping):
        return True, damping._sqrt_k, 2.0 * damping.ratio
    return False, damping, 0.0


def _damping(value, n: int):
    """A constant diagonal D as an array of shape (n,) (>= 0), or a ModalDamping for n joints."""
    if isinstance(value, ModalDamping):
        if value.n != n:
            raise ValueError(f"ModalDamping is for {value.n} joints, the arm has {n}")
        return value
    return _positive_diagonal(value, n, "link damping D", allow_zero=True)


# ----------------------------------------------------------- compiled kernels
#
# The whole of ElasticArmModel._terms and EspLaw.evaluate as plain loops over
# the chain dynamics kernels of seds_drake.dynamics, the same formulas with
# the operations in the same order (the results agree with the plant path to
# round-off).
# Small dense linear algebra (Cholesky, triangular inverse, products) is
# written out; the symmetric eigen-decomposition of the modal damping is a
# cyclic Jacobi solver (more accurate than LAPACK's for the small
# eigenvalues, and at the stencil states started from the centre's
# eigenvectors, which makes it cheap there).

# Rows of the kernels' output block, shape (_ROWS, n): the EspTerms fields in
# their order, then psi's stiffness kappa(theta - q) and slope kappa'(theta - q).
_FIELDS = (
    "q_ddot",
    "q_dddot",
    "n",
    "n_dot",
    "n_ddot",
    "q_tilde",
    "q_tilde_dot",
    "q_tilde_ddot",
    "eta",
    "eta_dot",
    "A",
    "A_dot",
    "a",
    "a_dot",
    "spring_torque",
    "u",
)
_Q_DDOT, _Q_DDDOT, _N, _N_DOT, _N_DDOT = 0, 1, 2, 3, 4
_QT, _QT_DOT, _QT_DDOT, _ETA, _ETA_DOT = 5, 6, 7, 8, 9
_A, _A_DOT, _SA, _SA_DOT, _PSI, _U = 10, 11, 12, 13, 14, 15
_KAPPA, _SLOPE = 16, 17
_ROWS = 18

# Status codes of the kernels: the mass matrix was not positive definite at
# the centre state, or at the stencil state S(+h) or S(-h).
_OK, _NOT_PD_CENTER, _NOT_PD_PLUS, _NOT_PD_MINUS = 0, 1, 2, 3


def _cholesky_py(m, upper):
    """Upper Cholesky factor U (M = U^T U, zeros below) into ``upper``; False if not SPD."""
    n = m.shape[0]
    for j in range(n):
        for i in range(j):
            upper[j, i] = 0.0
        d = m[j, j]
        for k in range(j):
            d -= upper[k, j] * upper[k, j]
        if not d > 0.0:  # also catches NaN
            return False
        r = math.sqrt(d)
        upper[j, j] = r
        for i in range(j + 1, n):
            acc = m[j, i]
            for k in range(j):
                acc -= upper[k, j] * upper[k, i]
            upper[j, i] = acc / r
    return True


def _cholesky_solve_py(upper, b, out):
    """x with U^T U x = b into ``out`` (``out`` may not alias ``b``)."""
    n = b.shape[0]
    for i in range(n):
        acc = b[i]
        for k in range(i):
            acc -= upper[k, i] * out[k]
        out[i] = acc / upper[i, i]
    for i in range(n - 1, -1, -1):
        acc = out[i]
        for k in range(i + 1, n):
            acc -= upper[i, k] * out[k]
        out[i] = acc / upper[i, i]


def _modal_inner_py(upper, sqrt_k):
    """U^-T K U^-1 = (K^1/2 U^-1)^T (K^1/2 U^-1) from the Cholesky factor U, shape (n, n)."""
    n = upper.shape[0]
    inv = np.zeros((n, n))  # U^-1, upper triangular
    for j in range(n):
        inv[j, j] = 1.0 / upper[j, j]
        for i in range(j - 1, -1, -1):
            acc = 0.0
            for k in range(i + 1, j + 1):
                acc += upper[i, k] * inv[k, j]
            inv[i, j] = -acc / upper[i, i]
    factor = np.empty((n, n))  # K^1/2 U^-1
    for i in range(n):
        for j in range(n):
            factor[i, j] = sqrt_k[i] * inv[i, j]
    inner = np.empty((n, n))
    for i in range(n):
        for j in range(i + 1):
            acc = 0.0
            for k in range(n):
                acc += factor[k, i] * factor[k, j]
            inner[i, j] = acc
            inner[j, i] = acc
    return inner


def _modal_from_eigen_py(upper, values, vectors, twice_ratio):
    """D = 2 zeta U^T V diag(sqrt(max(w, 0))) V^T U from the eigenpairs (w, V) of U^-T K U^-1."""
    n = upper.shape[0]
    roots = np.empty(n)
    for k in range(n):
        roots[k] = math.sqrt(max(values[k], 0.0))
    root = np.empty((n, n))  # V diag(sqrt(w)) V^T
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for k in range(n):
                acc += vectors[i, k] * roots[k] * vectors[j, k]
            root[i, j] = acc
    left = np.empty((n, n))  # U^T root
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for k in range(i + 1):
                acc += upper[k, i] * root[k, j]
            left[i, j] = acc
    out = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for k in range(j + 1):
                acc += left[i, k] * upper[k, j]
            out[i, j] = twice_ratio * acc
    return out


def _jacobi_eigen_py(s, basis):
    """Eigenvalues (n,) and eigenvectors (n, n) of the symmetric s by cyclic Jacobi rotations.

    The rotations diagonalize ``basis^T s basis`` (``basis`` orthogonal:
    the identity, or the eigenvectors of a nearby matrix, from which they
    converge quadratically in two or three sweeps).  A rotation is skipped
    once |a_pq| <= eps sqrt(|a_pp a_qq|), the criterion that gives the
    eigenvalues of a positive definite s to high relative accuracy
    (Demmel and Veselic 1992): the small ones too, whose square roots D
    needs.
    """
    n = s.shape[0]
    half = np.empty((n, n))  # s basis
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for k in range(n):
                acc += s[i, k] * basis[k, j]
            half[i, j] = acc
    a = np.empty((n, n))  # basis^T s basis
    for i in range(n):
        for j in range(i + 1):
            acc = 0.0
            for k in range(n):
                acc += basis[k, i] * half[k, j]
            a[i, j] = acc
            a[j, i] = acc
    vectors = basis.copy()
    eps = 2.220446049250313e-16
    for _ in range(100):
        rotated = False
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = a[p, q]
                if abs(apq) <= eps * math.sqrt(abs(a[p, p] * a[q, q])):
                    continue
                rotated = True
                # The rotation that zeroes a_pq (Rutishauser's form, as in
                # Numerical Recipes' jacobi); the branches skip a square root
                # where it would not change the rounded result.
                theta = (a[q, q] - a[p, p]) / (2.0 * apq)
                theta2 = theta * theta
                if theta2 + 1.0 == theta2:
                    t = 0.5 / theta
                else:
                    t = 1.0 / (abs(theta) + math.sqrt(theta2 + 1.0))
                    if theta < 0.0:
                        t = -t
                t2 = t * t
                c = 1.0 if t2 + 1.0 == 1.0 else 1.0 / math.sqrt(t2 + 1.0)
                sn = t * c
                tau = sn / (1.0 + c)
                a[p, p] -= t * apq
                a[q, q] += t * apq
                a[p, q] = 0.0
                a[q, p] = 0.0
                for k in range(n):
                    if k != p and k != q:
                        akp = a[k, p]
                        akq = a[k, q]
                        a[k, p] = a[p, k] = akp - sn * (akq + tau * akp)
                        a[k, q] = a[q, k] = akq + sn * (akp - tau * akq)
                for k in range(n):
                    vkp = vectors[k, p]
                    vkq = vectors[k, q]
                    vectors[k, p] = vkp - sn * (vkq + tau * vkp)
                    vectors[k, q] = vkq + sn * (vkp - tau * vkq)
        if not rotated:
            break
    values = np.empty(n)
    for k in range(n):
        values[k] = a[k, k]
    return values, vectors


def _modal_damping_py(upper, sqrt_k, twice_ratio, basis):
    """D = 2 zeta U^T (U^-T K U^-1)^1/2 U from the Cholesky factor U, and the eigenvectors.

    :meth:`ModalDamping.matrix_from_cholesky` in loops, with the Jacobi
    eigensolver started from ``basis`` (:func:`_jacobi_eigen_py`); returns
    D (n, n) and the eigenvectors of U^-T K U^-1 (n, n).
    """
    values, vectors = _jacobi_eigen(_modal_inner(upper, sqrt_k), basis)
    return _modal_from_eigen(upper, values, vectors, twice_ratio), vectors


def _damp_py(modal, matrix, diagonal, x, out):
    """D x into ``out``: ``matrix @ x`` for the modal D, else ``diagonal * x``."""
    n = x.shape[0]
    if modal:
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc += matrix[i, j] * x[j]
            out[i] = acc
    else:
        for i in range(n):
            out[i] = diagonal[i] * x[i]


def _gravity_py(params, dof, gravity, R):
    """g(q) at the q of the joint rotations R, shape (n,)."""
    zeros = np.zeros(R.shape[0])
    return rotated_inverse_dynamics_kernel(params, dof, gravity, R, zeros, zeros, True)


def _coriolis_product_py(params, dof, gravity, R, v, w, w_dot):
    """M(q) w' + C(q, v) w by polarization (module docstring) at the q of R, shape (n,)."""
    n = v.shape[0]
    vp = np.empty(n)
    vm = np.empty(n)
    ap = np.empty(n)
    am = np.empty(n)
    for i in range(n):
        vp[i] = v[i] + w[i]
        vm[i] = v[i] - w[i]
        ap[i] = 2.0 * w_dot[i]
        am[i] = -2.0 * w_dot[i]
    plus = rotated_inverse_dynamics_kernel(params, dof, gravity, R, vp, ap, False)
    minus = rotated_inverse_dynamics_kernel(params, dof, gravity, R, vm, am, False)
    out = np.empty(n)
    for i in range(n):
        out[i] = 0.25 * (plus[i] - minus[i])
    return out


def _center_py(params, dof, gravity, R, v, psi, upper, q_ddot):
    """q'' = M^-1 (psi - C q' - g) at the q of R into ``q_ddot``, U into ``upper``.

    Returns (False if M is not positive definite, g).
    """
    n = v.shape[0]
    g = _gravity(params, dof, gravity, R)
    m = rotated_mass_matrix_kernel(params, dof, R, n)
    c = rotated_inverse_dynamics_kernel(params, dof, gravity, R, v, np.zeros(n), False)
    if not _cholesky(m, upper):
        return False, g
    rhs = np.empty(n)
    for i in range(n):
        rhs[i] = psi[i] - c[i] - g[i]
    _cholesky_solve(upper, rhs, q_ddot)
    return True, g


def _stencil_state_py(q, v, q_ddot, sh, h):
    """S(s h): q + s h q' + h^2/2 q'' and q' + s h q'' (``sh`` = s h)."""
    n = q.shape[0]
    q_s = np.empty(n)
    v_s = np.empty(n)
    for i in range(n):
        v_s[i] = v[i] + sh * q_ddot[i]
        q_s[i] = q[i] + sh * v[i] + 0.5 * h * h * q_ddot[i]
    return q_s, v_s


def _acceleration_and_jerk_py(params, dof, gravity, k0, a, linear, h, q, v, theta, theta_dot, out):
    """q'' and q''' of :meth:`ElasticArmModel.link_acceleration_and_jerk` into ``out``.

    ``k0, a, linear`` from :meth:`JointSprings.packed`.
    Returns a status code (_OK or which mass matrix was not positive definite).
    """
    n = q.shape[0]
    psi = np.empty(n)
    kappa = np.empty(n)
    for i in range(n):
        phi = theta[i] - q[i]
        psi[i] = spring_torque_kernel(k0[i], a[i], linear[i], phi)
        kappa[i] = spring_terms_kernel(k0[i], a[i], linear[i], phi)[1]
    upper = np.empty((n, n))
    q_ddot = out[_Q_DDOT]
    ok, _ = _center(params, dof, gravity, rotations_kernel(params, dof, q), v, psi, upper, q_ddot)
    if not ok:
        return _NOT_PD_CENTER
    dyn = np.empty((2, n))
    for side in range(2):
        sh = h if side == 0 else -h
        q_s, v_s = _stencil_state(q, v, q_ddot, sh, h)
        rotations = rotations_kernel(params, dof, q_s)
        g_s = _gravity(params, dof, gravity, rotations)
        tau = rotated_inverse_dynamics_kernel(params, dof, gravity, rotations, v_s, q_ddot, False)
        for i in range(n):
            dyn[side, i] = tau[i] + g_s[i]
    rhs = np.empty(n)
    for i in range(n):
        rhs[i] = kappa[i] * (theta_dot[i] - v[i]) - (dyn[0, i] - dyn[1, i]) / (2.0 * h)
    _cholesky_solve(upper, rhs, out[_Q_DDDOT])
    return _OK


def _terms_py(
    params,
    dof,
    gravity,
    k0,
    a,
    linear,
    modal,
    damping,
    twice_ratio,
    h,
    q,
    v,
    theta,
    theta_dot,
    refs,
    out,
):
    """q'', q''', n, n', n'', psi, kappa, kappa' into their rows of ``out`` (_ROWS, n).

    :meth:`ElasticArmModel._terms`.  ``k0, a, linear`` from
    :meth:`JointSprings.packed`; ``modal``: D(q) = ModalDamping with
    ``damping`` = K^1/2 and ``twice_ratio`` = 2 zeta; else ``damping`` is
    the constant diagonal.  Returns a status code.
    """
    n = q.shape[0]
    psi = out[_PSI]
    kappa = out[_KAPPA]
    slope = out[_SLOPE]
    for i in range(n):
        psi[i], kappa[i], slope[i] = spring_terms_kernel(k0[i], a[i], linear[i], theta[i] - q[i])
    qd1, qd2, qd3, qd4 = refs[0], refs[1], refs[2], refs[3]
    upper = np.empty((n, n))
    q_ddot = out[_Q_DDOT]
    rotations = rotations_kernel(params, dof, q)
    ok, g = _center(params, dof, gravity, rotations, v, psi, upper, q_ddot)
    if not ok:
        return _NOT_PD_CENTER
    d_center = upper
    basis = upper
    if modal:
        d_center, basis = _modal_damping(upper, damping, twice_ratio, np.eye(n))
    error = np.empty(n)
    damped = np.empty(n)
    for i in range(n):
        error[i] = v[i] - qd1[i]
    _damp(modal, d_center, damping, error, damped)
    coriolis = _coriolis_product(params, dof, gravity, rotations, v, qd1, qd2)
    n0 = out[_N]
    for i in range(n):
        n0[i] = g[i] - damped[i] + coriolis[i]
    # Reference derivatives at t +- h by Taylor expansion up to the snap.
    c3 = h**3 / 6.0
    c2 = 0.5 * h * h
    dyn = np.empty((2, n))
    n_s = np.empty((2, n))
    qd1_s = np.empty(n)
    qd2_s = np.empty(n)
    upper_s = np.empty((n, n))
    for side in range(2):
        s = 1.0 if side == 0 else -1.0
        for i in range(n):
            qd1_s[i] = (qd1[i] + c2 * qd3[i]) + s * (h * qd2[i] + c3 * qd4[i])
            qd2_s[i] = (qd2[i] + c2 * qd4[i]) + s * (h * qd3[i])
        q_s, v_s = _stencil_state(q, v, q_ddot, s * h, h)
        rotations_s = rotations_kernel(params, dof, q_s)
        g_s = _gravity(params, dof, gravity, rotations_s)
        tau = rotated_inverse_dynamics_kernel(params, dof, gravity, rotations_s, v_s, q_ddot, False)
        for i in range(n):
            dyn[side, i] = tau[i] + g_s[i]
            error[i] = v_s[i] - qd1_s[i]
        d_side = upper_s
        if modal:
            if not _cholesky(rotated_mass_matrix_kernel(params, dof, rotations_s, n), upper_s):
                return _NOT_PD_PLUS if side == 0 else _NOT_PD_MINUS
            # The centre's eigenvectors start the eigensolver (1e-5 s away, nearly exact).
            d_side = _modal_damping(upper_s, damping, twice_ratio, basis)[0]
        _damp(modal, d_side, damping, error, damped)
        coriolis = _coriolis_product(params, dof, gravity, rotations_s, v_s, qd1_s, qd2_s)
        for i in range(n):
            n_s[side, i] = g_s[i] - damped[i] + coriolis[i]
    rhs = np.empty(n)
    for i in range(n):
        rhs[i] = kappa[i] * (theta_dot[i] - v[i]) - (dyn[0, i] - dyn[1, i]) / (2.0 * h)
    q_dddot = out[_Q_DDDOT]
    _cholesky_solve(upper, rhs, q_dddot)
    # The stencil's q'(+-h) omits h^2/2 q'''; add its exact effect dn/dq' q'''.
    _damp(modal, d_center, damping, q_dddot, damped)
    coriolis = _coriolis_product(params, dof, gravity, rotations, q_dddot, qd1, np.zeros(n))
    for i in range(n):
        out[_N_DOT, i] = (n_s[0, i] - n_s[1, i]) / (2.0 * h)
        correction = -damped[i] + coriolis[i]
        out[_N_DDOT, i] = (n_s[0, i] - 2.0 * n0[i] + n_s[1, i]) / (h * h) + correction
    return _OK


def _law_py(
    params,
    dof,
    gravity,
    k0,
    a,
    linear,
    modal,
    damping,
    twice_ratio,
    h,
    motor_inertia,
    kp,
    kd,
    tracking,
    q,
    v,
    theta,
    theta_dot,
    q_d,
    refs,
    out,
):
    """All EspTerms fields into their rows of ``out`` (_ROWS, n): :meth:`EspLaw.evaluate`.

    ``motor_inertia, kp, kd``: the diagonals of B, K_P, K_D; ``q_d`` is read
    in tracking mode only.
    Returns a status code.
    """
    status = _terms(
        params,
        dof,
        gravity,
        k0,
        a,
        linear,
        modal,
        damping,
        twice_ratio,
        h,
        q,
        v,
        theta,
        theta_dot,
        refs,
        out,
    )
    if status != _OK:
        return status
    n = q.shape[0]
    for i in range(n):
        q_tilde = q[i] - q_d[i] if tracking else 0.0
        psi = out[_PSI, i]
        kappa1 = out[_KAPPA, i]
        kappa1_dot = out[_SLOPE, i] * (theta_dot[i] - v[i])
        psi2 = psi - out[_N, i]  # psi(eta - q~), (2.3)
        phi2 = spring_deflection_kernel(k0[i], a[i], linear[i], psi2)  # eta - q~
        eta = q_tilde + phi2
        _, kappa2, slope2 = spring_terms_kernel(k0[i], a[i], linear[i], phi2)
        qt_dot = v[i] - refs[0, i]
        qt_ddot = out[_Q_DDOT, i] - refs[1, i]
        big_a = kappa2 / kappa1
        r = out[_N_DOT, i] - kappa2 * qt_dot
        small_a = v[i] + r / kappa1
        eta_dot = (theta_dot[i] - small_a) / big_a
        kappa2_dot = slope2 * (eta_dot - qt_dot)
        big_a_dot = (kappa2_dot * kappa1 - kappa2 * kappa1_dot) / kappa1**2
        r_dot = out[_N_DDOT, i] - kappa2_dot * qt_dot - kappa2 * qt_ddot
        small_a_dot = out[_Q_DDOT, i] + r_dot / kappa1 - r * kappa1_dot / kappa1**2
        out[_QT, i] = q_tilde
        out[_QT_DOT, i] = qt_dot
        out[_QT_DDOT, i] = qt_ddot
        out[_ETA, i] = eta
        out[_ETA_DOT, i] = eta_dot
        out[_A, i] = big_a
        out[_A_DOT, i] = big_a_dot
        out[_SA, i] = small_a
        out[_SA_DOT, i] = small_a_dot
        out[_U, i] = (
            motor_inertia[i] * small_a_dot + psi - (psi2 + kd[i] * eta_dot + kp[i] * eta) / big_a
        )
    return _OK


#: True when ElasticArmModel can use the compiled backend (numba installed).
COMPILED = _numba is not None and _dynamics.COMPILED
if COMPILED:
    _jit = _numba.njit(cache=True, nogil=True)
    # Compiled functions look up the functions they call when they are compiled
    # (at their first call): all of these names are dispatchers by then.
    _cholesky = _jit(_cholesky_py)
    _cholesky_solve = _jit(_cholesky_solve_py)
    _modal_inner = _jit(_modal_inner_py)
    _modal_from_eigen = _jit(_modal_from_eigen_py)
    _jacobi_eigen = _jit(_jacobi_eigen_py)
    _modal_damping = _jit(_modal_damping_py)
    _damp = _jit(_damp_py)
    _gravity = _jit(_gravity_py)
    _coriolis_product = _jit(_coriolis_product_py)
    _center = _jit(_center_py)
    _stencil_state = _jit(_stencil_state_py)
    _acceleration_and_jerk = _jit(_acceleration_and_jerk_py)
    _terms = _jit(_terms_py)
    _law = _jit(_law_py)
else:  # pragma: no cover
    _acceleration_and_jerk = _terms = _law = None


def cache_keyed_on(kernels, *modules) -> None:
    """Make numba's on-disk cache of ``kernels`` go stale when a module in ``modules`` changes.

    numba keys a cached kernel on the source of its own file only, yet the
    cache holds the machine code of the compiled functions it calls from
    other modules too (here: the dynamics and spring kernels).  This adds
    those modules' source digest to the stamp numba compares, so that an
    edit there recompiles these kernels as well.  It uses numba's cache
    internals; where they differ, it does nothing.

    Parameters
    ----------
    kernels : iterable of numba dispatchers (``cache=True``)
    modules : modules whose compiled functions the kernels call
    """
    digest = hashlib.sha256()
    for module in modules:
        with open(module.__file__, "rb") as source:
            digest.update(source.read())
    extra = digest.hexdigest()
    for kernel in kernels:
        cache_file = getattr(getattr(kernel, "_cache", None), "_cache_file", None)
        if cache_file is not None and hasattr(cache_file, "_source_stamp"):
            cache_file._source_stamp = (cache_file._source_stamp, extra)


if COMPILED:
    cache_keyed_on(
        (
            _gravity,
            _coriolis_product,
            _center,
            _acceleration_and_jerk,
            _terms,
            _law,
        ),
        _dynamics,
        _springs,
    )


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
        ``"compiled"``: one numba kernel per evaluation on the plant's
        :class:`~seds_drake.dynamics.ChainDynamics` (numba installed and the
        plant a serial chain of revolute joints, else ValueError);
        ``"plant"``: pydrake calls on the plant; ``"auto"`` (default): the
        compiled backend where it applies, else the plant's (module
        docstring).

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
        self._context = plant.CreateDefaultContext()
        self._x = np.zeros(2 * n)
        self._no_forces = MultibodyForces(plant)
        self._zeros = np.zeros(n)
        self._chain = None
        if backend != "plant":
            reason = None
            if not COMPILED:  # pragma: no cover - numba is a dependency
                reason = "numba is not installed"
            else:
                try:
                    self._chain = ChainDynamics(plant)
                except ValueError as error:
                    reason = str(error)
            if reason is not None and backend == "compiled":
                raise ValueError(f"the compiled backend does not apply to this plant: {reason}")
        self.backend = "plant" if self._chain is None else "compiled"
        self._packed = None if self._chain is None else self._chain.packed()

    def _not_positive_definite(self, status: int, q, v, q_ddot) -> ValueError:
        """The plant backend's error for a kernel status (the state where M was not SPD)."""
        at = q
        if status != _NOT_PD_CENTER:
            s, h = (1.0 if status == _NOT_PD_PLUS else -1.0), self.step
            at = q + s * h * v + 0.5 * h * h * q_ddot
        return ValueError(f"mass matrix is not positive definite at q = {at}")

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
        if self._packed is not None:
            out = np.empty((2, self.n))
            status = _acceleration_and_jerk(
                *self._packed, *self.springs.packed(), self.step, q, v, theta, theta_dot, out
            )
            if status != _OK:
                raise self._not_positive_definite(status, q, v, out[0])
            return out[0], out[1]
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
        if self._packed is not None:
            out = self._compiled_terms(q, v, theta, theta_dot, references, damping)
            return tuple(out[[_Q_DDOT, _Q_DDDOT, _N, _N_DOT, _N_DDOT, _PSI]])
        return self._terms(
            q, v, theta, theta_dot, references, damping, self.springs.evaluate(theta - q)
        )

    def _compiled_terms(self, q, v, theta, theta_dot, references, damping) -> np.ndarray:
        """The compiled :meth:`terms`: the kernels' output block (_ROWS, n)."""
        out = np.empty((_ROWS, self.n))
        status = _terms(
            *self._packed,
            *self.springs.packed(),
            *_damping_arguments(damping),
            self.step,
            q,
            v,
            theta,
            theta_dot,
            references,
            out,
        )
        if status != _OK:
            raise self._not_positive_definite(status, q, v, out[_Q_DDOT])
        return out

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
        if self._packed is not None:
            params, dof, gravity = self._packed
            return gravity_kernel(params, dof, gravity, q)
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

    def _inputs(self, q, v, theta, theta_dot, q_d, references, validate: bool):
        """The checked inputs; q_d is None in velocity mode."""
        model, n = self.model, self.n
        if validate:
            q, v, theta, theta_dot = model.validate_state(q, v, theta, theta_dot)
            references = _references(references, n)
        if self.mode == "tracking":
            if q_d is None:
                raise ValueError("tracking mode needs the joint position reference q_d")
            if validate:
                q_d = _vector(q_d, n, "joint position reference q_d")
        else:
            q_d = None
        return q, v, theta, theta_dot, q_d, references

    def _compiled(self, q, v, theta, theta_dot, q_d, references, out: np.ndarray) -> np.ndarray:
        """The compiled law on checked inputs: every EspTerms field into ``out`` (_ROWS, n)."""
        model = self.model
        status = _law(
            *model._packed,
            *model.springs.packed(),
            *_damping_arguments(self.damping),
            model.step,
            self.motor_inertia,
            self.kp,
            self.kd,
            q_d is not None,
            q,
            v,
            theta,
            theta_dot,
            model._zeros if q_d is None else q_d,
            references,
            out,
        )
        if status != _OK:
            raise model._not_positive_definite(status, q, v, out[_Q_DDOT])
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
        if self.model._packed is not None:
            out = self._compiled(*inputs, np.empty((_ROWS, self.n)))
            return EspTerms(*out[: len(_FIELDS)])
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
        if self.model._packed is not None:
            return self._compiled(*inputs, np.empty((_ROWS, self.n)))[_U]
        return self._evaluate_plant(*inputs).u

    def _evaluate_plant(self, q, v, theta, theta_dot, q_d, references) -> EspTerms:
        """:meth:`evaluate` on the plant backend, for checked inputs."""
        model, springs, n = self.model, self.model.springs, self.n
        q_tilde = np.zeros(n) if q_d is None else q - q_d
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
