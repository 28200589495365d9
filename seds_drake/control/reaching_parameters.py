"""The derived parameters of a reaching run, in one typed object for the controller and the drive.

A run's configuration (``seds_drake.diagrams.reaching.ReachingConfig``) names
its choices: which springs, how much stiffer, which damping, whether the
motors saturate.  :class:`ReachingParameters` holds what those choices come
to for one arm, as numbers: the springs, the motor inertia and gains, the
damping to inject, the torque and speed limits, the null-space gains, the
joint-limit weights, the stops and the link friction.  The diagram layer
derives it once per diagram, and everything downstream reads it: the compiled
controller (:meth:`ReachingParameters.controller_settings`), the C++ drive
(:meth:`ReachingParameters.drive_model`) and the modular systems (its fields).

Adding a setting is adding a field here (with its default) and setting it
where the parameters are derived.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from seds_drake.arm.elastic_drive import DriveModel, JointStopModel, LinkFrictionModel
from seds_drake.arm.springs import JointSprings
from seds_drake.control.esp import ModalDamping
from seds_drake.control.link_clearance import LinkClearance
from seds_drake.control.reaching_controller import ControllerSettings
from seds_drake.core.constants import DLS_EPSILON
from seds_drake.ds.obstacles import ObstacleField

__all__ = ["ReachingParameters"]


@dataclass(frozen=True)
class ReachingParameters:
    """What a reaching run's configuration comes to for one arm (n joints, SI units).

    Attributes
    ----------
    n : int
        Joints.
    scale : float
        Motion-generator scale s (> 0).
    reference_orders : {1, 2, 3, 4}
        Highest reference order given to the ESP law.
    task : {"position", "pose"}
    mapper_form : {"thesis", "derivative"}
    control_period : float
        The controller's sampling period, s.
    springs : JointSprings
        The arm's springs and the controller's model of them.
    motor_inertia, K_P, K_D : arrays of shape (n,)
        Motor inertia B (kg m^2) and the ESP gains.
    damping : array of shape (n,) or ModalDamping
        The link damping D the ESP law injects.
    torque_limits : array of shape (n,) or None
        The motors' torque limits, N m; None: unlimited.
    joint_speed_limits : array of shape (n,) or None
        Speed limits of the joint references, rad/s; None: off.
    max_speed : float or None
        Speed limit of the motion generator, m/s; None: off.
    max_acceleration, max_jerk : float or None
        Its frozen acceleration (m/s^2) and jerk (m/s^3) bounds; None: off.
    max_joint_speed : float
        Link speed (rad/s) at which a run stops as diverged (the default of a
        run; a simulation may set another).
    ramp_rates : tuple of 4 floats or None
        rho per order (5.10), 1/s; None: no ramp-up.
    null_space : (stiffness, damping, nominal) arrays of shape (n,), or None
        The null-space PD (5.6); None: none.
    null_space_max_speed : float or None
        Saturation of its pull, rad/s per joint; None: the linear PD.
    joint_limits : (lower, upper, buffer, floor) or None
        The projector's joint-limit weights; None: unweighted.
    joint_stops : JointStopModel or None
        Mechanical stops at the joint limits; None: none.
    link_friction : LinkFrictionModel or None
        Unmodelled link friction; None: none.
    epsilon : float
        DLS damping of the mapping.
    obstacles : ObstacleField or None
        Obstacles in the world frame the position flow is modulated around; None: none.
    obstacle_speed : float or None
        The speed limit on a grown surface, m/s; None: ``max_speed`` everywhere.
    link_clearance : LinkClearance or None
        The links' clearance task (:mod:`seds_drake.control.link_clearance`); None: off.
    """

    n: int
    scale: float
    reference_orders: int
    task: str
    mapper_form: str
    control_period: float
    springs: JointSprings
    motor_inertia: np.ndarray
    K_P: np.ndarray
    K_D: np.ndarray
    damping: np.ndarray | ModalDamping
    torque_limits: np.ndarray | None = None
    joint_speed_limits: np.ndarray | None = None
    max_speed: float | None = None
    max_acceleration: float | None = None
    max_jerk: float | None = None
    max_joint_speed: float = math.inf
    ramp_rates: tuple[float, float, float, float] | None = None
    null_space: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    null_space_max_speed: float | None = None
    joint_limits: tuple[np.ndarray, np.ndarray, float, float] | None = None
    joint_stops: JointStopModel | None = None
    link_friction: LinkFrictionModel | None = None
    epsilon: float = DLS_EPSILON
    obstacles: ObstacleField | None = None
    obstacle_speed: float | None = None
    link_clearance: LinkClearance | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.springs, JointSprings):
            raise ValueError(f"springs must be a JointSprings, got {type(self.springs).__name__}")
        if self.springs.n != self.n:
            raise ValueError(f"springs has {self.springs.n} joints, expected n = {self.n}")

    @property
    def computed_orders(self) -> int:
        """Reference orders computed (and logged): at least up to jerk."""
        return max(3, self.reference_orders)

    def controller_settings(self) -> ControllerSettings:
        """The compiled controller's settings (:class:`ControllerSettings`)."""
        return ControllerSettings(
            scale=self.scale,
            reference_orders=self.reference_orders,
            springs=self.springs,
            motor_inertia=self.motor_inertia,
            damping=self.damping,
            K_P=self.K_P,
            K_D=self.K_D,
            ramp_rates=self.ramp_rates,
            null_space=self.null_space,
            null_space_max_speed=self.null_space_max_speed,
            joint_limits=self.joint_limits,
            epsilon=self.epsilon,
            mapper_form=self.mapper_form,
            task=self.task,
            torque_limits=self.torque_limits,
            max_joint_speed=self.max_joint_speed,
            max_speed=self.max_speed,
            max_acceleration=self.max_acceleration,
            max_jerk=self.max_jerk,
            joint_speed_limits=self.joint_speed_limits,
            obstacles=self.obstacles,
            obstacle_speed=self.obstacle_speed,
            link_clearance=self.link_clearance,
        )

    def drive_model(self, torque_limits: bool = True) -> DriveModel:
        """The drive (:class:`~seds_drake.arm.elastic_drive.DriveModel`): springs, motors,
        stops, link friction and, with ``torque_limits``, the motors' saturation."""
        return DriveModel(
            self.springs,
            self.motor_inertia,
            None,
            self.joint_stops,
            self.link_friction,
            self.torque_limits if torque_limits else None,
        )
