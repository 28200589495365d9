"""The one validation module: each rule accepts what it should and names what it rejects."""

from __future__ import annotations

import numpy as np
import pytest

from seds_drake import validation as V


def test_as_array_shape_finite_and_real():
    assert V.as_array([[1, 2, 3]], "x", (None, 3)).dtype == float
    with pytest.raises(ValueError, match=r"x must have shape \(n, 3\), got \(1, 2\)"):
        V.as_array([[1, 2]], "x", (None, 3))
    with pytest.raises(ValueError, match="x contains 1 NaN"):
        V.as_array([1.0, np.nan], "x", (2,))
    with pytest.raises(ValueError, match="x must be real"):
        V.as_array([1 + 2j], "x")
    with pytest.raises(ValueError, match="must hold numbers"):
        V.as_array(["a"], "x")
    assert np.isnan(V.as_array([np.nan], "x", finite=False)[0])


def test_as_samples_and_vector():
    assert V.as_samples(np.zeros((4, 2)), "x", 2).shape == (4, 2)
    with pytest.raises(ValueError, match="2-D"):
        V.as_samples(np.zeros(3), "x")
    with pytest.raises(ValueError, match="3 columns"):
        V.as_samples(np.zeros((2, 2)), "x", 3)
    with pytest.raises(ValueError, match="at least 5 samples"):
        V.as_samples(np.zeros((2, 2)), "x", min_samples=5)
    with pytest.raises(ValueError, match=r"q must have shape \(5,\)"):
        V.as_vector(np.zeros(4), 5, "q")


def test_per_joint_numbers_and_ints():
    np.testing.assert_array_equal(V.as_per_joint(2.0, 3, "B", positive=True), [2.0, 2.0, 2.0])
    with pytest.raises(ValueError, match="B must be > 0"):
        V.as_per_joint([1.0, 0.0, 1.0], 3, "B", positive=True)
    with pytest.raises(ValueError, match="D must be >= 0"):
        V.as_per_joint(-1.0, 3, "D", nonnegative=True)
    assert V.as_number(np.float64(2.5), "a", minimum=0.0) == 2.5
    with pytest.raises(ValueError, match="finite"):
        V.as_number(float("inf"), "a")
    assert V.as_number(float("inf"), "a", allow_inf=True) == float("inf")
    with pytest.raises(ValueError, match="a must be > 0"):
        V.as_positive(0.0, "a")
    with pytest.raises(ValueError, match="real number"):
        V.as_number(True, "a")
    assert V.as_int(np.int64(3), "k", minimum=1) == 3
    with pytest.raises(ValueError, match="integer"):
        V.as_int(2.0, "k")
    with pytest.raises(ValueError, match="k must be >= 1"):
        V.as_int(0, "k", minimum=1)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), "x", None, True])
def test_scale_must_be_finite_and_positive(bad):
    with pytest.raises(ValueError, match="scale must be a finite number > 0"):
        V.as_scale(bad)


def test_unit_quaternions():
    q = V.as_unit_quaternions([1.0, 0, 0, 1e-9], "q")
    assert abs(np.linalg.norm(q) - 1.0) < 1e-15
    with pytest.raises(ValueError, match="unit quaternions"):
        V.as_unit_quaternions([1.0, 0.1, 0, 0], "q")
    with pytest.raises(ValueError, match="zero quaternions"):
        V.as_unit_quaternions(np.zeros((2, 4)), "q")
    with pytest.raises(ValueError, match=r"shape \(4,\) or \(n, 4\)"):
        V.as_unit_quaternions([1.0, 0, 0], "q")


def test_require_stable_model_names_the_failure():
    class Unstable:
        def require_stable(self):
            raise ValueError("A_1 + A_1^T has eigenvalue 0.3 >= 0")

    with pytest.raises(ValueError, match="model is not usable: A_1"):
        V.require_stable_model(Unstable())
    with pytest.raises(ValueError, match="fitted SEDS or QuatDS"):
        V.require_stable_model(object())
    with pytest.raises(ValueError, match="x must be one of"):
        V.as_choice("c", ("a", "b"), "x")
