"""ReachingConfig: defaults, validation, copies, and the Drake SimulatorConfig it carries."""

import copy
import math
import pickle

import pytest
from pydrake.systems.analysis import (
    ApplySimulatorConfig,
    ResetIntegratorFromFlags,
    Simulator,
    SimulatorConfig,
)
from pydrake.systems.primitives import Integrator
from seds_drake.diagrams.reaching import INTEGRATORS, Event, ReachingConfig


def _integrator_settings(simulator: Simulator) -> dict:
    integrator = simulator.get_integrator()
    accuracy = integrator.get_target_accuracy()
    return {
        "type": type(integrator).__name__,
        "max_step": integrator.get_maximum_step_size(),
        "fixed_step": integrator.get_fixed_step_mode(),
        "accuracy": None if math.isnan(accuracy) else accuracy,
        "realtime_rate": simulator.get_target_realtime_rate(),
    }


@pytest.mark.parametrize("scheme", INTEGRATORS)
def test_simulator_config_sets_the_integrator_as_the_flags_did(scheme):
    """The settings are those of ResetIntegratorFromFlags(scheme, control period) in fixed-step
    mode (ExtractSimulatorConfig cannot describe a fixed-step integrator, so the fields are
    compared one by one)."""
    config = ReachingConfig()
    config.simulator.integration_scheme = scheme
    config.validate()
    by_flags = Simulator(Integrator(2))
    ResetIntegratorFromFlags(by_flags, scheme, config.control_period)
    by_flags.get_mutable_integrator().set_fixed_step_mode(True)
    by_config = Simulator(Integrator(2))
    ApplySimulatorConfig(config.simulator, by_config)
    assert _integrator_settings(by_config) == _integrator_settings(by_flags)


def test_default_simulator_is_rk3_with_fixed_1ms_steps():
    sim = ReachingConfig().simulator
    assert sim.integration_scheme == "runge_kutta3"
    assert sim.max_step_size == ReachingConfig().control_period == 1e-3
    assert sim.accuracy == 1e-4 and not sim.use_error_control
    assert sim.target_realtime_rate == 0.0 and not sim.publish_every_time_step
    assert sim.start_time == 0.0


def test_equality_copies_and_pickling():
    a = ReachingConfig(scale=5.0)
    assert a == ReachingConfig(scale=5.0)
    assert a != ReachingConfig(scale=2.0)
    other = ReachingConfig(scale=5.0)
    other.simulator.accuracy = 1e-6
    assert a != other
    for b in (copy.deepcopy(a), pickle.loads(pickle.dumps(a)), a.replace(scale=5.0)):
        assert b == a
        assert b.simulator is not a.simulator
    changed = a.replace(simulator=SimulatorConfig(integration_scheme="runge_kutta5"))
    assert changed.simulator.integration_scheme == "runge_kutta5"
    assert a.simulator.integration_scheme == "runge_kutta3"


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("integration_scheme", "implicit_euler", "simulator.integration_scheme"),
        ("max_step_size", 0.0, "simulator.max_step_size"),
        ("accuracy", -1.0, "simulator.accuracy"),
        ("target_realtime_rate", -1.0, "simulator.target_realtime_rate"),
        ("start_time", 1.0, "simulator.start_time"),
    ],
)
def test_bad_simulator_settings_are_named(field, value, match):
    sim = SimulatorConfig()
    setattr(sim, field, value)
    with pytest.raises(ValueError, match=match):
        ReachingConfig(simulator=sim)
    config = ReachingConfig()
    with pytest.raises(ValueError, match=match):
        config.replace(simulator=sim)
    setattr(config.simulator, field, value)  # changed in place: validate() finds it
    with pytest.raises(ValueError, match=match):
        config.validate()


def test_events_keep_their_values_as_float_lists():
    a = Event(0.3, "target", (0.1, 0, 0))
    assert a.value == [0.1, 0.0, 0.0] and a == Event(0.3, "target", [0.1, 0.0, 0.0])
    with pytest.raises(ValueError, match="6 numbers"):
        Event(1.0, "wrench", (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="time"):
        Event(-1.0, "target", (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="sequence"):
        Event(1.0, "target", 3.0)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("link_damping", "viscous"),
        ("actuation_delay_ticks", -1),
        ("actuation_delay_ticks", 0.5),
        ("actuation_delay_ticks", True),
        ("spring_stiffness_scale", 0.0),
        ("spring_stiffness_scale", math.inf),
        ("joint_speed_fraction", 0.0),
        ("joint_speed_fraction", -0.5),
        ("joint_speed_fraction", math.nan),
        ("joint_speed_fraction", math.inf),
    ],
)
def test_bad_fidelity_options_are_named(field, value):
    with pytest.raises(ValueError, match=field):
        ReachingConfig(**{field: value})


def test_fidelity_options_default_to_the_ideal_arm():
    config = ReachingConfig()
    assert config.link_damping == "modal"
    assert config.actuation_delay_ticks == 0
    assert config.spring_stiffness_scale == 1.0


def test_joint_speed_limits_are_the_fraction_of_the_urdf_limits():
    from seds_drake.diagrams.arm import make_arm_plant
    from seds_drake.diagrams.reaching import joint_speed_limits

    arm, _ = make_arm_plant(5)
    assert joint_speed_limits(ReachingConfig(), arm) is None
    # the URDF's velocity limits of the first five joints: 4 rad/s, the wrist 5 rad/s
    limits = joint_speed_limits(ReachingConfig(joint_speed_fraction=0.8), arm)
    assert list(limits) == pytest.approx([3.2, 3.2, 3.2, 3.2, 4.0])
