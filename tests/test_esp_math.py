"""ESP math (seds_drake.control.esp) against independent computations.

- q'' against the plant's own forward dynamics with the spring torque applied;
- q''' and n'' against central differences along the state's time derivative
  (d/dt F(x(t)) = dF/dx x'), of those forward dynamics and of an exact n';
- n' against forward-mode AutoDiff of n on a MultibodyPlant<AutoDiffXd>
  (one derivative direction, a different polarization identity), with a
  constant diagonal and with the modal damping D(q);
- the modal D(q) against closed forms and scipy's matrix square root, and
  its time derivative from the Sylvester equation of D M^-1 D = 4 zeta^2 K
  with the exact M' from AutoDiff;
- eta', A', a' against central differences of eta, A, a along the motion;
- the linear-spring closed forms of docs/design/esp.md.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from seds_drake.diagrams.arm import make_arm_plant

from seds_drake.arm.springs import LinearSpring, default_joint_springs
from seds_drake.control.esp import ElasticArmModel, EspLaw, ModalDamping, equilibrium_motor_position
from seds_drake.core import constants

N = 7


@pytest.fixture(scope="module")
def arm():
    return make_arm_plant(N)


@pytest.fixture(scope="module")
def springs():
    return default_joint_springs(N)


def random_state(seed):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-0.6, 0.6, N) + np.deg2rad([0, 30, 0, 60, 0, 0, 0])
    v = rng.uniform(-1.0, 1.0, N)
    theta = q + rng.uniform(-0.08, 0.08, N)
    theta_dot = v + rng.uniform(-1.0, 1.0, N)
    q_d = q + rng.uniform(-0.05, 0.05, N)
    refs = rng.uniform(-1.0, 1.0, (4, N)) * np.array([[1.0], [3.0], [10.0], [30.0]])
    return q, v, theta, theta_dot, q_d, refs


class ForwardDynamics:
    """q'' = f(q, v, theta) from the plant's own time derivatives with actuation psi."""

    def __init__(self, arm, springs):
        self.plant = arm[0].plant
        self.context = self.plant.CreateDefaultContext()
        self.springs = springs
        self.port = self.plant.get_actuation_input_port()

    def __call__(self, q, v, theta):
        self.plant.SetPositionsAndVelocities(self.context, np.r_[q, v])
        self.port.FixValue(self.context, self.springs.torque(theta - q))
        return self.plant.EvalTimeDerivatives(self.context).CopyToVector()[N:]


def sqrtm_modal_damping(m, damping):
    """2 zeta M^1/2 (M^-1/2 K M^-1/2)^1/2 M^1/2 with scipy's matrix square root."""
    root = np.real(scipy.linalg.sqrtm(m))
    root_inv = np.linalg.inv(root)
    inner = np.real(scipy.linalg.sqrtm(root_inv @ np.diag(damping.stiffness) @ root_inv))
    return 2.0 * damping.ratio * root @ inner @ root


class AutoDiffN:
    """n (2.4) and its exact time derivative n' with forward-mode AutoDiff.

    ``damping`` is a constant diagonal or a ModalDamping; for the latter D
    comes from scipy's matrix square root and D' from the Sylvester equation
    (D M^-1) D' + D' (M^-1 D) = D M^-1 M' M^-1 D (the derivative of
    D M^-1 D = 4 zeta^2 K), with M' exact from AutoDiff.
    """

    def __init__(self, arm, damping):
        self.plant = arm[0].plant.ToAutoDiffXd()
        self.context = self.plant.CreateDefaultContext()
        self.damping = damping

    def _bias(self, v):
        self.plant.SetVelocities(self.context, v)
        return np.array(self.plant.CalcBiasTerm(self.context), copy=True)

    def _damping(self, m_ad):
        """D and D' along the motion."""
        if not isinstance(self.damping, ModalDamping):
            d = np.diag(self.damping)
            return d, np.zeros_like(d)
        flat = m_ad.reshape(-1)
        m = ExtractValue(flat).reshape(N, N)
        m_dot = ExtractGradient(flat).reshape(N, N)
        d = sqrtm_modal_damping(m, self.damping)
        a = d @ np.linalg.inv(m)
        return d, scipy.linalg.solve_sylvester(a, a.T, a @ m_dot @ a.T)

    def __call__(self, q, v, q_ddot, refs):
        """Returns n and n' for the motion (q, v, q'') and references (q_d', ..., q_d'''')."""
        q_ad = _seeded(q, v)
        v_ad = _seeded(v, q_ddot)
        qd1 = _seeded(refs[0], refs[1])
        qd2 = _seeded(refs[1], refs[2])
        self.plant.SetPositions(self.context, q_ad)
        m = self.plant.CalcMassMatrix(self.context)
        g = -self.plant.CalcGravityGeneralizedForces(self.context)
        # C(q,v) w = 1/2 [c(v + w) - c(v) - c(w)]: the other polarization identity.
        coriolis = 0.5 * (self._bias(v_ad + qd1) - self._bias(v_ad) - self._bias(qd1))
        rest = g + m @ qd2 + coriolis
        d, d_dot = self._damping(m)
        error, error_dot = v - refs[0], q_ddot - refs[1]
        n = ExtractValue(rest)[:, 0] - d @ error
        n_dot = ExtractGradient(rest)[:, 0] - d_dot @ error - d @ error_dot
        return n, n_dot


def _seeded(value, rate):
    """AutoDiff vector of shape (n,) with one derivative direction: value and its rate."""
    return InitializeAutoDiff(value, rate[:, None]).reshape(-1)


@pytest.mark.parametrize("seed", [0, 1])
def test_link_acceleration_matches_plant_and_jerk_matches_finite_difference(arm, springs, seed):
    q, v, theta, theta_dot, _, _ = random_state(seed)
    model = ElasticArmModel(arm[0].plant, springs)
    fd = ForwardDynamics(arm, springs)
    q_ddot, q_dddot = model.link_acceleration_and_jerk(q, v, theta, theta_dot)
    np.testing.assert_allclose(q_ddot, fd(q, v, theta), rtol=1e-10, atol=1e-10)
    d = 1e-5
    jerk_fd = (
        fd(q + d * v, v + d * q_ddot, theta + d * theta_dot)
        - fd(q - d * v, v - d * q_ddot, theta - d * theta_dot)
    ) / (2 * d)
    np.testing.assert_allclose(q_dddot, jerk_fd, rtol=1e-5, atol=1e-5 * np.abs(jerk_fd).max())


@pytest.mark.parametrize("modal", [False, True])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_n_and_derivatives_against_autodiff_and_finite_differences(arm, springs, seed, modal):
    q, v, theta, theta_dot, _, refs = random_state(seed)
    damping = (
        ModalDamping.for_springs(springs, constants.ESP_LINK_DAMPING_RATIO)
        if modal
        else constants.ESP_LINK_DAMPING_NMS_PER_RAD
    )
    model = ElasticArmModel(arm[0].plant, springs)
    fd = ForwardDynamics(arm, springs)
    exact = AutoDiffN(arm, damping)
    n, n_dot, n_ddot = model.n_and_derivatives(q, v, theta, theta_dot, refs, damping)
    q_ddot = fd(q, v, theta)
    n_ad, n_dot_ad = exact(q, v, q_ddot, refs)
    np.testing.assert_allclose(n, n_ad, rtol=1e-12, atol=1e-12)
    scale = np.abs(n_dot_ad).max()
    # The stencil's O(h^2) error (it shrinks 100x per 10x smaller h) carries
    # n''', which D(q) makes larger: the fast link modes' rates enter it.
    rtol = 2e-5 if modal else 1e-6
    np.testing.assert_allclose(n_dot, n_dot_ad, rtol=rtol, atol=1e-7 * scale)

    # n'' = d/dt n'(x(t)): central difference of the exact n' along x'.
    def n_dot_at(s):
        qs, vs, ths = q + s * v, v + s * q_ddot, theta + s * theta_dot
        refs_s = refs + s * np.vstack([refs[1:], np.zeros((1, N))])
        return exact(qs, vs, fd(qs, vs, ths), refs_s)[1]

    d = 1e-5
    n_ddot_fd = (n_dot_at(d) - n_dot_at(-d)) / (2 * d)
    scale = np.abs(n_ddot_fd).max()
    np.testing.assert_allclose(n_ddot, n_ddot_fd, rtol=1e-5, atol=1e-6 * scale)


@pytest.mark.parametrize("mode", ["tracking", "velocity"])
@pytest.mark.parametrize("linear", [False, True])
def test_eta_A_a_derivatives_against_finite_differences(arm, springs, mode, linear):
    q, v, theta, theta_dot, q_d, refs = random_state(5)
    springs = default_joint_springs(N, linear=linear)
    model = ElasticArmModel(arm[0].plant, springs)
    law = EspLaw(
        model,
        constants.MOTOR_INERTIA_KGM2,
        constants.ESP_LINK_DAMPING_NMS_PER_RAD,
        constants.ESP_KP_NM_PER_RAD,
        constants.ESP_KD_NMS_PER_RAD,
        mode=mode,
    )
    terms = law.evaluate(q, v, theta, theta_dot, q_d, refs)

    def at(s):
        refs_s = refs + s * np.vstack([refs[1:], np.zeros((1, N))])
        return law.evaluate(
            q + s * v,
            v + s * terms.q_ddot,
            theta + s * theta_dot,
            theta_dot,
            q_d + s * refs[0],
            refs_s,
        )

    d = 1e-5
    plus, minus = at(d), at(-d)
    for name, rate in [("a", "a_dot"), ("A", "A_dot")]:
        fd = (getattr(plus, name) - getattr(minus, name)) / (2 * d)
        scale = max(np.abs(fd).max(), 1e-3)
        np.testing.assert_allclose(getattr(terms, rate), fd, rtol=1e-4, atol=1e-5 * scale)
    if mode == "tracking":
        # In velocity mode q~ is reset to 0 at every instant, so eta' (which
        # carries q~' = q' - q_d') is not d/dt of the reset eta.
        fd = (plus.eta - minus.eta) / (2 * d)
        np.testing.assert_allclose(terms.eta_dot, fd, rtol=1e-4, atol=1e-6 * np.abs(fd).max())
    # theta' = A eta' + a, (2.5), by construction of eta'.
    np.testing.assert_allclose(terms.A * terms.eta_dot + terms.a, theta_dot, atol=1e-9)
    if linear:
        k = springs.stiffness
        # docs/design/esp.md: A = I, a = q_d' + K^-1 n', a' = q_d'' + K^-1 n'',
        # u = B a' + n - K_D eta' - K_P eta.
        np.testing.assert_allclose(terms.A, 1.0)
        np.testing.assert_allclose(terms.a, refs[0] + terms.n_dot / k, atol=1e-9)
        np.testing.assert_allclose(terms.a_dot, refs[1] + terms.n_ddot / k, atol=1e-8)
        u = law.motor_inertia * terms.a_dot + terms.n - law.kd * terms.eta_dot - law.kp * terms.eta
        np.testing.assert_allclose(terms.u, u, atol=1e-8)


def test_modal_damping_closed_forms(arm, springs):
    zeta = 0.7
    damping = ModalDamping.for_springs(springs, zeta)
    k = springs.stiffness_at(np.zeros(N))
    # A diagonal M: D = 2 zeta sqrt(m k), joint by joint.
    m_diag = np.linspace(0.001, 0.5, N)
    np.testing.assert_allclose(
        damping.matrix(np.diag(m_diag)), np.diag(2 * zeta * np.sqrt(m_diag * k))
    )
    plant, context = arm[0].plant, arm[0].plant.CreateDefaultContext()
    for seed in range(3):
        plant.SetPositions(context, random_state(seed)[0])
        m = plant.CalcMassMatrix(context)
        d = damping.matrix(m)
        # Symmetric positive definite, D M^-1 D = 4 zeta^2 K, and every mode gets the ratio zeta:
        # the eigenvalues of D M^-1 are 2 zeta omega_i, omega_i^2 those of M^-1 K.
        np.testing.assert_allclose(d, d.T, atol=1e-12 * np.abs(d).max())
        assert np.linalg.eigvalsh(d).min() > 0
        np.testing.assert_allclose(d @ np.linalg.solve(m, d), 4 * zeta**2 * np.diag(k), atol=1e-9)
        rates = np.sort(np.linalg.eigvals(d @ np.linalg.inv(m)).real)
        omega = np.sqrt(np.sort(np.linalg.eigvals(np.linalg.solve(m, np.diag(k))).real))
        np.testing.assert_allclose(rates, 2 * zeta * omega, rtol=1e-8)
        # Second implementation: M^1/2 (M^-1/2 K M^-1/2)^1/2 M^1/2 with scipy's sqrtm.
        exact = sqrtm_modal_damping(m, damping)
        np.testing.assert_allclose(d, exact, rtol=1e-9, atol=1e-11 * np.abs(d).max())
    with pytest.raises(ValueError, match="damping ratio"):
        ModalDamping(0.0, k)
    with pytest.raises(ValueError, match="stiffness"):
        ModalDamping(0.7, np.r_[k[:-1], -1.0])
    with pytest.raises(ValueError, match="shape"):
        damping.matrix(np.eye(N - 1))
    with pytest.raises(ValueError, match="positive definite"):
        damping.matrix(-np.eye(N))
    with pytest.raises(ValueError, match="ModalDamping is for 5 joints"):
        EspLaw(ElasticArmModel(plant, springs), 0.1, ModalDamping(0.7, k[:5]), 1.0, 1.0)


def test_modal_damping_bounds_the_rate_a_sampled_controller_must_follow(arm):
    """The shoulder near q_2 = 90 deg: a constant diagonal D damps a light mode at ~4500 1/s,
    beyond the 2/T = 2000 1/s that explicit 1 kHz sampling can follow; the modal D stays
    at 2 zeta omega."""
    arm5 = make_arm_plant(5)
    plant, context = arm5[0].plant, arm5[0].plant.CreateDefaultContext()
    plant.SetPositions(context, [-1.17, 1.48, 0.3, 2.17, 0.0])
    m = plant.CalcMassMatrix(context)
    diagonal = np.diag(constants.ESP_LINK_DAMPING_NMS_PER_RAD[:5])
    modal = ModalDamping.for_springs(default_joint_springs(5), constants.ESP_LINK_DAMPING_RATIO)
    rate = {
        name: np.linalg.eigvals(d @ np.linalg.inv(m)).real.max()
        for name, d in (("diagonal", diagonal), ("modal", modal.matrix(m)))
    }
    assert rate["diagonal"] * 1e-3 > 2.0
    assert rate["modal"] * 1e-3 < 1.0


def test_equilibrium_motor_position_closed_form(arm, springs):
    model = ElasticArmModel(arm[0].plant, springs)
    q = np.deg2rad([10, 30, -20, 60, 10, 20, -10])
    theta = equilibrium_motor_position(model, q)
    # At rest the spring carries exactly the plant's gravity torque.
    plant, context = arm[0].plant, arm[0].plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    np.testing.assert_allclose(
        springs.torque(theta - q), -plant.CalcGravityGeneralizedForces(context), atol=1e-12
    )
    q_ddot, _ = model.link_acceleration_and_jerk(q, np.zeros(N), theta, np.zeros(N))
    np.testing.assert_allclose(q_ddot, 0.0, atol=1e-10)


def test_bad_inputs(arm, springs):
    plant = arm[0].plant
    model = ElasticArmModel(plant, springs)
    with pytest.raises(ValueError, match="springs has 5 joints"):
        ElasticArmModel(plant, default_joint_springs(5))
    with pytest.raises(ValueError, match="step"):
        ElasticArmModel(plant, springs, step=0.0)
    with pytest.raises(ValueError, match="motor inertia"):
        EspLaw(model, np.r_[constants.MOTOR_INERTIA_KGM2[:6], 0.0], 1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="mode"):
        EspLaw(model, 0.1, 1.0, 1.0, 1.0, mode="position")
    with pytest.raises(ValueError, match="K_P"):
        EspLaw(model, 0.1, 1.0, -1.0, 1.0)
    law = EspLaw(model, 0.1, 1.0, 1.0, 1.0, mode="tracking")
    q, v, theta, theta_dot, q_d, refs = random_state(0)
    with pytest.raises(ValueError, match="references"):
        law.evaluate(q, v, theta, theta_dot, q_d, refs[:, :5])
    with pytest.raises(ValueError, match="link velocity"):
        law.evaluate(q, np.full(N, np.nan), theta, theta_dot, q_d, refs)
    with pytest.raises(ValueError, match="q_d"):
        law.evaluate(q, v, theta, theta_dot, None, refs)
    with pytest.raises(ValueError, match="finite"):
        model.n_and_derivatives(q, v, theta, theta_dot, refs * np.inf, 1.0)
    with pytest.raises(ValueError):
        LinearSpring([1.0, -2.0])
