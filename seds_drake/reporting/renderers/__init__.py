"""One renderer per kind of result: what the results page shows of a bench's or a command's JSON.

Each renderer takes the JSON object (or, for ``sweep``, the list of JSON-lines
records) and returns a :class:`Section`: a title, a sentence on what the
result measures, and markdown blocks.  A renderer shows the keys it knows
and ignores the others, so a later version of a command that adds keys still
renders.  Benchmark tables lead with the ratios measured side by side in one
run (against the bare plant, the numpy path, the pydrake calls); the absolute
times after them hold for the machine named under the table.

The renderers are grouped by the side that produces the results:
:mod:`.bench` (the benchmarks), :mod:`.closed_loop` (``demo``, ``scenario``,
``steady-state``), :mod:`.random_starts` (over the typed records of
:mod:`seds_drake.studies.random_start_records`, which the study writes) and
:mod:`.learning` (the sweep and the jerk studies).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from seds_drake.core.provenance import PROVENANCE_KEYS
from seds_drake.reporting.renderers.base import Section
from seds_drake.reporting.renderers.bench import (
    render_bench_dynamics,
    render_bench_esp,
    render_bench_mapping,
    render_bench_quatds,
    render_bench_reaching,
    render_bench_seds,
    render_bench_training,
)
from seds_drake.reporting.renderers.closed_loop import (
    render_demo,
    render_scenario,
    render_steady_state,
)
from seds_drake.reporting.renderers.learning import (
    is_sweep_cell,
    render_jerk_map,
    render_jerk_spikes,
    render_sweep,
    sweep_rows,
)
from seds_drake.reporting.renderers.random_starts import render_random_starts
from seds_drake.reporting.result_tables import generic_blocks, records_table

__all__ = ["RENDERERS", "Section", "generic_section", "is_sweep_cell", "sweep_rows"]


def generic_section(data: Any) -> Section:
    """A section of the values of a result that no renderer knows, as they are."""
    if isinstance(data, list):
        blocks = [records_table(data)]
    else:
        blocks = generic_blocks({k: v for k, v in data.items() if k not in PROVENANCE_KEYS})
    return Section("Other result", "The file's values as they are (no renderer for its kind).",
                   blocks)


#: Renderers by kind, in page order.
RENDERERS: dict[str, Callable[[Any], Section]] = {
    "demo": render_demo,
    "scenario": render_scenario,
    "steady-state": render_steady_state,
    "random-starts": render_random_starts,
    "sweep": render_sweep,
    "jerk-spikes": render_jerk_spikes,
    "study jerk-map": render_jerk_map,
    "bench training": render_bench_training,
    "bench seds": render_bench_seds,
    "bench quatds": render_bench_quatds,
    "bench dynamics": render_bench_dynamics,
    "bench esp": render_bench_esp,
    "bench mapping": render_bench_mapping,
    "bench reaching": render_bench_reaching,
}
