"""ESP control of elastic joints: the math of thesis 2.2, (2.1)-(2.10), on a MultibodyPlant.

Modules: :mod:`~seds_drake.control.esp.model` (:class:`ElasticArmModel`,
:class:`EspTerms`), :mod:`~seds_drake.control.esp.plant_backend` (the pydrake
backend), :mod:`~seds_drake.control.esp.damping` (:class:`ModalDamping`) and
:mod:`~seds_drake.control.esp.law` (:class:`EspLaw`,
:func:`equilibrium_motor_position`); the compiled backend is
:mod:`seds_drake.kernels.esp`.  The names below are importable from here.

Model (2.1), decoupled springs psi (see :mod:`seds_drake.arm.springs`):

    M(q) q'' + C(q,q') q' + g(q) = psi(theta - q) + tau_ext
    B theta'' + psi(theta - q)   = u

ESP (Keppler et al. 2018; docs/design/esp.md restates it) introduces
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
~1e-8 (n') and ~4e-7 (n''); h = 1e-4 s gives 7e-7 and 4e-5.  One call makes
one mass matrix, three gravity and eleven inverse-dynamics evaluations of the
double plant.

C(q,v) w comes from Drake's inverse dynamics ID(v, vdot) = M vdot + C(q,v) v
by polarization: M w' + C(q,v) w = [ID(v + w, 2 w') - ID(v - w, -2 w')] / 4,
exact because the Christoffel-consistent C(q,v) w is symmetric in v and w.

Link damping D
--------------
D is either a constant diagonal (docs/design/esp.md) or configuration dependent,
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

- ``"plant"`` (:mod:`seds_drake.control.esp.plant_backend`): pydrake calls on a
  private context of the plant, for any plant with as many positions as
  velocities.  One :meth:`ElasticArmModel.terms` call makes the 15
  evaluations above (17 with the modal D's two more mass matrices) plus
  some 100 small numpy operations, scipy's LAPACK Cholesky and, for the
  modal D, numpy's eigh.
- ``"compiled"``: the same formulas, the same step h and the same sequence
  of operations in one compiled kernel per call
  (:mod:`seds_drake.kernels.esp`), on the rigid-body kernels of
  :mod:`seds_drake.kernels.chain` (:class:`~seds_drake.arm.dynamics.ChainDynamics`
  reads the plant's default parameters once), for a serial chain of
  revolute joints.  The Cholesky factor, triangular solves and products are
  written out; the eigen-decomposition behind the modal D is cyclic Jacobi
  (:mod:`seds_drake.kernels.linalg`), which gives the small eigenvalues
  (whose square roots D needs) to high relative accuracy, started at the
  stencil states from the centre's eigenvectors (two or three sweeps).  It
  agrees with the plant backend to round-off: ~1e-14 of each quantity's
  scale for q'', n, psi, eta and A, ~1e-11 for q''', n', a, eta' and A';
  n'' divides a second difference by h^2 = 1e-10, which turns round-off in
  n into ~1e-9 (constant D) to ~1e-6 (modal D, whose factors carry the
  condition number of M) of its scale in either backend, and a' and u
  inherit that through B a' (~1e-7).  Against the exact AutoDiff n' it is
  as accurate as the plant backend (its modal D more so).  The kernels are
  compiled once per machine into numba's on-disk cache (keyed also on the
  kernel modules whose compiled code they hold) and loaded from it by the
  first call in a process.
- ``"auto"`` (the default): ``"compiled"`` where it applies (the plant a
  serial chain of revolute joints), else ``"plant"``.

Reference modes
---------------
``"tracking"``: q~ = q - q_d with an integrated reference q_d(t).
``"velocity"`` (the thesis's experiments, 5.2): the generator gives no
position, so q_d := q at every instant; then q~ = 0 (no proportional position
error), while q~' = q' - q_d' and q~'' = q'' - q_d'' keep the velocity and
acceleration errors.  n does not depend on q_d at all, so both modes share
n, n', n''; they differ only in eta = q~ + psi^-1(psi(theta - q) - n).
"""

from seds_drake.control.esp.damping import ModalDamping
from seds_drake.control.esp.law import MODES, EspLaw, equilibrium_motor_position
from seds_drake.control.esp.model import BACKENDS, DEFAULT_STEP_S, ElasticArmModel, EspTerms

__all__ = [
    "BACKENDS",
    "DEFAULT_STEP_S",
    "MODES",
    "ElasticArmModel",
    "EspLaw",
    "EspTerms",
    "ModalDamping",
    "equilibrium_motor_position",
]
