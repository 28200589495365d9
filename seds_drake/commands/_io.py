"""Where the commands write: output paths checked before any work, and a safe place after a late
write error.

:func:`check_writable` runs first in every command that writes files, so an
unwritable ``--out`` costs nothing: :class:`UnwritableOutput` is raised
before data is loaded or a model trained, and ``seds-drake`` prints it as
one line and exits with status 2.

:class:`Outputs` writes a command's files.  If a write still fails later
(the disk filled up, the folder went away), the file is written to a fresh
folder in the temporary directory instead, the command carries on with its
other files, and when the ``with`` block ends :class:`SavedElsewhere` says
which file went where (one line, exit status 2).
"""

from __future__ import annotations

import errno
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any


class UnwritableOutput(OSError):
    """An output path cannot be written; raised before any work starts."""


class SavedElsewhere(OSError):
    """Some outputs could not be written where asked and were saved in the temporary folder."""


def _reason(err: OSError) -> str:
    return err.strerror or str(err)


def _probe_folder(folder: Path) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise NotADirectoryError(
            errno.ENOTDIR, f"{folder} or one of its parents is a file, not a folder"
        ) from None
    with tempfile.TemporaryFile(dir=folder):
        pass


def check_writable(*paths: str | os.PathLike | None, folder: bool = False) -> None:
    """Make sure every path can be written, creating missing parent folders.

    Parameters
    ----------
    *paths : path or None
        Files to be written (or folders, with ``folder=True``); None is skipped.
    folder : bool
        The paths are folders that files will be written into.

    Raises
    ------
    UnwritableOutput
        Naming the first path that cannot be written and why.
    """
    for p in paths:
        if p is None:
            continue
        path = Path(p)
        try:
            if folder:
                _probe_folder(path)
                continue
            if path.is_dir():
                raise IsADirectoryError(errno.EISDIR, "it is a folder, not a file", str(path))
            _probe_folder(path.parent)
            if path.exists():
                if not path.is_file():
                    # A FIFO, a device or a socket: opening it could block or never end.
                    raise OSError(errno.EINVAL, "it is not a regular file", str(path))
                if not os.access(path, os.W_OK):
                    raise PermissionError(errno.EACCES, "permission denied", str(path))
        except OSError as err:
            what = "folder" if folder else "file"
            raise UnwritableOutput(f"cannot write the output {what} {path}: {_reason(err)}") \
                from None


class Outputs:
    """Writes a command's output files, keeping each one safe if its write fails.

    Use as a context manager around the writes (re-entrant: a helper can
    open its own ``with outputs:`` inside the command's)::

        with Outputs() as outputs:
            path = outputs.save(args.out, model.save)

    Attributes
    ----------
    moved : list of (Path, Path, str)
        (asked path, fallback path, reason) of each write that failed.
    """

    def __init__(self) -> None:
        self.moved: list[tuple[Path, Path, str]] = []
        self._fallback_dir: Path | None = None
        self._depth = 0

    def __enter__(self) -> Outputs:
        self._depth += 1
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self._depth -= 1
        if self._depth == 0 and exc_type is None and self.moved:
            where = "; ".join(f"{a} ({why}) saved as {b}" for a, b, why in self.moved)
            raise SavedElsewhere(f"could not write {where}")

    def save(self, path: str | os.PathLike, write: Callable[[Path], Any]) -> Path:
        """Call ``write(path)``; on an OSError call it again on a fallback path.

        Returns the path actually written.
        """
        path = Path(path)
        try:
            write(path)
            return path
        except OSError as err:
            if self._fallback_dir is None:
                self._fallback_dir = Path(tempfile.mkdtemp(prefix="seds-drake-"))
            fallback = self._fallback_dir / path.name
            write(fallback)
            self.moved.append((path, fallback, _reason(err)))
            return fallback

    def figure(self, fig, path: str | os.PathLike, **kwargs: Any) -> Path:
        """Save a Matplotlib figure as PNG (:func:`seds_drake.reporting.plotting.save_figure`)."""
        from seds_drake.reporting.plotting import save_figure

        return self.save(path, lambda p: save_figure(fig, p, **kwargs))
