"""Tests of RampUpScaler against the closed form (5.10) psi(t) = min(1, rho t)."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource
from seds_drake.systems.ramp_up_scaler import AddRampUpScaler, RampUpScaler, ramp_up_factor

NAMES = ("velocity", "acceleration", "jerk", "snap")


def test_default_rates_are_the_thesis_ones():
    rates = RampUpScaler(3).rates
    np.testing.assert_array_equal(rates[:3], [6.0, 20.0, 50.0])  # thesis (5.10)
    assert rates[3] > 0


@pytest.mark.parametrize("start", [0.0, 0.25])
def test_outputs_against_closed_form(start):
    rates = (6.0, 20.0, 50.0, 125.0)
    scaler = RampUpScaler(3, rates, start_time=start)
    context = scaler.CreateDefaultContext()
    rng = np.random.default_rng(0)
    inputs = [rng.standard_normal(3) for _ in NAMES]
    for name, value in zip(NAMES, inputs, strict=True):
        scaler.GetInputPort(name).FixValue(context, value)
    for t in (0.0, start - 0.1, start + 0.001, start + 0.03, start + 0.1, start + 0.2, 5.0):
        context.SetTime(t)
        for name, value, rho in zip(NAMES, inputs, rates, strict=True):
            elapsed = t - start
            psi = 0.0 if elapsed <= 0 else (rho * elapsed if rho * elapsed < 1 else 1.0)
            np.testing.assert_allclose(
                scaler.GetOutputPort(name).Eval(context), psi * value, rtol=1e-14
            )
    assert ramp_up_factor(start + 1 / 12, 6.0, start) == pytest.approx(0.5)
    np.testing.assert_allclose(scaler.ramp_up_factors(start + 0.01), [0.06, 0.2, 0.5, 1.0])


def test_fewer_orders_declare_fewer_ports():
    scaler = RampUpScaler(2, n_orders=2)
    assert scaler.num_input_ports() == 2 and scaler.num_output_ports() == 2
    assert not scaler.HasInputPort("jerk")
    assert scaler.get_acceleration_output_port().get_name() == "acceleration"


def test_add_ramp_up_scaler_connects_sources():
    builder = DiagramBuilder()
    sources = [builder.AddSystem(ConstantVectorSource(np.full(2, k + 1.0))) for k in range(4)]
    scaler = AddRampUpScaler(builder, 2, sources=[s.get_output_port() for s in sources])
    for name in NAMES:
        builder.ExportOutput(scaler.GetOutputPort(name), name)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    context.SetTime(0.02)
    expected = [0.12 * 1, 0.4 * 2, 1.0 * 3, 1.0 * 4]
    for name, e in zip(NAMES, expected, strict=True):
        np.testing.assert_allclose(diagram.GetOutputPort(name).Eval(context), [e, e])


def test_bad_input_is_rejected():
    with pytest.raises(ValueError, match="rates"):
        RampUpScaler(3, rates=(6.0, 0.0, 50.0, 1.0))
    with pytest.raises(ValueError, match="rates"):
        RampUpScaler(3, rates=(6.0, -1.0, 50.0, 1.0))
    with pytest.raises(ValueError, match="need 4 rates"):
        RampUpScaler(3, rates=(6.0, 20.0))
    with pytest.raises(ValueError, match="n_orders"):
        RampUpScaler(3, n_orders=5)
    with pytest.raises(ValueError, match="size"):
        RampUpScaler(0)
    with pytest.raises(ValueError, match="start_time"):
        RampUpScaler(3, start_time=np.nan)
    scaler = RampUpScaler(3, n_orders=1)
    context = scaler.CreateDefaultContext()
    scaler.get_velocity_input_port().FixValue(context, np.array([0.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match="NaN"):
        scaler.get_velocity_output_port().Eval(context)
    with pytest.raises((RuntimeError, ValueError), match="size"):
        scaler.get_velocity_input_port().FixValue(context, np.zeros(4))
