"""Per-evaluation cost of the Jacobian reference mapping, numpy reference vs compiled kernels.

Times, in microseconds per evaluation on the arm at random states (median of
``--repeats`` blocks of ``--calls`` calls each).  Column ``numpy`` is the
numpy implementation (the compiled kernels' test reference), column
``compiled`` the numba kernels the mapper runs:

- ``Drake call``: writing q into the plant context and
  ``CalcJacobianSpatialVelocity``; the ``numpy`` column also evaluates the
  TCP pose, the second Drake call the recursion used to need;
- ``propagation``: J', ..., J^(K-1) from a given J by the serial-chain
  recursion (no Drake);
- ``J..J^(K-1)``: both together, :meth:`TcpKinematics.derivatives_unchecked`;
- ``mapping math``: (5.1)-(5.5) with null-space terms (5.3) from given
  J..J^(K-1) (no Drake);
- ``mapper system``: one evaluation of all outputs of a
  JacobianReferenceMapper whose ``link_state`` input is re-fixed each call
  (the cache recomputes), the fix of the input included;
- ``mapper in diagram``: the same mapper in a Diagram fed by the plant's
  state output and constant sources: the plant positions change each call
  and all outputs are evaluated through the diagram, i.e. what a
  simulation step pays;
- ``J..J''' autodiff`` and ``J' autodiff``: the AutoDiff cross-check method
  (``--autodiff``), for scale.

The first evaluation of the compiled path in a process loads the kernels
from numba's cache (or compiles them, the first time on a machine); that
time is reported as ``first_call_s``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from seds_drake.bench.timing import median_call_us
from seds_drake.core.constants import ORDER_NAMES


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--n-dof", type=int, choices=(5, 7), default=5, help="arm joints")
    parser.add_argument("--max-order", type=int, choices=(1, 2, 3, 4), default=4,
                        help="highest reference order mapped (1 velocity ... 4 snap)")
    parser.add_argument("--task", choices=("position", "pose"), default="position",
                        help="the mapped task: TCP position (3) or pose (6)")
    parser.add_argument("--calls", type=int, default=200, help="calls per timing block")
    parser.add_argument("--repeats", type=int, default=5, help="timing blocks (median)")
    parser.add_argument(
        "--autodiff", action="store_true", help="also time the AutoDiff method (slow)"
    )


def _time(fn, calls: int, repeats: int) -> float:
    return median_call_us(fn, calls, repeats)


def _mapper_in_diagram(n: int, K: int, task: str, compiled: bool, rng: np.random.Generator):
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from seds_drake.diagrams.arm import add_arm_plant
    from seds_drake.systems.jacobian_reference_mapper import AddJacobianReferenceMapper

    builder = DiagramBuilder()
    arm = add_arm_plant(builder, n_dof=n)
    mapper = AddJacobianReferenceMapper(builder, arm, task=task, max_order=K)
    mapper._compiled = mapper._kin._compiled = compiled
    for p in range(mapper.num_input_ports()):
        port = mapper.get_input_port(p)
        if port.get_name() != "link_state":
            source = builder.AddSystem(ConstantVectorSource(rng.uniform(-1.0, 1.0, port.size())))
            builder.Connect(source.get_output_port(), port)
    for k in range(K):
        builder.ExportOutput(mapper.get_output_port(k), f"out{k}")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = arm.plant.GetMyMutableContextFromRoot(context)
    outputs = [diagram.get_output_port(k) for k in range(K)]
    return arm.plant, plant_context, diagram, context, outputs


def run(args: argparse.Namespace) -> dict:
    from seds_drake.arm.kinematics import _BINOM as KIN_BINOM
    from seds_drake.arm.kinematics import TcpKinematics
    from seds_drake.control.reference_mapping import _BINOM, _map_numpy
    from seds_drake.diagrams.arm import make_arm_plant
    from seds_drake.kernels.kinematics import serial_derivatives as _serial_kernel
    from seds_drake.kernels.mapping import map_references as _map_kernel
    from seds_drake.systems.jacobian_reference_mapper import JacobianReferenceMapper

    if args.calls < 1 or args.repeats < 1:
        raise ValueError("--calls and --repeats must be >= 1")
    n, K, task = args.n_dof, args.max_order, args.task
    calls, repeats = args.calls, args.repeats
    r0, m = (3, 3) if task == "position" else (0, 6)
    arm, _ = make_arm_plant(n)
    plant, frame = arm.plant, arm.tcp_frame
    rng = np.random.default_rng(0)
    states = [rng.uniform(-1.0, 1.0, (4, n)) for _ in range(calls)]
    kin = TcpKinematics(plant, frame, "serial")
    x = [rng.standard_normal((K, m)) for _ in states]
    null = [rng.standard_normal((K, n)) for _ in states]

    # The first compiled evaluation in this process: numba's cache load (or the compilation).
    start = time.perf_counter()
    first = JacobianReferenceMapper(plant, frame, task, max_order=K)
    first_context = first.CreateDefaultContext()
    for p in range(first.num_input_ports()):
        first.get_input_port(p).FixValue(first_context, np.zeros(first.get_input_port(p).size()))
    first.get_output_port(0).Eval(first_context)
    first_call = time.perf_counter() - start

    numpy_t: dict[str, float] = {}
    compiled_t: dict[str, float] = {}
    ctx = kin._context

    def drake_two_calls(i: int) -> None:
        plant.SetPositions(ctx, states[i][0])
        kin._jacobian()
        frame.CalcPoseInWorld(ctx)

    def drake_one_call(i: int) -> None:
        plant.SetPositions(ctx, states[i][0])
        kin._jacobian()

    numpy_t["Drake call"] = _time(drake_two_calls, calls, repeats)
    compiled_t["Drake call"] = _time(drake_one_call, calls, repeats)

    J0 = [kin.jacobian(s[0]) for s in states]
    rates = [np.ascontiguousarray(s[1:K]) for s in states]
    chain = kin._chain_array
    given = TcpKinematics(plant, frame, "serial")  # the numpy recursion without Drake
    given._set_positions = lambda q: None
    box = [0]
    given._jacobian = lambda: J0[box[0]]

    def propagate_numpy(i: int) -> None:
        box[0] = i
        given._serial_numpy(states[i][0], list(rates[i]))

    numpy_t["propagation"] = _time(propagate_numpy, calls, repeats)
    compiled_t["propagation"] = _time(
        lambda i: _serial_kernel(J0[i], chain, rates[i], K - 1, KIN_BINOM), calls, repeats
    )
    kin._compiled = False
    numpy_t["J..J^(K-1)"] = _time(
        lambda i: kin.derivatives_unchecked(states[i][0], list(rates[i])), calls, repeats
    )
    kin._compiled = True
    compiled_t["J..J^(K-1)"] = _time(
        lambda i: kin.derivatives_unchecked(states[i][0], rates[i]), calls, repeats
    )

    J_full = [kin.derivatives_unchecked(s[0], r) for s, r in zip(states, rates, strict=True)]
    J_rows = [list(J[:, r0 : r0 + m]) for J in J_full]
    numpy_t["mapping math"] = _time(
        lambda i: _map_numpy(J_rows[i], list(x[i]), list(null[i]), 1e-4, "thesis"),
        calls,
        repeats,
    )
    compiled_t["mapping math"] = _time(
        lambda i: _map_kernel(
            J_full[i], r0, x[i], null[i], True, 1e-4, False, _BINOM, np.ones(n), False
        ),
        calls,
        repeats,
    )

    for compiled, table in ((False, numpy_t), (True, compiled_t)):
        mapper = JacobianReferenceMapper(plant, frame, task, max_order=K)
        mapper._compiled = mapper._kin._compiled = compiled
        context = mapper.CreateDefaultContext()
        for k in range(K):
            mapper.GetInputPort(f"cartesian_{ORDER_NAMES[k]}").FixValue(context, x[0][k])
            mapper.GetInputPort(f"null_{ORDER_NAMES[k]}").FixValue(context, null[0][k])
        links = [
            mapper.GetInputPort(p) for p in ("link_acceleration", "link_jerk")[: max(0, K - 2)]
        ]
        for k, port in enumerate(links):
            port.FixValue(context, states[0][k + 2])
        state_port = mapper.get_link_state_input_port()
        outputs = [mapper.get_output_port(k) for k in range(mapper.num_output_ports())]

        def evaluate(i: int, state_port=state_port, context=context, outputs=outputs) -> None:
            state_port.FixValue(context, np.concatenate(states[i][:2]))
            for port in outputs:
                port.Eval(context)

        table["mapper system"] = _time(evaluate, calls, repeats)

        d_plant, d_plant_context, _, d_context, d_outputs = _mapper_in_diagram(
            n, K, task, compiled, np.random.default_rng(1)
        )

        def evaluate_diagram(
            i: int, p=d_plant, pc=d_plant_context, c=d_context, outs=d_outputs
        ) -> None:
            p.SetPositions(pc, states[i][0])
            for port in outs:
                port.Eval(c)

        table["mapper in diagram"] = _time(evaluate_diagram, calls, repeats)

    other: dict[str, float] = {}
    if args.autodiff:
        autodiff = TcpKinematics(plant, frame, "autodiff")
        other["J..J^(K-1) autodiff"] = _time(
            lambda i: autodiff.derivatives_unchecked(states[i][0], list(rates[i])),
            max(1, calls // 4),
            repeats,
        )
        other["J' autodiff"] = _time(
            lambda i: autodiff._jacobian_dot(states[i][0], states[i][1]), calls, repeats
        )

    print(
        f"mapping cost, {n}-DoF arm, orders 1..{K}, {task} task, us/call "
        f"(median of {repeats} x {calls}; BLAS 1 thread)"
    )
    print(f"{'what':<20} {'numpy':>10} {'compiled':>10} {'speed-up':>9}")
    for name in numpy_t:
        a, b = numpy_t[name], compiled_t[name]
        print(f"{name:<20} {a:>10.1f} {b:>10.1f} {a / b:>8.1f}x")
    for name, value in other.items():
        print(f"{name:<20} {value:>10.1f}")
    print(f"first compiled call (cache load or compile): {first_call:.2f} s")
    return {
        "n_dof": n,
        "max_order": K,
        "task": task,
        "us_per_call_numpy": numpy_t,
        "us_per_call_compiled": compiled_t,
        "us_per_call_other": other,
        "first_call_s": first_call,
    }
