"""A reaching run keeps everything in its Context: simulations of one diagram do not interfere.

Two simulations of one diagram, advanced in turn, must give bit for bit what
each gives alone on a diagram of its own (signals and final state), for the
fast controller (its record and speed guard are in the context) and the
modular one; a cloned context keeps its own record.
"""

from __future__ import annotations

import numpy as np
import pytest
from seds_drake.diagrams.reaching import (
    ReachingConfig,
    ReachingDiverged,
    ReachingSimulation,
    build_reaching_diagram,
    simulate_reaching,
)
from seds_drake.diagrams.scenarios import DEFAULT_START_OFFSET
from seds_drake.diagrams.workspace import robot_frame_origin, solve_configuration

from seds_drake.data.synthetic import TARGET
from seds_drake.ds.seds import random_stable_seds

# Stops that fall between ticks and integrator steps as well as on them.
TIMES = (0.0125, 0.03, 0.05, 0.0725, 0.1, 0.15)


@pytest.fixture(scope="module")
def seds_model():
    # Any stable model will do: the runs are compared with each other, not with a motion.
    model = random_stable_seds(4, 3, np.random.default_rng(7))
    model.attractor_ = np.zeros(3)
    return model


def _starts(reaching):
    target = np.asarray(TARGET) + robot_frame_origin(reaching.arm)
    other = target + np.array([0.03, -0.02, 0.04])
    q_a = solve_configuration(reaching.arm, target + np.asarray(DEFAULT_START_OFFSET))
    q_b = solve_configuration(reaching.arm, other - np.array([0.1, 0.05, -0.08]))
    return (q_a, target), (q_b, other)


def _state(context) -> list[np.ndarray]:
    discrete = context.get_discrete_state()
    return [context.get_continuous_state_vector().CopyToVector()] + [
        discrete.get_vector(i).CopyToVector() for i in range(discrete.num_groups())
    ]


def _assert_same(run, alone):
    t, signals = run.signals()
    t_alone, signals_alone = alone.signals()
    assert len(t) > 50
    np.testing.assert_array_equal(t, t_alone)
    assert signals.keys() == signals_alone.keys()
    for name in signals:
        np.testing.assert_array_equal(signals[name], signals_alone[name], err_msg=name)
    for mine, theirs in zip(_state(run.context), _state(alone.context), strict=True):
        np.testing.assert_array_equal(mine, theirs)


@pytest.mark.parametrize("controller", ["fast", "modular"])
def test_two_simulations_of_one_diagram_in_turn_match_separate_runs(seds_model, controller):
    config = ReachingConfig(scale=5.0, controller=controller, log_period=0.001)
    shared = build_reaching_diagram(config, seds_model)
    (q_a, target_a), (q_b, target_b) = _starts(shared)
    a = ReachingSimulation(shared, q_a, target_a)
    b = ReachingSimulation(shared, q_b, target_b)
    alone_a = ReachingSimulation(build_reaching_diagram(config, seds_model), q_a, target_a)
    alone_b = ReachingSimulation(build_reaching_diagram(config, seds_model), q_b, target_b)
    for t in TIMES:
        a.advance_to(t)
        b.advance_to(t)
    for t in TIMES:
        alone_a.advance_to(t)
    for t in TIMES:
        alone_b.advance_to(t)
    _assert_same(a, alone_a)
    _assert_same(b, alone_b)
    # The two runs do differ (the comparison above could tell them apart).
    assert not np.array_equal(a.signals()[1]["motor_torque"], b.signals()[1]["motor_torque"])


@pytest.mark.parametrize("controller", ["fast", "modular"])
def test_each_simulation_keeps_its_own_speed_guard(seds_model, controller):
    config = ReachingConfig(scale=5.0, controller=controller, log_period=0.001)
    shared = build_reaching_diagram(config, seds_model)
    (q_a, target_a), _ = _starts(shared)
    kept = ReachingSimulation(shared, q_a, target_a)
    tight = ReachingSimulation(shared, q_a, target_a, max_joint_speed=1e-3)
    kept.advance_to(0.05)
    with pytest.raises(ReachingDiverged, match="link speed exceeded 0.001 rad/s"):
        tight.advance_to(0.05)
    kept.advance_to(0.1)  # the tight guard of the other simulation does not reach this one
    alone = ReachingSimulation(build_reaching_diagram(config, seds_model), q_a, target_a)
    alone.advance_to(0.05)
    alone.advance_to(0.1)
    _assert_same(kept, alone)
    # simulate_reaching sets its guard in its own context, not in the diagram
    assert simulate_reaching(shared, q_a, target_a, 0.05).t.size > 0


def test_a_cloned_context_keeps_its_own_record(seds_model):
    config = ReachingConfig(scale=5.0, log_period=0.001)
    reaching = build_reaching_diagram(config, seds_model)
    (q_a, target_a), _ = _starts(reaching)
    run = ReachingSimulation(reaching, q_a, target_a)
    run.advance_to(0.02)
    clone = run.context.Clone()
    t_then, signals_then = run.signals()
    run.advance_to(0.06)
    t_clone, signals_clone = run.signals(clone)
    np.testing.assert_array_equal(t_clone, t_then)
    np.testing.assert_array_equal(signals_clone["motor_torque"], signals_then["motor_torque"])
    t_now, signals_now = run.signals()
    assert t_now.size > t_clone.size + 30
    np.testing.assert_array_equal(signals_now["motor_torque"][: t_clone.size],
                                  signals_clone["motor_torque"])
    record = reaching.controller.get_record(clone)
    assert record is not reaching.controller.get_record(run.context)

