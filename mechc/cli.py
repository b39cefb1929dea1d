"""The `mechc` command line.

Exit codes: 0 no errors, 1 errors were reported, 2 bad usage, 70 an internal error (a bug).
Diagnostics go to stderr, results to stdout.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Sequence

EXIT_OK, EXIT_ERRORS, EXIT_USAGE, EXIT_INTERNAL = 0, 1, 2, 70

_EPILOG = """\
examples:
  mechc check examples/fourbar.mech        check one file
  mechc check examples/                    check every .mech file below a folder
  mechc check --format json a.mech b.mech  diagnostics as JSON, for editors and CI
  mechc check --emit graph a.mech          print the constraint graph as text
  mechc graph a.mech -o a-graph.png        draw the constraint graph

exit status: 0 no errors, 1 errors reported, 2 bad usage
"""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # argparse exits 2 on misuse, as we want
        self.print_usage(sys.stderr)
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    p = _Parser(prog="mechc", description="A compiler toolchain for planar mechanisms: "
                "check, simulate and animate `.mech` files.",
                epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"mechc {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    check = sub.add_parser(
        "check", help="report every problem and summarise each mechanism",
        description="Check `.mech` files: every error and warning, and a one-line summary of "
                    "each valid mechanism.",
        epilog="examples:\n  mechc check examples/fourbar.mech\n  mechc check examples/\n"
               "  mechc check --format json broken.mech\n",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    check.add_argument("paths", nargs="+", metavar="FILE", help="`.mech` files or folders")
    check.add_argument("--emit", choices=("graph",), default=None,
                       help="also print an intermediate form: `graph` is the constraint graph")
    _add_output_options(check)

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
    graph.add_argument("--mechanism", metavar="NAME",
                       help="which mechanism of the file (default: the last one)")
    graph.add_argument("--color", choices=("auto", "always", "never"), default="auto",
                       help="colour diagnostics (default: %(default)s)")
    return p


def _add_output_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--format", choices=("text", "json"), default="text",
                   help="how to print diagnostics (default: %(default)s)")
    p.add_argument("--color", choices=("auto", "always", "never"), default="auto",
                   help="colour diagnostics (default: %(default)s: only on a terminal)")
    p.add_argument("-q", "--quiet", action="store_true", help="print only diagnostics")


def _use_color(choice: str, stream) -> bool:
    if choice == "always":
        return True
    if choice == "never" or os.environ.get("NO_COLOR"):
        return False
    return hasattr(stream, "isatty") and stream.isatty()


def _collect(paths: Sequence[str]) -> tuple[list[Path], list[str]]:
    files: list[Path] = []
    problems: list[str] = []
    for raw in paths:
        p = Path(raw)
        try:
            if p.is_dir():
                found = sorted(f for f in p.rglob("*.mech")
                               if not any(part.startswith(".")
                                          for part in f.relative_to(p).parts))
                if not found:
                    os.listdir(p)  # an unreadable folder says so here
                    problems.append(f"no `.mech` files under `{raw}`")
                files.extend(found)
            elif p.exists():
                files.append(p)
            else:
                problems.append(f"no such file or folder: `{raw}`")
        except OSError as exc:
            problems.append(f"cannot read `{raw}`: {exc.strerror or exc}")
    return files, problems


def cmd_check(args: argparse.Namespace) -> int:
    from .compiler import Session
    from .compiler.render import print_diagnostics, render_json

    files, problems = _collect(args.paths)
    if problems:
        for msg in problems:
            print(f"mechc: error: {msg}", file=sys.stderr)
        return EXIT_USAGE
    session = Session()
    for f in files:
        session.add_file(f, str(f))
    result = session.result()
    diags = result.diagnostics.sorted()
    summaries = [_summary(fr.path, a) for fr in result.files for a in fr.analyses]
    ok = sum(1 for s in summaries if s["ok"])
    errors, warnings = result.diagnostics.error_count, result.diagnostics.warning_count
    if args.format == "json":
        extra = {"graphs": [a.graph.dump() for a in result.analyses]} if args.emit else {}
        print(render_json(diags, result.sources, mechanisms=summaries, errors=errors,
                          warnings=warnings, **extra))
    else:
        print_diagnostics(diags, result.sources, sys.stderr,
                          color=_use_color(args.color, sys.stderr))
        if not args.quiet:
            for s in summaries:
                print(f"{s['file']}: `{s['mechanism']}`: {s['summary']}")
            print(_tally(len(files), errors, warnings, ok))
        if args.emit == "graph":
            for a in result.analyses:
                print(a.graph.dump())
    return EXIT_ERRORS if errors else EXIT_OK


def _summary(path: str, a) -> dict:
    m, mob = a.model, a.mobility
    return {"file": path, "mechanism": m.name, "ok": a.ok, "dof": mob.dof_free,
            "dof_after_drives": mob.dof, "grubler": mob.grubler, "drives": len(m.drives),
            "verdict": mob.verdict, "moving_bodies": m.moving_bodies,
            "joints": m.revolute_joints() + len(m.slots) + len(m.pairs),
            "summary": f"{mob.summary()} — {m.summary()}"}


def cmd_graph(args: argparse.Namespace) -> int:
    from .compiler import Session
    from .compiler.render import print_diagnostics

    out = Path(args.output)
    if out.suffix not in (".png", ".svg"):
        print(f"mechc: error: `{args.output}` must end in .png or .svg", file=sys.stderr)
        return EXIT_USAGE
    if not Path(args.file).is_file():
        print(f"mechc: error: no such file: `{args.file}`", file=sys.stderr)
        return EXIT_USAGE
    session = Session()
    session.add_file(args.file, args.file)
    result = session.result()
    print_diagnostics(result.diagnostics.sorted(), result.sources, sys.stderr,
                      color=_use_color(args.color, sys.stderr))
    chosen = _choose(result.analyses, args.mechanism, args.file)
    if chosen is None:
        return EXIT_ERRORS if result.diagnostics.has_errors else EXIT_USAGE
    from .graphplot import draw_graph

    draw_graph(chosen.graph, out)
    print(f"wrote {out} (the constraint graph of `{chosen.model.name}`)")
    return EXIT_OK


def _choose(analyses, name: str | None, path: str):
    """The mechanism named with --mechanism, or the last one in the file."""
    if name is None:
        return analyses[-1] if analyses else None
    for a in analyses:
        if a.model.name == name:
            return a
    known = ", ".join(f"`{a.model.name}`" for a in analyses) or "none that compiled"
    print(f"mechc: error: no mechanism `{name}` in `{path}` (it has {known})", file=sys.stderr)
    return None


def _tally(files: int, errors: int, warnings: int, ok: int) -> str:
    def n(k: int, word: str) -> str:
        return f"{k} {word}{'' if k == 1 else 's'}"

    head = f"checked {n(files, 'file')}: {n(ok, 'mechanism')} ok"
    if errors or warnings:
        head += f", {n(errors, 'error')}, {n(warnings, 'warning')}"
    return head


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        return {"check": cmd_check, "graph": cmd_graph}[args.command](args)
    except KeyboardInterrupt:
        print("mechc: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return EXIT_OK
    except Exception as exc:  # a bug in mechc, never the user's input
        if os.environ.get("MECHC_BACKTRACE"):
            raise
        print(f"mechc: internal error (this is a bug in mechc, not in your file): "
              f"{type(exc).__name__}: {exc}\n"
              "  run again with MECHC_BACKTRACE=1 to see where, and please report it",
              file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    raise SystemExit(main())
