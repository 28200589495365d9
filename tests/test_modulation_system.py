"""ObstacleModulationSystem: its outputs are ModulatedSEDS's, retargeting keeps the obstacles."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource
from seds_drake.systems.obstacle_modulation import ObstacleModulationSystem
from seds_drake.systems.seds_system import SedsSystem
from test_modulation import OBSTACLES, model

from seds_drake.ds.modulation import ModulatedSEDS
from seds_drake.ds.obstacles import ObstacleField
from seds_drake.ds.speed_limit import SpeedLimitedSEDS


def outputs(system, position, target, scale=2.0):
    context = system.CreateDefaultContext()
    system.get_position_input_port().FixValue(context, position)
    system.get_target_position_input_port().FixValue(context, target)
    system.set_scale(context, scale)
    ports = (
        system.get_velocity_output_port(),
        system.get_acceleration_output_port(),
        system.get_jerk_output_port(),
        system.get_snap_output_port(),
    )
    return np.array([p.Eval(context) for p in ports])


@pytest.mark.parametrize(("max_speed", "surface_speed"), [(None, None), (0.3, None), (0.3, 0.1)])
def test_outputs_are_the_modulated_derivatives_for_any_target(max_speed, surface_speed):
    m = model()
    field = ObstacleField(OBSTACLES, margin_m=0.02)
    system = ObstacleModulationSystem(
        m, field, max_speed=max_speed, surface_speed=surface_speed
    )
    flow_model = m if max_speed is None else SpeedLimitedSEDS(m, max_speed)
    for target in (np.zeros(3), np.array([0.05, -0.04, 0.02])):
        flow = ModulatedSEDS(flow_model, field, target, surface_speed=surface_speed)
        position = np.array([0.15, 0.15, 0.05])
        expected = flow.reference_derivatives(flow.to_model(position)[None], 4, 2.0)[:, 0]
        got = outputs(system, position, target)
        for n in range(4):
            assert np.abs(got[n] - expected[n]).max() <= 1e-10 * np.abs(expected[n]).max()


def test_far_from_obstacles_it_equals_seds_system():
    m = model()
    field = ObstacleField(OBSTACLES, margin_m=0.02)
    system = ObstacleModulationSystem(m, field, max_speed=0.3)
    plain = SedsSystem(m, max_speed=0.3)
    position, target = np.array([2.0, -1.5, 1.0]), np.array([1.9, -1.4, 1.0])
    np.testing.assert_allclose(
        outputs(system, position, target), outputs(plain, position, target), rtol=1e-12, atol=0
    )


def test_in_a_diagram_and_bad_targets():
    m = model()
    field = ObstacleField(OBSTACLES, margin_m=0.02)
    builder = DiagramBuilder()
    system = builder.AddSystem(ObstacleModulationSystem(m, field, max_order=2))
    p = builder.AddSystem(ConstantVectorSource([0.15, 0.15, 0.05]))
    t = builder.AddSystem(ConstantVectorSource(OBSTACLES[0]["center"]))
    builder.Connect(p.get_output_port(), system.get_position_input_port())
    builder.Connect(t.get_output_port(), system.get_target_position_input_port())
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    with pytest.raises(ValueError, match="target .* inside obstacle 'ball'"):
        system.get_velocity_output_port().Eval(system.GetMyContextFromRoot(context))
    with pytest.raises(ValueError, match="up to order 2"):
        system.get_jerk_output_port()
    with pytest.raises(ValueError, match="inside obstacle 'ball'"):
        ObstacleModulationSystem(m, field, target=OBSTACLES[0]["center"])
