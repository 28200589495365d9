"""Pictures of reaching around obstacles: streamlines before and after the modulation, and the
random starts' TCP paths in 3-D coloured by outcome.

The obstacles are the scenario dicts of :mod:`seds_drake.ds.obstacles` (robot
frame, m); the pictures draw the real obstacles and, dashed, the grown boundary
(TCP radius + margin) that the modulated flow keeps the TCP reference out of.
"""

from __future__ import annotations

import numpy as np

from seds_drake.ds.modulation import ModulatedSEDS
from seds_drake.ds.obstacles import ObstacleField

__all__ = ["OUTCOME_COLOURS", "plot_obstacle_paths", "plot_streamlines"]

#: Colours of the random starts' outcomes.
OUTCOME_COLOURS = {
    "converged": "tab:green",
    "not converged": "tab:orange",
    "joint limit": "tab:purple",
    "diverged": "tab:red",
    "velocity limit": "tab:pink",
    "unreachable": "tab:gray",
    "collision": "black",
}


def _box_faces(obstacle) -> list[np.ndarray]:
    half = obstacle.half_extents()
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    corners = obstacle.center + (signs * half) @ obstacle.rotation.T
    faces = []
    for axis in range(3):
        for side in (-1, 1):
            idx = [i for i, s in enumerate(signs) if s[axis] == side]
            quad = corners[idx]
            # the four corners in order around the face
            others = [a for a in range(3) if a != axis]
            ang = np.arctan2(signs[idx][:, others[1]], signs[idx][:, others[0]])
            faces.append(quad[np.argsort(ang)])
    return faces


def _draw_obstacles_3d(ax, field: ObstacleField) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    for k, o in enumerate(field.obstacles):
        label = "obstacles" if k == 0 else None
        if o.shape == "sphere":
            u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 24), np.linspace(0, np.pi, 12))
            xyz = [o.center[i] + o.radius * f for i, f in
                   enumerate((np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)))]
            ax.plot_surface(*xyz, color="tab:brown", alpha=0.35, linewidth=0, label=label)
        elif o.shape == "box":
            ax.add_collection3d(Poly3DCollection(_box_faces(o), facecolor="tab:brown", alpha=0.3,
                                                 edgecolor="saddlebrown", label=label))
        else:
            t, z = np.meshgrid(np.linspace(0, 2 * np.pi, 24), np.linspace(-0.5, 0.5, 2))
            local = np.stack([o.radius * np.cos(t), o.radius * np.sin(t), o.length * z], -1)
            xyz = o.center + local @ o.rotation.T
            ax.plot_surface(xyz[..., 0], xyz[..., 1], xyz[..., 2], color="tab:brown", alpha=0.35,
                            linewidth=0, label=label)


def _draw_obstacles_2d(ax, field: ObstacleField, a: int, b: int) -> None:
    """The obstacles' outlines projected on the plane of axes a, b (boxes and cylinders by
    their projected bounding rectangle)."""
    from matplotlib.patches import Circle, Rectangle

    for k, o in enumerate(field.obstacles):
        label = "obstacles (projected)" if k == 0 else None
        if o.shape == "sphere":
            ax.add_patch(Circle((o.center[a], o.center[b]), o.radius, color="tab:brown",
                                alpha=0.5, label=label))
            continue
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        corners = o.center + (signs * o.half_extents()) @ o.rotation.T
        lo, hi = corners[:, [a, b]].min(axis=0), corners[:, [a, b]].max(axis=0)
        ax.add_patch(Rectangle(lo, *(hi - lo), color="tab:brown", alpha=0.5, label=label))


def plot_obstacle_paths(result: dict, obstacles, margin_m: float, tcp_radius_m: float):
    """The random starts' TCP paths (robot frame) around the obstacles, coloured by outcome:
    a 3-D view and the side view (x-z).

    ``result`` is a random-start summary (its runs carry ``tcp_path_m``).
    """
    import matplotlib.pyplot as plt

    field = ObstacleField(obstacles, margin_m=margin_m, tcp_radius_m=tcp_radius_m)
    fig = plt.figure(figsize=(12, 5.4))
    runs = [r for r in result["runs"] if r.get("tcp_path_m")]
    target = np.asarray(result.get("target_m"), dtype=float)
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2)
    _draw_obstacles_3d(ax3, field)
    _draw_obstacles_2d(ax2, field, 0, 2)
    shown = set()
    for r in sorted(runs, key=lambda r: r["status"] != "converged"):
        path = np.asarray(r["tcp_path_m"], dtype=float)
        status = r["status"]
        colour = OUTCOME_COLOURS.get(status, "tab:blue")
        label = None
        if status not in shown:
            shown.add(status)
            label = f"{status} ({sum(q['status'] == status for q in runs)})"
        style = dict(color=colour, lw=0.6 if status == "converged" else 1.4,
                     alpha=0.45 if status == "converged" else 0.95)
        ax3.plot(*path.T, label=label, **style)
        ax3.scatter(*path[0], color=colour, s=5)
        ax2.plot(path[:, 0], path[:, 2], label=label, **style)
        ax2.scatter(path[0, 0], path[0, 2], color=colour, s=5)
    ax3.scatter(*target, marker="*", s=180, c="gold", edgecolors="k", depthshade=False)
    ax2.scatter(target[0], target[2], marker="*", s=180, c="gold", edgecolors="k", zorder=5,
                label="target")
    if runs:
        extent = np.vstack([np.asarray(r["tcp_path_m"]) for r in runs] + [target[None]])
        ax3.set_box_aspect(np.ptp(extent, axis=0) + 1e-3)
    ax3.set_xlabel("x [m]")
    ax3.set_ylabel("y [m]")
    ax3.set_zlabel("z [m]")
    ax3.view_init(elev=22, azim=-125)
    ax3.set_title("3-D view (robot frame)", fontsize=9)
    ax2.set_xlabel("x [m] (robot frame)")
    ax2.set_ylabel("z [m]")
    ax2.set_aspect("equal", adjustable="datalim")
    ax2.grid(alpha=0.3)
    ax2.set_title("side view (x-z), paths from their start dots", fontsize=9)
    ax2.legend(fontsize=7, loc="best")
    fig.suptitle(
        f"{result['n_runs']} random starts, scale {result.get('scale', float('nan')):g}: TCP "
        f"paths by outcome; {result.get('tcp_penetrations', 0)} TCP penetrations, "
        f"{result.get('link_collisions', 0)} link collisions", fontsize=10)
    fig.tight_layout()
    return fig


def _solid(obstacle, points: np.ndarray) -> np.ndarray:
    """Which ``points`` (N, 3) lie in ``obstacle`` itself (not grown), as booleans (N,)."""
    y = (np.asarray(points, dtype=float) - obstacle.center) @ obstacle.rotation
    if obstacle.shape == "sphere":
        return np.linalg.norm(y, axis=1) <= obstacle.radius
    if obstacle.shape == "box":
        return np.all(np.abs(y) <= 0.5 * obstacle.size, axis=1)
    return (np.hypot(y[:, 0], y[:, 1]) <= obstacle.radius) & (
        np.abs(y[:, 2]) <= 0.5 * obstacle.length)


def plot_streamlines(model, obstacles, margin_m: float, tcp_radius_m: float, target,
                     scale: float = 1.0, axis: int = 1, through: str | None = None,
                     half_width: float = 0.35, n: int = 41):
    """The flow in a plane through an obstacle, before and after the modulation (two panels).

    The plane is normal to ``axis`` (0, 1, 2 = x, y, z of the robot frame) through the
    centre of obstacle ``through`` (default: the first), spanning ``half_width`` m
    around the target; the arrows are the flow's components in the plane (m/s), the
    obstacles' sections by the plane are filled (every obstacle that the plane cuts), and the
    grown boundaries in it are dashed.
    """
    import matplotlib.pyplot as plt

    field = ObstacleField(obstacles, margin_m=margin_m, tcp_radius_m=tcp_radius_m)
    target = np.asarray(target, dtype=float)
    chosen = next((o for o in field.obstacles if o.name == through), field.obstacles[0])
    modulated = ModulatedSEDS(model, field, target)
    a, b = [i for i in range(3) if i != axis]
    names = "xyz"
    u = np.linspace(target[a] - half_width, target[a] + half_width, n)
    v = np.linspace(target[b] - half_width, target[b] + half_width, n)
    U, V = np.meshgrid(u, v)
    points = np.zeros((U.size, 3))
    points[:, axis] = chosen.center[axis]
    points[:, a], points[:, b] = U.ravel(), V.ravel()
    xi = modulated.to_model(points)
    free = model.predict(xi, scale)
    inside = field.min_gamma(points) <= 1.0
    mod = np.array([modulated.predict(p, scale) for p in xi])
    fig, axes = plt.subplots(1, 2, figsize=(11, 5), sharey=True)
    grown = field.gamma(points).min(axis=1).reshape(U.shape)
    FU, FV = np.meshgrid(np.linspace(u[0], u[-1], 10 * n), np.linspace(v[0], v[-1], 10 * n))
    fine = np.zeros((FU.size, 3))
    fine[:, axis] = chosen.center[axis]
    fine[:, a], fine[:, b] = FU.ravel(), FV.ravel()
    solid = np.any([_solid(o, fine) for o in field.obstacles], axis=0).reshape(FU.shape)
    solid = solid.astype(float)
    for ax, flow, title in ((axes[0], free, "SEDS flow (before)"),
                            (axes[1], mod, "modulated flow (after)")):
        hide = inside & (flow is mod)  # the free flow is drawn through the obstacles
        fu = np.where(hide, np.nan, flow[:, a]).reshape(U.shape)
        fv = np.where(hide, np.nan, flow[:, b]).reshape(U.shape)
        speed = np.hypot(fu, fv)
        strm = ax.streamplot(U, V, fu, fv, color=speed, cmap="viridis", density=1.4,
                             linewidth=0.8, arrowsize=0.8)
        ax.contour(U, V, grown, levels=[1.0], colors="tab:red", linestyles="--",
                   linewidths=1.2)
        if solid.any():  # every obstacle's section by the plane, exactly (to the fine grid)
            ax.contourf(FU, FV, solid, levels=[0.5, 1.5], colors=["tab:brown"], alpha=0.6)
        ax.plot(*target[[a, b]], marker="*", ms=14, color="gold", mec="k", ls="none")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel(f"{names[a]} [m] (robot frame)")
        ax.set_aspect("equal")
    axes[0].set_ylabel(f"{names[b]} [m]")
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = [Patch(color="tab:brown", alpha=0.6, label="obstacle"),
               Line2D([], [], color="tab:red", ls="--", label="grown boundary (Gamma = 1)"),
               Line2D([], [], marker="*", color="gold", mec="k", ls="none", ms=12,
                      label="target")]
    axes[1].legend(handles=handles, fontsize=8, loc="lower right")
    fig.colorbar(strm.lines, ax=axes, label="speed in the plane [m/s]", shrink=0.8)
    fig.suptitle(f"flow at scale {scale:g} in the plane {names[axis]} = "
                 f"{chosen.center[axis]:.3g} m through {chosen.name!r}", fontsize=10)
    return fig
