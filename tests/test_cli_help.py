"""Every option of every command says its default in its help, and the help reads as written."""

from __future__ import annotations

import argparse

import pytest

from seds_drake import __version__
from seds_drake.cli import build_parser, main


def _parsers(parser: argparse.ArgumentParser, prefix: str = "seds-drake"):
    yield prefix, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _parsers(sub, f"{prefix} {name}")


def _options():
    for where, parser in _parsers(build_parser()):
        for action in parser._actions:
            if isinstance(action, (argparse._HelpAction, argparse._VersionAction,
                                   argparse._SubParsersAction)):
                continue
            yield where, parser, action


def _shown(parser, action) -> str:
    """The help line of ``action`` as ``-h`` prints it (before line wrapping)."""
    formatter = parser._get_formatter()
    return formatter._expand_help(action) if action.help else ""
def test_the_walk_finds_every_command():
    names = {where for where, _ in _parsers(build_parser())}
    assert {"seds-drake train", "seds-drake scenario", "seds-drake random-starts",
            "seds-drake steady-state", "seds-drake study jerk-map",
            "seds-drake study overshoot", "seds-drake demo"} <= names


_OPTIONS = list(_options())


@pytest.mark.parametrize(("where", "parser", "action"), _OPTIONS,
                         ids=[f"{w} {'/'.join(a.option_strings) or a.dest}"
                              for w, _, a in _OPTIONS])
def test_every_option_has_help_and_states_its_default(where, parser, action):
    name = f"{where} {'/'.join(action.option_strings) or action.dest}"
    text = _shown(parser, action)
    assert text.strip(), f"{name}: no help text"
    if action.option_strings and not action.required and not isinstance(
            action, (argparse._StoreTrueAction, argparse._StoreFalseAction)):
        assert "default" in text.lower(), f"{name}: the help does not state the default: {text!r}"


def test_a_default_is_appended_only_where_the_text_lacks_one():
    from seds_drake.commands._help import DefaultsHelpFormatter

    parser = argparse.ArgumentParser(formatter_class=DefaultsHelpFormatter)
    parser.add_argument("--a", type=float, default=0.5, help="a length, m")
    parser.add_argument("--b", default=None, help="b (default: the model's)")
    parser.add_argument("--c", nargs="+", default=[1, 2], help="c values")
    parser.add_argument("--d", action="store_true", help="a flag")
    shown = {a.dest: _shown(parser, a) for a in parser._actions}
    assert shown["a"] == "a length, m (default: 0.5)"
    assert shown["b"] == "b (default: the model's)"
    assert shown["c"] == "c values (default: 1 2)"
    assert shown["d"] == "a flag"


def test_version(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out.strip() == f"seds-drake {__version__}"


def _help(*command: str) -> str:
    for where, parser in _parsers(build_parser()):
        if where == " ".join(("seds-drake", *command)):
            return " ".join(parser.format_help().split())
    raise AssertionError(command)


def test_random_starts_scale_default_matches_the_guide():
    from pathlib import Path

    from seds_drake.commands.random_starts import DEFAULT_SCALE

    text = _help("random-starts")
    assert f"(default {DEFAULT_SCALE:g}," in text
    assert build_parser().parse_args(["random-starts", "--model", "m.npz"]).scale is None
    guide = (Path(__file__).parents[1] / "docs" / "guide.md").read_text()
    assert f"`random-starts --scale` defaults to {DEFAULT_SCALE:g}" in " ".join(guide.split())


def test_steady_state_scales_and_duration_say_what_they_are():
    text = _help("steady-state")
    assert "default 1 2 3 4 5" in text and "each > 0" in text
    assert "simulated seconds per run (default 6 s" in text


def test_units_in_the_help_of_the_options_that_have_them():
    cases = {
        ("scenario",): ["robot frame, m"],
        ("random-starts",): ["robot frame, m", "m/s", "simulated seconds"],
        ("steady-state",): ["simulated seconds"],
    }
    for command, words in cases.items():
        text = _help(*command)
        for word in words:
            assert word in text, (command, word)
