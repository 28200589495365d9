"""The thesis's experiments (chapter 5.3) as data, and one function that runs any of them.

A :class:`Scenario` is a :class:`~seds_drake.diagrams.reaching.ReachingConfig`
plus where the hand starts, how long to run, what happens during the run
(target moves, pushes) and the thesis's numbers for comparison.  Positions in
scenarios are in the demonstrations' robot frame *relative to the target*, so
they stay meaningful for any placement of the robot frame in the world.

Run one with :func:`run_scenario` or ``seds-drake scenario NAME``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from seds_drake.diagrams.reaching import (
    ORDER_NAMES,
    Event,
    ReachingConfig,
    ReachingDiverged,
    ReachingRun,
    build_reaching_diagram,
    simulate_reaching,
)
from seds_drake.diagrams.workspace import (
    robot_frame_origin,
    solve_configuration,
    tcp_orientation,
)

from seds_drake import reaching_metrics as rm
from seds_drake.data.synthetic import GRASP_QUATERNION, TARGET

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


@dataclass(frozen=True)
class Scenario:
    """One closed-loop experiment.

    Attributes
    ----------
    name, description : str
    config : ReachingConfig
    duration : float
        Simulated time, s.
    start_offset : tuple of 3 floats
        Initial TCP position relative to the target, robot frame, m.
    target : tuple of 3 floats
        Target in the robot frame, m (default: the synthetic set's target).
    target_orientation : tuple of 4 floats or None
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
    events : tuple of Event
        Target events carry *offsets from the target*; wrench events carry
        the wrench ([torque; force], world frame, at the TCP).
    thesis : dict
        The thesis's measured values for this experiment, for reports.
    """

    name: str
    description: str
    config: ReachingConfig
    duration: float
    start_offset: tuple[float, float, float] = DEFAULT_START_OFFSET
    target: tuple[float, float, float] = tuple(TARGET)
    target_orientation: tuple[float, float, float, float] | None = tuple(GRASP_QUATERNION)
    start_tilt_deg: float = 30.0
    events: tuple[Event, ...] = ()
    thesis: dict = field(default_factory=dict)


def _fast(orders: int) -> ReachingConfig:
    return ReachingConfig(scale=5.0, reference_orders=orders)


def _push(
    axis: int, newtons: float = 20.0, at: float = 1.5, length: float = 0.1
) -> tuple[Event, ...]:
    wrench = np.zeros(6)
    wrench[3 + axis] = newtons
    return (Event(at, "wrench", tuple(wrench)), Event(at + length, "wrench", (0.0,) * 6))


def _move(axis: int, metres: float = 0.10, at: float = 0.3) -> tuple[Event, ...]:
    offset = np.zeros(3)
    offset[axis] = metres
    return (Event(at, "target", tuple(offset)),)


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in [
        Scenario(
            "unscaled",
            "Unscaled motion generator with all references (5.3.1)",
            ReachingConfig(scale=1.0, reference_orders=3),
            duration=6.0,
            thesis={"peak_tcp_speed_m_s": 0.25, "acc_and_jerk_refs": "below 1"},
        ),
        Scenario(
            "fast_velocity_only",
            "Scale 5, velocity reference only (5.3.2)",
            _fast(1),
            duration=2.5,
            thesis={"overshoot_x_y_m": 0.10, "peak_tcp_speed_m_s": 1.43},
        ),
        Scenario(
            "fast_all",
            "Scale 5, velocity, acceleration and jerk references (5.3.3)",
            _fast(3),
            duration=2.5,
            thesis={"overshoot_x_y_m": 0.0, "peak_tcp_speed_m_s": 1.63},
        ),
        Scenario(
            "fast_snap",
            "Scale 5, references up to snap (our extension)",
            _fast(4),
            duration=2.5,
        ),
        *[
            Scenario(
                f"perturb_{'xyz'[axis]}",
                f"Target moved 10 cm along {'xyz'[axis]} during the motion, scale 2 (5.3.5)",
                ReachingConfig(scale=2.0, reference_orders=3),
                duration=4.0,
                events=_move(axis),
            )
            for axis in range(3)
        ],
        Scenario(
            "push",
            "A 20 N, 0.1 s push on the hand along x after reaching, scale 2 (5.3.5)",
            ReachingConfig(scale=2.0, reference_orders=3),
            duration=4.0,
            events=_push(0),
        ),
        Scenario(
            "pose_7dof",
            "7-DoF arm reaching position and grasp orientation (SEDS + QuatDS), scale 2",
            ReachingConfig(n_dof=7, scale=2.0, reference_orders=3, orientation=True),
            duration=4.0,
            # The synthetic grasp needs the wrist far beyond its limits on this arm;
            # the target is the hand's orientation at the target in the nominal posture.
            target_orientation=None,
        ),
        Scenario(
            "reach_and_grasp",
            "Fast reach with a distance-dependent finger-closure signal, scale 5 (5.3.6)",
            _fast(3),
            duration=2.5,
            thesis={"reach_and_grasp_time_s": 1.16},
        ),
    ]
}


def get_scenario(name: str) -> Scenario:
    """The scenario called ``name``; ValueError listing the names otherwise."""
    try:
        return SCENARIOS[name]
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
) -> dict:
    """The measures of 5.3 for one run (all SI units).

    For each event (target move or push) it also reports the largest
    distance from the target after the event and the recovery time: how
    long after the event until the hand stays within a quarter of
    :data:`CONVERGENCE_TOLERANCE_M` of the target.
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
            out[f"joint_{name}_rms_error"] = float(np.sqrt(np.mean((actual - run[key]) ** 2)))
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
        from seds_drake import quaternion as quat

        angle = np.rad2deg(quat.geodesic_distance(run["tcp_orientation"], target_orientation))
        out["orientation_start_error_deg"] = float(angle[0])
        out["orientation_final_error_deg"] = float(angle[-1])
    closure = grasp_closure(np.linalg.norm(x - final_target, axis=1))
    closed = np.flatnonzero(closure >= 1.0)
    out["grasp_closed_time_s"] = float(t[closed[0]]) if len(closed) else float("inf")
    return out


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
    start_orientation = target_orientation = None
    if scenario.config.orientation:
        from seds_drake import quaternion as quat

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
    visualizer = reaching.systems.get("visualizer")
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
    metrics = summarize(
        run,
        target,
        scenario.duration,
        events,
        target_orientation,
    )
    metrics["thesis"] = dict(scenario.thesis)
    return ScenarioResult(scenario, run, target, start, metrics)


def random_start_offsets(
    n: int, rng: np.random.Generator, demos_x0: np.ndarray, margin: float = 0.05
):
    """``n`` start offsets (n, 3) drawn uniformly in the box spanned by the demonstrations'
    start offsets ``demos_x0`` (robot frame, relative to the target), grown by ``margin`` m."""
    lo = demos_x0.min(axis=0) - margin
    hi = demos_x0.max(axis=0) + margin
    return rng.uniform(lo, hi, size=(n, 3))


def random_start_study(
    seds,
    n: int = 200,
    seed: int = 0,
    config: ReachingConfig | None = None,
    duration: float = 4.0,
    progress=None,
) -> dict:
    """Reach from ``n`` random arm configurations in the workspace; every run must converge.

    Start TCP positions are drawn in the box of the synthetic demonstrations'
    starts (grown by 5 cm); the arm configuration for each is the
    inverse-kinematics solution nearest the nominal posture (unreachable
    draws are replaced).  Returns the worst final error, the worst
    convergence time and the per-run values; runs stopped by the
    divergence guard of :func:`simulate_reaching` count as not converged
    and are listed with their start.
    """
    from seds_drake.data import synthetic_reaching

    config = config or ReachingConfig(scale=2.0, reference_orders=3)
    rng = np.random.default_rng(seed)
    demo_starts = np.array([d.x[0] - d.x[-1] for d in synthetic_reaching()])
    reaching = build_reaching_diagram(config, seds)
    origin = robot_frame_origin(reaching.arm)
    target = np.asarray(TARGET) + origin
    finals, times, starts, diverged = [], [], [], []
    while len(finals) < n:
        offset = random_start_offsets(1, rng, demo_starts)[0]
        try:
            q0 = solve_configuration(reaching.arm, target + offset)
        except ValueError:
            continue
        try:
            run = simulate_reaching(reaching, q0, target, duration)
        except ReachingDiverged as err:
            diverged.append(
                {"start_offset_m": offset.tolist(), "q0": q0.tolist(), "reason": str(err)}
            )
            finals.append(float("inf"))
            times.append(float("inf"))
        else:
            finals.append(rm.final_error(run["tcp_position"], target))
            times.append(
                rm.convergence_time(run.t, run["tcp_position"], target, CONVERGENCE_TOLERANCE_M)
            )
        starts.append(offset)
        if progress is not None:
            progress(len(finals), n)
    finals_a, times_a = np.array(finals), np.array(times)
    return {
        "n_runs": n,
        "converged": int(np.sum(finals_a < CONVERGENCE_TOLERANCE_M)),
        "diverged": diverged,
        "worst_final_error_m": float(finals_a.max()),
        "worst_convergence_time_s": float(times_a.max()),
        "median_convergence_time_s": float(np.median(times_a)),
        "final_errors_m": finals_a.tolist(),
        "convergence_times_s": times_a.tolist(),
        "start_offsets_m": np.array(starts).tolist(),
    }


#: Unmodelled link friction of the steady-state study, as a multiple of the
#: per-joint defaults in :mod:`seds_drake.constants` (off everywhere else).
STEADY_STATE_FRICTION = 1.0


def steady_state_study(
    seds,
    scales=(1.0, 2.0, 3.0, 4.0, 5.0),
    reference_orders=(1, 3),
    friction: float = STEADY_STATE_FRICTION,
    duration: float = 6.0,
    start_offset=DEFAULT_START_OFFSET,
    progress=None,
) -> list[dict]:
    """Final distance to the target against the scale factor (thesis Table 5.1).

    With unmodelled joint friction (``friction`` times the per-joint viscous
    and Coulomb defaults of :mod:`seds_drake.constants`) the velocity-level
    references stop pulling once ``scale * f(xi)`` is too small to overcome
    it, so the remaining error should shrink roughly like 1/scale (5.3.7).
    Set ``friction=0`` to see the frictionless case.
    """
    rows = []
    total = len(scales) * len(reference_orders)
    for scale in scales:
        for orders in reference_orders:
            config = ReachingConfig(
                scale=float(scale),
                reference_orders=int(orders),
                link_friction=float(friction),
            )
            scenario = Scenario(
                f"steady_state_s{scale:g}_o{orders}",
                "steady-state error study",
                config,
                duration=duration,
                start_offset=tuple(start_offset),
            )
            result = run_scenario(scenario, seds)
            rows.append(
                {
                    "scale": float(scale),
                    "reference": ", ".join(("vel", "acc", "jerk", "snap")[:orders]),
                    "steady_state_error_m": result.metrics["final_error_m"],
                    "finite": result.metrics["finite"],
                }
            )
            if progress is not None:
                progress(len(rows), total)
    return rows


def format_steady_state(rows: list[dict]) -> str:
    """Rows of :func:`steady_state_study` as a table like the thesis's Table 5.1."""
    lines = [f"{'Scaling':>8}  {'Reference Signal':<18}{'Steady State Error in cm':>26}"]
    for r in rows:
        lines.append(
            f"{r['scale']:>8g}  {r['reference']:<18}{100 * r['steady_state_error_m']:>26.2f}"
        )
    return "\n".join(lines)
