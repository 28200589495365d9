"""The one validation module: each rule accepts what it should and names what it rejects."""

from __future__ import annotations

import numpy as np
import pytest

from seds_drake.core import validation as V


def test_as_array_shape_finite_and_real():
    assert V.as_array([[1, 2, 3]], "x", (None, 3)).dtype == float
    with pytest.raises(ValueError, match=r"x must have shape \(n, 3\), got \(1, 2\)"):
        V.as_array([[1, 2]], "x", (None, 3))
    with pytest.raises(ValueError, match=r"x contains NaN or infinite values \(1 of 2\)"):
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
    np.testing.assert_array_equal(V.as_per_joint([2.0], 3, "B"), [2.0, 2.0, 2.0])
    with pytest.raises(ValueError, match=r"B must be a scalar or have shape \(3,\), got \(2,\)"):
        V.as_per_joint([1.0, 2.0], 3, "B")
    limits = V.as_per_joint([np.inf, -1.0], 2, "upper", allow_inf=True)
    assert limits[0] == np.inf
    with pytest.raises(ValueError, match=r"upper contains NaN \(1 of 2\)"):
        V.as_per_joint([np.nan, 1.0], 2, "upper", allow_inf=True)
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


def test_leading_axes_and_hot_path_checks():
    assert V.as_array(np.zeros((2, 5, 4)), "q", (..., 4)).shape == (2, 5, 4)
    assert V.as_array(np.zeros(4), "q", (..., 4)).shape == (4,)
    with pytest.raises(ValueError, match=r"q must have shape \(\.\.\., 4\), got \(\)"):
        V.as_array(1.0, "q", (..., 4))
    with pytest.raises(ValueError, match=r"q must have shape \(\.\.\., 4\), got \(2, 3\)"):
        V.as_array(np.zeros((2, 3)), "q", (..., 4))
    # a float64 array comes back as itself (no copy); other input is converted
    x = np.zeros(3)
    assert V.as_vector(x, 3, "x") is x
    assert V.as_vector([1, 2, 3], 3, "x").dtype == float
    for size in (3, 100):  # the small-array and the ufunc path give one message
        bad = np.zeros(size)
        bad[1] = np.inf
        message = rf"^v contains NaN or infinite values \(1 of {size}\)"
        with pytest.raises(ValueError, match=message):
            V.require_finite(bad, "v")
    assert V.require_finite(x, "x") is x
    with pytest.raises(ValueError, match=r"B contains NaN or infinite values"):
        V.as_per_joint([1.0, np.nan], 2, "B")
    with pytest.raises(ValueError, match="real number"):
        V.as_number(np.array(1 + 1j), "a")


def test_points_one_or_many():
    x, single = V.as_points(np.zeros(3), "x", 3)
    assert single and x.shape == (3,)
    x, single = V.as_points([[0.0, 1.0, 2.0]] * 4, "x", 3)
    assert not single and x.shape == (4, 3)
    for bad in (np.zeros(2), np.zeros((4, 2)), np.zeros((1, 1, 3))):
        with pytest.raises(ValueError, match=r"x must have shape \(3,\) or \(n, 3\)"):
            V.as_points(bad, "x", 3)
    with pytest.raises(ValueError, match="x contains NaN"):
        V.as_points([0.0, np.nan, 0.0], "x", 3)
    with pytest.raises(ValueError, match="x must be real"):
        V.as_points(np.array([1j, 0, 0]), "x", 3)


def test_time_stamps():
    np.testing.assert_array_equal(V.as_times([0, 1, 3]), [0.0, 1.0, 3.0])
    message = r"t must be strictly increasing \(t\[1\]=1\.0, t\[2\]=1\.0\)"
    with pytest.raises(ValueError, match=message):
        V.as_times([0.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="t has 2 samples; at least 5 are needed"):
        V.as_times([0.0, 1.0], min_samples=5)
    with pytest.raises(ValueError, match="t contains NaN"):
        V.as_times([0.0, np.nan, 2.0])
    with pytest.raises(ValueError, match="t must be 1-D"):
        V.as_times(np.zeros((3, 1)))


def test_priors_and_covariances():
    np.testing.assert_array_equal(V.as_priors([0.25, 0.75], n=2), [0.25, 0.75])
    with pytest.raises(ValueError, match="sum to 1"):
        V.as_priors([0.5, 0.6])
    with pytest.raises(ValueError, match="priors must be positive"):
        V.as_priors([1.5, -0.5])
    with pytest.raises(ValueError, match="at least one entry"):
        V.as_priors([])
    with pytest.raises(ValueError, match=r"priors must have shape \(3,\)"):
        V.as_priors([0.5, 0.5], n=3)
    spd = np.array([np.eye(2), [[2.0, 0.5], [0.5, 1.0]]])
    out = V.as_covariances(spd + [[0.0, 1e-12], [0.0, 0.0]], "cov", (2, 2, 2))
    np.testing.assert_array_equal(out, out.transpose(0, 2, 1))
    asym = spd.copy()
    asym[1, 0, 1] += 1e-3
    with pytest.raises(ValueError, match=r"cov of components \[1\] are not symmetric"):
        V.as_covariances(asym, "cov", (None, 2, 2))
    indefinite = spd.copy()
    indefinite[0] = [[1.0, 2.0], [2.0, 1.0]]
    with pytest.raises(ValueError, match=r"cov of components \[0\] are not positive definite"):
        V.as_covariances(indefinite, "cov", (None, 2, 2))


def test_quaternion_tolerance_and_one_point_path():
    assert V.UNIT_QUATERNION_TOLERANCE == 1e-3
    q = np.array([1.0, 0.0, 0.0, 5e-4])  # norm off by 1.25e-7: accepted, normalised
    assert abs(np.linalg.norm(V.as_unit_quaternions(q, "q")) - 1.0) < 1e-15
    assert V.as_unit_quaternions(q, "q", normalize=False) is q
    np.testing.assert_allclose(V.as_unit_quaternions([2.0, 0, 0, 0], "q", tol=np.inf), [1, 0, 0, 0])
    # the one-quaternion path and the general path reject alike
    for bad, match in (
        ([0.0, 0.0, 0.0, 0.0], "zero quaternions"),
        ([np.nan, 0.0, 0.0, 1.0], "q contains NaN"),
        ([1.1, 0.0, 0.0, 0.0], "unit quaternions"),
    ):
        for value in (np.array(bad), [bad]):
            with pytest.raises(ValueError, match=match):
                V.as_unit_quaternions(value, "q")


def test_require_fitted():
    class Model:
        pass

    message = r"this Model model has no parameters \(not fitted yet\); call fit first"
    with pytest.raises(ValueError, match=message):
        V.require_fitted(Model(), "A_", "fit")
    model = Model()
    model.A_ = 1
    assert V.require_fitted(model, "A_", "fit") is model
    assert V.as_int(np.int32(4), "k", maximum=4) == 4
