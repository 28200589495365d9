"""Joint springs and motor friction against closed forms and finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from seds_drake.arm.springs import (
    JointSprings,
    LinearSpring,
    MotorFriction,
    ProgressiveSpring,
    default_joint_springs,
)

PHI = np.linspace(-0.3, 0.3, 13)[:, None] * np.ones((1, 3))


@pytest.fixture(params=["linear", "progressive", "mixed"])
def springs(request):
    if request.param == "linear":
        return LinearSpring([200.0, 300.0, 40.0])
    if request.param == "progressive":
        return ProgressiveSpring([200.0, 300.0, 40.0], [8.0, 5.0, 2.0])
    return JointSprings([200.0, 300.0, 40.0], [8.0, 0.0, 2.0])


def test_kappa_and_slope_are_derivatives(springs):
    h = 1e-6
    kappa_fd = (springs.torque(PHI + h) - springs.torque(PHI - h)) / (2 * h)
    np.testing.assert_allclose(springs.stiffness_at(PHI), kappa_fd, rtol=1e-7)
    slope_fd = (springs.stiffness_at(PHI + h) - springs.stiffness_at(PHI - h)) / (2 * h)
    np.testing.assert_allclose(springs.stiffness_slope(PHI), slope_fd, rtol=1e-6, atol=1e-5)
    energy_fd = (springs.energy(PHI + h) - springs.energy(PHI - h)) / (2 * h)
    np.testing.assert_allclose(springs.torque(PHI), energy_fd, rtol=1e-6, atol=1e-6)


def test_inverse_round_trip(springs):
    tau = springs.torque(PHI)
    np.testing.assert_allclose(springs.deflection(tau), PHI, atol=1e-14)


def test_closed_forms():
    linear = LinearSpring(250.0, n=2)
    np.testing.assert_allclose(linear.torque(np.array([0.1, -0.2])), [25.0, -50.0])
    np.testing.assert_allclose(linear.stiffness_slope(np.array([0.1, -0.2])), [0.0, 0.0])
    prog = ProgressiveSpring(200.0, 8.0, n=1)
    # docs/design/esp.md: k0 = 200, a = 8 gives ~200 -> ~800 Nm/rad over +-0.25 rad
    # (k0 cosh 2 = 752).
    np.testing.assert_allclose(prog.stiffness_at(np.array([0.25])), [200 * np.cosh(2.0)])
    np.testing.assert_allclose(prog.torque(np.array([0.1])), [25.0 * np.sinh(0.8)])
    # Small progression tends to the linear spring.
    weak = ProgressiveSpring(200.0, 1e-6, n=1)
    np.testing.assert_allclose(weak.torque(np.array([0.2])), [40.0], rtol=1e-9)
    np.testing.assert_allclose(weak.energy(np.array([0.2])), [4.0], rtol=1e-9)


def test_defaults_and_subset():
    springs = default_joint_springs(7)
    assert springs.n == 7
    assert default_joint_springs(5).n == 5
    np.testing.assert_array_equal(springs.subset(5).stiffness, default_joint_springs(5).stiffness)
    assert np.all(default_joint_springs(7, linear=True).progression == 0.0)


@pytest.mark.parametrize(
    "make",
    [
        lambda: LinearSpring([200.0, 0.0]),
        lambda: LinearSpring([200.0, -1.0]),
        lambda: ProgressiveSpring([200.0], [0.0]),
        lambda: JointSprings([200.0, 100.0], [-1.0, 0.0]),
        lambda: JointSprings([np.nan]),
        lambda: JointSprings([200.0, 100.0], [1.0, 1.0, 1.0]),
    ],
)
def test_bad_parameters(make):
    with pytest.raises(ValueError):
        make()


def test_wrong_shape_deflection():
    with pytest.raises(ValueError, match="shape"):
        LinearSpring([1.0, 2.0]).torque(np.zeros(3))


def test_motor_friction():
    friction = MotorFriction([0.2, 0.0], [0.5, 0.1], smoothing=0.01)
    w = np.array([1.0, -2.0])
    np.testing.assert_allclose(
        friction.torque(w), [0.2 + 0.5 * np.tanh(100.0), -0.1 * np.tanh(200.0)]
    )
    with pytest.raises(ValueError):
        MotorFriction([-0.1])
    with pytest.raises(ValueError):
        MotorFriction([0.1], smoothing=0.0)
