"""A reaching run's configuration (:class:`ReachingConfig`, :class:`Event`).

:class:`ReachingConfig` names a run's choices as plain values and a Drake
``SimulatorConfig`` (YAML-loadable, ``diagrams/scenarios.yaml``).  What they
come to for one arm (the typed
:class:`~seds_drake.control.reaching_parameters.ReachingParameters`) is
derived in :mod:`seds_drake.diagrams.reaching.parameters`.

A new setting is a field of :class:`ReachingConfig` (with its default and a
check in :meth:`ReachingConfig.validate`) and, when it is derived for the arm,
a field of ``ReachingParameters`` set in
:func:`~seds_drake.diagrams.reaching.parameters.reaching_parameters`.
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
from pydrake.systems.analysis import SimulatorConfig
from seds_drake.diagrams.arm import make_arm_plant
from seds_drake.diagrams.obstacles import TCP_RADIUS_M
from seds_drake.diagrams.reaching.variants import (
    CONTROLLER_TYPES,
    DRIVE_TYPES,
    ConfigVariant,
    FastController,
    ModularController,
    PythonDrive,
    SymbolicDrive,
    as_variant,
)

from seds_drake.core import constants
from seds_drake.core.validation import as_number
from seds_drake.ds.obstacles import ObstacleField, parse_obstacles
from seds_drake.ds.speed_limit import check_limit, check_max_speed
from seds_drake.training.fit import as_temperature

ORDER_NAMES = constants.ORDER_NAMES

#: Link speed that stops a run as diverged, rad/s (a human-size arm moves at a few rad/s).
MAX_JOINT_SPEED_RAD_S = 20.0

#: Fields added after the studies' run logs were first keyed by the configuration: its plain
#: form (:meth:`ReachingConfig.json_value`) leaves them out at their defaults, so the keys of
#: earlier logs still match.  A new field goes here too.
KEYED_IF_SET = (
    "max_acceleration", "max_jerk", "null_space_nominal", "link_clearance", "temperature",
    "null_space_max_speed", "joint_limit_weight_floor", "obstacle_speed",
)

SPRINGS = ("progressive", "linear")
INTEGRATORS = ("runge_kutta2", "runge_kutta3", "runge_kutta5")
#: "modal": D(q) = 2 zeta (M(q) # K) (seds_drake.control.esp.ModalDamping); "diagonal": the
#: thesis's constant diagonal D (constants.ESP_LINK_DAMPING_NMS_PER_RAD).
LINK_DAMPINGS = ("modal", "diagonal")




#: Default ``obstacle_margin_m``: the clearance the modulation keeps between the TCP's
#: sphere and an obstacle, which absorbs the tracked TCP's lag behind its reference, m.
DEFAULT_OBSTACLE_MARGIN_M = 0.03


@dataclass
class ObstacleSpec:
    """One obstacle of a run, as a scenario's YAML writes it (robot frame, metres, degrees).

    ``{name, shape: sphere|box|cylinder, center: [x, y, z], radius, size: [lx, ly, lz],
    length, rpy_deg: [r, p, y]}``; the fields a shape does not use stay None, as do a
    missing shape or center (no defaults: :func:`seds_drake.ds.obstacles.parse_obstacles`
    checks them, one line per bad or missing field).
    """

    name: str = ""
    shape: typing.Optional[str] = None  # noqa: UP045  (required: no default shape)
    center: typing.Optional[list[float]] = None  # noqa: UP045  (required: no default centre)
    radius: typing.Optional[float] = None  # noqa: UP045
    size: typing.Optional[list[float]] = None  # noqa: UP045
    length: typing.Optional[float] = None  # noqa: UP045
    rpy_deg: typing.Optional[list[float]] = None  # noqa: UP045

    def as_dict(self) -> dict[str, Any]:
        """The obstacle dict of :mod:`seds_drake.ds.obstacles` (the None fields left out)."""
        return {
            f.name: getattr(self, f.name)
            for f in dataclasses.fields(self)
            if getattr(self, f.name) is not None
        }


def _obstacle_dict(entry: Any) -> Any:
    return entry.as_dict() if isinstance(entry, ObstacleSpec) else entry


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


def joint_position_limits(n_dof: int) -> tuple[np.ndarray, np.ndarray]:
    """The arm's joint position limits (lower, upper), rad, each (n_dof,), from its URDF."""
    arm, _ = make_arm_plant(n_dof)
    return arm.plant.GetPositionLowerLimits(), arm.plant.GetPositionUpperLimits()


def check_null_space_nominal(value: Any, n_dof: int) -> None:
    """Raise ValueError (one line) unless ``value`` is None or a posture of ``n_dof`` finite
    angles inside the joint limits, rad (``null_space_nominal``)."""
    if value is None:
        return
    try:
        q = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        q = None
    if q is None or q.shape != (n_dof,) or not np.all(np.isfinite(q)):
        raise ValueError(
            f"null_space_nominal must be {n_dof} finite joint angles (rad) or None, got {value!r}"
        )
    lower, upper = joint_position_limits(n_dof)
    outside = np.flatnonzero((q < lower) | (q > upper))
    if outside.size:
        i = int(outside[0])
        raise ValueError(
            f"null_space_nominal: joint {i + 1} at {q[i]:g} rad is outside its limits "
            f"[{lower[i]:g}, {upper[i]:g}] rad"
        )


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
    null_space_nominal : list of float or None
        The null-space PD's nominal posture q_nominal (5.6a), rad, one value per
        joint inside the joint limits; None: the defaults of
        :mod:`seds_drake.core.constants` (thesis (5.9)).  A posture in the IK
        branch the arm reaches the target in
        (:func:`seds_drake.diagrams.postures.branch_posture`) keeps the PD from
        pulling the arm towards another branch (docs/design/joint-limits.md).
    null_space_max_speed : float or None
        The null-space PD's pull ``K (q_nominal - q)`` saturated smoothly per
        joint at this speed, rad/s (``c u / sqrt(1 + u^2)``, u the pull over c;
        exact derivatives), so a start far from the posture, or near a joint
        limit where the weighted projector passes a joint its whole pull, gets
        no fast null-space motion (docs/design/joint-limits.md); None: the
        thesis's linear PD (5.6).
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
    joint_limit_weight_floor : float or None
        The value at a limit of the joint weights of ``avoid_joint_limits``, in (0, 1]; None:
        ``constants.JOINT_LIMIT_WEIGHT_FLOOR`` (0.01).  A higher floor keeps
        ``J W J^T`` better conditioned, so a joint entering the band near its
        limit makes the other joints move less fast (docs/design/joint-limits.md).
    log_period : float
        Logging period, s.
    simulator : pydrake.systems.analysis.SimulatorConfig
        How the continuous plant and motors are integrated, applied with
        ``ApplySimulatorConfig`` (default :func:`default_simulator_config`).
        ``integration_scheme`` is one of :data:`INTEGRATORS`; ``start_time``
        stays 0 because event times and durations count from the start.
        ``max_step_size`` is independent of ``control_period``: with a
        different control period, set it too if the step should follow.
    controller : FastController or ModularController
        "fast": the control chain as one ReachingControllerSystem (one
        compiled call per tick, :mod:`seds_drake.control.reaching_controller`);
        "modular": one LeafSystem per module (TcpPose, SedsSystem, RampUpScaler,
        NullSpacePD, LinkDerivativeEstimator, JacobianReferenceMapper,
        EspController).  Both compute the same torques.  A name is converted
        to its typed variant on assignment; YAML and run-log keys hold the name.
    drive : SymbolicDrive or PythonDrive
        The motors, springs, stops and friction as C++ symbolic systems
        (SymbolicElasticDrive) or as the Python reference systems (PythonElasticDrive,
        JointStops, LinkFriction).  Their names are ``"symbolic"`` and ``"python"``.
    actuator_limits : bool
        The motors saturate at their torque limits (the URDF's effort values
        times ``torque_limit_scale``), and the controller is told them.
    torque_limit_scale : float
        Multiple of the URDF's effort limits (> 0).
    max_speed : float or None
        Speed limit of the motion generator, m/s: the flow is time-scaled so that
        the reference speed stays below it, with exact derivatives
        (:mod:`seds_drake.ds.speed_limit`); None: off.
    max_acceleration, max_jerk : float or None
        Bounds of the motion generator's acceleration (m/s^2) and jerk (m/s^3)
        beside ``max_speed``: the factor of
        :func:`seds_drake.ds.speed_limit.bounded_derivatives`, which bounds the
        frozen acceleration and jerk, not the exact ones that are sent
        (docs/design/speed-limit.md); None: off. Not with obstacles.
    temperature : float or None
        The gating temperature beta in (0, 1] the SEDS model is evaluated with,
        ``h_k ~ (pi_k N_k)^beta`` (:func:`seds_drake.ds.tempered.tempered`): the
        same Gaussians and stability proof, transitions 1 / beta times as wide,
        so the reference's jerk at them falls (docs/design/motor-limits.md);
        None: the model file's own (1 unless it was trained with
        ``--temperature``).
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
    obstacles : list of ObstacleSpec (or obstacle dicts)
        Convex obstacles in the robot frame (:mod:`seds_drake.ds.obstacles`):
        the motion generator's flow is modulated around them, grown by the TCP's
        radius plus ``obstacle_margin_m`` (fast tick and ObstacleModulationSystem
        alike), the scene shows them and the runs measure the clearance.
    obstacle_margin_m : float
        Clearance (>= 0, m) kept between the TCP's sphere and each obstacle.
    link_clearance : bool
        With obstacles (and the null space), add the links' clearance task to the
        null-space motion (docs/design/link-clearance.md); no effect without obstacles.
    obstacle_speed : float or None
        With obstacles: the speed limit of the modulated flow on a grown surface,
        m/s, blended smoothly to ``max_speed`` where the modulation ends
        (``1 / v = (1 - near) / max_speed + near / obstacle_speed``,
        :func:`seds_drake.ds.modulation.nearness`; the paths stay those of the
        modulated flow, docs/design/obstacles.md); None: ``max_speed`` everywhere.
    """

    n_dof: int = 5
    scale: float = 1.0
    reference_orders: int = 3
    spring: str = "progressive"
    ramp_up: bool = True
    null_space: bool = True
    null_space_nominal: typing.Optional[list[float]] = None  # noqa: UP045
    null_space_max_speed: typing.Optional[float] = None  # noqa: UP045
    control_period: float = 1e-3
    esp_mode: str = "velocity"
    mapper_form: str = "thesis"
    orientation: bool = False
    link_friction: float = 0.0
    joint_stops: bool = True
    avoid_joint_limits: bool = True
    joint_limit_weight_floor: typing.Optional[float] = None  # noqa: UP045
    obstacle_speed: typing.Optional[float] = None  # noqa: UP045
    log_period: float = 2e-3
    simulator: SimulatorConfig = field(default_factory=default_simulator_config)
    # A name loads from YAML (the str of the Union) and is converted on assignment.
    controller: typing.Union[str, FastController, ModularController] = FastController()  # noqa: UP007
    drive: typing.Union[str, SymbolicDrive, PythonDrive] = SymbolicDrive()  # noqa: UP007
    actuator_limits: bool = True
    torque_limit_scale: float = 1.0
    max_speed: typing.Optional[float] = None  # noqa: UP045 (yaml_load_typed reads typing.Optional)
    max_acceleration: typing.Optional[float] = None  # noqa: UP045
    max_jerk: typing.Optional[float] = None  # noqa: UP045
    temperature: typing.Optional[float] = None  # noqa: UP045
    joint_speed_fraction: typing.Optional[float] = None  # noqa: UP045
    link_damping: str = "modal"
    actuation_delay_ticks: int = 0
    spring_stiffness_scale: float = 1.0
    obstacles: list[ObstacleSpec] = field(default_factory=list)
    obstacle_margin_m: float = DEFAULT_OBSTACLE_MARGIN_M
    link_clearance: bool = False

    def __post_init__(self) -> None:
        self.validate()

    def __setattr__(self, name: str, value: Any) -> None:
        # Every assignment (the constructor, replace, pydrake's YAML loader) converts
        # the switches' names into their typed variants.
        if name == "controller":
            value = as_variant(value, CONTROLLER_TYPES, "controller")
        elif name == "drive":
            value = as_variant(value, DRIVE_TYPES, "drive")
        elif name == "null_space_nominal" and isinstance(value, np.ndarray | tuple):
            value = np.asarray(value).tolist()  # kept as a list, as YAML and run logs hold it
        object.__setattr__(self, name, value)

    @property
    def fast(self) -> bool:
        """Whether the control chain is the fast one (:class:`FastController`)."""
        return isinstance(self.controller, FastController)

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
        for name in ("max_acceleration", "max_jerk"):
            check_limit(getattr(self, name), name)
            if getattr(self, name) is not None and self.obstacles:
                raise ValueError(f"{name} is not available with obstacles (the modulated "
                                 "flow takes max_speed only)")
        if self.temperature is not None:
            as_temperature(self.temperature)
        if self.joint_speed_fraction is not None and not (
            np.isfinite(self.joint_speed_fraction) and self.joint_speed_fraction > 0
        ):
            raise ValueError(
                f"joint_speed_fraction must be a number > 0, got {self.joint_speed_fraction!r}"
            )
        check_null_space_nominal(self.null_space_nominal, self.n_dof)
        check_limit(self.null_space_max_speed, "null_space_max_speed")
        if self.obstacle_speed is not None:
            as_number(self.obstacle_speed, "obstacle_speed", minimum=0.0, strict_minimum=True)
        if self.joint_limit_weight_floor is not None:
            as_number(self.joint_limit_weight_floor, "joint_limit_weight_floor", minimum=0.0,
                      strict_minimum=True, maximum=1.0)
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
        as_variant(self.controller, CONTROLLER_TYPES, "controller")
        as_variant(self.drive, DRIVE_TYPES, "drive")
        if self.fast and self.esp_mode != "velocity":
            raise ValueError("the fast controller runs velocity mode; use controller='modular'")
        self._validate_simulator()
        if not isinstance(self.link_clearance, bool):
            raise ValueError(f"link_clearance must be true or false, got {self.link_clearance!r}")
        self.obstacle_field()

    def obstacle_field(self, offset=None) -> ObstacleField | None:
        """The obstacles grown for the modulation (None without any), centres + ``offset``.

        ``offset`` (3,) moves them from the robot frame into the world (the
        robot frame's origin); the grown size is ``TCP_RADIUS_M + obstacle_margin_m``.
        """
        if not isinstance(self.obstacles, list | tuple):
            raise ValueError(f"obstacles must be a list of obstacles, got {self.obstacles!r}")
        entries = [_obstacle_dict(o) for o in self.obstacles]
        if not entries:
            return None
        margin = self.obstacle_margin_m
        if isinstance(margin, bool) or not (
            isinstance(margin, int | float) and math.isfinite(margin) and margin >= 0
        ):
            raise ValueError(f"obstacle_margin_m must be a number >= 0 (m), got {margin!r}")
        obstacles = parse_obstacles(entries)
        if offset is not None:
            shift = np.asarray(offset, dtype=float)
            moved = []
            for o in obstacles:
                entry = o.to_dict()
                entry["center"] = (np.asarray(entry["center"], dtype=float) + shift).tolist()
                moved.append(entry)
            obstacles = parse_obstacles(moved)
        return ObstacleField(obstacles, margin_m=margin, tcp_radius_m=TCP_RADIUS_M)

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
        for name, value in {**state, "simulator": SimulatorConfig(**state["simulator"])}.items():
            setattr(self, name, value)

    def json_value(self) -> dict[str, Any]:
        """The plain form of the fields (the switches by name), as YAML and run-log keys hold it.

        A default :class:`FastController` is ``"fast"``, as the switch was
        written before it was typed, so the keys of earlier run logs still match.
        """
        out = {
            f.name: getattr(self, f.name).json_value()
            if isinstance(getattr(self, f.name), ConfigVariant)
            else getattr(self, f.name)
            for f in dataclasses.fields(self)
            if not (f.name in KEYED_IF_SET and getattr(self, f.name) == f.default)
        }
        # Without obstacles the keys are those of the runs before obstacles existed.
        if self.obstacles:
            out["obstacles"] = [_obstacle_dict(o) for o in self.obstacles]
        else:
            del out["obstacles"], out["obstacle_margin_m"]
        return out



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
