"""Option types checked when the command line is parsed, so that a bad value costs nothing.

Each is an ``argparse`` ``type=``: a bad value ends the command at once with
``seds-drake COMMAND: error: argument --OPTION: WHAT``, exit status 2,
before any data is loaded or any model trained.
"""

from __future__ import annotations

import argparse
import math

#: Largest seed: NumPy's and scikit-learn's seeds are 32-bit unsigned integers.
MAX_SEED = 2**32 - 1


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None


def positive(text: str) -> float:
    """A finite number > 0 (a scale, a duration, a length)."""
    value = _number(text)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def seed(text: str) -> int:
    """A random seed: an integer from 0 to 2**32 - 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"must be from 0 to {MAX_SEED}, got {value}")
    return value


def check_duration(duration: float | None, config=None, option: str = "--duration") -> None:
    """Refuse a simulated duration too short to measure (two log periods of ``config``).

    ``config`` is a ReachingConfig (default: the default one); None passes.
    """
    if duration is None:
        return
    from seds_drake.diagrams.reaching import ReachingConfig
    from seds_drake.diagrams.scenarios import minimum_duration

    shortest = minimum_duration(ReachingConfig() if config is None else config)
    if not duration >= shortest:
        raise ValueError(
            f"{option} {duration:g} s is shorter than the shortest run that can be measured "
            f"({shortest:g} s, two log periods: a run needs 2 logged samples)"
        )


def n_jobs(text: str) -> int:
    """A joblib worker count: a non-zero integer (-1: every core)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
    if value == 0:
        raise argparse.ArgumentTypeError("must be a non-zero integer (-1: every core), got 0")
    return value
