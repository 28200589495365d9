"""Markdown tables of JSON values: column heads from key names, numbers to 4 significant digits.

The formatting shared by the renderers of the results page
(:mod:`seds_drake.reporting.renderers`): :func:`cell` formats one value,
:func:`table` and :func:`records_table` make markdown tables, and
:func:`generic_blocks` shows any JSON object as a key/value table plus one
table per list of rows.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

#: Key suffixes that name a unit, longest first: "wall_s" is shown as "wall [s]".
_UNITS: tuple[tuple[str, str], ...] = (
    ("_rad_per_s", "rad/s"),
    ("_pts_per_s", "pts/s"),
    ("_ms_per_eval", "ms/eval"),
    ("_m2_s2", "m²/s²"),
    ("_m_s", "m/s"),
    ("_us", "us"),
    ("_ms", "ms"),
    ("_s", "s"),
    ("_cm", "cm"),
    ("_mm", "mm"),
    ("_m", "m"),
    ("_deg", "deg"),
    ("_rad", "rad"),
)


def label(key: str) -> str:
    """A column head for a JSON key: underscores as spaces and a unit suffix in brackets."""
    text, unit = key, ""
    for suffix, name in _UNITS:
        if key.endswith(suffix) and len(key) > len(suffix):
            text, unit = key[: -len(suffix)], f" [{name}]"
            break
    return text.replace("_", " ").replace("real time", "real-time") + unit


def number(value: float, digits: int = 4) -> str:
    """``value`` to ``digits`` significant digits, exponents written short (``2.97e6``)."""
    if math.isnan(value):
        return "nan"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if value == 0:
        return "0"
    text = f"{value:.{digits}g}"
    if "e" in text:
        mantissa, exponent = text.split("e")
        text = f"{mantissa}e{int(exponent)}"
    return text


def is_scalar(value: Any) -> bool:
    return value is None or isinstance(value, (bool, int, float, str))


def is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def quantile(values: Sequence[float], q: float) -> float:
    """The q-quantile of ``values`` with linear interpolation (numpy's default)."""
    ordered = sorted(values)
    where = q * (len(ordered) - 1)
    low = math.floor(where)
    high = min(low + 1, len(ordered) - 1)
    return ordered[low] + (where - low) * (ordered[high] - ordered[low])


def _spread(values: Sequence[Any]) -> str:
    numbers = [float(v) for v in values if is_number(v)]
    if len(numbers) != len(values):
        return f"{len(values)} values"
    return (
        f"{len(values)} values: min {number(min(numbers))}, "
        f"median {number(quantile(numbers, 0.5))}, max {number(max(numbers))}"
    )


def cell(value: Any) -> str:
    """One table cell: numbers to 4 significant digits, None as "-", short lists joined."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return number(value)
    if isinstance(value, (list, tuple)):
        if len(value) <= 6 and all(is_scalar(v) for v in value):
            return " / ".join(cell(v) for v in value) if value else "-"
        return _spread(value)
    if isinstance(value, dict):
        if len(value) <= 4 and all(is_scalar(v) for v in value.values()):
            return "; ".join(f"{label(str(k))} {cell(v)}" for k, v in value.items())
        return f"{len(value)} entries"
    return str(value).replace("|", "\\|").replace("\n", " ")


def table(head: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A markdown table; columns whose cells are all numbers are right-aligned."""
    align = []
    for i in range(len(head)):
        column = [row[i] for row in rows if row[i] is not None]
        numeric = bool(column) and all(is_number(v) for v in column)
        align.append("---:" if numeric else "---")
    lines = [
        "| " + " | ".join(h.replace("|", "\\|") for h in head) + " |",
        "|" + "|".join(align) + "|",
    ]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


def _flat(row: dict) -> dict:
    """One level of nested dicts as "outer: inner" columns."""
    out: dict[str, Any] = {}
    for key, value in row.items():
        if isinstance(value, dict) and value and all(is_scalar(v) for v in value.values()):
            out.update({f"{key}: {k}": v for k, v in value.items()})
        else:
            out[key] = value
    return out


def _head(column: str, labels: dict[str, str]) -> str:
    if column in labels:
        return labels[column]
    if ": " in column:
        outer, inner = column.split(": ", 1)
        return f"{label(outer)}: {label(inner)}"
    return label(column)


def records_table(
    rows: Sequence[dict],
    labels: dict[str, str] | None = None,
    skip: Iterable[str] = (),
    lead: Sequence[str] = (),
) -> str:
    """Rows of dicts as a table, columns in first-seen order (``lead`` first), "-" where missing.

    Nested dicts of numbers become "outer: inner" columns; columns that hold
    only long lists or deeper structures are left out.
    """
    labels = labels or {}
    flat = [_flat(r) for r in rows]
    columns: list[str] = [c for c in lead if any(c in r for r in flat)]
    for r in flat:
        columns += [c for c in r if c not in columns and c not in skip]

    def shown(c):
        return any(
            is_scalar(v) or (isinstance(v, (list, tuple)) and len(v) <= 6)
            for v in (r.get(c) for r in flat if c in r)
        )

    columns = [c for c in columns if shown(c)]
    return table([_head(c, labels) for c in columns], [[r.get(c) for c in columns] for r in flat])


def key_values(pairs: Iterable[tuple[str, Any]]) -> str:
    """A two-column table of named values."""
    return table(["", "value"], [[name, value] for name, value in pairs])


def is_table(value: Any) -> bool:
    """A dict of row dicts whose values are scalars, short lists or dicts of scalars."""
    if not (isinstance(value, dict) and value):
        return False
    for row in value.values():
        if not isinstance(row, dict):
            return False
        for v in row.values():
            if isinstance(v, dict) and not all(is_scalar(x) for x in v.values()):
                return False
    return True


def generic_blocks(data: dict, first: str = "") -> list[str]:
    """Any JSON object as markdown: a key/value table of its values and one table per row list.

    Lists of dicts and dicts of row dicts become tables (the row name in the
    first column, headed ``first``); other nested values are named by their
    dotted path.
    """
    pairs: list[tuple[str, Any]] = []
    tables: list[tuple[str, str]] = []

    def walk(path: str, value: Any) -> None:
        if isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            tables.append((path, records_table(value)))
        elif is_table(value) and len(value) > 1:
            rows = [{first or " ": name, **row} for name, row in value.items()]
            tables.append((path, records_table(rows, labels={first or " ": first})))
        elif isinstance(value, dict) and value:
            for key, inner in value.items():
                walk(f"{path}.{key}" if path else str(key), inner)
        else:
            pairs.append((f"`{path}`", value))

    walk("", data)
    blocks = [key_values(pairs)] if pairs else []
    for path, text in tables:
        blocks.append(f"`{path}`:\n\n{text}" if path else text)
    return blocks
