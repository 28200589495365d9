"""Steady-state error against the scale factor (thesis Table 5.1), under unmodelled friction."""

from __future__ import annotations

import os

from seds_drake.diagrams.reaching import ReachingConfig
from seds_drake.diagrams.scenarios import DEFAULT_START_OFFSET, Scenario
from seds_drake.diagrams.studies.scenario_batch import scenario_run, scenario_tasks

from seds_drake.studies.parallel import Progress, run_tasks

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
    target=None,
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
    ``link_friction`` are replaced and every other field kept; ``target``
    (robot frame, m; default the scenarios' default, the synthetic set's) is
    the target and ``start_offset`` (m) the start relative to it; ``progress``,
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
                **({} if target is None else {"target": list(target)}),
            ))
    tasks, shared = scenario_tasks(scenarios, seds, None, signals=False)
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
