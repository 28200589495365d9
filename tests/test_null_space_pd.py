"""Tests of NullSpacePD against the closed form (5.6) and the thesis's gains (5.7)-(5.9)."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder
from seds_drake.diagrams.arm import add_arm_plant
from seds_drake.systems.null_space_pd import AddNullSpacePD, NullSpacePD

OUTPUTS = ("null_velocity", "null_acceleration", "null_jerk", "null_snap")


def evaluate(pd, q, v, a, j):
    context = pd.CreateDefaultContext()
    pd.get_link_state_input_port().FixValue(context, np.concatenate([q, v]))
    pd.get_link_acceleration_input_port().FixValue(context, a)
    pd.get_link_jerk_input_port().FixValue(context, j)
    return [pd.GetOutputPort(name).Eval(context) for name in OUTPUTS]


def test_defaults_are_the_thesis_gains():
    pd = NullSpacePD(n_dof=5)
    np.testing.assert_array_equal(pd.stiffness, [5, 5, 5, 5, 2])  # (5.7)
    np.testing.assert_array_equal(pd.damping, [1, 1, 1, 1, 0.1])  # (5.8)
    np.testing.assert_allclose(pd.q_nominal, np.radians([0, 30, 0, 30, 0]))  # (5.9)
    pd7 = NullSpacePD(n_dof=7)
    np.testing.assert_array_equal(pd7.stiffness[:5], [5, 5, 5, 5, 2])
    assert pd7.q_nominal.shape == (7,)


@pytest.mark.parametrize("n", [5, 7])
def test_outputs_against_closed_form(n):
    rng = np.random.default_rng(n)
    K, D, qn = rng.uniform(0.5, 5, n), rng.uniform(0, 1, n), rng.uniform(-1, 1, n)
    q, v, a, j = (rng.standard_normal(n) for _ in range(4))
    out = evaluate(NullSpacePD(K, D, qn), q, v, a, j)
    Km, Dm = np.diag(K), np.diag(D)
    np.testing.assert_allclose(out[0], Km @ (qn - q) - Dm @ v, rtol=1e-14)  # (5.6a)
    np.testing.assert_allclose(out[1], -Km @ v - Dm @ a, rtol=1e-14)  # (5.6b)
    np.testing.assert_allclose(out[2], -Km @ a - Dm @ j, rtol=1e-14)  # (5.6c)
    np.testing.assert_allclose(out[3], -Km @ j, rtol=1e-14)  # snap with q'''' = 0


def test_outputs_are_time_derivatives_along_a_trajectory():
    n, h, t = 5, 1e-5, 0.4
    rng = np.random.default_rng(1)
    amp, w = rng.uniform(0.1, 0.5, n), rng.uniform(0.5, 2, n)

    def q(s, k):
        return amp * w**k * np.sin(w * s + k * np.pi / 2) + (0.2 if k == 0 else 0.0)

    pd = NullSpacePD(n_dof=5)

    def outs(s):
        return evaluate(pd, q(s, 0), q(s, 1), q(s, 2), q(s, 3))

    o = outs(t)
    for k in (1, 2):  # the orders whose inputs are all exact derivatives
        fd = (outs(t + h)[k - 1] - outs(t - h)[k - 1]) / (2 * h)
        np.testing.assert_allclose(o[k], fd, atol=1e-7)


def test_add_null_space_pd_connects_the_plant_state():
    builder = DiagramBuilder()
    arm = add_arm_plant(builder, n_dof=5)
    pd = AddNullSpacePD(builder, arm)
    builder.ExportInput(pd.get_link_acceleration_input_port(), "a")
    builder.ExportInput(pd.get_link_jerk_input_port(), "j")
    builder.ExportOutput(pd.get_null_velocity_output_port(), "null_velocity")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = arm.plant.GetMyMutableContextFromRoot(context)
    q = np.array([0.1, 0.2, 0.3, 0.4, 0.5])
    arm.plant.SetPositions(plant_context, q)
    expected = np.array([5, 5, 5, 5, 2]) * (np.radians([0, 30, 0, 30, 0]) - q)
    np.testing.assert_allclose(diagram.GetOutputPort("null_velocity").Eval(context), expected)


def test_bad_input_is_rejected():
    with pytest.raises(ValueError, match="stiffness must be > 0"):
        NullSpacePD([5, 0, 5], [1, 1, 1], [0, 0, 0])
    with pytest.raises(ValueError, match="damping must be >= 0"):
        NullSpacePD([5, 5, 5], [1, -1, 1], [0, 0, 0])
    with pytest.raises(ValueError, match="stiffness contains NaN"):
        NullSpacePD([5, np.nan, 5], [1, 1, 1], [0, 0, 0])
    with pytest.raises(ValueError, match="q_nominal"):
        NullSpacePD([5, 5, 5], [1, 1, 1], [0, 0])
    with pytest.raises(ValueError, match="no default"):
        NullSpacePD(n_dof=6)
    with pytest.raises(ValueError, match="n_dof or the gains"):
        NullSpacePD()
    pd = NullSpacePD(n_dof=5)
    context = pd.CreateDefaultContext()
    pd.get_link_state_input_port().FixValue(context, np.full(10, np.inf))
    with pytest.raises(ValueError, match="link_state"):
        pd.get_null_velocity_output_port().Eval(context)
    with pytest.raises((RuntimeError, ValueError), match="size"):
        pd.get_link_jerk_input_port().FixValue(context, np.zeros(7))


def test_saturated_pull_is_bounded_and_its_outputs_are_exact_time_derivatives():
    """With max_speed c the pull c phi(K e / c) stays below c, is (5.6) for small errors, and
    every output is the time derivative of the one before along a smooth q(t) (4th-order
    central differences; q, q', q'', q''' exact, so the snap's q^(4) = 0 is the only gap)."""
    n, c, h = 5, 1.0, 1e-4
    rng = np.random.default_rng(4)
    amp, w, phase = rng.uniform(0.3, 1.2, n), rng.uniform(0.5, 3, n), rng.uniform(0, 6, n)
    K, D = np.full(n, 5.0), np.full(n, 0.5)
    qn = np.zeros(n)

    def q(s, k):  # the k-th derivative of a sum of a sine and a cubic (q'''' = 6 * 0 ...)
        sine = amp * w**k * np.sin(w * s + phase + k * np.pi / 2)
        cubic = [s**3, 3 * s**2, 6 * s, 6.0 + 0 * s][k] * 0.05
        return sine + cubic

    pd = NullSpacePD(K, D, qn, max_speed=c)
    linear = NullSpacePD(K, D, qn)

    def outs(system, s):
        return evaluate(system, q(s, 0), q(s, 1), q(s, 2), q(s, 3))

    for t in np.linspace(0.0, 3.0, 13):
        o = outs(pd, t)
        pull = o[0] + D * q(t, 1)
        assert np.all(np.abs(pull) < c)
        np.testing.assert_allclose(pull, c * np.tanh(np.arcsinh(K * (qn - q(t, 0)) / c)),
                                   rtol=1e-12)
        for k in (1, 2, 3):
            f = [outs(pd, t + m * h)[k - 1] for m in (-2, -1, 1, 2)]
            fd = (f[0] - 8 * f[1] + 8 * f[2] - f[3]) / (12 * h)
            # the snap's exact value adds -D q^(4), which the port leaves out (q^(4) unmeasured)
            exact = o[k] if k < 3 else o[3] - D * _q4(amp, w, phase, t)
            np.testing.assert_allclose(fd, exact, rtol=1e-6, atol=1e-6 * np.abs(exact).max())
    # small errors: the saturation is the linear PD up to (K e / c)^2 / 2 relative
    small = 1e-4 * np.ones(n)
    o, o_lin = (evaluate(system, small, small, small, small) for system in (pd, linear))
    np.testing.assert_allclose(o[0], o_lin[0], rtol=1e-6)
    np.testing.assert_array_equal(evaluate(NullSpacePD(K, D, qn, max_speed=None), small, small,
                                           small, small)[3], o_lin[3])


def _q4(amp, w, phase, t):
    return amp * w**4 * np.sin(w * t + phase)  # the cubic's 4th derivative is 0


def test_bad_max_speed_is_refused():
    with pytest.raises(ValueError, match="max_speed"):
        NullSpacePD(n_dof=5, max_speed=0.0)
