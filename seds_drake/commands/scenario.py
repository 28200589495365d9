"""``seds-drake scenario NAME...``: run closed-loop experiments of thesis 5.3 and report them."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    from seds_drake.commands._parallel_options import add_parallel_options, add_runs_option

    parser = sub.add_parser(
        "scenario",
        help="run a closed-loop scenario (thesis 5.3) with a trained SEDS model",
        description="Run closed-loop scenarios on the simulated elastic arm and write "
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
    parser.add_argument(
        "--replay",
        action="store_true",
        help="also write a Meshcat HTML replay (runs every scenario in this process, "
        "without --runs)",
    )
    add_runs_option(parser, "OUT/runs.jsonl, with the logged signals in OUT/runs_signals/")
    add_parallel_options(parser)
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
    if args.replay and (args.n_jobs != 1 or args.scheduler is not None):
        raise ValueError("--replay runs the scenarios in this process; drop --n-jobs/--scheduler")
    from seds_drake.commands._io import Outputs, check_writable
    from seds_drake.core.provenance import provenance
    from seds_drake.diagrams.report import (
        comparison_table,
        plot_joint_errors,
        plot_tcp_comparison,
        write_metrics,
    )
    from seds_drake.ds.seds import SEDS
    from seds_drake.studies.run_log import check_run_log

    scenarios = [get_scenario(name) for name in dict.fromkeys(args.names)]
    runs = Path(args.runs) if args.runs else args.out / "runs.jsonl"
    check_run_log(None if args.replay else runs, "--runs")
    check_writable(args.out, folder=True)
    check_writable(None if args.replay else runs)
    model = SEDS.load(args.model)
    quatds = None
    if any(s.config.orientation for s in scenarios):
        from seds_drake.ds.quatds import QuatDS

        if args.quatds is not None:
            quatds = QuatDS.load(args.quatds)
        else:
            from seds_drake.data import synthetic_reaching

            print("fitting a QuatDS (K = 3) on the built-in demonstrations' orientations")
            quatds = QuatDS(n_components=3).fit(synthetic_reaching())
    with Outputs() as outputs:
        if args.replay:
            results = _run_with_replay(scenarios, model, quatds, args.out, outputs)
        else:
            from seds_drake.diagrams.studies import run_scenarios

            results = run_scenarios(scenarios, model, quatds, n_jobs=args.n_jobs,
                                    scheduler=args.scheduler, out=runs, progress=True)
            print(f"runs in {runs}")
        stem = "_".join(results)
        metrics = {**provenance(args.argv), **{n: r.metrics for n, r in results.items()}}
        for path in (
            outputs.save(args.out / f"tcp_{stem}.png", lambda p: plot_tcp_comparison(results, p)),
            outputs.save(args.out / f"joint_errors_{stem}.png",
                         lambda p: plot_joint_errors(results, p)),
            outputs.save(args.out / f"metrics_{stem}.json", lambda p: write_metrics(p, metrics)),
        ):
            print(f"wrote {path}")
        print(comparison_table(results))
    return 0


def _run_with_replay(scenarios, model, quatds, out: Path, outputs) -> dict:
    """Each scenario in this process, recorded in Meshcat; writes one HTML replay each."""
    from pydrake.geometry import StartMeshcat
    from tqdm import tqdm

    from seds_drake.core.files import write_text
    from seds_drake.diagrams.replay import replay_html
    from seds_drake.diagrams.scenarios import run_scenario

    meshcat = StartMeshcat()
    results = {}
    for s in scenarios:
        with tqdm(total=s.duration, desc=s.name, unit="sim s") as bar:
            results[s.name] = run_scenario(
                s,
                model,
                quatds,
                meshcat=meshcat,
                progress=lambda t, _d, bar=bar: bar.update(t - bar.n),
            )
        html = replay_html(meshcat, f"Replay of {s.name}")
        path = outputs.save(out / f"replay_{s.name}.html", lambda p, html=html: write_text(p, html))
        print(f"wrote {path}")
        meshcat.Delete()
    return results
