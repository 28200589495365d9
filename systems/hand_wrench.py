"""HandWrench: an external wrench on the hand, as the plant's applied spatial force.

::

                ┌────────────┐
    wrench ────►│ HandWrench ├──► applied_spatial_force  (list of ExternallyAppliedSpatialForce)
                └────────────┘

``wrench`` is 6 numbers in Drake's spatial order ``[torque (N m); force (N)]``,
expressed in the world frame and applied at the tool-centre point.  It models
physical interaction (a push on the hand, thesis 5.3.5).  A zero wrench gives an
empty list.
"""

from __future__ import annotations

from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce, MultibodyPlant
from pydrake.multibody.tree import Frame
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from seds_drake.core.validation import require_finite


class HandWrench(LeafSystem):
    """Apply a world-frame wrench at a frame's origin.

    Parameters
    ----------
    plant : MultibodyPlant
        The finalized plant the force acts on.
    frame : Frame
        Frame whose origin is the point of application (the TCP).
    """

    def __init__(self, plant: MultibodyPlant, frame: Frame):
        super().__init__()
        body = frame.body()
        self._body_index = body.index()
        # Point of application in the body frame: the frame's fixed offset.
        self._p_BoBq_B = frame.GetFixedPoseInBodyFrame().translation().copy()
        self._wrench = self.DeclareVectorInputPort("wrench", 6)
        self._out = self.DeclareAbstractOutputPort(
            "applied_spatial_force",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc,
            # Only the wrench matters; without this the force list would be rebuilt
            # at every integrator stage.
            prerequisites_of_calc={self._wrench.ticket()},
        )

    def _calc(self, context, output) -> None:
        w = require_finite(self._wrench.Eval(context), "HandWrench: wrench")
        if not w.any():
            # No wrench, no force: the plant then skips the spatial-force pass at every stage.
            output.set_value([])
            return
        force = ExternallyAppliedSpatialForce()
        force.body_index = self._body_index
        force.p_BoBq_B = self._p_BoBq_B
        force.F_Bq_W = SpatialForce(tau=w[:3], f=w[3:])
        output.set_value([force])

    def get_wrench_input_port(self):
        return self._wrench

    def get_applied_spatial_force_output_port(self):
        return self._out


def AddHandWrench(
    builder: DiagramBuilder, plant: MultibodyPlant, frame: Frame, name: str = "hand_wrench"
) -> HandWrench:
    """Add a HandWrench connected to ``plant``'s applied-spatial-force input."""
    system = builder.AddNamedSystem(name, HandWrench(plant, frame))
    builder.Connect(
        system.get_applied_spatial_force_output_port(), plant.get_applied_spatial_force_input_port()
    )
    return system
