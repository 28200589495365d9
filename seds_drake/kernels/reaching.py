"""One control tick of the reaching controller as one compiled call.

:func:`controller_step` composes the kernels of the other modules in the
order of the modular diagram (``seds_drake.diagrams.reaching``), so that its
torque is the modular chain's to round-off:

1. the link model (:func:`seds_drake.kernels.esp.link_model`): q'', q''' as the
   LinkDerivativeEstimator gives them, and the parts of the ESP terms that do not
   depend on the references (computed once, used by steps 6 and 7);
2. the TCP pose and Jacobian from the chain's joint rotations
   (:func:`seds_drake.kernels.kinematics.tcp_from_rotations` on the link model's joint
   rotations, as TcpPose and the mapper do from q);
3. SEDS derivatives at xi = x - target + x*, time-scaled by the optional speed
   limit and the optional acceleration and jerk bounds
   (:func:`seds_drake.kernels.speed_limit.bounded_point_derivatives`) or, with
   obstacles, those of the modulated flow (:func:`obstacle_derivatives`), and the
   QuatDS angular velocity (world frame) for the pose task;
4. ramp-up factors min(1, rho_k t) per order (5.10);
5. the null-space PD (5.6)-(5.9) plus the optional link-clearance velocity
   (:func:`seds_drake.kernels.link_clearance.clearance_derivatives`), ramped up
   like the task references, and the joint-limit weights;
6. J', J'', J''' along the measured motion and the mapping (5.1)-(5.5)
   (:func:`seds_drake.kernels.mapping.map_references`), then the optional joint
   speed limit (:func:`seds_drake.kernels.speed_limit.joint_time_scaling`);
7. the ESP+ law (:func:`seds_drake.kernels.esp.reference_terms` and
   :func:`~seds_drake.kernels.esp.law_from_terms`, the rest of
   :func:`~seds_drake.kernels.esp.law` after the link model of step 1) and the
   torque limits.

Everything it computes on the way is written to one ``signals`` row (the
layout is :class:`seds_drake.control.reaching_controller.SignalLayout`), so a run
can log it without recomputing.  ``tests/test_kernels.py`` compares each
kernel here with the numpy code of the system it replaces, and
``tests/test_reaching_controller.py`` the whole tick with the modular diagram.
"""

from __future__ import annotations

import math

import numpy as np

from seds_drake.kernels import cache_keyed_on, chain, esp, jit, kinematics, linalg, mapping, springs
from seds_drake.kernels import link_clearance as clearance_kernels
from seds_drake.kernels import modulation as modulation_kernels
from seds_drake.kernels import quatds as quatds_kernels
from seds_drake.kernels import seds as seds_kernels
from seds_drake.kernels import speed_limit as speed_limit_kernels
from seds_drake.kernels.esp import (
    Q_DDDOT,
    Q_DDOT,
    U,
    law_from_terms,
    link_model,
    reference_terms,
)
from seds_drake.kernels.kinematics import (
    rotation_to_quaternion,
    serial_derivatives,
    tcp_from_rotations,
)
from seds_drake.kernels.mapping import map_references
from seds_drake.kernels.quatds import angular_velocity_toward
from seds_drake.kernels.speed_limit import bounded_point_derivatives, joint_time_scaling

__all__ = [
    "controller_step",
    "obstacle_derivatives",
    "joint_limit_weights",
    "null_space_references",
    "pack_step_arguments",
    "packed_step",
]


@jit
def null_space_references(q, v, q_ddot, q_dddot, stiffness, damping, nominal, max_speed, order,
                          out):
    """Null-space motion (5.6) and its derivatives into ``out`` (>= order, n).

    v_null = K (q_nom - q) - D q', then -K q' - D q'', -K q'' - D q''', and
    -K q''' for the snap (q'''' taken as zero, as in NullSpacePD).  With a finite
    ``max_speed`` c (rad/s) the pull p = K (q_nom - q) is saturated per joint,
    ``c phi(p / c)`` with ``phi(u) = u / sqrt(1 + u^2)``, and its derivatives follow
    by the chain rule (Faa di Bruno to the third order); inf: (5.6) as printed.
    """
    n = q.shape[0]
    for i in range(n):
        k = stiffness[i]
        d = damping[i]
        p0 = k * (nominal[i] - q[i])
        if max_speed == np.inf:
            out[0, i] = p0 - d * v[i]
            if order > 1:
                out[1, i] = -k * v[i] - d * q_ddot[i]
            if order > 2:
                out[2, i] = -k * q_ddot[i] - d * q_dddot[i]
            if order > 3:
                out[3, i] = -k * q_dddot[i]
            continue
        c = max_speed
        u = p0 / c
        w = 1.0 / (1.0 + u * u)
        root = np.sqrt(w)
        f1 = w * root  # phi'(u) = (1 + u^2)^(-3/2)
        f2 = -3.0 * u * w * f1  # phi''(u)
        f3 = (12.0 * u * u - 3.0) * w * w * f1  # phi'''(u)
        p1 = -k * v[i]
        out[0, i] = c * u * root - d * v[i]
        if order > 1:
            out[1, i] = f1 * p1 - d * q_ddot[i]
        if order > 2:
            p2 = -k * q_ddot[i]
            out[2, i] = f2 * p1 * p1 / c + f1 * p2 - d * q_dddot[i]
        if order > 3:
            p2 = -k * q_ddot[i]
            p3 = -k * q_dddot[i]
            out[3, i] = f3 * p1 * p1 * p1 / (c * c) + 3.0 * f2 * p1 * p2 / c + f1 * p3


@jit
def joint_limit_weights(q, lower, upper, buffer, floor, out):
    """``seds_drake.control.reference_mapping.joint_limit_weights`` into ``out`` (n,)."""
    for i in range(q.shape[0]):
        dist = min(q[i] - lower[i], upper[i] - q[i])
        t = min(max(dist / buffer, 0.0), 1.0)
        out[i] = floor + (1.0 - floor) * t * t * (3.0 - 2.0 * t)


# Rows of the per-joint table of controller_step
# (JointTable in seds_drake.control.reaching_controller).
K0, SPRING_A, DAMPING, MOTOR_INERTIA, KP, KD, TORQUE_LIMIT = 0, 1, 2, 3, 4, 5, 6
NS_STIFFNESS, NS_DAMPING, NS_NOMINAL, LOWER, UPPER, JOINT_SPEED = 7, 8, 9, 10, 11, 12
JOINT_ROWS = 13
# Entries of its scalar and flag vectors.
H, TWICE_RATIO, SCALE, QUATDS_DT, RAMP_START, LIMIT_BUFFER, LIMIT_FLOOR = 0, 1, 2, 3, 4, 5, 6
EPSILON, MAX_SPEED, MAX_REFERENCE_SPEED = 7, 8, 9
OBSTACLE_RHO, OBSTACLE_CUTOFF = 10, 11
MAX_REFERENCE_ACCELERATION, MAX_REFERENCE_JERK = 12, 13  # inf: unbounded
CLEARANCE_GAIN, CLEARANCE_INFLUENCE, CLEARANCE_STEP = 14, 15, 16  # the link-clearance task
NS_MAX_SPEED = 17  # the null-space pull's saturation, rad/s (inf: the linear PD (5.6))
OBSTACLE_SPEED = 18  # the speed limit on a grown obstacle surface, m/s (inf: MAX_REFERENCE_SPEED)
SCALARS = 19
MODAL, LIMITED, POSE, RAMP, NULL_SPACE, WEIGHTED, DERIVATIVE_FORM = 0, 1, 2, 3, 4, 5, 6
COMPUTED_ORDERS, REFERENCE_ORDERS, JOINT_LIMITED = 7, 8, 9
OBSTACLES = 10  # the number of obstacles (0: the flow is not modulated)
# the link-clearance task's spheres and obstacles (0: no clearance velocity)
LINK_SPHERES, CLEARANCE_OBSTACLES = 11, 12
FLAGS = 13
#: Columns of the obstacle table (one row per obstacle, ObstacleField.packed's arrays in the
#: robot = world frame): centre (3), R row by row (9), semi-axes (3), attractor size, kind, p.
OBSTACLE_CENTRE, OBSTACLE_ROT, OBSTACLE_AXES, OBSTACLE_SIZE = 0, 3, 12, 15
OBSTACLE_KIND, OBSTACLE_POWER = 16, 17
OBSTACLE_COLUMNS = 18


@jit
def obstacle_derivatives(xi, K, scale, v_max, v_surface, rho, cutoff, target, attractor, table,
                         mu, prec, A, b, log_norm, out):  # fmt: skip
    """The modulated flow's derivatives (K, 3) at the model point ``xi`` into ``out``.

    ``table`` (N, OBSTACLE_COLUMNS) holds the obstacles in the world frame; their
    centres go to model coordinates as ``xi`` does (centre - target + x*), so the
    obstacles stay put when the target moves (ObstacleModulationSystem's rule).
    """
    N = table.shape[0]
    kind = np.empty(N, dtype=np.int64)
    power = np.empty(N, dtype=np.int64)
    centre = np.empty((N, 3))
    rot = np.empty((N, 3, 3))
    axes = np.empty((N, 3))
    size = np.empty(N)
    for o in range(N):
        kind[o] = int(table[o, OBSTACLE_KIND])
        power[o] = int(table[o, OBSTACLE_POWER])
        size[o] = table[o, OBSTACLE_SIZE]
        for i in range(3):
            centre[o, i] = table[o, OBSTACLE_CENTRE + i] - target[i] + attractor[i]
            axes[o, i] = table[o, OBSTACLE_AXES + i]
            for m in range(3):
                rot[o, i, m] = table[o, OBSTACLE_ROT + 3 * i + m]
    modulation_kernels.point_derivatives(
        xi, K, scale, v_max, v_surface, mu, prec, A, b, log_norm,
        kind, centre, rot, axes, power, size, attractor, rho, cutoff, out,
    )  # fmt: skip


#: Status codes of controller_step besides the ESP kernels': a link speed reached the
#: limit, an input was not finite (both before any work), the torque was not finite.
SPEED_EXCEEDED = 100
NOT_FINITE_INPUT = 101
NOT_FINITE_TORQUE = 102


@jit
def controller_step(
    t,
    inputs,
    params,
    dof,
    gravity,
    R_LT,
    p_LT,
    linear,
    joints,
    scalars,
    flags,
    binom,
    attractor,
    mu,
    prec,
    A,
    b,
    log_norm,
    binom_seds,
    q_att,
    q_means,
    q_chol_inv,
    q_log_norm,
    q_mats,
    rates,
    obstacle_table,
    link_clearance,
    signals,
    offsets,
    terms_out,
):
    """u into ``signals[offsets[0]:]`` and every intermediate signal into ``signals``.

    ``inputs`` = [q; q'; theta; theta'; target (3); target orientation (4, the
    pose task only)], as the ReachingControllerSystem's one input port carries
    them; ``joints`` (JOINT_ROWS,
    n), ``scalars`` (SCALARS,) and ``flags`` (FLAGS,) hold the settings (the
    row and entry names above); ``linear`` (n,) the springs' kind.
    ``obstacle_table`` (flags[OBSTACLES], OBSTACLE_COLUMNS): the obstacles the
    flow is modulated around (:func:`obstacle_derivatives`).
    ``link_clearance`` (flat): the link-clearance task's sphere rows
    (flags[LINK_SPHERES], 5) then its obstacle rows (flags[CLEARANCE_OBSTACLES], 16)
    (:mod:`seds_drake.control.link_clearance`); its velocity and derivatives are
    added to the null-space PD's before the ramp-up.
    ``offsets`` (12,) int64: where u, tcp_position, tcp_velocity,
    tcp_orientation, link_acceleration, link_jerk, cartesian references
    (computed_orders, m), joint references (computed_orders, n), the
    saturation flags (n), the link state, the motor state and the motor velocity
    reference start in
    ``signals``.  ``terms_out`` (ROWS, n) is the ESP law's work array.
    Returns the ESP status code, NOT_FINITE_INPUT or SPEED_EXCEEDED (nothing
    computed), or NOT_FINITE_TORQUE.
    """
    n = dof.shape[0]
    total = 0.0
    for i in range(inputs.shape[0]):
        total += inputs[i]
    if not math.isfinite(total):
        return NOT_FINITE_INPUT
    q = inputs[:n]
    v = inputs[n : 2 * n]
    theta = inputs[2 * n : 3 * n]
    theta_dot = inputs[3 * n : 4 * n]
    target = inputs[4 * n : 4 * n + 3]
    target_orientation = inputs[4 * n + 3 :]
    for i in range(n):
        if not abs(v[i]) < scalars[MAX_SPEED]:
            return SPEED_EXCEEDED
    K = flags[COMPUTED_ORDERS]
    pose = flags[POSE] != 0
    msize = 6 if pose else 3
    k0 = joints[K0]
    a = joints[SPRING_A]
    modal = flags[MODAL] != 0
    damping = joints[DAMPING]
    h = scalars[H]
    # 1. the link model: q'', q''' (the LinkDerivativeEstimator's) and what ESP reuses
    status, rotations, g, _, d_center, v_s, rotations_s, g_s, d_side = link_model(
        params,
        dof,
        gravity,
        k0,
        a,
        linear,
        modal,
        damping,
        scalars[TWICE_RATIO],
        h,
        q,
        v,
        theta,
        theta_dot,
        terms_out,
    )
    if status != 0:
        return status
    q_ddot = terms_out[Q_DDOT]
    q_dddot = terms_out[Q_DDDOT]
    # 2. TCP pose and Jacobian
    J0 = np.empty((6, n))
    p_E = np.empty(3)
    R_WT = np.empty((3, 3))
    tcp_from_rotations(params, dof, rotations, R_LT, p_LT, J0, p_E, R_WT)
    quat = np.empty(4)
    rotation_to_quaternion(R_WT, quat)
    # 3. motion generators
    xi = np.empty(3)
    for i in range(3):
        xi[i] = p_E[i] - target[i] + attractor[i]
    seds_out = np.empty((K, 3))
    if flags[OBSTACLES] > 0:  # the flow modulated around the obstacles
        obstacle_derivatives(
            xi, K, scalars[SCALE], scalars[MAX_REFERENCE_SPEED], scalars[OBSTACLE_SPEED],
            scalars[OBSTACLE_RHO], scalars[OBSTACLE_CUTOFF], target, attractor, obstacle_table,
            mu, prec, A, b, log_norm, seds_out,
        )  # fmt: skip
    else:  # both inf: the speed limit's point_derivatives exactly
        bounded_point_derivatives(
            xi,
            K,
            scalars[SCALE],
            scalars[MAX_REFERENCE_SPEED],
            scalars[MAX_REFERENCE_ACCELERATION],
            scalars[MAX_REFERENCE_JERK],
            mu,
            prec,
            A,
            b,
            log_norm,
            binom_seds,
            seds_out,
        )
    cart = np.zeros((K, msize))
    r_lin = 3 if pose else 0
    for k in range(K):
        for i in range(3):
            cart[k, r_lin + i] = seds_out[k, i]
    if pose:
        omega = np.empty(3)
        angular_velocity_toward(
            quat,
            target_orientation,
            True,
            True,
            q_att,
            q_means,
            q_chol_inv,
            q_log_norm,
            q_mats,
            scalars[QUATDS_DT],
            omega,
        )
        for i in range(3):
            cart[0, i] = omega[i]
    # 4. ramp-up (5.10)
    ramp = flags[RAMP] != 0
    psi = np.ones(K)
    if ramp:
        for k in range(K):
            psi[k] = min(1.0, max(0.0, rates[k] * (t - scalars[RAMP_START])))
            for i in range(msize):
                cart[k, i] *= psi[k]
    # 5. null space and joint-limit weights
    null_space = flags[NULL_SPACE] != 0
    null = np.zeros((K, n))
    if null_space:
        null_space_references(
            q,
            v,
            q_ddot,
            q_dddot,
            joints[NS_STIFFNESS],
            joints[NS_DAMPING],
            joints[NS_NOMINAL],
            scalars[NS_MAX_SPEED],
            K,
            null,
        )
        n_spheres = flags[LINK_SPHERES]
        n_clear = flags[CLEARANCE_OBSTACLES]
        if n_spheres > 0 and n_clear > 0:
            # 5b. the link-clearance velocity and its time derivatives (stencils), added
            rates = np.empty((3, n))
            for i in range(n):
                rates[0, i] = v[i]
                rates[1, i] = q_ddot[i]
                rates[2, i] = q_dddot[i]
            clear = np.zeros((K, n))
            clearance_kernels.clearance_derivatives(
                params, dof, q, rates, K,
                link_clearance[: 5 * n_spheres].reshape((n_spheres, 5)),
                link_clearance[5 * n_spheres :].reshape((n_clear, 16)),
                scalars[CLEARANCE_GAIN], scalars[CLEARANCE_INFLUENCE], scalars[CLEARANCE_STEP],
                clear,
            )  # fmt: skip
            for k in range(K):
                for i in range(n):
                    null[k, i] += clear[k, i]
        if ramp:
            # Ramped like the task references: at t = 0 a start near a joint limit would
            # otherwise get the weighted projector's null-space motion as a step.
            for k in range(K):
                for i in range(n):
                    null[k, i] *= psi[k]
    weighted = flags[WEIGHTED] != 0
    weights = np.ones(n)
    if weighted:
        joint_limit_weights(
            q, joints[LOWER], joints[UPPER], scalars[LIMIT_BUFFER], scalars[LIMIT_FLOOR], weights
        )
    # 6. J^(k) along the measured motion, then (5.1)-(5.5)
    link_rates = np.empty((max(K - 1, 1), n))
    for i in range(n):
        link_rates[0, i] = v[i]
        if K > 2:
            link_rates[1, i] = q_ddot[i]
        if K > 3:
            link_rates[2, i] = q_dddot[i]
    Jd = serial_derivatives(J0, dof, link_rates, K - 1, binom)
    r0 = 0 if pose else 3
    joint = map_references(
        Jd,
        r0,
        cart,
        null,
        null_space,
        scalars[EPSILON],
        flags[DERIVATIVE_FORM] != 0,
        binom,
        weights,
        weighted,
    )
    if flags[JOINT_LIMITED] != 0:
        # 6b. the joint speed limit: the joint reference curve slowed by a time scaling
        joint_time_scaling(joint, K, joints[JOINT_SPEED], joint)
    # 7. ESP+ (velocity mode) with the orders that reach the controller
    refs = np.zeros((4, n))
    for k in range(flags[REFERENCE_ORDERS]):
        for i in range(n):
            refs[k, i] = joint[k, i]
    reference_terms(
        params,
        dof,
        gravity,
        modal,
        damping,
        h,
        v,
        refs,
        terms_out,
        rotations,
        g,
        d_center,
        v_s,
        rotations_s,
        g_s,
        d_side,
    )
    law_from_terms(
        k0,
        a,
        linear,
        joints[MOTOR_INERTIA],
        joints[KP],
        joints[KD],
        False,
        q,
        v,
        theta_dot,
        q,
        refs,
        terms_out,
    )
    # signals
    o = offsets
    limited = flags[LIMITED] != 0
    total = 0.0
    for i in range(n):
        total += terms_out[U, i]
    if not math.isfinite(total):
        return NOT_FINITE_TORQUE
    for i in range(n):
        u = terms_out[U, i]
        saturated = 0.0
        if limited:
            limit = joints[TORQUE_LIMIT, i]
            if u > limit:
                u = limit
                saturated = 1.0
            elif u < -limit:
                u = -limit
                saturated = 1.0
        signals[o[0] + i] = u
        signals[o[8] + i] = saturated
        signals[o[4] + i] = q_ddot[i]
        signals[o[5] + i] = q_dddot[i]
        signals[o[9] + i] = q[i]
        signals[o[9] + n + i] = v[i]
        signals[o[10] + i] = theta[i]
        signals[o[10] + n + i] = theta_dot[i]
        signals[o[11] + i] = terms_out[esp.SA, i]  # ESP's motor velocity reference a (2.5)
    for i in range(3):
        signals[o[1] + i] = p_E[i]
        acc = 0.0
        for c in range(n):
            acc += J0[3 + i, c] * v[c]
        signals[o[2] + i] = acc
    for i in range(4):
        signals[o[3] + i] = quat[i]
    for k in range(K):
        for i in range(msize):
            signals[o[6] + k * msize + i] = cart[k, i]
        for i in range(n):
            signals[o[7] + k * n + i] = joint[k, i]
    return 0


# The arguments of controller_step between ``inputs`` and ``signals`` in packed_step's two
# vectors: the float arrays, in this order, and the integer ones.
FLOAT_ARGUMENTS = (
    "params", "gravity", "R_LT", "p_LT", "joints", "scalars", "binom", "attractor", "mu",
    "prec", "A", "b", "log_norm", "binom_seds", "q_att", "q_means", "q_chol_inv",
    "q_log_norm", "q_mats", "rates", "obstacle_table", "link_clearance",
)  # fmt: skip
INT_ARGUMENTS = ("dof", "flags", "offsets", "linear")
N_OFFSETS = 12
# ints = [n, K (SEDS), K (QuatDS), binom_seds's side, the float blocks' starts (one more
# than blocks), dof (n), flags (FLAGS), offsets (N_OFFSETS), linear (n, 0 or 1)]
_HEADER = 4 + len(FLOAT_ARGUMENTS) + 1


def pack_step_arguments(arguments: dict) -> tuple[np.ndarray, np.ndarray, dict]:
    """controller_step's arguments (by name) as packed_step's ``floats`` and ``ints``.

    One call with six arguments instead of 28: the dispatch of a compiled
    call costs about 60 ns per argument.  Returns ``(floats, ints, views)``,
    ``views`` the same arrays by name as views into the two vectors, which is
    what a later change of a setting must write to.
    """
    n = arguments["dof"].shape[0]
    k = arguments["mu"].shape[0]
    kq = arguments["q_means"].shape[0]
    blocks = [np.ascontiguousarray(arguments[name], dtype=float) for name in FLOAT_ARGUMENTS]
    starts = np.cumsum([0] + [b.size for b in blocks])
    floats = np.concatenate([b.ravel() for b in blocks])
    side = arguments["binom_seds"].shape[0]
    ints = np.concatenate(
        [
            [n, k, kq, side],
            starts,
            np.asarray(arguments["dof"], dtype=np.int64),
            np.asarray(arguments["flags"], dtype=np.int64),
            np.asarray(arguments["offsets"], dtype=np.int64),
            np.asarray(arguments["linear"], dtype=np.int64),
        ]
    ).astype(np.int64)
    if ints[_HEADER + n + FLAGS : _HEADER + n + FLAGS + N_OFFSETS].size != N_OFFSETS:
        raise ValueError(f"controller_step takes {N_OFFSETS} offsets")
    views = {
        name: floats[starts[i] : starts[i + 1]].reshape(blocks[i].shape)
        for i, name in enumerate(FLOAT_ARGUMENTS)
    }
    at = _HEADER
    for name, size in (("dof", n), ("flags", FLAGS), ("offsets", N_OFFSETS), ("linear", n)):
        views[name] = ints[at : at + size]
        at += size
    return floats, ints, views


@jit
def packed_step(t, inputs, floats, ints, signals, terms_out):
    """:func:`controller_step` on the arguments :func:`pack_step_arguments` packed."""
    n, k, kq, side = ints[0], ints[1], ints[2], ints[3]
    s = ints[4:_HEADER]
    at = _HEADER
    dof = ints[at : at + n]
    flags = ints[at + n : at + n + FLAGS]
    offsets = ints[at + n + FLAGS : at + n + FLAGS + N_OFFSETS]
    linear = ints[at + n + FLAGS + N_OFFSETS : at + 2 * n + FLAGS + N_OFFSETS]
    return controller_step(
        t,
        inputs,
        floats[s[0] : s[1]].reshape((n, chain.N_PARAMS)),
        dof,
        floats[s[1] : s[2]],
        floats[s[2] : s[3]].reshape((3, 3)),
        floats[s[3] : s[4]],
        linear,
        floats[s[4] : s[5]].reshape((JOINT_ROWS, n)),
        floats[s[5] : s[6]],
        flags,
        floats[s[6] : s[7]].reshape((4, 4)),
        floats[s[7] : s[8]],
        floats[s[8] : s[9]].reshape((k, 3)),
        floats[s[9] : s[10]].reshape((k, 3, 3)),
        floats[s[10] : s[11]].reshape((k, 3, 3)),
        floats[s[11] : s[12]].reshape((k, 3)),
        floats[s[12] : s[13]],
        floats[s[13] : s[14]].reshape((side, side)),
        floats[s[14] : s[15]],
        floats[s[15] : s[16]].reshape((kq, 4)),
        floats[s[16] : s[17]].reshape((kq, 3, 3)),
        floats[s[17] : s[18]],
        floats[s[18] : s[19]].reshape((kq, 3, 3)),
        floats[s[19] : s[20]],
        floats[s[20] : s[21]].reshape((flags[OBSTACLES], OBSTACLE_COLUMNS)),
        floats[s[21] : s[22]],
        signals,
        offsets,
        terms_out,
    )


# The cache of these kernels holds the machine code of the kernels they call in other files.
cache_keyed_on((obstacle_derivatives,), modulation_kernels)
cache_keyed_on(
    (controller_step, packed_step),
    chain,
    clearance_kernels,
    esp,
    kinematics,
    linalg,
    mapping,
    modulation_kernels,
    quatds_kernels,
    seds_kernels,
    speed_limit_kernels,
    springs,
)
