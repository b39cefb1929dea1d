"""The built-in functions: their names, arities, signatures and unit rules, and their calls.

This module owns ``ARITY`` (how many arguments each function takes), ``SIGNATURES`` (how each
is written, for the help of ``M0212``), ``DIMENSIONS`` (the one table of what each function
takes and gives: ``sin`` of an angle or of a plain number read as radians, ``atan2`` of two
like quantities, ``sqrt`` of an area …; docs/language.md §4.4 shows it), ``BUILTIN_NAMES``
(the names users cannot define) and :class:`FunctionCalls`, the evaluator's half that evaluates
a call by its rule in ``DIMENSIONS``: the dimension checks with their fixes (``M0403``), the
warning for a bare literal read as radians (``M0415``), the domain errors (``M0404``), folding
over constants, the law tree over ``t`` otherwise, and ``interp`` tables. ``circle`` and
``line`` are named here but evaluated only as the shapes of :mod:`.constructions`.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from dataclasses import dataclass

from . import ast
from .diagnostics import Label
from .dimensions import DimensionRules, literal_only
from .law import FUNCTIONS
from .suggest import closest
from .units import ANGLE, LENGTH, NONE, Dim
from .values import Scalar, Value, Vec, fmt

__all__ = ["ARITY", "BUILTIN_NAMES", "DIMENSIONS", "SIGNATURES", "FunctionCalls", "Rule"]

#: How many arguments each function takes: (at least, at most; None: no limit).
ARITY: dict[str, tuple[int, int | None]] = {
    "sin": (1, 1), "cos": (1, 1), "tan": (1, 1), "asin": (1, 1), "acos": (1, 1), "atan": (1, 1),
    "atan2": (2, 2), "sqrt": (1, 1), "abs": (1, 1), "min": (1, None), "max": (1, None),
    "exp": (1, 1), "log": (1, 1), "clamp": (3, 3), "interp": (3, 3), "smoothstep": (3, 3),
    "polar": (2, 2), "rotate": (2, 2), "dist": (2, 2), "circle": (2, 2), "line": (2, 2),
}

#: Names that are built in and cannot be defined by the user.
BUILTIN_NAMES = frozenset(ARITY) | {"pi", "t", "initial"}

#: How each function is written, for the help of a wrong call.
SIGNATURES = {
    "sin": "`sin(a)`", "cos": "`cos(a)`", "tan": "`tan(a)`", "asin": "`asin(x)`",
    "acos": "`acos(x)`", "atan": "`atan(x)`", "atan2": "`atan2(y, x)`", "sqrt": "`sqrt(x)`",
    "abs": "`abs(x)`", "min": "`min(a, b, ...)`", "max": "`max(a, b, ...)`",
    "exp": "`exp(x)`", "log": "`log(x)`", "clamp": "`clamp(x, lo, hi)`",
    "interp": "`interp(t, [t0, t1, ...], [v0, v1, ...])`",
    "smoothstep": "`smoothstep(t0, t1, t)`", "polar": "`polar(r, angle)`",
    "rotate": "`rotate(v, angle)`", "dist": "`dist(P, Q)`", "circle": "`circle(C, r)`",
    "line": "`line(P, Q)`",
}


@dataclass(frozen=True, slots=True)
class Rule:
    """What one function takes and gives: ``kind`` is the check :class:`FunctionCalls` applies,
    ``takes`` and ``gives`` say it in words (for the docs and the messages)."""

    kind: str
    takes: str
    gives: str


_TRIG = Rule("trig", "an angle, or a plain number read as radians", "a plain number")
_SAME = Rule("same", "values of one kind", "that kind")

#: The dimensions of every function, in one place. The kinds of rule:
#: ``trig`` an angle or a plain number (radians) → plain; ``inverse`` plain → angle;
#: ``plain`` plain → plain; ``ratio`` two values of one kind → angle; ``root`` a dimension with
#: even exponents → half of them; ``same`` values of one kind → that kind; ``edges`` three
#: values of one kind → plain; ``table`` (``interp``); ``polar``, ``rotate``, ``dist`` (vectors);
#: ``shape`` (only inside ``intersect``).
DIMENSIONS: dict[str, Rule] = {
    "sin": _TRIG, "cos": _TRIG, "tan": _TRIG,
    "asin": Rule("inverse", "a plain number in −1 … 1", "an angle"),
    "acos": Rule("inverse", "a plain number in −1 … 1", "an angle"),
    "atan": Rule("inverse", "a plain number", "an angle"),
    "atan2": Rule("ratio", "two values of one kind (lengths, plain numbers, ...)",
                  "an angle from −180° to 180°"),
    "sqrt": Rule("root", "a plain number ≥ 0, or a quantity with a square root (an area)",
                 "the root (an area's is a length)"),
    "abs": Rule("same", "any scalar", "the same kind"),
    "min": _SAME, "max": _SAME,
    "clamp": Rule("same", "three values of one kind", "that kind: `min(max(x, lo), hi)`"),
    "exp": Rule("plain", "a plain number", "a plain number"),
    "log": Rule("plain", "a positive plain number", "a plain number (natural logarithm)"),
    "smoothstep": Rule("edges", "three values of one kind, `t0 ≠ t1`",
                       "a plain number in 0 … 1"),
    "interp": Rule("table", "`x`, a table of `x`'s kind, a table of one kind of its own",
                   "the kind of the second table"),
    "polar": Rule("polar", "a length and an angle", "a vector of lengths"),
    "rotate": Rule("rotate", "a vector and an angle", "a vector of the same kind"),
    "dist": Rule("dist", "two vectors of lengths", "a length"),
    "circle": Rule("shape", "a point and a length, inside `intersect`", "a shape"),
    "line": Rule("shape", "two points, inside `intersect`", "a shape"),
}


#: The functions evaluated on constants that the `math` module does not have under their name.
_NOT_IN_MATH: dict[str, Callable[..., float]] = {"abs": abs, "atan2": math.atan2}


class FunctionCalls(DimensionRules):
    """Evaluate calls of the built-in functions (the evaluator's half that does)."""

    def call(self, e: ast.Call) -> Value:
        name = e.func.name
        if name in ("angle", "rate"):  # (compiler/measures.py evaluates them in a measure)
            form = "`angle(link1, link2)`" if name == "angle" else "`rate(m)`"
            raise self.fail("M0211", f"`{name}` is known only in a `measure`", e.func.span,
                            "not a function here",
                            help=f"{form} measures the simulated motion: write it in "
                                 f"`measure NAME = ...`; here the sketch is known, not the "
                                 f"motion")
        if name not in ARITY:
            guess = closest(name, [f for f in ARITY if f not in ("circle", "line")])
            raise self.fail("M0211", f"unknown function `{name}`", e.func.span,
                            "not a function",
                            help=f"did you mean `{guess}`?" if guess else
                            "the functions are " + ", ".join(f"`{f}`" for f in sorted(ARITY)
                                                             if f not in ("circle", "line")))
        lo, hi = ARITY[name]
        n = len(e.args)
        if n < lo or (hi is not None and n > hi):
            want = f"{lo}" if lo == hi else f"at least {lo}"
            raise self.fail("M0212", f"`{name}` takes {want} argument{'s' if lo != 1 else ''}, "
                                     f"found {n}", e.span, f"{n} given",
                            help=f"write {SIGNATURES.get(name, name + '(...)')}")
        kind = DIMENSIONS[name].kind
        if kind == "shape":
            raise self.fail("M0411", f"`{name}(...)` only describes a shape inside `intersect`",
                            e.span, "a shape, not a value",
                            help=f"use it inside an intersection: `intersect({self.src(e.span)}, "
                                 "circle(B, 40), left)`")
        if kind == "table":
            return self.interp(e)
        args = [self.eval(a) for a in e.args]
        spans = [a.span for a in e.args]
        if kind == "polar":
            radius = self.expect(args[0], LENGTH, spans[0], "the radius of `polar`")
            angle = self.expect(args[1], ANGLE, spans[1], "the angle of `polar`")
            r_, th_ = (self.const(radius, spans[0], "`polar`"),
                       self.const(angle, spans[1], "`polar`"))
            return Vec(r_ * math.cos(th_), r_ * math.sin(th_), LENGTH)
        if kind == "rotate":
            v = self.expect_vec(args[0], spans[0], "the first argument of `rotate`",
                                args[0].dim if isinstance(args[0], Vec) else LENGTH)
            turn = self.const(self.expect(args[1], ANGLE, spans[1], "the angle of `rotate`"),
                              spans[1], "`rotate`")
            c, s = math.cos(turn), math.sin(turn)
            return Vec(c * v.x - s * v.y, s * v.x + c * v.y, v.dim, v.bare)
        if kind == "dist":
            p = self.expect_vec(args[0], spans[0], "the first argument of `dist`")
            q = self.expect_vec(args[1], spans[1], "the second argument of `dist`")
            return Scalar(math.hypot(q.x - p.x, q.y - p.y), LENGTH)
        vals = [self.scalar(a, s, f"the argument of `{name}`") for a, s in zip(args, spans)]
        if kind == "trig":
            return self._fn(name, [self._radians(name, vals[0], e)], NONE, e)
        if kind in ("inverse", "plain"):
            x = vals[0]
            if not x.dim.is_none:
                words, text = self.cancel(spans[0], x.dim)
                fix = self.rewrite(e.span, {spans[0]: text})
                node = self.node(spans[0])
                if isinstance(node, ast.Number) and node.unit is not None:
                    words, fix = "write it without a unit", self.rewrite(
                        e.span, {spans[0]: fmt(node.value)})
                raise self.fail("M0403", f"`{name}` takes a plain number, found "
                                         f"{x.dim.describe()}", spans[0], x.dim.describe(),
                                help=f"`{self.src(spans[0])}` is {x.dim.describe()}; {words}: "
                                     f"`{fix}`")
            return self._fn(name, [x], ANGLE if kind == "inverse" else NONE, e)
        if kind == "ratio":
            y, x = self.unify(vals[0], vals[1], e.span, spans[0], spans[1], "`atan2`")
            return self._fn(name, [y, x], ANGLE, e)
        if kind == "root":
            x = vals[0]
            root = x.dim.root()
            if root is None:
                raise self.fail("M0403", f"the square root of {x.dim.describe()} has no unit",
                                spans[0], x.dim.describe(), help=self._root_help(e, x.dim))
            return self._fn(name, [x], root, e)
        if name == "abs":
            return self._fn(name, vals, vals[0].dim, e)
        assert kind in ("same", "edges"), kind
        out = [vals[0]]
        for val, val_span in zip(vals[1:], spans[1:]):
            a, b = self.unify(out[0], val, e.span, spans[0], val_span, f"`{name}`")
            out = [Scalar(o.value, a.dim, o.sym, o.bare) for o in out] + [b]
        dim = NONE if name == "smoothstep" else out[0].dim
        if all(o.const for o in out):
            xs = [o.number for o in out]
            if name == "min":
                r = min(xs)
            elif name == "max":
                r = max(xs)
            elif name == "clamp":
                r = min(max(xs[0], xs[1]), xs[2])
            else:
                if xs[1] == xs[0]:
                    raise self.fail("M0404", "`smoothstep` needs two different edges",
                                    e.span, "t0 equals t1",
                                    help=self._edges_help(e))
                u = min(max((xs[2] - xs[0]) / (xs[1] - xs[0]), 0.0), 1.0)
                r = u * u * (3 - 2 * u)
            return Scalar(r, dim, None, all(o.bare for o in out))
        if name == "smoothstep":
            t0, t1 = out[0], out[1]
            if t0.const and t1.const and t0.value == t1.value:
                raise self.fail("M0404", "`smoothstep` needs two different edges", e.span,
                                "t0 equals t1",
                                help=self._edges_help(e))
        return Scalar(None, dim, (name, *(o.law for o in out)))

    def _edges_help(self, e: ast.Call) -> str:
        return (f"`{self.src(e.args[0].span)}` and `{self.src(e.args[1].span)}` are the same: "
                "give `smoothstep(t0, t1, x)` a first edge below the second")

    def _radians(self, name: str, x: Scalar, e: ast.Call) -> Scalar:
        """The argument of ``sin``, ``cos`` or ``tan`` in radians: an angle, or a plain number
        (the SI reading: `sin(2 * pi * t / 2 s)`); a bare literal is read so with ``M0415``."""
        span = e.args[0].span
        if x.dim == ANGLE:
            return x
        if x.dim.is_none:
            if x.const and x.number != 0 and literal_only(e.args[0]):
                deg = self.rewrite(e.span, {span: self.with_unit(span, "deg")})
                rad = self.rewrite(e.span, {span: self.with_unit(span, "rad")})
                self.diags.warning("M0415", f"`{self.quote(e.span)}` reads {self.quote(span)} as "
                                            "radians", span,
                                   f"{fmt(x.number)} rad = {fmt(math.degrees(x.number))} deg",
                                   help=f"write `{deg}` for degrees, or `{rad}` to say radians")
            return x
        n = self.node(span)
        if isinstance(n, ast.Number) and n.unit is not None:
            words, fix = "write an angle", self.rewrite(e.span, {span: f"{fmt(n.value)} deg"})
        else:
            words, text = self.cancel(span, x.dim, ANGLE if x.dim.angle == 1 else NONE)
            fix = self.rewrite(e.span, {span: text})
        raise self.fail("M0403", f"the argument of `{name}` must be an angle or a plain number "
                                 f"(radians), found {x.dim.describe()}", span, x.dim.describe(),
                        help=f"`{self.src(span)}` is {x.dim.describe()}; {words}: `{fix}`")

    def _root_help(self, e: ast.Call, dim: Dim) -> str:
        """``sqrt`` of a length: multiply by one more for a length, or divide for a number."""
        span = e.args[0].span
        odd = Dim(dim.length % 2, dim.angle % 2, dim.time % 2)
        said = f"`{self.src(span)}` is {dim.describe()}, whose square root has no unit"
        down = self.rewrite(e.span, {span: self._scaled(span, odd, "/")})
        if dim == LENGTH:
            up = self.rewrite(e.span, {span: self._scaled(span, odd, "*")})
            return f"{said}: write `{up}` for a length or `{down}` for a plain number"
        return f"{said}: write `{down}`"

    def _scaled(self, span, odd: Dim, op: str) -> str:
        text = self._operand(span)
        for e, one in ((odd.length, f"1 {self.unit}"), (odd.angle, "1 rad"), (odd.time, "1 s")):
            if e:
                text += f" {op} {one}"
        return text

    def _fn(self, name: str, args: list[Scalar], dim: Dim, e: ast.Call) -> Scalar:
        if all(a.const for a in args):
            xs = [a.number for a in args]
            x = xs[0]
            if name == "sqrt" and x < 0:
                raise self.fail("M0404", f"the square root of a negative number ({fmt(x)})",
                                e.args[0].span, "negative",
                                help=f"`{self.src(e.args[0].span)}` is {fmt(x)}: check the "
                                     "signs of the terms under the root")
            if name == "log" and x <= 0:
                raise self.fail("M0404", f"the logarithm of {fmt(x)}", e.args[0].span,
                                "not positive",
                                help=f"`{self.src(e.args[0].span)}` is {fmt(x)}: `log` takes a "
                                     "positive number")
            if name in ("asin", "acos") and abs(x) > 1:
                if abs(x) > 1 + 1e-12:
                    raise self.fail("M0404", f"`{name}` of {fmt(x)}, outside -1 .. 1",
                                    e.args[0].span, "out of range",
                                    help=f"`{self.src(e.args[0].span)}` is {fmt(x)}: `{name}` "
                                         "takes a ratio between -1 and 1")
                x = max(-1.0, min(1.0, x))
            fn = _NOT_IN_MATH.get(name) or getattr(math, name)
            try:
                r = fn(x, xs[1]) if name == "atan2" else fn(x)
            except (OverflowError, ValueError):
                raise self.fail("M0404", f"`{name}` of {fmt(x)} has no finite result", e.span,
                                "no result",
                                help=f"check the magnitude of `{self.src(e.args[0].span)}`"
                                ) from None
            return Scalar(self.checked(float(r), e.span), dim)
        assert name in FUNCTIONS
        return Scalar(None, dim, ("fn", name, *(a.law for a in args)))

    def interp(self, e: ast.Call) -> Scalar:
        x_expr, xs_expr, ys_expr = e.args
        x = self.scalar(self.eval(x_expr), x_expr.span, "the first argument of `interp`")
        tables = []
        for tbl, what in ((xs_expr, "the first table"), (ys_expr, "the second table")):
            if not isinstance(tbl, ast.ListExpr):
                raise self.fail("M0408", f"{what} of `interp` must be a list `[a, b, ...]`",
                                tbl.span, "not a list",
                                help="write the table as a list: `" + self.rewrite(
                                    e.span, {tbl.span: f"[{self.src(tbl.span)}, ...]"}) + "`")
            if len(tbl.items) < 1:
                raise self.fail("M0212", f"{what} of `interp` is empty", tbl.span, "empty",
                                help="write `interp(t, [0 s, 1 s], [0 deg, 90 deg])`")
            vals = []
            for item in tbl.items:
                v = self.scalar(self.eval(item), item.span, f"an entry of {what}")
                self.const(v, item.span, f"an entry of {what}")
                vals.append((v, item.span))
            tables.append(vals)
        xs, ys = tables
        if len(xs) != len(ys):
            raise self.fail("M0212", f"the tables of `interp` differ in length ({len(xs)} and "
                                     f"{len(ys)})", e.span, "", secondary=[
                                         Label(xs_expr.span, f"{len(xs)} entries"),
                                         Label(ys_expr.span, f"{len(ys)} entries")],
                            help="give one value for every entry of the first table")
        # the first table shares x's dimension; the second has one dimension of its own
        xv = []
        for v, s in xs:
            a, b = self.unify(x, v, e.span, x_expr.span, s, "`interp`")
            x = a
            xv.append(b.number)
        for i in range(1, len(xv)):
            if xv[i] < xv[i - 1]:
                raise self.fail("M0404", "the first table of `interp` must not decrease",
                                xs[i][1], "smaller than the entry before it",
                                help="list the times (or other inputs) in increasing order")
        y0 = ys[0][0]
        yv = []
        for v, s in ys:
            a, b = self.unify(y0, v, e.span, ys[0][1], s, "the second table of `interp`")
            y0 = a
            yv.append(b.number)
        if x.const:
            xx = x.number
            if xx <= xv[0]:
                r = yv[0]
            elif xx >= xv[-1]:
                r = yv[-1]
            else:
                i = bisect.bisect_right(xv, xx)
                x0, x1, v0, v1 = xv[i - 1], xv[i], yv[i - 1], yv[i]
                r = v0 if x1 == x0 else v0 + (v1 - v0) * (xx - x0) / (x1 - x0)
            return Scalar(r, y0.dim)
        return Scalar(None, y0.dim, ("interp", x.law, tuple(xv), tuple(yv)))

