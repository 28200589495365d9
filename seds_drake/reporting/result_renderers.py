"""One renderer per kind of result: what the results page shows of a bench's or a command's JSON.

Each renderer takes the JSON object (or, for ``sweep``, the list of JSON-lines
records) and returns a :class:`Section`: a title, a sentence on what the
result measures, and markdown blocks.  A renderer shows the keys it knows
and ignores the others, so a later version of a command that adds keys still
renders.  Benchmark tables lead with the ratios measured side by side in one
run (against the bare plant, the numpy path, the pydrake calls); the absolute
times after them hold for the machine named under the table.
"""

from __future__ import annotations

import math
import re
import shlex
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import PurePosixPath
from typing import Any

from seds_drake.core.provenance import PROVENANCE_KEYS
from seds_drake.reporting.result_tables import (
    cell,
    generic_blocks,
    is_number,
    is_scalar,
    is_table,
    key_values,
    label,
    quantile,
    records_table,
    table,
)


def is_sweep_cell(record: dict) -> bool:
    """Whether a record is a finished cell of :func:`~seds_drake.studies.sweep.run_sweep`."""
    return all(k in record for k in ("n_components", "alpha", "mse", "dtw", "direction_error"))


@dataclass
class Section:
    """What a renderer makes of one result: a title, a sentence on what it measures, blocks."""

    title: str
    what: str
    blocks: list[str]


def _settings(data: dict, skip: Iterable[str] = ()) -> str:
    """The top-level scalars of a result (its settings), as one line."""
    skip = set(skip) | set(PROVENANCE_KEYS) | {"topic"}
    items = [
        f"{label(k)} {cell(v)}"
        for k, v in data.items()
        if k not in skip
        and (is_scalar(v) or isinstance(v, list) and len(v) <= 6 and all(map(is_scalar, v)))
    ]
    return ("Settings: " + "; ".join(items) + ".") if items else ""


def _blocks(*items: str) -> list[str]:
    return [b for b in items if b]


def _option(data: dict, name: str, default: str) -> str:
    """The value of ``--name`` in the result's command line, or ``default``."""
    try:
        words = shlex.split(str(data.get("command") or ""))
    except ValueError:
        return default
    for i, word in enumerate(words[:-1]):
        if word == name:
            return words[i + 1]
        if word.startswith(name + "="):
            return word.split("=", 1)[1]
    return default


def _ratio(a: Any, b: Any) -> float | None:
    if is_number(a) and is_number(b) and b != 0:
        return a / b
    return None


def _bench_reaching(data: dict) -> Section:
    cases = data.get("cases", {})
    rows = []
    for name, case in cases.items():
        variants = {k: v for k, v in case.items() if isinstance(v, dict) and "wall_s" in v}
        if not variants and "wall_s" in case:
            variants = {"": case}
        row: dict[str, Any] = {"case": name}
        if "n_dof" in case:
            row["DoF"] = case["n_dof"]
        for v, m in variants.items():
            if "ratio_to_bare_plant" in m:
                row[f"{v} ÷ bare plant".lstrip()] = m["ratio_to_bare_plant"]
        for v, m in variants.items():
            if "real_time_factor" in m:
                row[f"{v} real-time factor".lstrip()] = m["real_time_factor"]
        if "bare_plant_wall_s" in case:
            row["bare plant wall [s]"] = case["bare_plant_wall_s"]
        for v, m in variants.items():
            row[f"{v} wall [s]".lstrip()] = m["wall_s"]
        rows.append(row)
    heads = {k: k for r in rows for k in r}
    blocks = [_settings(data)]
    if rows:
        blocks.append(records_table(rows, labels=heads))
    latency = data.get("step_latency")
    if isinstance(latency, list) and latency:
        lead = [k for k in latency[0] if not k.endswith("_us")]
        labels = {k: label(k).replace(" over ", " ÷ ") for r in latency for k in r}
        blocks.append(
            "Per controller step, against one evaluation of the bare plant's derivatives "
            "measured in the same run:\n\n" + records_table(latency, labels=labels, lead=lead)
        )
    parts = data.get("loop_parts")
    if isinstance(parts, dict) and parts:
        blocks.append("Loop parts:\n\n" + key_values((label(k), v) for k, v in parts.items()))
    profile = data.get("profile")
    if isinstance(profile, dict) and profile:
        blocks.append(
            "Where the time goes (share of the profiled self time):\n\n"
            + table(["part", "share [%]"], [[k, 100 * v] for k, v in profile.items()])
        )
    return Section(
        "Reaching diagram: speed",
        "Wall time of the whole reaching diagram (controller chain at 1 kHz, scale 5) for "
        "each case, best of the repeats. Where the bench runs the bare plant (the links "
        "without motors or controller) in the same process, the ratios to it lead: they "
        "carry over between machines; the real-time factor is simulated time over wall "
        "time on the machine named below.",
        _blocks(*blocks),
    )


_SEDS_LABELS = {
    "v_us": "v [us]",
    "vaj_us": "v,a,j [us]",
    "vajs_us": "v,a,j,s [us]",
    "vaj_numpy_us": "v,a,j numpy path [us]",
    "batch_v_pts_per_s": "batch v [pts/s]",
    "batch_vaj_pts_per_s": "batch v,a,j [pts/s]",
    "diagram_set_input_us": "SedsSystem: set input [us]",
    "diagram_jerk_us": "SedsSystem: + jerk [us]",
    "diagram_all_four_us": "SedsSystem: + all four [us]",
    "numpy_over_compiled": "numpy path ÷ compiled (v,a,j)",
}


def _bench_seds(data: dict) -> Section:
    rows = []
    for r in data.get("rows", []):
        row = dict(r)
        ratio = _ratio(r.get("vaj_numpy_us"), r.get("vaj_us"))
        if ratio is not None:
            row = {"K": r.get("K"), "d": r.get("d"), "numpy_over_compiled": ratio, **row}
        rows.append(row)
    return Section(
        "SEDS evaluation",
        "Cost of the analytic derivatives along the flow (4.21)-(4.32) at one point "
        "(median of the repeats), throughput on a batch, and one SedsSystem output in a "
        "Diagram after an input change; random stable models. The numpy path is the "
        "reference implementation the compiled kernel replaces.",
        _blocks(_settings(data), records_table(rows, labels=_SEDS_LABELS)),
    )


def _bench_quatds(data: dict) -> Section:
    labels = {
        "dtw_446_deg": "DTW (4.46) [deg]",
        "angular_velocity_us": "angular_velocity [us]",
        "system_eval_us": "QuatDsSystem Eval [us]",
        "K": "K",
    }
    return Section(
        "QuatDS",
        "QuatDS (4.38)-(4.43) fitted on the position+orientation tasks: fit time, end "
        "errors of rollouts from the demonstrations' and from random starts, DTW, and the "
        "cost of one angular-velocity call and of one QuatDSSystem Eval.",
        _blocks(_settings(data), records_table(data.get("rows", []), labels=labels)),
    )


def _bench_dynamics(data: dict) -> Section:
    blocks = [_settings(data, skip=("us_per_call",))]
    for arm, what in data.get("us_per_call", {}).items():
        rows = []
        for name, times in what.items():
            row: dict[str, Any] = {"quantity": name}
            for baseline in ("pydrake", "numpy"):
                ratio = _ratio(times.get(baseline), times.get("method"))
                if ratio is not None:
                    row[f"{baseline} ÷ method"] = ratio
            row.update({f"{k} [us]": v for k, v in times.items()})
            rows.append(row)
        heads = {k: k for r in rows for k in r}
        blocks.append(f"{arm.replace('dof', '-DoF')} arm:\n\n" + records_table(rows, labels=heads))
    return Section(
        "Chain dynamics",
        "Cost per call of the compiled serial-chain dynamics (mass matrix, bias term, "
        "gravity, inverse dynamics) against the pydrake calls they replace and the numpy "
        "reference, measured side by side; `method` is the public ChainDynamics method, "
        "`kernel` the compiled kernel called from Python, `in njit` from compiled code.",
        _blocks(*blocks),
    )


def _bench_esp(data: dict) -> Section:
    rows = []
    for name, s in data.get("scenarios", {}).items():
        row: dict[str, Any] = {"scenario": name}
        if "real_time_factor" in s:
            row["real_time_factor"] = s["real_time_factor"]
        row.update(s)
        rows.append(row)
    blocks = [_settings(data, skip=("scenarios", "where_the_time_goes"))]
    if rows:
        blocks.append(records_table(rows))
    parts = data.get("where_the_time_goes")
    if isinstance(parts, dict) and parts:
        blocks.append("Where the time goes (per call):\n\n" + key_values(parts.items()))
    return Section(
        "ESP control of the elastic arm" + (f" ({data['n_dof']}-DoF)" if "n_dof" in data else ""),
        "Holding, tracking and velocity-mode runs of the elastic-joint arm under the ESP "
        "controller (2.8)-(2.10): real-time factor (simulated over wall time), tracking "
        "error, and the largest difference to a run with a quarter of the step; then the "
        "cost of each part, with the plant-only simulation as the yardstick.",
        _blocks(*blocks),
    )


def _bench_mapping(data: dict) -> Section:
    numpy_t = data.get("us_per_call_numpy", {})
    compiled = data.get("us_per_call_compiled", {})
    rows = []
    for name in dict.fromkeys([*numpy_t, *compiled]):
        rows.append({
            "part": name,
            "numpy ÷ compiled": _ratio(numpy_t.get(name), compiled.get(name)),
            "numpy [us]": numpy_t.get(name),
            "compiled [us]": compiled.get(name),
        })
    heads = {k: k for r in rows for k in r}
    skip = ("us_per_call_numpy", "us_per_call_compiled", "us_per_call_other")
    blocks = [_settings(data, skip=skip)]
    if rows:
        blocks.append(records_table(rows, labels=heads))
    other = data.get("us_per_call_other")
    if isinstance(other, dict) and other:
        blocks.append("Other methods, for scale:\n\n"
                      + key_values((f"{k} [us]", v) for k, v in other.items()))
    what = (f" ({data['n_dof']}-DoF, {data.get('task', 'position')} task, orders "
            f"1-{data.get('max_order', '?')})" if "n_dof" in data else "")
    return Section(
        "Jacobian reference mapping" + what,
        "Cost per call of the reference mapping (5.1)-(5.5) with its Jacobian derivatives, "
        "numpy path against the compiled kernels measured side by side in one run.",
        _blocks(*blocks),
    )


def _bench_training(data: dict) -> Section:
    blocks = [_settings(data)]
    for key, value in data.items():
        if isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            caption = "" if key == "rows" else f"`{key}`:\n\n"
            blocks.append(caption + records_table(value))
        elif is_table(value):
            rows = [{key: name, **row} for name, row in value.items()]
            blocks.append(f"`{key}`:\n\n" + records_table(rows))
    ks = [r.get("n_components") for r in data.get("rows", []) if isinstance(r, dict)]
    ks = [str(k) for k in dict.fromkeys(ks) if k is not None]
    return Section(
        "SEDS training" + (f" (K = {', '.join(ks)})" if ks else ""),
        "Constrained SEDS training (4.17), (4.33)-(4.37) per number of Gaussians K and "
        "solver: time, objective and training velocity MSE against the start, the "
        "stability margin and how the solver ended.",
        _blocks(*blocks),
    )


_RUN_LABELS = {
    "fast_velocity_only": "velocity reference only",
    "fast_all": "velocity + acceleration + jerk",
    "fast_snap": "+ snap",
}


def _run_name(name: str) -> str:
    return f"{_RUN_LABELS[name]} (`{name}`)" if name in _RUN_LABELS else f"`{name}`"


def _scaled(value: Any, factor: float) -> Any:
    if is_number(value):
        return value * factor
    if isinstance(value, list):
        return [_scaled(v, factor) for v in value]
    return value


def _finite_time(value: Any) -> Any:
    return value if is_number(value) and math.isfinite(value) else None


def _in_order(names: Iterable[str], first: Sequence[str]) -> list[str]:
    names = list(names)
    return [n for n in first if n in names] + [n for n in names if n not in first]


#: The demo's summary lines in the order the demo makes them.
_DEMO_SUMMARY = ("demonstrations", "raw samples", "training tuples", "model",
                 "rollouts converged", "training")


def _demo(data: dict) -> Section:
    runs = data.get("scenarios", {})
    rows = []
    for name in _in_order(runs, list(_RUN_LABELS)):
        m = runs[name]
        thesis = m.get("thesis") or {}
        rows.append([
            _run_name(name),
            m.get("peak_tcp_speed_m_s"),
            thesis.get("peak_tcp_speed_m_s"),
            _scaled(m.get("overshoot_m"), 1e3),
            _scaled(m.get("final_error_m"), 1e2),
            m.get("joint_velocity_rms_error"),
            m.get("joint_acceleration_rms_error"),
            m.get("joint_jerk_rms_error"),
        ])
    head = [
        "run (scale 5)", "peak TCP speed [m/s]", "thesis [m/s]", "overshoot x / y / z [mm]",
        "final error [cm]", "joint velocity RMS error [rad/s]",
        "joint acceleration RMS error [rad/s²]", "joint jerk RMS error [rad/s³]",
    ]
    summary = data.get("summary", {})
    pairs = []
    for key in _in_order(summary, _DEMO_SUMMARY):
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
        _blocks(table(head, rows) if rows else "", key_values(pairs) if pairs else ""),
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
        text = f"event {k} ({kind}): peak {cell(_scaled(peak, 1e2))} cm"
        if back is not None:
            text += f", back in {cell(back)} s"
        parts.append(text)
    return "; ".join(parts)


def _thesis_text(thesis: dict) -> str | None:
    items = [(k, v) for k, v in thesis.items() if k != "peak_tcp_speed_m_s"]
    return "; ".join(f"{label(k)} {cell(v)}" for k, v in items) or None


def _scenario(data: dict) -> Section:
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
            "final error [cm]": _scaled(m.get("final_error_m"), 1e2),
            "convergence time [s]": _finite_time(m.get("convergence_time_s")),
            "overshoot x / y / z [mm]": _scaled(m.get("overshoot_m"), 1e3),
            "max acceleration ref. [m/s²]": m.get("max_acceleration_reference"),
            "max jerk ref. [m/s³]": m.get("max_jerk_reference"),
            "max snap ref. [m/s⁴]": m.get("max_snap_reference"),
            "events: peak distance, back within tolerance": _events(m),
            "orientation error start → end [deg]": orientation,
            "grasp closed at [s]": _finite_time(m.get("grasp_closed_time_s")),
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
        _blocks(body),
    )


def _steady_state(data: dict) -> Section:
    rows = data.get("rows", [])
    references = list(dict.fromkeys(r.get("reference") for r in rows))
    scales = list(dict.fromkeys(r.get("scale") for r in rows))
    error = {(r.get("scale"), r.get("reference")): r.get("steady_state_error_m") for r in rows}
    body = table(
        ["scale", *(f"{ref} [cm]" for ref in references)],
        [[s, *(_scaled(error.get((s, ref)), 1e2) for ref in references)] for s in scales],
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
        _blocks(body, note),
    )


def _random_starts(data: dict) -> Section:
    n = data.get("n_runs")
    runs = data.get("runs")
    if isinstance(runs, list) and runs and all(isinstance(r, dict) for r in runs):
        statuses = [r.get("status") for r in runs]
        order = _in_order(dict.fromkeys(statuses), ("converged", "not converged"))
        counts = {s: statuses.count(s) for s in order}
    else:
        counts = {"converged": data.get("converged")}
        for status in ("diverged", "unreachable"):
            if isinstance(data.get(status), list):
                counts[status] = len(data[status])
    for status in ("converged", "diverged", "velocity limit", "unreachable"):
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
    # The reasons: in each run's record, or in the lists per outcome (older files).
    listed = {}
    for key in ("diverged", "unreachable", "joint_limit", "velocity_limit", "not_converged"):
        for r in data.get(key) or []:
            if isinstance(r, dict):
                listed[r.get("index")] = (key.replace("_", " "), r.get("reason"))
    if isinstance(runs, list) and runs and all(isinstance(r, dict) for r in runs):
        failed = [[r.get("index"), r.get("status"),
                   r.get("reason") or listed.get(r.get("index"), (None, None))[1]]
                  for r in runs if r.get("status") != "converged"]
    else:
        failed = [[index, status, reason] for index, (status, reason) in listed.items()]
    if failed:
        blocks.append(table(["run", "status", "reason"], failed))
    blocks += _pictures(data.get("command"), data.get("scale"))
    scale = data.get("scale")
    speed = data.get("max_speed_m_s")
    duration = data.get("duration_s")
    setting = []
    if is_number(speed):
        setting.append(f"the TCP speed limited to {cell(speed)} m/s")
    joint_speed = data.get("joint_speed_fraction")
    if is_number(joint_speed):
        setting.append(f"the joint speeds to {cell(joint_speed)} of their limits")
    if is_number(duration):
        setting.append(f"{cell(duration)} s simulated per run")
    return Section(
        "Reaching from random starts" + (f" at scale {cell(scale)}" if is_number(scale) else ""),
        "Closed-loop reaches from random start positions in the box of the demonstrations' "
        "starts (the arm's configuration by inverse kinematics), with all references"
        + (", " + _listed(setting) if setting else "")
        + ". A run converges when it ends within the convergence tolerance of the target; "
        "every other run is listed with its reason.",
        _blocks(*blocks),
    )


def _listed(parts: list[str]) -> str:
    """"a", "a and b", "a, b, and c"."""
    if len(parts) < 3:
        return " and ".join(parts)
    return ", ".join(parts[:-1]) + ", and " + parts[-1]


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


def sweep_rows(records: Sequence[dict]) -> tuple[list[str], list[list[str]]]:
    """Head and rows of the thesis's Table 4.1, as :func:`~seds_drake.studies.sweep.format_table`.

    Columns: MSE, DTW, Direction Error, Number of Gaussians, No Const., one
    indicator column per lower bound alpha, and training time (sum over
    restarts, seconds).
    """
    alphas = sorted({r["alpha"] for r in records if r["alpha"] is not None})
    head = ["MSE", "DTW", "Direction Error", "Number of Gaussians", "No Const."]
    head += [f"alpha={a:g}" for a in alphas] + ["Train time [s]"]
    rows = []
    ordered = sorted(records, key=lambda r: (r["n_components"],
                                             -1 if r["alpha"] is None else r["alpha"]))
    for r in ordered:
        row = [f"{r['mse']:.4g}", f"{r['dtw']:.5g}", f"{r['direction_error']:.4g}",
               str(r["n_components"]), "1" if r["alpha"] is None else "0"]
        row += ["1" if r["alpha"] == a else "0" for a in alphas]
        row.append(f"{r['train_time_s']:.1f}")
        rows.append(row)
    return head, rows


def _sweep(records: list[dict]) -> Section:
    groups: dict[tuple, list[dict]] = {}
    for r in records:
        if is_sweep_cell(r):
            setting = (r.get("data"), r.get("n_restarts"), r.get("solver"),
                       r.get("objective_kind"), r.get("max_iterations"))
            groups.setdefault(setting, []).append(r)
    blocks = []
    for (data, restarts, solver, objective, iterations), cells in groups.items():
        head, rows = sweep_rows(cells)
        caption = (f"Data `{data}`, best of {cell(restarts)} restart(s) per cell, solver "
                   f"{cell(solver)}, {cell(objective)} objective, {cell(iterations)} iterations:")
        body = "| " + " | ".join(head) + " |\n|" + "---:|" * len(head) + "\n"
        body += "\n".join("| " + " | ".join(row) + " |" for row in rows)
        blocks.append(f"{caption}\n\n{body}")
    return Section(
        "Hyperparameter sweep (thesis Table 4.1)",
        "SEDS trained over a grid of the number of Gaussians and the lower eigenvalue bound "
        "alpha (beta = 100 alpha), the best restart of each cell evaluated with MSE (4.44), "
        "DTW (4.46) of rollouts from the demonstrations' starts and direction error (4.45).",
        _blocks(*blocks),
    )


def _jerk_spikes(data: dict) -> Section:
    rows = []
    for name, value in data.items():
        if name in PROVENANCE_KEYS or not isinstance(value, dict):
            continue
        rows.append({"bounds": name, **{k: v for k, v in value.items()
                                        if not k.endswith("_per_gaussian")}})
    labels = {
        "acc_ratio": "acceleration ratio",
        "jerk_ratio": "jerk ratio",
        "worst_gaussian": "worst Gaussian",
        "train_velocity_mse": "training velocity MSE",
    }
    return Section(
        f"Jerk spikes with and without eigenvalue bounds, {_option(data, '--data', 'synthetic')} "
        "data (thesis 4.4)",
        "Largest max/min ratio of |acceleration| and |jerk| over a grid filling a cube "
        "around each Gaussian's mean, for a model trained without and one with the "
        "eigenvalue bounds (4.33)-(4.34); data, K and cube edge are in the command line, "
        "and the training velocity MSE says how well each model fits.",
        _blocks(records_table(rows, labels=labels)),
    )


_MAP_HEADS = {
    "speed": "|v|", "acceleration": "|a|", "jerk": "|j|", "mixture": "|j_A|",
    "transitions": "|j_h|", "transitions_first": "|j_h| first", "transitions_second":
    "|j_h| second", "limited_speed": "limited |v|", "limited_acceleration": "limited |a|",
    "limited_jerk": "limited |j|", "velocity": "|v|",
}


def _band(distance: Any) -> str:
    if not (isinstance(distance, list) and len(distance) == 2):
        return cell(distance)
    low, high = distance
    if high is None:
        return f"> {cell(100 * low)} cm"
    return f"{cell(100 * low)}-{cell(100 * high)} cm"


def _jerk_map(data: dict) -> Section:
    settings = _settings(data, skip=("plane", "max", "spikes", "by_data_distance",
                                     "on_demonstrations"))
    blocks = [settings]
    bands = data.get("by_data_distance", [])
    if bands:
        maps = [k for k in bands[0] if isinstance(bands[0][k], dict) and "max" in bands[0][k]]
        rows = [[_band(b.get("distance_m")), b.get("points"),
                 *((b.get(k) or {}).get("max") for k in maps)] for b in bands]
        blocks.append("Largest values by distance to the demonstrations:\n\n" + table(
            ["distance to the data", "points", *(_MAP_HEADS.get(k, k) for k in maps)], rows))
    spikes = data.get("spikes")
    if isinstance(spikes, dict) and spikes.get("threshold") is not None:
        share = spikes.get("share_of_points")
        line = (f"|j| > {cell(spikes['threshold'])} on {cell(_scaled(share, 100))} % of the "
                f"plane ({cell(spikes.get('points'))} points)")
        if spikes.get("points"):
            ts = (spikes.get("transitions_share") or {}).get("median")
            dist = (spikes.get("data_distance_m") or {}).get("median")
            line += (f"; there |j_h|/|j| has median {cell(ts)}, median distance "
                     f"{cell(_scaled(dist, 100))} cm from the data")
        blocks.append(line + ".")
    on = data.get("on_demonstrations")
    if isinstance(on, dict):
        rows = []
        for name, part in on.items():
            maxima = (part or {}).get("max") or {}
            rows.append({"": name, **{_MAP_HEADS.get(k, k): v for k, v in maxima.items()}})
        if rows:
            heads = {k: k for r in rows for k in r}
            blocks.append("Largest values on the demonstrations:\n\n"
                          + records_table(rows, labels=heads))
    return Section(
        "Jerk map of the scaled model",
        "|v|, |a| and |j| of the scaled DS over the plane of the demonstrations' starts, the "
        "jerk split into its weight-transition part |j_h| and frozen-weight part |j_A|, with "
        "and without the speed limit, by distance to the demonstrations.",
        _blocks(*blocks),
    )


def generic_section(data: Any) -> Section:
    if isinstance(data, list):
        blocks = [records_table(data)]
    else:
        blocks = generic_blocks({k: v for k, v in data.items() if k not in PROVENANCE_KEYS})
    return Section("Other result", "The file's values as they are (no renderer for its kind).",
                   blocks)


#: Renderers by kind, in page order.
RENDERERS: dict[str, Callable[[Any], Section]] = {
    "demo": _demo,
    "scenario": _scenario,
    "steady-state": _steady_state,
    "random-starts": _random_starts,
    "sweep": _sweep,
    "jerk-spikes": _jerk_spikes,
    "study jerk-map": _jerk_map,
    "bench training": _bench_training,
    "bench seds": _bench_seds,
    "bench quatds": _bench_quatds,
    "bench dynamics": _bench_dynamics,
    "bench esp": _bench_esp,
    "bench mapping": _bench_mapping,
    "bench reaching": _bench_reaching,
}
