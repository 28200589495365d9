"""PythonElasticDrive with the arm plant: energy, static deflection, ports, formulas, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource
from seds_drake.diagrams.arm import add_arm_plant
from seds_drake.systems.elastic_joints import AddPythonElasticDrive, PythonElasticDrive

from seds_drake.arm.springs import JointSprings, MotorFriction, default_joint_springs
from seds_drake.core import constants


def build(n_dof=7, motor_torque=None, linear=False, friction=None):
    builder = DiagramBuilder()
    arm = add_arm_plant(builder, n_dof=n_dof)
    springs = default_joint_springs(n_dof, linear=linear)
    joints = AddPythonElasticDrive(builder, arm, springs=springs, motor_friction=friction)
    torque = np.zeros(n_dof) if motor_torque is None else motor_torque
    source = builder.AddSystem(ConstantVectorSource(torque))
    builder.Connect(source.get_output_port(), joints.get_motor_torque_input_port())
    diagram = builder.Build()
    return diagram, arm, joints


def total_energy(diagram, arm, joints, context):
    plant = arm.plant
    pc = plant.GetMyContextFromRoot(context)
    jc = joints.GetMyContextFromRoot(context)
    x = jc.get_continuous_state_vector().CopyToVector()
    n = joints.n
    theta, theta_dot = x[:n], x[n:]
    q = plant.GetPositions(pc)
    return (
        plant.CalcKineticEnergy(pc)
        + plant.CalcPotentialEnergy(pc)
        + 0.5 * np.sum(joints.motor_inertia * theta_dot**2)
        + np.sum(joints.springs.energy(theta - q))
    )


@pytest.mark.parametrize("linear", [False, True])
def test_energy_is_conserved_without_damping_and_control(linear):
    diagram, arm, joints = build(linear=linear)
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant = arm.plant
    q0 = np.deg2rad([20, 40, -10, 70, 10, 20, -10])
    plant.SetPositions(plant.GetMyMutableContextFromRoot(context), q0)
    plant.SetVelocities(plant.GetMyMutableContextFromRoot(context), np.full(7, 0.5))
    # Motors displaced from the static equilibrium: the springs swing.
    joints.set_motor_state(
        joints.GetMyMutableContextFromRoot(context),
        joints.equilibrium_motor_position(plant, q0) + 0.05,
        np.full(7, -0.3),
    )
    ResetIntegratorFromFlags(simulator, "runge_kutta5", 1e-3)
    simulator.get_mutable_integrator().set_target_accuracy(1e-8)
    simulator.Initialize()
    e0 = total_energy(diagram, arm, joints, context)
    energies = []
    for t in np.linspace(0.04, 0.2, 5):
        simulator.AdvanceTo(t)
        energies.append(total_energy(diagram, arm, joints, context))
    drift = np.max(np.abs(np.array(energies) - e0))
    print(f"energy {e0:.6f} J, drift {drift:.3e} J")
    # The motion is lively (springs exchange joules with the links) ...
    assert np.max(np.abs(plant.GetVelocities(plant.GetMyContextFromRoot(context)))) > 0.5
    # ... yet the total energy stays put to integrator accuracy.
    assert drift < 1e-6 * max(abs(e0), 1.0)


def test_friction_dissipates():
    friction = MotorFriction(constants.MOTOR_VISCOUS_FRICTION_NMS_PER_RAD, 0.0)
    diagram, arm, joints = build(friction=friction)
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    joints.set_motor_state(joints.GetMyMutableContextFromRoot(context), np.zeros(7), np.ones(7))
    simulator.Initialize()
    e0 = total_energy(diagram, arm, joints, context)
    simulator.AdvanceTo(0.2)
    assert total_energy(diagram, arm, joints, context) < e0 - 1e-3


@pytest.mark.parametrize("n_dof", [7, 5])
def test_static_deflection_under_gravity_is_inverse_spring_of_gravity(n_dof):
    q0 = np.deg2rad([30, 40, -20, 60, 15, 20, -10])[:n_dof]
    builder_probe = build(n_dof)
    _, arm_p, joints_p = builder_probe
    theta0 = joints_p.equilibrium_motor_position(arm_p.plant, q0)
    # Gravity from the plant itself (independent of the model code path).
    pc = arm_p.plant.CreateDefaultContext()
    arm_p.plant.SetPositions(pc, q0)
    g = -arm_p.plant.CalcGravityGeneralizedForces(pc)
    np.testing.assert_allclose(theta0 - q0, joints_p.springs.deflection(g), atol=1e-14)
    # Hold the motors with the spring torque they feel: nothing moves.
    diagram, arm, joints = build(n_dof, motor_torque=g)
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = arm.plant.GetMyMutableContextFromRoot(context)
    arm.plant.SetPositions(plant_context, q0)
    joints.set_motor_state(joints.GetMyMutableContextFromRoot(context), theta0)
    torque = joints.get_spring_torque_output_port().Eval(joints.GetMyContextFromRoot(context))
    np.testing.assert_allclose(torque, g, atol=1e-12)
    # Cap the step: started exactly at rest, an error-controlled explicit
    # integrator would otherwise grow its step past the stiff wrist modes'
    # stability limit before the error estimate notices.
    simulator.get_mutable_integrator().set_maximum_step_size(1e-3)
    simulator.AdvanceTo(0.3)
    np.testing.assert_allclose(arm.plant.GetPositions(plant_context), q0, atol=1e-9)
    np.testing.assert_allclose(arm.plant.GetVelocities(plant_context), 0.0, atol=1e-8)


def test_ports_and_no_direct_feedthrough():
    joints = PythonElasticDrive(default_joint_springs(7), constants.MOTOR_INERTIA_KGM2)
    u = joints.get_motor_torque_input_port().get_index()
    x = joints.get_link_state_input_port().get_index()
    psi = joints.get_spring_torque_output_port().get_index()
    motor = joints.get_motor_state_output_port().get_index()
    assert not joints.HasDirectFeedthrough(u, psi)
    assert joints.HasDirectFeedthrough(x, psi)
    assert not joints.HasDirectFeedthrough(u, motor)
    assert not joints.HasDirectFeedthrough(x, motor)
    context = joints.CreateDefaultContext()
    joints.set_motor_state(context, np.full(7, 0.1), np.arange(7.0))
    joints.get_link_state_input_port().FixValue(context, np.zeros(14))
    np.testing.assert_allclose(
        joints.get_motor_state_output_port().Eval(context), np.r_[np.full(7, 0.1), np.arange(7.0)]
    )
    np.testing.assert_allclose(
        joints.get_spring_torque_output_port().Eval(context),
        joints.springs.torque(np.full(7, 0.1)),
    )
    # theta'' = (u - psi - friction) / B
    joints.get_motor_torque_input_port().FixValue(context, np.full(7, 2.0))
    xdot = joints.EvalTimeDerivatives(context).CopyToVector()
    expected = (2.0 - joints.springs.torque(np.full(7, 0.1))) / constants.MOTOR_INERTIA_KGM2
    np.testing.assert_allclose(xdot, np.r_[np.arange(7.0), expected])


def test_bad_input():
    springs = default_joint_springs(7)
    with pytest.raises(ValueError, match="motor inertia"):
        PythonElasticDrive(springs, np.r_[constants.MOTOR_INERTIA_KGM2[:6], 0.0])
    with pytest.raises(ValueError, match="motor inertia"):
        PythonElasticDrive(springs, -0.1)
    with pytest.raises(ValueError, match="shape"):
        PythonElasticDrive(springs, np.ones(5))
    with pytest.raises(ValueError, match="springs"):
        PythonElasticDrive("springs", 0.1)
    with pytest.raises(ValueError, match="joints"):
        PythonElasticDrive(springs, 0.1, MotorFriction(np.ones(5)))
    joints = PythonElasticDrive(springs, 0.1)
    context = joints.CreateDefaultContext()
    joints.get_link_state_input_port().FixValue(context, np.full(14, np.nan))
    with pytest.raises(ValueError, match="link_state"):
        joints.get_spring_torque_output_port().Eval(context)
    with pytest.raises(ValueError):
        joints.set_motor_state(context, np.full(7, np.inf))
    with pytest.raises(Exception):  # noqa: B017  (Drake rejects a wrong-size value on the port)
        joints.get_motor_torque_input_port().FixValue(context, np.zeros(6))


@pytest.mark.parametrize("kind", ["progressive", "linear", "mixed"])
def test_derivatives_and_spring_torque_match_the_numpy_formulas(kind):
    """Spring torque and motor accelerations (compiled kernels) against JointSprings.torque
    and MotorFriction.torque, with viscous and Coulomb friction."""
    springs = default_joint_springs(7, linear=kind == "linear")
    if kind == "mixed":
        springs = JointSprings(springs.stiffness, np.where(np.arange(7) < 4, 0.0, 6.0))
    friction = MotorFriction(
        constants.MOTOR_VISCOUS_FRICTION_NMS_PER_RAD, np.linspace(0.1, 0.7, 7), smoothing=0.05
    )
    rng = np.random.default_rng(2)
    for motor_friction in (None, friction):
        joints = PythonElasticDrive(springs, constants.MOTOR_INERTIA_KGM2, motor_friction)
        context = joints.CreateDefaultContext()
        for _ in range(3):
            theta, theta_dot = rng.uniform(-0.5, 0.5, 7), rng.uniform(-0.2, 0.2, 7)
            link = rng.uniform(-0.5, 0.5, 14)
            u = rng.uniform(-20.0, 20.0, 7)
            joints.set_motor_state(context, theta, theta_dot)
            joints.get_link_state_input_port().FixValue(context, link)
            joints.get_motor_torque_input_port().FixValue(context, u)
            psi = springs.torque(theta - link[:7])
            np.testing.assert_allclose(
                joints.get_spring_torque_output_port().Eval(context), psi, rtol=1e-14, atol=1e-13
            )
            torque = u - psi
            if motor_friction is not None:
                torque = torque - motor_friction.torque(theta_dot)
            np.testing.assert_allclose(
                joints.EvalTimeDerivatives(context).CopyToVector(),
                np.r_[theta_dot, torque / constants.MOTOR_INERTIA_KGM2],
                rtol=1e-14,
                atol=1e-12,
            )
    joints.get_motor_torque_input_port().FixValue(context, np.r_[np.zeros(6), np.inf])
    with pytest.raises(ValueError, match="motor_torque"):
        joints.EvalTimeDerivatives(context)
