"""Obstacles in the closed loop: the fast tick's obstacle branch against the modular diagram.

- with obstacles the fast tick (one compiled call) and the modular diagram
  (ObstacleModulationSystem in place of SedsSystem) give the same motor torques
  within 1e-9, with and without the speed limit;
- the obstacles change the run (the modulated references differ from SEDS's);
- the obstacles are in the scene graph (so a Meshcat replay draws them).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import seds_drake.diagrams.scenarios as scenarios_module
from seds_drake.diagrams.reaching import build_reaching_diagram
from seds_drake.diagrams.scenarios import get_scenario, run_scenario

from seds_drake.data.synthetic import TARGET

CONTROL_PERIOD = 1e-3
OBSTACLE_SCENARIOS = Path(scenarios_module.__file__).with_name("obstacle_scenarios.yaml")


def _obstacle_scenario(name: str):
    from seds_drake.diagrams.scenario_files import load_scenario

    return load_scenario(scenario_file=OBSTACLE_SCENARIOS, scenario_name=name)


def _sphere_between(start_offset, radius=0.04):
    """A sphere halfway between the start and the target (robot frame)."""
    centre = np.asarray(TARGET) + 0.5 * np.asarray(start_offset)
    return [{"name": "ball", "shape": "sphere", "center": centre.tolist(), "radius": radius}]


def _tick_torques(run, fast: bool) -> dict[int, np.ndarray]:
    # As in test_reaching_controller: the modular logger at t holds the torque of t - T.
    times = run.t if fast else run.t - CONTROL_PERIOD
    return {
        round(t * 1e6): u for t, u in zip(times, run["motor_torque"], strict=True) if fast or t >= 0
    }


@pytest.mark.parametrize(("max_speed", "link_clearance", "obstacle_speed"),
                         [(None, False, None), (0.8, False, None), (None, True, None),
                          (0.8, False, 0.15)])  # fmt: skip
def test_fast_and_modular_give_the_same_torques_with_obstacles(
    seds_model, max_speed, link_clearance, obstacle_speed
):
    torques, refs = {}, {}
    runs = ("fast", "modular", "free") + (("unprotected",) if link_clearance else ())
    for controller in runs:
        scenario = get_scenario("fast_all")
        scenario.duration = 0.6
        obstacles = [] if controller == "free" else _sphere_between(scenario.start_offset)
        scenario.config = scenario.config.replace(
            controller="modular" if controller == "modular" else "fast",
            max_speed=max_speed,
            log_period=CONTROL_PERIOD,
            obstacles=obstacles,
            link_clearance=link_clearance and controller != "unprotected",
            obstacle_speed=obstacle_speed if obstacles else None,
        )
        run = run_scenario(scenario, seds_model).run
        torques[controller] = _tick_torques(run, controller != "modular")
        refs[controller] = run["cartesian_velocity"]
    common = sorted(set(torques["fast"]) & set(torques["modular"]))
    assert len(common) > 550
    scale = max(np.abs(torques["modular"][k]).max() for k in common)
    worst = max(np.abs(torques["fast"][k] - torques["modular"][k]).max() for k in common)
    assert worst <= 1e-9 * scale, (worst, scale)
    # The obstacle acts: the references differ from the free run's by far more than round-off.
    gap = np.abs(refs["fast"] - refs["free"]).max()
    assert gap > 0.05, gap
    if link_clearance:  # the links' clearance task acts (docs/design/link-clearance.md)
        off = torques["unprotected"]
        assert max(np.abs(torques["fast"][k] - off[k]).max() for k in common) > 1e-3 * scale


def test_the_obstacles_are_in_the_scene_graph(seds_model):
    scenario = get_scenario("fast_all")
    config = scenario.config.replace(obstacles=_sphere_between(scenario.start_offset))
    reaching = build_reaching_diagram(config, seds_model)
    scene = reaching.systems["obstacles"]
    inspector = scene.scene_graph.model_inspector()
    assert [inspector.GetName(g) for g in scene.obstacle_ids] == ["ball"]
    assert len(scene.link_ids) > 0


# ------------------------------------------------------------------ bad input, one line each


def _with(obstacles, **fields):
    scenario = get_scenario("fast_all")
    scenario.duration = 0.3
    scenario.config = scenario.config.replace(obstacles=obstacles, **fields)
    return scenario


@pytest.fixture
def no_simulation(monkeypatch):
    import seds_drake.diagrams.scenarios as scenarios

    def refuse(*args, **kwargs):
        raise AssertionError("a simulation started")

    monkeypatch.setattr(scenarios, "simulate_reaching", refuse)


@pytest.mark.parametrize(
    ("where", "message"),
    [("target", "the scenario 'fast_all': target"), ("start", "the scenario 'fast_all': start")],
)
def test_a_target_or_start_inside_an_obstacle_is_one_line_before_any_simulation(
    seds_model, no_simulation, where, message
):
    scenario = get_scenario("fast_all")
    point = np.asarray(TARGET) + (np.asarray(scenario.start_offset) if where == "start" else 0)
    # 2 cm outside the real sphere, inside its margin (grown by 4.5 + 3 cm)
    centre = point + np.array([0.0, 0.0, 0.06])
    obstacles = [{"name": "near", "shape": "sphere", "center": centre.tolist(), "radius": 0.04}]
    with pytest.raises(ValueError, match="inside obstacle 'near' or its margin") as err:
        run_scenario(_with(obstacles), seds_model)
    text = str(err.value)
    assert "\n" not in text and message in text


@pytest.mark.parametrize(
    ("entry", "words"),
    [
        ({"name": "b", "shape": "box", "center": [0.4, 0, 0], "size": [0.1, 0.0, 0.1]},
         ["'b'", "size"]),
        ({"name": "s", "shape": "sphere", "center": [0.4, float("nan"), 0], "radius": 0.1},
         ["'s'", "center"]),
        ({"name": "c", "shape": "cylinder", "center": [0.4, 0, 0], "radius": 0.05},
         ["'c'", "length"]),
        ({"name": "s", "shape": "sphere", "center": [0.4, 0, 0], "radius": float("nan")},
         ["'s'", "radius"]),
    ],
)
def test_a_degenerate_size_or_nan_is_one_line_naming_obstacle_and_field(entry, words):
    with pytest.raises(ValueError) as err:
        get_scenario("fast_all").config.replace(obstacles=[entry])
    text = str(err.value)
    assert "\n" not in text and all(w in text for w in words), text


def test_overlapping_grown_obstacles_are_refused_when_the_diagram_is_built(seds_model):
    a = {"name": "a", "shape": "sphere", "center": [0.6, 0.2, 0.3], "radius": 0.05}
    b = {**a, "name": "b", "center": [0.6, 0.2, 0.42]}  # 12 cm apart, grown by 7.5 cm each
    config = get_scenario("fast_all").config.replace(obstacles=[a, b])
    with pytest.raises(ValueError, match="'a' and 'b' overlap"):
        build_reaching_diagram(config, seds_model)


def test_scenario_yaml_obstacles_at_the_top_or_in_config_with_typos_named(tmp_path):
    from seds_drake.diagrams.scenarios import load_scenarios

    ball = "{name: ball, shape: sphere, center: [0.3, -0.45, 0.125], radius: 0.05}"
    path = tmp_path / "s.yaml"
    path.write_text(
        "top:\n  description: d\n  config: {scale: 2.0}\n  duration: 1.0\n"
        f"  obstacles: [{ball}]\n  obstacle_margin_m: 0.01\n"
        "inner:\n  description: d\n  duration: 1.0\n"
        f"  config: {{scale: 2.0, obstacles: [{ball}]}}\n"
    )
    scenarios = load_scenarios(path)
    for name in ("top", "inner"):
        config = scenarios[name].config
        assert [o.as_dict()["name"] for o in config.obstacles] == ["ball"]
        assert config.obstacle_field().grow_m > 0.045
    assert scenarios["top"].config.obstacle_margin_m == 0.01
    path.write_text(
        "x:\n  description: d\n  config: {scale: 2.0}\n  duration: 1.0\n"
        "  obstacles: [{name: ball, shape: sphere, center: [0.3, 0, 0], radiuss: 0.05}]\n"
    )
    with pytest.raises(ValueError, match=r"obstacles\[0\]\.radiuss: unknown field; did you mean"):
        load_scenarios(path)
    path.write_text(
        "x:\n  description: d\n  duration: 1.0\n"
        f"  config: {{scale: 2.0, obstacles: [{ball}]}}\n  obstacles: [{ball}]\n"
    )
    with pytest.raises(ValueError, match="not both"):
        load_scenarios(path)


def test_the_packaged_obstacle_scenarios_load_with_the_target_clear():
    for name in ("shelf", "shelf_below", "shelf_above", "table", "sphere_between",
                 "sphere_between_7dof"):
        scenario = _obstacle_scenario(name)
        field = scenario.config.obstacle_field()
        assert len(field) > 0
        assert field.inside(np.asarray(scenario.target), "target") is None
        start = np.asarray(scenario.target) + np.asarray(scenario.start_offset)
        assert field.inside(start, "start") is None
        assert field.overlapping_pairs() == []


# ------------------------------------------------------------------ clearance measured


def test_a_run_reports_its_clearance_and_names_the_colliding_link(seds_model):
    # The sphere between start and target keeps the TCP clear, but the forearm hits it
    # (without the links' clearance task; on the 5-DoF arm it does not clear it either,
    # docs/design/link-clearance.md).
    from seds_drake.diagrams.obstacles import ClearanceMeter

    scenario = _obstacle_scenario("sphere_between")
    scenario.config = scenario.config.replace(link_clearance=False)
    result = run_scenario(scenario, seds_model)
    m = result.metrics
    assert m["tcp_penetrated"] is False and m["min_tcp_clearance_m"] > 0.045
    assert m["link_collision"] is True and m["min_link_clearance_m"] < 0
    assert m["collision_link"] == "forearm_distal" and m["collision_obstacle"] == "ball"
    # the independent measurement: every pair at every sample (ClearanceMeter)
    config = scenario.config
    reaching = build_reaching_diagram(config, seds_model)
    meter = ClearanceMeter(reaching.parameters.obstacles, n_dof=config.n_dof)
    full = meter.measure(result.run["link_state"][:, : config.n_dof])
    assert m["min_link_clearance_m"] == pytest.approx(full["min_link_clearance_m"], abs=1e-12)
    assert m["collision_link"] == full["collision_link"]
    assert m["tcp_penetrated"] == full["tcp_penetrated"]


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_random_starts_draw_a_start_inside_an_obstacle_again_and_refuse_a_target_inside(
    seds_model,
):
    from seds_drake.diagrams.studies.model_file import ModelFile
    from seds_drake.diagrams.studies.random_starts import (
        START_MARGIN_M,
        demonstration_start_offsets,
        random_start_offsets,
        random_start_rng,
        random_start_run,
        random_start_study,
    )

    demos = demonstration_start_offsets()
    first = random_start_offsets(1, random_start_rng(0, 0), demos, START_MARGIN_M)[0]
    centre = np.asarray(TARGET) + first  # a sphere around the stream's first draw
    ball = {"name": "ball", "shape": "sphere", "center": centre.tolist(), "radius": 0.02}
    config = get_scenario("fast_all").config.replace(obstacles=[ball])
    record = random_start_run(ModelFile.of(seds_model), config, 0, 0, 0.05, demos,
                              target=np.asarray(TARGET))
    assert record["draws"] >= 2
    start = np.asarray(TARGET) + np.asarray(record["start_offset_m"])
    assert config.obstacle_field().inside(start) is None
    assert record["min_tcp_clearance_m"] is not None and record["tcp_path_m"]
    around = {**ball, "center": list(TARGET)}
    with pytest.raises(ValueError, match="random starts' target .* inside obstacle 'ball'"):
        random_start_study(seds_model, n=1, config=config.replace(obstacles=[around]),
                           target=TARGET)


def test_the_summary_counts_penetrations_and_collisions_and_reads_older_files():
    from seds_drake.studies.random_start_records import RandomStartRun, RandomStartSummary

    def run(index, status, tcp, link, name=None):
        return RandomStartRun(
            index=index, status=status, reason=None if status == "converged" else "x",
            stopped_by_limit=False, start_offset_m=[0.0, 0.0, 0.0], q0=[0.0] * 5, draws=1,
            final_error_m=0.001, convergence_time_s=1.0, min_tcp_clearance_m=0.1,
            tcp_penetrated=tcp, min_link_clearance_m=-0.01 if link else 0.05,
            link_collision=link, collision_link=name)

    runs = [run(0, "converged", False, False), run(1, "collision", False, True, "hand"),
            run(2, "collision", True, True, "hand"), run(3, "collision", True, False)]
    summary = RandomStartSummary.of(runs)
    assert summary.statuses["collision"] == 3 and len(summary.collision) == 3
    assert (summary.tcp_penetrations, summary.link_collisions) == (2, 2)
    assert summary.link_collisions_by_link == {"hand": 2}
    assert summary.min_link_clearance_m == -0.01
    data = summary.to_dict()
    again = RandomStartSummary.from_dict(data)
    assert again.to_dict() == data
    for key in ("collision", "tcp_penetrations", "link_collisions", "min_tcp_clearance_m",
                "min_link_clearance_m", "link_collisions_by_link"):
        del data[key]
    older = RandomStartSummary.from_dict(data)  # a summary from before obstacles
    assert older.tcp_penetrations == 0 and older.collision == []


def test_the_results_page_shows_the_obstacles_the_counts_and_the_pictures():
    from seds_drake.reporting.renderers import RENDERERS
    from seds_drake.studies.random_start_records import RandomStartRun, RandomStartSummary

    run = RandomStartRun(
        index=0, status="collision", reason="link hand touched obstacle 'b'",
        stopped_by_limit=False, start_offset_m=[0.0, 0.0, 0.0], q0=[0.0] * 5, draws=1,
        min_tcp_clearance_m=0.08, tcp_penetrated=False, min_link_clearance_m=-0.004,
        link_collision=True, collision_link="hand", collision_obstacle="b")
    data = RandomStartSummary.of([run]).to_dict()
    data.update(
        command="seds-drake random-starts --out docs/results/rs.json --images docs/images",
        scale=5.0, obstacle_margin_m=0.03, tcp_radius_m=0.045,
        obstacles=[{"name": "b", "shape": "box", "center": [0.4, 0, 0], "size": [0.1, 0.2, 0.02],
                    "rpy_deg": [0, 0, 0]}])
    section = RENDERERS["random-starts"](data)
    text = "\n".join(section.blocks)
    assert "around obstacles" in section.title
    assert "| 1 | 0 | 1 | 80 | -4 |" in text  # runs, penetrations, collisions, clearances (mm)
    assert "| hand | 1 |" in text and "link hand touched obstacle 'b'" in text
    assert "(images/rs_paths.png)" in text and "(images/rs_streamlines.png)" in text
    del data["obstacles"]
    assert "TCP penetrations" not in "\n".join(RENDERERS["random-starts"](data).blocks)


def test_a_run_that_rests_inside_a_margin_names_the_obstacle():
    from seds_drake.diagrams.studies.random_starts import _inside_margin

    from seds_drake.ds.obstacles import ObstacleField

    field = ObstacleField([{"name": "ball", "shape": "sphere", "center": [0, 0, 0],
                            "radius": 0.05}], margin_m=0.03, tcp_radius_m=0.045)
    assert "obstacle 'ball' (Gamma = 0.9" in _inside_margin(field, [0.0, 0.0, 0.12])
    assert _inside_margin(field, [0.0, 0.0, 0.13]) == ""
    assert _inside_margin(None, [0.0, 0.0, 0.0]) == ""
