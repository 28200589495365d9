"""First-order optimality (KKT) error of the SEDS program (4.17), whichever solver ended it.

Stability (4.6b) holds by construction of the decision vector and the
priors' constraints through the softmax, so the only explicit constraints
are the eigenvalue bounds (4.33)-(4.34), ``alpha I <= Sigma_xx^k <= beta I``
with ``Sigma_xx^k = B_k B_k^T``.  At a KKT point the objective's gradient
is zero except on the B_k blocks, where its gradient with respect to
Sigma_xx^k, G_k, is held by the bounds: ``G_k = V_lo M_lo V_lo^T - V_hi M_hi
V_hi^T`` with M >= 0 on the eigenvectors at the lower and upper bound (a
matrix multiplier, since EM's clipping leaves equal eigenvalues at a
bound).  :func:`kkt_error` removes the best such part from G_k, maps what is
left back to the B_k entries and returns the largest remaining gradient
entry: zero at a KKT point, in the units of the objective per unit of the
decision variables.
"""

from __future__ import annotations

import numpy as np

from seds_drake.training.bounds import EigenvalueBounds
from seds_drake.training.objectives import objective_function
from seds_drake.training.parameters import _offsets, block_size

__all__ = ["kkt_error"]

# An eigenvalue this close to a bound (relative to the bound) counts as at it.
_ACTIVE_RTOL = 1e-3


def _sigma_gradient_map(vech_b: np.ndarray, d: int) -> tuple[np.ndarray, np.ndarray]:
    """B (K, d, d) and the linear maps (K, t, t) from vech(G) to the gradient of the stored B.

    For f(Sigma) with Sigma = B B^T and a symmetric G = df/dSigma, the
    gradient with respect to B is 2 G B; read at the stored entries (the
    diagonal as logarithms, times B_ii).
    """
    rows, cols = np.tril_indices(d)
    diag = rows == cols
    k = len(vech_b)
    B = np.zeros((k, d, d))
    B[:, rows, cols] = np.where(diag, np.exp(vech_b), vech_b)
    t = len(rows)
    maps = np.empty((k, t, t))
    for j, (r, c) in enumerate(zip(rows, cols, strict=True)):
        E = np.zeros((d, d))
        E[r, c] = E[c, r] = 1.0
        grad = 2.0 * E @ B
        col = grad[:, rows, cols]
        col[:, diag] *= B[:, rows[diag], cols[diag]]
        maps[:, :, j] = col
    return B, maps


def _held_by_bounds(G: np.ndarray, eig: list, bounds: EigenvalueBounds) -> np.ndarray:
    """G minus the part the active bounds can hold (the residual of the KKT conditions).

    ``eig`` holds each Sigma_xx^k's (eigenvalues, eigenvectors).
    """
    k = len(G)
    out = np.empty_like(G)
    for i in range(k):
        w, V = eig[i]
        Gt = V.T @ G[i] @ V
        at_lo = w <= bounds.alpha * (1.0 + _ACTIVE_RTOL)
        at_hi = w >= bounds.beta * (1.0 - _ACTIVE_RTOL)
        R = Gt.copy()
        for active, sign in ((at_lo, 1.0), (at_hi, -1.0)):
            if np.any(active):
                block = sign * Gt[np.ix_(active, active)]
                ev, U = np.linalg.eigh(0.5 * (block + block.T))
                held = (U * np.maximum(ev, 0.0)) @ U.T
                R[np.ix_(active, active)] = sign * (block - held)
        out[i] = V @ R @ V.T
    return out


def kkt_error(
    theta, xi, xi_dot, n_components: int, margin: float,
    eigenvalue_bounds: EigenvalueBounds | tuple[float, float] | None = None,
    objective: str = "likelihood",
) -> float:
    """Largest entry of the gradient of the Lagrangian of (4.17) at a feasible ``theta``.

    Parameters
    ----------
    theta : array of shape (K * block_size(d),), feasible
    xi, xi_dot : arrays of shape (N, d), attractor at the origin (the program's units)
    n_components : int
    margin : float
        Stability margin of the parameterisation.
    eigenvalue_bounds : EigenvalueBounds, (alpha, beta) or None
    objective : {"likelihood", "mse"}

    Returns
    -------
    float
        ``max |grad f + J^T nu|`` with the best multipliers of the bounds at
        their limits (of the sign that holds the iterate inside).
    """
    k = int(n_components)
    d = np.shape(xi)[1]
    p = block_size(d)
    grad = objective_function(objective)(theta, xi, xi_dot, k, margin)[1].reshape(k, p).copy()
    bounds = EigenvalueBounds.coerce(eigenvalue_bounds)
    if bounds is not None:
        sl = _offsets(d)["B"]
        B, maps = _sigma_gradient_map(np.asarray(theta, dtype=float).reshape(k, p)[:, sl], d)
        rows, cols = np.tril_indices(d)
        g_sigma = np.linalg.solve(maps, grad[:, sl][:, :, None])[:, :, 0]
        G = np.zeros((k, d, d))
        G[:, rows, cols] = g_sigma
        G[:, cols, rows] = g_sigma
        eig = [np.linalg.eigh(Bi @ Bi.T) for Bi in B]
        residual = _held_by_bounds(G, eig, bounds)
        grad[:, sl] = np.einsum("kij,kj->ki", maps, residual[:, rows, cols])
    return float(np.max(np.abs(grad)))
