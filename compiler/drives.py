"""Drives, traces and `simulate` of one mechanism: each drive's kind, its point triple, the
bodies it turns or moves against each other, its sketched value and its law over time
(:class:`~.law.DriveLaw`); the traced points; `duration` and `steps`. These passes run after
the bodies, wheels and slots exist (``bodies.py``); a mechanism used as a part has none of them.
"""

from __future__ import annotations

import math

from . import ast
from .bodies import whole_number_help
from .building import ModelBuilder
from .diagnostics import Label
from .law import MAX_LAW_DEPTH, DriveLaw, law_depth
from .model import GROUND, Drive, DriveKind, PointKind
from .units import ANGLE, ANGULAR_SPEED, LENGTH, LINEAR_SPEED, NONE, TIME
from .values import EvalFail, Scalar, fmt

__all__ = ["DEFAULT_DURATION", "DEFAULT_STEPS", "MAX_STEPS", "DrivePasses"]

DEFAULT_DURATION = 1.0
DEFAULT_STEPS = 360
#: The most samples one run takes (a guard against a typo such as `steps 1e9`).
MAX_STEPS = 50_000_000


#: the units of one quantity written as the other's (the fix of a schedule of the wrong
#: quantity; `mm` stands for the mechanism's length unit)
_SWAPPED = {
    "length": {"deg": "mm", "rad": "mm", "rev": "mm", "deg/s": "mm/s", "rad/s": "mm/s",
               "rev/s": "mm/s", "rpm": "mm/s"},
    "angle": {"mm": "deg", "cm": "deg", "m": "deg", "inch": "deg", "mm/s": "deg/s",
              "cm/s": "deg/s", "m/s": "deg/s", "inch/s": "deg/s"},
}
_KIND_WORDS = {"angle": "a rotary drive", "offset": "a linear drive on a slot",
               "length": "a linear drive between two points"}
_A = {"angle": "an angle", "length": "a length"}


def _outer_literals(e: ast.Expr) -> list[ast.Number]:
    """The number literals of ``e`` outside function calls and exponents (the ones that give
    the whole expression its quantity)."""
    out, stack = [], [e]
    while stack:
        n = stack.pop()
        if isinstance(n, ast.Number):
            out.append(n)
        elif isinstance(n, ast.Unary):
            stack.append(n.operand)
        elif isinstance(n, ast.Binary):
            stack.extend((n.left,) if n.op == "^" else (n.left, n.right))
    return out


class DrivePasses(ModelBuilder):
    """The passes that give a mechanism its motion: drives and their laws, traces, `simulate`."""

    def _drives(self, stmts: list[ast.DriveDecl]) -> list[Drive]:
        out = []
        for s in stmts:
            if self.scope.names[s.name.name].node is not s:
                continue
            d = self._drive(s)
            if d is not None:
                out.append(d)
        return out

    def _drive(self, s: ast.DriveDecl) -> Drive | None:
        f = s.form
        P = self.points
        name = s.name.name
        if isinstance(f, ast.RotaryForm):
            j = self.point(f.at)
            k = self.point(f.to)
            from_ground = f.reference.name == "ground"
            i = -1 if from_ground else self.point(f.reference)
            if j is None or k is None or i is None:
                return None
            if self._same_point_twice(s, f, i, j, k):
                return None
            if from_ground:
                ref = GROUND if j in self.body_points[GROUND] else None
                if ref is None:
                    self.diags.error("M0512", f"drive `{name}` turns from ground at "
                                              f"`{f.at.name}`, which is not a ground point",
                                     f.at.span, "not on ground",
                                     help=f"declare `{f.at.name}` with `ground`, or name the "
                                          "reference point: `from P`")
                    return None
            else:
                ref = self._holder(j, i)
                if ref is None and self.incomplete:
                    return None
                if ref is None:
                    self.diags.error("M0512", f"no body holds both `{f.at.name}` and "
                                              f"`{f.reference.name}`", f.reference.span,
                                     "the reference ray needs one body through both points",
                                     secondary=[Label(f.at.span, "the joint")],
                                     help=f"the drive measures the angle at `{f.at.name}` from "
                                          f"a body through `{f.at.name}` and "
                                          f"`{f.reference.name}`")
                    return None
            drv = self._holder(j, k)
            if drv is None and self.incomplete:
                return None
            if drv is None:
                self.diags.error("M0512", f"no body holds both `{f.at.name}` and `{f.to.name}`",
                                 f.to.span, "the driven ray needs one body through both points",
                                 secondary=[Label(f.at.span, "the joint")],
                                 help=f"`{f.at.name}` must be the joint between the two bodies "
                                      "the drive turns against each other")
                return None
            if drv == ref:
                self.diags.error("M0513", f"drive `{name}` would turn "
                                          f"`{self.bodies[ref].name}` against itself",
                                 f.span, "both rays lie on one body",
                                 help="the two rays must lie on two bodies joined at "
                                      f"`{f.at.name}`")
                return None
            pj, pk = P[j], P[k]
            a = math.atan2(pk.y - pj.y, pk.x - pj.x)
            if not from_ground:
                pi_ = P[i]
                a -= math.atan2(pi_.y - pj.y, pi_.x - pj.x)
            initial = math.atan2(math.sin(a), math.cos(a))
            if initial <= -math.pi + 1e-12:  # the range is (-180 deg, 180 deg]
                initial = min(initial + 2 * math.pi, math.pi)
            law = self._law(s, "angle", initial)
            if law is None:
                return None
            return Drive(name, DriveKind.ROTARY, (i, j, k), ref, drv, None, law, s.span)
        if isinstance(f, ast.LinearOnForm):
            d = self.ref(f.slot, ("slot", "prismatic"), "slot")
            if d is None:
                return None
            si = self.slot_index.get(f.slot.name)
            if si is None:
                return None
            sl = self.slots[si]
            p, q, c = P[sl.start], P[sl.end], P[sl.carried]
            length = math.hypot(q.x - p.x, q.y - p.y)
            initial = ((c.x - p.x) * (q.x - p.x) + (c.y - p.y) * (q.y - p.y)) / length \
                if length > 0 else 0.0
            law = self._law(s, "offset", initial)
            if law is None:
                return None
            driven = sl.block if sl.block is not None else (
                next((b for b, pts in enumerate(self.body_points) if sl.carried in pts), GROUND))
            return Drive(name, DriveKind.LINEAR_SLOT, (sl.start, sl.carried, sl.end), sl.body,
                         driven, si, law, s.span)
        pa, pb = self.point(f.first), self.point(f.second)
        if pa is None or pb is None:
            return None
        if pa == pb:
            self.diags.error("M0513", f"drive `{name}` runs between `{f.first.name}` and itself",
                             f.span, "the same point twice", help="name two different points")
            return None
        same = self._holder(pa, pb)
        if same is not None:
            self.diags.error("M0513", f"drive `{name}` would change the distance between "
                                      f"`{f.first.name}` and `{f.second.name}`, which are both "
                                      f"on `{self.bodies[same].name}`", f.span,
                             "a rigid body keeps this distance",
                             help="put the actuator between points of two different bodies")
            return None
        first, second = P[pa], P[pb]
        law = self._law(s, "length", math.hypot(second.x - first.x, second.y - first.y))
        if law is None:
            return None
        ref = next((i for i, pts in enumerate(self.body_points) if pa in pts), GROUND)
        drv = next((i for i, pts in enumerate(self.body_points) if pb in pts), GROUND)
        return Drive(name, DriveKind.LINEAR_BETWEEN, (pa, pb, -1), ref, drv, None, law, s.span)

    def _same_point_twice(self, s: ast.DriveDecl, f: ast.RotaryForm, i: int, j: int,
                          k: int) -> bool:
        """A rotary drive measures the angle at `at` between the ray to `from` and the ray to
        `to`: each ray needs a point other than the joint, and the two rays two points."""
        name, at = s.name.name, f.at.name
        if k == j:
            first, second, why = f.at, f.to, (f"the driven ray from `{at}` to `{at}` has no "
                                              "direction")
        elif i == j:
            first, second, why = f.at, f.reference, (f"the reference ray from `{at}` to `{at}` "
                                                     "has no direction")
        elif i == k:
            first, second, why = f.reference, f.to, ("both rays are the same ray, so there is "
                                                     "no angle between them")
        else:
            return False
        self.diags.error("M0527", f"drive `{name}` names `{second.name}` twice", second.span,
                         "the same point again", secondary=[Label(first.span, "first here")],
                         notes=[why],
                         help=f"write `drive {name} rotary at J from R to P`: `J` the joint, "
                              "`R` a point (or `ground`) on the body it turns from, `P` a point "
                              "on the body it turns, three different points")
        return True

    def _schedule_help(self, sch: ast.Schedule, natural: str) -> str:
        """The help of M0410: the user's schedule under the keyword the drive takes, its
        literals given that quantity's units (`angle = 30 deg * sin(...)` on a slot:
        `offset = 30 mm * sin(...)`; what is inside a function call is left alone)."""
        ev = self.ev(time=True)
        text = ev.src(sch.value.span)
        have = "angle" if sch.kind == "angle" else "length"
        want = "angle" if natural == "angle" else "length"
        if have != want:
            units = _SWAPPED[want]
            repl = {n.span: f"{n.text[:len(n.text) - len(n.unit)].rstrip()} "
                            f"{units[n.unit].replace('mm', self.unit)}"
                    for n in _outer_literals(sch.value) if n.unit in units}
            if not repl:
                example = ("initial + 360 deg/s * t" if want == "angle" else
                           f"initial + 10 {self.unit}/s * t")
                return (f"{_KIND_WORDS[natural]} sets its {natural}, {_A[want]}: write "
                        f"`{natural} = {example}`, or `speed ...`")
            text = ev.rewrite(sch.value.span, repl)
        return f"write `{natural} = {text}`" + (
            "" if have == want else f" ({_KIND_WORDS[natural]} sets its {natural}, {_A[want]})")

    def _law(self, s: ast.DriveDecl, natural: str, initial: float) -> DriveLaw | None:
        sch = s.schedule
        quantity = "angle" if natural == "angle" else "length"
        dim = ANGLE if quantity == "angle" else LENGTH
        kind_word = _KIND_WORDS[natural]
        if sch.kind not in ("speed", natural):
            self.diags.error("M0410", f"`{sch.kind} =` does not fit {kind_word}", sch.span,
                             f"{kind_word} sets its {natural}",
                             help=self._schedule_help(sch, natural))
            return None
        if not math.isfinite(initial):
            return None
        ev = self.ev(time=True, initial=Scalar(initial, dim),
                     where=f"in drive `{s.name.name}`")
        try:
            v = ev.eval(sch.value)
            if sch.kind == "speed":
                rate = ANGULAR_SPEED if quantity == "angle" else LINEAR_SPEED
                v = ev.expect(v, rate, sch.value.span, "the speed of " + kind_word)
                speed = ev.const(v, sch.value.span, "a constant `speed`")
                expr = ("add", ("const", initial), ("mul", ("const", speed), ("t",)))
            else:
                v = ev.expect(v, dim, sch.value.span, f"the {natural} of " + kind_word)
                expr = v.law
                if law_depth(expr) > MAX_LAW_DEPTH:
                    raise ev.fail("M0413", f"the schedule of drive `{s.name.name}` nests more "
                                           f"than {MAX_LAW_DEPTH} operations deep",
                                  sch.value.span, "too deep to run",
                                  help="fold constant parts into `param`s, or split the law "
                                       "into shorter sums")
        except EvalFail:
            return None
        return DriveLaw(quantity, initial, expr)

    def _traces(self, stmts: list[ast.TraceDecl]) -> list[int]:
        traced = [i for i, p in enumerate(self.points) if p.kind is PointKind.TRACER]
        for s in stmts:
            for ident in s.points:
                i = self.point(ident)
                if i is not None and i not in traced:
                    traced.append(i)
        return traced

    def _simulate(self, stmts: list[ast.SimulateDecl]) -> tuple[float, int]:
        duration, steps = DEFAULT_DURATION, DEFAULT_STEPS
        if not stmts:
            return duration, steps
        for extra in stmts[1:]:
            self.diags.error("M0210", "`simulate` is given twice", extra.span, "again here",
                             secondary=[Label(stmts[0].span, "first given here")],
                             help="put `duration` and `steps` in one `simulate { ... }`")
        seen: dict[str, ast.SimItem] = {}
        ev = self.ev(where="in `simulate`")
        for item in stmts[0].items:
            if item.key in seen:
                self.diags.error("M0210", f"`{item.key}` is given twice", item.span,
                                 "again here", secondary=[Label(seen[item.key].span,
                                                                "first given here")],
                                 help=f"keep one `{item.key}`")
                continue
            seen[item.key] = item
            try:
                v = ev.eval(item.value)
                if item.key == "duration":
                    duration = ev.const(ev.expect(v, TIME, item.value.span, "`duration`"),
                                        item.value.span, "`duration`")
                    if duration <= 0:
                        self.diags.error("M0522", f"`duration` must be positive, found "
                                                  f"{fmt(duration)} s", item.value.span,
                                         "not positive", help="write e.g. `duration 1 s`")
                else:
                    n = ev.const(ev.expect(v, NONE, item.value.span, "`steps`"),
                                 item.value.span, "`steps`")
                    if n != int(n):
                        raise ev.fail("M0407", f"`steps` must be a whole number, found {fmt(n)}",
                                      item.value.span, "not a whole number",
                                      help=whole_number_help(ev, item.value.span, n, "steps"))
                    steps = int(n)
                    if steps > MAX_STEPS:
                        self.diags.error("M0521", f"`steps` {steps} is more than mechc runs at "
                                                  f"once ({MAX_STEPS:,})", item.value.span,
                                         "too many", help="run in several shorter durations")
                    if steps < 1:
                        self.diags.error("M0521", f"`steps` must be at least 1, found {steps}",
                                         item.value.span, "too few",
                                         help="write e.g. `steps 360`")
            except EvalFail:
                continue
        return duration, steps
