"""``seds-drake draw-diagram``: render the reaching diagram's wiring as a picture (Graphviz).

By default the picture is a summary read from the built diagram: one box per
subsystem (its name and type), one arrow per connection labelled with the
signal (the output port's name), the elastic drive's and the controller's
systems grouped, laid out top to bottom and at most :data:`MAX_WIDTH_IN`
inches wide.  ``--full`` draws Drake's own Graphviz picture instead (every
port of every system), top to bottom.
"""

from __future__ import annotations

import argparse
import html
import shutil
import subprocess
from pathlib import Path

#: Width and height (inches) that Graphviz scales the summary down to, if larger.
MAX_WIDTH_IN = 14.0
MAX_HEIGHT_IN = 20.0

#: Name prefixes of the subsystems drawn together, and the group's title.
GROUPS = {
    "elastic_drive_": "elastic drive: motors, springs, link torque",
    "reaching_controller_": "reaching controller: SEDS -> reference mapping -> ESP torque",
}


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "draw-diagram", help="render the closed-loop reaching diagram with Graphviz (needs 'dot')"
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("docs/images/reaching_diagram.svg"),
        help="output file; the suffix (.svg, .png) picks the format "
        "(default: docs/images/reaching_diagram.svg)",
    )
    parser.add_argument("--n-dof", type=int, default=5, choices=(5, 7),
                        help="arm's joints (default: 5)")
    parser.add_argument("--orientation", action="store_true", help="7-DoF with QuatDS")
    parser.add_argument("--full", action="store_true",
                        help="Drake's own picture with every port, instead of the summary")
    parser.set_defaults(func=run)


def _node_id(system) -> str:
    return f"s{id(system)}"


def summary_dot(diagram, title: str = "") -> str:
    """Graphviz source of a summary of ``diagram``'s wiring (see the module docstring).

    Parameters
    ----------
    diagram : pydrake.systems.framework.Diagram
    title : str
        The picture's title; default: the diagram's name.

    Returns
    -------
    str
        DOT source.
    """
    from pydrake.systems.framework import InputPortIndex

    systems = list(diagram.GetSystems())
    name = title or f"Diagram '{diagram.get_name()}'"
    lines = [
        "digraph reaching {",
        "rankdir=TB;",
        f'size="{MAX_WIDTH_IN:g},{MAX_HEIGHT_IN:g}";',
        "nodesep=0.3; ranksep=0.5; newrank=true;",
        f'labelloc=t; fontsize=16; fontname="Helvetica"; label="{html.escape(name)}";',
        'node [shape=box, style="rounded,filled", fillcolor="#eef3fb", fontname="Helvetica",'
        " fontsize=11];",
        'edge [fontname="Helvetica", fontsize=9, color="#555555"];',
    ]

    def node(system) -> str:
        kind = type(system).__name__
        return (f'{_node_id(system)} [label=<<B>{html.escape(system.get_name())}</B>'
                f"<BR/><FONT POINT-SIZE=\"9\">{html.escape(kind)}</FONT>>];")

    grouped = set()
    for k, (prefix, label) in enumerate(GROUPS.items()):
        members = [s for s in systems if s.get_name().startswith(prefix)]
        if not members:
            continue
        lines.append(f"subgraph cluster_{k} {{")
        lines.append(f'label="{html.escape(label)}"; style="rounded,dashed"; color="#888888";'
                     ' fontsize=11;')
        lines.extend(node(s) for s in members)
        lines.append("}")
        grouped.update(id(s) for s in members)
    lines.extend(node(s) for s in systems if id(s) not in grouped)
    # Diagram inputs: one plain node each, wired to the systems that read them.
    for i in range(diagram.num_input_ports()):
        port = diagram.get_input_port(i)
        lines.append(f'in{i} [shape=plaintext, style="", label="input: '
                     f'{html.escape(port.get_name())}", fontcolor="#1f4fb4"];')
        for system, index in diagram.GetInputPortLocators(InputPortIndex(i)):
            target = system.get_input_port(int(index)).get_name()
            lines.append(f'in{i} -> {_node_id(system)} [color="#1f4fb4", '
                         f'label="{html.escape(target)}"];')
    # One arrow per pair of systems, labelled with the signals it carries.
    signals: dict[tuple[str, str], list[str]] = {}
    for (dst, _), (src, out_index) in diagram.connection_map().items():
        signal = src.get_output_port(int(out_index)).get_name()
        carried = signals.setdefault((_node_id(src), _node_id(dst)), [])
        if signal not in carried:
            carried.append(signal)
    for (src, dst), carried in signals.items():
        lines.append(f'{src} -> {dst} [label="{html.escape(", ".join(carried))}"];')
    lines.append("}")
    return "\n".join(lines) + "\n"


def full_dot(diagram) -> str:
    """Drake's own Graphviz source of ``diagram`` (depth 1), laid out top to bottom."""
    return diagram.GetGraphvizString(max_depth=1).replace("rankdir=LR", "rankdir=TB", 1)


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
    what = f"{args.n_dof}-DoF elastic arm" + (" with QuatDS" if args.orientation else "")
    dot_source = (full_dot(reaching.diagram) if args.full else
                  summary_dot(reaching.diagram, f"Closed-loop reaching diagram, {what}"))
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
