"""``seds-drake bench TOPIC``: run one benchmark and print (and optionally save) its numbers."""

from __future__ import annotations

import argparse
import importlib
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    from seds_drake.bench import TOPICS

    parser = sub.add_parser("bench", help="run a benchmark (see 'bench -h' for topics)")
    topics = parser.add_subparsers(dest="topic", metavar="TOPIC")
    topics.required = True
    for name, module_path in TOPICS.items():
        module = importlib.import_module(module_path)
        tp = topics.add_parser(name, help=(module.__doc__ or "").strip().splitlines()[0])
        tp.add_argument("--json", type=Path, default=None, help="also write the results here")
        module.add_arguments(tp)
        tp.set_defaults(func=_run, module=module)


def _run(args: argparse.Namespace) -> int:
    from threadpoolctl import threadpool_limits

    from seds_drake.commands._io import Outputs, check_writable
    from seds_drake.core.provenance import provenance

    check_writable(args.json)

    # BLAS threads fight over this machine's two cores; pin them for stable timings.
    with threadpool_limits(limits=1):
        results = args.module.run(args)
    made = provenance(args.argv)
    made["machine"]["blas_threads"] = 1
    results = {"topic": args.topic, **made, **results}
    if args.json is not None:
        from seds_drake.core.jsonio import write_json

        with Outputs() as outputs:
            print(f"wrote {outputs.save(args.json, lambda p: write_json(p, results))}")
    return 0
