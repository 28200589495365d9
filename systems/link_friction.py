"""LinkFriction: unmodelled joint friction on the links (off unless asked for).

::

                 ┌──────────────┐
    link_state ─►│ LinkFriction ├──► generalized_force  (n, N m; into the plant's
                 └──────────────┘     applied-generalized-force input)

tau_f = -c v - f tanh(v / v_s): viscous coefficient c (N m s/rad), Coulomb
level f (N m) smoothed over v_s (rad/s).  The controller does not know about
it; it is the model mismatch behind the thesis's steady-state error (5.3.7).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from seds_drake.arm.elastic_drive import link_friction_torque
from seds_drake.core.constants import LINK_COULOMB_SMOOTHING_RAD_PER_S
from seds_drake.core.validation import as_int, as_per_joint, as_positive


class LinkFriction(LeafSystem):
    """Viscous plus smoothed Coulomb friction on n joints.

    Parameters
    ----------
    viscous : array_like
        c, N m s/rad, scalar or (n,), >= 0.
    coulomb : array_like
        f, N m, scalar or (n,), >= 0.
    n : int
        Number of joints.
    smoothing : float
        v_s, rad/s, > 0.
    """

    def __init__(
        self,
        viscous: ArrayLike,
        coulomb: ArrayLike,
        n: int,
        smoothing: float = LINK_COULOMB_SMOOTHING_RAD_PER_S,
    ):
        super().__init__()
        n = as_int(n, "LinkFriction: n", minimum=1)
        self._c = as_per_joint(viscous, n, "LinkFriction: viscous friction", nonnegative=True)
        self._f = as_per_joint(coulomb, n, "LinkFriction: coulomb friction", nonnegative=True)
        self._vs = as_positive(smoothing, "LinkFriction: smoothing")
        self._n = n
        self._state = self.DeclareVectorInputPort("link_state", 2 * n)
        self._out = self.DeclareVectorOutputPort("generalized_force", n, self._calc)

    def torque(self, v: np.ndarray) -> np.ndarray:
        """Friction torque (n,) at joint velocities v (n,)."""
        return link_friction_torque(v, self._c, self._f, self._vs)

    def _calc(self, context, output) -> None:
        v = self._state.Eval(context)[self._n :]
        output.SetFromVector(self.torque(v))

    def get_link_state_input_port(self):
        return self._state

    def get_generalized_force_output_port(self):
        return self._out


def AddLinkFriction(
    builder: DiagramBuilder,
    arm_plant,
    viscous,
    coulomb,
    name: str = "link_friction",
    connect: bool = True,
) -> LinkFriction:
    """Add LinkFriction fed by ``arm_plant``'s state.

    With ``connect`` its output goes into the plant's applied-generalized-force
    input; otherwise it is left to the caller (to sum it with other forces).
    """
    plant = arm_plant.plant
    system = builder.AddNamedSystem(name, LinkFriction(viscous, coulomb, plant.num_velocities()))
    builder.Connect(plant.get_state_output_port(), system.get_link_state_input_port())
    if connect:
        builder.Connect(
            system.get_generalized_force_output_port(),
            plant.get_applied_generalized_force_input_port(),
        )
    return system
