"""Integrating a learned DS from initial points, and streamline plots of 2-D models.

:func:`rollout` integrates ``xi_dot = s f(xi)`` of any model with a batched
``predict(x, scale=...)`` (SEDS, or anything shaped like it) from many start
points at once, with the thesis's explicit Euler step (1 ms) or classic RK4.
:func:`plot_streamlines` draws the flow of a 2-D model like the thesis's
Fig. 2.7.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from seds_drake.core.validation import (
    as_choice,
    as_int,
    as_number,
    as_points,
    as_positive,
    as_samples,
    as_scale,
    as_vector,
)

__all__ = ["Rollout", "rollout", "plot_streamlines"]


@dataclass(frozen=True)
class Rollout:
    """Result of :func:`rollout`.

    Attributes
    ----------
    t : array of shape (T,)
        Times of the recorded states (s).
    x : array of shape (M, T, d), or (T, d) for a single start point
        Recorded states.  A point that converged early stays at the state
        where it first came within tolerance (see :func:`rollout`).
    converged : array of shape (M,) of bool, or a bool for a single start point
        Whether each point ended within ``tol`` of the attractor.
    steps_to_converge : array of shape (M,) of int, or an int
        First step at which each point was within ``tol``; -1 if never.
    """

    t: np.ndarray
    x: np.ndarray
    converged: np.ndarray
    steps_to_converge: np.ndarray

    @property
    def final(self) -> np.ndarray:
        """Final states, shape (M, d) or (d,)."""
        return self.x[..., -1, :]


def rollout(
    model,
    x0,
    dt: float = 1e-3,
    n_steps: int | None = None,
    t_max: float = 20.0,
    method: str = "euler",
    scale: float = 1.0,
    tol: float = 1e-3,
    record_every: int = 1,
) -> Rollout:
    """Integrate the DS ``xi_dot = s f(xi)`` from start points, batched.

    Two modes:

    - ``n_steps`` given: exactly ``n_steps`` steps for every point (fixed
      length, nothing is frozen), e.g. to differentiate along trajectories;
    - ``n_steps=None``: at most ``ceil(t_max / dt)`` steps; a point is frozen
      from the first step at which it is within ``tol`` of the attractor, and
      integration stops as soon as every point is.  The recorded arrays end
      at the last step taken.

    Parameters
    ----------
    model : object with ``predict(x (N, d), scale)`` and ``attractor_`` (d,)
        E.g. a :class:`seds_drake.ds.seds.SEDS`.
    x0 : array of shape (M, d) or (d,)
        Start points in model coordinates.
    dt : float
        Step (s); 1 ms is the thesis's control period.
    n_steps : int, optional
        Fixed number of steps (see above).
    t_max : float
        Time limit when ``n_steps`` is None.
    method : {"euler", "rk4"}
        Explicit Euler (as in the thesis) or classic 4th-order Runge-Kutta.
    scale : float
        Speed factor s, > 0.
    tol : float
        Convergence radius around the attractor (Euclidean distance).
    record_every : int
        Record every k-th state (the last state is always recorded); use a
        large value for many long rollouts to save memory.

    Returns
    -------
    Rollout
    """
    attractor = getattr(model, "attractor_", None)
    if attractor is None:
        raise ValueError("model must have parameters (an attractor_ of shape (d,))")
    attractor = as_vector(attractor, None, "model.attractor_")
    d = attractor.shape[0]
    x0, single = as_points(x0, "x0", d)
    X = x0[None, :] if single else x0
    if X.shape[0] == 0:
        raise ValueError(f"x0 needs at least one start point, got shape {x0.shape}")
    dt = as_positive(dt, "dt")
    as_choice(method, ("euler", "rk4"), "method")
    scale = as_scale(scale)
    tol = as_number(tol, "tol", minimum=0.0)
    record_every = as_int(record_every, "record_every", minimum=1)
    if n_steps is not None:
        total, freeze = as_int(n_steps, "n_steps", minimum=0), False
    else:
        t_max = as_positive(t_max, "t_max")
        total, freeze = int(math.ceil(t_max / dt - 1e-9)), True

    def f(z: np.ndarray) -> np.ndarray:
        return model.predict(z, scale=scale)

    x = X.copy()
    tol2 = tol * tol
    within = ((x - attractor) ** 2).sum(axis=1) <= tol2
    steps_to = np.where(within, 0, -1)
    frames = [x.copy()]
    times = [0.0]
    step = 0
    while step < total and not (freeze and within.all()):
        idx = np.flatnonzero(~within) if freeze else slice(None)
        z = x[idx]
        if method == "euler":
            z = z + dt * f(z)
        else:
            k1 = f(z)
            k2 = f(z + 0.5 * dt * k1)
            k3 = f(z + 0.5 * dt * k2)
            k4 = f(z + dt * k3)
            z = z + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        x[idx] = z
        step += 1
        now_within = ((x - attractor) ** 2).sum(axis=1) <= tol2
        steps_to[(steps_to < 0) & now_within] = step
        within = now_within if not freeze else (within | now_within)
        if step % record_every == 0 or step == total or (freeze and within.all()):
            frames.append(x.copy())
            times.append(step * dt)
    traj = np.stack(frames, axis=1)
    t = np.asarray(times)
    converged = ((x - attractor) ** 2).sum(axis=1) <= tol2
    if single:
        return Rollout(t, traj[0], bool(converged[0]), int(steps_to[0]))
    return Rollout(t, traj, converged, steps_to)


def plot_streamlines(
    model,
    ax=None,
    bounds: tuple[float, float, float, float] | None = None,
    resolution: int = 100,
    demonstrations=None,
    scale: float = 1.0,
    show_attractor: bool = True,
    unit: str = "m",
    **streamplot_kwargs,
):
    """Streamlines of a 2-D model's velocity field, like the thesis's Fig. 2.7.

    Parameters
    ----------
    model : 2-D model with ``predict`` and ``attractor_``
    ax : matplotlib Axes, optional
        Created if not given.
    bounds : (xmin, xmax, ymin, ymax), optional
        Plot window; default: the Gaussians' means (and the demonstrations)
        with a 20 % margin.
    resolution : int
        Grid points per axis.
    demonstrations : iterable of arrays of shape (T, 2), or of objects with ``.x``
        Overlaid as lines.
    scale : float
        Speed factor s (colours the speed).
    show_attractor : bool
        Mark the attractor.
    unit : str
        Length unit of the model's data, for the axis labels and the speed
        colour bar (e.g. ``"mm"`` for LASA).  Labels and a title already on
        ``ax`` are kept.
    **streamplot_kwargs
        Passed to ``ax.streamplot`` (e.g. ``density``, ``color``).

    Returns
    -------
    matplotlib Axes
    """
    attractor = np.asarray(getattr(model, "attractor_", None), dtype=float)
    if attractor.shape != (2,):
        raise ValueError(
            f"plot_streamlines draws 2-D models; this one has attractor shape {attractor.shape}"
        )
    n = as_int(resolution, "resolution", minimum=2)
    scale = as_scale(scale)
    demos = [
        as_samples(getattr(demo, "x", demo), f"demonstrations[{i}]", 2)
        for i, demo in enumerate(demonstrations or [])
    ]
    if bounds is None:
        pts = [attractor[None, :]]
        means = getattr(model, "means_", None)
        if means is not None:
            pts.append(np.asarray(means)[:, :2])
        pts.extend(demos)
        pts = np.vstack(pts)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        span = np.maximum(hi - lo, 1e-9)
        lo, hi = lo - 0.2 * span, hi + 0.2 * span
        bounds = (lo[0], hi[0], lo[1], hi[1])
    xmin, xmax, ymin, ymax = as_vector(bounds, 4, "bounds").tolist()
    if not (xmin < xmax and ymin < ymax):
        raise ValueError(f"bounds must be (xmin < xmax, ymin < ymax), got {bounds}")
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots()
    gx, gy = np.meshgrid(np.linspace(xmin, xmax, n), np.linspace(ymin, ymax, n))
    v = model.predict(np.column_stack([gx.ravel(), gy.ravel()]), scale=scale)
    u, w = v[:, 0].reshape(n, n), v[:, 1].reshape(n, n)
    kwargs = {"density": 1.5, "color": np.hypot(u, w), "cmap": "viridis", "linewidth": 0.8}
    kwargs.update(streamplot_kwargs)
    stream = ax.streamplot(gx, gy, u, w, **kwargs)
    if "color" not in streamplot_kwargs:  # coloured by speed: say so
        ax.figure.colorbar(stream.lines, ax=ax, label=f"speed [{unit}/s]")
    for k, arr in enumerate(demos):
        ax.plot(arr[:, 0], arr[:, 1], color="tab:red", linewidth=1.5,
                label="demonstrations" if k == 0 else None)
    if show_attractor:
        ax.plot(attractor[0], attractor[1], marker="*", color="k", markersize=12, linestyle="none",
                label="attractor")
    if not ax.get_xlabel():
        ax.set_xlabel(f"x1 [{unit}]")
    if not ax.get_ylabel():
        ax.set_ylabel(f"x2 [{unit}]")
    if not ax.get_title():
        at = f" at scale {scale:g}" if scale != 1 else ""
        ax.set_title(f"Streamlines of the learned flow{at}")
    if demos or show_attractor:
        ax.legend(loc="best", fontsize=8)
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_aspect("equal", adjustable="box")
    return ax
