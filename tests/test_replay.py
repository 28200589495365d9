"""The Meshcat replay: camera on the arm, the target and its moves, the TCP and reference paths."""

from __future__ import annotations

import numpy as np
from pydrake.geometry import StartMeshcat
from seds_drake.diagrams.replay import (
    LEGEND,
    REFERENCE_PATH,
    TARGET_PATH,
    TCP_PATH,
    reference_path,
    replay_html,
)
from seds_drake.diagrams.scenarios import get_scenario, run_scenario


def test_reference_path_follows_the_flow_to_the_target(seds_model):
    target = np.array([0.5, -0.3, 1.2])
    start = target + np.array([-0.2, -0.3, 0.05])
    path = reference_path(seds_model, start, target, scale=2.0)
    assert path.shape[0] == 3 and path.shape[1] > 10
    np.testing.assert_allclose(path[:, 0], start)
    assert np.linalg.norm(path[:, -1] - target) < 1e-3
    step = np.linalg.norm(np.diff(path, axis=1), axis=0)
    assert step.max() < 2.0 * 1e-3 * 1.5  # at most the scaled speed times dt


def test_replay_shows_target_moves_and_paths(seds_model):
    meshcat = StartMeshcat()
    try:
        scenario = get_scenario("perturb_x")
        scenario.duration = 0.6
        run_scenario(scenario, seds_model, meshcat=meshcat)
        for path in (TARGET_PATH, TCP_PATH, f"{REFERENCE_PATH}/0", f"{REFERENCE_PATH}/1"):
            assert meshcat.HasPath(path), path
        assert len(meshcat.StaticHtml()) > 100_000  # the scene and the recording are embedded
        page = replay_html(meshcat, "Replay of perturb_x")
        legend = page.index("seds-drake-replay-legend")
        assert legend < page.rindex("</body>") and "Replay of perturb_x" in page[legend:]
        for _, text in LEGEND:  # every colour named, once
            assert page.count(text.split(":")[0]) == 1
    finally:
        meshcat.Delete()
