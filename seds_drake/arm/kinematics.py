"""The TCP frame's geometric Jacobian and its time derivatives J', J'', J''' from a MultibodyPlant.

The reference mapping (5.1)-(5.5) needs ``J(q)``, ``J'(q, q')``,
``J''(q, q', q'')`` and, for the snap level, ``J'''(q, q', q'', q''')`` as
matrices.  Drake gives ``J`` and the product ``J' v`` (bias acceleration)
but not the matrices ``J'``, ``J''``; this module computes them.

Which joint signals enter
-------------------------
The derivatives are time derivatives of ``J(q(t))`` along the *measured*
link motion: ``J'`` uses the measured link velocity ``q'``, ``J''`` also the
link acceleration and ``J'''`` the link jerk (in the diagram these come from
the plant state and a link-derivative estimator).  This is the thesis's
``J'(q, q')``, ``J''(q, q', q'')`` (5.2.1): the task relation being
differentiated is ``x'(t) = J(q(t)) q'(t)`` of the real arm, and the
mapping (5.1) is the inverse of its derivatives at the current state.  Using
the *reference* velocities instead would differentiate ``J`` along a path
the arm is not on; the two coincide when tracking is perfect.

Two implementations
-------------------
``method="serial"`` (default) is exact to every order for a serial chain of
revolute joints (the arm): the world axis ``a_i`` of joint ``i`` and a point
``o_i`` on it are fixed in the body inboard of the joint, so
``a_i' = Omega_i x a_i`` and ``o_i' = sum_{j<i} q_j' a_j x (o_i - o_j)``
with ``Omega_i = sum_{j<i} a_j q_j'``; propagating these as truncated Taylor
series (Leibniz rule for the cross products) gives ``J^(k)`` column by column
from ``J_ang,i = a_i``, ``J_trans,i = a_i x (p_E - o_i)``.  It needs one
``CalcJacobianSpatialVelocity`` per call and nothing else: the recursion
only involves differences of points, so it runs in a frame with its origin
at the TCP (``p_E = 0``), and the axis points are recovered from ``J``
itself (``o_i - p_E = a_i x J_trans,i`` is on the axis).  The recursion
runs as a compiled kernel (:mod:`seds_drake.kernels.kinematics`); the numpy
version is its independent reference, and the two agree to ~1e-14.
``method="autodiff"`` works for any plant: ``J'`` exact from a
``MultibodyPlant<AutoDiffXd>`` seeded with ``q'``, ``J''`` by a central
difference of ``J'`` along the Taylor-propagated state and ``J'''`` by a
five-point second difference (errors ~1e-9 here); it is the cross-check.

Jacobians are spatial, of the TCP frame origin, measured and expressed in
world, with respect to ``v`` (``= q'`` for revolute joints), in Drake's
order: rows 0-2 angular, rows 3-5 translational.
"""

from __future__ import annotations

from math import comb

import numpy as np
from pydrake.autodiffutils import InitializeAutoDiff
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, JacobianWrtVariable, ModelInstanceIndex

from seds_drake.core.validation import as_choice, as_vector
from seds_drake.kernels.kinematics import rotation_to_quaternion, serial_derivatives, tcp_kinematics

__all__ = ["METHODS", "TcpKinematics", "compiled_pose_arguments"]

#: The two implementations of the Jacobian derivatives.
METHODS = ("serial", "autodiff")

MAX_DERIVATIVES = 4  # J, J', J'', J'''


_I1 = np.array([1, 2, 0])
_I2 = np.array([2, 0, 1])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # Row-wise cross product of (k, 3) arrays; np.cross's overhead dominates at this size.
    return a[:, _I1] * b[:, _I2] - a[:, _I2] * b[:, _I1]


_BINOMIALS = [np.array([float(comb(k, m)) for m in range(k + 1)]) for k in range(MAX_DERIVATIVES)]


def _binomial_sum(k: int, products: np.ndarray) -> np.ndarray:
    """sum_m C(k, m) products[m] for products of shape (k + 1, rows, 3)."""
    return (_BINOMIALS[k] @ products.reshape(k + 1, -1)).reshape(products.shape[1:])


# The binomial coefficients C(k, m) of the compiled recursion, (4, 4).
_BINOM = np.array(
    [[float(comb(k, m)) for m in range(MAX_DERIVATIVES)] for k in range(MAX_DERIVATIVES)]
)


def _chain_velocity_indices(plant: MultibodyPlant, frame: Frame) -> list[int]:
    """Velocity indices of the revolute joints from world to ``frame``, root first."""
    inboard = {}
    for m in range(plant.num_model_instances()):
        for index in plant.GetJointIndices(ModelInstanceIndex(m)):
            joint = plant.get_joint(index)
            inboard[int(joint.child_body().index())] = joint
    world = int(plant.world_body().index())
    body = int(frame.body().index())
    chain = []
    while body != world:
        joint = inboard.get(body)
        if joint is None:
            raise ValueError(f"frame {frame.name()!r}: body without an inboard joint")
        if joint.num_velocities() > 0:
            if joint.type_name() != "revolute":
                raise ValueError(
                    f"method='serial' needs revolute joints; joint {joint.name()!r} is "
                    f"{joint.type_name()!r} (use method='autodiff')"
                )
            chain.append(joint.velocity_start())
        body = int(joint.parent_body().index())
    return chain[::-1]


def compiled_pose_arguments(plant: MultibodyPlant, frame: Frame):
    """``(params, dof, R_LT, p_LT)`` of :func:`~seds_drake.kernels.kinematics.tcp_kinematics`.

    For a plant that is one serial chain of revolute joints
    (:class:`~seds_drake.arm.dynamics.ChainDynamics`) with ``frame`` beyond its
    last joint (``R_LT``, ``p_LT``: the frame in the last joint's child
    frame); None where that does not hold.
    """
    from seds_drake.arm.dynamics import ChainDynamics

    try:
        chain = ChainDynamics(plant)
        joints = _chain_velocity_indices(plant, frame)
    except ValueError:
        return None
    if joints != [int(i) for i in chain.dof]:
        return None
    last = plant.GetJointByName(chain.joint_names[-1])
    X = plant.CalcRelativeTransform(plant.CreateDefaultContext(), last.frame_on_child(), frame)
    params, dof, _ = chain.packed()
    return params, dof, np.ascontiguousarray(X.rotation().matrix()), X.translation().copy()


class TcpKinematics:
    """J, J', J'', J''' of a frame of a MultibodyPlant, along the measured link motion.

    Parameters
    ----------
    plant : MultibodyPlant
        A finalized plant (float).  It keeps its own context; the plant may be
        part of a diagram.
    frame : Frame
        The frame whose origin is the task point (the TCP).
    method : {"serial", "autodiff"}
        See the module docstring.
    """

    def __init__(self, plant: MultibodyPlant, frame: Frame, method: str = "serial") -> None:
        as_choice(method, METHODS, "method")
        if not plant.is_finalized():
            raise ValueError("the plant must be finalized")
        if plant.num_positions() != plant.num_velocities():
            raise ValueError(
                "positions and velocities must have the same size (no quaternion joints)"
            )
        self.plant = plant
        self.frame = frame
        self.method = method
        self.n = plant.num_velocities()
        self._context = plant.CreateDefaultContext()
        self._world = plant.world_frame()
        self._origin = np.zeros(3)  # the task point in the frame
        self._chain = _chain_velocity_indices(plant, frame) if method == "serial" else None
        self._chain_array = np.array(self._chain or [], dtype=np.int64)
        # The compiled pose and Jacobian where the plant is a revolute chain ending at the frame.
        self._pose_args = compiled_pose_arguments(plant, frame) if method == "serial" else None
        self._q_set: bytes | None = None  # the positions last written into the context
        self._compiled = True  # False selects the numpy reference (benchmarks, tests)
        self._ad_plant = None
        if method == "autodiff":
            self._ad_plant = plant.ToAutoDiffXd()
            self._ad_context = self._ad_plant.CreateDefaultContext()
            self._ad_frame = self._ad_plant.GetFrameByName(frame.name(), frame.model_instance())

    # -- public API ------------------------------------------------------------------------------

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Spatial Jacobian of the frame origin w.r.t. v, world frame.

        Parameters
        ----------
        q : array of shape (n,)

        Returns
        -------
        J : array of shape (6, n)
            Rows [angular; translational].
        """
        q = as_vector(q, self.n, "q")
        self._set_positions(q)
        return self._jacobian()

    def _set_positions(self, q: np.ndarray) -> None:
        # Writing the positions invalidates the plant's kinematics cache; skip it when unchanged.
        key = q.tobytes()
        if key != self._q_set:
            self.plant.SetPositions(self._context, q)
            self._q_set = key

    def _jacobian(self) -> np.ndarray:
        return self.plant.CalcJacobianSpatialVelocity(
            self._context,
            JacobianWrtVariable.kV,
            self.frame,
            self._origin,
            self._world,
            self._world,
        )

    def pose_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """TCP position (3,), orientation (w, x, y, z) with w >= 0 (4,) and Jacobian (6, n) at q.

        One compiled call where the plant is a revolute chain ending at the
        frame (:func:`compiled_pose_arguments`), else Drake's.
        """
        q = as_vector(q, self.n, "q")
        return self.pose_and_jacobian_unchecked(q)

    @property
    def compiled_pose(self) -> bool:
        """Whether the pose and Jacobian are one compiled call (a revolute chain ending at the
        frame, :func:`compiled_pose_arguments`) rather than Drake's."""
        return self._pose_args is not None

    def pose_and_jacobian_unchecked(
        self, q: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`pose_and_jacobian` without checking ``q`` (float64, shape (n,)): a hot path
        whose caller has checked it (TcpPose)."""
        if self._pose_args is not None:
            J = np.empty((6, self.n))
            p = np.empty(3)
            R = np.empty((3, 3))
            tcp_kinematics(self._pose_args[0], self._pose_args[1], q, *self._pose_args[2:], J, p, R)
            quaternion = np.empty(4)
            rotation_to_quaternion(R, quaternion)
            return p, quaternion, J
        self._set_positions(q)
        X = self.frame.CalcPoseInWorld(self._context)
        quaternion = X.rotation().ToQuaternion().wxyz()
        if quaternion[0] < 0.0:
            quaternion = -quaternion
        return X.translation().copy(), quaternion, self._jacobian()

    def bias_acceleration(self, q: np.ndarray, q_dot: np.ndarray) -> np.ndarray:
        """The product ``J'(q, q') q'``, exact from Drake's bias acceleration.

        Parameters
        ----------
        q, q_dot : arrays of shape (n,)

        Returns
        -------
        array of shape (6,)
            [angular; translational].
        """
        q = as_vector(q, self.n, "q")
        q_dot = as_vector(q_dot, self.n, "q_dot")
        self._set_positions(q)
        self.plant.SetVelocities(self._context, q_dot)
        a = self.plant.CalcBiasSpatialAcceleration(
            self._context, JacobianWrtVariable.kV, self.frame, np.zeros(3), self._world, self._world
        )
        return np.asarray(a.get_coeffs()).copy()

    def derivatives(self, q: np.ndarray, *link_derivatives: np.ndarray) -> list[np.ndarray]:
        """``[J, J', J'', J''']`` along the link motion, as many as derivatives of q are given + 1.

        Parameters
        ----------
        q : array of shape (n,)
            Link positions.
        *link_derivatives : arrays of shape (n,)
            ``q', q'', q'''`` (a prefix): 0 to 3 arrays.  ``J^(k)`` needs
            ``q'`` ... ``q^(k)``.

        Returns
        -------
        list of arrays of shape (6, n)
            ``[J, J', ...]`` of length ``1 + len(link_derivatives)``.
        """
        if len(link_derivatives) > MAX_DERIVATIVES - 1:
            raise ValueError(
                f"at most {MAX_DERIVATIVES - 1} link derivatives, got {len(link_derivatives)}"
            )
        q = as_vector(q, self.n, "q")
        names = ("q_dot", "q_ddot", "q_dddot")
        qd = [as_vector(v, self.n, names[k]) for k, v in enumerate(link_derivatives)]
        return list(self.derivatives_unchecked(q, qd))

    def derivatives_unchecked(self, q: np.ndarray, qd) -> list[np.ndarray] | np.ndarray:
        """Unchecked core of :meth:`derivatives`, the reference mapper's hot path.

        ``qd`` is a sequence of ``K`` arrays of shape (n,) or an array of
        shape (K, n).  Returns ``[J, ..., J^(K)]`` as a list or, from the
        compiled kernel, as an array of shape (K + 1, 6, n).
        """
        if self.method == "serial":
            if self._compiled:
                return self._serial_compiled(q, qd)
            return self._serial_numpy(q, qd)
        return self._autodiff(q, list(qd))

    # -- serial chain: exact Taylor propagation --------------------------------------

    def _serial_compiled(self, q: np.ndarray, qd) -> np.ndarray:
        """:meth:`_serial_numpy` by the compiled kernels; array of shape (K + 1, 6, n)."""
        if self._pose_args is not None:
            J0 = self.pose_and_jacobian_unchecked(q)[2]
        else:
            self._set_positions(q)
            J0 = self._jacobian()
        K = len(qd)
        rates = np.asarray(qd, dtype=float) if K else np.zeros((1, self.n))
        return serial_derivatives(J0, self._chain_array, rates, K, _BINOM)

    def _serial_numpy(self, q: np.ndarray, qd) -> list[np.ndarray]:
        """The reference implementation of the serial-chain recursion (and the fallback)."""
        self._set_positions(q)
        J0 = self._jacobian()
        K = len(qd)
        if K == 0:
            return [J0]
        idx = self._chain
        c = len(idx)
        a = [J0[:3, idx].T]  # (c, 3) world joint axes
        # A point on each axis, fixed in the joint's inboard body; the TCP appended last.
        # Only differences of points enter, so the origin is put at the TCP.
        pts = [np.vstack((_cross(a[0], J0[3:, idx].T), np.zeros((1, 3))))]
        rates = [v[idx][:, None] for v in qd]  # q^(k+1) of the chain joints, (c, 1)
        w: list[np.ndarray] = []  # derivatives of a_i q_i'
        omega: list[np.ndarray] = []  # Omega_i^(k) = sum_{j<i} w_j^(k); TCP row: all joints
        zero = np.zeros((1, 3))
        for k in range(K):
            w.append(_binomial_sum(k, np.stack([a[m] * rates[k - m] for m in range(k + 1)])))
            omega.append(np.vstack((zero, np.cumsum(w[k], axis=0))))
            # One batched cross product per order: w x o (moments), Omega x a, Omega x p.
            lhs = np.concatenate(w[: k + 1] + [o[:c] for o in omega] + omega)
            rhs = np.concatenate([p[:c] for p in pts[k::-1]] + a[k::-1] + pts[k::-1])
            prod = _cross(lhs, rhs)
            n1 = (k + 1) * c
            moment = _binomial_sum(k, prod[:n1].reshape(k + 1, c, 3))
            a.append(_binomial_sum(k, prod[n1 : 2 * n1].reshape(k + 1, c, 3)))
            S = np.vstack((zero, np.cumsum(moment, axis=0)))
            # p_i^(k+1) = sum_m C(k, m) Omega_i^(m) x p_i^(k-m) - S_i^(k).
            pts.append(_binomial_sum(k, prod[2 * n1 :].reshape(k + 1, c + 1, 3)) - S)
        lever = [p[c] - p[:c] for p in pts]  # p_E - o_i and its derivatives
        out = [J0]
        for k in range(1, K + 1):
            Jk = np.zeros((6, self.n))
            Jk[:3, idx] = a[k].T
            prod = _cross(np.concatenate(a[: k + 1]), np.concatenate(lever[k::-1]))
            Jk[3:, idx] = _binomial_sum(k, prod.reshape(k + 1, c, 3)).T
            out.append(Jk)
        return out

    # -- any plant: AutoDiff and central differences --------------------------------

    def _jacobian_dot(self, q: np.ndarray, q_dot: np.ndarray) -> np.ndarray:
        q_ad = InitializeAutoDiff(q, q_dot.reshape(-1, 1))
        self._ad_plant.SetPositions(self._ad_context, q_ad)
        J_ad = self._ad_plant.CalcJacobianSpatialVelocity(
            self._ad_context,
            JacobianWrtVariable.kV,
            self._ad_frame,
            np.zeros(3),
            self._ad_plant.world_frame(),
            self._ad_plant.world_frame(),
        )
        return np.array(
            [[x.derivatives()[0] if x.derivatives().size else 0.0 for x in row] for row in J_ad]
        )

    def _autodiff(self, q: np.ndarray, qd: list[np.ndarray]) -> list[np.ndarray]:
        self._set_positions(q)
        out = [self._jacobian()]
        K = len(qd)
        if K == 0:
            return out
        J1 = self._jacobian_dot(q, qd[0])
        out.append(J1)
        if K == 1:
            return out
        # Time step scaled so that the joints move ~1e-4 rad per step (J' is linear in q').
        speed = max(1e-3, float(np.abs(qd[0]).max()))
        rates = qd + [np.zeros(self.n)] * (3 - K)

        def state(s: float) -> tuple[np.ndarray, np.ndarray]:
            qs = q + s * rates[0] + s**2 / 2 * rates[1] + s**3 / 6 * rates[2]
            vs = rates[0] + s * rates[1] + s**2 / 2 * rates[2]
            return qs, vs

        h = 1e-6 / speed
        plus, minus = self._jacobian_dot(*state(h)), self._jacobian_dot(*state(-h))
        out.append((plus - minus) / (2 * h))
        if K == 3:
            # Five-point second difference: truncation O(h^4), round-off ~eps |J'| / h^2.
            h = 1e-3 / speed
            f = [self._jacobian_dot(*state(s * h)) for s in (-2, -1, 1, 2)]
            out.append((-f[0] + 16 * f[1] - 30 * J1 + 16 * f[2] - f[3]) / (12 * h**2))
        return out
