"""Initial Gaussian mixture on joint (x, x_dot) data: k-means, then EM (thesis 4.1.2)."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from seds_drake.core.validation import as_int, as_number, as_samples


@dataclass(frozen=True)
class GaussianMixtureParams:
    """Parameters of a GMM on the joint space z = (x, x_dot).

    Attributes
    ----------
    priors : array of shape (K,)
    means : array of shape (K, 2d)
    covariances : array of shape (K, 2d, 2d)
    """

    priors: np.ndarray
    means: np.ndarray
    covariances: np.ndarray

    @property
    def n_components(self) -> int:
        return len(self.priors)


def validate_xy(x, x_dot) -> tuple[np.ndarray, np.ndarray]:
    """Check training pairs: both (N, d), same shape, real, finite. Returns float arrays."""
    x = as_samples(x, "x")
    x_dot = as_samples(x_dot, "x_dot")
    if x.shape != x_dot.shape:
        raise ValueError(f"x {x.shape} and x_dot {x_dot.shape} must have the same shape")
    return x, x_dot


def fit_initial_gmm(
    x,
    x_dot,
    n_components: int,
    *,
    random_state: int | np.random.Generator | None = 0,
    reg_covar: float = 1e-6,
    max_iter: int = 200,
) -> GaussianMixtureParams:
    """k-means then EM on the joint data (x, x_dot), as the initial guess of SEDS.

    Parameters
    ----------
    x, x_dot : arrays of shape (N, d)
    n_components : int
        Number of Gaussians K, 1 <= K <= N.
    random_state : int, Generator or None
        Seeds k-means and EM; equal seeds give equal mixtures.
    reg_covar : float
        Added to the covariance diagonals by EM (data units squared).

    Returns
    -------
    GaussianMixtureParams with joint means (K, 2d) and covariances (K, 2d, 2d).
    """
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.mixture import GaussianMixture

    x, x_dot = validate_xy(x, x_dot)
    n = len(x)
    n_components = as_int(n_components, "n_components", minimum=1)
    reg_covar = as_number(reg_covar, "reg_covar", minimum=0.0)
    max_iter = as_int(max_iter, "max_iter", minimum=1)
    if n_components > n:
        raise ValueError(f"n_components={n_components} exceeds the number of samples ({n})")
    if isinstance(random_state, np.random.Generator):
        random_state = int(random_state.integers(2**31 - 1))
    z = np.hstack([x, x_dot])
    gm = GaussianMixture(
        n_components=n_components,
        covariance_type="full",
        init_params="kmeans",
        reg_covar=reg_covar,
        max_iter=max_iter,
        random_state=random_state,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        gm.fit(z)
    return GaussianMixtureParams(
        priors=np.asarray(gm.weights_, dtype=float),
        means=np.asarray(gm.means_, dtype=float),
        covariances=np.asarray(gm.covariances_, dtype=float),
    )
