"""Demonstrations from a NumPy ``.npz`` archive (``--data npz:PATH``).

One array set per demonstration, numbered from 0 without gaps:

=============  ===========  ================================================
array          shape        content
=============  ===========  ================================================
``t_<i>``      (T,)         time stamps of demonstration i, seconds
``x_<i>``      (T, d)       its positions, data units (d = 2 or 3)
``q_<i>``      (T, 4)       optional: orientations, unit quaternions (w, x, y, z)
=============  ===========  ================================================

A file with a single demonstration may use plain ``t``, ``x`` and ``q``.
Either every demonstration has ``q_<i>`` or none does.  Written, e.g., with::

    np.savez("demos.npz", **{f"t_{i}": t for i, t in enumerate(times)},
             **{f"x_{i}": x for i, x in enumerate(positions)})

Velocities come from the time stamps; quaternions are renormalised and made
sign-continuous.  A bad archive raises a ValueError naming the file, the array
and, for a non-finite entry, its row and column.
"""

from __future__ import annotations

import os
import re
import zipfile
from pathlib import Path

import numpy as np

from seds_drake.core import quaternion as Q
from seds_drake.data.demonstration import MIN_SAMPLES, Demonstration

_KEY = re.compile(r"^(t|x|q)(?:_(\d+))?$")


def load_npz(path: str | os.PathLike) -> list[Demonstration]:
    """Read demonstrations from an ``.npz`` archive (see the module docstring).

    Parameters
    ----------
    path : path of the ``.npz`` file.

    Returns
    -------
    list of Demonstration
        In index order, named ``"<file> #<i>"``; ``x_dot`` from the time stamps.

    Raises
    ------
    FileNotFoundError
        If there is no file.
    ValueError
        Naming the file and the array: an unknown array name, a missing
        ``t_<i>`` or ``x_<i>``, a gap in the numbering, ``q`` for only some
        demonstrations, a wrong shape, a non-finite entry (with its row and
        column), time stamps that do not increase (with the row).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"demonstration file not found: {path}")
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {key: npz[key] for key in npz.files}
    except (zipfile.BadZipFile, OSError, EOFError, ValueError, KeyError, AttributeError) as err:
        raise ValueError(f"{path} is not a readable .npz archive ({err})") from err
    sets: dict[int, dict[str, np.ndarray]] = {}
    plain = numbered = False
    for key, value in arrays.items():
        match = _KEY.match(key)
        if not match:
            raise ValueError(f"{path}: unknown array {key!r}; the names are t_<i>, x_<i> and "
                             "optionally q_<i> (or t, x, q for one demonstration)")
        plain |= match[2] is None
        numbered |= match[2] is not None
        sets.setdefault(int(match[2] or 0), {})[match[1]] = value
    if plain and numbered:
        raise ValueError(f"{path}: mixes plain (t, x) and numbered (t_0, x_0) array names")
    if not sets:
        raise ValueError(f"{path}: the archive holds no arrays")
    gaps = sorted(set(range(max(sets) + 1)) - set(sets))
    if gaps:
        raise ValueError(f"{path}: demonstrations are numbered to {max(sets)} but there is "
                         f"no t_{gaps[0]} / x_{gaps[0]}")
    with_q = [i for i in sets if "q" in sets[i]]
    if with_q and len(with_q) != len(sets):
        without = min(set(sets) - set(with_q))
        raise ValueError(f"{path}: q_{with_q[0]} is given but not q_{without}; either every "
                         "demonstration has an orientation or none has")
    demos = []
    for i in range(len(sets)):
        suffix = "" if plain else f"_{i}"
        parts = sets[i]
        for name in ("t", "x"):
            if name not in parts:
                raise ValueError(f"{path}: array {name}{suffix} is missing")
        t = _numbers(path, f"t{suffix}", parts["t"], 1)
        x = _numbers(path, f"x{suffix}", parts["x"], 2)
        if len(x) != len(t) or x.shape[1] not in (2, 3):
            raise ValueError(f"{path}: array x{suffix} has shape {x.shape}; expected "
                             f"({len(t)}, 3) or ({len(t)}, 2) to match t{suffix} {t.shape}")
        if len(t) < MIN_SAMPLES:
            raise ValueError(f"{path}: t{suffix} has {len(t)} samples; at least "
                             f"{MIN_SAMPLES} are needed")
        bad = np.flatnonzero(~(np.diff(t) > 0.0))
        if len(bad):
            j = int(bad[0]) + 1
            raise ValueError(f"{path}: array t{suffix}, row {j}: {float(t[j])!r} s does not follow "
                             f"{float(t[j - 1])!r} s (time stamps must increase)")
        q = None
        if "q" in parts:
            q = _numbers(path, f"q{suffix}", parts["q"], 2)
            if q.shape != (len(t), 4):
                raise ValueError(f"{path}: array q{suffix} has shape {q.shape}; expected "
                                 f"({len(t)}, 4)")
            norm = np.linalg.norm(q, axis=1)
            if not np.all(norm > 1e-6):
                j = int(np.flatnonzero(~(norm > 1e-6))[0])
                raise ValueError(f"{path}: array q{suffix}, row {j}: the quaternion has norm zero")
            q = Q.make_continuous(q / norm[:, None])
        demos.append(Demonstration(t=t, x=x, q=q, name=f"{path.name} #{i}"))
    dims = {d.dim for d in demos}
    if len(dims) > 1:
        raise ValueError(f"{path}: the demonstrations have different dimensions {sorted(dims)}")
    return demos


def _numbers(path: Path, name: str, value: np.ndarray, ndim: int) -> np.ndarray:
    """``value`` as finite floats of ``ndim`` dimensions; ValueError naming file/array/row/col."""
    arr = np.asarray(value)
    if not (np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)):
        raise ValueError(f"{path}: array {name} holds {arr.dtype} values, not real numbers")
    if arr.ndim != ndim:
        raise ValueError(f"{path}: array {name} has {arr.ndim} dimensions (shape {arr.shape}); "
                         f"expected {ndim}")
    arr = arr.astype(float)
    bad = np.argwhere(~np.isfinite(arr))
    if len(bad):
        where = f"row {bad[0][0]}" + (f", column {bad[0][1]}" if ndim == 2 else "")
        raise ValueError(f"{path}: array {name}, {where}: {arr[tuple(bad[0])]} is not finite")
    return arr
