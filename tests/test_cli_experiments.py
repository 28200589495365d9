"""The experiment commands run end to end on small settings and write what they say."""

from __future__ import annotations

import json

import pytest

from seds_drake.cli import main


@pytest.fixture(scope="module")
def model_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("model") / "seds.npz"
    args = ["train", "-K", "4", "--alpha", "1e-3", "--max-iterations", "100", "--quiet"]
    assert main([*args, "--out", str(path)]) == 0
    return path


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
