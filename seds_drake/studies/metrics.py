"""Error metrics of a learned motion generator against demonstrations (thesis 4.6.1).

All metrics take sample arrays shaped (N, d), one row per training tuple, and
work in the data's units (m, m/s for the robot sets; mm, mm/s for LASA).

=============================  ============================================  ==================
metric                         formula (rows i = 1..N, a = truth, b = model)  units
=============================  ============================================  ==================
:func:`mse` (4.44)             (1/N) sum_i ||a_i - b_i||^2                    (data unit)^2
:func:`direction_error` (4.45) (1/N) sum_i (1 - a_i.b_i/(|a_i||b_i| + eps))^2 none, in [0, 4]
:func:`cosine_direction_error` (1/N) sum_i |1 - a_i.b_i/(|a_i||b_i| + eps)|   none, in [0, 2]
:func:`velocity_rmse`          (1/d) sum_k sqrt((1/N) sum_i (a_ik - b_ik)^2)  data unit
:func:`dtw` (4.46)             sqrt(min_path sum_(i,j) in path ||A_i-B_j||^2) data unit
=============================  ============================================  ==================

``cosine_direction_error`` and ``velocity_rmse`` are the LPV-DS literature's
"e_dot" and "prediction RMSE" (Figueroa & Billard 2018, and the public LPV-DS
code: RMSE per dimension, averaged over dimensions), so numbers computed here
can stand next to published ones.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from seds_drake.core.validation import as_array, as_number, as_samples

DEFAULT_EPS = 1e-12
"""epsilon of (4.45): keeps the cosine defined when a vector is zero (then the cosine is 0)."""


def _pair(a, b) -> tuple[np.ndarray, np.ndarray]:
    """``y_true`` and ``y_pred`` as samples (N >= 1, d) of one shape."""
    a = as_samples(a, "y_true")
    b = as_samples(b, "y_pred")
    if a.shape != b.shape:
        raise ValueError(f"y_true {a.shape} and y_pred {b.shape} must have the same shape")
    return a, b


def _cosines(a: np.ndarray, b: np.ndarray, eps: float) -> np.ndarray:
    dots = np.einsum("ij,ij->i", a, b)
    norms = np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1) + eps
    # With eps = 0 a zero vector has no direction; count its cosine as 0.
    with np.errstate(invalid="ignore", divide="ignore"):
        cos = np.where(norms > 0.0, dots / np.where(norms > 0.0, norms, 1.0), 0.0)
    return cos


def mse(y_true, y_pred) -> float:
    """Mean squared error over tuples, (4.44).

    e_mse = (1/N) sum_i (a_i - b_i)^T (a_i - b_i), the squared Euclidean error
    summed over dimensions and averaged over the N tuples of all demos.

    Parameters
    ----------
    y_true, y_pred : arrays of shape (N, d)
        Demonstrated and predicted vectors (usually velocities).

    Returns
    -------
    float, in squared data units (e.g. m^2/s^2 for velocities in m/s).
    """
    a, b = _pair(y_true, y_pred)
    return float(np.mean(np.sum((a - b) ** 2, axis=1)))


def direction_error(y_true, y_pred, eps: float = DEFAULT_EPS) -> float:
    """Mean squared direction error, (4.45).

    e_dir = (1/N) sum_i (1 - a_i^T b_i / (||a_i|| ||b_i|| + eps))^2:
    0 for equal directions, 1 for orthogonal ones (or a zero vector), 4 for opposite.

    Parameters
    ----------
    y_true, y_pred : arrays of shape (N, d)
    eps : float
        The epsilon of (4.45), >= 0.

    Returns
    -------
    float, dimensionless, in [0, 4].
    """
    a, b = _pair(y_true, y_pred)
    return float(np.mean((1.0 - _cosines(a, b, as_number(eps, "eps", minimum=0.0))) ** 2))


def cosine_direction_error(y_true, y_pred, eps: float = DEFAULT_EPS) -> float:
    """Mean |1 - cos| direction error, the LPV-DS literature's "e_dot".

    e = (1/N) sum_i |1 - a_i^T b_i / (||a_i|| ||b_i|| + eps)|.

    Parameters
    ----------
    y_true, y_pred : arrays of shape (N, d)
    eps : float, >= 0.

    Returns
    -------
    float, dimensionless, in [0, 2].
    """
    a, b = _pair(y_true, y_pred)
    return float(np.mean(np.abs(1.0 - _cosines(a, b, as_number(eps, "eps", minimum=0.0)))))


def velocity_rmse(y_true, y_pred) -> float:
    """Prediction RMSE as the LPV-DS literature reports it.

    rmse = (1/d) sum_k sqrt((1/N) sum_i (a_ik - b_ik)^2): the root mean square
    error of each dimension, averaged over the d dimensions. (For d = 1 this is
    the ordinary RMSE; in general it is not sqrt(mse).)

    Parameters
    ----------
    y_true, y_pred : arrays of shape (N, d)

    Returns
    -------
    float, in data units (e.g. m/s).
    """
    a, b = _pair(y_true, y_pred)
    return float(np.mean(np.sqrt(np.mean((a - b) ** 2, axis=0))))


def dtw(a, b) -> float:
    """Dynamic time warping distance with Euclidean point distance, (4.46).

    DTW(A, B) = sqrt( min over warping paths P of sum_{(i, j) in P} ||a_i - b_j||^2 ),
    where a warping path runs from (0, 0) to (n-1, m-1) in steps (1, 0), (0, 1)
    or (1, 1). Computed by the O(n m) dynamic programme along anti-diagonals
    (vectorised, O(n + m) memory).

    Parameters
    ----------
    a : array of shape (n, d)
    b : array of shape (m, d)
        Two trajectories (positions), possibly of different lengths.

    Returns
    -------
    float, in data units (e.g. m).
    """
    a = as_samples(a, "a")
    b = as_samples(b, "b", a.shape[1])
    if len(a) < len(b):
        a, b = b, a  # the diagonals are at most len(b) long; keep the loop vectors short
    n, m = len(a), len(b)
    # Row i of the accumulated cost along anti-diagonal k = i + j lives at index i + 1;
    # index 0 stays +inf as the border.
    prev2 = np.full(n + 1, np.inf)
    prev1 = np.full(n + 1, np.inf)
    prev1[1] = float(np.sum((a[0] - b[0]) ** 2))
    for k in range(1, n + m - 1):
        i = np.arange(max(0, k - m + 1), min(n - 1, k) + 1)
        cost = np.sum((a[i] - b[k - i]) ** 2, axis=1)
        best = np.minimum(np.minimum(prev1[i], prev1[i + 1]), prev2[i])
        cur = np.full(n + 1, np.inf)
        cur[i + 1] = cost + best
        prev2, prev1 = prev1, cur
    return float(np.sqrt(prev1[n]))


def reproduction_metrics(
    model_predict: Callable[[np.ndarray], np.ndarray],
    dataset,
    rollouts: Sequence[np.ndarray] | None = None,
) -> dict[str, float | list[float]]:
    """All metrics of a model on a pre-processed data set, as a dict.

    Parameters
    ----------
    model_predict : callable
        Maps positions (N, d) to predicted velocities (N, d) (e.g. ``SEDS.predict``).
    dataset : seds_drake.data.Dataset
        Demonstrated positions ``x`` and velocities ``x_dot``.
    rollouts : sequence of arrays (T_n, d) or None
        Integrated trajectories of the model, one per demo of ``dataset`` in
        order (started at each demo's first position); when given, DTW is
        computed between each demo's positions and its rollout.

    Returns
    -------
    dict with ``mse``, ``direction_error``, ``velocity_rmse``,
    ``cosine_direction_error``, ``n_samples``, and, with rollouts, ``dtw``
    (mean over demos) and ``dtw_per_demo``.
    """
    if not callable(model_predict):
        raise ValueError("model_predict must be callable: positions (N, d) -> velocities (N, d)")
    x = as_samples(dataset.x, "dataset.x")
    y_true = as_samples(dataset.x_dot, "dataset.x_dot")
    y_pred = as_array(model_predict(x), "model_predict(x)", finite=False)
    if y_pred.shape != y_true.shape:
        raise ValueError(f"model_predict returned shape {y_pred.shape}, expected {y_true.shape}")
    result: dict[str, float | list[float]] = {
        "mse": mse(y_true, y_pred),
        "direction_error": direction_error(y_true, y_pred),
        "velocity_rmse": velocity_rmse(y_true, y_pred),
        "cosine_direction_error": cosine_direction_error(y_true, y_pred),
        "n_samples": int(len(x)),
    }
    if rollouts is not None:
        demos = dataset.demos()
        rollouts = list(rollouts)
        if len(rollouts) != len(demos):
            raise ValueError(f"got {len(rollouts)} rollouts for {len(demos)} demonstrations")
        per_demo = [dtw(demo_x, roll) for (demo_x, _), roll in zip(demos, rollouts, strict=True)]
        result["dtw"] = float(np.mean(per_demo))
        result["dtw_per_demo"] = per_demo
    return result
