"""Bounds on the eigenvalues of every position covariance Sigma_xx^k, (4.33)-(4.37).

:class:`EigenvalueBounds` is the one description of ``alpha <= eig(Sigma_xx^k)
<= beta`` that every stage uses: validated once, scaled with the data,
tightened for the solver, clipped into for the feasible start and the
repair of an infeasible solver result, measured as a violation, and checked
on the model that leaves training.  The thesis's upper bound is
``beta = BETA_OVER_ALPHA * alpha`` (the ratio is in :mod:`seds_drake.core.constants`).

The constraint itself acts on one Gaussian's Cholesky factor B (the
``vech(B_k)`` part of the decision vector, diagonal stored as logarithms):
:func:`eigenvalue_bound_constraint` gives the eigenvalues of ``B B^T`` and
their Jacobian (4.37).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from seds_drake.core.constants import BETA_OVER_ALPHA  # noqa: F401  (re-exported)
from seds_drake.training.parameters import (
    _chol_from_vech,
    _chol_vech,
    _dim_from_vech,
    _offsets,
    _split,
    model_stability_margin,
    stable_matrix,
)

# The program's bounds are tighter than required, by this fraction of beta - alpha,
# so that a solver result within its own feasibility tolerance still passes the check.
_TIGHTEN = 1e-6
# An infeasible solver result is clipped this much inside (ten times the tightening)
# so that the repaired point is feasible for the program as well.
_REPAIR_INSET = 10 * _TIGHTEN
# The feasible start is strictly inside the bounds, an interior point.
_START_INSET = 1e-3
# Relative tolerance of the check on a trained model (round-off of the unscaling).
_CHECK_RTOL = 1e-9


@dataclass(frozen=True)
class EigenvalueBounds:
    """``alpha <= lambda_i(Sigma_xx^k) <= beta`` for every Gaussian, (4.33)-(4.34).

    Parameters
    ----------
    alpha, beta : float
        Lower and upper bound, in data units squared; finite, 0 < alpha < beta.
        The thesis uses alpha = 1e-3 m^2 and beta = 100 alpha
        (:meth:`from_alpha`).
    """

    alpha: float
    beta: float

    def __post_init__(self) -> None:
        try:
            alpha, beta = float(self.alpha), float(self.beta)
        except (TypeError, ValueError) as err:
            raise ValueError("eigenvalue_bounds must be None or a pair (alpha, beta)") from err
        if not (np.isfinite(alpha) and np.isfinite(beta)):
            raise ValueError("eigenvalue bounds must be finite")
        if alpha <= 0:
            raise ValueError(f"eigenvalue lower bound alpha must be > 0, got {alpha}")
        if alpha >= beta:
            raise ValueError(f"eigenvalue bounds need alpha < beta, got alpha={alpha}, beta={beta}")
        object.__setattr__(self, "alpha", alpha)
        object.__setattr__(self, "beta", beta)

    @classmethod
    def from_alpha(cls, alpha: float) -> EigenvalueBounds:
        """The thesis's bounds: ``beta = BETA_OVER_ALPHA * alpha``."""
        return cls(alpha, BETA_OVER_ALPHA * alpha)

    @classmethod
    def coerce(cls, bounds) -> EigenvalueBounds | None:
        """``None``, an :class:`EigenvalueBounds` or a pair ``(alpha, beta)`` -> bounds or None.

        Raises
        ------
        ValueError
            If ``bounds`` is not a pair of finite numbers with 0 < alpha < beta.
        """
        if bounds is None or isinstance(bounds, cls):
            return bounds
        try:
            alpha, beta = bounds
        except (TypeError, ValueError) as err:
            raise ValueError("eigenvalue_bounds must be None or a pair (alpha, beta)") from err
        return cls(alpha, beta)

    def as_tuple(self) -> tuple[float, float]:
        """``(alpha, beta)``, the form stored in model files and training information."""
        return (self.alpha, self.beta)

    @property
    def span(self) -> float:
        """``beta - alpha``."""
        return self.beta - self.alpha

    def scaled(self, sx: float) -> EigenvalueBounds:
        """The bounds for positions divided by ``sx`` (eigenvalues scale by 1/sx^2)."""
        return EigenvalueBounds(self.alpha / sx**2, self.beta / sx**2)

    def inset(self, fraction: float) -> tuple[float, float]:
        """``(alpha + fraction * span, beta - fraction * span)``: an interval inside the bounds."""
        span = self.span
        return self.alpha + fraction * span, self.beta - fraction * span

    def program_limits(self, dim: int) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper limits (d,) of the solver's constraint on one Gaussian's eigenvalues.

        Tighter than the bounds, so that a result within the solver's own
        feasibility tolerance still passes :meth:`violation`.
        """
        lo, hi = self.inset(_TIGHTEN)
        return np.full(dim, lo), np.full(dim, hi)

    def clip(self, eigenvalues, fraction: float = _START_INSET) -> np.ndarray:
        """Eigenvalues clipped into ``inset(fraction)``, by default the feasible start's."""
        lo, hi = self.inset(fraction)
        return np.clip(eigenvalues, lo, hi)

    def violation(self, eigenvalues) -> float:
        """Largest relative excess over the bounds, ``<= 0`` when all eigenvalues are inside.

        ``max((alpha - min lambda) / alpha, (max lambda - beta) / beta)``.
        """
        lam = np.asarray(eigenvalues, dtype=float)
        return max((self.alpha - lam.min()) / self.alpha, (lam.max() - self.beta) / self.beta)

    def check(self, eigenvalues) -> None:
        """Raise ``RuntimeError`` unless every eigenvalue is inside (to round-off).

        The program's guarantee, checked on what leaves training.
        """
        lam = np.asarray(eigenvalues, dtype=float)
        if lam.min() < self.alpha * (1 - _CHECK_RTOL) or lam.max() > self.beta * (1 + _CHECK_RTOL):
            raise RuntimeError("internal error: eigenvalue bounds violated after training")


def eigenvalue_bound_constraint(vech_b) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues of Sigma_xx = B B^T for one Gaussian and their Jacobian, (4.33)-(4.37).

    The constraints are ``alpha <= lambda_i <= beta``; the gradient is (4.37),
    ``d lambda_i / d B_mn = v_i^T (J_mn B^T + B J_mn^T) v_i = 2 (v_i v_i^T B)_mn``,
    times ``B_mm`` for the log-stored diagonal entries.

    Parameters
    ----------
    vech_b : array of shape (d(d+1)/2,)
        Row-major lower triangle of B = chol(Sigma_xx), its diagonal stored
        as logarithms (as in the decision vector).

    Returns
    -------
    values : array of shape (d,), ascending eigenvalues
    jacobian : array of shape (d, d(d+1)/2)
    """
    vech_b = np.asarray(vech_b, dtype=float)
    if vech_b.ndim != 1 or not np.all(np.isfinite(vech_b)):
        raise ValueError("vech_b must be a finite 1-D array")
    return _eig_bound_values(vech_b, _dim_from_vech(vech_b.size))


def _eig_bound_values(vech_b: np.ndarray, d: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`eigenvalue_bound_constraint` without the checks, for the solver's callback."""
    # Called once per Gaussian per solver iteration: tiny arrays, so the
    # numpy call overhead, not the arithmetic, is what costs.
    rows, cols = np.tril_indices(d)
    diag = rows == cols
    B = np.zeros((d, d))
    B[rows, cols] = np.where(diag, np.exp(vech_b), vech_b)
    lam, V = np.linalg.eigh(B @ B.T)
    # d lambda_i / d B = 2 v_i v_i^T B, read at the stored entries
    VB = V.T @ B  # row i: v_i^T B
    jac = 2.0 * V.T[:, rows] * VB[:, cols]
    jac[:, diag] *= B[rows[diag], cols[diag]]
    return lam, jac


def _eig_bound_values_batch(vech_b: np.ndarray, d: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`eigenvalue_bound_constraint` for K Gaussians at once: (K, n) -> (K, d), (K, d, n)."""
    rows, cols = np.tril_indices(d)
    diag = rows == cols
    B = np.zeros((len(vech_b), d, d))
    B[:, rows, cols] = np.where(diag, np.exp(vech_b), vech_b)
    lam, V = np.linalg.eigh(B @ np.swapaxes(B, 1, 2))
    VB = np.swapaxes(V, 1, 2) @ B  # row i: v_i^T B
    jac = 2.0 * np.swapaxes(V, 1, 2)[:, :, rows] * VB[:, :, cols]
    jac[:, :, diag] *= B[:, rows[diag], cols[diag]][:, None, :]
    return lam, jac


def program_violation(theta, k: int, d: int, margin: float, bounds) -> float:
    """How far a decision vector is outside the feasible set of (4.17); ``<= 0`` is feasible.

    Stability holds by construction (eig(A + A^T) <= -margin) and is checked
    anyway, so that nothing unstable can be returned; with bounds, the
    :meth:`EigenvalueBounds.violation` of every Sigma_xx^k as well.

    Parameters
    ----------
    theta : array of shape (K * block_size(d),)
    k, d : int
    margin : float
        Stability margin of the parameterisation.
    bounds : EigenvalueBounds, (alpha, beta) or None
    """
    bounds = EigenvalueBounds.coerce(bounds)
    _, _, B, R, S, _ = _split(theta, k, d, margin)
    v = model_stability_margin(stable_matrix(R, S, margin)) + 0.5 * margin
    if bounds is not None:
        v = max(v, bounds.violation(np.linalg.eigvalsh(B @ np.swapaxes(B, 1, 2))))
    return v


def _clip_into_bounds(theta, k: int, d: int, bounds) -> np.ndarray | None:
    """theta with every Sigma_xx^k's eigenvalues clipped into the bounds, or None without bounds.

    Eigenvectors and every other parameter are kept; the eigenvalues land
    slightly inside the solver's own limits (:meth:`EigenvalueBounds.program_limits`).
    """
    bounds = EigenvalueBounds.coerce(bounds)
    if bounds is None:
        return None
    blocks = np.array(theta, dtype=float).reshape(k, -1)
    o = _offsets(d)
    B = _chol_from_vech(blocks[:, o["B"]], d)
    lam, V = np.linalg.eigh(B @ np.swapaxes(B, 1, 2))
    lam = bounds.clip(lam, _REPAIR_INSET)
    sxx = (V * lam[:, None, :]) @ np.swapaxes(V, 1, 2)
    blocks[:, o["B"]] = _chol_vech(np.linalg.cholesky(0.5 * (sxx + np.swapaxes(sxx, 1, 2))))
    return blocks.ravel()

