"""``--scenario-file FILE --scenario-name NAME --scenario-text YAML``: a scenario of your own.

The options of ``scenario``, ``random-starts`` and ``steady-state``.  The
layers (:mod:`seds_drake.diagrams.scenario_files`): the packaged defaults (or
the command's own base), the file's entry, the text, then the command's own
options.  A typo'd key ends the command with one line naming it before any
model is loaded.
"""

from __future__ import annotations

import argparse
import math


def add_scenario_options(parser: argparse.ArgumentParser, what: str) -> None:
    """Add the three scenario options; ``what`` says which fields the command takes."""
    group = parser.add_argument_group(
        "your own scenario",
        "layered over the command's base (the _defaults block of the packaged "
        "scenarios.yaml; random-starts' and steady-state's own settings where they have "
        f"them), as Drake's hardware_sim takes its scenarios; {what}. "
        "The fields, units and defaults are listed in docs/guide.md, 'Scenario files'.")
    group.add_argument("--scenario-file", metavar="FILE", default=None,
                       help="a YAML file of named scenarios, with the fields of the packaged "
                       "scenarios.yaml (none required; default: none)")
    group.add_argument("--scenario-name", metavar="NAME", default=None,
                       help="the scenario of --scenario-file to run (default: its only one); "
                       "without --scenario-file, a packaged scenario's name")
    group.add_argument("--scenario-text", metavar="YAML", default=None,
                       help="scenario fields as YAML, applied last, e.g. "
                       "'{duration: 3, config: {scale: 5}}' (default: none)")


def given(args: argparse.Namespace) -> bool:
    """Whether any scenario option was given."""
    return any(getattr(args, k, None) is not None
               for k in ("scenario_file", "scenario_name", "scenario_text"))


def scenario_of(args: argparse.Namespace, base=None):
    """The layered scenario of the options over ``base`` and the top-level fields they set."""
    from seds_drake.diagrams.scenario_files import given_fields, load_scenario

    options = {"scenario_file": args.scenario_file, "scenario_name": args.scenario_name,
               "scenario_text": args.scenario_text}
    scenario = load_scenario(**options, base=base)
    return scenario, given_fields(**options)


def finite(text: str) -> float:
    """A finite number (a coordinate)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text}")
    return value
