"""How a model goes to a study's worker processes: as the bytes of its model file.

Drake diagrams and fitted models are not shipped to workers as Python objects:
a task carries a :class:`ModelFile` (picklable, loadable anywhere), each worker
loads it once (:func:`load_model`), and a run's key names the model by
:func:`model_digest`.
"""

from __future__ import annotations

import functools
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from seds_drake.studies.run_log import array_digest


@dataclass(frozen=True)
class ModelFile:
    """A SEDS or QuatDS model as the bytes of its model file: picklable, loadable anywhere.

    Attributes
    ----------
    kind : {"SEDS", "QuatDS"}
    data : bytes
        The ``.npz`` model file (:mod:`seds_drake.core.model_io`).
    digest : str
        SHA-256 of the model's arrays, for run keys.
    """

    kind: str
    data: bytes
    digest: str

    @classmethod
    def of(cls, model) -> ModelFile | None:
        """The file of a fitted model (None for None)."""
        if model is None:
            return None
        with tempfile.TemporaryDirectory() as folder:
            path = Path(model.save(Path(folder) / "model.npz"))
            data = path.read_bytes()
            with np.load(path, allow_pickle=False) as npz:
                arrays = [npz[k] for k in sorted(npz.files) if not k.startswith("__")]
        # The digest covers the numbers only: the file also holds training times.  A SEDS
        # model's gating temperature is a number of its flow (the Gaussians alone do not
        # name it); at 1 it is left out, so the digests of earlier models stay as they were.
        beta = float(getattr(model, "temperature", 1.0))
        if beta != 1.0:
            arrays.append(np.array([beta]))
        return cls(type(model).__name__, data, array_digest(*arrays))




@functools.lru_cache(maxsize=4)
def load_model(model: ModelFile | None):
    """The model of ``model`` (loaded once per worker process; None for None)."""
    if model is None:
        return None
    if model.kind == "SEDS":
        from seds_drake.ds.seds import SEDS as cls
    elif model.kind == "QuatDS":
        from seds_drake.ds.quatds import QuatDS as cls
    else:
        raise ValueError(f"cannot run a {model.kind} model")
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "model.npz"
        path.write_bytes(model.data)
        return cls.load(path)



def model_digest(model: ModelFile | None) -> str | None:
    """The model's name in a run key: ``"<kind>:<digest>"`` (None for None)."""
    return None if model is None else f"{model.kind}:{model.digest}"
