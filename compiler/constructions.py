"""The geometric constructions: ``intersect`` of two circles, a circle and a line, two lines.

:class:`Constructions` is the evaluator's half that builds a point from shapes: it reads
``circle(C, r)`` and ``line(P, Q)`` (``shape``), solves the intersection in closed form, applies
the pick (``left``/``right`` of the line between two centers, ``near`` a point) and words every
way a construction fails: shapes that never meet (``M0405``, with the distance they miss by),
shapes that coincide (``M0412``) and a missing or needless pick (``M0411``). The runtime's
solver has its own kernels; this is the sketch's.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

from . import ast
from .dimensions import DimensionRules
from .functions import SIGNATURES
from .units import LENGTH
from .values import Vec, fmt, fmt_len

__all__ = ["Constructions"]


@dataclass(frozen=True, slots=True)
class _Circle:
    """``circle(C, r)``, read: its center, its radius and the call (for its spans)."""

    center: Vec
    radius: float
    node: ast.Call


@dataclass(frozen=True, slots=True)
class _Line:
    """``line(P, Q)``, read: its two distinct points and the call (for its spans)."""

    p: Vec
    q: Vec
    node: ast.Call


class Constructions(DimensionRules):
    """Evaluate ``intersect(...)`` (the evaluator's half that does)."""

    def shape(self, e: ast.Expr) -> _Circle | _Line:
        if not (isinstance(e, ast.Call) and e.func.name in ("circle", "line")):
            raise self.fail("M0411", "`intersect` takes `circle(C, r)` and `line(P, Q)` shapes",
                            e.span, "not a circle or line",
                            help=f"for a circle around `{self.src(e.span)}` write "
                                 f"`circle({self.src(e.span)}, r)`; for a line through it, "
                                 f"`line({self.src(e.span)}, Q)`")
        if len(e.args) != 2:
            raise self.fail("M0212", f"`{e.func.name}` takes 2 arguments, found {len(e.args)}",
                            e.span, f"{len(e.args)} given",
                            help=f"write {SIGNATURES[e.func.name]}")
        a, b = (self.eval(x) for x in e.args)
        if e.func.name == "circle":
            c = self.expect_vec(a, e.args[0].span, "the center of a circle")
            r = self.const(self.expect(b, LENGTH, e.args[1].span, "the radius of a circle"),
                           e.args[1].span, "a circle")
            if r <= 0:
                raise self.fail("M0404", f"a circle's radius must be positive, found "
                                         f"{fmt_len(r, self.unit)}", e.args[1].span,
                                "not positive",
                                help="give the circle a positive radius"
                                     + (f": `{self.rewrite(e.span, {e.args[1].span: fmt(-r)})}`"
                                        if r < 0 else ""))
            return _Circle(c, r, e)
        p = self.expect_vec(a, e.args[0].span, "the first point of a line")
        q = self.expect_vec(b, e.args[1].span, "the second point of a line")
        if math.hypot(q.x - p.x, q.y - p.y) == 0:
            raise self.fail("M0412", "a line through two points at the same place", e.span,
                            "both points are at "
                            f"({fmt(p.x)}, {fmt(p.y)})",
                            help=f"`{self.src(e.args[0].span)}` and `{self.src(e.args[1].span)}` "
                                 "are the same place: give the line two distinct points")
        return _Line(p, q, e)

    def intersect(self, e: ast.Intersect) -> Vec:
        s1 = self.shape(e.first)
        s2 = self.shape(e.second)
        near = None
        if e.pick is not None and e.pick.kind == "near":
            assert e.pick.near is not None  # the grammar gives `near` its point
            near = self.expect_vec(self.eval(e.pick.near), e.pick.near.span,
                                   "the point after `near`")
        if isinstance(s1, _Circle):
            if isinstance(s2, _Circle):
                return self._circle_circle(e, s1, s2, near)
            return self._circle_line(e, s1, s2, near)
        if isinstance(s2, _Circle):
            return self._circle_line(e, s2, s1, near)
        return self._line_line(e, s1, s2)

    def _describe_circle(self, s: _Circle) -> str:
        return f"the circle around `{self.text(s.node.args[0].span)}` of radius " \
               f"{fmt_len(s.radius, self.unit)}"

    def _circle_circle(self, e: ast.Intersect, s1: _Circle, s2: _Circle,
                       near: Vec | None) -> Vec:
        # computed in units of a power of two near the largest magnitude (exact scaling): the
        # squares neither overflow for huge sketches nor underflow for tiny ones
        k = _pow2(s1.center.x, s1.center.y, s2.center.x, s2.center.y, s1.radius, s2.radius)
        x1, y1, r1 = s1.center.x / k, s1.center.y / k, s1.radius / k
        x2, y2, r2 = s2.center.x / k, s2.center.y / k, s2.radius / k
        dx, dy = x2 - x1, y2 - y1
        d = math.hypot(dx, dy)
        scale = max(r1, r2, d)
        tol = 1e-9 * scale
        u = self.unit
        if d <= tol:
            # centers closer than the circles' size can resolve: the same place (up to the
            # rounding of the coordinates themselves), or apart but too close for double
            # precision to place an intersection
            same = d <= 8 * _EPS * max(abs(x1), abs(y1), abs(x2), abs(y2))
            if abs(r1 - r2) <= tol and same:
                raise self.fail("M0412", "the two circles are the same circle", e.span,
                                "every point of the circle is a solution",
                                help="give the circles different centers")
            if abs(r1 - r2) <= tol:
                raise self.fail("M0414", "the centers of these circles are too close together "
                                         "for their size to place an intersection", e.span,
                                "cannot be resolved in double precision",
                                notes=[f"{self._describe_circle(s1)} and "
                                       f"{self._describe_circle(s2)}",
                                       f"the centers are {fmt_len(d * k, u)} apart, less than "
                                       f"10⁻⁹ of the radii"],
                                help="move the centers apart, or give the circles sizes "
                                     "closer to the distance between their centers")
            what = "the same center" if same else "nearly the same center"
            raise self.fail("M0405", f"the two circles have {what} and never meet",
                            e.span, "no solution",
                            notes=[f"{self._describe_circle(s1)} and "
                                   f"{self._describe_circle(s2)}"],
                            help="move one of the centers")
        a = (r1 * r1 - r2 * r2 + d * d) / (2 * d)
        h2 = r1 * r1 - a * a
        if h2 < 0:
            miss = d - (r1 + r2) if d > r1 + r2 else abs(r1 - r2) - d
            if miss > tol:
                if d > r1 + r2:
                    why = (f"their centers are {fmt_len(d * k, u)} apart but the radii add up "
                           f"to only {fmt_len((r1 + r2) * k, u)}: they miss by "
                           f"{fmt_len(miss * k, u)}")
                    helptext = (f"lengthen a radius by at least {fmt_len(miss * k, u)} or move "
                                "the centers closer")
                else:
                    why = (f"their centers are only {fmt_len(d * k, u)} apart, so one circle "
                           f"lies inside the other (the radii differ by "
                           f"{fmt_len(abs(r1 - r2) * k, u)}): they miss by "
                           f"{fmt_len(miss * k, u)}")
                    helptext = "make the radii closer in size or move the centers apart"
                raise self.fail("M0405", "these circles do not meet", e.span, "no solution",
                                notes=[f"{self._describe_circle(s1)} and "
                                       f"{self._describe_circle(s2)}", why], help=helptext)
            h2 = 0.0
        h = math.sqrt(h2)
        bx, by = x1 + a * dx / d, y1 + a * dy / d
        px, py = -dy / d, dx / d  # left of the directed line c1 -> c2
        left = Vec((bx + h * px) * k, (by + h * py) * k, LENGTH)
        right = Vec((bx - h * px) * k, (by - h * py) * k, LENGTH)
        pick = e.pick
        if pick is None:
            raise self.fail("M0411", "two circles meet in two points: say which one", e.span,
                            "which solution?",
                            notes=[f"`left` of the line from the first center to the second is "
                                   f"({fmt(left.x)}, {fmt(left.y)}); `right` is "
                                   f"({fmt(right.x)}, {fmt(right.y)})"],
                            help=f"add `, left`, `, right` or `, near (x, y)` before the closing "
                                 f"`)`: `{self._with_pick(e, 'left')}`")
        if pick.kind == "left":
            return left
        if pick.kind == "right":
            return right
        assert near is not None  # the pick is `near`: its point was evaluated
        return _nearest(near, left, right)

    def _with_pick(self, e: ast.Intersect, pick: str) -> str:
        """The intersection as written, with ``pick`` added before its closing bracket."""
        text = self.src(e.span)
        return f"{text[:-1].rstrip()}, {pick})" if text.endswith(")") else text

    def _with_pick_near(self, e: ast.Intersect, b: Vec) -> str:
        near = f"near ({fmt(b.x)}, {fmt(b.y)})"
        if e.pick is not None:
            return self.rewrite(e.span, {e.pick.span: near})
        return self._with_pick(e, near)

    def _circle_line(self, e: ast.Intersect, circle: _Circle, line: _Line,
                     near: Vec | None) -> Vec:
        c0, p0, q0 = circle.center, line.p, line.q
        k = _pow2(c0.x, c0.y, p0.x, p0.y, q0.x, q0.y, circle.radius)
        c, p, q = _Pt(c0.x / k, c0.y / k), _Pt(p0.x / k, p0.y / k), _Pt(q0.x / k, q0.y / k)
        r = circle.radius / k
        lx, ly = q.x - p.x, q.y - p.y
        length = math.hypot(lx, ly)
        ux, uy = lx / length, ly / length
        s = (c.x - p.x) * ux + (c.y - p.y) * uy
        fx, fy = p.x + s * ux, p.y + s * uy
        off = math.hypot(c.x - fx, c.y - fy)
        tol = 1e-9 * max(r, off, length)
        u = self.unit
        if off > r + tol:
            raise self.fail("M0405", "this circle and line do not meet", e.span, "no solution",
                            notes=[f"{self._describe_circle(circle)} and the line through "
                                   f"`{self.text(line.node.args[0].span)}` and "
                                   f"`{self.text(line.node.args[1].span)}`",
                                   f"the line passes {fmt_len(off * k, u)} from the center: it "
                                   f"misses the circle by {fmt_len((off - r) * k, u)}"],
                            help=f"lengthen the radius by at least {fmt_len((off - r) * k, u)} "
                                 "or move the line")
        h = math.sqrt(max(r * r - off * off, 0.0))
        a = Vec((fx - h * ux) * k, (fy - h * uy) * k, LENGTH)
        b = Vec((fx + h * ux) * k, (fy + h * uy) * k, LENGTH)
        pick = e.pick
        if pick is None or pick.kind != "near":
            where = pick.span if pick is not None else e.span
            raise self.fail("M0411", "a circle and a line meet in two points: pick one with "
                                     "`near`", where,
                            "`left`/`right` only apply to two circles" if pick else
                            "which solution?",
                            notes=[f"the solutions are ({fmt(a.x)}, {fmt(a.y)}) and "
                                   f"({fmt(b.x)}, {fmt(b.y)})"],
                            help=f"write `near ({fmt(b.x)}, {fmt(b.y)})` for the second one: "
                                 f"`{self._with_pick_near(e, b)}`")
        assert near is not None  # the pick is `near`: its point was evaluated
        return _nearest(near, a, b)

    def _line_line(self, e: ast.Intersect, l1: _Line, l2: _Line) -> Vec:
        if e.pick is not None:
            self.diags.warning("M0411", "two lines meet in one point: the pick is ignored",
                               e.pick.span, "not needed", help="remove the pick")
        k = _pow2(l1.p.x, l1.p.y, l1.q.x, l1.q.y, l2.p.x, l2.p.y, l2.q.x, l2.q.y)
        p1, q1 = _Pt(l1.p.x / k, l1.p.y / k), _Pt(l1.q.x / k, l1.q.y / k)
        p2, q2 = _Pt(l2.p.x / k, l2.p.y / k), _Pt(l2.q.x / k, l2.q.y / k)
        d1x, d1y = q1.x - p1.x, q1.y - p1.y
        d2x, d2y = q2.x - p2.x, q2.y - p2.y
        den = d1x * d2y - d1y * d2x
        scale = math.hypot(d1x, d1y) * math.hypot(d2x, d2y)
        wx, wy = p2.x - p1.x, p2.y - p1.y
        if abs(den) <= 1e-12 * scale:
            if abs(wx * d1y - wy * d1x) <= 1e-9 * scale:
                raise self.fail("M0412", "the two lines are the same line", e.span,
                                "every point of the line is a solution",
                                help="give the second line another direction or place")
            raise self.fail("M0405", "the two lines are parallel and never meet", e.span,
                            "no solution", help="tilt one of the lines")
        s = (wx * d2y - wy * d2x) / den
        return Vec((p1.x + s * d1x) * k, (p1.y + s * d1y) * k, LENGTH)



_EPS = sys.float_info.epsilon


@dataclass(frozen=True, slots=True)
class _Pt:
    """A point in the units of a construction's own scale (see :func:`_pow2`)."""

    x: float
    y: float


def _pow2(*values: float) -> float:
    """The power of two at the largest magnitude among ``values``: dividing by it is exact
    (the sketch's numbers keep every bit) and brings them to at most 1 in size."""
    big = max(abs(v) for v in values)
    return math.ldexp(1.0, math.frexp(big)[1]) if big > 0 and math.isfinite(big) else 1.0


def _nearest(near: Vec, a: Vec, b: Vec) -> Vec:
    da = math.hypot(a.x - near.x, a.y - near.y)
    db = math.hypot(b.x - near.x, b.y - near.y)
    return a if da <= db else b

