"""`mechc graph`: draw one mechanism's constraint graph as a .png or .svg (default
`NAME-graph.png` in the current folder, NAME the file's). It owns the command's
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
    add_param_option,
    add_root_option,
    compile_one,
    output_path,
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
        epilog="examples:\n"
               "  mechc graph examples/fourbar.mech               fourbar-graph.png, here\n"
               "  mechc graph examples/planetary.mech -o planetary.svg\n"
               "  mechc graph - -o g.png < examples/fourbar.mech   from standard input\n",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    graph.add_argument("file", metavar="FILE",
                       help="a `.mech` file (`-`: standard input, called `<stdin>`; then -o is "
                            "needed)")
    graph.add_argument("-o", "--output", metavar="OUT",
                       help="the picture to write: .png or .svg (default: the file's name "
                            "with -graph.png, here)")
    add_mechanism_option(graph)
    add_param_option(graph)
    add_color_option(graph)
    add_root_option(graph)
    return graph


def run(args: argparse.Namespace) -> int:
    out = output_path(args, "-graph.png", "(.png or .svg) to name the picture")
    if isinstance(out, int):
        return out
    if out.suffix not in (".png", ".svg"):
        return usage(f"`{out}` must end in .png or .svg")
    if args.file != "-" and not Path(args.file).exists():
        return usage(f"no such file: `{args.file}`")
    bad = output_problem(args, out)
    if bad is not None:
        return bad
    # a graph is drawn even when the rigidity analysis found problems: it shows them
    result, chosen = compile_one(args, need_ok=False)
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
