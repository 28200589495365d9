"""Batches of scenarios: each scenario one task, its measures in the results file, its logged
signals in a ``.npz`` beside it (read back when a batch is resumed).

:func:`scenario_run` and :func:`scenario_tasks` are shared with the steady-state
study, whose runs are scenarios too.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from seds_drake.diagrams.reaching import ReachingRun
from seds_drake.diagrams.scenarios import Scenario, ScenarioResult, get_scenario, run_scenario
from seds_drake.diagrams.studies.model_file import ModelFile, load_model, model_digest

from seds_drake.core.files import atomic_output
from seds_drake.studies.parallel import Progress, Task, run_tasks
from seds_drake.studies.run_log import array_digest, plain

#: Fields of a scenario run's result that are its logged run, not its record.
_RUN_FIELDS = ("t", "signals", "target_history", "wall_time_s")


def scenario_run(
    seds: ModelFile, quatds: ModelFile | None, scenario: Scenario, signals: bool = True
) -> dict:
    """One task: run ``scenario``; returns its measures and (with ``signals``) its logged run."""
    result = run_scenario(scenario, load_model(seds), load_model(quatds))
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


def scenario_tasks(
    scenarios: Sequence[Scenario], seds, quatds, signals: bool = True
) -> tuple[list[Task], tuple]:
    """The tasks of ``scenarios`` (keyed by the models' digests and the scenario) and the
    models they share (:class:`ModelFile` of ``seds`` and ``quatds``)."""
    seds_file = ModelFile.of(seds)
    quat_file = ModelFile.of(quatds)
    tasks = []
    for s in scenarios:
        key = plain({
            "study": "scenario",
            "model": model_digest(seds_file),
            # The orientation model changes only the runs that track orientation.
            "quatds": model_digest(quat_file) if s.config.orientation else None,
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
    digest = array_digest(*(arrays[k] for k in sorted(arrays) if k != "wall_time_s"))[:12]
    path = folder / f"{result['name']}-{digest}.npz"
    with atomic_output(path) as fh:
        np.savez(fh, **arrays)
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
    tasks, shared = scenario_tasks(chosen, seds, quatds)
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
