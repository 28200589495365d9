"""Measures of a closed-loop reaching motion (thesis 5.3): overshoot, speed, convergence, tracking.

All functions take logged signals as arrays of shape (T, d) with time stamps
of shape (T,), in SI units (m, m/s, rad/s, ...).
"""

from __future__ import annotations

import numpy as np


def _check_traj(t, x, name: str = "x") -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if t.ndim != 1 or x.ndim != 2 or len(t) != len(x):
        raise ValueError(
            f"t must be (T,) and {name} (T, d) with the same T; got {t.shape} and {x.shape}"
        )
    if len(t) < 2:
        raise ValueError(f"need at least 2 samples, got {len(t)}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x))):
        raise ValueError(f"t or {name} contains NaN or infinite values")
    return t, x


def axis_overshoot(x, target) -> np.ndarray:
    """Overshoot past the target along each axis, shape (d,), >= 0 (data units).

    For axis i with start s_i and target g_i, the overshoot is
    ``max_t max(0, (x_i(t) - g_i) * sign(g_i - s_i))``: how far the motion
    went beyond the target in its direction of travel.  Axes with no travel
    (|g_i - s_i| < 1e-9) count any excursion past the target on either side.
    """
    x = np.asarray(x, dtype=float)
    g = np.asarray(target, dtype=float)
    if x.ndim != 2 or g.shape != (x.shape[1],):
        raise ValueError(f"x must be (T, d) and target (d,); got {x.shape} and {g.shape}")
    direction = np.sign(g - x[0])
    past = (x - g) * direction
    past = np.where(direction == 0, np.abs(x - g), past)
    return np.maximum(past.max(axis=0), 0.0)


def peak_speed(t, x_dot) -> tuple[float, float]:
    """Largest speed ||x_dot|| and the time it occurs."""
    t, v = _check_traj(t, x_dot, "x_dot")
    speed = np.linalg.norm(v, axis=1)
    i = int(np.argmax(speed))
    return float(speed[i]), float(t[i])


def convergence_time(t, x, target, tolerance: float) -> float:
    """First time after which ||x - target|| stays below ``tolerance``; ``inf`` if never."""
    t, x = _check_traj(t, x)
    if tolerance <= 0:
        raise ValueError(f"tolerance must be positive, got {tolerance}")
    err = np.linalg.norm(x - np.asarray(target, dtype=float), axis=1)
    outside = np.flatnonzero(err >= tolerance)
    if len(outside) == 0:
        return float(t[0])
    if outside[-1] == len(t) - 1:
        return float("inf")
    return float(t[outside[-1] + 1])


def final_error(x, target) -> float:
    """Distance of the last sample from the target."""
    x = np.asarray(x, dtype=float)
    return float(np.linalg.norm(x[-1] - np.asarray(target, dtype=float)))


def rms_error(reference, actual, axis: int = 0) -> np.ndarray:
    """Root-mean-square of ``actual - reference`` over time (per component)."""
    reference = np.asarray(reference, dtype=float)
    actual = np.asarray(actual, dtype=float)
    if reference.shape != actual.shape:
        raise ValueError(f"reference {reference.shape} and actual {actual.shape} differ in shape")
    return np.sqrt(np.mean((actual - reference) ** 2, axis=axis))


def time_derivative(t, x) -> np.ndarray:
    """Second-order accurate finite-difference derivative of samples x(t), shape like x."""
    t, x = _check_traj(t, x)
    return np.gradient(x, t, axis=0, edge_order=2)
