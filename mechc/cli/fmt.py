"""`mechc fmt`: rewrite `.mech` files in the canonical layout. It owns the command's options and
the formatter's file handling (standard input, --check, --diff, atomic rewrites, the tally) in
one place; the layout itself is ``compiler/fmt.py`` and the atomic rewrite is
``runtime/files.py``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ..runtime.files import OutputError, output_error, replace_contents
from .common import (
    EXIT_ERRORS,
    EXIT_OK,
    EXIT_USAGE,
    STDIN,
    add_color_option,
    collect,
    read_stdin,
    report_output_error,
    stdin_too_large,
    usage,
    use_color,
)

__all__ = ["add_parser", "run"]

_EPILOG = """\
examples:
  mechc fmt examples/                       rewrite every .mech file below a folder
  mechc fmt --check examples/ stdlib/       exit 1 and list the files that are not formatted
  mechc fmt --diff examples/walker.mech     show what would change, write nothing
  mechc fmt - < examples/fourbar.mech > out.mech   standard input to standard output
  mechc fmt --check - < examples/fourbar.mech      exit 1 if it would change

exit status: 0 done (or, with --check, nothing to change), 1 a file would change (--check) or
does not parse, 2 bad usage
"""


def add_parser(sub: Any) -> argparse.ArgumentParser:
    fmt = sub.add_parser(
        "fmt", help="rewrite files in the one canonical layout",
        description="Lay out `.mech` files in mechc's canonical layout: 4-space indentation,\n"
                    "one statement per line, aligned declarations, comments kept. A file that\n"
                    "does not parse is reported as `mechc check` reports it, and left alone.\n"
                    "The rules are in docs/workflow.md.",
        epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    fmt.add_argument("paths", nargs="*", metavar="FILE",
                     help="`.mech` files or folders (none, or `-`: standard input to standard "
                          "output)")
    fmt.add_argument("--check", action="store_true",
                     help="write nothing; exit 1 and list the files that would change")
    fmt.add_argument("--diff", action="store_true",
                     help="write nothing; print a unified diff of what would change")
    add_color_option(fmt)
    fmt.add_argument("-q", "--quiet", action="store_true",
                     help="print only diagnostics (and, with --check, the files' names)")
    return fmt


def run(args: argparse.Namespace) -> int:
    color = use_color(args.color, sys.stderr)
    paths = list(args.paths)
    if not paths or paths == ["-"]:
        return _stdin(args, color)
    if "-" in paths:
        return usage("`-` (standard input) cannot be mixed with files")
    files, problems = collect(paths)
    if problems:
        for msg in problems:
            usage(msg)
        return EXIT_USAGE
    changed: list[Path] = []
    failed: list[Path] = []
    unchanged = 0
    for f in dict.fromkeys(files):  # a file named twice is formatted once
        status = _one(f, args, color)
        if status == "changed":
            changed.append(f)
        elif status == "failed":
            failed.append(f)
        else:
            unchanged += 1
    if not args.quiet:
        print(_tally(len(changed), unchanged, len(failed), args.check or args.diff),
              file=sys.stderr)
    if failed or (args.check and changed):
        return EXIT_ERRORS
    return EXIT_OK


def _one(path: Path, args: argparse.Namespace, color: bool) -> str:
    """Format one file: "changed", "unchanged" or "failed" (diagnostics printed)."""
    from ..compiler.diagnostics import Diagnostics, InternalError
    from ..compiler.fmt import format_sourcefile
    from ..compiler.reading import read_bytes, read_source
    from ..compiler.render import print_diagnostics
    from ..compiler.source import SourceMap

    name = str(path)
    sources, diags = SourceMap(), Diagnostics()
    sf = read_source(path, sources, diags, name)
    try:
        out = format_sourcefile(sf, diags) if sf is not None else None
    except InternalError as exc:  # the safety check caught a formatter bug: write nothing
        print(f"mechc: internal error in `{name}`: {exc}", file=sys.stderr)
        return "failed"
    if sf is None or out is None:  # (no source file, no layout)
        print_diagnostics(diags.sorted(), sources, sys.stderr, color=color)
        return "failed"
    try:
        raw = read_bytes(path)  # bounded, and no pipe or device, as read_source
    except OSError as exc:
        print(f"mechc: error: cannot read `{name}`: {exc.strerror or exc}", file=sys.stderr)
        return "failed"
    new = out.encode("utf-8")
    if new == raw:
        return "unchanged"
    if args.diff:
        _print_diff(sf.text, out, name)
    if args.check or args.diff:
        if args.check:
            print(f"would reformat {name}")
        return "changed"
    try:
        replace_contents(path, new)
    except OSError as exc:  # (replace_contents raises OutputError; anything else is one too)
        if not isinstance(exc, OutputError):
            exc = output_error(name, exc.strerror or str(exc), exc.errno)
        report_output_error(exc, color)
        return "failed"
    if not args.quiet:
        print(f"reformatted {name}")
    return "changed"


def _stdin(args: argparse.Namespace, color: bool) -> int:
    from ..compiler.diagnostics import Diagnostics
    from ..compiler.fmt import format_sourcefile
    from ..compiler.reading import source_from_bytes
    from ..compiler.render import print_diagnostics
    from ..compiler.source import SourceMap

    data = read_stdin(args)  # bounded as a file is (one byte over is enough for M0003)
    if data is None:
        return EXIT_ERRORS
    sources, diags = SourceMap(), Diagnostics()
    sf = None if stdin_too_large(data, sources, diags) else \
        source_from_bytes(STDIN, data, sources, diags)
    out = format_sourcefile(sf, diags) if sf is not None else None
    if sf is None or out is None:  # (no source file, no layout)
        print_diagnostics(diags.sorted(), sources, sys.stderr, color=color)
        return EXIT_ERRORS
    changed = out.encode("utf-8") != data
    if args.diff:
        if changed:
            _print_diff(sf.text, out, STDIN)
    elif not args.check:
        sys.stdout.write(out)
        sys.stdout.flush()
    return EXIT_ERRORS if args.check and changed else EXIT_OK


def _print_diff(old: str, new: str, name: str) -> None:
    import difflib  # (only for --diff: with heapq, 2-4 ms of every command's start)

    old_lines = old.replace("\r\n", "\n").splitlines(keepends=True)
    if old_lines and not old_lines[-1].endswith("\n"):
        old_lines[-1] += "\n"
    diff = difflib.unified_diff(old_lines, new.splitlines(keepends=True),
                                f"{name} (original)", f"{name} (formatted)")
    text = "".join(diff)
    if not text and old != new:  # only line ends, a byte-order mark or the final newline
        text = (f"--- {name} (original)\n+++ {name} (formatted)\n"
                "(only line endings, a byte-order mark or the end of the file change)\n")
    sys.stdout.write(text)


def _tally(changed: int, unchanged: int, failed: int, dry: bool) -> str:
    def n(k: int, word: str = "file") -> str:
        return f"{k} {word}{'' if k == 1 else 's'}"

    verb = "would be reformatted" if dry else "reformatted"
    parts = [f"{n(changed)} {verb}", f"{n(unchanged)} already formatted"]
    if failed:
        parts.append(f"{n(failed)} not formatted (errors above)")
    return "mechc fmt: " + ", ".join(parts)
