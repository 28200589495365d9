"""Obstacles: validation, the grown covers' geometry, and the modulation's guarantees.

The covers are checked against exact distances to the real shapes (a point
with Gamma >= 1 is at least ``grow_m`` from the obstacle); the guarantees by
RK4 rollouts of the modulated flow from starts close around the obstacles,
where the unmodulated flow would enter them.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from test_modulation import OBSTACLES, model

from seds_drake.ds.modulation import ModulatedSEDS
from seds_drake.ds.obstacles import ObstacleField, parse_obstacles, rotation_from_rpy_deg
from seds_drake.ds.rollout import rollout
from seds_drake.ds.seds import SEDS


def exact_distance(obstacle, x):
    """Euclidean distance from points x (N, 3) to the real (not grown) obstacle."""
    y = (x - obstacle.center) @ obstacle.rotation
    if obstacle.shape == "sphere":
        return np.maximum(np.linalg.norm(y, axis=1) - obstacle.radius, 0.0)
    if obstacle.shape == "box":
        return np.linalg.norm(np.maximum(np.abs(y) - 0.5 * obstacle.size, 0.0), axis=1)
    radial = np.maximum(np.linalg.norm(y[:, :2], axis=1) - obstacle.radius, 0.0)
    axial = np.maximum(np.abs(y[:, 2]) - 0.5 * obstacle.length, 0.0)
    return np.hypot(radial, axial)


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "entry, message",
    [
        ({"name": "a", "shape": "sphere", "center": [0, 0, 0], "radius": 0.1, "colour": 1},
         r"obstacle 'a' .*unknown key 'colour'"),
        ({"name": "a", "shape": "cone", "center": [0, 0, 0]}, r"'a'.*shape must be one of"),
        ({"name": "a", "shape": "sphere", "center": [0, 0, 0], "radius": 0.0},
         r"'a'.*radius must be > 0"),
        ({"name": "a", "shape": "sphere", "center": [0, 0, 0], "radius": -1},
         r"'a'.*radius must be > 0"),
        ({"name": "a", "shape": "box", "center": [0, 0, 0], "size": [0.1, 0.0, 0.1]},
         r"'a'.*size \(y\) must be > 0"),
        ({"name": "a", "shape": "box", "center": [0, 0, 0], "size": [0.1, 0.1]},
         r"'a'.*size must be 3 numbers"),
        ({"name": "a", "shape": "box", "center": [0, float("nan"), 0], "size": [1, 1, 1]},
         r"'a'.*center must be finite"),
        ({"name": "a", "shape": "cylinder", "center": [0, 0, 0], "radius": 0.1,
          "length": float("nan")}, r"'a'.*length must be finite"),
        ({"name": "a", "shape": "cylinder", "center": [0, 0, 0], "radius": 0.1},
         r"'a'.*a cylinder needs 'length'"),
        ({"name": "a", "shape": "sphere", "center": [0, 0, 0], "radius": 0.1, "size": [1, 1, 1]},
         r"'a'.*'size' does not apply to a sphere"),
        ({"name": "a", "shape": "box", "size": [1, 1, 1]}, r"'a'.*center .* is missing"),
        ({"name": "a", "shape": "box", "center": [0, 0, 0], "size": [1, 1, 1],
          "rpy_deg": [0, "x", 0]}, r"'a'.*rpy_deg must be 3 numbers"),
        ({"shape": "box", "center": [0, 0, 0], "size": [1, 1, 1]},
         r"obstacles\[0\]: name must be a non-empty string"),
    ],
)  # fmt: skip
def test_bad_obstacles_get_one_clear_line(entry, message):
    with pytest.raises(ValueError, match=message) as info:
        parse_obstacles([entry])
    assert "\n" not in str(info.value)


def test_field_validation():
    with pytest.raises(ValueError, match="used twice"):
        parse_obstacles([OBSTACLES[0], OBSTACLES[0]])
    with pytest.raises(ValueError, match="obstacle_margin_m must be a finite number >= 0"):
        ObstacleField(OBSTACLES, margin_m=float("nan"))
    with pytest.raises(ValueError, match="obstacle_margin_m"):
        ObstacleField(OBSTACLES, margin_m=-0.01)
    with pytest.raises(ValueError, match="must be a list"):
        parse_obstacles({"name": "a"})
    reason = ObstacleField(OBSTACLES, 0.02).inside(np.array([0.25, 0.1, 0.06]), "start")
    assert "start" in reason and "'ball'" in reason


def test_rotation_is_drakes_roll_pitch_yaw():
    from pydrake.math import RollPitchYaw, RotationMatrix

    rpy = np.array([10.0, -35.0, 120.0])
    expected = RotationMatrix(RollPitchYaw(np.deg2rad(rpy))).matrix()
    np.testing.assert_allclose(rotation_from_rpy_deg(rpy), expected, atol=1e-15)


# ----------------------------------------------------------------------------- geometry


@pytest.mark.parametrize("grow", [0.0, 0.03])
def test_gamma_cover_keeps_the_grown_clearance(grow):
    """Gamma >= 1 implies distance >= grow_m; the cover is tight to its overshoot."""
    field = ObstacleField(OBSTACLES, margin_m=grow)
    rng = np.random.default_rng(0)
    for i, g in enumerate(field.grown):
        o = g.obstacle
        local = rng.uniform(-1.3, 1.3, (20000, 3)) * g.semi_axes
        x = local @ o.rotation.T + o.center
        gamma = field.gamma(x)[:, i]
        dist = exact_distance(o, x)
        outside = gamma >= 1.0
        assert outside.any() and (~outside).any()
        assert dist[outside].min() >= grow - 1e-12, (o.name, dist[outside].min())
        # the surface lies within the grown shape (grown along its axes by m, sharp edges)
        # enlarged by the overshoot along every axis
        boundary = np.abs(gamma - 1.0) < 2e-3
        y = np.abs((x[boundary] - o.center) @ o.rotation)
        slack = 2.5e-3 * g.size_m
        assert np.all(y <= o.half_extents() + grow + g.overshoot_m + slack)
        if o.shape == "sphere":
            assert np.abs(dist[boundary] - grow).max() <= slack
        # ...and the cover passes through the grown box's corners exactly
        if o.shape == "box":
            corner = (0.5 * o.size + grow) @ o.rotation.T + o.center
            assert field.gamma(corner[None])[0, i] == pytest.approx(1.0, abs=1e-9)


def test_gamma_is_homogeneous_about_the_centre():
    """grad Gamma . (x - c) = Gamma (what the closed form of M rests on)."""
    field = ObstacleField(OBSTACLES, margin_m=0.02)
    rng = np.random.default_rng(1)
    for i, g in enumerate(field.grown):
        for _ in range(5):
            x = g.obstacle.center + rng.normal(0.0, 0.3, 3)
            h = 1e-6
            grad = np.array(
                [
                    (field.gamma(x + h * e)[i] - field.gamma(x - h * e)[i]) / (2 * h)
                    for e in np.eye(3)
                ]
            )
            assert grad @ (x - g.obstacle.center) == pytest.approx(field.gamma(x)[i], rel=1e-7)


def test_overlap_detection():
    f = ObstacleField(OBSTACLES, margin_m=0.02)
    assert f.overlapping_pairs() == []
    ball = {"name": "a", "shape": "sphere", "center": [0.2, 0, 0], "radius": 0.06}
    near = {"name": "b", "shape": "sphere", "center": [0.2, 0.17, 0.0], "radius": 0.06}
    assert ObstacleField([ball, near], margin_m=0.02).overlapping_pairs() == []  # 1 cm gap
    assert ObstacleField([ball, near], margin_m=0.03).overlapping_pairs() == [("a", "b")]
    board = {"name": "board", "shape": "box", "center": [0, 0, 0], "size": [0.4, 0.3, 0.02]}
    side = {"name": "side", "shape": "box", "center": [0.21, 0, 0.2], "size": [0.02, 0.3, 0.4]}
    assert ObstacleField([board, side], 0.0).overlapping_pairs() == [("board", "side")]


# ------------------------------------------------------------------------------ guarantees


def close_starts(flow, count, seed, low=1.01, high=1.5):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        x = rng.uniform(-0.4, 0.4, 3)
        if low < flow.gamma(x).min() < high:
            out.append(x)
    return np.array(out)


def run(flow, starts, t_max=30.0):
    r = rollout(flow, starts, dt=0.01, t_max=t_max, method="rk4", scale=2.0, tol=5e-3)
    return r, flow.gamma(r.x).min(axis=(-2, -1))


def test_paths_never_enter_a_grown_obstacle_and_converge():
    m = model()
    field = ObstacleField(OBSTACLES, margin_m=0.02)
    flow = ModulatedSEDS(m, field, target=[0.0, 0.0, 0.0])
    starts = close_starts(flow, 100, seed=0)
    # the test has teeth: the unmodulated flow enters from many of these starts
    plain = rollout(m, starts, dt=0.01, t_max=30.0, method="rk4", scale=2.0, tol=5e-3)
    assert (field.gamma(plain.x).min(axis=(-2, -1)) < 1.0).sum() >= 20
    r, gamma_min = run(flow, starts)
    assert gamma_min.min() > 1.0
    assert r.converged.all()


def radial_seds():
    """The linear SEDS f(x) = -x (one Gaussian), whose paths are rays into the attractor."""
    cov = np.block([[0.04 * np.eye(3), -0.04 * np.eye(3)], [-0.04 * np.eye(3), 0.05 * np.eye(3)]])
    return SEDS.from_gmm([1.0], np.zeros((1, 6)), cov[None])


def test_start_exactly_behind_a_sphere_stalls_on_its_saddle():
    """The measure-zero exception, where it is known exactly: the ray behind a sphere."""
    m = radial_seds()
    np.testing.assert_allclose(m.A_[0], -np.eye(3), atol=1e-12)
    field = ObstacleField([{"name": "s", "shape": "sphere", "center": [0.2, 0, 0], "radius": 0.05}])
    flow = ModulatedSEDS(m, field, target=[0.0, 0.0, 0.0])
    behind = np.array([[0.5, 0.0, 0.0], [0.5, 1e-3, 0.0], [0.5, 0.0, -1e-3]])
    r, gamma_min = run(flow, behind, t_max=40.0)
    assert gamma_min.min() > 1.0
    # on the ray: it slides into the back point (Gamma -> 1) and stays there
    assert not r.converged[0]
    np.testing.assert_allclose(r.final[0], [0.25, 0.0, 0.0], atol=1e-3)
    # 1 mm off the ray: around the sphere and into the attractor
    assert r.converged[1:].all()


def test_target_close_to_an_obstacle():
    """The attractor 2 cm from a grown sphere: kept, reached, never crossing it."""
    m = model()
    field = ObstacleField(
        [{"name": "near", "shape": "sphere", "center": [0.09, 0.0, 0.0], "radius": 0.05}],
        margin_m=0.02,
    )
    flow = ModulatedSEDS(m, field, target=[0.0, 0.0, 0.0])
    r, gamma_min = run(flow, close_starts(flow, 60, seed=2))
    assert gamma_min.min() > 1.0
    assert r.converged.all()


def test_overlapping_obstacles_are_refused_and_why():
    m = model()
    pair = [
        {"name": "a", "shape": "sphere", "center": [0.2, 0.0, 0.0], "radius": 0.06},
        {"name": "b", "shape": "sphere", "center": [0.2, 0.09, 0.0], "radius": 0.06},
    ]
    field = ObstacleField(pair, margin_m=0.02)
    with pytest.raises(ValueError, match="grown obstacles 'a' and 'b' overlap"):
        ModulatedSEDS(m, field, target=[0.0, 0.0, 0.0])
    # allowed anyway: where the two boundaries meet neither weight is 1, so the normal
    # velocity is not cancelled there and some paths cross into the union
    flow = ModulatedSEDS(m, field, target=[0.0, 0.0, 0.0], allow_overlap=True)
    r, gamma_min = run(flow, close_starts(flow, 100, seed=0), t_max=10.0)
    assert (gamma_min < 1.0).any()
    assert math.isfinite(gamma_min.min())


def test_field_from_scenario():
    from seds_drake.ds.obstacles import field_from_scenario

    f = field_from_scenario({"obstacles": OBSTACLES, "obstacle_margin_m": 0.02, "scale": 5}, 0.01)
    assert [o.name for o in f.obstacles] == ["ball", "board", "post"]
    assert f.grow_m == pytest.approx(0.03)
    assert len(field_from_scenario({})) == 0
    with pytest.raises(ValueError, match="obstacle_margin_m must be a number"):
        field_from_scenario({"obstacle_margin_m": "5 cm"})
    with pytest.raises(ValueError, match="obstacle_margin_m must be a finite number >= 0"):
        field_from_scenario({"obstacle_margin_m": float("nan")})
    with pytest.raises(ValueError, match=r"obstacle 'x' .*unknown key 'centre'"):
        field_from_scenario({"obstacles": [{"name": "x", "shape": "sphere", "centre": [0, 0, 0]}]})


def test_trained_model_around_a_sphere_on_the_demonstrated_path(seds_model):
    """The built-in set's SEDS at scale 5 and 1.32 m/s: a sphere halfway along the farthest
    demonstration blocks every unmodulated path from starts around that demonstration's start;
    the modulated ones pass it and converge."""
    from seds_drake.data import preprocess, synthetic_reaching
    from seds_drake.ds.speed_limit import SpeedLimitedSEDS

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the speed thresholds' dropped-samples note
        data = preprocess(synthetic_reaching())
    index = np.asarray(data.demo_index)
    firsts = np.array([data.x[index == i][0] for i in np.unique(index)])
    far = firsts[np.argmax(np.linalg.norm(firsts, axis=1))]
    ball = {"name": "ball", "shape": "sphere", "center": (0.5 * far).tolist(), "radius": 0.05}
    field = ObstacleField([ball], margin_m=0.02, tcp_radius_m=0.045)
    base = SpeedLimitedSEDS(seds_model, 1.32)
    flow = ModulatedSEDS(base, field, target=np.zeros(3))
    rng = np.random.default_rng(0)
    starts = far + rng.normal(0.0, 0.03, (60, 3))
    plain = rollout(base, starts, dt=0.002, t_max=10.0, method="rk4", scale=5.0, tol=5e-3)
    assert (field.gamma(plain.x).min(axis=(-2, -1)) < 1.0).mean() > 0.9
    r = rollout(flow, starts, dt=0.002, t_max=10.0, method="rk4", scale=5.0, tol=5e-3)
    assert flow.gamma(r.x).min() > 1.0
    assert r.converged.all()
