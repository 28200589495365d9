"""``seds-drake demo``: the main job, as a list of stages.

The stages load the built-in synthetic demonstrations, pre-process them with
the thesis's defaults (5.1.3), train a stable SEDS with eigenvalue bounds
(4.17, 4.33), roll it out, drive the elastic-joint arm with it at scale 5 with
the velocity reference only, with velocity + acceleration + jerk and with snap
added (5.3.2-5.3.3), and write a report folder: PNG plots, an offline HTML
replay, ``metrics.json`` and the trained model.  Each stage is a function of
the shared :class:`DemoContext` and may add fields to it.
"""

from __future__ import annotations

import argparse
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from seds_drake.commands._io import Outputs, check_writable


@dataclass
class DemoContext:
    """What the stages share: options in, results out; stages write files through ``outputs``."""

    out: Path
    seed: int = 0
    components: int = 10
    max_iterations: int = 1000
    objective: str = "likelihood"
    solver: str | None = None  # the default for the objective (EM for the likelihood)
    replay: bool = True
    scenarios: tuple[str, ...] = ("fast_velocity_only", "fast_all", "fast_snap")
    argv: list[str] | None = None  # the command line, stored in metrics.json
    model: Any = None
    results: dict[str, Any] = field(default_factory=dict)
    demos: list | None = None
    dataset: Any = None
    summary: dict[str, Any] = field(default_factory=dict)
    files: list[Path] = field(default_factory=list)
    outputs: Outputs = field(default_factory=Outputs)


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
    from seds_drake.reporting.plotting import plot_demonstrations

    for view in ("top", "side"):
        fig, _ = plot_demonstrations(
            ctx.dataset, view=view, title=f"Pre-processed demonstrations ({view} view)"
        )
        ctx.files.append(ctx.outputs.figure(fig, ctx.out / f"demonstrations_{view}.png"))


def stage_train(ctx: DemoContext) -> None:
    import time

    from seds_drake.core import constants
    from seds_drake.ds.seds import SEDS
    from seds_drake.studies.metrics import direction_error, mse

    start = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        ctx.model = SEDS(
            n_components=ctx.components,
            eigenvalue_bounds=(constants.EIGENVALUE_LOWER_M2, constants.EIGENVALUE_UPPER_M2),
            max_iterations=ctx.max_iterations,
            objective=ctx.objective,
            solver=ctx.solver,
            random_state=ctx.seed,
        ).fit(ctx.dataset.x, ctx.dataset.x_dot)
    elapsed = time.perf_counter() - start
    ds = ctx.dataset
    pred = ctx.model.predict(ds.x)
    ctx.summary["model"] = (
        f"SEDS K={ctx.components} ({ctx.objective} objective, "
        f"trained by {ctx.model.fit_info_.solver}), eigenvalue bounds "
        f"[{constants.EIGENVALUE_LOWER_M2:g}, {constants.EIGENVALUE_UPPER_M2:g}] m^2, "
        f"trained in {elapsed:.1f} s, stability margin {ctx.model.stability_margin():.2e}"
    )
    ctx.summary["training"] = {
        "components": ctx.components,
        "solver": ctx.model.fit_info_.solver,
        "time_s": elapsed,
        "stability_margin": ctx.model.stability_margin(),
        "velocity_mse_m2_s2": float(mse(ds.x_dot, pred)),
        "direction_error": float(direction_error(ds.x_dot, pred)),
    }
    ctx.files.append(ctx.outputs.save(ctx.out / "seds_model.npz", ctx.model.save))


def stage_rollouts(ctx: DemoContext) -> None:
    import numpy as np

    from seds_drake.ds.rollout import rollout
    from seds_drake.reporting.plotting import plot_demonstrations

    starts = np.array([x[0] for x, _ in ctx.dataset.demos()])
    roll = rollout(ctx.model, starts, dt=1e-3, t_max=10.0, record_every=10)
    fig, ax = plot_demonstrations(
        ctx.dataset,
        view="3d",
        arrows=False,
        title="Demonstrations and SEDS rollouts from their starts (red)",
    )
    for k, track in enumerate(roll.x):
        ax.plot(track[:, 0], track[:, 1], track[:, 2], color="tab:red", lw=1.2,
                label="SEDS rollouts" if k == 0 else None)
    ax.legend(loc="upper right", fontsize=8)
    ctx.files.append(ctx.outputs.figure(fig, ctx.out / "seds_rollouts.png"))
    ctx.summary["rollouts converged"] = f"{int(np.sum(roll.converged))}/{len(starts)} within 10 s"


def stage_simulate(ctx: DemoContext) -> None:
    from tqdm import tqdm

    from seds_drake.core.files import write_text
    from seds_drake.diagrams.scenarios import get_scenario, run_scenario

    meshcat = None
    if ctx.replay:
        from pydrake.geometry import StartMeshcat

        meshcat = StartMeshcat()
    for name in ctx.scenarios:
        scenario = get_scenario(name)
        with tqdm(
            total=scenario.duration,
            desc=f"simulate {name}",
            unit="sim s",
            bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} sim s [{elapsed}]",
        ) as bar:

            def progress(t, _total, bar=bar):
                bar.update(t - bar.n)

            use_meshcat = meshcat if name == "fast_all" else None
            ctx.results[name] = run_scenario(
                scenario, ctx.model, meshcat=use_meshcat, progress=progress
            )
        if use_meshcat is not None:
            from seds_drake.diagrams.replay import replay_html

            html = replay_html(meshcat, f"Replay of {name}")
            ctx.files.append(
                ctx.outputs.save(ctx.out / "replay_fast_all.html",
                                 lambda p, html=html: write_text(p, html))
            )


def stage_report(ctx: DemoContext) -> None:
    from seds_drake.core.provenance import provenance
    from seds_drake.diagrams.report import (
        comparison_table,
        plot_joint_errors,
        plot_tcp_comparison,
        write_metrics,
    )

    res = ctx.results
    title = "Scale 5: velocity reference only vs all references (thesis Fig. 5.6 / 5.8)"
    save = ctx.outputs.save
    ctx.files.append(
        save(ctx.out / "tcp_scale5.png", lambda p: plot_tcp_comparison(res, p, title=title))
    )
    joints = "Scale 5: joint tracking errors, |measured - reference| (thesis Fig. 5.9)"
    ctx.files.append(save(ctx.out / "joint_errors_scale5.png",
                          lambda p: plot_joint_errors(res, p, title=joints)))
    metrics = {
        **provenance(ctx.argv),
        "summary": {k: v for k, v in ctx.summary.items() if k != "notes"},
        "scenarios": {name: r.metrics for name, r in res.items()},
    }
    ctx.files.append(save(ctx.out / "metrics.json", lambda p: write_metrics(p, metrics)))
    ctx.summary["comparison"] = "\n" + comparison_table(res)


STAGES: list[tuple[str, Callable[[DemoContext], None]]] = [
    ("load synthetic demonstrations", stage_load),
    ("pre-process (thesis 5.1.3)", stage_preprocess),
    ("plot demonstrations", stage_plot),
    ("train SEDS (4.17, 4.33)", stage_train),
    ("roll out the model", stage_rollouts),
    ("simulate the elastic arm (5.3)", stage_simulate),
    ("write the report", stage_report),
]


def register(sub: argparse._SubParsersAction) -> None:
    from seds_drake.commands import _types

    parser = sub.add_parser("demo", help="run the main job on the built-in synthetic data")
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("report"),
        help="folder for the report files (default: report)",
    )
    parser.add_argument("--seed", type=_types.seed, default=0, help="seed of the synthetic set")
    parser.add_argument(
        "--components",
        type=int,
        default=10,
        help="number of Gaussians K of the SEDS model (default 10)",
    )
    parser.add_argument(
        "--max-iterations",
        type=int,
        default=1000,
        help="solver iteration limit for training (default 1000)",
    )
    parser.add_argument(
        "--objective",
        choices=("likelihood", "mse"),
        default="likelihood",
        help="training objective (default: the likelihood, thesis 4.17a)",
    )
    parser.add_argument(
        "--solver",
        choices=("em", "ipopt", "snopt", "nlopt"),
        default=None,
        help="training solver (default: constrained EM for the likelihood, IPOPT for mse)",
    )
    parser.add_argument("--no-replay", action="store_true", help="skip the Meshcat HTML replay")
    parser.add_argument(
        "--scenarios",
        nargs="+",
        default=["fast_velocity_only", "fast_all", "fast_snap"],
        help="closed-loop scenarios to run (see 'seds-drake scenario --list')",
    )
    parser.set_defaults(func=run)


def _check_scenarios(names) -> None:
    """Refuse an unknown ``--scenarios`` name before any stage runs."""
    from seds_drake.diagrams.scenarios import get_scenario

    for name in names:
        try:
            get_scenario(name)
        except ValueError as err:
            raise ValueError(f"--scenarios: {err}") from None


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    ctx = DemoContext(
        out=args.out,
        seed=args.seed,
        components=args.components,
        max_iterations=args.max_iterations,
        objective=args.objective,
        solver=args.solver,
        replay=not args.no_replay,
        scenarios=tuple(args.scenarios),
        argv=args.argv,
    )
    _check_scenarios(ctx.scenarios)
    check_writable(ctx.out, folder=True)
    with ctx.outputs:
        with tqdm(STAGES, desc="seds-drake demo", unit="stage") as bar:
            for name, stage in bar:
                bar.set_postfix_str(name)
                stage(ctx)
        for key, value in ctx.summary.items():
            if key == "notes":
                for note in value:
                    print(f"note: {note}")
            elif isinstance(value, dict):
                continue  # details are in metrics.json
            else:
                print(f"{key}: {value}")
        for path in ctx.files:
            print(f"wrote {path}")
    return 0
