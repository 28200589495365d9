"""Pre-processing of demonstrations into training tuples, thesis 5.1.3.

The pipeline, in the thesis's order, each step a public function and a
parameter of :func:`preprocess` with the thesis's default:

1. :func:`shift_to_origin` - shift every demo so that it ends at the origin
   (xi = x - x*, with x* the demo's last sample);
2. :func:`moving_average` - centred moving average of the positions, 150 ms;
3. :func:`differentiate` - numerical differentiation (second-order central
   differences);
4. :func:`trim_by_speed` - cut the start before the speed first exceeds
   0.1 m/s and the end after it last is at least 0.01 m/s;
5. :func:`downsample` - keep every k-th sample, k = floor(T / 300), so each demo
   keeps roughly 300 (at least 300) points;
6. :func:`truncate_radius` - optionally drop the part of chosen demos from
   where they first enter a 10 cm ball around the attractor.

**Thresholds are in data units.** The defaults (``"thesis"``) are the
thesis's values, 0.1 m/s, 0.01 m/s and 0.10 m, expressed in the data's
``units`` (:func:`thresholds_for_units`): ``preprocess(demos, units="mm")``
cuts at 100 mm/s, 10 mm/s and 100 mm.  A number is taken as it is, in data
units. LASA is already smoothed and trimmed, and its peak speeds
(20-65 mm/s) never reach the thesis's 100 mm/s, so for LASA pass
``start_speed=None, end_speed=None`` to skip trimming.

Rows that a step drops because of the data (speed trimming, radius
truncation) are reported with a :class:`DroppedSamplesWarning` that says how
many; downsampling is reported in the returned count only.  A demonstration
whose last sample still moves at ``end_speed`` or faster never came to rest,
so the sample taken as its attractor is not a rest point: that is reported
with a :class:`NotAtRestWarning`.

Time stamps may have any origin (robot logs carry epoch times): every step
depends only on time differences.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np

from seds_drake.core.units import LENGTH_UNITS, as_units
from seds_drake.core.validation import as_int, as_number, as_positive, as_samples, as_times
from seds_drake.data.demonstration import (
    MIN_SAMPLES,
    Dataset,
    Demonstration,
    as_demonstrations,
)

_UNIT_PER_METRE = LENGTH_UNITS

THESIS = "thesis"
"""Threshold value of :func:`preprocess` meaning "the thesis's value in the data's units"."""


class DroppedSamplesWarning(UserWarning):
    """Samples were removed from demonstrations; the message says how many."""


class NotAtRestWarning(UserWarning):
    """Demonstrations end while still moving; the message names them and their final speed."""


def thresholds_for_units(unit: str) -> dict[str, float]:
    """The thesis's thresholds (5.1.3) expressed in another length unit.

    Parameters
    ----------
    unit : {"m", "cm", "mm"}
        Length unit of the data (time is always in seconds).

    Returns
    -------
    dict with ``start_speed`` (0.1 m/s), ``end_speed`` (0.01 m/s) and
    ``truncate_radius`` (0.10 m) converted to ``unit``/s and ``unit``, ready to
    pass to :func:`preprocess` as keyword arguments.
    """
    if unit not in _UNIT_PER_METRE:
        raise ValueError(f"unknown length unit {unit!r}; use one of {sorted(_UNIT_PER_METRE)}")
    s = _UNIT_PER_METRE[unit]
    return {"start_speed": 0.1 * s, "end_speed": 0.01 * s, "truncate_radius": 0.10 * s}


def _samples_of(t, x) -> tuple[np.ndarray, np.ndarray]:
    """Time stamps and samples of one signal: ``as_times``, ``as_samples`` and one row each."""
    t = as_times(t, "t", min_samples=MIN_SAMPLES)
    x = as_samples(x, "x")
    if len(x) != len(t):
        raise ValueError(f"x has {len(x)} rows but t has {len(t)}")
    return t, x


def shift_to_origin(x) -> np.ndarray:
    """Shift positions so that the last sample is the origin: xi = x - x[-1] (5.1.3).

    Parameters
    ----------
    x : array of shape (T, d)

    Returns
    -------
    array of shape (T, d)
    """
    x = as_samples(x, "x")
    return x - x[-1]


def moving_average(t, x, window: float = 0.150) -> np.ndarray:
    """Centred moving average over a time window (5.1.3: 150 ms).

    Sample i becomes the mean of all samples j with ``|t_j - t_i| <= window/2``;
    near the ends the window is cut to the samples that exist (so the end point
    is averaged only with earlier samples). Works for non-uniform sampling and
    any time origin.

    Parameters
    ----------
    t : array of shape (T,)
        Time stamps, seconds, strictly increasing.
    x : array of shape (T, d)
    window : float
        Window length in seconds (>= 0; 0 returns x unchanged).

    Returns
    -------
    array of shape (T, d)
    """
    t, x = _samples_of(t, x)
    window = as_number(window, "window", minimum=0.0)
    if window == 0.0:
        return x.copy()
    half = 0.5 * window
    # Keeps samples exactly window/2 away inside despite the rounding of t, which is a
    # few ulps of the largest |t| (2.4e-7 s for epoch stamps): a tolerance from the
    # stamps' resolution and the window, never from the time origin itself.
    tol = 1e-9 * window + 4.0 * float(np.spacing(np.max(np.abs(t))))
    lo = np.searchsorted(t, t - half - tol, side="left")
    hi = np.searchsorted(t, t + half + tol, side="right")
    csum = np.vstack([np.zeros((1, x.shape[1])), np.cumsum(x, axis=0)])
    return (csum[hi] - csum[lo]) / (hi - lo)[:, None]


def differentiate(t, x) -> np.ndarray:
    """Numerical time derivative by second-order central differences (5.1.3).

    ``numpy.gradient`` with second-order one-sided differences at the ends:
    exact for quadratic polynomials, also on non-uniform time stamps.

    Parameters
    ----------
    t : array of shape (T,), seconds.
    x : array of shape (T, d)

    Returns
    -------
    array of shape (T, d), units of x per second.
    """
    t, x = _samples_of(t, x)
    return np.gradient(x, t, axis=0, edge_order=2)


def trim_by_speed(
    x_dot, start_speed: float | None = 0.1, end_speed: float | None = 0.01, *, label: str = ""
) -> slice:
    """The rows to keep after the speed thresholds of 5.1.3.

    The kept part starts at the first sample whose speed ``||x_dot||`` exceeds
    ``start_speed`` and ends at the last sample (after that start) whose speed is
    at least ``end_speed``, i.e. the trailing samples below ``end_speed`` are cut.

    Parameters
    ----------
    x_dot : array of shape (T, d)
        Velocities in data units per second.
    start_speed, end_speed : float or None
        Thresholds in **data units per second** (thesis: 0.1 and 0.01 m/s).
        None skips that cut.
    label : str
        Name of the demo, for messages.

    Returns
    -------
    slice of the rows to keep.

    Raises
    ------
    ValueError
        If the speed never exceeds ``start_speed`` or fewer than a handful of
        samples remain.
    """
    x_dot = as_samples(x_dot, "x_dot")
    speed = np.linalg.norm(x_dot, axis=1)
    where = f" in {label}" if label else ""
    first = 0
    if start_speed is not None:
        start_speed = as_number(start_speed, "start_speed", minimum=0.0)
        above = np.flatnonzero(speed > start_speed)
        if len(above) == 0:
            raise ValueError(
                f"the speed{where} never exceeds start_speed={start_speed:g} "
                f"(maximum {speed.max():.4g}); thresholds are in data units per second "
                "(LASA is in mm/s and peaks at 20-65 mm/s: pass start_speed=None, "
                "end_speed=None for it)"
            )
        first = int(above[0])
    last = len(speed) - 1
    if end_speed is not None:
        end_speed = as_number(end_speed, "end_speed", minimum=0.0)
        moving = np.flatnonzero(speed[first:] >= end_speed)
        last = first + int(moving[-1]) if len(moving) else first
    if last + 1 - first < MIN_SAMPLES:
        raise ValueError(
            f"only {last + 1 - first} samples{where} remain between the speed thresholds "
            f"(start {start_speed}, end {end_speed}); at least {MIN_SAMPLES} are needed"
        )
    return slice(first, last + 1)


def downsample_indices(n_samples: int, n_points: int | None = 300) -> np.ndarray:
    """Indices that downsample a demo of n_samples to roughly n_points (5.1.3).

    Every k-th sample is kept with k = max(1, floor(n_samples / n_points)),
    starting at the first; so a demo keeps between n_points and
    n_points + n_points / k + 1 samples (all of them if it has fewer).

    Parameters
    ----------
    n_samples : int
    n_points : int or None
        Target count; None keeps every sample.

    Returns
    -------
    int array of shape (M,)
    """
    n_samples = as_int(n_samples, "n_samples", minimum=1)
    if n_points is None:
        return np.arange(n_samples)
    n_points = as_int(n_points, "n_points", minimum=MIN_SAMPLES)
    step = max(1, n_samples // n_points)
    return np.arange(0, n_samples, step)


def downsample(x, n_points: int | None = 300) -> np.ndarray:
    """Rows of x kept by :func:`downsample_indices`; x (T, d) -> (M, d)."""
    x = as_samples(x, "x")
    return x[downsample_indices(len(x), n_points)]


def truncate_radius(x, radius: float = 0.10, *, label: str = "") -> int:
    """Number of leading rows to keep so that a demo stops before entering the ball (5.1.3).

    The thesis truncates some demos "before entering a 10 cm radius around the
    attractor", because near the target all demos overlap and the origin
    region would be over-represented.

    Parameters
    ----------
    x : array of shape (T, d)
        Positions relative to the attractor (data units).
    radius : float
        Ball radius in **data units** (thesis: 0.10 m).

    Returns
    -------
    int n: keep ``x[:n]``, the rows before the first one with ``||x|| < radius``.

    Raises
    ------
    ValueError
        If fewer than a handful of rows would remain (the demo starts inside).
    """
    x = as_samples(x, "x")
    radius = as_positive(radius, "radius")
    inside = np.flatnonzero(np.linalg.norm(x, axis=1) < radius)
    n = int(inside[0]) if len(inside) else len(x)
    if n < MIN_SAMPLES:
        where = f" {label}" if label else ""
        raise ValueError(
            f"demo{where} enters the radius {radius:g} after {n} samples; at least "
            f"{MIN_SAMPLES} must remain (radius is in data units)"
        )
    return n


# preprocess() has keyword parameters named like these steps; it calls them by these names.
_shift = shift_to_origin
_rows_outside_radius = truncate_radius


def preprocess(
    demos: Sequence[Demonstration] | Demonstration,
    *,
    units: str = "m",
    shift_to_origin: bool = True,
    smoothing_window: float | None = 0.150,
    start_speed: float | str | None = THESIS,
    end_speed: float | str | None = THESIS,
    n_points: int | None = 300,
    truncate_radius: float | str | None = THESIS,
    truncate_demos: Sequence[int] | None = None,
) -> Dataset:
    """Turn demonstrations into stacked training tuples, exactly as thesis 5.1.3.

    Parameters
    ----------
    demos : sequence of Demonstration (or one), all of the same dimension d.
    units : {"m", "cm", "mm"}
        Length unit of the demonstrations' positions; stored in the Dataset and
        the unit of the ``"thesis"`` thresholds.
    shift_to_origin : bool
        Shift each demo to end at the origin (the attractor xi* = 0).
    smoothing_window : float or None
        Centred moving-average window in seconds (thesis 0.150), >= 0; None or 0
        skips.
    start_speed, end_speed : float, "thesis" or None
        Speed thresholds in **data units per second**; "thesis" (the default)
        is 0.1 and 0.01 m/s in ``units`` (:func:`thresholds_for_units`). None
        skips a cut.
    n_points : int or None
        Roughly how many points each demo keeps (thesis ~300, at least 5); None
        keeps all.
    truncate_radius : float, "thesis" or None
        Radius > 0 in **data units** ("thesis": 0.10 m in ``units``) of the ball
        around the attractor that the demos listed in ``truncate_demos`` stop before entering; None
        disables the truncation (then ``truncate_demos`` must be None too).
    truncate_demos : sequence of int or None
        Indices (into ``demos``) of the demos to truncate; None truncates none.

    Returns
    -------
    Dataset
        ``x`` (N, d) positions relative to each demo's end point, ``x_dot`` (N, d)
        velocities of the smoothed positions, ``demo_index`` (N,), ``t`` (N,)
        seconds since the first kept sample of each demo, and ``q`` (N, 4) when
        every demo has orientations (taken at the same samples, not smoothed);
        ``units`` as given and ``attractor`` the mean of the demos' last raw
        samples in their own frame (zeros when ``shift_to_origin`` is False).

    Warns
    -----
    DroppedSamplesWarning
        Once per call, with the numbers of samples cut by the speed thresholds
        and by the radius truncation; also when orientations are dropped because
        only some demos have them.
    NotAtRestWarning
        Once per call, naming the demos whose last sample still moves at
        ``end_speed`` or faster (none when ``end_speed`` is None).

    Raises
    ------
    ValueError
        For bad demonstrations or parameters (a negative or NaN window, speed
        or radius, a non-integer ``n_points``), and for demos the thresholds
        leave too few samples of.
    """
    demos = as_demonstrations(demos)
    thesis = thresholds_for_units(as_units(units, "units"))
    if isinstance(start_speed, str) and start_speed == THESIS:
        start_speed = thesis["start_speed"]
    if isinstance(end_speed, str) and end_speed == THESIS:
        end_speed = thesis["end_speed"]
    if isinstance(truncate_radius, str) and truncate_radius == THESIS:
        truncate_radius = thesis["truncate_radius"]
    window = (
        0.0
        if smoothing_window is None
        else as_number(smoothing_window, "smoothing_window", minimum=0.0)
    )
    if start_speed is not None:
        start_speed = as_number(start_speed, "start_speed", minimum=0.0)
    if end_speed is not None:
        end_speed = as_number(end_speed, "end_speed", minimum=0.0)
    if n_points is not None:
        n_points = as_int(n_points, "n_points", minimum=MIN_SAMPLES)
    if truncate_radius is not None:
        truncate_radius = as_positive(truncate_radius, "truncate_radius")
    selected: set[int] = set()
    if truncate_demos is not None and truncate_radius is None:
        raise ValueError("truncate_demos is given but truncate_radius is None")
    if truncate_demos is not None:
        for i in truncate_demos:
            if not isinstance(i, (int, np.integer)) or not -len(demos) <= i < len(demos):
                raise ValueError(
                    f"truncate_demos holds {i!r}, not an index into {len(demos)} demos"
                )
            selected.add(int(i) % len(demos))

    with_q = [d.q is not None for d in demos]
    keep_q = all(with_q)
    xs, vs, idx, ts, qs = [], [], [], [], []
    n_raw = n_trim = n_trunc = 0
    moving: list[str] = []
    for i, demo in enumerate(demos):
        label = demo.name or f"#{i}"
        x = _shift(demo.x) if shift_to_origin else demo.x
        if window > 0.0:
            x = moving_average(demo.t, x, window)
        v = differentiate(demo.t, x)
        keep = trim_by_speed(v, start_speed, end_speed, label=label)
        if end_speed is not None and keep.stop == len(x):
            moving.append(f"{label!r} still moves at {np.linalg.norm(v[-1]):.3g}")
        n_raw += len(x)
        n_trim += len(x) - (keep.stop - keep.start)
        rows = np.arange(keep.start, keep.stop)
        rows = rows[downsample_indices(len(rows), n_points)]
        if i in selected:
            n_keep = _rows_outside_radius(x[rows], truncate_radius, label=label)
            n_trunc += len(rows) - n_keep
            rows = rows[:n_keep]
        xs.append(x[rows])
        vs.append(v[rows])
        idx.append(np.full(len(rows), i, dtype=int))
        ts.append(demo.t[rows] - demo.t[keep.start])
        if keep_q:
            qs.append(demo.q[rows])
    if n_trim or n_trunc:
        warnings.warn(
            f"preprocess: the speed thresholds cut {n_trim} of {n_raw} samples "
            f"({100.0 * n_trim / n_raw:.1f}%) from {len(demos)} demos"
            + (f"; the radius {truncate_radius:g} truncation dropped {n_trunc} downsampled rows "
               f"from {len(selected)} demos" if selected else ""),
            DroppedSamplesWarning,
            stacklevel=2,
        )
    if moving:
        warnings.warn(
            f"preprocess: {len(moving)} of {len(demos)} demos never come to rest "
            f"({'; '.join(moving)} at its last sample, end_speed {end_speed:g} in data "
            "units per second): the last sample of a demo, its attractor, should be at rest",
            NotAtRestWarning,
            stacklevel=2,
        )
    if any(with_q) and not keep_q:
        warnings.warn(
            f"preprocess: only {sum(with_q)} of {len(demos)} demos have orientations; "
            "Dataset.q is None",
            DroppedSamplesWarning,
            stacklevel=2,
        )
    return Dataset(
        x=np.vstack(xs),
        x_dot=np.vstack(vs),
        demo_index=np.concatenate(idx),
        t=np.concatenate(ts),
        q=np.vstack(qs) if keep_q else None,
        units=units,
        # Model coordinates are data coordinates minus this point (zero without the shift).
        attractor=(np.mean([d.x[-1] for d in demos], axis=0) if shift_to_origin
                   else np.zeros(demos[0].dim)),
    )
