"""Rigid-body dynamics of a serial chain of revolute joints: compiled loops and numpy references.

The kernels of :mod:`seds_drake.arm.dynamics` (:class:`~seds_drake.arm.dynamics.ChainDynamics`
packs a plant's parameters for them), all in generalized forces, N m:

- ``inverse_dynamics(params, dof, gravity, q, v, vdot, with_gravity)``:
  ``M(q) vdot + C(q, v) v`` (``+ g(q)``) by the recursive Newton-Euler
  algorithm (RNEA);
- ``mass_matrix(params, dof, q)``: ``M(q)`` by the composite-rigid-body
  algorithm (CRBA);
- ``bias_term(params, dof, q, v)``: ``C(q, v) v``; ``gravity_term(params,
  dof, gravity, q)``: ``g(q)``; special cases of the RNEA;
- ``joint_rotations(params, dof, q)``: the joint rotations, which ``rnea``
  and ``crba`` take in place of ``q`` so that several evaluations at one
  ``q`` share them (the same results, bit for bit);
- ``checked_*``: the entry points of ChainDynamics, with the finiteness
  checks of the inputs in the same compiled call.

``inverse_dynamics_numpy``, ``mass_matrix_numpy``, ``bias_term_numpy`` and
``gravity_numpy`` are the same algorithms in 6x6 spatial algebra
(Featherstone's textbook form): the kernels' independent reference.

The kernels' inputs
-------------------
``params`` of shape (n, N_PARAMS), one row per moving joint, root first
(``PARAM_COLUMNS`` names the columns); ``dof`` (n,) int64, the velocity
(= position) index of each row's joint in the plant's vectors; ``gravity``
(3,), the gravity vector in world, m/s^2.  ``q``, ``v``, ``vdot`` are in the
plant's order (rad, rad/s, rad/s^2).  Row ``i`` describes the moving body
``i``, whose frame is the joint's child-side frame ``M_i`` (its origin is on
the joint axis):

- ``R_PF`` (9, row-major), ``p_PF`` (3, m): pose of the joint's parent-side
  frame ``F_i`` in the frame of body ``i - 1`` (``M_{i-1}``; the world frame
  for ``i = 0``); the joint rotates ``M_i`` about ``axis`` relative to
  ``F_i`` by ``q``: ``R_FM = exp(q [axis]x)``, ``p_FM = 0``;
- ``axis`` (3): the unit joint axis, in ``F_i`` (= in ``M_i``);
- ``mass`` (kg), ``first_moment`` (3, kg m: mass times the position of the
  centre of mass from ``M_i``'s origin, in ``M_i``), ``inertia`` (9,
  row-major, kg m^2: rotational inertia about ``M_i``'s origin, in ``M_i``)
  of all bodies lumped into body ``i``;
- ``gravity_mass``, ``gravity_first_moment``: the same mass and first
  moment counting only the bodies on which gravity acts;
- ``reflected_inertia`` (kg m^2).
"""

from __future__ import annotations

from math import cos, sin

import numpy as np

from seds_drake.kernels import cache_keyed_on, jit, linalg
from seds_drake.kernels.linalg import all_finite

__all__ = [
    "N_PARAMS",
    "PARAM_COLUMNS",
    "backward_pass",
    "bias_term",
    "bias_term_numpy",
    "checked_bias_term",
    "checked_gravity_term",
    "checked_inverse_dynamics",
    "checked_mass_matrix",
    "crba",
    "gravity_forces",
    "gravity_numpy",
    "gravity_term",
    "inverse_dynamics",
    "inverse_dynamics_numpy",
    "joint_rotations",
    "mass_matrix",
    "mass_matrix_numpy",
    "rnea",
    "rnea_bilinear",
]

#: Columns of the packed parameter rows (module docstring).
PARAM_COLUMNS: dict[str, slice] = {
    "R_PF": slice(0, 9),
    "p_PF": slice(9, 12),
    "axis": slice(12, 15),
    "mass": slice(15, 16),
    "first_moment": slice(16, 19),
    "inertia": slice(19, 28),
    "gravity_mass": slice(28, 29),
    "gravity_first_moment": slice(29, 32),
    "reflected_inertia": slice(32, 33),
}

#: Number of columns of the packed parameters.
N_PARAMS = 33

# Column offsets used by the kernels (numba reads them as compile-time constants).
_R = 0
_P = 9
_AX = 12
_M = 15
_H = 16
_I = 19
_MG = 28
_HG = 29
_REFL = 32


# ----------------------------------------------------------- compiled kernels
#
# Plain loops over the chain with 3-vectors as scalars: a serial chain needs
# no tree bookkeeping, the forward pass carries the parent's motion in local
# variables, and the backward pass carries the force transmitted to the
# parent.  Spatial vectors are [angular; linear] in the moving body's frame
# M_i about its origin; accelerations are spatial (Featherstone's), not
# classical.


@jit
def joint_rotations(params, dof, q):
    """``R_PM`` of every joint, shape (n, 3, 3): M_i's orientation in the parent frame."""
    n = params.shape[0]
    out = np.empty((n, 3, 3))
    for i in range(n):
        angle = q[dof[i]]
        c = cos(angle)
        s = sin(angle)
        t = 1.0 - c
        x = params[i, _AX]
        y = params[i, _AX + 1]
        z = params[i, _AX + 2]
        # Rodrigues: R_FM = c 1 + s [axis]x + t axis axis^T
        f00 = c + t * x * x
        f01 = t * x * y - s * z
        f02 = t * x * z + s * y
        f10 = t * x * y + s * z
        f11 = c + t * y * y
        f12 = t * y * z - s * x
        f20 = t * x * z - s * y
        f21 = t * y * z + s * x
        f22 = c + t * z * z
        for r in range(3):
            p0 = params[i, _R + 3 * r]
            p1 = params[i, _R + 3 * r + 1]
            p2 = params[i, _R + 3 * r + 2]
            out[i, r, 0] = p0 * f00 + p1 * f10 + p2 * f20
            out[i, r, 1] = p0 * f01 + p1 * f11 + p2 * f21
            out[i, r, 2] = p0 * f02 + p1 * f12 + p2 * f22
    return out


@jit
def inverse_dynamics(params, dof, gravity, q, v, vdot, with_gravity):
    """``M(q) vdot + C(q, v) v`` (``+ g(q)`` if ``with_gravity``), shape (n,), N m.

    RNEA; see the module docstring for the arguments.  The reflected rotor
    inertia enters as ``reflected_inertia * vdot``.
    """
    return rnea(params, dof, gravity, joint_rotations(params, dof, q), v, vdot, with_gravity)


@jit
def rnea(params, dof, gravity, R, v, vdot, with_gravity):
    """:func:`inverse_dynamics` with the joint rotations ``R = joint_rotations(params, dof, q)``.

    Several evaluations at one q (other v, vdot) can share R.
    """
    n = params.shape[0]
    f, tau = _forces_and_torques(n, v.shape[0])
    # Parent motion in the parent's frame: angular velocity w, linear velocity u of
    # its origin, spatial acceleration (dw, du), and the gravity vector gv.
    w0 = w1 = w2 = 0.0
    u0 = u1 = u2 = 0.0
    dw0 = dw1 = dw2 = 0.0
    du0 = du1 = du2 = 0.0
    gv0, gv1, gv2 = gravity[0], gravity[1], gravity[2]
    for i in range(n):
        k = dof[i]
        qd = v[k]
        qdd = vdot[k]
        r0, r1, r2 = params[i, _P], params[i, _P + 1], params[i, _P + 2]
        a0, a1, a2 = params[i, _AX], params[i, _AX + 1], params[i, _AX + 2]
        # Shift the linear parts to the joint origin (parent frame): u + w x r, du + dw x r.
        s0 = u0 + w1 * r2 - w2 * r1
        s1 = u1 + w2 * r0 - w0 * r2
        s2 = u2 + w0 * r1 - w1 * r0
        t0 = du0 + dw1 * r2 - dw2 * r1
        t1 = du1 + dw2 * r0 - dw0 * r2
        t2 = du2 + dw0 * r1 - dw1 * r0
        # Re-express in M_i (x_M = R_PM^T x_P) and add the joint's motion.
        Ri = R[i]
        nw0 = Ri[0, 0] * w0 + Ri[1, 0] * w1 + Ri[2, 0] * w2 + a0 * qd
        nw1 = Ri[0, 1] * w0 + Ri[1, 1] * w1 + Ri[2, 1] * w2 + a1 * qd
        nw2 = Ri[0, 2] * w0 + Ri[1, 2] * w1 + Ri[2, 2] * w2 + a2 * qd
        nu0 = Ri[0, 0] * s0 + Ri[1, 0] * s1 + Ri[2, 0] * s2
        nu1 = Ri[0, 1] * s0 + Ri[1, 1] * s1 + Ri[2, 1] * s2
        nu2 = Ri[0, 2] * s0 + Ri[1, 2] * s1 + Ri[2, 2] * s2
        j0, j1, j2 = a0 * qd, a1 * qd, a2 * qd
        # a_i = X a_p + s qdd + v_i x (s qd)
        ndw0 = Ri[0, 0] * dw0 + Ri[1, 0] * dw1 + Ri[2, 0] * dw2 + a0 * qdd + nw1 * j2 - nw2 * j1
        ndw1 = Ri[0, 1] * dw0 + Ri[1, 1] * dw1 + Ri[2, 1] * dw2 + a1 * qdd + nw2 * j0 - nw0 * j2
        ndw2 = Ri[0, 2] * dw0 + Ri[1, 2] * dw1 + Ri[2, 2] * dw2 + a2 * qdd + nw0 * j1 - nw1 * j0
        ndu0 = Ri[0, 0] * t0 + Ri[1, 0] * t1 + Ri[2, 0] * t2 + nu1 * j2 - nu2 * j1
        ndu1 = Ri[0, 1] * t0 + Ri[1, 1] * t1 + Ri[2, 1] * t2 + nu2 * j0 - nu0 * j2
        ndu2 = Ri[0, 2] * t0 + Ri[1, 2] * t1 + Ri[2, 2] * t2 + nu0 * j1 - nu1 * j0
        ngv0 = Ri[0, 0] * gv0 + Ri[1, 0] * gv1 + Ri[2, 0] * gv2
        ngv1 = Ri[0, 1] * gv0 + Ri[1, 1] * gv1 + Ri[2, 1] * gv2
        ngv2 = Ri[0, 2] * gv0 + Ri[1, 2] * gv1 + Ri[2, 2] * gv2
        w0, w1, w2 = nw0, nw1, nw2
        u0, u1, u2 = nu0, nu1, nu2
        dw0, dw1, dw2 = ndw0, ndw1, ndw2
        du0, du1, du2 = ndu0, ndu1, ndu2
        gv0, gv1, gv2 = ngv0, ngv1, ngv2
        # Spatial inertia about M_i's origin: I [w; u] = [I_o w + h x u; m u - h x w].
        m = params[i, _M]
        h0, h1, h2 = params[i, _H], params[i, _H + 1], params[i, _H + 2]
        I00, I01, I02 = params[i, _I], params[i, _I + 1], params[i, _I + 2]
        I10, I11, I12 = params[i, _I + 3], params[i, _I + 4], params[i, _I + 5]
        I20, I21, I22 = params[i, _I + 6], params[i, _I + 7], params[i, _I + 8]
        # Momentum I v.
        pn0 = I00 * w0 + I01 * w1 + I02 * w2 + h1 * u2 - h2 * u1
        pn1 = I10 * w0 + I11 * w1 + I12 * w2 + h2 * u0 - h0 * u2
        pn2 = I20 * w0 + I21 * w1 + I22 * w2 + h0 * u1 - h1 * u0
        pf0 = m * u0 - (h1 * w2 - h2 * w1)
        pf1 = m * u1 - (h2 * w0 - h0 * w2)
        pf2 = m * u2 - (h0 * w1 - h1 * w0)
        # f = I a + v x* (I v), v x* [n; f] = [w x n + u x f; w x f].
        fn0 = I00 * dw0 + I01 * dw1 + I02 * dw2 + h1 * du2 - h2 * du1
        fn1 = I10 * dw0 + I11 * dw1 + I12 * dw2 + h2 * du0 - h0 * du2
        fn2 = I20 * dw0 + I21 * dw1 + I22 * dw2 + h0 * du1 - h1 * du0
        ff0 = m * du0 - (h1 * dw2 - h2 * dw1)
        ff1 = m * du1 - (h2 * dw0 - h0 * dw2)
        ff2 = m * du2 - (h0 * dw1 - h1 * dw0)
        fn0 += w1 * pn2 - w2 * pn1 + u1 * pf2 - u2 * pf1
        fn1 += w2 * pn0 - w0 * pn2 + u2 * pf0 - u0 * pf2
        fn2 += w0 * pn1 - w1 * pn0 + u0 * pf1 - u1 * pf0
        ff0 += w1 * pf2 - w2 * pf1
        ff1 += w2 * pf0 - w0 * pf2
        ff2 += w0 * pf1 - w1 * pf0
        if with_gravity:
            # Minus the weight [h_g x g; m_g g] of the bodies gravity acts on.
            mg = params[i, _MG]
            g0, g1, g2 = params[i, _HG], params[i, _HG + 1], params[i, _HG + 2]
            fn0 -= g1 * gv2 - g2 * gv1
            fn1 -= g2 * gv0 - g0 * gv2
            fn2 -= g0 * gv1 - g1 * gv0
            ff0 -= mg * gv0
            ff1 -= mg * gv1
            ff2 -= mg * gv2
        f[i, 0], f[i, 1], f[i, 2] = fn0, fn1, fn2
        f[i, 3], f[i, 4], f[i, 5] = ff0, ff1, ff2
    backward_pass(params, dof, R, f, vdot, tau)
    return tau


@jit
def _forces_and_torques(n, size):
    """The RNEA's body forces (n, 6) and zeroed torques (size,), one allocation."""
    work = np.empty(6 * n + size)
    tau = work[6 * n :]
    tau[:] = 0.0
    return work[: 6 * n].reshape((n, 6)), tau


@jit
def gravity_forces(params, dof, gravity, R):
    """``g(q)`` (n,), N m, at the q of the joint rotations ``R``: :func:`rnea` at rest.

    With q' = q'' = 0 only the weights remain: the gravity vector is carried
    into each body's frame and the backward pass sums the weights' torques.
    """
    n = params.shape[0]
    work = np.zeros(6 * n + 2 * dof.shape[0])
    f = work[: 6 * n].reshape((n, 6))
    size = dof.shape[0]
    tau = work[6 * n : 6 * n + size]
    rest = work[6 * n + size :]  # q'' = 0 for the reflected inertia
    gv0, gv1, gv2 = gravity[0], gravity[1], gravity[2]
    for i in range(n):
        Ri = R[i]
        ngv0 = Ri[0, 0] * gv0 + Ri[1, 0] * gv1 + Ri[2, 0] * gv2
        ngv1 = Ri[0, 1] * gv0 + Ri[1, 1] * gv1 + Ri[2, 1] * gv2
        ngv2 = Ri[0, 2] * gv0 + Ri[1, 2] * gv1 + Ri[2, 2] * gv2
        gv0, gv1, gv2 = ngv0, ngv1, ngv2
        mg = params[i, _MG]
        g0, g1, g2 = params[i, _HG], params[i, _HG + 1], params[i, _HG + 2]
        f[i, 0] = -(g1 * gv2 - g2 * gv1)
        f[i, 1] = -(g2 * gv0 - g0 * gv2)
        f[i, 2] = -(g0 * gv1 - g1 * gv0)
        f[i, 3] = -(mg * gv0)
        f[i, 4] = -(mg * gv1)
        f[i, 5] = -(mg * gv2)
    backward_pass(params, dof, R, f, rest, tau)
    return tau


@jit
def rnea_bilinear(params, dof, R, v, w, w_dot):
    """``M(q) w' + B(q; v, w)`` (n,), N m: B symmetric bilinear, B(q; v, v) = C(q, v) v.

    One pass of :func:`rnea` with two velocity sets: each product of two
    velocity-dependent quantities there (the joint-rate terms of the
    accelerations, ``v x* (I v)`` in the forces) is replaced by the mean of its
    two cross products, so the result is the polarization
    ``(rnea(v + w, 2 w') - rnea(v - w, -2 w')) / 4`` without gravity, at about
    two thirds of its cost.  ``R`` as in :func:`rnea`.
    """
    n = params.shape[0]
    f, tau = _forces_and_torques(n, v.shape[0])
    # The parent's angular and linear velocities under v (a*) and w (b*), and the
    # spatial acceleration (dw, du) of M w' + B(v, w).
    aw0 = aw1 = aw2 = au0 = au1 = au2 = 0.0
    bw0 = bw1 = bw2 = bu0 = bu1 = bu2 = 0.0
    dw0 = dw1 = dw2 = 0.0
    du0 = du1 = du2 = 0.0
    for i in range(n):
        k = dof[i]
        qa = v[k]
        qb = w[k]
        qdd = w_dot[k]
        r0, r1, r2 = params[i, _P], params[i, _P + 1], params[i, _P + 2]
        a0, a1, a2 = params[i, _AX], params[i, _AX + 1], params[i, _AX + 2]
        sa0 = au0 + aw1 * r2 - aw2 * r1
        sa1 = au1 + aw2 * r0 - aw0 * r2
        sa2 = au2 + aw0 * r1 - aw1 * r0
        sb0 = bu0 + bw1 * r2 - bw2 * r1
        sb1 = bu1 + bw2 * r0 - bw0 * r2
        sb2 = bu2 + bw0 * r1 - bw1 * r0
        t0 = du0 + dw1 * r2 - dw2 * r1
        t1 = du1 + dw2 * r0 - dw0 * r2
        t2 = du2 + dw0 * r1 - dw1 * r0
        Ri = R[i]
        naw0 = Ri[0, 0] * aw0 + Ri[1, 0] * aw1 + Ri[2, 0] * aw2 + a0 * qa
        naw1 = Ri[0, 1] * aw0 + Ri[1, 1] * aw1 + Ri[2, 1] * aw2 + a1 * qa
        naw2 = Ri[0, 2] * aw0 + Ri[1, 2] * aw1 + Ri[2, 2] * aw2 + a2 * qa
        nbw0 = Ri[0, 0] * bw0 + Ri[1, 0] * bw1 + Ri[2, 0] * bw2 + a0 * qb
        nbw1 = Ri[0, 1] * bw0 + Ri[1, 1] * bw1 + Ri[2, 1] * bw2 + a1 * qb
        nbw2 = Ri[0, 2] * bw0 + Ri[1, 2] * bw1 + Ri[2, 2] * bw2 + a2 * qb
        nau0 = Ri[0, 0] * sa0 + Ri[1, 0] * sa1 + Ri[2, 0] * sa2
        nau1 = Ri[0, 1] * sa0 + Ri[1, 1] * sa1 + Ri[2, 1] * sa2
        nau2 = Ri[0, 2] * sa0 + Ri[1, 2] * sa1 + Ri[2, 2] * sa2
        nbu0 = Ri[0, 0] * sb0 + Ri[1, 0] * sb1 + Ri[2, 0] * sb2
        nbu1 = Ri[0, 1] * sb0 + Ri[1, 1] * sb1 + Ri[2, 1] * sb2
        nbu2 = Ri[0, 2] * sb0 + Ri[1, 2] * sb1 + Ri[2, 2] * sb2
        ja0, ja1, ja2 = 0.5 * a0 * qa, 0.5 * a1 * qa, 0.5 * a2 * qa
        jb0, jb1, jb2 = 0.5 * a0 * qb, 0.5 * a1 * qb, 0.5 * a2 * qb
        # a_i = X a_p + s w'_k + (v_i^v x s w_k + v_i^w x s v_k) / 2
        ndw0 = (
            Ri[0, 0] * dw0 + Ri[1, 0] * dw1 + Ri[2, 0] * dw2 + a0 * qdd
            + (naw1 * jb2 - naw2 * jb1) + (nbw1 * ja2 - nbw2 * ja1)
        )
        ndw1 = (
            Ri[0, 1] * dw0 + Ri[1, 1] * dw1 + Ri[2, 1] * dw2 + a1 * qdd
            + (naw2 * jb0 - naw0 * jb2) + (nbw2 * ja0 - nbw0 * ja2)
        )
        ndw2 = (
            Ri[0, 2] * dw0 + Ri[1, 2] * dw1 + Ri[2, 2] * dw2 + a2 * qdd
            + (naw0 * jb1 - naw1 * jb0) + (nbw0 * ja1 - nbw1 * ja0)
        )
        ndu0 = (
            Ri[0, 0] * t0 + Ri[1, 0] * t1 + Ri[2, 0] * t2
            + (nau1 * jb2 - nau2 * jb1) + (nbu1 * ja2 - nbu2 * ja1)
        )
        ndu1 = (
            Ri[0, 1] * t0 + Ri[1, 1] * t1 + Ri[2, 1] * t2
            + (nau2 * jb0 - nau0 * jb2) + (nbu2 * ja0 - nbu0 * ja2)
        )
        ndu2 = (
            Ri[0, 2] * t0 + Ri[1, 2] * t1 + Ri[2, 2] * t2
            + (nau0 * jb1 - nau1 * jb0) + (nbu0 * ja1 - nbu1 * ja0)
        )
        aw0, aw1, aw2, au0, au1, au2 = naw0, naw1, naw2, nau0, nau1, nau2
        bw0, bw1, bw2, bu0, bu1, bu2 = nbw0, nbw1, nbw2, nbu0, nbu1, nbu2
        dw0, dw1, dw2 = ndw0, ndw1, ndw2
        du0, du1, du2 = ndu0, ndu1, ndu2
        m = params[i, _M]
        h0, h1, h2 = params[i, _H], params[i, _H + 1], params[i, _H + 2]
        I00, I01, I02 = params[i, _I], params[i, _I + 1], params[i, _I + 2]
        I10, I11, I12 = params[i, _I + 3], params[i, _I + 4], params[i, _I + 5]
        I20, I21, I22 = params[i, _I + 6], params[i, _I + 7], params[i, _I + 8]
        # Momenta I v under v and w, halved (the mean of the two cross products below).
        pan0 = 0.5 * (I00 * aw0 + I01 * aw1 + I02 * aw2 + h1 * au2 - h2 * au1)
        pan1 = 0.5 * (I10 * aw0 + I11 * aw1 + I12 * aw2 + h2 * au0 - h0 * au2)
        pan2 = 0.5 * (I20 * aw0 + I21 * aw1 + I22 * aw2 + h0 * au1 - h1 * au0)
        paf0 = 0.5 * (m * au0 - (h1 * aw2 - h2 * aw1))
        paf1 = 0.5 * (m * au1 - (h2 * aw0 - h0 * aw2))
        paf2 = 0.5 * (m * au2 - (h0 * aw1 - h1 * aw0))
        pbn0 = 0.5 * (I00 * bw0 + I01 * bw1 + I02 * bw2 + h1 * bu2 - h2 * bu1)
        pbn1 = 0.5 * (I10 * bw0 + I11 * bw1 + I12 * bw2 + h2 * bu0 - h0 * bu2)
        pbn2 = 0.5 * (I20 * bw0 + I21 * bw1 + I22 * bw2 + h0 * bu1 - h1 * bu0)
        pbf0 = 0.5 * (m * bu0 - (h1 * bw2 - h2 * bw1))
        pbf1 = 0.5 * (m * bu1 - (h2 * bw0 - h0 * bw2))
        pbf2 = 0.5 * (m * bu2 - (h0 * bw1 - h1 * bw0))
        fn0 = I00 * dw0 + I01 * dw1 + I02 * dw2 + h1 * du2 - h2 * du1
        fn1 = I10 * dw0 + I11 * dw1 + I12 * dw2 + h2 * du0 - h0 * du2
        fn2 = I20 * dw0 + I21 * dw1 + I22 * dw2 + h0 * du1 - h1 * du0
        ff0 = m * du0 - (h1 * dw2 - h2 * dw1)
        ff1 = m * du1 - (h2 * dw0 - h0 * dw2)
        ff2 = m * du2 - (h0 * dw1 - h1 * dw0)
        # (v^v x* (I v^w) + v^w x* (I v^v)) / 2
        fn0 += (aw1 * pbn2 - aw2 * pbn1 + au1 * pbf2 - au2 * pbf1) + (
            bw1 * pan2 - bw2 * pan1 + bu1 * paf2 - bu2 * paf1
        )
        fn1 += (aw2 * pbn0 - aw0 * pbn2 + au2 * pbf0 - au0 * pbf2) + (
            bw2 * pan0 - bw0 * pan2 + bu2 * paf0 - bu0 * paf2
        )
        fn2 += (aw0 * pbn1 - aw1 * pbn0 + au0 * pbf1 - au1 * pbf0) + (
            bw0 * pan1 - bw1 * pan0 + bu0 * paf1 - bu1 * paf0
        )
        ff0 += (aw1 * pbf2 - aw2 * pbf1) + (bw1 * paf2 - bw2 * paf1)
        ff1 += (aw2 * pbf0 - aw0 * pbf2) + (bw2 * paf0 - bw0 * paf2)
        ff2 += (aw0 * pbf1 - aw1 * pbf0) + (bw0 * paf1 - bw1 * paf0)
        f[i, 0], f[i, 1], f[i, 2] = fn0, fn1, fn2
        f[i, 3], f[i, 4], f[i, 5] = ff0, ff1, ff2
    backward_pass(params, dof, R, f, w_dot, tau)
    return tau


@jit
def backward_pass(params, dof, R, f, vdot, tau):
    """The RNEA's backward pass: tau_i = s_i . f_i (+ reflected inertia); X^T f_i to the parent."""
    n = params.shape[0]
    for i in range(n - 1, -1, -1):
        a0, a1, a2 = params[i, _AX], params[i, _AX + 1], params[i, _AX + 2]
        k = dof[i]
        tau[k] = a0 * f[i, 0] + a1 * f[i, 1] + a2 * f[i, 2] + params[i, _REFL] * vdot[k]
        if i > 0:
            Ri = R[i]
            r0, r1, r2 = params[i, _P], params[i, _P + 1], params[i, _P + 2]
            c0 = Ri[0, 0] * f[i, 3] + Ri[0, 1] * f[i, 4] + Ri[0, 2] * f[i, 5]
            c1 = Ri[1, 0] * f[i, 3] + Ri[1, 1] * f[i, 4] + Ri[1, 2] * f[i, 5]
            c2 = Ri[2, 0] * f[i, 3] + Ri[2, 1] * f[i, 4] + Ri[2, 2] * f[i, 5]
            e0 = Ri[0, 0] * f[i, 0] + Ri[0, 1] * f[i, 1] + Ri[0, 2] * f[i, 2]
            e1 = Ri[1, 0] * f[i, 0] + Ri[1, 1] * f[i, 1] + Ri[1, 2] * f[i, 2]
            e2 = Ri[2, 0] * f[i, 0] + Ri[2, 1] * f[i, 1] + Ri[2, 2] * f[i, 2]
            f[i - 1, 0] += e0 + r1 * c2 - r2 * c1
            f[i - 1, 1] += e1 + r2 * c0 - r0 * c2
            f[i - 1, 2] += e2 + r0 * c1 - r1 * c0
            f[i - 1, 3] += c0
            f[i - 1, 4] += c1
            f[i - 1, 5] += c2


@jit
def mass_matrix(params, dof, q):
    """``M(q)``, shape (n, n), kg m^2; CRBA, reflected rotor inertia on the diagonal."""
    return crba(params, dof, joint_rotations(params, dof, q), q.shape[0])


@jit
def crba(params, dof, R, size):
    """:func:`mass_matrix` with the joint rotations ``R = joint_rotations(params, dof, q)``.

    ``size`` is the number of the plant's velocities (the matrix is size x size).
    """
    n = params.shape[0]
    # Composite inertias about M_i's origin, in M_i: mass, first moment, rotational
    # (and a 3 x 3 scratch), in one allocation.
    work = np.empty(13 * n + 9)
    mc = work[:n]
    hc = work[n : 4 * n].reshape((n, 3))
    Ic = work[4 * n : 13 * n].reshape((n, 3, 3))
    for i in range(n):
        mc[i] = params[i, _M]
        for r in range(3):
            hc[i, r] = params[i, _H + r]
            for c in range(3):
                Ic[i, r, c] = params[i, _I + 3 * r + c]
    rot = work[13 * n :].reshape((3, 3))
    for i in range(n - 1, 0, -1):
        Ri = R[i]
        m = mc[i]
        r0, r1, r2 = params[i, _P], params[i, _P + 1], params[i, _P + 2]
        # First moment about M_i's origin, in the parent frame.
        b0 = Ri[0, 0] * hc[i, 0] + Ri[0, 1] * hc[i, 1] + Ri[0, 2] * hc[i, 2]
        b1 = Ri[1, 0] * hc[i, 0] + Ri[1, 1] * hc[i, 1] + Ri[1, 2] * hc[i, 2]
        b2 = Ri[2, 0] * hc[i, 0] + Ri[2, 1] * hc[i, 1] + Ri[2, 2] * hc[i, 2]
        # R I R^T, then the shift to the parent origin, r away:
        # I_P = I - (r b^T + b r^T) + 2 (b . r) 1 - m r r^T + m |r|^2 1.
        for a in range(3):
            for c in range(3):
                acc = 0.0
                for k in range(3):
                    acc += Ic[i, a, k] * Ri[c, k]
                rot[a, c] = acc
        diag = 2.0 * (b0 * r0 + b1 * r1 + b2 * r2) + m * (r0 * r0 + r1 * r1 + r2 * r2)
        rv = (r0, r1, r2)
        bv = (b0, b1, b2)
        for a in range(3):
            for c in range(3):
                acc = 0.0
                for k in range(3):
                    acc += Ri[a, k] * rot[k, c]
                acc -= rv[a] * bv[c] + bv[a] * rv[c] + m * rv[a] * rv[c]
                if a == c:
                    acc += diag
                Ic[i - 1, a, c] += acc
        mc[i - 1] += m
        hc[i - 1, 0] += b0 + m * r0
        hc[i - 1, 1] += b1 + m * r1
        hc[i - 1, 2] += b2 + m * r2
    M = np.zeros((size, size))
    for i in range(n):
        a0, a1, a2 = params[i, _AX], params[i, _AX + 1], params[i, _AX + 2]
        # F = Ic_i s_i = [I a; a x h]
        fn0 = Ic[i, 0, 0] * a0 + Ic[i, 0, 1] * a1 + Ic[i, 0, 2] * a2
        fn1 = Ic[i, 1, 0] * a0 + Ic[i, 1, 1] * a1 + Ic[i, 1, 2] * a2
        fn2 = Ic[i, 2, 0] * a0 + Ic[i, 2, 1] * a1 + Ic[i, 2, 2] * a2
        ff0 = a1 * hc[i, 2] - a2 * hc[i, 1]
        ff1 = a2 * hc[i, 0] - a0 * hc[i, 2]
        ff2 = a0 * hc[i, 1] - a1 * hc[i, 0]
        di = dof[i]
        M[di, di] = a0 * fn0 + a1 * fn1 + a2 * fn2 + params[i, _REFL]
        for j in range(i, 0, -1):
            # F in the frame of body j - 1: X_j^T F.
            Rj = R[j]
            r0, r1, r2 = params[j, _P], params[j, _P + 1], params[j, _P + 2]
            c0 = Rj[0, 0] * ff0 + Rj[0, 1] * ff1 + Rj[0, 2] * ff2
            c1 = Rj[1, 0] * ff0 + Rj[1, 1] * ff1 + Rj[1, 2] * ff2
            c2 = Rj[2, 0] * ff0 + Rj[2, 1] * ff1 + Rj[2, 2] * ff2
            e0 = Rj[0, 0] * fn0 + Rj[0, 1] * fn1 + Rj[0, 2] * fn2
            e1 = Rj[1, 0] * fn0 + Rj[1, 1] * fn1 + Rj[1, 2] * fn2
            e2 = Rj[2, 0] * fn0 + Rj[2, 1] * fn1 + Rj[2, 2] * fn2
            fn0 = e0 + r1 * c2 - r2 * c1
            fn1 = e1 + r2 * c0 - r0 * c2
            fn2 = e2 + r0 * c1 - r1 * c0
            ff0, ff1, ff2 = c0, c1, c2
            p = j - 1
            value = params[p, _AX] * fn0 + params[p, _AX + 1] * fn1 + params[p, _AX + 2] * fn2
            dj = dof[p]
            M[di, dj] = value
            M[dj, di] = value
    return M


@jit
def bias_term(params, dof, q, v):
    """``C(q, v) v``, shape (n,), N m (no gravity)."""
    zero = np.zeros(3)
    return inverse_dynamics(params, dof, zero, q, v, np.zeros(q.shape[0]), False)


@jit
def gravity_term(params, dof, gravity, q):
    """``g(q) = -CalcGravityGeneralizedForces``, shape (n,), N m."""
    zeros = np.zeros(q.shape[0])
    return inverse_dynamics(params, dof, gravity, q, zeros, zeros, True)


# Entry points of ChainDynamics: the finiteness checks in the same compiled call
# (a numpy check would cost more than the kernel).  The callers check the shapes.


@jit
def checked_gravity_term(params, dof, gravity, q):
    if not all_finite(q):
        raise ValueError("q contains NaN or inf")
    return gravity_term(params, dof, gravity, q)


@jit
def checked_mass_matrix(params, dof, q):
    if not all_finite(q):
        raise ValueError("q contains NaN or inf")
    return mass_matrix(params, dof, q)


@jit
def checked_bias_term(params, dof, q, v):
    if not all_finite(q):
        raise ValueError("q contains NaN or inf")
    if not all_finite(v):
        raise ValueError("v contains NaN or inf")
    return bias_term(params, dof, q, v)


@jit
def checked_inverse_dynamics(params, dof, gravity, q, v, vdot, with_gravity):
    if not all_finite(q):
        raise ValueError("q contains NaN or inf")
    if not all_finite(v):
        raise ValueError("v contains NaN or inf")
    if not all_finite(vdot):
        raise ValueError("vdot contains NaN or inf")
    return inverse_dynamics(params, dof, gravity, q, v, vdot, with_gravity)


cache_keyed_on(
    (checked_gravity_term, checked_mass_matrix, checked_bias_term, checked_inverse_dynamics),
    linalg,
)


# ---------------------------------------------------------- numpy reference
#
# The same algorithms in 6x6 spatial algebra (Featherstone, "Rigid Body
# Dynamics Algorithms", ch. 5-6): the kernels' independent reference.


def _skew(x: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -x[2], x[1]], [x[2], 0.0, -x[0]], [-x[1], x[0], 0.0]])


def _axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    K = _skew(axis)
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


def _spatial_inertia(m: float, h: np.ndarray, I_o: np.ndarray) -> np.ndarray:
    H = _skew(h)
    return np.block([[I_o, H], [-H, m * np.eye(3)]])


def _motion_cross(x: np.ndarray) -> np.ndarray:
    W, U = _skew(x[:3]), _skew(x[3:])
    return np.block([[W, np.zeros((3, 3))], [U, W]])


def _transforms(params: np.ndarray, dof: np.ndarray, q: np.ndarray) -> list[np.ndarray]:
    """Motion transforms X_i (6, 6) from the parent's frame to M_i."""
    out = []
    for i in range(params.shape[0]):
        R_PF = params[i, PARAM_COLUMNS["R_PF"]].reshape(3, 3)
        E = (R_PF @ _axis_rotation(params[i, PARAM_COLUMNS["axis"]], q[dof[i]])).T
        r = _skew(params[i, PARAM_COLUMNS["p_PF"]])
        out.append(np.block([[E, np.zeros((3, 3))], [-E @ r, E]]))
    return out


def _inertias(params: np.ndarray) -> list[np.ndarray]:
    """The bodies' spatial inertias (6, 6) about M_i's origin, in M_i."""
    col = PARAM_COLUMNS
    return [
        _spatial_inertia(
            row[col["mass"]][0], row[col["first_moment"]], row[col["inertia"]].reshape(3, 3)
        )
        for row in params
    ]


def _weights(params: np.ndarray) -> list[np.ndarray]:
    """``W_i`` (6, 6) with ``W_i [0; g_i] = [h_g x g_i; m_g g_i]``, the weight of body i."""
    col = PARAM_COLUMNS
    return [
        _spatial_inertia(
            row[col["gravity_mass"]][0], row[col["gravity_first_moment"]], np.zeros((3, 3))
        )
        for row in params
    ]


def _motion_subspace(params: np.ndarray, i: int) -> np.ndarray:
    return np.concatenate((params[i, PARAM_COLUMNS["axis"]], np.zeros(3)))


def inverse_dynamics_numpy(params, dof, gravity, q, v, vdot, with_gravity):
    """Numpy reference of :func:`inverse_dynamics` (same arguments and result)."""
    n = params.shape[0]
    X = _transforms(params, dof, q)
    inertia = _inertias(params)
    weight = _weights(params)
    vel = np.zeros(6)
    acc = np.zeros(6)
    g = np.concatenate((np.zeros(3), gravity))
    forces = []
    for i in range(n):
        s = _motion_subspace(params, i)
        k = dof[i]
        vel = X[i] @ vel + s * v[k]
        acc = X[i] @ acc + s * vdot[k] + _motion_cross(vel) @ (s * v[k])
        g = X[i] @ g
        f = inertia[i] @ acc - _motion_cross(vel).T @ (inertia[i] @ vel)
        if with_gravity:
            f = f - weight[i] @ g
        forces.append(f)
    tau = np.zeros(q.shape[0])
    for i in range(n - 1, -1, -1):
        k = dof[i]
        tau[k] = _motion_subspace(params, i) @ forces[i] + params[i, _REFL] * vdot[k]
        if i > 0:
            forces[i - 1] = forces[i - 1] + X[i].T @ forces[i]
    return tau


def mass_matrix_numpy(params, dof, q):
    """Numpy reference of :func:`mass_matrix` (same arguments and result)."""
    n = params.shape[0]
    X = _transforms(params, dof, q)
    composite = _inertias(params)
    for i in range(n - 1, 0, -1):
        composite[i - 1] = composite[i - 1] + X[i].T @ composite[i] @ X[i]
    M = np.zeros((q.shape[0], q.shape[0]))
    for i in range(n):
        F = composite[i] @ _motion_subspace(params, i)
        M[dof[i], dof[i]] = _motion_subspace(params, i) @ F + params[i, _REFL]
        for j in range(i, 0, -1):
            F = X[j].T @ F
            M[dof[i], dof[j - 1]] = M[dof[j - 1], dof[i]] = _motion_subspace(params, j - 1) @ F
    return M


def bias_term_numpy(params, dof, q, v):
    """Numpy reference of :func:`bias_term` (same arguments and result)."""
    zeros = np.zeros(q.shape[0])
    return inverse_dynamics_numpy(params, dof, np.zeros(3), q, v, zeros, False)


def gravity_numpy(params, dof, gravity, q):
    """Numpy reference of :func:`gravity_term` (same arguments and result)."""
    zeros = np.zeros(q.shape[0])
    return inverse_dynamics_numpy(params, dof, gravity, q, zeros, zeros, True)
