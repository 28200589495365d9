"""The link-clearance task (docs/design/link-clearance.md): its maths against independent
computations, its option, and what it does in the closed loop.

- the point-obstacle signed distance against SceneGraph's, its gradient against central
  differences;
- the covering spheres hold every link shape (sampled points);
- the clearance velocity is minus the gradient of its potential (central differences of U
  on Drake's point positions), and the kernel's equals the Drake path's (test_kernels.py);
- without obstacles the option changes nothing, bit for bit; a bad value is one line;
- sphere_between_7dof: off, the forearm touches the ball; on, every link keeps clear and
  the TCP still converges.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import seds_drake.diagrams.scenarios as scenarios_module
from link_clearance_cases import OBSTACLES, configurations, setup
from pydrake.geometry import Role
from seds_drake.diagrams.link_clearance import link_cover_spheres, shape_spheres
from seds_drake.diagrams.obstacles import ClearanceMeter
from seds_drake.diagrams.scenarios import get_scenario, run_scenario

from seds_drake.control import link_clearance as lc
from seds_drake.ds.obstacles import parse_obstacles

OBSTACLE_SCENARIOS = Path(scenarios_module.__file__).with_name("obstacle_scenarios.yaml")


def test_signed_distance_is_scene_graphs_and_its_gradient_the_differences():
    obstacles = parse_obstacles(OBSTACLES)
    rows = lc.obstacle_table(obstacles)
    rng = np.random.default_rng(0)
    h = 1e-6
    for obstacle, row in zip(obstacles, rows, strict=True):
        # SceneGraph's signed distance to the one obstacle (world frame) of a scene of its own
        meter = ClearanceMeter([OBSTACLES[[o.name for o in obstacles].index(obstacle.name)]],
                               n_dof=5)
        centre = np.asarray(obstacle.center)
        for p in centre + rng.normal(0.0, 0.1, (100, 3)):
            d, g = lc.signed_distance(row, p)
            drake, name = meter.point_clearance(p)
            assert name == obstacle.name
            assert d == pytest.approx(drake, abs=1e-9), (obstacle.name, p)
            if d > 1e-4:  # outside: the unit vector from the closest point
                fd = np.array([(lc.signed_distance(row, p + h * e)[0]
                                - lc.signed_distance(row, p - h * e)[0]) / (2 * h)
                               for e in np.eye(3)])
                np.testing.assert_allclose(g, fd, atol=1e-6)
                assert np.linalg.norm(g) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("n_dof", [5, 7])
def test_the_covering_spheres_hold_every_link_shape(n_dof):
    arm, *_ = setup(n_dof)
    plant, inspector = arm.plant, arm.scene_graph.model_inspector()
    spheres, links = link_cover_spheres(arm)
    assert {"upper_arm", "forearm_distal", "hand"} <= set(links)
    rng = np.random.default_rng(1)
    for index in plant.GetBodyIndices(arm.model_instance):
        frame = plant.GetBodyFrameIdIfExists(index)
        if frame is None:
            continue
        for g in inspector.GetGeometries(frame, Role.kIllustration):
            shape = inspector.GetShape(g)
            cover = shape_spheres(shape)
            name = type(shape).__name__
            # points of the shape, in its frame: uniform in its bounding box, kept if inside
            if name == "Sphere":
                r = shape.radius()
                pts = rng.uniform(-r, r, (4000, 3))
                pts = pts[np.linalg.norm(pts, axis=1) <= r]
            elif name == "Cylinder":
                r, half = shape.radius(), shape.length() / 2
                pts = rng.uniform([-r, -r, -half], [r, r, half], (4000, 3))
                pts = pts[np.hypot(pts[:, 0], pts[:, 1]) <= r]
            else:
                half = np.array([shape.width(), shape.depth(), shape.height()]) / 2
                pts = rng.uniform(-half, half, (4000, 3))
                corners = np.array(np.meshgrid(*[[-1, 1]] * 3)).reshape(3, -1).T * half
                pts = np.vstack([pts, corners])
            inside = np.zeros(len(pts), dtype=bool)
            for centre, radius in cover:
                inside |= np.linalg.norm(pts - centre, axis=1) <= radius + 1e-12
            assert inside.all(), (plant.get_body(index).name(), name)


def test_the_clearance_velocity_descends_its_potential():
    for n_dof in (5, 7):
        arm, task, system, *_ = setup(n_dof)
        h = 1e-6
        for q in configurations(arm, 4, seed=20 + n_dof):
            v = system.reference_velocity(q)

            def U(q, task=task, system=system):
                return lc.clearance_potential(task, system.reference_positions(q))

            fd = np.array([-(U(q + h * e) - U(q - h * e)) / (2 * h) for e in np.eye(n_dof)])
            assert np.abs(v).max() > 1e-3
            np.testing.assert_allclose(v, fd, atol=1e-7 * np.abs(v).max())


def test_a_sphere_beyond_the_influence_distance_adds_nothing_and_bad_settings_are_one_line():
    d0 = 0.1
    ball = parse_obstacles([{"name": "b", "shape": "sphere", "center": [0, 0, 0], "radius": 0.1}])
    spheres = np.array([[0, 0.0, 0.0, 0.0, 0.02]])
    task = lc.LinkClearance(spheres, lc.obstacle_table(ball), 2.0, d0)
    J = np.eye(3)[None]
    for x, expected in ((0.1 + 0.02 + d0, 0.0), (0.1 + 0.02 + 0.05, 2.0 * 0.5**3),
                        (0.1, 2.0)):  # d = d0, d0/2, -0.02 (penetrating: strength 1)
        v = lc.clearance_velocity(task, np.array([[x, 0.0, 0.0]]), J)
        np.testing.assert_allclose(v, [expected, 0.0, 0.0], atol=1e-15)
    # U is C^1 at d = 0: both branches give k d0 / 4 there
    at = lc.clearance_potential(task, np.array([[0.12, 0.0, 0.0]]))
    assert at == pytest.approx(2.0 * d0 / 4, abs=1e-15)
    with pytest.raises(ValueError, match="link_clearance gain"):
        lc.LinkClearance(np.zeros((1, 5)), np.zeros((0, 16)), -1.0, d0)
    with pytest.raises(ValueError, match="spheres must be finite rows of 5"):
        lc.LinkClearance(np.zeros((1, 4)), np.zeros((0, 16)))


def test_without_obstacles_the_option_changes_nothing_bit_for_bit(seds_model):
    torques = []
    for on in (False, True):
        scenario = get_scenario("fast_all")
        scenario.duration = 0.3
        scenario.config = scenario.config.replace(link_clearance=on)
        torques.append(run_scenario(scenario, seds_model).run["motor_torque"])
    np.testing.assert_array_equal(torques[0], torques[1])
    # the run logs' keys name it when on, and stay the earlier ones when off
    assert "link_clearance" not in get_scenario("fast_all").config.json_value()
    ball = [{"name": "b", "shape": "sphere", "center": [0.6, 0.2, 0.3], "radius": 0.05}]
    config = get_scenario("fast_all").config.replace(obstacles=ball)
    assert "link_clearance" not in config.json_value()
    assert config.replace(link_clearance=True).json_value()["link_clearance"] is True


def test_a_bad_value_is_one_line_naming_the_option():
    with pytest.raises(ValueError, match="link_clearance must be true or false") as err:
        get_scenario("fast_all").config.replace(link_clearance="yes")
    assert "\n" not in str(err.value)


def test_sphere_between_7dof_collides_without_and_keeps_clear_with_link_clearance(seds_model):
    from seds_drake.diagrams.scenario_files import load_scenario

    metrics = {}
    for on in (False, True):
        scenario = load_scenario(scenario_file=OBSTACLE_SCENARIOS,
                                 scenario_name="sphere_between_7dof")
        scenario.config = scenario.config.replace(link_clearance=on)
        metrics[on] = run_scenario(scenario, seds_model).metrics
    off, on = metrics[False], metrics[True]
    assert off["link_collision"] is True and off["collision_link"] == "forearm_distal"
    assert on["link_collision"] is False and on["min_link_clearance_m"] > 0
    assert on["final_error_m"] < 5e-3 and on["tcp_penetrated"] is False
