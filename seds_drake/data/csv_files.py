"""Demonstrations from CSV files (``--data csv:PATH``).

A file's header names its columns, in any order:

==================  ========================================================
column              content
==================  ========================================================
``t``               time stamp, seconds (any origin; uneven steps are fine)
``x, y, z``         position in the data's units (``z`` absent: a 2-D set)
``qw,qx,qy,qz``     optional: orientation, a unit quaternion, scalar first
``demo``            optional: a demonstration id (any text)
==================  ========================================================

Without a ``demo`` column one file is one demonstration; with one, each id is
one, in the order the ids first appear.  A folder is read file by file, in
name order.  Example (``demo0.csv``)::

    t,x,y,z
    0.000,0.21,-0.58,0.16
    0.004,0.21,-0.58,0.16
    ...

Velocities are not read: they come from the time stamps
(:class:`~seds_drake.data.Demonstration`, and again after smoothing in
:func:`~seds_drake.data.preprocess`).  Quaternions are renormalised and their
signs made continuous along each demonstration.  A malformed file raises a
ValueError in one line naming the file, the row (the file's line) and the
column.
"""

from __future__ import annotations

import os

from seds_drake.data.demonstration import Demonstration
from seds_drake.data.tables import (
    QUATERNION_COLUMNS,
    csv_files,
    read_table,
    split_demos,
    unit_quaternions,
)

POSITION_COLUMNS = ("x", "y", "z")
_POSE_COLUMNS = ("t", *POSITION_COLUMNS, *QUATERNION_COLUMNS)


def _pose_column(name: str) -> str | None:
    if name in _POSE_COLUMNS:
        return None
    return f"unknown column; a pose table has {', '.join(_POSE_COLUMNS)} and optionally demo"


def load_csv(path: str | os.PathLike) -> list[Demonstration]:
    """Read demonstrations from a CSV file or a folder of them (see the module docstring).

    Parameters
    ----------
    path : path of a ``.csv`` file, or of a folder whose ``*.csv`` files are read.

    Returns
    -------
    list of Demonstration
        ``t`` (T,) s, ``x`` (T, 3) (or (T, 2) without ``z``) in the file's units,
        ``x_dot`` from the time stamps, ``q`` (T, 4) when the file has the
        quaternion columns, else None; named ``"<file>"`` or
        ``"<file> demo <id>"``.

    Raises
    ------
    FileNotFoundError
        For a missing file, or a folder without ``.csv`` files.
    ValueError
        In one line naming the file, the row and the column: see
        :func:`seds_drake.data.tables.read_table`; also for a missing ``t``,
        ``x`` or ``y`` column, only some of the quaternion columns, quaternions
        with a 2-D position, decreasing time stamps, fewer than 5 rows in a
        demonstration, or files of different dimensions.
    """
    demos: list[Demonstration] = []
    for file in csv_files(path):
        table = read_table(file, _pose_column)
        missing = [c for c in ("t", "x", "y") if c not in table.columns]
        if missing:
            raise ValueError(
                f"{file}: no column {', '.join(repr(c) for c in missing)} in the header "
                f"({', '.join(table.columns)}); a pose table has t, x, y, z"
            )
        pos = [c for c in POSITION_COLUMNS if c in table.columns]
        quat = [c for c in QUATERNION_COLUMNS if c in table.columns]
        if quat and len(quat) < 4:
            absent = [c for c in QUATERNION_COLUMNS if c not in quat]
            raise ValueError(f"{file}: the header has {', '.join(quat)} but not "
                             f"{', '.join(absent)}; an orientation needs all of qw, qx, qy, qz")
        if quat and len(pos) != 3:
            raise ValueError(f"{file}: orientations (qw, qx, qy, qz) need a 3-D position "
                             "(columns x, y, z)")
        if demos and len(pos) != demos[0].dim:
            raise ValueError(f"{file}: {len(pos)}-D positions, but {demos[0].name} has "
                             f"{demos[0].dim}-D ones")
        cols = [table.columns.index(c) for c in pos]
        for label, idx in split_demos(table):
            q = unit_quaternions(table, idx) if quat else None
            demos.append(Demonstration(t=table.column("t")[idx], x=table.values[idx][:, cols],
                                       q=q, name=label))
    return demos
