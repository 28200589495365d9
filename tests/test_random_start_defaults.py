"""random-starts: the 'demos' speed limit by default, the acceleration and jerk bounds as options,
and the reference and motor-reference peaks in every record."""

from __future__ import annotations

import json

import pytest
from seds_drake.diagrams import studies

from seds_drake.cli import main


def _run(model_file, tmp_path, *options):
    out = tmp_path / "r.json"
    argv = ["random-starts", "--model", str(model_file), "-n", "2", "--scale", "3",
            "--duration", "0.4", "--out", str(out), "--runs", str(tmp_path / "r.jsonl"), *options]
    assert main(argv) in (0, 1)  # 1: not every run converged in so short a run
    summary = json.loads(out.read_text())
    out.unlink()
    (tmp_path / "r.jsonl").unlink()
    return summary


def test_default_is_the_demonstrations_top_speed_times_the_scale(model_file, tmp_path):
    summary = _run(model_file, tmp_path)
    assert summary["max_speed_m_s"] == pytest.approx(3 * studies.demonstrations_top_speed())
    assert summary["max_acceleration_m_s2"] is None and summary["max_jerk_m_s3"] is None
    arm = _run(model_file, tmp_path, "--max-speed", "arm")
    assert arm["max_speed_m_s"] == studies.RANDOM_START_MAX_SPEED_M_S


def test_bounds_and_peaks_in_the_records(model_file, tmp_path):
    summary = _run(model_file, tmp_path, "--max-acceleration", "10", "--max-jerk", "300")
    assert (summary["max_acceleration_m_s2"], summary["max_jerk_m_s3"]) == (10.0, 300.0)
    finished = [r for r in summary["runs"] if r["limits"]]
    assert finished
    for r in finished:
        # the speed is bounded exactly; acceleration and jerk are reported as sent
        assert 0 < r["peak_reference_speed_m_s"] < summary["max_speed_m_s"]
        assert r["peak_reference_acceleration_m_s2"] > 0 and r["peak_reference_jerk_m_s3"] > 0
        assert len(r["peak_motor_velocity_reference_rad_s"]) == 5
        assert len(r["limits"]["peak_motor_speed_rad_s"]) == 5


def test_reference_peaks_of_logged_signals():
    import numpy as np

    from seds_drake.studies.reaching_metrics import reference_peaks

    # the pose task logs the angular part first: only the last 3 columns count
    velocity = np.array([[9.0, 9.0, 9.0, 3.0, 4.0, 0.0], [0.0, 0.0, 0.0, 1.0, 0.0, 0.0]])
    signals = {"cartesian_velocity": velocity, "cartesian_acceleration": 2 * velocity[:, 3:],
               "cartesian_jerk": np.zeros((2, 3)),
               "motor_velocity_reference": np.array([[1.0, -5.0], [-2.0, 0.5]])}
    peaks = reference_peaks(signals)
    assert peaks == {"peak_reference_speed_m_s": 5.0, "peak_reference_acceleration_m_s2": 10.0,
                     "peak_reference_jerk_m_s3": 0.0,
                     "peak_motor_velocity_reference_rad_s": [2.0, 5.0]}
    assert reference_peaks({}) == {}


@pytest.mark.parametrize("option", ["--max-acceleration", "--max-jerk"])
def test_bad_bound_is_refused_when_parsed(option, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["random-starts", "--model", "m.npz", option, "0"])
    assert exc.value.code == 2
    assert option in capsys.readouterr().err
