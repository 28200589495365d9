"""Typed records of the random-start study: one run, and the summary over all runs.

The study (:mod:`seds_drake.diagrams.studies.random_starts`) produces them and
the results page (:mod:`seds_drake.reporting.renderers.studies`) reads them;
both use the field names here, which are the JSON keys of the run log and of
the summary file.  ``to_dict()`` gives the JSON keys and ``from_dict()`` reads
them back.  To add a measure, add a field with a default: ``to_dict()``
writes it, and ``from_dict()`` of an older file gives the default.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: Outcomes of a random start (``status`` of its record).  "diverged": stopped by the
#: link-speed guard of the simulation; "velocity limit": a link or motor moved faster
#: than its URDF velocity limit, where a real arm's safety monitor would have stopped it
#: (the run goes on and keeps its final error); "joint limit": not converged with a joint
#: resting at a limit; "unreachable": no start configuration within the joint limits was
#: found; "collision": a link's collision geometry or the TCP's sphere touched an obstacle
#: (the reason names the link and the obstacle).
RANDOM_START_STATUSES = (
    "converged",
    "not converged",
    "joint limit",
    "diverged",
    "velocity limit",
    "unreachable",
    "collision",
)

#: The statuses that count as "stopped by a limit".
STOPPED_BY_LIMIT = ("diverged", "velocity limit")

#: The fields of a run that the summary lists under each status other than "converged".
LISTED_FIELDS = ("index", "start_offset_m", "q0", "reason")


def status_key(status: str) -> str:
    """The summary's key of the runs with ``status`` ("not converged" -> "not_converged")."""
    return status.replace(" ", "_")


#: The summary's keys of the listed runs, one per status other than "converged".
LISTED_KEYS = tuple(status_key(s) for s in RANDOM_START_STATUSES if s != "converged")


def _python(value: Any) -> Any:
    """NumPy arrays and scalars as Python lists and numbers (non-finite floats kept)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return {k: _python(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_python(v) for v in value]
    return value


#: The clearance metrics every run with obstacles reports.
CLEARANCE_KEYS = (
    "min_tcp_clearance_m",
    "tcp_penetrated",
    "tcp_margin_violated",
    "min_link_clearance_m",
    "link_collision",
    "collision_link",
    "collision_obstacle",
    "closest_link",
)

#: Measures added after the stored studies were written; to_dict() leaves each out while None.
MEASURED_IF_SET = (
    "peak_reference_speed_m_s",
    "peak_reference_acceleration_m_s2",
    "peak_reference_jerk_m_s3",
    "peak_motor_velocity_reference_rad_s",
    *CLEARANCE_KEYS,  # a study with obstacles
    "tcp_path_m",
    "null_space_nominal_rad",
    "null_space_posture",
)

#: The summary's obstacle fields: written only by a study with obstacles, so that a summary
#: without any keeps the keys of the files from before obstacles.
OBSTACLE_SUMMARY_FIELDS = ("collision", "tcp_penetrations", "link_collisions",
                           "min_tcp_clearance_m", "min_link_clearance_m", "link_collisions_by_link")


def _float(value: Any) -> float:
    """A run's measure as a float: None (older files) and "inf" strings as infinity."""
    return math.inf if value is None else float(value)


@dataclass
class RandomStartRun:
    """One random start (the record of one task of the study).

    Attributes
    ----------
    index : int
        The start's index; its random stream is ``(seed, index)``.
    status : str
        One of :data:`RANDOM_START_STATUSES`.
    reason : str or None
        Why it did not converge (None when it did).
    stopped_by_limit : bool
        ``status`` is in :data:`STOPPED_BY_LIMIT`.
    start_offset_m : list of float
        The start's TCP offset from the target (3,), robot frame, m.
    q0 : list of float or None
        The start configuration (None when unreachable).
    draws : int
        Draws of the start's stream used (more than one when out of reach).
    final_error_m, convergence_time_s : float
        Distance to the target at the end, and time to reach the tolerance;
        infinite unless the run finished (and, for the time, converged).
    peak_tcp_speed_m_s : float or None
        None unless the run finished.
    limits : dict or None
        The run's :func:`~seds_drake.studies.reaching_metrics.limit_metrics`;
        None unless it finished.
    peak_reference_speed_m_s, peak_reference_acceleration_m_s2, peak_reference_jerk_m_s3 : float
        The largest norms of the TCP position reference's velocity (m/s), acceleration
        (m/s^2) and jerk (m/s^3) as sent (ramped, time-scaled), over the logged samples;
        None unless the run finished.
    peak_motor_velocity_reference_rad_s : list of float or None
        Per joint, the largest |a| of ESP's motor velocity reference (2.5), rad/s, over
        the logged samples; None unless the run finished on the fast controller.
    min_tcp_clearance_m, min_link_clearance_m : float or None
        With obstacles: the smallest signed distance (m) from the TCP point, and from
        any link's collision geometry, to a real obstacle over the run (SceneGraph);
        None without obstacles or unless the run finished.
    tcp_penetrated, tcp_margin_violated, link_collision : bool or None
        The TCP's sphere touched an obstacle; the TCP came inside the grown
        boundary; a link touched one.  None as above.
    collision_link, collision_obstacle, closest_link : str or None
        The colliding pair, and the link that came closest to an obstacle.
    tcp_path_m : list or None
        With obstacles: the TCP's path (robot frame, m), every 20th logged sample
        and the last, for the pictures.
    null_space_nominal_rad : list of float or None
        The null-space PD's nominal posture the run used, rad (None in files from before).
    null_space_posture : str or None
        Where it came from: "branch" (the start's IK branch at the target), "default"
        (the configuration's), or "default (no branch posture)" (none was found).
    """

    index: int
    status: str
    reason: str | None
    stopped_by_limit: bool
    start_offset_m: list
    q0: list | None
    draws: int
    final_error_m: float = math.inf
    convergence_time_s: float = math.inf
    peak_tcp_speed_m_s: float | None = None
    limits: dict | None = None
    peak_reference_speed_m_s: float | None = None
    peak_reference_acceleration_m_s2: float | None = None
    peak_reference_jerk_m_s3: float | None = None
    peak_motor_velocity_reference_rad_s: list | None = None
    min_tcp_clearance_m: float | None = None
    tcp_penetrated: bool | None = None
    tcp_margin_violated: bool | None = None
    min_link_clearance_m: float | None = None
    link_collision: bool | None = None
    collision_link: str | None = None
    collision_obstacle: str | None = None
    closest_link: str | None = None
    tcp_path_m: list | None = None
    null_space_nominal_rad: list | None = None
    null_space_posture: str | None = None

    def __post_init__(self) -> None:
        if self.status not in RANDOM_START_STATUSES:
            raise ValueError(
                f"status must be one of {RANDOM_START_STATUSES}, got {self.status!r}"
            )

    def to_dict(self) -> dict:
        """The record's JSON keys and values (lists and Python numbers; infinities kept).

        A measure of :data:`MEASURED_IF_SET` that is None (not measured) is left out, so that
        a record written before it existed round-trips with its own keys.
        """
        return {f.name: _python(getattr(self, f.name)) for f in dataclasses.fields(self)
                if not (f.name in MEASURED_IF_SET and getattr(self, f.name) is None)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RandomStartRun:
        """The run of a record (from the run log or a summary); other keys (``key``) ignored."""
        names = {f.name for f in dataclasses.fields(cls)}
        kwargs = {k: v for k, v in data.items() if k in names}
        for name in ("final_error_m", "convergence_time_s"):
            if name in kwargs:
                kwargs[name] = _float(kwargs[name])
        return cls(**_python(kwargs))

    def listed(self) -> dict:
        """The fields the summary lists for a run that did not converge."""
        record = self.to_dict()
        return {k: record[k] for k in LISTED_FIELDS}


@dataclass
class RandomStartSummary:
    """The summary of a random-start study.

    Attributes
    ----------
    n_runs, converged : int
        Runs, and how many converged.
    statuses : dict of str -> int
        Count per status of :data:`RANDOM_START_STATUSES`.
    stopped_by_limit : int
        Runs with a status in :data:`STOPPED_BY_LIMIT`.
    unreachable_fraction : float
    starts_on_a_joint_limit : list of int
        Indices of the runs whose start configuration has a joint on a limit.
    starts_on_a_joint_limit_converged : int
        How many of those converged.
    not_converged, joint_limit, diverged, velocity_limit, unreachable, collision : list of dict
        The runs of each status (:data:`LISTED_FIELDS` of each; ``collision`` is
        empty in files from before obstacles).
    worst_final_error_m, median_final_error_m : float
    worst_convergence_time_s, median_convergence_time_s : float
        Over every run (infinite for runs that did not finish).
    saturated_runs : int
        Finished runs with a saturated tick.
    peak_link_speed_rad_s, peak_motor_speed_rad_s : list of float or None
        Per joint, over the runs that finished (None if none did).
    final_errors_m, convergence_times_s : list of float
        Per run, in index order.
    start_offsets_m : list
        Per run, in index order.
    tcp_penetrations, link_collisions : int
        Runs whose TCP sphere, and whose links, touched an obstacle (0 without obstacles).
    min_tcp_clearance_m, min_link_clearance_m : float or None
        The smallest of the runs' clearances (None without obstacles).
    link_collisions_by_link : dict of str -> int
        Colliding runs per link.
    runs : list of RandomStartRun
        In index order.
    extra : dict
        Further top-level keys, written after the summary's own: the
        command's settings (``scale``, ``duration_s``, ``max_speed_m_s``,
        ``joint_speed_fraction``) and the provenance.

    A summary also reads like the dict of its JSON keys (``summary["converged"]``).
    """

    n_runs: int
    converged: int
    statuses: dict
    stopped_by_limit: int
    unreachable_fraction: float
    starts_on_a_joint_limit: list
    starts_on_a_joint_limit_converged: int
    not_converged: list
    joint_limit: list
    diverged: list
    velocity_limit: list
    unreachable: list
    worst_final_error_m: float
    median_final_error_m: float
    worst_convergence_time_s: float
    median_convergence_time_s: float
    saturated_runs: int
    peak_link_speed_rad_s: list | None
    peak_motor_speed_rad_s: list | None
    final_errors_m: list
    convergence_times_s: list
    start_offsets_m: list
    collision: list = field(default_factory=list)
    tcp_penetrations: int = 0
    link_collisions: int = 0
    min_tcp_clearance_m: float | None = None
    min_link_clearance_m: float | None = None
    link_collisions_by_link: dict = field(default_factory=dict)
    runs: list = field(default_factory=list)
    extra: dict = field(default_factory=dict)

    @classmethod
    def of(
        cls, runs: Sequence[RandomStartRun], starts_on_a_joint_limit: Sequence[int] = ()
    ) -> RandomStartSummary:
        """The summary of ``runs`` (any order; sorted by index).

        ``starts_on_a_joint_limit`` are the indices of the runs whose start
        configuration has a joint on a limit (found by the study, which knows
        the arm).
        """
        runs = sorted(runs, key=lambda r: r.index)
        finals = np.array([_float(r.final_error_m) for r in runs], dtype=float)
        times = np.array([_float(r.convergence_time_s) for r in runs], dtype=float)
        finished = [r.limits for r in runs if r.limits]

        def peak(key):
            return np.max([f[key] for f in finished], axis=0).tolist() if finished else None

        statuses = {s: sum(r.status == s for r in runs) for s in RANDOM_START_STATUSES}
        pinned = [int(i) for i in starts_on_a_joint_limit]
        listed = {status_key(s): [r.listed() for r in runs if r.status == s]
                  for s in RANDOM_START_STATUSES if s != "converged"}
        empty = not runs
        tcp = [r.min_tcp_clearance_m for r in runs if r.min_tcp_clearance_m is not None]
        link = [r.min_link_clearance_m for r in runs if r.min_link_clearance_m is not None]
        by_link: dict[str, int] = {}
        for r in runs:
            if r.link_collision:
                by_link[r.collision_link] = by_link.get(r.collision_link, 0) + 1
        return cls(
            n_runs=len(runs),
            converged=statuses["converged"],
            statuses=statuses,
            stopped_by_limit=sum(r.status in STOPPED_BY_LIMIT for r in runs),
            unreachable_fraction=statuses["unreachable"] / len(runs) if runs else 0.0,
            starts_on_a_joint_limit=pinned,
            starts_on_a_joint_limit_converged=sum(
                r.status == "converged" for r in runs if r.index in set(pinned)
            ),
            **listed,
            worst_final_error_m=math.nan if empty else float(finals.max()),
            median_final_error_m=math.nan if empty else float(np.median(finals)),
            worst_convergence_time_s=math.nan if empty else float(times.max()),
            median_convergence_time_s=math.nan if empty else float(np.median(times)),
            saturated_runs=sum(f["saturated_ticks"] > 0 for f in finished),
            peak_link_speed_rad_s=peak("peak_link_speed_rad_s"),
            peak_motor_speed_rad_s=peak("peak_motor_speed_rad_s"),
            final_errors_m=finals.tolist(),
            convergence_times_s=times.tolist(),
            start_offsets_m=[_python(r.start_offset_m) for r in runs],
            tcp_penetrations=sum(bool(r.tcp_penetrated) for r in runs),
            link_collisions=sum(bool(r.link_collision) for r in runs),
            min_tcp_clearance_m=float(min(tcp)) if tcp else None,
            min_link_clearance_m=float(min(link)) if link else None,
            link_collisions_by_link=by_link,
            runs=list(runs),
        )

    def _own(self) -> Iterator[str]:
        return (f.name for f in dataclasses.fields(self) if f.name != "extra")

    def to_dict(self) -> dict:
        """The summary's JSON keys and values, then :attr:`extra`'s."""
        out = {}
        measured = self.min_tcp_clearance_m is not None or bool(self.collision)
        for name in self._own():
            if name in OBSTACLE_SUMMARY_FIELDS and not measured:
                continue
            value = getattr(self, name)
            if name == "statuses" and not measured and not value.get("collision"):
                value = {k: v for k, v in value.items() if k != "collision"}
            out[name] = [r.to_dict() for r in value] if name == "runs" else _python(value)
        return {**out, **self.extra}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RandomStartSummary:
        """The summary of a summary file's JSON (non-finite strings read as floats).

        Keys that are not fields go to :attr:`extra`; a missing field is an error.
        """
        from seds_drake.core.jsonio import restore_nonfinite

        data = restore_nonfinite(dict(data))
        fields = [f for f in dataclasses.fields(cls) if f.name != "extra"]
        names = [f.name for f in fields if f.name in data or f.name == "runs"]
        missing = [
            f.name for f in fields
            if f.name not in data and f.default is dataclasses.MISSING
            and f.default_factory is dataclasses.MISSING
        ] + ([] if "runs" in data else ["runs"])
        if missing:
            raise ValueError(f"not a random-start summary: missing {missing}")
        kwargs = {n: data[n] for n in names}
        kwargs["runs"] = [RandomStartRun.from_dict(r) for r in data["runs"]]
        extra = {k: v for k, v in data.items() if k not in kwargs}
        return cls(**kwargs, extra=extra)

    def __getitem__(self, name: str) -> Any:
        if name == "runs":
            return [r.to_dict() for r in self.runs]
        if name in self.extra:
            return self.extra[name]
        if name != "extra" and name in {f.name for f in dataclasses.fields(self)}:
            return _python(getattr(self, name))
        raise KeyError(name)

    def get(self, name: str, default: Any = None) -> Any:
        """``self[name]``, or ``default`` for a key the summary does not have."""
        try:
            return self[name]
        except KeyError:
            return default
