"""Input validation at the public boundary: one rule per concept, one message style.

Every public function, class constructor, system and command checks what it
is given with these functions; inside, the code trusts its own invariants.
Each check raises ``ValueError`` naming the argument and what is wrong with
it (``"scale must be a finite number > 0, got -1.0"``), and returns the value
converted to the form the caller works with (float arrays, Python floats and
ints), so a call reads ``x = as_samples(x, "x")``.

The rules:

- arrays are real: complex input is an error, not silently cast;
- numbers and arrays are finite unless a rule says otherwise;
- time stamps are finite and strictly increasing;
- a motion-generator scale is finite and > 0 (0 stops the flow, a negative
  scale reverses it and diverges from the attractor);
- mixture priors are > 0 and sum to 1 (to :data:`PRIOR_SUM_TOLERANCE`);
  covariance matrices are symmetric (to :data:`SYMMETRY_RTOL` of their
  largest entry) and positive definite;
- quaternions are scalar first ``(w, x, y, z)`` with norm 1 to
  :data:`UNIT_QUATERNION_TOLERANCE`;
- a learned model is usable only once it has parameters
  (:func:`require_fitted`) and with its stability certificate; the model
  classes provide ``require_stable`` (the checks differ per model) and
  :func:`require_stable_model` calls it.

Hot paths (a system's Calc, one-point evaluation) call the same rules: a
float64 array skips the conversion, small arrays are checked for finiteness
without a ufunc call, and :func:`require_finite` checks an array that is
already float without converting it.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from seds_drake.core.constants import ORDER_NAMES

#: Largest accepted deviation of a quaternion's norm from 1 (quaternions are renormalised).
UNIT_QUATERNION_TOLERANCE = 1e-3

#: Largest accepted ``|sum(priors) - 1|`` of a mixture.
PRIOR_SUM_TOLERANCE = 1e-6

#: Largest accepted asymmetry of a covariance matrix, relative to its largest entry.
SYMMETRY_RTOL = 1e-8

_F64 = np.dtype(np.float64)
# Up to this many entries, finiteness is checked in Python, without a ufunc call.
_SMALL_ARRAY = 16


def _real(value: Any, name: str) -> np.ndarray:
    if type(value) is np.ndarray and value.dtype is _F64:
        return value
    try:
        array = np.asarray(value)
    except Exception as err:  # noqa: BLE001 - any conversion failure is a bad input
        raise ValueError(f"{name} must be an array of numbers, got {type(value).__name__}") from err
    if np.iscomplexobj(array):
        raise ValueError(f"{name} must be real, got complex values")
    if array.dtype == object or array.dtype.kind in "USV":
        raise ValueError(f"{name} must hold numbers, got {array.dtype} entries")
    try:
        return array.astype(float, copy=False)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must hold numbers ({err})") from err


def require_finite(array: np.ndarray, name: str) -> np.ndarray:
    """``array`` (already a float array) if every entry is finite; for hot paths.

    Raises ``ValueError("<name> contains NaN or infinite values (k of n)")``
    otherwise, the message of every finiteness rule here.
    """
    if array.size <= _SMALL_ARRAY:
        # A NaN or inf entry makes the sum non-finite; a non-finite sum of finite
        # entries (overflow) is told apart by the exact test.
        if math.isfinite(sum(array.ravel().tolist())):
            return array
        ok = all(map(math.isfinite, array.ravel().tolist()))
    else:
        ok = bool(np.isfinite(array).all())
    if not ok:
        bad = int(np.count_nonzero(~np.isfinite(array)))
        raise ValueError(f"{name} contains NaN or infinite values ({bad} of {array.size})")
    return array


def _shape_text(shape: Sequence[Any]) -> str:
    parts = ["..." if s is Ellipsis else "n" if s is None else str(s) for s in shape]
    return "(" + ", ".join(parts) + ("," if len(parts) == 1 else "") + ")"


def _shape_matches(actual: tuple[int, ...], shape: tuple[Any, ...]) -> bool:
    if actual == shape:
        return True
    if shape and shape[0] is Ellipsis:
        shape = shape[1:]
        if len(actual) < len(shape):
            return False
        actual = actual[len(actual) - len(shape) :] if shape else ()
        if actual == shape:
            return True
    if len(actual) != len(shape):
        return False
    for s, a in zip(shape, actual, strict=True):
        if s is not None and s != a:
            return False
    return True


def as_array(
    value: Any,
    name: str,
    shape: Sequence[Any] | None = None,
    *,
    ndim: int | None = None,
    finite: bool = True,
) -> np.ndarray:
    """``value`` as a real float array, checked.

    Parameters
    ----------
    value : array-like
    name : str
        The argument's name, for the message.
    shape : sequence of int or None, optionally led by ``...``
        Required shape; None entries match any size, a leading ``...`` any
        number of leading axes (``(..., 4)``: quaternions batched any way).
    ndim : int, optional
        Required number of dimensions (when ``shape`` is not given).
    finite : bool
        Reject NaN and infinite entries.
    """
    array = value if type(value) is np.ndarray and value.dtype is _F64 else _real(value, name)
    if shape is not None:
        if type(shape) is not tuple:
            shape = tuple(shape)
        if not _shape_matches(array.shape, shape):
            raise ValueError(f"{name} must have shape {_shape_text(shape)}, got {array.shape}")
    elif ndim is not None and array.ndim != ndim:
        raise ValueError(f"{name} must be {ndim}-D, got shape {array.shape}")
    if finite:
        require_finite(array, name)
    return array


def as_vector(value: Any, n: int | None, name: str, *, finite: bool = True) -> np.ndarray:
    """A real vector of shape (n,) (any length when ``n`` is None)."""
    return as_array(value, name, (n,), finite=finite)


def as_samples(
    value: Any, name: str, dim: int | None = None, *, min_samples: int = 1
) -> np.ndarray:
    """Samples as rows: a finite real array of shape (n_samples, dim), scikit-learn style."""
    array = _real(value, name)
    if array.ndim != 2:
        raise ValueError(f"{name} must be 2-D (n_samples, n_features), got shape {array.shape}")
    if dim is not None and array.shape[1] != dim:
        raise ValueError(f"{name} must have {dim} columns, got {array.shape[1]}")
    if len(array) < min_samples:
        plural = "" if min_samples == 1 else "s"
        raise ValueError(
            f"{name} needs at least {min_samples} sample{plural}, got {len(array)}"
        )
    return require_finite(array, name)


def as_points(value: Any, name: str, dim: int) -> tuple[np.ndarray, bool]:
    """One point of shape (dim,) or points as rows (n, dim), real and finite.

    Returns
    -------
    (array, single)
        The float array and whether it was one point.
    """
    array = value if type(value) is np.ndarray and value.dtype is _F64 else _real(value, name)
    shape = array.shape
    if len(shape) == 1 and shape[0] == dim:
        if math.isfinite(sum(array.tolist())):  # one point: the common, hot case
            return array, True
        single = True
    elif len(shape) == 2 and shape[1] == dim:
        single = False
    else:
        raise ValueError(f"{name} must have shape ({dim},) or (n, {dim}), got {shape}")
    require_finite(array, name)
    return array, single


def as_times(value: Any, name: str = "t", *, min_samples: int = 2) -> np.ndarray:
    """Time stamps: a finite real vector, strictly increasing, of at least ``min_samples``."""
    array = as_array(value, name, ndim=1)
    if len(array) < min_samples:
        raise ValueError(
            f"{name} has {len(array)} samples; at least {min_samples} are needed"
        )
    steps = np.diff(array)
    if not np.all(steps > 0.0):
        i = int(np.argmax(~(steps > 0.0)))
        raise ValueError(
            f"{name} must be strictly increasing "
            f"({name}[{i}]={float(array[i])!r}, {name}[{i + 1}]={float(array[i + 1])!r})"
        )
    return array


def as_per_joint(
    value: Any,
    n: int,
    name: str,
    *,
    positive: bool = False,
    nonnegative: bool = False,
    allow_inf: bool = False,
) -> np.ndarray:
    """A per-joint parameter: a scalar or shape (1,) (broadcast) or shape (n,); a new array.

    Finite (``allow_inf``: +-inf allowed, e.g. a joint limit that does not
    exist; NaN never), optionally > 0 (``positive``) or >= 0 (``nonnegative``).
    """
    array = _real(value, name)
    if array.ndim == 0 or array.shape == (1,):
        array = np.full(n, float(array.ravel()[0]))
    if array.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have shape ({n},), got {array.shape}")
    if not allow_inf:
        require_finite(array, name)
    elif np.any(np.isnan(array)):
        raise ValueError(f"{name} contains NaN ({int(np.count_nonzero(np.isnan(array)))} of {n})")
    if positive and np.any(array <= 0.0):
        raise ValueError(f"{name} must be > 0, got {array}")
    if nonnegative and np.any(array < 0.0):
        raise ValueError(f"{name} must be >= 0, got {array}")
    return array.copy()


def as_number(
    value: Any,
    name: str,
    *,
    minimum: float | None = None,
    maximum: float | None = None,
    strict_minimum: bool = False,
    allow_inf: bool = False,
) -> float:
    """A real number as float, optionally bounded (``strict_minimum``: > minimum)."""
    if type(value) is not float:
        if isinstance(value, bool) or not isinstance(value, (numbers.Real, np.ndarray)):
            if not (isinstance(value, np.generic) and np.isrealobj(value)):
                raise ValueError(f"{name} must be a real number, got {value!r}")
        if isinstance(value, np.ndarray) and value.shape != ():
            raise ValueError(f"{name} must be a number, got an array of shape {value.shape}")
        if isinstance(value, np.ndarray) and not np.isrealobj(value):
            raise ValueError(f"{name} must be a real number, got {value!r}")
    number = float(value)
    if math.isnan(number) or (math.isinf(number) and not allow_inf):
        raise ValueError(f"{name} must be a finite number, got {number}")
    if minimum is not None:
        if strict_minimum and not number > minimum:
            raise ValueError(f"{name} must be > {minimum:g}, got {number:g}")
        if not strict_minimum and not number >= minimum:
            raise ValueError(f"{name} must be >= {minimum:g}, got {number:g}")
    if maximum is not None and not number <= maximum:
        raise ValueError(f"{name} must be <= {maximum:g}, got {number:g}")
    return number


def as_positive(value: Any, name: str, *, allow_inf: bool = False) -> float:
    """A number > 0."""
    return as_number(value, name, minimum=0.0, strict_minimum=True, allow_inf=allow_inf)


def as_int(value: Any, name: str, *, minimum: int | None = None, maximum: int | None = None) -> int:
    """An integer (bool is not one), optionally bounded."""
    if type(value) is not int and (
        isinstance(value, bool) or not isinstance(value, (numbers.Integral, np.integer))
    ):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    number = int(value)
    if minimum is not None and number < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {number}")
    if maximum is not None and number > maximum:
        raise ValueError(f"{name} must be <= {maximum}, got {number}")
    return number


def as_scale(value: Any, name: str = "scale") -> float:
    """A motion-generator scale: finite and > 0.

    The scaled flow s f(xi) has the same attractor and Lyapunov function for
    every s > 0; s = 0 stops it and s < 0 reverses it, away from the attractor.
    """
    try:
        number = float(value)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}") from err
    if isinstance(value, bool) or not (math.isfinite(number) and number > 0.0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return number


def as_choice(value: Any, choices: Iterable[Any], name: str) -> Any:
    """``value`` if it is one of ``choices``."""
    options = tuple(choices)
    if value not in options:
        raise ValueError(f"{name} must be one of {options}, got {value!r}")
    return value


def as_priors(value: Any, name: str = "priors", n: int | None = None) -> np.ndarray:
    """Mixture priors: a finite vector of ``n`` (any number >= 1) entries > 0 summing to 1."""
    array = as_array(value, name, (n,))
    if len(array) == 0:
        raise ValueError(f"{name} must have at least one entry")
    if np.any(array <= 0.0):
        raise ValueError(f"{name} must be positive (> 0), got min {array.min():g}")
    total = float(array.sum())
    if abs(total - 1.0) > PRIOR_SUM_TOLERANCE:
        raise ValueError(f"{name} must sum to 1, got {total:.12g}")
    return array


def as_covariances(value: Any, name: str, shape: Sequence[Any]) -> np.ndarray:
    """Covariance matrices of shape (K, D, D): finite, symmetric, positive definite.

    Returns them symmetrised exactly (``(S + S^T) / 2``).
    """
    array = as_array(value, name, shape)
    if array.ndim != 3 or array.shape[1] != array.shape[2]:
        raise ValueError(f"{name} must have shape (K, D, D), got {array.shape}")
    asym = np.abs(array - array.transpose(0, 2, 1)).max(axis=(1, 2), initial=0.0)
    size = np.abs(array).max(axis=(1, 2), initial=0.0)
    bad = np.flatnonzero(asym > SYMMETRY_RTOL * size)
    if bad.size:
        raise ValueError(f"{name} of components {bad.tolist()} are not symmetric")
    array = 0.5 * (array + array.transpose(0, 2, 1))
    try:
        np.linalg.cholesky(array)
    except np.linalg.LinAlgError:
        eig_min = np.linalg.eigvalsh(array).min(axis=1)
        bad = np.flatnonzero(eig_min <= 0).tolist() or [int(np.argmin(eig_min))]
        raise ValueError(
            f"{name} of components {bad} are not positive definite "
            f"(smallest eigenvalue {eig_min.min():.3g})"
        ) from None
    return array


def as_unit_quaternions(
    value: Any, name: str, *, normalize: bool = True, tol: float = UNIT_QUATERNION_TOLERANCE
) -> np.ndarray:
    """Quaternions (w, x, y, z) of shape (4,) or (n, 4) with norm 1 within ``tol``.

    Parameters
    ----------
    value : array-like of shape (4,) or (n, 4)
    name : str
    normalize : bool
        Return them divided by their norms (unit to round-off).
    tol : float
        Largest accepted ``| |q| - 1 |``; ``inf`` accepts any non-zero norm.
    """
    if type(value) is np.ndarray and value.dtype is _F64 and value.shape == (4,):
        # One quaternion per Calc of a system: four multiplies instead of ufunc calls.
        w, x, y, z = value.tolist()
        norm2 = w * w + x * x + y * y + z * z
        if math.isfinite(norm2) and norm2 >= 1e-18:
            norm = math.sqrt(norm2)
            if abs(norm - 1.0) <= tol:
                return value / norm if normalize else value
    array = _real(value, name)
    if array.shape[-1:] != (4,) or array.ndim not in (1, 2):
        raise ValueError(f"{name} must have shape (4,) or (n, 4), got {array.shape}")
    require_finite(array, name)
    norm = np.linalg.norm(array, axis=-1, keepdims=True)
    if np.any(norm < 1e-9):
        raise ValueError(f"{name} contains {int(np.sum(norm < 1e-9))} zero quaternions")
    worst = float(np.max(np.abs(norm - 1.0)))
    if worst > tol:
        raise ValueError(
            f"{name} must hold unit quaternions: a norm is off by {worst:.3g} (> {tol:g})"
        )
    return array / norm if normalize else array


def require_fitted(model: Any, attribute: str, how: str) -> Any:
    """``model`` if it has ``attribute`` (its parameters); ``how`` says how to get them."""
    if not hasattr(model, attribute):
        raise ValueError(
            f"this {type(model).__name__} model has no parameters (not fitted yet); "
            f"call {how} first"
        )
    return model


def require_stable_model(model: Any, name: str = "model") -> Any:
    """``model`` if its stability certificate holds; ValueError saying what failed otherwise.

    The model provides ``require_stable()`` (SEDS and QuatDS do), which raises
    ``ValueError`` with the failed condition.
    """
    check = getattr(model, "require_stable", None)
    if check is None:
        raise ValueError(f"{name} must be a fitted SEDS or QuatDS, got {type(model).__name__}")
    try:
        check()
    except ValueError as err:
        raise ValueError(f"{name} is not usable: {err}") from None
    return model


#: Largest magnitude accepted in a learned model's parameters (means, covariances' square
#: roots, A_k, b_k) and in its velocities over its data region, in data units and seconds.
#: 1e12 m is 7000 times the Earth-Sun distance; a model beyond it is corrupted or in other
#: units, and its flow overflows the controller (a torque that is not finite).
MAX_MODEL_MAGNITUDE = 1e12

#: How far from each Gaussian's mean, in standard deviations, the flow is checked.
_REGION_SIGMAS = 2.0


def _largest(value: np.ndarray) -> float:
    return float(np.max(np.abs(value))) if value.size else 0.0


def require_bounded_flow(model: Any, max_order: int = 4) -> Any:
    """``model`` if its parameters and its flow over its data region are finite and bounded.

    A model can pass every structural check (shapes, SPD covariances,
    stability) and still be unusable: ``means * 1e200`` is stable, yet its
    velocities overflow the controller.  This checks, against
    :data:`MAX_MODEL_MAGNITUDE`, the entries of the means, the square roots
    of the covariances' entries and the derived ``A_k`` and ``b_k``; then it
    evaluates the flow and its time derivatives up to ``max_order`` at each
    Gaussian's mean and at 2 standard deviations along each of its principal
    axes (the data region) and requires them finite and the velocities bounded.

    Parameters
    ----------
    model : SEDS-like
        Has ``means_`` (K, 2d), ``covariances_`` (K, 2d, 2d), ``A_``,
        ``b_``, ``attractor_`` and ``derivatives(x, order)``.
    max_order : int
        Highest derivative checked (4: snap, the highest a controller uses).

    Raises
    ------
    ValueError
        Naming the parameter or the derivative and its magnitude.
    """
    limit = MAX_MODEL_MAGNITUDE
    means = np.asarray(model.means_, dtype=float)
    covariances = np.asarray(model.covariances_, dtype=float)
    d = means.shape[1] // 2
    checked = (
        ("means", _largest(means)),
        ("covariances (square root)", math.sqrt(_largest(covariances))),
        ("A_k", _largest(np.asarray(model.A_, dtype=float))),
        ("b_k", _largest(np.asarray(model.b_, dtype=float))),
    )
    for name, size in checked:
        if not size <= limit:
            raise ValueError(
                f"the model's {name} have an entry of magnitude {size:.3g}, beyond {limit:g} (data "
                "units and seconds): the model is corrupted or not in the arm's units, and its "
                "flow would overflow"
            )
    mu = means[:, :d]
    values, vectors = np.linalg.eigh(covariances[:, :d, :d])
    steps = _REGION_SIGMAS * vectors * np.sqrt(np.maximum(values, 0.0))[:, None, :]  # columns
    points = np.concatenate([
        mu, np.asarray(model.attractor_, dtype=float)[None, :],
        (mu[:, None, :] + steps.transpose(0, 2, 1)).reshape(-1, d),
        (mu[:, None, :] - steps.transpose(0, 2, 1)).reshape(-1, d),
    ])
    try:
        flow = np.asarray(model.derivatives(points, order=max_order), dtype=float)
    except ValueError:
        flow = np.full((max_order, 1, d), np.inf)
    for n in range(max_order):
        if not np.all(np.isfinite(flow[n])):
            name = ORDER_NAMES[n] if n < 4 else f"derivative {n + 1}"
            raise ValueError(f"the model's flow's {name} is not finite over its data region "
                             "(means +- 2 sigma)")
    speed = float(np.linalg.norm(flow[0], axis=-1).max())
    if not speed <= limit:
        raise ValueError(f"the model's velocity reaches {speed:.3g} over its data region "
                         f"(means +- 2 sigma), beyond {limit:g} (data units per second)")
    return model
