"""The typed switches of a :class:`~seds_drake.diagrams.reaching.ReachingConfig`.

``ReachingConfig.controller`` is a :class:`FastController` or a
:class:`ModularController`, ``ReachingConfig.drive`` a :class:`SymbolicDrive`
or a :class:`PythonDrive`.  Each is a frozen dataclass whose fields would be
the options that only that choice has (none does today: the ESP mode, the
limits, the springs and the stops apply to either).  The names ``"fast"``,
``"modular"``, ``"symbolic"`` and ``"python"`` are accepted wherever a variant
is (:func:`as_variant`), and a variant with default options is written as its
name (:meth:`ConfigVariant.json_value`), so scenario files and the keys of
earlier run logs read as before.
"""

# No ``from __future__ import annotations``: pydrake's yaml_load_typed reads the
# field types of ReachingConfig, which name these classes.
import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar


class ConfigVariant:
    """One choice of a :class:`ReachingConfig` switch, written as its ``kind`` when plain.

    A variant is a frozen dataclass whose fields are the options that only
    that choice has.  With every option at its default it is written (YAML,
    JSON, run-log keys) as the bare string ``kind``, as the switch was before
    it was typed; otherwise as ``{"kind": kind, option: value, ...}`` with the
    options that differ.
    """

    kind: ClassVar[str] = ""

    def json_value(self) -> str | dict[str, Any]:
        """The plain form: ``kind``, or a mapping of ``kind`` and the non-default options."""
        changed = {
            f.name: getattr(self, f.name)
            for f in dataclasses.fields(self)
            if getattr(self, f.name) != f.default
        }
        return {"kind": self.kind, **changed} if changed else self.kind

    def __str__(self) -> str:
        value = self.json_value()
        return value if isinstance(value, str) else str(value)


@dataclass(frozen=True)
class FastController(ConfigVariant):
    """The control chain as one ReachingControllerSystem: one compiled call per tick
    (:mod:`seds_drake.control.reaching_controller`)."""

    kind: ClassVar[str] = "fast"


@dataclass(frozen=True)
class ModularController(ConfigVariant):
    """One LeafSystem per module (TcpPose, SedsSystem, RampUpScaler, NullSpacePD,
    LinkDerivativeEstimator, JacobianReferenceMapper, JointSpeedLimiter, EspController)."""

    kind: ClassVar[str] = "modular"


@dataclass(frozen=True)
class SymbolicDrive(ConfigVariant):
    """The motors, springs, stops and friction as one C++ symbolic system
    (SymbolicElasticDrive)."""

    kind: ClassVar[str] = "symbolic"


@dataclass(frozen=True)
class PythonDrive(ConfigVariant):
    """The Python reference systems of the drive: PythonElasticDrive, JointStops and
    LinkFriction."""

    kind: ClassVar[str] = "python"


#: The controller chains by name (``ReachingConfig.controller``).
CONTROLLER_TYPES: dict[str, type] = {c.kind: c for c in (FastController, ModularController)}
#: The drive implementations by name (``ReachingConfig.drive``).
DRIVE_TYPES: dict[str, type] = {d.kind: d for d in (SymbolicDrive, PythonDrive)}
CONTROLLERS = tuple(CONTROLLER_TYPES)
DRIVES = tuple(DRIVE_TYPES)


def as_variant(value: Any, types: dict[str, type], field_name: str) -> ConfigVariant:
    """``value`` as one of ``types``: an instance as is, a name or a plain mapping converted."""
    if isinstance(value, tuple(types.values())):
        return value
    if isinstance(value, str) and value in types:
        return types[value]()
    if isinstance(value, dict) and value.get("kind") in types:
        options = {k: v for k, v in value.items() if k != "kind"}
        try:
            return types[value["kind"]](**options)
        except TypeError:
            pass
    names = ", ".join(t.__name__ + "()" for t in types.values())
    raise ValueError(
        f"{field_name} must be one of {tuple(types)} or {names}, got {value!r}"
    )
