"""The scenario table read from scenarios.yaml: the thesis's experiments, clear errors."""

import textwrap

import pytest
from seds_drake.diagrams.reaching import ReachingConfig
from seds_drake.diagrams.scenarios import (
    SCENARIOS,
    SCENARIOS_FILE,
    Scenario,
    get_scenario,
    load_scenarios,
)

#: The set-up every experiment of thesis 5.3 shares, written out (not read from the defaults):
#: the 5-DoF arm at a 1 kHz control period, velocity-mode ESP, the thesis's mapping form,
#: progressive springs, ramp-up and null-space control on.
SHARED_CONFIG = {
    "n_dof": 5,
    "scale": 1.0,
    "reference_orders": 3,
    "spring": "progressive",
    "ramp_up": True,
    "null_space": True,
    "control_period": 1e-3,
    "esp_mode": "velocity",
    "mapper_form": "thesis",
    "orientation": False,
    "link_friction": 0.0,
    "joint_stops": True,
    "avoid_joint_limits": True,
    "log_period": 2e-3,
}
#: Runge-Kutta 3 in fixed steps of the control period (no error control).
SHARED_SIMULATOR = {
    "integration_scheme": "runge_kutta3",
    "max_step_size": 1e-3,
    "accuracy": 1e-4,
    "use_error_control": False,
    "start_time": 0.0,
    "target_realtime_rate": 0.0,
    "publish_every_time_step": False,
}
SHARED_START_OFFSET = [-0.20, -0.30, 0.05]
SHARED_TARGET = [0.4, -0.3, 0.1]
SHARED_GRASP = [0.5, 0.5, 0.5, 0.5]

FAST, MODERATE = 5.0, 2.0
_AXES = {"x": [0.1, 0.0, 0.0], "y": [0.0, 0.1, 0.0], "z": [0.0, 0.0, 0.1]}

#: name: (thesis section cited in the description, what the experiment changes from the shared
#: set-up, duration s, events as (time s, kind, value), the thesis's numbers for reports)
EXPERIMENTS = {
    "unscaled": (
        "(5.3.1)",
        {"scale": 1.0, "reference_orders": 3},
        6.0,
        [],
        {"peak_tcp_speed_m_s": 0.25, "acc_and_jerk_refs": "below 1"},
    ),
    "fast_velocity_only": (
        "(5.3.2)",
        {"scale": FAST, "reference_orders": 1},
        2.5,
        [],
        {"overshoot_x_y_m": 0.10, "peak_tcp_speed_m_s": 1.43},
    ),
    "fast_all": (
        "(5.3.3)",
        {"scale": FAST, "reference_orders": 3},
        2.5,
        [],
        {"overshoot_x_y_m": 0.0, "peak_tcp_speed_m_s": 1.63},
    ),
    "fast_snap": ("(our extension)", {"scale": FAST, "reference_orders": 4}, 2.5, [], {}),
    **{
        f"perturb_{axis}": ("(5.3.5)", {"scale": MODERATE}, 4.0, [(0.3, "target", offset)], {})
        for axis, offset in _AXES.items()
    },
    "push": (
        "(5.3.5)",
        {"scale": MODERATE},
        4.0,
        [(1.5, "wrench", [0.0, 0.0, 0.0, 20.0, 0.0, 0.0]), (1.5 + 0.1, "wrench", [0.0] * 6)],
        {},
    ),
    "pose_7dof": (
        "SEDS + QuatDS",
        {"n_dof": 7, "scale": MODERATE, "orientation": True},
        4.0,
        [],
        {},
    ),
    "reach_and_grasp": (
        "(5.3.6)",
        {"scale": FAST, "reference_orders": 3},
        2.5,
        [],
        {"reach_and_grasp_time_s": 1.16},
    ),
}


def test_the_yaml_holds_the_experiments_of_the_thesis():
    assert list(SCENARIOS) == list(EXPERIMENTS)
    for name, (section, changes, duration, events, thesis) in EXPERIMENTS.items():
        s = SCENARIOS[name]
        assert isinstance(s, Scenario) and s.name == name
        assert section in s.description, name
        assert s.duration == duration, name
        config = {key: getattr(s.config, key) for key in SHARED_CONFIG}
        assert config == {**SHARED_CONFIG, **changes}, name
        simulator = {key: getattr(s.config.simulator, key) for key in SHARED_SIMULATOR}
        assert simulator == SHARED_SIMULATOR, name
        assert [(e.time, e.kind, e.value) for e in s.events] == events, name
        assert s.thesis == thesis, name
        assert s.start_offset == SHARED_START_OFFSET, name
        assert s.target == SHARED_TARGET, name
        assert s.target_orientation == (None if name == "pose_7dof" else SHARED_GRASP), name
        assert s.start_tilt_deg == 30.0, name
        # and the same object as one built in Python
        assert s == Scenario(name, s.description, ReachingConfig(**changes), duration,
                             events=s.events, thesis=thesis,
                             target_orientation=s.target_orientation), name


def test_the_perturbations_move_the_target_10_cm_during_the_motion():
    for axis, offset in _AXES.items():
        s = SCENARIOS[f"perturb_{axis}"]
        assert f"10 cm along {axis}" in s.description
        (event,) = s.events
        assert event.kind == "target" and event.value == offset
        assert 0.0 < event.time < s.duration / 2


def test_get_scenario_hands_out_copies():
    s = get_scenario("push")
    assert s == SCENARIOS["push"] and s is not SCENARIOS["push"]
    s.config.scale = 9.0
    s.events.clear()
    assert SCENARIOS["push"].config.scale == 2.0 and len(SCENARIOS["push"].events) == 2


def _load(tmp_path, text: str):
    path = tmp_path / "scenarios.yaml"
    path.write_text(text)
    return load_scenarios(path)


GOOD = textwrap.dedent("""
    _anchors:
      fast: &fast 5.0
    quick:
      description: a short one
      config: {scale: *fast, simulator: {accuracy: 1.0e-6, integration_scheme: runge_kutta5}}
      duration: 1.0
      events:
        - {time: 0.5, kind: wrench, value: [0, 0, 0, 1, 0, 0]}
""")


def test_any_field_can_be_set_from_yaml_and_underscore_keys_are_anchors(tmp_path):
    table = _load(tmp_path, GOOD)
    assert list(table) == ["quick"]
    s = table["quick"]
    assert s.config.scale == 5.0 and s.config.reference_orders == 3
    assert s.config.simulator.accuracy == 1e-6
    assert s.config.simulator.integration_scheme == "runge_kutta5"
    assert s.config.simulator.max_step_size == 1e-3  # the rest keeps the defaults
    assert s.events[0].value == [0.0, 0.0, 0.0, 1.0, 0.0, 0.0]


@pytest.mark.parametrize(
    ("entry", "match"),
    [
        ("config: {scael: 5.0}\n  duration: 1.0", r"scenario 'bad': config\.scael"),
        ("config: {scale: fast}\n  duration: 1.0", r"scenario 'bad': config\.scale"),
        ("config: {simulator: {accuracy: high}}\n  duration: 1.0", r"config\.simulator\.accuracy"),
        ("config: {}\n  duration: 2.5 s", r"scenario 'bad': duration"),
        (
            "config: {}\n  duration: 1.0\n  events: [{time: soon, kind: target, value: [0, 0, 0]}]",
            r"scenario 'bad': events\[0\]\.time",
        ),
        ("config: {}\n  duration: 1.0\n  events: [3]", r"scenario 'bad': events\[0\]"),
        ("config: {reference_orders: 7}\n  duration: 1.0", r"scenario 'bad'.*reference_orders"),
        ("config: {}", r"scenario 'bad'.*missing.*duration"),
        ("config: {}\n  duration: -1.0", r"scenario 'bad'.*duration"),
        ("config: {}\n  duration: 1.0\n  start_offset: [0.1, 0.2]", r"'bad'.*start_offset"),
        (
            "config: {}\n  duration: 1.0\n  events: [{time: 0.1, kind: teleport, value: [0, 0]}]",
            r"'bad'.*events\[0\].*kind",
        ),
        (
            "config: {}\n  duration: 1.0\n  events: [{time: 0.1, kind: wrench, value: [1, 2, 3]}]",
            r"'bad'.*events\[0\].*6 numbers",
        ),
        (
            "config: {simulator: {integration_scheme: implicit_euler}}\n  duration: 1.0",
            r"'bad'.*simulator.integration_scheme",
        ),
        ("config: {}\n  duration: 1.0\n  name: other", r"'bad'.*'name'"),
        ("config: 5\n  duration: 1.0", r"scenario 'bad'"),
    ],
)
def test_a_malformed_entry_names_the_scenario_and_the_field(tmp_path, entry, match):
    text = GOOD + "bad:\n  description: broken\n  " + entry + "\n"
    with pytest.raises(ValueError, match=match):
        _load(tmp_path, text)


def test_a_file_that_is_not_a_table(tmp_path):
    with pytest.raises(ValueError, match="mapping of scenario names"):
        _load(tmp_path, "- just a list\n")
    with pytest.raises(ValueError, match="scenario 'x'.*mapping of fields"):
        _load(tmp_path, "x: 3\n")
    with pytest.raises(ValueError, match="scenarios.yaml"):
        _load(tmp_path, "x: [unclosed\n")


def test_the_table_ships_as_package_data():
    import tomllib
    from fnmatch import fnmatch
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    patterns = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"][
        "package-data"
    ]["seds_drake.diagrams"]
    assert SCENARIOS_FILE.is_file()
    assert any(fnmatch(SCENARIOS_FILE.name, p) for p in patterns)
