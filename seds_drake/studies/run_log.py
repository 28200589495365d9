"""A results file of independent runs: one JSON record per line, resumable, locked while written.

Each line of the file is one finished run, a JSON object whose ``"key"``
field says which run it is (everything that changes its result).  A study
that is stopped and started again reads the file back and skips the keys it
finds.  The file is read robustly:

- a last line cut by an interrupted write (no final newline, not a record)
  is ignored, and removed before anything is appended, so the next record
  is never glued onto it;
- lines that are not records (not JSON, or JSON that is not an object with
  a key, like ``{}``) are skipped with a :class:`RunLogWarning` naming the
  line number.

While a :class:`RunLog` is open it holds an exclusive ``fcntl.flock`` on the
file: a second process that opens the same file fails at once with
:class:`RunLogLocked` instead of waiting (a study can run for hours) or
writing duplicate records.  Every record is written with one ``write``
call, then flushed to disk (``fsync``), so a crash loses at most the run
that was being written.

If appending fails later (disk full, file removed or made read-only during
the run), the record goes to a fallback file in the temporary folder, a
:class:`RunLogWarning` names it, and so do all further records of that log.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from seds_drake.core.jsonio import dumps, restore_nonfinite, to_jsonable

try:  # POSIX only; elsewhere the file is used without a lock.
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None

#: The field of every record that identifies its run.
KEY_FIELD = "key"


class RunLogWarning(UserWarning):
    """A results file had a line that is not a record, or a record had to go elsewhere."""


class RunLogLocked(OSError):
    """Another process is writing to the results file."""


def plain(value: Any) -> Any:
    """``value`` as JSON types (:func:`seds_drake.core.jsonio.to_jsonable`).

    NumPy values, tuples, paths, dataclasses and Drake's config structs
    (which list their ``__fields__``) become JSON types, so a configuration
    can be part of a key; a non-finite float becomes ``"inf"``, ``"-inf"`` or
    ``"nan"``, which :func:`read_records` turns back into a float.
    """
    return to_jsonable(value)


def key_text(key: Any) -> str:
    """The canonical text of a run key (sorted JSON), equal for equal keys read or built."""
    return json.dumps(plain(key), sort_keys=True, separators=(",", ":"))


def array_digest(*arrays) -> str:
    """A SHA-256 hex digest of arrays' shapes and float64 values (for keys over data or models)."""
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a, dtype=float)
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _has_key(record: dict) -> bool:
    return isinstance(record.get(KEY_FIELD), dict)


def _encode(record: dict) -> bytes:
    # Valid JSON: non-finite floats are written as strings and read back as floats.
    return (dumps(record) + "\n").encode()


def _warn(message: str) -> None:
    warnings.warn(message, RunLogWarning, stacklevel=3)


def _parse(
    text: str, path: Path, is_record: Callable[[dict], bool]
) -> tuple[list[dict], int | None]:
    """Records of ``text`` and the number of its last line if that line is torn.

    A torn line has no newline and is not a record: a write that was cut off.
    """
    lines = text.split("\n")
    tail = lines.pop()  # "" when the text ends with a newline
    records = []
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        record = _record(line)
        if record is None or not is_record(record):
            _warn(f"{path}: line {number} is not a run record; skipped")
            continue
        records.append(record)
    torn = None
    if tail.strip():
        record = _record(tail)
        if record is not None and is_record(record):
            records.append(record)
        else:
            torn = len(lines) + 1
    return records, torn


def _record(line: str) -> dict | None:
    try:
        value = json.loads(line)
    except json.JSONDecodeError:
        return None
    return restore_nonfinite(value) if isinstance(value, dict) and value else None


def read_records(
    path: str | os.PathLike, is_record: Callable[[dict], bool] = _has_key
) -> list[dict]:
    """The records of a results file, in file order; a missing file gives [].

    Reads without taking the lock (a file being written gives the records
    written so far).

    Parameters
    ----------
    path : path
        The results file (JSON lines).
    is_record : callable(dict) -> bool
        Which JSON objects are records (default: those with a ``"key"``
        object); other lines are skipped with a :class:`RunLogWarning`.
    """
    path = Path(path)
    if not path.exists():
        return []
    records, torn = _parse(path.read_text(), path, is_record)
    if torn is not None:
        _warn(f"{path}: line {torn} was cut by an interrupted write; ignored")
    return records


class RunLog:
    """A results file opened for a run: locked, read back, repaired, appended to.

    Use as a context manager::

        with RunLog("study.jsonl") as log:
            if log.has(key): ...
            log.append({"key": key, ...})

    Parameters
    ----------
    path : path or None
        The results file (JSON lines); created with its folders if missing.
        None keeps the records in memory only.

    Attributes
    ----------
    path : Path or None
    records : list of dict
        The records read at opening and appended since, in file order.
    fallback : Path or None
        Where records go after appending to ``path`` failed.

    Raises
    ------
    RunLogLocked
        On opening, when another process holds the file.
    OSError
        On opening, when the file cannot be created or written.
    """

    def __init__(self, path: str | os.PathLike | None) -> None:
        self.path = None if path is None else Path(path)
        self.records: list[dict] = []
        self.fallback: Path | None = None
        self._by_key: dict[str, dict] = {}
        self._fd: int | None = None

    def __enter__(self) -> RunLog:
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def open(self) -> None:
        """Create and lock the file, read its records and cut a torn last line off."""
        if self.path is None:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_APPEND, 0o644)
        try:
            if fcntl is not None:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    raise RunLogLocked(
                        f"{self.path} is in use by another run; wait for it to finish or "
                        "write to another file"
                    ) from None
            data = _read_all(fd)
            records, torn = _parse(data.decode(errors="replace"), self.path, _has_key)
            if torn is not None:
                os.ftruncate(fd, data.rfind(b"\n") + 1)
                _warn(f"{self.path}: line {torn} was cut by an interrupted write; removed "
                      "(its run is done again)")
            elif data and not data.endswith(b"\n"):
                _write_all(fd, b"\n")  # a whole record without its newline: end it
        except BaseException:
            os.close(fd)
            raise
        self._fd = fd
        for record in records:
            self._remember(record)

    def close(self) -> None:
        """Release the lock and close the file."""
        if self._fd is not None:
            os.close(self._fd)  # closing the descriptor releases the flock
            self._fd = None

    def has(self, key: Any) -> bool:
        """Whether a record of ``key`` was read or appended."""
        return key_text(key) in self._by_key

    def get(self, key: Any) -> dict:
        """The record of ``key`` (the last one, if the file holds several)."""
        return self._by_key[key_text(key)]

    def append(self, record: dict) -> dict:
        """Write ``record`` (which has a ``"key"``) as one line; returns it as read back.

        The returned record is the JSON round trip of the given one, so a
        record computed now equals the same record read from the file later.
        """
        if not _has_key(record):
            raise ValueError(f"a record needs a {KEY_FIELD!r} object, got {record!r}")
        data = _encode(record)
        if self.path is not None:
            self._write(data)
        kept = restore_nonfinite(json.loads(data))
        self._remember(kept)
        return kept

    def _write(self, data: bytes) -> None:
        if self._fd is None:
            raise ValueError(f"{self.path} is not open; use RunLog as a context manager")
        if self.fallback is None:
            try:
                _write_all(self._fd, data)
                return
            except OSError as err:
                self.fallback = _fallback_path(self.path)
                _warn(f"could not append to {self.path} ({err.strerror or err}); this record "
                      f"and the next ones are saved in {self.fallback}")
        with open(self.fallback, "ab") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())

    def _remember(self, record: dict) -> None:
        self.records.append(record)
        self._by_key[key_text(record[KEY_FIELD])] = record


def _read_all(fd: int) -> bytes:
    os.lseek(fd, 0, os.SEEK_SET)
    chunks = []
    while chunk := os.read(fd, 1 << 20):
        chunks.append(chunk)
    return b"".join(chunks)


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        # One call writes a whole line on a local file; the loop only covers short writes.
        view = view[os.write(fd, view):]
    os.fsync(fd)


def _fallback_path(path: Path) -> Path:
    fd, name = tempfile.mkstemp(prefix=f"{path.stem}-", suffix=path.suffix or ".jsonl")
    os.close(fd)
    return Path(name)
