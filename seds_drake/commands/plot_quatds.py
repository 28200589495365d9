"""``seds-drake plot-quatds``: QuatDS reproductions of one pos_ori task against its demonstrations.

Writes the thesis's Fig. 4.8-style picture (quaternion components over time)
that docs/guide.md shows.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path


def _default_data_dir() -> Path:
    """``$SEDS_DRAKE_DATA_DIR``, else ``shared/data`` beside the source tree."""
    root = Path(__file__).resolve().parents[2]
    return Path(os.environ.get("SEDS_DRAKE_DATA_DIR", root.parent / "shared" / "data"))


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "plot-quatds",
        help="fit QuatDS on one pos_ori task and plot reproductions vs demonstrations (Fig. 4.8)",
    )
    parser.add_argument("--task", default="bottle2shelf", help="bottle2shelf or openbox")
    parser.add_argument(
        "--data-dir",
        type=Path,
        default=_default_data_dir(),
        help="folder holding pos_ori/ (default: $SEDS_DRAKE_DATA_DIR or ../shared/data)",
    )
    parser.add_argument("--components", type=int, default=4, help="QuatDS Gaussians")
    parser.add_argument("--demos", type=int, nargs="+", default=[0, 4, 8], help="indices to draw")
    parser.add_argument("--out", type=Path, required=True, help="PNG file to write")
    parser.set_defaults(func=run)


def write_quatds_plot(
    task: str, out: Path, data_dir: Path, components: int = 4, demos: tuple[int, ...] = (0, 4, 8)
) -> Path:
    """Fit QuatDS on ``data_dir/pos_ori/<task>.npy`` and save the picture to ``out``.

    Parameters
    ----------
    task : str
        Name of the pos_ori set (``bottle2shelf``, ``openbox``).
    out : Path
        PNG file (folders are created).
    data_dir : Path
        Folder holding ``pos_ori/``.
    components : int
        Number of Gaussians of the QuatDS.
    demos : sequence of int
        Indices of the demonstrations to draw, each with its reproduction.

    Returns
    -------
    Path of the written file.

    Raises
    ------
    seds_drake.commands._io.SavedElsewhere
        When ``out`` cannot be written; the picture is then in a folder of
        the temporary directory that the message names.
    """
    from seds_drake.data import load_pos_ori
    from seds_drake.ds.quatds import QuatDS
    from seds_drake.reporting.plotting import blank_figure, save_figure
    from seds_drake.reporting.quat_plots import plot_quaternion_reproduction

    trajectories = load_pos_ori(Path(data_dir) / "pos_ori" / f"{task}.npy")
    bad = [i for i in demos if not -len(trajectories) <= i < len(trajectories)]
    if bad:
        raise ValueError(f"--demos {bad} out of range: {task} has {len(trajectories)} demos")
    model = QuatDS(n_components=components).fit(trajectories)
    chosen = [model.trajectories_[i] for i in demos]
    reps = [model.rollout(tr[0], model.dt_, len(tr) - 1) for tr in chosen]
    fig = plot_quaternion_reproduction(
        chosen,
        reps,
        model.dt_,
        title=f"QuatDS (K={len(model.priors_)}) on {task}: reproductions vs demonstrations",
        fig=blank_figure((8, 7)),
        labels=[f"demonstration {i}" for i in demos],
    )
    from seds_drake.commands._io import Outputs

    with Outputs() as outputs:
        return outputs.save(out, lambda p: save_figure(fig, p, dpi=110, bbox_inches=None))


def run(args: argparse.Namespace) -> int:
    from seds_drake.commands._io import check_writable

    check_writable(args.out)
    path = write_quatds_plot(args.task, args.out, args.data_dir, args.components, args.demos)
    print(f"wrote {path}")
    return 0
