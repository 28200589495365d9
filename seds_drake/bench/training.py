"""Training time of SEDS per solver and K on the synthetic reaching set (thesis: K=35 in 57 min)."""

from __future__ import annotations

import argparse
import time
import warnings


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--components", type=int, nargs="+", default=[5, 15, 35])
    parser.add_argument("--solvers", nargs="+", default=["nlopt", "snopt", "ipopt"])
    parser.add_argument("--alpha", type=float, default=1e-3, help="lower bound, m^2 (0: none)")
    parser.add_argument("--max-iterations", type=int, default=1000)
    parser.add_argument("--data", default="synthetic", help="synthetic | lasa:NAME | lpvds:PATH")
    parser.add_argument("--data-dir", default=None)


def run(args: argparse.Namespace) -> dict:
    from seds_drake.sweep import load_training_data
    from seds_drake.training import fit_seds

    ds = load_training_data(args.data, args.data_dir)
    bounds = None if args.alpha <= 0 else (args.alpha, 100 * args.alpha)
    rows = []
    print(f"data {args.data}: {ds.x.shape[0]} points, d = {ds.x.shape[1]}; "
          f"likelihood objective, bounds {bounds}; BLAS pinned to 1 thread")
    print(f"{'K':>3} {'solver':>6} {'time [s]':>9} {'objective':>12} {'init obj':>10} "
          f"{'evals':>6} {'margin':>10} status")
    for k in args.components:
        for solver in args.solvers:
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                res = fit_seds(ds.x, ds.x_dot, n_components=k, eigenvalue_bounds=bounds,
                               solver=solver, max_iterations=args.max_iterations)
            dt = time.perf_counter() - t0
            r = res.info["restarts"][0]
            row = {
                "n_components": k, "solver": solver, "time_s": dt, "objective": r["objective"],
                "initial_objective": r["initial_objective"], "evaluations": r["evaluations"],
                "stability_margin": res.info["stability_margin"], "status": r["status"],
                "fallback": r["fallback"],
            }
            rows.append(row)
            print(f"{k:>3} {solver:>6} {dt:>9.1f} {r['objective']:>12.5g} "
                  f"{r['initial_objective']:>10.4g} {r['evaluations']:>6} "
                  f"{row['stability_margin']:>10.3g} {r['status']}"
                  + (" [fallback]" if r["fallback"] else ""), flush=True)
    return {"n_points": int(ds.x.shape[0]), "bounds": bounds, "rows": rows}
