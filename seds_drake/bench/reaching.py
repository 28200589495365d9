"""Real-time factor of the full reaching diagram (5- and 7-DoF) and where the time goes."""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time
import warnings
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--model",
        type=Path,
        default=None,
        help="SEDS model file; default: train K=6 on the synthetic set",
    )
    parser.add_argument("--duration", type=float, default=2.0, help="simulated seconds per run")
    parser.add_argument("--repeats", type=int, default=2, help="runs per case (best is kept)")
    parser.add_argument("--no-profile", action="store_true", help="skip the cProfile breakdown")


def _model(path: Path | None):
    from seds_drake.seds import SEDS

    if path is not None:
        return SEDS.load(path)
    from seds_drake.data import preprocess, synthetic_reaching

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = preprocess(synthetic_reaching())
        return SEDS(n_components=6, eigenvalue_bounds=(1e-3, 1e-1)).fit(ds.x, ds.x_dot)


def _cases():
    from seds_drake.diagrams.reaching import ReachingConfig

    return {
        "5-DoF, velocity only": ReachingConfig(n_dof=5, scale=5.0, reference_orders=1),
        "5-DoF, vel+acc+jerk": ReachingConfig(n_dof=5, scale=5.0, reference_orders=3),
        "5-DoF, up to snap": ReachingConfig(n_dof=5, scale=5.0, reference_orders=4),
        "7-DoF, vel+acc+jerk": ReachingConfig(n_dof=7, scale=5.0, reference_orders=3),
        "7-DoF pose (+QuatDS)": ReachingConfig(
            n_dof=7, scale=5.0, reference_orders=3, orientation=True
        ),
    }


def _quatds():
    from seds_drake.data import synthetic_reaching
    from seds_drake.quatds import QuatDS

    return QuatDS(n_components=3).fit(synthetic_reaching())


def _run_once(config, model, duration: float, quatds=None):
    from seds_drake.diagrams.scenarios import Scenario, run_scenario

    scenario = Scenario("bench", "benchmark run", config, duration=duration)
    return run_scenario(scenario, model, quatds if config.orientation else None)


def _profile(config, model, duration: float) -> list[tuple[str, float]]:
    profiler = cProfile.Profile()
    profiler.enable()
    _run_once(config, model, duration)
    profiler.disable()
    stats = pstats.Stats(profiler)
    total = 0.0
    by_file: dict[str, float] = {}
    for (filename, _line, name), (_cc, _nc, tottime, _ct, _callers) in stats.stats.items():
        total += tottime
        if "pydrake" in name or "AdvanceTo" in name:
            key = "pydrake C++ (plant, integrator, ports)"
        elif "numpy" in filename or "numpy" in name or "scipy" in filename:
            key = "numpy / scipy"
        else:
            key = "other Python"
        for marker in ("/systems/", "/seds_drake/", "/diagrams/"):
            if marker in filename:
                key = marker.strip("/") + "/" + Path(filename).name
                break
        by_file[key] = by_file.get(key, 0.0) + tottime
    rows = sorted(by_file.items(), key=lambda kv: -kv[1])
    return [(name, seconds / total) for name, seconds in rows[:12]]


def run(args: argparse.Namespace) -> dict:
    model = _model(args.model)
    print(
        f"SEDS K={len(model.priors_)}; {args.duration} s simulated per run, best of {args.repeats}"
    )
    print("controller chain sampled at 1 kHz, plant + motors RK3 (max step 1 ms)\n")
    results = {}
    quatds = _quatds()
    print(f"{'case':<24}{'wall [s]':>10}{'real-time factor':>18}")
    for name, config in _cases().items():
        best = float("inf")
        for _ in range(args.repeats):
            start = time.perf_counter()
            _run_once(config, model, args.duration, quatds)
            best = min(best, time.perf_counter() - start)
        results[name] = {"wall_s": best, "real_time_factor": args.duration / best}
        print(f"{name:<24}{best:>10.2f}{args.duration / best:>18.2f}")
    out = {"duration_s": args.duration, "cases": results}
    if not args.no_profile:
        config = _cases()["5-DoF, vel+acc+jerk"]
        rows = _profile(config, model, args.duration)
        print("\nwhere the time goes (5-DoF, vel+acc+jerk; share of profiled self time):")
        for name, share in rows:
            print(f"  {name:<40}{100 * share:6.1f} %")
        out["profile"] = dict(rows)
    return out
