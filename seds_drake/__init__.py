"""seds-drake: stable reaching motions learned from demonstrations, as Drake systems.

The learning core lives here (data, GMM, SEDS, QuatDS, training, metrics);
Drake adapters are in :mod:`seds_drake.systems` and wiring in
:mod:`seds_drake.diagrams`.  Heavy modules are imported lazily so that
``import seds_drake`` stays cheap.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_LAZY = {
    "SEDS": "seds_drake.ds.seds",
    "QuatDS": "seds_drake.ds.quatds",
    "Demonstration": "seds_drake.data",
    "Dataset": "seds_drake.data",
}

__all__ = sorted(_LAZY) + ["__version__"]


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'seds_drake' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)
