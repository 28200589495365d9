"""JointStops: the arm's mechanical joint limits as stiff one-sided spring-dampers on the links.

::

                 ┌────────────┐
    link_state ─►│ JointStops ├──► generalized_force  (n, N m; into the plant's
                 └────────────┘     applied-generalized-force input)

A continuous MultibodyPlant does not enforce the URDF's joint limits (Drake
applies them only to discrete plants), so without this system a link can
swing through its stop; an elbow that folds past its limit towards 180 deg
drives the arm into the folded singularity.  Beyond a limit, by the
penetration ``d = q - q_upper > 0`` (or ``q_lower - q > 0``), the stop pushes
back with

    tau = -k d - c d q'       (upper stop; mirrored at the lower one)

a linear spring and a Hunt-Crossley damper whose force grows with the
penetration, so it is continuous at contact and never pulls the link into
the stop.  Inside the limits the torque is exactly zero.  The controller
does not know the stops, as the controller of a real arm does not model its
hard stops.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from seds_drake.arm.elastic_drive import stop_torque
from seds_drake.core import constants
from seds_drake.core.validation import as_array, as_per_joint


class JointStops(LeafSystem):
    """One-sided spring-damper stops at joint limits (module docstring).

    Parameters
    ----------
    lower, upper : array of shape (n,)
        Joint limits, rad (lower < upper; +-inf for a joint without a stop).
    stiffness : float or array of shape (n,)
        k, N m/rad (> 0).
    damping : float or array of shape (n,)
        c, N m s/rad^2 (>= 0): the damping per radian of penetration.
    """

    def __init__(
        self, lower: ArrayLike, upper: ArrayLike, stiffness: ArrayLike, damping: ArrayLike
    ):
        super().__init__()
        lower = as_array(lower, "JointStops: lower limits", ndim=1, finite=False)
        if lower.size == 0:
            raise ValueError("JointStops: lower limits must be a non-empty 1-D array")
        n = lower.size
        lower = as_per_joint(lower, n, "JointStops: lower limits", allow_inf=True)
        upper = as_per_joint(upper, n, "JointStops: upper limits", allow_inf=True)
        if np.any(lower >= upper):
            raise ValueError(f"JointStops: need lower < upper, got {lower} and {upper}")
        self._lower, self._upper = lower, upper
        self._k = as_per_joint(stiffness, n, "JointStops: stiffness", positive=True)
        self._c = as_per_joint(damping, n, "JointStops: damping", nonnegative=True)
        self.n = n
        self._state = self.DeclareVectorInputPort("link_state", 2 * n)
        self._out = self.DeclareVectorOutputPort("generalized_force", n, self._calc)

    @property
    def lower(self) -> np.ndarray:
        return self._lower.copy()

    @property
    def upper(self) -> np.ndarray:
        return self._upper.copy()

    def torque(self, q: ArrayLike, v: ArrayLike) -> np.ndarray:
        """Stop torque (n,), N m, at link positions q and velocities v (n,)."""
        return stop_torque(q, v, self._lower, self._upper, self._k, self._c)

    def _calc(self, context, output) -> None:
        x = self._state.Eval(context)
        output.SetFromVector(self.torque(x[: self.n], x[self.n :]))

    def get_link_state_input_port(self):
        return self._state

    def get_generalized_force_output_port(self):
        return self._out


def default_joint_stops(arm_plant) -> JointStops:
    """Stops at the URDF limits of ``arm_plant``'s joints, gains from :mod:`~seds_drake.core`."""
    plant = arm_plant.plant
    n = arm_plant.n_dof
    return JointStops(
        plant.GetPositionLowerLimits(),
        plant.GetPositionUpperLimits(),
        constants.JOINT_STOP_STIFFNESS_NM_PER_RAD[:n],
        constants.JOINT_STOP_DAMPING_NMS_PER_RAD2[:n],
    )


def AddJointStops(  # noqa: N802
    builder: DiagramBuilder, arm_plant, stops: JointStops | None = None, name: str = "joint_stops"
) -> JointStops:
    """Add JointStops (default: :func:`default_joint_stops`) fed by ``arm_plant``'s state.

    The ``generalized_force`` output is left to the caller: it goes into the
    plant's applied-generalized-force input, alone or summed with other
    generalized forces (e.g. link friction).
    """
    system = builder.AddNamedSystem(name, stops or default_joint_stops(arm_plant))
    if system.n != arm_plant.n_dof:
        raise ValueError(f"JointStops has {system.n} joints, the arm {arm_plant.n_dof}")
    builder.Connect(arm_plant.plant.get_state_output_port(), system.get_link_state_input_port())
    return system
