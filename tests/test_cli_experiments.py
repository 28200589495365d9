"""The experiment commands run end to end on small settings and write what they say."""

from __future__ import annotations

import json

import numpy as np
import pytest

from seds_drake.cli import main


def test_train_writes_a_stable_model(model_file, capsys):
    from seds_drake.ds.seds import SEDS

    assert SEDS.load(model_file).stability_margin() < 0


def test_train_rejects_bad_alpha(tmp_path, capsys):
    assert main(["train", "--alpha", "-1", "--out", str(tmp_path / "m.npz")]) == 2
    assert "--alpha must be > 0" in capsys.readouterr().err


def test_scenario_list_and_run(model_file, tmp_path, capsys):
    assert main(["scenario", "--list"]) == 0
    assert "fast_velocity_only" in capsys.readouterr().out
    out = tmp_path / "sc"
    assert main(["scenario", "fast_all", "--model", str(model_file), "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics_fast_all.json").read_text())
    assert metrics["fast_all"]["finite"]
    assert (out / "tcp_fast_all.png").stat().st_size > 1000
    assert main(["scenario", "fast_all", "--out", str(out)]) == 2  # no --model
    assert main(["scenario", "nope", "--model", str(model_file)]) == 2


def test_steady_state_command(model_file, tmp_path, capsys):
    out = tmp_path / "ss.json"
    args = ["steady-state", "--model", str(model_file), "--scales", "2", "--orders", "1"]
    assert main([*args, "--duration", "1.0", "--out", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    assert len(rows) == 1 and rows[0]["scale"] == 2.0
    assert "Steady State Error in cm" in capsys.readouterr().out


def test_draw_diagram_writes_picture_or_source(tmp_path, capsys):
    out = tmp_path / "d.svg"
    assert main(["draw-diagram", "--out", str(out)]) == 0
    assert out.exists() or out.with_suffix(".dot").exists()


def test_random_starts_writes_its_pictures(model_file, tmp_path, capsys):
    out = tmp_path / "rs.json"
    args = ["random-starts", "--model", str(model_file), "-n", "2", "--duration", "0.3",
            "--scale", "5", "--max-speed", "demos", "--out", str(out),
            "--images", str(tmp_path / "img")]
    main(args)  # 0.3 s is too short to converge: the exit code says so
    summary = json.loads(out.read_text())
    assert summary["n_runs"] == 2 and summary["scale"] == 5.0
    assert summary["max_speed_m_s"] == pytest.approx(5 * 0.2649, rel=1e-3)  # 'demos'
    for name in ("final_error", "convergence_time", "starts"):
        assert (tmp_path / "img" / f"rs_{name}.png").stat().st_size > 1000
    assert "speed limit" in capsys.readouterr().out
    assert main([*args[:-6], "--max-speed", "fast", "--out", str(out)]) == 2


def test_study_overshoot_end_to_end(model_file, tmp_path, capsys):
    out = tmp_path / "o"
    args = ["study", "overshoot", "--model", str(model_file), "--cases", "ideal",
            "springs x0.5", "--duration", "0.3", "--out", str(out)]
    assert main(args) == 0
    summary = json.loads((out / "overshoot.json").read_text())
    assert [r["case"] for r in summary["rows"]] == ["ideal"] * 2 + ["springs x0.5"] * 2
    assert summary["thesis"]["fast_velocity_only"]["overshoot_m"] == 0.10
    assert (out / "overshoot.png").stat().st_size > 1000
    assert "springs x0.5" in capsys.readouterr().out


def test_speed_options_take_a_number_or_a_name():
    from seds_drake.diagrams import studies

    from seds_drake.commands.random_starts import joint_speed_of, max_speed_of

    assert max_speed_of("arm", 5.0) == studies.RANDOM_START_MAX_SPEED_M_S
    assert max_speed_of("demos", 2.0) == pytest.approx(2.0 * studies.demonstrations_top_speed())
    assert max_speed_of("none", 5.0) is None and max_speed_of("0.5", 5.0) == 0.5
    assert joint_speed_of("arm") == studies.RANDOM_START_JOINT_SPEED_FRACTION
    assert joint_speed_of("none") is None and joint_speed_of("0.6") == 0.6
    for option, call in (("--max-speed", lambda t: max_speed_of(t, 5.0)),
                         ("--joint-speed", joint_speed_of)):
        for bad in ("fast", "0", "-1", "nan", "inf"):
            with pytest.raises(ValueError, match=option):
                call(bad)


# ------------------------------------------------------------ your own scenarios, the forms


SCENARIO_FILE = """\
near:
  description: a reach from the left
  config: {scale: 2.0}
  duration: 1.0
  target: [0.35, -0.25, 0.15]
  start_offset: [0.1, 0.2, 0.0]
"""


def test_scenario_file_form(model_file, tmp_path, capsys):
    (tmp_path / "S.yaml").write_text(SCENARIO_FILE)
    out = tmp_path / "DIR"
    argv = (f"scenario --scenario-file {tmp_path / 'S.yaml'} --scenario-name near "
            f"--model {model_file} --out {out}").split()
    assert main(argv) == 0
    metrics = json.loads((out / "metrics_near.json").read_text())["near"]
    assert metrics["finite"] and metrics["duration_s"] == 1.0
    assert {"joint_velocity_rms_error_rad_s", "joint_acceleration_rms_error_rad_s2",
            "joint_jerk_rms_error_rad_s3"} <= set(metrics)
    assert not any(k.endswith("_rms_error") for k in metrics)
    table = capsys.readouterr().out
    assert "q_dot rms [rad/s]" in table and "q_ddot rms [rad/s^2]" in table
    assert "thesis [m/s]" in table
    record = json.loads((out / "runs.jsonl").read_text().splitlines()[1])
    assert record["key"]["scenario"]["target"] == [0.35, -0.25, 0.15]
    assert record["key"]["scenario"]["start_offset"] == [0.1, 0.2, 0.0]


def test_scenario_target_form(model_file, tmp_path, capsys):
    from seds_drake.ds.seds import SEDS

    out = tmp_path / "DIR"
    argv = f"scenario --target 0.35 -0.25 0.15 --model {model_file} --out {out}".split()
    assert main([*argv, "--scenario-text", "{duration: 1.0}"]) == 0
    scenario = json.loads((out / "runs.jsonl").read_text().splitlines()[1])["key"]["scenario"]
    assert scenario["name"] == "target" and scenario["target"] == [0.35, -0.25, 0.15]
    # Without --target, a scenario of your own reaches the model's recorded attractor.
    out2 = tmp_path / "DIR2"
    assert main(["scenario", "--scenario-text", "{duration: 0.5}", "--model", str(model_file),
                 "--out", str(out2)]) == 0
    scenario = json.loads((out2 / "runs.jsonl").read_text().splitlines()[1])["key"]["scenario"]
    assert scenario["target"] == SEDS.load(model_file).data_attractor_.tolist()
    # The form exactly as written (the default duration, 4 s).
    out3 = tmp_path / "DIR3"
    assert main(f"scenario --target 0.35 -0.25 0.15 --model {model_file} --out {out3}"
                .split()) == 0
    metrics = json.loads((out3 / "metrics_target.json").read_text())["target"]
    assert metrics["duration_s"] == 4.0 and metrics["final_error_m"] < 0.02


def test_random_starts_form_draws_in_the_models_own_region(model_file, tmp_path, capsys):
    from seds_drake.ds.seds import SEDS

    model = SEDS.load(model_file)
    out = tmp_path / "r.json"
    argv = f"random-starts --model {model_file} -n 10 --scale 2 --out {out}".split()
    main([*argv, "--duration", "0.3"])  # status 1 when a run does not converge in 0.3 s
    result = json.loads(out.read_text())
    low = model.data_attractor_ + model.start_region_[0] - 0.05
    high = model.data_attractor_ + model.start_region_[1] + 0.05
    starts = np.array(result["start_offsets_m"]) + result["target_m"]
    assert len(starts) == 10 and result["start_box_source"] == "model"
    assert np.all((starts >= low) & (starts <= high))
    np.testing.assert_allclose(result["start_box_m"], [low, high], atol=1e-15)
    assert result["scale"] == 2.0
    assert "records no start region" not in capsys.readouterr().err


def test_random_starts_box_and_scenario_options(model_file, tmp_path, capsys):
    out = tmp_path / "r.json"
    base = ["random-starts", "--model", str(model_file), "-n", "2", "--out", str(out)]
    box = ["--box", "0.3", "-0.4", "0.0", "0.45", "-0.25", "0.2"]
    main([*base, *box, "--scenario-text", "{duration: 0.3, config: {scale: 3}}"])
    result = json.loads(out.read_text())
    out.unlink()
    out.with_suffix(".jsonl").unlink()
    starts = np.array(result["start_offsets_m"]) + result["target_m"]
    assert np.all((starts >= [0.3, -0.4, 0.0]) & (starts <= [0.45, -0.25, 0.2]))
    assert (result["scale"], result["duration_s"], result["start_box_source"]) == (3.0, 0.3, "box")
    main([*base, *box, "--scale", "3", "--duration", "0.3"])
    plain = json.loads(out.read_text())
    assert plain["scale"] == 3.0
    # The random starts' default speed limit is kept under a scenario that sets none.
    assert result["max_speed_m_s"] == plain["max_speed_m_s"] is not None
    main([*base, *box, "--scale", "4", "--duration", "0.3", "--max-speed", "none",
          "--scenario-text", "{config: {scale: 3}}"])
    result = json.loads(out.read_text())
    assert (result["scale"], result["max_speed_m_s"]) == (4.0, None)  # the options win


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["scenario", "--scenario-text", "{config: {scal: 2}}"],
         "config.scal: unknown field; did you mean 'scale'?"),
        (["random-starts", "--scenario-text", "{duraton: 2}"],
         "duraton: unknown field; did you mean 'duration'?"),
        (["steady-state", "--scenario-text", "{start_ofset: [0, 0, 0]}"],
         "start_ofset: unknown field; did you mean 'start_offset'?"),
        (["random-starts", "--box", "0.3", "-0.4", "0", "0.2", "-0.2", "0.2"],
         "--box: the minimum must be below the maximum along x"),
    ],
)
def test_a_typo_or_bad_value_ends_the_command_before_any_work(argv, message, tmp_path, capsys,
                                                              monkeypatch):
    from seds_drake.ds.seds import SEDS

    monkeypatch.setattr(SEDS, "load", lambda *a: pytest.fail("the model was loaded"))
    missing = tmp_path / "no_such_model.npz"
    assert main([*argv, "--model", str(missing), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_a_target_that_is_not_finite_is_a_parse_error(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["scenario", "--target", "0.3", "nan", "0.1"])
    assert stop.value.code == 2
    assert "argument --target: must be a finite number, got nan" in capsys.readouterr().err


def test_steady_state_takes_the_scenarios_target_and_duration(model_file, tmp_path, capsys):
    out = tmp_path / "ss.json"
    args = ["steady-state", "--model", str(model_file), "--scales", "2", "--orders", "3",
            "--out", str(out), "--scenario-text",
            "{duration: 0.5, target: [0.35, -0.3, 0.1], config: {null_space: false}}"]
    assert main(args) == 0
    record = json.loads(out.with_suffix(".jsonl").read_text().splitlines()[1])
    scenario = record["key"]["scenario"]
    assert scenario["target"] == [0.35, -0.3, 0.1] and scenario["duration"] == 0.5
    assert scenario["config"]["null_space"] is False and scenario["config"]["scale"] == 2.0
