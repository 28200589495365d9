"""SedsSystem: ports, outputs against the model, caching, scale parameter, closed loop."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, Integrator
from seds_drake.systems.seds_system import AddSedsSystem, SedsSystem

from seds_drake.ds.seds import random_stable_seds

NAMES = ("velocity", "acceleration", "jerk", "snap")


def _model(d=3, attractor=None):
    return random_stable_seds(8, d, np.random.default_rng(11), attractor=attractor)


def test_ports_and_outputs_match_model():
    model = _model(attractor=np.array([0.05, -0.1, 0.2]))
    system = SedsSystem(model, scale=2.5)
    assert system.num_input_ports() == 2 and system.num_output_ports() == 4
    assert system.get_position_input_port().get_name() == "position"
    assert system.get_target_position_input_port().get_name() == "target_position"
    getters = (
        system.get_velocity_output_port,
        system.get_acceleration_output_port,
        system.get_jerk_output_port,
        system.get_snap_output_port,
    )
    for name, get in zip(NAMES, getters, strict=True):
        assert get().get_name() == name and get().size() == 3
    context = system.CreateDefaultContext()
    position = np.array([0.4, 0.3, -0.2])
    target = np.array([0.1, -0.2, 0.3])
    system.get_position_input_port().FixValue(context, position)
    system.get_target_position_input_port().FixValue(context, target)
    expected = model.derivatives(position - target + model.attractor_, order=4, scale=2.5)
    for n, get in enumerate(getters):
        np.testing.assert_array_equal(get().Eval(context), expected[n])
    # at the target every output vanishes
    system.get_position_input_port().FixValue(context, target)
    for get in getters:
        np.testing.assert_allclose(get().Eval(context), 0.0, atol=1e-12)


def test_scale_parameter_scales_order_n_by_s_power_n():
    model = _model()
    system = SedsSystem(model)
    context = system.CreateDefaultContext()
    system.get_position_input_port().FixValue(context, [0.5, -0.4, 0.1])
    system.get_target_position_input_port().FixValue(context, np.zeros(3))
    assert system.get_scale(context) == 1.0
    base = [system.GetOutputPort(n).Eval(context) for n in NAMES]
    system.set_scale(context, 5.0)
    assert system.get_scale(context) == 5.0
    for n, name in enumerate(NAMES):
        np.testing.assert_allclose(
            system.GetOutputPort(name).Eval(context), 5.0 ** (n + 1) * base[n], rtol=1e-12
        )
    with pytest.raises(ValueError, match="finite"):
        system.set_scale(context, np.inf)


def test_one_model_evaluation_per_input_change():
    model = _model()
    calls = []
    original = model.derivatives

    def counting(*args, **kwargs):
        calls.append(args)
        return original(*args, **kwargs)

    model.derivatives = counting
    system = SedsSystem(model, max_order=4)
    context = system.CreateDefaultContext()
    system.get_position_input_port().FixValue(context, [0.2, 0.1, 0.0])
    system.get_target_position_input_port().FixValue(context, np.zeros(3))
    for name in NAMES:
        system.GetOutputPort(name).Eval(context)
    assert len(calls) == 1
    system.get_position_input_port().FixValue(context, [0.3, 0.1, 0.0])
    for name in NAMES:
        system.GetOutputPort(name).Eval(context)
    assert len(calls) == 2


def test_max_order_limits_outputs():
    system = SedsSystem(_model(d=2), max_order=2)
    assert [system.get_output_port(i).get_name() for i in range(system.num_output_ports())] == list(
        NAMES[:2]
    )
    with pytest.raises(ValueError, match="max_order"):
        system.get_jerk_output_port()
    context = system.CreateDefaultContext()
    system.get_position_input_port().FixValue(context, [0.3, 0.2])
    system.get_target_position_input_port().FixValue(context, [0.0, 0.0])
    expected = system.model.derivatives(np.array([0.3, 0.2]), order=2)
    np.testing.assert_array_equal(system.get_acceleration_output_port().Eval(context), expected[1])


def test_construction_validation_and_nan_input():
    model = _model()
    for bad in (0, 5, 2.5, True):
        with pytest.raises(ValueError, match="max_order"):
            SedsSystem(model, max_order=bad)
    with pytest.raises(ValueError, match="scale"):
        SedsSystem(model, scale=np.nan)
    with pytest.raises(ValueError, match="SEDS model"):
        SedsSystem(object())
    from seds_drake.ds.seds import SEDS

    with pytest.raises(ValueError, match="SEDS model"):
        SedsSystem(SEDS())
    system = SedsSystem(model)
    context = system.CreateDefaultContext()
    system.get_position_input_port().FixValue(context, [np.nan, 0.0, 0.0])
    system.get_target_position_input_port().FixValue(context, np.zeros(3))
    with pytest.raises(ValueError, match="NaN"):
        system.get_velocity_output_port().Eval(context)


@pytest.mark.parametrize("bad", [0.0, -5.0])
def test_zero_or_negative_scale_is_rejected(bad):
    model = _model()
    with pytest.raises(ValueError, match="scale must be a finite number > 0"):
        SedsSystem(model, scale=bad)
    system = SedsSystem(model)
    context = system.CreateDefaultContext()
    with pytest.raises(ValueError, match="scale must be a finite number > 0"):
        system.set_scale(context, bad)


def test_unstable_model_is_rejected():
    from seds_drake.ds.seds import SEDS

    model = _model()
    cov = model.covariances_.copy()
    cov[0, 3:, :3] *= -1
    cov[0, :3, 3:] *= -1
    means = model.means_.copy()
    means[0, 3:] *= -1
    unstable = SEDS.from_gmm(model.priors_, means, cov)
    with pytest.raises(ValueError, match=r"model is not usable: SEDS model is not stable: A_\[0\]"):
        SedsSystem(unstable)


def test_closed_loop_reaches_target_in_diagram():
    """position' = velocity: the diagram's flow is the model's rollout and ends at the target."""
    model = _model()
    target = np.array([0.3, -0.2, 0.1])
    start = np.array([1.2, 0.8, -0.9])
    builder = DiagramBuilder()
    seds = AddSedsSystem(builder, model, scale=1.5, max_order=3, name="seds_ref")
    assert seds.get_name() == "seds_ref"
    integrator = builder.AddSystem(Integrator(3))
    goal = builder.AddSystem(ConstantVectorSource(target))
    builder.Connect(seds.get_velocity_output_port(), integrator.get_input_port())
    builder.Connect(integrator.get_output_port(), seds.get_position_input_port())
    builder.Connect(goal.get_output_port(), seds.get_target_position_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    integrator.set_integral_value(integrator.GetMyMutableContextFromRoot(context), start)
    simulator.get_mutable_integrator().set_target_accuracy(1e-8)
    simulator.AdvanceTo(1.0)
    from seds_drake.ds.rollout import rollout

    ref = rollout(
        model, start - target + model.attractor_, dt=1e-3, n_steps=1000, method="rk4", scale=1.5
    )
    position = integrator.get_output_port().Eval(integrator.GetMyContextFromRoot(context))
    np.testing.assert_allclose(position - target + model.attractor_, ref.final, atol=1e-5)
    simulator.AdvanceTo(20.0)
    position = integrator.get_output_port().Eval(integrator.GetMyContextFromRoot(context))
    assert np.linalg.norm(position - target) < 1e-4
