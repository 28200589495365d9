"""Overshoot and peak speed of the thesis's fast runs under each unmodelled effect
(thesis 5.3.2-5.3.3): which simplification of the simulated arm might explain the real
arm's overshoot."""

from __future__ import annotations

import os
from collections.abc import Sequence

from seds_drake.diagrams.reaching import ReachingDiverged
from seds_drake.diagrams.scenarios import Scenario, get_scenario, run_scenario
from seds_drake.diagrams.studies.model_file import ModelFile, load_model, model_digest

from seds_drake.studies.parallel import Progress, Task, run_tasks
from seds_drake.studies.run_log import plain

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
    # The fast runs need a small fraction of the URDF's torque limits: only far weaker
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
        result = run_scenario(scenario, load_model(seds))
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
        Task(plain({"study": "overshoot", "model": model_digest(seds_file), "scenario": s}),
             (case, s))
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
