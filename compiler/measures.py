"""The `measure` statements of one mechanism, lowered to plain-data trees (:mod:`.measure_tree`).

A measure is an expression over the simulated pose: ``dist(P, Q)``, ``angle(L1, L2)`` (the
angle between two links, in [0°, 180°]), ``angle(A, B, C)`` (the angle at B between B→A and
B→C), a point's ``.x``/``.y``, velocities ``.vx``/``.vy``/``.v`` and accelerations
``.ax``/``.ay``/``.a``, ``rate(m)`` (the time derivative of ``m``), other measures, params,
``t``, arithmetic and the built-in functions, with the evaluator's own dimension rules.

This module owns :class:`MeasureEvaluator` (the evaluator with those names and functions: a
pose-dependent value is a :class:`~.values.Scalar` whose ``sym`` is its tree, as a drive law's
is over ``t``), :func:`resolve_measures` (the pass over one mechanism's statements: the order
of evaluation, a measure depending on itself ``M0209``, a tree needing a derivative beyond the
acceleration ``M0614``) and the words of its errors. docs/language.md, "Measures", documents
the language side; the runtime's evaluator is ``runtime/measures.py``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from . import ast
from .diagnostics import Label
from .evaluate import Evaluator
from .law import MAX_LAW_DEPTH
from .measure_tree import MeasureDef, measure_children, measure_unit, tree_order
from .names import POINT_KINDS
from .source import Span
from .units import ANGLE, LENGTH, LINEAR_SPEED, TIME, Dim
from .values import EvalFail, Scalar, Value, dotted_name

if TYPE_CHECKING:
    from .building import ModelBuilder

__all__ = ["MEASURE_ATTRS", "MEASURE_FUNCTIONS", "MeasureEvaluator", "resolve_measures"]

#: a point's attributes in a measure: (axis or None for the magnitude, derivative order)
MEASURE_ATTRS = {"x": (0, 0), "y": (1, 0), "vx": (0, 1), "vy": (1, 1), "v": (None, 1),
                 "ax": (0, 2), "ay": (1, 2), "a": (None, 2)}
#: the functions only a measure knows, and how they are written
MEASURE_FUNCTIONS = {"angle": "`angle(link1, link2)` or `angle(A, B, C)`",
                     "rate": "`rate(m)`"}
_ACCEL = Dim(1, 0, -2)


class MeasureEvaluator(Evaluator):
    """The evaluator of one mechanism's measures (``builder``: the Model being built)."""

    def __init__(self, builder: ModelBuilder, measures: dict[str, ast.MeasureDecl]):
        b = builder
        super().__init__(b.unit, lambda n, s: b.res.lookup(b.scope, n, s, b.unit, b.name),
                         b.diags, b.res.sources, time=True, where="in a measure",
                         defined=lambda n: b.scope.find(n) is not None,
                         is_part=lambda n: (d := b.scope.find(n)) is not None
                         and d.kind == "use")
        self.b = b
        self.decls = measures
        self.index = {name: i for i, name in enumerate(measures)}
        self.done: dict[str, Scalar | None] = {}  # None: failed
        self.stack: list[str] = []

    # ---- the measures in dependency order ------------------------------------------------------

    def measure(self, name: str, span: Span | None = None) -> Scalar:
        if name in self.done:
            v = self.done[name]
            if v is None:
                raise EvalFail()
            return v
        if name in self.stack:
            cycle = self.stack[self.stack.index(name):] + [name]
            first = self.decls[cycle[0]]
            self.diags.error("M0209", "a measure defined in terms of itself: "
                             + " → ".join(f"`{n}`" for n in cycle),
                             first.name.span, "depends on itself",
                             secondary=[Label(span, "used here")] if span is not None else [],
                             help="a measure may use other measures, but not in a circle; "
                                  "for a time derivative write `rate(m)`")
            for n in cycle:
                self.done[n] = None
            raise EvalFail()
        self.stack.append(name)
        try:
            v = self.scalar(self.eval(self.decls[name].value), self.decls[name].value.span,
                            f"the measure `{name}`")
        except EvalFail:
            self.done.setdefault(name, None)
            raise
        finally:
            self.stack.pop()
        self.done[name] = v
        return v

    # ---- names, attributes, calls --------------------------------------------------------------

    def _eval(self, e: ast.Expr) -> Value:
        if isinstance(e, ast.Name) and e.name not in ("t", "pi", "initial"):
            d = self.b.scope.find(e.name)
            if d is not None and d.kind == "measure" and e.name in self.index:
                v = self.measure(e.name, e.span)
                return v if v.const else Scalar(None, v.dim, ("m", self.index[e.name]))
            if d is not None and d.kind in POINT_KINDS:
                raise self.fail("M0408", f"`{e.name}` moves: in a measure a point is not a "
                                         "fixed vector", e.span, "a moving point",
                                help=f"use `{e.name}.x`, `{e.name}.y`, `{e.name}.vx` … or "
                                     f"`dist({e.name}, …)`")
            if d is not None and d.kind == "param":
                pv = super()._eval(e)
                if isinstance(pv, Scalar) and pv.const:
                    return Scalar(None, pv.dim, ("param", e.name, pv.number), pv.bare)
                return pv
        if isinstance(e, ast.Attr) and e.attr.name in MEASURE_ATTRS:
            i = self._point(e.base, quiet=e.attr.name in ("x", "y"))
            if i is not None:
                return self._coordinate(i, e.attr.name)
        if isinstance(e, ast.Attr) and e.attr.name not in MEASURE_ATTRS:
            base = dotted_name(e.base)
            d = self.b.scope.find(base) if base is not None else None
            if base is not None and d is not None and d.kind == "use":  # `leg.mu`: no value
                raise self.fail("M0213", f"`{base}.{e.attr.name}` is not a value in a measure",
                                e.span, f"`{e.attr.name}` of the part `{base}`",
                                help=self._part_help(base))
            raise self.fail("M0213", f"unknown attribute `.{e.attr.name}`", e.attr.span,
                            "not an attribute of a point",
                            help="in a measure a point has `.x`, `.y`, `.vx`, `.vy`, `.v`, "
                                 "`.ax`, `.ay` and `.a`")
        if isinstance(e, ast.Call) and e.func.name in ("dist", "angle", "rate"):
            return self._measure_call(e)
        return super()._eval(e)

    def _part_help(self, part: str) -> str:
        points = [n for n in self.b.point_index if n.startswith(part + ".")][-2:]
        example = (f"`{points[-1]}.vx` or `dist({points[0]}, {points[1]})`" if len(points) == 2
                   else f"`{points[0]}.vx`" if points else f"`dist({part}.A, {part}.B)`")
        return ("a part brings no measures and its links are not values: measure its points "
                f"from here, e.g. {example}")

    def _point(self, e: ast.Expr, quiet: bool = False) -> int | None:
        """The index of the point ``e`` names (`B`, `leg.B`), or None (``quiet``: when it is
        not a point name at all, for `(1, 2).x`)."""
        name = dotted_name(e)
        d = self.b.scope.find(name) if name is not None else None
        if name is None or d is None:
            if quiet and (name is None or self.b.scope.find(name.split(".")[0]) is None):
                return None
            if name is not None:
                raise self.b.res.unknown(self.b.scope, ast.Name(name, e.span), "point",
                                         POINT_KINDS, self.b.name)
            raise self.fail("M0408", "a point's name is expected here", e.span,
                            "not a point", help="name a `ground`, `joint` or `point`")
        if d.kind not in POINT_KINDS:
            if quiet and d.kind == "param":
                return None
            raise self.b.res.wrong_kind(d, ast.Ident(name, e.span), "point")
        i = self.b.point_index.get(name)
        if i is None:
            raise EvalFail()
        return i

    def _coordinate(self, i: int, attr: str) -> Scalar:
        axis, order = MEASURE_ATTRS[attr]
        dim = (LENGTH, LINEAR_SPEED, _ACCEL)[order]
        if axis is not None:
            return Scalar(None, dim, ("p", i, axis, order))
        return Scalar(None, dim, ("hypot", ("p", i, 0, order), ("p", i, 1, order)))

    def _measure_call(self, e: ast.Call) -> Value:
        name = e.func.name
        n = len(e.args)
        if name == "rate":
            if n != 1:
                raise self._count(e, "`rate(m)`")
            v = self.scalar(self.eval(e.args[0]), e.args[0].span, "the argument of `rate`")
            if v.const:
                return Scalar(0.0, v.dim / TIME)
            return Scalar(None, v.dim / TIME, ("rate", v.law))
        if name == "dist":
            if n != 2:
                raise self._count(e, "`dist(P, Q)`")
            p, q = (self._point_arg(a, "dist") for a in e.args)
            return Scalar(None, LENGTH, ("hypot", ("sub", ("p", q, 0, 0), ("p", p, 0, 0)),
                                         ("sub", ("p", q, 1, 0), ("p", p, 1, 0))))
        if n == 3:
            a, j, c = (self._point_arg(x, "angle") for x in e.args)
            if j in (a, c):  # a side of no length: the angle would be atan2(0, 0), 0 always
                vertex = e.args[1]
                raise self.fail("M0403", "`angle(A, B, C)` is the angle at B between B→A and "
                                         "B→C: its three points must differ", vertex.span,
                                "the same point as a side's other end",
                                help="name three different points, the vertex in the middle")
            return Scalar(None, ANGLE, _angle_between((j, a), (j, c)))
        if n != 2:
            raise self._count(e, MEASURE_FUNCTIONS["angle"], "2 links or 3 points")
        first, second = (self._body_arg(x) for x in e.args)
        return Scalar(None, ANGLE, self._link_angle(e, first, second))

    def _count(self, e: ast.Call, form: str, takes: str = "") -> EvalFail:
        takes = takes or (f"{form.count(',') + 1} argument" + ("s" if "," in form else ""))
        return self.fail("M0212", f"`{e.func.name}` takes {takes}, found {len(e.args)}",
                         e.span, f"{len(e.args)} given", help=f"write {form}")

    def _point_arg(self, e: ast.Expr, fn: str) -> int:
        i = self._point(e)
        assert i is not None
        return i

    def _body_arg(self, e: ast.Expr) -> tuple[str, tuple[int, ...], ast.Expr]:
        name = dotted_name(e)
        d = self.b.scope.find(name) if name is not None else None
        if name is None or (d is None and name != "ground"):
            if name is not None:
                raise self.b.res.unknown(self.b.scope, ast.Name(name, e.span), "link",
                                         ("link", "wheel"), self.b.name)
            raise self.fail("M0408", "`angle(L1, L2)` takes the names of two links", e.span,
                            "not a link", help="write `angle(coupler, rocker)`, or "
                                               "`angle(A, B, C)` for the angle at B")
        if d is None or d.kind not in ("link", "wheel"):
            if d is not None and d.kind in POINT_KINDS:
                raise self.fail("M0204", f"`{name}` is a point: `angle` takes two links or "
                                         "three points", e.span, "a point, not a link",
                                help="write `angle(coupler, rocker)`, or `angle(A, B, C)` for "
                                     "the angle at B between B→A and B→C")
            assert d is not None or name == "ground"
            if d is None:
                raise self.fail("M0204", "`ground` has no direction of its own", e.span,
                                "ground", help="name a link, or write `angle(A, B, C)` with "
                                               "points of the ground")
            raise self.b.res.wrong_kind(d, ast.Ident(name, e.span), "link")
        if d.kind == "wheel":
            w = self.b.wheel_index.get(name)
            body = self.b.wheels[w].body if w is not None else None
        else:
            body = self.b.body_index.get(name)
        if body is None:
            raise EvalFail()
        pts = tuple(self.b.body_points[body])
        if len(pts) < 2:
            raise self.fail("M0403", f"`{name}` has fewer than two points: it has no direction",
                            e.span, "no direction", help="give it a second point (`carries`)")
        return name, pts, e

    def _link_angle(self, e: ast.Call, first, second) -> tuple:
        (n1, p1, e1), (n2, p2, e2) = first, second
        common = [p for p in p1 if p in p2]
        if n1 == n2 or len(common) > 1:
            raise self.fail("M0403", f"`{n1}` and `{n2}` turn as one: the angle between them "
                                     "never changes", e.span, "no angle to measure",
                            secondary=[Label(e1.span, n1), Label(e2.span, n2)],
                            help="name two links joined at one point, e.g. "
                                 "`angle(coupler, rocker)`")
        if common:
            j = common[0]
            a = next(p for p in p1 if p != j)
            c = next(p for p in p2 if p != j)
            return _angle_between((j, a), (j, c))
        return _angle_between((p1[0], p1[1]), (p2[0], p2[1]))


def _angle_between(u: tuple[int, int], w: tuple[int, int]) -> tuple:
    """The angle in [0, π] between the vectors u[0]→u[1] and w[0]→w[1]: atan2(|u×w|, u·w)."""
    def comp(v: tuple[int, int], axis: int) -> tuple:
        return ("sub", ("p", v[1], axis, 0), ("p", v[0], axis, 0))
    ux, uy, wx, wy = comp(u, 0), comp(u, 1), comp(w, 0), comp(w, 1)
    cross = ("sub", ("mul", ux, wy), ("mul", uy, wx))
    dot = ("add", ("mul", ux, wx), ("mul", uy, wy))
    return ("fn", "atan2", ("fn", "abs", cross), dot)


def resolve_measures(builder: ModelBuilder, stmts: list[ast.MeasureDecl]) -> list[MeasureDef]:
    """The measures of one mechanism in declaration order (the ones without errors)."""
    decls: dict[str, ast.MeasureDecl] = {}
    for s in stmts:
        d = builder.scope.names.get(s.name.name)
        if d is not None and d.node is s:
            decls[s.name.name] = s
    if not decls:
        return []
    ev = MeasureEvaluator(builder, decls)
    values: dict[str, Scalar] = {}
    for name in decls:
        try:
            values[name] = ev.measure(name)
        except EvalFail:
            continue
    if len(values) < len(decls):
        return []
    out: list[MeasureDef] = []
    orders: dict[int, int] = {}
    jets: dict[int, int] = {}  # the jet order each needs: `rate(rate(rate(t)))` is 3, not 0
    # a measure's order needs the orders of the measures it uses: settle them in rounds
    pending = list(decls)
    for _ in range(len(decls) + 1):
        for name in list(pending):
            tree = values[name].law
            refs = _refs(tree)
            if any(r not in orders for r in refs):
                continue
            orders[ev.index[name]] = tree_order(tree, orders)
            jets[ev.index[name]] = tree_order(tree, jets, every_leaf=True)
            pending.remove(name)
    failed = False
    for name, s in decls.items():
        v, k = values[name], orders[ev.index[name]]
        if _depth(v.law) > MAX_LAW_DEPTH:
            builder.diags.error("M0413", f"the measure `{name}` is nested too deeply",
                                s.value.span, f"deeper than {MAX_LAW_DEPTH} levels",
                                help="split it into several measures that use each other")
            failed = True
            continue
        if k > 2 or jets[ev.index[name]] > 2:
            builder.diags.error("M0614", f"`{name}` needs a derivative beyond the acceleration",
                                s.value.span, "a third time derivative",
                                help="mechc computes positions, velocities and accelerations: "
                                     "`rate` of a velocity is an acceleration, `rate(rate(...))` "
                                     "of a position is the most it can give")
            failed = True
            continue
        dim = (v.dim.length, v.dim.angle, v.dim.time)
        tree = v.law if not v.const else ("const", v.number)
        out.append(MeasureDef(name, dim, measure_unit(dim, builder.unit), tree, k, s.span))
    return [] if failed else out


def _depth(tree: tuple) -> int:
    deepest, stack = 0, [(tree, 1)]
    while stack:
        node, d = stack.pop()
        deepest = max(deepest, d)
        stack.extend((k, d + 1) for k in measure_children(node))
    return deepest


def _refs(tree: tuple) -> set[int]:
    out, stack = set(), [tree]
    while stack:
        node = stack.pop()
        if node[0] == "m":
            out.add(node[1])
        stack.extend(measure_children(node))
    return out


