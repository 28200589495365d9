"""The objectives of the SEDS program (4.17a) with analytic gradients wrt the decision vector.

Both are written batched over the K Gaussians as (K, N, d) arrays and
batched matrix products (no Python loop over components); the decision
vector is the one of :mod:`seds_drake.training.parameters`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cached_property

import numpy as np

from seds_drake.training.parameters import DEFAULT_MARGIN, _split, pack_gradient, stable_matrix

#: The objectives by name: negative log-likelihood (4.17a) or velocity MSE.
OBJECTIVES = ("likelihood", "mse")

_LOG_2PI = math.log(2.0 * math.pi)


def _check_data(xi, xi_dot):
    xi = np.asarray(xi, dtype=float)
    xi_dot = np.asarray(xi_dot, dtype=float)
    if xi.ndim != 2 or xi.shape != xi_dot.shape:
        raise ValueError(f"xi and xi_dot must both be (N, d); got {xi.shape} and {xi_dot.shape}")
    return xi, xi_dot


def _outer_flat(z: np.ndarray) -> np.ndarray:
    """Row-wise outer products z_n z_n^T flattened: (N, D) -> (N, D*D)."""
    return (z[:, :, None] * z[:, None, :]).reshape(len(z), -1)


def _inv_tri(L: np.ndarray):
    """Inverse (K, d, d) of lower-triangular factors and log|det L| (K,)."""
    diag = np.diagonal(L, axis1=1, axis2=2)
    return np.linalg.inv(L), np.sum(np.log(np.abs(diag)), axis=1)


def _log_priors(log_priors: np.ndarray) -> np.ndarray:
    top = log_priors.max()
    return log_priors - (top + np.log(np.sum(np.exp(log_priors - top))))


def _softmax_rows(a: np.ndarray):
    """Row-wise softmax and log-sum-exp of a (N, K) array."""
    amax = a.max(axis=1, keepdims=True)
    # Clipping keeps exp out of the denormal range (slow, and below 1e-130 anyway).
    s = np.exp(np.maximum(a - amax, -300.0))
    tot = s.sum(axis=1, keepdims=True)
    s /= tot
    return s, (amax + np.log(tot)).ravel()


class _Data:
    """Training data with the products every evaluation reuses (attractor at the origin).

    Each Gaussian's log-density term is a quadratic in z = (xi, xi_dot),
    ``-1/2 z^T Q_k z + z^T q_k + c_k``, so evaluating all of them is one
    (N, D^2) x (D^2, K) product with the row-wise outer products of z, and the
    weighted scatters of the gradient are the transposed product: the work
    is three dense matrix products over the data for any K.
    """

    def __init__(self, xi, xi_dot):
        xi, xi_dot = _check_data(xi, xi_dot)
        self.xi, self.xi_dot = xi, xi_dot
        self.n, self.d = xi.shape
        self.z = np.hstack([xi, xi_dot])
        self.zz = _outer_flat(self.z)
        self.xx = _outer_flat(xi)

    @cached_property
    def pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """Row and column indices (i <= j) of the distinct entries of z z^T."""
        return np.triu_indices(2 * self.d)

    @cached_property
    def pair_weights(self) -> np.ndarray:
        """-1/2 on the diagonal pairs, -1 off it: -z^T Q z / 2 = sum pair_weights Q_ij z_i z_j."""
        i, j = self.pairs
        return np.where(i == j, -0.5, -1.0)

    @cached_property
    def features(self) -> np.ndarray:
        """(N, D(D+1)/2 + d + 1): the distinct z_i z_j, then xi, then 1.

        Every Gaussian's log-density term is linear in these, so the (N, K)
        terms are one product with a (K, ...) weight matrix, and the weighted
        sums of the EM's M-step the transposed one.
        """
        i, j = self.pairs
        return np.hstack([self.z[:, i] * self.z[:, j], self.xi, np.ones((self.n, 1))])


def _position_logits(data: _Data, m, B, with_velocity_block: np.ndarray | None = None):
    """(N, K) log N(xi | m_k, B_k B_k^T), or with an added velocity quadratic block.

    ``with_velocity_block`` (K, 2d, 2d) adds -1/2 z^T Q z with z = (xi, xi_dot).
    Returns logits and the precisions P = (B B^T)^-1 (K, d, d).
    """
    k, d = m.shape
    Binv, logdet = _inv_tri(B)
    P = np.swapaxes(Binv, 1, 2) @ Binv
    pm = np.einsum("kij,kj->ki", P, m)
    const = -0.5 * np.sum(pm * m, axis=1) - logdet - 0.5 * d * _LOG_2PI
    if with_velocity_block is None:
        quad = data.xx @ P.reshape(k, -1).T
    else:
        Q = with_velocity_block.copy()
        Q[:, :d, :d] += P
        quad = data.zz @ Q.reshape(k, -1).T
    return const - 0.5 * quad + data.xi @ pm.T, P


def _position_grads(G: np.ndarray, gx: np.ndarray, G0: np.ndarray, m, B, P):
    """Gradients wrt m and B of sum_n w_nk log N(xi_n | m_k, B_k B_k^T) from weighted sums.

    ``G = sum_n w xi xi^T`` (K, d, d), ``gx = sum_n w xi`` (K, d), ``G0 = sum_n w`` (K,).
    With the weighted scatter ``E = G - gx m^T - m gx^T + G0 m m^T``:
    d/dm = P (gx - G0 m) and d/dB = P E P B - G0 diag(1/B_ii) (through (4.36)).
    """
    mm = np.einsum("ki,kj->kij", m, m)
    gm_ = np.einsum("ki,kj->kij", gx, m)
    E = G - gm_ - np.swapaxes(gm_, 1, 2) + G0[:, None, None] * mm
    g_m = np.einsum("kij,kj->ki", P, gx - G0[:, None] * m)
    g_B = P @ E @ P @ B
    idx = np.arange(m.shape[1])
    g_B[:, idx, idx] -= G0[:, None] / B[:, idx, idx]
    return g_m, g_B


def likelihood_objective(
    theta, xi, xi_dot, n_components: int, margin: float = DEFAULT_MARGIN, *,
    _data: _Data | None = None,
) -> tuple[float, np.ndarray]:
    """Negative mean log-likelihood (4.17a) and its analytic gradient wrt theta.

    ``J = -1/N sum_n log sum_k pi_k N(xi_n | m_k, B_k B_k^T) N(xi_dot_n | A_k xi_n, C_k C_k^T)``,
    which equals (4.17a) for the joint GMM with ``mu_dx^k = A_k m_k``.  With
    responsibilities r_nk and weights w = -r/N, the weighted scatters
    ``G = sum_n w z z^T`` give every gradient in closed form: for the position
    part see :func:`_position_grads`; for the velocity part, with
    ``Lambda^-1 = (C C^T)^-1`` and ``E = G_vv - A G_xv - G_vx A^T + A G_xx A^T``,
    d/dA = Lambda^-1 (G_vx - A G_xx) and d/dC = Lambda^-1 E Lambda^-1 C - G0 diag(1/C_ii).

    Parameters
    ----------
    theta : array of shape (K * block_size(d),)
    xi, xi_dot : arrays of shape (N, d), positions relative to the attractor and velocities
    n_components : int
    margin : float
        Stability margin of the parameterisation.

    Returns
    -------
    value : float
    grad : array of shape (K * block_size(d),)
    """
    data = _Data(xi, xi_dot) if _data is None else _data
    n, d = data.n, data.d
    log_priors, m, B, R, S, C = _split(theta, n_components, d, margin)
    k = len(m)
    lp = _log_priors(log_priors)
    A = stable_matrix(R, S, margin)
    Cinv, logdet_c = _inv_tri(C)
    Li = np.swapaxes(Cinv, 1, 2) @ Cinv  # Lambda^-1
    LiA = Li @ A
    Qv = np.block([[np.swapaxes(A, 1, 2) @ LiA, -np.swapaxes(LiA, 1, 2)], [-LiA, Li]])
    logits, P = _position_logits(data, m, B, Qv)
    logits += lp - logdet_c - 0.5 * d * _LOG_2PI
    r, lse = _softmax_rows(logits)
    value = -float(np.mean(lse))
    w = r * (-1.0 / n)  # dJ / d(log-density term), (N, K)
    G = (w.T @ data.zz).reshape(k, 2 * d, 2 * d)
    gx = w.T @ data.xi
    G0 = w.sum(axis=0)
    g_p = G0 + np.exp(lp)  # the weights sum to -1
    g_m, g_B = _position_grads(G[:, :d, :d], gx, G0, m, B, P)
    Gxx, Gvx, Gvv = G[:, :d, :d], G[:, d:, :d], G[:, d:, d:]
    AGxx = A @ Gxx
    AGxv = A @ np.swapaxes(Gvx, 1, 2)
    E = Gvv - AGxv - np.swapaxes(AGxv, 1, 2) + AGxx @ np.swapaxes(A, 1, 2)
    g_A = Li @ (Gvx - AGxx)
    g_C = Li @ E @ Li @ C
    idx = np.arange(d)
    g_C[:, idx, idx] -= G0[:, None] / C[:, idx, idx]
    return value, pack_gradient(g_p, g_m, g_B, g_A, g_C, R, B, C)


def mse_objective(
    theta, xi, xi_dot, n_components: int, margin: float = DEFAULT_MARGIN, *,
    _data: _Data | None = None,
) -> tuple[float, np.ndarray]:
    """Mean squared velocity error of the SEDS (4.4) and its analytic gradient wrt theta.

    ``J = 1/N sum_n ||f(xi_n) - xi_dot_n||^2`` with ``f(xi) = sum_k h_k(xi) A_k xi``
    (4.4)-(4.5), ``h_k`` the position-GMM weights.  Lambda_k does not enter
    f, so the gradient wrt C_k is zero.

    Parameters and returns as :func:`likelihood_objective`.
    """
    data = _Data(xi, xi_dot) if _data is None else _data
    n, d = data.n, data.d
    log_priors, m, B, R, S, C = _split(theta, n_components, d, margin)
    k = len(m)
    lp = _log_priors(log_priors)
    A = stable_matrix(R, S, margin)
    logits, P = _position_logits(data, m, B)
    h, _ = _softmax_rows(logits + lp)  # (N, K)
    axi = (data.xi @ A.reshape(k * d, d).T).reshape(n, k, d)  # A_k xi_n
    f = np.einsum("nk,nkd->nd", h, axi)
    res = f - data.xi_dot
    value = float(np.mean(np.sum(res * res, axis=1)))
    gf = res * (2.0 / n)  # dJ/df_n
    gfx = (gf[:, :, None] * data.xi[:, None, :]).reshape(n, d * d)  # gf_n xi_n^T
    g_A = (h.T @ gfx).reshape(k, d, d)
    c = gfx @ A.reshape(k, d * d).T  # gf_n^T A_k xi_n, (N, K)
    om = h * (c - np.sum(h * c, axis=1, keepdims=True))  # dJ / d(logit)
    G = (om.T @ data.xx).reshape(k, d, d)
    gx = om.T @ data.xi
    G0 = om.sum(axis=0)
    g_p = G0 - np.exp(lp) * G0.sum()
    g_m, g_B = _position_grads(G, gx, G0, m, B, P)
    return value, pack_gradient(g_p, g_m, g_B, g_A, np.zeros_like(C), R, B, C)


def objective_function(objective: str) -> Callable[..., tuple[float, np.ndarray]]:
    """The objective named ``objective`` (one of :data:`OBJECTIVES`).

    Raises
    ------
    ValueError
        For an unknown name.
    """
    if objective == "likelihood":
        return likelihood_objective
    if objective == "mse":
        return mse_objective
    raise ValueError(f"unknown objective {objective!r}; choose one of {OBJECTIVES}")
