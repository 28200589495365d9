"""Tests of TcpKinematics: J and its derivatives against closed forms, AutoDiff, bias and FD."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from seds_drake.diagrams.arm import make_arm_plant

from seds_drake.arm import kinematics
from seds_drake.arm.kinematics import TcpKinematics
from seds_drake.kernels import KERNELS

LENGTHS = np.array([0.3, 0.25, 0.1])


def planar_arm_urdf(lengths=LENGTHS, last_joint="revolute") -> str:
    links, joints = [], []
    for i, length in enumerate(lengths):
        links.append(
            f'<link name="l{i}"><inertial><mass value="1"/>'
            f'<origin xyz="{length / 2} 0 0"/>'
            '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        )
        parent = "world" if i == 0 else f"l{i - 1}"
        x = 0.0 if i == 0 else lengths[i - 1]
        kind = last_joint if i == len(lengths) - 1 else "revolute"
        axis = "1 0 0" if kind == "prismatic" else "0 0 1"
        joints.append(
            f'<joint name="j{i}" type="{kind}"><parent link="{parent}"/><child link="l{i}"/>'
            f'<origin xyz="{x} 0 0"/><axis xyz="{axis}"/>'
            '<limit lower="-3" upper="3" effort="10" velocity="10"/></joint>'
        )
    links.append('<link name="tcp"/>')
    joints.append(
        f'<joint name="tcp_weld" type="fixed"><parent link="l{len(lengths) - 1}"/>'
        f'<child link="tcp"/><origin xyz="{lengths[-1]} 0 0"/></joint>'
    )
    return '<robot name="planar">' + "".join(links + joints) + "</robot>"


def make_planar(last_joint="revolute"):
    plant = MultibodyPlant(0.0)
    Parser(plant).AddModelsFromString(planar_arm_urdf(last_joint=last_joint), "urdf")
    plant.Finalize()
    return plant, plant.GetFrameByName("tcp")


def planar_closed_form(q_derivs):
    """[J, J', J'', J'''] (6 x 3) of the planar arm, from the joint angle sums and Faa di Bruno."""
    phi = [np.cumsum(d) for d in q_derivs]  # phi_k and its derivatives, k = 1..3
    s, c = np.sin(phi[0]), np.cos(phi[0])
    p1, p2, p3 = phi[1], phi[2], phi[3]
    sin_d = [s, c * p1, -s * p1**2 + c * p2, -c * p1**3 - 3 * s * p1 * p2 + c * p3]
    cos_d = [c, -s * p1, -c * p1**2 - s * p2, s * p1**3 - 3 * c * p1 * p2 - s * p3]
    out = []
    for k in range(4):
        J = np.zeros((6, 3))
        if k == 0:
            J[2, :] = 1.0
        for i in range(3):
            J[3, i] = -np.sum(LENGTHS[i:] * sin_d[k][i:])
            J[4, i] = np.sum(LENGTHS[i:] * cos_d[k][i:])
        out.append(J)
    return out


def smooth_trajectory(n, rng):
    q0 = rng.uniform(-1, 1, n)
    amp = rng.uniform(0.2, 0.6, n)
    w = rng.uniform(0.5, 2.0, n)
    ph = rng.uniform(0, 2 * np.pi, n)

    def q(t, k=0):
        val = amp * w**k * np.sin(w * t + ph + k * np.pi / 2)
        return q0 + val if k == 0 else val

    return q


@pytest.mark.parametrize("method", ["serial", "autodiff"])
def test_planar_arm_against_closed_form(method):
    plant, frame = make_planar()
    kin = TcpKinematics(plant, frame, method)
    rng = np.random.default_rng(0)
    for _ in range(3):
        derivs = [rng.uniform(-1.5, 1.5, 3) for _ in range(4)]
        expected = planar_closed_form(derivs)
        got = kin.derivatives(*derivs)
        tol = 1e-12 if method == "serial" else 1e-8
        for k in range(4):
            np.testing.assert_allclose(got[k], expected[k], atol=tol, err_msg=f"order {k}")


@pytest.fixture(scope="module", params=[7, 5], ids=["7dof", "5dof"])
def arm(request):
    arm, _ = make_arm_plant(request.param)
    return arm


def test_arm_serial_matches_autodiff_and_bias_acceleration(arm):
    serial = TcpKinematics(arm.plant, arm.tcp_frame, "serial")
    autodiff = TcpKinematics(arm.plant, arm.tcp_frame, "autodiff")
    rng = np.random.default_rng(1)
    n = arm.n_dof
    for _ in range(3):
        q, v, a, j = (rng.uniform(-1.5, 1.5, n) for _ in range(4))
        S, A = serial.derivatives(q, v, a, j), autodiff.derivatives(q, v, a, j)
        # J comes from the compiled chain kinematics, A[0] from Drake: equal to round-off.
        np.testing.assert_allclose(S[0], A[0], rtol=0, atol=1e-15)
        np.testing.assert_allclose(S[1], A[1], atol=1e-13)
        np.testing.assert_allclose(S[2], A[2], atol=1e-8)
        np.testing.assert_allclose(S[3], A[3], atol=1e-7)
        np.testing.assert_allclose(S[1] @ v, serial.bias_acceleration(q, v), atol=1e-13)
        np.testing.assert_allclose(S[0], serial.jacobian(q), rtol=0, atol=1e-15)


def test_compiled_pose_and_jacobian_match_drake(arm):
    """The chain kernel's TCP pose and Jacobian against Drake's CalcPoseInWorld and Jacobian."""
    plant = arm.plant
    kin = TcpKinematics(plant, arm.tcp_frame)
    assert kin.compiled_pose
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(3)
    low, high = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    for _ in range(20):
        q = rng.uniform(low - 0.5, high + 0.5)
        p, quaternion, J = kin.pose_and_jacobian(q)
        plant.SetPositions(context, q)
        X = arm.tcp_frame.CalcPoseInWorld(context)
        np.testing.assert_allclose(p, X.translation(), rtol=0, atol=1e-15)
        expected = X.rotation().ToQuaternion().wxyz()
        expected = expected if expected[0] >= 0 else -expected
        np.testing.assert_allclose(quaternion, expected, rtol=0, atol=1e-15)
        assert quaternion[0] >= 0
        np.testing.assert_allclose(J, kin.jacobian(q), rtol=0, atol=1e-15)


def test_arm_derivatives_against_finite_differences_along_a_trajectory(arm):
    kin = TcpKinematics(arm.plant, arm.tcp_frame)
    q = smooth_trajectory(arm.n_dof, np.random.default_rng(2))

    def derivs(t):
        return kin.derivatives(q(t), q(t, 1), q(t, 2), q(t, 3))

    h = 1e-5
    for t in (0.0, 0.7):
        D = derivs(t)
        for k in range(1, 4):
            fd = (derivs(t + h)[k - 1] - derivs(t - h)[k - 1]) / (2 * h)
            np.testing.assert_allclose(D[k], fd, atol=1e-8, err_msg=f"order {k}")


def test_fewer_orders_and_bad_input():
    plant, frame = make_planar()
    kin = TcpKinematics(plant, frame)
    q = np.array([0.1, 0.2, 0.3])
    assert len(kin.derivatives(q)) == 1
    assert len(kin.derivatives(q, q)) == 2
    with pytest.raises(ValueError, match="method"):
        TcpKinematics(plant, frame, "symbolic")
    with pytest.raises(ValueError, match=r"q must have shape \(3,\)"):
        kin.jacobian(np.zeros(4))
    with pytest.raises(ValueError, match="q_ddot contains NaN"):
        kin.derivatives(q, q, np.array([0, np.nan, 0]))
    with pytest.raises(ValueError, match="at most 3"):
        kin.derivatives(q, q, q, q, q)
    unfinalized = MultibodyPlant(0.0)
    with pytest.raises(ValueError, match="finalized"):
        TcpKinematics(unfinalized, unfinalized.world_frame())


def test_non_revolute_chain_needs_autodiff():
    plant, frame = make_planar(last_joint="prismatic")
    with pytest.raises(ValueError, match="prismatic"):
        TcpKinematics(plant, frame, "serial")
    kin = TcpKinematics(plant, frame, "autodiff")
    q, v = np.array([0.1, 0.2, 0.05]), np.array([0.3, -0.2, 0.1])
    J = kin.derivatives(q, v)
    np.testing.assert_allclose(J[1] @ v, kin.bias_acceleration(q, v), atol=1e-13)


def test_compiled_serial_kernel_matches_numpy_reference(arm):
    kin = TcpKinematics(arm.plant, arm.tcp_frame)
    rng = np.random.default_rng(4)
    n = arm.n_dof
    for K in range(4):
        for _ in range(3):
            q, *rates = rng.uniform(-2.0, 2.0, (4, n))
            fast = kin._serial_compiled(q, np.array(rates[:K]))
            ref = kin._serial_numpy(q, rates[:K])
            assert fast.shape == (K + 1, 6, n) and len(ref) == K + 1
            for k in range(K + 1):
                np.testing.assert_allclose(fast[k], ref[k], rtol=0, atol=1e-12, err_msg=f"{K} {k}")
    # The public API goes through the compiled path and still returns a list.
    got = kin.derivatives(q, *rates)
    assert isinstance(got, list) and len(got) == 4


def test_uncompiled_kernel_source_matches_numpy_reference():
    # The loops the compiler sees, run as plain Python: the fallback-free check of the source.
    plant, frame = make_planar()
    kin = TcpKinematics(plant, frame)
    derivs = [np.array([0.3, -0.7, 1.1]), np.array([0.5, 0.2, -0.4]), np.ones(3), -np.ones(3)]
    J0 = kin.jacobian(derivs[0])
    got = KERNELS["kinematics.serial_derivatives"].python(
        J0, kin._chain_array, np.array(derivs[1:]), 3, kinematics._BINOM
    )
    for k, expected in enumerate(planar_closed_form(derivs)):
        np.testing.assert_allclose(got[k], expected, atol=1e-12)
    np.testing.assert_allclose(got, np.array(kin._serial_numpy(derivs[0], derivs[1:])), atol=1e-12)


def test_positions_are_written_only_when_they_change():
    plant, frame = make_planar()
    kin = TcpKinematics(plant, frame)
    q1, q2 = np.array([0.1, 0.2, 0.3]), np.array([0.1, 0.2, 0.4])
    J1 = kin.jacobian(q1)
    J2 = kin.jacobian(q2)
    np.testing.assert_array_equal(kin.jacobian(q1), J1)  # a change back is seen
    np.testing.assert_array_equal(kin.jacobian(q2.copy()), J2)
    assert not np.array_equal(J1, J2)
