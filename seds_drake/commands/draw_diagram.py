"""``seds-drake draw-diagram``: render the reaching diagram's wiring as a picture (Graphviz)."""

from __future__ import annotations

import argparse
import shutil
import subprocess
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "draw-diagram", help="render the closed-loop reaching diagram with Graphviz (needs 'dot')"
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("docs/images/reaching_diagram.svg"),
        help="output file; the suffix (.svg, .png) picks the format",
    )
    parser.add_argument("--n-dof", type=int, default=5, choices=(5, 7))
    parser.add_argument("--orientation", action="store_true", help="7-DoF with QuatDS")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from seds_drake.core.files import write_bytes, write_text
    from seds_drake.diagrams.reaching import ReachingConfig, build_reaching_diagram
    from seds_drake.ds.seds import random_stable_seds

    config = ReachingConfig(n_dof=args.n_dof, orientation=args.orientation)
    # The wiring does not depend on the model's numbers: any stable 3-D model will do.
    seds = random_stable_seds(3, 3, np.random.default_rng(0))
    quatds = None
    if args.orientation:
        from seds_drake.data import synthetic_reaching
        from seds_drake.ds.quatds import QuatDS

        quatds = QuatDS(n_components=2).fit(synthetic_reaching()[:4])
    reaching = build_reaching_diagram(config, seds, quatds, log=False)
    dot_source = reaching.diagram.GetGraphvizString(max_depth=1)
    dot = shutil.which("dot")
    if dot is None:
        path = write_text(args.out.with_suffix(".dot"), dot_source)
        print(
            f"Graphviz 'dot' not found; wrote the source to {path} "
            "(install graphviz, e.g. 'apt-get install graphviz', to render it)"
        )
        return 0
    fmt = args.out.suffix.lstrip(".") or "svg"
    drawn = subprocess.run([dot, f"-T{fmt}"], input=dot_source.encode(), capture_output=True,
                           check=True)
    print(f"wrote {write_bytes(args.out, drawn.stdout)}")
    return 0
