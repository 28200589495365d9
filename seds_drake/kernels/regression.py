"""The stable regression step of SEDS training's EM, as compiled loops over the Gaussians.

Each M-step of :mod:`seds_drake.training.em` fits, for every Gaussian k, the
regression matrix of the velocity on the position under the stability
condition (4.6b)::

    min_A  tr(Lambda^-1 (A G_xx A^T - 2 G_vx A^T))   s.t.   (A + A^T) / 2 <= sym_max I

with the weighted second moments ``G_xx``, ``G_vx`` and the current noise
precision ``Lambda^-1`` (all d x d, d = 2 or 3).  When the unconstrained
least-squares matrix ``G_vx G_xx^-1`` is stable it is the answer; otherwise
the program is solved by ADMM: its quadratic step is a Sylvester-type
solve, diagonal in the eigenbases of ``Lambda^-1`` and ``G_xx``, its
projection the closed-form nearest matrix of the set
(:func:`seds_drake.training.regression.project_stable`), and its
multiplier is carried from one M-step to the next.  The step ends at the
best point of the segment from the current matrix to ADMM's last stable
iterate, so it never raises the cost (the EM stays monotone).

The reference is ``seds_drake.training.regression._stable_regressions_numpy``,
the same iteration batched in numpy.
"""

from __future__ import annotations

import math

import numpy as np

from seds_drake.kernels import cache_keyed_on, jit, linalg
from seds_drake.kernels.linalg import (
    cholesky,
    cholesky_solve,
    jacobi_eigen,
    product,
    product_nt,
    product_tn,
)

__all__ = [
    "largest_symmetric_eigenvalue",
    "regression_cost",
    "stable_regression",
    "stable_regressions",
]


@jit
def regression_cost(a, lam_inv, gxx, gvx):
    """``tr(Lambda^-1 (A G_xx A^T - 2 G_vx A^T))`` for one Gaussian (d x d arrays)."""
    d = a.shape[0]
    total = 0.0
    for i in range(d):
        for j in range(d):
            # (A G_xx A^T - 2 G_vx A^T)_ji
            acc = 0.0
            for p in range(d):
                acc_gxx = 0.0
                for q in range(d):
                    acc_gxx += gxx[p, q] * a[i, q]
                acc += a[j, p] * acc_gxx - 2.0 * gvx[j, p] * a[i, p]
            total += lam_inv[i, j] * acc
    return total


@jit
def largest_symmetric_eigenvalue(a):
    """The largest eigenvalue of ``(A + A^T) / 2`` for a d x d ``a``."""
    d = a.shape[0]
    sym = np.empty((d, d))
    for i in range(d):
        for j in range(d):
            sym[i, j] = 0.5 * (a[i, j] + a[j, i])
    values, _ = jacobi_eigen(sym, np.eye(d))
    return values.max()


@jit
def stable_regression(a0, lam_inv, gxx, gvx, sym_max, n_iter, tol, multiplier, out):
    """The stable regression of one Gaussian (d x d arrays) from the current ``a0`` into ``out``.

    ADMM stops after ``n_iter`` iterations, or once the primal residual
    |A - Z| and the change of Z are both below ``tol`` |Z| (Frobenius).
    ``multiplier`` (d x d) is ADMM's multiplier of A = Z, read as the warm
    start and overwritten with the final one.  The result is the best point
    of the segment from ``a0`` (when it is stable) to ADMM's last stable
    iterate, which the quadratic cost gives in closed form.
    """
    d = a0.shape[0]
    upper = np.zeros((d, d))
    if cholesky(gxx, upper):
        row = np.empty(d)
        for i in range(d):
            cholesky_solve(upper, gvx[i], row)  # G_xx symmetric: row i of G_vx G_xx^-1
            for j in range(d):
                out[i, j] = row[j]
        if largest_symmetric_eigenvalue(out) <= sym_max:
            for i in range(d):
                for j in range(d):
                    multiplier[i, j] = 0.0
            return
    # ADMM on A = Z, Z in the stable set; the quadratic step is diagonal in
    # the eigenbases U of Lambda^-1 and W of G_xx.
    eye = np.eye(d)
    dval, u = jacobi_eigen(lam_inv, eye)
    eval_, w = jacobi_eigen(gxx, eye)
    dval = np.abs(dval)
    eval_ = np.abs(eval_)
    rho = 2.0 * math.sqrt(max(dval.min() * dval.max() * eval_.min() * eval_.max(), 1e-300))
    denom = np.empty((d, d))
    for i in range(d):
        for j in range(d):
            denom[i, j] = 2.0 * dval[i] * eval_[j] + rho
    # const = 2 U^T Lambda^-1 G_vx W; small products as loops (BLAS calls cost more)
    lg = np.empty((d, d))
    tmp = np.empty((d, d))
    const = np.empty((d, d))
    product(lam_inv, gvx, lg)
    product(lg, w, tmp)
    product_tn(u, tmp, const)
    for i in range(d):
        for j in range(d):
            const[i, j] *= 2.0
    z = a0.copy()
    y = np.empty((d, d))
    for i in range(d):
        for j in range(d):
            y[i, j] = multiplier[i, j] / rho
    basis = np.eye(d)
    sym = np.empty((d, d))
    z_old = np.empty((d, d))
    a = np.empty((d, d))
    m = np.empty((d, d))
    rhs = np.empty((d, d))
    for _ in range(n_iter):
        # rhs = (const + rho U^T (Z - Y) W) / denom, then A = U rhs W^T
        for i in range(d):
            for j in range(d):
                z_old[i, j] = z[i, j]
                m[i, j] = z[i, j] - y[i, j]
        product(m, w, tmp)
        product_tn(u, tmp, rhs)
        for i in range(d):
            for j in range(d):
                rhs[i, j] = (const[i, j] + rho * rhs[i, j]) / denom[i, j]
        product_nt(rhs, w, tmp)
        product(u, tmp, a)
        for i in range(d):
            for j in range(d):
                m[i, j] = a[i, j] + y[i, j]
        for i in range(d):
            for j in range(d):
                sym[i, j] = 0.5 * (m[i, j] + m[j, i])
        values, basis = jacobi_eigen(sym, basis)
        primal = 0.0
        change = 0.0
        size = 0.0
        for i in range(d):
            for j in range(d):
                acc = 0.5 * (m[i, j] - m[j, i])
                for p in range(d):
                    acc += basis[i, p] * min(values[p], sym_max) * basis[j, p]
                z[i, j] = acc
                y[i, j] = m[i, j] - acc
                primal += (a[i, j] - acc) ** 2
                change += (acc - z_old[i, j]) ** 2
                size += acc * acc
        if max(primal, change) <= tol * tol * size:
            break
    for i in range(d):
        for j in range(d):
            multiplier[i, j] = rho * y[i, j]
    # A stable a0 (to round-off) is kept unless the segment towards z lowers the cost.
    t = 1.0
    if largest_symmetric_eigenvalue(a0) <= sym_max + 1e-9 * abs(sym_max):
        # cost(a0 + t step) = cost(a0) + slope t + curve t^2
        slope = 0.0
        curve = 0.0
        for i in range(d):
            for j in range(d):
                resid_j_step_i = 0.0
                sg_j_step_i = 0.0
                for p in range(d):
                    acc_r = -gvx[j, p]
                    acc_s = 0.0
                    for q in range(d):
                        acc_r += a0[j, q] * gxx[q, p]
                        acc_s += (z[j, q] - a0[j, q]) * gxx[q, p]
                    resid_j_step_i += acc_r * (z[i, p] - a0[i, p])
                    sg_j_step_i += acc_s * (z[i, p] - a0[i, p])
                slope += 2.0 * lam_inv[i, j] * resid_j_step_i
                curve += lam_inv[i, j] * sg_j_step_i
        t = min(max(-slope / (2.0 * curve), 0.0), 1.0) if curve > 0.0 else 0.0
        if not slope < 0.0:
            t = 0.0
    for i in range(d):
        for j in range(d):
            out[i, j] = a0[i, j] + t * (z[i, j] - a0[i, j])


@jit
def stable_regressions(a0, lam_inv, gxx, gvx, sym_max, n_iter, tol, multipliers, out):
    """The stable regression of every Gaussian, from the current ``a0`` (K, d, d), into ``out``.

    ``lam_inv``, ``gxx``, ``gvx`` and ``multipliers`` are (K, d, d);
    ``sym_max`` is the bound on the eigenvalues of the symmetric part,
    ``n_iter`` and ``tol`` end the ADMM iterations of a Gaussian whose
    least-squares matrix is not stable (see :func:`stable_regression`).
    """
    for k in range(a0.shape[0]):
        stable_regression(
            a0[k], lam_inv[k], gxx[k], gvx[k], sym_max, n_iter, tol, multipliers[k], out[k]
        )


cache_keyed_on((largest_symmetric_eigenvalue, stable_regression, stable_regressions), linalg)
