"""Data sets named by spec strings (the commands' ``--data``)."""

from __future__ import annotations

import numpy as np
import pytest

from seds_drake.data import load_training_data, preprocess, synthetic_reaching


def test_synthetic_spec_is_the_preprocessed_builtin_set():
    import warnings

    ds = load_training_data("synthetic")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        expected = preprocess(synthetic_reaching(0))
    np.testing.assert_array_equal(ds.x, expected.x)
    np.testing.assert_array_equal(ds.x_dot, expected.x_dot)


@pytest.mark.parametrize("spec", ["mnist", "lasa:", "lpvds:", "lasa"])
def test_unknown_spec(spec):
    with pytest.raises(ValueError, match="unknown data"):
        load_training_data(spec)
