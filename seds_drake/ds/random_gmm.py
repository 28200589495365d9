"""Random stable joint GMMs: test and benchmark models that satisfy SEDS's conditions (4.6).

:func:`random_stable_gmm` draws the arrays; :func:`seds_drake.ds.seds.random_stable_seds`
builds the SEDS model from them.
"""

from __future__ import annotations

import numpy as np

from seds_drake.core.validation import as_int, as_positive, as_vector

__all__ = ["random_stable_gmm"]


def random_stable_gmm(
    n_components: int,
    dim: int,
    rng: np.random.Generator | int | None = None,
    *,
    extent: float = 1.0,
    attractor=None,
    width: tuple[float, float] = (0.1, 0.4),
    contraction: tuple[float, float] = (0.5, 2.0),
    rotation: float = 1.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A random joint GMM whose SEDS model satisfies the stability conditions (4.6).

    For each Gaussian: ``mu_xi`` uniform in ``[-extent, extent]^d``;
    ``Sigma_xi,xi = R diag(lambda) R^T`` with standard deviations
    ``sqrt(lambda)`` uniform in ``width * extent``; a stable
    ``A_k = -(S_k + c_k I) + W_k`` with ``S_k`` SPD, ``c_k`` uniform in
    ``contraction`` and ``W_k`` skew (so ``A_k + A_k^T = -2 (S_k + c_k I)``);
    ``Sigma_xi_dot,xi = A_k Sigma_xi,xi``, ``Sigma_xi_dot,xi_dot =
    A_k Sigma_xi,xi A_k^T + Q_k`` with ``Q_k`` SPD (so the joint covariance
    is SPD by its Schur complement) and ``mu_xi_dot = A_k (mu_xi - xi*)``.

    Parameters
    ----------
    n_components : int
        K >= 1.
    dim : int
        d >= 1.
    rng : numpy Generator, int seed or None
    extent : float
        Half-width of the box holding the means.
    attractor : array of shape (d,), optional
        xi* (default zeros).
    width : (float, float)
        Range of the Gaussians' standard deviations, relative to ``extent``.
    contraction : (float, float)
        Range of ``c_k``, the guaranteed contraction rate (1/s).
    rotation : float
        Magnitude of the skew part ``W_k`` relative to ``c_k``.

    Returns
    -------
    priors (K,), means (K, 2d), covariances (K, 2d, 2d), attractor (d,)
        The arguments of :meth:`SEDS.from_gmm <seds_drake.ds.seds.SEDS.from_gmm>`.
    """
    K = as_int(n_components, "n_components", minimum=1)
    d = as_int(dim, "dim", minimum=1)
    as_positive(extent, "extent")
    for name, (low, high) in (("width", width), ("contraction", contraction)):
        if not as_positive(low, f"{name}[0]") <= as_positive(high, f"{name}[1]"):
            raise ValueError(f"{name} must be a range (low, high), low <= high, got {low, high}")
    rng = np.random.default_rng(rng)
    xs = np.zeros(d) if attractor is None else as_vector(attractor, d, "attractor")
    mu_x = rng.uniform(-extent, extent, size=(K, d))
    Q, _ = np.linalg.qr(rng.standard_normal((K, d, d)))
    std = rng.uniform(width[0], width[1], size=(K, d)) * extent
    s_xx = (Q * std[:, None, :] ** 2) @ Q.transpose(0, 2, 1)
    G = rng.standard_normal((K, d, d)) / np.sqrt(d)
    S = 0.5 * G @ G.transpose(0, 2, 1)
    c = rng.uniform(contraction[0], contraction[1], size=K)
    Wr = rng.standard_normal((K, d, d))
    W = 0.5 * rotation * c[:, None, None] * (Wr - Wr.transpose(0, 2, 1)) / np.sqrt(d)
    A = -(S + c[:, None, None] * np.eye(d)) + W
    s_vx = A @ s_xx
    noise = rng.standard_normal((K, d, d)) * (0.1 * extent * c[:, None, None])
    s_vv = A @ s_xx @ A.transpose(0, 2, 1) + noise @ noise.transpose(0, 2, 1)
    s_vv += (0.01 * extent * c[:, None, None]) ** 2 * np.eye(d)
    cov = np.block([[s_xx, s_vx.transpose(0, 2, 1)], [s_vx, s_vv]])
    cov = 0.5 * (cov + cov.transpose(0, 2, 1))
    mu_v = np.einsum("kij,kj->ki", A, mu_x - xs)
    priors = rng.dirichlet(np.full(K, 2.0))
    priors = np.maximum(priors, 1e-3)
    priors /= priors.sum()
    return priors, np.hstack([mu_x, mu_v]), cov, xs
