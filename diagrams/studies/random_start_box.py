"""Where the random starts are drawn: the start box, its streams, the demonstrations' box.

:func:`start_box` finds the box of a model (the start region its file records,
the box a caller gives, or the built-in synthetic set's); start i of a study
is drawn from its own stream :func:`random_start_rng` ``(seed, i)`` in that box
(:func:`random_start_offsets`).  :mod:`seds_drake.diagrams.studies.random_starts`
runs the starts; its public names include these.
"""

from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass

import numpy as np
from seds_drake.diagrams.workspace import robot_frame_origin

from seds_drake.data.synthetic import TARGET

__all__ = [
    "START_MARGIN_M",
    "StartBox",
    "StartBoxWarning",
    "as_box",
    "check_reach",
    "demonstration_start_offsets",
    "demonstrations_top_speed",
    "random_start_offsets",
    "random_start_rng",
    "start_box",
]

#: How far the box of the demonstrations' starts is grown on every side, m.
START_MARGIN_M = 0.05


class StartBoxWarning(UserWarning):
    """The model records no start region: the starts come from the synthetic set's box."""


@dataclass(frozen=True)
class StartBox:
    """Where the random starts are drawn: a box around ``points`` grown by ``margin``.

    Attributes
    ----------
    points : array (m, 3)
        Start offsets from the target (robot frame, m) whose axis-aligned box,
        grown by ``margin`` on every side, the starts are drawn in uniformly.
    margin : float
        m.
    target : array (3,)
        The target the runs reach, robot frame, m.
    source : {"box", "model", "synthetic"}
        Where the box comes from: given, the model file's start region, or the
        built-in synthetic set (the model records none).
    """

    points: np.ndarray
    margin: float
    target: np.ndarray
    source: str

    @property
    def corners(self) -> np.ndarray:
        """The box's lower and upper corners (2, 3), robot frame, m (absolute, not offsets)."""
        return np.vstack([self.points.min(axis=0) - self.margin,
                          self.points.max(axis=0) + self.margin]) + self.target


def as_box(box) -> np.ndarray:
    """``box`` (6 numbers, robot frame, m) as its corners (2, 3); ValueError naming --box."""
    values = np.asarray(box, dtype=float).reshape(-1)
    if values.shape != (6,) or not np.all(np.isfinite(values)):
        raise ValueError(f"--box must be 6 finite numbers XMIN YMIN ZMIN XMAX YMAX ZMAX (robot "
                         f"frame, m), got {np.asarray(box).tolist()!r}")
    lower, upper = values[:3], values[3:]
    bad = [a for a, lo, hi in zip("xyz", lower, upper, strict=True) if not lo < hi]
    if bad:
        raise ValueError(f"--box: the minimum must be below the maximum along {', '.join(bad)} "
                         f"(got {lower.tolist()} .. {upper.tolist()}, robot frame, m)")
    return np.vstack([lower, upper])


def start_box(seds, box=None, target=None) -> StartBox:
    """Where :func:`random_start_study` draws the starts of ``seds`` (see the module's text).

    Parameters
    ----------
    seds : SEDS
        The model; its ``start_region_``, ``data_attractor_`` and ``units_`` are read.
    box : 6 numbers, optional
        ``XMIN YMIN ZMIN XMAX YMAX ZMAX``, robot frame, m: overrides the model's region.
    target : 3 numbers, optional
        The target, robot frame, m (default: the attractor the model file
        records, else the synthetic set's).  The model's region stays
        relative to the target.

    Raises
    ------
    ValueError
        For a box that is not 6 finite numbers with min < max, or a model in
        other units than metres.
    """
    from seds_drake.core.units import require_metres

    require_metres(seds, "the random starts (robot frame)")
    attractor = getattr(seds, "data_attractor_", None)
    if target is not None:
        target = np.asarray(target, dtype=float)
        if target.shape != (3,) or not np.all(np.isfinite(target)):
            raise ValueError(f"target must be 3 finite numbers (robot frame, m), got "
                             f"{target.tolist()!r}")
    elif attractor is not None:
        target = np.asarray(attractor, dtype=float)
    if target is not None and target.shape != (3,):
        raise ValueError(f"random starts need a 3-D position model, the model's attractor is "
                         f"{target.shape[0]}-D")
    if box is not None:
        target = np.asarray(TARGET, dtype=float) if target is None else target
        return StartBox(as_box(box) - target, 0.0, target, "box")
    region = getattr(seds, "start_region_", None)
    if region is not None:
        target = np.asarray(TARGET, dtype=float) if target is None else target
        return StartBox(np.asarray(region, dtype=float), START_MARGIN_M, target, "model")
    warnings.warn(
        "the model file records no start region (a file from before model format 2, or "
        "fitted without seds_drake.data.record_task): the starts are drawn in the built-in "
        "synthetic set's box towards its target; give --box (API: box=) for another",
        StartBoxWarning, stacklevel=2)
    return StartBox(demonstration_start_offsets(), START_MARGIN_M,
                    np.asarray(TARGET, dtype=float) if target is None else target, "synthetic")


def check_reach(starts: StartBox, n_dof: int) -> None:
    """Refuse a box wholly beyond the arm's reach; warn when a part of a given box is."""
    from seds_drake.diagrams.arm import make_arm_plant

    from seds_drake.control.targets import check_target, reach_sphere

    arm = make_arm_plant(n_dof)[0]
    origin = robot_frame_origin(arm)
    check_target(arm, starts.target + origin, name="the random starts' target")
    centre, radius = reach_sphere(arm)
    lower, upper = starts.corners + origin
    nearest = np.clip(centre, lower, upper)
    corners = np.array([[a, b, c] for a in (lower[0], upper[0]) for b in (lower[1], upper[1])
                        for c in (lower[2], upper[2])])
    farthest = float(np.linalg.norm(corners - centre, axis=1).max())
    where = (f"the start box {np.round(starts.corners, 4).tolist()} (robot frame, m; "
             f"{starts.source})")
    if np.linalg.norm(nearest - centre) > radius:
        raise ValueError(f"{where} lies wholly beyond the arm's reach ({radius:.3g} m from its "
                         "first joint): no start could be reached")
    if farthest > radius and starts.source == "box":
        # (The demonstrations' own region has corners beyond the sphere too: not warned about.)
        warnings.warn(f"{where} reaches {farthest:.3g} m from the arm's first joint, beyond its "
                      f"reach of {radius:.3g} m: starts drawn there are drawn again",
                      stacklevel=3)


def random_start_offsets(
    n: int, rng: np.random.Generator, demos_x0: np.ndarray, margin: float = 0.05
) -> np.ndarray:
    """``n`` start offsets (n, 3) drawn uniformly in the box spanned by the demonstrations'
    start offsets ``demos_x0`` (robot frame, relative to the target), grown by ``margin`` m."""
    lo = demos_x0.min(axis=0) - margin
    hi = demos_x0.max(axis=0) + margin
    return rng.uniform(lo, hi, size=(n, 3))


def random_start_rng(seed: int, index: int) -> np.random.Generator:
    """The random stream of start ``index`` of a study seeded ``seed``.

    Each start has its own stream, so start i is the same whether it runs
    alone, resumed or in parallel with others.
    """
    return np.random.default_rng([int(seed), int(index)])


@functools.lru_cache(maxsize=1)
def demonstrations_top_speed() -> float:
    """The synthetic demonstrations' top speed after preprocessing (5.1.3), m/s."""
    import warnings

    from seds_drake.data import preprocess, synthetic_reaching

    with warnings.catch_warnings():
        # The speed thresholds' cut is the preprocessing's, as in training.
        warnings.simplefilter("ignore")
        data = preprocess(synthetic_reaching())
    return float(np.linalg.norm(data.x_dot, axis=1).max())


def demonstration_start_offsets() -> np.ndarray:
    """The synthetic demonstrations' start offsets from their ends (n_demos, 3), robot frame, m:
    the box :func:`random_start_offsets` draws in."""
    from seds_drake.data import synthetic_reaching

    return np.array([d.x[0] - d.x[-1] for d in synthetic_reaching()])


#: States sampled by :func:`reference_certificate`.
CERTIFICATE_SAMPLES = 100_000


def reference_certificate(seds, starts: StartBox, config, n: int = CERTIFICATE_SAMPLES,
                          seed: int = 0) -> dict | None:
    """The largest exact speed, acceleration and jerk the runs' flow sends, over ``n`` states.

    The states are uniform in the box spanned by the start box and the target (model
    coordinates: offsets from the target), where every run's TCP starts and ends; the flow
    is the runs' own (``config.temperature``, ``scale``, ``max_speed``, ``max_acceleration``,
    ``max_jerk``), its exact derivatives by
    :func:`seds_drake.ds.speed_limit.derivative_peaks`.  The reference a run sends is this
    flow's at the measured TCP, times the ramp-up's psi_k <= 1, so while the TCP stays in
    the box it sends no more than these maxima (docs/design/speed-limit.md).

    Returns None with obstacles (the modulated flow is another one).  Else a dict:
    ``samples``, ``box_offsets_m`` (lower and upper corner), the maxima
    ``speed_m_s``, ``acceleration_m_s2``, ``jerk_m_s3`` (and the frozen terms), and
    ``within_bounds``: per bound set in ``config``, whether the maximum is at or below it.
    """
    from seds_drake.ds.speed_limit import derivative_peaks
    from seds_drake.ds.tempered import tempered

    if config.obstacles:
        return None
    lower = np.minimum(starts.points.min(axis=0) - starts.margin, 0.0)
    upper = np.maximum(starts.points.max(axis=0) + starts.margin, 0.0)
    x = np.random.default_rng(seed).uniform(lower, upper, size=(int(n), 3))
    peaks = derivative_peaks(tempered(seds, config.temperature), x, config.scale,
                             config.max_speed, config.max_acceleration, config.max_jerk)
    bounds = {"speed_m_s": config.max_speed, "acceleration_m_s2": config.max_acceleration,
              "jerk_m_s3": config.max_jerk}
    return {"samples": int(n), "box_offsets_m": [lower.tolist(), upper.tolist()], **peaks,
            "within_bounds": {key: bool(peaks[key] <= bound) for key, bound in bounds.items()
                              if bound is not None}}
