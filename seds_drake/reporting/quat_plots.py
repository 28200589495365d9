"""Plots of orientation trajectories: quaternion components of reproductions vs demonstrations.

Like the thesis's Fig. 4.8: one panel per component ``w, x, y, z`` over
time, the model's reproductions as coloured solid lines and the
demonstrations as black dashed lines.

The user guide's figure (docs/guide.md, QuatDS) is written by ``seds-drake plot-quatds``
(:mod:`seds_drake.commands.plot_quatds`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from seds_drake.core import quaternion as Q

_COMPONENTS = ("w", "x", "y", "z")


def plot_quaternion_reproduction(
    demonstrations: Sequence[np.ndarray],
    reproductions: Sequence[np.ndarray],
    dt: float,
    *,
    title: str | None = None,
    fig=None,
    labels: Sequence[str] | None = None,
):
    """Quaternion components of reproductions (solid) and demonstrations (black dashed), Fig. 4.8.

    Parameters
    ----------
    demonstrations : sequence of arrays of shape (T_i, 4)
        Demonstrated orientations (w, x, y, z).
    reproductions : sequence of arrays of shape (S_i, 4)
        Model rollouts, one per demonstration (same order); each is flipped
        to the sign of its demonstration's first sample so both curves of a
        pair are on the same sheet of the double cover.
    dt : float
        Sample period of both, in seconds (the time axis).
    title : str, optional
        The figure's title; default "QuatDS reproductions vs demonstrations".
    fig : matplotlib Figure, optional
        Drawn into (cleared) if given.
    labels : sequence of str, optional
        Names of the pairs for the legend (default ``demonstration 0, 1, ...``);
        each reproduction is listed with its own colour.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    if len(demonstrations) != len(reproductions) or len(demonstrations) == 0:
        raise ValueError(
            f"need as many reproductions as demonstrations (>= 1), got "
            f"{len(reproductions)} and {len(demonstrations)}"
        )
    names = [f"demonstration {i}" for i in range(len(demonstrations))]
    if labels is not None:
        names = [str(name) for name in labels]
        if len(names) != len(demonstrations):
            raise ValueError(
                f"labels: need one per demonstration ({len(demonstrations)}), got {len(names)}"
            )
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be positive, got {dt!r}")
    demos = [Q.validate_unit(d, f"demonstration {i}") for i, d in enumerate(demonstrations)]
    reps = [Q.validate_unit(r, f"reproduction {i}") for i, r in enumerate(reproductions)]
    for i, (d, r) in enumerate(zip(demos, reps, strict=True)):
        if d.ndim != 2 or r.ndim != 2:
            raise ValueError(f"pair {i}: trajectories must have shape (T, 4)")
    if fig is None:
        fig = plt.figure(figsize=(8, 7))
    else:
        fig.clear()
    axes = fig.subplots(4, 1, sharex=True)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (d, r) in enumerate(zip(demos, reps, strict=True)):
        r = Q.make_continuous(r)
        if np.dot(r[0], d[0]) < 0:
            r = -r
        color = colors[i % len(colors)]
        for c, ax in enumerate(axes):
            ax.plot(
                np.arange(len(r)) * dt,
                r[:, c],
                color=color,
                lw=1.6,
                label=f"reproduction from {names[i]}" if c == 0 else None,
            )
            ax.plot(
                np.arange(len(d)) * dt,
                d[:, c],
                "k--",
                lw=1.0,
                label="demonstrations" if (i == 0 and c == 0) else None,
            )
    for c, ax in enumerate(axes):
        ax.set_ylabel(f"$q_{_COMPONENTS[c]}$ (unitless)")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    handles, names_shown = axes[0].get_legend_handles_labels()
    last = [k for k, name in enumerate(names_shown) if name == "demonstrations"]
    order = [k for k in range(len(names_shown)) if k not in last] + last
    axes[0].legend([handles[k] for k in order], [names_shown[k] for k in order],
                   loc="best", fontsize=8)
    fig.suptitle(title or "QuatDS reproductions vs demonstrations")
    fig.tight_layout()
    return fig
