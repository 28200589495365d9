"""Pictures of the jerk studies (:mod:`seds_drake.studies.jerk_study`): |jerk| over slices
through the Gaussians, and the jerk maps with the jerk split by its cause.

The figures are drawn outside pyplot's state (:func:`~seds_drake.reporting.plotting.new_figure`)
and written atomically (:func:`~seds_drake.reporting.plotting.save_figure`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from seds_drake.reporting.plotting import new_figure, save_figure
from seds_drake.studies.jerk_study import JerkMap, jerk_slice, spike_ratios

#: What each map's colour is the log10 of, with its unit.
_UNITS = {"v": "|v| / (m/s)", "a": "|a| / (m/s^2)", "j": "|j| / (m/s^3)"}


def plot_jerk_slices(
    models: dict, path, half_width: float, n: int = 121, unit: str | None = None
) -> Path:
    """PNG of log10 |jerk| over a slice through each model's worst Gaussian mean.

    Parameters
    ----------
    models : dict label -> fitted SEDS
    path : output file
    half_width : float
        Half side of each slice (data units).
    n : int
        Grid points per side.
    unit : str, optional
        Length unit of the data, for the labels; default each model's
        ``units_``, else metres.

    Returns
    -------
    Path
        ``path``, written atomically.
    """
    fig, axs = new_figure(1, len(models), figsize=(5 * len(models), 4.4))
    for ax, (label, model) in zip(axs[0], models.items(), strict=True):
        unit_ = unit or getattr(model, "units_", None) or "m"
        worst = spike_ratios(model)["worst_gaussian"]
        center = model.means_[worst, : model.n_features_in_]
        u, v, j = jerk_slice(model, center, half_width, n)
        im = ax.pcolormesh(u, v, np.log10(np.maximum(j, 1e-300)), shading="auto")
        ax.plot(center[0], center[1], "w+", ms=10, mew=1.5, label=f"mean of Gaussian {worst}")
        ax.set_title(f"{label}: |jerk| near Gaussian {worst}")
        ax.set_xlabel(f"x [{unit_}]")
        ax.set_ylabel(f"y [{unit_}]")
        ax.set_aspect("equal", adjustable="box")
        legend = ax.legend(loc="upper right", fontsize=8, facecolor="0.3", labelcolor="w")
        legend.get_frame().set_alpha(0.8)
        bar = fig.colorbar(im, ax=ax)
        bar.set_label(f"log10 |jerk / ({unit_}/s³)|")
    fig.suptitle("Jerk of the flow on the x-y slice through each model's worst Gaussian mean "
                 "(other coordinates at the mean)")
    fig.tight_layout()
    return save_figure(fig, path, dpi=110, bbox_inches=None)


def plot_jerk_map(jmap: JerkMap, path, limited: bool = False) -> Path:
    """PNG of a :class:`JerkMap` with the demonstrations and the Gaussians' means drawn on it.

    ``limited=False``: |v|, |a|, |j| of the DS above; below the jerk's two
    parts |j_A| (weights frozen) and |j_h| (transitions), and |j| of the
    speed-limited DS when the map has one.  ``limited=True``: |v|, |a|, |j|
    above and those of the speed-limited DS below.  Colours are log10 and
    shared by the maps of one quantity.

    Parameters
    ----------
    jmap : JerkMap
    path : output file
    limited : bool

    Returns
    -------
    Path
        ``path``, written atomically.
    """
    if limited and jmap.max_speed is None:
        raise ValueError("this JerkMap has no speed-limited maps (max_speed was None)")
    top = [("|v| [m/s]", jmap.speed, "v"), ("|a| [m/s^2]", jmap.acceleration, "a")]
    top.append(("|j| [m/s^3]", jmap.jerk, "j"))
    if limited:
        lim = f"limited to {jmap.max_speed:.3g} m/s"
        bottom = [
            (f"|v| [m/s], {lim}", jmap.limited_speed, "v"),
            (f"|a| [m/s^2], {lim}", jmap.limited_acceleration, "a"),
            (f"|j| [m/s^3], {lim}", jmap.limited_jerk, "j"),
        ]
    else:
        bottom = [
            ("|j_A| [m/s^3]: weights frozen", jmap.mixture, "j"),
            ("|j_h| [m/s^3]: weight transitions", jmap.transitions, "j"),
        ]
        if jmap.max_speed is not None:
            title = f"|j| [m/s^3], speed limited to {jmap.max_speed:.3g} m/s"
            bottom.append((title, jmap.limited_jerk, "j"))
    panels = [top, bottom]
    limits = {}
    for row in panels:
        for _, value, key in row:
            positive = value[value > 0]
            if positive.size:
                # the flow vanishes at the attractor: start the colours at 1e-4 of the top
                high = float(positive.max())
                low = max(float(np.percentile(positive, 1.0)), 1e-4 * high)
            else:
                low, high = 1.0, 10.0
            old = limits.get(key, (np.inf, -np.inf))
            limits[key] = (min(old[0], low), max(old[1], high))
    ncols = max(len(row) for row in panels)
    fig, axs = new_figure(2, ncols, figsize=(4.2 * ncols, 6.8))
    for r, row in enumerate(panels):
        for c in range(ncols):
            ax = axs[r, c]
            if c >= len(row):
                ax.axis("off")
                continue
            title, value, key = row[c]
            low, high = limits[key]
            image = ax.pcolormesh(
                jmap.u,
                jmap.v,
                np.log10(np.maximum(value, low)),
                shading="auto",
                vmin=np.log10(low),
                vmax=np.log10(high),
                cmap="magma",
            )
            for k, demo in enumerate(jmap.demos):
                ax.plot(demo[:, 0], demo[:, 1], color="white", lw=0.6, alpha=0.8,
                        label="demonstrations (projected)" if k == 0 else None)
            ax.plot(jmap.means[:, 0], jmap.means[:, 1], "c+", ms=7, ls="none",
                    label="Gaussian means")
            ax.plot(*jmap.attractor, "w*", ms=8, ls="none", label="attractor")
            ax.set_title(title, fontsize=9)
            ax.set_aspect("equal")
            ax.set_xlabel(f"e0 = {np.round(jmap.basis[0], 2).tolist()} [m]", fontsize=8)
            ax.set_ylabel(f"e1 = {np.round(jmap.basis[1], 2).tolist()} [m]", fontsize=8)
            ax.tick_params(labelsize=7)
            bar = fig.colorbar(image, ax=ax, shrink=0.8)
            bar.set_label(f"log10 of {_UNITS[key]}", fontsize=7)
            bar.ax.tick_params(labelsize=7)
    handles, names = axs[0, 0].get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=len(names), fontsize=8,
               facecolor="0.35", labelcolor="w")
    fig.suptitle(
        f"Jerk map at scale {jmap.scale:g} on the plane of the demonstrations' starts",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    return save_figure(fig, path, dpi=90, bbox_inches=None)
