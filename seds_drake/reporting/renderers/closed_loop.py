"""Renderers of the closed-loop commands' JSON: ``demo``, ``scenario`` and ``steady-state``
(:mod:`seds_drake.diagrams.scenarios`, :mod:`seds_drake.diagrams.studies`)."""

from __future__ import annotations

import re

from seds_drake.core.provenance import PROVENANCE_KEYS
from seds_drake.reporting.renderers.base import (
    Section,
    finite_time,
    in_order,
    non_empty,
    scaled,
)
from seds_drake.reporting.result_tables import (
    cell,
    key_values,
    label,
    table,
)

_RUN_LABELS = {
    "fast_velocity_only": "velocity reference only",
    "fast_all": "velocity + acceleration + jerk",
    "fast_snap": "+ snap",
}


def _run_name(name: str) -> str:
    return f"{_RUN_LABELS[name]} (`{name}`)" if name in _RUN_LABELS else f"`{name}`"


_DEMO_SUMMARY = ("demonstrations", "raw samples", "training tuples", "model",
                 "rollouts converged", "training")


#: The unit suffixes of the joint RMS error keys (metrics.json); files written before the
#: keys carried their units have the bare ``joint_<order>_rms_error`` (same units).
_JOINT_ERROR_UNITS = {"velocity": "rad_s", "acceleration": "rad_s2", "jerk": "rad_s3"}


def _joint_error(metrics: dict, name: str):
    """A run's joint RMS error of one order, rad/s^k, under its new or its older key."""
    key = f"joint_{name}_rms_error"
    return metrics.get(f"{key}_{_JOINT_ERROR_UNITS[name]}", metrics.get(key))


def render_demo(data: dict) -> Section:
    runs = data.get("scenarios", {})
    rows = []
    for name in in_order(runs, list(_RUN_LABELS)):
        m = runs[name]
        thesis = m.get("thesis") or {}
        rows.append([
            _run_name(name),
            m.get("peak_tcp_speed_m_s"),
            thesis.get("peak_tcp_speed_m_s"),
            scaled(m.get("overshoot_m"), 1e3),
            scaled(m.get("final_error_m"), 1e2),
            *(_joint_error(m, name) for name in ("velocity", "acceleration", "jerk")),
        ])
    head = [
        "run (scale 5)", "peak TCP speed [m/s]", "thesis [m/s]", "overshoot x / y / z [mm]",
        "final error [cm]", "joint velocity RMS error [rad/s]",
        "joint acceleration RMS error [rad/s²]", "joint jerk RMS error [rad/s³]",
    ]
    summary = data.get("summary", {})
    pairs = []
    for key in in_order(summary, _DEMO_SUMMARY):
        value = summary[key]
        if isinstance(value, dict):
            pairs += [(f"{key}: {label(k)}", v) for k, v in value.items()]
        else:
            pairs.append((key, value))
    return Section(
        "Main job (`seds-drake demo`)",
        "SEDS trained on the built-in synthetic demonstrations drives the simulated 5-DoF "
        "elastic arm at five times the demonstrated speed, with the velocity reference only, "
        "with velocity, acceleration and jerk, and with snap added (thesis 5.3.2-5.3.3). The "
        "joint errors are the measured joint signals minus the full references (thesis "
        "Fig. 5.9); the thesis's values were measured on the real robot.",
        non_empty(table(head, rows) if rows else "", key_values(pairs) if pairs else ""),
    )


_EVENT = re.compile(r"event(\d+)_(\w+?)_(peak_error_m|recovery_time_s)$")


def _events(m: dict) -> str | None:
    found: dict[tuple[int, str], dict[str, float]] = {}
    for key, value in m.items():
        match = _EVENT.match(key)
        if match:
            found.setdefault((int(match[1]), match[2]), {})[match[3]] = value
    if not found:
        return None
    parts = []
    for (k, kind), v in sorted(found.items()):
        peak = v.get("peak_error_m")
        back = v.get("recovery_time_s")
        text = f"event {k} ({kind}): peak {cell(scaled(peak, 1e2))} cm"
        if back is not None:
            text += f", back in {cell(back)} s"
        parts.append(text)
    return "; ".join(parts)


def _thesis_text(thesis: dict) -> str | None:
    items = [(k, v) for k, v in thesis.items() if k != "peak_tcp_speed_m_s"]
    return "; ".join(f"{label(k)} {cell(v)}" for k, v in items) or None


def render_scenario(data: dict) -> Section:
    runs = {k: v for k, v in data.items() if k not in PROVENANCE_KEYS and isinstance(v, dict)}
    rows = []
    for name, m in runs.items():
        thesis = m.get("thesis") or {}
        orientation = None
        if "orientation_start_error_deg" in m:
            orientation = (f"{cell(m['orientation_start_error_deg'])} → "
                           f"{cell(m.get('orientation_final_error_deg'))}")
        rows.append({
            "scenario": f"`{name}`",
            "peak TCP speed [m/s]": m.get("peak_tcp_speed_m_s"),
            "thesis peak [m/s]": thesis.get("peak_tcp_speed_m_s"),
            "final error [cm]": scaled(m.get("final_error_m"), 1e2),
            "convergence time [s]": finite_time(m.get("convergence_time_s")),
            "overshoot x / y / z [mm]": scaled(m.get("overshoot_m"), 1e3),
            "max acceleration ref. [m/s²]": m.get("max_acceleration_reference"),
            "max jerk ref. [m/s³]": m.get("max_jerk_reference"),
            "max snap ref. [m/s⁴]": m.get("max_snap_reference"),
            "events: peak distance, back within tolerance": _events(m),
            "orientation error start → end [deg]": orientation,
            "grasp closed at [s]": finite_time(m.get("grasp_closed_time_s")),
            "finite": m.get("finite"),
            "thesis, other": _thesis_text(thesis),
        })
    columns = [c for c in (rows[0] if rows else {})
               if any(r[c] is not None for r in rows)]
    if rows and all(r.get("finite") is True for r in rows):
        columns.remove("finite")
    body = table(columns, [[r[c] for c in columns] for r in rows]) if rows else ""
    return Section(
        "Closed-loop scenarios (thesis 5.3)",
        "The thesis's experiments on the simulated elastic arm driven by one SEDS model: "
        "peak TCP speed, distance to the target at the end, when the hand comes within the "
        "convergence tolerance for good, and for each event (target move or push) the "
        "largest distance from the target after it and how long until the hand is back "
        "within a quarter of the tolerance.",
        non_empty(body),
    )


def render_steady_state(data: dict) -> Section:
    rows = data.get("rows", [])
    references = list(dict.fromkeys(r.get("reference") for r in rows))
    scales = list(dict.fromkeys(r.get("scale") for r in rows))
    error = {(r.get("scale"), r.get("reference")): r.get("steady_state_error_m") for r in rows}
    body = table(
        ["scale", *(f"{ref} [cm]" for ref in references)],
        [[s, *(scaled(error.get((s, ref)), 1e2) for ref in references)] for s in scales],
    )
    bad = [r for r in rows if r.get("finite") is False]
    note = (f"{len(bad)} run(s) ended with non-finite signals." if bad else "")
    friction = data.get("friction")
    return Section(
        "Steady-state error against the scale (thesis Table 5.1)",
        "Distance to the target at the end of each run, per motion-generator scale and set "
        "of references, with unmodelled link friction"
        + (f" at {cell(friction)}× the per-joint defaults" if friction is not None else "")
        + ".",
        non_empty(body, note),
    )
