"""The default fits end by their convergence test, and their quality has independent bounds.

The bounds come from outside the fit being tested:

- the likelihood of the constrained model cannot beat scikit-learn's
  unconstrained GaussianMixture on the same (scaled) data by more than
  round-off -- every SEDS mixture is a GMM, and EM from the same k-means
  start finds a mixture at least as likely in practice (on the synthetic set
  the gap is large: the stability constraint costs likelihood);
- the fit must predict the velocities better than its feasible start, the
  stable least-squares regressions of
  :func:`seds_drake.training.initialisation.feasible_start`, which is
  computed by a different method (FISTA on the velocity error) before EM
  runs;
- at K = 35 the objective must beat the one the earlier default, 1000 IPOPT
  iterations on the same program, ended at (-1.017 in the program's units).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from sklearn.mixture import GaussianMixture

from seds_drake.ds.seds import SEDS
from seds_drake.training import EigenvalueBounds, data_scales

THESIS_BOUNDS = EigenvalueBounds.from_alpha(1e-3).as_tuple()


@pytest.fixture(scope="module")
def synthetic():
    from seds_drake.data import preprocess, synthetic_reaching

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # dropped-sample notices of preprocessing
        return preprocess(synthetic_reaching())


def _fit(ds, k):
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # no early stop, no MSE blow-up
        return SEDS(n_components=k, eigenvalue_bounds=THESIS_BOUNDS).fit(ds.x, ds.x_dot)


def _unconstrained_nll(ds, k) -> float:
    """scikit-learn's mean negative log-likelihood on the data scaled as the program scales them."""
    sx, sv = data_scales(ds.x, ds.x_dot)
    z = np.hstack([ds.x / sx, ds.x_dot / sv])
    return -GaussianMixture(n_components=k, covariance_type="full", random_state=0).fit(z).score(z)


def _velocity_mse(model, ds) -> float:
    return float(np.mean(np.sum((model.predict(ds.x) - ds.x_dot) ** 2, axis=1)))


def test_k10_default_fit_converges_and_predicts_better_than_its_start(synthetic):
    model = _fit(synthetic, 10)
    info = model.fit_info_
    assert info.status == "solved" and info.converged and info.solver == "em"
    assert info.restarts[0].solver == "em" and info.restarts[0].fallback is None
    assert info.iterations < 1000
    mse = _velocity_mse(model, synthetic)
    np.testing.assert_allclose(info.mse, mse, rtol=1e-9)
    assert mse < info.initial_mse
    assert info.objective >= _unconstrained_nll(synthetic, 10)
    assert 0 < info.kkt_error < 0.05
    lam = np.linalg.eigvalsh(model.covariances_[:, :3, :3])
    assert lam.min() >= THESIS_BOUNDS[0] * (1 - 1e-9) and lam.max() <= THESIS_BOUNDS[1] * (1 + 1e-9)
    assert model.stability_margin() < 0


def test_k35_default_fit_converges_with_a_better_likelihood_than_before(synthetic):
    model = _fit(synthetic, 35)
    info = model.fit_info_
    assert info.status == "solved" and info.converged
    assert _unconstrained_nll(synthetic, 35) <= info.objective < -1.2
    mse = _velocity_mse(model, synthetic)
    assert mse < info.initial_mse and mse < 0.003
