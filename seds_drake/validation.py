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
- a motion-generator scale is finite and > 0 (0 stops the flow, a negative
  scale reverses it and diverges from the attractor);
- quaternions are scalar first ``(w, x, y, z)`` with norm 1 to
  :data:`UNIT_QUATERNION_TOLERANCE`;
- a learned model is usable only with its stability certificate; the model
  classes provide ``require_stable`` (the checks differ per model) and
  :func:`require_stable_model` calls it.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

#: Largest accepted deviation of a quaternion's norm from 1.
UNIT_QUATERNION_TOLERANCE = 1e-6


def _real(value: Any, name: str) -> np.ndarray:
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


def _shape_text(shape: Sequence[int | None]) -> str:
    parts = ["n" if s is None else str(s) for s in shape]
    return "(" + ", ".join(parts) + ("," if len(parts) == 1 else "") + ")"


def as_array(
    value: Any,
    name: str,
    shape: Sequence[int | None] | None = None,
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
    shape : sequence of int or None, optional
        Required shape; None entries match any size.
    ndim : int, optional
        Required number of dimensions (when ``shape`` is not given).
    finite : bool
        Reject NaN and infinite entries.
    """
    array = _real(value, name)
    if shape is not None:
        shape = tuple(shape)
        if array.ndim != len(shape) or any(
            s is not None and s != a for s, a in zip(shape, array.shape, strict=False)
        ):
            raise ValueError(f"{name} must have shape {_shape_text(shape)}, got {array.shape}")
    elif ndim is not None and array.ndim != ndim:
        raise ValueError(f"{name} must be {ndim}-D, got shape {array.shape}")
    if finite and not np.all(np.isfinite(array)):
        bad = int(np.count_nonzero(~np.isfinite(array)))
        raise ValueError(f"{name} contains {bad} NaN or infinite values")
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
        raise ValueError(f"{name} needs at least {min_samples} samples, got {len(array)}")
    if not np.all(np.isfinite(array)):
        bad = int(np.count_nonzero(~np.isfinite(array)))
        raise ValueError(f"{name} contains {bad} NaN or infinite values")
    return array


def as_per_joint(
    value: Any,
    n: int,
    name: str,
    *,
    positive: bool = False,
    nonnegative: bool = False,
) -> np.ndarray:
    """A per-joint parameter: a scalar (broadcast) or shape (n,), finite, optionally > 0 or >= 0."""
    array = _real(value, name)
    if array.ndim == 0:
        array = np.full(n, float(array))
    if array.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have shape ({n},), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {array}")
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
    if isinstance(value, bool) or not isinstance(value, (numbers.Real, np.ndarray)):
        if not (isinstance(value, np.generic) and np.isrealobj(value)):
            raise ValueError(f"{name} must be a real number, got {value!r}")
    if isinstance(value, np.ndarray) and value.shape != ():
        raise ValueError(f"{name} must be a number, got an array of shape {value.shape}")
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
    if isinstance(value, bool) or not isinstance(value, (numbers.Integral, np.integer)):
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


def as_unit_quaternions(value: Any, name: str, *, normalize: bool = True) -> np.ndarray:
    """Quaternions (w, x, y, z) of shape (4,) or (n, 4) with norm 1 (within the tolerance).

    Returns them normalised to round-off when ``normalize``.
    """
    array = _real(value, name)
    if array.shape[-1:] != (4,) or array.ndim not in (1, 2):
        raise ValueError(f"{name} must have shape (4,) or (n, 4), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} contains NaN or infinite values")
    norm = np.linalg.norm(array, axis=-1, keepdims=True)
    if np.any(norm < 1e-9):
        raise ValueError(f"{name} contains {int(np.sum(norm < 1e-9))} zero quaternions")
    worst = float(np.max(np.abs(norm - 1.0)))
    if worst > UNIT_QUATERNION_TOLERANCE:
        raise ValueError(f"{name} must hold unit quaternions: a norm is off by {worst:.3g}")
    return array / norm if normalize else array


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
