"""Initial GMM (k-means then EM, thesis 4.1.2): reproducibility, shapes, fit quality, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from seds_drake.training.gmm import fit_initial_gmm, validate_xy


def _two_clusters(n=200, seed=0):
    rng = np.random.default_rng(seed)
    centres = np.array([[-1.0, 0.0, 0.5, 0.0], [1.0, 1.0, -0.5, 0.2]])
    z = np.vstack([c + 0.1 * rng.normal(size=(n, 4)) for c in centres])
    return z[:, :2], z[:, 2:], centres


def test_shapes_and_valid_parameters():
    x, x_dot, _ = _two_clusters()
    gmm = fit_initial_gmm(x, x_dot, 3, random_state=0)
    assert gmm.n_components == 3
    assert gmm.priors.shape == (3,) and gmm.means.shape == (3, 4)
    assert gmm.covariances.shape == (3, 4, 4)
    assert gmm.priors.sum() == pytest.approx(1.0)
    for cov in gmm.covariances:
        np.testing.assert_allclose(cov, cov.T)
        assert np.linalg.eigvalsh(cov).min() > 0.0


def test_recovers_well_separated_clusters():
    x, x_dot, centres = _two_clusters()
    gmm = fit_initial_gmm(x, x_dot, 2, random_state=0)
    order = np.argsort(gmm.means[:, 0])
    np.testing.assert_allclose(gmm.means[order], centres, atol=0.03)
    np.testing.assert_allclose(gmm.priors, 0.5, atol=1e-6)
    # Sample covariance of each cluster (0.1^2 on the diagonal), independent of EM.
    np.testing.assert_allclose(gmm.covariances[order[0]], 0.01 * np.eye(4), atol=0.004)


def test_reproducible_with_random_state():
    rng = np.random.default_rng(3)
    x, x_dot = rng.normal(size=(80, 2)), rng.normal(size=(80, 2))
    a = fit_initial_gmm(x, x_dot, 4, random_state=7, max_iter=20)
    b = fit_initial_gmm(x, x_dot, 4, random_state=7, max_iter=20)
    np.testing.assert_array_equal(a.means, b.means)
    np.testing.assert_array_equal(a.covariances, b.covariances)
    c = fit_initial_gmm(x, x_dot, 4, random_state=8, max_iter=20)
    assert not np.allclose(np.sort(a.means[:, 0]), np.sort(c.means[:, 0]))
    g = fit_initial_gmm(x, x_dot, 4, random_state=np.random.default_rng(1), max_iter=20)
    assert g.n_components == 4


def test_bad_input():
    x, x_dot, _ = _two_clusters(n=5)
    with pytest.raises(ValueError, match="exceeds the number of samples"):
        fit_initial_gmm(x, x_dot, 11)
    for k, message in ((0, "must be >= 1"), (-1, "must be >= 1"), (2.5, "must be an integer")):
        with pytest.raises(ValueError, match=f"n_components {message}"):
            fit_initial_gmm(x, x_dot, k)
    bad = x.copy()
    bad[1, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        fit_initial_gmm(bad, x_dot, 2)
    with pytest.raises(ValueError, match="same shape"):
        validate_xy(x, x_dot[:, :1])
    with pytest.raises(ValueError, match="2-D"):
        validate_xy(x[:, 0], x_dot[:, 0])
