"""Joint logs (``joints:PATH``): TCP poses by forward kinematics, checked independently.

The project's arm is checked against the diagram layer's own plant (the URDF
text loaded by :func:`seds_drake.diagrams.arm.make_arm_plant`, another loading
path); another robot, given by ``urdf``/``frame``, against the closed form of a
planar two-link arm.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from seds_drake.cli import main
from seds_drake.core.constants import NULL_SPACE_NOMINAL_7DOF_RAD
from seds_drake.data import ForwardKinematics, load_joint_log
from seds_drake.ds.seds import SEDS


def _write_log(path, t, q, demo=None):
    n = q.shape[1]
    header = ["t", *(f"q{i}" for i in range(1, n + 1))] + (["demo"] if demo is not None else [])
    lines = [",".join(header)]
    for i, (ti, qi) in enumerate(zip(t, q, strict=True)):
        cells = [repr(float(ti)), *(repr(float(v)) for v in qi)]
        if demo is not None:
            cells.append(str(demo[i]))
        lines.append(",".join(cells))
    path.write_text("\n".join(lines) + "\n")
    return path


def _joint_path(n, samples=60):
    """A known smooth joint path around the nominal posture, at uneven stamps."""
    t = np.cumsum(np.concatenate([[0.0], np.linspace(0.008, 0.015, samples - 1)]))
    phase = np.arange(1, n + 1)
    q = NULL_SPACE_NOMINAL_7DOF_RAD[:n] + 0.4 * np.sin(2.0 * t[:, None] + phase)
    return t, q


@pytest.mark.parametrize("n_dof", [7, 5])
def test_the_arm_log_gives_the_plants_forward_kinematics(n_dof, tmp_path):
    from seds_drake.diagrams.arm import make_arm_plant
    from seds_drake.diagrams.workspace import tcp_orientation, tcp_position

    t, q = _joint_path(n_dof)
    (demo,) = load_joint_log(_write_log(tmp_path / "log.csv", t, q))
    arm, _ = make_arm_plant(n_dof)
    expected = np.array([tcp_position(arm, qi) for qi in q])
    np.testing.assert_allclose(demo.x, expected, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(demo.t, t)
    for got, qi in zip(demo.q, q, strict=True):
        want = tcp_orientation(arm, qi)
        assert min(np.abs(got - want).max(), np.abs(got + want).max()) < 1e-9
    # Orientations are sign-continuous along the log.
    assert np.all(np.sum(demo.q[1:] * demo.q[:-1], axis=1) > 0)


PLANAR = """<?xml version="1.0"?>
<robot name="planar">
  <link name="base"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l1"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tip"/>
  <joint name="a" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.2"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="b" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="tip_weld" type="fixed"><parent link="l2"/><child link="tip"/><origin xyz="0.3 0 0"/></joint>
</robot>
"""  # noqa: E501


def test_another_robot_by_urdf_and_frame_matches_the_closed_form(tmp_path):
    urdf = tmp_path / "planar.urdf"
    urdf.write_text(PLANAR)
    t = np.linspace(0.0, 1.0, 30)
    q = np.column_stack([0.3 + t, -0.5 + 2.0 * t**2])
    (demo,) = load_joint_log(_write_log(tmp_path / "log.csv", t, q), urdf=urdf, frame="tip")
    a, b = q[:, 0], q[:, 1]
    expected = np.column_stack([0.5 * np.cos(a) + 0.3 * np.cos(a + b),
                                0.5 * np.sin(a) + 0.3 * np.sin(a + b), np.full_like(a, 0.2)])
    np.testing.assert_allclose(demo.x, expected, rtol=0, atol=1e-12)
    half = 0.5 * (a + b)  # a rotation about z by a + b
    np.testing.assert_allclose(np.abs(demo.q), np.abs(np.column_stack(
        [np.cos(half), 0 * a, 0 * a, np.sin(half)])), atol=1e-12)
    fk = ForwardKinematics(urdf, "tip")
    assert fk.joint_names == ("a", "b") and fk.n_positions == 2


def test_robot_errors_name_the_option(tmp_path):
    urdf = tmp_path / "planar.urdf"
    urdf.write_text(PLANAR)
    with pytest.raises(ValueError, match="needs --frame"):
        ForwardKinematics(urdf)
    with pytest.raises(ValueError, match=r"--frame 'hand'.*tip"):
        ForwardKinematics(urdf, "hand")
    with pytest.raises(FileNotFoundError, match="--urdf"):
        ForwardKinematics(tmp_path / "none.urdf", "tip")
    t, q = _joint_path(3, 10)
    log = _write_log(tmp_path / "log.csv", t, q)
    with pytest.raises(ValueError, match=r"3 joint columns, but planar.urdf has 2"):
        load_joint_log(log, urdf=urdf, frame="tip")
    with pytest.raises(ValueError, match=r"3 joint columns, but arm7.urdf has 7"):
        load_joint_log(log)
    gap = tmp_path / "gap.csv"
    gap.write_text("t,q1,q3\n" + "".join(f"{i},0,0\n" for i in range(6)))
    with pytest.raises(ValueError, match="has q3 but no q2"):
        load_joint_log(gap, urdf=urdf, frame="tip")
    bad = tmp_path / "bad.csv"
    bad.write_text("t,q1,q2\n0,0,0\n0.1,0,zero\n")
    with pytest.raises(ValueError, match=r"bad.csv: row 3, column 'q2': 'zero' is not a number"):
        load_joint_log(bad, urdf=urdf, frame="tip")


def reaching_joint_log(path):
    """Four kinesthetic-like reaches of the arm to one posture: rest, minimum jerk, rest."""
    goal = NULL_SPACE_NOMINAL_7DOF_RAD + np.array([0.2, 0.1, 0.0, 0.3, 0.0, 0.0, 0.0])
    offsets = np.array([[0.5, 0.3, 0.2, -0.4, 0.1, 0, 0], [-0.5, 0.2, -0.2, -0.5, 0.0, 0, 0],
                        [0.3, -0.4, 0.3, 0.4, -0.1, 0, 0], [-0.3, -0.3, -0.3, 0.5, 0.1, 0, 0]])
    t = np.arange(0.0, 2.6, 0.01)
    s = np.clip((t - 0.3) / 2.0, 0.0, 1.0)
    s = s**3 * (10 - 15 * s + 6 * s**2)
    rows, ids = [], []
    for i, off in enumerate(offsets):
        rows.append(np.column_stack([t, goal + off * (1.0 - s)[:, None]]))
        ids += [i] * len(t)
    rows = np.vstack(rows)
    return _write_log(path, rows[:, 0], rows[:, 1:], ids)


def test_train_from_a_joint_log_command(tmp_path, monkeypatch):
    reaching_joint_log(tmp_path / "FILE.csv")
    monkeypatch.chdir(tmp_path)
    assert main(["train", "--data", "joints:FILE.csv", "-K", "5", "--out", "m.npz",
                 "--quiet"]) == 0
    model = SEDS.load(tmp_path / "m.npz")
    assert model.units_ == "m" and model.n_features_in_ == 3
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        demos = load_joint_log(tmp_path / "FILE.csv")
    np.testing.assert_allclose(model.data_attractor_, demos[0].x[-1], atol=1e-12)
    assert model.is_stable()


def test_units_other_than_metres_contradict_forward_kinematics(tmp_path, capsys):
    reaching_joint_log(tmp_path / "FILE.csv")
    assert main(["train", "--data", f"joints:{tmp_path / 'FILE.csv'}", "--units", "mm",
                 "--out", str(tmp_path / "m.npz")]) == 2
    assert "forward kinematics gives metres" in capsys.readouterr().err
