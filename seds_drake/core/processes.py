"""Worker processes that end with their parent: Ctrl-C is the parent's, and a killed parent
takes its workers with it.

joblib's (loky's) worker processes outlive a parent killed with ``kill -9``
(they waited 48 s for work before they noticed), and each one gets the
terminal's Ctrl-C and prints its own traceback.  A function run in a worker
through :func:`in_worker_of` first calls :func:`end_with_parent` (once per
process): the worker ignores SIGINT (the parent stops its workers), and on
Linux the kernel kills it when its parent dies (``prctl(PR_SET_PDEATHSIG,
SIGKILL)``); elsewhere a daemon thread sees the parent gone within half a
second and exits.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Callable
from typing import Any

#: The parent this process ends with, once :func:`end_with_parent` set it up.
_WATCHED_PARENT: int | None = None


def end_with_parent(parent: int) -> None:
    """In a worker process of ``parent``: ignore Ctrl-C and end when ``parent`` ends.

    Does nothing in ``parent`` itself, in a process that ``parent`` did not
    start (a Dask worker, say), or a second time.
    """
    global _WATCHED_PARENT
    if _WATCHED_PARENT == parent or os.getpid() == parent or os.getppid() != parent:
        return
    _WATCHED_PARENT = parent
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and stops us
    if sys.platform.startswith("linux") and _kill_me_with_parent():
        if os.getppid() != parent:  # the parent died before the request took effect
            os._exit(1)
        return
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True,
                     name="seds-drake-parent-watch").start()


def in_worker_of(parent: int, fn: Callable, *args: Any) -> Any:
    """``fn(*args)`` after :func:`end_with_parent` (pass ``os.getpid()`` of the submitter)."""
    end_with_parent(parent)
    return fn(*args)


def _kill_me_with_parent() -> bool:
    """Ask Linux to SIGKILL this process when its parent ends (prctl PR_SET_PDEATHSIG)."""
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        pr_set_pdeathsig = 1
        return libc.prctl(pr_set_pdeathsig, int(signal.SIGKILL), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _watch_parent(parent: int, period: float = 0.5) -> None:
    import time

    while os.getppid() == parent:
        time.sleep(period)
    os._exit(1)
