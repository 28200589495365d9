"""The ``seds-drake`` command line.

Each sub-command lives in its own module under :mod:`seds_drake.commands`
and provides ``register(subparsers)`` (adds its parser and sets
``func``).  Add a command by adding its module name to ``COMMANDS``.

Every command finds its own command line in ``args.argv`` (the arguments
after ``seds-drake``), which the JSON results store as their provenance
(:func:`seds_drake.core.provenance.provenance`).

A command that fails on bad input (``ValueError``) or on a file it cannot
read or write (``OSError``: missing model, unwritable ``--out``, a results
file in use by another run) prints one line and exits with status 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

COMMANDS: tuple[str, ...] = (
    "bench",
    "demo",
    "train",
    "scenario",
    "draw_diagram",
    "random_starts",
    "steady_state",
    "plot_data",
    "plot_quatds",
    "sweep",
    "jerk_spikes",
    "study",
    "results",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="seds-drake",
        description="Learn stable reaching motions from demonstrations and drive an "
        "elastic-joint arm with them in Drake.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMANDS:
        importlib.import_module(f"seds_drake.commands.{name}").register(sub)
    return parser


def _message(err: Exception) -> str:
    """One line for the user: an OSError from the system as "path: reason"."""
    if isinstance(err, OSError) and err.strerror and err.filename:
        text = f"{err.filename}: {err.strerror}"
    else:
        text = str(err)
    return "; ".join(line for line in text.splitlines() if line.strip())


def main(argv: list[str] | None = None) -> int:
    """Run one command; bad input and unwritable or missing files end with one line, status 2."""
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    args.argv = argv
    try:
        return int(args.func(args) or 0)
    except (ValueError, OSError) as err:
        print(f"seds-drake {args.command}: error: {_message(err)}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
