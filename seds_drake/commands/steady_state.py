"""``seds-drake steady-state``: steady-state error against the scale factor (thesis Table 5.1)."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "steady-state", help="steady-state error vs motion-generator scale (Table 5.1)"
    )
    parser.add_argument("--model", type=Path, required=True, help="SEDS model file (.npz)")
    parser.add_argument("--scales", type=float, nargs="+", default=[1, 2, 3, 4, 5])
    parser.add_argument(
        "--orders",
        type=int,
        nargs="+",
        default=[1, 3],
        help="reference orders to compare (1 velocity ... 4 snap)",
    )
    parser.add_argument(
        "--friction",
        type=float,
        default=None,
        help="unmodelled link friction as a multiple of the per-joint defaults "
        "(seds_drake.constants LINK_*_FRICTION; 0 = off; default: the study's "
        "STEADY_STATE_FRICTION)",
    )
    parser.add_argument("--duration", type=float, default=6.0)
    parser.add_argument("--out", type=Path, default=Path("report/steady_state.json"))
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from seds_drake.diagrams.report import write_metrics
    from seds_drake.diagrams.studies import (
        STEADY_STATE_FRICTION,
        format_steady_state,
        steady_state_study,
    )
    from seds_drake.seds import SEDS

    # Resolved here, not in register(), so building the parser imports no Drake.
    friction = STEADY_STATE_FRICTION if args.friction is None else args.friction
    model = SEDS.load(args.model)
    total = len(args.scales) * len(args.orders)
    with tqdm(total=total, desc="steady state", unit="run") as bar:
        rows = steady_state_study(
            model,
            scales=args.scales,
            reference_orders=args.orders,
            friction=friction,
            duration=args.duration,
            progress=lambda done, _n: bar.update(done - bar.n),
        )
    print(format_steady_state(rows))
    print(f"wrote {write_metrics(args.out, {'friction': friction, 'rows': rows})}")
    return 0
