"""The results page: provenance in every JSON result, one renderer per kind, the command."""

from __future__ import annotations

import json
import os
import re
import shlex
import warnings
from datetime import datetime, timedelta, timezone
from pathlib import Path

import numpy as np
import pytest

from seds_drake.cli import main
from seds_drake.core import provenance as P
from seds_drake.reporting import result_renderers as RR
from seds_drake.reporting import result_tables as T
from seds_drake.reporting import results as R

MACHINE = {"cpu_count": 2, "platform": "Linux-test-x86_64", "python": "3.11.7"}


def _made(command: str, created: str = "2025-03-04T05:06:07Z") -> dict:
    return {"command": command, "created": created, "machine": MACHINE}


def _page(tmp_path: Path, name: str, data) -> str:
    """The page of a folder holding one result file (a dict, or a list of JSONL records)."""
    folder = tmp_path / "results"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    if isinstance(data, list):
        path.write_text("".join(json.dumps(r) + "\n" for r in data))
    else:
        path.write_text(json.dumps(data))
    with warnings.catch_warnings():
        warnings.simplefilter("error", R.ResultsWarning)
        page = R.build_page(folder)
    assert page.skipped == []
    return page.text


def _rows(text: str, first_cell: str) -> list[list[str]]:
    """The cells of every table row of ``text`` whose first cell is ``first_cell``."""
    out = []
    for line in text.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip("|").split(" | ")]
            if cells[0] == first_cell:
                out.append(cells)
    return out


def _head(text: str, first_cell: str) -> list[str]:
    """The head row of the first table whose first column is headed ``first_cell``."""
    return _rows(text, first_cell)[0]


# ------------------------------------------------------------------ provenance


def test_provenance_names_the_command_the_date_and_the_machine():
    before = datetime.now(timezone.utc).replace(microsecond=0)
    made = P.provenance(["bench", "seds", "--json", "a file.json"])
    after = datetime.now(timezone.utc)
    assert set(made) == set(P.PROVENANCE_KEYS)
    assert shlex.split(made["command"]) == ["seds-drake", "bench", "seds", "--json", "a file.json"]
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ", made["created"])
    created = datetime.fromisoformat(made["created"].replace("Z", "+00:00"))
    assert before <= created <= after
    assert made["machine"]["cpu_count"] == os.cpu_count()
    assert made["machine"]["platform"] and made["machine"]["python"]
    json.dumps(made)  # plain JSON types


def test_kind_comes_from_the_bench_topic_or_the_command():
    assert R.kind_of({"topic": "seds", **_made("seds-drake bench seds")}) == "bench seds"
    assert R.kind_of(_made("seds-drake study jerk-map --model m.npz")) == "study jerk-map"
    assert R.kind_of(_made("seds-drake random-starts --model m.npz -n 3")) == "random-starts"
    cell = {"n_components": 2, "alpha": None, "mse": 1.0, "dtw": 1.0, "direction_error": 0.1}
    assert R.kind_of([cell]) == "sweep"  # records written before they carried a command
    assert R.kind_of([{**cell, **_made("seds-drake sweep --out s.jsonl")}]) == "sweep"
    assert R.kind_of({"value": 1}) == "unknown"


def test_numbers_have_four_significant_digits_and_short_exponents():
    assert T.cell(0.0036123) == "0.003612"
    assert T.cell(1234.56) == "1235"
    assert T.cell(2.97e6) == "2.97e6"
    assert T.cell(1.5e-7) == "1.5e-7"
    assert T.cell(None) == "-" and T.cell(True) == "yes" and T.cell(7) == "7"
    assert T.cell(float("inf")) == "inf" and T.cell(float("nan")) == "nan"
    assert T.cell([1.0, 2.0, 3.0]) == "1 / 2 / 3"
    assert T.cell(list(range(10))) == "10 values: min 0, median 4.5, max 9"
    assert T.cell("a|b") == "a\\|b"
    assert T.label("wall_s") == "wall [s]" and T.label("real_time_factor") == "real-time factor"


def test_quantiles_match_numpy():
    values = list(np.random.default_rng(0).uniform(size=17))
    for q in (0.0, 0.5, 0.9, 1.0):
        assert T.quantile(values, q) == pytest.approx(np.quantile(values, q))


# ------------------------------------------------------------------ benchmark renderers


def _reaching_case(n_dof, bare, fast, modular, duration=2.0):
    def variant(wall):
        return {"wall_s": wall, "ratio_to_bare_plant": wall / bare,
                "real_time_factor": duration / wall}

    return {"n_dof": n_dof, "bare_plant_wall_s": bare, "fast": variant(fast),
            "modular": variant(modular), "a_later_key": {"x": 1}}


def test_bench_reaching_leads_with_the_ratios_to_the_bare_plant(tmp_path):
    data = {
        "topic": "reaching", **_made("seds-drake bench reaching --json r.json"),
        "duration_s": 2.0, "repeats": 3, "seds_components": 6,
        "cases": {
            "5-DoF, velocity only": _reaching_case(5, 0.05, 0.2, 0.75),
            "7-DoF pose (+QuatDS)": _reaching_case(7, 0.0656, 0.2523, 0.9652),
        },
        "loop_parts": {"fast_without_log_wall_s": 0.1889, "log_share_of_fast_loop": 0.0},
        "step_latency": [
            {"case": "5-DoF, velocity only", "controller_step_us": 26.97,
             "bare_plant_derivatives_us": 9.04, "step_over_plant_derivatives": 2.984},
        ],
        "an_unknown_key": [1, 2, 3],
        "another": {"nested": {"deep": 1}},
    }
    text = _page(tmp_path, "bench_reaching.json", data)
    assert "## Reaching diagram: speed" in text
    head = _head(text, "case")
    assert head[:6] == ["case", "DoF", "fast ÷ bare plant", "modular ÷ bare plant",
                        "fast real-time factor", "modular real-time factor"]
    assert head[6:] == ["bare plant wall [s]", "fast wall [s]", "modular wall [s]"]
    assert _rows(text, "5-DoF, velocity only")[0] == [
        "5-DoF, velocity only", "5", "4", "15", "10", "2.667", "0.05", "0.2", "0.75"]
    assert _rows(text, "7-DoF pose (+QuatDS)")[0][2] == "3.846"
    latency_head = _rows(text, "case")[1]
    assert latency_head[:2] == ["case", "step ÷ plant derivatives"]
    assert _rows(text, "fast without log wall [s]")[0][1] == "0.1889"
    assert "Settings: duration [s] 2; repeats 3; seds components 6" in text
    assert ("`seds-drake bench reaching --json r.json` — 2025-03-04 05:06 UTC, 2 cores, "
            "Linux-test-x86_64 (Python 3.11.7)") in text


def test_bench_reaching_without_a_bare_plant_shows_wall_and_real_time_factor(tmp_path):
    data = {
        "topic": "reaching", **_made("seds-drake bench reaching"), "duration_s": 2.0,
        "cases": {"5-DoF, vel+acc+jerk": {"wall_s": 1.28, "real_time_factor": 1.5625}},
        "profile": {"pydrake C++": 0.39, "numpy / scipy": 0.17},
    }
    text = _page(tmp_path, "bench_reaching.json", data)
    assert _head(text, "case") == ["case", "real-time factor", "wall [s]"]
    assert _rows(text, "5-DoF, vel+acc+jerk")[0] == ["5-DoF, vel+acc+jerk", "1.562", "1.28"]
    assert _rows(text, "pydrake C++")[0] == ["pydrake C++", "39"]


def test_bench_seds_adds_the_numpy_to_compiled_ratio(tmp_path):
    row = {"K": 5, "d": 3, "v_us": 2.0, "vaj_us": 3.0, "vajs_us": 3.5, "vaj_numpy_us": 39.0,
           "batch_v_pts_per_s": 4.58e6, "diagram_jerk_us": 14.57, "new_column_us": 1.0}
    data = {"topic": "seds", **_made("seds-drake bench seds"), "dim": 3,
            "compiled_kernel": True, "batch_size": 100000, "rows": [row]}
    text = _page(tmp_path, "bench_seds.json", data)
    head = _head(text, "K")
    assert head[:3] == ["K", "d", "numpy path ÷ compiled (v,a,j)"]
    assert "batch v [pts/s]" in head and "new column [us]" in head
    assert _rows(text, "5")[0][2] == "13"
    assert "4.58e6" in _rows(text, "5")[0]
    assert "Settings: dim 3; compiled kernel yes; batch size 100000." in text


def test_bench_dynamics_mapping_esp_quatds(tmp_path):
    dynamics = {
        "topic": "dynamics", **_made("seds-drake bench dynamics"), "first_call_s": 0.6,
        "us_per_call": {"5dof": {
            "gravity": {"in njit": 0.64, "kernel": 1.57, "method": 2.0, "numpy": 488.0,
                        "pydrake": 5.0},
            "state write only": {"pydrake": 1.24},
        }},
    }
    text = _page(tmp_path, "bench_dynamics.json", dynamics)
    assert "5-DoF arm:" in text
    assert _head(text, "quantity")[:3] == ["quantity", "pydrake ÷ method", "numpy ÷ method"]
    assert _rows(text, "gravity")[0][:3] == ["gravity", "2.5", "244"]
    assert _rows(text, "state write only")[0][-1] == "1.24"

    mapping = {
        "topic": "mapping", **_made("seds-drake bench mapping --n-dof 7"), "n_dof": 7,
        "max_order": 4, "task": "pose",
        "us_per_call_numpy": {"propagation": 409.0, "mapper system": 1024.0},
        "us_per_call_compiled": {"propagation": 4.0, "mapper system": 107.0},
        "us_per_call_other": {"J' autodiff": 271.0}, "first_call_s": 0.6,
    }
    text = _page(tmp_path / "m", "bench_mapping.json", mapping)
    assert "## Jacobian reference mapping (7-DoF, pose task, orders 1-4)" in text
    assert _rows(text, "propagation")[0] == ["propagation", "102.2", "409", "4"]
    assert _rows(text, "J' autodiff [us]")[0][1] == "271"

    esp = {
        "topic": "esp", **_made("seds-drake bench esp"), "n_dof": 5, "duration_s": 2.0,
        "scenarios": {"hold": {"wall_s": 0.4, "real_time_factor": 5.0, "rms_error_rad": 1e-4,
                               "max_difference_to_quarter_step_rad": None}},
        "where_the_time_goes": {"plant time derivatives (us)": 15.84},
    }
    text = _page(tmp_path / "e", "bench_esp.json", esp)
    assert _head(text, "scenario")[:3] == ["scenario", "real-time factor", "wall [s]"]
    assert _rows(text, "hold")[0][:4] == ["hold", "5", "0.4", "0.0001"]
    assert _rows(text, "plant time derivatives (us)")[0][1] == "15.84"

    quatds = {"topic": "quatds", **_made("seds-drake bench quatds"), "rows": [
        {"task": "openbox", "K": 2, "fit_s": 0.12, "dtw_446_deg": 113.15,
         "system_eval_us": 18.04}]}
    text = _page(tmp_path / "q", "bench_quatds.json", quatds)
    assert _head(text, "task") == ["task", "K", "fit [s]", "DTW (4.46) [deg]",
                                   "QuatDsSystem Eval [us]"]


def test_bench_training_renders_any_row_dicts_in_first_seen_order(tmp_path):
    data = {
        "topic": "training", **_made("seds-drake bench training"), "n_points": 5451,
        "bounds": [0.001, 0.1],
        "rows": [
            {"n_components": 5, "solver": "ipopt", "time_s": 7.4123, "objective": 1.7114},
            {"n_components": 10, "solver": "nlopt", "time_s": 17.43, "status": "converged"},
        ],
        "em_reference": [
            {"n_components": 5, "em_time_s": 0.213456, "ratio_to_em": 34.72891},
        ],
        "per_k": {"5": {"em_s": 0.2, "ratio": 35.0}, "10": {"em_s": 0.3, "ratio": 58.1}},
    }
    text = _page(tmp_path, "bench_training.json", data)
    assert "## SEDS training (K = 5, 10)" in text
    assert "Settings: n points 5451; bounds 0.001 / 0.1." in text
    assert _head(text, "n components") == ["n components", "solver", "time [s]", "objective",
                                           "status"]
    assert _rows(text, "5")[0] == ["5", "ipopt", "7.412", "1.711", "-"]
    assert "`em_reference`:" in text and ["5", "0.2135", "34.73"] in _rows(text, "5")
    assert "`per_k`:" in text and ["10", "0.3", "58.1"] in _rows(text, "10")


# ------------------------------------------------------------------ command renderers


def _run_metrics(speed, overshoot, final, rms, thesis=None, **extra):
    return {"peak_tcp_speed_m_s": speed, "overshoot_m": overshoot, "final_error_m": final,
            "convergence_time_s": 0.5, "joint_velocity_rms_error_rad_s": rms[0],
            "joint_acceleration_rms_error_rad_s2": rms[1], "joint_jerk_rms_error_rad_s3": rms[2],
            "finite": True, "thesis": thesis or {}, **extra}


def test_demo_metrics_written_before_the_unit_keys_render_the_same(tmp_path):
    new = _run_metrics(1.18, [1.7e-4, 1e-4, 3e-5], 2e-4, (0.033, 1.48, 53.0))
    old = {k.rsplit("_", 2)[0] if "_rms_error_" in k else k: v for k, v in new.items()}
    assert "joint_velocity_rms_error" in old and "joint_velocity_rms_error_rad_s" not in old
    pages = [_page(tmp_path / name, "demo.json",
                   {**_made("seds-drake demo --out report"), "scenarios": {"fast_all": m}})
             for name, m in (("new", new), ("old", old))]
    rows = [[line for line in page.splitlines() if line.startswith("| velocity")]
            for page in pages]
    assert rows[0] == rows[1] and "| 0.033 | 1.48 | 53 |" in rows[0][0]


def test_demo_metrics_give_the_scale_5_comparison(tmp_path):
    data = {
        **_made("seds-drake demo --out report"),
        "scenarios": {
            "fast_all": _run_metrics(1.18, [1.7e-4, 1e-4, 3e-5], 2e-4, (0.033, 1.48, 53.0),
                                     {"peak_tcp_speed_m_s": 1.63}),
            "fast_velocity_only": _run_metrics(1.14, [2.4e-4, 4.6e-4, 7e-5], 2e-4,
                                               (0.091, 3.29, 139.0),
                                               {"peak_tcp_speed_m_s": 1.43}),
        },
        "summary": {"training tuples": 5451, "demonstrations": 17,
                    "training": {"velocity_mse_m2_s2": 0.0036}},
    }
    text = _page(tmp_path, "demo.json", data)
    assert "## Main job (`seds-drake demo`)" in text
    rows = [line for line in text.splitlines() if line.startswith("| velocity")]
    assert rows[0].startswith("| velocity reference only (`fast_velocity_only`) | 1.14 | 1.43 | "
                              "0.24 / 0.46 / 0.07 | 0.02 | 0.091 | 3.29 | 139 |")
    assert rows[1].startswith("| velocity + acceleration + jerk (`fast_all`) | 1.18 | 1.63 |")
    assert text.index("| demonstrations | 17 |") < text.index("| training tuples | 5451 |")
    assert "| training: velocity mse [m²/s²] | 0.0036 |" in text


def test_scenario_rows_with_events_and_thesis_values(tmp_path):
    data = {
        **_made("seds-drake scenario fast_all push --model m.npz"),
        "fast_all": _run_metrics(1.19, [1.8e-4, 9e-5, 4e-5], 2e-4, (0.07, 3.1, 62.0),
                                 {"peak_tcp_speed_m_s": 1.63, "overshoot_x_y_m": 0.0},
                                 grasp_closed_time_s="inf"),
        "push": _run_metrics(0.46, None, 4.5e-4, (0.03, 1.1, 45.0),
                             event0_wrench_peak_error_m=0.0166,
                             event0_wrench_recovery_time_s=0.566,
                             convergence_time_s="inf"),
    }
    text = _page(tmp_path, "scenario.json", data)
    head = _head(text, "scenario")
    assert head[:5] == ["scenario", "peak TCP speed [m/s]", "thesis peak [m/s]",
                        "final error [cm]", "convergence time [s]"]
    assert "finite" not in head
    fast = dict(zip(head, _rows(text, "`fast_all`")[0], strict=True))
    assert fast["thesis peak [m/s]"] == "1.63" and fast["final error [cm]"] == "0.02"
    assert fast["thesis, other"] == "overshoot x y [m] 0"
    push = dict(zip(head, _rows(text, "`push`")[0], strict=True))
    assert push["convergence time [s]"] == "-"
    assert push["events: peak distance, back within tolerance"] == (
        "event 0 (wrench): peak 1.66 cm, back in 0.566 s")


def test_steady_state_is_scale_by_references(tmp_path):
    rows = [{"scale": s, "reference": ref, "steady_state_error_m": e, "finite": True}
            for s, ref, e in ((1.0, "vel", 0.0054), (1.0, "vel, acc, jerk", 0.005),
                              (2.0, "vel", 0.0004), (2.0, "vel, acc, jerk", 0.0006))]
    data = {**_made("seds-drake steady-state --model m.npz"), "friction": 1.0, "rows": rows}
    text = _page(tmp_path, "steady_state.json", data)
    assert _head(text, "scale") == ["scale", "vel [cm]", "vel, acc, jerk [cm]"]
    assert _rows(text, "1") == [["1", "0.54", "0.5"]]
    assert _rows(text, "2") == [["2", "0.04", "0.06"]]
    assert "1× the per-joint defaults" in text


def test_random_starts_counts_and_quantiles(tmp_path):
    finals = [0.0004, 0.0005, 0.0082, 0.0006, 0.0005]
    times = [1.1, 1.3, 3.2, 1.2]
    runs = [{"index": i, "status": s} for i, s in
            enumerate(("converged", "converged", "not converged", "converged", "diverged"))]
    data = {
        **_made("seds-drake random-starts --model m.npz -n 5"),
        "n_runs": 5, "converged": 3, "unreachable": [],
        "diverged": [{"index": 4, "reason": "link speed 25 rad/s", "q0": None,
                      "start_offset_m": [0, 0, 0]}],
        "final_errors_m": finals, "convergence_times_s": times, "runs": runs,
    }
    text = _page(tmp_path, "random_starts.json", data)
    assert _head(text, "runs") == ["runs", "converged", "not converged", "diverged",
                                   "velocity limit", "unreachable"]
    assert _rows(text, "5") == [["5", "3", "1", "1", "0", "0"]]
    final = _rows(text, "final error [cm]")[0]
    assert final == ["final error [cm]", "5", T.cell(100 * np.median(finals)),
                     T.cell(100 * np.quantile(finals, 0.9)), "0.82"]
    assert _rows(text, "convergence time [s]")[0][2] == T.cell(float(np.median(times)))
    assert _rows(text, "4") == [["4", "diverged", "link speed 25 rad/s"]]
    assert _rows(text, "2") == [["2", "not converged", "-"]]  # every other run is listed
    assert "![" not in text  # no --out in the command: no pictures to link


def test_random_starts_link_the_pictures_the_command_wrote(tmp_path):
    runs = [{"index": 0, "status": "converged"}]
    data = {
        **_made("seds-drake random-starts --model m.npz --scale 5 --out "
                "docs/results/rs5.json --images docs/images"),
        "n_runs": 1, "converged": 1, "scale": 5.0, "max_speed_m_s": 0.35, "duration_s": 4.0,
        "final_errors_m": [0.0002], "convergence_times_s": [1.4], "runs": runs,
    }
    text = _page(tmp_path, "rs5.json", data)
    assert "## Reaching from random starts at scale 5" in text
    assert "0.35 m/s" in text and "4 s simulated" in text
    for name in ("starts", "final_error", "convergence_time"):
        assert f"(images/rs5_{name}.png)" in text


def test_random_start_studies_side_by_side_with_their_certificate(tmp_path):
    limits = {"velocity_limits_rad_s": [4.0, 4.0], "peak_link_speed_rad_s": [2.0, 3.0],
              "peak_motor_speed_rad_s": [2.0, 5.0], "saturated_ticks": 0}

    def study(name, statuses, **extra):
        runs = [{"index": i, "status": s, "convergence_time_s": 0.5 + i if s == "converged"
                 else None, "limits": limits, "peak_reference_acceleration_m_s2": 3.0 + i,
                 "peak_reference_jerk_m_s3": 100.0} for i, s in enumerate(statuses)]
        counts = {s: statuses.count(s) for s in dict.fromkeys(statuses)}
        data = {**_made(f"seds-drake random-starts --model m.npz --out docs/results/{name}"),
                "n_runs": len(runs), "converged": counts.get("converged", 0), "scale": 5.0,
                "max_speed_m_s": 1.32, "statuses": counts, "runs": runs,
                "final_errors_m": [0.0] * len(runs), "convergence_times_s": [1.0], **extra}
        (tmp_path / "results").mkdir(exist_ok=True)
        (tmp_path / "results" / name).write_text(json.dumps(data))

    study("a.json", ["converged", "converged"], temperature=0.1,
          null_space_max_speed_rad_s=1.0, null_space_posture="branch",
          joint_limit_weight_floor=0.1, obstacle_speed_m_s=0.5,
          reference_certificate={"samples": 100000, "speed_m_s": 1.3, "acceleration_m_s2": 7.8,
                                 "jerk_m_s3": 143.0, "within_bounds": {"jerk_m_s3": True}})
    study("b.json", ["converged", "velocity limit"])
    text = R.build_page(tmp_path / "results").text
    assert "## Reaching from random starts: the studies side by side" in text
    a, b = _rows(text, "`a.json`")[0], _rows(text, "`b.json`")[0]
    assert a[3] == ("TCP 1.32 m/s, beta 0.1, pull 1 rad/s, posture branch, weight floor 0.1, "
                    "0.5 m/s at an obstacle") and a[4] == "2/2"
    # a study from before the floor was an option: 0.01
    assert b[3] == "TCP 1.32 m/s, beta of the model, linear pull, weight floor 0.01"
    assert b[5] == "1 velocity limit"
    assert b[7] == "not reached"  # the 90 % time falls on the run that never reached 5 mm
    assert a[9] == "1.25" and a[11] == "4"  # worst motor speed / limit, worst acceleration
    assert text.index("side by side") < text.index("## Reaching from random starts at scale 5")
    assert "largest exact speed 1.3 m/s, acceleration 7.8 m/s^2, and jerk 143 m/s^3 " \
        "(within its bound)" in text


def _sweep_record(k, alpha, mse, **extra):
    return {"data": "synthetic", "n_components": k, "alpha": alpha, "mse": mse,
            "dtw": 0.5 + k / 100, "direction_error": 0.01, "train_time_s": 6.2 + k,
            "n_restarts": 1, "solver": "default", "objective_kind": "likelihood",
            "max_iterations": 1000, **extra}


def test_sweep_table_is_the_layout_of_format_table(tmp_path):
    from seds_drake.studies.sweep import format_table

    made = _made("seds-drake sweep --restarts 1 --out s.jsonl")
    records = [_sweep_record(k, a, m, **made) for k, a, m in
               ((10, None, 0.00384), (5, 1e-3, 0.00591), (5, None, 0.00625), (10, 1e-2, 0.0318))]
    text = _page(tmp_path, "sweep.jsonl", records)
    head, rows = RR.sweep_rows(records)
    expected = [re.split(r"\s{2,}", line.strip()) for line in format_table(records).splitlines()]
    assert [head, *rows] == expected
    assert "| " + " | ".join(head) + " |" in text
    for row in rows:
        assert "| " + " | ".join(row) + " |" in text
    assert "Data `synthetic`, best of 1 restart(s) per cell" in text
    assert "(4 records)" in text


def test_sweep_records_of_two_runs_name_both(tmp_path):
    first = _made("seds-drake sweep --components 5", "2025-01-01T00:00:00Z")
    second = _made("seds-drake sweep --components 5 10", "2025-01-02T00:00:00Z")
    records = [_sweep_record(5, None, 0.006, **first), _sweep_record(10, None, 0.004, **second)]
    text = _page(tmp_path, "sweep.jsonl", records)
    assert "- `seds-drake sweep --components 5` — 2025-01-01 00:00 UTC" in text
    assert "- `seds-drake sweep --components 5 10` — 2025-01-02 00:00 UTC" in text


def test_jerk_spikes_and_jerk_map(tmp_path):
    spikes = {
        **_made("seds-drake jerk-spikes --data lasa:Angle --json j.json"),
        "no bounds": {"acc_ratio": 19.3, "jerk_ratio": 141.8, "acc_ratio_per_gaussian": [1] * 15,
                      "worst_gaussian": 3, "train_velocity_mse": 0.00264},
        "alpha=0.001": {"acc_ratio": 1.29, "jerk_ratio": 1.54, "train_velocity_mse": 0.00319},
    }
    text = _page(tmp_path, "jerk_spikes.json", spikes)
    assert "lasa:Angle data" in text
    assert _head(text, "bounds") == ["bounds", "acceleration ratio", "jerk ratio",
                                     "worst Gaussian", "training velocity MSE"]
    assert _rows(text, "no bounds") == [["no bounds", "19.3", "141.8", "3", "0.00264"]]

    def stats(top):
        return {"median": top / 2, "p99": top * 0.9, "max": top}

    band = {"points": 4, "speed": stats(0.8), "jerk": stats(495.5)}
    jmap = {
        **_made("seds-drake study jerk-map --model m.npz"), "scale": 5.0, "max_speed": None,
        "points": 775, "plane": {"origin": [0, 0, 0], "basis": [[1, 0, 0], [0, 1, 0]]},
        "max": {"jerk": 3.2e4},
        "spikes": {"threshold": 1000.0, "points": 0, "share_of_points": 0.0},
        "by_data_distance": [{"distance_m": [0.0, 0.01], **band},
                             {"distance_m": [0.1, None], **band}],
        "on_demonstrations": {"unlimited": {"max": {"velocity": 1.8, "jerk": 5055.0}}},
    }
    text = _page(tmp_path / "m", "jerk_map.json", jmap)
    assert "Settings: scale 5; max speed -; points 775." in text
    assert _rows(text, "0-1 cm") == [["0-1 cm", "4", "0.8", "495.5"]]
    assert _rows(text, "> 10 cm")[0][0] == "> 10 cm"
    assert "|j| > 1000 on 0 % of the plane (0 points)." in text
    assert _rows(text, "unlimited") == [["unlimited", "1.8", "5055"]]


def test_an_unknown_kind_is_shown_as_a_key_value_table(tmp_path):
    data = {**_made("seds-drake new-study --out x.json"), "value": 1.234567,
            "nested": {"a": 1, "b": {"c": "text"}}, "rows": [{"x": 1}, {"x": 2.5}]}
    text = _page(tmp_path, "new.json", data)
    assert "## `new-study`" in text
    assert _rows(text, "`value`") == [["`value`", "1.235"]]
    assert _rows(text, "`nested.b.c`") == [["`nested.b.c`", "text"]]
    assert "`rows`:" in text and _rows(text, "2.5") == [["2.5"]]
    assert "`seds-drake new-study --out x.json` — 2025-03-04 05:06 UTC" in text


def test_a_file_without_provenance_says_so(tmp_path):
    text = _page(tmp_path, "old.json", {"value": 2})
    assert "## Other result" in text
    assert "`old.json` does not name the command, date or machine that made it." in text


def test_sections_follow_the_order_of_kinds(tmp_path):
    folder = tmp_path / "results"
    folder.mkdir()
    (folder / "a_bench.json").write_text(json.dumps(
        {"topic": "seds", **_made("seds-drake bench seds"), "rows": []}))
    (folder / "b_other.json").write_text(json.dumps({"value": 1}))
    (folder / "z_demo.json").write_text(json.dumps(
        {**_made("seds-drake demo"), "scenarios": {}, "summary": {}}))
    (folder / "notes.txt").write_text("not a result")
    text = R.build_page(folder).text
    titles = re.findall(r"^## (.*)$", text, flags=re.M)
    assert titles == ["Main job (`seds-drake demo`)", "SEDS evaluation", "Other result"]


# ------------------------------------------------------------------ bad files


def test_a_malformed_file_is_left_out_with_a_warning_naming_it(tmp_path):
    folder = tmp_path / "results"
    folder.mkdir()
    (folder / "broken.json").write_text('{"topic": "seds", ')
    (folder / "list.json").write_text("[1, 2]")
    (folder / "empty.jsonl").write_text("\n")
    (folder / "good.json").write_text(json.dumps({"value": 1}))
    with pytest.warns(R.ResultsWarning) as caught:
        page = R.build_page(folder)
    messages = [str(w.message) for w in caught]
    assert any(str(folder / "broken.json") in m and "not valid JSON" in m for m in messages)
    assert any(str(folder / "list.json") in m and "holds a list" in m for m in messages)
    assert any(str(folder / "empty.jsonl") in m and "no JSON records" in m for m in messages)
    assert len(page.skipped) == 3 and [r.path.name for r in page.results] == ["good.json"]
    assert "broken" not in page.text


def test_a_torn_line_of_a_jsonl_file_is_left_out_and_named(tmp_path):
    folder = tmp_path / "results"
    folder.mkdir()
    good = _sweep_record(5, None, 0.006, **_made("seds-drake sweep"))
    (folder / "sweep.jsonl").write_text(json.dumps(good) + "\n" + '{"n_components": 1')
    with pytest.warns(R.ResultsWarning, match=r"sweep\.jsonl: not valid JSON .*line 2"):
        page = R.build_page(folder)
    assert page.skipped == [] and "| 0.006 |" in page.text


def test_a_result_not_laid_out_as_its_kind_falls_back_to_a_plain_table(tmp_path):
    folder = tmp_path / "results"
    folder.mkdir()
    (folder / "bench_seds.json").write_text(json.dumps(
        {"topic": "seds", **_made("seds-drake bench seds"), "rows": 5}))
    with pytest.warns(R.ResultsWarning, match=r"bench_seds\.json: not laid out as a bench seds"):
        page = R.build_page(folder)
    assert "## bench seds (as found)" in page.text and "| `rows` | 5 |" in page.text


# ------------------------------------------------------------------ the command


def test_results_command_writes_the_page(tmp_path, capsys):
    folder = tmp_path / "results"
    folder.mkdir()
    (folder / "x.json").write_text(json.dumps({**_made("seds-drake thing"), "value": 3}))
    out = tmp_path / "docs" / "results.md"
    assert main(["results", "--dir", str(folder), "--out", str(out)]) == 0
    assert f"wrote {out} (1 result file from {folder})" in capsys.readouterr().out
    text = out.read_text()
    assert text.startswith("# Results\n") and f"`{folder.as_posix()}/`" in text
    assert "| `value` | 3 |" in text


def test_results_command_on_an_empty_folder(tmp_path, capsys):
    folder = tmp_path / "results"
    folder.mkdir()
    (folder / ".gitkeep").write_text("")
    out = tmp_path / "results.md"
    assert main(["results", "--dir", str(folder), "--out", str(out)]) == 0
    assert "No results in" in out.read_text()


def test_results_command_exit_codes(tmp_path, capsys):
    out = tmp_path / "results.md"
    assert main(["results", "--dir", str(tmp_path / "missing"), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "seds-drake results: error:" in err and "missing" in err and not out.exists()

    folder = tmp_path / "results"
    folder.mkdir()
    (folder / "bad.json").write_text("{")
    (folder / "good.json").write_text(json.dumps({"value": 1}))
    assert main(["results", "--dir", str(folder), "--out", str(out)]) == 1
    captured = capsys.readouterr()
    assert "warning:" in captured.err and str(folder / "bad.json") in captured.err
    assert "| `value` | 1 |" in out.read_text()

    blocker = tmp_path / "a_file"
    blocker.write_text("")
    assert main(["results", "--dir", str(folder), "--out", str(blocker / "r.md")]) == 2
    assert "cannot write the output" in capsys.readouterr().err


# ------------------------------------------------------------------ real commands


@pytest.fixture(scope="module")
def produced(tmp_path_factory):
    """A results folder written by quick runs of every command that writes a JSON result."""
    from seds_drake.ds.seds import random_stable_seds

    work = tmp_path_factory.mktemp("produced")
    folder = work / "results"
    folder.mkdir()
    model = str(random_stable_seds(3, 3, np.random.default_rng(0)).save(work / "m.npz"))
    runs = {
        "bench_seds.json": (["bench", "seds", "--components", "2", "--calls", "5", "--repeats",
                             "1", "--batch-size", "100", "--json", str(folder / "bench_seds.json")],
                            (0,)),
        "steady_state.json": (["steady-state", "--model", model, "--scales", "2", "--orders", "1",
                               "--duration", "0.3", "--out", str(folder / "steady_state.json"),
                               "--runs", str(work / "ss.jsonl")], (0,)),
        "random_starts.json": (["random-starts", "--model", model, "-n", "1", "--duration",
                                "0.3", "--out", str(folder / "random_starts.json"),
                                "--runs", str(work / "rs.jsonl")], (0, 1)),
        "scenario": (["scenario", "fast_all", "--model", model, "--out", str(work / "sc")], (0,)),
        "jerk_spikes.json": (["jerk-spikes", "--components", "2", "--max-iterations", "10",
                              "--png", str(work / "j.png"),
                              "--json", str(folder / "jerk_spikes.json")], (0,)),
        "jerk_map": (["study", "jerk-map", "--model", model, "-n", "11",
                      "--out", str(work / "jm")], (0,)),
        "sweep.jsonl": (["sweep", "--components", "2", "--bounds", "none", "--restarts", "1",
                         "--max-iterations", "10", "--quiet",
                         "--out", str(folder / "sweep.jsonl")], (0,)),
        "demo": (["demo", "--out", str(work / "report"), "--components", "2",
                  "--max-iterations", "20", "--no-replay", "--scenarios", "fast_all"], (0,)),
    }
    argvs = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name, (argv, codes) in runs.items():
            assert main(argv) in codes, name
            argvs[name] = argv
    (folder / "scenario.json").write_bytes((work / "sc" / "metrics_fast_all.json").read_bytes())
    (folder / "jerk_map.json").write_bytes((work / "jm" / "jerk_map.json").read_bytes())
    (folder / "demo.json").write_bytes((work / "report" / "metrics.json").read_bytes())
    argvs["scenario.json"] = argvs.pop("scenario")
    argvs["jerk_map.json"] = argvs.pop("jerk_map")
    argvs["demo.json"] = argvs.pop("demo")
    return folder, argvs


def test_every_json_a_command_writes_parses_strictly(produced):
    """No NaN or Infinity tokens (invalid JSON) in any file of any command, run logs included."""
    folder, _ = produced

    def refuse(name):
        raise AssertionError(f"invalid JSON constant {name}")

    files = [p for p in folder.parent.rglob("*") if p.suffix in (".json", ".jsonl")]
    assert len(files) >= 12
    for path in files:
        lines = path.read_text().splitlines() if path.suffix == ".jsonl" else [path.read_text()]
        for line in lines:
            json.loads(line, parse_constant=refuse)
    for model in folder.parent.rglob("*.npz"):
        with np.load(model, allow_pickle=False) as npz:
            if "__meta__" in npz.files:
                json.loads(str(npz["__meta__"]), parse_constant=refuse)


def test_every_command_stores_its_provenance(produced):
    folder, argvs = produced
    start = datetime.now(timezone.utc) - timedelta(hours=1)
    for name, argv in argvs.items():
        path = folder / name
        if path.suffix == ".jsonl":
            records = [json.loads(line) for line in path.read_text().splitlines()]
            records = [r for r in records if "format" not in r]  # the run log's header
        else:
            records = [json.loads(path.read_text())]
        for record in records:
            assert record["command"] == shlex.join(["seds-drake", *argv]), name
            created = datetime.fromisoformat(record["created"].replace("Z", "+00:00"))
            assert created > start, name
            assert record["machine"]["cpu_count"] == os.cpu_count(), name
    bench = json.loads((folder / "bench_seds.json").read_text())
    assert bench["topic"] == "seds" and bench["machine"]["blas_threads"] == 1


def test_the_page_of_real_results_has_a_section_for_each(produced, tmp_path):
    folder, argvs = produced
    out = tmp_path / "results.md"
    with warnings.catch_warnings():
        warnings.simplefilter("error", R.ResultsWarning)
        assert main(["results", "--dir", str(folder), "--out", str(out)]) == 0
    text = out.read_text()
    titles = re.findall(r"^## (.*)$", text, flags=re.M)
    assert titles == [
        "Main job (`seds-drake demo`)",
        "Closed-loop scenarios (thesis 5.3)",
        "Steady-state error against the scale (thesis Table 5.1)",
        "Reaching from random starts at scale 2",
        "Hyperparameter sweep (thesis Table 4.1)",
        "Jerk spikes with and without eigenvalue bounds, synthetic data (thesis 4.4)",
        "Jerk map of the scaled model",
        "SEDS evaluation",
    ]
    for argv in argvs.values():
        assert f"`{shlex.join(['seds-drake', *argv])}` — " in text
    assert _rows(text, "`fast_all`") and _rows(text, "2")  # scenario row, steady-state scale
