"""Renderers of the benchmarks' JSON (``seds-drake bench TOPIC --json``,
:mod:`seds_drake.bench`)."""

from __future__ import annotations

from typing import Any

from seds_drake.reporting.renderers.base import Section, non_empty, ratio_of, settings_line
from seds_drake.reporting.result_tables import (
    is_table,
    key_values,
    label,
    records_table,
    table,
)


def render_bench_reaching(data: dict) -> Section:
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
    blocks = [settings_line(data)]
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
        non_empty(*blocks),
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


def render_bench_seds(data: dict) -> Section:
    rows = []
    for r in data.get("rows", []):
        row = dict(r)
        ratio = ratio_of(r.get("vaj_numpy_us"), r.get("vaj_us"))
        if ratio is not None:
            row = {"K": r.get("K"), "d": r.get("d"), "numpy_over_compiled": ratio, **row}
        rows.append(row)
    return Section(
        "SEDS evaluation",
        "Cost of the analytic derivatives along the flow (4.21)-(4.32) at one point "
        "(median of the repeats), throughput on a batch, and one SedsSystem output in a "
        "Diagram after an input change; random stable models. The numpy path is the "
        "reference implementation the compiled kernel replaces.",
        non_empty(settings_line(data), records_table(rows, labels=_SEDS_LABELS)),
    )


def render_bench_quatds(data: dict) -> Section:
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
        non_empty(settings_line(data), records_table(data.get("rows", []), labels=labels)),
    )


def render_bench_dynamics(data: dict) -> Section:
    blocks = [settings_line(data, skip=("us_per_call",))]
    for arm, what in data.get("us_per_call", {}).items():
        rows = []
        for name, times in what.items():
            row: dict[str, Any] = {"quantity": name}
            for baseline in ("pydrake", "numpy"):
                ratio = ratio_of(times.get(baseline), times.get("method"))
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
        non_empty(*blocks),
    )


def render_bench_esp(data: dict) -> Section:
    rows = []
    for name, s in data.get("scenarios", {}).items():
        row: dict[str, Any] = {"scenario": name}
        if "real_time_factor" in s:
            row["real_time_factor"] = s["real_time_factor"]
        row.update(s)
        rows.append(row)
    blocks = [settings_line(data, skip=("scenarios", "where_the_time_goes"))]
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
        non_empty(*blocks),
    )


def render_bench_mapping(data: dict) -> Section:
    numpy_t = data.get("us_per_call_numpy", {})
    compiled = data.get("us_per_call_compiled", {})
    rows = []
    for name in dict.fromkeys([*numpy_t, *compiled]):
        rows.append({
            "part": name,
            "numpy ÷ compiled": ratio_of(numpy_t.get(name), compiled.get(name)),
            "numpy [us]": numpy_t.get(name),
            "compiled [us]": compiled.get(name),
        })
    heads = {k: k for r in rows for k in r}
    skip = ("us_per_call_numpy", "us_per_call_compiled", "us_per_call_other")
    blocks = [settings_line(data, skip=skip)]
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
        non_empty(*blocks),
    )


def render_bench_training(data: dict) -> Section:
    blocks = [settings_line(data)]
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
        non_empty(*blocks),
    )
