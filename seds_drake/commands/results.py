"""``seds-drake results``: write the results page from the JSON results the other commands wrote.

Reads every ``*.json`` and ``*.jsonl`` file in ``--dir`` (default
``docs/results``) and writes one markdown page (default ``docs/results.md``)
with :func:`seds_drake.reporting.results.build_page`.  A file that cannot be read is
left out with a warning naming it, and the command then ends with status 1
(the page is written, but incomplete); a missing folder or an unwritable
page ends with status 2.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    from seds_drake.reporting.results import DEFAULT_DIR, DEFAULT_PAGE

    parser = sub.add_parser(
        "results",
        help="write docs/results.md from the JSON results in docs/results/",
        description="Build the results page: one section per JSON (or JSON lines) result "
        "file, each naming the command, date and machine that made it.",
    )
    parser.add_argument(
        "--dir",
        type=Path,
        default=DEFAULT_DIR,
        help=f"folder of the JSON results (default {DEFAULT_DIR})",
    )
    parser.add_argument(
        "--out", type=Path, default=DEFAULT_PAGE, help=f"the page (default {DEFAULT_PAGE})"
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import sys
    import warnings

    from seds_drake.commands._io import Outputs, check_writable
    from seds_drake.core.files import write_text
    from seds_drake.reporting.results import ResultsWarning, build_page

    check_writable(args.out)
    if not args.dir.is_dir():
        raise FileNotFoundError(f"--dir {args.dir} is not a folder of results")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ResultsWarning)
        page = build_page(args.dir)
    for w in caught:
        if issubclass(w.category, ResultsWarning):
            print(f"seds-drake results: warning: {w.message}", file=sys.stderr)
    with Outputs() as outputs:
        path = outputs.save(args.out, lambda p: write_text(p, page.text))
    count = len(page.results)
    print(f"wrote {path} ({count} result file{'s' if count != 1 else ''} from {args.dir})")
    return 1 if page.skipped else 0
