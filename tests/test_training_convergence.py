"""The default fits end by their convergence test, and are as good as the old 1000-iteration ones.

Before the constrained EM, every default fit (IPOPT) stopped at its
iteration limit; with the thesis's bounds on the synthetic set the K = 10
fit had training velocity MSE 0.0036 m^2/s^2 and the K = 35 fit ended with
objective -1.017 (the program's units), after repairing an iterate outside
the bounds.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from seds_drake.ds.seds import SEDS
from seds_drake.training import EigenvalueBounds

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


def test_k10_default_fit_converges_and_predicts_as_well_as_before(synthetic):
    model = _fit(synthetic, 10)
    info = model.fit_info_
    assert info["status"] == "solved" and info["converged"] and info["solver"] == "em"
    assert info["restarts"][0]["fallback"] is None
    assert info["iterations"] < 1000
    # measured: 0.00357 after 21 iterations, KKT error 0.002
    mse = np.mean(np.sum((model.predict(synthetic.x) - synthetic.x_dot) ** 2, axis=1))
    assert mse <= 0.0036
    assert 0 < info["kkt_error"] < 0.05
    lam = np.linalg.eigvalsh(model.covariances_[:, :3, :3])
    assert lam.min() >= THESIS_BOUNDS[0] * (1 - 1e-9) and lam.max() <= THESIS_BOUNDS[1] * (1 + 1e-9)
    assert model.stability_margin() < 0


def test_k35_default_fit_converges_with_a_better_likelihood_than_before(synthetic):
    model = _fit(synthetic, 35)
    info = model.fit_info_
    assert info["status"] == "solved" and info["converged"]
    # measured: -1.405 after 94 iterations (the old 1000 IPOPT iterations: -1.017)
    assert info["objective"] < -1.2
    mse = np.mean(np.sum((model.predict(synthetic.x) - synthetic.x_dot) ** 2, axis=1))
    assert mse < 0.003  # measured 0.00245 (the old fit: 0.00232)
    assert model.stability_margin() < 0
