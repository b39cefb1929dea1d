"""`mechc plan`: print how mechc solves a mechanism, step by step, as text or as the plan's
JSON (`--format json`; `--json`, its older spelling, still works and says so). It owns only the
command's options; compiling and planning are ``common.planned``, and the plan's text and JSON
are ``compiler/plan.py``'s.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from .common import (
    EXIT_OK,
    add_color_option,
    add_format_option,
    add_mechanism_option,
    add_param_option,
    add_root_option,
    planned,
    usage,
)

__all__ = ["add_parser", "run"]


class _Implicit(str):
    """--format's default, told from a `--format text` that was given (a plain str)."""


_TEXT = _Implicit("text")


def add_parser(sub: Any) -> argparse.ArgumentParser:
    plan = sub.add_parser(
        "plan", help="print the solving path",
        description="Print how mechc solves the mechanism: each step, what it solves, from "
                    "what, and how (closed form, or a numeric block of N unknowns).",
        epilog="examples:\n  mechc plan examples/jansen_leg.mech\n"
               "  mechc plan examples/class3_triad.mech --format json\n"
               "  mechc plan - < examples/fourbar.mech      the file from standard input\n",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    plan.add_argument("file", metavar="FILE",
                      help="a `.mech` file (`-`: standard input, called `<stdin>`)")
    add_mechanism_option(plan)
    add_format_option(plan, "the plan")
    plan.set_defaults(format=_TEXT)  # (so that `--json --format text` is told from `--json`)
    # the older spelling of `--format json`: kept working, hidden from --help
    plan.add_argument("--json", action="store_true", help=argparse.SUPPRESS)
    add_param_option(plan)
    add_color_option(plan)
    add_root_option(plan)
    return plan


def run(args: argparse.Namespace) -> int:
    if args.json:
        if args.format == "text" and args.format is not _TEXT:
            return usage("`--json` and `--format text` disagree: `--json` is the older "
                         "spelling of `--format json`; give one of them")
        print("mechc: note: `plan --json` is now `plan --format json` (the same spelling as "
              "`check`); --json will be removed", file=sys.stderr)
        args.format = "json"
    got = planned(args)
    if isinstance(got, int):
        return got
    plan = got[2]
    print(plan.to_json() if args.format == "json" else plan.describe())
    return EXIT_OK
