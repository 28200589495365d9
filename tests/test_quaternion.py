"""The quaternion toolkit against closed forms, scipy's Rotation (scalar last) and Drake."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from seds_drake.core import quaternion as Q

RNG = np.random.default_rng(7)


def _scipy(q: np.ndarray) -> Rotation:
    return Rotation.from_quat(np.asarray(q)[..., [1, 2, 3, 0]])


def _wxyz(r: Rotation) -> np.ndarray:
    return r.as_quat()[..., [3, 0, 1, 2]]


def _same_rotation(a, b, atol=1e-10):
    return np.allclose(np.abs(np.sum(np.asarray(a) * np.asarray(b), axis=-1)), 1.0, atol=atol)


@pytest.fixture
def qs() -> np.ndarray:
    return Q.random_unit_quaternions(50, RNG)


def test_product_matches_scipy_composition(qs):
    p = Q.random_unit_quaternions(50, RNG)
    expected = _wxyz(_scipy(qs) * _scipy(p))
    assert _same_rotation(Q.multiply(qs, p), expected)


def test_product_unit_rules():
    i, j, k = np.eye(4)[1], np.eye(4)[2], np.eye(4)[3]
    minus_one = np.array([-1.0, 0, 0, 0])
    for a in (i, j, k):
        np.testing.assert_allclose(Q.multiply(a, a), minus_one)
    np.testing.assert_allclose(Q.multiply(Q.multiply(i, j), k), minus_one)
    np.testing.assert_allclose(Q.multiply(i, j), k)


def test_conjugate_and_inverse(qs):
    ident = np.array([1.0, 0, 0, 0])
    np.testing.assert_allclose(
        Q.multiply(qs, Q.conjugate(qs)), np.broadcast_to(ident, qs.shape), atol=1e-12
    )
    z = 3.0 * qs
    np.testing.assert_allclose(
        Q.multiply(z, Q.inverse(z)), np.broadcast_to(ident, qs.shape), atol=1e-12
    )
    with pytest.raises(ValueError, match="zero"):
        Q.inverse(np.zeros(4))


def test_body_and_world_differences(qs):
    p = Q.random_unit_quaternions(50, RNG)
    db = Q.body_difference(qs, p)
    dw = Q.world_difference(qs, p)
    np.testing.assert_allclose(Q.multiply(qs, db), p, atol=1e-12)  # q1 o db = q2
    np.testing.assert_allclose(Q.multiply(dw, qs), p, atol=1e-12)  # dw o q1 = q2
    # scipy: body difference = r1^-1 * r2
    assert _same_rotation(db, _wxyz(_scipy(qs).inv() * _scipy(p)))


def test_rotation_vector_matches_scipy(qs):
    np.testing.assert_allclose(Q.to_rotation_vector(qs), _scipy(qs).as_rotvec(), atol=1e-10)
    np.testing.assert_allclose(Q.to_rotation_vector(-qs), _scipy(qs).as_rotvec(), atol=1e-10)
    r = RNG.normal(size=(50, 3))
    r *= (RNG.uniform(0, np.pi, 50) / np.linalg.norm(r, axis=1))[:, None]
    assert _same_rotation(Q.from_rotation_vector(r), _wxyz(Rotation.from_rotvec(r)))
    np.testing.assert_allclose(Q.to_rotation_vector(Q.from_rotation_vector(r)), r, atol=1e-10)
    tiny = np.array([1e-10, -2e-10, 3e-11])
    np.testing.assert_allclose(
        Q.to_rotation_vector(Q.from_rotation_vector(tiny)), tiny, rtol=1e-6, atol=1e-20
    )


def test_matrix_rotate_and_drake(qs):
    from pydrake.common.eigen_geometry import Quaternion
    from pydrake.math import RotationMatrix

    np.testing.assert_allclose(Q.to_matrix(qs), _scipy(qs).as_matrix(), atol=1e-12)
    v = RNG.normal(size=(50, 3))
    np.testing.assert_allclose(Q.rotate(qs, v), _scipy(qs).apply(v), atol=1e-12)
    for q in qs[:5]:
        dq = Q.to_drake_quaternion(q)
        assert isinstance(dq, Quaternion)
        np.testing.assert_allclose(Q.from_drake_quaternion(dq), q, atol=1e-12)
        rm = Q.to_rotation_matrix(q)
        assert isinstance(rm, RotationMatrix)
        np.testing.assert_allclose(rm.matrix(), _scipy(q).as_matrix(), atol=1e-12)
        back = Q.from_rotation_matrix(rm)
        assert back[0] >= 0 and _same_rotation(back, q)
        assert _same_rotation(Q.from_rotation_matrix(rm.matrix()), q)
    with pytest.raises(ValueError, match="orthonormal"):
        Q.from_rotation_matrix(2 * np.eye(3))


def test_log_exp_are_inverse_and_have_closed_form(qs):
    p = Q.random_unit_quaternions(50, RNG)
    q = Q.align_hemisphere(qs, p)
    v = Q.log_map(p, q)
    np.testing.assert_allclose(np.sum(v * p, axis=1), 0.0, atol=1e-12)  # tangent at p
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), Q.geodesic_distance(p, q), atol=1e-12)
    np.testing.assert_allclose(Q.exp_map(p, v), q, atol=1e-10)
    # body-basis coordinates of log_p(q) are half the rotation vector of p* o q
    np.testing.assert_allclose(
        Q.tangent_to_body(p, v), 0.5 * _scipy(p).inv().__mul__(_scipy(q)).as_rotvec(), atol=1e-10
    )
    np.testing.assert_allclose(Q.body_to_tangent(p, Q.tangent_to_body(p, v)), v, atol=1e-12)
    # q -> p: log is zero and smooth
    np.testing.assert_allclose(Q.log_map(p, p), 0.0, atol=1e-7)
    np.testing.assert_allclose(Q.exp_map(p, np.zeros_like(p)), p)


@pytest.mark.parametrize("theta", [1e-9, 1e-7, 1e-5, 1e-3, 0.5, 3.0])
def test_log_map_is_accurate_at_small_angles(theta):
    """log_p(q) = theta p o (0, u) to round-off for q = p o (cos theta, sin theta u)."""
    rng = np.random.default_rng(3)
    p = Q.random_unit_quaternions(20, rng)
    u = rng.standard_normal((20, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    step = np.concatenate([np.full((20, 1), np.cos(theta)), np.sin(theta) * u], axis=1)
    q = Q.multiply(p, step)
    v = Q.log_map(p, q)
    # q is known to round-off (1e-16) per entry, so theta to about 1e-16 / theta relative;
    # arccos(p . q) is off by 3e-2 at 1e-7 rad and by 20 at 1e-9 rad.
    rtol = 1e-15 / theta + 1e-14
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), theta, rtol=rtol)
    # pointing along the geodesic: the tangent vector p o (0, u) scaled by theta
    np.testing.assert_allclose(v, theta * Q.body_to_tangent(p, u), rtol=0, atol=rtol * theta)


def test_exp_map_follows_the_great_circle():
    p = np.array([1.0, 0, 0, 0])
    v = np.array([0.0, 0.3, 0, 0])
    np.testing.assert_allclose(Q.exp_map(p, v), [np.cos(0.3), np.sin(0.3), 0, 0])


def _transport_by_ode(p, h, v, n=2000):
    """Integrate dV/dt = -(V . gamma') gamma along the geodesic gamma from p to h (RK4)."""
    u = Q.log_map(p, h)

    def gamma(t):
        return Q.exp_map(p, t * u)

    def gdot(t, eps=1e-6):
        return (gamma(t + eps) - gamma(t - eps)) / (2 * eps)

    def f(t, V):
        return -np.dot(V, gdot(t)) * gamma(t)

    V = v.copy()
    dt = 1.0 / n
    for i in range(n):
        t = i * dt
        k1 = f(t, V)
        k2 = f(t + dt / 2, V + dt / 2 * k1)
        k3 = f(t + dt / 2, V + dt / 2 * k2)
        k4 = f(t + dt, V + dt * k3)
        V = V + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return V


def test_parallel_transport_matches_ode_and_is_isometric():
    p, h = Q.random_unit_quaternions(2, RNG)
    h = Q.align_hemisphere(h, p)
    v = RNG.normal(size=4)
    v -= np.dot(v, p) * p
    out = Q.parallel_transport(p, h, v)
    np.testing.assert_allclose(out, _transport_by_ode(p, h, v), atol=1e-6)
    assert abs(np.dot(out, h)) < 1e-12
    np.testing.assert_allclose(np.linalg.norm(out), np.linalg.norm(v))
    # the geodesic direction maps to minus the log back
    np.testing.assert_allclose(
        Q.parallel_transport(p, h, Q.log_map(p, h)), -Q.log_map(h, p), atol=1e-10
    )
    np.testing.assert_allclose(Q.parallel_transport(h, p, out), v, atol=1e-10)
    with pytest.raises(ValueError, match="antipodal"):
        Q.parallel_transport(p, -p, v)


def test_geodesic_distance_and_rotation_angle(qs):
    p = Q.random_unit_quaternions(50, RNG)
    angle = (_scipy(qs).inv() * _scipy(p)).magnitude()
    np.testing.assert_allclose(Q.rotation_angle(qs, p), angle, atol=1e-7)
    np.testing.assert_allclose(Q.rotation_angle(qs, -p), angle, atol=1e-7)
    np.testing.assert_allclose(Q.geodesic_distance(qs, -qs), np.pi)
    np.testing.assert_allclose(Q.geodesic_distance(qs, -qs, double_cover=True), 0.0, atol=1e-7)


def test_frechet_mean_brute_force_and_double_cover():
    center = Q.random_unit_quaternions(1, RNG)[0]
    v = RNG.normal(scale=0.3, size=(40, 3))
    samples = Q.exp_map(center, Q.body_to_tangent(center, v))
    signs = np.where(RNG.random(40) < 0.5, -1.0, 1.0)[:, None]
    mu = Q.frechet_mean(samples * signs)
    # first-order condition: the logs of the samples average to zero
    np.testing.assert_allclose(
        Q.log_map(mu, Q.align_hemisphere(samples, mu)).mean(axis=0), 0.0, atol=1e-9
    )

    def cost(m):
        return np.sum(Q.geodesic_distance(m, samples, double_cover=True) ** 2)

    best = cost(mu)
    for _ in range(200):
        other = Q.exp_map(mu, Q.body_to_tangent(mu, RNG.normal(scale=0.05, size=3)))
        assert cost(other) >= best - 1e-12
    # symmetric set about a point: the mean is that point
    sym = Q.exp_map(center, Q.body_to_tangent(center, np.concatenate([v, -v])))
    assert _same_rotation(Q.frechet_mean(sym), center, atol=1e-10)
    # weights select
    w = np.zeros(40)
    w[3] = 1.0
    assert _same_rotation(Q.frechet_mean(samples, w), samples[3])
    with pytest.raises(ValueError, match="weights"):
        Q.frechet_mean(samples, -w)


def test_make_continuous_and_align():
    q = Q.exp_map(np.array([1.0, 0, 0, 0]), np.outer(np.linspace(0, 1.2, 30), [0, 0, 1, 0]))
    flipped = q.copy()
    flipped[10:] *= -1
    flipped[20:] *= -1
    flipped[25] *= -1
    np.testing.assert_allclose(Q.make_continuous(flipped), q)
    np.testing.assert_allclose(Q.make_continuous(-q), -q)
    ref = np.array([1.0, 0, 0, 0])
    assert np.all(Q.align_hemisphere(-q, ref)[:, 0] >= 0)


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.zeros(4), "zero"),
        (np.array([1.0, 0, 0, np.nan]), "NaN"),
        (np.array([2.0, 0, 0, 0]), "unit"),
        (np.ones(3), "shape"),
    ],
)
def test_validate_unit_rejects(bad, match):
    with pytest.raises(ValueError, match=match):
        Q.validate_unit(bad)


def test_normalize_and_random():
    np.testing.assert_allclose(Q.normalize([2.0, 0, 0, 0]), [1.0, 0, 0, 0])
    r = Q.random_unit_quaternions(2000, 0)
    np.testing.assert_allclose(np.linalg.norm(r, axis=1), 1.0)
    assert np.all(np.abs(r.mean(axis=0)) < 0.05)


def test_geodesic_dtw_brute_force():
    a = Q.random_unit_quaternions(7, RNG)
    b = Q.random_unit_quaternions(5, RNG)
    cost, length = Q.geodesic_dtw(a, b)
    c = Q.rotation_angle(a[:, None, :], b[None, :, :])
    # plain recursive DTW as the second implementation
    import functools

    @functools.lru_cache(maxsize=None)
    def dtw(i, j):
        if i == 0 and j == 0:
            return c[0, 0]
        options = []
        if i > 0 and j > 0:
            options.append(dtw(i - 1, j - 1))
        if i > 0:
            options.append(dtw(i - 1, j))
        if j > 0:
            options.append(dtw(i, j - 1))
        return c[i, j] + min(options)

    assert cost == pytest.approx(dtw(6, 4))
    c = c**2
    dtw.cache_clear()
    assert Q.geodesic_dtw(a, b, squared=True)[0] == pytest.approx(np.sqrt(dtw(6, 4)))
    assert 7 <= length <= 11
    assert Q.geodesic_dtw(a, -a)[0] == pytest.approx(0.0, abs=1e-6)
