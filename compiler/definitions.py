"""The values of the definitions in a scope (params and points): their lazy, memoised
evaluation in a given length unit, cycles and over-long chains of definitions, the ranges of
params, the values a `use` gives a part's params (checked against their kind of quantity and
range) and the values a design sets. :class:`Definitions` hands out the
:class:`~.evaluate.Evaluator` of a scope; the arithmetic itself is in ``evaluate.py`` and the
value types in ``values.py``. It does not build Models (``mechanism.py``).
"""

from __future__ import annotations

import contextlib
import math
from typing import Any

from . import ast
from .diagnostics import Diagnostics, Label
from .evaluate import Evaluator
from .law import recursion_room
from .names import KIND_WORDS, VALUE_KINDS, Def, Given, Names, Scope, with_article
from .source import SourceMap, Span
from .units import ANGLE, ANGULAR_SPEED, LENGTH_UNITS, LINEAR_SPEED, TIME, Dim
from .values import EvalFail, Scalar, Value, Vec, fmt

__all__ = ["MAX_DEFINITION_DEPTH", "Definitions", "deep_enough"]

#: How long a chain of definitions referring to later ones may be (each link recurses).
MAX_DEFINITION_DEPTH = 1000


def deep_enough() -> contextlib.AbstractContextManager[None]:
    """Room for definitions that refer to later ones (up to MAX_DEFINITION_DEPTH of them,
    each a few Python frames deep). Every walk that follows definitions into each other
    (resolving, the designs' evaluator) runs inside it."""
    return recursion_room(12 * MAX_DEFINITION_DEPTH + 2000)

#: the unit to suggest for a bare number given where a quantity of this kind is expected
_UNIT_OF = {ANGLE: "deg", TIME: "s", ANGULAR_SPEED: "rpm", LINEAR_SPEED: "mm/s"}
_FAILED = object()


def _no_names(name: str, span: Span) -> Value:
    """The lookup of an evaluator that only formats quantities (it evaluates no names)."""
    raise EvalFail()


class Definitions(Names):
    """Evaluates params and points on demand, each once per scope and unit."""

    def __init__(self, sources: SourceMap, diags: Diagnostics):
        super().__init__(diags)
        self.sources = sources
        self.memo: dict[tuple, Any] = {}
        # (id of the Param node, unit) -> (low, high) of a param with a range
        self.ranges: dict[tuple[int, str], tuple[float, float]] = {}
        self.in_progress: list[tuple[tuple, Def]] = []
        # param name -> value (in the mechanism's units) replacing the file's, for designs
        self.overrides: dict[str, float] = {}
        # with overrides: (the designed mechanism's file scope, the names of its own params)
        self.override_scope: tuple[Scope, set[str]] | None = None
        # the designed mechanism's length unit (a part's param, `front.a`, is given in it)
        self.override_unit = "mm"

    def lookup(self, scope: Scope, name: str, span: Span, unit: str, mech: str | None) -> Value:
        d = scope.find(name)
        if d is None:
            raise self.unknown(scope, ast.Name(name, span), "name", None, mech)
        if d.kind not in VALUE_KINDS:
            self.diags.error("M0204", f"`{name}` is {with_article(KIND_WORDS[d.kind])}; only "
                                      "params and points have a value", span,
                             f"{with_article(KIND_WORDS[d.kind])}, not a value",
                             secondary=[Label(d.ident.span, "defined here")],
                             help="use a point's name for its position, or a `param`")
            raise EvalFail()
        return self.value_of(d, unit, mech)

    def evaluator(self, scope: Scope, unit: str, mech: str | None, **kw: Any) -> Evaluator:
        def is_part(n: str) -> bool:
            d = scope.find(n)
            return d is not None and d.kind == "use"

        return Evaluator(unit, lambda n, s: self.lookup(scope, n, s, unit, mech), self.diags,
                         self.sources, defined=lambda n: scope.find(n) is not None,
                         is_part=is_part, **kw)

    def value_of(self, d: Def, unit: str, mech: str | None) -> Value:
        if unit != "mm" and d.scope.mechanism is None:
            # A file-level param: report its problems once (in mm), then evaluate it quietly in
            # this mechanism's unit (bare numbers take the unit of the mechanism using them).
            try:
                self.value_of(d, "mm", None)
                fine_in_mm = True
            except EvalFail:
                fine_in_mm = False
            key = (d.scope, d.ident.name, unit)
            if key not in self.memo:
                saved, self.diags = self.diags, Diagnostics()
                try:
                    return self._value_of(d, unit, mech)
                except EvalFail:
                    if fine_in_mm:  # a problem of this unit only: it has not been reported
                        saved.extend(self.diags)
                    raise
                finally:
                    self.diags = saved
        return self._value_of(d, unit, mech)

    def _value_of(self, d: Def, unit: str, mech: str | None) -> Value:
        key = (d.scope, d.ident.name, unit)
        v = self.memo.get(key)
        if v is _FAILED:
            raise EvalFail()
        if v is not None:
            return v
        for i, (k, _) in enumerate(self.in_progress):
            if k == key:
                cycle = [dd for _, dd in self.in_progress[i:]]
                chain = " → ".join(f"`{c.ident.name}`" for c in cycle + [d])
                self.diags.error("M0209", f"`{d.ident.name}` is defined in terms of itself",
                                 d.ident.span, "defined here", notes=[f"the cycle: {chain}"],
                                 secondary=[Label(c.ident.span, "part of the cycle")
                                            for c in cycle[1:]],
                                 help="give one of them a value that does not refer back")
                for k2, _ in self.in_progress[i:]:
                    self.memo[k2] = _FAILED
                raise EvalFail()
        self.in_progress.append((key, d))
        try:
            if len(self.in_progress) > MAX_DEFINITION_DEPTH:
                self.diags.error("M0005", f"`{d.ident.name}` is defined through a chain of more "
                                          f"than {MAX_DEFINITION_DEPTH} other definitions",
                                 d.ident.span, "too deep here",
                                 help="define some of the values directly instead of through "
                                      "each other")
                raise EvalFail()
            ev = self.evaluator(d.scope, unit, d.scope.mechanism,
                                where=f"in the definition of `{d.ident.name}`")
            given = d.scope.overrides.get(d.ident.name)
            if d.kind == "param" and d.scope.part and \
                    d.scope.prefix + d.ident.name in self.overrides:  # a design's `front.a`
                v = self._part_design(ev, d, unit)
            elif d.kind == "param" and given is not None:  # set by a use of this part
                v = self._given_param(d, self._declared_for_use(d, unit), given, unit)
            elif d.kind == "param":
                v = self._param_value(ev, d.node, unit)
                if d.ident.name in self.overrides and isinstance(v, Scalar) and \
                        self._designed(d):
                    # a plain number stays plain (a bare `param span = 40` read as a length)
                    v = Scalar(float(self.overrides[d.ident.name]), v.dim, None, v.bare)
                    if not math.isfinite(v.number):  # a design's value: check it as written
                        raise ev.fail("M0404", f"the design gives `{d.ident.name}` the value "
                                               f"{fmt(v.number)}, not a finite number",
                                      d.ident.span, "set by the design",
                                      help="give every design a finite value")
            elif given is not None:  # a port of a used part: where the outer point is
                v = given[0]
            else:
                node: ast.PointDecl = d.node
                v = ev.expect_vec(ev.eval(node.value), node.value.span,
                                  f"the position of `{node.name.name}`")
        except EvalFail:
            self.memo[key] = _FAILED
            raise
        finally:
            self.in_progress.pop()
        if self.memo.get(key) is _FAILED:  # part of a cycle found deeper down
            raise EvalFail()
        self.memo[key] = v
        return v

    def warm(self, d: Def, unit: str, mech: str | None) -> None:
        """Evaluate what ``d`` depends on first, deepest first, without recursion, so that a
        long chain of definitions referring to later ones never recurses deeply."""
        def deps(x: Def) -> list[Def]:
            node = x.node
            exprs = [node.value] + ([node.low, node.high] if isinstance(node, ast.Param) and
                                    node.low is not None else [])
            out = []
            for e in exprs:
                for sub in ast.iter_exprs(e):
                    if isinstance(sub, ast.Name):
                        dd = x.scope.find(sub.name)
                        if dd is not None and dd.kind in VALUE_KINDS:
                            out.append(dd)
            return out

        def key(x: Def) -> tuple:
            return (x.scope, x.ident.name, unit)

        stack = [(d, iter(deps(d)))]
        on_stack = {key(d)}
        while stack:
            top, pending = stack[-1]
            nxt = next((x for x in pending if key(x) not in self.memo
                        and key(x) not in on_stack), None)
            if nxt is not None:
                stack.append((nxt, iter(deps(nxt))))
                on_stack.add(key(nxt))
                continue
            stack.pop()
            on_stack.discard(key(top))
            if top is not d:
                with contextlib.suppress(EvalFail):
                    self.value_of(top, unit, top.scope.mechanism)

    def _part_design(self, ev: Evaluator, d: Def, unit: str) -> Value:
        """A design's value for a part's param (`front.a`, in the designed mechanism's units,
        ``override_unit``), in the part's unit; it replaces the use's argument."""
        declared = self._param_value(ev, d.node, unit)  # its kind of quantity (and range)
        value = float(self.overrides[d.scope.prefix + d.ident.name])
        if not isinstance(declared, Scalar):
            raise ev.fail("M0408", f"`{d.scope.prefix}{d.ident.name}` is not a number",
                          d.ident.span, "set by the design", help="design a number param")
        k = (LENGTH_UNITS[self.override_unit] / LENGTH_UNITS[unit]) ** declared.dim.length
        if not math.isfinite(value):
            raise ev.fail("M0404", f"the design gives `{d.scope.prefix}{d.ident.name}` the "
                                   f"value {fmt(value)}, not a finite number", d.ident.span,
                          "set by the design", help="give every design a finite value")
        return Scalar(value * k, declared.dim, None, declared.bare)

    def _designed(self, d: Def) -> bool:
        """Whether a design's value for a param of this name is meant for ``d``: a param of the
        designed mechanism, or a file-level param of its file that the mechanism does not
        shadow; never a param inside a part, nor one of a part's own file."""
        if d.scope.part:
            return False
        if self.override_scope is None or d.scope.mechanism is not None:
            return True
        file_scope, own = self.override_scope
        return d.scope is file_scope and d.ident.name not in own

    def _declared_for_use(self, d: Def, unit: str) -> Value | None:
        """A part's param that a use sets: its declared value only for its kind of quantity
        (None if it does not evaluate: the use's value is what counts), and its range recorded.
        Nothing is reported; the part's own check reports its problems."""
        p: ast.Param = d.node
        saved, self.diags = self.diags, Diagnostics()
        try:
            ev = self.evaluator(d.scope, unit, d.scope.mechanism)
            try:
                v = ev.eval(p.value)
            except EvalFail:
                v = None
            if p.low is not None and p.high is not None:
                try:
                    lo = ev.scalar(ev.eval(p.low), p.low.span, "a range")
                    hi = ev.scalar(ev.eval(p.high), p.high.span, "a range")
                    lo, hi = ev.unify(lo, hi, p.low.span, p.low.span, p.high.span, "a range")
                    if isinstance(v, Scalar):
                        v, lo = ev.unify(v, lo, p.low.span, p.value.span, p.low.span, "a range")
                        v, hi = ev.unify(v, hi, p.high.span, p.value.span, p.high.span, "a range")
                    # evaluated without `t`: constants
                    assert lo.value is not None and hi.value is not None
                    self.ranges[(id(p), unit)] = (lo.value, hi.value)
                except EvalFail:
                    pass
            return v
        finally:
            self.diags = saved

    def _given_param(self, d: Def, declared: Value | None, given: Given,
                     unit: str) -> Value:
        """The value a `use` gives a part's param (evaluated in the outer mechanism's unit),
        checked against the param's kind of quantity and range and converted to the part's
        unit. A length given to a bare param becomes a bare number in the part's unit."""
        value, span, outer_unit = given
        p: ast.Param = d.node
        name = d.ident.name
        if isinstance(value, Scalar) and not value.const:
            self.diags.error("M0216", f"`{name}` cannot be set to a value that changes with `t`",
                             span, "depends on `t`", secondary=[Label(p.span, "the param")],
                             help="a part's params take constant values (with units)")
            raise EvalFail()
        if isinstance(value, Vec) != isinstance(declared, Vec) and declared is not None:
            have, want = (("a vector", "a number") if isinstance(value, Vec)
                          else ("a number", "a vector"))
            self.diags.error("M0408", f"`{name}` is {want}, but the use gives {have}", span,
                             have, secondary=[Label(p.span, "the param")],
                             help=f"give `{name}` {want}, as the part declares it")
            raise EvalFail()
        factor = LENGTH_UNITS[outer_unit] / LENGTH_UNITS[unit]
        ddim = declared.dim if declared is not None else value.dim
        dim = value.dim
        bare = bool(getattr(declared, "bare", False))
        if dim != ddim:
            if dim.is_none and value.bare and ddim.is_pure_length:
                dim = ddim  # a bare number is a length in the outer mechanism's unit
            elif ddim.is_none and bare and dim.is_pure_length:
                ddim = dim  # a bare param of the part: the length given, in the part's unit
            elif dim.is_none and value.bare:
                unit_word = _UNIT_OF.get(ddim, "deg")
                if isinstance(value, Vec):  # a part's vector param of another kind than length
                    plain = "plain vector"
                    example = f"({fmt(value.x)}, {fmt(value.y)}) * 1 {unit_word}"
                else:
                    assert value.value is not None  # constant: checked above
                    plain = "plain number"
                    example = f"{fmt(value.value)} {unit_word}"
                self.diags.error("M0402", f"`{name}` is {ddim.describe()}, but the use gives a "
                                          f"{plain}", span, "needs a unit",
                                 secondary=[Label(p.span, "the param")],
                                 help=f"write its unit, as in `{name} = {example}`")
                raise EvalFail()
            else:  # the help scales what the use wrote (`sin(30) * 1 rad`, `2 s / 1 s`)
                words, fix = Evaluator(outer_unit, _no_names, Diagnostics(),
                                       self.sources).cancel(span, value.dim, ddim)
                self.diags.error("M0401", f"`{name}` is {ddim.describe()}, but the use gives "
                                          f"{value.dim.describe()}", span, value.dim.describe(),
                                 secondary=[Label(p.span, "the param")],
                                 help="give it the param's kind of quantity, with its unit; "
                                      f"{words}: `{name} = {fix}`")
                raise EvalFail()
        k = factor ** dim.length if dim.length else 1.0
        if isinstance(value, Vec):
            return Vec(value.x * k, value.y * k, declared.dim if declared is not None else dim,
                       value.bare)
        assert value.value is not None  # constant: checked above
        v = value.value * k
        if not self._in_range(p, name, v, span, unit, ddim):
            raise EvalFail()
        if declared is None:
            return Scalar(v, dim, None, value.bare)
        return Scalar(v, declared.dim, None, bare and (value.bare or dim.is_pure_length))

    def _in_range(self, p: ast.Param, name: str, v: float, span: Span, unit: str,
                  dim: Dim) -> bool:
        rng = self.ranges.get((id(p), unit))
        if rng is None or rng[0] - 1e-12 * abs(rng[0]) <= v <= rng[1] + 1e-12 * abs(rng[1]):
            return True

        ev = Evaluator(unit, _no_names, Diagnostics(), self.sources)

        def q(x: float) -> str:
            return ev.quantity(Scalar(x, dim))
        assert p.low is not None and p.high is not None  # it has a range
        shown = ev.beside(Scalar(v, dim), Scalar(rng[0], dim), Scalar(rng[1], dim))
        self.diags.error("M0406", f"`{name}` = {shown} lies outside its range "
                                  f"{q(rng[0])} .. {q(rng[1])}", span, "outside the range",
                         secondary=[Label(p.low.span.join(p.high.span), "the range")],
                         help="choose a value inside the part's range, or widen the range "
                              "in the part")
        return False

    def _param_value(self, ev: Evaluator, p: ast.Param, unit: str) -> Value:
        v = ev.eval(p.value)
        if p.low is None or p.high is None:  # the grammar gives both ends or neither
            return v
        what = f"the range of `{p.name.name}`"
        v = ev.scalar(v, p.value.span, f"`{p.name.name}`, which has a range,")
        lo = ev.scalar(ev.eval(p.low), p.low.span, what)
        hi = ev.scalar(ev.eval(p.high), p.high.span, what)
        v, lo = ev.unify(v, lo, p.low.span, p.value.span, p.low.span, "a param and its range")
        v, hi = ev.unify(v, hi, p.high.span, p.value.span, p.high.span, "a param and its range")
        q = ev.quantity
        # a param is evaluated without `t`: its value and range are constants
        assert v.value is not None and lo.value is not None and hi.value is not None
        if lo.value > hi.value:
            raise ev.fail("M0406", f"the range of `{p.name.name}` is empty: "
                                   f"{q(lo)} is above {q(hi)}",
                          p.low.span.join(p.high.span), "low end above high end",
                          help="write the smaller value first")
        if not (lo.value <= v.value <= hi.value):
            raise ev.fail("M0406", f"`{p.name.name}` = {ev.beside(v, lo, hi)} lies outside "
                                   f"its range {q(lo)} .. {q(hi)}", p.value.span,
                          "outside the range", secondary=[Label(p.low.span.join(p.high.span),
                                                                "the range")],
                          help="change the value or widen the range")
        self.ranges[(id(p), unit)] = (lo.value, hi.value)
        return v

