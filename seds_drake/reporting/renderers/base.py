"""What every renderer of the results page shares: the :class:`Section` it returns and small
helpers over a result's JSON (its settings line, its command's options, ratios)."""

from __future__ import annotations

import math
import shlex
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from seds_drake.core.provenance import PROVENANCE_KEYS
from seds_drake.reporting.result_tables import cell, is_number, is_scalar, label


@dataclass
class Section:
    """What a renderer makes of one result: a title, a sentence on what it measures, blocks."""

    title: str
    what: str
    blocks: list[str]


def settings_line(data: dict, skip: Iterable[str] = ()) -> str:
    """The top-level scalars of a result (its settings), as one line."""
    skip = set(skip) | set(PROVENANCE_KEYS) | {"topic"}
    items = [
        f"{label(k)} {cell(v)}"
        for k, v in data.items()
        if k not in skip
        and (is_scalar(v) or isinstance(v, list) and len(v) <= 6 and all(map(is_scalar, v)))
    ]
    return ("Settings: " + "; ".join(items) + ".") if items else ""


def non_empty(*items: str) -> list[str]:
    """The non-empty blocks of ``items``."""
    return [b for b in items if b]


def command_option(data: dict, name: str, default: str) -> str:
    """The value of ``--name`` in the result's command line, or ``default``."""
    try:
        words = shlex.split(str(data.get("command") or ""))
    except ValueError:
        return default
    for i, word in enumerate(words[:-1]):
        if word == name:
            return words[i + 1]
        if word.startswith(name + "="):
            return word.split("=", 1)[1]
    return default


def ratio_of(a: Any, b: Any) -> float | None:
    """``a / b`` when both are numbers and ``b`` is not 0, else None."""
    if is_number(a) and is_number(b) and b != 0:
        return a / b
    return None


def scaled(value: Any, factor: float) -> Any:
    """A number (or the numbers of a list) times ``factor``; anything else as is."""
    if is_number(value):
        return value * factor
    if isinstance(value, list):
        return [scaled(v, factor) for v in value]
    return value


def finite_time(value: Any) -> Any:
    """A finite number as is, anything else (infinite, missing) as None."""
    return value if is_number(value) and math.isfinite(value) else None


def in_order(names: Iterable[str], first: Sequence[str]) -> list[str]:
    """``names`` with those of ``first`` first, in that order."""
    names = list(names)
    return [n for n in first if n in names] + [n for n in names if n not in first]


#: The demo's summary lines in the order the demo makes them.
def and_list(parts: list[str]) -> str:
    """"a", "a and b", "a, b, and c"."""
    if len(parts) < 3:
        return " and ".join(parts)
    return ", ".join(parts[:-1]) + ", and " + parts[-1]
