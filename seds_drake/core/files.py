"""Atomic output files: written whole or not at all.

Every file a command writes (JSON, PNG, SVG, HTML, DOT, ``.npz``) goes
through :func:`atomic_output`: the bytes go to a temporary file in the same
folder, which is flushed, ``fsync``-ed and then renamed over the target.  A
full disk, a kill or an exception while writing leaves the old file whole and
no temporary file behind.

The new file gets the mode a plain ``open(path, "w")`` would give it (``0o666``
without the bits of the umask), not the ``0o600`` of :func:`tempfile.mkstemp`,
so overwriting a file never narrows who can read it.  An output path that is a
symbolic link is written through to the link's target; the link stays.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any


def _umask() -> int:
    """The process's umask (read from /proc where it can be, without changing it)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)  # pragma: no cover - platforms without /proc
    os.umask(mask)
    return mask


def output_mode() -> int:
    """The mode of a new output file: ``0o666`` less the umask's bits."""
    return 0o666 & ~_umask()


def target_of(path: str | os.PathLike) -> Path:
    """The file a write to ``path`` replaces: ``path`` itself, or the end of its symlink chain."""
    path = Path(path)
    return Path(os.path.realpath(path)) if path.is_symlink() else path


def _fsync_folder(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # pragma: no cover - folders that cannot be opened (other platforms)
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover - file systems without folder fsync
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike) -> Iterator[IO[bytes]]:
    """A binary file object whose bytes replace ``path`` when the ``with`` block ends cleanly.

    Parameters
    ----------
    path : path
        The file to write; missing parent folders are created.  A symbolic
        link is written through to its target.

    Yields
    ------
    file object
        Opened for binary writing on a temporary file beside the target.

    Raises
    ------
    OSError
        From the write, the ``fsync`` or the rename; the old file is then
        unchanged and the temporary file removed.
    """
    target = target_of(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, output_mode())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    _fsync_folder(target.parent)


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (:func:`atomic_output`); returns ``path``."""
    with atomic_output(path) as fh:
        fh.write(data)
    return Path(path)


def write_text(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (:func:`atomic_output`); returns ``path``."""
    return write_bytes(path, text.encode(encoding))


def write_with(path: str | os.PathLike, write: Callable[[IO[bytes]], Any]) -> Path:
    """Call ``write(file_object)`` on a temporary file that then replaces ``path`` atomically.

    For writers that take a file object, e.g. ``np.savez`` or Matplotlib's
    ``savefig`` (with ``format=`` given).
    """
    with atomic_output(path) as fh:
        write(fh)
    return Path(path)
