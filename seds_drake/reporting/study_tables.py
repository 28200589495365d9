"""Plain-text tables of the closed-loop studies (steady state, overshoot) for the terminal."""

from __future__ import annotations


def format_steady_state(rows: list[dict]) -> str:
    """Rows of :func:`steady_state_study` as a table like the thesis's Table 5.1."""
    lines = [f"{'Scaling':>8}  {'Reference Signal':<18}{'Steady State Error in cm':>26}"]
    for r in rows:
        lines.append(
            f"{r['scale']:>8g}  {r['reference']:<18}{100 * r['steady_state_error_m']:>26.2f}"
        )
    return "\n".join(lines)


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
