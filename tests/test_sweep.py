"""Tests of the hyperparameter sweep: tiny grid, resume, Table 4.1 layout, Dask LocalCluster."""

from __future__ import annotations

import json

import numpy as np
import pytest

from seds_drake import sweep as S
from seds_drake.data import Dataset
from seds_drake.rollout import rollout
from seds_drake.seds import random_stable_seds

KW = {"solver": "nlopt", "max_iterations": 40}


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
    lines = [json.loads(s) for s in out.read_text().splitlines()]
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
    assert len(out.read_text().splitlines()) == 2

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
