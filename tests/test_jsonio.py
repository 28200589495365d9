"""One JSON rule: non-finite floats as "inf"/"-inf"/"nan" strings, valid JSON from every writer,
read back as floats by the run log, the model files and the results page."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from seds_drake.core.jsonio import (
    dumps,
    layered_dumps,
    loads_strict,
    number,
    restore_nonfinite,
    to_jsonable,
    write_json,
)

#: Every kind of value a result may hold, with the non-finite floats JSON has no word for.
AWKWARD = {
    "inf": math.inf,
    "minus_inf": -math.inf,
    "nan": math.nan,
    "np_inf": np.float64(np.inf),
    "np_nan": np.float32(np.nan),
    "array": np.array([1.0, np.inf, -np.inf, np.nan]),
    "nested": {"times": (0.5, math.inf), "count": np.int64(3), "flag": np.bool_(True)},
    "path": Path("a/b.json"),
    "none": None,
}


def _strict(text: str):
    """A strict parser: NaN, Infinity and -Infinity are errors (as in browsers and jq)."""
    def refuse(name):
        raise ValueError(f"invalid JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


def test_the_rule_for_non_finite_floats():
    plain = to_jsonable(AWKWARD)
    assert plain["inf"] == "inf" and plain["minus_inf"] == "-inf" and plain["nan"] == "nan"
    assert plain["np_inf"] == "inf" and plain["np_nan"] == "nan"
    assert plain["array"] == [1.0, "inf", "-inf", "nan"]
    assert plain["nested"] == {"times": [0.5, "inf"], "count": 3, "flag": True}
    assert type(plain["nested"]["count"]) is int and type(plain["nested"]["flag"]) is bool
    assert plain["path"] == "a/b.json" and plain["none"] is None
    back = restore_nonfinite(_strict(dumps(AWKWARD)))
    assert back["inf"] == math.inf and back["minus_inf"] == -math.inf and math.isnan(back["nan"])
    assert back["array"][:3] == [1.0, math.inf, -math.inf] and math.isnan(back["array"][3])
    assert number("inf") == math.inf and number("other") == "other" and number(2) == 2


def test_dataclasses_and_unknown_objects():
    @dataclasses.dataclass
    class Config:
        scale: float = math.inf
        orders: tuple = (1, 2)

    assert to_jsonable(Config()) == {"scale": "inf", "orders": [1, 2]}
    with pytest.raises(TypeError, match="object"):
        to_jsonable({"x": object()})
    assert to_jsonable({"x": {1, 2}}, fallback=sorted) == {"x": [1, 2]}


def test_the_strict_reader_refuses_the_invalid_tokens():
    assert json.loads(json.dumps(math.inf)) == math.inf  # what Python's json alone lets through
    with pytest.raises(ValueError, match="Infinity"):
        loads_strict(json.dumps({"x": math.inf}))
    assert loads_strict(dumps({"x": math.nan})) == {"x": "nan"}


def test_write_json_is_valid_and_ends_with_a_newline(tmp_path):
    path = write_json(tmp_path / "sub" / "r.json", AWKWARD, sort_keys=True)
    text = path.read_text()
    assert text.endswith("\n") and "Infinity" not in text and "NaN" not in text
    assert list(_strict(text)) == sorted(AWKWARD)


# ------------------------------------------------------------------ every writer, strictly


def test_the_metrics_writer_of_the_study_commands(tmp_path):
    from seds_drake.diagrams.report import write_metrics

    path = write_metrics(tmp_path / "m.json", AWKWARD)
    assert _strict(path.read_text())["array"] == [1.0, "inf", "-inf", "nan"]


def test_the_run_log_writes_valid_json_and_reads_floats_back(tmp_path):
    from seds_drake.studies.run_log import RunLog, key_text, plain, read_records

    path = tmp_path / "runs.jsonl"
    record = {"key": {"i": 0, "limit": math.inf}, "final_error_m": math.inf,
              "x": np.array([np.nan, 1.0])}
    with RunLog(path) as log:
        kept = log.append(record)
    for line in path.read_text().splitlines():
        _strict(line)
    assert kept["final_error_m"] == math.inf and math.isnan(kept["x"][0])
    (back,) = read_records(path)
    assert back["final_error_m"] == math.inf and back["key"]["limit"] == math.inf
    # A key built now and the same key read back have one text.
    assert key_text(back["key"]) == key_text(record["key"])
    assert plain(math.inf) == "inf"


def test_a_run_log_with_the_old_tokens_still_reads(tmp_path):
    from seds_drake.studies.run_log import key_text, read_records

    path = tmp_path / "old.jsonl"
    with RunLogHeader(path) as fh:
        fh.write('{"key": {"i": 0, "limit": Infinity}, "final_error_m": Infinity}\n')
    (back,) = read_records(path)
    assert back["final_error_m"] == math.inf
    assert key_text(back["key"]) == key_text({"i": 0, "limit": math.inf})


class RunLogHeader:
    """A run log file with its header line, opened for writing records by hand."""

    def __init__(self, path: Path):
        self.path = path

    def __enter__(self):
        from seds_drake.studies import run_log

        self.fh = open(self.path, "w")
        header = getattr(run_log, "FORMAT", None)
        if header is not None:
            self.fh.write(json.dumps({"format": run_log.FORMAT, "version": run_log.VERSION}) + "\n")
        return self.fh

    def __exit__(self, *exc):
        self.fh.close()


def test_model_files_store_valid_json_and_read_non_finite_back(tmp_path):
    from seds_drake.core.model_io import load_model, save_model

    path = save_model(tmp_path / "m.npz", "Thing", 1, {"a": np.zeros(2)},
                      {"kkt_error": math.inf, "history": [np.float64(np.nan), 1.0]})
    with np.load(path, allow_pickle=False) as npz:
        _strict(str(npz["__meta__"]))
    _, _, meta = load_model(path, "Thing", {1})
    assert meta["kkt_error"] == math.inf and math.isnan(meta["history"][0])


def test_the_results_page_reads_the_strings_as_numbers(tmp_path):
    from seds_drake.reporting.results import read_result

    write_json(tmp_path / "x.json", {"command": "seds-drake bench seds", "worst": math.inf})
    assert read_result(tmp_path / "x.json").data["worst"] == math.inf


def test_random_starts_writes_a_strict_summary(tmp_path, monkeypatch):
    """The command's summary of runs that never converged (infinite times) is valid JSON."""
    import seds_drake.diagrams.studies as studies

    from seds_drake.cli import main
    from seds_drake.ds.seds import random_stable_seds
    from seds_drake.studies.random_start_records import RandomStartRun, RandomStartSummary

    model = random_stable_seds(3, 3, np.random.default_rng(0)).save(tmp_path / "m.npz")
    runs = [RandomStartRun(index=i, status="diverged", reason="a link speed", stopped_by_limit=True,
                           start_offset_m=[0.1, 0.0, 0.0], q0=[0.0] * 5, draws=1)
            for i in range(2)]
    monkeypatch.setattr(studies, "random_start_study",
                        lambda *a, **k: RandomStartSummary.of(runs))
    out = tmp_path / "rs.json"
    assert main(["random-starts", "--model", str(model), "-n", "2", "--out", str(out)]) == 1
    data = _strict(out.read_text())
    assert data["worst_convergence_time_s"] == "inf" and data["final_errors_m"] == ["inf"] * 2
    for picture in ("final_error", "convergence_time", "starts"):
        assert (tmp_path / f"rs_{picture}.png").stat().st_size > 1000


def test_layered_text_is_the_same_json_and_flattens_below_its_depth(tmp_path):
    value = {"runs": [{"path": [[0.1, 0.2], [0.3, math.inf]], "status": "ok", "empty": []}],
             "n": 1, "b": {"c": {"d": [1, 2]}}}
    for depth in range(5):
        text = layered_dumps(to_jsonable(value), 2, depth, sort_keys=True)
        assert loads_strict(text) == loads_strict(dumps(value, sort_keys=True))
    text = layered_dumps(to_jsonable(value), 2, 3, sort_keys=True)
    assert '      "path": [[0.1, 0.2], [0.3, "inf"]],' in text.splitlines()
    assert text.splitlines()[0] == "{" and '  "n": 1,' in text.splitlines()
    assert layered_dumps(to_jsonable(value), 2, 0) == json.dumps(to_jsonable(value))
    out = write_json(tmp_path / "x.json", value, sort_keys=True, flat_below=3)
    assert restore_nonfinite(json.loads(out.read_text()))["runs"][0]["path"][1][1] == math.inf
