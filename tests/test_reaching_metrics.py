"""Closed-loop reaching measures against hand-computed cases."""

from __future__ import annotations

import numpy as np
import pytest

from seds_drake.studies import reaching_metrics as rm


def test_axis_overshoot_damped_oscillator_closed_form():
    # x(t) = g + (s - g) e^{-zeta w t} cos(w_d t) has its first overshoot at t = pi / w_d
    # of size |s - g| exp(-zeta w pi / w_d).
    t = np.linspace(0, 10, 200001)
    zeta, w = 0.2, 3.0
    wd = w * np.sqrt(1 - zeta**2)
    s, g = np.array([1.0, -2.0]), np.array([0.0, 0.5])
    x = (
        g
        + (s - g)
        * (np.exp(-zeta * w * t) * (np.cos(wd * t) + zeta * w / wd * np.sin(wd * t)))[:, None]
    )
    expected = np.abs(s - g) * np.exp(-zeta * np.pi / np.sqrt(1 - zeta**2))
    np.testing.assert_allclose(rm.axis_overshoot(x, g), expected, rtol=1e-6)


def test_axis_overshoot_monotonic_is_zero_and_still_axis_counts():
    t = np.linspace(0, 1, 50)[:, None]
    x = np.hstack([1 - t, np.zeros_like(t) + 0.01 * np.sin(10 * t)])
    out = rm.axis_overshoot(x, np.array([0.0, 0.0]))
    assert out[0] == 0.0
    assert out[1] == pytest.approx(0.01 * np.abs(np.sin(10 * t)).max())


def test_peak_speed_and_convergence_time():
    t = np.linspace(0, 2, 2001)
    x = np.exp(-3 * t)[:, None] * np.array([[1.0, 0.0]])
    v = np.gradient(x, t, axis=0)
    speed, when = rm.peak_speed(t, v)
    assert speed == pytest.approx(3.0, rel=1e-2) and when == pytest.approx(0.0)
    tc = rm.convergence_time(t, x, np.zeros(2), 0.01)
    assert tc == pytest.approx(np.log(100) / 3, abs=2e-3)
    assert rm.convergence_time(t, x, np.zeros(2), 1e-6) == float("inf")


def test_rms_and_derivative():
    t = np.linspace(0, 1, 1001)
    x = np.stack([t**3, np.sin(t)], axis=1)
    d = rm.time_derivative(t, x)
    np.testing.assert_allclose(d, np.stack([3 * t**2, np.cos(t)], axis=1), atol=1e-5)
    np.testing.assert_allclose(rm.rms_error(np.zeros(4), np.array([1.0, -1, 1, -1])), 1.0)


def test_bad_input():
    with pytest.raises(ValueError, match="same T"):
        rm.peak_speed(np.arange(3.0), np.zeros((4, 2)))
    with pytest.raises(ValueError, match="NaN"):
        rm.convergence_time(np.arange(3.0), np.array([[0.0], [np.nan], [1.0]]), [0.0], 0.1)
    with pytest.raises(ValueError, match="differ in shape"):
        rm.rms_error(np.zeros(3), np.zeros(4))


def test_limit_metrics_count_saturated_ticks_and_flag_speeds_above_the_limits():
    t = np.linspace(0.0, 1.0, 101)
    link = np.column_stack([3.0 * np.sin(2 * np.pi * t), -4.5 * t, 0.0 * t])
    motor = np.column_stack([link[:, 0], link[:, 1], 5.5 * t])
    out = rm.limit_metrics(link, motor, [4.0, 5.0, 5.0], saturated_ticks=[0, 12, 3])
    assert out["saturated_ticks"] == 15 and out["saturated_ticks_per_joint"] == [0, 12, 3]
    np.testing.assert_allclose(out["peak_link_speed_rad_s"], [3.0, 4.5, 0.0], atol=1e-3)
    np.testing.assert_allclose(out["peak_motor_speed_rad_s"], [3.0, 4.5, 5.5], atol=1e-3)
    assert out["link_speed_exceeded"] == [False, False, False]
    assert out["motor_speed_exceeded"] == [False, False, True]
    assert out["velocity_limit_exceeded"]
    calm = rm.limit_metrics(link, link, [4.0, 5.0, 5.0])
    assert calm["saturated_ticks"] == 0 and not calm["velocity_limit_exceeded"]
    with pytest.raises(ValueError, match="velocity_limits"):
        rm.limit_metrics(link, motor, [4.0, 5.0])
    with pytest.raises(ValueError, match="alike"):
        rm.limit_metrics(link, motor[:, :2], [4.0, 5.0, 5.0])


def test_thinned_path_keeps_the_ends_and_a_sample_every_spacing():
    t = np.linspace(0.0, 1.0, 2001)
    # 0.3 m along x in the first half, then at rest
    x = np.column_stack([0.3 * np.minimum(2 * t, 1.0), 0.0 * t, 0.1 + 0.0 * t])
    kept = np.asarray(rm.thinned_path(x, spacing=0.005, decimals=4))
    np.testing.assert_allclose(kept[0], x[0]) and np.testing.assert_allclose(kept[-1], x[-1])
    steps = np.linalg.norm(np.diff(kept, axis=0), axis=1)
    assert np.all(steps[:-1] >= 0.005 - 1e-4) and np.all(steps <= 0.005 + 0.3 / 1000 + 1e-4)
    assert 55 <= len(kept) <= 62  # 0.3 m / 5 mm, plus the ends; the rest costs nothing
    # every logged sample lies within a spacing of the polyline's kept points
    gaps = np.min(np.linalg.norm(x[:, None, :] - kept[None, :, :], axis=2), axis=1)
    assert gaps.max() <= 0.005
    assert rm.thinned_path(x[:2], spacing=1.0) == np.round(x[:2], 4).tolist()
    with pytest.raises(ValueError, match="spacing"):
        rm.thinned_path(x, spacing=0.0)
