"""Option values that are a positive number or one of a few names."""

from __future__ import annotations

import math
from collections.abc import Callable


def number_or_named(text: str, option: str, names: dict[str, Callable[[], float | None]]):
    """``names[text]()`` for a name, else ``text`` as a number > 0; ValueError naming ``option``."""
    if text in names:
        return names[text]()
    try:
        value = float(text)
    except ValueError:
        choices = ", ".join(repr(name) for name in names)
        raise ValueError(f"{option} must be a number or one of {choices}, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{option} must be > 0, got {text}")
    return value
