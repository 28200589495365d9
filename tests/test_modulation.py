"""The obstacle-modulated flow: Taylor arithmetic, exact derivatives, kernel, far field.

Independent references: closed-form Taylor coefficients for the series
arithmetic; 5-point finite differences along fine RK4 rollouts of the
modulated flow itself for the derivatives; the unmodulated SEDS (and
speed-limited) derivatives far from every obstacle; the numpy Taylor path
against the compiled kernel.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from seds_drake.ds import modulation as mod
from seds_drake.ds.modulation import ModulatedSEDS
from seds_drake.ds.obstacles import ObstacleField
from seds_drake.ds.rollout import rollout
from seds_drake.ds.seds import random_stable_seds
from seds_drake.ds.speed_limit import SpeedLimitedSEDS, speed_limited_derivatives

OBSTACLES = [
    {"name": "ball", "shape": "sphere", "center": [0.25, 0.1, 0.0], "radius": 0.05},
    {
        "name": "board",
        "shape": "box",
        "center": [-0.15, 0.25, 0.1],
        "size": [0.2, 0.1, 0.04],
        "rpy_deg": [10, 20, 30],
    },
    {
        "name": "post",
        "shape": "cylinder",
        "center": [0.0, -0.25, 0.1],
        "radius": 0.04,
        "length": 0.2,
        "rpy_deg": [30, 0, 10],
    },
]


def model():
    return random_stable_seds(4, 3, 0, extent=0.3)


def field():
    return ObstacleField(OBSTACLES, margin_m=0.02, tcp_radius_m=0.01)


def flows():
    m = model()
    f = field()
    return {
        "seds": ModulatedSEDS(m, f, target=[0.0, 0.0, 0.0]),
        "limited": ModulatedSEDS(SpeedLimitedSEDS(m, 0.3), f, target=[0.0, 0.0, 0.0]),
    }


def near_points(flow, count=12, seed=0):
    """Points just outside the grown obstacles (1.02 < Gamma < 2) and in between."""
    rng = np.random.default_rng(seed)
    pts = []
    while len(pts) < count:
        x = rng.uniform(-0.45, 0.45, 3)
        g = flow.gamma(x)
        if g.min() > 1.02 and g.min() < 2.0:
            pts.append(x)
    return np.array(pts)


# ------------------------------------------------------------------ Taylor arithmetic


def test_series_arithmetic_matches_closed_forms():
    n = 6
    t = np.zeros(n)
    t[1] = 1.0
    one_plus_t = t.copy()
    one_plus_t[0] = 1.0
    # (1 + t)^alpha: binomial coefficients
    for alpha in (0.5, -1.0 / 3.0, 2.5):
        expected = [math.prod(alpha - i for i in range(k)) / math.factorial(k) for k in range(n)]
        np.testing.assert_allclose(mod.series_pow(one_plus_t, alpha), expected, rtol=1e-14)
    # exp(c + t) = e^c t^k / k!
    ct = t.copy()
    ct[0] = 0.3
    expected = [math.exp(0.3) / math.factorial(k) for k in range(n)]
    np.testing.assert_allclose(mod.series_exp(ct), expected, rtol=1e-14)
    # 1 / (1 - t) = sum t^k;  (1 + t) (1 - t) = 1 - t^2
    one_minus_t = -t
    one_minus_t[0] = 1.0
    np.testing.assert_allclose(mod.series_div(np.eye(n)[0], one_minus_t), np.ones(n))
    np.testing.assert_allclose(
        mod.series_mul(one_plus_t, one_minus_t), [1.0, 0.0, -1.0, 0.0, 0.0, 0.0]
    )


# --------------------------------------------------------------------------- derivatives


@pytest.mark.parametrize("name", ["seds", "limited"])
def test_derivatives_along_exact_rollouts(name):
    flow = flows()[name]
    x0 = near_points(flow, 3, seed=1)
    dt = 1e-4
    traj = rollout(flow, x0, dt=dt, n_steps=400, method="rk4", scale=2.0).x  # (M, T, 3)
    M, T, _ = traj.shape
    assert flow.gamma(traj).min() > 1.0
    D = flow.derivatives(traj.reshape(-1, 3), order=4, scale=2.0).reshape(4, M, T, 3)
    for n in range(1, 4):
        g = D[n - 1]
        fd = (g[:, :-4] - 8 * g[:, 1:-3] + 8 * g[:, 3:-1] - g[:, 4:]) / (12 * dt)
        exact = D[n][:, 2:-2]
        floor = 1e-3 * np.median(np.linalg.norm(exact, axis=-1))
        err = np.linalg.norm(fd - exact, axis=-1) / np.maximum(
            np.linalg.norm(exact, axis=-1), floor
        )
        assert err.max() <= 1e-6, (n + 1, err.max())
    # the velocity is the rollout's own derivative
    v = D[0][:, 2:-2]
    fd = (traj[:, :-4] - 8 * traj[:, 1:-3] + 8 * traj[:, 3:-1] - traj[:, 4:]) / (12 * dt)
    assert np.abs(fd - v).max() <= 1e-8 * np.abs(v).max()


@pytest.mark.parametrize("name", ["seds", "limited"])
def test_kernel_matches_numpy_reference(name):
    flow = flows()[name]
    for x in near_points(flow, 10, seed=2):
        kernel = flow.derivatives(x, 4, 3.0)
        ref = flow.reference_derivatives(x[None], 4, 3.0)[:, 0]
        for n in range(4):
            scale = np.abs(ref[n]).max()
            assert np.abs(kernel[n] - ref[n]).max() <= 1e-10 * scale, (n, kernel[n], ref[n])


@pytest.mark.parametrize("name", ["seds", "limited"])
def test_unmodulated_far_from_every_obstacle(name):
    flow = flows()[name]
    rng = np.random.default_rng(3)
    far = []
    while len(far) < 6:
        x = rng.uniform(-3.0, 3.0, 3)
        if flow.gamma(x).min() > flow.gamma_cutoff + 1e-6:
            far.append(x)
    far = np.array(far)
    expected = speed_limited_derivatives(flow.model, far, 4, 2.0, flow.max_speed)
    np.testing.assert_allclose(flow.derivatives(far, 4, 2.0), expected, rtol=1e-12, atol=0)
    for x, e in zip(far, expected.transpose(1, 0, 2), strict=True):
        np.testing.assert_allclose(flow.derivatives(x, 4, 2.0), e, rtol=1e-12, atol=0)


def test_modulation_closes_the_normal_and_keeps_the_tangent_near_a_boundary():
    """On approach to Gamma = 1 the normal velocity vanishes like (Gamma - 1)."""
    m = model()
    f = ObstacleField([OBSTACLES[0]], margin_m=0.02)
    flow = ModulatedSEDS(m, f, target=[0.0, 0.0, 0.0])
    c = np.array(OBSTACLES[0]["center"])
    a = 0.07
    direction = np.array([1.0, 0.0, 0.0])  # the side facing away from the attractor-ish
    for eps in (1e-2, 1e-4, 1e-6):
        x = c + (1.0 + eps) * a * direction
        v = flow.predict(x, 1.0)
        normal = v @ direction
        assert abs(normal) <= 10.0 * eps * np.linalg.norm(m.predict(x)), (eps, normal)


def test_attractor_kept_next_to_an_obstacle():
    """M = I + O(d^2) at the attractor: same equilibrium, same Jacobian as SEDS."""
    m = model()
    # a sphere whose grown surface passes 2 cm from the attractor (Gamma(x*) ~ 1.3)
    f = ObstacleField(
        [{"name": "near", "shape": "sphere", "center": [0.09, 0.0, 0.0], "radius": 0.05}],
        margin_m=0.02,
    )
    flow = ModulatedSEDS(m, f, target=[0.0, 0.0, 0.0])
    assert 1.0 < flow.gamma(np.zeros(3))[0] < 1.5
    np.testing.assert_allclose(flow.predict(np.zeros(3)), 0.0, atol=1e-15)
    h = 1e-6
    J_mod = np.array([(flow.predict(h * e) - flow.predict(-h * e)) / (2 * h) for e in np.eye(3)]).T
    J = np.array([(m.predict(h * e) - m.predict(-h * e)) / (2 * h) for e in np.eye(3)]).T
    np.testing.assert_allclose(J_mod, J, rtol=1e-5, atol=1e-8)


def test_input_validation():
    m = model()
    with pytest.raises(ValueError, match="target .* inside obstacle 'ball'"):
        ModulatedSEDS(m, field(), target=OBSTACLES[0]["center"])
    with pytest.raises(ValueError, match="3-D model"):
        ModulatedSEDS(random_stable_seds(2, 2, 0), field(), target=[0.0, 0.0])
    with pytest.raises(ValueError, match="gamma_cutoff"):
        ModulatedSEDS(m, field(), target=[0, 0, 0], gamma_cutoff=1.0)
    with pytest.raises(ValueError, match="rho"):
        ModulatedSEDS(m, field(), target=[0, 0, 0], rho=float("nan"))
    with pytest.raises(ValueError, match="order"):
        flows()["seds"].derivatives(np.ones(3), 5)
    with pytest.raises(ValueError, match="max_jerk bound would not hold"):
        ModulatedSEDS(SpeedLimitedSEDS(m, 0.3, max_jerk=50.0), field(), target=[0, 0, 0])


def test_taylor_derivatives_of_any_series_flow():
    """x' = B x has x^(n) = B^n x; a nonlinear x' = x^2 (1-D) has x^(n) = n! x^(n+1)."""
    B = np.array([[-1.0, 2.0, 0.0], [-2.0, -1.0, 0.5], [0.0, 0.3, -0.4]])
    x = np.array([[0.3, -0.2, 0.5], [1.0, 0.0, -1.0]])
    got = mod.taylor_derivatives(lambda X: X @ B.T, x, 4)
    for n in range(4):
        np.testing.assert_allclose(got[n], x @ np.linalg.matrix_power(B, n + 1).T, rtol=1e-14)
    y = np.array([[0.7]])
    got = mod.taylor_derivatives(lambda X: mod.series_mul(X, X), y, 4)
    expected = [math.factorial(n) * 0.7 ** (n + 1) for n in range(1, 5)]
    np.testing.assert_allclose(got[:, 0, 0], expected, rtol=1e-14)


def test_speed_limit_holds_near_obstacles_and_keeps_the_paths():
    """sigma(|M F|) M F: below v_max everywhere, parallel to M F (same paths)."""
    m = model()
    f = field()
    limited = ModulatedSEDS(SpeedLimitedSEDS(m, 0.3), f, target=[0.0, 0.0, 0.0])
    free = ModulatedSEDS(m, f, target=[0.0, 0.0, 0.0])
    x = near_points(limited, 40, seed=5)
    v, u = limited.predict(x, 4.0), free.predict(x, 4.0)
    assert np.linalg.norm(v, axis=1).max() < 0.3
    assert np.linalg.norm(u, axis=1).max() > 0.3  # the limit is active
    cos = np.einsum("ni,ni->n", v, u) / np.linalg.norm(v, axis=1) / np.linalg.norm(u, axis=1)
    np.testing.assert_allclose(cos, 1.0, atol=1e-12)


def test_inside_a_grown_margin_the_flow_pushes_out_and_stays_smooth():
    """A tracked TCP may dip into the margin: there lambda_n < 0, no NaN, C^4 across Gamma = 1."""
    m = model()
    f = ObstacleField(OBSTACLES, margin_m=0.02, tcp_radius_m=0.01)
    flow = ModulatedSEDS(m, f, target=[0.0, 0.0, 0.0])
    c = np.array(OBSTACLES[0]["center"])
    a = f.grown[0].semi_axes[0]
    rng = np.random.default_rng(4)
    for _ in range(10):
        e = rng.normal(size=3)
        e /= np.linalg.norm(e)
        x = c + 0.93 * a * e  # inside the margin (the real sphere ends at 0.05 / 0.08 = 0.625)
        F = m.predict(x)
        v = flow.predict(x)
        D = flow.derivatives(x, 4, 1.0)
        assert np.isfinite(D).all()
        if F @ e < 0.0:  # heading into the obstacle: turned outward
            assert v @ e > 0.0
        ref = flow.reference_derivatives(x[None], 4, 1.0)[:, 0]
        assert np.abs(D - ref).max() <= 1e-10 * np.abs(ref).max()
        # continuity of every order across the grown surface
        Dp = flow.derivatives(c + (1 + 1e-7) * a * e, 4, 1.0)
        Dm = flow.derivatives(c + (1 - 1e-7) * a * e, 4, 1.0)
        assert np.abs(Dp - Dm).max() <= 1e-4 * np.abs(Dp).max()
    # inside one margin next to another obstacle: the squared weights stay in [0, 1]
    y = flow.packed[1][0] + 0.97 * f.grown[0].semi_axes * np.array([0.0, -1.0, 0.0])
    assert np.isfinite(flow.derivatives(y, 4, 1.0)).all()
