"""Help that states every option's default: a formatter set on every parser of ``seds-drake``.

An option whose help text does not say its default itself gets
``(default: VALUE)`` appended when the help is printed; flags (off unless
given), required options and ``--help``/``--version`` get nothing.  The
option's own text says its unit.
"""

from __future__ import annotations

import argparse
from pathlib import PurePath

#: Actions whose default is no value to state.
NO_DEFAULT = (argparse._HelpAction, argparse._VersionAction, argparse._StoreTrueAction,
              argparse._StoreFalseAction, argparse._SubParsersAction)


def shown_default(value) -> str:
    """A default as the command line would spell it (None: ``none``; lists space-separated)."""
    if value is None:
        return "none"
    if isinstance(value, (list, tuple)):
        return " ".join(shown_default(v) for v in value) if value else "none"
    if isinstance(value, PurePath):
        return str(value)
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


class DefaultsHelpFormatter(argparse.HelpFormatter):
    """Appends ``(default: VALUE)`` to an option's help unless the text states its default."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if (isinstance(action, NO_DEFAULT) or action.required or not action.option_strings
                or action.default is argparse.SUPPRESS or "default" in text.lower()):
            return text
        return f"{text} (default: {shown_default(action.default).replace('%', '%%')})"


def parsers(parser: argparse.ArgumentParser):
    """``parser`` and every sub-parser under it, depth first."""
    yield parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in dict.fromkeys(action.choices.values()):
                yield from parsers(sub)


def show_defaults(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Set :class:`DefaultsHelpFormatter` on ``parser`` and every sub-parser; returns it."""
    for each in parsers(parser):
        each.formatter_class = DefaultsHelpFormatter
    return parser
