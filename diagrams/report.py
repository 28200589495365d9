"""Pictures and files of closed-loop runs: TCP motion, speed, joint errors, replay, metrics."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from seds_drake.diagrams.scenarios import ScenarioResult

from seds_drake.core.jsonio import write_json
from seds_drake.reporting.plotting import new_figure, save_figure


def _figure(rows: int, cols: int, size: tuple[float, float]):
    return new_figure(rows, cols, figsize=size)


def plot_tcp_comparison(results: dict[str, ScenarioResult], path: Path, title: str = "") -> Path:
    """TCP position relative to the (final) target along x, y, z and TCP speed over time.

    One line per run, like the thesis's Fig. 5.6 / 5.8; the thesis's peak
    speeds are in the legend when the scenario knows them.
    """
    fig, axes = _figure(2, 2, (11, 7))
    for label, res in results.items():
        run = res.run
        rel = run["tcp_position"] - run.final_target
        for i, ax in enumerate(axes.flat[:3]):
            ax.plot(run.t, rel[:, i] * 100, label=label)
        speed = np.linalg.norm(run["tcp_velocity"], axis=1)
        thesis = res.scenario.thesis.get("peak_tcp_speed_m_s")
        extra = f" (thesis peak {thesis} m/s)" if thesis else ""
        axes.flat[3].plot(run.t, speed, label=f"{label}{extra}")
    for i, ax in enumerate(axes.flat[:3]):
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_ylabel(f"{'xyz'[i]} - target [cm]")
        ax.set_xlabel("t [s]")
    axes.flat[3].set_ylabel("TCP speed [m/s]")
    axes.flat[3].set_xlabel("t [s]")
    axes.flat[3].legend(fontsize=8)
    axes.flat[0].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


def plot_joint_errors(results: dict[str, ScenarioResult], path: Path) -> Path:
    """Norm of the joint velocity, acceleration and jerk tracking errors over time (Fig. 5.9).

    The error is the measured (model-based for q'', q''') joint signal minus
    the full reference the mapper computed, whether or not that order
    reached the controller.
    """
    fig, axes = _figure(3, 1, (9, 8))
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
            ax.plot(run.t, np.linalg.norm(actual - ref, axis=1), label=label)
    units = {"velocity": "rad/s", "acceleration": "rad/s²", "jerk": "rad/s³"}
    for ax, (order, unit) in zip(axes[:, 0], units.items(), strict=True):
        ax.set_ylabel(f"|{order} error| [{unit}]")
        ax.set_yscale("log")
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


def write_metrics(path: Path, metrics: dict) -> Path:
    """Write ``metrics`` as JSON, keys sorted (:func:`seds_drake.core.jsonio.write_json`:
    valid JSON with non-finite floats as strings, arrays as lists, written atomically)."""
    return write_json(path, metrics, sort_keys=True)


def comparison_table(results: dict[str, ScenarioResult]) -> str:
    """A plain-text table of the main measures, one row per run, with the thesis's values."""
    header = (
        f"{'run':<22}{'peak speed':>11}{'thesis':>8}{'overshoot x/y/z [cm]':>24}"
        f"{'final err':>11}{'conv. time':>11}{'q_dot rms':>10}{'q_ddot rms':>11}"
    )
    lines = [header, "-" * len(header)]
    for label, res in results.items():
        m = res.metrics
        over = m.get("overshoot_m")
        over_s = "/".join(f"{100 * v:.1f}" for v in over) if over else "-"
        thesis = res.scenario.thesis.get("peak_tcp_speed_m_s", "-")
        lines.append(
            f"{label:<22}{m['peak_tcp_speed_m_s']:>9.2f} m/s{thesis!s:>6}{over_s:>24}"
            f"{100 * m['final_error_m']:>8.2f} cm{m['convergence_time_s']:>9.2f} s"
            f"{m.get('joint_velocity_rms_error', float('nan')):>10.3f}"
            f"{m.get('joint_acceleration_rms_error', float('nan')):>11.3f}"
        )
    return "\n".join(lines)
