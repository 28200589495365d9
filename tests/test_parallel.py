"""The runner of independent runs and its results file: resume, torn and foreign lines, keys,
the lock between processes, joblib workers."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings

import numpy as np
import pytest

from seds_drake.studies.parallel import Task, execute, run_tasks
from seds_drake.studies.run_log import (
    HEADER,
    NotARunLog,
    RunLog,
    RunLogLocked,
    RunLogWarning,
    array_digest,
    key_text,
    plain,
    read_records,
)


def square(offset: float, i: int) -> dict:
    """A run: a module-level function, so joblib workers can import it."""
    return {"value": np.float64(offset + i * i), "vector": np.arange(i)}


def _tasks(n: int) -> list[Task]:
    return [Task({"i": i}, (i,)) for i in range(n)]


def _lines(path) -> list[dict]:
    """The records of a run log: its lines after the header."""
    lines = [json.loads(s) for s in path.read_text().splitlines()]
    assert lines[0] == HEADER
    return lines[1:]


_HEADER_TEXT = json.dumps(HEADER) + "\n"


def test_records_are_written_as_they_finish_and_a_rerun_runs_nothing(tmp_path):
    out = tmp_path / "runs.jsonl"
    first = run_tasks(square, _tasks(3), shared=(0.5,), out=out)
    assert [r["value"] for r in first] == [0.5, 1.5, 4.5]
    assert first[2] == {"key": {"i": 2}, "value": 4.5, "vector": [0, 1]}
    assert _lines(out) == first

    def fail(*_):
        pytest.fail("a finished run was run again")

    again = run_tasks(fail, _tasks(3), shared=(0.5,), out=out)
    assert again == first
    more = run_tasks(square, _tasks(4), shared=(0.5,), out=out)
    assert more[:3] == first and more[3]["value"] == 9.5
    assert len(_lines(out)) == 4


def test_a_torn_last_line_is_cut_off_and_never_glued_to_the_next_record(tmp_path):
    out = tmp_path / "runs.jsonl"
    run_tasks(square, _tasks(2), shared=(0.0,), out=out)
    with open(out, "a") as fh:
        fh.write('{"key": {"i": 2}, "val')
    with pytest.warns(RunLogWarning, match="line 4"):  # the header, two records, the torn one
        assert len(read_records(out)) == 2  # reading alone ignores it
    with pytest.warns(RunLogWarning, match="line 4 was cut"):
        recs = run_tasks(square, _tasks(3), shared=(0.0,), out=out)
    assert [r["value"] for r in recs] == [0.0, 1.0, 4.0]
    assert [r["key"]["i"] for r in _lines(out)] == [0, 1, 2]


def test_a_whole_last_record_without_newline_is_kept(tmp_path):
    out = tmp_path / "runs.jsonl"
    out.write_text(_HEADER_TEXT + '{"key": {"i": 0}, "value": 7.0}')
    recs = run_tasks(square, _tasks(2), shared=(0.0,), out=out)
    assert [r["value"] for r in recs] == [7.0, 1.0]
    assert len(_lines(out)) == 2


def test_lines_that_are_not_records_are_skipped_with_their_line_number(tmp_path):
    out = tmp_path / "runs.jsonl"
    good = json.dumps({"key": {"i": 1}, "value": 3.0})
    out.write_text(f"{_HEADER_TEXT}{{}}\n\n[1]\nnot json\n{good}\n{{\"key\": 5}}\n")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        recs = run_tasks(square, _tasks(2), shared=(0.0,), out=out)
    messages = [str(w.message) for w in caught if w.category is RunLogWarning]
    for number in (2, 4, 5, 7):
        assert any(f"line {number} " in m for m in messages), messages
    assert len(messages) == 4
    assert [r["value"] for r in recs] == [0.0, 3.0]  # run 1 was read back, run 0 computed


def test_keys_are_canonical_and_must_be_distinct():
    assert key_text({"a": 1, "b": (1.5, None)}) == key_text({"b": [1.5, None], "a": 1})
    assert key_text({"a": np.float64(0.1)}) == key_text({"a": 0.1})
    assert key_text({"seed": 0}) != key_text({"seed": 1})
    with pytest.raises(ValueError, match="distinct keys"):
        run_tasks(square, [Task({"i": 0}, (0,)), Task({"i": 0}, (1,))], shared=(0.0,))
    with pytest.raises(ValueError, match="n_jobs"):
        run_tasks(square, _tasks(1), shared=(0.0,), n_jobs=0)


def test_plain_turns_configs_into_json():
    from seds_drake.diagrams.reaching import ReachingConfig

    config = plain(ReachingConfig(scale=2.0))
    assert config["scale"] == 2.0
    assert config["simulator"]["integration_scheme"] == "runge_kutta3"
    json.dumps(config)
    assert array_digest(np.zeros(3)) != array_digest(np.zeros((3, 1)))
    assert array_digest([1, 2]) == array_digest(np.array([1.0, 2.0]))


_HOLD = """
import sys
from seds_drake.studies.run_log import RunLog
with RunLog(sys.argv[1]):
    print("locked", flush=True)
    sys.stdin.read()
"""


def test_a_second_process_on_the_same_file_fails_fast(tmp_path):
    out = tmp_path / "runs.jsonl"
    holder = subprocess.Popen([sys.executable, "-c", _HOLD, str(out)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(RunLogLocked, match="in use by another run"):
            run_tasks(square, _tasks(2), shared=(0.0,), out=out)
        assert out.read_text() == _HEADER_TEXT
    finally:
        holder.communicate("")
    assert holder.returncode == 0
    assert len(run_tasks(square, _tasks(2), shared=(0.0,), out=out)) == 2  # released


def test_a_failed_append_goes_to_a_fallback_file(tmp_path, monkeypatch):
    from seds_drake.studies import run_log

    out = tmp_path / "runs.jsonl"

    def full(fd, data):
        raise OSError(28, "No space left on device")

    with RunLog(out) as log:
        monkeypatch.setattr(run_log, "_write_all", full)
        with pytest.warns(RunLogWarning, match="saved in"):
            log.append({"key": {"i": 0}, "value": 1.0})
        log.append({"key": {"i": 1}, "value": 2.0})
        fallback = log.fallback
    assert out.read_text() == _HEADER_TEXT
    assert [r["value"] for r in read_records(fallback)] == [1.0, 2.0]
    fallback.unlink()


def test_joblib_with_two_workers_gives_the_serial_records(tmp_path):
    serial = run_tasks(square, _tasks(4), shared=(0.25,), out=tmp_path / "a.jsonl")
    seen = []
    par = run_tasks(square, _tasks(4), shared=(0.25,), out=tmp_path / "b.jsonl", n_jobs=2,
                    progress=lambda done, total: seen.append((done, total)))
    assert par == serial
    assert seen == [(1, 4), (2, 4), (3, 4), (4, 4)]
    assert sorted(r["key"]["i"] for r in _lines(tmp_path / "b.jsonl")) == [0, 1, 2, 3]


def test_execute_yields_every_index_once():
    got = dict(execute(square, [(i,) for i in range(5)], shared=(1.0,), n_jobs=2))
    assert sorted(got) == list(range(5))
    assert got[3]["value"] == 10.0


def test_a_new_run_log_starts_with_its_header_and_an_old_one_is_read_as_it_is(tmp_path):
    out = tmp_path / "runs.jsonl"
    run_tasks(square, _tasks(1), shared=(0.0,), out=out)
    assert out.read_text().startswith(_HEADER_TEXT)
    # A log of an earlier version: no header, every line a record; read and appended to as is.
    legacy = tmp_path / "legacy.jsonl"
    legacy.write_text(json.dumps({"key": {"i": 0}, "value": 7.0}) + "\n")
    recs = run_tasks(square, _tasks(2), shared=(0.0,), out=legacy)
    assert [r["value"] for r in recs] == [7.0, 1.0]
    assert [json.loads(s)["value"] for s in legacy.read_text().splitlines()] == [7.0, 1.0]
    newer = tmp_path / "newer.jsonl"
    newer.write_text(json.dumps({**HEADER, "version": 99}) + "\n")
    with pytest.raises(NotARunLog, match="version 99"):
        run_tasks(square, _tasks(1), shared=(0.0,), out=newer)


@pytest.mark.parametrize("text", [
    "notes about the run\nthe last line without a newline",
    "a,b\n1,2",
    '{"key": {"i": 0}, "value": 1.0}\nnot a record\n',
    "{}\n",
    "\n\n",
])
def test_a_file_that_is_not_a_run_log_is_refused_and_left_as_it_was(tmp_path, text):
    out = tmp_path / "notes.txt"
    out.write_text(text)
    with pytest.raises(NotARunLog, match="is not a run log"):
        run_tasks(square, _tasks(1), shared=(0.0,), out=out)
    with pytest.raises(NotARunLog, match="is not a run log"):
        read_records(out)
    assert out.read_text() == text


def test_devices_fifos_and_folders_are_refused_before_they_are_read(tmp_path):
    import os

    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for path, kind in (("/dev/full", "character device"), ("/dev/zero", "character device"),
                       (fifo, "FIFO"), (tmp_path, "folder")):
        with pytest.raises(NotARunLog, match=kind):
            run_tasks(square, _tasks(1), shared=(0.0,), out=path)
        with pytest.raises(NotARunLog, match=kind):
            read_records(path)
