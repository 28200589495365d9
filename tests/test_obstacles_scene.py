"""Obstacles in the Drake scene: registration, link collision geometry, clearance queries.

Clearances are checked against closed forms (point-sphere, sphere-sphere
distances from the link poses the plant computes), collisions against a
placed obstacle that intersects the hand.
"""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.geometry import Role
from pydrake.systems.framework import DiagramBuilder
from seds_drake.diagrams.arm import add_arm_plant
from seds_drake.diagrams.obstacles import (
    TCP_RADIUS_M,
    ClearanceMeter,
    add_obstacles,
    link_clearance,
)

Q = np.array([0.3, 0.6, -0.2, 1.2, 0.1, 0.4, -0.2])


def tcp_position(q=Q):
    meter = ClearanceMeter([], n_dof=7)
    return meter.at(q)["tcp_position"], meter


def wrist_centre(meter, q=Q):
    arm, scene, _, context = meter._built
    plant = arm.plant
    plant.SetPositions(plant.GetMyMutableContextFromRoot(context), q)
    (gid,) = [g for g in scene.link_ids if scene.names[g] == "wrist_link"]
    inspector = scene.scene_graph.model_inspector()
    body = plant.GetBodyByName("wrist_link")
    X_WB = plant.EvalBodyPoseInWorld(plant.GetMyContextFromRoot(context), body)
    return (X_WB @ inspector.GetPoseInFrame(gid)).translation(), inspector.GetShape(gid).radius()


def test_tcp_clearance_is_the_point_sphere_distance():
    p, _ = tcp_position()
    centre = p + np.array([0.1, -0.05, 0.02])
    r = 0.04
    obstacles = [{"name": "ball", "shape": "sphere", "center": centre.tolist(), "radius": r}]
    meter = ClearanceMeter(obstacles, margin_m=0.01, n_dof=7)
    m = meter.measure(Q[None])
    expected = np.linalg.norm(p - centre) - r
    assert m["min_tcp_clearance_m"] == pytest.approx(expected, abs=1e-9)
    assert m["closest_obstacle_to_tcp"] == "ball"
    assert m["tcp_penetrated"] == (expected < TCP_RADIUS_M)
    assert m["tcp_margin_violated"] == (expected < TCP_RADIUS_M + 0.01)


def test_tcp_inside_an_obstacle_is_negative_and_penetrated():
    p, _ = tcp_position()
    box = {"name": "crate", "shape": "box", "center": (p + [0.01, 0, 0]).tolist(),
           "size": [0.1, 0.2, 0.3], "rpy_deg": [0, 0, 30]}  # fmt: skip
    m = ClearanceMeter([box], n_dof=7).measure(np.vstack([Q, Q]))
    assert m["min_tcp_clearance_m"] < 0.0
    assert m["tcp_penetrated"] and m["tcp_margin_violated"]


def test_link_clearance_is_the_sphere_sphere_distance():
    _, meter0 = tcp_position()
    c_wrist, r_wrist = wrist_centre(meter0)
    direction = np.array([0.0, 0.6, 0.8])
    centre = c_wrist + 0.3 * direction
    obstacles = [{"name": "ball", "shape": "sphere", "center": centre.tolist(), "radius": 0.05}]
    meter = ClearanceMeter(obstacles, n_dof=7)
    c = meter.at(Q)
    expected = np.linalg.norm(centre - c_wrist) - r_wrist - 0.05
    assert c["per_link"]["wrist_link"] == pytest.approx(expected, abs=1e-9)
    assert c["link_clearance_m"] == pytest.approx(min(c["per_link"].values()))
    assert set(c["per_link"]) >= {"torso", "upper_arm", "forearm_distal", "wrist_link", "hand"}


def test_a_link_collision_names_the_link():
    arm_meter = ClearanceMeter([], n_dof=7)
    arm, scene, _, context = arm_meter._built
    plant = arm.plant
    plant.SetPositions(plant.GetMyMutableContextFromRoot(context), Q)
    hand = plant.EvalBodyPoseInWorld(
        plant.GetMyContextFromRoot(context), plant.GetBodyByName("hand")
    )
    centre = hand @ np.array([0.0, 0.0, -0.06])  # the hand box's centre
    obstacles = [{"name": "post", "shape": "cylinder", "center": centre.tolist(), "radius": 0.01,
                  "length": 0.05, "rpy_deg": [90, 0, 0]}]  # fmt: skip
    m = ClearanceMeter(obstacles, n_dof=7).measure(Q[None])
    assert m["link_collision"]
    assert m["collision_link"] == "hand" and m["collision_obstacle"] == "post"
    assert m["min_link_clearance_m"] < 0.0


def test_registration_roles_and_filtered_link_pairs():
    builder = DiagramBuilder()
    arm = add_arm_plant(builder, n_dof=5)
    obstacles = [
        {"name": "s", "shape": "sphere", "center": [0.5, 0.3, 0.6], "radius": 0.05},
        {"name": "b", "shape": "box", "center": [0.5, -0.3, 0.6], "size": [0.1, 0.2, 0.3]},
        {"name": "c", "shape": "cylinder", "center": [0.6, 0.0, 0.2], "radius": 0.04,
         "length": 0.2, "rpy_deg": [0, 90, 0]},
    ]  # fmt: skip
    scene = add_obstacles(arm, obstacles, margin_m=0.02)
    with pytest.raises(ValueError, match="already added"):
        add_obstacles(arm, obstacles)
    inspector = arm.scene_graph.model_inspector()
    for gid in scene.obstacle_ids:
        assert inspector.GetIllustrationProperties(gid) is not None  # drawn by Meshcat
        assert inspector.GetProximityProperties(gid) is not None
    assert len(scene.link_ids) == 9  # every visual shape of every link
    assert all(inspector.GetProximityProperties(g) is not None for g in scene.link_ids)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    query = arm.scene_graph.get_query_output_port().Eval(
        arm.scene_graph.GetMyContextFromRoot(context)
    )
    pairs = query.ComputeSignedDistancePairwiseClosestPoints(10.0)
    # link-obstacle pairs only: no link-link, no obstacle-obstacle pair
    assert len(pairs) == len(scene.link_ids) * len(scene.obstacle_ids)
    assert link_clearance(query, scene).distance_m > 0.0
    # the plant itself knows no collision geometry: no contact forces from the obstacles
    assert arm.plant.num_collision_geometries() == 0
    assert Role.kProximity is not None


def test_bad_obstacles_fail_before_building():
    with pytest.raises(ValueError, match=r"obstacle 'b' .*size \(z\) must be > 0"):
        ClearanceMeter([{"name": "b", "shape": "box", "center": [0, 0, 0], "size": [1, 1, 0]}])
    with pytest.raises(ValueError, match="finite"):
        ClearanceMeter([]).measure(np.full((2, 7), np.nan))
