"""Where a result came from: command line, date and machine, stored in every JSON result.

Every command that writes a JSON result (``bench``, ``demo``, ``scenario``,
``steady-state``, ``random-starts``, ``sweep``, ``jerk-spikes``, ``study
jerk-map``, ``study overshoot``) adds :func:`provenance` to it, so that the results page
(:mod:`seds_drake.reporting.results`) can say for every table which command made it,
when, and on what machine.  A JSON result is written by
:func:`seds_drake.core.jsonio.write_json` (valid JSON, atomically); a run log
(``sweep``'s results) is appended record by record with the same converter.
"""

from __future__ import annotations

import os
import platform
import shlex
import sys
from collections.abc import Sequence
from datetime import datetime, timezone
from typing import Any

#: The keys :func:`provenance` adds to a result.
PROVENANCE_KEYS: tuple[str, ...] = ("command", "created", "machine")


def machine() -> dict[str, Any]:
    """The machine a result was measured on: core count, platform and Python version."""
    return {
        "cpu_count": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
    }


def provenance(argv: Sequence[str] | None = None) -> dict[str, Any]:
    """The fields every JSON result carries: ``command``, ``created`` and ``machine``.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after ``seds-drake`` (default: this process's
        ``sys.argv[1:]``).

    Returns
    -------
    dict
        ``command``: the command line as it could be typed again
        (``"seds-drake bench seds --json b.json"``); ``created``: the UTC
        time, ISO 8601 (``"2025-01-31T12:00:00Z"``); ``machine``:
        :func:`machine`.
    """
    args = list(sys.argv[1:] if argv is None else argv)
    return {
        "command": shlex.join(["seds-drake", *map(str, args)]),
        "created": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "machine": machine(),
    }
