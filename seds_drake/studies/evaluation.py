"""How well a model reproduces its demonstrations: the thesis's metrics on rollouts (4.6).

The rollouts start at every demonstration's first point and are sampled at
that demonstration's time stamps, so MSE (4.44), direction error (4.45) and
DTW (4.46) compare a model's motion with the demonstrated one point by point.
"""

from __future__ import annotations

import math

import numpy as np

from seds_drake.data import Dataset


def demo_starts(dataset: Dataset) -> list[np.ndarray]:
    """Indices of each demonstration's rows, in demo order.

    Returns
    -------
    list of int arrays, one per demonstration; the first index is its start.
    """
    return [np.flatnonzero(dataset.demo_index == i) for i in np.unique(dataset.demo_index)]


def rollouts_like_demos(model, dataset: Dataset, dt: float = 1e-3) -> list[np.ndarray]:
    """Euler rollouts of ``model`` from every demo's first point, sampled at the demo's times.

    Parameters
    ----------
    model : object with ``predict``
        A velocity field (e.g. a fitted SEDS), as :func:`seds_drake.ds.rollout.rollout` takes.
    dataset : Dataset
    dt : float
        Euler step, s.

    Returns
    -------
    list of arrays of shape (T_n, d), one per demonstration, so DTW (4.46)
    compares trajectories of equal length and time base.
    """
    from seds_drake.ds.rollout import rollout

    rows = demo_starts(dataset)
    starts = np.stack([dataset.x[r[0]] for r in rows])
    t_end = max(float(dataset.t[r[-1]] - dataset.t[r[0]]) for r in rows)
    n_steps = int(math.ceil(t_end / dt)) + 1
    ro = rollout(model, starts, dt=dt, n_steps=n_steps)
    out = []
    for i, r in enumerate(rows):
        idx = np.clip(np.round((dataset.t[r] - dataset.t[r[0]]) / dt).astype(int), 0, n_steps)
        out.append(ro.x[i, idx])
    return out


def evaluate_model(model, dataset: Dataset) -> dict[str, float]:
    """MSE (4.44), direction error (4.45) and mean DTW (4.46) of a model on a data set.

    Returns
    -------
    dict with ``mse``, ``direction_error``, ``dtw`` and ``velocity_rmse``.
    """
    from seds_drake.studies.metrics import reproduction_metrics

    m = reproduction_metrics(model.predict, dataset, rollouts_like_demos(model, dataset))
    return {key: float(m[key]) for key in ("mse", "direction_error", "dtw", "velocity_rmse")}
