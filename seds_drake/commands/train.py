"""``seds-drake train``: fit a stable SEDS model to a demonstration set and save it."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("train", help="train a stable SEDS model and save it (.npz)")
    parser.add_argument(
        "--data",
        default="synthetic",
        help="'synthetic' (built-in, m), 'lasa:NAME' (mm) or 'lpvds:PATH' (m); default synthetic",
    )
    parser.add_argument("--components", "-K", type=int, default=10, help="number of Gaussians")
    parser.add_argument(
        "--alpha",
        type=float,
        default=None,
        help="lower eigenvalue bound of the position covariances in data units^2 "
        "(beta = 100 alpha; thesis: 1e-3 m^2); default none",
    )
    parser.add_argument("--restarts", type=int, default=1, help="random restarts (best kept)")
    parser.add_argument("--max-iterations", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("seds_model.npz"), help="model file")
    parser.add_argument("--quiet", action="store_true", help="no per-iteration progress")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import time

    from seds_drake.commands._io import Outputs, check_writable
    from seds_drake.data import load_training_data
    from seds_drake.ds.seds import SEDS
    from seds_drake.studies.metrics import direction_error, mse
    from seds_drake.training import EigenvalueBounds

    if args.alpha is not None and not args.alpha > 0:
        raise ValueError(f"--alpha must be > 0, got {args.alpha}")
    if args.out.suffix != ".npz":
        raise ValueError(f"--out must be a model file ending in .npz, got {args.out}")
    check_writable(args.out)
    ds = load_training_data(args.data)
    print(f"{args.data}: {len(ds)} training tuples from {ds.n_demos} demonstrations")
    bounds = None if args.alpha is None else EigenvalueBounds.from_alpha(args.alpha).as_tuple()
    start = time.perf_counter()
    model = SEDS(
        n_components=args.components,
        eigenvalue_bounds=bounds,
        n_restarts=args.restarts,
        max_iterations=args.max_iterations,
        random_state=args.seed,
        verbose=not args.quiet,
    ).fit(ds.x, ds.x_dot)
    elapsed = time.perf_counter() - start
    pred = model.predict(ds.x)
    print(
        f"trained K={args.components} in {elapsed:.1f} s: stability margin "
        f"{model.stability_margin():.3e}, velocity MSE {mse(ds.x_dot, pred):.4g}, "
        f"direction error {direction_error(ds.x_dot, pred):.4f}"
    )
    with Outputs() as outputs:
        print(f"wrote {outputs.save(args.out, model.save)}")
    return 0
