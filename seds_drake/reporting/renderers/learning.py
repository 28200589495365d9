"""Renderers of the learning side's JSON: the hyperparameter sweep (thesis Table 4.1,
:mod:`seds_drake.studies.sweep`), the jerk spikes and the jerk map
(:mod:`seds_drake.studies.jerk_study`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from seds_drake.core.provenance import PROVENANCE_KEYS
from seds_drake.reporting.renderers.base import (
    Section,
    command_option,
    non_empty,
    scaled,
    settings_line,
)
from seds_drake.reporting.result_tables import cell, records_table, table


def is_sweep_cell(record: dict) -> bool:
    """Whether a record is a finished cell of :func:`~seds_drake.studies.sweep.run_sweep`."""
    return all(k in record for k in ("n_components", "alpha", "mse", "dtw", "direction_error"))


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


def render_sweep(records: list[dict]) -> Section:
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
        non_empty(*blocks),
    )


def render_jerk_spikes(data: dict) -> Section:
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
    data_name = command_option(data, "--data", "synthetic")
    return Section(
        f"Jerk spikes with and without eigenvalue bounds, {data_name} data (thesis 4.4)",
        "Largest max/min ratio of |acceleration| and |jerk| over a grid filling a cube "
        "around each Gaussian's mean, for a model trained without and one with the "
        "eigenvalue bounds (4.33)-(4.34); data, K and cube edge are in the command line, "
        "and the training velocity MSE says how well each model fits.",
        non_empty(records_table(rows, labels=labels)),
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


def render_jerk_map(data: dict) -> Section:
    settings = settings_line(data, skip=("plane", "max", "spikes", "by_data_distance",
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
        line = (f"|j| > {cell(spikes['threshold'])} on {cell(scaled(share, 100))} % of the "
                f"plane ({cell(spikes.get('points'))} points)")
        if spikes.get("points"):
            ts = (spikes.get("transitions_share") or {}).get("median")
            dist = (spikes.get("data_distance_m") or {}).get("median")
            line += (f"; there |j_h|/|j| has median {cell(ts)}, median distance "
                     f"{cell(scaled(dist, 100))} cm from the data")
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
        non_empty(*blocks),
    )
