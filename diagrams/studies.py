"""Studies over many closed-loop runs: reaching from random starts, steady-state error vs scale,
and any list of scenarios.

Each run of a study is an independent task of :func:`seds_drake.studies.parallel.run_tasks`,
so a study runs in this process, on ``n_jobs`` joblib workers or on a Dask
cluster (``scheduler``), shows a progress bar over its runs (``progress``)
and, with ``out``, appends every finished run to a JSON-lines results file
that a rerun resumes from (:mod:`seds_drake.studies.run_log`).  A run's key holds
everything its result depends on: a digest of the model(s), the whole
:class:`~seds_drake.diagrams.reaching.ReachingConfig` or
:class:`~seds_drake.diagrams.scenarios.Scenario`, the duration and, for a
random start, the seed and the run's index.

Drake diagrams do not pickle, so a task carries the model as the bytes of
its model file and the configuration as a dataclass; each run builds its own
diagram.  Run the studies with ``seds-drake random-starts``,
``seds-drake steady-state`` and ``seds-drake scenario``.
"""

from __future__ import annotations

import functools
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from seds_drake.diagrams.reaching import (
    ReachingConfig,
    ReachingDiverged,
    ReachingRun,
    build_reaching_diagram,
    simulate_reaching,
)
from seds_drake.diagrams.scenarios import (
    DEFAULT_START_OFFSET,
    Scenario,
    ScenarioResult,
    get_scenario,
    run_scenario,
)
from seds_drake.diagrams.workspace import robot_frame_origin, solve_configuration

from seds_drake.data.synthetic import TARGET
from seds_drake.studies import reaching_metrics as rm
from seds_drake.studies.parallel import Progress, Task, run_tasks
from seds_drake.studies.run_log import array_digest, plain

# ------------------------------------------------------------------ models as plain data


@dataclass(frozen=True)
class ModelFile:
    """A SEDS or QuatDS model as the bytes of its model file: picklable, loadable anywhere.

    Attributes
    ----------
    kind : {"SEDS", "QuatDS"}
    data : bytes
        The ``.npz`` model file (:mod:`seds_drake.core.model_io`).
    digest : str
        SHA-256 of the model's arrays, for run keys.
    """

    kind: str
    data: bytes
    digest: str

    @classmethod
    def of(cls, model) -> ModelFile | None:
        """The file of a fitted model (None for None)."""
        if model is None:
            return None
        with tempfile.TemporaryDirectory() as folder:
            path = Path(model.save(Path(folder) / "model.npz"))
            data = path.read_bytes()
            with np.load(path, allow_pickle=False) as npz:
                arrays = [npz[k] for k in sorted(npz.files) if not k.startswith("__")]
        # The digest covers the numbers only: the file also holds training times.
        return cls(type(model).__name__, data, array_digest(*arrays))


@functools.lru_cache(maxsize=4)
def _load(model: ModelFile | None):
    """The model of ``model`` (loaded once per worker process)."""
    if model is None:
        return None
    if model.kind == "SEDS":
        from seds_drake.ds.seds import SEDS as cls
    elif model.kind == "QuatDS":
        from seds_drake.ds.quatds import QuatDS as cls
    else:
        raise ValueError(f"cannot run a {model.kind} model")
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "model.npz"
        path.write_bytes(model.data)
        return cls.load(path)


def _digest(model: ModelFile | None) -> str | None:
    return None if model is None else f"{model.kind}:{model.digest}"


def _finite(values) -> np.ndarray:
    return np.array([np.inf if v is None else v for v in values], dtype=float)


# ------------------------------------------------------------------ random starts

#: How often a random start is drawn again when its position is out of the arm's reach.
MAX_START_DRAWS = 100


def random_start_offsets(
    n: int, rng: np.random.Generator, demos_x0: np.ndarray, margin: float = 0.05
) -> np.ndarray:
    """``n`` start offsets (n, 3) drawn uniformly in the box spanned by the demonstrations'
    start offsets ``demos_x0`` (robot frame, relative to the target), grown by ``margin`` m."""
    lo = demos_x0.min(axis=0) - margin
    hi = demos_x0.max(axis=0) + margin
    return rng.uniform(lo, hi, size=(n, 3))


def random_start_rng(seed: int, index: int) -> np.random.Generator:
    """The random stream of start ``index`` of a study seeded ``seed``.

    Each start has its own stream, so start i is the same whether it runs
    alone, resumed or in parallel with others.
    """
    return np.random.default_rng([int(seed), int(index)])


@functools.lru_cache(maxsize=1)
def demonstrations_top_speed() -> float:
    """The synthetic demonstrations' top speed after preprocessing (5.1.3), m/s."""
    import warnings

    from seds_drake.data import preprocess, synthetic_reaching

    with warnings.catch_warnings():
        # The speed thresholds' cut is the preprocessing's, as in training.
        warnings.simplefilter("ignore")
        data = preprocess(synthetic_reaching())
    return float(np.linalg.norm(data.x_dot, axis=1).max())


def _demo_start_offsets() -> np.ndarray:
    from seds_drake.data import synthetic_reaching

    return np.array([d.x[0] - d.x[-1] for d in synthetic_reaching()])


#: A random start counts as converged when its run ends this close to the target, m.
RANDOM_START_TOLERANCE_M = 0.005

#: Outcomes of a random start (``status`` of its record).  "diverged": stopped by the
#: link-speed guard of :func:`simulate_reaching`; "velocity limit": a link or motor
#: moved faster than its URDF velocity limit, where a real arm's safety monitor
#: would have stopped it (the run goes on and keeps its final error); "joint limit":
#: not converged with a joint resting at a limit; "unreachable": no start
#: configuration within the joint limits was found.
RANDOM_START_STATUSES = (
    "converged",
    "not converged",
    "joint limit",
    "diverged",
    "velocity limit",
    "unreachable",
)

#: The random starts' speed limit of the motion generator, m/s, at every scale: an
#: absolute TCP speed.  Measured on 200 scale-5 starts (docs/design/fast-reaching.md):
#: 1.32 m/s (the demonstrations' top speed x 5) left 4 runs diverged and 63 above a
#: URDF velocity limit, 1.0 m/s 2 and 39, 0.5 m/s 0 and 10, 0.35 m/s 0 and the 2
#: whose null-space start transient spins a motor up (which no reference speed changes).
RANDOM_START_MAX_SPEED_M_S = 0.35

#: The random starts' speed limit of the joint references, as a fraction of the URDF's
#: joint velocity limits (ReachingConfig.joint_speed_fraction).  The TCP limit alone
#: leaves the runs that pass near the shoulder singularity, where a slow TCP needs fast
#: joints, above a velocity limit; with 0.8 the links of those runs peaked at 0.8 of
#: their limits (docs/design/fast-reaching.md).
RANDOM_START_JOINT_SPEED_FRACTION = 0.8

#: The statuses that count as "stopped by a limit".
STOPPED_BY_LIMIT = ("diverged", "velocity limit")

#: A joint closer than this to a limit at the end of a run is "at the limit", rad:
#: the joint stops give some 15-25 mrad under the springs' and the controller's torque.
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
) -> dict:
    """One task of :func:`random_start_study`: draw start ``index``, solve its IK, reach.

    The start offset is drawn from :func:`random_start_rng` ``(seed, index)``;
    a draw out of reach is replaced by the next draw of the same stream, up
    to ``max_draws`` draws.

    Returns
    -------
    dict with ``index``, ``status`` (one of :data:`RANDOM_START_STATUSES`),
    ``reason`` (None when converged), ``stopped_by_limit`` (status in
    :data:`STOPPED_BY_LIMIT`), ``start_offset_m`` (3,), ``q0`` (n,) or None,
    ``draws``, ``final_error_m`` and ``convergence_time_s`` (within
    :data:`RANDOM_START_TOLERANCE_M`; infinite unless the run finished),
    ``peak_tcp_speed_m_s`` and ``limits`` (the run's
    :func:`~seds_drake.studies.reaching_metrics.limit_metrics`; None unless it finished).
    """
    reaching = build_reaching_diagram(config, _load(model))
    target = np.asarray(TARGET) + robot_frame_origin(reaching.arm)
    rng = random_start_rng(seed, index)
    out = {"index": int(index), "final_error_m": np.inf, "convergence_time_s": np.inf,
           "peak_tcp_speed_m_s": None, "limits": None}
    for draw in range(1, max_draws + 1):
        offset = random_start_offsets(1, rng, demo_starts)[0]
        try:
            q0 = solve_configuration(reaching.arm, target + offset)
        except ValueError as err:
            reason = str(err)
            continue
        out.update(start_offset_m=offset, q0=q0, draws=draw)
        break
    else:
        return {**out, "status": "unreachable", "stopped_by_limit": False,
                "start_offset_m": offset, "q0": None, "draws": max_draws,
                "reason": f"{max_draws} draws out of reach, the last: {reason}"}
    try:
        run = simulate_reaching(reaching, q0, target, duration)
    except ReachingDiverged as err:
        return {**out, "status": "diverged", "stopped_by_limit": True, "reason": str(err)}
    final = rm.final_error(run["tcp_position"], target)
    limits = _run_limits(reaching, run)
    out["final_error_m"] = final
    out["convergence_time_s"] = rm.convergence_time(
        run.t, run["tcp_position"], target, RANDOM_START_TOLERANCE_M
    )
    out["peak_tcp_speed_m_s"] = rm.peak_speed(run.t, run["tcp_velocity"])[0]
    out["limits"] = limits
    if limits["velocity_limit_exceeded"]:
        return {**out, "status": "velocity limit", "stopped_by_limit": True,
                "reason": _speed_breaches(reaching, run, limits)}
    if final < RANDOM_START_TOLERANCE_M:
        return {**out, "status": "converged", "stopped_by_limit": False, "reason": None}
    short = (f"final error {1000 * final:.2f} mm >= {1000 * RANDOM_START_TOLERANCE_M:g} mm "
             f"after {duration:g} s")
    at_limits = _joints_at_limits(reaching, run["link_state"][-1, : reaching.arm.n_dof])
    if at_limits:
        return {**out, "status": "joint limit", "stopped_by_limit": False,
                "reason": f"{short}, {at_limits}"}
    return {**out, "status": "not converged", "stopped_by_limit": False, "reason": short}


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
) -> dict:
    """Reach from ``n`` random arm configurations in the workspace; every run must converge.

    Start TCP positions are drawn in the box of the synthetic demonstrations'
    starts (grown by 5 cm), start i from its own stream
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

    Returns
    -------
    dict (:func:`summarize_random_starts`).
    """
    if int(n) < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    if int(max_draws) < 1:
        raise ValueError(f"max_draws must be >= 1, got {max_draws}")
    config = config or ReachingConfig(
        scale=2.0,
        reference_orders=3,
        max_speed=RANDOM_START_MAX_SPEED_M_S,
        joint_speed_fraction=RANDOM_START_JOINT_SPEED_FRACTION,
    )
    model = ModelFile.of(seds)
    demo_starts = _demo_start_offsets()
    base = plain({
        "study": "random-starts",
        "model": _digest(model),
        "config": config,
        "seed": int(seed),
        "duration_s": float(duration),
        "max_draws": int(max_draws),
        "start_box": array_digest(demo_starts),
        "target": list(TARGET),
        "tolerance_m": RANDOM_START_TOLERANCE_M,
    })
    tasks = [
        Task({**base, "index": i}, (config, int(seed), i, float(duration), demo_starts,
                                    int(max_draws)))
        for i in range(int(n))
    ]
    records = run_tasks(random_start_run, tasks, shared=(model,), out=out, n_jobs=n_jobs,
                        scheduler=scheduler, progress=progress, desc="random starts")
    return summarize_random_starts(records)


def _starts_on_a_joint_limit(records: Sequence[dict]) -> list[int]:
    """Indices of the runs whose start configuration has a joint on a limit.

    There the configuration nearest the nominal posture lies beyond the limit and
    the inverse kinematics within the limits pins the joint on it, so the
    null-space PD is not at rest at the start.
    """
    from seds_drake.diagrams.arm import make_arm_plant

    starts = [r for r in records if r.get("q0") is not None]
    if not starts:
        return []
    plant = make_arm_plant(len(starts[0]["q0"]))[0].plant
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    return [
        r["index"]
        for r in starts
        if np.any(np.minimum(np.asarray(r["q0"]) - lower, upper - np.asarray(r["q0"])) < 1e-6)
    ]


def summarize_random_starts(records: Sequence[dict]) -> dict:
    """The summary of :func:`random_start_study` from its run records (in index order).

    Returns
    -------
    dict with ``n_runs``, ``converged`` (count), ``statuses`` (count per
    status of :data:`RANDOM_START_STATUSES`), ``stopped_by_limit`` (count),
    ``unreachable_fraction``, ``starts_on_a_joint_limit`` (indices of the runs
    whose start configuration has a joint on a limit) and
    ``starts_on_a_joint_limit_converged`` (how many of them converged); for
    each other status a list of dicts with
    ``index``, ``start_offset_m``, ``q0`` and ``reason`` under its name
    (``not_converged``, ``joint_limit``, ``diverged``, ``velocity_limit``,
    ``unreachable``); ``worst_final_error_m``, ``median_final_error_m``,
    ``worst_convergence_time_s``, ``median_convergence_time_s`` (over every
    run: infinite for runs that did not finish), ``saturated_runs`` (runs
    with a saturated tick), ``peak_link_speed_rad_s`` and
    ``peak_motor_speed_rad_s`` (per joint, over the runs that finished),
    ``final_errors_m``, ``convergence_times_s``, ``start_offsets_m`` (per
    run, in index order) and ``runs`` (the records).
    """
    records = sorted(records, key=lambda r: r["index"])
    finals = _finite(r["final_error_m"] for r in records)
    times = _finite(r["convergence_time_s"] for r in records)

    def listed(status):
        return [
            {k: r[k] for k in ("index", "start_offset_m", "q0", "reason")}
            for r in records
            if r["status"] == status
        ]

    finished = [r["limits"] for r in records if r.get("limits")]

    def peak(key):
        return np.max([f[key] for f in finished], axis=0).tolist() if finished else None

    statuses = {s: sum(r["status"] == s for r in records) for s in RANDOM_START_STATUSES}
    pinned = _starts_on_a_joint_limit(records)
    return {
        "n_runs": len(records),
        "converged": statuses["converged"],
        "statuses": statuses,
        "stopped_by_limit": sum(r["status"] in STOPPED_BY_LIMIT for r in records),
        "unreachable_fraction": statuses["unreachable"] / len(records) if records else 0.0,
        "starts_on_a_joint_limit": pinned,
        "starts_on_a_joint_limit_converged": sum(
            r["status"] == "converged" for r in records if r["index"] in set(pinned)
        ),
        **{s.replace(" ", "_"): listed(s) for s in RANDOM_START_STATUSES if s != "converged"},
        "worst_final_error_m": float(finals.max()),
        "median_final_error_m": float(np.median(finals)),
        "worst_convergence_time_s": float(times.max()),
        "median_convergence_time_s": float(np.median(times)),
        "saturated_runs": sum(f["saturated_ticks"] > 0 for f in finished),
        "peak_link_speed_rad_s": peak("peak_link_speed_rad_s"),
        "peak_motor_speed_rad_s": peak("peak_motor_speed_rad_s"),
        "final_errors_m": finals.tolist(),
        "convergence_times_s": times.tolist(),
        "start_offsets_m": [r["start_offset_m"] for r in records],
        "runs": [{k: v for k, v in r.items() if k != "key"} for r in records],
    }


# ------------------------------------------------------------------ scenarios


#: Fields of a scenario run's result that are its logged run, not its record.
_RUN_FIELDS = ("t", "signals", "target_history", "wall_time_s")


def scenario_run(
    seds: ModelFile, quatds: ModelFile | None, scenario: Scenario, signals: bool = True
) -> dict:
    """One task: run ``scenario``; returns its measures and (with ``signals``) its logged run."""
    result = run_scenario(scenario, _load(seds), _load(quatds))
    out = {
        "name": scenario.name,
        "metrics": result.metrics,
        "target_world": result.target_world,
        "start_world": result.start_world,
    }
    if not signals:
        return out
    run = result.run
    return {
        **out,
        "t": run.t,
        "signals": run.signals,
        "target_history": [(float(t), np.asarray(v)) for t, v in run.target_history],
        "wall_time_s": float(run.wall_time_s),
    }


def _scenario_tasks(
    scenarios: Sequence[Scenario], seds, quatds, signals: bool = True
) -> tuple[list[Task], tuple]:
    seds_file = ModelFile.of(seds)
    quat_file = ModelFile.of(quatds)
    tasks = []
    for s in scenarios:
        key = plain({
            "study": "scenario",
            "model": _digest(seds_file),
            # The orientation model changes only the runs that track orientation.
            "quatds": _digest(quat_file) if s.config.orientation else None,
            "scenario": s,
        })
        tasks.append(Task(key, (s, signals)))
    return tasks, (seds_file, quat_file)


def _save_signals(folder: Path, result: dict) -> dict:
    """Write a run's signals to ``folder`` (.npz, no pickle) and return the record to keep."""
    folder.mkdir(parents=True, exist_ok=True)
    arrays = {"t": np.asarray(result["t"]), "wall_time_s": np.array(result["wall_time_s"])}
    arrays |= {f"signal:{k}": np.asarray(v) for k, v in result["signals"].items()}
    arrays["target_times"] = np.array([t for t, _ in result["target_history"]])
    arrays["target_values"] = np.array([v for _, v in result["target_history"]])
    fd, tmp = tempfile.mkstemp(prefix=f"{result['name']}.", suffix=".tmp", dir=folder)
    digest = array_digest(*(arrays[k] for k in sorted(arrays) if k != "wall_time_s"))[:12]
    path = folder / f"{result['name']}-{digest}.npz"
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    keep = {k: v for k, v in result.items() if k not in _RUN_FIELDS}
    return {**keep, "signals_file": str(path)}


def _load_signals(path: str | os.PathLike) -> ReachingRun:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(
            f"the signals of a finished run are missing ({path}); remove its line from the "
            "results file to run it again"
        )
    with np.load(path, allow_pickle=False) as npz:
        signals = {k.split(":", 1)[1]: npz[k] for k in npz.files if k.startswith("signal:")}
        history = list(zip(npz["target_times"].tolist(), list(npz["target_values"]),
                           strict=True))
        return ReachingRun(t=npz["t"], signals=signals, target_history=history,
                           wall_time_s=float(npz["wall_time_s"]))


def _default_signals_dir(out: str | os.PathLike) -> Path:
    out = Path(out)
    return out.with_name(f"{out.stem}_signals")


def run_scenarios(
    scenarios: Sequence[Scenario | str],
    seds,
    quatds=None,
    *,
    n_jobs: int = 1,
    scheduler=None,
    out: str | os.PathLike | None = None,
    signals_dir: str | os.PathLike | None = None,
    progress: Progress = None,
) -> dict[str, ScenarioResult]:
    """Run several scenarios, each as one task; returns their results by name, in order.

    Parameters
    ----------
    scenarios : sequence of Scenario or str
        The scenarios (or their names); a name given twice runs once.
    seds, quatds : SEDS, QuatDS
        The motion generators (QuatDS only for scenarios that track orientation).
    n_jobs, scheduler
        Where the runs go (see :func:`seds_drake.studies.parallel.execute`).
    out : path, optional
        Results file (JSON lines): one record per scenario with its
        measures and the path of its signals file; resumed.
    signals_dir : path, optional
        Folder of the runs' logged signals (.npz), read back for plots when
        a run is resumed; default: ``<out stem>_signals`` beside ``out``.
        Without ``out`` and ``signals_dir`` the signals stay in memory.
    progress : bool or callable(done, total)

    Returns
    -------
    dict of name -> ScenarioResult (its ``run`` rebuilt from the signals).
    """
    chosen = [get_scenario(s) if isinstance(s, str) else s for s in scenarios]
    chosen = list({s.name: s for s in chosen}.values())
    tasks, shared = _scenario_tasks(chosen, seds, quatds)
    if signals_dir is None and out is not None:
        signals_dir = _default_signals_dir(out)
    in_memory: dict[str, ReachingRun] = {}

    def keep(result: dict) -> dict:
        if signals_dir is not None:
            return _save_signals(Path(signals_dir), result)
        in_memory[result["name"]] = ReachingRun(
            t=np.asarray(result["t"]), signals=result["signals"],
            target_history=result["target_history"], wall_time_s=result["wall_time_s"])
        return {k: v for k, v in result.items() if k not in _RUN_FIELDS}

    records = run_tasks(scenario_run, tasks, shared=shared, out=out, n_jobs=n_jobs,
                        scheduler=scheduler, progress=progress, desc="scenarios", store=keep)
    results = {}
    for s, rec in zip(chosen, records, strict=True):
        run = in_memory[s.name] if s.name in in_memory else _load_signals(rec["signals_file"])
        results[s.name] = ScenarioResult(
            scenario=s, run=run, target_world=np.asarray(rec["target_world"]),
            start_world=np.asarray(rec["start_world"]), metrics=rec["metrics"])
    return results


# ------------------------------------------------------------------ steady state

#: Unmodelled link friction of the steady-state study, as a multiple of the
#: per-joint defaults in :mod:`seds_drake.core.constants` (off everywhere else).
STEADY_STATE_FRICTION = 1.0


def steady_state_study(
    seds,
    scales=(1.0, 2.0, 3.0, 4.0, 5.0),
    reference_orders=(1, 3),
    friction: float = STEADY_STATE_FRICTION,
    duration: float = 6.0,
    start_offset=DEFAULT_START_OFFSET,
    progress: Progress = None,
    *,
    config: ReachingConfig | None = None,
    n_jobs: int = 1,
    scheduler=None,
    out: str | os.PathLike | None = None,
) -> list[dict]:
    """Final distance to the target against the scale factor (thesis Table 5.1).

    With unmodelled joint friction (``friction`` times the per-joint viscous
    and Coulomb defaults of :mod:`seds_drake.core.constants`) the velocity-level
    references stop pulling once ``scale * f(xi)`` is too small to overcome
    it, so the remaining error should shrink roughly like 1/scale (5.3.7).
    Set ``friction=0`` to see the frictionless case.

    Every (scale, reference order) pair is one run, with ``config``
    (default ``ReachingConfig()``) whose ``scale``, ``reference_orders`` and
    ``link_friction`` are replaced and every other field kept; ``progress``,
    ``n_jobs``, ``scheduler`` and ``out`` (results file, resumed) are as in
    :func:`random_start_study`.

    Returns
    -------
    list of dict, one row per run (scales outer, orders inner): ``scale``,
    ``reference`` (e.g. "vel, acc, jerk"), ``steady_state_error_m``, ``finite``.
    """
    base = config or ReachingConfig()
    scenarios = []
    for scale in scales:
        for orders in reference_orders:
            run_config = base.replace(
                scale=float(scale),
                reference_orders=int(orders),
                link_friction=float(friction),
            )
            scenarios.append(Scenario(
                f"steady_state_s{scale:g}_o{orders}",
                "steady-state error study",
                run_config,
                duration=duration,
                start_offset=tuple(start_offset),
            ))
    tasks, shared = _scenario_tasks(scenarios, seds, None, signals=False)
    records = run_tasks(scenario_run, tasks, shared=shared, out=out, n_jobs=n_jobs,
                        scheduler=scheduler, progress=progress, desc="steady state")
    return [
        {
            "scale": float(s.config.scale),
            "reference": ", ".join(("vel", "acc", "jerk", "snap")[: s.config.reference_orders]),
            "steady_state_error_m": rec["metrics"]["final_error_m"],
            "finite": rec["metrics"]["finite"],
        }
        for s, rec in zip(scenarios, records, strict=True)
    ]


def format_steady_state(rows: list[dict]) -> str:
    """Rows of :func:`steady_state_study` as a table like the thesis's Table 5.1."""
    lines = [f"{'Scaling':>8}  {'Reference Signal':<18}{'Steady State Error in cm':>26}"]
    for r in rows:
        lines.append(
            f"{r['scale']:>8g}  {r['reference']:<18}{100 * r['steady_state_error_m']:>26.2f}"
        )
    return "\n".join(lines)


# ------------------------------------------------------------------ overshoot (fidelity)

#: The thesis's fast runs the overshoot study compares (5.3.2, 5.3.3).
OVERSHOOT_SCENARIOS = ("fast_velocity_only", "fast_all")

#: The ideal arm of the overshoot study: no effect that the controller's model lacks.
OVERSHOOT_BASE = {"actuator_limits": False}

#: Unmodelled or simplified effects (ReachingConfig fields over :data:`OVERSHOOT_BASE`),
#: each alone and in combination, that might bring the simulated arm towards the
#: thesis's real one (10 cm overshoot with the velocity reference only at scale 5).
OVERSHOOT_CASES: dict[str, dict] = {
    "ideal": {},
    "torque limits (URDF)": {"actuator_limits": True},
    # The fast runs need at most ~6 N m of the URDF's 100-300 N m: only far weaker
    # motors saturate.
    "torque limits x0.02": {"actuator_limits": True, "torque_limit_scale": 0.02},
    "torque limits x0.01": {"actuator_limits": True, "torque_limit_scale": 0.01},
    "diagonal damping": {"link_damping": "diagonal"},
    "1-tick delay": {"actuation_delay_ticks": 1},
    "2-tick delay": {"actuation_delay_ticks": 2},
    "link friction x1": {"link_friction": 1.0},
    "link friction x5": {"link_friction": 5.0},
    "springs x0.5": {"spring_stiffness_scale": 0.5},
    "springs x0.25": {"spring_stiffness_scale": 0.25},
    "springs x0.1": {"spring_stiffness_scale": 0.1},
    "springs x0.25, 1-tick delay": {"spring_stiffness_scale": 0.25, "actuation_delay_ticks": 1},
    "springs x0.25, diagonal damping": {"spring_stiffness_scale": 0.25,
                                        "link_damping": "diagonal"},
    "springs x0.25, friction x1": {"spring_stiffness_scale": 0.25, "link_friction": 1.0},
    "springs x0.25, torque limits x0.02": {"spring_stiffness_scale": 0.25,
                                           "actuator_limits": True, "torque_limit_scale": 0.02},
    "all: URDF limits, diagonal, 1 tick, friction x1, springs x0.5": {
        "actuator_limits": True,
        "link_damping": "diagonal",
        "actuation_delay_ticks": 1,
        "link_friction": 1.0,
        "spring_stiffness_scale": 0.5,
    },
    "all, stronger: limits x0.02, diagonal, 2 ticks, friction x5, springs x0.25": {
        "actuator_limits": True,
        "torque_limit_scale": 0.02,
        "link_damping": "diagonal",
        "actuation_delay_ticks": 2,
        "link_friction": 5.0,
        "spring_stiffness_scale": 0.25,
    },
}


def overshoot_run(seds: ModelFile, case: str, scenario: Scenario) -> dict:
    """One task of :func:`overshoot_study`: the scenario's measures, or why it stopped."""
    try:
        result = run_scenario(scenario, _load(seds))
    except ReachingDiverged as err:
        return {"case": case, "run": scenario.name.split("__")[-1], "diverged": str(err),
                "metrics": None}
    return {"case": case, "run": scenario.name.split("__")[-1], "diverged": None,
            "metrics": result.metrics}


def overshoot_study(
    seds,
    cases: Sequence[str] | None = None,
    duration: float | None = None,
    progress: Progress = None,
    *,
    n_jobs: int = 1,
    scheduler=None,
    out: str | os.PathLike | None = None,
) -> list[dict]:
    """Overshoot and peak speed of the fast runs under each unmodelled effect (thesis 5.3.2-3).

    Every case of :data:`OVERSHOOT_CASES` (or the named ``cases``) runs each
    scenario of :data:`OVERSHOOT_SCENARIOS` with its configuration over
    :data:`OVERSHOOT_BASE`; ``duration`` (s) replaces the scenarios' own.

    Returns
    -------
    list of dict, one row per (case, run), cases outer: ``case``, ``run``,
    ``config`` (the changed fields), ``diverged`` (reason or None),
    ``overshoot_m`` (x, y, z in the robot frame), ``max_overshoot_m``,
    ``peak_tcp_speed_m_s``, ``final_error_m``, ``saturated_ticks`` and
    ``velocity_limit_exceeded`` (None where the run diverged).
    """
    names = list(OVERSHOOT_CASES) if cases is None else list(dict.fromkeys(cases))
    unknown = [c for c in names if c not in OVERSHOOT_CASES]
    if unknown:
        raise ValueError(
            f"unknown overshoot case(s) {unknown}; choose from {list(OVERSHOOT_CASES)}"
        )
    scenarios, labels = [], []
    for case in names:
        changes = {**OVERSHOOT_BASE, **OVERSHOOT_CASES[case]}
        for base_name in OVERSHOOT_SCENARIOS:
            base = get_scenario(base_name)
            base.name = f"{case}__{base_name}"
            base.config = base.config.replace(**changes)
            if duration is not None:
                base.duration = float(duration)
            scenarios.append(base)
            labels.append(case)
    seds_file = ModelFile.of(seds)
    tasks = [
        Task(plain({"study": "overshoot", "model": _digest(seds_file), "scenario": s}), (case, s))
        for case, s in zip(labels, scenarios, strict=True)
    ]
    records = run_tasks(overshoot_run, tasks, shared=(seds_file,), out=out, n_jobs=n_jobs,
                        scheduler=scheduler, progress=progress, desc="overshoot")
    rows = []
    for rec in records:
        m = rec["metrics"]
        row = {"case": rec["case"], "run": rec["run"],
               "config": {**OVERSHOOT_BASE, **OVERSHOOT_CASES[rec["case"]]},
               "diverged": rec["diverged"]}
        if m is None:
            row |= dict.fromkeys(("overshoot_m", "max_overshoot_m", "peak_tcp_speed_m_s",
                                  "final_error_m", "saturated_ticks",
                                  "velocity_limit_exceeded"))
        else:
            row |= {
                "overshoot_m": m["overshoot_m"],
                "max_overshoot_m": float(max(m["overshoot_m"])),
                "peak_tcp_speed_m_s": m["peak_tcp_speed_m_s"],
                "final_error_m": m["final_error_m"],
                "saturated_ticks": m["saturated_ticks"],
                "velocity_limit_exceeded": m["velocity_limit_exceeded"],
            }
        rows.append(row)
    return rows


def format_overshoot(rows: list[dict]) -> str:
    """Rows of :func:`overshoot_study` as a table: overshoot per axis and peak speed per run."""
    w = max([len("case")] + [len(r["case"]) for r in rows]) + 2
    head = (f"{'case':<{w}}{'run':<20}{'overshoot x / y / z [mm]':>28}{'peak speed':>12}"
            f"{'final':>10}{'sat. ticks':>11}")
    lines = [head, "-" * len(head)]
    for r in rows:
        if r["diverged"] is not None:
            lines.append(f"{r['case']:<{w}}{r['run']:<20}  diverged: {r['diverged']}")
            continue
        shoot = " / ".join(f"{1000 * v:.2f}" for v in r["overshoot_m"])
        flag = " (velocity limit exceeded)" if r["velocity_limit_exceeded"] else ""
        lines.append(
            f"{r['case']:<{w}}{r['run']:<20}{shoot:>28}{r['peak_tcp_speed_m_s']:>8.2f} m/s"
            f"{1000 * r['final_error_m']:>7.2f} mm{r['saturated_ticks']:>11d}{flag}"
        )
    return "\n".join(lines)
