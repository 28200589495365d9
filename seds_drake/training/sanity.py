"""Warnings for trainings that run but cannot give a useful model: bounds wider than the data, and
demonstrations that the fitted flow does not follow.

:func:`warn_if_bounds_exceed_data` runs before training: a lower eigenvalue
bound alpha above the data's largest position variance forces every
Gaussian to be wider than the whole data set, so the mixture cannot follow
the demonstrations (``--alpha 10`` on data 0.6 m across: sigma >= 3.2 m).
:func:`warn_if_flow_misses_demonstrations` runs after: a SEDS only moves
towards its attractor, so demonstrations moving elsewhere (away from it, or
velocities that are not those of the positions) end in a stable model whose
directions have little to do with them, and the solver still reports
"solved".  Both warn with a :class:`TrainingWarning` that gives the figures.
"""

from __future__ import annotations

import warnings

import numpy as np

#: Below this mean cosine between the fitted and the demonstrated velocities the fit warns
#: (0.5: 60 degrees on average; good fits of the built-in set have about 0.99).
MIN_MEAN_DIRECTION_COSINE = 0.5


class TrainingWarning(UserWarning):
    """A training ran, but its data or settings keep the model from following the data."""


def warn_if_bounds_exceed_data(x: np.ndarray, alpha: float | None, stacklevel: int = 2) -> None:
    """Warn when ``alpha`` exceeds the largest variance of the positions ``x`` (N, d).

    Every Gaussian's position covariance has eigenvalues >= alpha, so each one
    is then wider, in every direction, than the data are along their widest.
    """
    if alpha is None:
        return
    x = np.asarray(x, dtype=float)
    largest = float(np.linalg.eigvalsh(np.atleast_2d(np.cov(x, rowvar=False)))[-1])
    if alpha > largest:
        extent = float(np.max(np.ptp(x, axis=0)))
        warnings.warn(
            f"the lower eigenvalue bound alpha = {alpha:g} (every Gaussian's sigma >= "
            f"{np.sqrt(alpha):.3g}) exceeds the data's largest position variance {largest:.3g} "
            f"(sigma {np.sqrt(largest):.3g}; the data span at most {extent:.3g} along an axis, "
            "in data units): every Gaussian is wider than the data and the model cannot "
            f"follow them; choose alpha below {largest:.3g} (thesis: 1e-3 m^2)",
            TrainingWarning,
            stacklevel=stacklevel + 1,
        )


def flow(x: np.ndarray, priors, means, covariances, A, attractor) -> np.ndarray:
    """The SEDS velocities sum_k h_k(x) A_k (x - x*) at positions ``x`` (N, d)."""
    x = np.asarray(x, dtype=float)
    d = x.shape[1]
    mu = np.asarray(means, dtype=float)[:, :d]
    cov = np.asarray(covariances, dtype=float)[:, :d, :d]
    L = np.linalg.cholesky(cov)
    diff = x[None, :, :] - mu[:, None, :]  # (K, N, d)
    z = np.linalg.solve(L[:, None, :, :], diff[..., None])[..., 0]
    log_det = 2.0 * np.log(np.diagonal(L, axis1=1, axis2=2)).sum(axis=1)
    logits = np.log(np.asarray(priors, dtype=float))[:, None] - 0.5 * (
        np.sum(z * z, axis=2) + log_det[:, None])
    logits -= logits.max(axis=0, keepdims=True)
    h = np.exp(logits)
    h /= h.sum(axis=0, keepdims=True)  # (K, N)
    xi = x - np.asarray(attractor, dtype=float)
    return np.einsum("kn,kij,nj->ni", h, np.asarray(A, dtype=float), xi)


def warn_if_flow_misses_demonstrations(
    x: np.ndarray, x_dot: np.ndarray, priors, means, covariances, A, attractor,
    stacklevel: int = 2,
) -> float:
    """Warn when the fitted flow's directions miss the demonstrations'; the mean cosine.

    The mean is over the samples where both velocities are non-zero.
    """
    x_dot = np.asarray(x_dot, dtype=float)
    pred = flow(x, priors, means, covariances, A, attractor)
    norms = np.linalg.norm(x_dot, axis=1) * np.linalg.norm(pred, axis=1)
    moving = norms > 0
    if not moving.any():
        return float("nan")
    cosines = np.sum(x_dot * pred, axis=1)[moving] / norms[moving]
    mean = float(np.mean(cosines))
    if mean < MIN_MEAN_DIRECTION_COSINE:
        error = float(np.mean((1.0 - cosines) ** 2))
        away = float(np.mean(np.sum(x_dot * (x - np.asarray(attractor)), axis=1)[moving] > 0))
        warnings.warn(
            f"the trained model's velocities miss the demonstrations': mean direction cosine "
            f"{mean:.2f} (training direction error {error:.3g}, (4.45): 0 is a perfect fit); "
            f"{100 * away:.0f}% of the demonstrated velocities point away from the attractor "
            f"{np.round(np.asarray(attractor, dtype=float), 4).tolist()}; a SEDS only moves "
            "towards it: check that the demonstrations end at the attractor and that x_dot "
            "are the velocities of x",
            TrainingWarning,
            stacklevel=stacklevel + 1,
        )
    return mean
