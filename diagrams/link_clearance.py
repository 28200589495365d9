"""The links' covering spheres and the link-clearance task of a run (docs/design/link-clearance.md).

:func:`link_cover_spheres` covers every moving link's visual shape (the shapes
:func:`seds_drake.diagrams.obstacles.add_link_collision_geometry` measures the
clearance of) by spheres fixed on the link's chain body:

- a sphere by itself;
- a cylinder (radius r, length L) by ``k = ceil(L / r)`` spheres on its axis,
  spacing ``s = L / k``, radius ``sqrt(r^2 + (s/2)^2)``;
- a box by spheres along its longest edge, spacing at most its shortest edge,
  radius ``sqrt(c^2 + (s/2)^2)``, c the half diagonal of its cross-section.

Each cylinder's or box's points lie within ``s/2`` along the axis of a centre
and within the cross-section's half diagonal across it, so the spheres hold
the shape: a sphere's clearance is a lower bound of the shape's.  Links welded
to the world (the torso) cannot move and are left out.

:func:`link_clearance_task` is the :class:`~seds_drake.control.link_clearance.LinkClearance`
of a run: these spheres and the real (not grown) obstacles in the world frame.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.geometry import Box, Cylinder, Role, Sphere
from seds_drake.diagrams.arm import ArmPlant

from seds_drake.arm.dynamics import ChainDynamics
from seds_drake.control.link_clearance import (
    DEFAULT_CLEARANCE_GAIN,
    DEFAULT_INFLUENCE_M,
    LinkClearance,
    obstacle_table,
)

__all__ = ["link_clearance_of", "link_clearance_task", "link_cover_spheres", "shape_spheres"]


def shape_spheres(shape) -> list[tuple[np.ndarray, float]]:
    """Spheres ``(centre in the shape's frame, radius)`` holding a Sphere, Cylinder or Box."""
    if isinstance(shape, Sphere):
        return [(np.zeros(3), shape.radius())]
    if isinstance(shape, Cylinder):
        r, length, axis, cross = shape.radius(), shape.length(), 2, shape.radius()
    elif isinstance(shape, Box):
        size = np.array([shape.width(), shape.depth(), shape.height()])
        axis = int(np.argmax(size))
        others = np.delete(size, axis)
        length, r = size[axis], float(np.min(others))
        cross = 0.5 * float(np.hypot(*others))
    else:
        raise ValueError(f"link clearance: no cover for a {type(shape).__name__} link shape")
    k = max(1, math.ceil(length / r))
    s = length / k
    radius = math.hypot(cross, 0.5 * s)
    out = []
    for j in range(k):
        centre = np.zeros(3)
        centre[axis] = -0.5 * length + (j + 0.5) * s
        out.append((centre, radius))
    return out


def link_cover_spheres(arm: ArmPlant) -> tuple[np.ndarray, tuple[str, ...]]:
    """The sphere rows ``[chain row, centre in its body frame (3), radius]`` and their links."""
    plant = arm.plant
    chain = ChainDynamics(plant)
    rows = {plant.GetJointByName(name).child_body().index(): i
            for i, name in enumerate(chain.joint_names)}
    parent = {}
    for index in plant.GetJointIndices(arm.model_instance):
        joint = plant.get_joint(index)
        parent[joint.child_body().index()] = joint.parent_body().index()
    context = plant.CreateDefaultContext()
    inspector = arm.scene_graph.model_inspector()
    spheres, links = [], []
    for index in plant.GetBodyIndices(arm.model_instance):
        carrier = index
        while carrier not in rows and carrier in parent:  # welded to its parent
            carrier = parent[carrier]
        frame = plant.GetBodyFrameIdIfExists(index)
        if carrier not in rows or frame is None:
            continue  # welded to the world
        body = plant.get_body(index)
        X_MB = plant.CalcRelativeTransform(
            context, plant.get_body(carrier).body_frame(), body.body_frame()
        )
        for geometry in inspector.GetGeometries(frame, Role.kIllustration):
            X_MG = X_MB.multiply(inspector.GetPoseInFrame(geometry))
            for centre, radius in shape_spheres(inspector.GetShape(geometry)):
                spheres.append([rows[carrier], *(X_MG.multiply(centre)), radius])
                links.append(body.name())
    return np.array(spheres, dtype=float).reshape(-1, 5), tuple(links)


def link_clearance_task(
    arm: ArmPlant,
    obstacles,
    gain: float = DEFAULT_CLEARANCE_GAIN,
    influence_m: float = DEFAULT_INFLUENCE_M,
) -> LinkClearance:
    """The clearance task for ``arm`` around ``obstacles`` (Obstacle objects, world frame)."""
    spheres, links = link_cover_spheres(arm)
    return LinkClearance(spheres, obstacle_table(list(obstacles)), gain, influence_m, links)


def link_clearance_of(config, arm: ArmPlant, obstacles) -> LinkClearance | None:
    """A run's clearance task: ``config.link_clearance`` with obstacles and the null space.

    ``obstacles`` is the run's ObstacleField (world frame) or None; returns
    None (no task) without obstacles, without the null space or when the
    option is off.
    """
    if obstacles is None or len(obstacles) == 0 or not config.null_space:
        return None
    if not config.link_clearance:
        return None
    return link_clearance_task(arm, obstacles.obstacles)
