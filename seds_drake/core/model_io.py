"""Versioned model files: a NumPy ``.npz`` archive that never needs unpickling.

Layout of a file written by :func:`save_model`:

=================  ==========================================================
key                content
=================  ==========================================================
``__format__``     the string ``"seds-drake-model"``
``__kind__``       the model class, e.g. ``"SEDS"`` or ``"QuatDS"``
``__version__``    integer format version of that kind
``__meta__``       a JSON string (hyperparameters, training info, units)
anything else      a float or int array of the model (documented by the kind)
=================  ==========================================================

Files are read with ``allow_pickle=False`` and written atomically
(:func:`seds_drake.core.files.atomic_output`: a temporary file next to the
target, fsync-ed, then renamed, with the umask's mode; a symbolic link is
written through), so an interrupted save or a full disk never leaves a
half-written model in place of a good one.  Each model class
validates the arrays it gets back (shapes, symmetry, definiteness, finiteness,
stability); :func:`require_array` applies :mod:`seds_drake.core.validation`'s array
rule (real, finite, of a shape) to each.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from seds_drake.core.files import atomic_output
from seds_drake.core.jsonio import dumps, restore_nonfinite
from seds_drake.core.validation import as_array, as_int

FORMAT_TAG = "seds-drake-model"


def save_model(
    path: str | os.PathLike,
    kind: str,
    version: int,
    arrays: dict[str, np.ndarray],
    meta: dict[str, Any] | None = None,
) -> Path:
    """Write ``arrays`` and ``meta`` as a model file of ``kind``/``version``. Returns the path."""
    path = Path(path)
    if path.suffix != ".npz":
        raise ValueError(f"model files end in .npz, got {path.name!r}")
    reserved = {k for k in arrays if k.startswith("__")}
    if reserved:
        raise ValueError(f"array names starting with '__' are reserved: {sorted(reserved)}")
    payload: dict[str, np.ndarray] = {}
    for key, value in arrays.items():
        arr = np.asarray(value)
        if arr.dtype == object:
            raise ValueError(f"array {key!r} has dtype object; only numeric arrays are stored")
        payload[key] = arr
    payload["__format__"] = np.array(FORMAT_TAG)
    payload["__kind__"] = np.array(kind)
    payload["__version__"] = np.array(int(version))
    payload["__meta__"] = np.array(dumps(meta or {}, sort_keys=True))
    with atomic_output(path) as fh:
        np.savez(fh, **payload)
    return path


def load_model(
    path: str | os.PathLike, kind: str, supported_versions: set[int] | frozenset[int]
) -> tuple[int, dict[str, np.ndarray], dict[str, Any]]:
    """Read a model file and check its tag, kind and version.

    Returns ``(version, arrays, meta)``.  Raises ``FileNotFoundError`` for a
    missing file and ``ValueError`` naming the file and the problem for
    anything else (not a model file, another kind, unknown version,
    corrupted archive, pickled content).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no model file at {path}")
    with open(path, "rb") as fh:
        magic = fh.read(4)
    if magic.startswith(b"\x93NUM"):
        raise ValueError(f"{path} is a single .npy array, not a model file (an .npz archive)")
    if magic != b"PK\x03\x04":  # an .npz is a zip archive; anything else is not a model
        raise ValueError(f"{path} is not a readable model file: not an .npz archive (a model "
                         "file is what 'seds-drake train' or a model's save() writes)")
    try:
        loaded = np.load(path, allow_pickle=False)
    except (zipfile.BadZipFile, OSError, EOFError, ValueError, KeyError) as err:
        raise ValueError(
            f"{path} is not a readable model file ({type(err).__name__}: {err})"
        ) from err
    if not isinstance(loaded, np.lib.npyio.NpzFile):
        raise ValueError(f"{path} is a single .npy array, not a model file (an .npz archive)")
    try:
        with loaded as npz:
            data = {key: npz[key] for key in npz.files}
    except (zipfile.BadZipFile, OSError, EOFError, ValueError, KeyError) as err:
        raise ValueError(
            f"{path} is not a readable model file ({type(err).__name__}: {err})"
        ) from err
    for key in ("__format__", "__kind__", "__version__", "__meta__"):
        if key not in data:
            raise ValueError(f"{path} is not a seds-drake model file (missing {key})")
    if str(data["__format__"]) != FORMAT_TAG:
        raise ValueError(
            f"{path} is not a seds-drake model file (format tag {str(data['__format__'])!r})"
        )
    if str(data["__kind__"]) != kind:
        raise ValueError(f"{path} holds a {str(data['__kind__'])!r} model, not {kind!r}")
    stored = data["__version__"]
    try:
        version = as_int(stored.item() if stored.shape == () else stored, "format version")
    except ValueError as err:
        raise ValueError(f"{path}: {err}") from None
    if version not in supported_versions:
        readable = sorted(supported_versions)
        raise ValueError(
            f"{path} is {kind} format version {version}; this release reads {readable}"
        )
    try:
        meta = json.loads(str(data["__meta__"]))
    except json.JSONDecodeError as err:
        raise ValueError(f"{path} has corrupted metadata ({err})") from err
    if not isinstance(meta, dict):
        raise ValueError(f"{path}: metadata must be a JSON object, got {json.dumps(meta)}")
    arrays = {k: v for k, v in data.items() if not k.startswith("__")}
    # Non-finite floats are stored as "inf"/"-inf"/"nan" (seds_drake.core.jsonio); older
    # files may hold the tokens Infinity/NaN, which json.loads reads as floats too.
    return version, arrays, restore_nonfinite(meta)


def require_array(
    arrays: dict[str, np.ndarray], key: str, shape: tuple[int | None, ...], path: str | os.PathLike
) -> np.ndarray:
    """Fetch ``arrays[key]`` as real finite floats of the given shape (None matches any size).

    Complex arrays are rejected, not cast; the message names the file and the array.
    """
    if key not in arrays:
        raise ValueError(f"{path}: missing array {key!r}")
    arr = np.asarray(arrays[key])
    if not np.issubdtype(arr.dtype, np.number):
        raise ValueError(f"{path}: array {key!r} is not numeric (dtype {arr.dtype})")
    return as_array(arr, f"{path}: array {key!r}", shape)
