"""Hyperparameter study of SEDS training (thesis 4.6.1, Table 4.1), resumable and distributable.

Every (K, eigenvalue bound) cell of the grid is trained ``n_restarts`` times
from different k-means/EM seeds; each restart is one task, run with joblib
on this machine or on a Dask distributed cluster.  When all restarts of a
cell are done, the best (lowest objective) is evaluated with the thesis's
metrics (MSE (4.44), direction error (4.45) and DTW (4.46) of rollouts from
the demonstrations' starts) and one JSON line is appended to the results
file.  A rerun reads that file back and skips the finished cells.
"""

from __future__ import annotations

import json
import os
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from seds_drake.data import Dataset
from seds_drake.evaluation import evaluate_model


@dataclass(frozen=True)
class Cell:
    """One grid point: K Gaussians and a lower eigenvalue bound alpha (None: unconstrained)."""

    n_components: int
    alpha: float | None

    @property
    def bounds(self) -> tuple[float, float] | None:
        """(alpha, beta) with the thesis's beta (``EigenvalueBounds.from_alpha``), or None."""
        from seds_drake.training.bounds import EigenvalueBounds

        return None if self.alpha is None else EigenvalueBounds.from_alpha(self.alpha).as_tuple()


def train_restart(x, x_dot, cell: Cell, restart: int, seed: int, train_kwargs: dict) -> dict:
    """One task: train one restart of one cell; returns its mixture and training info."""
    from seds_drake.training import fit_seds

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RuntimeWarning)
        res = fit_seds(
            x,
            x_dot,
            n_components=cell.n_components,
            eigenvalue_bounds=cell.bounds,
            n_restarts=1,
            random_state=seed + restart,
            n_jobs=1,
            **train_kwargs,
        )
    info = res.info["restarts"][0]
    return {
        "cell": (cell.n_components, cell.alpha),
        "restart": restart,
        "priors": res.priors,
        "means": res.means,
        "covariances": res.covariances,
        "objective": info["objective"],
        "velocity_mse": info.get("mse"),
        "time_s": info["time_s"],
        "status": info["status"],
        "fallback": info["fallback"],
        "warnings": [str(w.message) for w in caught],
    }


def _cell_key(c: Cell) -> tuple:
    return (int(c.n_components), None if c.alpha is None else float(c.alpha))


def read_results(path: str | os.PathLike) -> list[dict]:
    """Finished cells from a results file (JSON lines); a missing file gives []."""
    path = Path(path)
    if not path.exists():
        return []
    out = []
    for line in path.read_text().splitlines():
        line = line.strip()
        if not line:
            continue
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            # A line cut by an interrupted write: that cell is simply redone.
            continue
    return out


def _append(path: Path, record: dict) -> None:
    with open(path, "a") as fh:
        fh.write(json.dumps(record) + "\n")
        fh.flush()
        os.fsync(fh.fileno())


def _finish_cell(cell: Cell, parts: list[dict], dataset: Dataset, spec: str, meta: dict) -> dict:
    from seds_drake.seds import SEDS

    parts = sorted(parts, key=lambda p: p["restart"])
    best = int(np.argmin([p["objective"] for p in parts]))
    p = parts[best]
    model = SEDS.from_gmm(p["priors"], p["means"], p["covariances"])
    metrics = evaluate_model(model, dataset)
    return {
        "data": spec,
        "n_components": cell.n_components,
        "alpha": cell.alpha,
        "beta": None if cell.bounds is None else cell.bounds[1],
        **metrics,
        "stability_margin": model.stability_margin(),
        "objective": p["objective"],
        "objectives": [q["objective"] for q in parts],
        "train_velocity_mse": p.get("velocity_mse"),
        "best_restart": best,
        "train_time_s": float(sum(q["time_s"] for q in parts)),
        "max_restart_time_s": float(max(q["time_s"] for q in parts)),
        "statuses": [q["status"] for q in parts],
        "fallbacks": [q["fallback"] for q in parts],
        **meta,
    }


def run_sweep(
    dataset: Dataset,
    *,
    components=(5, 10, 15, 25, 35, 45),
    alphas=(None, 1e-3, 1e-2),
    n_restarts: int = 4,
    out: str | os.PathLike = "sweep.jsonl",
    spec: str = "custom",
    scheduler=None,
    n_jobs: int = 1,
    random_state: int = 0,
    train_kwargs: dict | None = None,
    verbose: bool = False,
) -> list[dict]:
    """Train every (K, alpha) cell ``n_restarts`` times and append one JSON line per finished cell.

    Parameters
    ----------
    dataset : Dataset
        Pre-processed training data (attractor at the origin).
    components : sequence of int
        Values of K.
    alphas : sequence of float or None
        Lower eigenvalue bounds (data units squared); None means no
        constraint; beta = 100 alpha.
    n_restarts : int
        Restarts per cell (the thesis used 4); the best objective is kept.
    out : path
        Results file (JSON lines); finished cells found in it are skipped.
    spec : str
        Name of the data set, stored with every result and part of the
        resume key.
    scheduler : None, str or dask.distributed.Client
        None runs the tasks with joblib (``n_jobs`` processes); an address
        such as ``"tcp://host:8786"`` or a ``Client`` runs them on Dask.
    n_jobs : int
        joblib workers when no scheduler is given.
    random_state : int
        Restart r of every cell uses seed ``random_state + r``.
    train_kwargs : dict
        Further arguments of :func:`seds_drake.training.fit_seds` (solver,
        objective, max_iterations, tol).

    Returns
    -------
    list of dict, every cell of the grid (read back or newly computed), in grid order.
    """
    comps = [int(k) for k in components]
    if not comps or min(comps) < 1:
        raise ValueError(f"components must be positive integers, got {components!r}")
    al = [None if a is None else float(a) for a in alphas]
    if any(a is not None and not a > 0 for a in al):
        raise ValueError(f"alphas must be positive or None, got {alphas!r}")
    if int(n_restarts) < 1:
        raise ValueError(f"n_restarts must be >= 1, got {n_restarts}")
    train_kwargs = dict(train_kwargs or {})
    meta = {
        "n_restarts": int(n_restarts),
        "solver": train_kwargs.get("solver", "default"),
        "objective_kind": train_kwargs.get("objective", "likelihood"),
        # Part of the resume key: a cell trained with another iteration limit
        # is a different result.
        "max_iterations": train_kwargs.get("max_iterations"),
    }
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    grid = [Cell(k, a) for k in comps for a in al]

    def key_of(rec):
        return (rec.get("data"), rec["n_components"], rec["alpha"], rec.get("n_restarts"),
                rec.get("solver"), rec.get("objective_kind"), rec.get("max_iterations"))

    done = {key_of(r): r for r in read_results(out)}

    def rec_key(c):
        return (spec, *_cell_key(c), meta["n_restarts"], meta["solver"], meta["objective_kind"],
                meta["max_iterations"])

    todo = [c for c in grid if rec_key(c) not in done]
    if verbose:
        print(f"{len(grid) - len(todo)} of {len(grid)} cells already in {out}", flush=True)
    x = np.asarray(dataset.x, dtype=float)
    v = np.asarray(dataset.x_dot, dtype=float)
    tasks = [(c, r) for c in todo for r in range(int(n_restarts))]
    parts: dict[tuple, list[dict]] = {}
    by_key = {_cell_key(c): c for c in todo}
    t0 = time.perf_counter()

    def collect(result: dict) -> None:
        key = tuple(result["cell"])
        parts.setdefault(key, []).append(result)
        if len(parts[key]) == int(n_restarts):
            cell = by_key[key]
            rec = _finish_cell(cell, parts.pop(key), dataset, spec, meta)
            _append(out, rec)
            done[rec_key(cell)] = rec
            if verbose:
                a = "none" if cell.alpha is None else f"{cell.alpha:g}"
                print(
                    f"cell K={cell.n_components:3d} alpha={a:>6}: mse {rec['mse']:.4g} "
                    f"dtw {rec['dtw']:.4g} dir {rec['direction_error']:.4g} "
                    f"train {rec['train_time_s']:.1f} s  ({time.perf_counter() - t0:.0f} s)",
                    flush=True,
                )

    if tasks:
        if scheduler is not None:
            _run_dask(scheduler, x, v, tasks, random_state, train_kwargs, collect)
        else:
            _run_joblib(n_jobs, x, v, tasks, random_state, train_kwargs, collect)
    return [done[rec_key(c)] for c in grid]


def _run_joblib(n_jobs, x, v, tasks, seed, train_kwargs, collect) -> None:
    if n_jobs == 1:
        for c, r in tasks:
            collect(train_restart(x, v, c, r, seed, train_kwargs))
        return
    from joblib import Parallel, delayed

    par = Parallel(n_jobs=n_jobs, return_as="generator_unordered")
    for result in par(delayed(train_restart)(x, v, c, r, seed, train_kwargs) for c, r in tasks):
        collect(result)


def _run_dask(scheduler, x, v, tasks, seed, train_kwargs, collect) -> None:
    from dask.distributed import Client, as_completed

    own = not isinstance(scheduler, Client)
    client = Client(scheduler) if own else scheduler
    try:
        xf, vf = client.scatter([x, v], broadcast=True)
        futures = [
            client.submit(train_restart, xf, vf, c, r, seed, train_kwargs, pure=False)
            for c, r in tasks
        ]
        for fut in as_completed(futures):
            collect(fut.result())
    finally:
        if own:
            client.close()


def format_table(records: list[dict]) -> str:
    """Results in the layout of the thesis's Table 4.1, plus training time.

    Columns: MSE, DTW, Direction Error, Number of Gaussians, No Const.,
    one indicator column per lower bound alpha, and training time (sum over
    restarts, seconds).
    """
    alphas = sorted({r["alpha"] for r in records if r["alpha"] is not None})
    head = ["MSE", "DTW", "Direction Error", "Number of Gaussians", "No Const."]
    head += [f"alpha={a:g}" for a in alphas] + ["Train time [s]"]
    rows = []
    for r in sorted(records, key=lambda r: (r["n_components"], -1 if r["alpha"] is None
                                            else r["alpha"])):
        row = [f"{r['mse']:.4g}", f"{r['dtw']:.5g}", f"{r['direction_error']:.4g}",
               str(r["n_components"]), "1" if r["alpha"] is None else "0"]
        row += ["1" if r["alpha"] == a else "0" for a in alphas]
        row.append(f"{r['train_time_s']:.1f}")
        rows.append(row)
    widths = [max(len(h), *(len(row[i]) for row in rows)) if rows else len(h)
              for i, h in enumerate(head)]
    lines = ["  ".join(h.rjust(w) for h, w in zip(head, widths, strict=True))]
    lines += ["  ".join(c.rjust(w) for c, w in zip(row, widths, strict=True)) for row in rows]
    return "\n".join(lines)
