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
from seds_drake.kernels.modulation import MARGIN_BLEND, MARGIN_OUT, MARGIN_TANGENT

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
        # the speed limit falls to surface_speed near the obstacles (with and without a
        # limit far from them)
        "slowed": ModulatedSEDS(
            SpeedLimitedSEDS(m, 0.3), f, target=[0.0, 0.0, 0.0], surface_speed=0.1
        ),
        "slowed only": ModulatedSEDS(m, f, target=[0.0, 0.0, 0.0], surface_speed=0.1),
    }


ALL_FLOWS = ["seds", "limited", "slowed", "slowed only"]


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


@pytest.mark.parametrize("name", ALL_FLOWS)
def test_derivatives_along_exact_rollouts(name):
    flow = flows()[name]
    x0 = near_points(flow, 3, seed=1)
    dt = 1e-4
    traj = rollout(flow, x0, dt=dt, n_steps=400, method="rk4", scale=2.0).x  # (M, T, 3)
    assert flow.gamma(traj).min() > 1.0
    _check_orders_along(flow, traj, dt)



def _check_orders_along(flow, traj, dt):
    """Each order of ``flow`` (scale 2) along the rollouts ``traj`` (M, T, 3) against a
    4th-order central difference in time of the order below (relative error <= 1e-6), and
    the velocity against the rollout's own derivative."""
    M, T, _ = traj.shape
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
    v = D[0][:, 2:-2]
    fd = (traj[:, :-4] - 8 * traj[:, 1:-3] + 8 * traj[:, 3:-1] - traj[:, 4:]) / (12 * dt)
    assert np.abs(fd - v).max() <= 1e-8 * np.abs(v).max()

@pytest.mark.parametrize("name", ALL_FLOWS)
def test_kernel_matches_numpy_reference(name):
    flow = flows()[name]
    for x in near_points(flow, 10, seed=2):
        kernel = flow.derivatives(x, 4, 3.0)
        ref = flow.reference_derivatives(x[None], 4, 3.0)[:, 0]
        for n in range(4):
            scale = np.abs(ref[n]).max()
            assert np.abs(kernel[n] - ref[n]).max() <= 1e-10 * scale, (n, kernel[n], ref[n])


@pytest.mark.parametrize("name", ALL_FLOWS)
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


def test_speed_limit_near_obstacles_falls_to_the_surface_speed_and_keeps_the_paths():
    """With surface_speed: |v| < v(xi), 1 / v = (1 - near) / v_max + near / v_s with near from
    Gamma in closed form; v parallel to M F; at Gamma >= cutoff the constant limit's flow."""
    m = model()
    f = field()
    free = ModulatedSEDS(m, f, target=[0.0, 0.0, 0.0])
    for v_max in (0.3, np.inf):
        base = m if np.isinf(v_max) else SpeedLimitedSEDS(m, v_max)
        slowed = ModulatedSEDS(base, f, target=[0.0, 0.0, 0.0], surface_speed=0.1)
        x, _ = margin_points(slowed, 40, seed=21, low=0.8, high=1.0)
        x = np.concatenate([x, near_points(slowed, 40, seed=22)])
        t = np.clip((slowed.gamma(x) - 1.0) / (slowed.gamma_cutoff - 1.0), 0.0, 1.0)
        psi = 1.0 - t**5 * (126 - 420 * t + 540 * t**2 - 315 * t**3 + 70 * t**4)
        near = 1.0 - np.prod(1.0 - psi, axis=1)
        np.testing.assert_allclose(
            mod.nearness(x[None], slowed.packed, slowed.gamma_cutoff)[0], near, rtol=1e-12,
            atol=1e-15,
        )  # fmt: skip
        limit = 1.0 / ((1.0 - near) / v_max + near / 0.1)
        v, u = slowed.predict(x, 4.0), free.predict(x, 4.0)
        speed = np.linalg.norm(v, axis=1)
        assert np.all(speed < limit)
        assert (speed > 0.9 * limit).sum() > 10  # the limit is active
        cos = np.einsum("ni,ni->n", v, u) / speed / np.linalg.norm(u, axis=1)
        np.testing.assert_allclose(cos, 1.0, atol=1e-12)


def test_inside_a_grown_margin_the_flow_pushes_out_and_stays_smooth():
    """A tracked TCP may dip into the margin: pushed out, no NaN, C^4 across Gamma = 1 inward."""
    m = model()
    f = ObstacleField(OBSTACLES, margin_m=0.02, tcp_radius_m=0.01)
    flow = ModulatedSEDS(m, f, target=[0.0, 0.0, 0.0])
    c = np.array(OBSTACLES[0]["center"])
    a = f.grown[0].semi_axes[0]
    rng = np.random.default_rng(4)
    inward = outward = 0
    while min(inward, outward) < 10:
        e = rng.normal(size=3)
        e /= np.linalg.norm(e)
        x = c + 0.93 * a * e  # inside the margin (the real sphere ends at 0.05 / 0.08 = 0.625)
        F = m.predict(x)
        v = flow.predict(x)
        D = flow.derivatives(x, 4, 1.0)
        assert np.isfinite(D).all()
        assert v @ e > 0.0  # turned or kept outward, whatever the sign of n . F
        ref = flow.reference_derivatives(x[None], 4, 1.0)[:, 0]
        assert np.abs(D - ref).max() <= 1e-10 * np.abs(ref).max()
        cos = F @ e / np.linalg.norm(F)
        Dp = flow.derivatives(c + (1 + 1e-7) * a * e, 4, 1.0)
        Dm = flow.derivatives(c + (1 - 1e-7) * a * e, 4, 1.0)
        if cos < MARGIN_BLEND[0] - 0.05 and inward < 10:
            # heading into the obstacle: continuity of every order across the grown surface
            assert np.abs(Dp - Dm).max() <= 1e-4 * np.abs(Dp).max()
            inward += 1
        elif cos > MARGIN_BLEND[1] and outward < 10:
            # heading out, or along: tangent on the surface, out at MARGIN_OUT times F's normal
            # speed (or MARGIN_TANGENT |F|) inside, so a point inside the margin leaves it
            assert abs(Dp[0] @ e) <= 1e-5 * np.linalg.norm(F)
            floor = MARGIN_OUT * max(cos, MARGIN_TANGENT) * np.linalg.norm(F)
            assert Dm[0] @ e >= floor * (1 - 1e-6)
            outward += 1
    # inside one margin next to another obstacle: the squared weights stay in [0, 1]
    y = flow.packed[1][0] + 0.97 * f.grown[0].semi_axes * np.array([0.0, -1.0, 0.0])
    assert np.isfinite(flow.derivatives(y, 4, 1.0)).all()


# ------------------------------------------------------------------ inside a grown margin


def margin_points(flow, count, seed, low=0.8, high=0.95):
    """Points inside a grown margin (low < min Gamma < high), the obstacle's index each."""
    rng = np.random.default_rng(seed)
    pts, which = [], []
    while len(pts) < count:
        x = rng.uniform(-0.45, 0.45, 3)
        g = flow.gamma(x)
        if low < g.min() < high:
            pts.append(x)
            which.append(int(g.argmin()))
    return np.array(pts), np.array(which)


def normal_cosines(flow, x, which, scale):
    """cos(n_i, F) at rows x, n_i = grad Gamma_i by central differences."""
    F = scale * flow.model.predict(x)
    h = 1e-7
    n = np.stack(
        [
            (flow.gamma(x + h * e)[np.arange(len(x)), which]
             - flow.gamma(x - h * e)[np.arange(len(x)), which]) / (2 * h)
            for e in np.eye(3)
        ],
        axis=-1,
    )  # fmt: skip
    return np.einsum("ni,ni->n", n, F) / np.linalg.norm(n, axis=1) / np.linalg.norm(F, axis=1)


@pytest.mark.parametrize("name", ALL_FLOWS)
def test_derivatives_along_exact_rollouts_inside_a_margin(name):
    """5-point differences of each order along RK4 paths that stay inside a margin."""
    flow = flows()[name]
    x0, which = margin_points(flow, 60, seed=7, low=0.8, high=0.9)
    cos = normal_cosines(flow, x0, which, 2.0)
    # inward (reversed), in the blend, outward (not reversed): four starts of each
    picks = [np.flatnonzero(cos < -0.6)[:4], np.flatnonzero((cos > -0.5) & (cos < -0.25))[:4],
             np.flatnonzero(cos > 0.2)[:4]]  # fmt: skip
    assert all(len(p) == 4 for p in picks), [len(p) for p in picks]
    x0 = x0[np.concatenate(picks)]
    dt = 2.5e-5  # the p = 4 covers bend sharply inside: a finer step than outside
    traj = rollout(flow, x0, dt=dt, n_steps=80, method="rk4", scale=2.0).x  # (M, T, 3)
    assert flow.gamma(traj).min(axis=-1).max() < 1.0  # every sample inside a margin
    _check_orders_along(flow, traj, dt)


@pytest.mark.parametrize("name", ALL_FLOWS)
def test_kernel_matches_numpy_reference_inside_a_margin(name):
    flow = flows()[name]
    x, _ = margin_points(flow, 40, seed=8, low=0.7, high=1.0)
    ref = flow.reference_derivatives(x, 4, 3.0)
    for j, xj in enumerate(x):
        kernel = flow.derivatives(xj, 4, 3.0)
        for n in range(4):
            scale = np.abs(ref[n, j]).max()
            assert np.abs(kernel[n] - ref[n, j]).max() <= 1e-10 * scale, (n, xj)


CLOSE_PAIR = [
    {"name": "left", "shape": "sphere", "center": [0.2, 0.0, 0.1], "radius": 0.05},
    {"name": "right", "shape": "box", "center": [0.2, 0.2, 0.1], "size": [0.1, 0.06, 0.12],
     "rpy_deg": [0, 0, 20]},
]  # fmt: skip


@pytest.mark.parametrize("name", [*ALL_FLOWS, "close pair"])
def test_inside_a_margin_gamma_increases_whatever_the_sign_of_n_dot_f(name):
    """d Gamma_i / dt = nu > 0 inside margin i, for any F, next to other obstacles too."""
    if name == "close pair":  # each inside the other's cutoff: both weights act
        flow = ModulatedSEDS(model(), ObstacleField(CLOSE_PAIR, margin_m=0.02), target=[0, 0, 0])
    else:
        flow = flows()[name]
    x, which = margin_points(flow, 400, seed=9, low=0.65, high=1.0)
    cos = normal_cosines(flow, x, which, 2.0)
    assert (cos > 0.3).sum() > 50 and (cos < -0.3).sum() > 50 and (abs(cos) < 0.1).sum() > 10
    others = np.where(which[:, None] == np.arange(len(flow.packed[0]))[None], np.inf, flow.gamma(x))
    assert (others.min(axis=1) < flow.gamma_cutoff).sum() > (100 if name == "close pair" else 5)
    v = flow.predict(x, 2.0)
    rows = np.arange(len(x))
    for h in (1e-6, 1e-7):  # central differences of Gamma_i along v
        rate = (flow.gamma(x + h * v)[rows, which] - flow.gamma(x - h * v)[rows, which]) / (2 * h)
        assert rate.min() > 0.0, (h, x[rate.argmin()], cos[rate.argmin()])
    assert np.linalg.norm(v, axis=1).min() > 0.0  # no rest point inside a margin


def test_inside_one_margin_the_normal_velocity_is_the_blend():
    """One sphere: n . (M F) against nu written out from the cosine (finite-difference n)."""
    m = model()
    f = ObstacleField([OBSTACLES[0]], margin_m=0.02, tcp_radius_m=0.01)
    flow = ModulatedSEDS(m, f, target=[0.0, 0.0, 0.0])
    c = np.array(OBSTACLES[0]["center"])
    a = f.grown[0].semi_axes[0]
    rng = np.random.default_rng(10)
    e = rng.normal(size=(200, 3))
    e /= np.linalg.norm(e, axis=1)[:, None]
    gam = rng.uniform(0.7, 0.999, 200)
    x = c + (gam * a)[:, None] * e
    F = m.predict(x)
    v = flow.predict(x)
    s = np.einsum("ni,ni->n", F, e) / a  # n . F, |n| = 1 / a
    cos = s * a / np.linalg.norm(F, axis=1)
    d2 = (x**2).sum(axis=1)
    wa = d2 / (d2 + ((gam - 1) * f.grown[0].semi_axes.max()) ** 2)  # w = 1
    mu = wa / gam
    eu, uu = 1 - gam, 1 - wa
    l_in = mu - 1 + uu**4 / gam / (eu**3 + uu**3)
    t = np.clip((cos - MARGIN_BLEND[0]) / (MARGIN_BLEND[1] - MARGIN_BLEND[0]), 0.0, 1.0)
    beta = t**5 * (126 - 420 * t + 540 * t**2 - 315 * t**3 + 70 * t**4)
    root = np.sqrt(s**2 + MARGIN_TANGENT**2 * np.linalg.norm(F, axis=1) ** 2 / a**2)
    nu = (1 - beta) * (-l_in * s) + beta * MARGIN_OUT * root
    np.testing.assert_allclose(np.einsum("ni,ni->n", v, e) / a, nu, rtol=1e-10)
    assert (cos < MARGIN_BLEND[0]).sum() > 20 and (cos > MARGIN_BLEND[1]).sum() > 20
    # the tangent part is (1 + mu) F's
    tangent = v - np.einsum("ni,ni->n", v, e)[:, None] * e
    expected = (1 + mu)[:, None] * (F - np.einsum("ni,ni->n", F, e)[:, None] * e)
    np.testing.assert_allclose(tangent, expected, rtol=1e-10, atol=1e-14)


def _modulate_before(X, V, packed, attractor, rho=1.0, gamma_cutoff=3.0):
    """The modulation before the margin map, verbatim (the reference of bit-for-bit equality)."""

    def shifted(X, c):
        out = np.broadcast_to(X, (len(X),) + np.broadcast_shapes(X.shape[1:], np.shape(c))).copy()
        out[0] -= c
        return out

    def const(value, like):
        out = np.zeros_like(like)
        out[0] = value
        return out

    def ipow(a, n):
        out = a
        for _ in range(n - 1):
            out = mod.series_mul(out, a)
        return out

    def smooth_step(t):
        t2 = mod.series_mul(t, t)
        t4 = mod.series_mul(t2, t2)
        t5 = mod.series_mul(t4, t)
        poly = const(126.0, t) - 420.0 * t + 540.0 * t2 - 315.0 * mod.series_mul(t2, t) + 70.0 * t4
        return mod.series_mul(t5, poly)

    mul, div, pw = mod.series_mul, mod.series_div, mod.series_pow
    kind, centre, rot, axes, power, size = packed
    n_obs = len(kind)
    R, S, gam = [], [], []
    for i in range(n_obs):
        r = shifted(X, centre[i])
        u = (r @ rot[i]) / axes[i]
        p = int(power[i])
        if kind[i] == 2:
            q = mul(u[..., 0], u[..., 0]) + mul(u[..., 1], u[..., 1])
            s = ipow(q, p) + ipow(u[..., 2], 2 * p)
        else:
            s = sum(ipow(u[..., k], 2 * p) for k in range(3))
        R.append(r)
        S.append(s)
        gam.append(pw(s, 0.5 / p))
    dx = shifted(X, attractor)
    d2 = mul(dx, dx).sum(axis=-1)
    mus = []
    for i in range(n_obs):
        g1 = gam[i] - const(1.0, gam[i])
        g1sq = mul(g1, g1)
        w = const(1.0, g1)
        for j in range(n_obs):
            if j != i:
                gj = gam[j] - const(1.0, gam[j])
                gjsq = mul(gj, gj)
                w = mul(w, div(gjsq, g1sq + gjsq))
        gl = g1 * size[i]
        a = div(d2, d2 + mul(gl, gl))
        t = g1 / (gamma_cutoff - 1.0)
        psi = const(1.0, t) - smooth_step(t)
        psi = np.where(t[0] < 1.0, psi, 0.0)
        psi = np.where(t[0] > 0.0, psi, const(1.0, t))
        mus.append(mul(mul(w, a), mul(psi, pw(S[i], -rho * 0.5 / power[i]))))
    for i in reversed(range(n_obs)):
        p = int(power[i])
        u = (R[i] @ rot[i]) / axes[i]
        vt = (V @ rot[i]) / axes[i]
        if kind[i] == 2:
            q = mul(u[..., 0], u[..., 0]) + mul(u[..., 1], u[..., 1])
            num = mul(u[..., 0], vt[..., 0]) + mul(u[..., 1], vt[..., 1])
            if p > 1:
                num = mul(ipow(q, p - 1), num)
            num = num + mul(ipow(u[..., 2], 2 * p - 1), vt[..., 2])
        else:
            num = sum(mul(ipow(u[..., k], 2 * p - 1), vt[..., k]) for k in range(3))
        ndot = div(num, S[i])
        mu = mus[i][..., None]
        V = V + mul(mu, V) - 2.0 * mul(mul(mu, ndot[..., None]), R[i])
    return V


@pytest.mark.parametrize("name", ["seds", "limited"])
def test_unchanged_bit_for_bit_outside_the_margins(name):
    """At Gamma >= 1 every order is the previous modulation's, bit for bit (batched path);
    the kernel agrees with it to 1e-10, in a batch that mixes points inside margins too."""
    flow = flows()[name]
    rng = np.random.default_rng(12)
    outside = []
    while len(outside) < 200:
        x = rng.uniform(-0.45, 0.45, 3)
        if 1.0 <= flow.gamma(x).min() < flow.gamma_cutoff + 0.2:
            outside.append(x)
    outside = np.array(outside)

    def before(X):
        F = mod.seds_series(flow.model, X, 2.0)
        V = _modulate_before(X, F, flow.packed, flow.model.attractor_)
        return mod.speed_limit_series(V, flow.max_speed)

    expected = mod.taylor_derivatives(before, outside, 4)
    inside, _ = margin_points(flow, 50, seed=13)
    mixed = flow.reference_derivatives(np.vstack([outside, inside]), 4, 2.0)
    assert np.array_equal(flow.reference_derivatives(outside, 4, 2.0), expected)
    assert np.array_equal(mixed[:, : len(outside)], expected)
    assert not np.allclose(mixed[:, len(outside) :], mod.taylor_derivatives(before, inside, 4))
    for j in range(0, len(outside), 10):
        kernel = flow.derivatives(outside[j], 4, 2.0)
        scale = np.abs(expected[:, j]).max(axis=1, keepdims=True)
        assert np.all(np.abs(kernel - expected[:, j]) <= 1e-10 * scale)
