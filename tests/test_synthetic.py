"""The built-in synthetic set has the properties the thesis's data has (5.1)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from seds_drake.data import preprocess, synthetic_reaching
from seds_drake.data.synthetic import SHOULDER, TARGET, start_class


@pytest.fixture(scope="module")
def demos():
    return synthetic_reaching(seed=0)


def test_shape_units_and_rate(demos):
    assert len(demos) == 17
    for d in demos:
        assert d.dim == 3 and d.q is not None
        np.testing.assert_allclose(np.diff(d.t), 1e-3, atol=1e-12)  # 1 kHz
        assert 3_000 <= len(d) <= 8_000
        assert np.linalg.norm(d.x[-1] - TARGET) < 2e-3  # ends at the target up to hand noise
        reach = np.linalg.norm(d.x - SHOULDER, axis=1)
        assert reach.max() < 0.70  # within a human arm's reach (metres)
        assert np.all(d.x[:, 0] > 0.05)  # in front of the body


def test_deterministic_for_a_seed(demos):
    again = synthetic_reaching(seed=0)
    for a, b in zip(demos, again, strict=True):
        np.testing.assert_array_equal(a.x, b.x)
        np.testing.assert_array_equal(a.q, b.q)
    other = synthetic_reaching(seed=1)
    assert not np.allclose(demos[0].x[0], other[0].x[0])
    with pytest.raises(ValueError, match="seed"):
        synthetic_reaching(seed=1.5)


def test_peak_speed_like_the_thesis(demos):
    # Speeds of the smoothed motion (the raw derivative carries hand noise).
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = preprocess(demos, n_points=None)
    peaks = [np.linalg.norm(ds.x_dot[ds.demo_index == i], axis=1).max() for i in range(17)]
    assert 0.19 < min(peaks) and max(peaks) < 0.28
    assert max(peaks) > 0.24  # the fastest is about 0.25 m/s (5.3.1)


def test_rest_phases_and_noise(demos):
    for d in demos:
        speed = np.linalg.norm(d.x_dot, axis=1)
        # Rest at both ends: the raw recording starts and ends slower than the 0.01 m/s threshold.
        assert np.median(speed[:200]) < 0.01 and np.median(speed[-200:]) < 0.01
    # Hand noise is present, small and band-limited: a 5 Hz low-pass keeps most of it.
    from scipy.signal import butter, sosfiltfilt

    x = demos[0].x
    smooth = sosfiltfilt(butter(4, 1.0, fs=1000.0, output="sos"), x, axis=0)
    resid = x - smooth
    rms = np.sqrt(np.mean(resid[500:-500] ** 2))
    assert 5e-5 < rms < 2e-3
    high = resid - sosfiltfilt(butter(4, 20.0, fs=1000.0, output="sos"), resid, axis=0)
    assert np.sqrt(np.mean(high[500:-500] ** 2)) < 0.05 * rms


def test_approach_from_the_right(demos):
    """5.1.2 (1): the last centimetres are travelled towards +y, even from starts on the left."""
    n_left = 0
    for d in demos:
        left, _ = start_class(d.x[0] - TARGET)
        n_left += left
        rel = d.x - TARGET
        dist = np.linalg.norm(rel, axis=1)
        final = (dist < 0.06) & (dist > 0.02)
        assert np.all(rel[final, 1] < 0.0)  # the hand is on the target's right (y < y*)
        if left:
            assert rel[0, 1] > -0.05 and rel[:, 1].min() < -0.05  # swings over to the right
    assert n_left >= 5


def test_low_starts_rise_first(demos):
    """5.1.2 (2): starting below, the hand reaches the target height before closing in."""
    n_below = 0
    for d in demos:
        rel = d.x - TARGET
        _, below = start_class(rel[0])
        if not below:
            continue
        n_below += 1
        xy0 = np.linalg.norm(rel[0, :2])
        rising = rel[:, 2] < -0.02  # still more than 2 cm below the target height
        xy = np.linalg.norm(rel[rising, :2], axis=1)
        assert xy.min() > 0.85 * xy0
    assert n_below >= 4


def test_orientations_slerp_to_the_grasp(demos):
    from seds_drake.data.synthetic import GRASP_QUATERNION

    for d in demos:
        np.testing.assert_allclose(np.linalg.norm(d.q, axis=1), 1.0, atol=1e-12)
        angle_end = 2 * np.arccos(min(1.0, abs(float(d.q[-1] @ GRASP_QUATERNION))))
        angle_start = 2 * np.arccos(min(1.0, abs(float(d.q[0] @ GRASP_QUATERNION))))
        assert angle_end < np.deg2rad(2.0)
        assert np.deg2rad(15.0) < angle_start < np.deg2rad(50.0)
        assert np.all(np.einsum("ij,ij->i", d.q[1:], d.q[:-1]) > 0.99)  # continuous


def test_about_5500_tuples_after_thesis_preprocessing(demos):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = preprocess(demos)
    assert 5_200 <= len(ds) <= 5_800  # thesis: 5,492
    assert ds.n_demos == 17 and ds.q.shape == (len(ds), 4)
