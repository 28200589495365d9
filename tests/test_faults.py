"""Faults and bad input, round two: results files that are not run logs, edge scales, Ctrl-C and
worker processes, models that pass the structural checks and still blow up, trainings that cannot
fit, and errors that came only after the work.  Every case ends in one line naming the option or
field, with no traceback and nothing of the user's changed."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from seds_drake.cli import main

SEDS_DRAKE = [sys.executable, "-m", "seds_drake.cli"]  # the installed seds-drake, as a module


@pytest.fixture(scope="module")
def model_file(tmp_path_factory):
    from seds_drake.ds.seds import random_stable_seds

    path = tmp_path_factory.mktemp("model") / "seds.npz"
    return random_stable_seds(3, 3, np.random.default_rng(0)).save(path)


def _no_work(monkeypatch, *targets):
    def fail(*_args, **_kwargs):
        pytest.fail("work started before the options were checked")

    for module, name in targets:
        monkeypatch.setattr(module, name, fail)


def _one_error(capsys, *words) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    for word in words:
        assert word in err[0], err[0]
    assert "Traceback" not in err[0]
    return err[0]


# ------------------------------------------------------------ 1. --runs must be a run log
_NO_WORK_THEN_MAIN = """
import sys
import seds_drake.diagrams.studies as studies
def fail(*a, **k):
    raise SystemExit("work started")
studies.random_start_study = fail
from seds_drake.cli import main
sys.exit(main(sys.argv[1:]))
"""


def _limited():
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))  # a runaway read fails, not OOM


@pytest.mark.parametrize("device", ["/dev/full", "/dev/zero", "fifo"])
def test_runs_that_is_a_device_or_a_fifo_is_refused_before_it_is_read(device, model_file,
                                                                       tmp_path):
    runs = tmp_path / "fifo" if device == "fifo" else Path(device)
    if device == "fifo":
        os.mkfifo(runs)
    argv = ["random-starts", "--model", str(model_file), "-n", "2", "--out",
            str(tmp_path / "rs.json"), "--runs", str(runs)]
    try:
        done = subprocess.run([sys.executable, "-c", _NO_WORK_THEN_MAIN, *argv], timeout=120,
                              capture_output=True, text=True, preexec_fn=_limited)
    except subprocess.TimeoutExpired:
        pytest.fail(f"--runs {device} blocked")
    err = done.stderr.strip().splitlines()
    assert done.returncode == 2, done.stderr[-2000:]
    assert len(err) == 1 and "--runs" in err[0] and "is not a run log" in err[0], err
    kind = "FIFO" if device == "fifo" else "character device"
    assert kind in err[0]


@pytest.mark.parametrize("device", ["/dev/full", "fifo"])
def test_out_that_is_a_device_or_a_fifo_is_refused_before_it_is_opened(device, model_file,
                                                                       tmp_path):
    out = tmp_path / "fifo" if device == "fifo" else Path(device)
    if device == "fifo":
        os.mkfifo(out)
    argv = ["random-starts", "--model", str(model_file), "-n", "2", "--out", str(out)]
    try:
        done = subprocess.run([sys.executable, "-c", _NO_WORK_THEN_MAIN, *argv], timeout=120,
                              capture_output=True, text=True, preexec_fn=_limited)
    except subprocess.TimeoutExpired:
        pytest.fail(f"--out {device} blocked")
    err = done.stderr.strip().splitlines()
    assert done.returncode == 2, done.stderr[-2000:]
    assert len(err) == 1 and "not a regular file" in err[0] and str(out) in err[0], err


@pytest.mark.parametrize("text", [
    "notes of Tuesday's runs\nthe last line has no newline",
    "scale,converged\n2,991",
    '{"not": "a record"}\n',
])
def test_runs_that_is_a_notes_file_or_a_csv_is_refused_and_left_as_it_was(
        text, model_file, tmp_path, monkeypatch, capsys):
    import seds_drake.diagrams.studies as studies

    runs = tmp_path / "notes.txt"
    runs.write_text(text)
    _no_work(monkeypatch, (studies, "random_start_study"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # not one warning per line either
        code = main(["random-starts", "--model", str(model_file), "--out",
                     str(tmp_path / "rs.json"), "--runs", str(runs)])
    assert code == 2
    _one_error(capsys, "--runs", str(runs), "is not a run log")
    assert runs.read_text() == text


def test_sweep_out_that_is_not_a_run_log_is_refused(tmp_path, monkeypatch, capsys):
    import seds_drake.data as data

    out = tmp_path / "sweep.jsonl"
    out.write_text("K,alpha\n1,2")
    _no_work(monkeypatch, (data, "load_training_data"))
    assert main(["sweep", "--out", str(out)]) == 2
    _one_error(capsys, "--out", "is not a run log")
    assert out.read_text() == "K,alpha\n1,2"


# ------------------------------------------------------------ 3. scale edge cases
@pytest.mark.parametrize("scale", ["0", "-1", "nan", "inf", "abc"])
def test_random_starts_scale_is_checked_when_the_options_are_parsed(scale, model_file, capsys):
    with pytest.raises(SystemExit) as stop:
        main(["random-starts", "--model", str(model_file), "--scale", scale])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "argument --scale:" in err and "Traceback" not in err


def test_a_tiny_scale_needs_an_explicit_duration(model_file, tmp_path, monkeypatch, capsys):
    import seds_drake.diagrams.studies as studies

    from seds_drake.commands.random_starts import MAX_DEFAULT_DURATION_S, default_duration

    _no_work(monkeypatch, (studies, "random_start_study"))
    argv = ["random-starts", "--model", str(model_file), "--out", str(tmp_path / "r.json")]
    assert main([*argv, "--scale", "1e-12"]) == 2
    _one_error(capsys, "--duration", "2e+13 s")
    assert default_duration(5.0) == 6.0 and default_duration(1.0) == 20.0
    assert default_duration(20 / MAX_DEFAULT_DURATION_S) == pytest.approx(MAX_DEFAULT_DURATION_S)
    with pytest.raises(ValueError, match="--scale"):
        default_duration(0.0)


@pytest.mark.parametrize("argv", [
    ["steady-state", "--scales", "2", "0"],
    ["study", "jerk-map", "--scale", "0"],
])
def test_other_scales_are_checked_when_the_options_are_parsed(argv, model_file, capsys):
    with pytest.raises(SystemExit) as stop:
        main([*argv, "--model", str(model_file)])
    assert stop.value.code == 2
    assert "must be a finite number > 0, got 0" in capsys.readouterr().err


# ------------------------------------------------------------ 4. Ctrl-C and worker processes
def _children(pid: int) -> list[int]:
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            fields = stat.rsplit(")", 1)[1].split()
            if int(fields[1]) == pid and fields[0] != "Z":
                out.append(int(entry))
    return out


def _alive(pid: int) -> bool:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return False
    return fields[0] != "Z"


def _start_random_starts(model_file, tmp_path) -> tuple[subprocess.Popen, Path, Path]:
    out, runs = tmp_path / "rs.json", tmp_path / "rs.jsonl"
    argv = [*SEDS_DRAKE, "random-starts", "--model", str(model_file), "-n", "40", "--duration",
            "2", "--n-jobs", "2", "--out", str(out), "--runs", str(runs)]
    env = {**os.environ, "TQDM_DISABLE": "1"}
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env, start_new_session=True)
    return proc, out, runs


def _wait_for_records(proc, runs: Path, n: int, timeout: float = 240.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        assert proc.poll() is None, proc.communicate()
        if runs.exists() and len(runs.read_text().splitlines()) > n:  # the header and n runs
            return
        time.sleep(0.2)
    proc.kill()
    pytest.fail(f"no {n} runs in {timeout} s")


@pytest.mark.parametrize("how", ["Ctrl-C", "SIGTERM"])
def test_ctrl_c_during_parallel_random_starts_is_one_line_and_exit_130(how, model_file, tmp_path):
    proc, out, runs = _start_random_starts(model_file, tmp_path)
    _wait_for_records(proc, runs, 2)
    workers = _children(proc.pid)
    if how == "Ctrl-C":
        os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C in a terminal: the whole process group
    else:
        os.kill(proc.pid, signal.SIGTERM)  # kill PID: the command alone
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == (130 if how == "Ctrl-C" else 128 + signal.SIGTERM), stderr[-3000:]
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr[-3000:]
    # The study's own warnings (of the model, say) aside, the interruption is one line.
    lines = [line for line in stderr.strip().splitlines()
             if not line.startswith("seds-drake random-starts: warning: ")]
    assert len(lines) == 1, stderr[-3000:]
    assert lines[0].startswith("seds-drake random-starts: interrupted; ")
    assert f"of 40 runs kept in {runs}" in lines[0]
    assert lines[0].endswith(f"{runs}" if how == "Ctrl-C" else f"{runs} (SIGTERM)")
    kept = int(lines[0].split("interrupted; ")[1].split()[0])
    records = [json.loads(s) for s in runs.read_text().splitlines()]  # every line whole
    assert records[0]["format"] == "seds-drake-run-log" and len(records) - 1 == kept
    assert not out.exists() and not list(tmp_path.glob("*.png"))  # no partial summary
    end = time.monotonic() + 10
    while any(_alive(w) for w in workers) and time.monotonic() < end:
        time.sleep(0.1)
    assert not any(_alive(w) for w in workers)


def test_workers_end_with_their_parent_after_kill_9(model_file, tmp_path):
    proc, _, runs = _start_random_starts(model_file, tmp_path)
    _wait_for_records(proc, runs, 1)
    workers = _children(proc.pid)
    assert workers
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=30)
    end = time.monotonic() + 5
    while any(_alive(w) for w in workers) and time.monotonic() < end:
        time.sleep(0.1)
    left = [w for w in workers if _alive(w)]
    for w in left:  # clean up before failing
        os.kill(w, signal.SIGKILL)
    assert not left, "worker processes outlived their parent"


def test_ctrl_c_during_train_is_one_line_and_no_model_file(tmp_path):
    out = tmp_path / "m.npz"
    argv = [*SEDS_DRAKE, "train", "-K", "8", "--restarts", "50", "--max-iterations", "1000",
            "--out", str(out)]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    line = ""
    end = time.monotonic() + 240
    while "restart 2/" not in line and time.monotonic() < end:
        line = proc.stdout.readline()
        assert line or proc.poll() is None
    os.killpg(proc.pid, signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr[-3000:]
    assert stderr.strip().splitlines() == ["seds-drake train: interrupted"]
    assert not out.exists() and not list(tmp_path.iterdir())


def square(i: int) -> dict:
    if i == 3:
        raise KeyboardInterrupt
    return {"value": i * i}


def test_run_tasks_says_how_many_runs_it_kept(tmp_path):
    from seds_drake.studies.parallel import Interrupted, Task, run_tasks
    from seds_drake.studies.run_log import read_records

    out = tmp_path / "runs.jsonl"
    with pytest.raises(Interrupted, match=f"interrupted; 3 of 5 runs kept in {out}"):
        run_tasks(square, [Task({"i": i}, (i,)) for i in range(5)], out=out)
    assert [r["value"] for r in read_records(out)] == [0, 1, 4]
    with pytest.raises(KeyboardInterrupt, match="3 of 5 runs done"):
        run_tasks(square, [Task({"i": i}, (i,)) for i in range(5)])


# ------------------------------------------------------------ 5. models that blow up
def test_a_model_that_passes_the_structure_checks_but_blows_up_is_refused_at_load(
        model_file, tmp_path, capsys):
    from seds_drake.core.validation import MAX_MODEL_MAGNITUDE, require_bounded_flow
    from seds_drake.ds.seds import SEDS

    good = SEDS.load(model_file)
    require_bounded_flow(good)
    big = SEDS.from_gmm(good.priors_, good.means_ * 1e200, good.covariances_)
    assert big.is_stable()  # the structural checks pass
    path = big.save(tmp_path / "big.npz")
    with pytest.raises(ValueError, match=r"big\.npz: the model's means have an entry of "
                                         r"magnitude [0-9.]+e\+200"):
        SEDS.load(path)
    fast = SEDS.from_gmm(good.priors_, good.means_ * [1, 1, 1, 1e13, 1e13, 1e13],
                         good.covariances_)
    with pytest.raises(ValueError, match="means have an entry of magnitude"):
        require_bounded_flow(fast)

    class Overflowing:  # parameters in range, a flow that is not finite
        means_, covariances_, A_, b_ = good.means_, good.covariances_, good.A_, good.b_
        attractor_ = good.attractor_

        def derivatives(self, x, order):
            out = np.zeros((order, len(x), 3))
            out[2, 0, 0] = np.inf
            return out

    with pytest.raises(ValueError, match="the model's flow's jerk is not finite"):
        require_bounded_flow(Overflowing())
    assert MAX_MODEL_MAGNITUDE == 1e12
    assert main(["scenario", "fast_all", "--model", str(path), "--out",
                 str(tmp_path / "sc")]) == 2
    _one_error(capsys, "big.npz", "means")


# ------------------------------------------------------------ 7. trainings that cannot fit
@pytest.fixture(scope="module")
def synthetic():
    from seds_drake.data import load_training_data

    ds = load_training_data("synthetic")
    return ds.x[::5], ds.x_dot[::5]


def _training_warnings(x, x_dot, **kw) -> list[str]:
    from seds_drake.training import fit_seds
    from seds_drake.training.sanity import TrainingWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fit_seds(x, x_dot, n_components=3, max_iterations=60, **kw)
    return [str(w.message) for w in caught if w.category is TrainingWarning]


def test_bounds_wider_than_the_data_warn_with_the_figures(synthetic):
    from seds_drake.training import EigenvalueBounds

    x, x_dot = synthetic
    wide = _training_warnings(x, x_dot, eigenvalue_bounds=EigenvalueBounds.from_alpha(10.0))
    assert len(wide) == 1
    assert "alpha = 10" in wide[0] and "sigma >= 3.16" in wide[0]
    largest = np.linalg.eigvalsh(np.cov(x, rowvar=False))[-1]
    assert f"largest position variance {largest:.3g}" in wide[0]
    assert not _training_warnings(x, x_dot, eigenvalue_bounds=EigenvalueBounds.from_alpha(1e-3))


def test_demonstrations_moving_away_from_the_attractor_warn_with_the_direction_error(synthetic):
    x, x_dot = synthetic
    away = _training_warnings(x, -x_dot)
    assert len(away) == 1 and "mean direction cosine" in away[0]
    assert "training direction error" in away[0] and "point away from the attractor" in away[0]
    assert not _training_warnings(x, x_dot)


def test_the_checked_flow_is_the_models_flow(model_file):
    from seds_drake.ds.seds import SEDS
    from seds_drake.training.sanity import flow

    model = SEDS.load(model_file)
    x = np.random.default_rng(1).normal(size=(50, 3))
    np.testing.assert_allclose(
        flow(x, model.priors_, model.means_, model.covariances_, model.A_, model.attractor_),
        model.predict(x), rtol=1e-9, atol=1e-12)


def test_train_prints_a_training_warning_as_one_line(tmp_path):
    out = tmp_path / "m.npz"
    done = subprocess.run([*SEDS_DRAKE, "train", "-K", "2", "--alpha", "10", "--max-iterations",
                           "20", "--quiet", "--out", str(out)], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    err = done.stderr.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("seds-drake train: warning: the lower eigenvalue bound alpha = 10 ")
    assert "largest position variance" in err[0]


# ------------------------------------------------------------ 8. jerk-spikes --half-width
@pytest.mark.parametrize("value", ["0", "-1e-3", "nan", "inf"])
def test_jerk_spikes_half_width_is_checked_before_training(value, monkeypatch, capsys):
    import seds_drake.data as data

    _no_work(monkeypatch, (data, "load_training_data"))
    with pytest.raises(SystemExit) as stop:
        main(["jerk-spikes", f"--half-width={value}"])
    assert stop.value.code == 2
    assert "argument --half-width: must be a finite number > 0" in capsys.readouterr().err


# ------------------------------------------------------------ 9. errors before the work
def test_demo_with_an_unknown_scenario_fails_before_any_stage(tmp_path, monkeypatch, capsys):
    import seds_drake.data as data

    _no_work(monkeypatch, (data, "synthetic_reaching"))
    out = tmp_path / "demo"
    assert main(["demo", "--scenarios", "fast_all", "bogus", "--out", str(out)]) == 2
    _one_error(capsys, "--scenarios", "'bogus'")
    assert not out.exists() or not list(out.iterdir())


def test_a_scenario_event_after_the_end_or_a_too_short_duration_is_refused():
    from seds_drake.diagrams.reaching import Event, ReachingConfig
    from seds_drake.diagrams.scenarios import Scenario, minimum_duration

    config = ReachingConfig()
    assert minimum_duration(config) == 2 * max(config.log_period, config.control_period)
    with pytest.raises(ValueError, match=r"events\[0\]: time 3 s is after the end"):
        Scenario("late", "", config, 2.0, events=[Event(3.0, "target", (0.0, 0.0, 0.05))])
    with pytest.raises(ValueError, match=r"events\[0\]: time 2 s is too close to the end"):
        Scenario("late", "", config, 2.0, events=[Event(2.0, "target", (0.0, 0.0, 0.05))])
    with pytest.raises(ValueError, match=r"^duration 0\.0005 s is shorter than two log periods"):
        Scenario("short", "", config, 0.0005)
    Scenario("fine", "", config, 2.0, events=[Event(1.0, "target", (0.0, 0.0, 0.05))])


def test_a_scenario_file_with_a_late_event_is_refused_naming_the_scenario(tmp_path):
    from seds_drake.diagrams.scenarios import load_scenarios

    path = tmp_path / "s.yaml"
    path.write_text("late:\n  description: d\n  config: {}\n  duration: 1.0\n"
                    "  events:\n  - {time: 5.0, kind: target, value: [0.0, 0.0, 0.05]}\n")
    with pytest.raises(ValueError, match=r"late.*events\[0\]: time 5 s is after the end"):
        load_scenarios(path)


# ------------------------------------------------------------ 10. wording
def test_a_file_that_is_not_a_model_says_so_without_allow_pickle(tmp_path, capsys):
    notes = tmp_path / "notes.npz"
    notes.write_text("my notes\n")
    assert main(["random-starts", "--model", str(notes), "--out", str(tmp_path / "r.json")]) == 2
    line = _one_error(capsys, str(notes), "not a readable model file", "not an .npz archive")
    assert "pickle" not in line


@pytest.mark.parametrize("argv", [
    ["random-starts", "-n", "1"],
    ["steady-state"],
    ["study", "overshoot"],
])
def test_a_duration_too_short_to_measure_names_duration(argv, model_file, tmp_path, capsys):
    out = ["--out", str(tmp_path / ("o" if argv[0] == "study" else "o.json"))]
    assert main([*argv, "--model", str(model_file), "--duration", "0.0005", *out]) == 2
    _one_error(capsys, "--duration 0.0005 s is shorter than")


def test_n_jobs_zero_is_refused_when_parsed(model_file, capsys):
    with pytest.raises(SystemExit) as stop:
        main(["random-starts", "--model", str(model_file), "--n-jobs", "0"])
    assert stop.value.code == 2
    assert "argument --n-jobs: must be a non-zero integer" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["train", "sweep", "demo", "random-starts"])
def test_a_negative_seed_names_seed(command, model_file, capsys):
    extra = ["--model", str(model_file)] if command == "random-starts" else []
    with pytest.raises(SystemExit) as stop:
        main([command, *extra, "--seed", "-1"])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "argument --seed: must be from 0 to 4294967295, got -1" in err
    assert "random_state" not in err


# ------------------------------------------------------------ 11. targets out of reach
def test_check_target_refuses_targets_out_of_reach_and_non_finite_ones():
    from seds_drake.diagrams.arm import make_arm_plant
    from seds_drake.diagrams.workspace import robot_frame_origin, tcp_position

    from seds_drake.control.targets import check_target, reach_sphere
    from seds_drake.data.synthetic import TARGET

    arm, _ = make_arm_plant(7)
    centre, radius = reach_sphere(arm)
    # An independent check of the bound: no sampled configuration takes the TCP outside it,
    # and the farthest sampled ones come close to it (the bound is tight for a stretched arm).
    rng = np.random.default_rng(0)
    reached = [np.linalg.norm(tcp_position(arm, rng.uniform(-np.pi, np.pi, 7)) - centre)
               for _ in range(500)]
    assert max(reached) <= radius and max(reached) > 0.95 * radius
    assert radius == pytest.approx(0.7)  # the reach docs/guide.md quotes
    target = np.asarray(TARGET) + robot_frame_origin(arm)
    np.testing.assert_array_equal(check_target(arm, target), target)
    with pytest.raises(ValueError, match=r"is 30 m from the arm's first joint.*beyond its reach"):
        check_target(arm, centre + [30.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="target contains NaN"):
        check_target(arm, [np.nan, 0.0, 0.0])
    with pytest.raises(ValueError, match="margin"):
        check_target(arm, centre + [radius - 0.01, 0.0, 0.0], margin=0.05)
    check_target(arm.plant, target, tcp_frame=arm.tcp_frame)


def test_a_scenario_with_an_unreachable_target_fails_before_the_simulation(model_file,
                                                                           monkeypatch):
    import seds_drake.diagrams.scenarios as S
    from seds_drake.diagrams.reaching import ReachingConfig

    from seds_drake.ds.seds import SEDS

    _no_work(monkeypatch, (S, "simulate_reaching"))
    far = S.Scenario("far", "", ReachingConfig(scale=5.0), 1.0, target=[30.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="scenario 'far': target .* beyond its reach"):
        S.run_scenario(far, SEDS.load(model_file))
    moved = S.Scenario("moved", "", ReachingConfig(scale=5.0), 1.0,
                       events=[S.Event(0.5, "target", (0.0, 5.0, 0.0))])
    with pytest.raises(ValueError, match=r"events\[0\] target .* beyond its reach"):
        S.run_scenario(moved, SEDS.load(model_file))


def _worker_state() -> tuple[int, bool, int]:
    """In a worker: its pid, whether it ignores Ctrl-C, and its parent-death signal."""
    import ctypes

    got = ctypes.c_int(0)
    ctypes.CDLL(None).prctl(2, ctypes.byref(got), 0, 0, 0)  # PR_GET_PDEATHSIG
    return os.getpid(), signal.getsignal(signal.SIGINT) is signal.SIG_IGN, got.value


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="prctl is Linux's")
def test_joblib_workers_ignore_ctrl_c_and_are_killed_with_their_parent():
    from joblib import Parallel, delayed

    from seds_drake.core.processes import in_worker_of

    states = Parallel(n_jobs=2)(delayed(in_worker_of)(os.getpid(), _worker_state)
                                for _ in range(4))
    assert all(pid != os.getpid() for pid, _, _ in states)
    assert all(ignored and death == signal.SIGKILL for _, ignored, death in states)
    assert in_worker_of(os.getpid(), _worker_state)[1:] == (
        signal.getsignal(signal.SIGINT) is signal.SIG_IGN, 0)  # the parent itself is untouched
