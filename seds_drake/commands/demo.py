"""``seds-drake demo``: the main job, as a list of stages.

Today the stages load the built-in synthetic demonstrations, pre-process them
with the thesis's defaults (5.1.3), print a summary and plot them. Later
stages (training, simulation) are added to :data:`STAGES`; each stage is a
function of the shared :class:`DemoContext` and may add fields to it.
"""

from __future__ import annotations

import argparse
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


@dataclass
class DemoContext:
    """What the stages share: options in, results out."""

    out: Path
    seed: int = 0
    demos: list | None = None
    dataset: Any = None
    summary: dict[str, Any] = field(default_factory=dict)
    files: list[Path] = field(default_factory=list)


def stage_load(ctx: DemoContext) -> None:
    from seds_drake.data import synthetic_reaching

    ctx.demos = synthetic_reaching(seed=ctx.seed)
    ctx.summary["demonstrations"] = len(ctx.demos)
    ctx.summary["raw samples"] = sum(len(d) for d in ctx.demos)


def stage_preprocess(ctx: DemoContext) -> None:
    from seds_drake.data import DroppedSamplesWarning, preprocess

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", DroppedSamplesWarning)
        ctx.dataset = preprocess(ctx.demos)
    for w in caught:
        ctx.summary.setdefault("notes", []).append(str(w.message))
    ctx.summary["training tuples"] = len(ctx.dataset)


def stage_plot(ctx: DemoContext) -> None:
    from seds_drake.plotting import plot_demonstrations, save_figure

    for view in ("top", "side"):
        fig, _ = plot_demonstrations(ctx.dataset, view=view,
                                     title=f"Pre-processed demonstrations ({view} view)")
        ctx.files.append(save_figure(fig, ctx.out / f"demonstrations_{view}.png"))


STAGES: list[tuple[str, Callable[[DemoContext], None]]] = [
    ("load synthetic demonstrations", stage_load),
    ("pre-process (thesis 5.1.3)", stage_preprocess),
    ("plot demonstrations", stage_plot),
]


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("demo", help="run the main job on the built-in synthetic data")
    parser.add_argument("--out", type=Path, default=Path("report"),
                        help="folder for the report files (default: report)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the synthetic set")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    ctx = DemoContext(out=args.out, seed=args.seed)
    ctx.out.mkdir(parents=True, exist_ok=True)
    with tqdm(STAGES, desc="seds-drake demo", unit="stage") as bar:
        for name, stage in bar:
            bar.set_postfix_str(name)
            stage(ctx)
    for key, value in ctx.summary.items():
        if key == "notes":
            for note in value:
                print(f"note: {note}")
        else:
            print(f"{key}: {value}")
    for path in ctx.files:
        print(f"wrote {path}")
    return 0
