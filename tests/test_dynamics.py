"""Tests of ChainDynamics: M, C v, g and the inverse dynamics against the plant and each other."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    MultibodyForces,
    PrismaticJoint,
    RevoluteJoint,
    SpatialInertia,
    WeldJoint,
)
from seds_drake.diagrams.arm import make_arm_plant

from seds_drake.arm import dynamics
from seds_drake.arm.dynamics import PARAM_COLUMNS, ChainDynamics

RTOL = 1e-10
STATES = 25


def _random_pose(rng: np.random.Generator, scale: float = 0.2) -> RigidTransform:
    rpy = RollPitchYaw(rng.uniform(-np.pi, np.pi, 3))
    return RigidTransform(RotationMatrix(rpy), rng.uniform(-scale, scale, 3))


def _random_inertia(rng: np.random.Generator) -> SpatialInertia:
    """A solid box of random mass and size, rotated and with its centre of mass off the origin."""
    box = SpatialInertia.SolidBoxWithMass(rng.uniform(0.5, 2.0), *rng.uniform(0.05, 0.3, 3))
    rotation = RotationMatrix(RollPitchYaw(rng.uniform(-np.pi, np.pi, 3)))
    return box.ReExpress(rotation).Shift(rng.uniform(-0.15, 0.15, 3))


def make_general_plant(seed: int = 3) -> MultibodyPlant:
    """Four revolute joints with offset, rotated joint frames and random axes and inertias.

    Also: a base welded to the world, a side body welded to link 1 (a branch of
    welds only), a payload welded to link 2 in a model instance without
    gravity, a massive tip welded to link 3, actuators with reflected rotor
    inertia, joint damping and a tilted gravity vector.
    """
    rng = np.random.default_rng(seed)
    plant = MultibodyPlant(0.0)
    chain = plant.AddModelInstance("chain")
    payload = plant.AddModelInstance("payload")
    base = plant.AddRigidBody("base", chain, _random_inertia(rng))
    plant.AddJoint(
        WeldJoint("base_weld", plant.world_frame(), base.body_frame(), _random_pose(rng))
    )
    parent = base
    links = []
    for i in range(4):
        link = plant.AddRigidBody(f"link{i}", chain, _random_inertia(rng))
        F = plant.AddFrame(FixedOffsetFrame(f"F{i}", parent.body_frame(), _random_pose(rng)))
        M = plant.AddFrame(FixedOffsetFrame(f"M{i}", link.body_frame(), _random_pose(rng)))
        axis = rng.standard_normal(3)
        joint = plant.AddJoint(
            RevoluteJoint(f"j{i}", F, M, axis / np.linalg.norm(axis), damping=0.1 * (i + 1))
        )
        actuator = plant.AddJointActuator(f"a{i}", joint)
        actuator.set_default_rotor_inertia(1e-4 * (i + 1))
        actuator.set_default_gear_ratio(10.0 + i)
        links.append(link)
        parent = link
    side = plant.AddRigidBody("side", chain, _random_inertia(rng))
    plant.AddJoint(
        WeldJoint("side_weld", links[1].body_frame(), side.body_frame(), _random_pose(rng))
    )
    load = plant.AddRigidBody("load", payload, _random_inertia(rng))
    plant.AddJoint(
        WeldJoint("load_weld", links[2].body_frame(), load.body_frame(), _random_pose(rng))
    )
    tip = plant.AddRigidBody("tip", chain, _random_inertia(rng))
    plant.AddJoint(
        WeldJoint("tip_weld", links[3].body_frame(), tip.body_frame(), _random_pose(rng))
    )
    plant.mutable_gravity_field().set_gravity_vector([0.4, -1.1, -9.7])
    plant.mutable_gravity_field().set_enabled(payload, False)
    plant.Finalize()
    return plant


def _plant(name: str):
    """(plant, context, q_low, q_high) of the named test plant."""
    if name == "general":
        plant = make_general_plant()
        n = plant.num_positions()
        return plant, plant.CreateDefaultContext(), np.full(n, -np.pi), np.full(n, np.pi)
    arm, context = make_arm_plant(int(name[-1]))
    plant = arm.plant
    return plant, context, plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()


def _states(rng, low, high, count=STATES):
    n = low.size
    for _ in range(count):
        yield rng.uniform(low, high), rng.normal(0.0, 2.0, n), rng.normal(0.0, 2.0, n)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-300))


def _plant_terms(plant, context, q, v, vdot):
    plant.SetPositions(context, q)
    plant.SetVelocities(context, v)
    inverse = plant.CalcInverseDynamics(context, vdot, MultibodyForces(plant))
    return {
        "inverse_dynamics": inverse,
        "inverse_dynamics_gravity": inverse - plant.CalcGravityGeneralizedForces(context),
        "mass_matrix": plant.CalcMassMatrix(context),
        "bias_term": plant.CalcBiasTerm(context),
        "gravity": -plant.CalcGravityGeneralizedForces(context),
    }


def _ours(dyn: ChainDynamics, q, v, vdot):
    return {
        "inverse_dynamics": dyn.inverse_dynamics(q, v, vdot),
        "inverse_dynamics_gravity": dyn.inverse_dynamics(q, v, vdot, with_gravity=True),
        "mass_matrix": dyn.mass_matrix(q),
        "bias_term": dyn.bias_term(q, v),
        "gravity": dyn.gravity(q),
    }


# ------------------------------------------------------------------- against the plant


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "numpy"])
@pytest.mark.parametrize("name", ["arm5", "arm7", "general"])
def test_matches_the_plant(name, compiled):
    plant, context, low, high = _plant(name)
    dyn = ChainDynamics(plant)
    dyn._compiled = compiled
    assert dyn.n == plant.num_velocities()
    rng = np.random.default_rng(11)
    worst: dict[str, float] = {}
    for q, v, vdot in _states(rng, low, high):
        expected = _plant_terms(plant, context, q, v, vdot)
        got = _ours(dyn, q, v, vdot)
        for key, value in expected.items():
            assert got[key].shape == value.shape
            worst[key] = max(worst.get(key, 0.0), _rel(got[key], value))
    assert max(worst.values()) <= RTOL, worst


def test_general_plant_exercises_every_term():
    """The general plant has the terms the comparison must cover, so that it can fail."""
    plant = make_general_plant()
    dyn = ChainDynamics(plant)
    context = plant.CreateDefaultContext()
    assert dyn.joint_names == ("j0", "j1", "j2", "j3")
    expected_reflected = [1e-4 * (i + 1) * (10.0 + i) ** 2 for i in range(4)]
    np.testing.assert_allclose(dyn.reflected_inertia, expected_reflected, rtol=1e-15)
    np.testing.assert_allclose(dyn.joint_damping, [0.1, 0.2, 0.3, 0.4], rtol=1e-15)
    np.testing.assert_allclose(dyn.gravity_vector, [0.4, -1.1, -9.7])
    mass = dyn.params[:, PARAM_COLUMNS["mass"]].ravel()
    gravity_mass = dyn.params[:, PARAM_COLUMNS["gravity_mass"]].ravel()
    load = plant.GetBodyByName("load").default_mass()
    np.testing.assert_allclose(mass - gravity_mass, [0.0, 0.0, load, 0.0], atol=1e-14)
    # The plant includes the reflected inertia in M and leaves the damping out of the
    # inverse dynamics and the bias term (the module docstring says so).
    M = plant.CalcMassMatrix(context)
    assert np.all(np.diag(M) > dyn.reflected_inertia)
    plant.SetVelocities(context, np.ones(4))
    ours = dyn.bias_term(np.zeros(4), np.ones(4))
    np.testing.assert_allclose(plant.CalcBiasTerm(context), ours, rtol=1e-12, atol=1e-14)
    vdot = np.array([0.5, -1.0, 2.0, 0.3])
    inverse = plant.CalcInverseDynamics(context, vdot, MultibodyForces(plant))
    np.testing.assert_allclose(inverse, M @ vdot + ours, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("n_dof", [5, 7])
def test_lumped_inertias_equal_the_plants_composite_inertias(n_dof):
    arm, context = make_arm_plant(n_dof)
    plant = arm.plant
    dyn = ChainDynamics(plant)
    joint = plant.GetJointByName(dyn.joint_names[-1])
    names = ["forearm_distal", "wrist_link", "hand", "tcp"] if n_dof == 5 else ["hand", "tcp"]
    bodies = [plant.GetBodyByName(name).index() for name in names]
    expected = plant.CalcSpatialInertia(context, joint.frame_on_child(), bodies)
    row = dyn.params[-1]
    assert row[PARAM_COLUMNS["mass"]][0] == pytest.approx(expected.get_mass(), rel=1e-15)
    np.testing.assert_allclose(
        row[PARAM_COLUMNS["first_moment"]], expected.get_mass() * expected.get_com(), atol=1e-15
    )
    np.testing.assert_allclose(
        row[PARAM_COLUMNS["inertia"]].reshape(3, 3),
        expected.CalcRotationalInertia().CopyToFullMatrix3(),
        atol=1e-15,
    )
    if n_dof == 5:  # forearm_distal 0.8 + wrist 0.1 + hand 0.4 kg
        assert row[PARAM_COLUMNS["mass"]][0] == pytest.approx(1.3, rel=1e-15)


def test_the_comparison_detects_an_inertia_left_out():
    """Dropping the hand from the lumped last body of the 5-DoF arm is seen by the check."""
    arm, context = make_arm_plant(5)
    plant = arm.plant
    dyn = ChainDynamics(plant)
    frame = plant.GetJointByName(dyn.joint_names[-1]).frame_on_child()
    hand = plant.CalcSpatialInertia(context, frame, [plant.GetBodyByName("hand").index()])
    params = np.array(dyn.params)
    for key in ("mass", "gravity_mass"):
        params[-1, PARAM_COLUMNS[key]] -= hand.get_mass()
    for key in ("first_moment", "gravity_first_moment"):
        params[-1, PARAM_COLUMNS[key]] -= hand.get_mass() * hand.get_com()
    params[-1, PARAM_COLUMNS["inertia"]] -= hand.CalcRotationalInertia().CopyToFullMatrix3().ravel()
    q = np.deg2rad([30.0, 20.0, 10.0, 60.0, 15.0])
    plant.SetPositions(context, q)
    g = -plant.CalcGravityGeneralizedForces(context)
    M = plant.CalcMassMatrix(context)
    assert _rel(dynamics.gravity_numpy(params, dyn.dof, dyn.gravity_vector, q), g) > 1e-2
    assert _rel(dynamics.mass_matrix_numpy(params, dyn.dof, q), M) > 1e-2
    assert _rel(dyn.gravity(q), g) < RTOL


def test_parameters_come_from_the_given_context():
    arm, context = make_arm_plant(7)
    plant = arm.plant
    plant.GetBodyByName("hand").SetMass(context, 1.5)
    q = np.deg2rad([30.0, 20.0, 10.0, 60.0, 15.0, 10.0, 5.0])
    plant.SetPositions(context, q)
    g = -plant.CalcGravityGeneralizedForces(context)
    assert _rel(ChainDynamics(plant, context).gravity(q), g) < RTOL
    assert _rel(ChainDynamics(plant).gravity(q), g) > 1e-2  # the default hand mass is 0.4 kg


# ------------------------------------------------------------ compiled vs numpy


@pytest.mark.parametrize("name", ["arm5", "arm7", "general"])
def test_compiled_kernels_match_the_numpy_reference(name):
    plant, _, low, high = _plant(name)
    params, dof, gravity = ChainDynamics(plant).packed()
    rng = np.random.default_rng(5)
    worst = 0.0
    for q, v, vdot in _states(rng, low, high):
        pairs = [
            (
                dynamics.inverse_dynamics_kernel(params, dof, gravity, q, v, vdot, flag),
                dynamics.inverse_dynamics_numpy(params, dof, gravity, q, v, vdot, flag),
            )
            for flag in (False, True)
        ]
        pairs += [
            (
                dynamics.mass_matrix_kernel(params, dof, q),
                dynamics.mass_matrix_numpy(params, dof, q),
            ),
            (
                dynamics.bias_term_kernel(params, dof, q, v),
                dynamics.bias_term_numpy(params, dof, q, v),
            ),
            (
                dynamics.gravity_kernel(params, dof, gravity, q),
                dynamics.gravity_numpy(params, dof, gravity, q),
            ),
        ]
        worst = max(worst, *(_rel(a, b) for a, b in pairs))
    assert worst <= 1e-12


def test_kernels_are_callable_from_compiled_code():
    import numba

    kernels = (
        dynamics.inverse_dynamics_kernel,
        dynamics.mass_matrix_kernel,
        dynamics.bias_term_kernel,
        dynamics.gravity_kernel,
    )
    inverse_dynamics, mass_matrix, bias_term, gravity_term = kernels

    @numba.njit
    def residual(params, dof, gravity, q, v, vdot):
        # M vdot + C v + g - ID(q, v, vdot, with gravity), all computed in compiled code
        tau = inverse_dynamics(params, dof, gravity, q, v, vdot, True)
        M = mass_matrix(params, dof, q)
        out = bias_term(params, dof, q, v) + gravity_term(params, dof, gravity, q) - tau
        for i in range(q.shape[0]):
            for j in range(q.shape[0]):
                out[i] += M[i, j] * vdot[j]
        return out

    plant, _, low, high = _plant("arm7")
    dyn = ChainDynamics(plant)
    for q, v, vdot in _states(np.random.default_rng(2), low, high, count=5):
        scale = np.abs(dyn.inverse_dynamics(q, v, vdot, with_gravity=True)).max()
        assert np.abs(residual(*dyn.packed(), q, v, vdot)).max() <= 1e-12 * scale


# ------------------------------------------------------------------ bad plants and inputs


def _urdf_chain(second_joint: str) -> str:
    inertial = (
        '<inertial><mass value="1"/><origin xyz="0.1 0 0"/>'
        '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>'
    )
    return (
        '<robot name="r">'
        f'<link name="a">{inertial}</link><link name="b">{inertial}</link>'
        '<joint name="hinge" type="revolute"><parent link="world"/><child link="a"/>'
        '<axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>'
        f'<joint name="slider" type="{second_joint}"><parent link="a"/><child link="b"/>'
        '<axis xyz="1 0 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>'
        "</robot>"
    )


def _from_urdf(text: str) -> MultibodyPlant:
    plant = MultibodyPlant(0.0)
    Parser(plant).AddModelsFromString(text, "urdf")
    plant.Finalize()
    return plant


def test_prismatic_joint_is_rejected_by_name():
    with pytest.raises(ValueError, match=r"joint 'slider' \(prismatic"):
        ChainDynamics(_from_urdf(_urdf_chain("prismatic")))
    ChainDynamics(_from_urdf(_urdf_chain("revolute")))  # the same chain, all revolute
    ChainDynamics(_from_urdf(_urdf_chain("fixed")))


def test_free_body_is_rejected_by_its_floating_joint():
    plant = MultibodyPlant(0.0)
    plant.AddRigidBody("floater", SpatialInertia.SolidSphereWithMass(1.0, 0.1))
    plant.Finalize()
    with pytest.raises(ValueError, match=r"joint '.*' \(quaternion_floating, 7 positions"):
        ChainDynamics(plant)


def test_prismatic_joint_added_in_code_is_rejected():
    plant = MultibodyPlant(0.0)
    body = plant.AddRigidBody("cart", SpatialInertia.SolidSphereWithMass(1.0, 0.1))
    plant.AddJoint(PrismaticJoint("rail", plant.world_frame(), body.body_frame(), [1, 0, 0]))
    plant.Finalize()
    with pytest.raises(ValueError, match="joint 'rail'"):
        ChainDynamics(plant)


def test_branching_tree_is_rejected():
    plant = MultibodyPlant(0.0)
    inertia = SpatialInertia.SolidSphereWithMass(1.0, 0.1)
    root = plant.AddRigidBody("root", inertia)
    plant.AddJoint(RevoluteJoint("root_joint", plant.world_frame(), root.body_frame(), [0, 0, 1]))
    for side in ("left", "right"):
        body = plant.AddRigidBody(side, inertia)
        plant.AddJoint(
            RevoluteJoint(f"{side}_joint", root.body_frame(), body.body_frame(), [1, 0, 0])
        )
    plant.Finalize()
    with pytest.raises(ValueError, match=r"joint 'right_joint'.*'left_joint'.*'root'.*branches"):
        ChainDynamics(plant)


def test_unfinalized_and_non_float_plants_are_rejected():
    plant = MultibodyPlant(0.0)
    with pytest.raises(ValueError, match="finalized"):
        ChainDynamics(plant)
    arm, _ = make_arm_plant(5)
    with pytest.raises(ValueError, match="float MultibodyPlant"):
        ChainDynamics(arm.plant.ToAutoDiffXd())


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "numpy"])
def test_bad_inputs_name_the_argument(compiled):
    arm, _ = make_arm_plant(5)
    dyn = ChainDynamics(arm.plant)
    dyn._compiled = compiled
    good = np.zeros(5)
    calls = [
        ("q", lambda x: dyn.gravity(x)),
        ("q", lambda x: dyn.mass_matrix(x)),
        ("q", lambda x: dyn.bias_term(x, good)),
        ("v", lambda x: dyn.bias_term(good, x)),
        ("q", lambda x: dyn.inverse_dynamics(x, good, good)),
        ("v", lambda x: dyn.inverse_dynamics(good, x, good)),
        ("vdot", lambda x: dyn.inverse_dynamics(good, good, x)),
    ]
    for name, call in calls:
        with pytest.raises(ValueError, match=rf"^{name} must have shape \(5,\), got \(4,\)"):
            call(np.zeros(4))
        with pytest.raises(ValueError, match=rf"^{name} must have shape"):
            call(np.zeros((5, 1)))
        for bad in (np.nan, np.inf):
            value = good.copy()
            value[2] = bad
            with pytest.raises(ValueError, match=rf"^{name} contains NaN or inf"):
                call(value)
    # Lists are accepted and the parameters are read-only.
    assert dyn.gravity([0.0] * 5).shape == (5,)
    with pytest.raises(ValueError, match="read-only"):
        dyn.params[0, 0] = 1.0
