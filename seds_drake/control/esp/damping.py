"""Link damping D of the ESP law: a constant diagonal or the modal D(q) = 2 zeta (M(q) # K)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg import lapack

from seds_drake.arm.springs import JointSprings
from seds_drake.core.validation import as_per_joint

__all__ = ["ModalDamping", "as_damping", "damping_arguments"]


class ModalDamping:
    """Link damping D(q) = 2 zeta (M(q) # K) that gives each link mode the damping ratio zeta.

    ``M # K = M^1/2 (M^-1/2 K M^-1/2)^1/2 M^1/2`` is the matrix geometric mean,
    the unique symmetric positive definite X with X M^-1 X = K; so
    D M^-1 D = 4 zeta^2 K, and for a diagonal M, D = 2 zeta sqrt(M K)
    elementwise (:mod:`seds_drake.control.esp`, "Link damping D").

    Parameters
    ----------
    ratio : float
        Damping ratio zeta of every link mode (> 0).
    stiffness : array of shape (n,)
        Joint spring stiffness K (diagonal) the modes are measured against,
        Nm/rad (> 0); :meth:`for_springs` takes the springs' stiffness at
        zero deflection.
    """

    def __init__(self, ratio: float, stiffness: ArrayLike):
        ratio = float(ratio)
        if not (math.isfinite(ratio) and ratio > 0.0):
            raise ValueError(f"damping ratio must be finite and > 0, got {ratio!r}")
        stiffness = np.asarray(stiffness, dtype=float)
        if stiffness.ndim != 1 or stiffness.size == 0:
            raise ValueError(f"stiffness must be a non-empty 1-D array, got {stiffness.shape}")
        self.ratio = ratio
        self.stiffness = as_per_joint(stiffness, stiffness.size, "stiffness K", positive=True)
        self.n = stiffness.size
        self._sqrt_k = np.sqrt(self.stiffness)

    @classmethod
    def for_springs(cls, springs: JointSprings, ratio: float) -> ModalDamping:
        """Modal damping against the springs' stiffness at zero deflection."""
        return cls(ratio, springs.stiffness_at(np.zeros(springs.n)))

    def matrix_from_cholesky(self, upper: np.ndarray) -> np.ndarray:
        """D from the upper Cholesky factor U of the mass matrix (M = U^T U), shape (n, n)."""
        # With L = U^T: M # K = L (L^-1 K L^-T)^1/2 L^T for any factor L of M.
        factor = self._sqrt_k[:, None] * lapack.dtrtri(upper)[0]  # K^1/2 U^-1
        values, vectors = np.linalg.eigh(factor.T @ factor)  # U^-T K U^-1
        root = (vectors * np.sqrt(np.maximum(values, 0.0))) @ vectors.T
        return (2.0 * self.ratio) * (upper.T @ root @ upper)

    def matrix(self, mass_matrix: ArrayLike) -> np.ndarray:
        """D for a mass matrix M (symmetric positive definite, shape (n, n)), Nm s/rad."""
        mass_matrix = np.asarray(mass_matrix, dtype=float)
        if mass_matrix.shape != (self.n, self.n):
            raise ValueError(
                f"mass matrix must have shape ({self.n}, {self.n}), got {mass_matrix.shape}"
            )
        upper, info = lapack.dpotrf(mass_matrix)
        if info != 0 or not math.isfinite(upper.sum()):
            raise ValueError("mass matrix must be finite, symmetric and positive definite")
        return self.matrix_from_cholesky(np.triu(upper))

    def __repr__(self) -> str:
        return f"ModalDamping(ratio={self.ratio}, stiffness={self.stiffness.tolist()})"


def damping_arguments(damping: np.ndarray | ModalDamping) -> tuple[bool, np.ndarray, float]:
    """The compiled kernels' ``(modal, damping, twice_ratio)`` for a diagonal D or a ModalDamping.

    ``modal``: D(q) is modal, with ``damping`` = K^1/2 and ``twice_ratio`` =
    2 zeta; else ``damping`` is the constant diagonal (and ``twice_ratio`` 0).
    """
    if isinstance(damping, ModalDamping):
        return True, damping._sqrt_k, 2.0 * damping.ratio
    return False, damping, 0.0


def as_damping(value: ArrayLike | ModalDamping, n: int) -> np.ndarray | ModalDamping:
    """A constant diagonal D as an array of shape (n,) (>= 0), or a ModalDamping for n joints."""
    if isinstance(value, ModalDamping):
        if value.n != n:
            raise ValueError(f"ModalDamping is for {value.n} joints, the arm has {n}")
        return value
    return as_per_joint(value, n, "link damping D", nonnegative=True)
