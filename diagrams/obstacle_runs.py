"""Obstacles in the closed-loop runs: the checks before a run and the clearance measured after.

:func:`check_clear` refuses overlapping grown obstacles, and a target or a
start inside a grown obstacle (its margin included), with one line naming the
pair, or the point and the obstacle, before any simulation.  :func:`run_clearance`
measures a recorded run with SceneGraph's signed-distance queries (as
:class:`~seds_drake.diagrams.obstacles.ClearanceMeter` does, with a near-pair
query at every sample) and gives the run metrics:

- ``min_tcp_clearance_m`` and ``tcp_penetrated`` (the TCP's sphere of radius
  ``TCP_RADIUS_M`` touched an obstacle), ``tcp_margin_violated`` (the tracked
  TCP came inside the grown boundary that the modulation keeps its
  *reference* out of);
- ``min_link_clearance_m`` and ``link_collision``, with ``collision_link`` and
  ``collision_obstacle`` named (every link's collision geometry against every
  obstacle); ``closest_link`` names the link nearest an obstacle either way.

The arm and the obstacles (one small diagram) are built once per obstacle
layout and arm and kept for the process's later runs.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import DiagramBuilder
from seds_drake.diagrams.arm import add_arm_plant
from seds_drake.diagrams.obstacles import QUERY_DISTANCE_M, add_obstacles

from seds_drake.ds.obstacles import ObstacleField
from seds_drake.studies.random_start_records import CLEARANCE_KEYS

__all__ = ["CLEARANCE_KEYS", "check_clear", "refuse_overlaps", "run_clearance"]

#: Pairs within this distance are measured at every recorded sample (m); the full query
#: (every pair) runs at every :data:`FULL_QUERY_EVERY`-th sample.  A clearance below it is
#: therefore exact over every sample; one above it is the smallest over the full queries
#: (the true smallest then lies between this and the value reported).
NEAR_DISTANCE_M = 0.1
FULL_QUERY_EVERY = 10

_SCENES: dict[tuple, tuple] = {}


def refuse_overlaps(obstacles: ObstacleField | None) -> None:
    """Raise ValueError (one line naming the first pair) if two grown obstacles overlap.

    The modulation's weights assume disjoint grown obstacles (docs/design/obstacles.md,
    "Overlapping obstacles"); touching counts as overlapping.
    """
    pairs = [] if obstacles is None else obstacles.overlapping_pairs()
    if pairs:
        a, b = pairs[0]
        raise ValueError(
            f"obstacles: {a!r} and {b!r} overlap once grown by {obstacles.grow_m:g} m (TCP "
            "radius + obstacle_margin_m): move them apart, merge them or reduce the margin"
        )


def check_clear(obstacles: ObstacleField | None, points: dict) -> None:
    """Raise ValueError (one line) if two grown obstacles overlap (:func:`refuse_overlaps`), or
    a point (name -> (3,) world, m) is not finite or lies inside a grown obstacle; nothing
    without obstacles."""
    if obstacles is None or len(obstacles) == 0:
        return
    refuse_overlaps(obstacles)
    for name, point in points.items():
        p = np.asarray(point, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"the {name} must be 3 finite numbers, got {point!r}")
        reason = obstacles.inside(p, name)
        if reason is not None:
            raise ValueError(reason)


def _scene(obstacles: ObstacleField, n_dof: int) -> tuple:
    """An arm and the obstacles in a diagram of their own (built once per layout and arm)."""
    key = (n_dof, obstacles.margin_m, obstacles.tcp_radius_m,
           repr([o.to_dict() for o in obstacles.obstacles]))
    built = _SCENES.get(key)
    if built is None:
        if len(_SCENES) > 8:
            _SCENES.clear()
        builder = DiagramBuilder()
        arm = add_arm_plant(builder, n_dof=n_dof)
        scene = add_obstacles(arm, obstacles)
        diagram = builder.Build()
        built = _SCENES[key] = (arm, scene, diagram, diagram.CreateDefaultContext())
    return built


def run_clearance(obstacles: ObstacleField | None, n_dof: int, link_positions) -> dict:
    """The clearance metrics (:data:`CLEARANCE_KEYS`) of a run's link positions (T, n), rad.

    Empty without obstacles.  Every recorded sample is measured (see
    :data:`NEAR_DISTANCE_M` for how far the values are exact).
    """
    if obstacles is None or len(obstacles) == 0:
        return {}
    q_rows = np.atleast_2d(np.asarray(link_positions, dtype=float))
    if not np.all(np.isfinite(q_rows)):
        raise ValueError("the link positions of a run must be finite")
    arm, scene, _, context = _scene(obstacles, n_dof)
    plant, graph = arm.plant, scene.scene_graph
    plant_context = plant.GetMyMutableContextFromRoot(context)
    graph_context = graph.GetMyContextFromRoot(context)
    obstacle_ids, link_ids = set(scene.obstacle_ids), set(scene.link_ids)
    link = (math.inf, None, None)
    tcp = math.inf
    for k, q in enumerate(q_rows):
        plant.SetPositions(plant_context, q)
        query = graph.get_query_output_port().Eval(graph_context)
        reach = QUERY_DISTANCE_M if k % FULL_QUERY_EVERY == 0 or k == len(q_rows) - 1 else (
            NEAR_DISTANCE_M)
        for pair in query.ComputeSignedDistancePairwiseClosestPoints(reach):
            a, b = pair.id_A, pair.id_B
            if a in obstacle_ids and b in link_ids:
                a, b = b, a
            if a in link_ids and b in obstacle_ids and pair.distance < link[0]:
                link = (float(pair.distance), scene.names[a], scene.names[b])
        p_WT = scene.tcp_frame.CalcPoseInWorld(plant_context).translation()
        for result in query.ComputeSignedDistanceToPoint(p_WT, reach):
            if result.id_G in obstacle_ids and result.distance < tcp:
                tcp = float(result.distance)
    collided = link[0] < 0.0
    return {
        "min_tcp_clearance_m": tcp,
        "tcp_penetrated": bool(tcp < obstacles.tcp_radius_m),
        "tcp_margin_violated": bool(tcp < obstacles.grow_m),
        "min_link_clearance_m": link[0],
        "link_collision": bool(collided),
        "collision_link": link[1] if collided else None,
        "collision_obstacle": link[2] if collided else None,
        "closest_link": link[1],
    }
