"""The typed random-start records write exactly the JSON keys of the summaries in docs/results,
read them back unchanged, and take new fields with a default."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import pytest

from seds_drake.core.jsonio import loads_strict, restore_nonfinite, to_jsonable
from seds_drake.core.provenance import PROVENANCE_KEYS
from seds_drake.studies.random_start_records import (
    LISTED_KEYS,
    RANDOM_START_STATUSES,
    RandomStartRun,
    RandomStartSummary,
)

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"
FILES = sorted(RESULTS.glob("random_starts_scale*.json"))
SETTINGS = ("scale", "duration_s", "max_speed_m_s", "joint_speed_fraction")


def _run(index, status, **kw):
    return RandomStartRun(index=index, status=status, reason=None if status == "converged" else "r",
                          stopped_by_limit=status in ("diverged", "velocity limit"),
                          start_offset_m=[0.1, 0.0, -0.1], q0=[0.0] * 5, draws=1, **kw)


def test_the_stored_summaries_exist():
    assert len(FILES) == 3


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_a_stored_summary_round_trips_with_the_same_keys(path):
    data = restore_nonfinite(json.loads(path.read_text()))
    summary = RandomStartSummary.from_dict(data)
    assert set(summary.extra) == set(PROVENANCE_KEYS) | set(SETTINGS)
    again = summary.to_dict()
    assert list(again) == list(dict.fromkeys([*again]))  # no key twice
    assert set(again) == set(data)
    assert to_jsonable(again) == to_jsonable(data)
    for stored, run in zip(data["runs"], again["runs"], strict=True):
        assert set(run) == set(stored)
    # Counting the runs again gives the stored summary.
    recount = RandomStartSummary.of(summary.runs, data["starts_on_a_joint_limit"])
    recount.extra = dict(summary.extra)
    assert to_jsonable(recount.to_dict()) == to_jsonable(data)


def test_the_summary_counts_and_lists_each_status():
    runs = [_run(2, "diverged"), _run(0, "converged", final_error_m=1e-3, convergence_time_s=1.0,
                                     limits={"saturated_ticks": 3, "peak_link_speed_rad_s": [1.0],
                                             "peak_motor_speed_rad_s": [2.0]}),
            _run(1, "unreachable")]
    s = RandomStartSummary.of(runs, starts_on_a_joint_limit=[0])
    assert [r.index for r in s.runs] == [0, 1, 2]
    assert s.statuses == {st: int(st in ("converged", "diverged", "unreachable"))
                          for st in RANDOM_START_STATUSES}
    assert s.converged == 1 and s.stopped_by_limit == 1 and s.unreachable_fraction == 1 / 3
    assert s.starts_on_a_joint_limit_converged == 1 and s.saturated_runs == 1
    assert s.final_errors_m == [1e-3, math.inf, math.inf]
    assert s.worst_convergence_time_s == math.inf and s.median_final_error_m == math.inf
    assert s.peak_link_speed_rad_s == [1.0]
    assert [d["index"] for d in s.diverged] == [2]
    assert set(s.diverged[0]) == {"index", "start_offset_m", "q0", "reason"}
    assert all(hasattr(s, k) for k in LISTED_KEYS)
    # It reads like the dict of its JSON keys, and writes valid JSON.
    assert s["converged"] == 1 and s["runs"][0]["index"] == 0 and s.get("nope", 7) == 7
    assert loads_strict(json.dumps(to_jsonable(s.to_dict())))["final_errors_m"][1] == "inf"


def test_a_run_record_reads_back_from_json():
    run = _run(4, "not converged", final_error_m=0.01, convergence_time_s=math.inf,
               peak_tcp_speed_m_s=0.3, limits={"saturated_ticks": 0})
    text = json.dumps(to_jsonable({"key": {"index": 4}, **run.to_dict()}))
    back = RandomStartRun.from_dict(restore_nonfinite(json.loads(text)))
    assert back == run
    with pytest.raises(ValueError, match="status"):
        _run(0, "lost")


def test_a_new_field_with_a_default_reads_older_records():
    @dataclasses.dataclass
    class Later(RandomStartRun):
        peak_reference_jerk: float | None = None

    old = _run(1, "converged").to_dict()
    later = Later.from_dict(old)
    assert later.peak_reference_jerk is None
    assert set(later.to_dict()) == set(old) | {"peak_reference_jerk"}


def test_a_summary_file_that_is_not_one_is_named():
    with pytest.raises(ValueError, match="missing"):
        RandomStartSummary.from_dict({"n_runs": 3})
