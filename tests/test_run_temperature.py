"""A run's own gating temperature (ReachingConfig.temperature, --temperature): the model file
evaluated with another beta, without retraining, in the fast tick and the modular diagram, in
the run keys and in random-starts' policy."""

from __future__ import annotations

import json

import numpy as np
import pytest
from seds_drake.diagrams import studies
from seds_drake.diagrams.reaching import ReachingConfig
from seds_drake.diagrams.scenarios import get_scenario, run_scenario
from seds_drake.diagrams.studies.model_file import ModelFile

from seds_drake.cli import main
from seds_drake.commands.random_starts import temperature_of
from seds_drake.ds.seds import SEDS, random_stable_seds
from seds_drake.ds.tempered import tempered


def _model(beta: float = 1.0) -> SEDS:
    base = random_stable_seds(5, 3, rng=7)
    return SEDS.from_gmm(base.priors_, base.means_, base.covariances_, temperature=beta)


def test_tempered_is_the_model_trained_with_that_temperature():
    plain, trained = _model(), _model(0.1)
    assert tempered(plain, None) is plain and tempered(plain, 1.0) is plain
    copy = tempered(plain, 0.1)
    assert copy is not plain and plain.temperature == 1.0  # the given model is not changed
    for a, b in zip(copy.kernel_arrays(), trained.kernel_arrays(), strict=True):
        np.testing.assert_array_equal(a, b)
    x = np.random.default_rng(1).normal(scale=0.3, size=(50, 3))
    np.testing.assert_array_equal(copy.derivatives(x, 4, 5.0), trained.derivatives(x, 4, 5.0))
    assert not np.allclose(copy.derivatives(x, 3, 5.0), plain.derivatives(x, 3, 5.0))
    for bad in (0.0, 1.5, float("nan"), -1):
        with pytest.raises(ValueError, match="temperature"):
            tempered(plain, bad)


def test_config_checks_the_temperature_and_keys_it_only_when_set():
    assert "temperature" not in ReachingConfig().json_value()  # earlier run keys unchanged
    assert ReachingConfig(temperature=0.25).json_value()["temperature"] == 0.25
    for bad in (0.0, 2.0, float("inf")):
        with pytest.raises(ValueError, match="temperature"):
            ReachingConfig(temperature=bad)


def test_model_digest_names_a_temperature_other_than_one():
    plain = ModelFile.of(_model())
    assert ModelFile.of(_model(0.1)).digest != plain.digest
    assert ModelFile.of(_model(1.0)).digest == plain.digest


def _torques(model, **changes):
    scenario = get_scenario("fast_all")
    scenario.duration = 0.15
    scenario.config = scenario.config.replace(log_period=1e-3, **changes)
    return run_scenario(scenario, model).run["motor_torque"]


@pytest.mark.parametrize("controller", ["fast", "modular"])
def test_a_run_with_a_temperature_is_the_run_of_the_tempered_model(seds_model, controller):
    by_config = _torques(seds_model, controller=controller, temperature=0.2)
    by_model = _torques(tempered(seds_model, 0.2), controller=controller)
    np.testing.assert_array_equal(by_config, by_model)
    plain = _torques(seds_model, controller=controller)
    assert np.abs(plain - by_config).max() > 1e-3  # it acts
    assert seds_model.temperature == 1.0


def test_temperature_option_values():
    assert temperature_of("model", _model()) is None
    assert temperature_of("smooth", _model()) == studies.RANDOM_START_TEMPERATURE
    assert temperature_of("smooth", _model(0.05)) is None  # the model's own is lower: kept
    assert temperature_of("smooth", None) == "smooth"  # resolved once the model is loaded
    assert temperature_of("0.5", None) == 0.5
    for bad in ("2", "0", "hot"):
        with pytest.raises(ValueError, match="--temperature"):
            temperature_of(bad, None)


def _summary(model_file, tmp_path, *options):
    out = tmp_path / "r.json"
    argv = ["random-starts", "--model", str(model_file), "-n", "1", "--scale", "3",
            "--duration", "0.2", "--out", str(out), "--runs", str(tmp_path / "r.jsonl"),
            *options]
    assert main(argv) in (0, 1)
    summary = json.loads(out.read_text())
    out.unlink()
    (tmp_path / "r.jsonl").unlink()
    return summary


def test_random_starts_default_is_smooth_and_model_keeps_the_files(model_file, tmp_path):
    assert _summary(model_file, tmp_path)["temperature"] == studies.RANDOM_START_TEMPERATURE
    assert _summary(model_file, tmp_path, "--temperature", "model")["temperature"] == 1.0
    assert _summary(model_file, tmp_path, "--temperature", "0.3")["temperature"] == 0.3
    scenario = "{config: {temperature: 0.5}}"
    assert _summary(model_file, tmp_path, "--scenario-text", scenario)["temperature"] == 0.5


def test_bad_temperature_is_one_line_before_any_run(model_file, tmp_path, capsys):
    argv = ["random-starts", "--model", str(model_file), "-n", "1", "--temperature", "1.5",
            "--out", str(tmp_path / "r.json")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "--temperature must be in (0, 1]" in err and not (tmp_path / "r.json").exists()
    with pytest.raises(SystemExit) as exc:  # scenario checks it when parsed
        main(["scenario", "fast_all", "--model", str(model_file), "--temperature", "0",
              "--out", str(tmp_path / "s")])
    assert exc.value.code == 2 and "--temperature" in capsys.readouterr().err
