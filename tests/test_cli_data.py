"""The plot-data and demo commands run end to end."""

from __future__ import annotations

import os

import pytest

from seds_drake.cli import main

os.environ.setdefault("MPLBACKEND", "Agg")


def _is_png(path):
    return path.is_file() and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plot_data_with_lasa(tmp_path, lasa_dir, capsys):
    assert main(["plot-data", "--out", str(tmp_path), "--lasa-shape", "Sine",
                 "--lasa-dir", str(lasa_dir)]) == 0
    for name in ("synthetic_top.png", "synthetic_side.png", "lasa_Sine.png"):
        assert _is_png(tmp_path / name)
    assert "lasa_Sine.png" in capsys.readouterr().out


def test_plot_data_without_lasa_skips_with_a_message(tmp_path, capsys):
    assert main(["plot-data", "--out", str(tmp_path), "--lasa-dir", str(tmp_path / "none")]) == 0
    assert _is_png(tmp_path / "synthetic_top.png")
    assert not list(tmp_path.glob("lasa_*.png"))
    assert "skipping the LASA picture" in capsys.readouterr().out


def test_plot_data_unknown_shape_is_an_error(tmp_path, lasa_dir, capsys):
    assert main(["plot-data", "--out", str(tmp_path), "--lasa-shape", "Nope",
                 "--lasa-dir", str(lasa_dir)]) == 2
    assert "unknown LASA shape" in capsys.readouterr().err


def test_plot_quatds_writes_the_figure(tmp_path, pos_ori_dir, capsys):
    out = tmp_path / "img" / "quatds.png"
    args = ["plot-quatds", "--task", "bottle2shelf", "--data-dir", str(pos_ori_dir.parent)]
    assert main([*args, "--components", "2", "--demos", "0", "1", "--out", str(out)]) == 0
    assert _is_png(out)
    assert str(out) in capsys.readouterr().out


def test_plot_quatds_errors(tmp_path, pos_ori_dir, capsys):
    out = str(tmp_path / "q.png")
    data = ["--data-dir", str(pos_ori_dir.parent)]
    assert main(["plot-quatds", *data, "--demos", "99", "--out", out]) == 2
    assert "out of range" in capsys.readouterr().err
    assert main(["plot-quatds", *data, "--task", "nope", "--out", out]) == 2
    assert "nope.npy" in capsys.readouterr().err


def test_demo_command(tmp_path, capsys):
    import json

    out = tmp_path / "report"
    args = ["demo", "--out", str(out), "--components", "4", "--max-iterations", "150",
            "--scenarios", "fast_velocity_only", "fast_all"]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "demonstrations: 17" in text
    tuples = int(text.split("training tuples: ")[1].split()[0])
    assert 5_200 <= tuples <= 5_800
    for name in ("demonstrations_top", "demonstrations_side", "seds_rollouts", "tcp_scale5",
                 "joint_errors_scale5"):
        assert _is_png(out / f"{name}.png"), name
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics["scenarios"]) == {"fast_velocity_only", "fast_all"}
    assert all(m["finite"] for m in metrics["scenarios"].values())
    assert metrics["summary"]["training"]["stability_margin"] < 0
    replay = (out / "replay_fast_all.html").read_text()
    assert "<html" in replay.lower() and len(replay) > 10_000
    from seds_drake.ds.seds import SEDS

    assert SEDS.load(out / "seds_model.npz").stability_margin() < 0
    assert "fast_all" in text and "peak speed" in text


def test_demo_stages_are_a_list():
    from seds_drake.commands.demo import STAGES

    assert [name for name, _ in STAGES][:2] == [
        "load synthetic demonstrations", "pre-process (thesis 5.1.3)"]


def test_plotting_views_and_errors():
    import matplotlib.pyplot as plt
    import numpy as np

    from seds_drake.data import Demonstration
    from seds_drake.reporting.plotting import plot_demonstrations

    t = np.linspace(0, 1, 20)
    x = np.column_stack([t, t**2, -t])
    demo = Demonstration(t=t, x=x, x_dot=np.gradient(x, t, axis=0))
    for view in ("3d", "top", "side"):
        fig, ax = plot_demonstrations([demo], view=view)
        assert ax.lines or ax.collections
        plt.close(fig)
    fig, ax = plot_demonstrations(demo, view="top", arrows=False)
    # The top view puts the robot's right (-y) on the right: the horizontal axis is inverted.
    assert ax.get_xlim()[0] > ax.get_xlim()[1]
    plt.close(fig)
    with pytest.raises(ValueError, match="unknown view"):
        plot_demonstrations([demo], view="front")
    with pytest.raises(ValueError, match="Dataset or a non-empty list"):
        plot_demonstrations([])
