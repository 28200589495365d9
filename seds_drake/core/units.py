"""Length units of demonstrations and models, and the arm's rule: metres only.

A model learns in the units of its demonstrations (``--units m|cm|mm`` of
``seds-drake train``; :attr:`seds_drake.data.Dataset.units`), and its file
records them (``units`` in the metadata).  Time is always in seconds.

The arm and everything built around it (targets, limits, the ESP
controller's gains) are in metres.  A model in centimetres or millimetres is
therefore **refused** where it would enter a reaching diagram
(:func:`require_metres`), with a one-line error that says how to get a model
in metres; it is not converted silently.  Files written before units were
recorded carry none (``None``) and are taken as metres, as they always were.
"""

from __future__ import annotations

LENGTH_UNITS: dict[str, float] = {"m": 1.0, "cm": 100.0, "mm": 1000.0}
"""The length units a data set or model may be in, and how many of each make a metre."""


def as_units(unit, name: str = "units") -> str:
    """``unit`` checked to be one of :data:`LENGTH_UNITS`; ValueError naming ``name``."""
    if not isinstance(unit, str) or unit not in LENGTH_UNITS:
        raise ValueError(f"{name} must be one of {', '.join(LENGTH_UNITS)}, got {unit!r}")
    return unit


def units_per_metre(unit: str) -> float:
    """How many ``unit`` make one metre (1, 100 or 1000)."""
    return LENGTH_UNITS[as_units(unit)]


def require_metres(model, what: str = "the arm") -> None:
    """Raise ValueError unless ``model`` (anything with ``units_``) is in metres or unknown units.

    Parameters
    ----------
    model : object
        A motion model; its ``units_`` attribute (``"m"``, ``"cm"``, ``"mm"`` or
        None / absent for files that predate units) is checked.
    what : str
        What needs metres, for the message.
    """
    unit = getattr(model, "units_", None)
    if unit is None or unit == "m":
        return
    raise ValueError(
        f"the model is in {unit} but {what} is in metres: train it on the positions in "
        f"metres (divided by {LENGTH_UNITS[as_units(unit, 'units_')]:g}; "
        "seds_drake.data.convert_units) with --units m"
    )
