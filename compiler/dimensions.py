"""The dimension rules that every part of the expression evaluator applies, and their words.

:class:`DimensionRules` is the base of :class:`~.evaluate.Evaluator` (and of its function-call
and construction halves, :mod:`.functions` and :mod:`.constructions`). It owns what a value is
checked against: ``expect`` a scalar of a dimension (a plain number becomes a length),
``expect_vec``, ``scalar``, ``const`` (no ``t``), ``checked`` (finite) and ``unify`` (two
operands brought to one dimension, or ``M0401``/``M0402`` saying why not), and ``fail``
(report, then stop with :class:`EvalFail`).

It also owns the words of those messages, and above all their **fixes**: the help of a unit
error rewrites the expression the user wrote (its own source text, taken from the spans of the
AST nodes the evaluator met, ``node``/``src``/``rewrite``): ``40 * sin(…)`` mixed with an angle
becomes ``40 deg * sin(…)`` (``with_unit``), a time where an angle is expected becomes
``360 deg/s * t`` and ``sin(2 * t)`` becomes ``sin(2 * t / 1 s)`` (``convert``, ``cancel``).
It reads only the evaluator's length unit, diagnostics, sources and the nodes it evaluated,
and evaluates no expression: ``eval`` is the evaluator's.
"""

from __future__ import annotations

import math
import re

from . import ast
from .diagnostics import Diagnostics, Label
from .source import SourceMap, Span
from .units import ANGLE, ANGULAR_SPEED, LENGTH, LINEAR_SPEED, NONE, TIME, Dim
from .values import EvalFail, Scalar, Value, Vec, fmt

__all__ = ["DimensionRules", "literal_only"]

#: A comment, to the end of its line; white space just inside brackets (left by line breaks).
_COMMENT = re.compile(r"#[^\n]*")
_INNER_SPACE = re.compile(r"\(\s+|\s+\)")

#: The longest expression a message's first line quotes whole; a longer one keeps its two
#: ends there (``quote``). A help's fix is always whole: it must be mechc one can paste.
_MAX_SHOWN = 90


def literal_only(e: ast.Expr) -> bool:
    """Whether ``e`` is made of unitless number literals only (``30``, ``-30``, ``60 / 2``)."""
    stack = [e]
    while stack:
        n = stack.pop()
        if isinstance(n, ast.Number):
            if n.unit is not None:
                return False
        elif isinstance(n, ast.Unary):
            stack.append(n.operand)
        elif isinstance(n, ast.Binary):
            stack.extend((n.left, n.right))
        else:
            return False
    return True


def _coefficient(e: ast.Expr) -> ast.Number | None:
    """The unitless literal that scales ``e`` (``40`` in ``40 * sin(x)`` or ``-40 * x / 2``):
    giving it a unit gives the whole product that unit."""
    stack = [e]
    while stack:
        n = stack.pop()
        if isinstance(n, ast.Number):
            if n.unit is None:
                return n
        elif isinstance(n, ast.Unary):
            stack.append(n.operand)
        elif isinstance(n, ast.Binary) and n.op in "*/":
            if n.op == "*":
                stack.append(n.right)
            stack.append(n.left)  # the left factor first
    return None


class DimensionRules:
    """Checks of values against dimensions, reported into ``diags`` (set by the evaluator)."""

    #: the mechanism's length unit
    unit: str
    diags: Diagnostics
    sources: SourceMap
    #: the nodes evaluated so far, by their span: the fixes rewrite their source text
    nodes: dict[tuple[int, int, int], ast.Expr]
    #: whether `t` is known here (a drive schedule)
    time: bool

    def eval(self, e: ast.Expr) -> Value:
        """Evaluate ``e``: :class:`~.evaluate.Evaluator` provides this."""
        raise NotImplementedError

    def fail(self, code: str, message: str, span: Span, label: str = "", **kw) -> EvalFail:
        self.diags.error(code, message, span, label, **kw)
        return EvalFail()

    # ---- the source text of what the user wrote ----------------------------------------------

    def text(self, span: Span) -> str:
        sf = self.sources.get(span.file)
        return sf.text[span.start:span.end] if sf else "?"

    def node(self, span: Span) -> ast.Expr | None:
        """The expression evaluated at ``span``, if the evaluator met one there."""
        return getattr(self, "nodes", {}).get((span.file, span.start, span.end))

    def _balanced(self, span: Span) -> Span:
        """``span`` grown over the brackets that belong to it: an expression that starts with a
        bracketed operand (`(a + b) * c`) has a span that starts inside the bracket."""
        sf = self.sources.get(span.file)
        if sf is None:
            return span
        text, start, end = sf.text, span.start, span.end
        depth = low = 0  # the brackets closed before they open (`2) * (2`) and left open
        for c in text[start:end]:
            depth += (c == "(") - (c == ")")
            low = min(low, depth)
        opened = 0
        while opened < -low:
            j = start - 1
            while j >= 0 and text[j] in " \t":
                j -= 1
            if j < 0 or text[j] != "(":
                break
            start, opened = j, opened + 1
        depth += opened
        while depth > 0:
            j = end
            while j < len(text) and text[j] in " \t":
                j += 1
            if j >= len(text) or text[j] != ")":
                break
            end, depth = j + 1, depth - 1
        return Span(span.file, start, end)

    def rewrite(self, span: Span, repl: dict[Span, str] | None = None) -> str:
        """The source text of ``span`` (on one line), with the sub-spans in ``repl`` replaced."""
        whole = self._balanced(span)
        sf = self.sources.get(whole.file)
        if sf is None:
            return "?"
        out, pos = [], whole.start
        # a replacement's text is of its balanced span (`2 * (3 + 4)`, whose node ends at `4`)
        subs = {self._balanced(sub): new for sub, new in (repl or {}).items()}
        for sub in sorted(subs, key=lambda s: s.start):
            if sub.file != whole.file or sub.start < pos or sub.end > whole.end:
                continue
            out.append(sf.text[pos:sub.start])
            new = subs[sub]
            # `45 deg` in place of `45` in `45/2`: a space keeps the unit apart from the `/`
            if sub.end < len(sf.text) and sf.text[sub.end] in "/*^" and new != sf.text[
                    sub.start:sub.end]:
                new += " "
            out.append(new)
            pos = sub.end
        out.append(sf.text[pos:whole.end])
        # on one line: comments dropped (an expression may run over lines inside brackets)
        shown = " ".join(_COMMENT.sub("", "".join(out)).split())
        return _INNER_SPACE.sub(lambda m: m.group(0).strip(), shown)

    def src(self, span: Span) -> str:
        """What the user wrote at ``span``, on one line."""
        return self.rewrite(span)

    def quote(self, span: Span) -> str:
        """What the user wrote at ``span`` for a message's first line: a long one keeps its
        two ends."""
        shown = self.rewrite(span)
        if len(shown) > _MAX_SHOWN:
            half = _MAX_SHOWN // 2 - 1
            shown = shown[:half].rstrip() + " … " + shown[-half:].lstrip()
        return shown

    def _operand(self, span: Span) -> str:
        """The text at ``span`` as an operand of ``*`` or ``/``: bracketed when it is a sum."""
        text = self.src(span)
        n = self.node(span)
        if isinstance(n, ast.Binary) and n.op in "+-":
            return f"({text})"
        if n is None and not text.startswith("(") and ("+" in text or " - " in text):
            return f"({text})"
        return text

    # ---- units to write ------------------------------------------------------------------------

    def unit_of(self, dim: Dim, value: float | None = None) -> str | None:
        """The unit to give a plain number that should be ``dim`` (``deg`` for a whole number of
        degrees, ``rad`` for a fraction of a turn)."""
        if dim == ANGLE:
            if value is None or value == int(value) or abs(value) > 2 * math.pi:
                return "deg"
            return "rad"
        return {LENGTH: self.unit, TIME: "s", ANGULAR_SPEED: "rpm",
                LINEAR_SPEED: f"{self.unit}/s"}.get(dim)

    def unit_hint(self, dim: Dim, value: float | None = None) -> str:
        """How to write a value of ``dim``: with the user's number, in two spellings."""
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
            # the same speed in both spellings: 60 rpm is one turn a second, 360 deg/s
            deg_s = 6 * value if value is not None else 6.0
            return f"write `{v} rpm` or `{fmt(deg_s)} deg/s`"
        if dim == LINEAR_SPEED:
            return f"write `{v} {self.unit}/s`"
        if dim == LENGTH:
            return f"write `{v} {self.unit}`"
        return f"give the value a unit ({dim.describe()})"

    def with_unit(self, span: Span, unit: str) -> str:
        """The expression at ``span`` with ``unit``: on its leading literal when it has one
        (`40 deg * sin(x)`), else as a factor (`pi/2 * 1 rad`)."""
        n = self.node(span)
        coef = _coefficient(n) if n is not None else None
        if coef is not None:
            return self.rewrite(span, {coef.span: f"{coef.text} {unit}"})
        return f"{self._operand(span)} * 1 {unit}"

    def missing_unit_help(self, span: Span, value: float | None, dim: Dim) -> str:
        """The help of a plain number where ``dim`` is expected: the user's number with its
        unit (`45 deg` or `0.785398 rad`), or their expression with one (`40 deg * sin(x)`)."""
        n = self.node(span)
        if n is None or (isinstance(n, ast.Number) and n.unit is None):
            return self.unit_hint(dim, value)
        if isinstance(n, ast.Unary) and isinstance(n.operand, ast.Number):
            return self.unit_hint(dim, value)
        coef = _coefficient(n)
        unit = self.unit_of(dim, value if value is not None else
                            coef.value if coef is not None else None)
        if unit is None:
            return f"give `{self.src(span)}` a unit ({dim.describe()})"
        return f"write `{self.with_unit(span, unit)}`"

    # ---- conversions -----------------------------------------------------------------------

    def _factors(self, ratio: Dim) -> list[tuple[str, str, Dim]]:
        """``(op, unit, quantity)`` factors that multiply a value by ``ratio``'s dimension:
        ``("/", "1 s", TIME)``, ``("/", "(1 mm)^2", area)``."""
        out = []
        for e, one, base in ((ratio.length, f"1 {self.unit}", LENGTH), (ratio.angle, "1 rad",
                                                                         ANGLE),
                             (ratio.time, "1 s", TIME)):
            if e:
                out.append(("*" if e > 0 else "/", one if abs(e) == 1 else f"({one})^{abs(e)}",
                            base ** abs(e)))
        return out

    def cancel(self, span: Span, have: Dim, want: Dim = NONE) -> tuple[str, str]:
        """How to turn the value at ``span`` (of ``have``) into ``want`` by dividing or
        multiplying by units: (`divide by a time`, `2 * t / 1 s`)."""
        factors = self._factors(want / have)
        text = self._operand(span) if factors else self.src(span)
        by: dict[str, list[str]] = {"*": [], "/": []}
        for op, one, dim in factors:
            text += f" {op} {one}"
            by[op].append(dim.describe())
        words = [f"{verb} {' and '.join(by[op])}" for op, verb in
                 (("*", "multiply by"), ("/", "divide by")) if by[op]]
        return " and ".join(words) or "keep it", text

    def convert(self, span: Span, have: Dim, want: Dim) -> tuple[str, str]:
        """How to make the value at ``span`` (of ``have``) a ``want``: give a literal the right
        unit (`70 deg` → `70 mm`), turn a time into an angle with a speed (`360 deg/s * t`),
        or scale by units."""
        n = self.node(span)
        unit = self.unit_of(want)
        ratio = want / have
        if ratio == TIME and getattr(self, "time", False):
            return "multiply the rate by the time", f"{self._operand(span)} * t"
        if isinstance(n, ast.Number) and n.unit is not None and unit is not None:
            return f"write it as {want.describe()}", f"{fmt(n.value)} {unit}"
        if ratio == ANGULAR_SPEED:
            return "turn the time into an angle with a speed", f"360 deg/s * {self._operand(span)}"
        if ratio == LINEAR_SPEED:
            return ("turn the time into a length with a speed",
                    f"5 {self.unit}/s * {self._operand(span)}")
        return self.cancel(span, have, want)

    def wrong_kind_help(self, span: Span, have: Dim, want: Dim) -> str:
        words, text = self.convert(span, have, want)
        return f"`{self.src(span)}` is {have.describe()}; {words}: `{text}`"

    def mismatch_help(self, a: Scalar, b: Scalar, whole: Span, a_span: Span,
                      b_span: Span) -> str:
        """The help of `M0401`: which operand is which, and the combination rewritten so that
        both are of one kind."""
        said = f"`{self.src(a_span)}` is {a.dim.describe()} and `{self.src(b_span)}` is " \
               f"{b.dim.describe()}"
        if not (whole.start <= a_span.start and b_span.end <= whole.end):
            whole = a_span.join(b_span)
        # rewrite a literal with the other's unit (either side), or bring a time or a speed
        # to the other's kind with a speed or a time
        fixes = []
        for (x, xs), (y, _) in (((b, b_span), (a, a_span)), ((a, a_span), (b, b_span))):
            n = self.node(xs)
            ratio = y.dim / x.dim
            literal = isinstance(n, ast.Number) and n.unit is not None and \
                self.unit_of(y.dim) is not None
            timed = x.dim.time != 0 and y.dim.time == 0
            if literal or (timed and ratio in (ANGULAR_SPEED, LINEAR_SPEED, TIME, NONE / TIME)):
                _, text = self.convert(xs, x.dim, y.dim)
                fixes.append(f"`{self.rewrite(whole, {xs: text})}`")
        if fixes:
            return f"{said}: write " + ", or ".join(fixes)
        # nothing to go by: scale the right operand into the left one's kind
        _, text = self.cancel(b_span, b.dim, a.dim)
        return f"{said}: both sides must be the same kind of quantity, e.g. " \
               f"`{self.rewrite(whole, {b_span: text})}`"

    # ---- the checks ----------------------------------------------------------------------------

    def quantity(self, v: Scalar, digits: int = 6) -> str:
        """A value with its unit for a message: `60 mm`, `30 deg`, `2 s`."""
        if not v.const:
            return "a value that changes with `t`"
        if v.dim == ANGLE:
            return f"{fmt(math.degrees(v.number), digits)} deg"
        unit = {LENGTH: self.unit, TIME: "s", ANGULAR_SPEED: "rad/s",
                LINEAR_SPEED: f"{self.unit}/s"}.get(v.dim)
        return f"{fmt(v.number, digits)} {unit}" if unit else fmt(v.number, digits)

    def beside(self, v: Scalar, *ends: Scalar) -> str:
        """``v`` for a message about ``ends`` (a range): with the digits that tell it from
        them (`30.0000001 mm`, not `30 mm` outside 5 .. 30 mm)."""
        for digits in (6, 9, 12, 15, 17):
            text = self.quantity(v, digits)
            if all(text != self.quantity(e, digits) for e in ends):
                return text
        return text

    def expect(self, value: Value, dim: Dim, span: Span, what: str) -> Scalar:
        """Check that ``value`` is a scalar of ``dim`` (a plain number becomes a length)."""
        if isinstance(value, Vec):
            raise self.fail("M0408", f"{what} must be a number, not a vector", span,
                            "this is a vector (x, y)", help=self._component_help(span))
        if value.dim == dim:
            return value
        if value.dim.is_none and dim.is_pure_length:
            return Scalar(value.value, dim, value.sym, value.bare)
        if value.dim.is_none:
            shown = value.value if value.const else None
            raise self.fail("M0402", f"{what} needs a unit: {dim.describe()} is expected here",
                            span, "a plain number", help=self.missing_unit_help(span, shown, dim))
        helptext = self.wrong_kind_help(span, value.dim, dim)
        if not value.const and value.dim == dim * TIME and dim in (ANGULAR_SPEED, LINEAR_SPEED):
            # `speed 60 rpm * t`: the value of the drive itself, written as its law
            law = "angle" if dim == ANGULAR_SPEED else "offset` or `length"
            helptext = (f"`{self.src(span)}` is {value.dim.describe()} that changes with `t`: "
                        f"write the drive's value as a law, `{law} = initial + "
                        f"{self.src(span)}`")
        raise self.fail("M0403", f"{what} must be {dim.describe()}, found "
                                 f"{value.dim.describe()}", span, value.dim.describe(),
                        help=helptext)

    def _component_help(self, span: Span) -> str:
        v = self._operand(span)
        return f"take one component, `{v}.x` or `{v}.y`, or a length such as `dist(P, Q)`"

    def expect_vec(self, value: Value, span: Span, what: str, dim: Dim = LENGTH) -> Vec:
        if isinstance(value, Scalar):
            raise self.fail("M0408", f"{what} must be a vector `(x, y)`, not a number", span,
                            "this is a single number",
                            help=f"write a point's name or a vector such as "
                                 f"`({self.src(span)}, 0)`")
        if value.dim == dim or (value.dim.is_none and dim.is_pure_length):
            return Vec(value.x, value.y, dim)
        words, text = self.convert(span, value.dim, dim)
        raise self.fail("M0403", f"{what} must be a vector of {dim.describe()}s, found "
                                 f"{value.dim.describe()}s", span, value.dim.describe(),
                        help=f"positions are lengths; {words}: `{text}`")

    def const(self, value: Scalar, span: Span, what: str) -> float:
        if not value.const:
            raise self.fail("M0409", f"{what} must not depend on the time `t`", span,
                            "depends on `t`",
                            help=f"`{self.src(span)}` changes with `t`: only a drive's "
                                 "`angle =`, `offset =` or `length =` may")
        return value.number

    def checked(self, v: float, span: Span) -> float:
        if not math.isfinite(v):
            raise self.fail("M0404", "the result is not a finite number", span,
                            "overflows or is undefined",
                            help=f"check the magnitudes in `{self.src(span)}`")
        return v

    def scalar(self, v: Value, span: Span, what: str) -> Scalar:
        if isinstance(v, Vec):
            raise self.fail("M0408", f"{what} must be a number, not a vector", span,
                            "this is a vector (x, y)", help=self._component_help(span))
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
                helptext = self.missing_unit_help(plain_span, plain.value, other.dim)
                raise self.fail("M0402", f"a plain number mixed with {other.dim.describe()} in "
                                         f"{what}", plain_span, "needs a unit", help=helptext)
        raise self.fail("M0401", f"cannot combine {a.dim.describe()} and {b.dim.describe()} in "
                                 f"{what}", op_span, "",
                        secondary=[Label(a_span, a.dim.describe()),
                                   Label(b_span, b.dim.describe())],
                        help=self.mismatch_help(a, b, op_span, a_span, b_span))
