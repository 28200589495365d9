"""Training time of SEDS per solver and K on the synthetic reaching set (thesis: K=35 in 57 min).

Besides the wall time and objective per (K, solver) the table splits the
solve time into the numpy objective + gradient, the whole cost callback
(which adds the AutoDiff wrapping and the feasibility bookkeeping), and the
rest (the solver itself and the per-Gaussian eigenvalue constraints).
"""

from __future__ import annotations

import argparse
import time
import warnings


def _iterations(text: str) -> tuple[str, int]:
    solver, _, n = text.partition("=")
    if not n:
        raise argparse.ArgumentTypeError(f"expected SOLVER=N, got {text!r}")
    return solver, int(n)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--components", type=int, nargs="+", default=[5, 15, 35])
    parser.add_argument("--solvers", nargs="+", default=["ipopt", "nlopt", "snopt"])
    parser.add_argument("--alpha", type=float, default=1e-3, help="lower bound, m^2 (0: none)")
    parser.add_argument("--max-iterations", type=int, default=1000)
    parser.add_argument("--iterations", type=_iterations, nargs="*", default=[],
                        metavar="SOLVER=N", help="per-solver iteration limits, e.g. snopt=150")
    parser.add_argument("--tol", type=float, default=1e-8)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--evaluate", action="store_true",
                        help="also MSE, DTW and direction error of rollouts (thesis 4.44-4.46)")
    parser.add_argument("--data", default="synthetic", help="synthetic | lasa:NAME | lpvds:PATH")
    parser.add_argument("--data-dir", default=None)
    parser.add_argument("--objective", default="likelihood", choices=["likelihood", "mse"])


def run(args: argparse.Namespace) -> dict:
    import numpy as np

    from seds_drake.data import load_training_data
    from seds_drake.evaluation import evaluate_model
    from seds_drake.seds import SEDS
    from seds_drake.training import EigenvalueBounds, fit_seds

    ds = load_training_data(args.data, args.data_dir)
    bounds = None if args.alpha <= 0 else EigenvalueBounds.from_alpha(args.alpha).as_tuple()
    limits = dict(args.iterations)
    rows = []
    print(f"data {args.data}: {ds.x.shape[0]} points, d = {ds.x.shape[1]}; "
          f"{args.objective} objective, bounds {bounds}, seed {args.seed}; "
          "BLAS pinned to 1 thread; v-MSE = training velocity MSE (start), max = max |error|")
    head = (f"{'K':>3} {'solver':>6} {'iters':>5} {'time [s]':>8} {'objective':>10} "
            f"{'start':>8} {'v-MSE':>8} {'(start)':>8} {'max':>6} {'evals':>6} {'obj ms':>6} "
            f"{'cb ms':>6} {'margin':>9}")
    if args.evaluate:
        head += f" {'MSE':>8} {'DTW':>8} {'dir err':>8}"
    print(head + " status")
    for k in args.components:
        for solver in args.solvers:
            n_it = limits.get(solver, args.max_iterations)
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                res = fit_seds(ds.x, ds.x_dot, n_components=k, eigenvalue_bounds=bounds,
                               solver=solver, max_iterations=n_it, tol=args.tol,
                               random_state=args.seed, objective=args.objective)
            dt = time.perf_counter() - t0
            r = res.info["restarts"][0]
            ne = max(r["evaluations"], 1)
            model = SEDS.from_gmm(res.priors, res.means, res.covariances, attractor=res.attractor)
            max_err = float(np.linalg.norm(model.predict(ds.x) - ds.x_dot, axis=1).max())
            row = {
                "n_components": k, "solver": solver, "max_iterations": n_it, "time_s": dt,
                "objective": r["objective"], "initial_objective": r["initial_objective"],
                "velocity_mse": r["mse"], "initial_velocity_mse": r["initial_mse"],
                "max_velocity_error": max_err,
                "evaluations": r["evaluations"],
                "objective_ms_per_eval": 1e3 * r["time_objective_s"] / ne,
                "callback_ms_per_eval": 1e3 * r["time_cost_callback_s"] / ne,
                "solve_s": r["time_s"], "stability_margin": res.info["stability_margin"],
                "status": r["status"], "fallback": r["fallback"],
            }
            line = (f"{k:>3} {solver:>6} {n_it:>5} {dt:>8.1f} {r['objective']:>10.5f} "
                    f"{r['initial_objective']:>8.4g} {r['mse']:>8.4g} {r['initial_mse']:>8.4g} "
                    f"{max_err:>6.3f} {r['evaluations']:>6} "
                    f"{row['objective_ms_per_eval']:>6.2f} {row['callback_ms_per_eval']:>6.2f} "
                    f"{row['stability_margin']:>9.3g}")
            if args.evaluate:
                row.update(evaluate_model(model, ds))
                line += f" {row['mse']:>8.4g} {row['dtw']:>8.4g} {row['direction_error']:>8.4g}"
            rows.append(row)
            print(line + f" {r['status']}" + (f" [{r['fallback']}]" if r["fallback"] else ""),
                  flush=True)
    return {"n_points": int(ds.x.shape[0]), "bounds": bounds, "rows": rows}
