"""``seds-drake scenario NAME``: run one closed-loop experiment of thesis 5.3 and report it."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "scenario",
        help="run a closed-loop scenario (thesis 5.3) with a trained SEDS model",
        description="Run one closed-loop scenario on the simulated elastic arm and write "
        "plots and metrics. Scenarios are listed with --list.",
    )
    parser.add_argument("names", nargs="*", help="scenario names (several are compared)")
    parser.add_argument("--list", action="store_true", help="list the scenarios and exit")
    parser.add_argument("--model", type=Path, help="SEDS model file (.npz) to drive the arm")
    parser.add_argument(
        "--quatds",
        type=Path,
        help="QuatDS model file for orientation scenarios (default: fit one on the built-in set)",
    )
    parser.add_argument("--out", type=Path, default=Path("report/scenarios"), help="output folder")
    parser.add_argument("--replay", action="store_true", help="also write a Meshcat HTML replay")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from seds_drake.diagrams.scenarios import SCENARIOS, get_scenario

    if args.list or not args.names:
        for name, s in SCENARIOS.items():
            print(f"{name:<22}{s.description}")
        return 0
    if args.model is None:
        raise ValueError(
            "--model is required (train one with 'seds-drake train' or 'seds-drake demo')"
        )
    from tqdm import tqdm

    from seds_drake.diagrams.report import (
        comparison_table,
        plot_joint_errors,
        plot_tcp_comparison,
        write_metrics,
    )
    from seds_drake.diagrams.scenarios import run_scenario
    from seds_drake.seds import SEDS

    model = SEDS.load(args.model)
    scenarios = [get_scenario(name) for name in args.names]
    quatds = None
    if any(s.config.orientation for s in scenarios):
        from seds_drake.quatds import QuatDS

        if args.quatds is not None:
            quatds = QuatDS.load(args.quatds)
        else:
            from seds_drake.data import synthetic_reaching

            print("fitting a QuatDS (K = 3) on the built-in demonstrations' orientations")
            quatds = QuatDS(n_components=3).fit(synthetic_reaching())
    meshcat = None
    if args.replay:
        from pydrake.geometry import StartMeshcat

        meshcat = StartMeshcat()
    results = {}
    args.out.mkdir(parents=True, exist_ok=True)
    for s in scenarios:
        with tqdm(total=s.duration, desc=s.name, unit="sim s") as bar:
            results[s.name] = run_scenario(
                s,
                model,
                quatds,
                meshcat=meshcat,
                progress=lambda t, _d, bar=bar: bar.update(t - bar.n),
            )
        if meshcat is not None:
            path = args.out / f"replay_{s.name}.html"
            path.write_text(meshcat.StaticHtml())
            print(f"wrote {path}")
            meshcat.Delete()
    stem = "_".join(args.names)
    for path in (
        plot_tcp_comparison(results, args.out / f"tcp_{stem}.png"),
        plot_joint_errors(results, args.out / f"joint_errors_{stem}.png"),
        write_metrics(
            args.out / f"metrics_{stem}.json", {n: r.metrics for n, r in results.items()}
        ),
    ):
        print(f"wrote {path}")
    print(comparison_table(results))
    return 0
