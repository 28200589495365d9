"""Renderer of the random-start study's summary (``seds-drake random-starts``), over the
fields of :class:`~seds_drake.studies.random_start_records.RandomStartSummary`."""

from __future__ import annotations

import math
import shlex
from pathlib import PurePosixPath

from seds_drake.reporting.renderers.base import Section, and_list, in_order, non_empty
from seds_drake.reporting.renderers.obstacles import obstacle_blocks
from seds_drake.reporting.result_tables import cell, is_number, quantile, table
from seds_drake.studies.random_start_records import (
    RANDOM_START_STATUSES,
    STOPPED_BY_LIMIT,
    status_key,
)

#: The outcomes whose runs older summaries list (with their reasons), in the page's order.
_LISTED_ORDER = ("diverged", "unreachable", "joint limit", "velocity limit", "not converged",
                 "collision")


def render_random_starts(data: dict) -> Section:
    """The outcomes, the spread of final errors and convergence times, and every failed run."""
    n = data.get("n_runs")
    # The runs' records (RandomStartRun.to_dict); older or partial files may lack fields.
    runs = data.get("runs")
    if not (isinstance(runs, list) and runs and all(isinstance(r, dict) for r in runs)):
        runs = None
    if runs is not None:
        statuses = [r.get("status") for r in runs]
        order = in_order(dict.fromkeys(statuses), RANDOM_START_STATUSES[:2])
        counts = {s: statuses.count(s) for s in order}
    else:
        counts = {"converged": data.get("converged")}
        for status in ("diverged", "unreachable"):
            if isinstance(data.get(status), list):
                counts[status] = len(data[status])
    for status in ("converged", *STOPPED_BY_LIMIT, "unreachable"):
        counts.setdefault(status, 0)  # the outcomes the study's bar names, shown even when 0
    blocks = [table(["runs", *counts], [[n, *counts.values()]])]
    quant = []
    for key, name, factor in (("final_errors_m", "final error [cm]", 1e2),
                              ("convergence_times_s", "convergence time [s]", 1.0)):
        values = [v * factor for v in data.get(key, []) if is_number(v) and math.isfinite(v)]
        if values:
            quant.append([name, len(values), quantile(values, 0.5), quantile(values, 0.9),
                          max(values)])
    if quant:
        blocks.append(table(["", "finite runs", "median", "90 %", "worst"], quant))
    if runs is not None:
        blocks += _peaks(runs)
    # The reasons: in each run's record, or in the lists per outcome (older files).
    listed = {}
    for key in (status_key(s) for s in _LISTED_ORDER):
        for r in data.get(key) or []:
            if isinstance(r, dict):
                listed[r.get("index")] = (key.replace("_", " "), r.get("reason"))
    if runs is not None:
        failed = [[r.get("index"), r.get("status"),
                   r.get("reason") or listed.get(r.get("index"), (None, None))[1]]
                  for r in runs if r.get("status") != "converged"]
    else:
        failed = [[index, status, reason] for index, (status, reason) in listed.items()]
    blocks += _certificate(data.get("reference_certificate"))
    if failed:
        blocks.append(table(["run", "status", "reason"], failed))
    blocks += _pictures(data.get("command"), data.get("scale"))
    blocks += obstacle_blocks(data, *_picture_folder(data.get("command"), data.get("scale")))
    scale = data.get("scale")
    speed = data.get("max_speed_m_s")
    duration = data.get("duration_s")
    setting = []
    if is_number(speed):
        setting.append(f"the TCP speed limited to {cell(speed)} m/s")
    joint_speed = data.get("joint_speed_fraction")
    for key, what, unit in (("max_acceleration_m_s2", "its frozen acceleration", "m/s^2"),
                            ("max_jerk_m_s3", "its frozen jerk", "m/s^3")):
        if is_number(data.get(key)):
            setting.append(f"{what} bounded by {cell(data[key])} {unit}")
    if is_number(joint_speed):
        setting.append(f"the joint speeds to {cell(joint_speed)} of their limits")
    if is_number(data.get("temperature")):
        setting.append(f"the model's gating temperature {cell(data['temperature'])}")
    if is_number(duration):
        setting.append(f"{cell(duration)} s simulated per run")
    return Section(
        "Reaching from random starts" + (f" at scale {cell(scale)}" if is_number(scale) else "")
        + (" around obstacles" if data.get("obstacles") else ""),
        "Closed-loop reaches from random start positions in the box of the demonstrations' "
        "starts (the arm's configuration by inverse kinematics), with all references"
        + (", " + and_list(setting) if setting else "")
        + ". A run converges when it ends within the convergence tolerance of the target; "
        "every other run is listed with its reason.",
        non_empty(*blocks),
    )


#: The per-run peaks the page shows: (record key, row name, per joint as a ratio to the limit).
_PEAKS = (
    ("peak_reference_speed_m_s", "TCP reference speed [m/s]", False),
    ("peak_reference_acceleration_m_s2", "TCP reference acceleration [m/s^2]", False),
    ("peak_reference_jerk_m_s3", "TCP reference jerk [m/s^3]", False),
    ("peak_link_speed_rad_s", "link speed / its URDF limit", True),
    ("peak_motor_speed_rad_s", "motor speed / its URDF limit", True),
    ("peak_motor_velocity_reference_rad_s", "motor velocity reference / the limit", True),
)


def _peaks(runs: list) -> list[str]:
    """Median, 90 % and worst over the finished runs of each run's peak (records that have it)."""
    rows = []
    for key, name, per_joint in _PEAKS:
        values = []
        for r in runs:
            limits = r.get("limits") if isinstance(r.get("limits"), dict) else {}
            value = r.get(key, limits.get(key))
            if per_joint:
                bound = limits.get("velocity_limits_rad_s")
                if not (isinstance(value, list) and isinstance(bound, list)
                        and len(value) == len(bound) and all(map(is_number, value + bound))):
                    continue
                value = max(v / b for v, b in zip(value, bound, strict=True))
            if is_number(value) and math.isfinite(value):
                values.append(value)
        if values:
            rows.append([name, len(values), quantile(values, 0.5), quantile(values, 0.9),
                         max(values)])
    saturated = [r["limits"].get("saturated_ticks") for r in runs
                 if isinstance(r.get("limits"), dict)]
    if not rows:
        return []
    blocks = [table(["peak per run", "runs", "median", "90 %", "worst"], rows)]
    if saturated:
        blocks.append(f"Runs with a saturated tick: {sum(1 for t in saturated if t)} of "
                      f"{len(saturated)} finished.")
    return blocks


def _certificate(certificate) -> list[str]:
    """The largest exact reference over the start box's sample states, against its bounds."""
    if not isinstance(certificate, dict) or not is_number(certificate.get("samples")):
        return []
    within = certificate.get("within_bounds") or {}
    parts = []
    for key, name, unit in (("speed_m_s", "speed", "m/s"),
                            ("acceleration_m_s2", "acceleration", "m/s^2"),
                            ("jerk_m_s3", "jerk", "m/s^3")):
        if is_number(certificate.get(key)):
            verdict = ("" if key not in within
                       else " (within its bound)" if within[key] else " (above its bound)")
            parts.append(f"{name} {cell(certificate[key])} {unit}{verdict}")
    return [f"The runs' reference over {cell(certificate['samples'])} states of the start box "
            f"and the target: largest exact {and_list(parts)}."]


def _picture_folder(command, scale) -> tuple:
    """(folder relative to ``docs/``, the --out stem, a label) of the pictures, or Nones."""
    if not isinstance(command, str):
        return None, "", ""
    try:
        words = shlex.split(command)
    except ValueError:
        return None, "", ""

    def option(name):
        i = words.index(name) if name in words else -1
        return PurePosixPath(words[i + 1]) if 0 <= i < len(words) - 1 else None

    out = option("--out")
    if out is None:
        return None, "", ""
    folder = option("--images") or out.parent
    if folder.parts[:1] == ("docs",):
        folder = PurePosixPath(*folder.parts[1:])
    return folder, out.stem, f"scale {scale:g}" if is_number(scale) else out.stem


def _pictures(command, scale) -> list[str]:
    """Links to the pictures ``random-starts`` wrote (``--images``, else beside ``--out``),
    relative to ``docs/``, where the page is written."""
    if not isinstance(command, str):
        return []
    try:
        words = shlex.split(command)
    except ValueError:
        return []

    def option(name):
        i = words.index(name) if name in words else -1
        return PurePosixPath(words[i + 1]) if 0 <= i < len(words) - 1 else None

    out = option("--out")
    if out is None:
        return []
    folder = option("--images") or out.parent
    if folder.parts[:1] == ("docs",):
        folder = PurePosixPath(*folder.parts[1:])
    label = f"scale {scale:g}" if is_number(scale) else out.stem
    names = (("starts", "start positions by outcome"), ("final_error", "final errors"),
             ("convergence_time", "convergence times"))
    return [" ".join(f"![{label}: {what}]({folder / f'{out.stem}_{name}.png'})"
                     for name, what in names)]


def _policy(data: dict) -> str:
    """The run settings that tell the studies apart, in a few words."""
    parts = []
    speed = data.get("max_speed_m_s")
    parts.append(f"TCP {cell(speed)} m/s" if is_number(speed) else "no TCP limit")
    for key, unit in (("max_acceleration_m_s2", "m/s^2"), ("max_jerk_m_s3", "m/s^3")):
        if is_number(data.get(key)):
            parts.append(f"{cell(data[key])} {unit}")
    parts.append(f"beta {cell(data['temperature'])}" if is_number(data.get("temperature"))
                 else "beta of the model")
    pull = data.get("null_space_max_speed_rad_s")
    parts.append(f"pull {cell(pull)} rad/s" if is_number(pull) else "linear pull")
    if data.get("null_space_posture"):
        parts.append(f"posture {data['null_space_posture']}")
    # a study from before the floor was an option ran with 0.01
    parts.append(f"weight floor {cell(data.get('joint_limit_weight_floor', 0.01))}")
    if is_number(data.get("obstacle_speed_m_s")):
        parts.append(f"{cell(data['obstacle_speed_m_s'])} m/s at an obstacle")
    return ", ".join(parts)


def _worst_ratio(runs: list, key: str) -> float | None:
    ratios = []
    for r in runs:
        limits = r.get("limits") if isinstance(r.get("limits"), dict) else {}
        value, bound = limits.get(key), limits.get("velocity_limits_rad_s")
        if isinstance(value, list) and isinstance(bound, list) and len(value) == len(bound):
            ratios.append(max(v / b for v, b in zip(value, bound, strict=True)))
    return max(ratios) if ratios else None


def _scene(data: dict) -> str:
    """"free", or the obstacles' scenario name (from the command), else "obstacles"."""
    if not data.get("obstacles"):
        return "free"
    words = shlex.split(data["command"]) if isinstance(data.get("command"), str) else []
    if "--scenario-name" in words[:-1]:
        return words[words.index("--scenario-name") + 1]
    return "obstacles"


def _time_quantile(times: list, q: float):
    """The q-quantile of the times, or "not reached" where it falls on runs that never did."""
    if not times:
        return None
    value = quantile(times, q)
    return value if math.isfinite(value) else "not reached"


def render_random_start_comparison(studies: list[tuple[str, dict]]) -> Section:
    """One row per random-start study (file name, summary): the outcomes and the peaks."""
    rows = []
    for name, data in studies:
        runs = [r for r in data.get("runs") or [] if isinstance(r, dict)]
        times = [r["convergence_time_s"] if r.get("status") == "converged"
                 and is_number(r.get("convergence_time_s")) else math.inf for r in runs]
        statuses = data.get("statuses") or {}
        failed = ", ".join(f"{count} {status}" for status, count in statuses.items()
                           if status != "converged" and count)
        peak = {key: max((r[key] for r in runs if is_number(r.get(key))), default=None)
                for key in ("peak_reference_acceleration_m_s2", "peak_reference_jerk_m_s3")}
        saturated = sum(1 for r in runs if isinstance(r.get("limits"), dict)
                        and r["limits"].get("saturated_ticks"))
        scene = _scene(data)
        rows.append([f"`{name}`", cell(data.get("scale")), scene, _policy(data),
                     f"{data.get('converged')}/{data.get('n_runs')}", failed or "-",
                     _time_quantile(times, 0.5), _time_quantile(times, 0.9),
                     _worst_ratio(runs, "peak_link_speed_rad_s"),
                     _worst_ratio(runs, "peak_motor_speed_rad_s"), saturated,
                     peak["peak_reference_acceleration_m_s2"], peak["peak_reference_jerk_m_s3"],
                     data.get("tcp_penetrations", "-")])
    header = ["study", "scale", "scene", "policy", "within 5 mm", "other outcomes",
              "median time [s]", "90 % time [s]", "worst link speed / limit",
              "worst motor speed / limit", "runs with a saturated tick",
              "worst TCP reference acceleration [m/s^2]", "worst TCP reference jerk [m/s^3]",
              "TCP penetrations"]
    return Section(
        "Reaching from random starts: the studies side by side",
        "Every random-start study of this page in one table, with its policy (the TCP speed "
        "limit and the frozen acceleration and jerk bounds, the model's gating temperature "
        "beta, the null-space pull's saturation, the posture target, the joint-limit weights' "
        "floor and, with obstacles, the speed limit on a grown surface). The times count a run "
        "that did not reach 5 mm as infinite; the speeds are each run's peak over its URDF "
        "limit, the worst joint; the reference peaks are the largest of any run.",
        [table(header, rows)],
    )
