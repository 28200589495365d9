"""Commands that write files check their outputs before any work, and keep a result whose late
write fails; study commands take --n-jobs, --scheduler and a resumable --runs file."""

from __future__ import annotations

import json
import shlex

import numpy as np
import pytest

from seds_drake.cli import main


@pytest.fixture(scope="module")
def model_file(tmp_path_factory):
    from seds_drake.ds.seds import random_stable_seds

    path = tmp_path_factory.mktemp("model") / "seds.npz"
    return random_stable_seds(3, 3, np.random.default_rng(0)).save(path)


@pytest.fixture
def blocked(tmp_path):
    """A path below a regular file: no folder can be made there, even by root."""
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    return blocker / "sub"


def _no_work(monkeypatch, *targets):
    def fail(*_args, **_kwargs):
        pytest.fail("work started before the outputs were checked")

    for module, name in targets:
        monkeypatch.setattr(module, name, fail)


def _commands(blocked, model_file):
    import seds_drake.diagrams.studies as studies

    import seds_drake.bench.seds as bench_seds
    import seds_drake.commands.plot_data as plot_data
    import seds_drake.data as data

    model = ["--model", str(model_file)]
    return {
        "train": (["train", "--out", str(blocked / "m.npz")], [(data, "load_training_data")]),
        "sweep": (["sweep", "--out", str(blocked / "s.jsonl")], [(data, "load_training_data")]),
        "random-starts": (["random-starts", *model, "--out", str(blocked / "r.json")],
                          [(studies, "random_start_study")]),
        "random-starts --runs": (["random-starts", *model, "--runs", str(blocked / "r.jsonl")],
                                 [(studies, "random_start_study")]),
        "random-starts --signals": (["random-starts", *model, "--signals", str(blocked / "s")],
                                    [(studies, "random_start_study")]),
        "steady-state": (["steady-state", *model, "--out", str(blocked / "ss.json")],
                         [(studies, "steady_state_study")]),
        "scenario": (["scenario", "fast_all", *model, "--out", str(blocked)],
                     [(studies, "run_scenarios")]),
        "plot-data": (["plot-data", "--out", str(blocked)],
                      [(plot_data, "write_synthetic_plots")]),
        "plot-quatds": (["plot-quatds", "--out", str(blocked / "q.png")],
                        [(data, "load_pos_ori")]),
        "demo": (["demo", "--out", str(blocked)], [(data, "synthetic_reaching")]),
        "jerk-spikes": (["jerk-spikes", "--png", str(blocked / "j.png")],
                        [(data, "load_training_data")]),
        "jerk-spikes --json": (["jerk-spikes", "--json", str(blocked / "j.json")],
                               [(data, "load_training_data")]),
        "bench --json": (["bench", "seds", "--json", str(blocked / "b.json")],
                         [(bench_seds, "run")]),
    }


COMMANDS = ("train", "sweep", "random-starts", "random-starts --runs",
            "random-starts --signals", "steady-state",
            "scenario", "plot-data", "plot-quatds", "demo", "jerk-spikes", "jerk-spikes --json",
            "bench --json")


@pytest.mark.parametrize("name", COMMANDS)
def test_an_unwritable_output_fails_before_any_work(name, blocked, model_file, monkeypatch,
                                                     capsys):
    argv, work = _commands(blocked, model_file)[name]
    _no_work(monkeypatch, *work)
    monkeypatch.chdir(blocked.parent.parent)  # default outputs are relative paths
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert "cannot write the output" in lines[0] and str(blocked.parent) in lines[0]
    assert captured.out == ""


def test_an_output_that_is_a_folder_is_refused(tmp_path, monkeypatch, capsys):
    import seds_drake.data as data

    _no_work(monkeypatch, (data, "load_training_data"))
    (tmp_path / "m.npz").mkdir()
    assert main(["train", "--out", str(tmp_path / "m.npz")]) == 2
    assert "is a folder" in capsys.readouterr().err


def test_train_refuses_a_model_file_name_before_training(tmp_path, monkeypatch, capsys):
    import seds_drake.data as data

    _no_work(monkeypatch, (data, "load_training_data"))
    assert main(["train", "--out", str(tmp_path / "model.pkl")]) == 2
    assert "ending in .npz" in capsys.readouterr().err


def test_a_late_write_error_keeps_the_model_and_says_where(blocked, monkeypatch, capsys):
    from seds_drake.commands import _io
    from seds_drake.ds.seds import SEDS

    monkeypatch.setattr(_io, "check_writable", lambda *a, **k: None)  # the error comes late
    argv = ["train", "-K", "2", "--max-iterations", "20", "--quiet"]
    assert main([*argv, "--out", str(blocked / "m.npz")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "saved as" in lines[0], lines
    saved = lines[0].split("saved as ")[1].strip()
    assert SEDS.load(saved).stability_margin() < 0


def test_outputs_keep_writing_the_other_files_after_a_failure(tmp_path, blocked):
    from seds_drake.commands._io import Outputs, SavedElsewhere

    with pytest.raises(SavedElsewhere, match="a.txt .* saved as") as info:
        with Outputs() as outputs:
            moved = outputs.save(blocked / "a.txt", lambda p: p.write_text("a"))
            kept = outputs.save(tmp_path / "b.txt", lambda p: p.write_text("b"))
    assert moved.read_text() == "a" and moved.parent != blocked
    assert kept == tmp_path / "b.txt" and kept.read_text() == "b"
    assert str(moved) in str(info.value)


def test_steady_state_runs_resume_and_take_the_parallel_options(model_file, tmp_path, capsys,
                                                                monkeypatch):
    out = tmp_path / "ss.json"
    args = ["steady-state", "--model", str(model_file), "--scales", "2", "--orders", "1",
            "--duration", "0.2", "--out", str(out)]
    assert main([*args, "--n-jobs", "1"]) == 0
    runs = tmp_path / "ss.jsonl"
    assert len(runs.read_text().splitlines()) == 2  # the run-log header and one run
    first = json.loads(out.read_text())
    import seds_drake.diagrams.studies.steady_state as steady_state

    monkeypatch.setattr(steady_state, "scenario_run", lambda *a: pytest.fail("run again"))
    assert main(args) == 0
    # The same results, read back; only the provenance (command line, date) is the new run's.
    from seds_drake.core.provenance import PROVENANCE_KEYS

    second = json.loads(out.read_text())
    assert {k: v for k, v in second.items() if k not in PROVENANCE_KEYS} == {
        k: v for k, v in first.items() if k not in PROVENANCE_KEYS}
    assert second["command"] == shlex.join(["seds-drake", *args])
    assert main([*args, "--runs", str(out)]) == 2  # the summary would overwrite the runs
    assert "must be different" in capsys.readouterr().err


def test_a_results_file_in_use_is_one_line(model_file, tmp_path, capsys):
    from seds_drake.studies.run_log import RunLog

    runs = tmp_path / "r.jsonl"
    with RunLog(runs):
        argv = ["random-starts", "--model", str(model_file), "-n", "1", "--duration", "0.1",
                "--out", str(tmp_path / "r.json"), "--runs", str(runs)]
        assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "in use by another run" in err[0]
