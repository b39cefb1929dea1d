"""Evaluate expressions with dimensions: the sketch (numbers, vectors, constructions) and drive
laws (folded to a :mod:`law` tree over ``t``).

Values are in the mechanism's length unit, radians and seconds. A bare number (no unit) is a
plain number; where a length is expected, or when it is added to a length, it is a length in the
mechanism's unit. Anywhere else a bare number is an error whose help shows the unit to write.

This module owns :class:`Evaluator`: its scope (the name lookup callback, ``t``, ``initial``),
numbers and their units, names and ``.x``/``.y``, and the operators with their dimension rules
(``M0401``-``M0404``, ``M0408``, ``M0409``). It is assembled from :mod:`.dimensions` (the checks
every part applies), :mod:`.functions` (the built-in functions and their signatures) and
:mod:`.constructions` (``intersect``); the value types are :mod:`.values`'.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from . import ast
from .constructions import Constructions
from .diagnostics import Diagnostics, Label
from .functions import FunctionCalls
from .source import SourceMap, Span
from .units import ANGLE, LENGTH, NONE, TIME, Dim, unit_factor
from .units import UNITS as UNIT_TABLE
from .values import Scalar, Value, Vec, dotted_name, fmt

__all__ = ["Evaluator"]

_PI = Scalar(math.pi, NONE)


class Evaluator(FunctionCalls, Constructions):
    """Evaluate expressions of one scope.

    ``lookup(name, span)`` returns the value of a user name (a param or a point) or raises
    :class:`EvalFail` after reporting why. ``time`` allows ``t``; ``initial`` is the drive's
    sketched value inside a drive schedule.
    """

    def __init__(self, unit: str, lookup: Callable[[str, Span], Value], diags: Diagnostics,
                 sources: SourceMap, *, time: bool = False, initial: Scalar | None = None,
                 where: str = "here", defined: Callable[[str], bool] = lambda name: True,
                 is_part: Callable[[str], bool] = lambda name: False):
        self.unit = unit
        self.lookup = lookup
        self.defined = defined
        self.is_part = is_part
        self.diags = diags
        self.sources = sources
        self.time = time
        self.initial = initial
        self.where = where
        self.nodes: dict[tuple[int, int, int], ast.Expr] = {}

    def eval(self, e: ast.Expr) -> Value:
        """The value of ``e``; a value that is not finite (an overflow, a vector's too) is an
        error here, at the expression that made it, never a NaN passed on to the sketch."""
        self.nodes[(e.span.file, e.span.start, e.span.end)] = e
        v = self._eval(e)
        if isinstance(v, Vec):
            if not (math.isfinite(v.x) and math.isfinite(v.y)):
                raise self.fail("M0404", "the result is not a finite number", e.span,
                                f"overflows: ({fmt(v.x)}, {fmt(v.y)})",
                                help=f"check the magnitudes in `{self.src(e.span)}`")
        elif v.value is not None:
            self.checked(v.value, e.span)
        return v

    def _eval(self, e: ast.Expr) -> Value:
        match e:
            case ast.Number():
                return self.number(e)
            case ast.Name():
                return self.name(e)
            case ast.Attr():
                return self.attr(e)
            case ast.Unary():
                v = self.eval(e.operand)
                if e.op == "+":
                    return v
                if isinstance(v, Vec):
                    return Vec(-v.x, -v.y, v.dim, v.bare)
                if v.const:
                    return Scalar(-v.number, v.dim, None, v.bare)
                return Scalar(None, v.dim, ("neg", v.sym), v.bare)
            case ast.Binary():
                return self.binary(e)
            case ast.Vector():
                x = self.eval(e.x)
                y = self.eval(e.y)
                xs = self.scalar(x, e.x.span, "a vector's x")
                ys = self.scalar(y, e.y.span, "a vector's y")
                for comp, span, axis in ((xs, e.x.span, "x"), (ys, e.y.span, "y")):
                    if not (comp.dim.is_none or comp.dim.is_pure_length):
                        raise self.fail("M0403", f"the {axis} of a vector must be a length, "
                                                 f"found {comp.dim.describe()}", span,
                                        comp.dim.describe(), help=self._vector_help(e, xs, ys,
                                                                                    span, comp))
                if not (xs.const and ys.const):
                    span = e.x.span if not xs.const else e.y.span
                    raise self.fail("M0409", "a vector cannot depend on the time `t`", span,
                                    "depends on `t`",
                                    help=f"`{self.src(span)}` changes with `t`, but points are "
                                         "the sketch: only a drive's law may use `t`")
                xs, ys = self.unify(xs, ys, e.span, e.x.span, e.y.span, "the x and y of a vector")
                return Vec(xs.number, ys.number, xs.dim, xs.bare and ys.bare)
            case ast.ListExpr():
                raise self.fail("M0408", "a list can only be an `interp` table", e.span,
                                "a list", help=f"write `interp(t, {self.src(e.span)}, "
                                               "[v0, v1, ...])`")
            case ast.Call():
                return self.call(e)
            case ast.Intersect():
                return self.intersect(e)
        raise AssertionError(f"unknown expression {e!r}")

    def number(self, e: ast.Number) -> Scalar:
        if not math.isfinite(e.value):
            raise self.fail("M0404", f"`{e.text}` is too large a number", e.span,
                            "beyond floating point", help="write a smaller number")
        if e.unit is None:
            return Scalar(e.value, NONE, None, True)
        dim, factor = unit_factor(e.unit, self.unit)
        return Scalar(e.value * factor, dim)

    def name(self, e: ast.Name) -> Value:
        if e.name == "pi":
            return _PI
        if e.name == "t":
            if not self.time:
                raise self.fail("M0208", "the time `t` is only known inside a drive schedule",
                                e.span, f"`t` used {self.where}",
                                help="use `t` inside `drive ... { angle = ... }`")
            return Scalar(None, TIME, ("t",))
        if e.name == "initial":
            if self.initial is None:
                raise self.fail("M0208", "`initial` is only known inside a drive schedule",
                                e.span, f"`initial` used {self.where}",
                                help="`initial` is the drive's value in the sketch; use it in "
                                     "`drive ... { angle = initial + ... }`")
            return self.initial
        return self.lookup(e.name, e.span)

    def attr(self, e: ast.Attr) -> Value:
        dotted = dotted_name(e)
        # `leg.B`: a point of a used part (`leg.B.x` takes this path for its base)
        if (dotted is not None and self.is_part(dotted.split(".", 1)[0])
                and (self.defined(dotted) or e.attr.name not in ("x", "y"))):
            return self.lookup(dotted, e.span)
        base = self.eval(e.base)
        if e.attr.name not in ("x", "y"):
            moving = e.attr.name in ("vx", "vy", "v", "ax", "ay", "a")
            raise self.fail("M0213", f"unknown attribute `.{e.attr.name}`", e.attr.span,
                            "not `.x` or `.y`",
                            help="a point's velocity and acceleration are known only in a "
                                 f"`measure` (`measure s = {self.src(e.span)}`); here a point "
                                 "has `.x` and `.y`" if moving else "a point has `.x` and `.y`")
        if not isinstance(base, Vec):
            raise self.fail("M0408", f"`.{e.attr.name}` needs a point or vector, not a number",
                            e.base.span, "a single number",
                            help=f"`{self.src(e.base.span)}` is a number already: drop the "
                                 f"`.{e.attr.name}` after it, or write a point's name before "
                                 f"`.{e.attr.name}`")
        return Scalar(base.x if e.attr.name == "x" else base.y, base.dim, None, base.bare)

    def binary(self, e: ast.Binary) -> Value:
        """A chain ``a + b - c ...`` is a tree as deep as it is long (2 000 terms parse): walk
        its left spine with a loop, so that only brackets (at most 100 deep) recurse."""
        spine = [e]
        while isinstance(spine[-1].left, ast.Binary):
            spine.append(spine[-1].left)
        base = spine[-1]
        self._check_compound(base)
        a = self.eval(base.left)
        for node in reversed(spine):
            self.nodes[(node.span.file, node.span.start, node.span.end)] = node
            if node is not base:
                self._check_compound(node)
            a = self._combine(node, a, self.eval(node.right))
        return a

    def _check_compound(self, e: ast.Binary) -> None:
        if (e.op == "/" and isinstance(e.left, ast.Number) and e.left.unit is not None
                and isinstance(e.right, ast.Name) and not self.defined(e.right.name)):
            self._compound_unit(e.left, e.right)

    def _combine(self, e: ast.Binary, a: Value, b: Value) -> Value:
        op = e.op
        if op in "+-":
            if isinstance(a, Vec) or isinstance(b, Vec):
                if not (isinstance(a, Vec) and isinstance(b, Vec)):
                    raise self.fail("M0408", f"cannot {'add' if op == '+' else 'subtract'} a "
                                             "number and a vector", e.op_span, "",
                                    secondary=[Label(e.left.span, _kind(a)),
                                               Label(e.right.span, _kind(b))],
                                    help=self._vector_sum_help(e, isinstance(a, Vec)))
                ax, _ = self.unify(Scalar(a.x, a.dim, None, a.bare),
                                   Scalar(b.x, b.dim, None, b.bare),
                                   e.op_span, e.left.span, e.right.span, "a sum")
                sign = 1.0 if op == "+" else -1.0
                return Vec(a.x + sign * b.x, a.y + sign * b.y, ax.dim, a.bare and b.bare)
            a, b = self.unify(a, b, e.op_span, e.left.span, e.right.span,
                              "a sum" if op == "+" else "a difference")
            return self._arith("add" if op == "+" else "sub", a, b, a.dim, e)
        if op == "*":
            if isinstance(a, Scalar) and isinstance(b, Scalar):
                return self._arith("mul", a, b, a.dim * b.dim, e)
            if isinstance(a, Vec) and isinstance(b, Scalar):
                v, s, s_span = a, b, e.right.span
            elif isinstance(a, Scalar) and isinstance(b, Vec):
                v, s, s_span = b, a, e.left.span
            else:
                raise self.fail("M0408", "cannot multiply two vectors", e.op_span, "",
                                help=f"for a distance write `dist({self.src(e.left.span)}, "
                                     f"{self.src(e.right.span)})`; for a product of components "
                                     "use `.x` and `.y`")
            k = self.const(s, s_span, "a vector's scale")
            return Vec(v.x * k, v.y * k, v.dim * s.dim, v.bare and s.bare)
        if op == "/":
            if isinstance(b, Vec):
                raise self.fail("M0408", "cannot divide by a vector", e.right.span, "a vector",
                                help=f"`{self.src(e.right.span)}` is a vector: divide by a "
                                     "number, or by a length such as "
                                     f"`dist(O, {self._operand(e.right.span)})`")
            if b.const and b.value == 0:
                raise self.fail("M0404", "division by zero", e.right.span, "this is zero",
                                help=f"`{self.src(e.right.span)}` is zero: divide by a value "
                                     "that is not zero")
            if isinstance(a, Vec):
                k = self.const(b, e.right.span, "a vector's divisor")
                return Vec(a.x / k, a.y / k, a.dim / b.dim, a.bare and b.bare)
            return self._arith("div", a, b, a.dim / b.dim, e)
        if op == "^":
            self._per_unit_power(e)
            if isinstance(a, Vec) or isinstance(b, Vec):
                vec = e.left if isinstance(a, Vec) else e.right
                raise self.fail("M0408", "`^` takes numbers, not vectors", e.op_span, "",
                                help=f"`{self.src(vec.span)}` is a vector: take a component "
                                     "(`.x`, `.y`) or a length (`dist(P, Q)`)")
            if not b.dim.is_none:
                raise self.fail("M0403", f"an exponent must be a plain number, found "
                                         f"{b.dim.describe()}", e.right.span, b.dim.describe(),
                                help=self._exponent_help(e, b))
            if a.dim.is_none:
                return self._arith("pow", a, b, NONE, e)
            n = self.const(b, e.right.span, "the exponent of a quantity with a unit")
            if n != int(n):
                root = a.dim.root()
                if n * 2 == int(n * 2) and root is not None:
                    dim = root ** int(n * 2)
                else:
                    _, base = self.cancel(e.left.span, a.dim)
                    raise self.fail("M0403", f"{a.dim.describe()} raised to {fmt(n)} has no "
                                             "unit", e.right.span, "not a whole number",
                                    help="raise only plain numbers to fractional powers: "
                                         f"`({base})^{self.src(e.right.span)}`")
            else:
                dim = a.dim ** int(n)
            return self._arith("pow", a, b, dim, e)
        raise AssertionError(op)

    def _per_unit_power(self, e: ast.Binary) -> None:
        """`3 mm/s^2` reads as `(3 mm/s)^2` (a unit belongs to its number, `^` comes after):
        never what an acceleration's writer means, so it is an error (`M0616`)."""
        num = e.left
        if not (isinstance(num, ast.Number) and num.unit and "/" in num.unit):
            return
        if self.text(Span(num.span.file, num.span.end, e.op_span.start)).strip():
            return  # `(3 mm/s)^2`: the bracket says what is squared
        value, power = fmt(num.value), self.src(e.right.span)
        quantity = f"{value} {num.unit}"
        per = num.unit.rsplit("/", 1)[1]
        help = f"to raise `{quantity}` to that power write `({quantity})^{power}`"
        if power.isdigit() and int(power) >= 2:
            extra = f"1 {per}" if power == "2" else f"(1 {per})^{int(power) - 1}"
            help = (f"mechc has no unit `{num.unit}^{power}`: for {value} {num.unit}^{power} "
                    f"write `{quantity} / {extra}`; " + help)
        raise self.fail("M0616", f"`{self.src(e.span)}` raises `{quantity}` to the power "
                                 f"{power}", e.op_span, f"this `^` applies to `{quantity}`",
                        help=help)

    def _compound_unit(self, num: ast.Number, den: ast.Name) -> None:
        """`20 deg / s` (spaces) or `60 rev/min` (no such unit): say how to write it."""
        unit = f"{num.unit}/{den.name}"
        span = Span(num.span.file, num.span.start, den.span.end)
        value = fmt(num.value)
        if unit in UNIT_TABLE:
            raise self.fail("M0104", f"write the unit `{unit}` without spaces", span,
                            "spaces around `/`", help=f"write `{value} {unit}`")
        if num.unit in ("rev", "deg", "rad") and den.name in ("min", "minute", "mn"):
            rpm = num.value * (1 if num.unit == "rev" else 1 / 360 if num.unit == "deg"
                               else 1 / (2 * math.pi))
            raise self.fail("M0104", f"`{num.unit}/{den.name}` is not a unit", span,
                            "not a unit", help=f"write `{fmt(rpm)} rpm`")
        if den.name in ("h", "hr", "min", "minute", "sec"):
            raise self.fail("M0104", f"`{num.unit}/{den.name}` is not a unit", span,
                            "not a unit", help="speeds are written per second: "
                                               "`deg/s`, `rad/s`, `rev/s`, `rpm`, `mm/s`, "
                                               "`cm/s`, `m/s`")

    def _arith(self, op: str, a: Scalar, b: Scalar, dim: Dim, e: ast.Binary) -> Scalar:
        bare = a.bare and b.bare
        if a.const and b.const:
            x, y = a.number, b.number
            try:
                if op == "add":
                    r = x + y
                elif op == "sub":
                    r = x - y
                elif op == "mul":
                    r = x * y
                elif op == "div":
                    r = x / y
                else:
                    if x < 0 and y != int(y):
                        raise self.fail("M0404", f"a negative number ({fmt(x)}) raised to a "
                                                 f"fractional power ({fmt(y)})", e.span,
                                        "no real result",
                                        help=f"`{self.src(e.left.span)}` is negative: raise "
                                             "only positive numbers to fractional powers")
                    if x == 0 and y < 0:
                        raise self.fail("M0404", "zero raised to a negative power", e.span,
                                        "division by zero",
                                        help=f"`{self.src(e.left.span)}` is zero: check the base "
                                             "and the exponent")
                    r = x ** y
            except OverflowError:
                raise self.fail("M0404", "the result is too large", e.span, "overflows",
                                help=f"check the magnitudes in `{self.src(e.span)}`") from None
            return Scalar(self.checked(float(r), e.span), dim, None, bare)
        return Scalar(None, dim, (op, a.law, b.law), bare)



    def _vector_help(self, e: ast.Vector, xs: Scalar, ys: Scalar, span: Span,
                     comp: Scalar) -> str:
        """A vector with a component that is not a length: `(10, 90 deg)` meant `polar`."""
        other = xs if comp is ys else ys
        if comp.dim == ANGLE and (other.dim.is_none or other.dim.is_pure_length):
            r, a = (e.x, e.y) if comp is ys else (e.y, e.x)
            return f"for a point at an angle write `polar({self.src(r.span)}, " \
                   f"{self.src(a.span)})`"
        words, text = self.convert(span, comp.dim, LENGTH)
        return f"positions are lengths; {words}: `{self.rewrite(e.span, {span: text})}`"

    def _vector_sum_help(self, e: ast.Binary, left_is_vec: bool) -> str:
        num = e.right if left_is_vec else e.left
        text = self.rewrite(e.span, {num.span: f"({self.src(num.span)}, 0)"})
        return f"`{self.src(num.span)}` is a number: add vectors to vectors, e.g. `{text}`"

    def _exponent_help(self, e: ast.Binary, b: Scalar) -> str:
        n = self.node(e.right.span)
        if isinstance(n, ast.Number) and n.unit is not None:
            return f"write the exponent without a unit: " \
                   f"`{self.rewrite(e.span, {n.span: fmt(n.value)})}`"
        words, text = self.cancel(e.right.span, b.dim)
        return f"the exponent must be a plain number; {words}: " \
               f"`{self.rewrite(e.span, {e.right.span: '(' + text + ')'})}`"


def _kind(v: Value) -> str:
    return "a vector" if isinstance(v, Vec) else v.dim.describe()

