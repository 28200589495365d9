"""The one JSON converter and writer of the project: valid JSON, written atomically.

Rule for numbers that JSON cannot hold: a non-finite float is written as the
string ``"inf"``, ``"-inf"`` or ``"nan"`` (what ``str(float)`` gives).  JSON
has no infinity or NaN; Python's ``json`` would write the invalid tokens
``Infinity`` and ``NaN``, which strict parsers (browsers, ``jq``, other
languages) refuse, so every dump here uses ``allow_nan=False``.  Readers turn
the strings back into floats with :func:`restore_nonfinite` (the run log and
the results page do) or :func:`number` (one value).

:func:`to_jsonable` converts NumPy values, tuples, paths, dataclasses and
Drake's config structs, and an object with a ``json_value()`` method through it
(``ReachingConfig`` writes its typed switches by name);
:func:`write_json` writes the result through
:func:`seds_drake.core.files.atomic_output`.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from seds_drake.core.files import write_text

#: How a non-finite float is written, by its ``str``.
NONFINITE_STRINGS = ("inf", "-inf", "nan")


def _float(value: float) -> float | str:
    return value if math.isfinite(value) else str(value)


def to_jsonable(value: Any, fallback: Callable[[Any], Any] | None = None) -> Any:
    """``value`` as JSON types, non-finite floats as ``"inf"``, ``"-inf"`` or ``"nan"``.

    Parameters
    ----------
    value
        Any nesting of dicts (keys become strings), lists, tuples, NumPy
        arrays and scalars, paths, dataclasses and Drake config structs
        (which list their ``__fields__``; both become dicts of their fields),
        and objects with a ``json_value()`` method (converted through it).
    fallback : callable, optional
        Applied to any other object (e.g. ``str``); without it such an object
        raises ``TypeError``.

    Returns
    -------
    A value that ``json.dumps(..., allow_nan=False)`` accepts.
    """
    if isinstance(value, bool) or value is None or isinstance(value, (int, str)):
        return value
    if isinstance(value, float):
        return _float(value)
    if isinstance(value, dict):
        return {str(k): to_jsonable(v, fallback) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v, fallback) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist(), fallback)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return _float(float(value))
    if isinstance(value, np.generic):
        return to_jsonable(value.item(), fallback)
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    if callable(getattr(type(value), "json_value", None)):
        return to_jsonable(value.json_value(), fallback)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: to_jsonable(getattr(value, f.name), fallback)
                for f in dataclasses.fields(value)}
    fields = getattr(type(value), "__fields__", None)
    if isinstance(fields, tuple) and all(hasattr(f, "name") for f in fields):
        return {f.name: to_jsonable(getattr(value, f.name), fallback) for f in fields}
    if fallback is not None:
        return to_jsonable(fallback(value))
    raise TypeError(f"cannot write a {type(value).__name__} as JSON: {value!r}")


def dumps(value: Any, *, fallback: Callable[[Any], Any] | None = None, **kwargs: Any) -> str:
    """``json.dumps`` of :func:`to_jsonable` ``(value)``, always with ``allow_nan=False``."""
    return json.dumps(to_jsonable(value, fallback), allow_nan=False, **kwargs)


def layered_dumps(value: Any, indent: int, depth: int, sort_keys: bool = False) -> str:
    """JSON text of a JSON value (:func:`to_jsonable`'s output) indented for its first
    ``depth`` levels of nesting, every container below them on one line.

    ``json.dumps(..., indent=2)`` puts every number of a long array on a line of its own;
    a study's records (a list of dicts of short arrays) stay readable, and a few times
    smaller, with their fields one per line and each field's value on one.
    """

    def text(v: Any, level: int) -> str:
        if level >= depth or not isinstance(v, (dict, list)) or not v:
            return json.dumps(v, allow_nan=False, sort_keys=sort_keys)
        pad, end = " " * (indent * (level + 1)), " " * (indent * level)
        if isinstance(v, dict):
            items = sorted(v.items()) if sort_keys else v.items()
            body = [f"{pad}{json.dumps(k)}: {text(x, level + 1)}" for k, x in items]
            return "{\n" + ",\n".join(body) + "\n" + end + "}"
        return "[\n" + ",\n".join(pad + text(x, level + 1) for x in v) + "\n" + end + "]"

    return text(value, 0)


def write_json(
    path: str | os.PathLike,
    value: Any,
    *,
    indent: int | None = 2,
    sort_keys: bool = False,
    fallback: Callable[[Any], Any] | None = None,
    flat_below: int | None = None,
) -> Path:
    """Write ``value`` as JSON to ``path`` atomically; returns ``path``.

    Non-finite floats become strings (see the module's rule); a symbolic link
    is written through to its target; the file gets the umask's mode.  With
    ``flat_below`` (and an ``indent``) the containers nested deeper than that many
    levels are written on one line each (:func:`layered_dumps`).
    """
    if flat_below is not None and indent is not None:
        text = layered_dumps(to_jsonable(value, fallback), indent, int(flat_below), sort_keys)
    else:
        text = dumps(value, fallback=fallback, indent=indent, sort_keys=sort_keys)
    return write_text(path, text + "\n")


def _refuse_constant(name: str) -> float:
    raise ValueError(f"not valid JSON: {name}")


def loads_strict(text: str | bytes) -> Any:
    """Parse JSON as a strict parser does: ``NaN``, ``Infinity`` and ``-Infinity`` are errors."""
    return json.loads(text, parse_constant=_refuse_constant)


def number(value: Any) -> Any:
    """One value read back: ``"inf"``, ``"-inf"`` and ``"nan"`` as floats, anything else as is."""
    if isinstance(value, str) and value in NONFINITE_STRINGS:
        return float(value)
    return value


def restore_nonfinite(value: Any) -> Any:
    """``value`` read from JSON with every ``"inf"``/``"-inf"``/``"nan"`` string a float again."""
    if isinstance(value, dict):
        return {k: restore_nonfinite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [restore_nonfinite(v) for v in value]
    return number(value)
