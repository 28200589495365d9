"""Reading demonstration tables (CSV) with errors that name the file, the row and the column.

The shared part of :mod:`seds_drake.data.csv_files` (poses) and
:mod:`seds_drake.data.joints` (joint logs): a header row names the columns,
every later row holds one number per column (an optional ``demo`` column holds
an id, any text); rows are counted as the file's lines, the header included
(row 1 is the header when no comment lines precede it), so a row number is the
line an editor shows.  Blank lines and lines starting with ``#`` are skipped.
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from seds_drake.core import quaternion as Q
from seds_drake.data.demonstration import MIN_SAMPLES

DEMO_COLUMN = "demo"
"""Name of the optional column that says which demonstration a row belongs to."""

QUATERNION_COLUMNS = ("qw", "qx", "qy", "qz")
"""Orientation columns of a pose table: a unit quaternion, scalar first."""


@dataclass(frozen=True)
class Table:
    """A parsed CSV table.

    Attributes
    ----------
    path : Path
    columns : tuple of str
        The header's column names (without the demo column).
    values : array of shape (R, C)
        The numbers, one row per data row, columns in the order of ``columns``.
    rows : int array of shape (R,)
        The file row (line number, from 1) of each data row.
    demo : list of str or None
        The demo id of each data row, when the file has a ``demo`` column.
    """

    path: Path
    columns: tuple[str, ...]
    values: np.ndarray
    rows: np.ndarray
    demo: list[str] | None

    def column(self, name: str) -> np.ndarray:
        """The values of one column, (R,)."""
        return self.values[:, self.columns.index(name)]

    def where(self, row: int, column: str) -> str:
        """``"<file>: row <n>, column '<name>'"`` for a message."""
        return f"{self.path}: row {row}, column {column!r}"


def read_table(path: str | os.PathLike, allowed) -> Table:
    """Read a CSV file whose header names only columns that ``allowed(name)`` accepts.

    Parameters
    ----------
    path : path of the CSV file.
    allowed : callable (str) -> str or None
        Returns None for a valid column name, else the reason it is not (for
        the message).

    Raises
    ------
    FileNotFoundError
        If there is no file.
    ValueError
        In one line naming the file (and the row and column where there is
        one): no header, an unknown or repeated column, a row with too few or
        too many cells, a cell that is not a finite number, no data rows.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"demonstration file not found: {path}")
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            lines = list(csv.reader(fh))
    except (UnicodeDecodeError, csv.Error) as err:
        raise ValueError(f"{path} is not a readable CSV text file ({err})") from None
    header = None
    values: list[list[float]] = []
    rows: list[int] = []
    ids: list[str] = []
    for number, cells in enumerate(lines, start=1):
        if not cells or all(not c.strip() for c in cells) or cells[0].lstrip().startswith("#"):
            continue
        cells = [c.strip() for c in cells]
        if header is None:
            header = _header(path, number, cells, allowed)
            demo_at = header.index(DEMO_COLUMN) if DEMO_COLUMN in header else None
            continue
        if len(cells) != len(header):
            raise ValueError(
                f"{path}: row {number} has {len(cells)} cells, the header names {len(header)} "
                f"columns ({', '.join(header)})"
            )
        row = []
        for k, (name, cell) in enumerate(zip(header, cells, strict=True)):
            if k == demo_at:
                if not cell:
                    raise ValueError(f"{path}: row {number}, column {name!r} is empty")
                ids.append(cell)
                continue
            try:
                value = float(cell)
            except ValueError:
                raise ValueError(
                    f"{path}: row {number}, column {name!r}: {cell!r} is not a number"
                ) from None
            if not math.isfinite(value):
                raise ValueError(f"{path}: row {number}, column {name!r}: {cell!r} is not finite")
            row.append(value)
        values.append(row)
        rows.append(number)
    if header is None:
        raise ValueError(f"{path}: no header row (the first line must name the columns)")
    if not values:
        raise ValueError(f"{path}: no data rows after the header")
    columns = tuple(c for c in header if c != DEMO_COLUMN)
    return Table(path, columns, np.array(values, dtype=float), np.array(rows),
                 ids if DEMO_COLUMN in header else None)


def _header(path: Path, number: int, cells: list[str], allowed) -> list[str]:
    seen = set()
    for name in cells:
        if name in seen:
            raise ValueError(f"{path}: row {number}: column {name!r} appears twice in the header")
        seen.add(name)
        if name == DEMO_COLUMN:
            continue
        problem = allowed(name)
        if problem:
            raise ValueError(f"{path}: row {number}, column {name!r}: {problem}")
    return cells


def split_demos(table: Table) -> list[tuple[str, np.ndarray]]:
    """The data rows of each demonstration: ``(label, row indices)``, in order of appearance.

    Without a demo column the whole file is one demonstration, labelled by
    the file name; with one, each id is one, labelled ``"<file> demo <id>"``.
    Time stamps (column ``t``) must increase within a demonstration, and each
    must have at least :data:`MIN_SAMPLES` rows; a ValueError names the file,
    row and column otherwise.
    """
    if table.demo is None:
        groups = [(table.path.name, np.arange(len(table.values)))]
    else:
        order: dict[str, list[int]] = {}
        for i, name in enumerate(table.demo):
            order.setdefault(name, []).append(i)
        groups = [(f"{table.path.name} demo {name}", np.array(idx)) for name, idx in order.items()]
    t = table.column("t")
    for label, idx in groups:
        steps = np.diff(t[idx])
        bad = np.flatnonzero(~(steps > 0.0))
        if len(bad):
            i, j = idx[bad[0]], idx[bad[0] + 1]
            raise ValueError(
                f"{table.where(table.rows[j], 't')}: {float(t[j])!r} s does not follow "
                f"{float(t[i])!r} s of row {table.rows[i]} (time stamps must increase within "
                f"a demonstration; {label})"
            )
        if len(idx) < MIN_SAMPLES:
            raise ValueError(
                f"{table.path}: {label} has {len(idx)} rows; at least {MIN_SAMPLES} are needed"
            )
    return groups


def unit_quaternions(table: Table, idx: np.ndarray) -> np.ndarray:
    """The rows ``idx`` of the columns qw, qx, qy, qz normalised and made sign-continuous."""
    q = table.values[idx][:, [table.columns.index(c) for c in QUATERNION_COLUMNS]]
    norm = np.linalg.norm(q, axis=1)
    bad = np.flatnonzero(~(norm > 1e-6))
    if len(bad):
        raise ValueError(
            f"{table.where(table.rows[idx[bad[0]]], 'qw')}: the quaternion (qw, qx, qy, qz) "
            "has norm zero"
        )
    return Q.make_continuous(q / norm[:, None])


def csv_files(path: str | os.PathLike) -> list[Path]:
    """``[path]`` for a file, the folder's ``*.csv`` files sorted by name for a folder."""
    path = Path(path)
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix.lower() == ".csv" and p.is_file())
        if not files:
            raise FileNotFoundError(f"no .csv files in the folder {path}")
        return files
    if not path.is_file():
        raise FileNotFoundError(f"demonstration file or folder not found: {path}")
    return [path]
