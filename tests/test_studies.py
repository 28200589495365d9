"""Studies over closed-loop runs on the runner: reproducible random starts, statuses, resume,
a local Dask cluster giving the serial records, scenarios whose signals survive a resume."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from seds_drake.diagrams import studies as St
from seds_drake.diagrams.reaching import ReachingConfig, ReachingDiverged
from seds_drake.diagrams.scenarios import Scenario
from seds_drake.diagrams.studies import random_starts as RS
from seds_drake.diagrams.studies import scenario_batch as SB
from seds_drake.diagrams.studies import steady_state as SS

from seds_drake.data import preprocess, synthetic_reaching
from seds_drake.ds.seds import SEDS

SHORT = 0.3  # simulated seconds: enough to exercise a run, not to converge


@pytest.fixture(scope="module")
def model():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = preprocess(synthetic_reaching())
        return SEDS(n_components=4, max_iterations=100, eigenvalue_bounds=(1e-3, 1e-1)).fit(
            ds.x, ds.x_dot
        )


@pytest.fixture(scope="module")
def serial(model, tmp_path_factory):
    out = tmp_path_factory.mktemp("rs") / "random_starts.jsonl"
    return out, St.random_start_study(model, n=3, seed=0, duration=SHORT, out=out)


def _fail(*_args, **_kwargs):
    pytest.fail("a finished run was run again")


def test_each_start_comes_from_its_own_stream(serial):
    _, result = serial
    demo = St.demonstration_start_offsets()
    assert result["n_runs"] == 3 == len(result["runs"]) == len(result["final_errors_m"])
    for run in result["runs"]:
        rng = St.random_start_rng(0, run["index"])
        draws = St.random_start_offsets(run["draws"], rng, demo)
        np.testing.assert_array_equal(run["start_offset_m"], draws[-1])
        assert run["status"] in ("converged", "not converged")
        assert len(run["q0"]) == 5
    assert result["start_offsets_m"] == [r["start_offset_m"] for r in result["runs"]]


def test_a_rerun_reads_the_runs_back(serial, model, monkeypatch):
    out, first = serial
    monkeypatch.setattr(RS, "random_start_run", _fail)
    again = St.random_start_study(model, n=3, seed=0, duration=SHORT, out=out)
    assert again == first
    lines = out.read_text().splitlines()
    assert json.loads(lines[0])["format"] == "seds-drake-run-log"
    assert [json.loads(s)["key"]["index"] for s in lines[1:]] == [0, 1, 2]


def test_a_longer_study_reuses_the_first_runs(serial, model, monkeypatch):
    out, first = serial
    calls = []
    real = St.random_start_run

    def counting(model_file, config, seed, index, *rest):
        calls.append(index)
        return real(model_file, config, seed, index, *rest)

    monkeypatch.setattr(RS, "random_start_run", counting)
    more = St.random_start_study(model, n=4, seed=0, duration=SHORT, out=out.with_name("b.jsonl"))
    assert calls == [0, 1, 2, 3]
    calls.clear()
    out.with_name("c.jsonl").write_text(out.read_text())
    resumed = St.random_start_study(model, n=4, seed=0, duration=SHORT,
                                    out=out.with_name("c.jsonl"))
    assert calls == [3]
    assert resumed["runs"] == more["runs"] and resumed["runs"][:3] == first["runs"]


def test_a_local_dask_cluster_gives_the_serial_records(serial, model):
    distributed = pytest.importorskip("dask.distributed")
    _, local = serial
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        # An address, as the commands' --scheduler gives it: the study opens its own client.
        remote = St.random_start_study(model, n=3, seed=0, duration=SHORT,
                                       scheduler=cluster.scheduler_address)
    assert remote == local


def test_unreachable_and_diverged_runs_are_recorded_with_their_reason(model, monkeypatch):
    far = np.array([[3.0, 3.0, 3.0], [3.1, 3.1, 3.1]])  # metres beyond the arm's reach
    model_file = St.ModelFile.of(model)
    config = ReachingConfig(scale=2.0)
    run = St.random_start_run(model_file, config, 0, 0, SHORT, far, max_draws=2)
    assert run["status"] == "unreachable" and run["q0"] is None and run["draws"] == 2
    assert "2 draws" in run["reason"]

    def runaway(*_args, **_kwargs):
        raise ReachingDiverged("run stopped at t = 0.1 s: a link speed exceeded 20 rad/s")

    monkeypatch.setattr(RS, "simulate_reaching", runaway)
    result = St.random_start_study(model, n=2, seed=3, duration=SHORT)
    assert result["converged"] == 0
    assert [d["index"] for d in result["diverged"]] == [0, 1]
    assert "link speed" in result["diverged"][0]["reason"]
    assert result["worst_final_error_m"] == np.inf
    assert set(result["diverged"][0]) >= {"start_offset_m", "q0", "reason"}


def test_steady_state_study_resumes(model, tmp_path, monkeypatch):
    out = tmp_path / "ss.jsonl"
    rows = St.steady_state_study(model, scales=(2.0,), reference_orders=(1, 3), duration=SHORT,
                                 out=out)
    assert [(r["scale"], r["reference"]) for r in rows] == [(2.0, "vel"), (2.0, "vel, acc, jerk")]
    assert all(r["finite"] for r in rows)
    monkeypatch.setattr(SS, "scenario_run", _fail)
    again = St.steady_state_study(model, scales=(2.0,), reference_orders=(1, 3),
                                  duration=SHORT, out=out)
    assert again == rows


def test_scenario_runs_keep_their_signals_for_a_resume(model, tmp_path, monkeypatch):
    short = Scenario("short", "a short reach", ReachingConfig(scale=2.0), duration=SHORT)
    out = tmp_path / "runs.jsonl"
    first = St.run_scenarios([short, short], model, out=out)
    assert list(first) == ["short"]
    files = list((tmp_path / "runs_signals").glob("short-*.npz"))
    assert len(files) == 1
    memory = St.run_scenarios([short], model)  # no file: signals kept in memory
    monkeypatch.setattr(SB, "scenario_run", _fail)
    again = St.run_scenarios([short], model, out=out)
    for res in (again["short"], memory["short"]):
        np.testing.assert_array_equal(res.run.t, first["short"].run.t)
        np.testing.assert_array_equal(res.run["tcp_position"], first["short"].run["tcp_position"])
        np.testing.assert_array_equal(res.target_world, first["short"].target_world)
        assert res.metrics["final_error_m"] == first["short"].metrics["final_error_m"]
    assert again["short"].metrics == first["short"].metrics


def test_steady_state_keeps_the_given_configuration_apart_from_scale_and_orders(model, tmp_path):
    out = tmp_path / "ss.jsonl"
    St.steady_state_study(model, scales=(3.0,), reference_orders=(2,), duration=0.2, out=out,
                          config=ReachingConfig(null_space=False, scale=1.0), friction=0.5)
    header, line = out.read_text().splitlines()
    assert json.loads(header)["format"] == "seds-drake-run-log"
    config = json.loads(line)["key"]["scenario"]["config"]
    assert config["null_space"] is False
    assert (config["scale"], config["reference_orders"], config["link_friction"]) == (3.0, 2, 0.5)


def test_run_records_carry_the_limit_metrics_and_statuses(serial):
    _, result = serial
    for run in result["runs"]:
        limits = run["limits"]
        assert len(limits["peak_link_speed_rad_s"]) == 5 == len(limits["saturated_ticks_per_joint"])
        assert limits["velocity_limits_rad_s"] == [4.0, 4.0, 4.0, 4.0, 5.0]
        assert run["stopped_by_limit"] == (run["status"] in St.STOPPED_BY_LIMIT)
    assert sum(result["statuses"].values()) == result["n_runs"]
    assert set(result["statuses"]) == set(St.RANDOM_START_STATUSES)


def test_a_run_faster_than_a_velocity_limit_is_stopped_by_a_limit(model, monkeypatch):
    import seds_drake.diagrams.arm as arm

    monkeypatch.setattr(arm, "joint_velocity_limits", lambda a: np.full(a.n_dof, 1e-3))
    run = St.random_start_run(St.ModelFile.of(model), ReachingConfig(scale=2.0), 0, 0, SHORT,
                              St.demonstration_start_offsets())
    assert run["status"] == "velocity limit" and run["stopped_by_limit"]
    assert "link speed" in run["reason"] and "> 0.001 rad/s" in run["reason"]
    assert run["limits"]["velocity_limit_exceeded"]


def test_joints_at_their_limits_are_named():
    from types import SimpleNamespace

    from seds_drake.diagrams.arm import make_arm_plant

    Reaching = SimpleNamespace(arm=make_arm_plant(5)[0])  # the part of a ReachingDiagram read

    q = np.array([-0.97, 0.5, 0.0, 2.49, 0.0])
    text = RS._joints_at_limits(Reaching, q)
    assert "joint1 at its lower limit" in text and "joint4 at its upper limit" in text
    assert RS._joints_at_limits(Reaching, np.zeros(5) + 0.3) == ""


def test_overshoot_study_on_tiny_settings(model, tmp_path):
    cases = ["ideal", "1-tick delay"]
    rows = St.overshoot_study(model, cases=cases, duration=SHORT, out=tmp_path / "o.jsonl")
    assert [(r["case"], r["run"]) for r in rows] == [
        (c, s) for c in cases for s in St.OVERSHOOT_SCENARIOS
    ]
    for r in rows:
        assert r["diverged"] is None and len(r["overshoot_m"]) == 3
        assert r["max_overshoot_m"] == max(r["overshoot_m"])
        assert r["peak_tcp_speed_m_s"] > 0
    assert rows[2]["config"] == {"actuator_limits": False, "actuation_delay_ticks": 1}
    text = St.format_overshoot(rows)
    assert "1-tick delay" in text and "overshoot x / y / z" in text
    with pytest.raises(ValueError, match="unknown overshoot case"):
        St.overshoot_study(model, cases=["nope"])


# ------------------------------------------------------------ where the starts are drawn


@pytest.fixture(scope="module")
def task_model(model):
    """The module's model with the task a trained model file records (region, attractor, m)."""
    import copy

    from seds_drake.data import record_task

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = preprocess(synthetic_reaching())
    return record_task(copy.deepcopy(model), ds)


def test_the_starts_come_from_the_models_own_region(task_model, tmp_path):
    from seds_drake.data.synthetic import TARGET

    box = St.start_box(task_model)
    assert box.source == "model" and box.margin == St.START_MARGIN_M == 0.05
    np.testing.assert_array_equal(box.target, task_model.data_attractor_)
    np.testing.assert_array_equal(box.points, task_model.start_region_)
    corners = task_model.start_region_ + task_model.data_attractor_ + [[-0.05], [0.05]]
    np.testing.assert_allclose(box.corners, corners, rtol=0, atol=1e-15)
    # The region is that of the preprocessed starts, not the raw synthetic box.
    assert not np.allclose(box.points, St.demonstration_start_offsets()[[0, 1]])
    result = St.random_start_study(task_model, n=3, seed=0, duration=SHORT,
                                   out=tmp_path / "rs.jsonl")
    starts = np.array(result["start_offsets_m"]) + result["target_m"]
    assert np.all((starts >= corners[0]) & (starts <= corners[1]))
    assert result["start_box_source"] == "model"
    np.testing.assert_allclose(result["start_box_m"], corners, atol=1e-15)
    for run in result["runs"]:
        rng = St.random_start_rng(0, run["index"])
        draws = St.random_start_offsets(run["draws"], rng, task_model.start_region_)
        np.testing.assert_array_equal(run["start_offset_m"], draws[-1])
    key = json.loads((tmp_path / "rs.jsonl").read_text().splitlines()[1])["key"]
    assert key["target"] == task_model.data_attractor_.tolist() != list(TARGET)
    assert "start_margin_m" not in key


def test_a_model_without_a_region_draws_in_the_synthetic_box_with_a_warning(model):
    from seds_drake.data.synthetic import TARGET

    assert getattr(model, "start_region_", None) is None
    with pytest.warns(St.StartBoxWarning, match="records no start region.*--box"):
        box = St.start_box(model)
    assert box.source == "synthetic" and box.margin == 0.05
    np.testing.assert_array_equal(box.points, St.demonstration_start_offsets())
    np.testing.assert_array_equal(box.target, TARGET)


def test_a_given_box_overrides_the_region(task_model, tmp_path):
    lower, upper = [0.3, -0.45, 0.0], [0.45, -0.25, 0.2]
    box = St.start_box(task_model, box=[*lower, *upper])
    assert box.source == "box" and box.margin == 0.0
    np.testing.assert_allclose(box.corners, [lower, upper], atol=1e-15)
    out = tmp_path / "box.jsonl"
    result = St.random_start_study(task_model, n=4, seed=1, duration=SHORT, out=out,
                                   box=[*lower, *upper])
    starts = np.array(result["start_offsets_m"]) + result["target_m"]
    assert np.all((starts >= lower) & (starts <= upper))
    assert json.loads(out.read_text().splitlines()[1])["key"]["start_margin_m"] == 0.0


@pytest.mark.parametrize(
    ("box", "match"),
    [
        ([0.3, -0.4, 0.0, 0.2, -0.2, 0.2], "minimum must be below the maximum along x"),
        ([0.3, -0.4, 0.0, 0.4, -0.4, 0.2], "along y"),
        ([0.3, -0.4, 0.0, 0.4, -0.2], "6 finite numbers"),
        ([0.3, -0.4, np.nan, 0.4, -0.2, 0.2], "6 finite numbers"),
    ],
)
def test_a_bad_box_is_refused(task_model, box, match):
    with pytest.raises(ValueError, match=match):
        St.start_box(task_model, box=box)


def test_a_box_beyond_reach_is_refused_and_one_partly_beyond_warned_about(task_model,
                                                                           monkeypatch):
    monkeypatch.setattr(RS, "run_tasks", lambda *a, **k: _fail())
    with pytest.raises(ValueError, match="wholly beyond the arm's reach"):
        St.random_start_study(task_model, n=1, box=[3, 3, 3, 4, 4, 4])
    monkeypatch.setattr(RS, "run_tasks", lambda *a, **k: [])
    monkeypatch.setattr(RS, "summarize_random_starts",
                        lambda records: St.RandomStartSummary.of([], []))
    with pytest.warns(UserWarning, match="beyond its reach of"):
        St.random_start_study(task_model, n=1, box=[0.3, -0.4, 0.0, 1.5, -0.2, 0.2])


def test_a_model_in_millimetres_is_refused(task_model):
    import copy

    mm = copy.deepcopy(task_model)
    mm.units_ = "mm"
    with pytest.raises(ValueError, match="the model is in mm"):
        St.start_box(mm)
