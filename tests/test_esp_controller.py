"""EspController closed loop on the arm plant + PythonElasticDrive: hold, push, tracking, bad input.

The simulations use the thesis-like 1 kHz sampled controller and fixed-step
RK3 at 1 ms, and are kept short (<= 1.5 s simulated).
"""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource
from seds_drake.diagrams.arm import SinusoidJointReference, add_arm_plant, make_arm_plant
from seds_drake.systems.elastic_joints import AddPythonElasticDrive
from seds_drake.systems.esp_controller import REFERENCE_PORTS, AddEspController, EspController
from seds_drake.systems.link_derivatives import LinkDerivativeEstimator

from seds_drake.arm.springs import default_joint_springs
from seds_drake.control.esp import ElasticArmModel, EspLaw
from seds_drake.core import constants

Q_NOMINAL = np.deg2rad([10.0, 30.0, -10.0, 60.0, 10.0, 10.0, -5.0])


class TorquePulse(LeafSystem):
    """Generalized force tau on [t0, t1), zero otherwise (a push)."""

    def __init__(self, tau, t0, t1):
        super().__init__()
        self.tau, self.t0, self.t1 = np.asarray(tau, float), t0, t1
        self.DeclareVectorOutputPort("force", self.tau.size, self._calc)

    def _calc(self, context, output: BasicVector):
        t = context.get_time()
        output.SetFromVector(self.tau if self.t0 <= t < self.t1 else 0.0 * self.tau)


def build(mode, n_dof=7, reference=None, orders=(0, 1, 2, 3, 4), pulse=None, damping=None):
    builder = DiagramBuilder()
    arm = add_arm_plant(builder, n_dof=n_dof)
    joints = AddPythonElasticDrive(builder, arm)
    controller = AddEspController(
        builder, arm, joints, mode=mode, damping=damping, control_period=1e-3
    )
    if reference is None:
        reference = builder.AddSystem(
            SinusoidJointReference(Q_NOMINAL[:n_dof], np.zeros(n_dof), 1.0)
        )
    else:
        builder.AddSystem(reference)
    for order in orders:
        builder.Connect(
            reference.get_output_port_by_order(order),
            controller.GetInputPort(REFERENCE_PORTS[order]),
        )
    if pulse is not None:
        source = builder.AddSystem(pulse)
        builder.Connect(
            source.get_output_port(), arm.plant.get_applied_generalized_force_input_port()
        )
    diagram = builder.Build()
    return diagram, arm, joints, controller, reference


def simulate(parts, q0, t_end, v0=None, at_equilibrium=True, sample=0.01):
    diagram, arm, joints, _, _ = parts
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = arm.plant.GetMyMutableContextFromRoot(context)
    arm.plant.SetPositions(plant_context, q0)
    if v0 is not None:
        arm.plant.SetVelocities(plant_context, v0)
    theta0 = joints.equilibrium_motor_position(arm.plant, q0) if at_equilibrium else q0
    joints.set_motor_state(joints.GetMyMutableContextFromRoot(context), theta0)
    ResetIntegratorFromFlags(simulator, "runge_kutta3", 1e-3)
    simulator.get_mutable_integrator().set_fixed_step_mode(True)
    simulator.Initialize()
    times = np.arange(sample, t_end + 1e-9, sample)
    qs = []
    for t in times:
        simulator.AdvanceTo(t)
        qs.append(arm.plant.GetPositions(plant_context).copy())
    return times, np.array(qs)


def test_holds_a_pose_against_gravity_from_rest():
    # Arm at rest at q0 but springs unloaded (motors at q0): the arm sags
    # under gravity until the controller has wound the springs up.
    parts = build("tracking")
    times, qs = simulate(parts, Q_NOMINAL, 1.5, at_equilibrium=False)
    error = qs - Q_NOMINAL
    sag = np.abs(error).max()
    print(f"hold from rest: peak sag {sag:.4f} rad, final error {np.abs(error[-1]).max():.2e} rad")
    assert 1e-3 < sag < 0.2
    # It settles to round-off (about 4e-12 rad); 1e-9 leaves a margin a real error breaks.
    assert np.abs(error[-1]).max() < 1e-9


def test_velocity_mode_rests_at_a_pose():
    parts = build("velocity", orders=(1, 2, 3, 4))
    _, qs = simulate(parts, Q_NOMINAL, 0.5)
    assert np.abs(qs - Q_NOMINAL).max() < 1e-6


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_velocity_mode_holds_where_a_constant_diagonal_damping_flips():
    # Shoulder near q_2 = 90 deg: a light mode mixing joints 1 and 3.  The
    # constant diagonal D damps it at ~4500 1/s, which the 1 kHz controller
    # turns into a torque that flips sign every period and grows; the modal
    # D(q) (the default) keeps every mode at its damping ratio.
    q_aligned = np.array([-1.17, 1.48, 0.3, 2.17, 0.0])
    v0 = np.array([0.01, 0.0, 0.0, 0.0, 0.0])
    parts = build("velocity", n_dof=5, orders=(1, 2, 3, 4))
    _, qs = simulate(parts, q_aligned, 0.5, v0=v0)
    assert np.abs(qs - q_aligned).max() < 1e-3
    assert np.abs(np.diff(qs[-10:], axis=0)).max() < 1e-9  # at rest again
    diagonal = build(
        "velocity", n_dof=5, orders=(1, 2, 3, 4), damping=constants.ESP_LINK_DAMPING_NMS_PER_RAD[:5]
    )
    with pytest.raises((RuntimeError, ValueError)):
        simulate(diagonal, q_aligned, 0.1, v0=v0)


def first_rebound(error):
    """Largest excursion of opposite sign after the peak, relative to the peak."""
    peak_index = np.argmax(np.abs(error))
    peak = error[peak_index]
    after = error[peak_index:] * np.sign(peak)
    return max(0.0, -after.min()) / abs(peak)


def test_push_returns_with_the_expected_damping():
    tau = np.zeros(7)
    tau[:4] = [4.0, 4.0, 1.0, 1.0]
    results = {}
    for label, damping in [("D", None), ("D = 0", np.zeros(7))]:
        parts = build("tracking", pulse=TorquePulse(tau, 0.1, 0.15), damping=damping)
        times, qs = simulate(parts, Q_NOMINAL, 1.5, sample=0.002)
        error = qs - Q_NOMINAL
        rebound = [first_rebound(error[:, j]) for j in range(2)]
        results[label] = (np.abs(error).max(), np.abs(error[-1]).max(), rebound)
        print(
            f"push with {label}: peak {results[label][0]:.4f} rad, final "
            f"{results[label][1]:.2e} rad, rebound of joints 1-2 {np.round(rebound, 3)}"
        )
    peak, final, rebound = results["D"]
    assert peak > 5e-3  # the push did move the arm
    assert final < 1e-3 * peak / 5e-3  # and it came back
    # A damping ratio of ~0.7-0.9 (constants.py) rebounds by < ~5 %; < 15 % allows
    # for the coupling between joints; without D the links ring.
    assert max(rebound) < 0.15
    assert max(results["D = 0"][2]) > 2 * max(rebound)


def tracking_error(mode, orders, n_dof=5, t_end=1.5):
    amplitude = np.array([0.15, 0.1, 0.1, 0.15, 0.1, 0.05, 0.05])[:n_dof]
    reference = SinusoidJointReference(Q_NOMINAL[:n_dof], amplitude, 0.7)
    parts = build(mode, n_dof=n_dof, reference=reference, orders=orders)
    q0 = reference.value(0.0, 0)
    times, qs = simulate(parts, q0, t_end, v0=reference.value(0.0, 1))
    desired = np.array([reference.value(t, 0) for t in times])
    late = times > 0.5
    return np.sqrt(np.mean((qs[late] - desired[late]) ** 2)), np.abs(qs - desired).max()


def test_tracking_with_and_without_feed_forward_derivatives():
    full, full_max = tracking_error("tracking", (0, 1, 2, 3, 4))
    no_snap, _ = tracking_error("tracking", (0, 1, 2, 3))
    none, none_max = tracking_error("tracking", (0,))
    print(
        "tracking RMS error (t > 0.5 s): "
        f"all derivatives {full:.2e} rad, without snap {no_snap:.2e} rad, "
        f"position only {none:.2e} rad (max {full_max:.2e} / {none_max:.2e})"
    )
    # About 1.8e-6, 1.2e-5 and 3.6e-2 rad: each order of feed-forward must pay its way.
    assert full < 1e-5
    assert full < 0.3 * no_snap  # the snap reference lowers the error six-fold
    assert no_snap < 1e-3 * none


def test_continuous_and_sampled_controllers_agree_and_derivative_estimator():
    arm, _ = make_arm_plant(7)
    springs = default_joint_springs(7)
    args = (
        arm.plant,
        springs,
        constants.MOTOR_INERTIA_KGM2,
        constants.ESP_LINK_DAMPING_NMS_PER_RAD,
        constants.ESP_KP_NM_PER_RAD,
        constants.ESP_KD_NMS_PER_RAD,
    )
    continuous = EspController(*args, mode="tracking")
    sampled = EspController(*args, mode="tracking", control_period=1e-3)
    rng = np.random.default_rng(0)
    x = np.r_[Q_NOMINAL + rng.uniform(-0.1, 0.1, 7), rng.uniform(-1, 1, 7)]
    m = np.r_[x[:7] + 0.05, rng.uniform(-1, 1, 7)]
    refs = rng.uniform(-1, 1, (5, 7))
    torques = []
    for system in (continuous, sampled):
        context = system.CreateDefaultContext()
        system.get_link_state_input_port().FixValue(context, x)
        system.get_motor_state_input_port().FixValue(context, m)
        for order, name in enumerate(REFERENCE_PORTS):
            system.GetInputPort(name).FixValue(context, refs[order])
        if system is sampled:
            # The initialization event samples the inputs at t = 0.
            Simulator(system, context).Initialize()
        torques.append(system.get_motor_torque_output_port().Eval(context))
    np.testing.assert_allclose(torques[0], torques[1], rtol=1e-12)
    expected = continuous.law.evaluate(x[:7], x[7:], m[:7], m[7:], refs[0], refs[1:]).u
    np.testing.assert_allclose(torques[0], expected, rtol=1e-12)

    estimator = LinkDerivativeEstimator(arm.plant, springs)
    context = estimator.CreateDefaultContext()
    estimator.get_link_state_input_port().FixValue(context, x)
    estimator.get_motor_state_input_port().FixValue(context, m)
    q_ddot, q_dddot = ElasticArmModel(arm.plant, springs).link_acceleration_and_jerk(
        x[:7], x[7:], m[:7], m[7:]
    )
    np.testing.assert_allclose(estimator.get_link_acceleration_output_port().Eval(context), q_ddot)
    np.testing.assert_allclose(estimator.get_link_jerk_output_port().Eval(context), q_dddot)
    # q'' against the plant's own forward dynamics with the spring torque applied.
    plant_context = arm.plant.CreateDefaultContext()
    arm.plant.SetPositionsAndVelocities(plant_context, x)
    arm.plant.get_actuation_input_port().FixValue(plant_context, springs.torque(m[:7] - x[:7]))
    vdot = arm.plant.EvalTimeDerivatives(plant_context).CopyToVector()[7:]
    np.testing.assert_allclose(q_ddot, vdot, rtol=1e-9, atol=1e-9)


def test_bad_input():
    arm, _ = make_arm_plant(7)
    springs = default_joint_springs(7)
    good = dict(
        plant=arm.plant,
        springs=springs,
        motor_inertia=constants.MOTOR_INERTIA_KGM2,
        damping=constants.ESP_LINK_DAMPING_NMS_PER_RAD,
        K_P=constants.ESP_KP_NM_PER_RAD,
        K_D=constants.ESP_KD_NMS_PER_RAD,
    )
    for key, value, match in [
        ("motor_inertia", np.zeros(7), "motor inertia"),
        ("springs", default_joint_springs(5), "springs"),
        ("damping", -np.ones(7), "damping"),
        ("K_D", np.ones(6), "K_D"),
        ("mode", "position", "mode"),
        ("control_period", 0.0, "control_period"),
    ]:
        with pytest.raises(ValueError, match=match):
            EspController(**{**good, key: value})
    with pytest.raises(ValueError, match="stiffness"):
        default_joint_springs(7).__class__([200.0, 0.0])

    controller = EspController(**good, mode="tracking")
    context = controller.CreateDefaultContext()
    x = np.r_[Q_NOMINAL, np.zeros(7)]
    controller.get_link_state_input_port().FixValue(context, x)
    controller.get_motor_state_input_port().FixValue(context, x)
    port = controller.get_motor_torque_output_port()
    with pytest.raises(ValueError, match="joint_position_reference"):
        port.Eval(context)  # tracking mode needs the position reference
    controller.get_joint_position_reference_input_port().FixValue(context, Q_NOMINAL)
    assert np.all(np.isfinite(port.Eval(context)))
    with pytest.raises(Exception):  # noqa: B017  (Drake rejects a reference of the wrong size)
        controller.get_joint_velocity_reference_input_port().FixValue(context, np.zeros(6))
    controller.get_joint_snap_reference_input_port().FixValue(context, np.full(7, np.nan))
    with pytest.raises(ValueError, match="joint_snap_reference"):
        port.Eval(context)
    controller.get_joint_snap_reference_input_port().FixValue(context, np.zeros(7))
    controller.get_link_state_input_port().FixValue(context, np.full(14, np.inf))
    with pytest.raises(ValueError, match="link_state"):
        port.Eval(context)
    # A reference source of the wrong size cannot be connected.
    builder = DiagramBuilder()
    plant_arm = add_arm_plant(builder, 7)
    joints = AddPythonElasticDrive(builder, plant_arm)
    esp = AddEspController(builder, plant_arm, joints)
    source = builder.AddSystem(ConstantVectorSource(np.zeros(5)))
    with pytest.raises(Exception):  # noqa: B017
        builder.Connect(source.get_output_port(), esp.get_joint_velocity_reference_input_port())


def test_controller_stops_instead_of_emitting_a_non_finite_torque():
    """A spring deflection of 50 rad overflows sinh: the controller names the port and state."""
    arm, _ = make_arm_plant(7)
    controller = EspController(
        arm.plant,
        default_joint_springs(7),
        constants.MOTOR_INERTIA_KGM2,
        constants.ESP_LINK_DAMPING_NMS_PER_RAD,
        constants.ESP_KP_NM_PER_RAD,
        constants.ESP_KD_NMS_PER_RAD,
        mode="velocity",
    )
    context = controller.CreateDefaultContext()
    x = np.r_[Q_NOMINAL, np.zeros(7)]
    controller.get_link_state_input_port().FixValue(context, x)
    controller.get_motor_state_input_port().FixValue(context, np.r_[Q_NOMINAL + 50.0, np.zeros(7)])
    with np.errstate(all="ignore"):
        with pytest.raises(RuntimeError, match=r"(?s)motor_torque.*not be finite.*motor_state"):
            controller.get_motor_torque_output_port().Eval(context)


def test_velocity_mode_keeps_kp_on_the_torque_error():
    """Velocity mode (thesis 5.2): q_d := q, so q~ = 0 and K_P acts on no position error; it
    still acts on eta, the torque-error coordinate (psi(eta) = psi(theta - q) - n), exactly as
    -A^-1 K_P eta in u (2.9)."""
    arm, _ = make_arm_plant(7)
    springs = default_joint_springs(7)
    model = ElasticArmModel(arm.plant, springs)
    rng = np.random.default_rng(3)
    q = Q_NOMINAL + rng.uniform(-0.1, 0.1, 7)
    v = rng.uniform(-0.5, 0.5, 7)
    theta = q + rng.uniform(-0.05, 0.05, 7)
    theta_dot = v + rng.uniform(-0.2, 0.2, 7)
    refs = rng.uniform(-0.5, 0.5, (4, 7))
    terms = {}
    for kp in (np.zeros(7), constants.ESP_KP_NM_PER_RAD):
        law = EspLaw(
            model,
            constants.MOTOR_INERTIA_KGM2,
            constants.ESP_LINK_DAMPING_NMS_PER_RAD,
            kp,
            constants.ESP_KD_NMS_PER_RAD,
            mode="velocity",
        )
        terms[kp.any()] = law.evaluate(q, v, theta, theta_dot, None, refs)
    with_kp, without = terms[True], terms[False]
    np.testing.assert_array_equal(with_kp.q_tilde, 0.0)  # no position error
    assert np.abs(with_kp.eta).max() > 1e-3  # but a torque error
    np.testing.assert_allclose(with_kp.eta, without.eta, rtol=1e-12)
    expected = -constants.ESP_KP_NM_PER_RAD * with_kp.eta / with_kp.A
    np.testing.assert_allclose(with_kp.u - without.u, expected, rtol=1e-9, atol=1e-12)
