"""Pictures and files of closed-loop runs: TCP motion, speed, joint errors, replay, metrics."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from seds_drake.diagrams.scenarios import ScenarioResult

from seds_drake.core.jsonio import write_json
from seds_drake.reporting.plotting import log_axis_floor, new_figure, run_styles, save_figure


def _figure(rows: int, cols: int, size: tuple[float, float], **subplots):
    return new_figure(rows, cols, figsize=size, **subplots)


def plot_tcp_comparison(results: dict[str, ScenarioResult], path: Path, title: str = "") -> Path:
    """TCP position relative to the (final) target along x, y, z and TCP speed over time.

    One line per run, like the thesis's Fig. 5.6 / 5.8; the thesis's peak
    speeds are in the legend when the scenario knows them.  Each run has its
    own colour and line style (:func:`~seds_drake.reporting.plotting.run_styles`),
    later runs drawn above earlier ones, so runs that nearly coincide (``fast_all``
    and ``fast_snap``) stay visible.
    """
    fig, axes = _figure(2, 2, (11, 7))
    styles = run_styles(list(results))
    for label, res in results.items():
        run = res.run
        rel = run["tcp_position"] - run.final_target
        for i, ax in enumerate(axes.flat[:3]):
            ax.plot(run.t, rel[:, i] * 100, label=label, **styles[label])
        speed = np.linalg.norm(run["tcp_velocity"], axis=1)
        thesis = res.scenario.thesis.get("peak_tcp_speed_m_s")
        extra = f" (thesis peak {thesis} m/s)" if thesis else ""
        axes.flat[3].plot(run.t, speed, label=f"{label}{extra}", **styles[label])
    for i, ax in enumerate(axes.flat[:3]):
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_ylabel(f"TCP {'xyz'[i]} - target {'xyz'[i]} [cm]")
        ax.set_xlabel("t [s]")
        ax.grid(True, lw=0.3)
    axes.flat[3].set_ylabel("TCP speed [m/s]")
    axes.flat[3].set_xlabel("t [s]")
    axes.flat[3].grid(True, lw=0.3)
    axes.flat[3].legend(fontsize=8)
    axes.flat[0].legend(fontsize=8)
    fig.suptitle(title or "TCP position relative to the target, and TCP speed")
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


def plot_joint_errors(results: dict[str, ScenarioResult], path: Path, title: str = "") -> Path:
    """Norm of the joint velocity, acceleration and jerk tracking errors over time (Fig. 5.9).

    The error is the measured (model-based for q'', q''') joint signal minus
    the full reference the mapper computed, whether or not that order
    reached the controller.  The log axes start a little below the 1st
    percentile of the drawn errors
    (:func:`~seds_drake.reporting.plotting.log_axis_floor`): the errors start
    at about zero (reference and arm start together), and those first
    samples would otherwise stretch an axis down to 1e-13.
    """
    fig, axes = _figure(3, 1, (9, 8), sharex=True)
    styles = run_styles(list(results))
    drawn: dict[str, list[np.ndarray]] = {}
    for label, res in results.items():
        run = res.run
        n = run["link_state"].shape[1] // 2
        measured = {
            "velocity": run["link_state"][:, n:],
            "acceleration": run["link_acceleration"],
            "jerk": run["link_jerk"],
        }
        for ax, (order, actual) in zip(axes[:, 0], measured.items(), strict=True):
            ref = run.signals.get(f"joint_{order}_reference")
            if ref is None:
                continue
            error = np.linalg.norm(actual - ref, axis=1)
            drawn.setdefault(order, []).append(error)
            ax.plot(run.t, error, label=label, **styles[label])
    units = {"velocity": "rad/s", "acceleration": "rad/s²", "jerk": "rad/s³"}
    for ax, (order, unit) in zip(axes[:, 0], units.items(), strict=True):
        ax.set_ylabel(f"|joint {order} error| [{unit}]")
        ax.set_yscale("log")
        ax.grid(True, which="major", lw=0.3)
        if order in drawn:
            floor = log_axis_floor(np.concatenate(drawn[order]))
            if floor is not None:
                ax.set_ylim(bottom=floor)
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(title or "Joint tracking errors: |measured - reference| over the joints")
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


def write_metrics(path: Path, metrics: dict) -> Path:
    """Write ``metrics`` as JSON, keys sorted (:func:`seds_drake.core.jsonio.write_json`:
    valid JSON with non-finite floats as strings, arrays as lists, written atomically),
    indented for three levels (a study's records: one field per line, each value on one)."""
    return write_json(path, metrics, sort_keys=True, flat_below=3)


def comparison_table(results: dict[str, ScenarioResult]) -> str:
    """A plain-text table of the main measures, one row per run, with the thesis's values."""
    header = (
        f"{'run':<22}{'peak speed':>11}{'thesis [m/s]':>14}{'overshoot x/y/z [cm]':>24}"
        f"{'final err':>11}{'conv. time':>11}{'q_dot rms [rad/s]':>19}"
        f"{'q_ddot rms [rad/s^2]':>22}"
    )
    lines = [header, "-" * len(header)]
    for label, res in results.items():
        m = res.metrics
        over = m.get("overshoot_m")
        over_s = "/".join(f"{100 * v:.1f}" for v in over) if over else "-"
        thesis = res.scenario.thesis.get("peak_tcp_speed_m_s", "-")
        lines.append(
            f"{label:<22}{m['peak_tcp_speed_m_s']:>9.2f} m/s{thesis!s:>12}{over_s:>24}"
            f"{100 * m['final_error_m']:>8.2f} cm{m['convergence_time_s']:>9.2f} s"
            f"{m.get('joint_velocity_rms_error_rad_s', float('nan')):>19.3f}"
            f"{m.get('joint_acceleration_rms_error_rad_s2', float('nan')):>22.3f}"
        )
    return "\n".join(lines)
