"""The elastic-joint arm's rigid-link plant: the URDF loaded into a continuous MultibodyPlant.

The links are a continuous ``MultibodyPlant`` (time_step = 0) with zero rotor
inertia and one actuator per free joint; the motors and springs are not in the
plant but in :class:`seds_drake.systems.elastic_joints.PythonElasticDrive`, whose
spring-torque output drives the plant's actuation input.  Gravity is on
(Drake's default, -9.81 m/s^2 along world z).

The 5-DoF arm of the thesis's experiments (5.2: joints 6 and 7 kept constant)
is made by loading the URDF text with ``joint6`` and ``joint7`` turned into
``fixed`` joints at zero angle and their transmissions removed, so the plant
has 5 positions, 5 velocities and 5 actuators.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import Frame, JointActuatorIndex, ModelInstanceIndex
from pydrake.systems.framework import Context, DiagramBuilder, LeafSystem
from seds_drake.models import urdf_path

#: The URDF file of the arm, in models/urdf/.
ARM_URDF = "arm7.urdf"

#: Joint names of the 7-DoF arm, proximal to distal.
JOINT_NAMES_7DOF = tuple(f"joint{i}" for i in range(1, 8))

#: Joints locked (made fixed at zero) in the 5-DoF variant (thesis 5.2).
LOCKED_JOINTS_5DOF = ("joint6", "joint7")

#: Name of the tool-centre-point frame (a massless link welded to the hand).
TCP_FRAME_NAME = "tcp"


@dataclass(frozen=True)
class ArmPlant:
    """What :func:`add_arm_plant` added: the plant and the handles other builders need.

    Attributes
    ----------
    plant : MultibodyPlant
        The finalized continuous plant (n positions, n velocities, n actuators).
    scene_graph : SceneGraph
        The scene graph the plant registers its (visual) geometry with.
    model_instance : ModelInstanceIndex
        The arm's model instance.
    tcp_frame : Frame
        The tool-centre-point frame ``tcp``.
    n_dof : int
        Number of free joints, 7 or 5.
    joint_names : tuple of str
        Names of the free joints in the plant's position/velocity/actuation order.
    scene_additions : dict
        What other builders registered with this arm's scene graph, by their own
        key (e.g. :func:`seds_drake.diagrams.obstacles.add_link_collision_geometry`'s
        ids), so that each is added once.
    """

    plant: MultibodyPlant
    scene_graph: object
    model_instance: ModelInstanceIndex
    tcp_frame: Frame
    n_dof: int
    joint_names: tuple[str, ...]
    scene_additions: dict = field(default_factory=dict, compare=False, repr=False)


def arm_urdf_text(n_dof: int = 7) -> str:
    """URDF text of the arm with ``n_dof`` free joints.

    Parameters
    ----------
    n_dof : {7, 5}
        7 for the full arm; 5 locks joints 6 and 7 (fixed at zero angle) and
        drops their transmissions.

    Returns
    -------
    str
        The URDF document.
    """
    if n_dof not in (5, 7):
        raise ValueError(f"n_dof must be 7 or 5, got {n_dof!r}")
    text = urdf_path(ARM_URDF).read_text()
    if n_dof == 5:
        for name in LOCKED_JOINTS_5DOF:
            revolute = f'<joint name="{name}" type="revolute">'
            text, count = re.subn(revolute, revolute.replace("revolute", "fixed"), text)
            if count != 1:
                raise RuntimeError(f"{ARM_URDF}: joint {name} not found as a revolute joint")
            text, count = re.subn(
                rf'<transmission name="{name}_transmission">.*?</transmission>',
                "",
                text,
                flags=re.DOTALL,
            )
            if count != 1:
                raise RuntimeError(f"{ARM_URDF}: transmission of {name} not found")
    return text


def _joint_position_order(plant: MultibodyPlant, names: tuple[str, ...]) -> tuple[str, ...]:
    by_index = sorted(names, key=lambda n: plant.GetJointByName(n).position_start())
    return tuple(by_index)


def add_arm_plant(builder: DiagramBuilder, n_dof: int = 7, time_step: float = 0.0) -> ArmPlant:
    """Add the arm (and a scene graph) to ``builder`` and finalize the plant.

    Parameters
    ----------
    builder : DiagramBuilder
        The builder to add the plant and scene graph to.
    n_dof : {7, 5}
        7 for the full arm, 5 for the thesis's arm with joints 6 and 7 locked.
    time_step : float
        Plant time step in seconds; 0 (the default) gives the continuous plant
        the elastic-joint model is meant for.

    Returns
    -------
    ArmPlant
        The finalized plant, its scene graph and handles.
    """
    if n_dof not in (5, 7):
        raise ValueError(f"n_dof must be 7 or 5, got {n_dof!r}")
    if not time_step >= 0.0:
        raise ValueError(f"time_step must be >= 0, got {time_step!r}")
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=time_step)
    parser = Parser(plant)
    (model_instance,) = parser.AddModelsFromString(arm_urdf_text(n_dof), "urdf")
    # The actuators carry spring torques, not motor torques: a continuous plant
    # clamps actuation to the effort limit, which would cut the spring.  The
    # URDF's effort values are the motors' nominal limits (motor_effort_limits).
    for i in range(plant.num_actuators()):
        plant.get_mutable_joint_actuator(JointActuatorIndex(i)).set_effort_limit(np.inf)
    plant.Finalize()
    free = JOINT_NAMES_7DOF[:n_dof]
    names = _joint_position_order(plant, free)
    if plant.num_positions() != n_dof or plant.num_actuators() != n_dof:
        raise RuntimeError(
            f"arm plant has {plant.num_positions()} positions and {plant.num_actuators()} "
            f"actuators, expected {n_dof}"
        )
    for i, name in enumerate(names):
        # Spring torque i must reach joint i: actuation order == velocity order.
        joint = plant.GetJointByName(name)
        actuator = plant.GetJointActuatorByName(f"{name}_actuator")
        if joint.velocity_start() != i or actuator.input_start() != i:
            raise RuntimeError(f"arm plant: joint {name} is not at index {i}")
    return ArmPlant(
        plant=plant,
        scene_graph=scene_graph,
        model_instance=model_instance,
        tcp_frame=plant.GetFrameByName(TCP_FRAME_NAME),
        n_dof=n_dof,
        joint_names=names,
    )


def _urdf_joint_limits(arm: ArmPlant, attribute: str) -> np.ndarray:
    """One attribute of the URDF's ``<limit>`` elements, per joint of ``arm`` in joint order."""
    text = urdf_path(ARM_URDF).read_text()
    limits = []
    for name in arm.joint_names:
        match = re.search(
            rf'<joint name="{name}".*?<limit[^>]*?\b{attribute}="([0-9.eE+-]+)"',
            text,
            flags=re.DOTALL,
        )
        if match is None:
            raise RuntimeError(f"{ARM_URDF}: no {attribute} limit for {name}")
        limits.append(float(match.group(1)))
    return np.array(limits)


def motor_effort_limits(arm: ArmPlant) -> np.ndarray:
    """The motors' nominal torque limits, Nm, from the URDF's ``effort`` values.

    Returns
    -------
    ndarray of shape (n_dof,)
        Limits in joint order (the plant's own actuators are unlimited).
    """
    return _urdf_joint_limits(arm, "effort")


def joint_velocity_limits(arm: ArmPlant) -> np.ndarray:
    """The joints' speed limits, rad/s, from the URDF's ``velocity`` values.

    They bound the link speeds and, the motors sitting behind the springs on
    the same joint axes, the motor speeds (the speeds a real arm's safety
    monitor checks); the simulation does not enforce them, the run metrics
    report them (:func:`seds_drake.studies.reaching_metrics.limit_metrics`).

    Returns
    -------
    ndarray of shape (n_dof,)
        Limits in joint order.
    """
    return _urdf_joint_limits(arm, "velocity")


def make_arm_plant(n_dof: int = 7) -> tuple[ArmPlant, Context]:
    """A standalone finalized arm plant and a default context of it, for computations and tests.

    Parameters
    ----------
    n_dof : {7, 5}
        Number of free joints.

    Returns
    -------
    arm : ArmPlant
        The plant (inside a built diagram that owns it).
    context : Context
        A context of ``arm.plant`` (zero positions and velocities).
    """
    builder = DiagramBuilder()
    arm = add_arm_plant(builder, n_dof=n_dof)
    diagram = builder.Build()
    # The diagram owns the plant; keep it alive for as long as the plant is used.
    object.__setattr__(arm, "_diagram", diagram)
    diagram_context = diagram.CreateDefaultContext()
    context = arm.plant.GetMyMutableContextFromRoot(diagram_context)
    object.__setattr__(arm, "_diagram_context", diagram_context)
    return arm, context


class SinusoidJointReference(LeafSystem):
    """Joint references q_d(t) = q0 + amplitude sin(omega t) and their first four derivatives.

    ::

        +------------------------+
        |                        |--> joint_position_reference      (n, rad)
        |                        |--> joint_velocity_reference      (n, rad/s)
        | SinusoidJointReference |--> joint_acceleration_reference  (n, rad/s^2)
        |                        |--> joint_jerk_reference          (n, rad/s^3)
        |                        |--> joint_snap_reference          (n, rad/s^4)
        +------------------------+

    A smooth test and benchmark trajectory whose derivatives are exact.

    Parameters
    ----------
    q0, amplitude : array of shape (n,)
        Centre and amplitude, rad.
    frequency_hz : float
        Frequency f, Hz (omega = 2 pi f), > 0.
    """

    def __init__(self, q0: np.ndarray, amplitude: np.ndarray, frequency_hz: float):
        super().__init__()
        q0 = np.asarray(q0, dtype=float)
        amplitude = np.asarray(amplitude, dtype=float)
        if q0.ndim != 1 or amplitude.shape != q0.shape:
            raise ValueError(
                f"q0 and amplitude must be 1-D of one shape, got {q0.shape}, {amplitude.shape}"
            )
        if not (np.all(np.isfinite(q0)) and np.all(np.isfinite(amplitude))):
            raise ValueError("q0 and amplitude must be finite")
        if not (np.isfinite(frequency_hz) and frequency_hz > 0.0):
            raise ValueError(f"frequency_hz must be > 0, got {frequency_hz!r}")
        self.q0, self.amplitude = q0, amplitude
        self.omega = 2.0 * np.pi * float(frequency_hz)
        n = q0.size
        names = (
            "joint_position_reference",
            "joint_velocity_reference",
            "joint_acceleration_reference",
            "joint_jerk_reference",
            "joint_snap_reference",
        )
        self._ports = [
            self.DeclareVectorOutputPort(
                name, n, (lambda c, o, k=k: o.SetFromVector(self.value(c.get_time(), k)))
            )
            for k, name in enumerate(names)
        ]

    def value(self, t: float, order: int) -> np.ndarray:
        """d^order/dt^order q_d at time t, shape (n,)."""
        w = self.omega
        # d^k/dt^k sin(w t) = w^k sin(w t + k pi/2)
        wave = self.amplitude * w**order * np.sin(w * t + order * np.pi / 2.0)
        return self.q0 + wave if order == 0 else wave

    def get_output_port_by_order(self, order: int):
        """Output port of derivative ``order`` (0: position ... 4: snap)."""
        return self._ports[order]
