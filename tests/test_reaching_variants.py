"""ReachingConfig's typed switches: the controller chain and the drive as variants.

The run logs of the studies are keyed by the plain form of the configuration,
so a default variant must be written as the name the string switch had: the
keys below are those of configurations built before the switches were typed.
"""

import copy
import dataclasses
import hashlib
import pickle
from typing import ClassVar

import pytest
from seds_drake.diagrams.reaching import (
    CONTROLLERS,
    DRIVES,
    ConfigVariant,
    FastController,
    ModularController,
    PythonDrive,
    ReachingConfig,
    SymbolicDrive,
)
from seds_drake.diagrams.reaching.config import KEYED_IF_SET
from seds_drake.diagrams.scenario_files import load_scenario, scenario_fields

from seds_drake.studies.run_log import key_text, plain

#: key_text(ReachingConfig()) as written when controller and drive were strings.
DEFAULT_KEY = (
    '{"actuation_delay_ticks":0,"actuator_limits":true,"avoid_joint_limits":true,'
    '"control_period":0.001,"controller":"fast","drive":"symbolic","esp_mode":"velocity",'
    '"joint_speed_fraction":null,"joint_stops":true,"link_damping":"modal",'
    '"link_friction":0.0,"log_period":0.002,"mapper_form":"thesis","max_speed":null,'
    '"n_dof":5,"null_space":true,"orientation":false,"ramp_up":true,"reference_orders":3,'
    '"scale":1.0,"simulator":{"accuracy":0.0001,"integration_scheme":"runge_kutta3",'
    '"max_step_size":0.001,"publish_every_time_step":false,"start_time":0.0,'
    '"target_realtime_rate":0.0,"use_error_control":false},"spring":"progressive",'
    '"spring_stiffness_scale":1.0,"torque_limit_scale":1.0}'
)
#: SHA-256 of key_text(ReachingConfig(controller="modular", drive="python", esp_mode="tracking"))
#: with the string switches.
MODULAR_PYTHON_KEY_SHA256 = "15ce8c75cfaf0e642f5567d69f1c5e3965b770371001e4663938ac8258817070"


def test_default_key_is_unchanged():
    assert key_text(ReachingConfig()) == DEFAULT_KEY


def test_other_variants_key_is_unchanged():
    config = ReachingConfig(controller="modular", drive="python", esp_mode="tracking")
    digest = hashlib.sha256(key_text(config).encode()).hexdigest()
    assert digest == MODULAR_PYTHON_KEY_SHA256
    typed = ReachingConfig(
        controller=ModularController(), drive=PythonDrive(), esp_mode="tracking"
    )
    assert key_text(typed) == key_text(config)


def test_names_convert_to_variants():
    config = ReachingConfig(controller="modular", drive="python")
    assert config.controller == ModularController() and not config.fast
    assert config.drive == PythonDrive()
    assert ReachingConfig().controller == FastController() and ReachingConfig().fast
    assert ReachingConfig().drive == SymbolicDrive()
    assert config.replace(controller="fast").controller == FastController()
    config.drive = "symbolic"
    assert isinstance(config.drive, SymbolicDrive)
    assert CONTROLLERS == ("fast", "modular") and DRIVES == ("symbolic", "python")
    assert plain(config)["controller"] == "modular" and plain(config)["drive"] == "symbolic"


def test_copies_keep_the_variants():
    config = ReachingConfig(controller="modular", drive="python")
    for copied in (pickle.loads(pickle.dumps(config)), copy.deepcopy(config)):
        assert copied == config
        assert isinstance(copied.controller, ModularController)
        assert isinstance(copied.drive, PythonDrive)
    assert config != ReachingConfig(drive="python")


@pytest.mark.parametrize(
    "field, value",
    [("controller", "fats"), ("controller", SymbolicDrive()), ("drive", "fast"), ("drive", 3)],
)
def test_bad_switch_is_one_line_naming_the_field(field, value):
    with pytest.raises(ValueError, match=rf"^{field} must be one of") as err:
        ReachingConfig(**{field: value})
    assert "\n" not in str(err.value)


def test_fast_controller_still_needs_velocity_mode():
    with pytest.raises(ValueError, match="velocity mode"):
        ReachingConfig(controller=FastController(), esp_mode="tracking")


def test_yaml_reads_the_names():
    scenario = load_scenario(scenario_text="config: {controller: modular, drive: python}")
    assert isinstance(scenario.config.controller, ModularController)
    assert isinstance(scenario.config.drive, PythonDrive)
    with pytest.raises(ValueError, match=r"config\.controller: controller must be one of"):
        load_scenario(scenario_text="config: {controller: fats}")


def test_field_table_shows_the_names():
    rows = {name: default for name, _, default, _ in scenario_fields()}
    assert rows["config.controller"] == "fast"
    assert rows["config.drive"] == "symbolic"


def test_a_variant_with_changed_options_is_written_with_them():
    @dataclasses.dataclass(frozen=True)
    class Tuned(ConfigVariant):
        kind: ClassVar[str] = "tuned"
        gain: float = 1.0

    assert Tuned().json_value() == "tuned" and str(Tuned()) == "tuned"
    assert Tuned(gain=2.0).json_value() == {"kind": "tuned", "gain": 2.0}
    assert plain({"c": Tuned(gain=2.0)}) == {"c": {"kind": "tuned", "gain": 2.0}}


#: A valid value other than the default of each field of KEYED_IF_SET.
SET_VALUES = {
    "max_acceleration": 5.0,
    "max_jerk": 50.0,
    "null_space_nominal": [0.1, 0.5, 0.0, 0.5, 0.0],
    "link_clearance": True,
    "temperature": 0.1,
    "null_space_max_speed": 2.5,
    "joint_limit_weight_floor": 0.1,
    "obstacle_speed": 0.5,
}


def test_later_fields_are_keyed_once_set():
    # Fields added after the first run logs are left out of the key only at their defaults.
    names = {f.name for f in dataclasses.fields(ReachingConfig)}
    assert set(KEYED_IF_SET) <= set(SET_VALUES)
    for name in set(KEYED_IF_SET) & names:
        config = ReachingConfig(**{name: SET_VALUES[name]})
        assert plain(config)[name] == SET_VALUES[name]
        assert key_text(config) != DEFAULT_KEY
        assert name not in plain(ReachingConfig())
