"""The check a caller runs on a target before a control loop starts: finite, and within reach.

:meth:`ReachingController.step <seds_drake.control.reaching_controller.ReachingController.step>`
runs at every control tick and does not judge its target: an unreachable
one (30 m away) gives the torque towards it, the arm stretches out and its
motors saturate, and the hand never arrives.  :func:`check_target` is the
cheap check to run once, before the loop: it refuses a target that is not
three finite numbers or that lies outside the arm's reach sphere
(:func:`reach_sphere`), naming the target, its distance and the reach.

The reach sphere is an outer bound from the chain's kinematics alone: it is
centred on the first joint's origin, with the sum of the distances between
consecutive joint origins and from the last one to the TCP as its radius.
No configuration puts the TCP outside it, so a target it refuses is
certainly out of reach; one it accepts may still be (inside the base, say),
which the inverse kinematics of a start configuration finds out.
"""

from __future__ import annotations

import numpy as np

from seds_drake.core.validation import as_number, as_vector


def _plant_and_frame(arm, tcp_frame):
    plant = getattr(arm, "plant", arm)
    frame = tcp_frame if tcp_frame is not None else getattr(arm, "tcp_frame", None)
    if frame is None:
        raise ValueError("give the TCP frame: an arm with .plant and .tcp_frame, or "
                         "tcp_frame= with a plant")
    return plant, frame


def reach_sphere(arm, tcp_frame=None) -> tuple[np.ndarray, float]:
    """The centre (3,) and radius (m) of a sphere no configuration takes the TCP out of.

    Parameters
    ----------
    arm : ArmPlant-like or MultibodyPlant
        Something with ``.plant`` and ``.tcp_frame`` (e.g.
        :class:`seds_drake.diagrams.arm.ArmPlant`), or a finalized plant.
    tcp_frame : Frame, optional
        The TCP frame, when ``arm`` is a plant.

    Returns
    -------
    centre : array (3,), world frame, m
        The origin of the first moving joint of the chain to the TCP.
    radius : float, m
        inf when the chain has a joint other than a revolute one (a
        prismatic joint's reach is not bounded by its kinematics alone).
    """
    plant, frame = _plant_and_frame(arm, tcp_frame)
    context = plant.CreateDefaultContext()
    inboard = {}
    for index in plant.GetJointIndices():
        joint = plant.get_joint(index)
        inboard[joint.child_body().index()] = joint
    chain = []
    body = frame.body()
    while body.index() in inboard:
        joint = inboard[body.index()]
        if joint.num_positions() > 0:
            chain.append(joint)
        body = joint.parent_body()
    chain.reverse()
    tcp = frame.CalcPoseInWorld(context).translation()
    if not chain:
        return tcp.copy(), 0.0
    if any(joint.type_name() != "revolute" for joint in chain):
        return chain[0].frame_on_child().CalcPoseInWorld(context).translation().copy(), np.inf
    points = [j.frame_on_child().CalcPoseInWorld(context).translation() for j in chain]
    points.append(tcp)
    radius = float(sum(np.linalg.norm(b - a) for a, b in zip(points, points[1:], strict=False)))
    return np.asarray(points[0], dtype=float).copy(), radius


def check_target(arm, target, *, tcp_frame=None, margin: float = 0.0,
                 name: str = "target") -> np.ndarray:
    """``target`` (3,) as floats if it is finite and within the arm's reach sphere.

    Parameters
    ----------
    arm : ArmPlant-like or MultibodyPlant
        As in :func:`reach_sphere`.
    target : array of shape (3,)
        The target TCP position, world frame, m.
    tcp_frame : Frame, optional
        The TCP frame, when ``arm`` is a plant.
    margin : float
        Refuse targets within this distance (m, >= 0) of the sphere's surface too.
    name : str
        What the error calls the target (e.g. ``"events[1] target"``).

    Raises
    ------
    ValueError
        For a target that is not 3 finite numbers, or farther from the first
        joint than the reach radius less ``margin``, with the distance and
        the reach.
    """
    target = as_vector(target, 3, name)
    margin = as_number(margin, "margin", minimum=0.0)
    centre, radius = reach_sphere(arm, tcp_frame)
    distance = float(np.linalg.norm(target - centre))
    if not distance <= radius - margin:
        raise ValueError(
            f"{name} {np.round(target, 4).tolist()} (world, m) is {distance:.3g} m from the "
            f"arm's first joint at {np.round(centre, 4).tolist()}, beyond its reach of "
            f"{radius:.3g} m{f' less a margin of {margin:g} m' if margin else ''}: the "
            "controller would stretch the arm out towards it and never arrive"
        )
    return target
