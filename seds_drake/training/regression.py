"""Stable regressions of the velocities on the positions, (4.6b): the A_k of SEDS training.

Every A_k of the program satisfies ``eig((A_k + A_k^T)/2) <= sym_max`` with
``sym_max = -margin/2``, a convex set with a closed-form nearest point
(:func:`project_stable`).  Two fits use it:

* :func:`fit_stable_regressions`, the least-squares A_k of the feasible
  start (one weighted regression per Gaussian, or the whole GMR prediction);
* :func:`stable_regressions`, the A-step of the EM
  (:mod:`seds_drake.training.em`): each Gaussian's regression in the metric
  of its velocity-noise precision, by ADMM
  (:mod:`seds_drake.kernels.regression`; :func:`_stable_regressions_numpy`
  is its independent numpy reference, compared with it in ``tests/test_kernels.py``).
"""

from __future__ import annotations

import math

import numpy as np

from seds_drake.training.objectives import _check_data

__all__ = ["fit_stable_regressions", "project_stable", "stable_regressions"]

#: ADMM iterations of one EM regression whose least-squares matrix is unstable.
EM_ITERATIONS = 50


def project_stable(A, sym_max: float) -> np.ndarray:
    """Nearest matrix (Frobenius) to A whose symmetric part has every eigenvalue <= sym_max.

    The skew part is kept and the symmetric part's eigenvalues are clipped;
    with ``sym_max = -margin / 2`` the result satisfies (4.6b) with margin.

    Parameters
    ----------
    A : array of shape (..., d, d)
    sym_max : float

    Returns
    -------
    array of shape (..., d, d)
    """
    A = np.asarray(A, dtype=float)
    if A.ndim < 2 or A.shape[-1] != A.shape[-2] or not np.all(np.isfinite(A)):
        raise ValueError(f"A must be finite square matrices (..., d, d); got shape {A.shape}")
    At = np.swapaxes(A, -1, -2)
    ls, Vs = np.linalg.eigh(0.5 * (A + At))
    return 0.5 * (A - At) + (Vs * np.minimum(ls, sym_max)[..., None, :]) @ np.swapaxes(Vs, -1, -2)


def _symmetric_top(M: np.ndarray) -> np.ndarray:
    """Largest eigenvalue of every (M + M^T)/2, (K,)."""
    return np.linalg.eigvalsh(0.5 * (M + np.swapaxes(M, 1, 2)))[:, -1]


def _stable_regressions_numpy(a0, lam_inv, gxx, gvx, sym_max: float, n_iter: int, tol: float,
                              multipliers: np.ndarray) -> np.ndarray:
    """The reference of :func:`seds_drake.kernels.regression.stable_regressions`, batched.

    Runs ``n_iter`` iterations (no early stop: the stop of the kernel only
    saves work once the iterates no longer change).
    """
    del tol
    out = np.empty_like(a0)
    ls = np.swapaxes(np.linalg.solve(gxx, np.swapaxes(gvx, 1, 2)), 1, 2)  # G_vx G_xx^-1
    done = _symmetric_top(ls) <= sym_max
    out[done] = ls[done]
    multipliers[done] = 0.0
    todo = ~done
    if not np.any(todo):
        return out
    a0, li, g, c = a0[todo], lam_inv[todo], gxx[todo], gvx[todo]
    dval, u = np.linalg.eigh(li)
    evals, w = np.linalg.eigh(g)
    dval, evals = np.abs(dval), np.abs(evals)
    rho = 2.0 * np.sqrt(np.maximum(dval[:, :1] * dval[:, -1:] * evals[:, :1] * evals[:, -1:],
                                   1e-300))[:, :, None]
    denom = 2.0 * dval[:, :, None] * evals[:, None, :] + rho
    ut, wt = np.swapaxes(u, 1, 2), np.swapaxes(w, 1, 2)
    const = 2.0 * (ut @ (li @ c) @ w)
    z, y = a0.copy(), multipliers[todo] / rho
    for _ in range(n_iter):
        a = u @ ((const + rho * (ut @ (z - y) @ w)) / denom) @ wt
        z = project_stable(a + y, sym_max)
        y = y + a - z
    multipliers[todo] = rho * y
    step = z - a0
    slope = 2.0 * np.einsum("kij,kji->k", li, (a0 @ g - c) @ np.swapaxes(step, 1, 2))
    curve = np.einsum("kij,kji->k", li, step @ g @ np.swapaxes(step, 1, 2))
    t = np.clip(-slope / np.where(curve > 0, 2.0 * curve, np.inf), 0.0, 1.0)
    t = np.where(slope < 0, t, 0.0)
    t = np.where(_symmetric_top(a0) <= sym_max + 1e-9 * abs(sym_max), t, 1.0)
    out[todo] = a0 + t[:, None, None] * step
    return out


def stable_regressions(a0, lam_inv, gxx, gvx, sym_max: float, multipliers: np.ndarray, *,
                       n_iter: int = EM_ITERATIONS, tol: float = 1e-12) -> np.ndarray:
    """``min_A tr(Lambda^-1 (A G_xx A^T - 2 G_vx A^T))`` s.t. (4.6b), for every Gaussian.

    The least-squares matrix ``G_vx G_xx^-1`` when it is stable, else ADMM
    from ``a0``, ending at the best point of the segment from ``a0`` (when
    stable) to ADMM's last iterate: the cost never rises above ``a0``'s.
    Compiled (:func:`seds_drake.kernels.regression.stable_regressions`).

    Parameters
    ----------
    a0 : array of shape (K, d, d)
        Current regression matrices (the start of the iteration).
    lam_inv : array of shape (K, d, d)
        Precision of the velocity noise, the metric of the fit.
    gxx, gvx : arrays of shape (K, d, d)
        Weighted second moments ``sum_n r_nk xi xi^T`` and ``sum_n r_nk xi_dot xi^T``
        (any positive scale per Gaussian).
    sym_max : float
        Bound on the eigenvalues of (A + A^T)/2.
    multipliers : array of shape (K, d, d)
        ADMM's multipliers, read as the warm start and updated in place.
    n_iter : int
        Largest number of ADMM iterations of one Gaussian.
    tol : float
        ADMM stops once its residual and step are below ``tol`` |A|.

    Returns
    -------
    A : array of shape (K, d, d), every (A + A^T)/2 <= sym_max.
    """
    from seds_drake.kernels.regression import stable_regressions as kernel

    out = np.empty_like(a0)
    kernel(*(np.ascontiguousarray(a, dtype=float) for a in (a0, lam_inv, gxx, gvx)),
           float(sym_max), int(n_iter), float(tol), multipliers, out)
    return out


def fit_stable_regressions(
    xi, xi_dot, weights, sym_max: float, *, joint: bool = False, reference=None,
    ridge: float = 1e-3, max_iterations: int = 3000, tol: float = 1e-10,
) -> np.ndarray:
    """Stable A_k that best explain the velocities: a small convex program.

    ``local`` (``joint=False``): for every Gaussian independently,
    ``min_A 1/N sum_n w_nk ||xi_dot_n - A xi_n||^2``; ``joint``: the
    velocity MSE of the mixture prediction ``f(xi) = sum_k w_nk A_k xi``
    (4.4)-(4.5) with the weights fixed.  Both subject to
    ``eig((A_k + A_k^T)/2) <= sym_max`` (4.6b), a convex set with the
    closed-form projection :func:`project_stable`, plus a small ridge
    ``ridge * mean(diag(Gram)) ||A_k - reference_k||^2`` so that Gaussians
    with almost no weight keep a defined answer.  The local problems are
    solved by :func:`stable_regressions` (ADMM, Euclidean metric); the
    joint one, which couples the Gaussians, by accelerated projected
    gradient (FISTA) with one global step.

    Parameters
    ----------
    xi, xi_dot : arrays of shape (N, d), attractor at the origin
    weights : array of shape (N, K), nonnegative
    sym_max : float
        Upper bound on the eigenvalues of the symmetric part of every A_k.
    joint : bool
    reference : array of shape (K, d, d) or None
        Ridge target and start (the projection of zero when None).
    ridge : float >= 0
    max_iterations : int
    tol : float
        Stop when the relative change of the iterate falls below it.

    Returns
    -------
    A : array of shape (K, d, d), every one with eig((A + A^T)/2) <= sym_max.
    """
    xi, xi_dot = _check_data(xi, xi_dot)
    w = np.asarray(weights, dtype=float)
    n, d = xi.shape
    if w.ndim != 2 or w.shape[0] != n or not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ValueError(f"weights must be a finite nonnegative ({n}, K) array; got {w.shape}")
    k = w.shape[1]
    if reference is None:
        reference = project_stable(np.zeros((k, d, d)), sym_max)
    ref = np.asarray(reference, dtype=float)
    if ref.shape != (k, d, d):
        raise ValueError(f"reference must have shape ({k}, {d}, {d}); got {ref.shape}")
    if not ridge >= 0:
        raise ValueError(f"ridge must be >= 0, got {ridge}")
    start = project_stable(ref, sym_max)
    if not joint:
        gram_k = np.einsum("nk,ni,nj->kij", w, xi, xi) / n  # (K, d, d)
        cross = np.einsum("nk,ni,nj->kij", w, xi_dot, xi) / n  # sum w xi_dot xi^T
        lam = ridge * np.mean(np.trace(gram_k, axis1=1, axis2=2)) / d + 1e-15
        # The ridge folds into the quadratic: G + lam I and C + lam reference.
        return stable_regressions(
            start, np.tile(np.eye(d), (k, 1, 1)), gram_k + lam * np.eye(d), cross + lam * ref,
            sym_max, np.zeros((k, d, d)), n_iter=max_iterations, tol=tol)
    # Unknown: A_k^T stacked, (K, d, d); the prediction for point n is sum_k w_nk A_k xi_n.
    phi = (w[:, :, None] * xi[:, None, :]).reshape(n, k * d)
    gram = phi.T @ phi / n  # (Kd, Kd)
    cross = (phi.T @ xi_dot / n).reshape(k, d, d)
    lam = ridge * float(np.mean(np.diag(gram))) + 1e-15
    step = 1.0 / (np.linalg.eigvalsh(gram).max() + lam)
    ref_t = np.swapaxes(ref, 1, 2)

    def grad(Wt):
        return (gram @ Wt.reshape(k * d, d)).reshape(k, d, d) - cross + lam * (Wt - ref_t)

    W = np.swapaxes(start, 1, 2)
    Y, t = W.copy(), 1.0
    for _ in range(int(max_iterations)):
        # The constraint set is invariant under transposition, so the
        # projection acts on A_k^T directly.
        W_new = project_stable(Y - step * grad(Y), sym_max)
        t_new = 0.5 * (1.0 + math.sqrt(1.0 + 4.0 * t * t))
        Y = W_new + ((t - 1.0) / t_new) * (W_new - W)
        change = np.linalg.norm(W_new - W) / max(np.linalg.norm(W_new), 1e-300)
        W, t = W_new, t_new
        if change < tol:
            break
    return np.swapaxes(W, 1, 2)
