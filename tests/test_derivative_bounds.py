"""The bounded flow: speed, frozen acceleration and jerk bounds, exact derivatives, stability."""

from __future__ import annotations

import math

import numpy as np
import pytest
from seds_reference import seds_derivatives

from seds_drake.ds.rollout import rollout
from seds_drake.ds.seds import random_stable_seds
from seds_drake.ds.speed_limit import (
    SpeedLimitedSEDS,
    bounded_derivatives,
    bounded_factor,
    bounded_time_scaled_derivatives,
    derivative_peaks,
    flow_derivatives,
    flow_orders_needed,
    speed_limited_derivatives,
)


def _model(K: int, d: int, seed: int = 0):
    return random_stable_seds(K, d, np.random.default_rng(1000 * K + 10 * d + seed))


def _medians(model, x, s):
    """Median |y'|, |y''|, |y'''| of the scaled flow at x: limits that bind at about half."""
    return np.median(np.linalg.norm(seds_derivatives(model, x, 3, s), axis=2), axis=1)


def _richardson(fun, x, direction, h):
    hh = h[:, None]
    return (
        8.0 * (fun(x + hh * direction) - fun(x - hh * direction))
        - (fun(x + 2 * hh * direction) - fun(x - 2 * hh * direction))
    ) / (12.0 * hh)


# ------------------------------------------------------------------------- the inputs


def test_flow_derivatives_beyond_snap_match_the_numpy_recursion():
    model = _model(7, 3)
    x = np.random.default_rng(1).uniform(-1.0, 1.0, (30, 3))
    got = flow_derivatives(model, x, 6, 1.3)
    expected = seds_derivatives(model, x, 6, 1.3)
    scale = np.abs(expected).max(axis=(1, 2))
    assert np.all(np.abs(got - expected).max(axis=(1, 2)) <= 1e-11 * scale)
    np.testing.assert_allclose(got[:4], model.derivatives(x, 4, 1.3), rtol=1e-13, atol=0)


def test_orders_needed_and_validation():
    assert flow_orders_needed(3) == 3
    assert flow_orders_needed(3, 10.0) == 4
    assert flow_orders_needed(3, None, 300.0) == 5
    assert flow_orders_needed(4, 10.0, 300.0) == 6
    model = _model(2, 3)
    for name, kwargs in (
        ("max_acceleration", {"max_acceleration": 0.0}),
        ("max_acceleration", {"max_acceleration": -1.0}),
        ("max_jerk", {"max_jerk": math.nan}),
        ("max_jerk", {"max_jerk": "fast"}),
        ("max_speed", {"max_speed": 0.0, "max_jerk": 1.0}),
    ):
        with pytest.raises(ValueError, match=name):
            bounded_derivatives(model, np.zeros(3), 3, 1.0, **kwargs)
        with pytest.raises(ValueError, match=name):
            SpeedLimitedSEDS(model, kwargs.pop("max_speed", None), **kwargs)
    flow = seds_derivatives(model, np.zeros((2, 3)) + 0.1, 4, 1.0)
    with pytest.raises(ValueError, match="flow_derivatives"):
        bounded_time_scaled_derivatives(flow, 3, 1.0, 1.0, 1.0)  # needs 5 orders
    with pytest.raises(ValueError, match="order"):
        bounded_time_scaled_derivatives(flow, 5, 1.0)
    with pytest.raises(ValueError, match="m must"):
        flow_derivatives(model, np.zeros((2, 3)), 7)


def test_without_acceleration_and_jerk_bounds_it_is_todays_speed_limit():
    model = _model(5, 3)
    x = np.random.default_rng(2).uniform(-1.0, 1.0, (50, 3))
    v = 0.5 * _medians(model, x, 2.0)[0]
    for order in range(1, 5):
        today = speed_limited_derivatives(model, x, order, 2.0, v)
        np.testing.assert_array_equal(bounded_derivatives(model, x, order, 2.0, v), today)
        np.testing.assert_array_equal(
            bounded_derivatives(model, x[3], order, 2.0, v, None, math.inf),
            speed_limited_derivatives(model, x[3], order, 2.0, v),
        )
    # the factor itself is today's sigma, and with no bound at all the flow is SEDS's
    flow = seds_derivatives(model, x, 1, 2.0)
    sigma = bounded_factor(flow, v)
    speed = np.linalg.norm(flow[0], axis=1)
    np.testing.assert_allclose(sigma, (1.0 + (speed / v) ** 4) ** -0.25, rtol=1e-14)
    np.testing.assert_array_equal(
        bounded_derivatives(model, x, 3, 2.0), model.derivatives(x, 3, 2.0)
    )
    limited = SpeedLimitedSEDS(model, v)
    np.testing.assert_array_equal(
        limited.derivatives(x, 3, 2.0), bounded_derivatives(model, x, 3, 2.0, v)
    )


# ------------------------------------------------------------------------ the bounds


@pytest.mark.parametrize("K", [1, 10])
def test_speed_and_frozen_acceleration_and_jerk_stay_below_their_bounds_on_1e5_states(K):
    model = _model(K, 3, seed=3)
    x = np.random.default_rng(3).uniform(-2.0, 2.0, (100_000, 3))
    med = _medians(model, x[:2000], 5.0)
    bounds = (0.5 * med[0], 0.3 * med[1], 0.2 * med[2])
    flow = flow_derivatives(model, x, 3, 5.0)
    sigma = bounded_factor(flow, *bounds)
    assert np.all((sigma > 0.0) & (sigma <= 1.0))
    assert np.mean(sigma < 0.5) > 0.1  # the bounds bind on a good part of the states
    frozen = [sigma**n * np.linalg.norm(flow[n - 1], axis=1) for n in (1, 2, 3)]
    for n, (value, bound) in enumerate(zip(frozen, bounds, strict=True), 1):
        assert value.max() <= bound * (1 + 1e-12), (n, value.max(), bound)
    peaks = derivative_peaks(model, x, 5.0, *bounds)
    assert peaks["speed_m_s"] <= bounds[0] * (1 + 1e-12)
    np.testing.assert_allclose(
        [peaks["frozen_acceleration_m_s2"], peaks["frozen_jerk_m_s3"]],
        [frozen[1].max(), frozen[2].max()],
        rtol=1e-12,
    )
    # the bounded flow's own speed is the frozen one: sigma |y'| (exact, as for the speed limit)
    exact = bounded_derivatives(model, x[:5000], 1, 5.0, *bounds)[0]
    np.testing.assert_allclose(np.linalg.norm(exact, axis=1), frozen[0][:5000], rtol=1e-13)


def test_a_faster_point_of_the_flow_stays_faster():
    # along a ray of speeds, the bounded speed sigma |y'| increases with |y'| (speed term only)
    speed = np.linspace(0.0, 10.0, 201)
    flow = np.zeros((3, speed.size, 3))
    flow[0, :, 0] = speed
    flow[1, :, 1] = 2.0
    flow[2, :, 2] = 5.0
    sigma = bounded_factor(flow, 1.0, 4.0, 20.0)
    assert np.all(np.diff(sigma * speed) > 0.0)


# -------------------------------------------------------------------- the derivatives


@pytest.mark.parametrize("K,d", [(1, 2), (5, 3), (15, 3)])
@pytest.mark.parametrize("which", ["acceleration", "jerk", "all"])
def test_every_order_matches_finite_differences_along_the_bounded_flow(K, d, which):
    model = _model(K, d)
    x = np.random.default_rng(4).uniform(-1.5, 1.5, (40, d))
    s = 1.7
    med = _medians(model, x, s)
    bounds = {
        "acceleration": (None, 0.5 * med[1], None),
        "jerk": (None, None, 0.5 * med[2]),
        "all": (0.5 * med[0], 0.5 * med[1], 0.5 * med[2]),
    }[which]
    D = bounded_derivatives(model, x, 4, s, *bounds)
    h = 1e-4 * 0.1 / np.linalg.norm(D[0], axis=1)
    for n in range(1, 4):

        def order_n(z, n=n):
            return bounded_derivatives(model, z, 4, s, *bounds)[n - 1]

        fd = _richardson(order_n, x, D[0], h)
        scale_n = np.median(np.linalg.norm(D[n], axis=1))
        err = np.linalg.norm(fd - D[n], axis=1) / np.maximum(
            np.linalg.norm(D[n], axis=1), 1e-3 * scale_n
        )
        assert np.max(err) < 1e-5, (K, d, which, n, np.max(err))


def test_orders_match_differences_in_time_along_an_exact_fine_rollout():
    model = _model(6, 3, seed=5)
    s = 2.0
    x0 = np.random.default_rng(5).uniform(-1.0, 1.0, (8, 3))
    med = _medians(model, x0, s)
    bounds = (0.6 * med[0], 0.4 * med[1], 0.3 * med[2])
    dt, steps = 1e-4, 400
    xs = [x0]
    x = x0.copy()
    for _ in range(steps):  # RK4 of the bounded flow: O(dt^4) per unit time
        k1 = bounded_derivatives(model, x, 1, s, *bounds)[0]
        k2 = bounded_derivatives(model, x + dt / 2 * k1, 1, s, *bounds)[0]
        k3 = bounded_derivatives(model, x + dt / 2 * k2, 1, s, *bounds)[0]
        k4 = bounded_derivatives(model, x + dt * k3, 1, s, *bounds)[0]
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        xs.append(x)
    path = np.array(xs)  # (steps + 1, 8, 3)
    D = np.array([bounded_derivatives(model, p, 4, s, *bounds) for p in path])  # (T, 4, 8, 3)
    for n in range(4):  # order n+1 against the 4th-order central difference of order n in time
        series = path if n == 0 else D[:, n - 1]
        fd = (8 * (series[3:-1] - series[1:-3]) - (series[4:] - series[:-4])) / (12 * dt)
        exact = D[2:-2, n]
        err = np.linalg.norm(fd - exact, axis=-1) / np.maximum(
            np.linalg.norm(exact, axis=-1), 1e-3 * np.median(np.linalg.norm(exact, axis=-1))
        )
        assert err.max() < 1e-5, (n, err.max())


# ------------------------------------------------------------------------- stability


def test_lyapunov_decrease_is_scaled_by_sigma_and_rollouts_converge_on_the_free_path():
    model = _model(8, 3, seed=6)
    s = 3.0
    x = np.random.default_rng(6).uniform(-1.0, 1.0, (5000, 3))
    med = _medians(model, x, s)
    bounds = (0.5 * med[0], 0.3 * med[1], 0.2 * med[2])
    att = model.attractor_
    free = model.predict(x, s)
    bounded = bounded_derivatives(model, x, 1, s, *bounds)[0]
    dv_free = np.einsum("ni,ni->n", x - att, free)
    dv = np.einsum("ni,ni->n", x - att, bounded)
    assert np.all(dv_free < 0.0) and np.all(dv < 0.0)
    ratio = dv / dv_free
    assert np.all((ratio > 0.0) & (ratio <= 1.0 + 1e-12))
    np.testing.assert_allclose(bounded_derivatives(model, att, 3, s, *bounds), 0.0, atol=1e-12)
    # rollouts: V falls at every step, the end is the attractor, the path is the free flow's
    starts = x[:4]
    limited = SpeedLimitedSEDS(model, *bounds)
    for x0 in starts:
        traj = rollout(limited, x0, dt=2e-3, n_steps=5000, scale=s, method="rk4").x
        v = 0.5 * np.sum((traj - att) ** 2, axis=1)
        assert np.all(np.diff(v) <= 1e-15) and v[-1] < 1e-6 * v[0], v[-1] / v[0]
        path = rollout(model, x0, dt=5e-4, n_steps=8000, scale=s, method="rk4").x
        assert gap_to_polyline(traj[::50], path) < 1e-4 * np.linalg.norm(x0 - att)


def gap_to_polyline(points: np.ndarray, path: np.ndarray) -> float:
    """Largest distance from ``points`` to the polyline through ``path`` (its segments)."""
    a, b = path[:-1], path[1:]
    ab = b - a
    t = np.einsum("pkd,kd->pk", points[:, None, :] - a[None], ab) / np.maximum(
        np.einsum("kd,kd->k", ab, ab), 1e-300
    )
    foot = a[None] + np.clip(t, 0.0, 1.0)[..., None] * ab[None]
    return float(np.linalg.norm(points[:, None, :] - foot, axis=2).min(axis=1).max())


# -------------------------------------------------------------- the certificate of a run


@pytest.mark.parametrize("beta", [0.1, 1.0])
def test_certificate_over_the_start_box_and_along_rollouts(seds_model, beta):
    """The certificate random-starts prints: the exact maxima over 10^5 states of the start box
    at the runs' bounds.  A smooth flow (beta = 0.1) sends no more than the bounds, there and
    along rollouts from the box; the untempered model's sharp transitions break them (the
    frozen bound is not a bound on what is sent)."""
    from seds_drake.diagrams.reaching import ReachingConfig
    from seds_drake.diagrams.studies.random_start_box import (
        StartBox,
        demonstration_start_offsets,
        reference_certificate,
    )

    from seds_drake.ds.tempered import tempered

    v, a, j, s = 1.32, 10.0, 300.0, 5.0
    config = ReachingConfig(scale=s, max_speed=v, max_acceleration=a, max_jerk=j,
                            temperature=beta)
    box = StartBox(demonstration_start_offsets(), 0.05, np.zeros(3), "synthetic")
    certificate = reference_certificate(seds_model, box, config)
    assert certificate["samples"] == 100_000
    assert certificate["frozen_acceleration_m_s2"] <= a and certificate["frozen_jerk_m_s3"] <= j
    holds = certificate["within_bounds"]
    if beta < 1.0:
        assert holds == {"speed_m_s": True, "acceleration_m_s2": True, "jerk_m_s3": True}
        model = tempered(seds_model, beta)
        lower, upper = np.array(certificate["box_offsets_m"])
        x = np.random.default_rng(3).uniform(lower, upper, (40, 3))
        dt, peak = 2e-4, np.zeros(3)
        for _ in range(int(1.5 / dt)):  # RK4 of the bounded flow from 40 starts, 1.5 s
            k1 = bounded_derivatives(model, x, 1, s, v, a, j)[0]
            k2 = bounded_derivatives(model, x + dt / 2 * k1, 1, s, v, a, j)[0]
            k3 = bounded_derivatives(model, x + dt / 2 * k2, 1, s, v, a, j)[0]
            k4 = bounded_derivatives(model, x + dt * k3, 1, s, v, a, j)[0]
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            orders = bounded_derivatives(model, x, 3, s, v, a, j)
            peak = np.maximum(peak, np.linalg.norm(orders, axis=-1).max(axis=-1))
        assert np.all(peak <= [v, a, j]), peak
        assert np.linalg.norm(x, axis=1).max() < 0.01  # and they arrive
    else:
        assert not holds["acceleration_m_s2"] and not holds["jerk_m_s3"]
