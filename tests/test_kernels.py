"""Every compiled kernel of seds_drake.kernels against an independent reference.

The registry (:func:`seds_drake.kernels.all_kernels`) lists every kernel;
each has one case below that runs the compiled kernel on sample inputs and
compares it with an implementation that does not share its code: the
chain's numpy references (6x6 spatial algebra), numpy and LAPACK for the
small linear algebra, the JointSprings / MotorFriction numpy formulas,
``TcpKinematics._serial_numpy``, ``reference_mapping._map_numpy``,
the batched numpy SEDS recursion of ``tests/seds_reference.py`` (and the
speed limit's numpy composition on it),
QuatDS's batched numpy path, and the ESP plant
backend (pydrake calls).  The tolerances are round-off levels (the ESP
ones are those of test_esp_compiled.py), which a wrong formula, index or
sign would exceed by orders of magnitude.  Also: a kernel without a case
fails, and the numba cache of a kernel that inlines kernels of other files
is keyed on those files.
"""

from __future__ import annotations

import sys
import types
from collections.abc import Callable
from functools import cached_property
from types import ModuleType

import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.multibody.tree import JacobianWrtVariable
from scipy.linalg import expm
from seds_drake.diagrams.arm import make_arm_plant
from seds_reference import seds_derivatives

from seds_drake import kernels
from seds_drake.arm import kinematics
from seds_drake.arm.dynamics import ChainDynamics
from seds_drake.arm.kinematics import TcpKinematics
from seds_drake.arm.springs import JointSprings, MotorFriction, default_joint_springs
from seds_drake.control import reference_mapping as rm
from seds_drake.control.esp import DEFAULT_STEP_S, ElasticArmModel, EspLaw, ModalDamping
from seds_drake.control.esp.damping import damping_arguments
from seds_drake.control.esp.plant_backend import PlantBackend
from seds_drake.core import constants
from seds_drake.core import quaternion as Q
from seds_drake.ds.quatds import QuatDS
from seds_drake.ds.seds import random_stable_seds
from seds_drake.ds.speed_limit import joint_speed_limited_references, time_scaled_derivatives
from seds_drake.kernels import Kernel
from seds_drake.kernels import esp as esp_kernels
from seds_drake.kernels.chain import (
    PARAM_COLUMNS,
    bias_term_numpy,
    gravity_numpy,
    inverse_dynamics_numpy,
    mass_matrix_numpy,
)

KERNELS = kernels.all_kernels()

#: Largest |compiled - plant backend| / max|plant backend| per ESP quantity (test_esp_compiled).
ESP_TOLERANCES = {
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


def rel(actual, expected) -> float:
    """max |actual - expected| relative to max |expected| (absolute where that is 0)."""
    actual, expected = np.asarray(actual), np.asarray(expected)
    scale = np.abs(expected).max()
    difference = np.abs(actual - expected).max()
    return difference / scale if scale > 0.0 else difference


def skew(x: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -x[2], x[1]], [x[2], 0.0, -x[0]], [-x[1], x[0], 0.0]])


class Samples:
    """Sample inputs shared by the cases, built on first use."""

    @cached_property
    def arm(self):
        return make_arm_plant(7)[0]

    @cached_property
    def packed(self):
        return ChainDynamics(self.arm.plant).packed()

    @cached_property
    def n(self) -> int:
        return self.arm.plant.num_velocities()

    def states(self, count: int = 4, seed: int = 0):
        """Link states (q, v, vdot) of the arm within its joint limits."""
        plant = self.arm.plant
        rng = np.random.default_rng(seed)
        low, high = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
        return [
            (rng.uniform(low, high), rng.normal(0.0, 1.5, self.n), rng.normal(0.0, 2.0, self.n))
            for _ in range(count)
        ]

    @cached_property
    def springs(self) -> JointSprings:
        """Progressive springs on the even joints, linear springs on the odd ones."""
        springs = default_joint_springs(self.n)
        progression = np.where(np.arange(self.n) % 2 == 0, springs.progression, 0.0)
        return JointSprings(springs.stiffness, progression)

    def esp_states(self, count: int = 3):
        """Link and motor state, position reference and q_d' ... q_d'''' (test_esp_compiled)."""
        out = []
        for seed in range(count):
            rng = np.random.default_rng(seed)
            q = rng.uniform(-1.0, 1.0, self.n) + np.deg2rad([0, 30, 0, 60, 0, 0, 0])
            v = rng.uniform(-1.5, 1.5, self.n)
            theta = q + rng.uniform(-0.1, 0.1, self.n)
            theta_dot = v + rng.uniform(-1.5, 1.5, self.n)
            q_d = q + rng.uniform(-0.05, 0.05, self.n)
            refs = rng.uniform(-1.0, 1.0, (4, self.n)) * np.array([[1.0], [3.0], [10.0], [30.0]])
            out.append((q, v, theta, theta_dot, q_d, refs))
        return out

    @cached_property
    def dampings(self):
        """A constant diagonal D and the modal D(q) (the kernels' damping arguments too)."""
        modal = ModalDamping.for_springs(self.springs, constants.ESP_LINK_DAMPING_RATIO)
        return (constants.ESP_LINK_DAMPING_NMS_PER_RAD[: self.n], modal)

    @cached_property
    def plant_backend(self) -> PlantBackend:
        return PlantBackend(self.arm.plant, self.springs, DEFAULT_STEP_S)

    @cached_property
    def quatds(self) -> QuatDS:
        """QuatDS fitted to geodesics decaying into an attractor (test_quatds's system)."""
        rng = np.random.default_rng(0)
        att = Q.random_unit_quaternions(1, rng)[0]
        t = np.arange(0, 12.0, 0.01)
        demos = []
        for _ in range(4):
            axis = rng.normal(size=3)
            rv = np.exp(-t)[:, None] * rng.uniform(0.6, 2.5) * axis / np.linalg.norm(axis)
            demos.append((t, Q.multiply(att, Q.from_rotation_vector(rv))))
        return QuatDS(n_components=3).fit(demos)


@pytest.fixture(scope="module")
def samples() -> Samples:
    return Samples()


CASES: dict[str, Callable[[Kernel, Samples], None]] = {}


def case(*names: str):
    """Register the decorated function as the case of the kernels ``names``."""

    def register(function):
        for name in names:
            assert name not in CASES, name
            CASES[name] = function
        return function

    return register


# ------------------------------------------------------------------------------------ linalg


def spd_matrices(count: int = 3):
    rng = np.random.default_rng(4)
    for n in (1, 3, 7)[:count]:
        factor = rng.normal(size=(n, n))
        yield factor @ factor.T + 0.1 * np.eye(n)


@case("linalg.all_finite")
def _(kernel, samples):
    x = np.random.default_rng(1).normal(size=9)
    assert kernel.compiled(x)
    for bad in (np.nan, np.inf, -np.inf):
        for index in (0, 4, 8):
            y = x.copy()
            y[index] = bad
            assert not kernel.compiled(y)


@case("linalg.product", "linalg.product_tn", "linalg.product_nt")
def _(kernel, samples):
    rng = np.random.default_rng(11)
    for r, p, c in ((1, 1, 1), (3, 3, 3), (2, 5, 4), (6, 7, 3)):
        a, b = rng.normal(size=(r, p)), rng.normal(size=(p, c))
        args = {
            "linalg.product": (a, b),
            "linalg.product_tn": (a.T.copy(), b),
            "linalg.product_nt": (a, b.T.copy()),
        }[kernel.name]
        out = np.full((r, c), np.nan)
        kernel.compiled(*args, out)
        np.testing.assert_allclose(out, a @ b, rtol=1e-13, atol=1e-14)


@case("linalg.cholesky")
def _(kernel, samples):
    for m in spd_matrices():
        upper = np.full(m.shape, np.nan)
        assert kernel.compiled(m, upper)
        np.testing.assert_allclose(upper, np.linalg.cholesky(m).T, rtol=1e-12, atol=1e-14)
        assert not kernel.compiled(-m, upper)
        not_finite = m.copy()
        not_finite[0, 0] = np.nan
        assert not kernel.compiled(not_finite, upper)


@case("linalg.cholesky_solve")
def _(kernel, samples):
    b = np.random.default_rng(2).normal(size=7)
    for m in spd_matrices():
        n = m.shape[0]
        x = np.empty(n)
        kernel.compiled(np.linalg.cholesky(m).T.copy(), b[:n], x)
        np.testing.assert_allclose(x, np.linalg.solve(m, b[:n]), rtol=1e-10, atol=1e-12)


@case("linalg.congruence")
def _(kernel, samples):
    rng = np.random.default_rng(3)
    for m in spd_matrices():
        n = m.shape[0]
        basis = np.linalg.qr(rng.normal(size=(n, n)))[0]
        out = np.empty((n, n))
        kernel.compiled(m, basis, out)
        assert rel(out, basis.T @ m @ basis) < 1e-13
        np.testing.assert_array_equal(out, out.T)


@case("linalg.rotate")
def _(kernel, samples):
    # One rotation zeroes a_pq and keeps V a V^T (an orthogonal similarity).
    for m in spd_matrices():
        n = m.shape[0]
        if n < 2:
            continue
        a, vectors = m.copy(), np.eye(n)
        kernel.compiled(a, vectors, 0, n - 1)
        assert a[0, n - 1] == 0.0 and a[n - 1, 0] == 0.0
        np.testing.assert_allclose(vectors.T @ vectors, np.eye(n), atol=1e-15)
        assert rel(vectors @ a @ vectors.T, m) < 1e-14
        expected = np.linalg.eigvalsh(m[np.ix_([0, n - 1], [0, n - 1])])
        np.testing.assert_allclose(np.sort(a[[0, n - 1], [0, n - 1]]), expected, rtol=1e-14)


@case("linalg.jacobi_eigen")
def _(kernel, samples):
    rng = np.random.default_rng(4)
    for m in spd_matrices():
        n = m.shape[0]
        values, vectors = kernel.compiled(m, np.eye(n))
        np.testing.assert_allclose(np.sort(values), np.linalg.eigvalsh(m), rtol=1e-12)
        np.testing.assert_allclose(vectors.T @ vectors, np.eye(n), atol=1e-14)
        np.testing.assert_allclose((vectors * values) @ vectors.T, m, rtol=0, atol=1e-13 * n)
        nearby = m + 1e-6 * np.diag(rng.uniform(size=n))
        warm_values, warm_vectors = kernel.compiled(nearby, vectors)
        np.testing.assert_allclose(np.sort(warm_values), np.linalg.eigvalsh(nearby), rtol=1e-12)
        np.testing.assert_allclose(
            (warm_vectors * warm_values) @ warm_vectors.T, nearby, rtol=0, atol=1e-13 * n
        )


@case("linalg.modal_damping")
def _(kernel, samples):
    damping = samples.dampings[1]
    chain = ChainDynamics(samples.arm.plant)
    rng = np.random.default_rng(6)
    for q, v, _ in samples.states(3):
        m = chain.mass_matrix(q)
        d, vectors = np.empty((7, 7)), np.empty((7, 7))
        assert kernel.compiled(m, damping._sqrt_k, 2.0 * damping.ratio, np.eye(7), d, vectors)
        assert rel(d, damping.matrix(m)) < 1e-12
        np.testing.assert_allclose(vectors.T @ vectors, np.eye(7), atol=1e-13)
        # From the eigenvectors of a nearby mass matrix (what the stencil's sides do).
        nearby = chain.mass_matrix(q + 1e-5 * v)
        near, _ = np.empty((7, 7)), np.empty((7, 7))
        assert kernel.compiled(nearby, damping._sqrt_k, 2.0 * damping.ratio, vectors, near, _)
        assert rel(near, damping.matrix(nearby)) < 1e-12
        # and from a random orthogonal basis
        basis = np.linalg.qr(rng.normal(size=(7, 7)))[0]
        assert kernel.compiled(m, damping._sqrt_k, 2.0 * damping.ratio, basis, near, _)
        assert rel(near, d) < 1e-12
    # Not positive definite: False.
    flipped = -chain.mass_matrix(samples.states(1)[0][0])
    d = np.empty((7, 7))
    assert not kernel.compiled(flipped, damping._sqrt_k, 1.0, np.eye(7), d, np.empty((7, 7)))


# ------------------------------------------------------------------------------------- chain


def numpy_rotations(params, dof, q) -> np.ndarray:
    """R_PM = R_PF exp(q [axis]x) of every joint, by the matrix exponential."""
    return np.array(
        [
            params[i, PARAM_COLUMNS["R_PF"]].reshape(3, 3)
            @ expm(q[dof[i]] * skew(params[i, PARAM_COLUMNS["axis"]]))
            for i in range(params.shape[0])
        ]
    )


@case("chain.joint_rotations")
def _(kernel, samples):
    params, dof, _ = samples.packed
    for q, _, _ in samples.states():
        expected = numpy_rotations(params, dof, q)
        np.testing.assert_allclose(kernel.compiled(params, dof, q), expected, rtol=0, atol=1e-14)


@case("chain.rnea")
def _(kernel, samples):
    params, dof, gravity = samples.packed
    for q, v, vdot in samples.states():
        R = numpy_rotations(params, dof, q)
        for flag in (False, True):
            expected = inverse_dynamics_numpy(params, dof, gravity, q, v, vdot, flag)
            assert rel(kernel.compiled(params, dof, gravity, R, v, vdot, flag), expected) < 1e-12


@case("chain.rnea_bilinear")
def _(kernel, samples):
    params, dof, gravity = samples.packed
    rng = np.random.default_rng(12)
    for q, v, vdot in samples.states():
        w = rng.normal(size=v.shape)
        R = numpy_rotations(params, dof, q)

        def rnea(x, a, q=q):
            return inverse_dynamics_numpy(params, dof, gravity, q, x, a, False)

        # The polarization of the quadratic velocity term, with M w' on top.
        expected = 0.25 * (rnea(v + w, 2.0 * vdot) - rnea(v - w, -2.0 * vdot))
        assert rel(kernel.compiled(params, dof, R, v, w, vdot), expected) < 1e-12
        # Symmetric in (v, w) without the acceleration; C(q, v) v at w = v.
        zero = np.zeros_like(v)
        vw = kernel.compiled(params, dof, R, v, w, zero)
        assert rel(kernel.compiled(params, dof, R, w, v, zero), vw) < 1e-13
        bias = bias_term_numpy(params, dof, q, v)
        assert rel(kernel.compiled(params, dof, R, v, v, zero), bias) < 1e-12

        def c(x, q=q):
            return bias_term_numpy(params, dof, q, x)

        # M w' + the symmetric bilinear form whose quadratic form is C(q, v) v.
        expected = mass_matrix_numpy(params, dof, q) @ vdot + 0.5 * (c(v + w) - c(v) - c(w))
        assert rel(kernel.compiled(params, dof, R, v, w, vdot), expected) < 1e-10


@case("chain.backward_pass")
def _(kernel, samples):
    # Random body forces through the 6x6 transforms of the numpy reference.
    from seds_drake.kernels.chain import _motion_subspace, _transforms

    params, dof, _ = samples.packed
    rng = np.random.default_rng(13)
    for q, _, vdot in samples.states(2):
        R = numpy_rotations(params, dof, q)
        forces = rng.normal(size=(params.shape[0], 6))
        X = _transforms(params, dof, q)
        expected = np.zeros(q.shape)
        f = [row.copy() for row in forces]
        for i in range(len(f) - 1, -1, -1):
            k = dof[i]
            expected[k] = _motion_subspace(params, i) @ f[i] + params[i, -1] * vdot[k]
            if i > 0:
                f[i - 1] = f[i - 1] + X[i].T @ f[i]
        tau = np.zeros(q.shape)
        kernel.compiled(params, dof, R, forces.copy(), vdot, tau)
        assert rel(tau, expected) < 1e-12


@case("chain.gravity_forces")
def _(kernel, samples):
    params, dof, gravity = samples.packed
    for q, _, _ in samples.states():
        R = numpy_rotations(params, dof, q)
        expected = gravity_numpy(params, dof, gravity, q)
        assert rel(kernel.compiled(params, dof, gravity, R), expected) < 1e-12


@case("chain._forces_and_torques")
def _(kernel, samples):
    f, tau = kernel.compiled(7, 9)
    assert f.shape == (7, 6) and tau.shape == (9,)
    np.testing.assert_array_equal(tau, 0.0)
    f[:] = 1.0  # the two do not overlap
    np.testing.assert_array_equal(tau, 0.0)


@case("chain.crba")
def _(kernel, samples):
    params, dof, _ = samples.packed
    for q, _, _ in samples.states():
        R = numpy_rotations(params, dof, q)
        expected = mass_matrix_numpy(params, dof, q)
        assert rel(kernel.compiled(params, dof, R, q.shape[0]), expected) < 1e-12


@case("chain.inverse_dynamics", "chain.checked_inverse_dynamics")
def _(kernel, samples):
    params, dof, gravity = samples.packed
    for q, v, vdot in samples.states():
        for flag in (False, True):
            expected = inverse_dynamics_numpy(params, dof, gravity, q, v, vdot, flag)
            assert rel(kernel.compiled(params, dof, gravity, q, v, vdot, flag), expected) < 1e-12
    if kernel.name.startswith("chain.checked"):
        for index, name in enumerate(("q", "v", "vdot")):
            args = [q.copy(), v.copy(), vdot.copy()]
            args[index][1] = np.nan
            with pytest.raises(ValueError, match=f"^{name} contains NaN or inf"):
                kernel.compiled(params, dof, gravity, *args, True)


@case("chain.mass_matrix", "chain.checked_mass_matrix")
def _(kernel, samples):
    params, dof, _ = samples.packed
    for q, _, _ in samples.states():
        assert rel(kernel.compiled(params, dof, q), mass_matrix_numpy(params, dof, q)) < 1e-12
    if kernel.name.startswith("chain.checked"):
        with pytest.raises(ValueError, match="^q contains NaN or inf"):
            kernel.compiled(params, dof, np.full(q.shape, np.inf))


@case("chain.bias_term", "chain.checked_bias_term")
def _(kernel, samples):
    params, dof, _ = samples.packed
    for q, v, _ in samples.states():
        assert rel(kernel.compiled(params, dof, q, v), bias_term_numpy(params, dof, q, v)) < 1e-12
    if kernel.name.startswith("chain.checked"):
        with pytest.raises(ValueError, match="^v contains NaN or inf"):
            kernel.compiled(params, dof, q, np.full(v.shape, np.nan))


@case("chain.gravity_term", "chain.checked_gravity_term")
def _(kernel, samples):
    params, dof, gravity = samples.packed
    for q, _, _ in samples.states():
        expected = gravity_numpy(params, dof, gravity, q)
        assert rel(kernel.compiled(params, dof, gravity, q), expected) < 1e-12
    if kernel.name.startswith("chain.checked"):
        with pytest.raises(ValueError, match="^q contains NaN or inf"):
            kernel.compiled(params, dof, gravity, np.full(q.shape, np.nan))


# ------------------------------------------------------------------------------ chain_timing

_LOOP_REFERENCES = {
    "chain_timing.gravity_loop": lambda p, d, g, q, v, a: gravity_numpy(p, d, g, q)[0],
    "chain_timing.mass_matrix_loop": lambda p, d, g, q, v, a: mass_matrix_numpy(p, d, q)[0, 0],
    "chain_timing.bias_term_loop": lambda p, d, g, q, v, a: bias_term_numpy(p, d, q, v)[0],
    "chain_timing.inverse_dynamics_loop": lambda p, d, g, q, v, a: inverse_dynamics_numpy(
        p, d, g, q, v, a, False
    )[0],
    "chain_timing.inverse_dynamics_gravity_loop": lambda p, d, g, q, v, a: inverse_dynamics_numpy(
        p, d, g, q, v, a, True
    )[0],
}


@case(*_LOOP_REFERENCES)
def _(kernel, samples):
    params, dof, gravity = samples.packed
    states = samples.states(6)
    Qs, Vs, As = (np.array(column) for column in zip(*states, strict=True))
    reference = _LOOP_REFERENCES[kernel.name]
    terms = [reference(params, dof, gravity, *state) for state in states]
    got = kernel.compiled(params, dof, gravity, Qs, Vs, As)
    assert abs(got - sum(terms)) <= 1e-12 * sum(abs(t) for t in terms)


# ----------------------------------------------------------------------------------- springs


@case("springs.spring_torque", "springs.spring_terms", "springs.spring_deflection")
def _(kernel, samples):
    springs = samples.springs
    k0, a, linear = springs.packed()
    rng = np.random.default_rng(6)
    for _ in range(4):
        phi = rng.uniform(-0.3, 0.3, springs.n)
        if kernel.name == "springs.spring_torque":
            x, expected = phi, springs.torque(phi)
        elif kernel.name == "springs.spring_terms":
            x, expected = phi, np.array(springs.evaluate(phi)).T
            np.testing.assert_allclose(expected[:, 2], springs.stiffness_slope(phi), rtol=1e-14)
        else:
            x = springs.torque(phi)
            expected = springs.deflection(x)
        got = np.array([kernel.compiled(k0[i], a[i], linear[i], x[i]) for i in range(springs.n)])
        np.testing.assert_allclose(got, expected, rtol=1e-13, atol=1e-15)


@case("springs.joint_spring_torques")
def _(kernel, samples):
    springs = samples.springs
    rng = np.random.default_rng(7)
    state, link = rng.uniform(-0.5, 0.5, 14), rng.uniform(-0.5, 0.5, 14)
    out = np.empty(7)
    assert kernel.compiled(*springs.packed(), state, link, out)
    np.testing.assert_allclose(out, springs.torque(state[:7] - link[:7]), rtol=1e-13, atol=1e-13)
    before = out.copy()
    link[9] = np.nan  # a velocity: all of link_state is checked
    assert not kernel.compiled(*springs.packed(), state, link, out)
    np.testing.assert_array_equal(out, before)


@case("springs.motor_derivatives")
def _(kernel, samples):
    rng = np.random.default_rng(8)
    state, u, psi = rng.uniform(-0.5, 0.5, 14), rng.uniform(-20, 20, 7), rng.uniform(-20, 20, 7)
    inertia = constants.MOTOR_INERTIA_KGM2
    friction = MotorFriction(
        constants.MOTOR_VISCOUS_FRICTION_NMS_PER_RAD, np.linspace(0.1, 0.7, 7), smoothing=0.05
    )
    for with_friction in (False, True):
        out = np.empty(14)
        kernel.compiled(
            state,
            u,
            psi,
            inertia,
            with_friction,
            friction.viscous,
            friction.coulomb,
            friction.smoothing,
            out,
        )
        torque = u - psi - (friction.torque(state[7:]) if with_friction else 0.0)
        np.testing.assert_allclose(out, np.r_[state[7:], torque / inertia], rtol=1e-14, atol=1e-12)


# -------------------------------------------------------------------------------- kinematics


@case("kinematics.serial_derivatives")
def _(kernel, samples):
    kin = TcpKinematics(samples.arm.plant, samples.arm.tcp_frame)
    rng = np.random.default_rng(4)
    for K in range(4):
        q, *rates = rng.uniform(-2.0, 2.0, (4, samples.n))
        J0 = kin.jacobian(q)
        packed_rates = np.array(rates[:K]) if K else np.zeros((1, samples.n))
        got = kernel.compiled(J0, kin._chain_array, packed_rates, K, kinematics._BINOM)
        expected = kin._serial_numpy(q, rates[:K])
        assert got.shape == (K + 1, 6, samples.n)
        for k in range(K + 1):
            np.testing.assert_allclose(got[k], expected[k], rtol=0, atol=1e-12)


@case("kinematics.tcp_kinematics", "kinematics.tcp_from_rotations")
def _(kernel, samples):
    plant, frame = samples.arm.plant, samples.arm.tcp_frame
    params, dof, R_LT, p_LT = kinematics.compiled_pose_arguments(plant, frame)
    context = plant.CreateDefaultContext()
    for q, _, _ in samples.states(6, seed=11):
        J = np.empty((6, samples.n))
        p = np.empty(3)
        R = np.empty((3, 3))
        if kernel.name.endswith("tcp_from_rotations"):
            # From the chain's rotations: tcp_kinematics' result bit for bit.
            from seds_drake.kernels import chain
            from seds_drake.kernels.kinematics import tcp_kinematics

            kernel.compiled(params, dof, chain.joint_rotations(params, dof, q), R_LT, p_LT, J, p, R)
            J2, p2, R2 = np.empty_like(J), np.empty(3), np.empty((3, 3))
            tcp_kinematics(params, dof, q, R_LT, p_LT, J2, p2, R2)
            for a, b in ((J, J2), (p, p2), (R, R2)):
                np.testing.assert_array_equal(a, b)
        else:
            kernel.compiled(params, dof, q, R_LT, p_LT, J, p, R)
        plant.SetPositions(context, q)
        X = frame.CalcPoseInWorld(context)
        np.testing.assert_allclose(p, X.translation(), rtol=0, atol=1e-15)
        np.testing.assert_allclose(R, X.rotation().matrix(), rtol=0, atol=1e-15)
        world = plant.world_frame()
        expected = plant.CalcJacobianSpatialVelocity(
            context, JacobianWrtVariable.kV, frame, np.zeros(3), world, world
        )
        np.testing.assert_allclose(J, expected, rtol=0, atol=1e-15)


@case("kinematics.rotation_to_quaternion")
def _(kernel, samples):
    # Random rotations plus the branches of the trace test (w, x, y, z largest).
    angles = np.random.default_rng(12).normal(0, 2, (20, 3))
    rotations = [RotationMatrix(RollPitchYaw(r)) for r in angles]
    rotations += [RotationMatrix(Quaternion(w)) for w in np.eye(4)]
    for rotation in rotations:
        out = np.empty(4)
        kernel.compiled(rotation.matrix(), out)
        expected = rotation.ToQuaternion().wxyz()
        expected = expected if expected[0] >= 0 else -expected
        np.testing.assert_allclose(out, expected, rtol=0, atol=1e-15)
        assert out[0] >= 0.0


# ----------------------------------------------------------------------------------- mapping


def jacobian_stack(n: int = 7):
    """``[J, J', J'', J''']`` of a 6 x n spatial Jacobian, random; the task rows are 3..5."""
    rng = np.random.default_rng(9)
    return rng.standard_normal((4, 6, n)), rng.standard_normal((4, 3)), rng.standard_normal((4, n))


@case("mapping.dls_inverse_derivatives")
def _(kernel, samples):
    J, _, _ = jacobian_stack()
    for order in range(1, 5):
        for epsilon in (1e-4, 1e-10):
            got = kernel.compiled(J, 3, 3, order, epsilon, rm._BINOM)
            expected = rm._pinv_derivatives_numpy(list(J[:order, 3:]), epsilon)
            scale = max(1.0, max(np.abs(e).max() for e in expected))
            np.testing.assert_allclose(got, np.array(expected), rtol=0, atol=1e-12 * scale)


@case("mapping.map_references")
def _(kernel, samples):
    J, x, null = jacobian_stack()
    weights = np.linspace(0.05, 1.0, 7)
    for order in range(1, 5):
        for form in rm.FORMS:
            for with_null in (False, True):
                for weighted in (False, True):
                    got = kernel.compiled(
                        J[:order],
                        3,
                        x[:order],
                        null[:order],
                        with_null,
                        1e-4,
                        form == "derivative",
                        rm._BINOM,
                        weights if weighted else np.ones(7),
                        weighted,
                    )
                    expected = rm._map_numpy(
                        list(J[:order, 3:]),
                        list(x[:order]),
                        list(null[:order]) if with_null else None,
                        1e-4,
                        form,
                        weights if weighted else None,
                    )
                    scale = max(1.0, max(np.abs(e).max() for e in expected))
                    np.testing.assert_allclose(got, np.array(expected), rtol=0, atol=1e-11 * scale)


# -------------------------------------------------------------------------------------- seds


@case("seds.point_derivatives", "seds.point_derivatives_with_buffers", "seds.batch_derivatives")
def _(kernel, samples):
    for K, d in ((1, 2), (5, 3), (15, 3)):
        model = random_stable_seds(K, d, rng=K)
        X = np.random.default_rng(5).uniform(-2.0, 2.0, size=(12, d))
        for order in range(1, 5):
            expected = seds_derivatives(model, X, order, 0.8)
            got = np.empty_like(expected)
            if kernel.name == "seds.batch_derivatives":
                rows = np.empty((len(X), order, d))
                kernel.compiled(X, order, 0.8, *model._kernel_args, rows)
                got[:] = rows.transpose(1, 0, 2)
            for i, x in enumerate(X if kernel.name != "seds.batch_derivatives" else ()):
                out = np.empty((order, d))
                if kernel.name == "seds.point_derivatives":
                    kernel.compiled(x, order, 0.8, *model._kernel_args, out)
                else:
                    buffers = [np.empty(s) for s in ((K, d), (K, d), (K,))]
                    buffers += [np.empty((order, K)) for _ in range(3)]
                    buffers += [np.empty((order, K, d)) for _ in range(2)]
                    kernel.compiled(x, order, 0.8, *model._kernel_args, out, *buffers)
                got[:, i] = out
            scale = np.abs(expected).max(axis=(1, 2))
            assert np.all(np.abs(got - expected).max(axis=(1, 2)) <= 1e-12 * scale), (K, d, order)


@case("speed_limit.point_derivatives", "speed_limit.time_scaling")
def _(kernel, samples):
    # the reference: speed_limit.time_scaled_derivatives on the numpy SEDS recursion
    for K, d in ((1, 2), (5, 3), (15, 3)):
        model = random_stable_seds(K, d, rng=K)
        X = np.random.default_rng(6).uniform(-2.0, 2.0, size=(12, d))
        v_max = 0.5 * np.median(np.linalg.norm(seds_derivatives(model, X, 1, 0.8)[0], axis=1))
        for limit in (v_max, np.inf):
            for order in range(1, 5):
                flow = seds_derivatives(model, X, order, 0.8)
                expected = time_scaled_derivatives(flow, limit)
                got = np.empty_like(expected)
                for i, x in enumerate(X):
                    out = np.empty((order, d))
                    if kernel.name == "speed_limit.point_derivatives":
                        kernel.compiled(x, order, 0.8, limit, *model._kernel_args, out)
                    else:
                        kernel.compiled(flow[:, i].copy(), order, limit, out)
                    got[:, i] = out
                scale = np.abs(expected).max(axis=(1, 2))
                error = np.abs(got - expected).max(axis=(1, 2))
                assert np.all(error <= 1e-12 * scale), (K, d, limit, order)
        # in place: out may be the flow's array itself
        flow = seds_derivatives(model, X[:1], 4, 0.8)[:, 0].copy()
        expected = time_scaled_derivatives(flow, v_max)
        if kernel.name == "speed_limit.time_scaling":
            kernel.compiled(flow, 4, v_max, flow)
            np.testing.assert_allclose(flow, expected, rtol=1e-13, atol=0)


@case("speed_limit.bounded_point_derivatives", "speed_limit.bounded_time_scaling")
def _(kernel, samples):
    # the reference: speed_limit.bounded_time_scaled_derivatives on the numpy SEDS recursion
    from seds_drake.ds.speed_limit import bounded_time_scaled_derivatives

    for K, d in ((1, 2), (5, 3), (15, 3)):
        model = random_stable_seds(K, d, rng=K)
        X = np.random.default_rng(6).uniform(-2.0, 2.0, size=(12, d))
        flow6 = seds_derivatives(model, X, 6, 0.8)
        med = np.median(np.linalg.norm(flow6, axis=2), axis=1)
        for bounds in (
            (0.5 * med[0], 0.5 * med[1], 0.5 * med[2]),
            (np.inf, 0.3 * med[1], np.inf),
            (0.5 * med[0], np.inf, 0.3 * med[2]),
            (0.5 * med[0], np.inf, np.inf),
        ):
            m_extra = 2 if np.isfinite(bounds[2]) else 1 if np.isfinite(bounds[1]) else 0
            for order in range(1, 5):
                flow = flow6[: order + m_extra]
                expected = bounded_time_scaled_derivatives(flow, order, *bounds)
                got = np.empty_like(expected)
                for i, x in enumerate(X):
                    out = np.empty((order, d))
                    if kernel.name == "speed_limit.bounded_point_derivatives":
                        kernel.compiled(x, order, 0.8, *bounds, *model.kernel_arrays(), out)
                    else:
                        kernel.compiled(flow[:, i].copy(), order, *bounds, out)
                    got[:, i] = out
                scale = np.abs(expected).max(axis=(1, 2))
                error = np.abs(got - expected).max(axis=(1, 2))
                assert np.all(error <= 1e-12 * scale), (K, d, bounds, order)


@case("speed_limit._series_power")
def _(kernel, samples):
    # the reference: the binomial series (1 + t)^alpha = sum_k C(alpha, k) t^k, and for
    # f = c (1 + r t)^beta the series of f^alpha = c^alpha (1 + r t)^(alpha beta)
    from scipy.special import binom

    for alpha in (-0.25, 2.0 / 3.0, 1.5):
        for c, r, beta in ((1.0, 1.0, 1.0), (2.5, -0.7, 0.5), (0.3, 3.0, 2.0)):
            k = np.arange(4)
            f = c * binom(beta, k) * r**k
            u = np.zeros(4)
            kernel.compiled(f, alpha, 3, u)
            expected = c**alpha * binom(alpha * beta, k) * r**k
            np.testing.assert_allclose(u, expected, rtol=1e-13, atol=1e-15)


@case("speed_limit.joint_time_scaling")
def _(kernel, samples):
    # the reference: speed_limit.joint_speed_limited_references (numpy, batched)
    rng = np.random.default_rng(7)
    for n in (5, 7):
        limits = rng.uniform(2.0, 5.0, n)
        for order in range(1, 5):
            refs = rng.normal(0.0, 3.0, (order, 20, n))
            expected = joint_speed_limited_references(refs, limits)
            got = np.empty_like(expected)
            for i in range(refs.shape[1]):
                out = np.empty((order, n))
                kernel.compiled(refs[:, i].copy(), order, limits, out)
                got[:, i] = out
            scale = np.abs(expected).max(axis=(1, 2))
            assert np.all(np.abs(got - expected).max(axis=(1, 2)) <= 1e-12 * scale), (n, order)
        # in place
        y = refs[:, 0].copy()
        kernel.compiled(y, 4, limits, y)
        np.testing.assert_allclose(y, expected[:, 0], rtol=1e-13, atol=0)


# -------------------------------------------------------------------------------- modulation


@case("modulation.cmul", "modulation.cdiv", "modulation.cpow", "modulation.cexp")
def _(kernel, samples):
    # the reference: the whole-series numpy Taylor arithmetic of seds_drake.ds.modulation
    from seds_drake.ds import modulation as mod

    rng = np.random.default_rng(11)
    n = 6
    a, b = rng.normal(size=n), rng.normal(size=n)
    b[0] = 1.3
    name = kernel.name.partition(".")[2]
    out = np.zeros(n)
    for k in range(n):
        if name == "cmul":
            out[k] = kernel.compiled(a, b, k)
        elif name == "cdiv":
            out[k] = kernel.compiled(a, b, out, k)
        elif name == "cpow":
            out[k] = kernel.compiled(b, -0.3, out, k)
        else:
            out[k] = kernel.compiled(a, out, k)
    expected = {
        "cmul": lambda: mod.series_mul(a, b),
        "cdiv": lambda: mod.series_div(a, b),
        "cpow": lambda: mod.series_pow(b, -0.3),
        "cexp": lambda: mod.series_exp(a),
    }[name]()
    np.testing.assert_allclose(out, expected, rtol=1e-13, atol=1e-15)


@case("modulation.point_derivatives")
def _(kernel, samples):
    # the reference: ModulatedSEDS.reference_derivatives, which re-evaluates the whole flow on
    # the truncated series at each order (the kernel computes one coefficient at a time)
    from seds_drake.ds.modulation import ModulatedSEDS
    from seds_drake.ds.obstacles import ObstacleField
    from seds_drake.ds.speed_limit import SpeedLimitedSEDS

    obstacles = [
        {"name": "s", "shape": "sphere", "center": [0.25, 0.1, 0.0], "radius": 0.05},
        {"name": "b", "shape": "box", "center": [-0.15, 0.25, 0.1], "size": [0.2, 0.1, 0.04],
         "rpy_deg": [10, 20, 30]},
        {"name": "c", "shape": "cylinder", "center": [0.0, -0.25, 0.1], "radius": 0.04,
         "length": 0.2, "rpy_deg": [30, 0, 10]},
    ]  # fmt: skip
    model = random_stable_seds(4, 3, rng=0, extent=0.3)
    field = ObstacleField(obstacles, margin_m=0.03)
    mu, prec, A, b, log_norm, _ = model._kernel_args
    points = (np.array([0.15, 0.15, 0.05]), np.array([0.0, -0.12, 0.05]), np.array([2.0, 1, 1]))
    # the limit constant, or falling to 0.1 near the obstacles (ModulatedSEDS surface_speed)
    for limit, surface in ((0.3, np.inf), (np.inf, np.inf), (0.3, 0.1), (np.inf, 0.1)):
        for subset in (field, ObstacleField([]), ObstacleField(obstacles[1:], margin_m=0.03)):
            flow = ModulatedSEDS(SpeedLimitedSEDS(model, limit), subset, target=np.zeros(3),
                                 surface_speed=None if np.isinf(surface) else surface)
            for x in points:
                for order in range(1, 5):
                    out = np.empty((order, 3))
                    kernel.compiled(x, order, 2.0, limit, surface, mu, prec, A, b, log_norm,
                                    *flow.packed, model.attractor_, 1.0, 3.0, out)  # fmt: skip
                    expected = flow.reference_derivatives(x[None], order, 2.0)[:, 0]
                    scale = np.abs(expected).max(axis=1)
                    error = np.abs(out - expected).max(axis=1)
                    assert np.all(error <= 1e-10 * scale), (limit, order, x, out, expected)


@case("reaching.obstacle_derivatives")
def _(kernel, samples):
    # the tick's obstacle table (world frame, moved with the target at each call) against
    # ModulatedSEDS.reference_derivatives for the field of that target
    from seds_drake.control.reaching_controller import _obstacle_arguments
    from seds_drake.ds.modulation import ModulatedSEDS
    from seds_drake.ds.obstacles import ObstacleField
    from seds_drake.ds.speed_limit import SpeedLimitedSEDS
    from seds_drake.kernels import reaching as step_kernels

    obstacles = [
        {"name": "s", "shape": "sphere", "center": [0.65, 0.1, 1.0], "radius": 0.05},
        {"name": "b", "shape": "box", "center": [0.25, 0.25, 1.1], "size": [0.2, 0.1, 0.04],
         "rpy_deg": [10, 20, 30]},
    ]  # fmt: skip
    model = random_stable_seds(4, 3, rng=0, extent=0.3)
    model.attractor_ = np.array([0.05, -0.02, 0.01])
    field = ObstacleField(obstacles, margin_m=0.03, tcp_radius_m=0.045)
    scalars, flags = np.zeros(step_kernels.SCALARS), np.zeros(step_kernels.FLAGS, dtype=np.int64)
    settings = types.SimpleNamespace(obstacles=field, obstacle_speed=0.1)
    table = _obstacle_arguments(settings, None, scalars, flags)["obstacle_table"]
    assert flags[step_kernels.OBSTACLES] == 2
    assert scalars[step_kernels.OBSTACLE_SPEED] == 0.1
    mu, prec, A, b, log_norm, _ = model._kernel_args
    for target in (np.array([0.4, 0.0, 1.0]), np.array([0.45, 0.05, 0.95])):
        for limit, surface in ((0.3, np.inf), (np.inf, np.inf), (0.3, 0.1)):
            flow = ModulatedSEDS(SpeedLimitedSEDS(model, limit), field, target=target,
                                 surface_speed=None if np.isinf(surface) else surface)
            for x in (np.array([0.55, 0.12, 1.02]), np.array([0.3, 0.2, 1.05])):
                xi = x - target + model.attractor_
                out = np.empty((4, 3))
                kernel.compiled(xi, 4, 2.0, limit, surface, 1.0, 3.0, target, model.attractor_,
                                table, mu, prec, A, b, log_norm, out)  # fmt: skip
                expected = flow.reference_derivatives(xi[None], 4, 2.0)[:, 0]
                scale = np.abs(expected).max(axis=1)
                assert np.all(np.abs(out - expected).max(axis=1) <= 1e-10 * scale), (target, x)
                # near the obstacles: the modulation acts on these points
                plain = ModulatedSEDS(SpeedLimitedSEDS(model, limit), ObstacleField([]),
                                      target=target).reference_derivatives(xi[None], 1, 2.0)
                assert np.abs(plain[0, 0] - expected[0]).max() > 1e-3 * scale[0]


# ---------------------------------------------------------------------------- link clearance
# (the cases live in link_clearance_cases.py, beside the link-clearance tests)

import link_clearance_cases  # noqa: E402

case("link_clearance.signed_distance")(link_clearance_cases.case_signed_distance)
case("link_clearance.clearance_velocity")(link_clearance_cases.case_clearance_velocity)
case("link_clearance.clearance_derivatives")(link_clearance_cases.case_clearance_derivatives)


# ------------------------------------------------------------------------------------ quatds


@case("quatds.angular_velocity_point")
def _(kernel, samples):
    model = samples.quatds
    qs = Q.random_unit_quaternions(30, 21)
    goal = Q.random_unit_quaternions(1, 22)[0]
    for target in (None, goal):
        shift = (
            model._identity if target is None else Q.multiply(model.attractor_, Q.conjugate(goal))
        )
        for frame in ("body", "world"):
            expected = model.angular_velocity(qs, target=target, frame=frame)  # batched numpy
            got = np.empty_like(expected)
            for i, q in enumerate(qs):
                kernel.compiled(
                    q,
                    shift,
                    target is not None,
                    frame == "world",
                    model.attractor_,
                    model.means_,
                    model._chol_inv,
                    model._log_norm,
                    model.A_,
                    model.dt_,
                    got[i],
                )
            np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)


@case("quatds.angular_velocity_toward")
def _(kernel, samples):
    model = samples.quatds
    qs = Q.random_unit_quaternions(30, 23) * 1.0000001  # normalised by the kernel
    goal = Q.random_unit_quaternions(1, 24)[0]
    for target in (None, goal):
        for frame in ("body", "world"):
            expected = model.angular_velocity(
                qs / np.linalg.norm(qs, axis=1, keepdims=True), target=target, frame=frame
            )
            got = np.empty_like(expected)
            for i, q in enumerate(qs):
                kernel.compiled(
                    q,
                    model._identity if target is None else goal,
                    target is not None,
                    frame == "world",
                    model.attractor_,
                    model.means_,
                    model._chol_inv,
                    model._log_norm,
                    model.A_,
                    model.dt_,
                    got[i],
                )
            np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)


# --------------------------------------------------------------------------------------- esp


@case("esp.acceleration_and_jerk")
def _(kernel, samples):
    params, dof, gravity = samples.packed
    for q, v, theta, theta_dot, _, _ in samples.esp_states():
        out = np.empty((2, samples.n))
        status = kernel.compiled(
            params,
            dof,
            gravity,
            *samples.springs.packed(),
            DEFAULT_STEP_S,
            q,
            v,
            theta,
            theta_dot,
            out,
        )
        assert status == esp_kernels.OK
        expected = samples.plant_backend.link_acceleration_and_jerk(q, v, theta, theta_dot)
        assert rel(out[0], expected[0]) < 1e-12
        assert rel(out[1], expected[1]) < 1e-9


@case("esp.terms")
def _(kernel, samples):
    k = esp_kernels
    springs = samples.springs
    for damping in samples.dampings:
        for q, v, theta, theta_dot, _, refs in samples.esp_states():
            out = np.empty((k.ROWS, samples.n))
            status = kernel.compiled(
                *samples.packed,
                *springs.packed(),
                *damping_arguments(damping),
                DEFAULT_STEP_S,
                q,
                v,
                theta,
                theta_dot,
                refs,
                out,
            )
            assert status == k.OK
            spring = springs.evaluate(theta - q)
            expected = samples.plant_backend.terms(q, v, theta, theta_dot, refs, damping, spring)
            rows = (k.Q_DDOT, k.Q_DDDOT, k.N, k.N_DOT, k.N_DDOT, k.PSI)
            names = ("q_ddot", "q_dddot", "n", "n_dot", "n_ddot", "spring_torque")
            for row, name, value in zip(rows, names, expected, strict=True):
                assert rel(out[row], value) < ESP_TOLERANCES[name], name
            assert rel(out[k.KAPPA], spring[1]) < 1e-12
            assert rel(out[k.SLOPE], spring[2]) < 1e-12


@case("esp.law")
def _(kernel, samples):
    k = esp_kernels
    springs, n = samples.springs, samples.n
    B, kp, kd = (
        constants.MOTOR_INERTIA_KGM2,
        constants.ESP_KP_NM_PER_RAD,
        constants.ESP_KD_NMS_PER_RAD,
    )
    for damping in samples.dampings:
        for mode in ("velocity", "tracking"):
            model = ElasticArmModel(samples.arm.plant, springs, backend="plant")
            plant_law = EspLaw(model, B, damping, kp, kd, mode=mode)
            for q, v, theta, theta_dot, q_d, refs in samples.esp_states():
                out = np.empty((k.ROWS, n))
                status = kernel.compiled(
                    *samples.packed,
                    *springs.packed(),
                    *damping_arguments(damping),
                    DEFAULT_STEP_S,
                    B,
                    kp,
                    kd,
                    mode == "tracking",
                    q,
                    v,
                    theta,
                    theta_dot,
                    q_d,
                    refs,
                    out,
                )
                assert status == k.OK
                expected = plant_law.evaluate(q, v, theta, theta_dot, q_d, refs)
                for row, name in enumerate(k.FIELDS):
                    assert rel(out[row], getattr(expected, name)) < ESP_TOLERANCES[name], name


@case("esp.link_model", "esp.reference_terms")
def _(kernel, samples):
    """link_model, then reference_terms (the fast controller's split of terms), vs the plant."""
    k = esp_kernels
    link_model = KERNELS["esp.link_model"].compiled
    reference_terms = KERNELS["esp.reference_terms"].compiled
    springs = samples.springs
    for damping in samples.dampings:
        modal, damping_array, twice_ratio = damping_arguments(damping)
        for q, v, theta, theta_dot, _, refs in samples.esp_states():
            out = np.full((k.ROWS, samples.n), np.nan)
            status, rotations, g, _, d_center, v_s, rotations_s, g_s, d_side = link_model(
                *samples.packed,
                *springs.packed(),
                modal,
                damping_array,
                twice_ratio,
                DEFAULT_STEP_S,
                q,
                v,
                theta,
                theta_dot,
                out,
            )
            assert status == k.OK
            spring = springs.evaluate(theta - q)
            expected = samples.plant_backend.terms(q, v, theta, theta_dot, refs, damping, spring)
            assert rel(out[k.Q_DDOT], expected[0]) < ESP_TOLERANCES["q_ddot"]
            assert rel(out[k.Q_DDDOT], expected[1]) < ESP_TOLERANCES["q_dddot"]
            reference_terms(
                *samples.packed,
                modal,
                damping_array,
                DEFAULT_STEP_S,
                v,
                refs,
                out,
                rotations,
                g,
                d_center,
                v_s,
                rotations_s,
                g_s,
                d_side,
            )
            rows = (k.N, k.N_DOT, k.N_DDOT, k.PSI)
            names = ("n", "n_dot", "n_ddot", "spring_torque")
            for row, name, value in zip(rows, names, expected[2:], strict=True):
                assert rel(out[row], value) < ESP_TOLERANCES[name], name


@case("esp.law_from_terms")
def _(kernel, samples):
    """terms then law_from_terms against the plant backend's EspLaw."""
    k = esp_kernels
    springs, n = samples.springs, samples.n
    B, kp, kd = (
        constants.MOTOR_INERTIA_KGM2,
        constants.ESP_KP_NM_PER_RAD,
        constants.ESP_KD_NMS_PER_RAD,
    )
    terms = KERNELS["esp.terms"].compiled
    damping = samples.dampings[-1]
    for mode in ("velocity", "tracking"):
        model = ElasticArmModel(samples.arm.plant, springs, backend="plant")
        plant_law = EspLaw(model, B, damping, kp, kd, mode=mode)
        for q, v, theta, theta_dot, q_d, refs in samples.esp_states():
            out = np.empty((k.ROWS, n))
            args = (*springs.packed(), *damping_arguments(damping), DEFAULT_STEP_S)
            assert terms(*samples.packed, *args, q, v, theta, theta_dot, refs, out) == k.OK
            kernel.compiled(
                *springs.packed(), B, kp, kd, mode == "tracking", q, v, theta_dot, q_d, refs, out
            )
            expected = plant_law.evaluate(q, v, theta, theta_dot, q_d, refs)
            for row, name in enumerate(k.FIELDS):
                assert rel(out[row], getattr(expected, name)) < ESP_TOLERANCES[name], name


@case("esp.center")
def _(kernel, samples):
    params, dof, gravity = samples.packed
    psi = np.linspace(-5.0, 5.0, samples.n)
    for q, v, _ in samples.states():
        upper, q_ddot = np.empty((7, 7)), np.empty(7)
        R = numpy_rotations(params, dof, q)
        ok, g, mass = kernel.compiled(params, dof, gravity, R, v, psi, upper, q_ddot)
        assert ok
        m = mass_matrix_numpy(params, dof, q)
        g_ref = gravity_numpy(params, dof, gravity, q)
        expected = np.linalg.solve(m, psi - bias_term_numpy(params, dof, q, v) - g_ref)
        assert rel(g, g_ref) < 1e-12
        assert rel(mass, m) < 1e-12
        assert rel(upper, np.linalg.cholesky(m).T) < 1e-12
        assert rel(q_ddot, expected) < 1e-10


@case("esp.stencil_state")
def _(kernel, samples):
    rng = np.random.default_rng(11)
    q, v, q_ddot = rng.normal(size=(3, 7))
    h = 1e-5
    for s in (1.0, -1.0):
        q_s, v_s = kernel.compiled(q, v, q_ddot, s * h, h)
        np.testing.assert_allclose(q_s, q + s * h * v + 0.5 * h**2 * q_ddot, rtol=1e-15, atol=0)
        np.testing.assert_allclose(v_s, v + s * h * q_ddot, rtol=1e-15, atol=0)


@case("esp.damp")
def _(kernel, samples):
    rng = np.random.default_rng(12)
    matrix, diagonal, x = rng.normal(size=(7, 7)), rng.uniform(size=7), rng.normal(size=7)
    out = np.empty(7)
    kernel.compiled(True, matrix, diagonal, x, out)
    assert rel(out, matrix @ x) < 1e-14
    kernel.compiled(False, matrix, diagonal, x, out)
    np.testing.assert_array_equal(out, diagonal * x)


@case("esp.gather_references")
def _(kernel, samples):
    rng = np.random.default_rng(5)
    inputs = [rng.normal(size=14), rng.normal(size=14), rng.normal(size=7)]
    inputs += [rng.normal(size=7) for _ in range(4)]
    bits = [esp_kernels.BAD_LINK, esp_kernels.BAD_MOTOR, esp_kernels.BAD_POSITION, 1, 2, 4, 8]
    references = np.empty((4, 7))
    assert kernel.compiled(*inputs, references) == 0
    np.testing.assert_array_equal(references, np.array(inputs[3:]))
    for index, bit in enumerate(bits):
        bad = [value.copy() for value in inputs]
        bad[index][3] = np.nan if index % 2 else -np.inf
        assert kernel.compiled(*bad, references) == bit


# -------------------------------------------------------------------------------- regression


def regression_problems():
    """Stable-regression problems (d = 2, 3) whose least-squares matrix is unstable, or stable."""
    from seds_drake.training.regression import project_stable

    rng = np.random.default_rng(9)
    for d in (2, 3):
        for unstable in (True, False):
            lam = rng.normal(size=(4, d, d))
            lam_inv = lam @ np.swapaxes(lam, 1, 2) + 0.05 * np.eye(d)
            g = rng.normal(size=(4, d, d))
            gxx = g @ np.swapaxes(g, 1, 2) + 0.05 * np.eye(d)
            target = rng.normal(size=(4, d, d)) + (1.5 if unstable else -3.0) * np.eye(d)
            gvx = target @ gxx
            a0 = project_stable(rng.normal(size=(4, d, d)), -0.1)
            yield a0, lam_inv, gxx, gvx, -0.1


def regression_cost_numpy(a, lam_inv, gxx, gvx):
    return np.trace(lam_inv @ (a @ gxx @ a.T - 2.0 * gvx @ a.T))


@case("regression.regression_cost")
def _(kernel, samples):
    for a0, lam_inv, gxx, gvx, _ in regression_problems():
        for i in range(len(a0)):
            expected = regression_cost_numpy(a0[i], lam_inv[i], gxx[i], gvx[i])
            assert abs(kernel.compiled(a0[i], lam_inv[i], gxx[i], gvx[i]) - expected) <= (
                1e-12 * abs(expected))


@case("regression.largest_symmetric_eigenvalue")
def _(kernel, samples):
    for a0, _, _, gvx, _ in regression_problems():
        for m in (a0, gvx):
            for i in range(len(m)):
                expected = np.linalg.eigvalsh(0.5 * (m[i] + m[i].T)).max()
                assert abs(kernel.compiled(m[i]) - expected) <= 1e-12 * np.abs(m[i]).max()


@case("regression.stable_regression", "regression.stable_regressions")
def _(kernel, samples):
    from seds_drake.training.regression import _stable_regressions_numpy

    batched = kernel.name.endswith("s")
    for a0, lam_inv, gxx, gvx, sym_max in regression_problems():
        k, d, _ = a0.shape
        for n_iter in (7, 400):
            mult_ref = np.zeros((k, d, d))
            expected = _stable_regressions_numpy(a0, lam_inv, gxx, gvx, sym_max, n_iter, 0.0,
                                                 mult_ref)
            out = np.empty_like(a0)
            mult = np.zeros((k, d, d))
            if batched:
                kernel.compiled(a0, lam_inv, gxx, gvx, sym_max, n_iter, 0.0, mult, out)
            else:
                for i in range(k):
                    kernel.compiled(a0[i], lam_inv[i], gxx[i], gvx[i], sym_max, n_iter, 0.0,
                                    mult[i], out[i])
            assert rel(out, expected) < 1e-9 and rel(mult, mult_ref) < 1e-8
            for i in range(k):
                assert np.linalg.eigvalsh(out[i] + out[i].T).max() <= 2 * sym_max + 1e-12
                assert regression_cost_numpy(out[i], lam_inv[i], gxx[i], gvx[i]) <= (
                    regression_cost_numpy(a0[i], lam_inv[i], gxx[i], gvx[i]) + 1e-12)
        # converged: the KKT conditions of the convex program hold, with the
        # multiplier M = -sym(grad) >= 0 and M (sym(A) - sym_max I) = 0
        out = np.empty_like(a0)
        kernel_all = KERNELS["regression.stable_regressions"].compiled
        kernel_all(a0, lam_inv, gxx, gvx, sym_max, 50000, 1e-15, np.zeros((k, d, d)), out)
        for i in range(k):
            grad = 2.0 * lam_inv[i] @ (out[i] @ gxx[i] - gvx[i])
            scale = np.abs(2.0 * lam_inv[i] @ gvx[i]).max()
            multiplier = -0.5 * (grad + grad.T)
            assert np.abs(0.5 * (grad - grad.T)).max() <= 1e-7 * scale
            assert np.linalg.eigvalsh(multiplier).min() >= -1e-7 * scale
            slack = 0.5 * (out[i] + out[i].T) - sym_max * np.eye(d)
            assert np.abs(multiplier @ slack).max() <= 1e-7 * scale


# ----------------------------------------------------------------------------------- the tests


# ---------------------------------------------------------------------------------- reaching


@case("reaching.null_space_references")
def _(kernel, samples):
    rng = np.random.default_rng(13)
    n = samples.n
    q, v, a, j, k, d, nominal = rng.normal(size=(7, n))
    for order in range(1, 5):
        out = np.full((order, n), np.nan)
        kernel.compiled(q, v, a, j, k, d, nominal, np.inf, order, out)
        expected = [k * (nominal - q) - d * v, -k * v - d * a, -k * a - d * j, -k * j]
        np.testing.assert_allclose(out, np.array(expected[:order]), rtol=1e-15, atol=0)
    # saturated at c: c p / sqrt(c^2 + p^2) with p = K (q_nom - q), the rest as above
    c = 0.7
    out = np.empty((1, n))
    kernel.compiled(q, v, a, j, k, d, nominal, c, 1, out)
    p = k * (nominal - q)
    np.testing.assert_allclose(out[0], c * p / np.sqrt(c * c + p * p) - d * v, rtol=1e-14)


@case("reaching.joint_limit_weights")
def _(kernel, samples):
    plant = samples.arm.plant
    low, high = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    for q in np.random.default_rng(14).uniform(low - 0.3, high + 0.3, (20, samples.n)):
        out = np.empty(samples.n)
        kernel.compiled(q, low, high, 0.2, 0.01, out)
        expected = rm.joint_limit_weights(q, low, high, 0.2, 0.01)
        np.testing.assert_allclose(out, expected, rtol=0, atol=1e-15)


def _reference_tick(controller, arm, seds, quatds, t, q, v, theta, theta_dot, target, goal):
    """The modular chain's arithmetic from the numpy and pydrake references, for one tick."""
    from seds_drake.systems.ramp_up_scaler import ramp_up_factor

    settings = controller.settings
    plant, frame = arm.plant, arm.tcp_frame
    K = controller.computed_orders
    pose = settings.task == "pose"
    model = ElasticArmModel(plant, settings.springs, backend="plant")
    q_ddot, q_dddot = model.link_acceleration_and_jerk(q, v, theta, theta_dot)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    X = frame.CalcPoseInWorld(context)
    xi = X.translation() - target + seds.attractor_
    cart = seds_derivatives(seds, xi[None], K, settings.scale)[:, 0]
    if pose:
        orientation = X.rotation().ToQuaternion().wxyz()
        omega = quatds.angular_velocity(orientation, target=goal, frame="world")
        cart = np.hstack([np.vstack([omega, np.zeros((K - 1, 3))]), cart])
    psi = [ramp_up_factor(t, rate) for rate in settings.ramp_rates[:K]]
    cart = [p * c for p, c in zip(psi, cart, strict=True)]
    stiffness, damping, nominal = settings.null_space
    null = [stiffness * (nominal - q) - damping * v, -stiffness * v - damping * q_ddot,
            -stiffness * q_ddot - damping * q_dddot, -stiffness * q_dddot][:K]
    null = [p * row for p, row in zip(psi, null, strict=True)]  # ramped like the task
    lower, upper, buffer, floor = settings.joint_limits
    weights = rm.joint_limit_weights(q, lower, upper, buffer, floor)
    kin = TcpKinematics(plant, frame)
    rows = slice(0, 6) if pose else slice(3, 6)
    J = [Jk[rows] for Jk in kin._serial_numpy(q, [v, q_ddot, q_dddot][: K - 1])]
    joint = rm._map_numpy(J, cart, null, settings.epsilon, settings.mapper_form, weights)
    refs = np.zeros((4, len(q)))
    refs[: settings.reference_orders] = joint[: settings.reference_orders]
    law = EspLaw(model, settings.motor_inertia, settings.damping, settings.K_P, settings.K_D)
    u = law.torque(q, v, theta, theta_dot, None, refs)
    return u, np.array(joint), np.array(cart), X.translation()


@case("reaching.controller_step")
def _(kernel, samples):
    from seds_drake.diagrams.reaching import ReachingConfig, reaching_controller

    seds = random_stable_seds(5, 3, rng=3)
    seds.attractor_ = np.zeros(3)
    rng = np.random.default_rng(15)
    for config, quatds in (
        (ReachingConfig(n_dof=5, scale=5.0, reference_orders=4), None),
        (ReachingConfig(n_dof=7, scale=2.0, reference_orders=3, orientation=True), samples.quatds),
    ):
        controller = reaching_controller(config, seds, quatds)
        arm = make_arm_plant(config.n_dof)[0]
        plant = arm.plant
        low, high = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
        goal = Q.random_unit_quaternions(1, rng)[0]
        for t in (0.004, 0.5):
            q = rng.uniform(low, high)
            v = rng.normal(0, 0.5, arm.n_dof)
            theta = q + rng.normal(0, 0.02, arm.n_dof)
            theta_dot = v + rng.normal(0, 0.1, arm.n_dof)
            target = rng.normal([0.4, -0.3, 1.2], 0.1)
            u = controller.step(t, q, v, theta, theta_dot, target, goal if quatds else None)
            u_ref, joint, cart, tcp = _reference_tick(
                controller, arm, seds, quatds, t, q, v, theta, theta_dot, target, goal
            )
            np.testing.assert_allclose(controller.signal("tcp_position"), tcp, atol=1e-15)
            K = controller.computed_orders
            for k in range(K):
                name = ("velocity", "acceleration", "jerk", "snap")[k]
                assert rel(controller.signal(f"cartesian_{name}"), cart[k]) < 1e-12, name
                assert rel(controller.signal(f"joint_{name}_reference"), joint[k]) < 1e-9, name
            assert rel(u, u_ref) < ESP_TOLERANCES["u"]


@case("reaching.packed_step")
def _(kernel, samples):
    # The packed call gives controller_step's results bit for bit, and a setting written
    # through a view (as max_joint_speed is) reaches the kernel.
    import inspect

    from seds_drake.diagrams.reaching import ReachingConfig, reaching_controller

    from seds_drake.kernels import reaching as step_kernels

    seds = random_stable_seds(5, 3, rng=3)
    seds.attractor_ = np.zeros(3)
    for config, quatds in (
        (ReachingConfig(n_dof=5, scale=5.0), None),
        (ReachingConfig(n_dof=7, scale=2.0, orientation=True), samples.quatds),
    ):
        controller = reaching_controller(config, seds, quatds)
        n = controller.n
        # Read back by name and packed again: the same two vectors.
        floats, ints, views = step_kernels.pack_step_arguments(_unpacked(controller, step_kernels))
        controller_floats, controller_ints = controller.packed_arguments()
        np.testing.assert_array_equal(floats, controller_floats)
        np.testing.assert_array_equal(ints, controller_ints)
        q = np.full(n, 0.3)
        inputs = np.concatenate([q, np.full(n, 0.1), q + 0.01, np.zeros(n), [0.4, -0.3, 1.2]])
        if quatds is not None:
            inputs = np.r_[inputs, 1.0, 0.0, 0.0, 0.0]
        names = list(inspect.signature(step_kernels.controller_step.py_func).parameters)[2:-3]
        packed, direct = np.zeros(controller.layout.size), np.zeros(controller.layout.size)
        terms = np.zeros((esp_kernels.ROWS, n))
        assert kernel.compiled(0.5, inputs, floats, ints, packed, terms) == 0
        status = step_kernels.controller_step(
            0.5, inputs, *[views[name] for name in names], direct, views["offsets"], terms
        )
        assert status == 0
        np.testing.assert_array_equal(packed, direct)
        controller.max_joint_speed = 0.05  # below |v| = 0.1
        floats, ints = controller.packed_arguments()
        status = kernel.compiled(0.5, inputs, floats, ints, packed, terms)
        assert status == step_kernels.SPEED_EXCEEDED


def _unpacked(controller, step_kernels):
    """The controller's packed arguments read back by name (through pack_step_arguments' views)."""
    floats, ints = controller.packed_arguments()
    n, k, kq, side = (int(x) for x in ints[:4])
    starts = ints[4 : 4 + len(step_kernels.FLOAT_ARGUMENTS) + 1]
    shapes = {
        "params": (n, -1), "R_LT": (3, 3), "joints": (-1, n), "binom": (4, 4), "mu": (k, 3),
        "prec": (k, 3, 3), "A": (k, 3, 3), "b": (k, 3), "binom_seds": (side, side),
        "q_means": (kq, 4), "q_chol_inv": (kq, 3, 3), "q_mats": (kq, 3, 3),
        "obstacle_table": (-1, step_kernels.OBSTACLE_COLUMNS),
    }  # fmt: skip
    out = {}
    for i, name in enumerate(step_kernels.FLOAT_ARGUMENTS):
        block = floats[starts[i] : starts[i + 1]].copy()
        out[name] = block.reshape(shapes[name]) if name in shapes else block
    at = len(starts) + 4
    sizes = (("dof", n), ("flags", step_kernels.FLAGS), ("offsets", step_kernels.N_OFFSETS),
             ("linear", n))
    for name, size in sizes:
        out[name] = ints[at : at + size].copy()
        at += size
    return out


def test_every_kernel_has_a_case():
    assert len(KERNELS) > 0
    missing = sorted(set(KERNELS) - set(CASES))
    assert not missing, f"kernels without a case in test_kernels.py: {missing}"
    unknown = sorted(set(CASES) - set(KERNELS))
    assert not unknown, f"cases of kernels that are not registered: {unknown}"


def test_every_kernel_is_compiled():
    # numba is required: no kernel may silently run as plain Python.
    from numba.core.registry import CPUDispatcher

    plain = sorted(k.name for k in KERNELS.values() if not isinstance(k.compiled, CPUDispatcher))
    assert plain == []
    assert all(k.compiled is not k.python for k in KERNELS.values())


@pytest.mark.parametrize("name", sorted(KERNELS))
def test_compiled_kernel_matches_its_reference(name, samples):
    if name not in CASES:
        pytest.fail(f"kernel {name} has no case")
    CASES[name](KERNELS[name], samples)


def _called_kernels(kernel: Kernel, by_object: dict[int, Kernel]) -> set[str]:
    """The registered kernels that ``kernel`` calls, directly or through others."""
    seen: set[str] = set()
    todo = [kernel]
    while todo:
        function = todo.pop().python
        names = function.__code__.co_names
        objects = [function.__globals__.get(name) for name in names]
        for value in list(objects):
            if isinstance(value, ModuleType):  # module.kernel
                objects += [getattr(value, name, None) for name in names]
        for value in objects:
            callee = by_object.get(id(value))
            if callee is not None and callee.name != kernel.name and callee.name not in seen:
                seen.add(callee.name)
                todo.append(callee)
    return seen


def test_cache_of_kernels_that_inline_other_files_is_keyed_on_them():
    by_object = {id(k.compiled): k for k in KERNELS.values()}
    checked = 0
    for kernel in KERNELS.values():
        own = kernel.python.__module__
        modules = {
            sys.modules[KERNELS[name].python.__module__]
            for name in _called_kernels(kernel, by_object)
            if KERNELS[name].python.__module__ != own
        }
        cache_file = getattr(getattr(kernel.compiled, "_cache", None), "_cache_file", None)
        if cache_file is None or not hasattr(cache_file, "_source_stamp"):
            pytest.skip("this numba keeps its cache differently")
        stamp = cache_file._source_stamp
        if modules:
            checked += 1
            assert isinstance(stamp, tuple), f"{kernel.name} is not keyed on {sorted(modules)}"
            assert stamp[1] == kernels.source_digest(modules), kernel.name
        else:
            assert not isinstance(stamp, tuple), f"{kernel.name} is keyed on other files"
    assert checked >= 10  # the ESP kernels, the checked chain entry points, the timing loops
