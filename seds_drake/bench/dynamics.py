"""Per-call cost of the chain dynamics M, C v, g and inverse dynamics: compiled vs pydrake.

Times, in microseconds per call on the arm at random states (median of
``--repeats`` blocks of ``--calls`` calls each), for each quantity:

- ``in njit``: the compiled kernel of :mod:`seds_drake.arm.dynamics` called
  from a compiled loop over the states (what other compiled code pays;
  :mod:`seds_drake.kernels.chain_timing`);
- ``kernel``: the same kernel called from Python with the packed
  parameters (numba's argument unboxing and result boxing included);
- ``method``: the public :class:`~seds_drake.arm.dynamics.ChainDynamics` method
  (input validation + the kernel);
- ``numpy``: the method on the numpy reference (the compiled kernels' test reference);
- ``pydrake``: the pydrake call it replaces, including writing the state
  into the plant context (a new state each call, so Drake's caches
  recompute, as in a control loop): ``CalcGravityGeneralizedForces``,
  ``CalcMassMatrix``, ``CalcBiasTerm``, ``CalcInverseDynamics`` with an
  empty ``MultibodyForces``; "ID + gravity" adds
  ``CalcGravityGeneralizedForces`` to the last.

The first call of the kernels in a process loads them from numba's cache
(or compiles them, the first time on a machine); that time is reported as
``first_call_s``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from seds_drake.bench.timing import median_call_us

_WHAT = ("gravity", "mass matrix", "bias term", "inverse dynamics", "ID + gravity")
_COLUMNS = ("in njit", "kernel", "method", "numpy", "pydrake")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--n-dof", type=int, nargs="+", choices=(5, 7), default=[5, 7], help="arm joints"
    )
    parser.add_argument("--calls", type=int, default=2000, help="calls per timing block")
    parser.add_argument("--repeats", type=int, default=7, help="timing blocks (median)")


def _time(fn, calls: int, repeats: int) -> float:
    return median_call_us(fn, calls, repeats, warmup=100)


def _compiled_loops():
    """Compiled loops calling each kernel once per state; they return a checksum."""
    from seds_drake.kernels import chain_timing as loops

    return (
        loops.gravity_loop,
        loops.mass_matrix_loop,
        loops.bias_term_loop,
        loops.inverse_dynamics_loop,
        loops.inverse_dynamics_gravity_loop,
    )


def _time_loop(loop, args, calls: int, repeats: int) -> float:
    loop(*args)  # compile
    blocks = []
    for _ in range(repeats):
        start = time.perf_counter()
        loop(*args)
        blocks.append((time.perf_counter() - start) / calls)
    return float(np.median(blocks) * 1e6)


def _arm_times(n: int, calls: int, repeats: int, loops) -> dict[str, dict[str, float]]:
    from pydrake.multibody.tree import MultibodyForces

    from seds_drake.arm import dynamics as dyn
    from seds_drake.diagrams.arm import make_arm_plant

    arm, context = make_arm_plant(n)
    plant = arm.plant
    chain = dyn.ChainDynamics(plant)
    params, dof, gravity = chain.packed()
    rng = np.random.default_rng(0)
    low, high = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    q = rng.uniform(low, high, (calls, n))
    v = rng.normal(0.0, 2.0, (calls, n))
    vdot = rng.normal(0.0, 2.0, (calls, n))
    x = np.hstack((q, v))
    forces = MultibodyForces(plant)

    def drake_state(i: int) -> None:
        plant.SetPositionsAndVelocities(context, x[i])

    def drake_gravity(i: int):
        drake_state(i)
        return -plant.CalcGravityGeneralizedForces(context)

    def drake_mass(i: int):
        drake_state(i)
        return plant.CalcMassMatrix(context)

    def drake_bias(i: int):
        drake_state(i)
        return plant.CalcBiasTerm(context)

    def drake_inverse(i: int):
        drake_state(i)
        return plant.CalcInverseDynamics(context, vdot[i], forces)

    def drake_inverse_gravity(i: int):
        drake_state(i)
        tau = plant.CalcInverseDynamics(context, vdot[i], forces)
        return tau - plant.CalcGravityGeneralizedForces(context)

    def methods(c: dyn.ChainDynamics):
        return (
            lambda i: c.gravity(q[i]),
            lambda i: c.mass_matrix(q[i]),
            lambda i: c.bias_term(q[i], v[i]),
            lambda i: c.inverse_dynamics(q[i], v[i], vdot[i]),
            lambda i: c.inverse_dynamics(q[i], v[i], vdot[i], with_gravity=True),
        )

    kernels = (
        lambda i: dyn.gravity_kernel(params, dof, gravity, q[i]),
        lambda i: dyn.mass_matrix_kernel(params, dof, q[i]),
        lambda i: dyn.bias_term_kernel(params, dof, q[i], v[i]),
        lambda i: dyn.inverse_dynamics_kernel(params, dof, gravity, q[i], v[i], vdot[i], False),
        lambda i: dyn.inverse_dynamics_kernel(params, dof, gravity, q[i], v[i], vdot[i], True),
    )
    reference = dyn.ChainDynamics(plant)
    reference._compiled = False
    drake = (drake_gravity, drake_mass, drake_bias, drake_inverse, drake_inverse_gravity)
    # The same numbers from all four paths at the first state, as a sanity check.
    for fns in zip(kernels, methods(chain), methods(reference), drake, strict=True):
        values = [np.asarray(fn(0)) for fn in fns]
        scale = np.abs(values[-1]).max()
        if max(np.abs(value - values[-1]).max() for value in values) > 1e-10 * scale:
            raise RuntimeError("the compiled dynamics disagree with the plant")
    # The numpy reference is ~100x slower; fewer calls keep the run short.
    slow = max(1, calls // 10)
    table: dict[str, dict[str, float]] = {}
    packed = (params, dof, gravity, q, v, vdot)
    for what, loop, k, m, r, d in zip(
        _WHAT, loops, kernels, methods(chain), methods(reference), drake, strict=True
    ):
        table[what] = {
            "in njit": _time_loop(loop, packed, calls, repeats),
            "kernel": _time(k, calls, repeats),
            "method": _time(m, calls, repeats),
            "numpy": _time(r, slow, repeats),
            "pydrake": _time(d, calls, repeats),
        }
    table["state write only"] = {"pydrake": _time(drake_state, calls, repeats)}
    return table


def run(args: argparse.Namespace) -> dict:
    from seds_drake.arm import dynamics as dyn

    if args.calls < 1 or args.repeats < 1:
        raise ValueError("--calls and --repeats must be >= 1")
    # The first compiled evaluation in this process: numba's cache load (or the compilation).
    from seds_drake.diagrams.arm import make_arm_plant

    arm, _ = make_arm_plant(5)
    params, dof, gravity = dyn.ChainDynamics(arm.plant).packed()
    zeros = np.zeros(5)
    start = time.perf_counter()
    dyn.gravity_kernel(params, dof, gravity, zeros)
    dyn.mass_matrix_kernel(params, dof, zeros)
    dyn.bias_term_kernel(params, dof, zeros, zeros)
    dyn.inverse_dynamics_kernel(params, dof, gravity, zeros, zeros, zeros, False)
    dyn.inverse_dynamics_kernel(params, dof, gravity, zeros, zeros, zeros, True)
    first_call = time.perf_counter() - start

    loops = _compiled_loops()
    results: dict[str, dict] = {}
    for n in args.n_dof:
        table = _arm_times(n, args.calls, args.repeats, loops)
        results[f"{n}dof"] = table
        print(
            f"chain dynamics, {n}-DoF arm, us/call "
            f"(median of {args.repeats} x {args.calls}; numpy x {max(1, args.calls // 10)}; "
            "BLAS 1 thread)"
        )
        header = " ".join(f"{c:>8}" for c in _COLUMNS)
        print(f"{'what':<18} {header} {'pydrake/method':>15}")
        for what in _WHAT:
            row = table[what]
            cells = " ".join(f"{row[c]:>8.2f}" for c in _COLUMNS)
            print(f"{what:<18} {cells} {row['pydrake'] / row['method']:>14.1f}x")
        write = table["state write only"]["pydrake"]
        print(f"{'state write only':<18} {'':>35} {write:>8.2f}")
    print(f"first compiled call (cache load or compile): {first_call:.2f} s")
    return {"us_per_call": results, "first_call_s": first_call, "calls": args.calls}
