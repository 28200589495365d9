"""QuatDSSystem: ports, frames, normalisation and errors, against the model it wraps."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource
from scipy.spatial.transform import Rotation
from seds_drake.systems.quatds_system import AddQuatDSSystem, QuatDSSystem

from seds_drake.core import quaternion as Q
from seds_drake.ds.quatds import QuatDS


@pytest.fixture(scope="module")
def model() -> QuatDS:
    rng = np.random.default_rng(1)
    att = Q.random_unit_quaternions(1, rng)[0]
    t = np.arange(0.0, 6.0, 0.01)
    demos = []
    for _ in range(4):
        rv = np.exp(-t)[:, None] * rng.normal(size=3)
        demos.append((t, Q.multiply(att, Q.from_rotation_vector(rv))))
    return QuatDS(n_components=2).fit(demos)


def _eval(system, q, target=None):
    context = system.CreateDefaultContext()
    system.get_orientation_input_port().FixValue(context, q)
    if target is not None:
        system.get_target_orientation_input_port().FixValue(context, target)
    return system.get_angular_velocity_output_port().Eval(context)


def test_ports_are_named_and_sized(model):
    system = QuatDSSystem(model)
    assert system.get_orientation_input_port().get_name() == "orientation"
    assert system.get_orientation_input_port().size() == 4
    assert system.get_target_orientation_input_port().get_name() == "target_orientation"
    assert system.get_angular_velocity_output_port().get_name() == "angular_velocity"
    assert system.get_angular_velocity_output_port().size() == 3
    assert system.GetInputPort("orientation") is not None


def test_world_and_body_frames(model):
    q = Q.random_unit_quaternions(1, 2)[0]
    goal = Q.random_unit_quaternions(1, 3)[0]
    body = _eval(QuatDSSystem(model, frame="body"), q, goal)
    world = _eval(QuatDSSystem(model), q, goal)
    np.testing.assert_allclose(body, model.angular_velocity(q, target=goal, frame="body"))
    # world = R_WB(q) body, with scipy (scalar last) as the independent rotation
    np.testing.assert_allclose(world, Rotation.from_quat(q[[1, 2, 3, 0]]).apply(body), atol=1e-12)


def test_unconnected_target_means_attractor_and_inputs_are_normalised(model):
    q = Q.random_unit_quaternions(1, 4)[0]
    system = QuatDSSystem(model)
    expected = model.angular_velocity(q, frame="world")
    np.testing.assert_allclose(_eval(system, q), expected)
    np.testing.assert_allclose(_eval(system, 3.0 * q, model.attractor_ * 0.5), expected, atol=1e-12)
    np.testing.assert_allclose(_eval(system, -q), expected, atol=1e-12)


def test_zero_quaternion_and_bad_construction_raise(model):
    system = QuatDSSystem(model)
    with pytest.raises(ValueError, match="zero"):
        _eval(system, np.zeros(4))
    with pytest.raises(ValueError, match="zero"):
        _eval(system, np.array([1.0, 0, 0, 0]), np.zeros(4))
    with pytest.raises(ValueError, match="NaN"):
        _eval(system, np.array([np.nan, 0, 0, 1.0]))
    with pytest.raises(ValueError, match="frame"):
        QuatDSSystem(model, frame="tool")
    with pytest.raises(ValueError, match="fitted"):
        QuatDSSystem(QuatDS())


def test_unstable_model_is_rejected(model, tmp_path):
    bad = QuatDS.load(model.save(tmp_path / "copy.npz"))
    bad.A_ = -bad.A_
    bad._prepare()
    with pytest.raises(ValueError, match=r"model is not usable: QuatDS model is not stable"):
        QuatDSSystem(bad)


def test_add_helper_wires_sources_in_a_diagram(model):
    builder = DiagramBuilder()
    q = Q.random_unit_quaternions(1, 5)[0]
    goal = Q.random_unit_quaternions(1, 6)[0]
    src_q = builder.AddSystem(ConstantVectorSource(q))
    src_g = builder.AddSystem(ConstantVectorSource(goal))
    system = AddQuatDSSystem(
        builder,
        model,
        frame="body",
        orientation_source=src_q.get_output_port(),
        target_source=src_g.get_output_port(),
    )
    builder.ExportOutput(system.get_angular_velocity_output_port(), "omega")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    out = diagram.GetOutputPort("omega").Eval(context)
    np.testing.assert_allclose(out, model.angular_velocity(q, target=goal))
    assert system.get_name() == "quatds"


def _orientation_integrator(dt: float):
    """Discrete q+ = q o exp(omega_B dt): a plant stand-in for a closed loop (test only)."""
    from pydrake.systems.framework import LeafSystem

    class Integrator(LeafSystem):
        def __init__(self):
            super().__init__()
            self._state = self.DeclareDiscreteState(4)
            self.DeclareVectorInputPort("angular_velocity", 3)
            self.DeclareStateOutputPort("orientation", self._state)
            self.DeclarePeriodicDiscreteUpdateEvent(dt, 0.0, self._update)

        def _update(self, context, discrete_state):
            q = context.get_discrete_state_vector().CopyToVector()
            w = self.get_input_port(0).Eval(context)
            q_next = Q.multiply(q, Q.from_rotation_vector(w * dt))
            discrete_state.get_mutable_vector().SetFromVector(q_next / np.linalg.norm(q_next))

    return Integrator()


def test_closed_loop_simulation_matches_rollout(model):
    from pydrake.systems.analysis import Simulator

    q0 = Q.random_unit_quaternions(1, 12)[0]
    goal = Q.random_unit_quaternions(1, 13)[0]
    dt = model.dt_
    builder = DiagramBuilder()
    integrator = builder.AddSystem(_orientation_integrator(dt))
    src_g = builder.AddSystem(ConstantVectorSource(goal))
    system = AddQuatDSSystem(
        builder,
        model,
        frame="body",
        orientation_source=integrator.get_output_port(0),
        target_source=src_g.get_output_port(),
    )
    builder.Connect(system.get_angular_velocity_output_port(), integrator.get_input_port(0))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    ctx = integrator.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    ctx.get_mutable_discrete_state_vector().SetFromVector(q0)
    steps = 300
    simulator.AdvanceTo(steps * dt - 1e-9)
    q_sim = ctx.get_discrete_state_vector().CopyToVector()
    q_ref = model.rollout(q0, dt, steps, target=goal)[-1]
    assert Q.rotation_angle(q_sim, q_ref) < 1e-9
