"""The stability conditions (4.6) of a SEDS model, on its local linear systems.

A SEDS flow ``f(xi) = sum_k h_k(xi) (A_k xi + b_k)`` is globally
asymptotically stable at ``xi*`` when every Gaussian satisfies

    (4.6a)  b_k + A_k xi* = 0        (each local system vanishes at the attractor),
    (4.6b)  A_k + A_k^T < 0          (negative definite symmetric part).

:class:`~seds_drake.ds.seds.SEDS` reports and enforces them through these
functions (``stability``, ``is_stable``, ``require_stable``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["StabilityReport", "attractor_residual", "stability_failure", "stability_margin"]


class StabilityReport(NamedTuple):
    """Stability conditions (4.6) of a SEDS model.

    Attributes
    ----------
    margin : float
        ``max_k lambda_max(A_k + A_k^T)``; negative means (4.6b) holds.
    attractor_residual : float
        ``max_k ||b_k + A_k xi*||_inf``; zero (to rounding) means (4.6a) holds.
    """

    margin: float
    attractor_residual: float


def stability_margin(A: np.ndarray) -> float:
    """``max_k lambda_max(A_k + A_k^T)`` of ``A`` (K, d, d); negative means (4.6b) holds."""
    return float(np.linalg.eigvalsh(A + A.transpose(0, 2, 1))[:, -1].max())


def attractor_residual(A: np.ndarray, b: np.ndarray, attractor: np.ndarray) -> float:
    """``max_k ||b_k + A_k xi*||_inf``: how far condition (4.6a) is from holding."""
    return float(np.abs(b + A @ attractor).max())


def stability_failure(
    A: np.ndarray, b: np.ndarray, attractor: np.ndarray, velocity_scale: float, atol: float
) -> str | None:
    """Why (4.6) fails, naming the worst Gaussian, or None when it holds.

    (4.6b) must hold strictly; (4.6a) to ``atol * max(1, velocity_scale)``
    (``velocity_scale``: the largest velocity mean, m/s in model units).
    """
    lam = np.linalg.eigvalsh(A + A.transpose(0, 2, 1))[:, -1]
    bad = np.flatnonzero(~(lam < 0.0))
    if bad.size:
        k = int(bad[np.argmax(np.where(np.isnan(lam[bad]), np.inf, lam[bad]))])
        return (
            f"A_[{k}] + A_[{k}]^T has eigenvalue {lam[k]:.3g} >= 0, so (4.6b) fails "
            f"({bad.size} of {len(lam)} Gaussians)"
        )
    residual = np.abs(b + A @ attractor).max(axis=1)
    tol = atol * max(1.0, float(velocity_scale))
    bad = np.flatnonzero(~(residual <= tol))
    if bad.size:
        k = int(bad[np.argmax(residual[bad])])
        return (
            f"the attractor residual ||b_[{k}] + A_[{k}] xi*||_inf = {residual[k]:.3g} "
            f"exceeds {tol:.3g}, so (4.6a) fails ({bad.size} of {len(residual)} Gaussians)"
        )
    return None
