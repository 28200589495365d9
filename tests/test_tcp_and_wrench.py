"""TcpPose against the plant's own kinematics; HandWrench against J^T F."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import DiagramBuilder
from seds_drake.diagrams.arm import add_arm_plant
from seds_drake.systems.hand_wrench import AddHandWrench
from seds_drake.systems.tcp_pose import AddTcpPose


@pytest.fixture(scope="module")
def arm_with_tcp():
    builder = DiagramBuilder()
    arm = add_arm_plant(builder, n_dof=7)
    tcp = AddTcpPose(builder, arm.plant, arm.tcp_frame)
    wrench = AddHandWrench(builder, arm.plant, arm.tcp_frame)
    builder.ExportInput(wrench.get_wrench_input_port(), "wrench")
    builder.ExportInput(arm.plant.get_actuation_input_port(), "actuation")
    diagram = builder.Build()
    return diagram, arm, tcp


def test_tcp_position_and_velocity_match_finite_difference(arm_with_tcp):
    diagram, arm, tcp = arm_with_tcp
    plant = arm.plant
    ctx = diagram.CreateDefaultContext()
    pc = plant.GetMyContextFromRoot(ctx)
    tc = tcp.GetMyContextFromRoot(ctx)
    rng = np.random.default_rng(3)
    q = rng.uniform(-0.8, 0.8, 7)
    v = rng.normal(size=7)
    plant.SetPositions(pc, q)
    plant.SetVelocities(pc, v)
    p = tcp.get_tcp_position_output_port().Eval(tc).copy()
    vel = tcp.get_tcp_velocity_output_port().Eval(tc).copy()
    quat = tcp.get_tcp_orientation_output_port().Eval(tc).copy()
    X = arm.tcp_frame.CalcPoseInWorld(pc)
    np.testing.assert_allclose(p, X.translation(), atol=1e-14)
    np.testing.assert_allclose(abs(quat @ X.rotation().ToQuaternion().wxyz()), 1.0, atol=1e-12)
    h = 1e-6
    plant.SetPositions(pc, q + h * v)
    p_plus = tcp.get_tcp_position_output_port().Eval(tc).copy()
    plant.SetPositions(pc, q - h * v)
    p_minus = tcp.get_tcp_position_output_port().Eval(tc).copy()
    np.testing.assert_allclose(vel, (p_plus - p_minus) / (2 * h), atol=1e-8)


def test_tcp_rejects_nan_state(arm_with_tcp):
    diagram, arm, tcp = arm_with_tcp
    ctx = tcp.CreateDefaultContext()
    tcp.get_link_state_input_port().FixValue(ctx, np.full(14, np.nan))
    with pytest.raises(ValueError, match="NaN"):
        tcp.get_tcp_position_output_port().Eval(ctx)


def test_hand_wrench_generalized_force_is_jacobian_transpose(arm_with_tcp):
    diagram, arm, tcp = arm_with_tcp
    plant = arm.plant
    ctx = diagram.CreateDefaultContext()
    pc = plant.GetMyContextFromRoot(ctx)
    q = np.array([0.1, 0.5, -0.2, 0.9, 0.3, -0.1, 0.2])
    plant.SetPositions(pc, q)
    diagram.get_input_port(1).FixValue(ctx, np.zeros(7))
    diagram.get_input_port(0).FixValue(ctx, np.zeros(6))
    a0 = plant.EvalTimeDerivatives(pc).get_generalized_velocity().CopyToVector()
    hand = diagram.GetSubsystemByName("hand_wrench")
    forces = hand.get_applied_spatial_force_output_port()
    assert forces.Eval(hand.GetMyContextFromRoot(ctx)) == []  # no wrench, no force
    w = np.array([0.3, -0.2, 0.1, 5.0, -3.0, 2.0])
    diagram.get_input_port(0).FixValue(ctx, w)
    assert len(forces.Eval(hand.GetMyContextFromRoot(ctx))) == 1
    a1 = plant.EvalTimeDerivatives(pc).get_generalized_velocity().CopyToVector()
    J = plant.CalcJacobianSpatialVelocity(
        pc,
        JacobianWrtVariable.kV,
        arm.tcp_frame,
        np.zeros(3),
        plant.world_frame(),
        plant.world_frame(),
    )
    M = plant.CalcMassMatrix(pc)
    np.testing.assert_allclose(M @ (a1 - a0), J.T @ w, rtol=1e-9, atol=1e-9)
