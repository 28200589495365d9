"""The obstacle part of a random-start study's section: the layout, the clearances measured and
the pictures (``random-starts`` with a scenario's obstacles)."""

from __future__ import annotations

from seds_drake.reporting.result_tables import cell, is_number, table

__all__ = ["obstacle_blocks"]


def _mm(value) -> str:
    return cell(1000 * value) if is_number(value) else "-"


def obstacle_blocks(data: dict, folder, stem: str, label: str) -> list[str]:
    """Markdown blocks for a summary with ``obstacles`` ([] without): the obstacles, the TCP
    penetrations and link collisions with the smallest clearances, the colliding links, and
    the paths and streamline pictures (``folder``/``stem``_paths.png, _streamlines.png)."""
    obstacles = data.get("obstacles")
    if not isinstance(obstacles, list) or not obstacles:
        return []
    rows = []
    for o in obstacles:
        if not isinstance(o, dict):
            continue
        size = o.get("size") or [o.get("radius"), o.get("length")]
        rows.append([o.get("name"), o.get("shape"), o.get("center"),
                     [v for v in size if v is not None], o.get("rpy_deg")])
    blocks = [table(["obstacle", "shape", "centre [m]", "size / radius, length [m]",
                     "rpy [deg]"], rows)]
    blocks.append(table(
        ["runs", "TCP penetrations", "link collisions", "smallest TCP clearance [mm]",
         "smallest link clearance [mm]", "margin [mm]", "TCP radius [mm]"],
        [[data.get("n_runs"), data.get("tcp_penetrations"), data.get("link_collisions"),
          _mm(data.get("min_tcp_clearance_m")), _mm(data.get("min_link_clearance_m")),
          _mm(data.get("obstacle_margin_m")), _mm(data.get("tcp_radius_m"))]]))
    by_link = data.get("link_collisions_by_link")
    if isinstance(by_link, dict) and by_link:
        blocks.append(table(["colliding link", "runs"], [[k, v] for k, v in by_link.items()]))
    if folder is not None:
        blocks.append(
            f"![{label}: TCP paths around the obstacles by outcome]({folder / f'{stem}_paths.png'})"
            f" ![{label}: the flow before and after the modulation]"
            f"({folder / f'{stem}_streamlines.png'})")
    return blocks
