"""Tests of JacobianReferenceMapper on the arm: task consistency, derivatives, singularity."""

from __future__ import annotations

from math import comb

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource
from seds_drake.diagrams.arm import add_arm_plant, make_arm_plant
from seds_drake.systems.jacobian_reference_mapper import (
    AddJacobianReferenceMapper,
    JacobianReferenceMapper,
)
from seds_drake.systems.null_space_pd import AddNullSpacePD, NullSpacePD
from seds_drake.systems.ramp_up_scaler import AddRampUpScaler

from seds_drake.arm.kinematics import TcpKinematics

ORDERS = ("velocity", "acceleration", "jerk", "snap")


@pytest.fixture(scope="module", params=[5, 7], ids=["5dof", "7dof"])
def arm(request):
    arm, _ = make_arm_plant(request.param)
    return arm


def joint_trajectory(n, seed=0):
    """q(t) = q0 + a sin(w t + p), a smooth motion away from singularities."""
    rng = np.random.default_rng(seed)
    q0 = np.radians([10, 40, -10, 60, 10, 10, 10][:n])
    amp, w, p = rng.uniform(0.1, 0.3, n), rng.uniform(0.5, 2.0, n), rng.uniform(0, 6, n)

    def q(t, k=0):
        val = amp * w**k * np.sin(w * t + p + k * np.pi / 2)
        return q0 + val if k == 0 else val

    return q


def cartesian_signal(m, seed=1):
    rng = np.random.default_rng(seed)
    c, w, p = rng.uniform(-0.2, 0.2, m), rng.uniform(0.5, 2.0, m), rng.uniform(0, 6, m)
    return lambda t, k: c * w**k * np.cos(w * t + p + k * np.pi / 2)


def fix_inputs(mapper, context, q, t, x, null=None):
    mapper.get_link_state_input_port().FixValue(context, np.concatenate([q(t), q(t, 1)]))
    mapper.get_link_acceleration_input_port().FixValue(context, q(t, 2))
    mapper.get_link_jerk_input_port().FixValue(context, q(t, 3))
    for k, o in enumerate(ORDERS):
        mapper.GetInputPort(f"cartesian_{o}").FixValue(context, x(t, k))
        if null is not None:
            mapper.GetInputPort(f"null_{o}").FixValue(context, null[k])


def outputs(mapper, context):
    return [mapper.GetOutputPort(f"joint_{o}_reference").Eval(context).copy() for o in ORDERS]


def null_refs(n, q, t):
    pd = NullSpacePD(n_dof=n)
    ctx = pd.CreateDefaultContext()
    pd.get_link_state_input_port().FixValue(ctx, np.concatenate([q(t), q(t, 1)]))
    pd.get_link_acceleration_input_port().FixValue(ctx, q(t, 2))
    pd.get_link_jerk_input_port().FixValue(ctx, q(t, 3))
    return [pd.GetOutputPort(f"null_{o}").Eval(ctx).copy() for o in ORDERS]


@pytest.mark.parametrize("epsilon", [1e-4, 1e-10])
@pytest.mark.parametrize("form", ["thesis", "derivative"])
@pytest.mark.parametrize("task", ["position", "pose"])
def test_references_reproduce_the_cartesian_ones_along_a_trajectory(arm, task, form, epsilon):
    """J q'_ref = x', J q''_ref + J' q'_ref = x'', ... with J' from Drake's bias acceleration."""
    n = arm.n_dof
    if task == "pose" and n < 6:
        pytest.skip("a full-pose task needs at least 6 joints")
    rows = slice(3, 6) if task == "position" else slice(0, 6)
    m = rows.stop - rows.start
    mapper = JacobianReferenceMapper(arm.plant, arm.tcp_frame, task, epsilon, form=form)
    context = mapper.CreateDefaultContext()
    kin = TcpKinematics(arm.plant, arm.tcp_frame, "autodiff")  # independent J^(k)
    q, x = joint_trajectory(n), cartesian_signal(m)
    for t in np.linspace(0.0, 2.0, 5):
        null = null_refs(n, q, t)
        fix_inputs(mapper, context, q, t, x, null)
        out = outputs(mapper, context)
        J = [Jk[rows] for Jk in kin.derivatives(q(t), q(t, 1), q(t, 2), q(t, 3))]
        s_min = np.linalg.svd(J[0], compute_uv=False).min()
        # The bias acceleration checks that J' is taken along the measured q'.
        bias = kin.bias_acceleration(q(t), q(t, 1))[rows]
        np.testing.assert_allclose(J[1] @ q(t, 1), bias, atol=1e-12)
        for k in range(4):
            recon = sum(comb(k, i) * J[i] @ out[k - i] for i in range(k + 1))
            scale = max(1.0, max(np.abs(o).max() for o in out))
            # The DLS error J J# - I = -eps (J J^T + eps I)^-1 is at most eps / sigma_min^2.
            bound = epsilon / s_min**2 * scale + 1e-10
            assert np.abs(recon - x(t, k)).max() <= bound, (t, k)


def test_derivative_form_outputs_are_time_derivatives(arm):
    n = arm.n_dof
    mapper = JacobianReferenceMapper(arm.plant, arm.tcp_frame, form="derivative")
    context = mapper.CreateDefaultContext()
    q, x = joint_trajectory(n, seed=3), cartesian_signal(3, seed=4)

    def at(t):
        fix_inputs(mapper, context, q, t, x, null_refs(n, q, t))
        return outputs(mapper, context)

    t, h = 0.8, 1e-5
    out = at(t)
    # Orders 1-2 only: the null-space snap uses q'''' = 0, which q(t) does not have.
    for k in (1, 2):
        fd = (at(t + h)[k - 1] - at(t - h)[k - 1]) / (2 * h)
        np.testing.assert_allclose(out[k], fd, atol=1e-6 * max(1.0, np.abs(out[k]).max()))


def test_stretched_arm_outputs_stay_finite_and_bounded():
    arm, _ = make_arm_plant(5)
    mapper = JacobianReferenceMapper(arm.plant, arm.tcp_frame)
    context = mapper.CreateDefaultContext()
    n = 5
    J = TcpKinematics(arm.plant, arm.tcp_frame).jacobian(np.zeros(n))[3:]
    assert np.linalg.svd(J, compute_uv=False).min() < 1e-10  # q = 0: hanging straight, singular
    for scale in (0.0, 1e-6, 1e-3):
        q = scale * np.ones(n)
        mapper.get_link_state_input_port().FixValue(context, np.concatenate([q, 0.1 * np.ones(n)]))
        mapper.get_link_acceleration_input_port().FixValue(context, np.ones(n))
        mapper.get_link_jerk_input_port().FixValue(context, np.ones(n))
        for o in ORDERS:
            # A push along the arm, the direction it cannot move in.
            mapper.GetInputPort(f"cartesian_{o}").FixValue(context, np.array([0.0, 0.0, 0.5]))
        out = outputs(mapper, context)
        assert all(np.all(np.isfinite(o)) for o in out)
        # |J#| <= 1 / (2 sqrt(eps)) = 50: the velocity reference is at most 25 rad/s here.
        assert np.abs(out[0]).max() <= 0.5 / (2 * np.sqrt(1e-4)) + 1e-9
        assert max(np.abs(o).max() for o in out) < 1e8


def test_one_cached_computation_for_all_outputs(arm, monkeypatch):
    mapper = JacobianReferenceMapper(arm.plant, arm.tcp_frame)
    context = mapper.CreateDefaultContext()
    calls = []
    original = mapper._kin.derivatives_unchecked
    monkeypatch.setattr(
        mapper._kin, "derivatives_unchecked", lambda *a: calls.append(1) or original(*a)
    )
    fix_inputs(mapper, context, joint_trajectory(arm.n_dof), 0.1, cartesian_signal(3))
    outputs(mapper, context)
    assert len(calls) == 1
    outputs(mapper, context)
    assert len(calls) == 1
    mapper.get_link_jerk_input_port().FixValue(context, np.zeros(arm.n_dof))
    outputs(mapper, context)
    assert len(calls) == 2


def test_null_inputs_unconnected_means_no_null_motion(arm):
    n = arm.n_dof
    mapper = JacobianReferenceMapper(arm.plant, arm.tcp_frame, max_order=2)
    assert not mapper.HasInputPort("link_acceleration") and not mapper.HasInputPort(
        "cartesian_jerk"
    )
    assert mapper.num_output_ports() == 2
    context = mapper.CreateDefaultContext()
    q = joint_trajectory(n)
    mapper.get_link_state_input_port().FixValue(context, np.concatenate([q(0), q(0, 1)]))
    x = np.array([0.1, -0.05, 0.02])
    mapper.get_cartesian_velocity_input_port().FixValue(context, x)
    mapper.get_cartesian_acceleration_input_port().FixValue(context, np.zeros(3))
    J = TcpKinematics(arm.plant, arm.tcp_frame).jacobian(q(0))[3:]
    expected = J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(3), x)
    # J from the compiled chain kinematics vs Drake's: equal to round-off (the wrist's
    # entry is zero to round-off on the 5-DoF arm).
    np.testing.assert_allclose(
        mapper.get_joint_velocity_reference_output_port().Eval(context), expected, atol=1e-15
    )
    mapper.get_null_velocity_input_port().FixValue(context, np.ones(n))
    with pytest.raises(ValueError, match="null_acceleration"):
        mapper.get_joint_velocity_reference_output_port().Eval(context)


def test_builder_helpers_wire_the_reference_chain():
    builder = DiagramBuilder()
    arm = add_arm_plant(builder, n_dof=5)
    sources = [builder.AddSystem(ConstantVectorSource(np.array([0.1, 0.0, -0.1]))) for _ in ORDERS]
    ramp = AddRampUpScaler(builder, 3, sources=[s.get_output_port() for s in sources])
    mapper = AddJacobianReferenceMapper(builder, arm, references=ramp)
    pd = AddNullSpacePD(builder, arm, mapper=mapper)
    zeros = builder.AddSystem(ConstantVectorSource(np.zeros(5)))
    for port in ("link_acceleration", "link_jerk"):
        builder.Connect(zeros.get_output_port(), mapper.GetInputPort(port))
        builder.Connect(zeros.get_output_port(), pd.GetInputPort(port))
    builder.ExportOutput(mapper.get_joint_velocity_reference_output_port(), "qd")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    q = np.radians([0, 30, 0, 30, 0])
    arm.plant.SetPositions(arm.plant.GetMyMutableContextFromRoot(context), q + 0.1)
    context.SetTime(0.1)  # psi_velocity = 0.6
    J = TcpKinematics(arm.plant, arm.tcp_frame).jacobian(q + 0.1)[3:]
    P = J.T @ np.linalg.inv(J @ J.T + 1e-4 * np.eye(3))
    null = np.array([5, 5, 5, 5, 2]) * (q - (q + 0.1))
    expected = P @ (0.6 * np.array([0.1, 0.0, -0.1])) + (np.eye(5) - P @ J) @ null
    np.testing.assert_allclose(diagram.GetOutputPort("qd").Eval(context), expected, atol=1e-12)


def test_bad_input_is_rejected():
    arm, _ = make_arm_plant(5)
    plant, frame = arm.plant, arm.tcp_frame
    with pytest.raises(ValueError, match="task"):
        JacobianReferenceMapper(plant, frame, task="orientation")
    with pytest.raises(ValueError, match="epsilon"):
        JacobianReferenceMapper(plant, frame, epsilon=0.0)
    with pytest.raises(ValueError, match="epsilon"):
        JacobianReferenceMapper(plant, frame, epsilon=-1e-4)
    with pytest.raises(ValueError, match="max_order"):
        JacobianReferenceMapper(plant, frame, max_order=5)
    with pytest.raises(ValueError, match="form"):
        JacobianReferenceMapper(plant, frame, form="exact")
    mapper = JacobianReferenceMapper(plant, frame, max_order=1)
    context = mapper.CreateDefaultContext()
    with pytest.raises((RuntimeError, ValueError), match="size"):
        mapper.get_cartesian_velocity_input_port().FixValue(context, np.zeros(6))
    mapper.get_link_state_input_port().FixValue(context, np.r_[np.nan, np.zeros(9)])
    mapper.get_cartesian_velocity_input_port().FixValue(context, np.zeros(3))
    with pytest.raises(ValueError, match="link_state"):
        mapper.get_joint_velocity_reference_output_port().Eval(context)
    builder = DiagramBuilder()
    bad = builder.AddSystem(ConstantVectorSource(np.zeros(6)))
    mapper = builder.AddSystem(JacobianReferenceMapper(plant, frame))
    with pytest.raises((RuntimeError, ValueError), match="size"):
        builder.Connect(bad.get_output_port(), mapper.get_cartesian_velocity_input_port())


@pytest.mark.parametrize("max_order", [1, 3, 4])
@pytest.mark.parametrize("task", ["position", "pose"])
def test_numpy_reference_path_agrees_with_the_default_path(arm, task, max_order):
    """The system's numpy path (the fallback without numba) against its default path."""
    n = arm.n_dof
    q = joint_trajectory(n, seed=6)
    rng = np.random.default_rng(5)
    for form, t in (("thesis", 0.3), ("derivative", 1.1)):
        fast = JacobianReferenceMapper(
            arm.plant, arm.tcp_frame, task, max_order=max_order, form=form
        )
        ref = JacobianReferenceMapper(
            arm.plant, arm.tcp_frame, task, max_order=max_order, form=form
        )
        ref._compiled = ref._kin._compiled = False
        contexts = [fast.CreateDefaultContext(), ref.CreateDefaultContext()]
        # A pose task on 5 joints is rank deficient: J J^T + eps I has condition ~1e5 and each
        # order multiplies by |J#| ~ 1 / sqrt(eps), so rounding differences (LU inverse vs
        # Cholesky) reach ~1e-9 there; elsewhere the two paths agree to 1e-12.
        rel = 1e-8 if rank_deficient_task(arm, task) else 1e-12
        for with_null in (False, True):
            values = {"link_state": np.concatenate([q(t), q(t, 1)])}
            values["link_acceleration"], values["link_jerk"] = q(t, 2), q(t, 3)
            for p in range(fast.num_input_ports()):
                name = fast.get_input_port(p).get_name()
                if name.startswith("cartesian_") or (with_null and name.startswith("null_")):
                    values[name] = rng.uniform(-1.0, 1.0, fast.get_input_port(p).size())
            results = []
            for system, context in zip((fast, ref), contexts, strict=True):
                for name, value in values.items():
                    if system.HasInputPort(name):
                        system.GetInputPort(name).FixValue(context, value)
                results.append(
                    np.array([system.get_output_port(k).Eval(context) for k in range(max_order)])
                )
            scale = max(1.0, np.abs(results[1]).max())
            np.testing.assert_allclose(results[0], results[1], rtol=0, atol=rel * scale)


def rank_deficient_task(arm, task):
    return task == "pose" and arm.n_dof < 6


def test_joint_limit_weighting_matches_the_weighted_mapping(arm):
    from seds_drake.control.reference_mapping import joint_limit_weights, map_cartesian_references

    plant, n = arm.plant, arm.n_dof
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    mapper = JacobianReferenceMapper(plant, arm.tcp_frame, joint_limits=(lower, upper))
    plain = JacobianReferenceMapper(plant, arm.tcp_frame)
    q = joint_trajectory(n)
    x = cartesian_signal(3)
    t = 0.3
    shift = np.zeros(n)
    shift[0] = lower[0] + 0.01 - q(t)[0]  # joint 1 held 0.01 rad above its lower limit

    def q_near(s, k=0):
        return q(s, k) + shift if k == 0 else q(s, k)

    nulls = null_refs(n, q_near, t)
    results = {}
    for name, system in (("weighted", mapper), ("plain", plain)):
        context = system.CreateDefaultContext()
        fix_inputs(system, context, q_near, t, x, nulls)
        results[name] = outputs(system, context)
    weights = joint_limit_weights(q_near(t), lower, upper, 0.2, 0.01)
    assert weights[0] < 0.05 and np.all(weights[1:] == 1.0)
    kin = TcpKinematics(plant, arm.tcp_frame)
    J = [Jk[3:] for Jk in kin.derivatives(q_near(t), *(q_near(t, k) for k in (1, 2, 3)))]
    expected = map_cartesian_references(J, [x(t, k) for k in range(4)], nulls, weights=weights)
    for got, want in zip(results["weighted"], expected, strict=True):
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)
    # The null-space motion (towards the nominal posture) reaches joint 1 unprojected:
    # it moves away from its limit, where the plain projector sends it into it.
    assert results["weighted"][0][0] > 0.5 > results["plain"][0][0]
    # Without null-space motion the weighting changes nothing: the task part is the thesis's.
    task = {}
    for name, system in (("weighted", mapper), ("plain", plain)):
        context = system.CreateDefaultContext()
        fix_inputs(system, context, q_near, t, x)
        task[name] = outputs(system, context)
    for a, b in zip(task["weighted"], task["plain"], strict=True):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="joint_limits"):
        JacobianReferenceMapper(plant, arm.tcp_frame, joint_limits=(upper, lower))
