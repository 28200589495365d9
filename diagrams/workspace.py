"""Where the demonstrations live on the arm: robot frame, shoulder, and inverse kinematics.

The demonstration sets are recorded in a *robot frame* (thesis 4.6.2: x
forward, y left, z up, origin at the torso).  The built-in synthetic set puts
the right shoulder at :data:`seds_drake.data.synthetic.SHOULDER` in that
frame; :func:`robot_frame_origin` places the robot frame in the world so that
this shoulder coincides with the arm model's shoulder (joint 1), which makes
the synthetic workspace the arm's workspace.
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.solvers import Solve

from seds_drake.core.constants import NULL_SPACE_NOMINAL_5DOF_RAD, NULL_SPACE_NOMINAL_7DOF_RAD
from seds_drake.data.synthetic import SHOULDER


def shoulder_position(arm) -> np.ndarray:
    """World position (3,) of the shoulder: the origin of joint 1's child frame."""
    plant = arm.plant
    ctx = plant.CreateDefaultContext()
    joint = plant.GetJointByName("joint1")
    return joint.frame_on_child().CalcPoseInWorld(ctx).translation().copy()


def robot_frame_origin(arm) -> np.ndarray:
    """World position (3,) of the demonstrations' robot-frame origin (frames are parallel)."""
    return shoulder_position(arm) - SHOULDER


def nominal_configuration(n_dof: int) -> np.ndarray:
    """The null-space PD's nominal joint angles (thesis (5.9)) for 5 or 7 joints, rad."""
    if n_dof == 5:
        return NULL_SPACE_NOMINAL_5DOF_RAD.copy()
    if n_dof == 7:
        return NULL_SPACE_NOMINAL_7DOF_RAD.copy()
    raise ValueError(f"n_dof must be 5 or 7, got {n_dof!r}")


def tcp_position(arm, q) -> np.ndarray:
    """World TCP position (3,) at joint angles q (n,)."""
    plant = arm.plant
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, np.asarray(q, dtype=float))
    return arm.tcp_frame.CalcPoseInWorld(ctx).translation().copy()


def tcp_orientation(arm, q) -> np.ndarray:
    """World TCP orientation (4,), unit quaternion (w, x, y, z), at joint angles q (n,)."""
    plant = arm.plant
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, np.asarray(q, dtype=float))
    return arm.tcp_frame.CalcPoseInWorld(ctx).rotation().ToQuaternion().wxyz().copy()


def solve_configuration(
    arm, tcp_target, q_preferred=None, tolerance: float = 1e-4, q_guess=None, orientation=None
) -> np.ndarray:
    """Joint angles (n,) within limits that put the TCP at ``tcp_target`` (world, m).

    Among the solutions, the one closest to ``q_preferred`` (default: the
    nominal configuration) is sought, which fixes the redundant degrees of
    freedom the way the null-space PD would.  With ``orientation`` (w, x, y,
    z; world) the TCP orientation is also drawn towards it by a cost.
    Raises ``ValueError`` when the point is out of reach.
    """
    tcp_target = np.asarray(tcp_target, dtype=float)
    if tcp_target.shape != (3,) or not np.all(np.isfinite(tcp_target)):
        raise ValueError(f"tcp_target must be a finite (3,) position, got {tcp_target!r}")
    plant = arm.plant
    q_pref = (
        nominal_configuration(arm.n_dof) if q_preferred is None else np.asarray(q_preferred, float)
    )
    ik = InverseKinematics(plant, with_joint_limits=True)
    ik.AddPositionConstraint(
        arm.tcp_frame,
        np.zeros(3),
        plant.world_frame(),
        tcp_target - tolerance,
        tcp_target + tolerance,
    )
    q = ik.q()
    prog = ik.get_mutable_prog()
    prog.AddQuadraticErrorCost(np.eye(len(q_pref)), q_pref, q)
    if orientation is not None:
        from seds_drake.core.quaternion import to_rotation_matrix

        R = RotationMatrix(to_rotation_matrix(np.asarray(orientation, dtype=float)))
        ik.AddOrientationCost(plant.world_frame(), R, arm.tcp_frame, RotationMatrix(), 100.0)
    prog.SetInitialGuess(q, q_pref if q_guess is None else np.asarray(q_guess, float))
    result = Solve(prog)
    q_sol = result.GetSolution(q)
    reached = np.linalg.norm(tcp_position(arm, q_sol) - tcp_target)
    if not result.is_success() or reached > 2 * tolerance:
        raise ValueError(
            f"TCP position {tcp_target} is out of the arm's reach "
            f"(closest found {reached * 100:.1f} cm away)"
        )
    return q_sol
