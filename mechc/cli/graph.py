"""`mechc graph`: draw one mechanism's constraint graph as a .png or .svg. It owns the command's
options and checks; the drawing itself is ``mechc/graphplot.py`` (the one module that draws a
graph, usable from Python as well), loaded only when a picture is written.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from .common import (
    EXIT_ERRORS,
    EXIT_OK,
    EXIT_USAGE,
    add_color_option,
    add_mechanism_option,
    add_root_option,
    choose,
    compile_one,
    output_problem,
    report_output_error,
    usage,
    use_color,
)

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> argparse.ArgumentParser:
    graph = sub.add_parser(
        "graph", help="draw a mechanism's constraint graph",
        description="Draw the constraint graph (points, links, drives and the conceptual "
                    "joints of slots and rolling pairs) in the style of the paper's figures.",
        epilog="examples:\n  mechc graph examples/fourbar.mech -o fourbar-graph.png\n"
               "  mechc graph examples/planetary.mech -o planetary.svg\n",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    graph.add_argument("file", metavar="FILE", help="a `.mech` file")
    graph.add_argument("-o", "--output", required=True, metavar="OUT",
                       help="the picture to write: .png or .svg")
    add_mechanism_option(graph)
    add_color_option(graph)
    add_root_option(graph)
    return graph


def run(args: argparse.Namespace) -> int:
    out = Path(args.output)
    if out.suffix not in (".png", ".svg"):
        return usage(f"`{args.output}` must end in .png or .svg")
    if not Path(args.file).exists():
        return usage(f"no such file: `{args.file}`")
    bad = output_problem(args, out)
    if bad is not None:
        return bad
    # a graph is drawn even when the rigidity analysis found problems: it shows them
    result, _ = compile_one(args, need_ok=False)
    chosen = choose(result.analyses, args.mechanism, args.file)
    if chosen is None:
        return EXIT_ERRORS if result.diagnostics.has_errors else EXIT_USAGE
    from ..graphplot import draw_graph
    from ..runtime.files import OutputError

    try:
        draw_graph(chosen.graph, out)
    except OutputError as exc:
        return report_output_error(exc, use_color(args.color, sys.stderr))
    print(f"wrote {out} (the constraint graph of `{chosen.model.name}`)")
    return EXIT_OK
