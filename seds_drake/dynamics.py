"""Compiled rigid-body dynamics of a serial chain of revolute joints, from a MultibodyPlant.

The ESP controller evaluates the link dynamics ``M(q)``, ``C(q, v) v`` and
``g(q)`` and the inverse dynamics several times per control tick; through
pydrake each evaluation costs a context write and a call into Drake.  For a
serial chain of revolute joints (the arm) the same quantities follow from a
few dozen numbers per link: :class:`ChainDynamics` reads them once from a
finalized float ``MultibodyPlant`` and packs them into plain arrays, and
module-level kernels compute

- the inverse dynamics ``M(q) vdot + C(q, v) v`` (optionally ``+ g(q)``) by
  the recursive Newton-Euler algorithm (RNEA),
- the mass matrix ``M(q)`` by the composite-rigid-body algorithm (CRBA),
- the bias term ``C(q, v) v`` and the gravity term ``g(q)`` as special
  cases of the RNEA,

all in generalized forces, N m for revolute joints.  With numba installed the
kernels are compiled (``COMPILED``) and can be called from other numba code;
the numpy implementations (6x6 spatial algebra, Featherstone's textbook
form) are their reference and the fallback, and the two agree to ~1e-14.
The numpy path costs ~0.5-1 ms per call (the pydrake calls are faster); it
is there for checking, not for a control loop.

What is and is not included
---------------------------
The kernels return what these pydrake calls return on the same plant at the
same state (to ~1e-14 relative in the tests):

=====================================  ==========================================
kernel                                 pydrake call
=====================================  ==========================================
``inverse_dynamics(q, v, vdot)``       ``CalcInverseDynamics(ctx, vdot, MultibodyForces(plant))``
``mass_matrix(q)``                     ``CalcMassMatrix(ctx)``
``bias_term(q, v)``                    ``CalcBiasTerm(ctx)``
``gravity(q)``                         ``-CalcGravityGeneralizedForces(ctx)``
=====================================  ==========================================

Included:

- the spatial inertias (mass, centre of mass, rotational inertia) of every
  body carried by a moving joint, including bodies welded to it (fixed
  joints such as the locked joints 6-7 of the 5-DoF arm, the TCP body):
  these are lumped into the moving body that carries them;
- the reflected rotor inertia ``rotor_inertia * gear_ratio**2`` of the
  joint actuators, added to the diagonal of ``M`` and to the inverse
  dynamics as ``reflected_inertia * vdot`` (Drake does both); the arm's
  URDF has zero rotor inertia, so it is zero there;
- the plant's uniform gravity field (``gravity_field().gravity_vector()``),
  only on the bodies of model instances for which gravity is enabled.

Not included (as in the pydrake calls above): joint damping (``<dynamics
damping=...>``, a force the plant applies in its forward dynamics; its
coefficients are available as :attr:`ChainDynamics.joint_damping`), joint
springs and other force elements, joint limits, actuation and contact.  Bodies
welded to the world do not move and do not enter.  The parameters are a
snapshot: changing the plant's parameters in a context later is not seen
(pass that context to the constructor instead).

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

:meth:`ChainDynamics.packed` returns ``(params, dof, gravity)``; the
compiled kernels ``inverse_dynamics_kernel``, ``mass_matrix_kernel``,
``bias_term_kernel`` and ``gravity_kernel`` (module level, ``nogil``) take
them as their first arguments.  Several evaluations at one ``q`` can share
the joint rotations: ``rotations_kernel(params, dof, q)`` gives them, and
``rotated_inverse_dynamics_kernel`` and ``rotated_mass_matrix_kernel`` take
them in place of ``q`` (the same results, bit for bit).  Without numba
these names are the same functions uncompiled (correct but slow);
:class:`ChainDynamics` then uses the numpy implementations.
"""

from __future__ import annotations

from math import cos, isfinite, sin

import numpy as np

try:  # pragma: no cover - exercised whenever numba is installed
    import numba as _numba
except ImportError:  # pragma: no cover
    _numba = None
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex, Joint
from pydrake.systems.framework import Context

__all__ = [
    "COMPILED",
    "N_PARAMS",
    "PARAM_COLUMNS",
    "ChainDynamics",
    "bias_term_kernel",
    "bias_term_numpy",
    "gravity_kernel",
    "gravity_numpy",
    "inverse_dynamics_kernel",
    "inverse_dynamics_numpy",
    "mass_matrix_kernel",
    "mass_matrix_numpy",
    "rotated_inverse_dynamics_kernel",
    "rotated_mass_matrix_kernel",
    "rotations_kernel",
]

#: Columns of the packed parameter rows (see the module docstring).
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
# classical.  ``cache=True`` writes the machine code next to this module, so
# only the first run on a machine pays the compilation (a few seconds).


def _rotations_py(params, dof, q):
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


def _inverse_dynamics_py(params, dof, gravity, q, v, vdot, with_gravity):
    """``M(q) vdot + C(q, v) v`` (``+ g(q)`` if ``with_gravity``), shape (n,), N m.

    RNEA; see the module docstring for the arguments.  The reflected rotor
    inertia enters as ``reflected_inertia * vdot``.
    """
    return _rnea(params, dof, gravity, _rotations(params, dof, q), v, vdot, with_gravity)


def _rnea_py(params, dof, gravity, R, v, vdot, with_gravity):
    """:func:`_inverse_dynamics_py` with the joint rotations ``R = _rotations(params, dof, q)``.

    Several evaluations at one q (other v, vdot) can share R.
    """
    n = params.shape[0]
    f = np.empty((n, 6))
    tau = np.zeros(v.shape[0])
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
    # Backward: tau_i = s_i . f_i; the parent receives X^T f_i.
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
    return tau


def _mass_matrix_py(params, dof, q):
    """``M(q)``, shape (n, n), kg m^2; CRBA, reflected rotor inertia on the diagonal."""
    return _crba(params, dof, _rotations(params, dof, q), q.shape[0])


def _crba_py(params, dof, R, size):
    """:func:`_mass_matrix_py` with the joint rotations ``R = _rotations(params, dof, q)``.

    ``size`` is the number of the plant's velocities (the matrix is size x size).
    """
    n = params.shape[0]
    # Composite inertias about M_i's origin, in M_i: mass, first moment, rotational.
    mc = np.empty(n)
    hc = np.empty((n, 3))
    Ic = np.empty((n, 3, 3))
    for i in range(n):
        mc[i] = params[i, _M]
        for r in range(3):
            hc[i, r] = params[i, _H + r]
            for c in range(3):
                Ic[i, r, c] = params[i, _I + 3 * r + c]
    rot = np.empty((3, 3))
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


def _bias_term_py(params, dof, q, v):
    """``C(q, v) v``, shape (n,), N m (no gravity)."""
    zero = np.zeros(3)
    return _inverse_dynamics(params, dof, zero, q, v, np.zeros(q.shape[0]), False)


def _gravity_py(params, dof, gravity, q):
    """``g(q) = -CalcGravityGeneralizedForces``, shape (n,), N m."""
    zeros = np.zeros(q.shape[0])
    return _inverse_dynamics(params, dof, gravity, q, zeros, zeros, True)


# Entry points of ChainDynamics: the finiteness checks in the same compiled call
# (a numpy check costs more than the kernel).  The shapes are checked before.


def _finite_py(x):
    for i in range(x.shape[0]):
        if not isfinite(x[i]):
            return False
    return True


def _checked_gravity_py(params, dof, gravity, q):
    if not _finite(q):
        raise ValueError("q contains NaN or inf")
    return _gravity(params, dof, gravity, q)


def _checked_mass_matrix_py(params, dof, q):
    if not _finite(q):
        raise ValueError("q contains NaN or inf")
    return _mass_matrix(params, dof, q)


def _checked_bias_term_py(params, dof, q, v):
    if not _finite(q):
        raise ValueError("q contains NaN or inf")
    if not _finite(v):
        raise ValueError("v contains NaN or inf")
    return _bias_term(params, dof, q, v)


def _checked_inverse_dynamics_py(params, dof, gravity, q, v, vdot, with_gravity):
    if not _finite(q):
        raise ValueError("q contains NaN or inf")
    if not _finite(v):
        raise ValueError("v contains NaN or inf")
    if not _finite(vdot):
        raise ValueError("vdot contains NaN or inf")
    return _inverse_dynamics(params, dof, gravity, q, v, vdot, with_gravity)


#: True when the compiled (numba) kernels are in use, False for the numpy fallback.
COMPILED = _numba is not None
if COMPILED:
    _jit = _numba.njit(cache=True, nogil=True)
    # Compiled functions look up the functions they call when they are compiled
    # (at their first call): all of these names are dispatchers by then.
    _rotations = _jit(_rotations_py)
    _rnea = _jit(_rnea_py)
    _crba = _jit(_crba_py)
    _inverse_dynamics = _jit(_inverse_dynamics_py)
    _mass_matrix = _jit(_mass_matrix_py)
    _bias_term = _jit(_bias_term_py)
    _gravity = _jit(_gravity_py)
    _finite = _jit(_finite_py)
    _checked = {
        "gravity": _jit(_checked_gravity_py),
        "mass_matrix": _jit(_checked_mass_matrix_py),
        "bias_term": _jit(_checked_bias_term_py),
        "inverse_dynamics": _jit(_checked_inverse_dynamics_py),
    }
else:  # pragma: no cover
    _rotations = _rotations_py
    _rnea = _rnea_py
    _crba = _crba_py
    _inverse_dynamics = _inverse_dynamics_py
    _mass_matrix = _mass_matrix_py
    _bias_term = _bias_term_py
    _gravity = _gravity_py
    _checked = {}

#: ``inverse_dynamics_kernel(params, dof, gravity, q, v, vdot, with_gravity) -> tau (n,)``
inverse_dynamics_kernel = _inverse_dynamics
#: ``mass_matrix_kernel(params, dof, q) -> M (n, n)``
mass_matrix_kernel = _mass_matrix
#: ``bias_term_kernel(params, dof, q, v) -> C(q, v) v (n,)``
bias_term_kernel = _bias_term
#: ``gravity_kernel(params, dof, gravity, q) -> g(q) (n,)``
gravity_kernel = _gravity
#: ``rotations_kernel(params, dof, q) -> R (n, 3, 3)``: the joint rotations the others use
rotations_kernel = _rotations
#: ``rotated_inverse_dynamics_kernel(params, dof, gravity, R, v, vdot, with_gravity) -> tau``:
#: ``inverse_dynamics_kernel`` at the q of ``R = rotations_kernel(params, dof, q)``
rotated_inverse_dynamics_kernel = _rnea
#: ``rotated_mass_matrix_kernel(params, dof, R, n) -> M (n, n)``: ``mass_matrix_kernel`` at
#: the q of ``R``
rotated_mass_matrix_kernel = _crba


# ---------------------------------------------------------- numpy reference
#
# The same algorithms in 6x6 spatial algebra (Featherstone, "Rigid Body
# Dynamics Algorithms", ch. 5-6): the reference for the kernels and the
# fallback without numba.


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
    """Numpy reference of :func:`inverse_dynamics_kernel` (same arguments and result)."""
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
    """Numpy reference of :func:`mass_matrix_kernel` (same arguments and result)."""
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
    """Numpy reference of :func:`bias_term_kernel` (same arguments and result)."""
    zeros = np.zeros(q.shape[0])
    return inverse_dynamics_numpy(params, dof, np.zeros(3), q, v, zeros, False)


def gravity_numpy(params, dof, gravity, q):
    """Numpy reference of :func:`gravity_kernel` (same arguments and result)."""
    zeros = np.zeros(q.shape[0])
    return inverse_dynamics_numpy(params, dof, gravity, q, zeros, zeros, True)


# ------------------------------------------------------ parameter extraction


def _describe(joint: Joint) -> str:
    return (
        f"joint {joint.name()!r} ({joint.type_name()}, {joint.num_positions()} positions, "
        f"{joint.num_velocities()} velocities)"
    )


def _chain(plant: MultibodyPlant) -> tuple[list[Joint], dict[int, int]]:
    """The moving joints from the world outwards, and the carrier of every body.

    The carrier of a body is the child body of the nearest moving joint on
    its path to the world (the body itself if its own inboard joint moves),
    or the world body.  Raises ValueError naming the joint for anything that
    is not a serial chain of revolute joints plus welds.
    """
    joints = [plant.get_joint(index) for index in plant.GetJointIndices()]
    for joint in joints:
        if joint.num_positions() == 0 and joint.num_velocities() == 0:
            continue  # a weld: the bodies it joins move together
        if joint.type_name() != "revolute" or joint.num_velocities() != 1:
            raise ValueError(
                f"{_describe(joint)}: only revolute joints with one velocity and weld "
                f"joints are supported"
            )
        if joint.num_positions() != 1 or joint.position_start() != joint.velocity_start():
            raise ValueError(f"{_describe(joint)}: positions and velocities differ")
    inboard = {int(joint.child_body().index()): joint for joint in joints}
    world = int(plant.world_body().index())
    carrier = {world: world}

    def carrier_of(body: int) -> int:
        if body not in carrier:
            joint = inboard.get(body)
            if joint is None:  # pragma: no cover - a finalized plant joins every body
                raise ValueError(f"body {plant.get_body(BodyIndex(body)).name()!r} has no joint")
            if joint.num_velocities() > 0:
                carrier[body] = body
            else:
                carrier[body] = carrier_of(int(joint.parent_body().index()))
        return carrier[body]

    for index in range(plant.num_bodies()):
        carrier_of(index)
    # A serial chain has exactly one moving joint on each carrier (world included).
    attached: dict[int, Joint] = {}
    for joint in joints:
        if joint.num_velocities() == 0:
            continue
        base = carrier[int(joint.parent_body().index())]
        if base in attached:
            raise ValueError(
                f"{_describe(joint)} and joint {attached[base].name()!r} both move relative "
                f"to body {plant.get_body(BodyIndex(base)).name()!r}: the tree branches, "
                f"only a serial chain is supported"
            )
        attached[base] = joint
    chain = []
    body = world
    while body in attached:
        chain.append(attached[body])
        body = int(chain[-1].child_body().index())
    return chain, carrier


class ChainDynamics:
    """Rigid-body dynamics of a plant that is a serial chain of revolute joints.

    The parameters are read once, at construction; the methods then call
    the compiled kernels (or, without numba, their numpy references) and do
    not touch the plant.  See the module docstring for the terms included.

    Parameters
    ----------
    plant : MultibodyPlant
        A finalized float plant whose moving joints are revolute joints with
        one velocity each forming one chain from the world (any number of
        weld joints; bodies welded to a moving body are lumped into it).
    context : Context, optional
        A context of ``plant`` to read the parameters (inertias, frame
        poses, reflected inertias, damping) from; by default the plant's
        default parameters.

    Attributes
    ----------
    n : int
        Number of joints (= the plant's number of velocities).
    joint_names : tuple of str
        The chain's joints from the world outwards (the rows of ``params``).
    dof : ndarray of shape (n,), int64
        The velocity (= position) index of each row's joint.
    params : ndarray of shape (n, N_PARAMS)
        The packed parameters; see the module docstring.
    gravity_vector : ndarray of shape (3,)
        The plant's gravity vector in world, m/s^2.
    reflected_inertia : ndarray of shape (n,)
        Reflected rotor inertia of each joint in the plant's order, kg m^2
        (included in the dynamics).
    joint_damping : ndarray of shape (n,)
        Viscous damping of each joint in the plant's order, N m s/rad (NOT
        included in the dynamics, as in the pydrake calls).
    """

    def __init__(self, plant: MultibodyPlant, context: Context | None = None) -> None:
        if not isinstance(plant, MultibodyPlant):
            raise ValueError(f"plant must be a float MultibodyPlant, got {type(plant).__name__}")
        if not plant.is_finalized():
            raise ValueError("the plant must be finalized")
        chain, carrier = _chain(plant)
        if plant.num_positions() != plant.num_velocities():  # pragma: no cover - _chain checks
            raise ValueError("positions and velocities must have the same size")
        if len(chain) != plant.num_velocities():  # pragma: no cover - _chain checks
            raise ValueError("not all of the plant's velocities belong to the chain")
        if context is None:
            context = plant.CreateDefaultContext()
        else:
            plant.ValidateContext(context)
        self.plant = plant
        self.n = n = len(chain)
        self._shape = (n,)
        self.joint_names = tuple(joint.name() for joint in chain)
        self.dof = np.array([joint.velocity_start() for joint in chain], dtype=np.int64)
        gravity_field = plant.gravity_field()
        self.gravity_vector = np.array(gravity_field.gravity_vector(), dtype=float)
        params = np.zeros((n, N_PARAMS))
        self.reflected_inertia = np.zeros(n)
        self.joint_damping = np.zeros(n)
        for index in plant.GetJointActuatorIndices():
            actuator = plant.get_joint_actuator(index)
            start = actuator.joint().velocity_start()
            self.reflected_inertia[start] += actuator.calc_reflected_inertia(context)
        parent_frame = plant.world_frame()
        col = PARAM_COLUMNS
        for i, joint in enumerate(chain):
            M_frame = joint.frame_on_child()
            # Constant: F is welded to the parent body, which is welded to parent_frame.
            X_PF = plant.CalcRelativeTransform(context, parent_frame, joint.frame_on_parent())
            params[i, col["R_PF"]] = X_PF.rotation().matrix().ravel()
            params[i, col["p_PF"]] = X_PF.translation()
            axis = np.asarray(joint.revolute_axis(), dtype=float)
            params[i, col["axis"]] = axis / np.linalg.norm(axis)
            moving = int(joint.child_body().index())
            mass = first = gmass = gfirst = 0.0
            inertia = np.zeros((3, 3))
            for b, c in carrier.items():
                if c != moving:
                    continue
                body = plant.get_body(BodyIndex(b))
                X_MB = plant.CalcRelativeTransform(context, M_frame, body.body_frame())
                M_BBo_B = body.CalcSpatialInertiaInBodyFrame(context)
                # Re-express in M, then shift from Bo to Mo (p_BoMo = -p_MoBo).
                M_BMo_M = M_BBo_B.ReExpress(X_MB.rotation()).Shift(-X_MB.translation())
                m_b = M_BMo_M.get_mass()
                h_b = m_b * np.asarray(M_BMo_M.get_com())
                mass = mass + m_b
                first = first + h_b
                inertia += M_BMo_M.CalcRotationalInertia().CopyToFullMatrix3()
                if gravity_field.is_enabled(body.model_instance()):
                    gmass = gmass + m_b
                    gfirst = gfirst + h_b
            params[i, col["mass"]] = mass
            params[i, col["first_moment"]] = first
            params[i, col["inertia"]] = inertia.ravel()
            params[i, col["gravity_mass"]] = gmass
            params[i, col["gravity_first_moment"]] = gfirst
            params[i, col["reflected_inertia"]] = self.reflected_inertia[self.dof[i]]
            self.joint_damping[self.dof[i]] = joint.GetDamping(context)
            parent_frame = M_frame
        self.params = params
        for array in (self.dof, self.params, self.gravity_vector):
            array.flags.writeable = False
        self._compiled = COMPILED  # False selects the numpy reference (benchmarks, tests)

    def packed(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The kernels' first arguments ``(params, dof, gravity)`` (read-only arrays).

        For use from compiled code, e.g.
        ``inverse_dynamics_kernel(params, dof, gravity, q, v, vdot, True)``,
        ``mass_matrix_kernel(params, dof, q)``,
        ``bias_term_kernel(params, dof, q, v)`` and
        ``gravity_kernel(params, dof, gravity, q)``.
        """
        return self.params, self.dof, self.gravity_vector

    # -- validation -----------------------------------------------------------------------------

    def _vector(self, name: str, value) -> np.ndarray:
        """``value`` as a float array of shape (n,); finiteness is checked by the callers."""
        value = np.asarray(value, dtype=float)
        if value.shape != self._shape:
            raise ValueError(f"{name} must have shape ({self.n},), got {value.shape}")
        return value

    def _finite(self, **arrays: np.ndarray) -> None:
        for name, value in arrays.items():
            if not np.isfinite(value).all():
                raise ValueError(f"{name} contains NaN or inf")

    # -- public API ------------------------------------------------------------------------------

    def gravity(self, q) -> np.ndarray:
        """The gravity term ``g(q) = -CalcGravityGeneralizedForces``.

        Parameters
        ----------
        q : array of shape (n,)
            Joint angles, rad.

        Returns
        -------
        ndarray of shape (n,)
            The joint torques that hold the chain against gravity, N m.
        """
        q = self._vector("q", q)
        if self._compiled:
            return _checked["gravity"](self.params, self.dof, self.gravity_vector, q)
        self._finite(q=q)
        return gravity_numpy(self.params, self.dof, self.gravity_vector, q)

    def mass_matrix(self, q) -> np.ndarray:
        """The mass matrix ``M(q)``, as ``CalcMassMatrix`` (reflected inertia included).

        Parameters
        ----------
        q : array of shape (n,)
            Joint angles, rad.

        Returns
        -------
        ndarray of shape (n, n)
            Symmetric positive definite, kg m^2.
        """
        q = self._vector("q", q)
        if self._compiled:
            return _checked["mass_matrix"](self.params, self.dof, q)
        self._finite(q=q)
        return mass_matrix_numpy(self.params, self.dof, q)

    def bias_term(self, q, v) -> np.ndarray:
        """The Coriolis and centrifugal term ``C(q, v) v``, as ``CalcBiasTerm`` (no gravity).

        Parameters
        ----------
        q : array of shape (n,)
            Joint angles, rad.
        v : array of shape (n,)
            Joint velocities, rad/s.

        Returns
        -------
        ndarray of shape (n,)
            N m.
        """
        q = self._vector("q", q)
        v = self._vector("v", v)
        if self._compiled:
            return _checked["bias_term"](self.params, self.dof, q, v)
        self._finite(q=q, v=v)
        return bias_term_numpy(self.params, self.dof, q, v)

    def inverse_dynamics(self, q, v, vdot, with_gravity: bool = False) -> np.ndarray:
        """Joint torques ``M(q) vdot + C(q, v) v`` (``+ g(q)`` with ``with_gravity``).

        Without gravity this is ``CalcInverseDynamics(context, vdot,
        MultibodyForces(plant))``; with it, that minus
        ``CalcGravityGeneralizedForces``.

        Parameters
        ----------
        q : array of shape (n,)
            Joint angles, rad.
        v : array of shape (n,)
            Joint velocities, rad/s.
        vdot : array of shape (n,)
            Joint accelerations, rad/s^2.
        with_gravity : bool
            Add the gravity term ``g(q)``.

        Returns
        -------
        ndarray of shape (n,)
            N m.
        """
        q = self._vector("q", q)
        v = self._vector("v", v)
        vdot = self._vector("vdot", vdot)
        args = (self.params, self.dof, self.gravity_vector, q, v, vdot, bool(with_gravity))
        if self._compiled:
            return _checked["inverse_dynamics"](*args)
        self._finite(q=q, v=v, vdot=vdot)
        return inverse_dynamics_numpy(*args)
