"""SEDS's derivatives along the flow by the numpy reference, for the tests."""

from __future__ import annotations

import numpy as np

from seds_drake.kernels.seds import derivatives_numpy


def seds_derivatives(model, X, order: int, s: float = 1.0) -> np.ndarray:
    """:func:`seds_drake.kernels.seds.derivatives_numpy` on a fitted model: (order, N, d)."""
    return derivatives_numpy(np.asarray(X, dtype=float), order, s, *model.kernel_arrays()[:5])
