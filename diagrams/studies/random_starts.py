"""Reaching from random starts: draw start positions in the model's own region, reach, classify.

Where the starts are drawn (:func:`start_box`, from
:mod:`seds_drake.diagrams.studies.random_start_box`): in the box a model file
records of its demonstrations' starts (``start_region``, relative to its
attractor, grown by :data:`START_MARGIN_M`), towards the attractor it records
(``data_attractor``, robot frame, m); or in a box the caller gives (robot
frame, m; ``seds-drake random-starts --box``).  A model without a recorded
region (a file from before model format 2, or fitted in Python without
:func:`seds_drake.data.record_task`, like the demo's) falls back to the
built-in synthetic set's box and target with a :class:`StartBoxWarning`: the
box those models were trained on, so the packaged studies draw the same starts
as before.

Each start is one task of :func:`seds_drake.studies.parallel.run_tasks`; its
record is a :class:`~seds_drake.studies.random_start_records.RandomStartRun`
and the study's result a
:class:`~seds_drake.studies.random_start_records.RandomStartSummary`.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np
from seds_drake.diagrams.arm import make_arm_plant
from seds_drake.diagrams.obstacle_runs import check_clear, run_clearance
from seds_drake.diagrams.postures import branch_posture
from seds_drake.diagrams.reaching import (
    ReachingConfig,
    ReachingDiverged,
    ReachingRun,
    build_reaching_diagram,
    simulate_reaching,
)
from seds_drake.diagrams.reaching.parameters import obstacle_field
from seds_drake.diagrams.studies.model_file import ModelFile, load_model, model_digest
from seds_drake.diagrams.studies.random_start_box import (
    START_MARGIN_M,
    StartBox,
    StartBoxWarning,
    as_box,
    check_reach,
    demonstration_start_offsets,
    demonstrations_top_speed,
    random_start_offsets,
    random_start_rng,
    start_box,
)
from seds_drake.diagrams.studies.random_start_signals import save_run_signals
from seds_drake.diagrams.workspace import (
    nominal_configuration,
    robot_frame_origin,
    solve_configuration,
)

from seds_drake.data.synthetic import TARGET
from seds_drake.studies import reaching_metrics as rm
from seds_drake.studies.parallel import Progress, Task, run_tasks
from seds_drake.studies.random_start_records import (
    RANDOM_START_STATUSES,
    STOPPED_BY_LIMIT,
    RandomStartRun,
    RandomStartSummary,
)
from seds_drake.studies.run_log import array_digest, plain

__all__ = [
    "AT_LIMIT_RAD",
    "MAX_START_DRAWS",
    "NULL_SPACE_POSTURES",
    "RANDOM_START_JOINT_SPEED_FRACTION",
    "RANDOM_START_MAX_SPEED_M_S",
    "RANDOM_START_NULL_SPACE_MAX_SPEED_RAD_S",
    "RANDOM_START_JOINT_LIMIT_WEIGHT_FLOOR",
    "RANDOM_START_OBSTACLE_SPEED_M_S",
    "RANDOM_START_STATUSES",
    "RANDOM_START_TEMPERATURE",
    "RANDOM_START_TOLERANCE_M",
    "START_MARGIN_M",
    "STOPPED_BY_LIMIT",
    "as_box",
    "StartBox",
    "StartBoxWarning",
    "demonstration_start_offsets",
    "demonstrations_top_speed",
    "random_start_offsets",
    "random_start_rng",
    "random_start_run",
    "random_start_study",
    "start_box",
    "summarize_random_starts",
]

#: How often a random start is drawn again when its position is out of the arm's reach.
MAX_START_DRAWS = 100

#: A random start counts as converged when its run ends this close to the target, m.
RANDOM_START_TOLERANCE_M = 0.005

#: The random starts' speed limit of the motion generator, m/s, at every scale: an
#: absolute TCP speed.  Fast scales otherwise drive the arm past its URDF velocity
#: limits; the choice and its trade-off are in docs/design/fast-reaching.md.
RANDOM_START_MAX_SPEED_M_S = 0.35

#: The random starts' speed limit of the joint references, as a fraction of the URDF's
#: joint velocity limits (ReachingConfig.joint_speed_fraction).  The TCP limit alone
#: leaves the runs that pass near the shoulder singularity, where a slow TCP needs fast
#: joints, above a velocity limit (docs/design/fast-reaching.md).
RANDOM_START_JOINT_SPEED_FRACTION = 0.8

#: The random starts' gating temperature (ReachingConfig.temperature) at most: the model's
#: own when that is lower.  From starts the demonstrations never covered the flow crosses the
#: GMM's sharp weight transitions, whose jerk, fed forward to the motors through
#: kappa^-1 M q_d''', breaks the motors' velocity limits at the thesis's speed; beta = 0.1
#: makes them ten times as wide with the same Gaussians and the same stability proof
#: (docs/design/motor-limits.md).
RANDOM_START_TEMPERATURE = 0.1

#: The random starts' saturation of the null-space pull (ReachingConfig.null_space_max_speed),
#: rad/s per joint.  A start just off a joint limit gets that joint's whole pull through the
#: weighted projector while the other joints keep the TCP still, fast; saturated, no start
#: drives its motors past their limits that way.  Not lower: at 1-2 rad/s the pull no longer
#: takes some starts out of the joint-limit branch; not higher: at 3 rad/s a start 0.2 rad off
#: joint 1's limit reaches its motor limit (docs/design/joint-limits.md).
RANDOM_START_NULL_SPACE_MAX_SPEED_RAD_S = 2.5

#: The random starts' joint-limit weight at a limit (ReachingConfig.joint_limit_weight_floor):
#: 1, the unweighted projector.  The branch posture, which makes the target an equilibrium of
#: the whole law, already keeps a joint at its stop from stalling the task; a weight falling
#: across the 0.2 rad band before a limit only conditions ``J W J^T`` worse, and the other
#: joints then take over the task fast: with 0.01 two of 1000 free starts at scale 2 broke a
#: motor limit, with 0.1 three at scale 1 (docs/design/joint-limits.md).
RANDOM_START_JOINT_LIMIT_WEIGHT_FLOOR = 1.0

#: The random starts' speed limit on a grown obstacle surface (ReachingConfig.obstacle_speed),
#: m/s, blended to the TCP limit where the modulation ends.  Near the boards the modulation
#: bends the flow sharply, its acceleration ~ v^2 curvature, and at the thesis's speed the
#: tracked TCP lagged its reference into the boards (docs/design/obstacles.md).
RANDOM_START_OBSTACLE_SPEED_M_S = 0.5

#: Where each run's null-space posture target comes from (``null_space_posture``):
#: "branch", the IK solution at the target nearest the start configuration, inside the
#: limits shrunk by :data:`~seds_drake.diagrams.postures.BRANCH_POSTURE_MARGIN_RAD`
#: (:func:`~seds_drake.diagrams.postures.branch_posture`), so that the pull vanishes at the
#: target in the arm's own IK branch; "default", the configuration's
#: ``null_space_nominal`` (None: the thesis's (5.9)), which can stall a start in the other
#: branch short of the target (docs/design/joint-limits.md).
#: "other-branch": the branch posture only for a start whose branch differs from the one of the
#: default posture's own solution at the target (their largest joint difference above
#: :data:`OTHER_BRANCH_RAD`), else the default; a start in the default's branch keeps its
#: pull towards an open elbow, which long detours around obstacles need.
NULL_SPACE_POSTURES = ("branch", "default", "other-branch")

#: Two IK solutions at the target lie in different branches when a joint differs by more
#: than this, rad.  Measured on the demo's target (docs/design/joint-limits.md): 2.155 rad
#: for the nine stall starts' branch, at most 0.46 rad for the others sampled.
OTHER_BRANCH_RAD = 1.0

#: A joint closer than this to a limit at the end of a run is "at the limit", rad: the
#: joint stops are compliant, so a joint pushed into one rests a little beyond it.
AT_LIMIT_RAD = 0.05


def _run_limits(reaching, run: ReachingRun) -> dict:
    """The limit metrics (:func:`seds_drake.studies.reaching_metrics.limit_metrics`) of a run."""
    from seds_drake.diagrams.arm import joint_velocity_limits

    n = reaching.arm.n_dof
    ticks = run.signals.get("saturated_ticks")
    return rm.limit_metrics(
        run["link_state"][:, n:],
        run["motor_state"][:, n:],
        joint_velocity_limits(reaching.arm),
        None if ticks is None else ticks[-1],
    )


def _inside_margin(obstacles, tcp) -> str:
    """", ending inside the grown margin of obstacle X (Gamma = g)" when the TCP ends inside
    one, else "".  The modulated flow has no rest point there (docs/design/obstacles.md,
    "Inside a grown margin"), so such a run was stopped or ran out of time on its way out."""
    if obstacles is None:
        return ""
    gamma = obstacles.gamma(np.asarray(tcp, dtype=float))
    i = int(np.argmin(gamma))
    if not gamma[i] < 1.0:
        return ""
    return (f", ending inside the grown margin of obstacle {obstacles.obstacles[i].name!r} "
            f"(Gamma = {gamma[i]:.3f})")


def _collision(measures: dict) -> str:
    """Which link (or the TCP's sphere) touched which obstacle, and how deep ("" if none)."""
    parts = []
    if measures["link_collision"]:
        parts.append(f"link {measures['collision_link']} touched obstacle "
                     f"{measures['collision_obstacle']!r} (signed distance "
                     f"{1000 * measures['min_link_clearance_m']:.1f} mm)")
    if measures["tcp_penetrated"]:
        parts.append(f"the TCP's sphere touched an obstacle (TCP clearance "
                     f"{1000 * measures['min_tcp_clearance_m']:.1f} mm < its radius)")
    return "; ".join(parts)


def _speed_breaches(reaching, run: ReachingRun, limits: dict) -> str:
    """Which joints went faster than their velocity limit, how fast and when first."""
    n = reaching.arm.n_dof
    names = reaching.arm.joint_names
    parts = []
    for kind, rows in (("link", run["link_state"][:, n:]), ("motor", run["motor_state"][:, n:])):
        for i in np.flatnonzero(limits[f"{kind}_speed_exceeded"]):
            first = run.t[np.argmax(np.abs(rows[:, i]) > limits["velocity_limits_rad_s"][i])]
            parts.append(
                f"{names[i]} {kind} speed {limits[f'peak_{kind}_speed_rad_s'][i]:.2f} rad/s > "
                f"{limits['velocity_limits_rad_s'][i]:g} rad/s (first at t = {first:.3f} s)"
            )
    return "; ".join(parts)


def _joints_at_limits(reaching, q) -> str:
    """The joints of ``q`` within :data:`AT_LIMIT_RAD` of a limit, as text ("" if none)."""
    plant = reaching.arm.plant
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    names = reaching.arm.joint_names
    parts = []
    for i, qi in enumerate(q):
        for side, limit in (("lower", lower[i]), ("upper", upper[i])):
            if abs(qi - limit) < AT_LIMIT_RAD:
                parts.append(f"{names[i]} at its {side} limit ({qi:.3f} rad, limit {limit:g})")
    return ", ".join(parts)




def random_start_run(
    model: ModelFile,
    config: ReachingConfig,
    seed: int,
    index: int,
    duration: float,
    demo_starts: np.ndarray,
    max_draws: int = MAX_START_DRAWS,
    margin: float = START_MARGIN_M,
    target=None,
    null_space_posture: str = "branch",
    signals_dir: str | None = None,
) -> dict:
    """One task of :func:`random_start_study`: draw start ``index``, solve its IK, reach.

    The start offset is drawn from :func:`random_start_rng` ``(seed, index)``
    in the box of ``demo_starts`` (offsets from the target, robot frame, m)
    grown by ``margin`` m (:func:`random_start_offsets`); a draw out of reach
    is replaced by the next draw of the same stream, up to ``max_draws``
    draws.  ``target`` is the robot-frame target, m (default: the synthetic
    set's).  ``null_space_posture`` (one of :data:`NULL_SPACE_POSTURES`)
    chooses the null-space PD's nominal posture of the run.  With ``signals_dir``
    a run that was simulated also writes its logged signals there
    (:func:`save_run_signals`).

    Returns
    -------
    dict
        The :meth:`~seds_drake.studies.random_start_records.RandomStartRun.to_dict`
        of the run: ``index``, ``status`` (one of :data:`RANDOM_START_STATUSES`),
        ``reason`` (None when converged), ``stopped_by_limit`` (status in
        :data:`STOPPED_BY_LIMIT`), ``start_offset_m`` (3,), ``q0`` (n,) or None,
        ``draws``, ``final_error_m`` and ``convergence_time_s`` (within
        :data:`RANDOM_START_TOLERANCE_M`; infinite unless the run finished),
        ``peak_tcp_speed_m_s`` and ``limits`` (the run's
        :func:`~seds_drake.studies.reaching_metrics.limit_metrics`; None unless it
        finished), ``null_space_nominal_rad`` and ``null_space_posture`` (the
        posture the run used and where it came from).
    """
    return _random_start(model, config, seed, index, duration, demo_starts,
                         max_draws, margin, target, null_space_posture, signals_dir).to_dict()


def run_posture(arm, config: ReachingConfig, target, q0, policy: str):
    """The null-space posture of one run: (nominal (n,) or None, where it came from).

    ``policy`` "branch": :func:`~seds_drake.diagrams.postures.branch_posture` at
    ``target`` (world, m) from ``q0``; when none exists, the configuration's
    posture ("default (no branch posture)").  "other-branch": that posture only
    when it lies in another branch than the configuration's posture's own solution
    at the target (:data:`OTHER_BRANCH_RAD`), else the configuration's ("default
    (same branch)").  "default": the configuration's
    (``null_space_nominal``, else the thesis's (5.9)).  Without the null-space PD:
    (None, None).
    """
    if policy not in NULL_SPACE_POSTURES:
        raise ValueError(
            f"null_space_posture must be one of {NULL_SPACE_POSTURES}, got {policy!r}")
    if not config.null_space:
        return None, None
    default = (nominal_configuration(config.n_dof) if config.null_space_nominal is None
               else np.array(config.null_space_nominal, dtype=float))
    if policy == "default":
        return default, "default"
    try:
        branch = branch_posture(arm, target, q0)
    except ValueError:
        return default, "default (no branch posture)"
    if policy == "other-branch":
        own = solve_configuration(arm, target, q_preferred=default, q_guess=default)
        if np.abs(branch - own).max() <= OTHER_BRANCH_RAD:
            return default, "default (same branch)"
    return branch, "branch"


def _random_start(model, config, seed, index, duration, demo_starts, max_draws, margin, target,
                  null_space_posture="branch", signals_dir=None):
    arm = make_arm_plant(config.n_dof)[0]
    goal = np.asarray(TARGET if target is None else target, dtype=float)
    target = goal + robot_frame_origin(arm)
    rng = random_start_rng(seed, index)
    obstacles = obstacle_field(config, arm)  # as the diagram's (reaching.parameters.obstacles)
    for draws in range(1, max_draws + 1):
        offset = random_start_offsets(1, rng, demo_starts, margin)[0]
        inside = None if obstacles is None else obstacles.inside(target + offset, "start")
        if inside is not None:  # a start inside an obstacle or its margin is drawn again
            reason = inside
            continue
        try:
            q0 = solve_configuration(arm, target + offset)
        except ValueError as err:
            reason = str(err)
            continue
        used = draws
        break
    else:
        return RandomStartRun(
            index=int(index), status="unreachable", stopped_by_limit=False,
            start_offset_m=offset, q0=None, draws=max_draws,
            reason=f"{max_draws} draws out of reach, the last: {reason}")
    nominal, posture = run_posture(arm, config, target, q0, null_space_posture)
    if posture == "branch":
        config = config.replace(null_space_nominal=nominal)
    reaching = build_reaching_diagram(config, load_model(model))

    def record(status: str, reason: str | None, **measures) -> RandomStartRun:
        return RandomStartRun(
            index=int(index), status=status, reason=reason,
            stopped_by_limit=status in STOPPED_BY_LIMIT, start_offset_m=offset, q0=q0,
            draws=used, null_space_nominal_rad=nominal, null_space_posture=posture,
            **measures)

    try:
        run = simulate_reaching(reaching, q0, target, duration)
    except ReachingDiverged as err:
        return record("diverged", str(err))
    if signals_dir is not None:
        save_run_signals(signals_dir, index, reaching, run)
    final = rm.final_error(run["tcp_position"], target)
    limits = _run_limits(reaching, run)
    measures = {
        "final_error_m": final,
        "convergence_time_s": rm.convergence_time(
            run.t, run["tcp_position"], target, RANDOM_START_TOLERANCE_M),
        "peak_tcp_speed_m_s": rm.peak_speed(run.t, run["tcp_velocity"])[0],
        "limits": limits,
        **rm.reference_peaks(run.signals),
    }
    resting = "" if final < RANDOM_START_TOLERANCE_M else (  # how a run stopped short ended
        f"; final error {1000 * final:.2f} mm"
        + _inside_margin(obstacles, run["tcp_position"][-1]))
    if obstacles is not None:
        n = reaching.arm.n_dof
        measures.update(run_clearance(obstacles, n, run["link_state"][:, :n]))
        path = run["tcp_position"] - robot_frame_origin(reaching.arm)
        measures["tcp_path_m"] = rm.thinned_path(path, spacing=0.005, decimals=4)
        hit = _collision(measures)
        if hit:  # a run that also broke a speed limit says which (the arm may have left
            # its reference there)
            breach = ("; also " + _speed_breaches(reaching, run, limits)
                      if limits["velocity_limit_exceeded"] else "")
            return record("collision", hit + breach + resting, **measures)
    if limits["velocity_limit_exceeded"]:
        return record("velocity limit", _speed_breaches(reaching, run, limits) + resting,
                      **measures)
    if final < RANDOM_START_TOLERANCE_M:
        return record("converged", None, **measures)
    short = (f"final error {1000 * final:.2f} mm >= {1000 * RANDOM_START_TOLERANCE_M:g} mm "
             f"after {duration:g} s")
    short += _inside_margin(obstacles, run["tcp_position"][-1])
    at_limits = _joints_at_limits(reaching, run["link_state"][-1, : reaching.arm.n_dof])
    if at_limits:
        return record("joint limit", f"{short}, {at_limits}", **measures)
    return record("not converged", short, **measures)


def random_start_study(
    seds,
    n: int = 200,
    seed: int = 0,
    config: ReachingConfig | None = None,
    duration: float = 4.0,
    progress: Progress = None,
    *,
    n_jobs: int = 1,
    scheduler=None,
    out: str | os.PathLike | None = None,
    max_draws: int = MAX_START_DRAWS,
    box=None,
    target=None,
    null_space_posture: str = "branch",
    indices: Sequence[int] | None = None,
    signals_dir: str | os.PathLike | None = None,
) -> RandomStartSummary:
    """Reach from ``n`` random arm configurations in the workspace; every run must converge.

    Start TCP positions are drawn in the model's own start region grown by
    :data:`START_MARGIN_M` towards its attractor, or in ``box``
    (:func:`start_box`; a model without a region: the synthetic set's box,
    with a :class:`StartBoxWarning`), start i from its own stream
    :func:`random_start_rng` ``(seed, i)`` (draws out of reach are replaced
    within that stream); the arm configuration for each is the
    inverse-kinematics solution nearest the nominal posture.  A run converges
    when it ends within :data:`RANDOM_START_TOLERANCE_M` of the target with
    no link or motor faster than its URDF velocity limit; the others are
    listed with their start and the reason (:data:`RANDOM_START_STATUSES`).

    Parameters
    ----------
    seds : SEDS
        The position motion generator (3-D).
    n : int
        Number of runs.
    seed : int
        Seed of the study.
    config : ReachingConfig, optional
        Passed to every run as given (default: scale 2, references up to jerk,
        speed limit :data:`RANDOM_START_MAX_SPEED_M_S`).
    duration : float
        Simulated seconds per run.
    progress : bool or callable(done, total)
        True: a progress bar over the runs; a callable is called after each.
    n_jobs, scheduler
        Where the runs go (see :func:`seds_drake.studies.parallel.execute`).
    out : path, optional
        Results file (JSON lines), one record per run, resumed.
    max_draws : int
        Draws per start before it is recorded as unreachable.
    box : 6 numbers, optional
        ``XMIN YMIN ZMIN XMAX YMAX ZMAX`` (robot frame, m), instead of the
        model's region.  A box partly beyond the arm's reach is warned about
        (those draws are drawn again), one wholly beyond it refused.
    target : 3 numbers, optional
        The target, robot frame, m (default: the model's recorded attractor,
        else the synthetic set's).
    null_space_posture : {"branch", "default", "other-branch"}
        Each run's null-space posture target (:data:`NULL_SPACE_POSTURES`):
        "branch" (the default) the IK solution at the target in the branch of
        the start configuration, "default" the configuration's, "other-branch"
        the first for a start in another branch than the second's, else the second.
    indices : sequence of int, optional
        Run only these starts (each from its own stream, as in a study of
        ``n`` > index) instead of starts 0 to ``n`` - 1.
    signals_dir : path, optional
        Write each simulated run's logged signals to ``signals_dir/run_<index>.npz``
        (:func:`save_run_signals`).  A run resumed from ``out`` is not simulated
        again and writes none; the folder is not part of the runs' keys.

    Returns
    -------
    RandomStartSummary
        (:func:`summarize_random_starts`); it also reads like the dict of its
        JSON keys, with ``target_m``, ``start_box_m`` (the box's corners,
        robot frame, m), ``start_box_source`` and ``null_space_posture`` (the
        policy) added.
    """
    if int(n) < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    if indices is not None:
        indices = [int(i) for i in indices]
        if not indices or min(indices) < 0 or len(set(indices)) != len(indices):
            raise ValueError(f"indices must be distinct integers >= 0, got {indices}")
    if int(max_draws) < 1:
        raise ValueError(f"max_draws must be >= 1, got {max_draws}")
    config = config or ReachingConfig(
        scale=2.0,
        reference_orders=3,
        max_speed=RANDOM_START_MAX_SPEED_M_S,
        joint_speed_fraction=RANDOM_START_JOINT_SPEED_FRACTION,
    )
    if null_space_posture not in NULL_SPACE_POSTURES:
        raise ValueError(f"null_space_posture must be one of {NULL_SPACE_POSTURES}, "
                         f"got {null_space_posture!r}")
    if null_space_posture != "default" and config.orientation:
        raise ValueError(f"null_space_posture {null_space_posture!r} solves a position task: "
                         "use 'default' with orientation")
    starts = start_box(seds, box, target)
    check_reach(starts, config.n_dof)
    check_clear(config.obstacle_field(), {"random starts' target": starts.target})
    model = ModelFile.of(seds)
    key = {
        "study": "random-starts",
        "model": model_digest(model),
        "config": config,
        "seed": int(seed),
        "duration_s": float(duration),
        "max_draws": int(max_draws),
        "start_box": array_digest(starts.points),
        "target": starts.target.tolist(),
        "tolerance_m": RANDOM_START_TOLERANCE_M,
    }
    if starts.margin != START_MARGIN_M:
        # Only then, so that the keys of earlier run logs (always 5 cm) still resume.
        key["start_margin_m"] = float(starts.margin)
    if null_space_posture != "default":
        # The runs before the policy existed used the configuration's posture: their keys stay.
        key["null_space_posture"] = null_space_posture
    base = plain(key)
    tasks = [
        Task({**base, "index": i}, (config, int(seed), i, float(duration), starts.points,
                                    int(max_draws), float(starts.margin), starts.target,
                                    null_space_posture,
                                    None if signals_dir is None else str(signals_dir)))
        for i in (range(int(n)) if indices is None else indices)
    ]
    records = run_tasks(random_start_run, tasks, shared=(model,), out=out, n_jobs=n_jobs,
                        scheduler=scheduler, progress=progress, desc="random starts")
    summary = summarize_random_starts(records)
    summary.extra.update(target_m=starts.target.tolist(),
                         start_box_m=starts.corners.tolist(), start_box_source=starts.source,
                         null_space_posture=null_space_posture)
    return summary


def _starts_on_a_joint_limit(runs: Sequence[RandomStartRun]) -> list[int]:
    """Indices of the runs whose start configuration has a joint on a limit.

    There the configuration nearest the nominal posture lies beyond the limit and
    the inverse kinematics within the limits pins the joint on it, so the
    null-space PD is not at rest at the start.
    """
    starts = [r for r in runs if r.q0 is not None]
    if not starts:
        return []
    plant = make_arm_plant(len(starts[0].q0))[0].plant
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    return [
        r.index
        for r in starts
        if np.any(np.minimum(np.asarray(r.q0) - lower, upper - np.asarray(r.q0)) < 1e-6)
    ]


def summarize_random_starts(records: Sequence[dict | RandomStartRun]) -> RandomStartSummary:
    """The summary of :func:`random_start_study` from its run records (any order).

    ``records`` are run records as dicts (from the run log; a ``key`` field is
    ignored) or :class:`~seds_drake.studies.random_start_records.RandomStartRun`.

    Returns
    -------
    RandomStartSummary
        ``n_runs``, ``converged`` (count), ``statuses`` (count per status of
        :data:`RANDOM_START_STATUSES`), ``stopped_by_limit`` (count),
        ``unreachable_fraction``, ``starts_on_a_joint_limit`` (indices of the
        runs whose start configuration has a joint on a limit) and
        ``starts_on_a_joint_limit_converged`` (how many of them converged);
        for each other status a list of dicts with ``index``,
        ``start_offset_m``, ``q0`` and ``reason`` under its name
        (``not_converged``, ``joint_limit``, ``diverged``, ``velocity_limit``,
        ``unreachable``); ``worst_final_error_m``, ``median_final_error_m``,
        ``worst_convergence_time_s``, ``median_convergence_time_s`` (over every
        run: infinite for runs that did not finish), ``saturated_runs`` (runs
        with a saturated tick), ``peak_link_speed_rad_s`` and
        ``peak_motor_speed_rad_s`` (per joint, over the runs that finished),
        ``final_errors_m``, ``convergence_times_s``, ``start_offsets_m`` (per
        run, in index order) and ``runs`` (the records).
    """
    runs = [r if isinstance(r, RandomStartRun) else RandomStartRun.from_dict(r)
            for r in records]
    return RandomStartSummary.of(runs, _starts_on_a_joint_limit(runs))
