"""JointSpeedLimiter: its outputs against the numpy reference, its ports and its checks."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource
from seds_drake.systems.joint_speed_limiter import AddJointSpeedLimiter, JointSpeedLimiter

from seds_drake.ds.speed_limit import joint_speed_limited_references, time_scaled_derivatives

NAMES = ("velocity", "acceleration", "jerk", "snap")
LIMITS = np.array([4.0, 4.0, 4.0, 4.0, 5.0])


def _refs(order: int, speed: float = 6.0) -> np.ndarray:
    return np.random.default_rng(order).normal(0.0, speed, (order, LIMITS.size))


@pytest.mark.parametrize("order", [1, 2, 3, 4])
def test_outputs_are_the_limited_references(order):
    limiter = JointSpeedLimiter(LIMITS, n_orders=order)
    context = limiter.CreateDefaultContext()
    refs = _refs(order)
    for k in range(order):
        limiter.GetInputPort(f"joint_{NAMES[k]}_reference").FixValue(context, refs[k])
    # the batched numpy path (order, 1, n) is the independent reference
    expected = time_scaled_derivatives((refs / LIMITS)[:, None], 1.0)[:, 0] * LIMITS
    for k in range(order):
        got = limiter.GetOutputPort(f"joint_{NAMES[k]}_reference").Eval(context)
        np.testing.assert_allclose(got, expected[k], rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(
        limiter.get_output_port(0).Eval(context), joint_speed_limited_references(refs, LIMITS)[0]
    )
    # fast references are slowed below the limits, slow ones kept
    assert np.linalg.norm(limiter.get_output_port(0).Eval(context) / LIMITS) < 1.0
    assert np.linalg.norm(refs[0] / LIMITS) > 1.0


def test_an_order_depends_on_the_orders_up_to_it_only():
    limiter = JointSpeedLimiter(LIMITS, n_orders=3)
    context = limiter.CreateDefaultContext()
    refs = _refs(3)
    for k in range(3):
        limiter.get_input_port(k).FixValue(context, refs[k])
    before = [limiter.get_output_port(k).Eval(context).copy() for k in range(3)]
    limiter.get_input_port(2).FixValue(context, 2.0 * refs[2])  # the jerk only
    np.testing.assert_array_equal(limiter.get_output_port(0).Eval(context), before[0])
    np.testing.assert_array_equal(limiter.get_output_port(1).Eval(context), before[1])
    assert not np.allclose(limiter.get_output_port(2).Eval(context), before[2])


def test_bad_limits_and_inputs_are_named():
    for bad in ([4.0, 0.0], [4.0, np.inf], [-1.0]):
        with pytest.raises(ValueError, match="joint speed limits"):
            JointSpeedLimiter(bad)
    with pytest.raises(ValueError, match="n_orders"):
        JointSpeedLimiter(LIMITS, n_orders=5)
    limiter = JointSpeedLimiter(LIMITS, n_orders=1)
    context = limiter.CreateDefaultContext()
    limiter.get_input_port(0).FixValue(context, np.full(LIMITS.size, np.nan))
    with pytest.raises(ValueError, match="joint_velocity_reference"):
        limiter.get_output_port(0).Eval(context)


def test_add_connects_the_sources():
    builder = DiagramBuilder()
    refs = _refs(2)
    sources = [builder.AddSystem(ConstantVectorSource(r)).get_output_port() for r in refs]
    limiter = AddJointSpeedLimiter(builder, LIMITS, n_orders=2, sources=sources)
    diagram = builder.Build()
    context = limiter.GetMyContextFromRoot(diagram.CreateDefaultContext())
    np.testing.assert_array_equal(
        limiter.get_output_port(1).Eval(context), joint_speed_limited_references(refs, LIMITS)[1]
    )
    with pytest.raises(ValueError, match="source ports"):
        AddJointSpeedLimiter(DiagramBuilder(), LIMITS, n_orders=1, sources=sources)
