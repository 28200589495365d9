"""The tangent-space mixture on S^3 that QuatDS's flow and its fit share (thesis 4.5).

Hamilton products for the inner loops, the identity's log and exp maps in the
body basis, the posteriors gamma_k (4.42) of a GMM in the tangent spaces at its
means, and the contraction certificate ``max_k ||I + dt A_k||_2``.  Inputs are
validated by the callers (:class:`seds_drake.ds.quatds.QuatDS` and
:func:`seds_drake.training.quatds.fit_quatds`).
"""

from __future__ import annotations

import numpy as np

from seds_drake.core import quaternion as Q


def left_matrix(p: np.ndarray) -> np.ndarray:
    """(4, 4) matrix L with ``L q = p o q`` (2.20)."""
    w, x, y, z = p
    return np.array([[w, -x, -y, -z], [x, w, -z, y], [y, z, w, -x], [z, -y, x, w]])


def _product_tensor() -> np.ndarray:
    """S with ``(a o b)_i = sum_jk S_ijk a_j b_k``, from (2.20) applied to basis quaternions."""
    eye = np.eye(4)
    return np.stack([Q.multiply(eye[j], eye) for j in range(4)], axis=1).transpose(2, 1, 0)


_S = _product_tensor()


def multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Unchecked Hamilton product (2.20) for the inner loops; inputs already validated."""
    return np.einsum("ijk,...j,...k->...i", _S, a, b)


def log_identity(e: np.ndarray) -> np.ndarray:
    """Body-basis ``log_1(e)`` (half rotation vector, (..., 3)) of unit quaternions, ``w >= 0``."""
    v = e[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    half = np.arctan2(s, e[..., :1])
    return v * np.where(s > 1e-12, half / np.maximum(s, 1e-300), 1.0)


def exp_identity(u: np.ndarray) -> np.ndarray:
    """``exp_1((0, u))`` for body-basis 3-vectors ``u`` (n, 3) -> (n, 4)."""
    n = np.linalg.norm(u, axis=-1, keepdims=True)
    sinc = np.where(n > 1e-8, np.sin(n) / np.maximum(n, 1e-300), 1.0 - n * n / 6.0)
    return np.concatenate([np.cos(n), sinc * u], axis=-1)


def contraction(mats: np.ndarray, dt: float) -> float:
    """``max_k ||I + dt A_k||_2``: below 1 the certificate of the module documentation holds."""
    return float(step_norms(mats, dt).max())


def step_norms(mats: np.ndarray, dt: float) -> np.ndarray:
    """``||I + dt A_k||_2`` of every component, shape (K,)."""
    return np.linalg.norm(np.eye(3) + dt * np.asarray(mats, dtype=float), 2, axis=(1, 2))


def posterior_factors(priors, means, covariances):
    """What the posteriors (4.42) reuse: inverse Cholesky factors, log normalisers, L(mu_k*)."""
    chol = np.linalg.cholesky(covariances)
    chol_inv = np.linalg.inv(chol)
    log_norm = (
        np.log(priors)
        - np.sum(np.log(np.diagonal(chol, axis1=1, axis2=2)), axis=1)
        - 1.5 * np.log(2.0 * np.pi)
    )
    conj_means_left = np.array([left_matrix(Q.conjugate(m)) for m in means])
    return chol_inv, log_norm, conj_means_left


def posteriors(qm: np.ndarray, chol_inv, log_norm, conj_means_left) -> np.ndarray:
    """gamma_k (4.42) of hemisphere-aligned orientations (n, 4) from :func:`posterior_factors`."""
    rel = np.einsum("kij,nj->nki", conj_means_left, qm)  # mu_k* o q, (n, K, 4)
    u = log_identity(
        rel * np.where(rel[..., :1] < 0.0, -1.0, 1.0)
    )  # log_{mu_k}(q), body basis
    z = np.einsum("kij,nkj->nki", chol_inv, u)
    log_p = log_norm[None] - 0.5 * np.sum(z * z, axis=2)
    log_p -= log_p.max(axis=1, keepdims=True)
    p = np.exp(log_p)
    return p / p.sum(axis=1, keepdims=True)


def mixture_posteriors(q: np.ndarray, priors, means, covariances) -> np.ndarray:
    """Mixing weights gamma_k (4.42) of a tangent-space GMM on S^3.

    Parameters
    ----------
    q : array of shape (n, 4)
        Unit quaternions in the hemisphere of the model's attractor.
    priors : array of shape (K,)
    means : array of shape (K, 4)
    covariances : array of shape (K, 3, 3)
        Covariances of ``log_{means_k}`` in the body basis at each mean.

    Returns
    -------
    array of shape (n, K)
    """
    return posteriors(q, *posterior_factors(priors, means, covariances))
