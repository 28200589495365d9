"""The compiled ESP backend (seds_drake.kernels.esp) against the pydrake plant backend.

Both compute the same mathematics with the same step h; they differ in
round-off only.  n'' divides a second difference by h^2 = 1e-10, which
turns round-off in n into ~1e-9 (constant D) to ~1e-6 (modal D(q), whose
eigen-decompositions carry the condition number of M) of the scale of n'' in
either backend; a' and u inherit that through B a'.  So every EspTerms
field is compared relative to its own scale, with tolerances >= 10x above
the largest difference seen on these states; the part of u without B a'
(which carries n' only) at the level of n'.  Negative controls check
that the comparison catches a change of the damping ratio by 1e-8 and a
doubled step.  In closed loop (plant + PythonElasticDrive + sampled controller)
both backends give the same link motion to ~1e-11 rad.  Also: the kernels'
small linear algebra, the backend selection and fallback, the error for a
mass matrix that is not positive definite, and the keying of numba's cache.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import PrismaticJoint, RevoluteJoint, SpatialInertia
from pydrake.systems.analysis import Simulator
from seds_drake.diagrams.arm import make_arm_plant
from seds_drake.systems.esp_controller import REFERENCE_PORTS, EspController
from seds_drake.systems.link_derivatives import LinkDerivativeEstimator

from seds_drake.arm.dynamics import ChainDynamics
from seds_drake.arm.springs import JointSprings, default_joint_springs
from seds_drake.control import esp
from seds_drake.control.esp import (
    ElasticArmModel,
    EspLaw,
    EspTerms,
    ModalDamping,
    equilibrium_motor_position,
)
from seds_drake.core import constants
from seds_drake.kernels import KERNELS, linalg
from seds_drake.kernels import esp as esp_kernels

#: Largest |compiled - plant| / max|plant| allowed per EspTerms field.
TOLERANCES = {
    "q_ddot": 1e-12,
    "q_dddot": 1e-9,
    "n": 1e-12,
    "n_dot": 1e-9,
    "n_ddot": 1e-5,
    "q_tilde": 1e-12,
    "q_tilde_dot": 1e-12,
    "q_tilde_ddot": 1e-12,
    "eta": 1e-12,
    "eta_dot": 1e-9,
    "A": 1e-12,
    "A_dot": 1e-9,
    "a": 1e-9,
    "a_dot": 1e-5,
    "spring_torque": 1e-12,
    "u": 2e-6,
}
#: The same for u - B a' (it has no n'', only the n' that K_D eta' carries).
U_WITHOUT_A_DOT = 3e-10


@pytest.fixture(scope="module", params=[5, 7], ids=["5dof", "7dof"])
def arm(request):
    return make_arm_plant(request.param)[0].plant


def springs_for(n: int, kind: str) -> JointSprings:
    if kind == "mixed":  # progressive springs on some joints, linear on the others
        springs = default_joint_springs(n)
        progression = np.where(np.arange(n) % 2 == 0, springs.progression, 0.0)
        return JointSprings(springs.stiffness, progression)
    return default_joint_springs(n, linear=kind == "linear")


def damping_for(springs: JointSprings, modal: bool):
    if modal:
        return ModalDamping.for_springs(springs, constants.ESP_LINK_DAMPING_RATIO)
    return constants.ESP_LINK_DAMPING_NMS_PER_RAD[: springs.n]


def random_state(n: int, seed: int, spread: float = 1.0):
    """Link and motor state, position reference and q_d' ... q_d'''' of n joints."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-spread, spread, n) + np.deg2rad([0, 30, 0, 60, 0, 0, 0])[:n]
    v = rng.uniform(-1.5, 1.5, n)
    theta = q + rng.uniform(-0.1, 0.1, n)
    theta_dot = v + rng.uniform(-1.5, 1.5, n)
    q_d = q + rng.uniform(-0.05, 0.05, n)
    refs = rng.uniform(-1.0, 1.0, (4, n)) * np.array([[1.0], [3.0], [10.0], [30.0]])
    return q, v, theta, theta_dot, q_d, refs


def make_law(plant, springs, damping, mode, backend, step=esp.DEFAULT_STEP_S) -> EspLaw:
    n = springs.n
    return EspLaw(
        ElasticArmModel(plant, springs, step, backend=backend),
        constants.MOTOR_INERTIA_KGM2[:n],
        damping,
        constants.ESP_KP_NM_PER_RAD[:n],
        constants.ESP_KD_NMS_PER_RAD[:n],
        mode=mode,
    )


def relative_difference(expected: np.ndarray, actual: np.ndarray) -> float:
    scale = np.abs(expected).max()
    difference = np.abs(actual - expected).max()
    return difference / scale if scale > 0.0 else difference


def assert_terms_close(expected: EspTerms, actual: EspTerms, motor_inertia: np.ndarray) -> None:
    """Every field within TOLERANCES of its scale, u - B a' within U_WITHOUT_A_DOT."""
    failures = []
    for field in dataclasses.fields(EspTerms):
        value = relative_difference(getattr(expected, field.name), getattr(actual, field.name))
        if not value <= TOLERANCES[field.name]:
            failures.append(f"{field.name}: {value:.2e} > {TOLERANCES[field.name]:.0e}")
    rest = relative_difference(
        expected.u - motor_inertia * expected.a_dot, actual.u - motor_inertia * actual.a_dot
    )
    if not rest <= U_WITHOUT_A_DOT:
        failures.append(f"u - B a': {rest:.2e} > {U_WITHOUT_A_DOT:.0e}")
    assert not failures, "compiled and plant backends differ: " + "; ".join(failures)


@pytest.mark.parametrize("mode", ["tracking", "velocity"])
@pytest.mark.parametrize("modal", [False, True], ids=["diagonal", "modal"])
@pytest.mark.parametrize("kind", ["progressive", "linear", "mixed"])
def test_law_matches_the_plant_backend(arm, kind, modal, mode):
    springs = springs_for(arm.num_velocities(), kind)
    damping = damping_for(springs, modal)
    plant_law = make_law(arm, springs, damping, mode, "plant")
    compiled_law = make_law(arm, springs, damping, mode, "compiled")
    assert plant_law.model.backend == "plant"
    assert compiled_law.model.backend == "compiled"
    for seed in range(6):
        inputs = random_state(springs.n, seed)
        expected = plant_law.evaluate(*inputs)
        actual = compiled_law.evaluate(*inputs)
        assert_terms_close(expected, actual, compiled_law.motor_inertia)
        # The controller's fast path returns exactly the u of the record.
        np.testing.assert_array_equal(compiled_law.torque(*inputs), actual.u)
        np.testing.assert_array_equal(plant_law.torque(*inputs), expected.u)
        if mode == "velocity":
            np.testing.assert_array_equal(actual.q_tilde, 0.0)


def test_model_methods_match_the_plant_backend(arm):
    n = arm.num_velocities()
    springs = springs_for(n, "mixed")
    models = {b: ElasticArmModel(arm, springs, backend=b) for b in ("plant", "compiled")}
    for seed in range(4):
        q, v, theta, theta_dot, _, refs = random_state(n, seed)
        acc = {b: m.link_acceleration_and_jerk(q, v, theta, theta_dot) for b, m in models.items()}
        assert relative_difference(acc["plant"][0], acc["compiled"][0]) < 1e-12
        assert relative_difference(acc["plant"][1], acc["compiled"][1]) < 1e-9
        for modal in (False, True):
            damping = damping_for(springs, modal)
            plant, compiled = (
                m.n_and_derivatives(q, v, theta, theta_dot, refs, damping) for m in models.values()
            )
            for name, expected, actual in zip(
                ("n", "n_dot", "n_ddot"), plant, compiled, strict=True
            ):
                assert relative_difference(expected, actual) < TOLERANCES[name], name
        g = {b: m.gravity(q) for b, m in models.items()}
        assert relative_difference(g["plant"], g["compiled"]) < 1e-12
        np.testing.assert_allclose(
            equilibrium_motor_position(models["compiled"], q),
            equilibrium_motor_position(models["plant"], q),
            rtol=0,
            atol=1e-13,
        )


def test_the_comparison_catches_small_changes(arm):
    """Negative controls: the tolerances are tight enough to see a wrong D or a wrong step."""
    n = arm.num_velocities()
    springs = springs_for(n, "progressive")
    damping = damping_for(springs, True)
    inputs = random_state(n, 0)
    expected = make_law(arm, springs, damping, "tracking", "plant").evaluate(*inputs)
    other_ratio = ModalDamping.for_springs(springs, damping.ratio * (1.0 + 1e-8))
    for law in (
        make_law(arm, springs, other_ratio, "tracking", "compiled"),
        make_law(arm, springs, damping, "tracking", "compiled", step=2 * esp.DEFAULT_STEP_S),
    ):
        with pytest.raises(AssertionError, match="backends differ"):
            assert_terms_close(expected, law.evaluate(*inputs), law.motor_inertia)


def test_near_singular_shoulder_matches(arm):
    """The shoulder near q_2 = 90 deg (joints 1 and 3 nearly aligned): M is ill-conditioned."""
    n = arm.num_velocities()
    springs = springs_for(n, "progressive")
    damping = damping_for(springs, True)
    q, v, theta, theta_dot, q_d, refs = random_state(n, 3, spread=0.1)
    q[:5] = [-1.17, 1.48, 0.3, 2.17, 0.0]
    theta = q + 0.02
    plant_law = make_law(arm, springs, damping, "velocity", "plant")
    compiled_law = make_law(arm, springs, damping, "velocity", "compiled")
    inputs = (q, v, theta, theta_dot, q_d, refs)
    assert_terms_close(
        plant_law.evaluate(*inputs), compiled_law.evaluate(*inputs), compiled_law.motor_inertia
    )


def test_kernels_linear_algebra():
    rng = np.random.default_rng(4)
    for n in (1, 3, 7):
        factor = rng.normal(size=(n, n))
        m = factor @ factor.T + 0.1 * np.eye(n)
        upper = np.empty((n, n))
        assert linalg.cholesky(m, upper)
        np.testing.assert_allclose(upper, np.linalg.cholesky(m).T, rtol=1e-12, atol=1e-14)
        b = rng.normal(size=n)
        x = np.empty(n)
        linalg.cholesky_solve(upper, b, x)
        np.testing.assert_allclose(m @ x, b, rtol=1e-10, atol=1e-12)
        assert not linalg.cholesky(-m, upper)
        not_finite = m.copy()
        not_finite[0, 0] = np.nan
        assert not linalg.cholesky(not_finite, upper)
        # Jacobi eigen-decomposition, from the identity and from a nearby eigenbasis.
        values, vectors = linalg.jacobi_eigen(m, np.eye(n))
        np.testing.assert_allclose(np.sort(values), np.linalg.eigvalsh(m), rtol=1e-12)
        np.testing.assert_allclose(vectors.T @ vectors, np.eye(n), atol=1e-14)
        np.testing.assert_allclose((vectors * values) @ vectors.T, m, rtol=0, atol=1e-13 * n)
        nearby = m + 1e-6 * np.diag(rng.uniform(size=n))
        warm_values, warm_vectors = linalg.jacobi_eigen(nearby, vectors)
        np.testing.assert_allclose(np.sort(warm_values), np.linalg.eigvalsh(nearby), rtol=1e-12)
        np.testing.assert_allclose(
            (warm_vectors * warm_values) @ warm_vectors.T, nearby, rtol=0, atol=1e-13 * n
        )
    # The modal D of the kernels against ModalDamping.matrix (numpy and LAPACK).
    arm = make_arm_plant(7)[0].plant
    chain = ChainDynamics(arm)
    damping = ModalDamping.for_springs(default_joint_springs(7), 0.7)
    for seed in range(3):
        m = chain.mass_matrix(random_state(7, seed)[0])
        d = np.empty((7, 7))
        assert linalg.modal_damping(
            m, damping._sqrt_k, 2.0 * damping.ratio, np.eye(7), d, np.empty((7, 7))
        )
        np.testing.assert_allclose(d, damping.matrix(m), rtol=0, atol=1e-12 * np.abs(d).max())


def branching_plant() -> MultibodyPlant:
    """Three revolute joints forming a tree (not a chain): only the plant backend applies."""
    plant = MultibodyPlant(0.0)
    inertia = SpatialInertia.SolidBoxWithMass(1.0, 0.3, 0.1, 0.1)
    root = plant.AddRigidBody("root", inertia)
    plant.AddJoint(RevoluteJoint("root_joint", plant.world_frame(), root.body_frame(), [0, 0, 1]))
    for side in ("left", "right"):
        body = plant.AddRigidBody(side, inertia)
        plant.AddJoint(
            RevoluteJoint(f"{side}_joint", root.body_frame(), body.body_frame(), [1, 0, 0])
        )
    plant.Finalize()
    return plant


def test_kernel_rows_are_the_record_fields():
    # EspLaw.evaluate builds EspTerms from the kernel's rows by position.
    assert esp_kernels.FIELDS == tuple(field.name for field in dataclasses.fields(EspTerms))
    assert esp_kernels.FIELDS.index("u") == esp_kernels.U
    assert esp_kernels.FIELDS.index("n_ddot") == esp_kernels.N_DDOT


def test_backend_selection():
    arm = make_arm_plant(5)[0].plant
    springs = default_joint_springs(5)
    assert ElasticArmModel(arm, springs).backend == "compiled"
    assert ElasticArmModel(arm, springs, backend="plant").backend == "plant"
    with pytest.raises(ValueError, match="backend must be one of"):
        ElasticArmModel(arm, springs, backend="numba")
    tree = branching_plant()
    springs3 = default_joint_springs(3)
    with pytest.raises(ValueError, match="compiled backend does not apply.*branches"):
        ElasticArmModel(tree, springs3, backend="compiled")
    model = ElasticArmModel(tree, springs3)
    assert model.backend == "plant"
    q_ddot, _ = model.link_acceleration_and_jerk(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
    assert np.all(np.isfinite(q_ddot))
    rail = MultibodyPlant(0.0)
    cart = rail.AddRigidBody("cart", SpatialInertia.SolidSphereWithMass(1.0, 0.1))
    rail.AddJoint(PrismaticJoint("rail", rail.world_frame(), cart.body_frame(), [1, 0, 0]))
    rail.Finalize()
    assert ElasticArmModel(rail, default_joint_springs(1)).backend == "plant"


def test_not_positive_definite_error_names_the_state():
    model = ElasticArmModel(make_arm_plant(5)[0].plant, default_joint_springs(5))
    q, v, q_ddot = np.zeros(5), np.ones(5), np.full(5, 2.0)
    h = model.step
    error = model.not_positive_definite_error(esp_kernels.NOT_PD_CENTER, q, v, q_ddot)
    assert str(error) == f"mass matrix is not positive definite at q = {q}"
    error = model.not_positive_definite_error(esp_kernels.NOT_PD_MINUS, q, v, q_ddot)
    assert str(error).endswith(f"{q - h * v + 0.5 * h * h * q_ddot}")


def test_controller_and_estimator_backends_agree():
    arm = make_arm_plant(7)[0].plant
    springs = default_joint_springs(7)
    damping = damping_for(springs, True)
    q, v, theta, theta_dot, q_d, refs = random_state(7, 1)
    torques = {}
    for backend in ("plant", "compiled"):
        controller = EspController(
            arm,
            springs,
            constants.MOTOR_INERTIA_KGM2,
            damping,
            constants.ESP_KP_NM_PER_RAD,
            constants.ESP_KD_NMS_PER_RAD,
            mode="tracking",
            control_period=1e-3,
            backend=backend,
        )
        assert controller.law.model.backend == backend
        context = controller.CreateDefaultContext()
        controller.get_link_state_input_port().FixValue(context, np.r_[q, v])
        controller.get_motor_state_input_port().FixValue(context, np.r_[theta, theta_dot])
        controller.get_joint_position_reference_input_port().FixValue(context, q_d)
        for order in range(1, 5):
            controller.GetInputPort(REFERENCE_PORTS[order]).FixValue(context, refs[order - 1])
        Simulator(controller, context).Initialize()  # the initialization event samples u
        torques[backend] = controller.get_motor_torque_output_port().Eval(context).copy()
        np.testing.assert_array_equal(torques[backend], controller.evaluate(context).u)
    assert relative_difference(torques["plant"], torques["compiled"]) < TOLERANCES["u"]
    outputs = {}
    for backend in ("plant", "compiled"):
        estimator = LinkDerivativeEstimator(arm, springs, backend=backend)
        context = estimator.CreateDefaultContext()
        estimator.get_link_state_input_port().FixValue(context, np.r_[q, v])
        estimator.get_motor_state_input_port().FixValue(context, np.r_[theta, theta_dot])
        outputs[backend] = (
            estimator.get_link_acceleration_output_port().Eval(context).copy(),
            estimator.get_link_jerk_output_port().Eval(context).copy(),
        )
    assert relative_difference(outputs["plant"][0], outputs["compiled"][0]) < 1e-12
    assert relative_difference(outputs["plant"][1], outputs["compiled"][1]) < 1e-9


def test_kernel_cache_is_keyed_on_the_modules_it_calls():
    """An edit of the chain, linalg or spring kernels must recompile the cached ESP kernels too."""
    import hashlib

    from seds_drake.kernels import chain, springs

    digest = hashlib.sha256()
    for module in (chain, linalg, springs):
        with open(module.__file__, "rb") as source:
            digest.update(source.read())
    cache_file = getattr(getattr(esp_kernels.law, "_cache", None), "_cache_file", None)
    if cache_file is None or not hasattr(cache_file, "_source_stamp"):
        pytest.skip("this numba keeps its cache differently")
    stamp = cache_file._source_stamp
    assert isinstance(stamp, tuple) and stamp[1] == digest.hexdigest()


def test_closed_loop_trajectories_agree():
    """Plant + PythonElasticDrive + sampled EspController (modal D): both backends, same motion."""
    from pydrake.systems.analysis import ResetIntegratorFromFlags
    from pydrake.systems.framework import DiagramBuilder
    from seds_drake.diagrams.arm import SinusoidJointReference, add_arm_plant
    from seds_drake.systems.elastic_joints import AddPythonElasticDrive
    from seds_drake.systems.esp_controller import AddEspController

    q0 = np.deg2rad([10.0, 30.0, -10.0, 60.0, 10.0])
    trajectories = {}
    for backend in ("plant", "compiled"):
        builder = DiagramBuilder()
        arm = add_arm_plant(builder, n_dof=5)
        joints = AddPythonElasticDrive(builder, arm)
        controller = AddEspController(
            builder, arm, joints, mode="tracking", control_period=1e-3, backend=backend
        )
        reference = builder.AddSystem(SinusoidJointReference(q0, np.full(5, 0.1), 0.7))
        for order, name in enumerate(REFERENCE_PORTS):
            builder.Connect(
                reference.get_output_port_by_order(order), controller.GetInputPort(name)
            )
        simulator = Simulator(builder.Build())
        context = simulator.get_mutable_context()
        plant_context = arm.plant.GetMyMutableContextFromRoot(context)
        arm.plant.SetPositions(plant_context, q0)
        arm.plant.SetVelocities(plant_context, reference.value(0.0, 1))
        joints.set_motor_state(
            joints.GetMyMutableContextFromRoot(context),
            joints.equilibrium_motor_position(arm.plant, q0),
        )
        ResetIntegratorFromFlags(simulator, "runge_kutta3", 1e-3)
        simulator.get_mutable_integrator().set_fixed_step_mode(True)
        simulator.Initialize()
        qs = []
        for t in np.arange(0.02, 0.3 + 1e-9, 0.02):
            simulator.AdvanceTo(t)
            qs.append(arm.plant.GetPositions(plant_context).copy())
        trajectories[backend] = np.array(qs)
    # The arm moves by ~0.1 rad; the backends' round-off stays far below the
    # integrator's error (~1e-6 rad at this step).
    assert np.abs(trajectories["plant"] - q0).max() > 0.01
    difference = np.abs(trajectories["compiled"] - trajectories["plant"]).max()
    print(f"closed loop, 0.3 s: the backends' link angles differ by {difference:.1e} rad")
    np.testing.assert_allclose(trajectories["compiled"], trajectories["plant"], rtol=0, atol=1e-9)


def test_controller_input_gather_flags_each_input():
    rng = np.random.default_rng(5)
    inputs = [rng.normal(size=14), rng.normal(size=14), rng.normal(size=7)] + [
        rng.normal(size=7) for _ in range(4)
    ]
    expected_bits = [
        esp_kernels.BAD_LINK,
        esp_kernels.BAD_MOTOR,
        esp_kernels.BAD_POSITION,
        1,
        2,
        4,
        8,
    ]
    kernel = KERNELS["esp.gather_references"]
    for gather in (kernel.compiled, kernel.python):
        references = np.empty((4, 7))
        assert gather(*inputs, references) == 0
        np.testing.assert_array_equal(references, np.array(inputs[3:]))
        for index, bit in enumerate(expected_bits):
            bad = [value.copy() for value in inputs]
            bad[index][3] = np.nan if index % 2 else np.inf
            assert gather(*bad, references) == bit
