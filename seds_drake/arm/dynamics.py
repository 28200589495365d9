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

all in generalized forces, N m for revolute joints.  The kernels live in
:mod:`seds_drake.kernels.chain`, compiled with numba, and can be called
from other compiled code.  The numpy implementations (6x6 spatial algebra,
Featherstone's textbook form) are their independent reference, and the two
agree to ~1e-14; the numpy path is there for checking, not for a control
loop.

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
(``PARAM_COLUMNS`` names the columns; :mod:`seds_drake.kernels.chain`
describes them), ``dof`` (n,) int64, the velocity (= position) index of
each row's joint in the plant's vectors, and ``gravity`` (3,), the gravity
vector in world, m/s^2; ``q``, ``v``, ``vdot`` are in the plant's order
(rad, rad/s, rad/s^2).

:meth:`ChainDynamics.packed` returns ``(params, dof, gravity)``; the
compiled kernels ``inverse_dynamics_kernel``, ``mass_matrix_kernel``,
``bias_term_kernel`` and ``gravity_kernel`` (module level, ``nogil``) take
them as their first arguments.  Several evaluations at one ``q`` can share
the joint rotations: ``rotations_kernel(params, dof, q)`` gives them, and
``rotated_inverse_dynamics_kernel`` and ``rotated_mass_matrix_kernel`` take
them in place of ``q`` (the same results, bit for bit).
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex, Joint
from pydrake.systems.framework import Context

from seds_drake.core.validation import as_vector, require_finite
from seds_drake.kernels import chain as _chain_kernels
from seds_drake.kernels.chain import (
    N_PARAMS,
    PARAM_COLUMNS,
    bias_term_numpy,
    gravity_numpy,
    inverse_dynamics_numpy,
    mass_matrix_numpy,
)

_F64 = np.dtype(np.float64)

__all__ = [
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

#: ``inverse_dynamics_kernel(params, dof, gravity, q, v, vdot, with_gravity) -> tau (n,)``
inverse_dynamics_kernel = _chain_kernels.inverse_dynamics
#: ``mass_matrix_kernel(params, dof, q) -> M (n, n)``
mass_matrix_kernel = _chain_kernels.mass_matrix
#: ``bias_term_kernel(params, dof, q, v) -> C(q, v) v (n,)``
bias_term_kernel = _chain_kernels.bias_term
#: ``gravity_kernel(params, dof, gravity, q) -> g(q) (n,)``
gravity_kernel = _chain_kernels.gravity_term
#: ``rotations_kernel(params, dof, q) -> R (n, 3, 3)``: the joint rotations the others use
rotations_kernel = _chain_kernels.joint_rotations
#: ``rotated_inverse_dynamics_kernel(params, dof, gravity, R, v, vdot, with_gravity) -> tau``:
#: ``inverse_dynamics_kernel`` at the q of ``R = rotations_kernel(params, dof, q)``
rotated_inverse_dynamics_kernel = _chain_kernels.rnea
#: ``rotated_mass_matrix_kernel(params, dof, R, n) -> M (n, n)``: ``mass_matrix_kernel`` at
#: the q of ``R``
rotated_mass_matrix_kernel = _chain_kernels.crba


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
    the compiled kernels and do not touch the plant.  See the module
    docstring for the terms included.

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
        self._compiled = True  # False selects the numpy reference (benchmarks, tests)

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
        # Per-call cost matters here (the methods are benchmarked one call at a time): a
        # float64 vector of the right shape passes as is, anything else takes the full rule.
        if type(value) is np.ndarray and value.dtype is _F64 and value.shape == self._shape:
            return value
        return as_vector(value, self.n, name, finite=False)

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
            return _chain_kernels.checked_gravity_term(
                self.params, self.dof, self.gravity_vector, q
            )
        require_finite(q, "q")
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
            return _chain_kernels.checked_mass_matrix(self.params, self.dof, q)
        require_finite(q, "q")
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
            return _chain_kernels.checked_bias_term(self.params, self.dof, q, v)
        require_finite(q, "q")
        require_finite(v, "v")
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
            return _chain_kernels.checked_inverse_dynamics(*args)
        require_finite(q, "q")
        require_finite(v, "v")
        require_finite(vdot, "vdot")
        return inverse_dynamics_numpy(*args)
