"""Studies over many closed-loop runs: reaching from random starts, steady-state error vs scale.

Each study builds its runs from :mod:`seds_drake.diagrams.scenarios` (one
:class:`~seds_drake.diagrams.scenarios.Scenario` per run, or the reaching
diagram directly) and returns plain numbers for reports.  Run them with
``seds-drake random-starts`` and ``seds-drake steady-state``.
"""

from __future__ import annotations

import numpy as np
from seds_drake.diagrams.reaching import (
    ReachingConfig,
    ReachingDiverged,
    build_reaching_diagram,
    simulate_reaching,
)
from seds_drake.diagrams.scenarios import (
    CONVERGENCE_TOLERANCE_M,
    DEFAULT_START_OFFSET,
    Scenario,
    run_scenario,
)
from seds_drake.diagrams.workspace import robot_frame_origin, solve_configuration

from seds_drake import reaching_metrics as rm
from seds_drake.data.synthetic import TARGET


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
