"""The dimension rules that every part of the expression evaluator applies, and their words.

:class:`DimensionRules` is the base of :class:`~.evaluate.Evaluator` (and of its function-call
and construction halves, :mod:`.functions` and :mod:`.constructions`). It owns what a value is
checked against: ``expect`` a scalar of a dimension (a plain number becomes a length),
``expect_vec``, ``scalar``, ``const`` (no ``t``), ``checked`` (finite) and ``unify`` (two
operands brought to one dimension, or ``M0401``/``M0402`` saying why not), with the unit hints
and quantity wording of those messages, and ``fail`` (report, then stop with :class:`EvalFail`).
It reads only the evaluator's length unit, diagnostics and sources, and evaluates no expression:
``eval`` is the evaluator's.
"""

from __future__ import annotations

import math

from . import ast
from .diagnostics import Diagnostics, Label
from .source import SourceMap, Span
from .units import ANGLE, ANGULAR_SPEED, LENGTH, LINEAR_SPEED, TIME, Dim
from .values import EvalFail, Scalar, Value, Vec, fmt

__all__ = ["DimensionRules"]

#: A unit to multiply a computed plain number by, in the help of M0402.
_UNIT_ONE = {ANGLE: "1 deg", TIME: "1 s", ANGULAR_SPEED: "1 rpm", LINEAR_SPEED: "1 mm/s"}


class DimensionRules:
    """Checks of values against dimensions, reported into ``diags`` (set by the evaluator)."""

    #: the mechanism's length unit
    unit: str
    diags: Diagnostics
    sources: SourceMap

    def eval(self, e: ast.Expr) -> Value:
        """Evaluate ``e``: :class:`~.evaluate.Evaluator` provides this."""
        raise NotImplementedError


    def fail(self, code: str, message: str, span: Span, label: str = "", **kw) -> EvalFail:
        self.diags.error(code, message, span, label, **kw)
        return EvalFail()

    def text(self, span: Span) -> str:
        sf = self.sources.get(span.file)
        return sf.text[span.start:span.end] if sf else "?"

    def unit_hint(self, dim: Dim, value: float | None = None) -> str:
        """How to write a value of ``dim``: with the user's number when there is one."""
        if value is None:
            example = {LENGTH: f"20 {self.unit}", TIME: "1 s", ANGULAR_SPEED: "60 rpm",
                       LINEAR_SPEED: f"10 {self.unit}/s"}.get(dim)
            if example is not None:
                return f"write {dim.describe()} with its unit, e.g. `{example}`"
        v = fmt(value) if value is not None else "1"
        if dim == ANGLE:
            if value is None:
                return "write `30 deg` or `0.52 rad`"
            # a whole number or one beyond a turn was meant in degrees, a small fraction in rad
            if value == int(value) or abs(value) > 2 * math.pi:
                return f"write `{fmt(value)} deg` or `{fmt(math.radians(value))} rad`"
            return f"write `{fmt(math.degrees(value))} deg` or `{fmt(value)} rad`"
        if dim == TIME:
            return f"write `{v} s` or `{v} ms`"
        if dim == ANGULAR_SPEED:
            return f"write `{v} rpm` or `{v} deg/s`"
        if dim == LINEAR_SPEED:
            return f"write `{v} {self.unit}/s`"
        if dim == LENGTH:
            return f"write `{v} {self.unit}`"
        return f"give the value a unit ({dim.describe()})"

    def quantity(self, v: Scalar) -> str:
        """A value with its unit for a message: `60 mm`, `30 deg`, `2 s`."""
        if not v.const:
            return "a value that changes with `t`"
        if v.dim == ANGLE:
            return f"{fmt(math.degrees(v.number))} deg"
        unit = {LENGTH: self.unit, TIME: "s", ANGULAR_SPEED: "rad/s",
                LINEAR_SPEED: f"{self.unit}/s"}.get(v.dim)
        return f"{fmt(v.number)} {unit}" if unit else fmt(v.number)

    def expect(self, value: Value, dim: Dim, span: Span, what: str) -> Scalar:
        """Check that ``value`` is a scalar of ``dim`` (a plain number becomes a length)."""
        if isinstance(value, Vec):
            raise self.fail("M0408", f"{what} must be a number, not a vector", span,
                            "this is a vector (x, y)",
                            help="take one component with `.x` or `.y`, or a length with "
                                 "`dist(P, Q)`")
        if value.dim == dim:
            return value
        if value.dim.is_none and dim.is_pure_length:
            return Scalar(value.value, dim, value.sym, value.bare)
        if value.dim.is_none:
            shown = value.value if value.const else None
            raise self.fail("M0402", f"{what} needs a unit: {dim.describe()} is expected here",
                            span, "a plain number", help=self.unit_hint(dim, shown))
        raise self.fail("M0403", f"{what} must be {dim.describe()}, found "
                                 f"{value.dim.describe()}", span, value.dim.describe(),
                        help=self.unit_hint(dim))

    def expect_vec(self, value: Value, span: Span, what: str, dim: Dim = LENGTH) -> Vec:
        if isinstance(value, Scalar):
            raise self.fail("M0408", f"{what} must be a vector `(x, y)`, not a number", span,
                            "this is a single number",
                            help="write a point's name or a vector such as `(10, 20)`")
        if value.dim == dim or (value.dim.is_none and dim.is_pure_length):
            return Vec(value.x, value.y, dim)
        raise self.fail("M0403", f"{what} must be a vector of {dim.describe()}s, found "
                                 f"{value.dim.describe()}s", span, value.dim.describe(),
                        help="write both coordinates as lengths, e.g. `(10, 20)` or "
                             "`(1 cm, 2 cm)`")

    def const(self, value: Scalar, span: Span, what: str) -> float:
        if not value.const:
            raise self.fail("M0409", f"{what} must not depend on the time `t`", span,
                            "depends on `t`",
                            help="only a drive's `angle =`, `offset =` or `length =` may change "
                                 "with `t`")
        return value.number

    def checked(self, v: float, span: Span) -> float:
        if not math.isfinite(v):
            raise self.fail("M0404", "the result is not a finite number", span,
                            "overflows or is undefined",
                            help="check the magnitudes in this expression")
        return v

    def scalar(self, v: Value, span: Span, what: str) -> Scalar:
        if isinstance(v, Vec):
            raise self.fail("M0408", f"{what} must be a number, not a vector", span,
                            "this is a vector (x, y)", help="take a component with `.x` or `.y`")
        return v

    def unify(self, a: Scalar, b: Scalar, op_span: Span, a_span: Span, b_span: Span,
              what: str) -> tuple[Scalar, Scalar]:
        """Bring two operands of + - min max ... to one dimension, or report why not."""
        if a.dim == b.dim:
            return a, b
        if a.dim.is_none and b.dim.is_pure_length:
            return Scalar(a.value, b.dim, a.sym, a.bare), b
        if b.dim.is_none and a.dim.is_pure_length:
            return a, Scalar(b.value, a.dim, b.sym, b.bare)
        for plain, plain_span, other in ((a, a_span, b), (b, b_span, a)):
            if plain.dim.is_none:
                if plain.bare:
                    helptext = self.unit_hint(other.dim, plain.value if plain.const else None)
                else:
                    helptext = (f"give it the unit of {other.dim.describe()}, e.g. multiply by "
                                f"`{_UNIT_ONE.get(other.dim, '1 ' + self.unit)}`")
                raise self.fail("M0402", f"a plain number mixed with {other.dim.describe()} in "
                                         f"{what}", plain_span, "needs a unit", help=helptext)
        helptext = "both sides must be the same kind of quantity"
        if {a.dim, b.dim} == {ANGLE, TIME}:
            helptext = "turn a time into an angle with a speed: `360 deg/s * t`"
        elif {a.dim, b.dim} == {LENGTH, TIME}:
            helptext = f"turn a time into a length with a speed: `5 {self.unit}/s * t`"
        raise self.fail("M0401", f"cannot combine {a.dim.describe()} and {b.dim.describe()} in "
                                 f"{what}", op_span, "",
                        secondary=[Label(a_span, a.dim.describe()),
                                   Label(b_span, b.dim.describe())], help=helptext)
