"""Pre-processing (thesis 5.1.3), step by step, and its bad-input cases."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from seds_drake.data import Demonstration, DroppedSamplesWarning, preprocess, thresholds_for_units
from seds_drake.data.preprocess import (
    differentiate,
    downsample,
    downsample_indices,
    moving_average,
    shift_to_origin,
    trim_by_speed,
    truncate_radius,
)


def _demo(t, x, q=None, name="d"):
    return Demonstration(t=t, x=x, x_dot=np.gradient(x, t, axis=0), q=q, name=name)


def _bell_demo(length=0.5, duration=3.0, rest=0.5, fs=1000.0, direction=(1.0, 0.0, 0.0)):
    """A straight minimum-jerk reach with rests; ends at 0.3 m from the origin."""
    t = np.arange(0.0, duration + 2 * rest, 1.0 / fs)
    tau = np.clip((t - rest) / duration, 0, 1)
    s = length * tau**3 * (10 - 15 * tau + 6 * tau**2)
    x = np.outer(s, direction) + 0.3
    return _demo(t, x)


def test_shift_to_origin():
    x = np.arange(12.0).reshape(4, 3)
    out = shift_to_origin(x)
    np.testing.assert_array_equal(out[-1], 0.0)
    np.testing.assert_array_equal(out, x - x[-1])


def test_moving_average_against_brute_force_loop():
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 400))  # non-uniform
    x = rng.normal(size=(400, 2))
    out = moving_average(t, x, 0.150)
    ref = np.empty_like(x)
    for i in range(len(t)):
        ref[i] = x[np.abs(t - t[i]) <= 0.075 + 1e-12].mean(axis=0)
    np.testing.assert_allclose(out, ref, rtol=1e-10, atol=1e-12)


def test_moving_average_window_size_at_1khz():
    t = np.arange(1000) / 1000.0
    x = np.zeros((1000, 1))
    x[500] = 151.0  # an impulse is spread over 151 samples of 1/151 each: 75 on each side
    out = moving_average(t, x, 0.150)
    np.testing.assert_allclose(out[425:576, 0], 1.0)
    assert out[424, 0] == 0.0 and out[576, 0] == 0.0
    np.testing.assert_array_equal(moving_average(t, x, 0.0), x)
    # A linear ramp is kept by a centred window away from the ends.
    ramp = np.column_stack([t, -2 * t])
    np.testing.assert_allclose(moving_average(t, ramp, 0.150)[100:-100], ramp[100:-100], atol=1e-12)


def test_differentiate_polynomials():
    rng = np.random.default_rng(1)
    t = np.sort(rng.uniform(0, 2, 60))
    quad = np.column_stack([3 * t**2 - t + 2, -0.5 * t**2])
    np.testing.assert_allclose(differentiate(t, quad), np.column_stack([6 * t - 1, -t]), atol=1e-9)
    # A cubic: second-order accurate, error shrinks ~4x when the step halves.
    errs = []
    for n in (101, 201):
        tu = np.linspace(0, 1, n)
        errs.append(np.abs(differentiate(tu, (tu**3)[:, None])[:, 0] - 3 * tu**2).max())
    assert 3.0 < errs[0] / errs[1] < 5.0


def test_trim_by_speed_thresholds():
    speed = np.array([0.0, 0.05, 0.1, 0.11, 0.3, 0.2, 0.05, 0.01, 0.009, 0.0, 0.02, 0.005, 0.0])
    v = np.column_stack([speed, np.zeros_like(speed)])
    keep = trim_by_speed(v, 0.1, 0.01)
    # Starts at the first speed strictly above 0.1; ends at the last one >= 0.01.
    assert (keep.start, keep.stop) == (3, 11)
    assert trim_by_speed(v, None, None) == slice(0, len(speed))
    assert trim_by_speed(v, 0.1, None) == slice(3, len(speed))
    with pytest.raises(ValueError, match="never exceeds start_speed=0.5"):
        trim_by_speed(v, 0.5, 0.01, label="demo X")
    with pytest.raises(ValueError, match="remain between"):
        trim_by_speed(v, 0.25, 0.25)


def test_downsample_counts():
    for n in (300, 301, 599, 600, 1000, 2999, 3000, 4321):
        idx = downsample_indices(n, 300)
        step = max(1, n // 300)
        assert idx[0] == 0 and np.all(np.diff(idx) == step)
        assert 300 <= len(idx) <= 300 + 300 / step + 1
        assert len(idx) == -(-n // step)
    assert len(downsample_indices(120, 300)) == 120  # fewer than asked: keep all
    assert len(downsample_indices(5000, None)) == 5000
    kept = downsample(np.arange(20.0)[:, None], 5)[:, 0]
    np.testing.assert_array_equal(kept, np.arange(0, 20, 4))
    with pytest.raises(ValueError, match="n_points"):
        downsample_indices(100, 2)


def test_truncate_radius():
    x = np.column_stack([np.linspace(0.505, 0.005, 51), np.zeros(51)])  # 1 cm steps inwards
    n = truncate_radius(x, 0.10)
    assert n == 41 and np.linalg.norm(x[n - 1]) >= 0.10 and np.linalg.norm(x[n]) < 0.10
    # Entering, leaving and re-entering: everything from the first entry is dropped.
    y = np.vstack([x[:45], x[35:40], x[45:]])
    assert truncate_radius(y, 0.10) == 41
    with pytest.raises(ValueError, match="enters the radius"):
        truncate_radius(x[45:], 0.10)
    with pytest.raises(ValueError, match="radius must be"):
        truncate_radius(x, -1.0)


def test_preprocess_pipeline_on_a_known_reach():
    demo = _bell_demo()
    with pytest.warns(DroppedSamplesWarning, match=r"cut \d+ of 8000 samples"):
        ds = preprocess([demo, demo])
    assert ds.n_demos == 2 and ds.q is None
    one = ds.x[ds.demo_index == 0]
    assert np.all(np.abs(one[:, 1:]) < 1e-12)  # straight along x
    assert one[:, 0].max() < 0.0 and abs(one[-1, 0]) < 0.01  # shifted: ends near the origin
    speed = np.linalg.norm(ds.x_dot[ds.demo_index == 0], axis=1)
    assert speed[0] > 0.1 and speed[0] < 0.1 + 0.002  # first sample above 0.1 m/s
    assert 300 <= (ds.demo_index == 0).sum() <= 300 + 300 / 7 + 1  # 2355 kept samples, step 7
    np.testing.assert_allclose(ds.t[ds.demo_index == 0][0], 0.0)
    # Step-by-step by hand gives the same rows.
    x = moving_average(demo.t, shift_to_origin(demo.x), 0.150)
    v = differentiate(demo.t, x)
    keep = trim_by_speed(v, 0.1, 0.01)
    rows = np.arange(keep.start, keep.stop)[downsample_indices(keep.stop - keep.start, 300)]
    np.testing.assert_allclose(one, x[rows])
    np.testing.assert_allclose(ds.x_dot[ds.demo_index == 0], v[rows])


def test_preprocess_truncation_of_chosen_demos():
    demo = _bell_demo()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        full = preprocess([demo, demo])
    with pytest.warns(DroppedSamplesWarning, match="radius 0.1 truncation dropped"):
        ds = preprocess([demo, demo], truncate_demos=[1])
    assert (ds.demo_index == 0).sum() == (full.demo_index == 0).sum()
    kept = ds.x[ds.demo_index == 1]
    assert np.all(np.linalg.norm(kept, axis=1) >= 0.10)
    dropped = (full.demo_index == 1).sum() - len(kept)
    assert dropped == np.count_nonzero(np.linalg.norm(full.x[full.demo_index == 1], axis=1) < 0.10)
    with pytest.raises(ValueError, match="truncate_demos"):
        preprocess([demo], truncate_demos=[3])
    with pytest.raises(ValueError, match="truncate_radius is None"):
        preprocess([demo], truncate_radius=None, truncate_demos=[0])


def test_preprocess_carries_orientations():
    demo = _bell_demo()
    q = np.tile([1.0, 0.0, 0.0, 0.0], (len(demo), 1))
    q[:, 3] = np.linspace(0, 0.5, len(demo))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    with_q = Demonstration(t=demo.t, x=demo.x, x_dot=demo.x_dot, q=q)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = preprocess([with_q])
    x = moving_average(demo.t, shift_to_origin(demo.x), 0.150)
    keep = trim_by_speed(differentiate(demo.t, x), 0.1, 0.01)
    rows = np.arange(keep.start, keep.stop)[downsample_indices(keep.stop - keep.start, 300)]
    np.testing.assert_allclose(ds.q, q[rows])
    with pytest.warns(DroppedSamplesWarning, match="only 1 of 2 demos have orientations"):
        assert preprocess([with_q, demo], start_speed=None, end_speed=None).q is None


def test_preprocess_lasa_in_millimetres(lasa_dir):
    from seds_drake.data import load_lasa

    demos = load_lasa("Angle")
    th = thresholds_for_units("mm")
    assert th == {"start_speed": 100.0, "end_speed": 10.0, "truncate_radius": 100.0}
    # LASA never reaches the thesis's 100 mm/s: the error says so and names the units.
    with pytest.raises(ValueError, match="never exceeds.*mm/s"):
        preprocess(demos, **th)
    ds = preprocess(demos, start_speed=None, end_speed=None)
    assert ds.n_demos == 7 and ds.x.shape[1] == 2
    with pytest.raises(ValueError, match="unknown length unit"):
        thresholds_for_units("inch")


def test_bad_inputs():
    demo = _bell_demo()
    with pytest.raises(ValueError, match="no demonstrations"):
        preprocess([])
    with pytest.raises(ValueError, match="not a Demonstration"):
        preprocess([demo.x])
    flat = _demo(demo.t, np.zeros_like(demo.x) + 1.0)
    with pytest.raises(ValueError, match="never exceeds start_speed"):
        preprocess([demo, flat])
    with pytest.raises(ValueError, match="different dimensions"):
        preprocess([demo, _demo(demo.t, demo.x[:, :2])])
    t = np.arange(10.0)
    with pytest.raises(ValueError, match="strictly increasing"):
        moving_average(np.r_[t[:5], t[4:9]], np.zeros((10, 1)))
    with pytest.raises(ValueError, match="at least"):
        differentiate(t[:3], np.zeros((3, 1)))
    with pytest.raises(ValueError, match="NaN"):
        moving_average(t, np.r_[np.zeros(9), np.nan][:, None])
    with pytest.raises(ValueError, match="NaN"):
        differentiate(np.r_[t[:9], np.inf], np.zeros((10, 1)))
    with pytest.raises(ValueError, match="rows but t has"):
        differentiate(t, np.zeros((9, 1)))
    with pytest.raises(ValueError, match="window"):
        moving_average(t, np.zeros((10, 1)), -0.1)
    # The record itself rejects the rest of the bad-input cases.
    with pytest.raises(ValueError, match="strictly increasing"):
        Demonstration(t=t[::-1], x=np.zeros((10, 2)), x_dot=np.zeros((10, 2)))
    with pytest.raises(ValueError, match="at least"):
        Demonstration(t=t[:2], x=np.zeros((2, 2)), x_dot=np.zeros((2, 2)))
    with pytest.raises(ValueError, match="10 zero quaternions"):
        Demonstration(t=t, x=np.zeros((10, 2)), x_dot=np.zeros((10, 2)), q=np.zeros((10, 4)))


# ------------------------------------------------------------------ defects found in use

EPOCH = 1.7e9  # robot logs carry absolute (epoch) time stamps, seconds


def test_moving_average_does_not_depend_on_the_time_origin():
    rng = np.random.default_rng(4)
    t = np.arange(3000) / 1000.0
    x = rng.normal(size=(3000, 2))
    ref = moving_average(t, x, 0.150)
    for origin in (-EPOCH, -1e4, 1e4, EPOCH):
        np.testing.assert_allclose(moving_average(t + origin, x, 0.150), ref, rtol=0, atol=1e-12)


def test_preprocess_does_not_depend_on_the_time_origin():
    demo = _bell_demo()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DroppedSamplesWarning)
        ref = preprocess([demo])
        ds = preprocess([_demo(demo.t + EPOCH, demo.x)])
    np.testing.assert_array_equal(ds.demo_index, ref.demo_index)
    np.testing.assert_allclose(ds.x, ref.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ds.t, ref.t, rtol=0, atol=1e-6)
    # epoch stamps are rounded to 2.4e-7 s: velocities differ by that over a 2 ms difference
    np.testing.assert_allclose(ds.x_dot, ref.x_dot, rtol=0, atol=1e-3 * np.abs(ref.x_dot).max())


@pytest.mark.parametrize("window", [-0.1, np.nan, np.inf, "150 ms"])
def test_bad_smoothing_window_is_an_error(window):
    with pytest.raises(ValueError, match="smoothing_window"):
        preprocess([_bell_demo()], smoothing_window=window)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"start_speed": -1.0}, "start_speed must be >= 0"),
        ({"end_speed": np.nan}, "end_speed must be a finite number"),
        ({"n_points": 2.5}, "n_points must be an integer"),
        ({"truncate_radius": 0.0, "truncate_demos": [0]}, "truncate_radius must be > 0"),
    ],
)
def test_bad_preprocess_parameters_are_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        preprocess([_bell_demo()], **kwargs)


def test_a_demo_that_never_comes_to_rest_is_reported():
    from seds_drake.data import NotAtRestWarning

    demo = _bell_demo()
    cut = demo.t < 2.5  # the reach takes 3 s after 0.5 s of rest: still moving at 0.25 m/s
    moving = _demo(demo.t[cut], demo.x[cut], name="cut short")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DroppedSamplesWarning)
        with pytest.warns(NotAtRestWarning, match=r"'cut short'.*still moves at 0\.\d+.*end_speed"):
            preprocess([demo, moving])
    with warnings.catch_warnings():
        warnings.simplefilter("error", NotAtRestWarning)  # a demo that ends at rest: no warning
        warnings.simplefilter("ignore", DroppedSamplesWarning)
        preprocess([demo, demo])


def test_complex_input_is_an_error_not_a_warning():
    demo = _bell_demo()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no ComplexWarning either
        with pytest.raises(ValueError, match="x must be real"):
            Demonstration(t=demo.t, x=demo.x + 1e-3j, x_dot=demo.x_dot)
        with pytest.raises(ValueError, match="t must be real"):
            Demonstration(t=demo.t + 0j, x=demo.x, x_dot=demo.x_dot)
        with pytest.raises(ValueError, match="x must be real"):
            moving_average(demo.t, demo.x + 1j)
        with pytest.raises(ValueError, match="x_dot must be real"):
            trim_by_speed(demo.x_dot + 1j)
