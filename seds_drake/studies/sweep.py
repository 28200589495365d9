"""Hyperparameter study of SEDS training (thesis 4.6.1, Table 4.1), resumable and distributable.

Every (K, eigenvalue bound) cell of the grid is trained ``n_restarts`` times
from different k-means/EM seeds; each restart is one task, run with
:func:`seds_drake.studies.parallel.execute` in this process, with joblib or on a
Dask distributed cluster.  When all restarts of a cell are done, the best
(lowest objective) is evaluated with the thesis's metrics (MSE (4.44),
direction error (4.45) and DTW (4.46) of rollouts from the demonstrations'
starts) and one JSON line is appended to the results file
(:class:`seds_drake.studies.run_log.RunLog`: locked while the sweep runs, torn and
foreign lines handled).  A rerun reads that file back and skips the cells
whose key it finds; the key holds everything that changes a cell's result:
data set name, data folder and a digest of the training data, K, alpha,
restarts, seed and every training setting (solver, objective, iterations).
"""

from __future__ import annotations

import os
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from seds_drake.data import Dataset
from seds_drake.studies.evaluation import evaluate_model
from seds_drake.studies.parallel import execute
from seds_drake.studies.run_log import RunLog, array_digest, plain, read_records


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


def _label(cell: Cell) -> str:
    a = "none" if cell.alpha is None else f"{cell.alpha:g}"
    return f"cell K={cell.n_components:3d} alpha={a:>6}"


def train_restart(x, x_dot, cell: Cell, restart: int, seed: int, train_kwargs: dict) -> dict:
    """One task: train one restart of one cell; returns its mixture and training info.

    ``train_kwargs`` go to :func:`seds_drake.training.fit_seds`; with
    ``verbose`` set, the start of the restart and the trainer's own progress
    are printed (on the worker that runs it).
    """
    from seds_drake.training import fit_seds

    if train_kwargs.get("verbose"):
        print(f"{_label(cell)}: restart {restart + 1} started", flush=True)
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
    info = res.info.restarts[0]
    return {
        "cell": (cell.n_components, cell.alpha),
        "restart": restart,
        "priors": res.priors,
        "means": res.means,
        "covariances": res.covariances,
        "objective": info.objective,
        "velocity_mse": info.mse,
        "time_s": info.time_s,
        "status": info.status,
        "fallback": info.fallback,
        "warnings": [str(w.message) for w in caught],
    }


def _cell_key(c: Cell) -> tuple:
    return (int(c.n_components), None if c.alpha is None else float(c.alpha))


#: Fields :func:`format_table` needs; a line without them is not a cell.
_CELL_FIELDS = ("n_components", "alpha", "mse", "dtw", "direction_error", "train_time_s")


def _is_cell(record: dict) -> bool:
    return all(name in record for name in _CELL_FIELDS)


def read_results(path: str | os.PathLike) -> list[dict]:
    """Finished cells from a results file (JSON lines); a missing file gives [].

    A line cut by an interrupted write is ignored; lines that are not cells
    are skipped with a :class:`~seds_drake.studies.run_log.RunLogWarning`.
    """
    return read_records(path, is_record=_is_cell)


def _finish_cell(cell: Cell, parts: list[dict], dataset: Dataset, spec: str, meta: dict) -> dict:
    from seds_drake.ds.seds import SEDS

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
    data_dir: str | os.PathLike | None = None,
    provenance: dict | None = None,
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
        It is locked while the sweep runs: a second sweep on the same file
        fails at once with :class:`~seds_drake.studies.run_log.RunLogLocked`.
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
        objective, max_iterations, tol); all of them are part of the key.
    verbose : bool
        Print a line when a restart of a cell starts (from the worker that
        trains it, with the trainer's own progress after it) and when a
        cell is finished.
    data_dir : path, optional
        The folder the data set was read from, stored with every result and
        part of the resume key.
    provenance : dict, optional
        Stored with every new record and not part of the key: what ran and
        where (:func:`seds_drake.core.provenance.provenance`).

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
    train_kwargs = {k: v for k, v in (train_kwargs or {}).items() if k != "verbose"}
    x = np.asarray(dataset.x, dtype=float)
    v = np.asarray(dataset.x_dot, dtype=float)
    meta = {
        "n_restarts": int(n_restarts),
        "solver": train_kwargs.get("solver", "default"),
        "objective_kind": train_kwargs.get("objective", "likelihood"),
        "max_iterations": train_kwargs.get("max_iterations"),
        "seed": int(random_state),
        "data_dir": None if data_dir is None else str(Path(data_dir).resolve()),
        "data_digest": array_digest(x, v),
    }
    grid = [Cell(k, a) for k in comps for a in al]

    def key_of(c: Cell) -> dict:
        return plain({
            "data": spec,
            "data_dir": meta["data_dir"],
            "data_digest": meta["data_digest"],
            "n_components": c.n_components,
            "alpha": c.alpha,
            "n_restarts": meta["n_restarts"],
            "seed": meta["seed"],
            "train": dict(sorted(train_kwargs.items())),
        })

    with RunLog(out) as log:
        todo = [c for c in grid if not log.has(key_of(c))]
        if verbose:
            print(f"{len(grid) - len(todo)} of {len(grid)} cells already in {out}", flush=True)
        task_kwargs = {**train_kwargs, "verbose": True} if verbose else train_kwargs
        tasks = [(c, r, int(random_state), task_kwargs) for c in todo
                 for r in range(int(n_restarts))]
        parts: dict[tuple, list[dict]] = {}
        by_key = {_cell_key(c): c for c in todo}
        t0 = time.perf_counter()
        # Looked up here, not bound at import, so that a replaced train_restart is used.
        for _, result in execute(train_restart, tasks, shared=(x, v), n_jobs=n_jobs,
                                 scheduler=scheduler):
            key = tuple(result["cell"])
            parts.setdefault(key, []).append(result)
            if len(parts[key]) < int(n_restarts):
                continue
            cell = by_key[key]
            rec = {**_finish_cell(cell, parts.pop(key), dataset, spec, meta), **(provenance or {})}
            rec = log.append({"key": key_of(cell), **rec})
            if verbose:
                print(
                    f"{_label(cell)}: mse {rec['mse']:.4g} "
                    f"dtw {rec['dtw']:.4g} dir {rec['direction_error']:.4g} "
                    f"train {rec['train_time_s']:.1f} s  ({time.perf_counter() - t0:.0f} s)",
                    flush=True,
                )
        return [log.get(key_of(c)) for c in grid]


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
