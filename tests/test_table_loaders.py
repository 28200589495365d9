"""csv: and npz: loaders: what they read, and one-line errors naming file, row and column."""

from __future__ import annotations

import numpy as np
import pytest

from seds_drake.data import load_csv, load_npz, load_training_data


def _csv(path, text):
    path.write_text(text)
    return path


GOOD = "t,x,y,z\n" + "".join(f"{0.1 * i},{i},{2 * i},{-i}\n" for i in range(6))


def test_a_csv_file_is_one_demonstration_with_velocities_from_the_stamps(tmp_path):
    (demo,) = load_csv(_csv(tmp_path / "a.csv", GOOD))
    assert demo.name == "a.csv" and demo.q is None
    np.testing.assert_allclose(demo.x_dot, np.tile([10.0, 20.0, -10.0], (6, 1)))


def test_columns_in_any_order_comments_blank_lines_and_2d(tmp_path):
    text = "# recorded 2026\n\ny,t,x\n" + "".join(f"{2 * i},{0.1 * i},{i}\n" for i in range(6))
    (demo,) = load_csv(_csv(tmp_path / "b.csv", text))
    assert demo.dim == 2
    np.testing.assert_allclose(demo.x[:, 1], 2 * demo.x[:, 0])


def test_a_folder_is_read_in_name_order(tmp_path):
    _csv(tmp_path / "2.csv", GOOD)
    _csv(tmp_path / "1.csv", GOOD.replace(",-", ",+"))
    (tmp_path / "notes.txt").write_text("ignored")
    demos = load_csv(tmp_path)
    assert [d.name for d in demos] == ["1.csv", "2.csv"]


def test_quaternions_are_normalised_and_sign_continuous(tmp_path):
    rows = "".join(f"{0.1 * i},{i},0,0,{2 if i < 3 else -2},0,0,0\n" for i in range(6))
    (demo,) = load_csv(_csv(tmp_path / "q.csv", "t,x,y,z,qw,qx,qy,qz\n" + rows))
    np.testing.assert_allclose(demo.q, np.tile([1.0, 0, 0, 0], (6, 1)))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("t,x,y,z\n0,0,0,0\n0.1,0,abc,0\n", r"bad.csv: row 3, column 'y': 'abc' is not a number"),
        ("t,x,y,z\n0,0,0,0\n0.1,0,nan,0\n", r"bad.csv: row 3, column 'y': 'nan' is not finite"),
        ("t,x,y,z\n0,0,0,0\n0.1,0,0\n", r"bad.csv: row 3 has 3 cells, the header names 4"),
        ("t,x,y,w\n0,0,0,0\n", r"bad.csv: row 1, column 'w': unknown column"),
        ("t,x,z\n0,0,0\n", r"bad.csv: no column 'y'"),
        ("t,x,y,z,qw,qx\n0,0,0,0,1,0\n", r"but not qy, qz"),
        ("t,x,y,z\n" + "".join(f"{t},0,0,0\n" for t in (0, 0.1, 0.2, 0.2, 0.3)),
         r"bad.csv: row 5, column 't': 0.2 s does not follow 0.2 s of row 4"),
        ("t,x,y,z\n0,0,0,0\n0.1,0,0,0\n", r"bad.csv has 2 rows; at least 5"),
        ("t,x,y,x\n0,0,0,0\n", r"row 1: column 'x' appears twice"),
        ("# only a comment\n", r"bad.csv: no header row"),
        ("t,x,y,z\n", r"bad.csv: no data rows"),
        ("t,x,y,z,qw,qx,qy,qz\n" + "".join(f"{0.1 * i},0,0,0,0,0,0,0\n" for i in range(5)),
         r"bad.csv: row 2, column 'qw': the quaternion .* has norm zero"),
    ],
)
def test_malformed_csv_gets_one_line_naming_file_row_and_column(tmp_path, text, message):
    with pytest.raises(ValueError, match=message) as info:
        load_csv(_csv(tmp_path / "bad.csv", text))
    assert "\n" not in str(info.value)


def test_the_demo_column_splits_and_names_demonstrations(tmp_path):
    rows = "".join(f"{0.1 * (i // 2)},{'ab'[i % 2]},{i},0,0\n" for i in range(12))
    demos = load_csv(_csv(tmp_path / "d.csv", "t,demo,x,y,z\n" + rows))
    assert [d.name for d in demos] == ["d.csv demo a", "d.csv demo b"]
    np.testing.assert_array_equal(demos[1].x[:, 0], [1, 3, 5, 7, 9, 11])
    bad = "t,demo,x,y,z\n" + rows.replace("0.2,a", "0.05,a")
    with pytest.raises(ValueError, match=r"row 6, column 't'.*d.csv demo a"):
        load_csv(_csv(tmp_path / "d.csv", bad))


def test_a_binary_file_is_not_a_csv(tmp_path):
    (tmp_path / "b.csv").write_bytes(b"\xff\xfe\x00t,x\x00\x81")
    with pytest.raises(ValueError, match="b.csv is not a readable CSV text file"):
        load_csv(tmp_path / "b.csv")


def test_missing_paths_and_empty_folders(tmp_path):
    with pytest.raises(FileNotFoundError, match="not found"):
        load_csv(tmp_path / "none.csv")
    with pytest.raises(FileNotFoundError, match="no .csv files"):
        load_csv(tmp_path)


def test_files_of_different_dimensions_are_refused(tmp_path):
    _csv(tmp_path / "1.csv", GOOD)
    _csv(tmp_path / "2.csv", "t,x,y\n" + "".join(f"{0.1 * i},{i},0\n" for i in range(6)))
    with pytest.raises(ValueError, match="2.csv: 2-D positions, but 1.csv has 3-D"):
        load_csv(tmp_path)


def _demo(n=6, d=3):
    return np.linspace(0, 1, n), np.arange(n * d, dtype=float).reshape(n, d)


def test_npz_reads_numbered_and_plain_sets(tmp_path):
    t, x = _demo()
    np.savez(tmp_path / "a.npz", t_0=t, x_0=x, t_1=t, x_1=2 * x)
    demos = load_npz(tmp_path / "a.npz")
    assert [d.name for d in demos] == ["a.npz #0", "a.npz #1"]
    np.testing.assert_array_equal(demos[1].x, 2 * x)
    np.savez(tmp_path / "b.npz", t=t, x=x)
    assert len(load_npz(tmp_path / "b.npz")) == 1


@pytest.mark.parametrize(
    ("arrays", "message"),
    [
        ({"t_0": "T", "x_0": "X", "v_0": "X"}, r"unknown array 'v_0'"),
        ({"t_0": "T", "x_0": "X", "t_2": "T", "x_2": "X"}, r"no t_1 / x_1"),
        ({"t_0": "T"}, r"array x_0 is missing"),
        ({"t_0": "T", "x_0": "XNAN"}, r"array x_0, row 2, column 1: nan is not finite"),
        ({"t_0": "TBACK", "x_0": "X"}, r"array t_0, row 3: .* does not follow"),
        ({"t_0": "T", "x_0": "X", "q_0": "Q", "t_1": "T", "x_1": "X"}, r"q_0 is given but not q_1"),
        ({"t_0": "T", "x_0": "X4"}, r"x_0 has shape \(6, 4\)"),
        ({"t": "T", "x": "X", "t_0": "T", "x_0": "X"}, r"mixes plain"),
    ],
)
def test_malformed_npz_names_the_array(tmp_path, arrays, message):
    t, x = _demo()
    values = {"T": t, "X": x, "X4": np.zeros((6, 4)), "Q": np.tile([1.0, 0, 0, 0], (6, 1))}
    values["XNAN"] = x.copy()
    values["XNAN"][2, 1] = np.nan
    values["TBACK"] = t.copy()
    values["TBACK"][3] = t[1]
    np.savez(tmp_path / "bad.npz", **{k: values[v] for k, v in arrays.items()})
    with pytest.raises(ValueError, match=message) as info:
        load_npz(tmp_path / "bad.npz")
    assert "bad.npz" in str(info.value)


def test_npz_that_is_not_an_archive(tmp_path):
    (tmp_path / "x.npz").write_text("not a zip")
    with pytest.raises(ValueError, match="not a readable .npz archive"):
        load_npz(tmp_path / "x.npz")


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_units_reach_the_dataset_and_contradictions_are_errors(tmp_path):
    t = np.linspace(0.0, 2.0, 201)
    s = np.clip((t - 0.3) / 1.4, 0, 1)
    x = 300.0 * (s**3 * (10 - 15 * s + 6 * s**2))[:, None] * np.array([1.0, 0.5, 0.0])
    np.savez(tmp_path / "mm.npz", t_0=t, x_0=x)
    data = load_training_data(f"npz:{tmp_path / 'mm.npz'}", units="mm")
    assert data.units == "mm"
    np.testing.assert_allclose(data.attractor, x[-1])
    with pytest.raises(ValueError, match="--units m: lasa:Angle is in mm"):
        load_training_data("lasa:Angle", units="m")
    with pytest.raises(ValueError, match="--units must be one of m, cm, mm"):
        load_training_data(f"npz:{tmp_path / 'mm.npz'}", units="inch")
    with pytest.raises(ValueError, match="--urdf and --frame are for joints"):
        load_training_data(f"npz:{tmp_path / 'mm.npz'}", urdf="arm.urdf")
