"""Per-evaluation cost of the Jacobian reference mapping: kinematics, DLS mapping, mapper system.

Times, in microseconds per evaluation on the arm at random states (median of
``--repeats`` blocks of ``--calls`` calls each):

- ``J..J''' serial`` / ``J..J''' autodiff``: :class:`TcpKinematics` with the
  exact serial-chain method and with the AutoDiff/central-difference one;
- ``J' autodiff``: the AutoDiff J' alone (ARCHITECTURE.md quotes ~90 us);
- ``mapping math``: (5.1)-(5.5) with null-space terms (5.3) from given
  J..J''' (no Drake);
- ``mapper system``: one evaluation of all outputs of the
  JacobianReferenceMapper with its inputs changed each call (the cache
  recomputes), i.e. what a simulation step pays.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--n-dof", type=int, choices=(5, 7), default=5, help="arm joints")
    parser.add_argument("--max-order", type=int, choices=(1, 2, 3, 4), default=4)
    parser.add_argument("--calls", type=int, default=200, help="calls per timing block")
    parser.add_argument("--repeats", type=int, default=5, help="timing blocks (median)")


def _time(fn, calls: int, repeats: int) -> float:
    blocks = []
    for _ in range(repeats):
        start = time.perf_counter()
        for i in range(calls):
            fn(i)
        blocks.append((time.perf_counter() - start) / calls)
    return float(np.median(blocks) * 1e6)


def run(args: argparse.Namespace) -> dict:
    from seds_drake.diagrams.arm import make_arm_plant
    from seds_drake.kinematics import TcpKinematics
    from seds_drake.reference_mapping import _map
    from seds_drake.systems.jacobian_reference_mapper import JacobianReferenceMapper

    if args.calls < 1 or args.repeats < 1:
        raise ValueError("--calls and --repeats must be >= 1")
    n, K = args.n_dof, args.max_order
    arm, _ = make_arm_plant(n)
    rng = np.random.default_rng(0)
    states = [rng.uniform(-1.0, 1.0, (4, n)) for _ in range(args.calls)]
    serial = TcpKinematics(arm.plant, arm.tcp_frame, "serial")
    autodiff = TcpKinematics(arm.plant, arm.tcp_frame, "autodiff")
    times = {}
    times["J..J''' serial"] = _time(
        lambda i: serial._derivatives(states[i][0], list(states[i][1:K])), args.calls, args.repeats
    )
    times["J..J''' autodiff"] = _time(
        lambda i: autodiff._derivatives(states[i][0], list(states[i][1:K])),
        max(1, args.calls // 4),
        args.repeats,
    )
    times["J' autodiff"] = _time(
        lambda i: autodiff._jacobian_dot(states[i][0], states[i][1]), args.calls, args.repeats
    )
    J = [[Jk[3:] for Jk in serial._derivatives(s[0], list(s[1:K]))] for s in states]
    x = [list(rng.standard_normal((K, 3))) for _ in states]
    null = [list(rng.standard_normal((K, n))) for _ in states]
    times["mapping math"] = _time(
        lambda i: _map(J[i], x[i], null[i], 1e-4, "thesis"), args.calls, args.repeats
    )
    mapper = JacobianReferenceMapper(arm.plant, arm.tcp_frame, max_order=K)
    context = mapper.CreateDefaultContext()
    for k in range(K):
        mapper.GetInputPort(_cart(k)).FixValue(context, x[0][k])
        mapper.GetInputPort(_null(k)).FixValue(context, null[0][k])
    links = [mapper.GetInputPort(p) for p in ("link_acceleration", "link_jerk")[: max(0, K - 2)]]
    for k, port in enumerate(links):
        port.FixValue(context, states[0][k + 2])
    state_port = mapper.get_link_state_input_port()
    outputs = [mapper.get_output_port(k) for k in range(mapper.num_output_ports())]

    def evaluate(i: int) -> None:
        state_port.FixValue(context, np.concatenate(states[i][:2]))
        for port in outputs:
            port.Eval(context)

    times["mapper system"] = _time(evaluate, args.calls, args.repeats)
    print(f"mapping cost, {n}-DoF arm, orders 1..{K}, position task (BLAS 1 thread)")
    print(f"{'what':<20} {'us/call':>10}")
    for name, value in times.items():
        print(f"{name:<20} {value:>10.1f}")
    return {"n_dof": n, "max_order": K, "us_per_call": times}


def _cart(k: int) -> str:
    return f"cartesian_{('velocity', 'acceleration', 'jerk', 'snap')[k]}"


def _null(k: int) -> str:
    return f"null_{('velocity', 'acceleration', 'jerk', 'snap')[k]}"
