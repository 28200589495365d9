"""Obstacles in the Drake scene, the arm's link collision geometry, and clearance by SceneGraph.

:func:`add_obstacles` takes an :class:`~seds_drake.diagrams.arm.ArmPlant` added
by :func:`~seds_drake.diagrams.arm.add_arm_plant` (finalized, its diagram not
yet built) and registers with its ``SceneGraph``:

- every obstacle of a scenario (the dicts of :mod:`seds_drake.ds.obstacles`,
  robot frame = the plant's world frame, metres) as anchored geometry of a
  source ``"obstacles"``, with the proximity role (for the queries) and the
  illustration role (so a Meshcat replay draws them);
- a proximity copy of every link's visual shape on the link's body frame (the
  URDF gives the links visual geometry only), under the plant's source id,
  with a collision filter that excludes every link-link pair;

so that the only pairs SceneGraph's queries report are link-obstacle pairs
(obstacle-obstacle pairs are anchored-anchored and never reported).  The
geometry is measurement-only: it is registered with SceneGraph directly, not
through ``MultibodyPlant.RegisterCollisionGeometry``, so the plant computes no
contact forces from it (the continuous plant has none anyway).

Clearances (all signed, metres; negative means penetration):

- ``min_link_clearance_m``: the smallest signed distance between any link's
  collision geometry and any real (not grown) obstacle,
  ``QueryObject.ComputeSignedDistancePairwiseClosestPoints``;
  ``link_collision`` when it is < 0, with the link and obstacle named;
- ``min_tcp_clearance_m``: the signed distance from the TCP point to the
  nearest real obstacle surface, ``QueryObject.ComputeSignedDistanceToPoint``;
  ``tcp_penetrated`` when it is below the TCP radius (the TCP's sphere
  touches an obstacle), ``tcp_margin_violated`` when it is below the TCP
  radius plus ``obstacle_margin_m`` (the grown boundary the modulation keeps
  the TCP *reference* out of was crossed by the tracked TCP).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import (
    Box,
    CollisionFilterDeclaration,
    Cylinder,
    GeometryInstance,
    GeometrySet,
    MakePhongIllustrationProperties,
    ProximityProperties,
    Role,
    Sphere,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import Context, DiagramBuilder
from seds_drake.diagrams.arm import ArmPlant, add_arm_plant

from seds_drake.ds.obstacles import Obstacle, ObstacleField

__all__ = [
    "TCP_RADIUS_M",
    "ClearanceMeter",
    "SceneObstacles",
    "add_link_collision_geometry",
    "add_obstacles",
    "clearance",
    "link_clearance",
    "tcp_clearance",
]

#: Radius of the TCP's protected sphere: it encloses the hand's tip face (0.03 x 0.08 m,
#: 1 cm behind the TCP), 0.044 m from the TCP at its corners.
TCP_RADIUS_M = 0.045

#: RGBA of the obstacles in the illustration role.
OBSTACLE_RGBA = (0.85, 0.45, 0.2, 0.55)

#: Pairs farther apart than this are not reported by the pairwise query (m).
QUERY_DISTANCE_M = 10.0


@dataclass(frozen=True)
class SceneObstacles:
    """What :func:`add_obstacles` registered.

    Attributes
    ----------
    field : ObstacleField
        The obstacles, grown by ``tcp_radius_m + margin_m`` for the modulation.
    scene_graph : SceneGraph
    obstacle_ids : tuple of GeometryId
        One per obstacle, in the field's order.
    link_ids : tuple of GeometryId
        The links' collision geometry.
    names : dict
        GeometryId -> obstacle name or link (body) name.
    tcp_frame : Frame
        The plant's TCP frame.
    """

    field: ObstacleField
    scene_graph: object
    obstacle_ids: tuple
    link_ids: tuple
    names: dict = field(repr=False)
    tcp_frame: object = None

    @property
    def tcp_radius_m(self) -> float:
        return self.field.tcp_radius_m

    @property
    def margin_m(self) -> float:
        return self.field.margin_m


def obstacle_shape(obstacle: Obstacle):
    """Drake shape and pose ``X_WG`` of a real (not grown) obstacle."""
    if obstacle.shape == "sphere":
        shape = Sphere(obstacle.radius)
    elif obstacle.shape == "box":
        shape = Box(*obstacle.size)
    else:
        shape = Cylinder(obstacle.radius, obstacle.length)
    return shape, RigidTransform(RotationMatrix(obstacle.rotation), obstacle.center)


def add_link_collision_geometry(arm: ArmPlant) -> tuple[tuple, dict]:
    """Register a proximity copy of every link's visual shape; exclude link-link pairs.

    Returns the geometry ids and a dict id -> link name.  Idempotent for an
    ``arm``: a second call returns the first call's result.
    """
    done = arm.scene_additions.get("link_collision")
    if done is not None:
        return done
    plant, scene_graph = arm.plant, arm.scene_graph
    inspector = scene_graph.model_inspector()
    source = plant.get_source_id()
    ids, names = [], {}
    for index in plant.GetBodyIndices(arm.model_instance):
        body = plant.get_body(index)
        frame = plant.GetBodyFrameIdIfExists(index)
        if frame is None:
            continue
        for k, visual in enumerate(inspector.GetGeometries(frame, Role.kIllustration)):
            instance = GeometryInstance(
                inspector.GetPoseInFrame(visual),
                inspector.GetShape(visual).Clone(),
                f"{body.name()}_collision_{k}",
            )
            instance.set_proximity_properties(ProximityProperties())
            gid = scene_graph.RegisterGeometry(source, frame, instance)
            ids.append(gid)
            names[gid] = body.name()
    if ids:
        scene_graph.collision_filter_manager().Apply(
            CollisionFilterDeclaration().ExcludeWithin(GeometrySet(ids))
        )
    result = (tuple(ids), names)
    arm.scene_additions["link_collision"] = result
    return result


def add_obstacles(
    arm: ArmPlant,
    obstacles,
    margin_m: float = 0.0,
    tcp_radius_m: float = TCP_RADIUS_M,
    rgba=OBSTACLE_RGBA,
) -> SceneObstacles:
    """Register ``obstacles`` and the links' collision geometry in ``arm``'s SceneGraph.

    Parameters
    ----------
    arm : ArmPlant
        From :func:`~seds_drake.diagrams.arm.add_arm_plant`, before the
        builder's ``Build``.
    obstacles : list of dict or ObstacleField
        Scenario obstacles (validated: one clear line per bad field), or a
        field (then ``margin_m`` and ``tcp_radius_m`` are taken from it).
    margin_m : float
        ``obstacle_margin_m`` (>= 0).
    tcp_radius_m : float
        Radius of the TCP's protected sphere (>= 0).
    rgba : 4 floats
        Colour of the obstacles in the illustration role.

    Returns
    -------
    SceneObstacles
    """
    if isinstance(obstacles, ObstacleField):
        obstacle_field = obstacles
    else:
        obstacle_field = ObstacleField(obstacles, margin_m=margin_m, tcp_radius_m=tcp_radius_m)
    if arm.scene_additions.get("obstacles"):
        raise ValueError("obstacles were already added to this arm's scene graph")
    scene_graph = arm.scene_graph
    link_ids, names = add_link_collision_geometry(arm)
    names = dict(names)
    source = scene_graph.RegisterSource("obstacles")
    arm.scene_additions["obstacles"] = True
    ids = []
    for obstacle in obstacle_field.obstacles:
        shape, pose = obstacle_shape(obstacle)
        instance = GeometryInstance(pose, shape, obstacle.name)
        instance.set_proximity_properties(ProximityProperties())
        instance.set_illustration_properties(MakePhongIllustrationProperties(list(rgba)))
        gid = scene_graph.RegisterAnchoredGeometry(source, instance)
        ids.append(gid)
        names[gid] = obstacle.name
    return SceneObstacles(
        obstacle_field, scene_graph, tuple(ids), link_ids, names, tcp_frame=arm.tcp_frame
    )


# ------------------------------------------------------------------------------- clearance


@dataclass(frozen=True)
class LinkClearance:
    """Smallest signed distance between the links and the obstacles at one state.

    Attributes
    ----------
    distance_m : float
        inf without obstacles.
    link, obstacle : str or None
        The pair that attains it.
    per_link : dict
        Link name -> its smallest signed distance to any obstacle.
    """

    distance_m: float
    link: str | None
    obstacle: str | None
    per_link: dict


def link_clearance(query_object, scene: SceneObstacles) -> LinkClearance:
    """Link-obstacle clearance from a SceneGraph ``QueryObject`` (pairwise signed distances)."""
    obstacles = set(scene.obstacle_ids)
    links = set(scene.link_ids)
    best, pair, per_link = math.inf, (None, None), {}
    for result in query_object.ComputeSignedDistancePairwiseClosestPoints(QUERY_DISTANCE_M):
        a, b = result.id_A, result.id_B
        if a in obstacles and b in links:
            a, b = b, a
        if not (a in links and b in obstacles):
            continue
        link, obstacle = scene.names[a], scene.names[b]
        per_link[link] = min(per_link.get(link, math.inf), result.distance)
        if result.distance < best:
            best, pair = float(result.distance), (link, obstacle)
    return LinkClearance(best, pair[0], pair[1], per_link)


def tcp_clearance(query_object, scene: SceneObstacles, p_WT) -> tuple[float, str | None]:
    """Signed distance from the TCP point ``p_WT`` (3,) to the nearest obstacle, and its name."""
    obstacles = set(scene.obstacle_ids)
    best, name = math.inf, None
    p = np.asarray(p_WT, dtype=float).reshape(3)
    for result in query_object.ComputeSignedDistanceToPoint(p, QUERY_DISTANCE_M):
        if result.id_G in obstacles and result.distance < best:
            best, name = float(result.distance), scene.names[result.id_G]
    return best, name


def clearance(scene: SceneObstacles, plant, root_context: Context) -> dict:
    """Both clearances at the state of a built diagram's context (see the module docstring)."""
    sg_context = scene.scene_graph.GetMyContextFromRoot(root_context)
    query = scene.scene_graph.get_query_output_port().Eval(sg_context)
    plant_context = plant.GetMyContextFromRoot(root_context)
    p_WT = scene.tcp_frame.CalcPoseInWorld(plant_context).translation()
    links = link_clearance(query, scene)
    tcp, tcp_obstacle = tcp_clearance(query, scene, p_WT)
    return {
        "link_clearance_m": links.distance_m,
        "link": links.link,
        "link_obstacle": links.obstacle,
        "per_link": links.per_link,
        "tcp_clearance_m": tcp,
        "tcp_obstacle": tcp_obstacle,
        "tcp_position": p_WT.copy(),
    }


@dataclass
class ClearanceMeter:
    """Clearance along recorded joint trajectories, in a diagram of its own.

    Parameters
    ----------
    obstacles : list of dict or ObstacleField
    margin_m, tcp_radius_m : float
        As for :func:`add_obstacles`.
    n_dof : {7, 5}

    :meth:`measure` returns the run metrics ``min_link_clearance_m``,
    ``link_collision``, ``collision_link``, ``collision_obstacle``,
    ``min_tcp_clearance_m``, ``tcp_penetrated`` and ``tcp_margin_violated``.
    """

    obstacles: object
    margin_m: float = 0.0
    tcp_radius_m: float = TCP_RADIUS_M
    n_dof: int = 7
    _built: tuple = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        builder = DiagramBuilder()
        arm = add_arm_plant(builder, n_dof=self.n_dof)
        scene = add_obstacles(arm, self.obstacles, self.margin_m, self.tcp_radius_m)
        diagram = builder.Build()
        context = diagram.CreateDefaultContext()
        self._built = (arm, scene, diagram, context)

    @property
    def scene(self) -> SceneObstacles:
        return self._built[1]

    def at(self, q) -> dict:
        """:func:`clearance` at joint positions ``q`` (n,)."""
        arm, scene, _, context = self._built
        arm.plant.SetPositions(arm.plant.GetMyMutableContextFromRoot(context), np.asarray(q))
        return clearance(scene, arm.plant, context)

    def point_clearance(self, p_W) -> tuple[float, str | None]:
        """Signed distance from the world point ``p_W`` (3,) to the nearest obstacle, its name."""
        _, scene, _, context = self._built
        query = scene.scene_graph.get_query_output_port().Eval(
            scene.scene_graph.GetMyContextFromRoot(context)
        )
        return tcp_clearance(query, scene, p_W)

    def measure(self, q_samples) -> dict:
        """Run metrics over joint positions ``q_samples`` (T, n), one row per recorded time."""
        q_samples = np.atleast_2d(np.asarray(q_samples, dtype=float))
        if not np.all(np.isfinite(q_samples)):
            raise ValueError("q_samples must be finite")
        link = (math.inf, None, None, -1)
        tcp = (math.inf, None, -1)
        for k, q in enumerate(q_samples):
            c = self.at(q)
            if c["link_clearance_m"] < link[0]:
                link = (c["link_clearance_m"], c["link"], c["link_obstacle"], k)
            if c["tcp_clearance_m"] < tcp[0]:
                tcp = (c["tcp_clearance_m"], c["tcp_obstacle"], k)
        field_ = self.scene.field
        collided = link[0] < 0.0
        return {
            "min_link_clearance_m": link[0],
            "link_collision": bool(collided),
            "collision_link": link[1] if collided else None,
            "collision_obstacle": link[2] if collided else None,
            "closest_link": link[1],
            "min_link_clearance_sample": link[3],
            "min_tcp_clearance_m": tcp[0],
            "tcp_penetrated": bool(tcp[0] < field_.tcp_radius_m),
            "tcp_margin_violated": bool(tcp[0] < field_.grow_m),
            "closest_obstacle_to_tcp": tcp[1],
            "min_tcp_clearance_sample": tcp[2],
        }
