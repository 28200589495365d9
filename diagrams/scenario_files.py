"""Your own scenarios: a scenario file, a scenario's name and YAML text, layered over defaults.

As Drake's ``hardware_sim`` example takes its scenarios, a scenario is built
in layers, each giving only the fields it changes (nested mappings such as
``config`` are merged field by field):

1. the packaged defaults: the ``_defaults`` block of ``scenarios.yaml`` over
   the :class:`~seds_drake.diagrams.scenarios.Scenario` dataclass's own
   defaults (or a base the caller gives, e.g. a packaged scenario);
2. the entry ``scenario_name`` of ``scenario_file`` (same fields as the
   packaged ``scenarios.yaml``; nothing is required);
3. ``scenario_text``, a YAML mapping of the same fields;
4. what the command line sets itself (``--target``, ``--scale``, ...).

Every key of every layer is checked against the schema before anything is
built, and an unknown key is one line naming the file, the scenario and the
dotted key, with the nearest field (``did you mean 'scale'?``).

:func:`scenario_fields_markdown` writes the table of every field with its
unit and default that ``docs/guide.md`` shows (a test compares the two).
"""

import dataclasses
import os
import re
from pathlib import Path

import yaml
from pydrake.common.yaml import yaml_dump, yaml_load_typed
from pydrake.systems.analysis import SimulatorConfig
from seds_drake.diagrams.reaching import Event, ReachingConfig
from seds_drake.diagrams.scenarios import (
    _LOAD_ERRORS,
    SCENARIOS,
    SCENARIOS_FILE,
    Scenario,
    _bad_field,
    unknown_key,
)

#: The root key of ``scenarios.yaml`` that holds the defaults of a scenario of your own.
DEFAULTS_KEY = "_defaults"


def _read_yaml(text: str, where: str):
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ValueError(f"{where}: not valid YAML: {' '.join(str(err).split())}") from None


def _layer(base: Scenario, raw, where: str) -> Scenario:
    """``base`` with the fields of the mapping ``raw`` over it (checked, then validated)."""
    if raw is None:
        return base
    if not isinstance(raw, dict):
        raise ValueError(f"{where}: expected a mapping of scenario fields, got {raw!r}")
    if "name" in raw:
        raise ValueError(f"{where}: 'name' is not a field here (the scenario's key names it)")
    bad = unknown_key(Scenario, raw)
    if bad:
        raise ValueError(f"{where}: {bad}")
    try:
        layered = yaml_load_typed(schema=Scenario, data=yaml_dump(raw), defaults=base)
    except _LOAD_ERRORS as err:
        field = _bad_field(Scenario, base, raw)
        why = f"expected a mapping, got {err}" if isinstance(err, AssertionError) else err
        raise ValueError(f"{where}: {field + ': ' if field else ''}{why}") from None
    try:
        layered.validate()
    except ValueError as err:
        raise ValueError(f"{where}: {err}") from None
    return layered


def scenario_defaults(name: str = "custom") -> Scenario:
    """The packaged defaults of a scenario of your own (the ``_defaults`` block), named ``name``."""
    document = _read_yaml(SCENARIOS_FILE.read_text(), str(SCENARIOS_FILE))
    blank = Scenario(name, "", ReachingConfig(), duration=1.0)
    return _layer(blank, document[DEFAULTS_KEY], f"{SCENARIOS_FILE}: {DEFAULTS_KEY}")


def scenario_entry(path: str | os.PathLike, name: str | None) -> tuple[str, dict]:
    """The name and raw fields of scenario ``name`` in the file ``path``.

    ``name`` may be None when the file holds exactly one scenario.  Root keys
    that start with an underscore hold YAML anchors and are not scenarios.
    """
    path = Path(path)
    document = _read_yaml(path.read_text(), str(path))
    if not isinstance(document, dict) or not document:
        raise ValueError(f"{path}: expected a mapping of scenario names to scenarios")
    names = [k for k in document if not (isinstance(k, str) and k.startswith("_"))]
    if name is None:
        if len(names) != 1:
            raise ValueError(f"{path} holds {len(names)} scenarios ({', '.join(map(str, names))}):"
                             " give --scenario-name")
        name = names[0]
    if name not in names:
        import difflib

        near = difflib.get_close_matches(str(name), [str(n) for n in names], n=1)
        hint = f"; did you mean {near[0]!r}?" if near else ""
        raise ValueError(f"{path}: no scenario {name!r} (it has {', '.join(map(str, names))})"
                         f"{hint}")
    return str(name), document[name] or {}


def load_scenario(
    *,
    scenario_file: str | os.PathLike | None = None,
    scenario_name: str | None = None,
    scenario_text: str | None = None,
    base: Scenario | None = None,
) -> Scenario:
    """One scenario in layers: ``base`` < the file's entry < ``scenario_text``.

    Parameters
    ----------
    scenario_file : path, optional
        A scenario file (the packaged ``scenarios.yaml``'s format).
    scenario_name : str, optional
        The entry of ``scenario_file`` (optional when it holds one scenario);
        without a file, a packaged scenario's name, which then is the base.
    scenario_text : str, optional
        A YAML mapping of scenario fields, applied last (e.g.
        ``"{duration: 3, config: {scale: 2}}"``).
    base : Scenario, optional
        The first layer (default: :func:`scenario_defaults`).

    Returns
    -------
    Scenario
        Named after the file's entry (else the base's name).

    Raises
    ------
    ValueError
        One line naming the file, the scenario and the field for an unknown
        key (with the nearest field), a value of the wrong type or out of range.
    """
    if scenario_file is None and scenario_name is not None:
        if scenario_name not in SCENARIOS:
            from seds_drake.diagrams.scenarios import get_scenario

            get_scenario(scenario_name)  # raises, listing the names
        base = dataclasses.replace(SCENARIOS[scenario_name])
    scenario = base if base is not None else scenario_defaults()
    scenario = dataclasses.replace(scenario)
    if scenario_file is not None:
        name, raw = scenario_entry(scenario_file, scenario_name)
        scenario = _layer(dataclasses.replace(scenario, name=name), raw,
                          f"{scenario_file}: scenario {name!r}")
    if scenario_text is not None:
        raw = _read_yaml(scenario_text, "--scenario-text")
        scenario = _layer(scenario, raw if raw is not None else {}, "--scenario-text")
    return scenario


def given_fields(
    *,
    scenario_file: str | os.PathLike | None = None,
    scenario_name: str | None = None,
    scenario_text: str | None = None,
) -> set[str]:
    """The top-level fields that the file's entry and the text set (e.g. ``{"duration"}``)."""
    keys: set[str] = set()
    if scenario_file is not None:
        keys |= set(scenario_entry(scenario_file, scenario_name)[1])
    if scenario_text is not None:
        raw = _read_yaml(scenario_text, "--scenario-text")
        keys |= set(raw) if isinstance(raw, dict) else set()
    return keys


# ----------------------------------------------------------------- the fields' table

#: Units of the fields (dotted for nested ones); a field not listed has none.
FIELD_UNITS = {
    "duration": "s",
    "start_offset": "m (robot frame, from the target)",
    "target": "m (robot frame)",
    "target_orientation": "unit quaternion (w, x, y, z)",
    "start_tilt_deg": "deg",
    "obstacles": "m (robot frame)",
    "obstacle_margin_m": "m",
    "events[].time": "s",
    "events[].value": "m (target: offset from the target) or N m, N (wrench)",
    "config.scale": "1 (multiplies the flow)",
    "config.control_period": "s",
    "config.log_period": "s",
    "config.link_friction": "multiple of the per-joint defaults",
    "config.torque_limit_scale": "multiple of the URDF's effort limits",
    "config.max_speed": "m/s",
    "config.null_space_nominal": "rad (one per joint)",
    "config.null_space_max_speed": "rad/s",
    "config.obstacle_speed": "m/s (the speed limit on a grown obstacle surface)",
    "config.joint_limit_weight_floor": "1 (the projector's joint weight at a limit, in (0, 1])",
    "config.max_acceleration": "m/s^2",
    "config.max_jerk": "m/s^3",
    "config.temperature": "1 (gating temperature, in (0, 1])",
    "config.obstacle_margin_m": "m",
    "config.obstacles": "m (robot frame)",
    "config.joint_speed_fraction": "fraction of the URDF's velocity limits",
    "config.actuation_delay_ticks": "control ticks",
    "config.spring_stiffness_scale": "multiple of k0",
    "config.simulator.max_step_size": "s",
    "config.simulator.accuracy": "1 (relative)",
    "config.simulator.target_realtime_rate": "1",
    "config.simulator.start_time": "s",
}

_SIMULATOR_MEANING = {
    "integration_scheme": "integrator: runge_kutta2, runge_kutta3 or runge_kutta5",
    "max_step_size": "largest (fixed) integration step",
    "accuracy": "the integrator's accuracy with error control",
    "use_error_control": "variable steps with error control",
    "target_realtime_rate": "pace the simulation at this multiple of real time (0: as fast "
                            "as it goes)",
    "publish_every_time_step": "publish after every step",
    "start_time": "stays 0 (event times and durations count from the start)",
}


def _attributes(cls) -> dict[str, str]:
    """The first sentence of each entry of the numpy-style ``Attributes`` section of ``cls``."""
    lines = (cls.__doc__ or "").splitlines()
    out: dict[str, str] = {}
    inside = False
    names: list[str] = []
    for line in lines:
        text = line.strip()
        if text == "Attributes":
            inside = True
            continue
        if not inside or set(text) == {"-"}:
            continue
        indent = len(line) - len(line.lstrip())
        if text and indent <= 4 and " : " in text:
            names = [n.strip() for n in text.split(" : ")[0].split(",")]
            for n in names:
                out[n] = ""
        elif text and names:
            for n in names:
                out[n] = (out[n] + " " + text).strip()
    def first(text: str) -> str:
        text = re.sub(r":\w+:`~?([^`]*)`", r"`\1`", text)
        return re.split(r"(?<!\.)\.\s+(?=[A-Z(])", text)[0].rstrip(".") + "." if text else ""

    return {n: first(d) for n, d in out.items()}


def _show(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, list):
        return "[" + ", ".join(_show(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{}" if not value else str(value)
    return str(value)


def scenario_fields() -> list[tuple[str, str, str, str]]:
    """Every field of a scenario file: (dotted name, unit, default, meaning), in schema order.

    Defaults are those of a scenario of your own (:func:`scenario_defaults`).
    """
    defaults = scenario_defaults()
    rows = []
    meaning = _attributes(Scenario)
    meaning["description"] = "What the scenario does, for listings and reports."
    meaning["events"] = "Target moves and pushes during the run (the events[] rows)."
    for f in dataclasses.fields(Scenario):
        if f.name == "name":
            continue
        if f.name == "config":
            config_meaning = _attributes(ReachingConfig)
            for c in dataclasses.fields(ReachingConfig):
                if c.name == "simulator":
                    for s in SimulatorConfig.__fields__:
                        key = f"config.simulator.{s.name}"
                        rows.append((key, FIELD_UNITS.get(key, ""),
                                     _show(getattr(defaults.config.simulator, s.name)),
                                     _SIMULATOR_MEANING.get(s.name, "")))
                    continue
                key = f"config.{c.name}"
                rows.append((key, FIELD_UNITS.get(key, ""),
                             _show(getattr(defaults.config, c.name)),
                             config_meaning.get(c.name, "")))
            continue
        rows.append((f.name, FIELD_UNITS.get(f.name, ""), _show(getattr(defaults, f.name)),
                     meaning.get(f.name, "")))
        if f.name == "events":
            blank = Event()
            what = {"time": "When the event happens.",
                    "kind": "target (the target moves) or wrench (a push on the hand).",
                    "value": "The target's offset (3) or the wrench [torque; force] (6), "
                             "world frame, at the TCP."}
            for e in dataclasses.fields(Event):
                key = f"events[].{e.name}"
                rows.append((key, FIELD_UNITS.get(key, ""), _show(getattr(blank, e.name)),
                             what[e.name]))
    return rows


def scenario_fields_markdown() -> str:
    """The table of :func:`scenario_fields` as Markdown (what ``docs/guide.md`` shows)."""
    lines = ["| field | unit | default | meaning |", "|---|---|---|---|"]
    for name, unit, default, meaning in scenario_fields():
        cell = meaning.replace("|", "/").replace("``", "`")
        lines.append(f"| `{name}` | {unit or '-'} | `{default}` | {cell} |")
    return "\n".join(lines)


#: The markers around the table in ``docs/guide.md``.
TABLE_MARKERS = ("<!-- scenario-fields:start -->\n", "\n<!-- scenario-fields:end -->")


def update_guide_table(path: str | os.PathLike) -> bool:
    """Write :func:`scenario_fields_markdown` between the markers of ``path``; True if changed.

    Run ``python -m seds_drake.diagrams.scenario_files docs/guide.md`` after adding a field.
    """
    path = Path(path)
    text = path.read_text()
    start, end = TABLE_MARKERS
    head, rest = text.split(start, 1)
    _, tail = rest.split(end, 1)
    new = head + start + scenario_fields_markdown() + end + tail
    if new != text:
        path.write_text(new)
    return new != text


__all__ = [
    "DEFAULTS_KEY",
    "FIELD_UNITS",
    "given_fields",
    "load_scenario",
    "scenario_defaults",
    "scenario_entry",
    "scenario_fields",
    "scenario_fields_markdown",
    "update_guide_table",
]


if __name__ == "__main__":  # pragma: no cover
    import sys

    for name in sys.argv[1:]:
        print(f"{name}: {'updated' if update_guide_table(name) else 'up to date'}")
