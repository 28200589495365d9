"""Obstacle layouts of one's own in a scenario file, as a user runs them with random-starts.

- every bad layout (a target inside an obstacle or its margin, overlapping grown
  obstacles, a degenerate or negative size, NaN, a missing field, an unknown
  shape or key) ends ``seds-drake random-starts`` with exit status 2 and one
  error line naming the problem, before any run;
- a missing ``center`` or ``shape`` is named (it was a sphere at the robot
  frame's origin, or a message about a sphere);
- overlapping grown obstacles are refused before the first run is started;
- a run that touches an obstacle and does not converge says how it ended;
- ``scenario`` names a target inside an obstacle in the robot frame;
- the streamlines picture fills each obstacle's section by its plane (cylinders too).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from seds_drake.diagrams.scenario_files import load_scenario

from seds_drake.cli import main
from seds_drake.data.synthetic import TARGET

BALL = "{name: ball, shape: sphere, center: [0.25, -0.45, 0.10], radius: 0.03}"

#: Scenario name -> (its obstacles, words the one error line must hold).
BAD = {
    "target_inside": ("[{name: crate, shape: box, center: [%g, %g, %g], size: [0.1, 0.1, 0.1]}]"
                      % tuple(TARGET), ("target", "inside obstacle 'crate'")),
    "target_in_margin": ("[{name: ball, shape: sphere, center: [%g, %g, %g], radius: 0.05}]"
                         % (TARGET[0], TARGET[1], TARGET[2] + 0.1),
                         ("target", "inside obstacle 'ball' or its margin")),
    "overlap": ("[%s, {name: right, shape: sphere, center: [0.25, -0.29, 0.10], radius: 0.03}]"
                % BALL, ("'ball' and 'right' overlap once grown",)),
    "degenerate": ("[{name: sheet, shape: box, center: [0.2, -0.3, 0.1], size: [0.1, 0.1, 0]}]",
                   ("'sheet'", "size (z)", "> 0")),
    "nan": ("[{name: ghost, shape: sphere, center: [0.2, .nan, 0.1], radius: 0.05}]",
            ("'ghost'", "center", "finite")),
    "no_length": ("[{name: stub, shape: cylinder, center: [0.2, -0.3, 0.1], radius: 0.03}]",
                  ("'stub'", "needs 'length'")),
    "no_center": ("[{name: lost, shape: sphere, radius: 0.03}]", ("'lost'", "center", "missing")),
    "no_shape": ("[{name: crate, center: [0.2, -0.5, 0.1], size: [0.1, 0.1, 0.1]}]",
                 ("'crate'", "shape is missing")),
    "cone": ("[{name: cone, shape: cone, center: [0.2, -0.3, 0.1], radius: 0.03}]",
             ("'cone'", "shape must be one of sphere, box, cylinder")),
    "negative": ("[{name: neg, shape: sphere, center: [0.2, -0.3, 0.1], radius: -0.05}]",
                 ("'neg'", "radius", "> 0")),
    "typo": ("[{name: typo, shape: sphere, centre: [0.2, -0.3, 0.1], radius: 0.05}]",
             ("centre", "did you mean 'center'")),
}


def _layouts(tmp_path) -> str:
    text = "".join(f"{name}:\n  obstacles: {obstacles}\n" for name, (obstacles, _) in BAD.items())
    path = tmp_path / "layouts.yaml"
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize("name", sorted(BAD))
def test_a_bad_layout_is_one_error_line_and_exit_2_before_any_run(name, tmp_path, capsys,
                                                                   seds_model):
    model = seds_model.save(tmp_path / "m.npz")
    out = tmp_path / "r.json"
    status = main(["random-starts", "--scenario-file", _layouts(tmp_path), "--scenario-name",
                   name, "--model", str(model), "-n", "3", "--n-jobs", "1", "--out", str(out)])
    err = capsys.readouterr().err
    errors = [line for line in err.splitlines() if "error:" in line]
    assert status == 2, err
    assert len(errors) == 1, err
    assert all(w in errors[0] for w in BAD[name][1]), errors[0]
    assert not out.exists()
    runs = out.with_suffix(".jsonl")
    assert not runs.exists() or all('"index"' not in line for line in runs.read_text().split("\n"))


@pytest.mark.parametrize("entry, words", [
    ("{name: lost, shape: sphere, radius: 0.03}", ("'lost'", "center [x, y, z] (m) is missing")),
    ("{name: crate, center: [0.2, -0.5, 0.1], size: [0.1, 0.1, 0.1]}",
     ("'crate'", "shape is missing (one of sphere, box, cylinder)")),
])
def test_a_missing_center_or_shape_is_named_not_defaulted(entry, words, tmp_path):
    path = tmp_path / "s.yaml"
    for where in (f"obstacles: [{entry}]", f"config: {{obstacles: [{entry}]}}"):
        path.write_text(f"mine:\n  {where}\n")
        with pytest.raises(ValueError) as err:
            load_scenario(scenario_file=path, scenario_name="mine")
        text = str(err.value)
        assert "\n" not in text and all(w in text for w in words), text
    # the fields that are given still load as before
    path.write_text(f"mine:\n  obstacles: [{BALL}]\n")
    field = load_scenario(scenario_file=path, scenario_name="mine").config.obstacle_field()
    assert field.obstacles[0].shape == "sphere"
    assert np.allclose(field.obstacles[0].center, [0.25, -0.45, 0.10])


@pytest.mark.filterwarnings("ignore::UserWarning")  # the fixture's model records no start box
def test_overlapping_grown_obstacles_are_refused_before_the_first_run(monkeypatch, seds_model):
    import seds_drake.diagrams.studies.random_starts as random_starts
    from seds_drake.diagrams.obstacle_runs import check_clear
    from seds_drake.diagrams.scenarios import get_scenario

    def no_runs(*args, **kwargs):
        raise AssertionError("a run was started")

    monkeypatch.setattr(random_starts, "run_tasks", no_runs)
    ball = {"name": "ball", "shape": "sphere", "center": [0.25, -0.45, 0.10], "radius": 0.03}
    right = {**ball, "name": "right", "center": [0.25, -0.29, 0.10]}  # 16 cm < 2 x 10.5 cm
    config = get_scenario("fast_all").config.replace(obstacles=[ball, right])
    with pytest.raises(ValueError, match="'ball' and 'right' overlap once grown by 0.075 m"):
        random_starts.random_start_study(seds_model, n=2, config=config, target=TARGET)
    with pytest.raises(ValueError, match="overlap once grown"):
        check_clear(config.obstacle_field(), {"target": TARGET})
    apart = {**right, "center": [0.25, -0.20, 0.10]}  # 25 cm: disjoint once grown
    check_clear(config.replace(obstacles=[ball, apart]).obstacle_field(), {"target": TARGET})


def test_a_colliding_run_that_stops_short_says_how_it_ended(seds_model):
    from seds_drake.diagrams.scenarios import get_scenario
    from seds_drake.diagrams.studies.model_file import ModelFile
    from seds_drake.diagrams.studies.random_starts import (
        demonstration_start_offsets,
        random_start_run,
    )

    # A ball at the shoulder (the robot frame's origin): the links touch it from the start,
    # and 0.05 s is too short to converge.
    ball = {"name": "ball", "shape": "sphere", "center": [0.0, 0.0, 0.0], "radius": 0.05}
    config = get_scenario("fast_all").config.replace(obstacles=[ball])
    record = random_start_run(ModelFile.of(seds_model), config, 0, 0, 0.05,
                              demonstration_start_offsets(), target=np.asarray(TARGET))
    assert record["status"] == "collision" and record["link_collision"]
    assert "touched obstacle 'ball'" in record["reason"]
    assert f"; final error {1000 * record['final_error_m']:.2f} mm" in record["reason"]
    json.dumps(record)  # the record stays plain JSON


def test_scenario_names_a_target_inside_an_obstacle_in_the_robot_frame(tmp_path, capsys,
                                                                       seds_model):
    """The obstacles are written in the robot frame, so is the target the refusal names."""
    model = seds_model.save(tmp_path / "m.npz")
    status = main(["scenario", "--scenario-file", _layouts(tmp_path), "--scenario-name",
                   "target_in_margin", "--model", str(model), "--out", str(tmp_path / "out")])
    errors = [line for line in capsys.readouterr().err.splitlines() if "error:" in line]
    assert status == 2 and len(errors) == 1, errors
    robot = f"target {np.round(np.asarray(TARGET, float), 4).tolist()} lies inside obstacle 'ball'"
    assert robot in errors[0], errors[0]


@pytest.mark.parametrize("obstacle, extent", [
    # an upright cylinder through the plane y = -0.45: the rectangle 2 r by its length
    ({"name": "pole", "shape": "cylinder", "center": [0.30, -0.45, 0.10], "radius": 0.03,
      "length": 0.40}, [[0.27, -0.10], [0.33, 0.30]]),
    # a box turned 90 degrees about x: its y and z sizes swap in the section
    ({"name": "slab", "shape": "box", "center": [0.25, -0.45, 0.05], "size": [0.10, 0.20, 0.04],
      "rpy_deg": [90.0, 0.0, 0.0]}, [[0.20, -0.05], [0.30, 0.15]]),
])
def test_the_streamlines_picture_fills_each_obstacles_section(obstacle, extent, seds_model):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from seds_drake.reporting.obstacle_plots import plot_streamlines

    fig = plot_streamlines(seds_model, [obstacle], 0.03, 0.045, target=TARGET, n=15)
    for ax in fig.axes[:2]:  # before and after
        filled = [c for c in ax.collections if getattr(c, "filled", False)]
        assert len(filled) == 1, ax.get_title()
        corners = np.vstack([p.vertices for p in filled[0].get_paths()])
        step = 0.7 / 149  # the fine grid's spacing (half_width 0.35, 10 n points)
        assert np.allclose([corners.min(axis=0), corners.max(axis=0)], extent, atol=step)
    plt.close(fig)
