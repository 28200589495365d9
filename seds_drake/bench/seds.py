"""SEDS evaluation speed: single-point latency, batch throughput, SedsSystem in a diagram.

Single-point latency is the cost of one ``SEDS.derivatives(x, order)`` call
for a (d,) point (the 1 kHz control-loop case), for velocity only, (v, a, j)
and (v, a, j, s); the "numpy path" column is the same call without the
compiled kernel.  Batch throughput is points per second of ``predict`` and
of ``derivatives(order=3)`` on one large array.  The diagram cost is one
evaluation of the SedsSystem's jerk output (and of all four outputs) in a
built Diagram after changing the position input, so that the cache is
invalidated each time; the cost of changing the input alone is reported too.
Models are random stable models (``random_stable_seds``), latencies are the
median of several repeats.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from seds_drake.core.constants import ORDER_NAMES
from seds_drake.ds.seds import random_stable_seds
from seds_drake.kernels.seds import derivatives_numpy


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--components", type=int, nargs="+", default=[5, 15, 35], help="K values")
    parser.add_argument("--dim", type=int, default=3, help="dimension d")
    parser.add_argument("--calls", type=int, default=5000, help="calls per latency repeat")
    parser.add_argument("--repeats", type=int, default=7, help="repeats (the median is reported)")
    parser.add_argument("--batch-size", type=int, default=100_000, help="points per batch call")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random model and points")


def _latency(fn, points: np.ndarray, calls: int, repeats: int) -> float:
    """Median over repeats of the mean time (s) of fn(point), cycling over points."""
    n = len(points)
    for i in range(min(calls, 200)):
        fn(points[i % n])
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for i in range(calls):
            fn(points[i % n])
        times.append((time.perf_counter() - t0) / calls)
    return float(np.median(times))


def _throughput(fn, X: np.ndarray, repeats: int) -> float:
    fn(X[:1000])
    best = min(_timed(fn, X) for _ in range(max(3, repeats // 2)))
    return len(X) / best


def _timed(fn, X) -> float:
    t0 = time.perf_counter()
    fn(X)
    return time.perf_counter() - t0


def _diagram_costs(model, points: np.ndarray, calls: int, repeats: int) -> dict[str, float]:
    from pydrake.systems.framework import DiagramBuilder

    from seds_drake.systems.seds_system import AddSedsSystem

    builder = DiagramBuilder()
    seds = AddSedsSystem(builder, model, scale=1.0, max_order=4)
    builder.ExportInput(seds.get_position_input_port(), "position")
    builder.ExportInput(seds.get_target_position_input_port(), "target_position")
    outputs = [
        builder.ExportOutput(getattr(seds, f"get_{name}_output_port")(), name)
        for name in ORDER_NAMES
    ]
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    fixed = diagram.get_input_port(0).FixValue(context, points[0])
    diagram.get_input_port(1).FixValue(context, np.zeros(points.shape[1]))
    ports = [diagram.get_output_port(i) for i in outputs]
    jerk = ports[2]

    def set_input(x):
        # GetMutableData() marks everything that depends on the input out of date.
        fixed.GetMutableData().get_mutable_value().SetFromVector(x)

    def eval_jerk(x):
        set_input(x)
        return jerk.Eval(context)

    def eval_all(x):
        set_input(x)
        return [p.Eval(context) for p in ports]

    set_input(points[1])
    np.testing.assert_allclose(jerk.Eval(context), model.derivatives(points[1], 3)[2], rtol=1e-12)
    return {
        "set_input_us": 1e6 * _latency(set_input, points, calls, repeats),
        "jerk_us": 1e6 * _latency(eval_jerk, points, calls, repeats),
        "all_four_us": 1e6 * _latency(eval_all, points, calls, repeats),
    }


def run(args: argparse.Namespace) -> dict:
    rng = np.random.default_rng(args.seed)
    d = args.dim
    points = rng.uniform(-1.0, 1.0, size=(1000, d))
    X = rng.uniform(-1.0, 1.0, size=(args.batch_size, d))
    rows = []
    for K in args.components:
        model = random_stable_seds(K, d, rng)
        row = {"K": K, "d": d}
        for label, order in (("v", 1), ("vaj", 3), ("vajs", 4)):
            row[f"{label}_us"] = 1e6 * _latency(
                lambda x, o=order, m=model: m.derivatives(x, o), points, args.calls, args.repeats
            )
        row["vaj_numpy_us"] = 1e6 * _latency(
            lambda x, m=model: derivatives_numpy(x[None], 3, 1.0, *m.kernel_arrays()[:5]),
            points,
            max(1, args.calls // 5),
            args.repeats,
        )
        row["batch_v_pts_per_s"] = _throughput(model.predict, X, args.repeats)
        row["batch_vaj_pts_per_s"] = _throughput(
            lambda Z, m=model: m.derivatives(Z, 3), X, args.repeats
        )
        row.update(
            {
                f"diagram_{k}": v
                for k, v in _diagram_costs(model, points, args.calls // 2, args.repeats).items()
            }
        )
        rows.append(row)

    print(f"SEDS evaluation, d = {d}, BLAS 1 thread, compiled single-point kernel")
    print("single point (us per call, median of repeats):")
    print(f"{'K':>4} {'v':>8} {'v,a,j':>8} {'v,a,j,s':>8} {'v,a,j numpy path':>17}")
    for r in rows:
        print(
            f"{r['K']:>4} {r['v_us']:>8.1f} {r['vaj_us']:>8.1f} {r['vajs_us']:>8.1f} "
            f"{r['vaj_numpy_us']:>17.1f}"
        )
    print(f"batch of {args.batch_size} points (points per second):")
    print(f"{'K':>4} {'velocity':>12} {'v,a,j':>12}")
    for r in rows:
        print(f"{r['K']:>4} {r['batch_v_pts_per_s']:>12.3g} {r['batch_vaj_pts_per_s']:>12.3g}")
    print("SedsSystem in a Diagram (us per input change):")
    print(f"{'K':>4} {'set input':>10} {'+ jerk':>8} {'+ all 4':>8}")
    for r in rows:
        print(
            f"{r['K']:>4} {r['diagram_set_input_us']:>10.1f} {r['diagram_jerk_us']:>8.1f} "
            f"{r['diagram_all_four_us']:>8.1f}"
        )
    return {"dim": d, "batch_size": args.batch_size, "rows": rows}
