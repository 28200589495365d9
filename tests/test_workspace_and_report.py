"""Workspace placement and IK against the plant's kinematics; metrics files against inputs."""

from __future__ import annotations

import json

import numpy as np
import pytest
from seds_drake.diagrams.arm import make_arm_plant
from seds_drake.diagrams.report import write_metrics
from seds_drake.diagrams.workspace import robot_frame_origin, solve_configuration

from seds_drake.data.synthetic import SHOULDER, TARGET


@pytest.fixture(scope="module")
def arm():
    return make_arm_plant(5)


def test_robot_frame_puts_the_synthetic_shoulder_on_joint1(arm):
    arm_plant, ctx = arm
    joint1 = arm_plant.plant.GetJointByName("joint1").frame_on_child().CalcPoseInWorld(ctx)
    np.testing.assert_allclose(robot_frame_origin(arm_plant) + SHOULDER, joint1.translation())


def test_ik_reaches_the_target_within_joint_limits(arm):
    arm_plant, ctx = arm
    plant = arm_plant.plant
    goal = TARGET + robot_frame_origin(arm_plant)
    q = solve_configuration(arm_plant, goal)
    plant.SetPositions(ctx, q)
    np.testing.assert_allclose(
        arm_plant.tcp_frame.CalcPoseInWorld(ctx).translation(), goal, atol=2e-4
    )
    assert np.all(q >= plant.GetPositionLowerLimits() - 1e-9)
    assert np.all(q <= plant.GetPositionUpperLimits() + 1e-9)


def test_ik_rejects_unreachable_and_bad_targets(arm):
    arm_plant, _ = arm
    with pytest.raises(ValueError, match="out of the arm's reach"):
        solve_configuration(arm_plant, robot_frame_origin(arm_plant) + np.array([3.0, 0, 0]))
    with pytest.raises(ValueError, match="finite"):
        solve_configuration(arm_plant, [np.nan, 0.0, 0.0])


def test_write_metrics_round_trip_with_infinities(tmp_path):
    path = write_metrics(
        tmp_path / "m.json", {"a": np.float64(1.5), "b": float("inf"), "c": np.arange(3)}
    )
    assert json.loads(path.read_text()) == {"a": 1.5, "b": "inf", "c": [0, 1, 2]}


def test_tcp_orientation_rotates_the_hand_axes_like_the_tcp_frame(arm):
    from seds_drake.diagrams.workspace import tcp_orientation, tcp_position

    from seds_drake.core.quaternion import to_rotation_matrix

    arm_plant, _ = arm
    q = np.array([0.2, 0.6, -0.3, 1.2, 0.4])
    quat = tcp_orientation(arm_plant, q)
    assert quat.shape == (4,) and abs(np.linalg.norm(quat) - 1.0) < 1e-12
    # Independent of the quaternion conversion: the TCP frame's axes, from the world
    # positions of points 0.1 m along each of them.
    plant = arm_plant.plant
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, q)
    origin = tcp_position(arm_plant, q)
    axes = np.column_stack(
        [
            plant.CalcPointsPositions(ctx, arm_plant.tcp_frame, 0.1 * e, plant.world_frame())[:, 0]
            - origin
            for e in np.eye(3)
        ]
    )
    np.testing.assert_allclose(to_rotation_matrix(quat).matrix(), axes / 0.1, atol=1e-12)
