"""The SEDS model file: what :meth:`SEDS.save <seds_drake.ds.seds.SEDS.save>` writes and
:meth:`SEDS.load <seds_drake.ds.seds.SEDS.load>` reads (kind "SEDS", version 2).

The container is :mod:`seds_drake.core.model_io`'s ``.npz``:

===============  ==================  ===================================
array            shape               content
===============  ==================  ===================================
``priors``       (K,)                positive, summing to 1
``means``        (K, 2d)             joint means (mu_xi, mu_xi_dot)
``covariances``  (K, 2d, 2d)         SPD joint covariances
``attractor``    (d,)                xi* in model coordinates
===============  ==================  ===================================

Optional arrays (version 2): ``start_region`` (2, d), the box of the
demonstrations' start points in model coordinates (row 0 the lower, row 1
the upper corner), and ``data_attractor`` (d,), the attractor in the data's
own frame.

``meta`` (JSON) holds ``params`` (the hyperparameters), ``fit_info``
(:meth:`TrainingInfo.to_dict`) and ``units`` (the data's length unit, "m",
"cm" or "mm"; null when unknown).  The optional entries come from
``units_``, ``start_region_`` and ``data_attractor_``
(:func:`seds_drake.data.record_task`); version 1 files lack them and load
with None.  ``A_`` and ``b_`` are derived on load, so a file cannot hold an
inconsistent pair.
"""

from __future__ import annotations

import os
from typing import Any

from seds_drake.core.jsonio import to_jsonable
from seds_drake.core.model_io import load_model, require_array, save_model
from seds_drake.core.validation import require_bounded_flow
from seds_drake.training.bounds import EigenvalueBounds
from seds_drake.training.fit import FitSettings
from seds_drake.training.info import TrainingInfo

__all__ = ["KIND", "READABLE_VERSIONS", "VERSION", "read_seds_file", "write_seds_file"]

KIND = "SEDS"
VERSION = 2  # 2: optional units (meta), start_region and data_attractor (arrays)
READABLE_VERSIONS = frozenset({1, 2})
UNITS = ("m", "cm", "mm")


def write_seds_file(model: Any, path: str | os.PathLike) -> os.PathLike:
    """Write a fitted SEDS ``model`` to the model file ``path``; returns the path written."""
    params = model.get_params()
    if isinstance(params["eigenvalue_bounds"], EigenvalueBounds):
        params["eigenvalue_bounds"] = params["eigenvalue_bounds"].as_tuple()
    info = getattr(model, "fit_info_", None)
    meta = {
        "params": to_jsonable(params, fallback=str),
        "fit_info": None if info is None else info.to_dict(),
        "dim": int(model.n_features_in_),
        "n_components": int(model.priors_.shape[0]),
        "units": getattr(model, "units_", None),
    }
    arrays = {
        "priors": model.priors_,
        "means": model.means_,
        "covariances": model.covariances_,
        "attractor": model.attractor_,
    }
    for key in ("start_region", "data_attractor"):
        if getattr(model, key + "_", None) is not None:
            arrays[key] = getattr(model, key + "_")
    return save_model(path, KIND, VERSION, arrays, meta)


def read_seds_file(cls: type, path: str | os.PathLike) -> Any:
    """A ``cls`` (SEDS) model read from ``path`` and validated (see :meth:`SEDS.load`)."""
    _, arrays, meta = load_model(path, KIND, READABLE_VERSIONS)
    priors = require_array(arrays, "priors", (None,), path)
    K = priors.shape[0]
    means = require_array(arrays, "means", (K, None), path)
    D = means.shape[1]
    if D == 0 or D % 2:
        raise ValueError(f"{path}: means have {D} columns; expected an even number 2d > 0")
    covariances = require_array(arrays, "covariances", (K, D, D), path)
    attractor = require_array(arrays, "attractor", (D // 2,), path)
    region = (require_array(arrays, "start_region", (2, D // 2), path)
              if "start_region" in arrays else None)
    data_attractor = (require_array(arrays, "data_attractor", (D // 2,), path)
                      if "data_attractor" in arrays else None)
    units = meta.get("units")
    if units is not None and units not in UNITS:
        raise ValueError(f"{path}: metadata 'units' must be m, cm or mm, got {units!r}")
    defaults = cls().get_params()
    params = meta.get("params", {})
    if not isinstance(params, dict) or set(params) - set(defaults):
        raise ValueError(f"{path}: metadata 'params' is malformed")
    if isinstance(params.get("eigenvalue_bounds"), list):
        params["eigenvalue_bounds"] = tuple(params["eigenvalue_bounds"])
    try:
        FitSettings(**params)
    except ValueError as err:
        raise ValueError(f"{path}: metadata 'params' is invalid: {err}") from None
    # A file without n_components keeps the default, as the constructor would.
    params = {"n_components": defaults["n_components"], **params}
    try:
        model = cls.from_gmm(priors, means, covariances, attractor, **params)
        model.require_stable()
        require_bounded_flow(model)  # finite and bounded over its data region
    except ValueError as err:
        raise ValueError(f"{path}: {err}") from None
    if meta.get("fit_info") is not None:
        try:
            model.fit_info_ = TrainingInfo.from_dict(meta["fit_info"])
        except (TypeError, ValueError) as err:
            raise ValueError(f"{path}: metadata 'fit_info' is malformed: {err}") from None
    model.units_, model.start_region_, model.data_attractor_ = units, region, data_attractor
    return model
