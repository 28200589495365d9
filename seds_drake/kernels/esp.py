"""The ESP terms and law (2.3)-(2.9) as compiled loops over the chain, spring and linalg kernels.

The ``"compiled"`` backend of :class:`seds_drake.control.esp.ElasticArmModel` and
:class:`seds_drake.control.esp.EspLaw`: the same formulas as the ``"plant"`` backend
(:mod:`seds_drake.control.esp`, whose docstring derives them) with the operations in
the same order, so that the two agree to round-off, on the rigid-body
kernels of :mod:`seds_drake.kernels.chain` for a serial chain of revolute
joints.  The plant backend is their reference.

- :func:`link_model`: psi, kappa, kappa', q'' and q''' of the model
  (tau_ext = 0) and the stencil's reference-independent parts;
  :func:`acceleration_and_jerk` returns its q'' and q''';
- :func:`reference_terms`: n (2.4), n', n'' from those and the references;
- :func:`terms`: both; :func:`law`: all EspTerms fields, the motor torque u
  (2.8)-(2.9) among them (:func:`law_from_terms` is its part after :func:`terms`);
- :func:`gather_references`: the EspController's inputs, copied and checked
  for finiteness in one call.

The kernels write their results into the rows of one output block of shape
(ROWS, n), FIELDS in their order (the fields of
:class:`seds_drake.control.esp.EspTerms`) followed by kappa(theta - q) and
kappa'(theta - q), and return a status code (OK, or which mass matrix was
not positive definite).
"""

from __future__ import annotations

import math

import numpy as np

from seds_drake.kernels import cache_keyed_on, chain, jit, linalg, springs
from seds_drake.kernels.chain import crba, gravity_forces, joint_rotations, rnea, rnea_bilinear
from seds_drake.kernels.linalg import cholesky, cholesky_solve, modal_damping
from seds_drake.kernels.springs import spring_deflection, spring_terms

__all__ = [
    "FIELDS",
    "ROWS",
    "acceleration_and_jerk",
    "gather_references",
    "law",
    "law_from_terms",
    "link_model",
    "reference_terms",
    "terms",
]

# Rows of the kernels' output block, shape (ROWS, n): the EspTerms fields in
# their order, then psi's stiffness kappa(theta - q) and slope kappa'(theta - q).
FIELDS = (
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
Q_DDOT, Q_DDDOT, N, N_DOT, N_DDOT = 0, 1, 2, 3, 4
QT, QT_DOT, QT_DDOT, ETA, ETA_DOT = 5, 6, 7, 8, 9
A, A_DOT, SA, SA_DOT, PSI, U = 10, 11, 12, 13, 14, 15
KAPPA, SLOPE = 16, 17
ROWS = 18

# Status codes of the kernels: the mass matrix was not positive definite at
# the centre state, or at the stencil state S(+h) or S(-h).
OK, NOT_PD_CENTER, NOT_PD_PLUS, NOT_PD_MINUS = 0, 1, 2, 3


@jit
def damp(modal, matrix, diagonal, x, out):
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


@jit
def center(params, dof, gravity, R, v, psi, upper, q_ddot):
    """q'' = M^-1 (psi - C q' - g) at the q of R into ``q_ddot``, U into ``upper``.

    Returns (False if M is not positive definite, g, M).
    """
    n = v.shape[0]
    g = gravity_forces(params, dof, gravity, R)
    m = crba(params, dof, R, n)
    c = rnea(params, dof, gravity, R, v, np.zeros(n), False)
    if not cholesky(m, upper):
        return False, g, m
    rhs = np.empty(n)
    for i in range(n):
        rhs[i] = psi[i] - c[i] - g[i]
    cholesky_solve(upper, rhs, q_ddot)
    return True, g, m


@jit
def stencil_state(q, v, q_ddot, sh, h):
    """S(s h): q + s h q' + h^2/2 q'' and q' + s h q'' (``sh`` = s h)."""
    n = q.shape[0]
    q_s = np.empty(n)
    v_s = np.empty(n)
    for i in range(n):
        v_s[i] = v[i] + sh * q_ddot[i]
        q_s[i] = q[i] + sh * v[i] + 0.5 * h * h * q_ddot[i]
    return q_s, v_s


@jit
def link_model(
    params, dof, gravity, k0, a, linear, modal, damping, twice_ratio, h, q, v, theta, theta_dot, out
):
    """The part of :func:`terms` that does not depend on the references.

    psi, kappa, kappa' and the link acceleration and jerk (tau_ext = 0) into
    their rows of ``out`` (ROWS, n), and what the references' part needs: the
    joint rotations, g(q), the Cholesky factor U of M(q), D(q), and per
    stencil side S(+-h) the velocity, rotations, g and D.  Returns
    ``(status, rotations, g, upper, d_center, v_s, rotations_s, g_s, d_side)``.
    """
    n = q.shape[0]
    psi = out[PSI]
    kappa = out[KAPPA]
    slope = out[SLOPE]
    for i in range(n):
        psi[i], kappa[i], slope[i] = spring_terms(k0[i], a[i], linear[i], theta[i] - q[i])
    upper = np.empty((n, n))
    q_ddot = out[Q_DDOT]
    rotations = joint_rotations(params, dof, q)
    v_s = np.empty((2, n))
    rotations_s = np.empty((2, n, 3, 3))
    g_s = np.empty((2, n))
    d_side = np.empty((2, n, n))
    ok, g, mass = center(params, dof, gravity, rotations, v, psi, upper, q_ddot)
    if not ok:
        return NOT_PD_CENTER, rotations, g, upper, upper, v_s, rotations_s, g_s, d_side
    d_center = upper
    basis = np.eye(n)
    if modal:
        # M is positive definite (its Cholesky factor exists), so this succeeds.
        d_center = np.empty((n, n))
        modal_damping(mass, damping, twice_ratio, np.eye(n), d_center, basis)
    dyn = np.empty((2, n))
    vectors = np.empty((n, n))
    for side in range(2):
        s = 1.0 if side == 0 else -1.0
        q_side, v_side = stencil_state(q, v, q_ddot, s * h, h)
        v_s[side] = v_side
        rotations_s[side] = joint_rotations(params, dof, q_side)
        g_s[side] = gravity_forces(params, dof, gravity, rotations_s[side])
        tau = rnea(params, dof, gravity, rotations_s[side], v_side, q_ddot, False)
        for i in range(n):
            dyn[side, i] = tau[i] + g_s[side, i]
        if modal:
            # The centre's eigenvectors start the rotations (1e-5 s away, nearly exact).
            mass_s = crba(params, dof, rotations_s[side], n)
            if not modal_damping(mass_s, damping, twice_ratio, basis, d_side[side], vectors):
                status = NOT_PD_PLUS if side == 0 else NOT_PD_MINUS
                return status, rotations, g, upper, d_center, v_s, rotations_s, g_s, d_side
    rhs = np.empty(n)
    for i in range(n):
        rhs[i] = kappa[i] * (theta_dot[i] - v[i]) - (dyn[0, i] - dyn[1, i]) / (2.0 * h)
    cholesky_solve(upper, rhs, out[Q_DDDOT])
    return OK, rotations, g, upper, d_center, v_s, rotations_s, g_s, d_side


@jit
def acceleration_and_jerk(params, dof, gravity, k0, a, linear, h, q, v, theta, theta_dot, out):
    """Link acceleration and jerk of :meth:`ElasticArmModel.link_acceleration_and_jerk`.

    Into the rows Q_DDOT, Q_DDDOT of ``out`` (2, n); ``k0, a, linear`` from
    :meth:`JointSprings.packed`; the arithmetic of :func:`terms` (it is
    :func:`link_model`'s).  Returns a status code (OK or which mass matrix was
    not positive definite).
    """
    n = q.shape[0]
    rows = np.empty((ROWS, n))
    status = link_model(
        params,
        dof,
        gravity,
        k0,
        a,
        linear,
        False,
        np.zeros(n),
        0.0,
        h,
        q,
        v,
        theta,
        theta_dot,
        rows,
    )[0]
    for i in range(n):
        out[Q_DDOT, i] = rows[Q_DDOT, i]
        out[Q_DDDOT, i] = rows[Q_DDDOT, i]
    return status


@jit
def reference_terms(
    params,
    dof,
    gravity,
    modal,
    damping,
    h,
    v,
    refs,
    out,
    rotations,
    g,
    d_center,
    v_s,
    rotations_s,
    g_s,
    d_side,
):
    """n, n', n'' into their rows of ``out``, from :func:`link_model`'s results and the references.

    ``refs`` (4, n) holds q_d' ... q_d''''; ``out`` holds the link jerk already.
    """
    n = v.shape[0]
    qd1, qd2, qd3, qd4 = refs[0], refs[1], refs[2], refs[3]
    error = np.empty(n)
    damped = np.empty(n)
    for i in range(n):
        error[i] = v[i] - qd1[i]
    damp(modal, d_center, damping, error, damped)
    coriolis = rnea_bilinear(params, dof, rotations, v, qd1, qd2)
    n0 = out[N]
    for i in range(n):
        n0[i] = g[i] - damped[i] + coriolis[i]
    # Reference derivatives at t +- h by Taylor expansion up to the snap.
    c3 = h**3 / 6.0
    c2 = 0.5 * h * h
    n_s = np.empty((2, n))
    qd1_s = np.empty(n)
    qd2_s = np.empty(n)
    for side in range(2):
        s = 1.0 if side == 0 else -1.0
        for i in range(n):
            qd1_s[i] = (qd1[i] + c2 * qd3[i]) + s * (h * qd2[i] + c3 * qd4[i])
            qd2_s[i] = (qd2[i] + c2 * qd4[i]) + s * (h * qd3[i])
            error[i] = v_s[side, i] - qd1_s[i]
        damp(modal, d_side[side], damping, error, damped)
        # M(q) w' + C(q, v) w, C(q, v) w the symmetric bilinear form (seds_drake.control.esp)
        coriolis = rnea_bilinear(params, dof, rotations_s[side], v_s[side], qd1_s, qd2_s)
        for i in range(n):
            n_s[side, i] = g_s[side, i] - damped[i] + coriolis[i]
    q_dddot = out[Q_DDDOT]
    # The stencil's q'(+-h) omits h^2/2 q'''; add its exact effect dn/dq' q'''.
    damp(modal, d_center, damping, q_dddot, damped)
    coriolis = rnea_bilinear(params, dof, rotations, q_dddot, qd1, np.zeros(n))
    for i in range(n):
        out[N_DOT, i] = (n_s[0, i] - n_s[1, i]) / (2.0 * h)
        correction = -damped[i] + coriolis[i]
        out[N_DDOT, i] = (n_s[0, i] - 2.0 * n0[i] + n_s[1, i]) / (h * h) + correction


@jit
def terms(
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
    """q'', q''', n, n', n'', psi, kappa, kappa' into their rows of ``out`` (ROWS, n).

    ``ElasticArmModel.terms``: :func:`link_model` then :func:`reference_terms`.
    ``k0, a, linear`` from :meth:`JointSprings.packed`; ``modal``: D(q) =
    ModalDamping with ``damping`` = K^1/2 and ``twice_ratio`` = 2 zeta; else
    ``damping`` is the constant diagonal.  Returns a status code.
    """
    status, rotations, g, _, d_center, v_s, rotations_s, g_s, d_side = link_model(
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
        out,
    )
    if status != OK:
        return status
    reference_terms(
        params,
        dof,
        gravity,
        modal,
        damping,
        h,
        v,
        refs,
        out,
        rotations,
        g,
        d_center,
        v_s,
        rotations_s,
        g_s,
        d_side,
    )
    return OK


@jit
def law_from_terms(k0, a, linear, motor_inertia, kp, kd, tracking, q, v, theta_dot, q_d, refs, out):
    """The EspTerms fields after :func:`terms` (q~, eta, A, a, their rates, u) into ``out``."""
    n = q.shape[0]
    for i in range(n):
        q_tilde = q[i] - q_d[i] if tracking else 0.0
        psi = out[PSI, i]
        kappa1 = out[KAPPA, i]
        kappa1_dot = out[SLOPE, i] * (theta_dot[i] - v[i])
        psi2 = psi - out[N, i]  # psi(eta - q~), (2.3)
        phi2 = spring_deflection(k0[i], a[i], linear[i], psi2)  # eta - q~
        eta = q_tilde + phi2
        _, kappa2, slope2 = spring_terms(k0[i], a[i], linear[i], phi2)
        qt_dot = v[i] - refs[0, i]
        qt_ddot = out[Q_DDOT, i] - refs[1, i]
        big_a = kappa2 / kappa1
        r = out[N_DOT, i] - kappa2 * qt_dot
        small_a = v[i] + r / kappa1
        eta_dot = (theta_dot[i] - small_a) / big_a
        kappa2_dot = slope2 * (eta_dot - qt_dot)
        big_a_dot = (kappa2_dot * kappa1 - kappa2 * kappa1_dot) / kappa1**2
        r_dot = out[N_DDOT, i] - kappa2_dot * qt_dot - kappa2 * qt_ddot
        small_a_dot = out[Q_DDOT, i] + r_dot / kappa1 - r * kappa1_dot / kappa1**2
        out[QT, i] = q_tilde
        out[QT_DOT, i] = qt_dot
        out[QT_DDOT, i] = qt_ddot
        out[ETA, i] = eta
        out[ETA_DOT, i] = eta_dot
        out[A, i] = big_a
        out[A_DOT, i] = big_a_dot
        out[SA, i] = small_a
        out[SA_DOT, i] = small_a_dot
        out[U, i] = (
            motor_inertia[i] * small_a_dot + psi - (psi2 + kd[i] * eta_dot + kp[i] * eta) / big_a
        )


@jit
def law(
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
    """All EspTerms fields into their rows of ``out`` (ROWS, n): :meth:`EspLaw.evaluate`.

    ``motor_inertia, kp, kd``: the diagonals of B, K_P, K_D; ``q_d`` is read
    in tracking mode only.
    Returns a status code.
    """
    status = terms(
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
    if status != OK:
        return status
    law_from_terms(k0, a, linear, motor_inertia, kp, kd, tracking, q, v, theta_dot, q_d, refs, out)
    return OK


# Bits of gather_references's result: a non-finite entry on the reference of order k
# (bit k - 1, k = 1..4), on link_state, motor_state or the position reference.
BAD_REFERENCES = 0b1111
BAD_LINK = 1 << 4
BAD_MOTOR = 1 << 5
BAD_POSITION = 1 << 6


@jit
def gather_references(x, m, q_d, r1, r2, r3, r4, references):
    """Copies q_d', q_d'', q_d''', q_d'''' into the rows of ``references`` (4, n).

    Returns the bits of the inputs with a non-finite entry (BAD_*).
    """
    n = references.shape[1]
    for i in range(n):
        references[0, i] = r1[i]
        references[1, i] = r2[i]
        references[2, i] = r3[i]
        references[3, i] = r4[i]
    bad = 0
    for k in range(4):
        for i in range(n):
            if not math.isfinite(references[k, i]):
                bad |= 1 << k
                break
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            bad |= BAD_LINK
            break
    for i in range(m.shape[0]):
        if not math.isfinite(m[i]):
            bad |= BAD_MOTOR
            break
    for i in range(q_d.shape[0]):
        if not math.isfinite(q_d[i]):
            bad |= BAD_POSITION
            break
    return bad


# The cache of these kernels holds the machine code of the kernels they call in other files.
cache_keyed_on((center,), chain, linalg)
cache_keyed_on((link_model, acceleration_and_jerk, terms, law), chain, linalg, springs)
cache_keyed_on((reference_terms,), chain)
cache_keyed_on((law_from_terms,), springs)
