"""QuatDS on the pos_ori tasks: training time, accuracy and angular-velocity latency.

For every task (``bottle2shelf``, ``openbox`` from ``<data-dir>/pos_ori``,
loaded with :func:`seds_drake.data.load_pos_ori`, 10 s per demonstration) and
every K: the median fit time of ``QuatDS(K).fit`` over ``--fit-repeats``
runs; the largest final error (degrees) of 10 s rollouts from each
demonstration's initial orientation and of 20 s rollouts from 100 uniformly
random orientations; the mean geodesic DTW (degrees per aligned sample,
every 4th sample) between reproductions and the demonstrations shifted to the
attractor, and the same in the thesis's form (4.46), ``sqrt(min sum angle^2)``
in degrees, averaged over demonstrations.  Latency: the median time of one ``angular_velocity(q,
target=g, frame="world")`` call for a (4,) quaternion, and of one evaluation
of the ``QuatDSSystem`` output port in a context whose input was just
changed (cache invalidated); the cost of changing the input alone is given too.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

_DEFAULT_DATA = Path(
    os.environ.get(
        "SEDS_DRAKE_DATA_DIR", Path(__file__).resolve().parents[2].parent / "shared" / "data"
    )
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--data-dir", type=Path, default=_DEFAULT_DATA, help="folder holding pos_ori/"
    )
    parser.add_argument("--tasks", nargs="+", default=["bottle2shelf", "openbox"],
                        help="pos_ori tasks to fit")
    parser.add_argument("--components", type=int, nargs="+", default=[4], help="K values")
    parser.add_argument("--fit-repeats", type=int, default=3,
                        help="timed fits per task and K (the median is reported)")
    parser.add_argument("--calls", type=int, default=2000, help="calls per latency repeat")
    parser.add_argument("--repeats", type=int, default=5, help="latency repeats (median reported)")


def _median_call(fn, items, calls: int, repeats: int) -> float:
    n = len(items)
    for i in range(min(calls, 100)):
        fn(items[i % n])
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for i in range(calls):
            fn(items[i % n])
        times.append((time.perf_counter() - t0) / calls)
    return float(np.median(times))


def run(args: argparse.Namespace) -> dict:
    from seds_drake.core import quaternion as Q
    from seds_drake.data import load_pos_ori
    from seds_drake.ds.quatds import QuatDS
    from seds_drake.systems.quatds_system import QuatDSSystem

    rows = []
    for task in args.tasks:
        demos = load_pos_ori(args.data_dir / "pos_ori" / f"{task}.npy")
        for k in args.components:
            fit_times = []
            for _ in range(args.fit_repeats):
                t0 = time.perf_counter()
                model = QuatDS(n_components=k).fit(demos)
                fit_times.append(time.perf_counter() - t0)
            starts = np.array([tr[0] for tr in model.trajectories_])
            reps = model.rollout(starts, model.dt_, 999)
            end_demo = np.degrees(Q.rotation_angle(reps[:, -1], model.attractor_)).max()
            rand = model.rollout(Q.random_unit_quaternions(100, 0), model.dt_, 2000)[:, -1]
            end_rand = np.degrees(Q.rotation_angle(rand, model.attractor_)).max()
            dtw, dtw_446 = [], []
            for rep, tr in zip(reps, model.trajectories_, strict=True):
                cost, length = Q.geodesic_dtw(rep[::4], tr[::4])
                dtw.append(np.degrees(cost / length))
                dtw_446.append(np.degrees(Q.geodesic_dtw(rep[::4], tr[::4], squared=True)[0]))

            qs = Q.random_unit_quaternions(256, 1)
            goal = Q.random_unit_quaternions(1, 2)[0]
            t_call = _median_call(
                lambda q, m=model, g=goal: m.angular_velocity(q, target=g, frame="world"),
                qs,
                args.calls,
                args.repeats,
            )
            system = QuatDSSystem(model)
            context = system.CreateDefaultContext()
            port_q = system.get_orientation_input_port()
            system.get_target_orientation_input_port().FixValue(context, goal)
            out = system.get_angular_velocity_output_port()

            def _eval(q, ctx=context, pq=port_q, o=out):
                pq.FixValue(ctx, q)
                return o.Eval(ctx)

            def _fix(q, ctx=context, pq=port_q):
                pq.FixValue(ctx, q)

            t_sys = _median_call(_eval, qs, args.calls, args.repeats)
            t_fix = _median_call(_fix, qs, args.calls, args.repeats)
            rows.append(
                {
                    "task": task,
                    "K": k,
                    "components_kept": len(model.priors_),
                    "n_samples": int(sum(len(d) for d in demos)),
                    "fit_s": float(np.median(fit_times)),
                    "end_error_demo_deg": float(end_demo),
                    "end_error_random_deg": float(end_rand),
                    "dtw_mean_deg": float(np.mean(dtw)),
                    "dtw_446_deg": float(np.mean(dtw_446)),
                    "contraction": float(model.contraction_),
                    "angular_velocity_us": 1e6 * t_call,
                    "system_eval_us": 1e6 * t_sys,
                    "fix_input_us": 1e6 * t_fix,
                }
            )

    header = (
        f"{'task':<13}{'K':>3}{'fit s':>8}{'end demo':>10}{'end rand':>10}"
        f"{'DTW deg':>9}{'(4.46)':>8}"
        f"{'omega us':>10}{'system us':>11}{'fix us':>8}"
    )
    print("QuatDS on pos_ori (BLAS pinned to 1 thread); end errors are max degrees")
    print(header)
    for r in rows:
        print(
            f"{r['task']:<13}{r['K']:>3}{r['fit_s']:>8.2f}{r['end_error_demo_deg']:>10.4f}"
            f"{r['end_error_random_deg']:>10.4f}{r['dtw_mean_deg']:>9.2f}{r['dtw_446_deg']:>8.1f}"
            f"{r['angular_velocity_us']:>10.1f}{r['system_eval_us']:>11.1f}{r['fix_input_us']:>8.1f}"
        )
    return {"rows": rows}
