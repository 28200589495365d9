"""TcpPose: the tool-centre-point pose and velocity of the arm, from the plant state.

::

                   ┌──────────┐
    link_state ───►│          ├──► tcp_position     (3, m, world)
                   │  TcpPose ├──► tcp_orientation  (4, w x y z, world)
                   │          ├──► tcp_velocity     (3, m/s, world)
                   └──────────┘

For a serial chain of revolute joints ending at the frame the pose and the
Jacobian come from one compiled call on the chain's parameters
(:func:`seds_drake.arm.kinematics.compiled_pose_arguments`), the same kernel as
the reference mapper's and the fast controller's; otherwise from Drake.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, JacobianWrtVariable
from pydrake.systems.framework import Context, DiagramBuilder, LeafSystem, ValueProducer

from seds_drake.arm.kinematics import TcpKinematics
from seds_drake.core.validation import require_finite


class TcpPose(LeafSystem):
    """Pose and translational velocity of a frame of ``plant`` from its state.

    Parameters
    ----------
    plant : MultibodyPlant
        A finalized MultibodyPlant (its own context is used internally,
        so the plant in a diagram is not evaluated).
    frame : Frame
        The tool-centre-point frame.
    """

    def __init__(self, plant: MultibodyPlant, frame: Frame):
        super().__init__()
        if not plant.is_finalized():
            raise ValueError("TcpPose needs a finalized MultibodyPlant")
        self._plant = plant
        self._frame = frame
        self._plant_context = plant.CreateDefaultContext()
        nx = plant.num_positions() + plant.num_velocities()
        self._nq = plant.num_positions()
        kinematics = TcpKinematics(plant, frame) if plant.num_positions() == nx // 2 else None
        self._kinematics = (
            kinematics if kinematics is not None and kinematics.compiled_pose else None
        )
        self._state = self.DeclareVectorInputPort("link_state", nx)
        cache = self.DeclareCacheEntry(
            "tcp",
            ValueProducer(allocate=lambda: AbstractValue.Make(_TcpCache()), calc=self._calc_cache),
            prerequisites_of_calc={self.all_input_ports_ticket()},
        )
        self._cache = cache
        self._pos = self.DeclareVectorOutputPort(
            "tcp_position",
            3,
            lambda c, o: o.SetFromVector(self._eval(c).position),
            prerequisites_of_calc={cache.ticket()},
        )
        self._quat = self.DeclareVectorOutputPort(
            "tcp_orientation",
            4,
            lambda c, o: o.SetFromVector(self._eval(c).quaternion),
            prerequisites_of_calc={cache.ticket()},
        )
        self._vel = self.DeclareVectorOutputPort(
            "tcp_velocity",
            3,
            lambda c, o: o.SetFromVector(self._eval(c).velocity),
            prerequisites_of_calc={cache.ticket()},
        )

    def _calc_cache(self, context: Context, value) -> None:
        x = require_finite(self._state.Eval(context), "TcpPose: link_state")
        cache = value.get_mutable_value()
        if self._kinematics is not None:
            # One compiled call on the plant's chain parameters (Drake's results to round-off).
            n = self._nq
            p, quaternion, J = self._kinematics.pose_and_jacobian_unchecked(x[:n])
            cache.position = p
            cache.quaternion = quaternion
            cache.velocity = J[3:] @ x[n:]
            return
        plant, pc = self._plant, self._plant_context
        plant.SetPositionsAndVelocities(pc, x)
        X: RigidTransform = self._frame.CalcPoseInWorld(pc)
        cache.position = X.translation().copy()
        cache.quaternion = X.rotation().ToQuaternion().wxyz()
        Jv = plant.CalcJacobianTranslationalVelocity(
            pc,
            JacobianWrtVariable.kV,
            self._frame,
            np.zeros(3),
            plant.world_frame(),
            plant.world_frame(),
        )
        cache.velocity = Jv @ x[self._nq :]

    def _eval(self, context: Context) -> "_TcpCache":
        return self._cache.Eval(context)

    def get_link_state_input_port(self):
        return self._state

    def get_tcp_position_output_port(self):
        return self._pos

    def get_tcp_orientation_output_port(self):
        return self._quat

    def get_tcp_velocity_output_port(self):
        return self._vel


class _TcpCache:
    def __init__(self):
        self.position = np.zeros(3)
        self.quaternion = np.array([1.0, 0.0, 0.0, 0.0])
        self.velocity = np.zeros(3)


def AddTcpPose(
    builder: DiagramBuilder, plant: MultibodyPlant, frame: Frame, name: str = "tcp_pose"
) -> TcpPose:
    """Add a TcpPose fed by ``plant``'s state output port."""
    system = builder.AddNamedSystem(name, TcpPose(plant, frame))
    builder.Connect(plant.get_state_output_port(), system.get_link_state_input_port())
    return system


__all__ = ["AddTcpPose", "TcpPose"]
