"""What a :class:`~seds_drake.diagrams.reaching.config.ReachingConfig` comes to for one arm.

:func:`reaching_parameters` derives, once per diagram, the typed
:class:`~seds_drake.control.reaching_parameters.ReachingParameters` that the
controller, the drive and the modular systems read; :func:`joint_springs`,
:func:`link_damping`, :func:`torque_limits`, :func:`joint_speed_limits`,
:func:`null_space_gains` and :func:`obstacle_field` are its parts.

A setting derived for the arm is a field of ``ReachingParameters`` set in
:func:`reaching_parameters`.
"""

from __future__ import annotations

import math

import numpy as np
from seds_drake.diagrams.arm import ArmPlant, joint_velocity_limits, motor_effort_limits
from seds_drake.diagrams.link_clearance import link_clearance_of
from seds_drake.diagrams.obstacle_runs import refuse_overlaps
from seds_drake.diagrams.reaching.config import MAX_JOINT_SPEED_RAD_S, ReachingConfig
from seds_drake.diagrams.workspace import robot_frame_origin
from seds_drake.systems.null_space_pd import default_null_space_gains

from seds_drake.arm.elastic_drive import JointStopModel, LinkFrictionModel
from seds_drake.arm.springs import JointSprings, default_joint_springs
from seds_drake.control.esp import ModalDamping
from seds_drake.control.reaching_parameters import ReachingParameters
from seds_drake.core import constants
from seds_drake.ds.obstacles import ObstacleField


def joint_springs(config: ReachingConfig, n: int) -> JointSprings:
    """The springs of a run (the arm's and the controller's model): ``config.spring``'s
    default springs with their stiffness k0 times ``config.spring_stiffness_scale``."""
    springs = default_joint_springs(n, linear=config.spring == "linear")
    if config.spring_stiffness_scale == 1.0:
        return springs
    return JointSprings(config.spring_stiffness_scale * springs.stiffness, springs.progression)


def link_damping(config: ReachingConfig, springs: JointSprings) -> np.ndarray | ModalDamping:
    """The link damping D the ESP controller injects in a run (``config.link_damping``)."""
    if config.link_damping == "diagonal":
        n = springs.n
        return math.sqrt(config.spring_stiffness_scale) * constants.ESP_LINK_DAMPING_NMS_PER_RAD[:n]
    return ModalDamping.for_springs(springs, constants.ESP_LINK_DAMPING_RATIO)


def null_space_gains(
    config: ReachingConfig, n: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The null-space PD's (stiffness, damping, nominal posture) of a run, or None with it off.

    The gains are :func:`~seds_drake.systems.null_space_pd.default_null_space_gains`; the
    nominal posture is ``config.null_space_nominal`` when given (rad), else the default one.
    """
    if not config.null_space:
        return None
    stiffness, damping, nominal = default_null_space_gains(n)
    if config.null_space_nominal is not None:
        nominal = np.array(config.null_space_nominal, dtype=float)
    return stiffness, damping, nominal


def torque_limits(config: ReachingConfig, arm: ArmPlant) -> np.ndarray | None:
    """The motors' torque limits of a run, N m: the URDF's effort limits times
    ``config.torque_limit_scale``, or None with ``actuator_limits`` off."""
    if not config.actuator_limits:
        return None
    return config.torque_limit_scale * motor_effort_limits(arm)


def joint_speed_limits(config: ReachingConfig, arm: ArmPlant) -> np.ndarray | None:
    """The joint references' speed limits of a run, rad/s: the URDF's joint velocity
    limits times ``config.joint_speed_fraction``, or None with it off."""
    if config.joint_speed_fraction is None:
        return None
    return config.joint_speed_fraction * joint_velocity_limits(arm)



def joint_limit_weight_floor(config: ReachingConfig) -> float:
    """The projector's joint-limit weight at a limit: the config's, else the constant's."""
    floor = config.joint_limit_weight_floor
    return constants.JOINT_LIMIT_WEIGHT_FLOOR if floor is None else float(floor)


def reaching_parameters(config: ReachingConfig, arm: ArmPlant) -> ReachingParameters:
    """What ``config`` comes to for ``arm``, derived once (:class:`ReachingParameters`).

    The springs, motor inertia, gains and damping of the ESP law, the torque
    and speed limits, the null-space gains, the joint-limit weights of the
    projector, the stops and the link friction, from
    :mod:`seds_drake.core.constants` and the arm's URDF limits.
    """
    config.validate()
    plant = arm.plant
    n = arm.n_dof
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    springs = joint_springs(config, n)
    weights = None
    if config.avoid_joint_limits:
        weights = (
            lower,
            upper,
            constants.JOINT_LIMIT_BUFFER_RAD,
            joint_limit_weight_floor(config),
        )
    stops = None
    if config.joint_stops:
        stops = JointStopModel.create(
            lower,
            upper,
            constants.JOINT_STOP_STIFFNESS_NM_PER_RAD[:n],
            constants.JOINT_STOP_DAMPING_NMS_PER_RAD2[:n],
        )
    friction = None
    if config.link_friction:
        friction = LinkFrictionModel.create(
            config.link_friction * constants.LINK_VISCOUS_FRICTION_NMS_PER_RAD[:n],
            config.link_friction * constants.LINK_COULOMB_FRICTION_NM[:n],
            constants.LINK_COULOMB_SMOOTHING_RAD_PER_S,
            n,
        )
    return ReachingParameters(
        n=n,
        scale=config.scale,
        reference_orders=config.reference_orders,
        task="pose" if config.orientation else "position",
        mapper_form=config.mapper_form,
        control_period=config.control_period,
        springs=springs,
        motor_inertia=constants.MOTOR_INERTIA_KGM2[:n],
        K_P=constants.ESP_KP_NM_PER_RAD[:n],
        K_D=constants.ESP_KD_NMS_PER_RAD[:n],
        damping=link_damping(config, springs),
        torque_limits=torque_limits(config, arm),
        joint_speed_limits=joint_speed_limits(config, arm),
        max_speed=config.max_speed,
        max_acceleration=config.max_acceleration,
        max_jerk=config.max_jerk,
        max_joint_speed=MAX_JOINT_SPEED_RAD_S,
        ramp_rates=tuple(constants.RAMP_UP_RATES) if config.ramp_up else None,
        null_space=null_space_gains(config, n),
        null_space_max_speed=config.null_space_max_speed,
        joint_limits=weights,
        joint_stops=stops,
        link_friction=friction,
        obstacles=(field := obstacle_field(config, arm)),
        obstacle_speed=config.obstacle_speed,
        link_clearance=link_clearance_of(config, arm, field),
    )


def obstacle_field(config: ReachingConfig, arm: ArmPlant) -> ObstacleField | None:
    """``config``'s obstacles in the world frame of ``arm`` (None without any), grown by the
    TCP radius plus the margin; overlapping grown obstacles are refused (one line)."""
    obstacles = config.obstacle_field(robot_frame_origin(arm))
    if obstacles is None:
        return None
    refuse_overlaps(obstacles)
    return obstacles
