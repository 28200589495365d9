"""Input checks of the ESP math: finite vectors of shape (n,) and positive diagonals."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike


def is_finite(array: np.ndarray) -> bool:
    """True if no entry of ``array`` is NaN or infinite."""
    # A sum is non-finite iff an entry is (or the values are absurdly large): cheap.
    return math.isfinite(array.sum())


def vector(value: ArrayLike, n: int, name: str) -> np.ndarray:
    """``value`` as a finite float array of shape (n,); ValueError naming ``name`` otherwise."""
    array = np.asarray(value, dtype=float)
    if array.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {array.shape}")
    if not is_finite(array):
        raise ValueError(f"{name} must be finite, got {array}")
    return array


def positive_diagonal(value: ArrayLike, n: int, name: str, allow_zero: bool = False) -> np.ndarray:
    """A scalar or an array of shape (n,), finite and > 0 (>= 0 with ``allow_zero``), as (n,)."""
    array = np.asarray(value, dtype=float)
    if array.ndim == 0:
        array = np.full(n, float(array))
    if array.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have shape ({n},), got {array.shape}")
    bad = (array < 0.0) if allow_zero else (array <= 0.0)
    if not np.all(np.isfinite(array)) or np.any(bad):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be finite and {bound}, got {array}")
    return array.copy()


def references(value: ArrayLike, n: int) -> np.ndarray:
    """The joint references q_d', q_d'', q_d''', q_d'''' as a finite array of shape (4, n)."""
    array = np.asarray(value, dtype=float)
    if array.shape != (4, n):
        raise ValueError(f"references must have shape (4, {n}), got {array.shape}")
    if not is_finite(array):
        raise ValueError("joint references must be finite")
    return array
