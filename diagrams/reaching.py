"""The closed-loop reaching diagram: learned motion generator -> elastic arm (thesis Fig. 4.1).

::

    target_position ────────────┐
    target_orientation ─┐       │
                        ▼       ▼
    TcpPose ─► (QuatDsSystem) SedsSystem ─► RampUpScaler ─► JacobianReferenceMapper
       ▲                                       NullSpacePD ─►│    ▲ q'', q''' from
       │                            joint references ≤ order ▼    LinkDerivativeEstimator
    MultibodyPlant ◄─ spring torque ─ ElasticJoints ◄─ u ─ EspController (1 kHz)
       ▲        ▲
       │        └── LinkFriction (optional, unmodelled)
    external_wrench ── HandWrench

Exported input ports: ``target_position`` (3, m, world), ``target_orientation``
(4, w x y z, only with ``orientation=True``) and ``external_wrench`` (6,
[torque; force] in world at the TCP).  Every reference and state is logged.

The controller chain is sampled: the EspController holds its torque for one
``control_period`` (1 ms by default, like a real-time robot controller), so
SEDS, the ramp-up, the mapper, the null-space PD and the link-derivative
estimator are evaluated once per tick, not at every integrator stage.

Reference orders: ``reference_orders`` = 1 gives the controller only the
joint velocity reference (thesis 5.3.2), 2 adds acceleration, 3 jerk (5.3.3),
4 snap (our extension).  Orders that do not reach the controller are still
computed up to jerk and logged, so tracking errors can be compared (Fig. 5.9).
"""

# No ``from __future__ import annotations`` here: pydrake's yaml_load_typed
# reads the field types of ReachingConfig and Event, which must be real types.
import copy
import dataclasses
import math
import typing
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import Diagram, DiagramBuilder, EventStatus
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    DiscreteTimeDelay,
    LogVectorOutput,
    Multiplexer,
    ZeroOrderHold,
)
from seds_drake.diagrams.arm import (
    ArmPlant,
    add_arm_plant,
    joint_velocity_limits,
    make_arm_plant,
    motor_effort_limits,
)
from seds_drake.diagrams.workspace import solve_configuration
from seds_drake.systems.elastic_drive import AddElasticDrive, default_drive_model
from seds_drake.systems.elastic_joints import AddElasticJoints
from seds_drake.systems.esp_controller import AddEspController
from seds_drake.systems.hand_wrench import AddHandWrench
from seds_drake.systems.jacobian_reference_mapper import AddJacobianReferenceMapper
from seds_drake.systems.joint_speed_limiter import AddJointSpeedLimiter
from seds_drake.systems.joint_stops import AddJointStops
from seds_drake.systems.link_derivatives import LinkDerivativeEstimator
from seds_drake.systems.link_friction import AddLinkFriction
from seds_drake.systems.null_space_pd import AddNullSpacePD
from seds_drake.systems.ramp_up_scaler import AddRampUpScaler
from seds_drake.systems.reaching_controller_system import AddReachingController
from seds_drake.systems.seds_system import AddSedsSystem
from seds_drake.systems.tcp_pose import AddTcpPose

from seds_drake.arm.springs import JointSprings, default_joint_springs
from seds_drake.control.esp import ModalDamping
from seds_drake.core import constants
from seds_drake.core.validation import as_positive, as_vector, require_stable_model
from seds_drake.ds.speed_limit import check_max_speed

ORDER_NAMES = ("velocity", "acceleration", "jerk", "snap")

#: Link speed that stops a run as diverged, rad/s (a human-size arm moves at a few rad/s).
MAX_JOINT_SPEED_RAD_S = 20.0


class ReachingDiverged(RuntimeError):
    """A closed-loop run left the arm's sane operating range (see ``max_joint_speed``)."""


SPRINGS = ("progressive", "linear")
#: "fast": one ReachingControllerSystem; "modular": one LeafSystem per module.
CONTROLLERS = ("fast", "modular")
#: "symbolic": the drive side in C++ (ElasticDrive);
#: "python": ElasticJoints, JointStops and LinkFriction (the reference).
DRIVES = ("symbolic", "python")
INTEGRATORS = ("runge_kutta2", "runge_kutta3", "runge_kutta5")
#: "modal": D(q) = 2 zeta (M(q) # K) (seds_drake.control.esp.ModalDamping); "diagonal": the
#: thesis's constant diagonal D (constants.ESP_LINK_DAMPING_NMS_PER_RAD).
LINK_DAMPINGS = ("modal", "diagonal")


def default_simulator_config() -> SimulatorConfig:
    """The reaching runs' integration: RK3 with fixed 1 ms steps (the control period).

    A 1 ms RK3 step is well inside its stability limit for the arm's springs,
    stops and motors, and tests compare it with a quarter of the step and with
    error control.  Error control gains nothing with a 1 kHz controller (it
    never shrinks a step here) and costs a quarter more steps after the first
    second: the periodic event times and the integrator's accumulated time then
    differ in the last bit, and each such tick adds a tiny step.
    """
    return SimulatorConfig(
        integration_scheme="runge_kutta3",
        max_step_size=1e-3,
        accuracy=1e-4,
        use_error_control=False,
        target_realtime_rate=0.0,
        publish_every_time_step=False,
    )


def _simulator_fields(config: SimulatorConfig) -> dict[str, Any]:
    return {f.name: getattr(config, f.name) for f in SimulatorConfig.__fields__}


@dataclass(eq=False)
class ReachingConfig:
    """What a reaching run is made of: plain values and a Drake SimulatorConfig (YAML-loadable).

    Construction, :meth:`replace` and :meth:`validate` check the values;
    :func:`build_reaching_diagram` validates again, so a field changed in
    place is checked before it is used.

    Attributes
    ----------
    n_dof : {5, 7}
        5: the thesis's arm with joints 6-7 locked, position task; 7: full arm.
    scale : float
        Constant multiplying the motion generator (thesis 5.3.2 uses 5).
    reference_orders : {1, 2, 3, 4}
        Highest reference order given to the controller (1 velocity only ... 4 snap).
    spring : {"progressive", "linear"}
        Joint spring model (both the arm's and the controller's).
    ramp_up : bool
        Scale references by psi(t) = min(1, rho t) at start (5.10).
    null_space : bool
        Add the null-space PD (5.6).
    control_period : float
        Sampling period of the controller chain, s.
    esp_mode : {"velocity", "tracking"}
        "velocity" is the thesis's q_d = q (no position error).
    mapper_form : {"thesis", "derivative"}
        The mapping (5.1) as printed, or exact time derivatives of (5.1a).
    orientation : bool
        Also track orientation with a QuatDS (7-DoF arm, pose task).
    link_friction : float
        Unmodelled joint friction on the links, as a multiple of the per-joint
        defaults in :mod:`seds_drake.core.constants` (viscous and Coulomb); 0 = off.
    joint_stops : bool
        Model the mechanical stops at the URDF joint limits
        (:mod:`seds_drake.systems.joint_stops`); the continuous plant does not
        enforce limits by itself.
    avoid_joint_limits : bool
        The mapper projects the null-space motion with joint weights that fall
        near a limit, so a joint at its stop is not pushed further into it.
    log_period : float
        Logging period, s.
    simulator : pydrake.systems.analysis.SimulatorConfig
        How the continuous plant and motors are integrated, applied with
        ``ApplySimulatorConfig`` (default :func:`default_simulator_config`).
        ``integration_scheme`` is one of :data:`INTEGRATORS`; ``start_time``
        stays 0 because event times and durations count from the start.
        ``max_step_size`` is independent of ``control_period``: with a
        different control period, set it too if the step should follow.
    controller : {"fast", "modular"}
        "fast": the control chain as one ReachingControllerSystem (one
        compiled call per tick, :mod:`seds_drake.control.reaching_controller`);
        "modular": one LeafSystem per module (TcpPose, SedsSystem, RampUpScaler,
        NullSpacePD, LinkDerivativeEstimator, JacobianReferenceMapper,
        EspController).  Both compute the same torques.
    drive : {"symbolic", "python"}
        The motors, springs, stops and friction as C++ symbolic systems
        (ElasticDrive) or as the Python reference systems (ElasticJoints,
        JointStops, LinkFriction).
    actuator_limits : bool
        The motors saturate at their torque limits (the URDF's effort values
        times ``torque_limit_scale``), and the controller is told them.
    torque_limit_scale : float
        Multiple of the URDF's effort limits (> 0).
    max_speed : float or None
        Speed limit of the motion generator, m/s: the flow is time-scaled so that
        the reference speed stays below it, with exact derivatives
        (:mod:`seds_drake.ds.speed_limit`); None: off.
    joint_speed_fraction : float or None
        Speed limit of the joint references as a fraction (> 0) of the URDF's
        joint velocity limits: the joint reference curve is time-scaled so that
        ``sum_i (q'_i / (fraction v_i))^2`` stays below 1, with exact derivatives
        (:func:`seds_drake.ds.speed_limit.joint_speed_limited_references`), which
        slows the motion where the arm nears a singular posture; None: off.
    link_damping : {"modal", "diagonal"}
        The link damping D the ESP controller injects (2.10a): "modal" (default),
        every link mode damped with ``constants.ESP_LINK_DAMPING_RATIO`` in every
        configuration; "diagonal", the thesis's constant diagonal
        ``constants.ESP_LINK_DAMPING_NMS_PER_RAD`` (times the square root of
        ``spring_stiffness_scale``, which keeps its damping ratios).
    actuation_delay_ticks : int
        Control ticks (>= 0) between the controller computing a torque and the
        motors receiving it, as a real arm's bus adds; 0: the torque acts from
        the tick that computed it.  The controller being a function of the
        measured state (and of time only through the ramp-up), one tick of
        actuation delay is one tick of sensing delay.
    spring_stiffness_scale : float
        Multiple (> 0) of the springs' stiffness k0 (the progression is kept),
        for the arm's springs and the controller's model of them alike.
    """

    n_dof: int = 5
    scale: float = 1.0
    reference_orders: int = 3
    spring: str = "progressive"
    ramp_up: bool = True
    null_space: bool = True
    control_period: float = 1e-3
    esp_mode: str = "velocity"
    mapper_form: str = "thesis"
    orientation: bool = False
    link_friction: float = 0.0
    joint_stops: bool = True
    avoid_joint_limits: bool = True
    log_period: float = 2e-3
    simulator: SimulatorConfig = field(default_factory=default_simulator_config)
    controller: str = "fast"
    drive: str = "symbolic"
    actuator_limits: bool = True
    torque_limit_scale: float = 1.0
    max_speed: typing.Optional[float] = None  # noqa: UP045 (yaml_load_typed reads typing.Optional)
    joint_speed_fraction: typing.Optional[float] = None  # noqa: UP045
    link_damping: str = "modal"
    actuation_delay_ticks: int = 0
    spring_stiffness_scale: float = 1.0

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ValueError naming the first field whose value is out of range."""
        if self.n_dof not in (5, 7):
            raise ValueError(f"n_dof must be 5 or 7, got {self.n_dof!r}")
        if not (np.isfinite(self.scale) and self.scale > 0):
            raise ValueError(f"scale must be a positive number, got {self.scale!r}")
        if self.reference_orders not in (1, 2, 3, 4):
            raise ValueError(
                f"reference_orders must be 1, 2, 3 or 4, got {self.reference_orders!r}"
            )
        if self.spring not in SPRINGS:
            raise ValueError(f"spring must be one of {SPRINGS}, got {self.spring!r}")
        if not self.control_period > 0:
            raise ValueError(f"control_period must be > 0 s, got {self.control_period!r}")
        if not self.log_period > 0:
            raise ValueError(f"log_period must be > 0 s, got {self.log_period!r}")
        if self.orientation and self.n_dof != 7:
            raise ValueError("orientation tracking needs the 7-DoF arm (n_dof=7)")
        if not (np.isfinite(self.link_friction) and self.link_friction >= 0):
            raise ValueError(f"link_friction must be >= 0, got {self.link_friction!r}")
        if not (np.isfinite(self.torque_limit_scale) and self.torque_limit_scale > 0):
            raise ValueError(
                f"torque_limit_scale must be a number > 0, got {self.torque_limit_scale!r}"
            )
        if self.max_speed is not None:
            check_max_speed(self.max_speed)
        if self.joint_speed_fraction is not None and not (
            np.isfinite(self.joint_speed_fraction) and self.joint_speed_fraction > 0
        ):
            raise ValueError(
                f"joint_speed_fraction must be a number > 0, got {self.joint_speed_fraction!r}"
            )
        if self.link_damping not in LINK_DAMPINGS:
            raise ValueError(
                f"link_damping must be one of {LINK_DAMPINGS}, got {self.link_damping!r}"
            )
        if not (
            isinstance(self.actuation_delay_ticks, int | np.integer)
            and not isinstance(self.actuation_delay_ticks, bool)
            and self.actuation_delay_ticks >= 0
        ):
            raise ValueError(
                f"actuation_delay_ticks must be an integer >= 0, got {self.actuation_delay_ticks!r}"
            )
        if not (np.isfinite(self.spring_stiffness_scale) and self.spring_stiffness_scale > 0):
            raise ValueError(
                f"spring_stiffness_scale must be a number > 0, got {self.spring_stiffness_scale!r}"
            )
        if self.controller not in CONTROLLERS:
            raise ValueError(f"controller must be one of {CONTROLLERS}, got {self.controller!r}")
        if self.drive not in DRIVES:
            raise ValueError(f"drive must be one of {DRIVES}, got {self.drive!r}")
        if self.controller == "fast" and self.esp_mode != "velocity":
            raise ValueError("the fast controller runs velocity mode; use controller='modular'")
        self._validate_simulator()

    def _validate_simulator(self) -> None:
        sim = self.simulator
        if not isinstance(sim, SimulatorConfig):
            raise ValueError(f"simulator must be a SimulatorConfig, got {sim!r}")
        if sim.integration_scheme not in INTEGRATORS:
            raise ValueError(
                f"simulator.integration_scheme must be one of {INTEGRATORS}, "
                f"got {sim.integration_scheme!r}"
            )
        if not (np.isfinite(sim.max_step_size) and sim.max_step_size > 0):
            raise ValueError(f"simulator.max_step_size must be > 0 s, got {sim.max_step_size!r}")
        if not (np.isfinite(sim.accuracy) and sim.accuracy > 0):
            raise ValueError(f"simulator.accuracy must be > 0, got {sim.accuracy!r}")
        if not sim.target_realtime_rate >= 0:
            raise ValueError(
                f"simulator.target_realtime_rate must be >= 0, got {sim.target_realtime_rate!r}"
            )
        if sim.start_time != 0:
            raise ValueError(
                f"simulator.start_time must be 0 (event times count from the start of a run), "
                f"got {sim.start_time!r}"
            )

    def replace(self, **changes: Any) -> "ReachingConfig":
        """A copy with some fields changed (validated again)."""
        changes.setdefault("simulator", copy.deepcopy(self.simulator))
        return dataclasses.replace(self, **changes)

    def _key(self) -> tuple:
        return tuple(
            tuple(_simulator_fields(self.simulator).items())
            if f.name == "simulator"
            else getattr(self, f.name)
            for f in dataclasses.fields(self)
        )

    def __eq__(self, other: object) -> bool:
        # SimulatorConfig compares by identity; compare its fields instead.
        if not isinstance(other, ReachingConfig):
            return NotImplemented
        return self._key() == other._key()

    def __getstate__(self) -> dict[str, Any]:
        # SimulatorConfig cannot be pickled; its fields can.
        return {**self.__dict__, "simulator": _simulator_fields(self.simulator)}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update({**state, "simulator": SimulatorConfig(**state["simulator"])})


@dataclass
class ReachingDiagram:
    """A built reaching diagram and handles to its parts.

    Attributes
    ----------
    diagram : Diagram
    config : ReachingConfig
    arm : ArmPlant
    systems : dict of name -> System
    loggers : dict of signal name -> VectorLogSink
    """

    diagram: Diagram
    config: ReachingConfig
    arm: ArmPlant
    systems: dict[str, Any]
    loggers: dict[str, Any] = field(default_factory=dict)

    def input_port(self, name: str):
        return self.diagram.GetInputPort(name)


def build_reaching_diagram(
    config: ReachingConfig, seds, quatds=None, meshcat=None, log: bool = True
) -> ReachingDiagram:
    """Wire the motion generator(s), the control stack and the elastic arm (module docstring).

    Parameters
    ----------
    config : ReachingConfig
    seds : SEDS
        The position motion generator, in xi = x - x* coordinates (d = 3).
    quatds : QuatDS, optional
        The orientation motion generator; needed when ``config.orientation``.
    meshcat : pydrake.geometry.Meshcat, optional
        Adds a MeshcatVisualizer when given.
    log : bool
        Add the loggers (off only for pictures of the wiring).
    """
    config.validate()
    require_stable_model(seds, "the SEDS model")
    if getattr(seds, "n_features_in_", None) != 3:
        raise ValueError("the position motion generator must be a fitted 3-D SEDS model")
    if config.orientation:
        if quatds is None:
            raise ValueError("config.orientation is set but no QuatDS model was given")
        require_stable_model(quatds, "the QuatDS model")
    builder = DiagramBuilder()
    arm = add_arm_plant(builder, n_dof=config.n_dof)
    plant = arm.plant
    springs = joint_springs(config, arm.n_dof)
    limits = torque_limits(config, arm)
    systems: dict[str, Any] = {"plant": plant}
    drive = _add_drive(builder, arm, config, springs, limits, systems)
    if config.controller == "fast":
        logged = _add_fast_chain(builder, arm, config, seds, quatds, drive, log, systems)
    else:
        logged = _add_modular_chain(builder, arm, config, seds, quatds, drive, limits, systems)
    wrench = AddHandWrench(builder, plant, arm.tcp_frame)
    builder.ExportInput(wrench.get_wrench_input_port(), "external_wrench")
    systems["hand_wrench"] = wrench
    if meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer

        systems["visualizer"] = MeshcatVisualizer.AddToBuilder(builder, arm.scene_graph, meshcat)
    loggers = {}
    # The fast loop records its signal row at every tick itself (no logger events) and
    # keeps every log_period's worth afterwards (_tick_signals).
    for name, port in logged.items() if log else ():
        logger = LogVectorOutput(port, builder, config.log_period)
        logger.set_name(f"log_{name}")
        loggers[name] = logger
    diagram = builder.Build()
    diagram.set_name("reaching")
    return ReachingDiagram(
        diagram=diagram, config=config, arm=arm, systems=systems, loggers=loggers
    )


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


def _add_drive(builder, arm, config, springs, limits, systems):
    """The motors, springs, stops and friction: C++ (ElasticDrive) or the Python reference."""
    plant = arm.plant
    n = arm.n_dof
    if config.drive == "symbolic":
        # The fast controller's tick clips its torque to these limits itself (and flags
        # it), so its drive takes them through unchanged: a PassThrough is evaluated only
        # when the torque changes, a Saturation at every integrator stage.
        model = default_drive_model(
            arm,
            springs=springs,
            joint_stops=config.joint_stops,
            link_friction=config.link_friction,
            torque_limits=None if config.controller == "fast" else limits,
        )
        drive = AddElasticDrive(builder, arm, model)
        systems["elastic_joints"] = drive
        return drive
    joints = AddElasticJoints(builder, arm, springs=springs, torque_limits=limits)
    systems["elastic_joints"] = joints
    link_forces = []
    if config.link_friction > 0:
        systems["link_friction"] = AddLinkFriction(
            builder,
            arm,
            config.link_friction * constants.LINK_VISCOUS_FRICTION_NMS_PER_RAD[:n],
            config.link_friction * constants.LINK_COULOMB_FRICTION_NM[:n],
            connect=False,
        )
        link_forces.append(systems["link_friction"].get_generalized_force_output_port())
    if config.joint_stops:
        systems["joint_stops"] = AddJointStops(builder, arm)
        link_forces.append(systems["joint_stops"].get_generalized_force_output_port())
    if link_forces:
        total = link_forces[0]
        if len(link_forces) > 1:
            adder = builder.AddNamedSystem("link_forces", Adder(len(link_forces), n))
            for i, port in enumerate(link_forces):
                builder.Connect(port, adder.get_input_port(i))
            total = adder.get_output_port()
        builder.Connect(total, plant.get_applied_generalized_force_input_port())
    return joints


def reaching_controller(config: ReachingConfig, seds, quatds=None, arm: ArmPlant | None = None):
    """The :class:`~seds_drake.control.reaching_controller.ReachingController` a config describes.

    The same control chain as the modular diagram, as one object with a
    ``step(t, q, v, theta, theta_dot, target[, target_orientation]) -> u``
    method; ``arm`` defaults to a standalone plant of ``config.n_dof`` joints.
    """
    from seds_drake.systems.null_space_pd import default_null_space_gains

    from seds_drake.control.reaching_controller import ControllerSettings, ReachingController

    config.validate()
    if config.esp_mode != "velocity":
        raise ValueError(
            "the fast controller runs the thesis's velocity mode; tracking mode needs an "
            "integrated joint position reference (use controller='modular' and connect one)"
        )
    if arm is None:
        arm, _ = make_arm_plant(config.n_dof)
    plant = arm.plant
    n = arm.n_dof
    springs = joint_springs(config, n)
    limits = None
    if config.avoid_joint_limits:
        limits = (
            plant.GetPositionLowerLimits(),
            plant.GetPositionUpperLimits(),
            constants.JOINT_LIMIT_BUFFER_RAD,
            constants.JOINT_LIMIT_WEIGHT_FLOOR,
        )
    settings = ControllerSettings(
        scale=config.scale,
        reference_orders=config.reference_orders,
        springs=springs,
        motor_inertia=constants.MOTOR_INERTIA_KGM2[:n],
        damping=link_damping(config, springs),
        K_P=constants.ESP_KP_NM_PER_RAD[:n],
        K_D=constants.ESP_KD_NMS_PER_RAD[:n],
        ramp_rates=tuple(constants.RAMP_UP_RATES) if config.ramp_up else None,
        null_space=default_null_space_gains(n) if config.null_space else None,
        joint_limits=limits,
        mapper_form=config.mapper_form,
        task="pose" if config.orientation else "position",
        torque_limits=torque_limits(config, arm),
        max_joint_speed=MAX_JOINT_SPEED_RAD_S,
        max_speed=config.max_speed,
        joint_speed_limits=joint_speed_limits(config, arm),
    )
    return ReachingController(plant, arm.tcp_frame, seds, quatds, settings=settings)


def _delay_torque(builder, config, torque_port, drive, systems) -> None:
    """Put ``config.actuation_delay_ticks`` control ticks between a controller and the motors.

    The delay samples at the controller's own ticks, and at tick k both update
    from the same state: a zero-order hold therefore passes on the torque of
    tick k - 1 during tick k (one tick of delay), and a DiscreteTimeDelay of
    m - 1 steps behind it the torque of tick k - m.  :func:`simulate_reaching`
    fills the buffer with the torque that holds the start posture.
    """
    ticks = config.actuation_delay_ticks
    if ticks == 0:
        return
    motor_input = drive.get_motor_torque_input_port()
    builder.Disconnect(torque_port, motor_input)
    n, period = motor_input.size(), config.control_period
    delay = builder.AddNamedSystem(
        "actuation_delay",
        ZeroOrderHold(period, n) if ticks == 1 else DiscreteTimeDelay(period, ticks - 1, n),
    )
    builder.Connect(torque_port, delay.get_input_port())
    builder.Connect(delay.get_output_port(), motor_input)
    systems["actuation_delay"] = delay


def _add_fast_chain(builder, arm, config, seds, quatds, drive, record, systems):
    """The whole chain in one compiled call per tick, which records its signal rows."""
    controller = reaching_controller(config, seds, quatds if config.orientation else None, arm)
    system = AddReachingController(
        builder, arm, drive, controller, config.control_period, record=record
    )
    _delay_torque(builder, config, system.get_motor_torque_output_port(), drive, systems)
    builder.ExportInput(system.get_target_position_input_port(), "target_position")
    if config.orientation:
        builder.ExportInput(system.get_target_orientation_input_port(), "target_orientation")
    systems["reaching_controller"] = system
    return {}


def _add_modular_chain(builder, arm, config, seds, quatds, drive, limits, systems):
    """One LeafSystem per module of the thesis's chain (the design card's diagram)."""
    plant = arm.plant
    springs = drive.springs
    esp = AddEspController(
        builder,
        arm,
        drive,
        mode=config.esp_mode,
        control_period=config.control_period,
        torque_limits=limits,
        damping=link_damping(config, springs),
    )
    _delay_torque(builder, config, esp.get_motor_torque_output_port(), drive, systems)
    estimator = builder.AddNamedSystem("link_derivatives", LinkDerivativeEstimator(plant, springs))
    builder.Connect(plant.get_state_output_port(), estimator.get_link_state_input_port())
    builder.Connect(drive.get_motor_state_output_port(), estimator.get_motor_state_input_port())
    tcp = AddTcpPose(builder, plant, arm.tcp_frame)

    computed_orders = max(3, config.reference_orders)
    seds_sys = AddSedsSystem(
        builder,
        seds,
        scale=config.scale,
        max_order=computed_orders,
        name="seds",
        max_speed=config.max_speed,
    )
    builder.Connect(tcp.get_tcp_position_output_port(), seds_sys.get_position_input_port())
    builder.ExportInput(seds_sys.get_target_position_input_port(), "target_position")
    cartesian = [seds_sys.GetOutputPort(name) for name in ORDER_NAMES[:computed_orders]]
    systems.update(
        {
            "esp_controller": esp,
            "link_derivatives": estimator,
            "tcp_pose": tcp,
            "seds": seds_sys,
        }
    )
    task = "position"
    if config.orientation:
        from seds_drake.systems.quatds_system import AddQuatDsSystem

        quat_sys = AddQuatDsSystem(builder, quatds, frame="world")
        builder.Connect(tcp.get_tcp_orientation_output_port(), quat_sys.GetInputPort("orientation"))
        builder.ExportInput(quat_sys.GetInputPort("target_orientation"), "target_orientation")
        systems["quatds"] = quat_sys
        # Spatial order [angular; translational]; QuatDS gives no higher derivatives.
        zeros3 = builder.AddNamedSystem("zero_angular", ConstantVectorSource(np.zeros(3)))
        stacked = []
        for k, port in enumerate(cartesian):
            mux = builder.AddNamedSystem(f"pose_{ORDER_NAMES[k]}", Multiplexer([3, 3]))
            angular = (
                quat_sys.GetOutputPort("angular_velocity") if k == 0 else zeros3.get_output_port()
            )
            builder.Connect(angular, mux.get_input_port(0))
            builder.Connect(port, mux.get_input_port(1))
            stacked.append(mux.get_output_port())
        cartesian = stacked
        task = "pose"
    size = 6 if task == "pose" else 3
    if config.ramp_up:
        ramp = AddRampUpScaler(builder, size, n_orders=computed_orders, sources=cartesian)
        cartesian = [ramp.GetOutputPort(name) for name in ORDER_NAMES[:computed_orders]]
        systems["ramp_up"] = ramp
    mapper = AddJacobianReferenceMapper(
        builder,
        arm,
        task=task,
        max_order=computed_orders,
        form=config.mapper_form,
        link_derivatives=estimator,
        avoid_joint_limits=config.avoid_joint_limits,
    )
    for name, port in zip(ORDER_NAMES, cartesian, strict=False):
        builder.Connect(port, mapper.GetInputPort(f"cartesian_{name}"))
    systems["mapper"] = mapper
    if config.null_space:
        pd = AddNullSpacePD(
            builder, arm, link_derivatives=estimator, mapper=None if config.ramp_up else mapper
        )
        systems["null_space_pd"] = pd
        if config.ramp_up:
            # The null-space motion is ramped up like the task references: at t = 0 a start
            # near a joint limit would otherwise get the weighted projector's motion as a step.
            sources = [pd.GetOutputPort(f"null_{name}") for name in ORDER_NAMES[:computed_orders]]
            null_ramp = AddRampUpScaler(
                builder, arm.n_dof, n_orders=computed_orders, sources=sources, name="null_ramp_up"
            )
            for name in ORDER_NAMES[:computed_orders]:
                builder.Connect(
                    null_ramp.GetOutputPort(name), mapper.GetInputPort(f"null_{name}")
                )
            systems["null_ramp_up"] = null_ramp
    joint_references = mapper
    speed_limits = joint_speed_limits(config, arm)
    if speed_limits is not None:
        joint_references = AddJointSpeedLimiter(
            builder,
            speed_limits,
            computed_orders,
            sources=[
                mapper.GetOutputPort(f"joint_{name}_reference")
                for name in ORDER_NAMES[:computed_orders]
            ],
        )
        systems["joint_speed_limiter"] = joint_references
    for name in ORDER_NAMES[: config.reference_orders]:
        builder.Connect(
            joint_references.GetOutputPort(f"joint_{name}_reference"),
            esp.GetInputPort(f"joint_{name}_reference"),
        )
    logged = {
        "tcp_position": tcp.get_tcp_position_output_port(),
        "tcp_velocity": tcp.get_tcp_velocity_output_port(),
        "link_state": plant.get_state_output_port(),
        "motor_state": drive.get_motor_state_output_port(),
        "motor_torque": esp.get_motor_torque_output_port(),
        "link_acceleration": estimator.get_link_acceleration_output_port(),
        "link_jerk": estimator.get_link_jerk_output_port(),
    }
    for name, port in zip(ORDER_NAMES, cartesian, strict=False):
        logged[f"cartesian_{name}"] = port
    for name in ORDER_NAMES[:computed_orders]:
        logged[f"joint_{name}_reference"] = joint_references.GetOutputPort(
            f"joint_{name}_reference"
        )
    if config.orientation:
        logged["tcp_orientation"] = tcp.get_tcp_orientation_output_port()
    return logged


@dataclass
class ReachingRun:
    """Logged signals of one run: ``t`` (T,) and ``signals[name]`` (T, size)."""

    t: np.ndarray
    signals: dict[str, np.ndarray]
    target_history: list[tuple[float, np.ndarray]]
    wall_time_s: float

    def __getitem__(self, name: str) -> np.ndarray:
        return self.signals[name]

    @property
    def final_target(self) -> np.ndarray:
        return self.target_history[-1][1]


@dataclass
class Event:
    """Something that happens during a run, at ``time`` s.

    kind "target": ``value`` is the new target position (3,) in world, m.
    kind "wrench": ``value`` is the wrench (6,) applied from ``time`` on
    (set it back to zeros with another event to end a push).
    ``value`` is kept as a list of floats, whatever sequence is given.
    """

    time: float = 0.0
    kind: str = "target"
    value: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])

    def __post_init__(self) -> None:
        try:
            self.value = [float(v) for v in self.value]
        except TypeError:
            raise ValueError(
                f"event value must be a sequence of numbers, got {self.value!r}"
            ) from None
        self.validate()

    def validate(self) -> None:
        """Raise ValueError naming the field that is out of range."""
        if self.kind not in ("target", "wrench"):
            raise ValueError(f"event kind must be 'target' or 'wrench', got {self.kind!r}")
        size = 3 if self.kind == "target" else 6
        if len(self.value) != size:
            raise ValueError(f"a {self.kind} event needs {size} numbers, got {len(self.value)}")
        if not all(math.isfinite(v) for v in self.value):
            raise ValueError(f"a {self.kind} event's value must be finite, got {self.value!r}")
        if not (math.isfinite(self.time) and self.time >= 0):
            raise ValueError(f"event time must be a finite number >= 0 s, got {self.time!r}")


def simulate_reaching(
    reaching: ReachingDiagram,
    q0,
    target_position,
    duration: float,
    events: tuple[Event, ...] | list[Event] = (),
    target_orientation=None,
    progress=None,
    max_joint_speed: float = MAX_JOINT_SPEED_RAD_S,
) -> ReachingRun:
    """Run the diagram from rest at joint angles ``q0`` (motors in static equilibrium).

    Parameters
    ----------
    reaching : ReachingDiagram
    q0 : array of shape (n,)
        Initial link angles, rad; the motors start at theta = q0 + psi^-1(g(q0)).
    target_position : array of shape (3,)
        World target, m (can move by events).
    duration : float
        Simulated time, s.
    events : sequence of Event
    target_orientation : array of shape (4,), optional
        World target orientation (w, x, y, z) when orientation is tracked.
    progress : callable(t_now, duration), optional
        Called after each segment (for progress bars).
    max_joint_speed : float
        A link speed above this (rad/s) stops the run with :class:`ReachingDiverged`
        (an arm driven into a singular or folded configuration), instead of
        letting the integrator crawl on.
    """
    import time as _time

    config = reaching.config
    arm = reaching.arm
    plant = arm.plant
    q0 = as_vector(q0, arm.n_dof, "q0")
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    beyond = np.flatnonzero((q0 < lower - 1e-9) | (q0 > upper + 1e-9))
    if beyond.size:
        joints = ", ".join(
            f"{arm.joint_names[i]} = {q0[i]:.3f} rad (limits {lower[i]:.3f}, {upper[i]:.3f})"
            for i in beyond
        )
        raise ValueError(f"q0 is beyond the joint limits: {joints}")
    target = as_vector(target_position, 3, "target_position")
    duration = as_positive(duration, "duration")
    for event in events:
        if not isinstance(event, Event):
            raise ValueError(f"events must be Event objects, got {type(event).__name__}")
        event.validate()
    # A target out of reach would only be noticed when the arm runs away; say so first.
    targets = [target] + [np.asarray(e.value) for e in events if e.kind == "target"]
    for goal in targets:
        try:
            solve_configuration(arm, goal, q_guess=q0)
        except ValueError as err:
            raise ValueError(f"target {np.round(goal, 4)} is unreachable: {err}") from None
    diagram = reaching.diagram
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, q0)
    plant.SetVelocities(plant_context, np.zeros(arm.n_dof))
    joints = reaching.systems["elastic_joints"]
    theta0 = joints.equilibrium_motor_position(plant, q0)
    joints.set_motor_state(joints.GetMyMutableContextFromRoot(context), theta0)
    delay = reaching.systems.get("actuation_delay")
    if delay is not None:
        # Before the first delayed torque arrives the motors hold the start posture.
        hold = joints.springs.torque(theta0 - q0)
        delay_state = delay.GetMyMutableContextFromRoot(context).get_mutable_discrete_state(0)
        delay_state.SetFromVector(np.tile(hold, delay_state.size() // arm.n_dof))
    reaching.input_port("target_position").FixValue(context, target)
    reaching.input_port("external_wrench").FixValue(context, np.zeros(6))
    if config.orientation:
        if target_orientation is None:
            raise ValueError("target_orientation is needed when orientation is tracked")
        qt = np.asarray(target_orientation, dtype=float)
        reaching.input_port("target_orientation").FixValue(context, qt / np.linalg.norm(qt))
    ApplySimulatorConfig(config.simulator, simulator)
    fast = "reaching_controller" in reaching.systems
    if fast:
        # The controller checks the link speed at every tick (no per-step Python monitor).
        system = reaching.systems["reaching_controller"]
        system.controller.max_joint_speed = float(max_joint_speed)
        if system.record is not None:
            system.record.clear()
    else:
        n_q = plant.num_positions()

        def monitor(root_context):
            v = plant.GetPositionsAndVelocities(plant.GetMyContextFromRoot(root_context))[n_q:]
            if not np.all(np.abs(v) < max_joint_speed):
                return EventStatus.Failed(
                    diagram, f"a link speed exceeded {max_joint_speed} rad/s: {np.round(v, 2)}"
                )
            return EventStatus.Succeeded()

        simulator.set_monitor(monitor)
    simulator.Initialize()
    history = [(0.0, target.copy())]
    breakpoints = sorted({e.time for e in events if e.time < duration} | {duration})
    start = _time.perf_counter()
    pending = sorted(events, key=lambda e: e.time)
    for t_next in breakpoints:
        try:
            simulator.AdvanceTo(t_next)
        except RuntimeError as err:
            t_now = context.get_time()
            raise ReachingDiverged(f"run stopped at t = {t_now:.3f} s: {err}") from err
        for event in [e for e in pending if e.time <= t_next + 1e-12]:
            value = np.asarray(event.value, dtype=float)
            if event.kind == "target":
                reaching.input_port("target_position").FixValue(context, value)
                history.append((event.time, value.copy()))
            else:
                reaching.input_port("external_wrench").FixValue(context, value)
            pending.remove(event)
        if progress is not None:
            progress(t_next, duration)
    wall = _time.perf_counter() - start
    if fast:
        t, signals = _tick_signals(reaching, context)
    else:
        signals = {}
        t = None
        for name, logger in reaching.loggers.items():
            log = logger.FindLog(context)
            if t is None:
                t = log.sample_times().copy()
            signals[name] = log.data().T.copy()
    return ReachingRun(t=t, signals=signals, target_history=history, wall_time_s=wall)


def _tick_signals(reaching: ReachingDiagram, context) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The fast controller's logged signal rows, split by name, at the ticks that computed them.

    Besides the rows of its :class:`~seds_drake.control.reaching_controller.SignalLayout`,
    ``saturated_ticks`` (n per sample) counts for each motor the ticks up to that
    sample (the last sample: up to the run's last tick) whose command was clipped
    to the torque limit.

    The tick records each row with its time; the initialization tick and the
    periodic one at t = 0 compute the same row from the same state, and the
    first is dropped.  Every ``log_period``'s tick is kept.
    """
    system = reaching.systems["reaching_controller"]
    if system.record is None:  # built with log=False
        return np.zeros(0), {}
    period = system.control_period
    t, rows = system.record.times.copy(), system.record.rows.copy()
    if len(t) > 1 and t[0] == t[1] == 0.0:
        t, rows = t[1:], rows[1:]
    layout = system.controller.layout
    # A count from the logged rows would miss the ticks between them.
    saturated_ticks = np.cumsum(rows[:, layout.slices["saturated"]], axis=0)
    stride = max(1, int(round(reaching.config.log_period / period)))
    t, rows = t[::stride], rows[::stride]
    signals = {name: rows[:, part].copy() for name, part in layout.slices.items()}
    signals["saturated_ticks"] = saturated_ticks[::stride]
    signals["saturated_ticks"][-1] = saturated_ticks[-1]  # through the run's last tick
    if not reaching.config.orientation:
        signals.pop("tcp_orientation")
    return t, signals
