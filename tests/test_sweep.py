"""Tests of the hyperparameter sweep: tiny grid, resume, Table 4.1 layout, Dask LocalCluster."""

from __future__ import annotations

import json

import numpy as np
import pytest

from seds_drake.data import Dataset
from seds_drake.ds.rollout import rollout
from seds_drake.ds.seds import random_stable_seds
from seds_drake.studies import sweep as S

KW = {"solver": "nlopt", "max_iterations": 40}


def _records(out) -> list[str]:
    """The lines of a run log after its header line."""
    header, *lines = out.read_text().splitlines()
    assert json.loads(header)["format"] == "seds-drake-run-log"
    return lines


@pytest.fixture(scope="module")
def dataset() -> Dataset:
    model = random_stable_seds(2, 2, rng=1)
    starts = np.array([[1.0, 0.5], [-0.8, 0.9]])
    ro = rollout(model, starts, dt=0.05, n_steps=30)
    x = ro.x.reshape(-1, 2)
    t = np.tile(ro.t[:31] if len(ro.t) > 30 else ro.t, 2)[: len(x)]
    idx = np.repeat([0, 1], len(x) // 2)
    return Dataset(x=x, x_dot=model.predict(x), demo_index=idx, t=t, q=None)


def test_tiny_grid_writes_one_line_per_cell_and_resume_skips(dataset, tmp_path, monkeypatch):
    out = tmp_path / "s.jsonl"
    recs = S.run_sweep(dataset, components=[1, 2], alphas=[None, 0.05], n_restarts=2, out=out,
                       spec="tiny", train_kwargs=KW)
    assert len(recs) == 4
    lines = [json.loads(s) for s in _records(out)]
    assert len(lines) == 4
    for r in lines:
        assert r["stability_margin"] < 0
        assert len(r["objectives"]) == 2
        assert r["objective"] == min(r["objectives"])
        assert np.isfinite([r["mse"], r["dtw"], r["direction_error"]]).all()
    # a rerun trains nothing: any training call would fail the test
    monkeypatch.setattr(S, "train_restart", lambda *a, **k: pytest.fail("cell recomputed"))
    again = S.run_sweep(dataset, components=[1, 2], alphas=[None, 0.05], n_restarts=2, out=out,
                        spec="tiny", train_kwargs=KW)
    assert [r["mse"] for r in again] == [r["mse"] for r in recs]
    table = S.format_table(again)
    head = table.splitlines()[0].split("  ")
    head = [h.strip() for h in head if h.strip()]
    assert head[:5] == ["MSE", "DTW", "Direction Error", "Number of Gaussians", "No Const."]
    assert head[5] == "alpha=0.05" and head[-1] == "Train time [s]"


def test_interrupted_sweep_recomputes_only_missing_cells(dataset, tmp_path, monkeypatch):
    out = tmp_path / "s.jsonl"
    S.run_sweep(dataset, components=[1], alphas=[None], n_restarts=1, out=out, spec="tiny",
                train_kwargs=KW)
    with open(out, "a") as fh:
        fh.write('{"data": "tiny", "n_comp')  # a line cut by an interrupted write
    calls = []
    real = S.train_restart

    def counting(x, v, cell, r, seed, kw):
        calls.append((cell.n_components, cell.alpha))
        return real(x, v, cell, r, seed, kw)

    monkeypatch.setattr(S, "train_restart", counting)
    recs = S.run_sweep(dataset, components=[1, 2], alphas=[None], n_restarts=1, out=out,
                       spec="tiny", train_kwargs=KW)
    assert calls == [(2, None)]
    assert [r["n_components"] for r in recs] == [1, 2]


def test_a_different_iteration_limit_is_not_resumed(dataset, tmp_path, monkeypatch):
    out = tmp_path / "s.jsonl"
    first = S.run_sweep(dataset, components=[1], alphas=[None], n_restarts=1, out=out,
                        spec="tiny", train_kwargs=KW)
    assert first[0]["max_iterations"] == KW["max_iterations"]
    assert first[0]["train_velocity_mse"] >= 0
    calls = []
    real = S.train_restart

    def counting(x, v, cell, r, seed, kw):
        calls.append(kw["max_iterations"])
        return real(x, v, cell, r, seed, kw)

    monkeypatch.setattr(S, "train_restart", counting)
    S.run_sweep(dataset, components=[1], alphas=[None], n_restarts=1, out=out, spec="tiny",
                train_kwargs={**KW, "max_iterations": 20})
    assert calls == [20]
    assert len(_records(out)) == 2

def test_joblib_parallel_matches_serial(dataset, tmp_path):
    a = S.run_sweep(dataset, components=[2], alphas=[None], n_restarts=2, out=tmp_path / "a",
                    spec="tiny", train_kwargs=KW)
    b = S.run_sweep(dataset, components=[2], alphas=[None], n_restarts=2, out=tmp_path / "b",
                    spec="tiny", train_kwargs=KW, n_jobs=2)
    np.testing.assert_allclose(a[0]["objectives"], b[0]["objectives"], rtol=1e-9)


def test_dask_local_cluster_gives_the_same_cells(dataset, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    local = S.run_sweep(dataset, components=[1, 2], alphas=[0.05], n_restarts=1,
                        out=tmp_path / "l", spec="tiny", train_kwargs=KW)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            remote = S.run_sweep(dataset, components=[1, 2], alphas=[0.05], n_restarts=1,
                                 out=tmp_path / "d", spec="tiny", train_kwargs=KW,
                                 scheduler=client)
    np.testing.assert_allclose([r["mse"] for r in remote], [r["mse"] for r in local], rtol=1e-8)


def test_bad_grid(dataset, tmp_path):
    with pytest.raises(ValueError, match="components"):
        S.run_sweep(dataset, components=[0], out=tmp_path / "x")
    with pytest.raises(ValueError, match="alphas"):
        S.run_sweep(dataset, components=[1], alphas=[-1.0], out=tmp_path / "x")


# ---------------------------------------------------------------- resume defects


def _counting(monkeypatch, calls):
    real = S.train_restart

    def counting(x, v, cell, r, seed, kw):
        calls.append((cell.n_components, cell.alpha, seed))
        return real(x, v, cell, r, seed, kw)

    monkeypatch.setattr(S, "train_restart", counting)


def test_a_torn_last_line_does_not_swallow_the_next_record(dataset, tmp_path, monkeypatch):
    out = tmp_path / "s.jsonl"
    S.run_sweep(dataset, components=[1], alphas=[None], n_restarts=1, out=out, spec="tiny",
                train_kwargs=KW)
    with open(out, "a") as fh:
        fh.write('{"data": "tiny", "n_comp')  # a line cut by an interrupted write
    with pytest.warns(UserWarning, match="line 3"):  # after the header and the first cell
        S.run_sweep(dataset, components=[1, 2], alphas=[None], n_restarts=1, out=out,
                    spec="tiny", train_kwargs=KW)
    calls = []
    _counting(monkeypatch, calls)
    again = S.run_sweep(dataset, components=[1, 2], alphas=[None], n_restarts=1, out=out,
                        spec="tiny", train_kwargs=KW)
    assert calls == []  # the second cell's record was kept, so it is not trained again
    assert [r["n_components"] for r in again] == [1, 2]
    assert [json.loads(s)["n_components"] for s in _records(out)] == [1, 2]


def test_a_json_line_that_is_not_a_record_is_skipped_with_a_warning(dataset, tmp_path):
    out = tmp_path / "s.jsonl"
    out.write_text('{"format": "seds-drake-run-log", "version": 1}\n{}\n[1, 2]\n')
    with pytest.warns(UserWarning, match="line 2"):
        recs = S.run_sweep(dataset, components=[1], alphas=[None], n_restarts=1, out=out,
                           spec="tiny", train_kwargs=KW)
    assert [r["n_components"] for r in recs] == [1]


def test_seed_and_data_folder_are_part_of_the_resume_key(dataset, tmp_path, monkeypatch):
    out = tmp_path / "s.jsonl"
    S.run_sweep(dataset, components=[1], alphas=[None], n_restarts=1, out=out, spec="tiny",
                train_kwargs=KW, random_state=0, data_dir=tmp_path / "a")
    calls = []
    _counting(monkeypatch, calls)
    S.run_sweep(dataset, components=[1], alphas=[None], n_restarts=1, out=out, spec="tiny",
                train_kwargs=KW, random_state=1, data_dir=tmp_path / "a")
    assert calls == [(1, None, 1)]
    S.run_sweep(dataset, components=[1], alphas=[None], n_restarts=1, out=out, spec="tiny",
                train_kwargs=KW, random_state=0, data_dir=tmp_path / "b")
    assert calls == [(1, None, 1), (1, None, 0)]
    S.run_sweep(dataset, components=[1], alphas=[None], n_restarts=1, out=out, spec="tiny",
                train_kwargs=KW, random_state=0, data_dir=tmp_path / "a")
    assert len(calls) == 2  # the first run's cell is still found
    assert len(_records(out)) == 3


def test_a_second_sweep_on_a_file_in_use_fails_fast_and_writes_nothing(dataset, tmp_path):
    import subprocess
    import sys

    out = tmp_path / "s.jsonl"
    holder = subprocess.Popen(
        [sys.executable, "-c",
         "import fcntl, sys, time\n"
         f"fh = open({str(out)!r}, 'a')\n"
         "fcntl.flock(fh, fcntl.LOCK_EX)\n"
         "print('locked', flush=True)\n"
         "sys.stdin.read()\n"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(OSError, match="in use"):
            S.run_sweep(dataset, components=[1], alphas=[None], n_restarts=1, out=out,
                        spec="tiny", train_kwargs=KW)
    finally:
        holder.communicate("")
    assert out.read_text() == ""


def test_verbose_says_when_a_cell_starts_and_ends(dataset, tmp_path, capsys):
    S.run_sweep(dataset, components=[1], alphas=[None], n_restarts=1, out=tmp_path / "s.jsonl",
                spec="tiny", train_kwargs=KW, verbose=True)
    lines = capsys.readouterr().out.splitlines()
    started = [i for i, s in enumerate(lines) if "K=  1" in s and "started" in s]
    ended = [i for i, s in enumerate(lines) if "K=  1" in s and "mse" in s]
    assert started and ended and started[0] < ended[0], lines
