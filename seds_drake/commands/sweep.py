"""``seds-drake sweep``: the hyperparameter study of thesis Table 4.1 (resumable, joblib/Dask)."""

from __future__ import annotations

import argparse


def _alpha(text: str) -> float | None:
    if text.lower() in ("none", "no", "0"):
        return None
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"bound must be positive or 'none', got {text}")
    return value


def register(sub: argparse._SubParsersAction) -> None:
    from seds_drake.commands import _types
    from seds_drake.commands._parallel_options import add_parallel_options
    from seds_drake.commands.train import add_data_options

    p = sub.add_parser("sweep", help="train SEDS over a (K, eigenvalue bound) grid (Table 4.1)")
    add_data_options(p)
    p.add_argument("--components", type=int, nargs="+", default=[5, 10, 15, 25, 35, 45],
                   help="numbers of Gaussians K to train")
    p.add_argument("--bounds", type=_alpha, nargs="+", default=[None, 1e-3, 1e-2],
                   help="lower eigenvalue bounds alpha (data units^2) or 'none'; beta = 100 alpha")
    p.add_argument("--restarts", type=int, default=4,
                   help="random restarts per (K, bound); the best is kept")
    p.add_argument("--out", default="sweep.jsonl",
                   help="results file (JSON lines), resumed; locked while the sweep runs")
    add_parallel_options(p)
    p.add_argument("--solver", default=None, help="ipopt | snopt | nlopt (default: fit_seds's)")
    p.add_argument("--objective", default="likelihood", choices=["likelihood", "mse"],
                   help="training objective (thesis 4.17a likelihood or mse)")
    p.add_argument("--max-iterations", type=int, default=1000,
                   help="solver iteration limit per fit")
    p.add_argument("--seed", type=_types.seed, default=0, help="seed of the first restart")
    p.add_argument("--quiet", action="store_true", help="no progress bar (default: shown)")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from seds_drake.commands._io import check_writable
    from seds_drake.commands.train import load_data
    from seds_drake.core.provenance import provenance
    from seds_drake.studies.run_log import check_run_log
    from seds_drake.studies.sweep import format_table, run_sweep

    check_run_log(args.out, "--out")
    check_writable(args.out)
    dataset = load_data(args)
    kwargs = {"objective": args.objective, "max_iterations": args.max_iterations}
    if args.solver:
        kwargs["solver"] = args.solver
    records = run_sweep(
        dataset,
        components=args.components,
        alphas=args.bounds,
        n_restarts=args.restarts,
        out=args.out,
        spec=args.data,
        scheduler=args.scheduler,
        n_jobs=args.n_jobs,
        random_state=args.seed,
        train_kwargs=kwargs,
        verbose=not args.quiet,
        data_dir=args.data_dir,
        provenance=provenance(args.argv),
    )
    print(format_table(records))
    return 0
