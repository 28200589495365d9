"""What a reaching replay shows besides the arm: the camera on the arm, the target, the paths.

After a run recorded by a ``MeshcatVisualizer`` (``run_scenario(...,
meshcat=...)``), :func:`decorate_replay` adds to the same Meshcat scene:

- a camera framed on the arm's workspace (front right of the shoulder, looking
  at the midpoint of the TCP path) instead of the whole floor;
- the target as a green sphere, animated in the recording where events move it;
- the TCP path the arm took (blue) and the reference path: the motion
  generator's own flow integrated from the start to each target (orange), so
  the replay shows how closely the elastic arm followed the learned motion.

``meshcat.StaticHtml()`` then writes all of it into the self-contained page;
:func:`replay_html` returns that page with a legend (:data:`LEGEND`) laid over
the scene's top left corner, naming each colour.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Meshcat, Rgba, Sphere
from pydrake.math import RigidTransform

__all__ = ["LEGEND", "decorate_replay", "legend_html", "reference_path", "replay_html"]

TARGET_PATH = "/reaching/target"
TCP_PATH = "/reaching/tcp_path"
REFERENCE_PATH = "/reaching/reference_path"

#: The colours :func:`decorate_replay` draws with (r, g, b, alpha in [0, 1]).
TCP_COLOUR = (0.1, 0.35, 0.9, 1.0)
REFERENCE_COLOUR = (0.95, 0.55, 0.1, 1.0)
TARGET_COLOUR = (0.1, 0.8, 0.2, 0.8)

#: What the replay shows, one entry per colour: (colour, what it is).
LEGEND = (
    (TCP_COLOUR, "TCP path the elastic arm took"),
    (REFERENCE_COLOUR, "reference path: the learned flow from the start (and from where the "
                       "hand was when the target moved) to the target"),
    (TARGET_COLOUR, "target (moves where the scenario moves it)"),
)

_LEGEND_ID = "seds-drake-replay-legend"


def reference_path(
    seds, start, target, scale: float, dt: float = 1e-3, steps: int = 20000, tol: float = 1e-4
) -> np.ndarray:
    """The motion generator's flow from ``start`` towards ``target`` (world, m), shape (3, N).

    Euler steps of ``dt`` on ``scale * f(x - target + x*)`` until within ``tol``
    of the target (or ``steps`` steps).
    """
    x = np.asarray(start, dtype=float).copy()
    target = np.asarray(target, dtype=float)
    offset = np.asarray(seds.attractor_, dtype=float) - target
    points = [x.copy()]
    for _ in range(steps):
        x = x + dt * seds.predict(x + offset, scale=scale)
        points.append(x.copy())
        if np.linalg.norm(x - target) < tol:
            break
    return np.array(points).T


def _segments(run, seds, scale: float) -> np.ndarray:
    """Reference paths from the start and from where the hand was when the target moved."""
    pieces = []
    history = run.target_history
    x = run["tcp_position"]
    for k, (t_move, target) in enumerate(history):
        i = int(np.searchsorted(run.t, t_move))
        start = x[min(i, len(x) - 1)]
        path = reference_path(seds, start, target, scale)
        if k + 1 < len(history):  # until the next move, at the generator's pace
            t_next = history[k + 1][0] - t_move
            path = path[:, : max(2, int(t_next / 1e-3) + 1)]
        pieces.append(path)
    return pieces


def decorate_replay(
    meshcat: Meshcat, visualizer, run, seds, scale: float, shoulder=None
) -> None:
    """Frame the camera, show the target (and its moves) and draw the TCP and reference paths.

    Parameters
    ----------
    meshcat : Meshcat
    visualizer : MeshcatVisualizer or None
        The run's visualizer; its recording gets the target's moves.
    run : ReachingRun
    seds : SEDS
        The position motion generator of the run.
    scale : float
        The run's scale factor.
    shoulder : array of shape (3,), optional
        The arm's shoulder (world, m): the camera frames it with the motion.
    """
    x = run["tcp_position"]
    meshcat.SetLine(TCP_PATH, np.ascontiguousarray(x.T), 3.0, Rgba(*TCP_COLOUR))
    for k, piece in enumerate(_segments(run, seds, scale)):
        meshcat.SetLine(
            f"{REFERENCE_PATH}/{k}", np.asfortranarray(piece), 2.0, Rgba(*REFERENCE_COLOUR)
        )
    meshcat.SetObject(TARGET_PATH, Sphere(0.015), Rgba(*TARGET_COLOUR))
    history = run.target_history
    meshcat.SetTransform(TARGET_PATH, RigidTransform(np.asarray(history[0][1], dtype=float)))
    if visualizer is not None and len(history) > 1:
        animation = visualizer.get_mutable_recording()
        for t_move, target in history:
            frame = animation.frame(float(t_move))
            animation.SetTransform(frame, TARGET_PATH, RigidTransform(np.asarray(target, float)))
        meshcat.SetAnimation(animation)
    # Look at the arm and its motion from front right, a little above; no floor grid or axes.
    points = x if shoulder is None else np.vstack([x, np.asarray(shoulder, dtype=float)])
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    extent = max(0.4, float(np.linalg.norm(points.max(axis=0) - points.min(axis=0))))
    direction = np.array([1.0, -0.8, 0.45])
    camera = centre + 0.8 * extent * direction / np.linalg.norm(direction)
    meshcat.SetCameraPose(camera, centre)
    meshcat.SetProperty("/Grid", "visible", False)
    meshcat.SetProperty("/Axes", "visible", False)


def _css_colour(rgba) -> str:
    r, g, b, a = rgba
    return f"rgba({round(255 * r)}, {round(255 * g)}, {round(255 * b)}, {a:g})"


def legend_html(title: str = "Reaching replay") -> str:
    """An HTML block naming each colour of the replay (:data:`LEGEND`), fixed at the top left.

    Parameters
    ----------
    title : str
        The legend's heading (escaped), e.g. the scenario's name.

    Returns
    -------
    str
        A ``<div>`` with inline style, independent of Meshcat's own page.
    """
    import html

    rows = "".join(
        f'<div style="margin:2px 0"><span style="display:inline-block;width:22px;height:4px;'
        f'vertical-align:middle;margin-right:6px;background:{_css_colour(colour)}"></span>'
        f"{html.escape(text)}</div>"
        for colour, text in LEGEND
    )
    return (
        f'<div id="{_LEGEND_ID}" style="position:fixed;top:10px;left:10px;z-index:1000;'
        "max-width:340px;padding:8px 10px;background:rgba(255,255,255,0.88);"
        "border:1px solid #999;border-radius:4px;font:12px/1.35 sans-serif;color:#222;"
        'pointer-events:none">'
        f"<b>{html.escape(title)}</b>{rows}"
        '<div style="margin-top:4px;color:#555">play the recording from the '
        "Animation panel on the right</div></div>"
    )


def replay_html(meshcat: Meshcat, title: str = "Reaching replay") -> str:
    """``meshcat.StaticHtml()`` with :func:`legend_html` laid over the scene.

    Parameters
    ----------
    meshcat : Meshcat
        The scene after :func:`decorate_replay` (and the recording).
    title : str
        The legend's heading.

    Returns
    -------
    str
        The self-contained page.
    """
    page = meshcat.StaticHtml()
    legend = legend_html(title)
    at = page.rfind("</body>")
    if at < 0:
        return page + legend
    return page[:at] + legend + page[at:]
