"""A results file of independent runs: one JSON record per line, resumable, locked while written.

The first line of the file is its header, :data:`HEADER`
(``{"format": "seds-drake-run-log", "version": 1}``), which marks it as a
run log.  Each further line is one finished run, a JSON object whose ``"key"``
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

Only a new path (or an empty file) or a run log is opened, and the check
comes before anything is read: a device (``/dev/full``, a terminal), a FIFO,
a folder, or a regular file that is not a run log (notes, a CSV) is refused
with :class:`NotARunLog`, and the file is left as it was.  A file without
the header whose every line is a run record (with a torn last line at most)
is a run log of an earlier version: it is read and appended to as it is.
:func:`check_run_log` runs the same check, for a command to call before any
work.

If appending fails later (disk full, file removed or made read-only during
the run), the record goes to a fallback file in the temporary folder, a
:class:`RunLogWarning` names it, and so do all further records of that log.
"""

from __future__ import annotations

import hashlib
import json
import os
import stat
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

#: The ``"format"`` and the ``"version"`` of :data:`HEADER`, the first line of a run log.
FORMAT, VERSION = "seds-drake-run-log", 1
HEADER = {"format": FORMAT, "version": VERSION}
_HEADER_LINE = (json.dumps(HEADER) + "\n").encode()

#: How much of a file is read to find its first line.
_FIRST_LINE_BYTES = 1 << 16


class RunLogWarning(UserWarning):
    """A results file had a line that is not a record, or a record had to go elsewhere."""


class RunLogLocked(OSError):
    """Another process is writing to the results file."""


class NotARunLog(ValueError):
    """A results path is not a new file or a run log; nothing of it was read or changed."""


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
    text: str, path: Path, is_record: Callable[[dict], bool], first: int = 1
) -> tuple[list[dict], int | None]:
    """Records of ``text`` and the number of its last line if that line is torn.

    A torn line has no newline and is not a record: a write that was cut off.
    ``first`` is the file's number of the first line of ``text``.
    """
    lines = text.split("\n")
    tail = lines.pop()  # "" when the text ends with a newline
    records = []
    for number, line in enumerate(lines, start=first):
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
            torn = len(lines) + first
    return records, torn


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a folder"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a regular file"


def _refuse(path: Path, why: str) -> NotARunLog:
    return NotARunLog(f"{path} is not a run log ({why}); give a new file or a run log "
                      "written by seds-drake")


def _check_kind(path: Path, mode: int) -> None:
    if not stat.S_ISREG(mode):
        raise _refuse(path, f"it is {_kind(mode)}")


def _header(line: bytes, path: Path) -> bool:
    """Whether ``line`` is a run-log header; NotARunLog for one of a later version."""
    try:
        value = json.loads(line)
    except (json.JSONDecodeError, UnicodeDecodeError):
        return False
    if not (isinstance(value, dict) and value.get("format") == FORMAT):
        return False
    version = value.get("version")
    if not (isinstance(version, int) and 1 <= version <= VERSION):
        raise NotARunLog(f"{path} is a run log of version {version!r}; this seds-drake reads "
                         f"version {VERSION}: use a newer seds-drake or a new file")
    return True


def _split(data: bytes, path: Path) -> tuple[bool, int]:
    """Whether ``data`` has the header, and the byte offset of its first record line.

    Raises NotARunLog when ``data`` is neither empty, nor a run log, nor an
    earlier version's log (every line a run record, a torn last line at most).
    """
    end = data.find(b"\n")
    first = data if end < 0 else data[:end]
    if _header(first, path):
        return True, len(data) if end < 0 else end + 1
    if not data:
        return False, 0
    lines = data.split(b"\n")
    tail = lines.pop()
    for number, line in enumerate(lines, start=1):
        if line.strip() and _record_or_none(line) is None:
            raise _refuse(path, f"no run-log header, and line {number} is not a run record")
    if not any(line.strip() for line in lines) and _record_or_none(tail) is None:
        raise _refuse(path, "no run-log header, and no run record")
    if tail.strip() and _record_or_none(tail) is None and not tail.lstrip().startswith(b"{"):
        raise _refuse(path, f"no run-log header, and line {len(lines) + 1} is not a run record")
    return False, 0


def _record_or_none(line: bytes) -> dict | None:
    try:
        record = _record(line.decode())
    except UnicodeDecodeError:
        return None
    return record if record is not None and _has_key(record) else None


def check_run_log(path: str | os.PathLike | None, option: str | None = None) -> None:
    """Refuse a results path that is not a new file or a run log, before any work.

    Parameters
    ----------
    path : path or None
        The results file; None and a missing path pass.
    option : str, optional
        The option that gave the path (e.g. ``"--runs"``), named in the error.

    Raises
    ------
    NotARunLog
        For a folder, a device, a FIFO or a socket (not opened), and for a
        regular file whose lines are not run records.
    """
    if path is None:
        return
    path = Path(path)
    try:
        try:
            _check_kind(path, os.stat(path).st_mode)
        except (FileNotFoundError, NotADirectoryError):
            return  # a new file (whether it can be made is the output checks' business)
        with open(path, "rb") as fh:
            if fh.read(1):
                fh.seek(0)
                _split(fh.read(), path)
    except NotARunLog as err:
        raise NotARunLog(f"{option} {err}" if option else str(err)) from None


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
    try:
        _check_kind(path, os.stat(path).st_mode)
    except FileNotFoundError:
        return []
    data = path.read_bytes()
    _, start = _split(data, path)
    first = data[:start].count(b"\n") + 1
    records, torn = _parse(data[start:].decode(errors="replace"), path, is_record, first)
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
    NotARunLog
        On opening, when the path is not a new file or a run log (see the
        module's notes); the file is not changed.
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
        try:  # refuse a device or a FIFO before opening it (which can block or have effects)
            _check_kind(self.path, os.stat(self.path).st_mode)
        except FileNotFoundError:
            pass
        flags = os.O_RDWR | os.O_CREAT | os.O_APPEND | os.O_NONBLOCK | os.O_CLOEXEC
        fd = os.open(self.path, flags, 0o644)
        try:
            _check_kind(self.path, os.fstat(fd).st_mode)  # the same file as the one checked
            if fcntl is not None:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    raise RunLogLocked(
                        f"{self.path} is in use by another run; wait for it to finish or "
                        "write to another file"
                    ) from None
            data = _read_all(fd)
            headed, start = _split(data, self.path)
            first = data[:start].count(b"\n") + 1
            records, torn = _parse(data[start:].decode(errors="replace"), self.path, _has_key,
                                   first)
            if not data:
                _write_all(fd, _HEADER_LINE)
            elif headed and start == len(data) and not data.endswith(b"\n"):
                _write_all(fd, b"\n")  # the header without its newline
            elif torn is not None:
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
    with os.fdopen(fd, "wb") as fh:
        fh.write(_HEADER_LINE)
    return Path(name)
