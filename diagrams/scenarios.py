"""The thesis's experiments (chapter 5.3) as data, and one function that runs any of them.

A :class:`Scenario` is a :class:`~seds_drake.diagrams.reaching.ReachingConfig`
plus where the hand starts, how long to run, what happens during the run
(target moves, pushes) and the thesis's numbers for comparison.  Positions in
scenarios are in the demonstrations' robot frame *relative to the target*, so
they stay meaningful for any placement of the robot frame in the world.

The scenarios themselves are in ``scenarios.yaml`` beside this module, read
with pydrake's ``yaml_load_typed`` into :class:`Scenario` objects
(:func:`load_scenarios`); :data:`SCENARIOS` holds them by name.

Run one with :func:`run_scenario` or ``seds-drake scenario NAME``.
"""

# No ``from __future__ import annotations`` here: pydrake's yaml_load_typed
# reads the field types of Scenario, which must be real types.
import copy
import dataclasses
import math
import os
import typing
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from pydrake.common.yaml import yaml_dump, yaml_load_data, yaml_load_typed
from seds_drake.diagrams.arm import joint_velocity_limits
from seds_drake.diagrams.obstacle_runs import check_clear, run_clearance
from seds_drake.diagrams.reaching import (
    ORDER_NAMES,
    Event,
    ObstacleSpec,
    ReachingConfig,
    ReachingRun,
    build_reaching_diagram,
    simulate_reaching,
    torque_limits,
)
from seds_drake.diagrams.replay import decorate_replay
from seds_drake.diagrams.workspace import (
    robot_frame_origin,
    shoulder_position,
    solve_configuration,
    tcp_orientation,
)

from seds_drake.control.targets import check_target
from seds_drake.data.synthetic import GRASP_QUATERNION, TARGET
from seds_drake.studies import reaching_metrics as rm

#: Where the comparison runs start, relative to the target (robot frame, m):
#: right of, in front of and slightly above the target, like a hand coming
#: in from the robot's right side (thesis 5.1.2).
DEFAULT_START_OFFSET = (-0.20, -0.30, 0.05)

#: Convergence tolerance for the reaching checks, m.
CONVERGENCE_TOLERANCE_M = 0.02

#: Distances that drive the finger-closure signal (5.3.6): open beyond the
#: first, closed inside the second, m.
GRASP_OPEN_DISTANCE_M = 0.15
GRASP_CLOSED_DISTANCE_M = 0.01

#: The unit suffix of the joint RMS error keys of :func:`summarize`
#: (``joint_velocity_rms_error_rad_s`` is in rad/s, and so on).
JOINT_ERROR_UNITS = {"velocity": "rad_s", "acceleration": "rad_s2", "jerk": "rad_s3"}

#: The scenario table shipped with the package.
SCENARIOS_FILE = Path(__file__).with_name("scenarios.yaml")

#: Fields every entry of a scenario file must give (the others have defaults).
REQUIRED_FIELDS = ("description", "config", "duration")


def minimum_duration(config: ReachingConfig) -> float:
    """The shortest run ``config`` can measure, s: two of its log (or control) periods.

    A run's measures need at least two logged samples; an event needs two
    after it (so it must come at least this long before the end).
    """
    return 2.0 * max(float(config.log_period), float(config.control_period))


def _float_list(values, name: str) -> list[float]:
    try:
        return [float(v) for v in values]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a sequence of numbers, got {values!r}") from None


def _check_vector(values, name: str, size: int) -> None:
    if len(values) != size or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{name} must be {size} finite numbers, got {values!r}")


@dataclass
class Scenario:
    """One closed-loop experiment.

    Sequences are kept as lists of floats whatever sequence is given, so a
    scenario built in Python equals the same scenario read from YAML.

    Attributes
    ----------
    name, description : str
    config : ReachingConfig
    duration : float
        Simulated time, s.
    start_offset : list of 3 floats
        Initial TCP position relative to the target, robot frame, m.
    target : list of 3 floats
        Target in the robot frame, m (default: the synthetic set's target).
    target_orientation : list of 4 floats or None
        Target orientation (w, x, y, z) in the robot frame, used when the
        configuration tracks orientation (default: the synthetic grasp).
        None: the orientation the arm's hand has at the target in the
        configuration nearest the nominal posture (within the joint limits),
        i.e. a grasp the arm can reach; the start is then the nominal-nearest
        configuration at the start position too (no tilt).
    start_tilt_deg : float
        With orientation tracking and a given target orientation, the start
        configuration is chosen with the hand turned this far from it (about
        world x).
    events : list of Event
        Target events carry *offsets from the target*; wrench events carry
        the wrench ([torque; force], world frame, at the TCP).
    thesis : dict
        The thesis's measured values for this experiment, for reports.
    obstacles : list of ObstacleSpec
        Obstacles in the robot frame (``{name, shape, center, radius, size, length,
        rpy_deg}``, :mod:`seds_drake.ds.obstacles`); moved into ``config.obstacles``
        (write them here or there, not both).
    obstacle_margin_m : float or None
        Moved into ``config.obstacle_margin_m``; None: the config's.
    """

    name: str
    description: str
    config: ReachingConfig
    duration: float
    start_offset: list[float] = field(default_factory=lambda: list(DEFAULT_START_OFFSET))
    target: list[float] = field(default_factory=lambda: [float(v) for v in TARGET])
    target_orientation: list[float] | None = field(
        default_factory=lambda: [float(v) for v in GRASP_QUATERNION]
    )
    start_tilt_deg: float = 30.0
    events: list[Event] = field(default_factory=list)
    thesis: dict[str, float | str] = field(default_factory=dict)
    obstacles: list[ObstacleSpec] = field(default_factory=list)
    obstacle_margin_m: float | None = None

    def __post_init__(self) -> None:
        self.start_offset = _float_list(self.start_offset, "start_offset")
        self.target = _float_list(self.target, "target")
        if self.target_orientation is not None:
            self.target_orientation = _float_list(self.target_orientation, "target_orientation")
        self.events = list(self.events)
        self.validate()

    def validate(self) -> None:
        """Raise ValueError naming the first field whose value is out of range."""
        if not (isinstance(self.name, str) and self.name):
            raise ValueError(f"name must be a non-empty string, got {self.name!r}")
        if not isinstance(self.config, ReachingConfig):
            raise ValueError(f"config must be a ReachingConfig, got {self.config!r}")
        self._move_obstacles()
        try:
            self.config.validate()
        except ValueError as err:
            raise ValueError(f"config: {err}") from None
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f"duration must be > 0 s, got {self.duration!r}")
        shortest = minimum_duration(self.config)
        if self.duration < shortest:
            raise ValueError(
                f"duration {self.duration:g} s is shorter than two log periods of the config "
                f"({shortest:g} s): the run would log fewer than 2 samples"
            )
        _check_vector(self.start_offset, "start_offset", 3)
        _check_vector(self.target, "target", 3)
        if self.target_orientation is not None:
            _check_vector(self.target_orientation, "target_orientation", 4)
            if not np.linalg.norm(self.target_orientation) > 0:
                raise ValueError("target_orientation must not be zero")
        if not math.isfinite(self.start_tilt_deg):
            raise ValueError(f"start_tilt_deg must be finite, got {self.start_tilt_deg!r}")
        for k, event in enumerate(self.events):
            if not isinstance(event, Event):
                raise ValueError(f"events[{k}] must be an Event, got {event!r}")
            try:
                event.validate()
            except ValueError as err:
                raise ValueError(f"events[{k}]: {err}") from None
            if not event.time <= self.duration - shortest:
                raise ValueError(
                    f"events[{k}]: time {event.time:g} s is "
                    f"{'after' if event.time > self.duration else 'too close to'} the end of "
                    f"the run (duration {self.duration:g} s; an event needs {shortest:g} s "
                    "after it to be measured)"
                )


    def _move_obstacles(self) -> None:
        # The scenario's own obstacle fields go into its config (where the diagram reads them).
        changes = {}
        if self.obstacles:
            if self.config.obstacles:
                raise ValueError("obstacles: give them in the scenario or in its config, not both")
            changes["obstacles"] = list(self.obstacles)
        if self.obstacle_margin_m is not None:
            changes["obstacle_margin_m"] = self.obstacle_margin_m
        if changes:
            try:
                self.config = self.config.replace(**changes)
            except ValueError as err:
                raise ValueError(f"config: {err}") from None
            self.obstacles, self.obstacle_margin_m = [], None


#: What pydrake's loader raises for data that does not fit the schema: RuntimeError
#: or ValueError for mismatched scalars, TypeError for a scalar where a list
#: belongs, AssertionError for a scalar where a mapping belongs.
_LOAD_ERRORS = (RuntimeError, TypeError, ValueError, AssertionError)


def _field_types(schema) -> dict[str, typing.Any]:
    if dataclasses.is_dataclass(schema):
        return {f.name: f.type for f in dataclasses.fields(schema)}
    return {f.name: f.type for f in getattr(schema, "__fields__", ())}


def _bad_field(schema, defaults, raw: dict) -> str | None:
    """The dotted path of the first field of ``raw`` that does not load into ``schema``.

    pydrake's messages do not always name the field (e.g. a word where a
    number belongs), so each field is loaded on its own to find it.
    """
    types = _field_types(schema)
    for key, value in raw.items():
        try:
            yaml_load_typed(schema=schema, data=yaml_dump({key: value}), defaults=defaults)
        except _LOAD_ERRORS:
            sub = types.get(key)
            if isinstance(value, dict) and _field_types(sub):
                inner = _bad_field(sub, sub(), value)
                return f"{key}.{inner}" if inner else key
            (item,) = typing.get_args(sub) if typing.get_origin(sub) is list else (None,)
            if isinstance(value, list) and _field_types(item):
                for k, entry in enumerate(value):
                    if not isinstance(entry, dict):
                        return f"{key}[{k}]"
                    inner = _bad_field(item, item(), entry)
                    if inner:
                        return f"{key}[{k}].{inner}"
            return key
    return None


def unknown_key(schema, raw: dict, prefix: str = "") -> str | None:
    """The first key of ``raw`` (dotted, recursing into mappings) that ``schema`` lacks.

    Returns a line such as ``"config.scal: unknown field; did you mean 'scale'?"``
    (the nearest field by :func:`difflib.get_close_matches`), or None.
    """
    import difflib

    types = _field_types(schema)
    for key, value in raw.items():
        path = f"{prefix}{key}"
        if key not in types:
            near = difflib.get_close_matches(str(key), list(types), n=1, cutoff=0.6)
            hint = f"; did you mean {near[0]!r}?" if near else f"; the fields are {sorted(types)}"
            return f"{path}: unknown field{hint}"
        sub = types[key]
        if isinstance(value, dict) and _field_types(sub):
            inner = unknown_key(sub, value, f"{path}.")
            if inner:
                return inner
        (item,) = typing.get_args(sub) if typing.get_origin(sub) is list else (None,)
        if isinstance(value, list) and _field_types(item):
            for k, entry in enumerate(value):
                inner = unknown_key(item, entry, f"{path}[{k}].") if isinstance(
                    entry, dict) else None
                if inner:
                    return inner
    return None


def load_scenarios(path: str | os.PathLike = SCENARIOS_FILE) -> dict[str, Scenario]:
    """Read a scenario file: a mapping from scenario names to :class:`Scenario` fields.

    Each entry gives :data:`REQUIRED_FIELDS` and any other field of
    :class:`Scenario` except ``name`` (the key); ``config`` lists only the
    :class:`ReachingConfig` fields that differ from their defaults, and
    ``events`` is a list of ``{time, kind, value}``.  Root keys starting with
    an underscore are not scenarios (they hold YAML anchors, as in Drake).

    Parameters
    ----------
    path : path
        The YAML file (default: the package's ``scenarios.yaml``).

    Returns
    -------
    dict of name -> Scenario, in file order.

    Raises
    ------
    ValueError
        Naming the file, the scenario and the field for a malformed entry.
    """
    path = Path(path)
    text = path.read_text()
    try:
        document = yaml_load_data(text)  # drops the root keys that start with "_"
    except yaml.YAMLError as err:
        raise ValueError(f"{path}: not valid YAML: {err}") from None
    if not isinstance(document, dict) or not document:
        raise ValueError(f"{path}: expected a mapping of scenario names to scenarios")
    scenarios = {}
    for name, entry in document.items():
        where = f"{path}: scenario {name!r}"
        if not isinstance(name, str):
            raise ValueError(f"{where}: scenario names must be strings")
        if not isinstance(entry, dict):
            raise ValueError(f"{where}: expected a mapping of fields, got {entry!r}")
        missing = [key for key in REQUIRED_FIELDS if key not in entry]
        if missing:
            raise ValueError(f"{where}: missing field(s) {missing}")
        if "name" in entry:
            raise ValueError(f"{where}: the key is the name; remove the 'name' field")
        unknown = unknown_key(Scenario, entry)
        if unknown:
            raise ValueError(f"{where}: {unknown}")
        # The placeholders are overwritten: the entry gives every required field.
        blank = Scenario(name, "", ReachingConfig(), duration=1.0)
        try:
            scenario = yaml_load_typed(schema=Scenario, data=text, child_name=name, defaults=blank)
        except _LOAD_ERRORS as err:
            bad = _bad_field(Scenario, blank, entry)
            why = f"expected a mapping, got {err}" if isinstance(err, AssertionError) else err
            raise ValueError(f"{where}: {bad + ': ' if bad else ''}{why}") from None
        try:
            scenario.validate()
        except ValueError as err:
            raise ValueError(f"{where}: {err}") from None
        scenarios[name] = scenario
    return scenarios


#: The thesis's experiments by name, as read from :data:`SCENARIOS_FILE`.
#: Treat as read-only; :func:`get_scenario` hands out copies.
SCENARIOS: dict[str, Scenario] = load_scenarios()


def get_scenario(name: str) -> Scenario:
    """A copy of the scenario called ``name``; ValueError listing the names otherwise."""
    try:
        return copy.deepcopy(SCENARIOS[name])
    except KeyError:
        raise ValueError(f"unknown scenario {name!r}; choose one of {sorted(SCENARIOS)}") from None


def grasp_closure(distance) -> np.ndarray:
    """Finger closure in [0, 1] from the TCP-target distance (5.3.6): 0 open, 1 closed.

    Linear between :data:`GRASP_OPEN_DISTANCE_M` and :data:`GRASP_CLOSED_DISTANCE_M`.
    """
    d = np.asarray(distance, dtype=float)
    span = GRASP_OPEN_DISTANCE_M - GRASP_CLOSED_DISTANCE_M
    return np.clip((GRASP_OPEN_DISTANCE_M - d) / span, 0.0, 1.0)


@dataclass
class ScenarioResult:
    """A scenario's run, its world-frame target and its measures."""

    scenario: Scenario
    run: ReachingRun
    target_world: np.ndarray
    start_world: np.ndarray
    metrics: dict


def target_at(run: ReachingRun, time: float) -> np.ndarray:
    """The target position (world) in force at ``time`` during ``run``."""
    current = run.target_history[0][1]
    for t_change, value in run.target_history:
        if t_change <= time:
            current = value
    return current


def summarize(
    run: ReachingRun,
    target_world,
    duration: float,
    events: tuple[Event, ...] = (),
    target_orientation=None,
    velocity_limits=None,
    torque_limits=None,
    ticks_per_sample: float = 1.0,
) -> dict:
    """The measures of 5.3 for one run (all SI units).

    For each event (target move or push) it also reports the largest
    distance from the target after the event and the recovery time: how
    long after the event until the hand stays within a quarter of
    :data:`CONVERGENCE_TOLERANCE_M` of the target.

    With ``velocity_limits`` (n, rad/s) it adds the run's
    :func:`~seds_drake.studies.reaching_metrics.limit_metrics`: saturated ticks (total and
    per joint), peak link and motor speeds against the limits and whether any
    was exceeded.  The fast controller logs its saturated ticks exactly
    (``saturated_ticks``); for the modular one they are estimated from the
    logged torques at ``torque_limits`` (n, N m; None: unlimited), each
    logged sample counting ``ticks_per_sample`` ticks.
    """
    t = run.t
    x = run["tcp_position"]
    final_target = run.final_target
    finite = all(np.all(np.isfinite(v)) for v in run.signals.values())
    out = {
        "finite": bool(finite),
        "duration_s": float(duration),
        "wall_time_s": float(run.wall_time_s),
        "real_time_factor": float(duration / run.wall_time_s)
        if run.wall_time_s > 0
        else float("inf"),
        "final_error_m": rm.final_error(x, final_target),
        "convergence_time_s": rm.convergence_time(t, x, final_target, CONVERGENCE_TOLERANCE_M),
    }
    if len(run.target_history) == 1:
        out["overshoot_m"] = rm.axis_overshoot(x, target_world).tolist()
    speed, when = rm.peak_speed(t, run["tcp_velocity"])
    out["peak_tcp_speed_m_s"] = speed
    out["peak_tcp_speed_time_s"] = when
    for name in ORDER_NAMES[1:]:
        key = f"cartesian_{name}"
        if key in run.signals:
            out[f"max_{name}_reference"] = float(np.linalg.norm(run[key], axis=1).max())
    n = run["link_state"].shape[1] // 2
    q_dot = run["link_state"][:, n:]
    measured = {
        "velocity": q_dot,
        "acceleration": run["link_acceleration"],
        "jerk": run["link_jerk"],
    }
    for name, actual in measured.items():
        key = f"joint_{name}_reference"
        if key in run.signals:
            error = float(np.sqrt(np.mean((actual - run[key]) ** 2)))
            out[f"joint_{name}_rms_error_{JOINT_ERROR_UNITS[name]}"] = error
    for k, event in enumerate(events):
        # Reaction to each event: the largest distance from the (current) target after
        # it and how long until the hand is back within the tolerance for good.
        after = t >= event.time
        goal = final_target if event.kind == "target" else target_at(run, event.time)
        err = np.linalg.norm(x[after] - goal, axis=1)
        back = rm.convergence_time(t[after], x[after], goal, CONVERGENCE_TOLERANCE_M / 4)
        out[f"event{k}_{event.kind}_peak_error_m"] = float(err.max())
        out[f"event{k}_{event.kind}_recovery_time_s"] = float(back - event.time)
    if target_orientation is not None and "tcp_orientation" in run.signals:
        from seds_drake.core import quaternion as quat

        angle = np.rad2deg(quat.geodesic_distance(run["tcp_orientation"], target_orientation))
        out["orientation_start_error_deg"] = float(angle[0])
        out["orientation_final_error_deg"] = float(angle[-1])
    closure = grasp_closure(np.linalg.norm(x - final_target, axis=1))
    closed = np.flatnonzero(closure >= 1.0)
    out["grasp_closed_time_s"] = float(t[closed[0]]) if len(closed) else float("inf")
    if velocity_limits is not None:
        out.update(_limit_measures(run, velocity_limits, torque_limits, ticks_per_sample))
    return out


def _limit_measures(run: ReachingRun, velocity_limits, torque_limits, ticks_per_sample) -> dict:
    n = run["link_state"].shape[1] // 2
    if "saturated_ticks" in run.signals:
        ticks = run["saturated_ticks"][-1]
    elif torque_limits is not None:
        clipped = np.abs(run["motor_torque"]) >= np.asarray(torque_limits) * (1 - 1e-12)
        ticks = ticks_per_sample * clipped.sum(axis=0)
    else:
        ticks = None
    return rm.limit_metrics(
        run["link_state"][:, n:], run["motor_state"][:, n:], velocity_limits, ticks
    )


def run_scenario(
    scenario: Scenario | str, seds, quatds=None, meshcat=None, progress=None
) -> ScenarioResult:
    """Build and run one scenario with the given motion generator(s); returns run and measures."""
    if isinstance(scenario, str):
        scenario = get_scenario(scenario)
    reaching = build_reaching_diagram(scenario.config, seds, quatds, meshcat=meshcat)
    origin = robot_frame_origin(reaching.arm)
    target = np.asarray(scenario.target, dtype=float) + origin
    start = target + np.asarray(scenario.start_offset, dtype=float)
    check_target(reaching.arm, target, name=f"scenario {scenario.name!r}: target")
    where = f"scenario {scenario.name!r}"
    clear = {f"{where}: target": target, f"{where}: start": start}
    for k, e in enumerate(scenario.events):
        if e.kind == "target":
            check_target(reaching.arm, target + np.asarray(e.value),
                         name=f"scenario {scenario.name!r}: events[{k}] target")
            clear[f"{where}: events[{k}] target"] = target + np.asarray(e.value)
    check_clear(scenario.config.obstacle_field(), {k: p - origin for k, p in clear.items()})
    start_orientation = target_orientation = None
    if scenario.config.orientation:
        from seds_drake.core import quaternion as quat

        if scenario.target_orientation is None:
            # Both ends in the nominal-nearest posture: start and grasp the arm can reach.
            target_orientation = tcp_orientation(
                reaching.arm, solve_configuration(reaching.arm, target)
            )
        else:
            target_orientation = np.asarray(scenario.target_orientation, dtype=float)
            tilt = quat.from_rotation_vector(
                np.deg2rad(scenario.start_tilt_deg) * np.array([1.0, 0, 0])
            )
            start_orientation = quat.multiply(tilt, target_orientation)
    q0 = solve_configuration(reaching.arm, start, orientation=start_orientation)
    events = tuple(
        Event(e.time, e.kind, tuple(target + np.asarray(e.value))) if e.kind == "target" else e
        for e in scenario.events
    )
    visualizer = reaching.visualizer
    if visualizer is not None:
        visualizer.StartRecording()
    run = simulate_reaching(
        reaching,
        q0,
        target,
        scenario.duration,
        events,
        target_orientation=target_orientation,
        progress=progress,
    )
    if visualizer is not None:
        visualizer.StopRecording()
        visualizer.PublishRecording()
    if meshcat is not None:
        decorate_replay(
            meshcat, visualizer, run, seds, scenario.config.scale, shoulder_position(reaching.arm)
        )
    config = scenario.config
    metrics = summarize(
        run,
        target,
        scenario.duration,
        events,
        target_orientation,
        velocity_limits=joint_velocity_limits(reaching.arm),
        torque_limits=torque_limits(config, reaching.arm),
        ticks_per_sample=config.log_period / config.control_period,
    )
    link_positions = run["link_state"][:, : config.n_dof]
    metrics.update(run_clearance(reaching.parameters.obstacles, config.n_dof, link_positions))
    metrics["thesis"] = dict(scenario.thesis)
    return ScenarioResult(scenario, run, target, start, metrics)
