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
Ctrl-C (``KeyboardInterrupt``) prints one line, e.g. "interrupted; 6 of 40
runs kept in FILE" for a study, and exits with status 130 (128 + SIGINT, as
a shell reports it); no output file is left half written.  Every command
goes through :func:`main`, so none prints a traceback for these.  Warnings
print as one line each, ``seds-drake COMMAND: warning: WHAT``.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings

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
    from seds_drake import __version__

    parser.add_argument("--version", action="version", version=f"seds-drake {__version__}",
                        help="print the version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMANDS:
        importlib.import_module(f"seds_drake.commands.{name}").register(sub)
    from seds_drake.commands._help import show_defaults

    return show_defaults(parser)  # every option's help states its default


def _message(err: Exception) -> str:
    """One line for the user: an OSError from the system as "path: reason"."""
    if isinstance(err, OSError) and err.strerror and err.filename:
        text = f"{err.filename}: {err.strerror}"
    else:
        text = str(err)
    return "; ".join(line for line in text.splitlines() if line.strip())


#: The exit status after Ctrl-C: 128 + SIGINT, as a shell gives for a process it interrupted.
INTERRUPTED = 130

#: Signals that stop a command the way Ctrl-C does (one line, exit status 128 + the signal).
STOP_SIGNALS = ("SIGTERM", "SIGHUP")


def _stop_on_signals(received: list[int]) -> dict:
    """Make SIGTERM and SIGHUP raise KeyboardInterrupt in the main thread; the old handlers."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return {}

    def stop(signum, _frame):
        received.append(signum)
        raise KeyboardInterrupt

    old = {}
    for name in STOP_SIGNALS:
        number = getattr(signal, name, None)
        if number is not None:
            old[number] = signal.signal(number, stop)
    return old


def main(argv: list[str] | None = None) -> int:
    """Run one command; bad input and unwritable or missing files end with one line, status 2.

    Ctrl-C ends with one line ("interrupted", or what the study kept) and status 130;
    SIGTERM and SIGHUP the same way, with status 128 + the signal's number (143, 129).
    """
    import signal

    argv = list(sys.argv[1:] if argv is None else argv)
    command = "seds-drake"
    received: list[int] = []

    def format_warning(message, category, filename, lineno, line=None):
        return f"{command}: warning: {_message(message)}\n"

    # The format, not the display: a caller that records warnings (pytest) still gets them.
    shown = warnings.formatwarning
    warnings.formatwarning = format_warning
    handlers = _stop_on_signals(received)
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        args.argv = argv
        command = f"seds-drake {args.command}"
        return int(args.func(args) or 0)
    except (ValueError, OSError) as err:
        print(f"{command}: error: {_message(err)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as err:
        text = _message(err) or "interrupted"
        if received:
            text += f" ({signal.Signals(received[0]).name})"
            return_code = 128 + received[0]
        else:
            return_code = INTERRUPTED
        print(f"{command}: {text}", file=sys.stderr)
        return return_code
    finally:
        warnings.formatwarning = shown
        for number, handler in handlers.items():
            signal.signal(number, handler)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
