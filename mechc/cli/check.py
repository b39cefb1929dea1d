"""`mechc check`: compile `.mech` files and folders, report every error and warning (as text or
JSON), run each valid mechanism's own schedule to find where it cannot be assembled, and print a
one-line summary per mechanism and a tally. It owns the command's options, the summaries and the
tally; compiling is the compiler's ``Session`` and simulating is ``mechc/simulate.py``.
"""

from __future__ import annotations

import argparse
import math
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
    from ..compiler import Analysis, CompileResult, Diagnostic, Model, Plan
    from ..compiler.overrides import Setting
    from ..runtime.result import Result

__all__ = ["CHECK_RUN_LIMIT", "add_parser", "run"]

#: `check` runs a mechanism's own schedule when it has at most this many samples.
CHECK_RUN_LIMIT = 200_000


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
                # numpy, whatever MECHC_BACKEND says: `check` never imports numba (its
                # runs are small; the compiled backend gives the same results)
                res = simulate_model(a.model, plan, result, a.model.steps, a.model.duration,
                                     backend="numpy")
            except RunTooLarge:  # not on this machine: `run` says why (M0610)
                skipped.setdefault(fr.path, set()).add(a.model.name)
                continue
            except SimulationError as exc:
                result.diagnostics.extend(exc.diagnostics)
                failed.setdefault(fr.path, set()).add(a.model.name)
                continue
            # (M0615: a measure's derivatives are `run`'s business, not the check's)
            result.diagnostics.extend(w for w in res.warnings if w.code != "M0615")
            from ..compiler.instance import annotate_parts

            for d in (*singular_dyads(a.model, plan, res), *singular_blocks(a.model, plan, res)):
                result.diagnostics.extend([annotate_parts(a.model, d)])
    return failed, skipped


#: a dyad within this of straight (180°) or folded (0°) is reported (M0612): there its joint's
#: position is ill-conditioned (the error of the inputs is multiplied by about 1/sin μ, 11.5
#: at 5°) and the branch may flip at the dead point. 5°, not 10°: Jansen's leg (stdlib,
#: examples/walker.mech) folds its knee to 8.7° by design and runs well, and a warning there
#: would be noise. The textbook rule for good force transmission, μ ≥ 40° (Norton, Design of
#: Machinery, §3.3), is a design judgement, not a singularity: the note cites it, and
#: `measure mu = angle(coupler, rocker)` shows it
SINGULAR_DEG = 5.0


def singular_dyads(model: Model, plan: Plan, res: Result) -> list[Diagnostic]:
    """M0612 for each closed-form dyad whose angle at the solved point (between its two links)
    comes within SINGULAR_DEG of 0° or 180° at some valid sample: the first such time, the
    bodies, and the extreme angle."""
    import numpy as np

    from ..compiler.diagnostics import Diagnostic, Label, Severity
    from ..compiler.steps import StepKind
    from ..compiler.values import fmt

    out: list[Diagnostic] = []
    names = res.point_names
    for st in plan.steps:
        if st.kind is not StepKind.DYAD:
            continue
        a, c, x = st.points
        u = res.P[:, a] - res.P[:, x]
        w = res.P[:, c] - res.P[:, x]
        with np.errstate(invalid="ignore"):
            mu = np.degrees(np.arctan2(np.abs(u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]),
                                       (u * w).sum(-1)))
        off = np.minimum(mu, 180.0 - mu)
        near = res.valid & (off < SINGULAR_DEG)
        if not near.any():
            continue
        k = int(np.argmax(near))
        worst = int(np.nanargmin(np.where(res.valid, off, np.nan)))
        first = next((b for b in model.bodies_of(x) if a in model.bodies[b].points), None)
        second = next((b for b in model.bodies_of(x) if c in model.bodies[b].points), None)
        bodies = [model.bodies[b] for b in (first, second) if b is not None and b > 0]
        where = bodies[0].origin if bodies else model.origin
        shape = "folded" if mu[worst] < 90 else "straight"
        words = " and ".join(f"`{b.name}`" for b in bodies) or f"the links at `{names[x]}`"
        out.append(Diagnostic(
            "M0612", f"{words} come within {fmt(SINGULAR_DEG)}° of {shape} at "
                     f"`{names[x]}` at t = {fmt(float(res.times[k]))} s (sample {k})",
            where, f"{fmt(float(mu[worst]), 3)}° at t = {fmt(float(res.times[worst]))} s",
            Severity.WARNING,
            (f"the angle at `{names[x]}` between {names[x]}→{names[a]} and "
             f"{names[x]}→{names[c]} is within {fmt(SINGULAR_DEG)}° of 0° or 180° at "
             f"{int(near.sum())} of {len(near)} samples: the joint is near a dead point, its "
             "position ill-conditioned, and force transmission poor (the textbook rule is a "
             "transmission angle of at least 40°)",),
            "change the link lengths so that the two links stay further from one line; "
            "`measure mu = angle(...)` plots the angle",
            tuple(Label(b.origin, "") for b in bodies[1:2])))
    return out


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


#: a numeric block whose Jacobian's condition number grows this many times beyond its best
#: over the run is reported (M0613): its bodies come near a singular pose (the Jacobian losing
#: rank). A dyad's conditioning goes as 1/sin μ, so this is the dyads' 5° (1/sin 5° ≈ 11.5
#: over a right angle); a block's Jacobian mixes lengths and turns, so its own best pose is
#: the yardstick, and an absolute ceiling keeps a block that is ill-conditioned throughout
#: in view
BLOCK_CONDITION_GROWTH = 1 / math.sin(math.radians(SINGULAR_DEG))
BLOCK_CONDITION_MAX = 1e8
#: the samples of one block's Jacobian evaluated at once (the complex-step Jacobian widens
#: the batch by the block's unknowns)
_CHUNK = 2048


def singular_blocks(model: Model, plan: Plan, res: Result) -> list[Diagnostic]:
    """M0613 for each numeric block whose Jacobian (runtime/blocks.py's, at the solved poses)
    nearly loses rank at some valid sample: the first such time and the block's bodies. A block
    whose bodies' poses cannot be read back from the points (a body with one point, a rolling
    pair) is not judged."""
    import numpy as np

    from ..compiler.diagnostics import Diagnostic, Severity
    from ..compiler.steps import EqKind, StepKind
    from ..compiler.values import fmt
    from ..runtime.blocks import Block

    out: list[Diagnostic] = []
    S = res.P.shape[0]
    valid = np.flatnonzero(res.valid)
    if not valid.size:
        return out
    for st in plan.steps:
        if st.kind is not StepKind.NUMERIC or any(
                e.kind in (EqKind.ROLLING, EqKind.DISTANCE) for e in st.equations):
            continue
        conds = np.full(S, np.nan)
        try:
            for lo in range(0, valid.size, _CHUNK):
                rows = valid[lo:lo + _CHUNK]
                conds[rows] = _conditions(np, Block, plan, st, res, rows)
        except (KeyError, ValueError, IndexError, np.linalg.LinAlgError):
            continue
        finite = conds[np.isfinite(conds)]
        best = float(finite.min()) if finite.size else math.nan
        if not best > 0:
            continue
        limit = min(BLOCK_CONDITION_GROWTH * best, BLOCK_CONDITION_MAX)
        bad = np.isfinite(conds) & (conds > limit) | (res.valid & ~np.isfinite(conds))
        if not bad.any():
            continue
        k = int(np.argmax(bad))
        worst = int(np.nanargmax(np.where(np.isfinite(conds), conds, -1.0)))
        bodies = [model.bodies[b] for b in st.bodies if 0 < b < len(model.bodies)]
        words = ", ".join(f"`{b.name}`" for b in bodies)
        out.append(Diagnostic(
            "M0613", f"the numeric block of {words} comes near a singular pose at "
                     f"t = {fmt(float(res.times[k]))} s (sample {k})",
            bodies[0].origin if bodies else model.origin,
            f"condition number {fmt(float(conds[worst]), 3)} at t = "
            f"{fmt(float(res.times[worst]))} s", Severity.WARNING,
            (f"the Jacobian of its equations is {fmt(float(conds[worst] / best), 3)} times "
             f"worse conditioned there than at its best ({fmt(best, 3)}): the bodies "
             "are near a pose where they could move without the drives (a dead point, a change "
             "point), their positions ill-conditioned and the branch uncertain",),
            "change the dimensions so that the group stays away from that pose; check the "
            "motion near that time (`mechc animate --frame t=...`)"))
    return out


def _conditions(np, Block, plan, st, res, rows):
    """The condition numbers of one numeric block's Jacobian at the samples ``rows``: each
    body's pose read back from two of its points (local frame: the plan's constants)."""
    n = rows.size
    C = np.broadcast_to(np.asarray(plan.constants, float), (n, len(plan.constants)))
    P = res.P[rows]  # (n, points, 2)
    size = np.full(n, float(np.ptp(res.P[rows[0]], axis=0).max()) or 1.0)
    block = Block(st, plan.body_points, C, size)
    X = np.empty((n, 3 * len(st.bodies)))
    for i, b in enumerate(st.bodies):
        pts = [p for p in plan.body_points[b] if (i, p) in block.local]
        if len(pts) < 2:
            raise ValueError("a body with one point")
        p, q = pts[0], pts[1]
        (lpx, lpy), (lqx, lqy) = block.local[(i, p)], block.local[(i, q)]
        wp, wq = P[:, p], P[:, q]
        th = (np.arctan2(wq[:, 1] - wp[:, 1], wq[:, 0] - wp[:, 0])
              - np.arctan2(lqy - lpy, lqx - lpx))
        c, s = np.cos(th), np.sin(th)
        X[:, 3 * i] = wp[:, 0] - (c * lpx - s * lpy)
        X[:, 3 * i + 1] = wp[:, 1] - (s * lpx + c * lpy)
        X[:, 3 * i + 2] = th
    Pk = np.transpose(P, (1, 2, 0))  # (points, 2, n)
    phi = res.Phi[1:, rows].T  # (n, drives)
    J = block.jacobian(X, Pk, phi)
    sv = np.linalg.svd(J, compute_uv=False)
    with np.errstate(divide="ignore", invalid="ignore"):
        return sv[:, 0] / sv[:, -1]
