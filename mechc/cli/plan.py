"""`mechc plan`: print how mechc solves a mechanism, step by step, as text or as the plan's
JSON. It owns only the command's options; compiling and planning are ``common.planned``, and
the plan's text and JSON are ``compiler/plan.py``'s.
"""

from __future__ import annotations

import argparse
from typing import Any

from .common import EXIT_OK, add_color_option, add_mechanism_option, add_root_option, planned

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> argparse.ArgumentParser:
    plan = sub.add_parser(
        "plan", help="print the solving path",
        description="Print how mechc solves the mechanism: each step, what it solves, from "
                    "what, and how (closed form, or a numeric block of N unknowns).",
        epilog="examples:\n  mechc plan examples/jansen_leg.mech\n"
               "  mechc plan examples/class3_triad.mech --json\n",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    plan.add_argument("file", metavar="FILE", help="a `.mech` file")
    add_mechanism_option(plan)
    plan.add_argument("--json", action="store_true", help="print the plan as JSON")
    add_color_option(plan)
    add_root_option(plan)
    return plan


def run(args: argparse.Namespace) -> int:
    got = planned(args)
    if isinstance(got, int):
        return got
    plan = got[2]
    print(plan.to_json() if args.json else plan.describe())
    return EXIT_OK
