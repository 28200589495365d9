"""``seds-drake steady-state``: steady-state error against the scale factor (thesis Table 5.1).

A scenario of your own (``--scenario-file/--scenario-name/--scenario-text``)
gives every run's ``config`` (its ``scale``, ``reference_orders`` and
``link_friction`` are set by ``--scales``, ``--orders`` and ``--friction``),
its ``start_offset`` and ``target``, and its ``duration`` when it sets one.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    from seds_drake.commands import _types
    from seds_drake.commands._parallel_options import add_parallel_options, add_runs_option
    from seds_drake.commands._scenario_options import add_scenario_options

    parser = sub.add_parser(
        "steady-state", help="steady-state error vs motion-generator scale (Table 5.1)",
        description="Final distance to the target for each scale and reference order, under "
        "unmodelled link friction (thesis 5.3.7, Table 5.1).",
    )
    parser.add_argument("--model", type=Path, required=True,
                        help="SEDS model file (.npz, in metres; required)")
    parser.add_argument("--scales", type=_types.positive, nargs="+", default=[1, 2, 3, 4, 5],
                        metavar="SCALE",
                        help="motion-generator scales to run, each > 0 (dimensionless "
                        "multiples of the learned flow; default 1 2 3 4 5, the thesis's)")
    parser.add_argument(
        "--orders",
        type=int,
        nargs="+",
        default=[1, 3],
        help="reference orders to compare (1 velocity ... 4 snap; default 1 3)",
    )
    parser.add_argument(
        "--friction",
        type=float,
        default=None,
        help="unmodelled link friction as a multiple of the per-joint defaults "
        "(seds_drake.core.constants LINK_*_FRICTION; 0 = off; default: the study's "
        "STEADY_STATE_FRICTION)",
    )
    parser.add_argument("--duration", type=_types.positive, default=None,
                        help=f"simulated seconds per run (default {DEFAULT_DURATION_S:g} s, or "
                        "the scenario's duration if it sets one; the error is read at the end)")
    parser.add_argument("--out", type=Path, default=Path("report/steady_state.json"),
                        help="table rows (JSON; default report/steady_state.json)")
    add_runs_option(parser, "--out with the suffix .jsonl")
    add_parallel_options(parser)
    add_scenario_options(parser, "steady-state takes its config (scale, reference_orders and "
                         "link_friction from --scales, --orders, --friction), start_offset and "
                         "target, and its duration when it sets one")
    parser.set_defaults(func=run)


#: The default --duration, s.
DEFAULT_DURATION_S = 6.0


def _settings(args: argparse.Namespace):
    """The runs' base config, start offset, target and duration from the scenario options."""
    from seds_drake.commands._scenario_options import given, scenario_of
    from seds_drake.diagrams.reaching import ReachingConfig
    from seds_drake.diagrams.scenarios import DEFAULT_START_OFFSET, Scenario

    duration = DEFAULT_DURATION_S
    if not given(args):
        config, offset, target = ReachingConfig(), DEFAULT_START_OFFSET, None
    else:
        base = Scenario("steady-state", "steady-state error study", ReachingConfig(),
                        duration=DEFAULT_DURATION_S)
        scenario, fields = scenario_of(args, base)
        config, offset, target = scenario.config, scenario.start_offset, scenario.target
        if "duration" in fields:
            duration = scenario.duration
    return config, offset, target, duration if args.duration is None else args.duration


def run(args: argparse.Namespace) -> int:
    from seds_drake.commands._io import Outputs, check_writable
    from seds_drake.commands._types import check_duration
    from seds_drake.core.provenance import provenance
    from seds_drake.diagrams.report import write_metrics
    from seds_drake.diagrams.studies import (
        STEADY_STATE_FRICTION,
        format_steady_state,
        steady_state_study,
    )
    from seds_drake.ds.seds import SEDS
    from seds_drake.studies.run_log import check_run_log

    # Before any work: a typo'd scenario key or a bad value ends the command here.
    config, offset, target, duration = _settings(args)
    runs = Path(args.runs) if args.runs else args.out.with_suffix(".jsonl")
    if runs.resolve() == args.out.resolve():
        raise ValueError(f"--runs and --out must be different files, both are {runs}")
    check_run_log(runs, "--runs")
    check_duration(duration, config)
    check_writable(args.out, runs)
    # Resolved here, not in register(), so building the parser imports no Drake.
    friction = STEADY_STATE_FRICTION if args.friction is None else args.friction
    model = SEDS.load(args.model)
    rows = steady_state_study(
        model,
        scales=args.scales,
        reference_orders=args.orders,
        friction=friction,
        duration=duration,
        start_offset=offset,
        config=config,
        target=target,
        progress=True,
        n_jobs=args.n_jobs,
        scheduler=args.scheduler,
        out=runs,
    )
    print(format_steady_state(rows))
    print(f"runs in {runs}")
    summary = {**provenance(args.argv), "friction": friction, "rows": rows}
    with Outputs() as outputs:
        print(f"wrote {outputs.save(args.out, lambda p: write_metrics(p, summary))}")
    return 0
