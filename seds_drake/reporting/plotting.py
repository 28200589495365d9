"""Plots of demonstration data: positions with velocity arrows (like thesis Fig. 5.2/5.3).

Views of 3-D data in the robot frame (x forward, y left, z up):

- ``"top"``: looking down, the robot's right (-y) on the right of the picture
  and forward (+x) up, as in Fig. 5.2;
- ``"side"``: looking from the robot's right, forward (+x) to the right and up
  (+z) up, as in Fig. 5.3;
- ``"3d"``: a 3-D axes.

2-D data (e.g. LASA) is drawn in its own x-y plane whatever ``view`` says.
Only matplotlib is used; call with ``MPLBACKEND=Agg`` on headless machines.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from seds_drake.core.files import write_with
from seds_drake.data.demonstration import Dataset, Demonstration

VIEWS = ("3d", "top", "side")

# (horizontal column, vertical column, invert horizontal axis, labels)
_PLANES = {
    "top": (1, 0, True, ("y (left) [{u}]", "x (forward) [{u}]")),
    "side": (0, 2, False, ("x (forward) [{u}]", "z (up) [{u}]")),
}


def _tracks(data) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Positions and velocities per demo from a Dataset or Demonstration(s)."""
    if isinstance(data, Dataset):
        pairs = data.demos()
        return [p[0] for p in pairs], [p[1] for p in pairs]
    if isinstance(data, Demonstration):
        data = [data]
    data = list(data) if isinstance(data, Sequence) else None
    if not data or not all(isinstance(d, Demonstration) for d in data):
        raise ValueError("plot_demonstrations needs a Dataset or a non-empty list of Demonstration")
    return [d.x for d in data], [d.x_dot for d in data]


def plot_demonstrations(
    demos_or_dataset,
    ax=None,
    arrows: bool = True,
    view: str = "3d",
    *,
    n_arrows: int = 12,
    unit: str = "m",
    title: str | None = None,
):
    """Draw demonstrations with velocity arrows.

    Parameters
    ----------
    demos_or_dataset : Dataset, Demonstration or list of Demonstration
        Positions (T, d) and velocities (T, d), d = 2 or 3.
    ax : matplotlib Axes or None
        Axes to draw in (a 3-D axes for ``view="3d"``); None creates a figure.
    arrows : bool
        Draw velocity arrows, scaled to a common length scale (like Fig. 5.2/5.3).
    view : {"3d", "top", "side"}
        See the module docstring; ignored for 2-D data.
    n_arrows : int
        Arrows per demo, evenly spaced in time.
    unit : str
        Length unit for the axis labels (m for robot data, mm for LASA).
    title : str or None
        The axes' title; None: what is drawn (e.g. "Demonstrations (7, coloured in order)").

    Returns
    -------
    (figure, axes)
    """
    import matplotlib.pyplot as plt

    if view not in VIEWS:
        raise ValueError(f"unknown view {view!r}; use one of {VIEWS}")
    if not isinstance(n_arrows, (int, np.integer)) or n_arrows < 1:
        raise ValueError(f"n_arrows must be a positive integer, got {n_arrows!r}")
    xs, vs = _tracks(demos_or_dataset)
    dim = xs[0].shape[1]
    if dim not in (2, 3) or any(x.shape[1] != dim for x in xs):
        raise ValueError(f"demonstrations must all be 2-D or all 3-D; got dimension {dim}")
    if dim == 2:
        view = "plane"
    if ax is None:
        fig = plt.figure(figsize=(6.0, 5.0))
        ax = fig.add_subplot(projection="3d") if view == "3d" else fig.add_subplot()
    fig = ax.figure

    span = max(float(np.ptp(np.vstack(xs), axis=0).max()), 1e-12)
    v_max = max(float(np.linalg.norm(np.vstack(vs), axis=1).max()), 1e-12)
    scale = 0.08 * span / v_max  # the fastest arrow is 8% of the picture
    colours = plt.cm.viridis(np.linspace(0.0, 0.9, len(xs)))
    # One legend entry per kind of mark (the demonstrations differ only by colour, in order).
    what = f"demonstrations ({len(xs)}, coloured in order)" if len(xs) > 1 else "demonstration"
    for k, (x, v, colour) in enumerate(zip(xs, vs, colours, strict=True)):
        first = k == 0
        idx = np.linspace(0, len(x) - 1, n_arrows + 2).astype(int)[1:-1]
        if view == "3d":
            ax.plot(x[:, 0], x[:, 1], x[:, 2], color=colour, lw=1.2, label=what if first else None)
            ax.scatter(*x[0], color=colour, s=12, label="starts" if first else None)
            if arrows:
                p, d = x[idx], v[idx] * scale
                ax.quiver(p[:, 0], p[:, 1], p[:, 2], d[:, 0], d[:, 1], d[:, 2], color=colour,
                          linewidth=0.8, label="velocity (arrows)" if first else None)
        else:
            h, w, _, _ = _PLANES.get(view, (0, 1, False, None))
            ax.plot(x[:, h], x[:, w], color=colour, lw=1.2, label=what if first else None)
            ax.plot(x[0, h], x[0, w], "o", color=colour, ms=3, label="starts" if first else None)
            if arrows:
                ax.quiver(x[idx, h], x[idx, w], v[idx, h] * scale, v[idx, w] * scale,
                          color=colour, angles="xy", scale_units="xy", scale=1.0, width=0.004,
                          label="velocity (arrows)" if first else None)
    end = np.mean([x[-1] for x in xs], axis=0)
    if view == "3d":
        ax.scatter(*end, marker="*", s=120, color="crimson", label="attractor")
        ax.set_xlabel(f"x [{unit}]")
        ax.set_ylabel(f"y [{unit}]")
        ax.set_zlabel(f"z [{unit}]")
    else:
        h, w, invert, labels = _PLANES.get(view, (0, 1, False, (f"x [{unit}]", f"y [{unit}]")))
        ax.plot(end[h], end[w], "*", ms=14, color="crimson", label="attractor")
        ax.set_xlabel(labels[0].format(u=unit))
        ax.set_ylabel(labels[1].format(u=unit))
        if invert:
            ax.invert_xaxis()
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, lw=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title or f"{what[0].upper()}{what[1:]}"
                 + (", velocities as arrows" if arrows else ""))
    return fig, ax


def blank_figure(figsize: tuple[float, float] = (6.4, 4.8)):
    """An empty figure with its own Agg canvas, outside pyplot's state (see :func:`new_figure`)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig


def new_figure(rows: int = 1, cols: int = 1, figsize: tuple[float, float] = (6.4, 4.8),
               **subplots: Any):
    """A figure for a file, outside pyplot's state: ``(figure, axes array (rows, cols))``.

    The figure has its own Agg canvas, so drawing it neither needs nor changes
    Matplotlib's global backend (no ``matplotlib.use``), and it is not kept
    in pyplot's list of open figures.
    """
    fig = blank_figure(figsize)
    subplots.setdefault("squeeze", False)
    return fig, fig.subplots(rows, cols, **subplots)


def save_figure(fig, path: str | os.PathLike, dpi: int = 120, **savefig: Any) -> Path:
    """Save a figure atomically (creating folders), close it, and return the path.

    The format follows the suffix (``.png``, ``.svg``, ...; PNG without one).
    The picture is written to a temporary file and renamed
    (:func:`seds_drake.core.files.atomic_output`), so a failed write leaves
    the old file whole.  A pyplot figure is closed afterwards.
    """
    path = Path(path)
    fmt = path.suffix[1:].lower() or "png"
    savefig.setdefault("bbox_inches", "tight")
    write_with(path, lambda fh: fig.savefig(fh, format=fmt, dpi=dpi, **savefig))
    if getattr(fig.canvas, "manager", None) is not None:
        import matplotlib.pyplot as plt

        plt.close(fig)
    return path


#: Line styles of the runs of one comparison, in order (solid first, widest).
_RUN_LINESTYLES = ("-", "--", ":", "-.", (0, (5, 1, 1, 1, 1, 1)))


def run_styles(labels: Sequence[str]) -> dict[str, dict[str, Any]]:
    """Colour, line style, width and z-order per run of a comparison plot.

    Each run gets its own colour (Matplotlib's default cycle) and line
    style; later runs are drawn thinner and above earlier ones, so two runs
    that nearly coincide both stay visible (a dashed line over a solid one).

    Parameters
    ----------
    labels : sequence of str
        The runs, in drawing order.

    Returns
    -------
    dict
        label -> keyword arguments for ``Axes.plot``.
    """
    import matplotlib as mpl

    colours = mpl.rcParams["axes.prop_cycle"].by_key()["color"]
    styles = {}
    for k, label in enumerate(labels):
        styles[label] = {
            "color": colours[k % len(colours)],
            "linestyle": _RUN_LINESTYLES[k % len(_RUN_LINESTYLES)],
            "linewidth": max(2.4 - 0.5 * k, 1.0),
            "zorder": 2 + k,
        }
    return styles


def log_axis_floor(values, percentile: float = 1.0, margin: float = 0.5) -> float | None:
    """Lower limit for a log axis: ``margin`` times the ``percentile`` of the positive values.

    A few tiny values (an error that starts at zero) would otherwise stretch
    the axis over many decades and squash the rest of the data.  Returns
    None when no value is positive and finite.
    """
    values = np.asarray(values, dtype=float).ravel()
    positive = values[np.isfinite(values) & (values > 0)]
    if positive.size == 0:
        return None
    return margin * float(np.percentile(positive, percentile))
