"""``seds-drake random-starts``: reach from many random arm configurations; all must converge."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    from seds_drake.commands._parallel_options import add_parallel_options, add_runs_option

    parser = sub.add_parser(
        "random-starts", help="closed-loop reaching from random start configurations"
    )
    parser.add_argument("--model", type=Path, required=True, help="SEDS model file (.npz)")
    parser.add_argument("-n", type=int, default=200, help="number of runs (default 200)")
    parser.add_argument("--scale", type=float, default=2.0, help="motion-generator scale")
    parser.add_argument("--duration", type=float, default=4.0, help="simulated seconds per run")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("report/random_starts.json"),
                        help="summary (JSON; default report/random_starts.json)")
    add_runs_option(parser, "--out with the suffix .jsonl")
    add_parallel_options(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from seds_drake.commands._io import Outputs, check_writable
    from seds_drake.diagrams.reaching import ReachingConfig
    from seds_drake.diagrams.report import write_metrics
    from seds_drake.diagrams.scenarios import CONVERGENCE_TOLERANCE_M
    from seds_drake.diagrams.studies import random_start_study
    from seds_drake.provenance import provenance
    from seds_drake.seds import SEDS

    if args.n < 1:
        raise ValueError(f"-n must be >= 1, got {args.n}")
    runs = Path(args.runs) if args.runs else args.out.with_suffix(".jsonl")
    if runs.resolve() == args.out.resolve():
        raise ValueError(f"--runs and --out must be different files, both are {runs}")
    check_writable(args.out, runs)
    model = SEDS.load(args.model)
    config = ReachingConfig(scale=args.scale, reference_orders=3)
    result = random_start_study(
        model,
        n=args.n,
        seed=args.seed,
        config=config,
        duration=args.duration,
        progress=True,
        n_jobs=args.n_jobs,
        scheduler=args.scheduler,
        out=runs,
    )
    print(
        f"{result['converged']}/{result['n_runs']} runs within "
        f"{100 * CONVERGENCE_TOLERANCE_M:.0f} cm "
        f"after {args.duration} s; worst final error {100 * result['worst_final_error_m']:.2f} cm, "
        f"worst convergence time {result['worst_convergence_time_s']:.2f} s, "
        f"median {result['median_convergence_time_s']:.2f} s"
    )
    for status in ("diverged", "unreachable"):
        for r in result[status]:
            print(f"run {r['index']} {status}: {r['reason']}")
    print(f"runs in {runs}")
    summary = {**provenance(args.argv), **result}
    with Outputs() as outputs:
        print(f"wrote {outputs.save(args.out, lambda p: write_metrics(p, summary))}")
    return 0 if result["converged"] == result["n_runs"] else 1
