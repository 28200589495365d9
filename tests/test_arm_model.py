"""The arm model: URDF structure, dimensions, the 5-DoF variant, actuation and gravity."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder
from seds_drake.diagrams.arm import (
    add_arm_plant,
    arm_urdf_text,
    joint_velocity_limits,
    make_arm_plant,
    motor_effort_limits,
)


@pytest.mark.parametrize("n_dof", [7, 5])
def test_plant_sizes_and_order(n_dof):
    arm, context = make_arm_plant(n_dof)
    plant = arm.plant
    assert plant.num_positions() == plant.num_velocities() == plant.num_actuators() == n_dof
    assert arm.joint_names == tuple(f"joint{i}" for i in range(1, n_dof + 1))
    assert plant.time_step() == 0.0
    assert arm.tcp_frame.name() == "tcp"
    for index in plant.GetJointActuatorIndices():
        assert plant.get_joint_actuator(index).default_rotor_inertia() == 0.0
    assert motor_effort_limits(arm).shape == (n_dof,)


def test_hanging_tcp_position_is_the_sum_of_segment_lengths():
    # Zero configuration: the arm hangs straight down from the shoulder at
    # (0, -0.22, 1.40); upper arm 0.30 + forearm 0.10 + 0.18 + hand to TCP 0.12.
    arm, context = make_arm_plant(7)
    p = arm.tcp_frame.CalcPoseInWorld(context).translation()
    np.testing.assert_allclose(p, [0.0, -0.22, 1.40 - 0.70], atol=1e-12)


def test_joint_axes_signs():
    # Positive joint-1 flexion and joint-4 elbow flexion move the hand forward (+x);
    # positive joint-2 abduction moves it outward (-y) for the right arm.
    arm, context = make_arm_plant(7)
    plant = arm.plant
    base = arm.tcp_frame.CalcPoseInWorld(context).translation()
    for joint, axis, sign in [(0, 0, 1), (3, 0, 1), (1, 1, -1)]:
        q = np.zeros(7)
        q[joint] = 0.2
        plant.SetPositions(context, q)
        moved = arm.tcp_frame.CalcPoseInWorld(context).translation()
        assert sign * (moved[axis] - base[axis]) > 0.01


def test_five_dof_variant_matches_seven_dof_with_wrist_at_zero():
    arm7, c7 = make_arm_plant(7)
    arm5, c5 = make_arm_plant(5)
    rng = np.random.default_rng(3)
    q5 = rng.uniform(-0.5, 0.5, 5)
    arm7.plant.SetPositions(c7, np.r_[q5, 0.0, 0.0])
    arm5.plant.SetPositions(c5, q5)
    np.testing.assert_allclose(
        arm5.tcp_frame.CalcPoseInWorld(c5).GetAsMatrix4(),
        arm7.tcp_frame.CalcPoseInWorld(c7).GetAsMatrix4(),
        atol=1e-12,
    )
    g7 = -arm7.plant.CalcGravityGeneralizedForces(c7)
    g5 = -arm5.plant.CalcGravityGeneralizedForces(c5)
    np.testing.assert_allclose(g5, g7[:5], atol=1e-12)
    assert 'name="joint6" type="fixed"' in arm_urdf_text(5)


def test_total_mass_and_gravity_torque_closed_form():
    arm, context = make_arm_plant(7)
    plant = arm.plant
    bodies = [plant.get_body(i) for i in plant.GetBodyIndices(arm.model_instance)]
    arm_mass = sum(b.default_mass() for b in bodies if b.name() not in ("torso", "world"))
    assert 4.0 < arm_mass < 6.0
    # Arm held horizontally forward (q1 = 90 deg): the shoulder torque is the
    # weight of everything distal times its horizontal lever arm.
    q = np.zeros(7)
    q[0] = np.pi / 2
    plant.SetPositions(context, q)
    g = -plant.CalcGravityGeneralizedForces(context)
    com = plant.CalcCenterOfMassPositionInWorld(context, [arm.model_instance])
    # The torso's and world's contributions are excluded by hand.
    total = sum(b.default_mass() for b in bodies)
    torso = plant.GetBodyByName("torso")
    p_torso = np.array([0.0, 0.0, 1.10])
    m_t = torso.default_mass()
    com_arm = (com * total - m_t * p_torso) / (total - m_t)
    lever = com_arm[0] - 0.0
    np.testing.assert_allclose(g[0], 9.81 * arm_mass * lever, rtol=1e-6)


def test_actuation_is_not_clamped():
    arm, context = make_arm_plant(7)
    plant = arm.plant
    u = np.zeros(7)
    u[0] = 5e3  # far above the nominal motor limits: spring torques must pass unclamped
    plant.get_actuation_input_port().FixValue(context, u)
    vdot = plant.EvalTimeDerivatives(context).CopyToVector()[7:]
    expected = np.linalg.solve(
        plant.CalcMassMatrix(context), u + plant.CalcGravityGeneralizedForces(context)
    )
    np.testing.assert_allclose(vdot, expected, rtol=1e-9)


def test_bad_n_dof():
    with pytest.raises(ValueError, match="n_dof"):
        add_arm_plant(DiagramBuilder(), n_dof=6)
    with pytest.raises(ValueError, match="time_step"):
        add_arm_plant(DiagramBuilder(), n_dof=7, time_step=-1.0)


@pytest.mark.parametrize("n_dof", [7, 5])
def test_velocity_and_effort_limits_are_the_urdf_values(n_dof):
    arm, _ = make_arm_plant(n_dof)
    np.testing.assert_array_equal(joint_velocity_limits(arm), [4, 4, 4, 4, 5, 5, 5][:n_dof])
    np.testing.assert_array_equal(motor_effort_limits(arm), [300] * 4 + [100] * (n_dof - 4))
