"""`mechc check`: compile `.mech` files and folders, report every error and warning (as text or
JSON), run each valid mechanism's own schedule to find where it cannot be assembled, and print a
one-line summary per mechanism and a tally. It owns the command's options, the summaries and the
tally; compiling is the compiler's ``Session`` and simulating is ``mechc/simulate.py``.
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING, Any

from .common import (
    EXIT_ERRORS,
    EXIT_OK,
    EXIT_USAGE,
    add_color_option,
    add_root_option,
    collect,
    import_roots,
    usage,
    use_color,
)

if TYPE_CHECKING:
    from ..compiler import Analysis, CompileResult

__all__ = ["CHECK_RUN_LIMIT", "add_parser", "run"]

#: `check` runs a mechanism's own schedule when it has at most this many samples.
CHECK_RUN_LIMIT = 200_000


def add_parser(sub: Any) -> argparse.ArgumentParser:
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
    check.add_argument("--format", choices=("text", "json"), default="text",
                       help="how to print diagnostics (default: %(default)s)")
    add_color_option(check, "colour diagnostics (default: %(default)s: only on a terminal)")
    add_root_option(check)
    check.add_argument("-q", "--quiet", action="store_true", help="print only diagnostics")
    return check


def run(args: argparse.Namespace) -> int:
    from ..compiler import Session
    from ..compiler.render import print_diagnostics, render_json

    files, problems = collect(args.paths)
    if problems:
        for msg in problems:
            usage(msg)
        return EXIT_USAGE
    session = Session(import_roots(args, args.paths))
    session.add_files(files)
    result = session.result()
    failed, not_run = _run_schedules(result)
    diags = result.diagnostics.sorted()
    summaries = [_summary(fr.path, a, a.model.name in failed.get(fr.path, ()),
                          a.model.name in not_run.get(fr.path, ()))
                 for fr in result.files for a in fr.analyses]
    ok = sum(1 for s in summaries if s["ok"])
    errors, warnings = result.diagnostics.error_count, result.diagnostics.warning_count
    if args.format == "json":
        extra = {"graphs": [a.graph.dump() for a in result.analyses]} if args.emit else {}
        print(render_json(diags, result.sources, mechanisms=summaries, errors=errors,
                          warnings=warnings, **extra))
    else:
        print_diagnostics(diags, result.sources, sys.stderr,
                          color=use_color(args.color, sys.stderr))
        if not args.quiet:
            for s in summaries:
                print(f"{s['file']}: `{s['mechanism']}`: {s['summary']}")
                if s["grubler_note"]:
                    print(f"  note: {s['grubler_note']}")
            print(_tally(len(files), errors, warnings, ok))
        if args.emit == "graph":
            for a in result.analyses:
                print(a.graph.dump())
    return EXIT_ERRORS if errors else EXIT_OK


def _run_schedules(result: CompileResult) -> tuple[dict[str, set[str]], dict[str, set[str]]]:
    """Run each valid mechanism's own schedule (spec §5: check reports where it cannot be
    assembled, as run would); its diagnostics join the result's. Returns (file -> names of
    mechanisms that failed, file -> names of those whose schedule was not run)."""
    from ..compiler.plan import compile_plan
    from ..compiler.steps import PlanError
    from ..errors import RunTooLarge, SimulationError
    from ..simulate import simulate_model

    failed: dict[str, set[str]] = {}
    skipped: dict[str, set[str]] = {}
    for fr in result.files:
        for a in fr.analyses:
            if not a.ok or a.is_part or a.mobility.block:  # (a block has no ground: M0309)
                continue
            if a.model.steps > CHECK_RUN_LIMIT:
                skipped.setdefault(fr.path, set()).add(a.model.name)
                continue
            try:
                plan = compile_plan(a.model)
            except PlanError:
                skipped.setdefault(fr.path, set()).add(a.model.name)
                continue  # checks clean; `run` says what it cannot simulate yet
            try:
                res = simulate_model(a.model, plan, result, a.model.steps, a.model.duration)
            except RunTooLarge:  # not on this machine: `run` says why (M0610)
                skipped.setdefault(fr.path, set()).add(a.model.name)
                continue
            except SimulationError as exc:
                result.diagnostics.extend(exc.diagnostics)
                failed.setdefault(fr.path, set()).add(a.model.name)
                continue
            result.diagnostics.extend(res.warnings)
    return failed, skipped


def _summary(path: str, a: Analysis, failed_run: bool = False,
             not_run: bool = False) -> dict[str, Any]:
    m, mob = a.model, a.mobility
    if mob.block:  # no ground point: judged where it is used
        parts = m.summary().replace(" + ground", "").replace("moving bod", "bod")
        where = f"used by {a.users_text()}, judged there" if a.is_part else \
            "judged where it is used"
        text = f"building block (no ground point): {mob.block_text()}; {where} — {parts}"
    elif a.is_part:
        users = a.users_text()
        dof = "1 degree" if mob.dof_free == 1 else f"{mob.dof_free} degrees"
        text = f"part used by {users}: {dof} of freedom, driven by its user — {m.summary()}"
    else:
        text = f"{mob.summary()} — {m.summary()}" + (
            "; its schedule cannot be simulated (see above)" if failed_run
            else "; its schedule was not run (too many samples, or nothing mechc can "
                 "simulate yet)" if not_run and a.ok else "")
    return {"file": path, "mechanism": m.name, "ok": a.ok and not failed_run,
            "grubler_note": mob.grubler_note,
            "dof": mob.dof_free,
            "dof_after_drives": mob.dof, "grubler": mob.grubler, "drives": len(m.drives),
            "verdict": mob.verdict, "moving_bodies": m.moving_bodies,
            "joints": m.revolute_joints() + len(m.slots) + len(m.pairs),
            "part_used_by": [n for n, _ in a.used_by], "summary": text}


def _tally(files: int, errors: int, warnings: int, ok: int) -> str:
    def n(k: int, word: str) -> str:
        return f"{k} {word}{'' if k == 1 else 's'}"

    head = f"checked {n(files, 'file')}: {n(ok, 'mechanism')} ok"
    if errors or warnings:
        head += f", {n(errors, 'error')}, {n(warnings, 'warning')}"
    return head
