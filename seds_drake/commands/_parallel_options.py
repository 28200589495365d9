"""The options of the commands whose runs go through :mod:`seds_drake.studies.parallel`."""

from __future__ import annotations

import argparse


def add_parallel_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--n-jobs`` and ``--scheduler``, as ``seds-drake sweep`` has them."""
    from seds_drake.commands._types import n_jobs

    parser.add_argument("--n-jobs", type=n_jobs, default=1,
                        help="joblib worker processes without --scheduler (-1: all cores; "
                        "default 1: this process)")
    parser.add_argument("--scheduler", default=None,
                        help="Dask scheduler address, e.g. tcp://host:8786 (workers need "
                        "seds_drake installed)")


def add_runs_option(parser: argparse.ArgumentParser, default: str) -> None:
    """Add ``--runs FILE.jsonl``: the resumable results file, one line per finished run."""
    parser.add_argument("--runs", default=None, metavar="FILE.jsonl",
                        help="results file, one JSON line per finished run; a rerun skips the "
                        f"runs found in it (default: {default})")
