"""The user's own demonstrations: each file format trains the model the Python API trains.

A small set (3 synthetic demonstrations, sampled at uneven time stamps) is
written as a CSV folder, as one CSV with a ``demo`` column, as an ``.npz``
archive and as a ROS 2 bag (with rosbags' own writer); each is read back
through its ``--data`` spec and trained with the same settings and seed as the
Python API on the arrays themselves, and the parameters agree to 1e-9.
The command forms of the issue run through ``seds_drake.cli.main``.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from seds_drake.cli import main
from seds_drake.data import (
    Demonstration,
    load_training_data,
    preprocess,
    record_task,
    synthetic_reaching,
)
from seds_drake.ds.seds import SEDS
from seds_drake.training import EigenvalueBounds

K = 3
BOUNDS = EigenvalueBounds.from_alpha(1e-3).as_tuple()


@pytest.fixture(scope="module")
def arrays():
    """(t, x, q) of 3 demonstrations at uneven stamps (5-15 ms apart), metres."""
    rng = np.random.default_rng(3)
    out = []
    for demo in synthetic_reaching(0)[:3]:
        idx = np.cumsum(rng.integers(5, 16, size=len(demo.t)))
        idx = np.concatenate([[0], idx[idx < len(demo.t)]])
        out.append((demo.t[idx] + 100.0, demo.x[idx], demo.q[idx]))
    return out


def _fit(data):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return SEDS(n_components=K, eigenvalue_bounds=BOUNDS, random_state=0).fit(data.x,
                                                                                   data.x_dot)


@pytest.fixture(scope="module")
def api_model(arrays):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        data = preprocess([Demonstration(t=t, x=x, q=q) for t, x, q in arrays])
    return data, _fit(data)


def _rows(t, x, q=None):
    cols = [t, x] if q is None else [t, x, q]
    return np.column_stack(cols)


def _write_csv(path, header, rows, demo_ids=None):
    lines = [",".join(header)]
    for i, row in enumerate(rows):
        cells = [repr(float(v)) for v in row]
        if demo_ids is not None:
            cells.insert(1, demo_ids[i])
        lines.append(",".join(cells))
    path.write_text("\n".join(lines) + "\n")


def write_csv_folder(folder, arrays, with_q=False):
    folder.mkdir()
    header = ["t", "x", "y", "z"] + (["qw", "qx", "qy", "qz"] if with_q else [])
    for i, (t, x, q) in enumerate(arrays):
        _write_csv(folder / f"demo{i}.csv", header, _rows(t, x, q if with_q else None))
    return folder


def write_csv_with_demo_column(path, arrays):
    """One file; the demos' rows interleaved in blocks, the demo column second."""
    header = ["t", "demo", "x", "y", "z"]
    blocks = []
    for i, (t, x, _) in enumerate(arrays):
        rows = _rows(t, x)
        for start in range(0, len(rows), 40):
            blocks.append((start, i, rows[start:start + 40]))
    blocks.sort(key=lambda b: (b[0], b[1]))
    rows = np.vstack([b[2] for b in blocks])
    ids = [f"run-{b[1]}" for b in blocks for _ in range(len(b[2]))]
    _write_csv(path, header, rows, ids)
    return path


def write_npz(path, arrays):
    np.savez(path, **{f"t_{i}": t for i, (t, _, _) in enumerate(arrays)},
             **{f"x_{i}": x for i, (_, x, _) in enumerate(arrays)},
             **{f"q_{i}": q for i, (_, _, q) in enumerate(arrays)})
    return path


def write_ros2_bag(folder, arrays, topic="/tcp_pose"):
    """One ROS 2 bag per demonstration (PoseStamped), in ``folder``."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    Pose = store.types["geometry_msgs/msg/PoseStamped"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    Point = store.types["geometry_msgs/msg/Point"]
    Quat = store.types["geometry_msgs/msg/Quaternion"]
    PoseT = store.types["geometry_msgs/msg/Pose"]
    folder.mkdir()
    for i, (t, x, q) in enumerate(arrays):
        with Writer(folder / f"demo{i}", version=9) as writer:
            conn = writer.add_connection(topic, Pose.__msgtype__, typestore=store)
            for ti, xi, qi in zip(t, x, q, strict=True):
                sec = int(np.floor(ti))
                nsec = int(round((ti - sec) * 1e9))
                msg = Pose(
                    header=Header(stamp=Time(sec=sec, nanosec=nsec), frame_id="base"),
                    pose=PoseT(position=Point(x=xi[0], y=xi[1], z=xi[2]),
                               orientation=Quat(x=qi[1], y=qi[2], z=qi[3], w=qi[0])),
                )
                writer.write(conn, int(ti * 1e9), store.serialize_cdr(msg, Pose.__msgtype__))
    return folder


def _assert_same_model(model, reference, atol=1e-9):
    np.testing.assert_allclose(model.priors_, reference.priors_, rtol=0, atol=atol)
    np.testing.assert_allclose(model.means_, reference.means_, rtol=0, atol=atol)
    np.testing.assert_allclose(model.covariances_, reference.covariances_, rtol=0, atol=atol)


def _load(spec, units=None):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_training_data(spec, units=units)


@pytest.mark.parametrize("form", ["csv_folder", "csv_demo_column", "npz", "ros2_bag"])
def test_each_format_trains_the_api_model(form, arrays, api_model, tmp_path):
    data_api, model_api = api_model
    if form == "csv_folder":
        spec = f"csv:{write_csv_folder(tmp_path / 'demos', arrays)}"
    elif form == "csv_demo_column":
        spec = f"csv:{write_csv_with_demo_column(tmp_path / 'all.csv', arrays)}"
    elif form == "npz":
        spec = f"npz:{write_npz(tmp_path / 'demos.npz', arrays)}"
    else:
        spec = f"bag:{write_ros2_bag(tmp_path / 'bags', arrays)}:/tcp_pose"
    data = _load(spec)
    assert data.n_demos == 3 and data.units == "m"
    # Stamps through a bag's (sec, nanosec) differ in the last bits; the files are exact.
    exact = form != "ros2_bag"
    np.testing.assert_allclose(data.x, data_api.x, rtol=0, atol=0 if exact else 1e-12)
    np.testing.assert_allclose(data.x_dot, data_api.x_dot, rtol=1e-9 if not exact else 0,
                               atol=0 if exact else 1e-9)
    _assert_same_model(_fit(data), model_api)


def test_orientations_come_through_csv_npz_and_bags(arrays, tmp_path):
    from seds_drake.data import load_bag, load_csv, load_npz

    sets = {
        "csv": load_csv(write_csv_folder(tmp_path / "q", arrays, with_q=True)),
        "npz": load_npz(write_npz(tmp_path / "q.npz", arrays)),
        "bag": load_bag(write_ros2_bag(tmp_path / "b", arrays), "/tcp_pose"),
    }
    for name, demos in sets.items():
        assert len(demos) == 3, name
        for demo, (t, x, q) in zip(demos, arrays, strict=True):
            np.testing.assert_allclose(demo.q, q, atol=1e-12, err_msg=name)
            np.testing.assert_allclose(demo.x, x, atol=1e-15, err_msg=name)
            np.testing.assert_allclose(demo.t, t, atol=1e-6 if name == "bag" else 0)


def test_x_dot_is_optional_and_comes_from_uneven_stamps():
    t = np.array([0.0, 0.1, 0.15, 0.35, 0.4, 0.7])
    x = np.column_stack([t**2, 3.0 * t, np.ones_like(t)])
    demo = Demonstration(t=t, x=x)
    # Second-order differences are exact for quadratics, also on uneven stamps.
    np.testing.assert_allclose(demo.x_dot, np.column_stack([2 * t, 3 + 0 * t, 0 * t]),
                               atol=1e-12)


def test_the_model_file_records_units_region_and_attractor(arrays, api_model, tmp_path):
    data, model = api_model
    record_task(model, data)
    path = model.save(tmp_path / "m.npz")
    back = SEDS.load(path)
    assert back.units_ == "m"
    starts = np.array([data.x[data.demo_index == i][0] for i in range(3)])
    np.testing.assert_array_equal(back.start_region_, [starts.min(0), starts.max(0)])
    np.testing.assert_allclose(back.data_attractor_, np.mean([x[-1] for _, x, _ in arrays], 0))
    assert "units=m" in repr(back)


# --------------------------------------------------------------- the command forms


def test_train_csv_folder_command(arrays, tmp_path, monkeypatch, capsys):
    folder = write_csv_folder(tmp_path / "DIR", arrays)
    monkeypatch.chdir(tmp_path)
    assert main(["train", "--data", f"csv:{folder.name}", "-K", "5", "--alpha", "1e-3",
                 "--out", "m.npz", "--quiet"]) == 0
    model = SEDS.load(tmp_path / "m.npz")
    data = _load(f"csv:{folder}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        expected = SEDS(n_components=5, eigenvalue_bounds=BOUNDS, random_state=0).fit(
            data.x, data.x_dot)
    _assert_same_model(model, expected)
    assert model.units_ == "m" and model.start_region_.shape == (2, 3)


def test_train_csv_file_in_millimetres_command(arrays, tmp_path, monkeypatch):
    rows = [np.column_stack([t, 1000.0 * x]) for t, x, _ in arrays]
    _write_csv(tmp_path / "FILE.csv", ["t", "demo", "x", "y", "z"], np.vstack(rows),
               [str(i) for i, r in enumerate(rows) for _ in range(len(r))])
    monkeypatch.chdir(tmp_path)
    assert main(["train", "--data", "csv:FILE.csv", "--units", "mm", "-K", "5",
                 "--out", "m.npz", "--quiet"]) == 0
    model = SEDS.load(tmp_path / "m.npz")
    assert model.units_ == "mm" and "units=mm" in repr(model)
    # The thresholds follow the units: the same rows are kept as from the metre file.
    in_m = _load(f"csv:{write_csv_folder(tmp_path / 'm', arrays)}")
    in_mm = _load("csv:FILE.csv", units="mm")
    np.testing.assert_array_equal(in_mm.demo_index, in_m.demo_index)
    np.testing.assert_allclose(in_mm.x, 1000.0 * in_m.x, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(model.start_region_, 1000.0 * in_m.start_region(), rtol=1e-12)
    # The default bound is the thesis's 1e-3 m^2 in mm^2.
    assert model.eigenvalue_bounds == pytest.approx((1e3, 1e5))


def test_a_model_in_millimetres_is_refused_by_the_arm(arrays, tmp_path):
    from seds_drake.core.units import require_metres

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        data = preprocess([Demonstration(t=t, x=1000 * x) for t, x, _ in arrays], units="mm")
    model = record_task(_fit(data), data)
    with pytest.raises(ValueError, match="the model is in mm but the arm is in metres"):
        require_metres(model)
    model.units_ = "m"
    require_metres(model)
    del model.units_
    require_metres(model)  # files older than units: taken as metres


def test_train_help_shows_defaults_and_units(capsys):
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for piece in ("number of Gaussians K (default: 10)", "(default: 1)", "(default: 1000)",
                  "(default: seds_model.npz)", "1e-3 m^2", "--no-bounds", "--solver",
                  "--objective", "--units", "--urdf", "--frame", "(default: 0)"):
        assert piece in text, piece


def test_train_solver_and_objective_choices_match_the_training_code():
    from seds_drake.commands.train import OBJECTIVE_CHOICES, SOLVER_CHOICES
    from seds_drake.training.objectives import OBJECTIVES
    from seds_drake.training.solve import SOLVERS

    assert SOLVER_CHOICES == SOLVERS
    assert OBJECTIVE_CHOICES == OBJECTIVES


def test_train_alpha_and_no_bounds_contradict(tmp_path, capsys):
    assert main(["train", "--alpha", "1e-3", "--no-bounds", "--out",
                 str(tmp_path / "m.npz")]) == 2
    assert "--alpha and --no-bounds" in capsys.readouterr().err


def test_a_bare_file_name_is_answered_with_the_spec_to_use(capsys, tmp_path):
    assert main(["train", "--data", "demo0.csv", "--out", str(tmp_path / "m.npz")]) == 2
    assert "csv:demo0.csv" in capsys.readouterr().err


def test_the_reaching_diagram_refuses_a_model_in_millimetres(arrays):
    from seds_drake.diagrams.reaching import ReachingConfig, build_reaching_diagram

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        data = preprocess([Demonstration(t=t, x=1000 * x) for t, x, _ in arrays], units="mm")
    model = record_task(_fit(data), data)
    with pytest.raises(ValueError, match="the model is in mm but the arm is in metres"):
        build_reaching_diagram(ReachingConfig(), model)


def test_sweep_takes_a_csv_folder(arrays, tmp_path, capsys):
    import json

    folder = write_csv_folder(tmp_path / "demos", arrays)
    out = tmp_path / "s.jsonl"
    assert main(["sweep", "--data", f"csv:{folder}", "--components", "2", "--bounds", "1e-3",
                 "--restarts", "1", "--out", str(out), "--quiet"]) == 0
    records = [json.loads(line) for line in out.read_text().splitlines()]
    cells = [r for r in records if r.get("data") == f"csv:{folder}" and "n_components" in r]
    assert cells and cells[0]["n_components"] == 2, records


def test_the_guides_python_example_runs(arrays, tmp_path, monkeypatch):
    import re
    from pathlib import Path

    guide = (Path(__file__).resolve().parents[1] / "docs" / "guide.md").read_text()
    section = guide[guide.index("## Your own demonstrations"):]
    code = re.search(r"```python\n(.*?)```", section, re.DOTALL).group(1)
    monkeypatch.chdir(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        exec(compile(code, "guide.md", "exec"), {"my_recordings": [(t, x) for t, x, _ in arrays]})
    back = SEDS.load(tmp_path / "m.npz")
    assert back.units_ == "m" and back.start_region_.shape == (2, 3)
