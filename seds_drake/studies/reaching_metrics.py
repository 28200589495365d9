"""Measures of a closed-loop reaching motion (thesis 5.3): overshoot, speed, convergence, tracking.

All functions take logged signals as arrays of shape (T, d) with time stamps
of shape (T,), in SI units (m, m/s, rad/s, ...).
"""

from __future__ import annotations

import numpy as np

from seds_drake.core.validation import as_array, as_positive, as_samples, as_vector


def _signal(t, x, name: str = "x") -> tuple[np.ndarray, np.ndarray]:
    """Time stamps (T,) and a logged signal (T, d) (a (T,) signal becomes a column), T >= 2."""
    t = as_vector(t, None, "t")
    x = as_array(x, name)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2 or len(t) != len(x):
        raise ValueError(
            f"t must be (T,) and {name} (T, d) with the same T; got {t.shape} and {x.shape}"
        )
    if len(t) < 2:
        raise ValueError(f"need at least 2 samples, got {len(t)}")
    return t, x


def axis_overshoot(x, target) -> np.ndarray:
    """Overshoot past the target along each axis, shape (d,), >= 0 (data units).

    For axis i with start s_i and target g_i, the overshoot is
    ``max_t max(0, (x_i(t) - g_i) * sign(g_i - s_i))``: how far the motion
    went beyond the target in its direction of travel.  Axes with no travel
    (|g_i - s_i| < 1e-9) count any excursion past the target on either side.
    """
    x = as_samples(x, "x")
    g = as_vector(target, x.shape[1], "target")
    direction = np.sign(g - x[0])
    past = (x - g) * direction
    past = np.where(direction == 0, np.abs(x - g), past)
    return np.maximum(past.max(axis=0), 0.0)


def peak_speed(t, x_dot) -> tuple[float, float]:
    """Largest speed ||x_dot|| and the time it occurs."""
    t, v = _signal(t, x_dot, "x_dot")
    speed = np.linalg.norm(v, axis=1)
    i = int(np.argmax(speed))
    return float(speed[i]), float(t[i])


def convergence_time(t, x, target, tolerance: float) -> float:
    """First time after which ||x - target|| stays below ``tolerance``; ``inf`` if never."""
    t, x = _signal(t, x)
    tolerance = as_positive(tolerance, "tolerance")
    err = np.linalg.norm(x - as_vector(target, x.shape[1], "target"), axis=1)
    outside = np.flatnonzero(err >= tolerance)
    if len(outside) == 0:
        return float(t[0])
    if outside[-1] == len(t) - 1:
        return float("inf")
    return float(t[outside[-1] + 1])


def final_error(x, target) -> float:
    """Distance of the last sample from the target."""
    x = as_samples(x, "x")
    return float(np.linalg.norm(x[-1] - as_vector(target, x.shape[1], "target")))


def rms_error(reference, actual, axis: int = 0) -> np.ndarray:
    """Root-mean-square of ``actual - reference`` over time (per component)."""
    reference = as_array(reference, "reference")
    actual = as_array(actual, "actual")
    if reference.shape != actual.shape:
        raise ValueError(f"reference {reference.shape} and actual {actual.shape} differ in shape")
    return np.sqrt(np.mean((actual - reference) ** 2, axis=axis))


def time_derivative(t, x) -> np.ndarray:
    """Second-order accurate finite-difference derivative of samples x(t), shape like x."""
    t, x = _signal(t, x)
    return np.gradient(x, t, axis=0, edge_order=2)


def limit_metrics(
    link_velocity,
    motor_velocity,
    velocity_limits,
    saturated_ticks=None,
) -> dict:
    """How close a run came to the arm's limits, as a real arm's safety monitor reports them.

    Parameters
    ----------
    link_velocity, motor_velocity : arrays of shape (T, n)
        Logged link speeds q' and motor speeds theta', rad/s.
    velocity_limits : array of shape (n,)
        The joints' speed limits (the URDF's ``velocity`` values), rad/s.
    saturated_ticks : array of shape (n,), optional
        Control ticks at which each motor's command was clipped to its torque
        limit; None: the run had no torque limits.

    Returns
    -------
    dict with ``saturated_ticks`` (total) and ``saturated_ticks_per_joint``
    (lists of ints; 0 without limits), ``velocity_limits_rad_s``,
    ``peak_link_speed_rad_s`` and ``peak_motor_speed_rad_s`` (per joint),
    ``link_speed_exceeded`` and ``motor_speed_exceeded`` (per joint, bool) and
    ``velocity_limit_exceeded`` (any of them).
    """
    link = as_array(link_velocity, "link_velocity")
    motor = as_array(motor_velocity, "motor_velocity")
    if link.ndim != 2 or motor.shape != link.shape:
        raise ValueError(
            f"link and motor velocities must be (T, n) alike, got {link.shape} and {motor.shape}"
        )
    n = link.shape[1]
    limits = as_vector(velocity_limits, n, "velocity_limits")
    ticks = np.zeros(n, dtype=int)
    if saturated_ticks is not None:
        ticks = np.rint(as_vector(saturated_ticks, n, "saturated_ticks")).astype(int)
    peak_link = np.abs(link).max(axis=0)
    peak_motor = np.abs(motor).max(axis=0)
    link_over = peak_link > limits
    motor_over = peak_motor > limits
    return {
        "saturated_ticks": int(ticks.sum()),
        "saturated_ticks_per_joint": ticks.tolist(),
        "velocity_limits_rad_s": limits.tolist(),
        "peak_link_speed_rad_s": peak_link.tolist(),
        "peak_motor_speed_rad_s": peak_motor.tolist(),
        "link_speed_exceeded": link_over.tolist(),
        "motor_speed_exceeded": motor_over.tolist(),
        "velocity_limit_exceeded": bool(link_over.any() or motor_over.any()),
    }


def reference_peaks(signals) -> dict:
    """The largest sent references of a run, from its logged signals (a mapping by name).

    Returns ``peak_reference_speed_m_s``, ``peak_reference_acceleration_m_s2`` and
    ``peak_reference_jerk_m_s3`` (the largest norms of the position part, the last 3 columns,
    of ``cartesian_velocity``, ``cartesian_acceleration`` and ``cartesian_jerk``) and
    ``peak_motor_velocity_reference_rad_s`` (per joint, the largest |a| of
    ``motor_velocity_reference``), each only if its signal was logged.
    """
    peaks = {}
    for order, key in (("velocity", "peak_reference_speed_m_s"),
                       ("acceleration", "peak_reference_acceleration_m_s2"),
                       ("jerk", "peak_reference_jerk_m_s3")):
        rows = signals.get(f"cartesian_{order}")
        if rows is not None and len(rows):
            peaks[key] = float(np.linalg.norm(np.asarray(rows)[:, -3:], axis=1).max())
    motor = signals.get("motor_velocity_reference")
    if motor is not None and len(motor):
        peaks["peak_motor_velocity_reference_rad_s"] = (
            np.abs(np.asarray(motor)).max(axis=0).tolist())
    return peaks


def thinned_path(x, spacing: float = 0.005, decimals: int = 4) -> list[list[float]]:
    """A logged path (T, d) thinned for a record: the first sample, every sample at least
    ``spacing`` (data units) from the last one kept, and the last sample, rounded to
    ``decimals`` places.

    Between two kept samples the path stays within ``spacing`` of the first of them, so
    the thinned polyline is a faithful picture at that resolution while a run that rests
    for seconds costs one point.

    Parameters
    ----------
    x : array (T, d)
    spacing : float
        > 0, the distance between kept samples.
    decimals : int
        >= 0, rounding of the kept coordinates.

    Returns
    -------
    list of lists
        The kept samples, in order.
    """
    x = as_samples(x, "x")
    spacing = as_positive(spacing, "spacing")
    kept = [0]
    last = x[0]
    for i in range(1, len(x)):
        if np.linalg.norm(x[i] - last) >= spacing:
            kept.append(i)
            last = x[i]
    if kept[-1] != len(x) - 1:
        kept.append(len(x) - 1)
    return np.round(x[kept], int(decimals)).tolist()
