"""Scenarios of your own: files, names and YAML text layered over the packaged defaults, typo'd
keys named before any work, and the guide's table of every field."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest
from pydrake.systems.analysis import SimulatorConfig
from seds_drake.diagrams import scenario_files as SF
from seds_drake.diagrams.reaching import Event, ReachingConfig
from seds_drake.diagrams.scenarios import SCENARIOS, Scenario, load_scenarios

GUIDE = Path(__file__).parents[1] / "docs" / "guide.md"

FILE = """\
_anchors:
  scale: &s 3.0
near:
  description: a reach from the left
  config: {scale: *s, max_speed: 0.5}
  duration: 3.0
  target: [0.35, -0.25, 0.15]
  start_offset: [0.1, 0.2, 0.0]
  events:
    - {time: 1.0, kind: target, value: [0.0, 0.05, 0.0]}
bare:
  duration: 2.0
"""


@pytest.fixture()
def scenario_file(tmp_path):
    path = tmp_path / "S.yaml"
    path.write_text(FILE)
    return path


def test_the_packaged_defaults_come_from_the_yaml_block():
    defaults = SF.scenario_defaults()
    assert defaults.description == "a scenario of your own"
    assert (defaults.config.scale, defaults.config.reference_orders, defaults.duration) == (
        2.0, 3, 4.0)
    # Every other field keeps the dataclass's own default.
    assert defaults.config.max_speed is None and defaults.config.n_dof == 5
    assert defaults.start_offset == Scenario("x", "", ReachingConfig(), 1.0).start_offset


def test_a_file_entry_over_the_defaults_and_text_over_that(scenario_file):
    near = SF.load_scenario(scenario_file=scenario_file, scenario_name="near")
    assert near.name == "near" and near.duration == 3.0
    assert (near.config.scale, near.config.max_speed) == (3.0, 0.5)
    assert near.config.reference_orders == 3  # from the packaged defaults, merged field by field
    assert near.target == [0.35, -0.25, 0.15] and near.start_offset == [0.1, 0.2, 0.0]
    assert near.events == [Event(1.0, "target", [0.0, 0.05, 0.0])]
    text = SF.load_scenario(scenario_file=scenario_file, scenario_name="near",
                            scenario_text="{config: {reference_orders: 1}, duration: 2.5}")
    assert (text.config.scale, text.config.max_speed, text.config.reference_orders) == (
        3.0, 0.5, 1)
    assert text.duration == 2.5 and text.target == near.target
    bare = SF.load_scenario(scenario_file=scenario_file, scenario_name="bare")
    assert bare.duration == 2.0 and bare.config == SF.scenario_defaults().config
    assert SF.given_fields(scenario_file=scenario_file, scenario_name="near",
                           scenario_text="{thesis: {}}") == {
        "description", "config", "duration", "target", "start_offset", "events", "thesis"}


def test_text_alone_and_a_packaged_name_as_the_base():
    alone = SF.load_scenario(scenario_text="{duration: 1.5}")
    assert alone.duration == 1.5 and alone.config.scale == 2.0
    fast = SF.load_scenario(scenario_name="fast_all", scenario_text="{config: {scale: 3}}")
    assert fast.name == "fast_all" and fast.config.scale == 3.0
    assert fast.config.reference_orders == SCENARIOS["fast_all"].config.reference_orders
    assert SCENARIOS["fast_all"].config.scale == 5.0  # the packaged table is not changed


def test_a_file_with_one_scenario_needs_no_name(tmp_path):
    path = tmp_path / "one.yaml"
    path.write_text("only: {duration: 2.0}\n")
    assert SF.load_scenario(scenario_file=path).name == "only"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("{duraton: 2}", "--scenario-text: duraton: unknown field; did you mean 'duration'?"),
        ("{config: {scal: 2}}", "--scenario-text: config.scal: unknown field; did you mean "
                                "'scale'?"),
        ("{config: {simulator: {max_step: 0.001}}}",
         "--scenario-text: config.simulator.max_step: unknown field; did you mean "
         "'max_step_size'?"),
        ("{events: [{time: 1, knd: target, value: [0, 0, 0]}]}",
         "--scenario-text: events[0].knd: unknown field; did you mean 'kind'?"),
        ("{zzz: 1}", "--scenario-text: zzz: unknown field; the fields are ["),
        ("{duration: fast}", "--scenario-text: duration:"),
        ("{duration: -1}", "--scenario-text: duration must be > 0 s"),
        ("[1, 2]", "--scenario-text: expected a mapping of scenario fields"),
        ("{name: x}", "--scenario-text: 'name' is not a field here"),
        ("{a: [", "--scenario-text: not valid YAML"),
    ],
)
def test_a_bad_text_names_the_key(text, message):
    with pytest.raises(ValueError) as err:
        SF.load_scenario(scenario_text=text)
    assert str(err.value).startswith(message), str(err.value)
    assert "\n" not in str(err.value)


def test_a_bad_file_entry_names_the_file_and_scenario(scenario_file, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("typo:\n  config: {scale: 2.0, refrence_orders: 1}\n")
    with pytest.raises(ValueError, match=re.escape(
            f"{bad}: scenario 'typo': config.refrence_orders: unknown field; did you mean "
            "'reference_orders'?")):
        SF.load_scenario(scenario_file=bad, scenario_name="typo")
    with pytest.raises(ValueError, match=re.escape("no scenario 'nera' (it has near, bare); did "
                                                   "you mean 'near'?")):
        SF.load_scenario(scenario_file=scenario_file, scenario_name="nera")
    with pytest.raises(ValueError, match="holds 2 scenarios .*give --scenario-name"):
        SF.load_scenario(scenario_file=scenario_file)
    with pytest.raises(ValueError, match="unknown scenario 'fast_al'"):
        SF.load_scenario(scenario_name="fast_al")


def test_the_packaged_loader_names_a_typo_too(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("a:\n  description: x\n  config: {sclae: 2}\n  duration: 1.0\n")
    with pytest.raises(ValueError, match=r"scenario 'a': config.sclae: unknown field; did you "
                                         r"mean 'scale'\?"):
        load_scenarios(path)


def _schema_fields() -> set[str]:
    names = {f.name for f in dataclasses.fields(Scenario)} - {"name", "config", "events"}
    names |= {"events"} | {f"events[].{f.name}" for f in dataclasses.fields(Event)}
    names |= {f"config.{f.name}" for f in dataclasses.fields(ReachingConfig)} - {
        "config.simulator"}
    names |= {f"config.simulator.{f.name}" for f in SimulatorConfig.__fields__}
    return names


def test_the_guide_lists_every_field_with_its_unit_and_default():
    rows = SF.scenario_fields()
    assert {name for name, *_ in rows} == _schema_fields()
    assert len(rows) == len(_schema_fields())
    text = GUIDE.read_text()
    table = text.split("<!-- scenario-fields:start -->\n")[1].split("\n<!-- scenario-fields:end")[0]
    assert table == SF.scenario_fields_markdown(), (
        "the guide's table is out of date: python -m seds_drake.diagrams.scenario_files "
        "docs/guide.md")
    for name in _schema_fields():
        assert f"| `{name}` |" in table, name
    units = {name: unit for name, unit, *_ in rows}
    assert units["duration"] == "s" and units["config.max_speed"] == "m/s"
    assert units["target"].startswith("m") and units["config.control_period"] == "s"
    defaults = {name: default for name, _, default, _ in rows}
    assert defaults["config.scale"] == "2" and defaults["duration"] == "4"
    assert defaults["config.simulator.integration_scheme"] == "runge_kutta3"


def test_every_packaged_scenario_loads_as_a_file_of_your_own():
    # The packaged file is a scenario file: each entry layered over the defaults is the entry.
    for name, packaged in SCENARIOS.items():
        mine = SF.load_scenario(scenario_file=SF.SCENARIOS_FILE, scenario_name=name)
        assert mine.config == packaged.config, name
        assert (mine.duration, mine.events, mine.target, mine.thesis) == (
            packaged.duration, packaged.events, packaged.target, packaged.thesis)
