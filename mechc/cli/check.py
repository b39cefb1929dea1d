"""`mechc check`: compile `.mech` files and folders, report every error and warning (as text or
JSON), run each valid mechanism's own schedule to find where it cannot be assembled, and print a
one-line summary per mechanism and a tally. It owns the command's options, the summaries and the
tally; compiling is the compiler's ``Session`` and simulating is ``mechc/simulate.py``.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .common import (
    EXIT_ERRORS,
    EXIT_OK,
    EXIT_USAGE,
    add_color_option,
    add_format_option,
    add_param_option,
    add_root_option,
    add_stdin,
    collect,
    import_roots,
    read_stdin,
    usage,
    use_color,
)

if TYPE_CHECKING:
    from ..compiler import Analysis, CompileResult
    from ..compiler.overrides import Setting

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> argparse.ArgumentParser:
    check = sub.add_parser(
        "check", help="report every problem and summarise each mechanism",
        description="Check `.mech` files: every error and warning, and a one-line summary of "
                    "each valid mechanism.",
        epilog="examples:\n"
               "  mechc check examples/fourbar.mech\n"
               "  mechc check examples/\n"
               "  mechc check --format json examples/slider_crank.mech\n"
               "  mechc check examples/slider_crank.mech --param r=30mm\n"
               "  mechc check - < examples/fourbar.mech     the file from standard input\n",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    check.add_argument("paths", nargs="+", metavar="FILE",
                       help="`.mech` files or folders; `-` reads one file from standard input "
                            "(called `<stdin>`, its imports relative to the current folder)")
    check.add_argument("--emit", choices=("graph",), default=None,
                       help="also print an intermediate form: `graph` is the constraint graph")
    add_format_option(check, "the diagnostics and the summaries")
    add_param_option(check)
    check.add_argument("--mechanism", metavar="NAME",
                       help="the mechanism whose params --param sets (default: the last one "
                            "of the file that no other uses)")
    add_color_option(check, "colour diagnostics (default: %(default)s: only on a terminal)")
    add_root_option(check)
    check.add_argument("-q", "--quiet", action="store_true", help="print only diagnostics")
    return check


def run(args: argparse.Namespace) -> int:
    from ..compiler import Session
    from ..compiler.render import print_diagnostics, render_json

    named = [p for p in args.paths if p != "-"]
    stdin = len(named) < len(args.paths)
    if len(args.paths) - len(named) > 1:
        return usage("`-` (standard input) can be named once")
    files, problems = collect(named)
    if problems:
        for msg in problems:
            usage(msg)
        return EXIT_USAGE
    if args.param and (len(args.paths) != 1 or (not stdin and Path(named[0]).is_dir())):
        return usage("--param sets the params of one file's mechanism: name one FILE")
    if args.mechanism is not None and not args.param:
        return usage("check --mechanism NAME chooses the mechanism --param sets; without "
                     "--param it has nothing to choose (check reports every mechanism)")
    session = Session(import_roots(args, named + (["."] if stdin else [])))
    data = read_stdin(args, session.sources, session.diagnostics) if stdin else None
    settings = []
    if args.param:  # (the settings' module is read only then)
        from ..compiler.overrides import parse_settings

        settings = parse_settings(args.param, session.sources, session.diagnostics)
    if not args.param:
        session.add_files(files)
        if data is not None:
            add_stdin(session, data)
    elif not session.diagnostics.has_errors:  # (settings that do not parse: nothing compiled)
        if data is not None:
            add_stdin(session, data, settings, args.mechanism)
        elif files:
            session.add_file(files[0], str(files[0]), params=settings,
                             mechanism=args.mechanism)
    result = session.result()
    if settings and result.files and result.files[0].settings_target is None and \
            not result.diagnostics.has_errors:
        return usage(f"--param: no mechanism `{args.mechanism}` in `{args.paths[0]}`"
                     if args.mechanism else f"--param: `{args.paths[0]}` has no mechanism")
    files_count = len(files) + (1 if stdin else 0)
    failed, not_run = _run_schedules(result)
    diags = result.diagnostics.sorted()
    summaries = [_summary(fr.path, a, a.model.name in failed.get(fr.path, ()),
                          a.model.name in not_run.get(fr.path, ()),
                          fr.settings if a.model.name == fr.settings_target else ())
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
                for p in s.get("params_set", ()):
                    typed = " ".join(p["value"].split())  # (a tab or a line break as typed)
                    print(f"  --param {p['name']} = {typed}" + (
                        f" ({p['shown']})" if p["shown"] != typed else ""))
            print(_tally(files_count, errors, warnings, ok))
        if args.emit == "graph":
            for a in result.analyses:
                print(a.graph.dump())
    return EXIT_ERRORS if errors else EXIT_OK


def _run_schedules(result: CompileResult) -> tuple[dict[str, set[str]], dict[str, set[str]]]:
    """Run each valid mechanism's own schedule (spec §5: check reports where it cannot be
    assembled, as run would); its diagnostics join the result's. Returns (file -> names of
    mechanisms that failed, file -> names of those whose schedule was not run)."""
    from ..schedules import run_own_schedules

    failed: dict[str, set[str]] = {}
    skipped: dict[str, set[str]] = {}
    for fr in result.files:
        runs = run_own_schedules(result, fr)
        if runs.failed:
            failed[fr.path] = runs.failed
        if runs.skipped:
            skipped[fr.path] = runs.skipped
    return failed, skipped


#: what a measure is computed from, by its order (the highest derivative it takes)
_NEEDS = ("positions", "velocities", "accelerations")


def _summary(path: str, a: Analysis, failed_run: bool = False,
             not_run: bool = False, settings: Sequence[Setting] = ()) -> dict[str, Any]:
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
            "part_used_by": [n for n, _ in a.used_by], "summary": text,
            "measures": [{"name": x.name, "unit": x.unit, "needs": _NEEDS[x.order]}
                         for x in m.measures],
            **({"params_set": _settings(a, settings)} if settings else {})}


def _settings(a: Analysis, settings: Sequence[Setting]) -> list[dict[str, Any]]:
    """The --param settings of a mechanism as its summary shows them: the name, the value as
    typed and, for its own params, the value the compiler took (``shown``, ``number``)."""
    import math

    from ..compiler.values import fmt

    params = {p.name: p for p in a.model.params}
    out: list[dict[str, Any]] = []
    for s in {s.path: s for s in settings}.values():  # (the last of one name counts)
        p = params.get(s.name)
        entry: dict[str, Any] = {"name": s.name, "value": s.text, "shown": s.text}
        if p is not None:
            if p.dim == "a length":
                shown = f"{fmt(p.value)} {a.model.unit}"
            elif p.dim == "an angle":
                shown = f"{fmt(math.degrees(p.value))} deg"
            else:
                shown = f"{fmt(p.value)}, {p.dim}"
            entry.update(shown=shown, number=p.value, quantity=p.dim)
        out.append(entry)
    return out


def _tally(files: int, errors: int, warnings: int, ok: int) -> str:
    def n(k: int, word: str) -> str:
        return f"{k} {word}{'' if k == 1 else 's'}"

    head = f"checked {n(files, 'file')}: {n(ok, 'mechanism')} ok"
    if errors or warnings:
        head += f", {n(errors, 'error')}, {n(warnings, 'warning')}"
    return head
