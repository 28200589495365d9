"""The speed-limited SEDS flow: exact derivatives, the bound, stability, paths, SedsSystem."""

from __future__ import annotations

import math

import numpy as np
import pytest
from seds_drake.systems.seds_system import AddSedsSystem, SedsSystem

from seds_drake.ds.rollout import rollout
from seds_drake.ds.seds import random_stable_seds
from seds_drake.ds.speed_limit import (
    SHARPNESS,
    SpeedLimitedSEDS,
    check_max_speed,
    speed_factor,
    speed_limited_derivatives,
    time_scaled_derivatives,
)


def _model(K: int, d: int, seed: int = 0, attractor=None):
    return random_stable_seds(
        K, d, np.random.default_rng(1000 * K + 10 * d + seed), attractor=attractor
    )


def _richardson(fun, x, direction, h):
    """4th-order central difference of fun along x + t * direction at t = 0 (as test_seds)."""
    hh = h[:, None]
    return (
        8.0 * (fun(x + hh * direction) - fun(x - hh * direction))
        - (fun(x + 2 * hh * direction) - fun(x - 2 * hh * direction))
    ) / (12.0 * hh)


def _rel_err(approx, exact, floor):
    num = np.linalg.norm(approx - exact, axis=-1)
    den = np.maximum(np.linalg.norm(exact, axis=-1), floor)
    return num / den


def _speeds(model, x, scale):
    return np.linalg.norm(model.predict(x, scale=scale), axis=1)


# ------------------------------------------------------------------------- the factor


def test_speed_factor_is_a_smooth_minimum_of_speed_and_limit():
    speed = np.array([0.0, 0.1, 0.5, 1.0, 2.0, 10.0, 1e6])
    sigma = speed_factor(speed, 1.0)
    p = SHARPNESS
    np.testing.assert_allclose(sigma, (1.0 + speed ** (2 * p)) ** (-1.0 / (2 * p)), rtol=1e-15)
    limited = sigma * speed
    assert np.all((sigma > 0.0) & (sigma <= 1.0))
    assert np.all(limited[:-1] < 1.0) and limited[-1] <= 1.0  # rounds to 1 at 1e6 x the limit
    assert np.all(np.diff(limited) > 0.0)  # faster stays faster
    assert limited[-1] == pytest.approx(1.0, rel=1e-12)
    assert sigma[0] == 1.0 and 1.0 - sigma[2] < 0.5 ** (2 * p) / (2 * p)
    np.testing.assert_array_equal(speed_factor(speed, None), 1.0)
    np.testing.assert_array_equal(speed_factor(speed, math.inf), 1.0)


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, "fast", True, [1.0, 2.0]])
def test_max_speed_must_be_a_number_above_zero(bad):
    with pytest.raises(ValueError, match="max_speed"):
        check_max_speed(bad)
    model = _model(2, 2)
    with pytest.raises(ValueError, match="max_speed"):
        speed_limited_derivatives(model, np.zeros(2), 2, 1.0, bad)
    with pytest.raises(ValueError, match="max_speed"):
        SpeedLimitedSEDS(model, bad)
    with pytest.raises(ValueError, match="max_speed"):
        SedsSystem(model, max_speed=bad)


def test_inputs_are_validated():
    assert check_max_speed(None) == math.inf and check_max_speed(2) == 2.0
    model = _model(2, 3)
    with pytest.raises(ValueError, match="order"):
        speed_limited_derivatives(model, np.zeros(3), 5, 1.0, 1.0)
    with pytest.raises(ValueError, match="NaN"):
        speed_limited_derivatives(model, np.full(3, np.nan), 2, 1.0, 1.0)
    with pytest.raises(ValueError, match="shape"):
        speed_limited_derivatives(model, np.zeros(2), 2, 1.0, 1.0)
    with pytest.raises(ValueError, match="flow_derivatives"):
        time_scaled_derivatives(np.zeros((5, 3)), 1.0)
    with pytest.raises(ValueError, match="flow_derivatives"):
        time_scaled_derivatives(np.zeros(3), 1.0)
    with pytest.raises(ValueError, match="SEDS model"):
        SpeedLimitedSEDS(object(), 1.0)


# -------------------------------------------------------------------- the derivatives


@pytest.mark.parametrize("K,d", [(1, 2), (5, 2), (5, 3), (15, 3), (35, 3)])
@pytest.mark.parametrize("fraction", [0.05, 0.5, 2.0])
def test_every_order_matches_finite_differences_along_the_limited_flow(K, d, fraction):
    model = _model(K, d)
    rng = np.random.default_rng(4)
    x = rng.uniform(-1.5, 1.5, size=(40, d))
    s = 1.7
    # the limit well below, at and above the median speed: sigma from ~0 to ~1
    v_max = fraction * np.median(_speeds(model, x, s))
    D = speed_limited_derivatives(model, x, 4, s, v_max)
    v = D[0]
    # step: 1e-4 of the smallest Gaussian width along the (limited) velocity
    h = 1e-4 * 0.1 / np.linalg.norm(v, axis=1)
    for n in range(1, 4):

        def order_n(z, n=n):
            return speed_limited_derivatives(model, z, 4, s, v_max)[n - 1]

        fd = _richardson(order_n, x, v, h)
        scale_n = np.median(np.linalg.norm(D[n], axis=1))
        err = _rel_err(fd, D[n], floor=1e-3 * scale_n)
        assert err.max() <= 1e-6, (n + 1, err.max())


@pytest.mark.parametrize("K,d", [(3, 2), (15, 3)])
def test_derivatives_along_rollouts_of_the_limited_flow(K, d):
    model = _model(K, d)
    x0 = np.random.default_rng(7).uniform(-1.5, 1.5, size=(4, d))
    v_max = 0.3 * np.median(_speeds(model, x0, 1.0))
    limited = SpeedLimitedSEDS(model, v_max)
    dt = 1e-4
    traj = rollout(limited, x0, dt=dt, n_steps=2000, method="rk4").x  # (M, T, d)
    M, T, _ = traj.shape
    D = limited.derivatives(traj.reshape(-1, d), order=4).reshape(4, M, T, d)
    for n in range(1, 4):
        g = D[n - 1]
        fd = (g[:, :-4] - 8 * g[:, 1:-3] + 8 * g[:, 3:-1] - g[:, 4:]) / (12 * dt)
        exact = D[n][:, 2:-2]
        floor = 1e-3 * np.median(np.linalg.norm(exact, axis=-1))
        err = _rel_err(fd, exact, floor)
        assert err.max() <= 1e-6, (n + 1, err.max())


def test_the_speed_stays_below_the_limit_everywhere():
    model = _model(10, 3)
    rng = np.random.default_rng(3)
    direction = rng.standard_normal((200, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    near = rng.uniform(-2.0, 2.0, size=(2000, 3))
    for x in (near, 20.0 * direction, 1e4 * direction):
        for v_max in (0.01, 0.5, 3.0):
            D = speed_limited_derivatives(model, x, 4, 5.0, v_max)
            assert np.isfinite(D).all()
            # below the limit, to rounding where the model is a thousand times faster
            assert np.linalg.norm(D[0], axis=1).max() <= v_max * (1.0 + 1e-15)
            single = speed_limited_derivatives(model, x[0], 4, 5.0, v_max)
            assert np.linalg.norm(single[0]) <= v_max * (1.0 + 1e-15)


def test_no_limit_or_a_limit_far_above_gives_seds_derivatives():
    model = _model(12, 3)
    x = np.random.default_rng(8).uniform(-1.5, 1.5, size=(30, 3))
    for order in (1, 2, 3, 4):
        expected = model.derivatives(x, order, 2.0)
        for off in (None, math.inf):
            np.testing.assert_array_equal(
                speed_limited_derivatives(model, x, order, 2.0, off), expected
            )
            np.testing.assert_array_equal(
                speed_limited_derivatives(model, x[0], order, 2.0, off),
                model.derivatives(x[0], order, 2.0),
            )
            np.testing.assert_array_equal(time_scaled_derivatives(expected, off), expected)
        far = 1e3 * _speeds(model, x, 2.0).max()
        got = speed_limited_derivatives(model, x, order, 2.0, far)
        scale = np.abs(expected).max(axis=(1, 2), keepdims=True)
        np.testing.assert_allclose(got / scale, expected / scale, rtol=0, atol=1e-10)


@pytest.mark.parametrize("K,d", [(1, 2), (5, 3), (35, 3)])
def test_single_point_path_matches_the_batched_path(K, d):
    model = _model(K, d)
    x = np.random.default_rng(5).uniform(-2, 2, size=(30, d))
    v_max = 0.5 * np.median(_speeds(model, x, 0.8))
    for order in (1, 2, 3, 4):
        batch = speed_limited_derivatives(model, x, order, 0.8, v_max)
        single = np.stack(
            [speed_limited_derivatives(model, xn, order, 0.8, v_max) for xn in x], axis=1
        )
        numpy_single = np.stack(
            [time_scaled_derivatives(model.derivatives(xn, order, 0.8), v_max) for xn in x],
            axis=1,
        )
        ref = np.abs(batch).max(axis=(1, 2), keepdims=True)
        np.testing.assert_allclose(single / ref, batch / ref, rtol=0, atol=1e-12)
        np.testing.assert_allclose(numpy_single / ref, batch / ref, rtol=0, atol=1e-12)


def test_velocity_is_the_flow_slowed_by_sigma():
    model = _model(8, 3)
    x = np.random.default_rng(9).uniform(-1.5, 1.5, size=(50, 3))
    F = model.predict(x, scale=3.0)
    limited = SpeedLimitedSEDS(model, 0.4)
    v = limited.derivatives(x, order=1, scale=3.0)[0]
    np.testing.assert_allclose(v, speed_factor(np.linalg.norm(F, axis=1), 0.4)[:, None] * F)
    np.testing.assert_allclose(limited.predict(x, scale=3.0), v, rtol=1e-14)
    np.testing.assert_allclose(limited.predict(x[0], scale=3.0), v[0], rtol=1e-14)
    assert limited.attractor_ is model.attractor_ and limited.n_features_in_ == 3
    assert "max_speed=0.4" in repr(limited)


# ------------------------------------------------------------------------- stability


def test_lyapunov_function_decreases_along_the_limited_flow():
    # SEDS's Lyapunov function (4.7), V = |xi - xi*|^2 / 2: dV/dt = (xi - xi*) . xi_dot
    attractor = np.array([0.2, -0.1, 0.3])
    model = _model(15, 3, attractor=attractor)
    x = np.random.default_rng(10).uniform(-3.0, 3.0, size=(5000, 3))
    for v_max in (0.05, 1.0, 20.0):
        v = speed_limited_derivatives(model, x, 1, 5.0, v_max)[0]
        v_dot = np.einsum("ni,ni->n", x - attractor, v)
        free = np.einsum("ni,ni->n", x - attractor, model.predict(x, scale=5.0))
        assert np.all(v_dot < 0.0)
        # the same rate, slowed by sigma in (0, 1]
        ratio = v_dot / free
        assert np.all((ratio > 0.0) & (ratio <= 1.0 + 1e-12))
    # the attractor stays an equilibrium, with every derivative zero
    np.testing.assert_allclose(
        speed_limited_derivatives(model, attractor, 4, 5.0, 0.1), 0.0, atol=1e-10
    )


def test_limited_rollouts_follow_the_same_paths_to_the_same_attractor():
    from scipy.spatial import cKDTree

    attractor = np.array([0.1, 0.2])
    model = _model(6, 2, attractor=attractor)
    x0 = np.random.default_rng(11).uniform(-1.5, 1.5, size=(6, 2))
    v_max = 0.2 * np.median(_speeds(model, x0, 1.0))
    free = rollout(model, x0, dt=1e-3, n_steps=10000, method="rk4").x
    dt, every = 2e-3, 5
    limited = rollout(
        SpeedLimitedSEDS(model, v_max),
        x0,
        dt=dt,
        t_max=100.0,
        method="rk4",
        tol=1e-4,
        record_every=every,
    )
    assert np.all(limited.converged)
    for m in range(len(x0)):
        path = limited.x[m]
        lyapunov = ((path - attractor) ** 2).sum(axis=1)
        assert np.all(np.diff(lyapunov) <= 1e-15)
        assert np.linalg.norm(path[-1] - attractor) <= 1e-4
        # every limited state lies on the free path, to within the free path's 1 ms sampling
        gap = cKDTree(free[m]).query(path)[0]
        spacing = np.linalg.norm(np.diff(free[m], axis=0), axis=1).max()
        assert gap.max() <= spacing
        # a chord is no longer than the arc it cuts
        chords = np.linalg.norm(np.diff(path, axis=0), axis=1)
        assert chords.max() / (every * dt) < v_max


# ------------------------------------------------------------------------- SedsSystem


def test_seds_system_with_a_speed_limit():
    model = _model(8, 3, attractor=np.array([0.05, -0.1, 0.2]))
    position, target = np.array([1.4, 0.3, -1.2]), np.array([0.1, -0.2, 0.3])
    xi = position - target + model.attractor_
    free = model.derivatives(xi, 4, 2.5)
    v_max = 0.3 * np.linalg.norm(free[0])
    system = SedsSystem(model, scale=2.5, max_speed=v_max)
    assert system.max_speed == v_max
    assert SedsSystem(model).max_speed is None
    assert SedsSystem(model, max_speed=math.inf).max_speed is None
    context = system.CreateDefaultContext()
    system.get_position_input_port().FixValue(context, position)
    system.get_target_position_input_port().FixValue(context, target)
    expected = speed_limited_derivatives(model, xi, 4, 2.5, v_max)
    names = ("velocity", "acceleration", "jerk", "snap")
    for n, name in enumerate(names):
        np.testing.assert_array_equal(system.GetOutputPort(name).Eval(context), expected[n])
    assert np.linalg.norm(system.get_velocity_output_port().Eval(context)) < v_max
    # the scale parameter scales f before the limit
    system.set_scale(context, 5.0)
    np.testing.assert_array_equal(
        system.get_jerk_output_port().Eval(context),
        speed_limited_derivatives(model, xi, 4, 5.0, v_max)[2],
    )
    # no limit: the outputs are SEDS's
    off = SedsSystem(model, scale=2.5, max_speed=None)
    context = off.CreateDefaultContext()
    off.get_position_input_port().FixValue(context, position)
    off.get_target_position_input_port().FixValue(context, target)
    np.testing.assert_array_equal(off.get_snap_output_port().Eval(context), free[3])


def test_add_seds_system_passes_the_limit():
    from pydrake.systems.framework import DiagramBuilder

    builder = DiagramBuilder()
    system = AddSedsSystem(builder, _model(3, 3), scale=2.0, max_order=3, max_speed=0.7)
    assert system.max_speed == 0.7 and system.max_order == 3
    assert system.get_name() == "seds"


def test_compiled_fused_kernel_matches_the_batched_path():
    from seds_drake.kernels import speed_limit as kernel

    model = _model(10, 3)
    x = np.random.default_rng(12).uniform(-2.0, 2.0, size=(10, 3))
    expected = speed_limited_derivatives(model, x, 4, 3.0, 0.5)
    for i, xi in enumerate(x):
        out = np.empty((4, 3))
        kernel.point_derivatives(xi, 4, 3.0, 0.5, *model._kernel_args, out)
        np.testing.assert_allclose(out, expected[:, i], rtol=1e-12, atol=1e-14)


# ------------------------------------------------------------------ joint-space speed limit


def _joint_curve(tau):
    """A smooth 5-joint reference curve r(tau) and its derivatives r', .., r'''' (4, 5)."""
    a = np.array([2.0, 6.0, 3.5, 1.0, 0.5])  # amplitudes, rad
    w = np.array([1.3, 2.1, 0.7, 3.0, 1.7])  # rates, 1/s
    c = np.array([0.1, 0.4, -0.3, 0.9, 0.2])
    phase = w * tau + c
    return a * np.sin(phase), np.array(
        [a * w * np.cos(phase), -a * w**2 * np.sin(phase), -a * w**3 * np.cos(phase),
         a * w**4 * np.sin(phase)]
    )


def test_joint_limited_references_are_the_derivatives_of_the_slowed_curve():
    from scipy.integrate import solve_ivp

    from seds_drake.ds.speed_limit import joint_speed_limited_references

    limits = np.array([4.0, 4.0, 4.0, 4.0, 5.0])

    def sigma(tau):
        r1 = _joint_curve(tau)[1][0]
        return speed_factor(np.linalg.norm(r1 / limits), 1.0)

    # tau(t) from tau' = sigma(r'(tau)), then q(t) = r(tau(t)), differentiated numerically
    t = np.linspace(0.0, 3.0, 3001)
    sol = solve_ivp(lambda _, y: [sigma(y[0])], (0.0, 3.0), [0.0], t_eval=t, rtol=1e-13,
                    atol=1e-14, method="DOP853")
    tau = sol.y[0]
    q = np.array([_joint_curve(s)[0] for s in tau])
    refs = np.array([joint_speed_limited_references(_joint_curve(s)[1], limits) for s in tau])
    dt = t[1] - t[0]
    inner = slice(3, -3)
    for k in range(3):  # q', q'', q''' against central differences of the order below
        below = q if k == 0 else refs[:, k - 1]
        fd = (below[2:] - below[:-2]) / (2 * dt)
        err = np.abs(fd[inner] - refs[1:-1, k][inner]).max()
        scale = np.abs(refs[:, k]).max()
        assert err <= 1e-4 * scale, (k + 1, err / scale)
    # the bound: every joint below its limit, the fastest close to it
    speeds = np.abs(refs[:, 0]) / limits
    assert np.linalg.norm(refs[:, 0] / limits, axis=1).max() < 1.0
    assert speeds.max() > 0.8
    # where the curve is slow (r(eps tau): order k scaled by eps^k) it is left nearly as it is
    eps = 1e-2
    slow = _joint_curve(0.0)[1] * eps ** np.arange(1, 5)[:, None]
    change = np.linalg.norm(joint_speed_limited_references(slow, limits) - slow, axis=1)
    assert np.all(change <= 1e-4 * np.linalg.norm(slow, axis=1)), change


def test_joint_speed_limits_are_validated():
    from seds_drake.ds.speed_limit import check_joint_speed_limits, joint_speed_limited_references

    np.testing.assert_array_equal(check_joint_speed_limits(3.0, 4), np.full(4, 3.0))
    for bad in ([1.0, 0.0, 2.0], [1.0, np.nan, 2.0], [1.0, -1.0, 2.0], [1.0, 2.0]):
        with pytest.raises(ValueError, match="joint speed limits"):
            check_joint_speed_limits(bad, 3)
    with pytest.raises(ValueError):
        joint_speed_limited_references(np.ones((2, 3)), [1.0, 0.0, 1.0])
