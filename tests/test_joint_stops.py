"""JointStops against its closed form, and on the falling arm: the links stay at their limits."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from seds_drake.diagrams.arm import add_arm_plant
from seds_drake.systems.joint_stops import AddJointStops, JointStops, default_joint_stops

from seds_drake.core import constants


def test_torque_closed_form():
    stops = JointStops([-1.0, 0.0], [1.0, 2.0], stiffness=[100.0, 10.0], damping=[50.0, 0.0])
    # Inside the limits: exactly zero, whatever the velocity.
    np.testing.assert_array_equal(stops.torque([0.5, 1.0], [3.0, -3.0]), [0.0, 0.0])
    # 0.01 rad past the upper stop of joint 1, moving on at 1 rad/s: -k d - c d v.
    np.testing.assert_allclose(stops.torque([1.01, 1.0], [1.0, 0.0]), [-100 * 0.01 - 50 * 0.01, 0])
    # Past the lower stop of joint 2 (no damping): +k d.
    np.testing.assert_allclose(stops.torque([0.0, -0.02], [0.0, -5.0]), [0.0, 10 * 0.02])
    # Leaving the stop fast: the damper would pull; the stop only pushes (clipped at 0).
    np.testing.assert_allclose(stops.torque([1.01, 1.0], [-10.0, 0.0]), [0.0, 0.0])
    # Continuous at contact.
    assert np.abs(stops.torque([1.0 + 1e-9, 1.0], [1.0, 0.0])).max() < 1e-6


def test_bad_inputs():
    with pytest.raises(ValueError, match="lower < upper"):
        JointStops([0.0, 1.0], [1.0, 0.5], 1.0, 1.0)
    with pytest.raises(ValueError, match="stiffness"):
        JointStops([0.0], [1.0], 0.0, 1.0)
    with pytest.raises(ValueError, match="damping"):
        JointStops([0.0], [1.0], 1.0, -1.0)
    with pytest.raises(ValueError, match="shape"):
        JointStops([0.0, 0.0], [1.0, 1.0], [1.0, 1.0, 1.0], 1.0)


def _fall(with_stops: bool, t_end: float = 1.5) -> tuple[np.ndarray, np.ndarray]:
    """The 5-DoF arm without springs or control falls from near its elbow's upper limit."""
    builder = DiagramBuilder()
    arm = add_arm_plant(builder, n_dof=5)
    plant = arm.plant
    if with_stops:
        stops = AddJointStops(builder, arm)
        builder.Connect(
            stops.get_generalized_force_output_port(),
            plant.get_applied_generalized_force_input_port(),
        )
    else:
        builder.ExportInput(plant.get_applied_generalized_force_input_port(), "free")
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    if not with_stops:
        diagram.get_input_port(0).FixValue(context, np.zeros(5))
    plant.get_actuation_input_port().FixValue(
        plant.GetMyMutableContextFromRoot(context), np.zeros(5)
    )
    q0 = np.array([0.0, 1.2, 0.0, 2.3, 0.0])
    plant.SetPositions(plant.GetMyMutableContextFromRoot(context), q0)
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    worst = 0.0
    for t in np.arange(0.01, t_end + 1e-9, 0.01):
        simulator.AdvanceTo(t)
        q = plant.GetPositions(plant.GetMyContextFromRoot(context))
        worst = max(worst, float(np.max(np.maximum(q - upper, lower - q))))
    return q, worst


def test_falling_arm_stays_at_its_limits():
    _, free = _fall(with_stops=False)
    q, worst = _fall(with_stops=True)
    assert free > 0.5  # without stops the links swing far through their limits
    # With them the penetration stays of the order of g / k (a few hundredths of a radian).
    assert worst < 0.08, worst
    assert np.all(np.isfinite(q))


def test_default_stops_follow_the_urdf_limits():
    builder = DiagramBuilder()
    arm = add_arm_plant(builder, n_dof=7)
    stops = default_joint_stops(arm)
    np.testing.assert_array_equal(stops.lower, arm.plant.GetPositionLowerLimits())
    np.testing.assert_array_equal(stops.upper, arm.plant.GetPositionUpperLimits())
    assert stops.n == 7
    with pytest.raises(ValueError, match="JointStops has 2 joints"):
        AddJointStops(builder, arm, JointStops([0.0, 0.0], [1.0, 1.0], 1.0, 1.0))
    assert constants.JOINT_STOP_STIFFNESS_NM_PER_RAD.shape == (7,)
