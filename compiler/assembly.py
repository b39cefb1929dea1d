"""Explain in the user's words why a mechanism could not be assembled at some sample.

The runtime reports the first sample at which each plan step failed; this module turns that
into a diagnostic naming the time, the joint, the links and the numbers, with a help line on
what would let the mechanism go further. It reads only arrays and the Model (no runtime code).
"""

from __future__ import annotations

import math

from .diagnostics import Diagnostic, Label, Severity
from .instance import annotate_parts
from .model import DriveKind, Model
from .steps import Plan, StepKind
from .values import fmt

__all__ = ["coarse_wheels", "explain_failure", "slot_overruns"]

#: A wheel may turn at most this much between samples: a rolling relation works on unwrapped
#: angles, and a turn of half a revolution or more between samples cannot be told from its
#: opposite.
MAX_WHEEL_STEP = math.pi / 2


_OPS = {"add": "a sum", "sub": "a difference", "mul": "a product", "div": "a quotient",
        "pow": "a power", "neg": "a negation"}


def _overflow(expr: tuple, t: float) -> str | None:
    """Where the law ``expr`` overflows at time t: the first part (innermost) whose value is
    infinite although its operands are finite, in words (e.g. "`exp` of 800"); None when
    nothing overflows (the schedule left a function's domain instead)."""
    import numpy as np

    from .law import walk_law

    with np.errstate(all="ignore"):
        for node, args, got in walk_law(expr, np.asarray(t, float)):
            value = float(np.asarray(got).ravel()[0])
            finite_in = all(np.isfinite(np.asarray(a, float)).all() for a in args)
            if math.isinf(value) and finite_in and node[0] != "const":
                if node[0] == "fn":
                    return f"`{node[1]}` of {fmt(float(np.asarray(args[0]).ravel()[0]))}"
                return _OPS.get(node[0], f"`{node[0]}`") + " in the schedule"
    return None


def _holder(model: Model, a: int, b: int) -> str | None:
    for body in model.bodies:
        if a in body.points and b in body.points:
            return body.name
    return None


def _drive_value(model: Model, k: int, value: float) -> str:
    d = model.drives[k]
    if d.kind is DriveKind.ROTARY:
        return f"{fmt(math.degrees(value))} deg"
    return f"{fmt(value)} {model.unit}"


def _explain_failure(model: Model, plan: Plan, P, Phi, times, step_index: int,
                    sample: int, design: int = 0, of_many: bool = False,
                    cause: str = "") -> Diagnostic:
    """The diagnostic for the first failure of step ``step_index`` at ``sample``.

    ``P`` is (designs, samples, points, 2) as the runtime filled it before masking; ``Phi`` is
    (designs, drives, samples). ``cause`` is the runtime's (``Failure.cause``): ``"branch"``
    for a numeric block that cannot follow its assembly (M0607), ``"precision"`` for one too
    small or too far out for double precision (M0608).
    """
    u = model.unit
    if step_index == -2:  # the runtime's TOO_FAR: sample 0 too far from the sketch
        where = f"in design {design}, " if of_many else ""
        k = max((k for k, d in enumerate(model.drives) if d.kind is DriveKind.ROTARY),
                key=lambda k: abs(float(Phi[design, k, 0]) - model.drives[k].law.initial))
        d = model.drives[k]
        turns = abs(float(Phi[design, k, 0]) - d.law.initial) / (2 * math.pi)
        return Diagnostic("M0611", f"{where}drive `{d.name}` starts {fmt(turns)} turns from "
                                   "its sketch: too far for mechc to follow from the sketch to "
                                   "the first sample", d.origin, "starts too far from the sketch",
                          Severity.ERROR,
                          ("a run moves the mechanism from its sketch to the first sample in "
                           "steps of at most 5 deg, as many as the run has samples (at least "
                           "72, at most 4 096), so that whole turns of bodies and gears are "
                           "counted; these would be more than a quarter turn each",),
                          "start the schedule near the sketch (`initial + ...`), or take more "
                          "samples")
    if step_index < 0:  # a drive's schedule has no value here
        t = float(times[sample])
        bad = [k for k in range(len(model.drives)) if not math.isfinite(Phi[design, k, sample])]
        where = f"in design {design}, " if of_many else ""
        if not bad:  # finite, but a rotary drive's angle too large to place (the runtime's
            # MAX_DRIVE_ANGLE): the largest one
            k = max((k for k, d in enumerate(model.drives) if d.kind is DriveKind.ROTARY),
                    key=lambda k: abs(float(Phi[design, k, sample])))
            d, a = model.drives[k], float(Phi[design, k, sample])
            return Diagnostic("M0609", f"{where}drive `{d.name}` reaches {fmt(a)} rad at "
                                       f"t = {fmt(t)} s (sample {sample}): too large an angle "
                                       "for double precision to place it", d.origin,
                              "too large an angle here", Severity.ERROR,
                              (f"at {fmt(a)} rad the nearest doubles are "
                               f"{fmt(math.ulp(a))} rad apart: the drive's direction is known no "
                               "better than that, and mechc places a mechanism to 10⁻⁶ rad or "
                               "better (2^32 rad at most)",),
                              "keep the drive's angle below about 4e9 rad (2^32): a slower "
                              "speed, a shorter duration, or a periodic schedule")
        d = model.drives[bad[0]]
        over = _overflow(d.law.expr, t)
        if over is not None:
            return Diagnostic("M0606", f"{where}drive `{d.name}` has no value at t = {fmt(t)} s "
                                       f"(sample {sample}): its schedule overflows there",
                              d.origin, "overflows here", Severity.ERROR,
                              (f"{over} is beyond the largest number a double holds (about "
                               "1.8e308): a floating-point overflow, not a schedule outside "
                               "its domain",),
                              "keep every part of the schedule below about 1e308 over the "
                              "whole duration: smaller factors or exponents (`exp(x)` needs x "
                              "below 709), a `clamp` or `min` around the growing part, or a "
                              "shorter duration")
        return Diagnostic("M0606", f"{where}drive `{d.name}` has no value at t = {fmt(t)} s "
                                   f"(sample {sample}): its schedule is not a number there",
                          d.origin, "undefined here", Severity.ERROR,
                          ("a function of the schedule left its domain (`asin` or `acos` beyond "
                           "±1, `sqrt` or `log` of a negative number, a division by zero)",),
                          "keep the schedule defined over the whole duration, e.g. with "
                          "`clamp(x, -1, 1)` inside `asin`")
    step = plan.steps[step_index]
    t = float(times[sample])
    when = f"at t = {fmt(t)} s (sample {sample})"
    if of_many:
        when = f"in design {design}, {when}"
    names = plan.point_names
    drives_now = [f"`{d.name}` = {_drive_value(model, k, Phi[design, k, sample])}"
                  for k, d in enumerate(model.drives)]
    last_ok = None
    if sample > 0:
        last_ok = [f"`{d.name}` = {_drive_value(model, k, Phi[design, k, sample - 1])}"
                   for k, d in enumerate(model.drives)]
    notes = ["the drives are at " + ", ".join(drives_now)]
    if last_ok:
        notes.append(f"the sample before (t = {fmt(float(times[sample - 1]))} s) assembled, "
                     f"with " + ", ".join(last_ok))
    drive_span = model.drives[0].origin if model.drives else model.origin

    def xy(i: int):
        return P[design, sample, i]

    if step.kind is StepKind.DYAD:
        a, c, x = step.points
        r1 = plan.constants[step.consts[0]]
        by_drive = step.drive >= 0
        r2 = Phi[design, step.drive, sample] if by_drive else plan.constants[step.consts[1]]
        dist = float(math.hypot(*(xy(c) - xy(a))))
        arm1 = _holder(model, a, x) or f"link {names[a]}{names[x]}"
        arm2 = _holder(model, c, x) or f"link {names[c]}{names[x]}"
        second = f"drive `{model.drives[step.drive].name}`" if by_drive else f"`{arm2}`"
        if dist > r1 + r2:
            why = f"they reach {fmt(r1 + r2)} {u} at most: {fmt(dist - r1 - r2)} {u} short"
            fix = f"lengthen `{arm1}` or {second} by at least {fmt(dist - r1 - r2)} {u}"
        else:
            why = (f"they cannot come closer than {fmt(abs(r1 - r2))} {u}, the difference of "
                   f"their lengths: {fmt(abs(r1 - r2) - dist)} {u} too close")
            fix = f"make `{arm1}` and {second} closer in length"
        what2 = f"drive `{model.drives[step.drive].name}`" if by_drive else arm2
        msg = (f"{when} the {arm1} ({fmt(r1)} {u}) and {what2} ({fmt(r2)} {u}) cannot reach "
               f"from {names[a]} to {names[c]}, {fmt(dist)} {u} apart")
        notes.insert(0, why)
        secondary = [Label(body.origin, "one of the two links") for body in model.bodies
                     if body.name in (arm1, arm2)][:2]
        secondary.append(Label(drive_span, "drives it there"))
        return Diagnostic("M0601", msg, model.points[x].origin,
                          f"`{names[x]}` cannot be placed", Severity.ERROR, tuple(notes),
                          f"{fix}, or keep the drive in the range the mechanism can reach (a "
                          "linkage that is not Grashof cannot turn fully)", tuple(secondary))
    if step.kind is StepKind.CIRCLE_LINE:
        a, p, q, x = step.points
        r = plan.constants[step.consts[0]]
        off = plan.constants[step.consts[1]]
        pa, pp, pq = xy(a), xy(p), xy(q)
        e = (pq - pp) / max(float(math.hypot(*(pq - pp))), 1e-300)
        dist = abs(float((pa[0] - pp[0]) * e[1] - (pa[1] - pp[1]) * e[0]) - off)
        link = _holder(model, a, x) or "link"
        msg = (f"{when} `{names[x]}` cannot reach the line {names[p]}→{names[q]}: the {link} "
               f"({fmt(r)} {u}) from {names[a]} is {fmt(dist)} {u} from it")
        notes.insert(0, f"{fmt(dist - r)} {u} short")
        return Diagnostic("M0601", msg, model.points[x].origin, f"`{names[x]}` cannot be placed",
                          Severity.ERROR, tuple(notes),
                          f"lengthen `{link}` by at least {fmt(dist - r)} {u}, or keep the drive "
                          "within reach", (Label(drive_span, "drives it there"),))
    bodies = ", ".join(f"`{plan.body_names[b]}`" for b in step.bodies) or "the block"
    solves = ", ".join(names[i] for i in step.solves)
    origin = model.bodies[step.bodies[0]].origin if step.bodies else model.origin
    if cause == "precision":
        return _too_small(model, plan, step, P, design, of_many, bodies, origin)
    if cause == "branch":
        return _singular(model, plan, step, P, Phi, times, sample, design, when, notes,
                         drive_span, bodies, origin)
    what = "numeric block" if step.kind is StepKind.NUMERIC else step.kind.value
    msg = f"{when} {solves} cannot be assembled ({bodies}: the {what} found no solution)"
    return Diagnostic("M0602", msg, origin, "no position satisfies every constraint here",
                      Severity.ERROR, tuple(notes),
                      "a link is too short or a slot too short for this drive position; check "
                      "the dimensions, or keep the drive within the range the mechanism reaches",
                      (Label(drive_span, "drives it there"),))


def _lined_up(model: Model, plan: Plan, step, P, design: int, sample: int):
    """Where the numeric block ``step`` was stuck (the runtime leaves that pose, the nearest
    to the singular one, in the failing sample's raw positions): the two bodies whose links
    are nearest to one line at a joint they share, as (|sin| of their angle, first body,
    second body, outer point of the first, joint, outer point of the second), or None."""
    import numpy as np

    at = P[design, sample]
    mine = set(step.bodies)
    best = None
    for j in range(len(model.points)):
        holders = [b for b, body in enumerate(model.bodies) if j in body.points and b != 0]
        if len(holders) < 2 or not (set(holders) & mine):
            continue
        for n, b1 in enumerate(holders):
            for b2 in holders[n + 1:]:
                for p in plan.body_points[b1]:
                    for q in plan.body_points[b2]:
                        if j in (p, q) or p == q:
                            continue
                        u, v = at[p] - at[j], at[q] - at[j]
                        nu, nv = float(np.hypot(*u)), float(np.hypot(*v))
                        if not (nu > 0 and nv > 0 and math.isfinite(nu * nv)):
                            continue
                        sin = abs(float(u[0] * v[1] - u[1] * v[0])) / (nu * nv)
                        if best is None or sin < best[0]:
                            best = (sin, b1, b2, p, j, q)
    return best


def _drive_near(model: Model, P, Phi, sample: int, design: int) -> str:
    """The value of a rotary drive at the block's stuck pose (read from its points), when it
    lies between its values at the sample before (the sketch before sample 0) and this one:
    where the singular position is, e.g. "`d` = 180 deg"; else empty."""
    import numpy as np

    at = P[design, sample]
    for k, d in enumerate(model.drives):
        if d.kind is not DriveKind.ROTARY:
            continue
        i, j, q = d.points
        if not np.isfinite(at[[j, q] + ([i] if i >= 0 else [])]).all():
            continue
        v = at[q] - at[j]
        a = math.atan2(float(v[1]), float(v[0]))
        if i >= 0:
            u = at[i] - at[j]
            a -= math.atan2(float(u[1]), float(u[0]))
        lo = float(Phi[design, k, sample - 1]) if sample > 0 else d.law.initial
        hi = float(Phi[design, k, sample])
        if not (math.isfinite(lo) and math.isfinite(hi)):
            continue
        a += 2 * math.pi * round((lo - a) / (2 * math.pi))  # the turn nearest the start
        while a < min(lo, hi) - 1e-9:
            a += 2 * math.pi
        if min(lo, hi) - 1e-6 <= a <= max(lo, hi) + 1e-6:
            return f"`{d.name}` = {_drive_value(model, k, a)}"
    return ""


def _singular(model: Model, plan: Plan, step, P, Phi, times, sample: int, design: int,
              when: str, notes: list, drive_span, bodies: str, origin) -> Diagnostic:
    """M0607: a numeric block that cannot follow its assembly past a singular pose; names the
    links that line up there (the runtime's stuck pose), the interval and what to change."""
    t = float(times[sample])
    names = plan.point_names
    if sample > 0:
        start = f"between t = {fmt(float(times[sample - 1]))} s and t = {fmt(t)} s"
    else:
        sketched = ", ".join(f"`{d.name}` = {_drive_value(model, k, d.law.initial)}"
                             for k, d in enumerate(model.drives))
        start = (f"on the way from the sketch ({sketched}) to the first sample "
                 f"(t = {fmt(t)} s)")
    lined = _lined_up(model, plan, step, P, design, sample)
    if lined is not None and lined[0] < 0.1:
        _, b1, b2, p, j, q = lined
        n1, n2 = plan.body_names[b1], plan.body_names[b2]
        what = (f"`{n1}` and `{n2}` line up at `{names[j]}` (`{names[p]}`, `{names[j]}` and "
                f"`{names[q]}` in one line)")
        fix = (f"change the length of `{n1}` or `{n2}` (or of the links that hold them) so "
               "that they do not come into line (a parallelogram or a kite has change "
               "points: make its opposite sides unequal), or keep the drive short of this "
               "position")
    else:
        what = ("the block's links reach a singular position (for a triad: the lines of its "
                "three links meet in one point)")
        fix = ("change a dimension of these bodies so that their links do not line up (a "
               "parallelogram or a kite has change points; make its opposite sides unequal), "
               "or keep the drive short of this position")
    near = _drive_near(model, P, Phi, sample, design)
    if near:
        what += f" near {near}"
    msg = (f"{when} {bodies} pass a singular position: {what}, where the assembly they "
           "followed meets another, and which one they take after it cannot be decided")
    notes.insert(0, f"{start} the block's equations become singular; mechc followed the "
                    "assembly up to there in finer steps and stops rather than switch to "
                    "another one")
    if sample == 0:
        notes.insert(1, "the drive's law at t = 0 is far from the sketch: the mechanism is "
                        "moved there from the sketch, as from one sample to the next")
    return Diagnostic("M0607", msg, origin, "these bodies reach a singular position",
                      Severity.ERROR, tuple(notes), fix,
                      (Label(drive_span, "drives it there"),))


def _too_small(model: Model, plan: Plan, step, P, design: int, of_many: bool, bodies: str,
               origin) -> Diagnostic:
    """M0608: a numeric block whose size double precision cannot resolve."""
    import numpy as np

    u = model.unit
    pts = [p for b in step.bodies for p in plan.body_points[b]]
    xy = np.array([(model.points[p].x, model.points[p].y) for p in pts] +
                  [(model.points[g].x, model.points[g].y) for g in plan.ground_points], float)
    with np.errstate(all="ignore"):
        size = float(np.hypot(*(xy.max(axis=0) - xy.min(axis=0)))) if xy.size else 0.0
        far = float(np.abs(xy).max()) if xy.size else 0.0
    where = f"in design {design}, " if of_many else ""
    msg = (f"{where}{bodies} cannot be solved in double precision: the mechanism is "
           f"{fmt(size)} {u} across, {fmt(far)} {u} from the origin")
    return Diagnostic("M0608", msg, origin, "solved numerically, at this size", Severity.ERROR,
                      ("positions are numbers with about 16 significant digits: a numeric block "
                       "needs its size to be more than 10⁻⁸ of its distance from the origin, "
                       "and between 10⁻¹⁵⁰ and 10¹⁵⁰ of the length unit",),
                      "draw the sketch near the origin (measure from one of its own points) "
                      "in a length unit near its size (`units mm`, `units cm` or `units m`)")


def _coarse_wheels(model: Model, wheel_angles, steps: int, Phi=None) -> list[Diagnostic]:
    """An error for each wheel that turns more than MAX_WHEEL_STEP between two samples (and
    for each rotary drive that does, in a mechanism with rolling pairs: an angle read back from
    positions cannot show a step past half a turn)."""
    import numpy as np

    out: list[Diagnostic] = []
    if wheel_angles.shape[0] < 2 or not model.pairs:
        return out

    def check(series, what: str, name: str, origin, note: str) -> None:
        jumps = np.abs(np.diff(series))
        if not np.isfinite(jumps).any() or np.nanmax(jumps) <= MAX_WHEEL_STEP:
            return
        worst = float(np.nanmax(jumps))
        i = int(np.nanargmax(jumps))
        need = math.ceil(steps * worst / (MAX_WHEEL_STEP / 2))
        out.append(Diagnostic(
            "M0605", f"the samples are too far apart for {what} `{name}`: it turns "
                     f"{fmt(math.degrees(worst))} deg between samples {i} and {i + 1}",
            origin, "turns too far between samples", Severity.ERROR,
            (note.format(limit=fmt(math.degrees(MAX_WHEEL_STEP))),),
            f"take more samples: `simulate {{ steps {need} }}` or `--steps {need}`"))

    if Phi is not None:  # the drives first: what they set is exact, not read back
        for k, d in enumerate(model.drives):
            if d.kind is DriveKind.ROTARY:
                check(Phi[k], "drive", d.name, d.origin,
                      "with gears or belts a drive may turn at most {limit} deg between samples")
        if out:
            return out
    for w_i, w in enumerate(model.wheels):
        check(wheel_angles[:, w_i], "wheel", w.name, w.origin,
              "a wheel may turn at most {limit} deg between samples for its rolling to be "
              "followed exactly")
    return out


def _slot_overruns(model: Model, P, times, valid) -> list[Diagnostic]:
    """A warning for each slot whose carried point runs past the slot's ends (spec §3)."""
    import numpy as np

    out = []
    names = [p.name for p in model.points]
    for s in model.slots:
        a, b, c = P[:, s.start], P[:, s.end], P[:, s.carried]
        e = b - a
        L = np.hypot(e[:, 0], e[:, 1])
        with np.errstate(invalid="ignore", divide="ignore"):
            along = ((c - a) * e).sum(axis=1) / L
        tol = 1e-9 * np.nanmax(L)
        past = valid & ((along < -tol) | (along > L + tol))
        if not past.any():
            continue
        k = int(np.argmax(past))
        beyond = -along[k] if along[k] < 0 else along[k] - L[k]
        end = names[s.start] if along[k] < 0 else names[s.end]
        what = "prismatic" if s.is_prismatic else "slot"
        out.append(Diagnostic(
            "M0603", f"`{names[s.carried]}` runs past the end {end} of {what} `{s.name}` at "
                     f"t = {fmt(float(times[k]))} s (sample {k})", s.origin,
            f"{fmt(float(beyond))} {model.unit} beyond {end}", Severity.WARNING,
            (f"it is past an end at {int(past.sum())} of {len(past)} samples",),
            f"lengthen the {what} (move {end}) if the real part is this long; the simulation "
            "treats the line as endless"))
    return out


def explain_failure(model: Model, *args, **kw) -> Diagnostic:
    """Why the plan failed at one sample (see ``_explain_failure``), pointing to the use too
    when the failing joint came from a part."""
    return annotate_parts(model, _explain_failure(model, *args, **kw))


def coarse_wheels(model: Model, *args, **kw) -> list[Diagnostic]:
    return [annotate_parts(model, d) for d in _coarse_wheels(model, *args, **kw)]


def slot_overruns(model: Model, *args, **kw) -> list[Diagnostic]:
    return [annotate_parts(model, d) for d in _slot_overruns(model, *args, **kw)]
