"""Many designs of one mechanism at once: its sketch evaluated with numpy over the designs.

A design sets some params to other values (one value per design). The mechanism's
expressions are evaluated here with arrays instead of numbers, so that D designs cost one pass
over the source, not D. The file has already been checked as written (names, dimensions,
structure); this evaluator trusts that and reads numbers and units only. A design whose sketch
has no solution (circles that do not meet) gets NaN, and is reported as invalid, not raised.

Anything this evaluator does not know raises :class:`NotVectorizable`; the caller then
resolves the designs one at a time instead.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from . import ast
from .checks import SKETCH_RANGE
from .declared import Declared, read_constructions
from .definitions import deep_enough
from .diagnostics import Diagnostic
from .instance import part_unit
from .model import DriveKind, Model
from .units import LENGTH_UNITS, unit_factor
from .values import dotted_name

__all__ = ["DesignSet", "NotVectorizable", "check_designs", "evaluate_designs"]

_Decl = TypeVar("_Decl", ast.WheelDecl, ast.DriveDecl)


class NotVectorizable(Exception):
    """This mechanism uses something the vectorised evaluator does not handle."""


@dataclass(frozen=True)
class DesignSet:
    xy: np.ndarray  # (D, n, 2)
    radii: np.ndarray  # (D, wheels)
    initials: np.ndarray  # (D, drives)
    #: (D, drives, S) the drive values at the sample times: rows 1: of ``phi.base``, a
    #: (D, 1 + drives, S) array whose row 0 holds the times (a Result's Phi, without a copy)
    phi: np.ndarray
    valid: np.ndarray  # (D,) False where the sketch is not a valid mechanism
    why: tuple[str, ...] = ()  # per design: why it is not valid ("" when it is)
    codes: tuple[str, ...] = ()  # per design: the code of that reason (a single run's code)
    teeth: np.ndarray | None = None  # (D, wheels) each gear's tooth count (NaN: not a gear)
    modules: np.ndarray | None = None  # and module per design
    #: (D,) designs rejected only because their sketch does not assemble (an intersection
    #: without a solution, and what is built on it): the plan may still run them from what
    #: they declare (compiler/declared.py), at the samples where they assemble
    unassembled: np.ndarray | None = None
    declared: Declared | None = None
    shared_phi: bool = False  # every design has the same drive values


class _Vec:
    __slots__ = ("x", "y")

    def __init__(self, x, y):
        self.x, self.y = x, y


_FUNCS = {"sin": np.sin, "cos": np.cos, "tan": np.tan, "asin": np.arcsin, "acos": np.arccos,
          "atan": np.arctan, "sqrt": np.sqrt, "abs": np.abs, "exp": np.exp, "log": np.log}


def evaluate_designs(model: Model, unit, mech: ast.Mechanism, overrides: dict,
                     times: np.ndarray) -> DesignSet:
    """Evaluate ``model``'s sketch and drive laws for every design in ``overrides``
    (param name -> array of D values, in the mechanism's units)."""
    with deep_enough():  # params defined through each other, as in resolving one design
        return _Designs(model, unit, mech, overrides, times).run()


class _Designs:
    # the part bookkeeping (set by _setup_parts, below)
    unit: str
    uses: dict[str, ast.UseDecl]
    parts: dict[str, _Designs]
    params: dict
    ports: dict[str, _Vec]
    placement: tuple
    top: tuple
    rejections: list
    to_top: float
    prefix: str

    def __init__(self, model: Model, unit, mech: ast.Mechanism, overrides: dict, times):
        self.m = model
        self.file_scope = unit.scope
        self.D = len(next(iter(overrides.values())))
        self.over: dict[str, Any] = {k: np.asarray(v, dtype=float) for k, v in overrides.items()}
        self.t = np.asarray(times, dtype=float)
        self.local: dict[str, ast.Stmt] = {}
        for s in mech.body:
            name = getattr(s, "name", None)
            if isinstance(name, ast.Ident) and name.name not in self.local:
                self.local[name.name] = s
        self.memo: dict[tuple, object] = {}
        self.active: set[tuple] = set()
        _setup_parts(self, model.unit, mech, {p.name: p for p in model.part_params})

    # -- values

    def decl(self, name: str, kind: type[_Decl]) -> _Decl:
        """The mechanism's own declaration of ``name``, which must be a ``kind`` (a part's
        wheel, `front.gear`: its declaration with sizes evaluated in the part)."""
        if kind is ast.WheelDecl and "." in name and name not in self.local:
            return _part_wheel(self, name)  # type: ignore[return-value]  # a WheelDecl copy
        node = self.local.get(name)
        if not isinstance(node, kind):
            raise NotVectorizable(f"`{name}` is not declared in the mechanism itself")
        return node

    def lookup(self, name: str, scope, col: bool):
        if name == "pi":
            return math.pi
        if scope is None and name not in self.local and name.split(".", 1)[0] in self.uses:
            return self._memo(("u", name), lambda: _part_point(self, name), col)
        if scope is None and name in self.local:
            node = self.local[name]
            key = ("m", name)
            if isinstance(node, ast.Param):
                return self._memo(key, lambda: self._param(node, None), col)
            if isinstance(node, ast.PointDecl):
                return self._memo(key, lambda: self._vec(self.eval(node.value, None)), col)
            raise NotVectorizable(f"`{name}` is not a value")
        s = self.file_scope if scope is None else scope
        d = s.find(name)
        if d is None or d.kind != "param":
            raise NotVectorizable(f"unknown name `{name}`")
        return self._memo(("f", id(d.scope), name), lambda: self._param(d.node, d.scope), col)

    def _memo(self, key, compute, col: bool):
        if key not in self.memo:
            if key in self.active:
                raise NotVectorizable("a cycle")
            self.active.add(key)
            try:
                self.memo[key] = compute()
            finally:
                self.active.discard(key)
        v = self.memo[key]
        if col:  # inside a schedule: designs along the first axis, samples along the second
            if isinstance(v, _Vec):
                return _Vec(_col(v.x), _col(v.y))
            return _col(v)
        return v

    def _param(self, node: ast.Param, scope):
        name = node.name.name
        if name in self.over and (scope is None or name not in self.local):
            return self.over[name]
        return self._full(self.eval(node.value, scope))

    def _full(self, v):
        if isinstance(v, _Vec):
            return _Vec(self._full(v.x), self._full(v.y))
        return np.broadcast_to(np.asarray(v, dtype=float), (self.D,))

    def _vec(self, v) -> _Vec:
        if not isinstance(v, _Vec):
            raise NotVectorizable("a point that is not a vector")
        return _Vec(self._full(v.x), self._full(v.y))

    # -- expressions

    def eval(self, e, scope, col: bool = False, initial=None):
        if isinstance(e, ast.Number):
            if e.unit is None:
                return e.value
            return e.value * unit_factor(e.unit, self.unit)[1]
        if isinstance(e, ast.Name):
            if e.name == "t":
                if not col:
                    raise NotVectorizable("`t` outside a schedule")
                return self.t[None, :]
            if e.name == "initial":
                if initial is None:
                    raise NotVectorizable("`initial` outside a drive")
                return initial
            return self.lookup(e.name, scope, col)
        if isinstance(e, ast.Attr):
            if scope is None and e.attr.name not in ("x", "y") and self.uses:
                dotted = dotted_name(e)  # a part's point: `four.B`
                if dotted is not None and dotted.split(".", 1)[0] in self.uses:
                    return self.lookup(dotted, None, col)
            v = self.eval(e.base, scope, col, initial)
            return v.x if e.attr.name == "x" else v.y
        if isinstance(e, ast.Unary):
            v = self.eval(e.operand, scope, col, initial)
            if e.op == "+":
                return v
            return _Vec(-v.x, -v.y) if isinstance(v, _Vec) else -v
        if isinstance(e, ast.Binary):  # a chain's left spine by a loop (2 000 terms parse)
            spine = [e]
            while isinstance(spine[-1].left, ast.Binary):
                spine.append(spine[-1].left)
            a = self.eval(spine[-1].left, scope, col, initial)
            for node in reversed(spine):
                a = _binary(node.op, a, self.eval(node.right, scope, col, initial))
            return a
        if isinstance(e, ast.Vector):
            return _Vec(self.eval(e.x, scope, col, initial), self.eval(e.y, scope, col, initial))
        if isinstance(e, ast.Call):
            return self.call(e, scope, col, initial)
        if isinstance(e, ast.Intersect):
            return self.intersect(e, scope)
        if isinstance(e, _InPart):
            return e.part.eval(e.expr, None) * e.scale
        raise NotVectorizable(type(e).__name__)

    def call(self, e: ast.Call, scope, col, initial):
        name = e.func.name
        if name == "interp":
            x = self.eval(e.args[0], scope, col, initial)
            xs_list, ys_list = e.args[1], e.args[2]
            if not (isinstance(xs_list, ast.ListExpr) and isinstance(ys_list, ast.ListExpr)):
                raise NotVectorizable("an interp table that is not written as two lists")
            xs = [float(np.asarray(self.eval(a, scope)).ravel()[0]) for a in xs_list.items]
            ys = [self.eval(a, scope) for a in ys_list.items]
            if any(np.ndim(y) and np.ptp(y) > 0 for y in ys):
                raise NotVectorizable("an interp table that differs between designs")
            ys = [float(np.asarray(y).ravel()[0]) for y in ys]
            return np.interp(x, xs, ys)
        args = [self.eval(a, scope, col, initial) for a in e.args]
        if name in _FUNCS:
            with np.errstate(invalid="ignore", divide="ignore"):
                return _FUNCS[name](args[0])
        if name == "atan2":
            return np.arctan2(args[0], args[1])
        if name in ("min", "max"):
            fn = np.minimum if name == "min" else np.maximum
            out = args[0]
            for a in args[1:]:
                out = fn(out, a)
            return out
        if name == "clamp":
            return np.minimum(np.maximum(args[0], args[1]), args[2])
        if name == "smoothstep":
            u = np.clip((args[2] - args[0]) / (args[1] - args[0]), 0.0, 1.0)
            return u * u * (3 - 2 * u)
        if name == "polar":
            return _Vec(args[0] * np.cos(args[1]), args[0] * np.sin(args[1]))
        if name == "rotate":
            v, a = args
            c, s = np.cos(a), np.sin(a)
            return _Vec(c * v.x - s * v.y, s * v.x + c * v.y)
        if name == "dist":
            p, q = args
            return np.hypot(q.x - p.x, q.y - p.y)
        raise NotVectorizable(f"function `{name}`")

    def intersect(self, e: ast.Intersect, scope) -> _Vec:
        shapes = []
        for s in (e.first, e.second):
            if not isinstance(s, ast.Call):
                raise NotVectorizable("an intersection of something not a circle or a line")
            a, b = (self.eval(x, scope) for x in s.args)
            shapes.append((s.func.name, a, b))
        pick = e.pick
        near = (self.eval(pick.near, scope) if pick is not None and pick.kind == "near"
                and pick.near is not None else None)
        kinds = (shapes[0][0], shapes[1][0])
        with np.errstate(invalid="ignore", divide="ignore"):
            if kinds == ("circle", "circle"):
                (_, c1, r1), (_, c2, r2) = shapes
                # in units of a power of two at the largest magnitude, as the checked sketch
                # is (constructions.py): squares neither overflow nor underflow
                k = _pow2(c1.x, c1.y, c2.x, c2.y, r1, r2)
                x1, y1, x2, y2, r1, r2 = (v / k for v in (c1.x, c1.y, c2.x, c2.y, r1, r2))
                dx, dy = x2 - x1, y2 - y1
                d = np.hypot(dx, dy)
                a = (r1 * r1 - r2 * r2 + d * d) / (2 * d)
                h2 = r1 * r1 - a * a
                tol = 1e-9 * np.maximum(r1, r2) ** 2
                h = np.sqrt(np.where(h2 < 0, np.where(h2 > -tol, 0.0, np.nan), h2))
                bx, by = x1 + a * dx / d, y1 + a * dy / d
                px, py = -dy / d, dx / d
                left = _Vec((bx + h * px) * k, (by + h * py) * k)
                right = _Vec((bx - h * px) * k, (by - h * py) * k)
                if pick is not None and pick.kind == "left":
                    return left
                if pick is not None and pick.kind == "right":
                    return right
                if near is None:  # the checks require a pick: this file was not checked
                    raise NotVectorizable("two circles meet without a pick")
                return _nearest(near, left, right)
            if kinds == ("line", "line"):
                (_, p1, q1), (_, p2, q2) = shapes
                d1x, d1y = q1.x - p1.x, q1.y - p1.y
                d2x, d2y = q2.x - p2.x, q2.y - p2.y
                den = d1x * d2y - d1y * d2x
                s = ((p2.x - p1.x) * d2y - (p2.y - p1.y) * d2x) / den
                return _Vec(p1.x + s * d1x, p1.y + s * d1y)
            circle, line = shapes if kinds[0] == "circle" else shapes[::-1]
            _, c, r = circle
            _, p, q = line
            lx, ly = q.x - p.x, q.y - p.y
            L = np.hypot(lx, ly)
            ux, uy = lx / L, ly / L
            s = (c.x - p.x) * ux + (c.y - p.y) * uy
            fx, fy = p.x + s * ux, p.y + s * uy
            off2 = (c.x - fx) ** 2 + (c.y - fy) ** 2
            h = np.sqrt(r * r - off2)
            if near is None:  # the checks require `near`: this file was not checked
                raise NotVectorizable("a circle and a line meet without `near`")
            return _nearest(near, _Vec(fx - h * ux, fy - h * uy), _Vec(fx + h * ux, fy + h * uy))

    # -- the mechanism

    def run(self) -> DesignSet:
        m = self.m
        D = self.D
        xy = np.empty((D, len(m.points), 2))
        for i, p in enumerate(m.points):
            v = self.lookup(p.name, None, False)
            xy[:, i, 0], xy[:, i, 1] = v.x, v.y
        radii = np.empty((D, len(m.wheels)))
        for k, w in enumerate(m.wheels):
            node = self.decl(w.name, ast.WheelDecl)
            if node.radius is not None:
                radii[:, k] = self._full(self.eval(node.radius, None))
            elif node.module is not None and node.teeth is not None:
                radii[:, k] = self._full(self.eval(node.module, None)) * \
                    self._full(self.eval(node.teeth, None)) / 2
            else:  # the checks require a radius, or a module and teeth
                raise NotVectorizable(f"wheel `{w.name}` has no size")
        initials = np.empty((D, len(m.drives)))
        whole = np.empty((D, 1 + len(m.drives), self.t.shape[0]))
        whole[:, 0] = self.t
        phi, shared = whole[:, 1:], True  # (shared: every design driven alike, computed once)
        for k, dr in enumerate(m.drives):
            initials[:, k] = _initial(dr, xy)
            sch = self.decl(dr.name, ast.DriveDecl).schedule
            init = initials[:, k][:, None]
            rate = np.asarray(self.eval(sch.value, None, col=True, initial=init), float)
            if sch.kind == "speed" and D and rate.size and rate.shape[-1:] in ((), (1,)) and (
                    rate == rate.flat[0]).all() and (init == init[0, 0]).all():
                phi[:, k] = rate.flat[0] * self.t + init[0, 0]  # (the same bits in each row)
                continue
            shared = False
            if sch.kind == "speed":
                np.multiply(rate, self.t[None, :], out=phi[:, k])  # (no (D, S) temporary)
                phi[:, k] += init
            else:
                phi[:, k] = np.broadcast_to(rate, (D, self.t.shape[0]))
        why, codes = [""] * D, [""] * D
        soft, hard, told = (np.zeros(D, dtype=bool) for _ in range(3))

        def reject(mask, reason: str, code: str, sketch: bool = False) -> None:
            """(a design's first reason, but one that rejects it outright before a sketch's)"""
            (soft if sketch else hard)[mask] = True
            for d in np.flatnonzero(mask):
                if not why[d] or (told[d] and not sketch):
                    why[d], codes[d], told[d] = reason, code, sketch

        for name, v in self.over.items():
            reject(~np.isfinite(v), f"param `{name}` is not a finite number", "M0404")
        for mask, reason, code in _part_rejections(self):
            reject(mask, reason, code)
        # a drive value that is not finite at some sample is the runtime's to report, as in a
        # single run: M0606 at that sample (overflow or a function outside its domain), the
        # samples before it valid with allow_partial
        for i, p in enumerate(m.points):
            decl = self.local.get(p.name)
            if isinstance(decl, ast.PointDecl) and isinstance(decl.value, ast.Intersect):
                why_p = f"the intersection that places `{p.name}` has no solution"
                code_p = "M0405"
            else:
                why_p = f"the position of `{p.name}` is not a finite number"
                code_p = "M0404"
            reject(~np.isfinite(xy[:, i]).all(axis=1), why_p, code_p, sketch=True)
        # the mechanism's size per design, as sketch_scale (checks.py) takes it for one
        with np.errstate(invalid="ignore"):
            sizes = np.concatenate([np.abs(xy).reshape(D, -1), np.abs(radii)], axis=1)
            scale = np.nanmax(np.where(np.isfinite(sizes), sizes, np.nan), axis=1,
                              initial=0.0) if sizes.size else np.zeros(D)
        scale = np.where(scale > 0, scale, 1.0)
        teeth, modules = self._gears(reject)  # resolve's check comes before check_model's
        lo, hi = SKETCH_RANGE
        extent = np.fmax.reduce(np.fmax.reduce(xy, axis=1) - np.fmin.reduce(xy, axis=1),
                                axis=1) if len(m.points) else np.zeros(D)  # (of what is placed)
        reject((extent > 0) & ((extent < lo) | (scale > hi) | (extent < 1e-9 * scale)),
               "the sketch cannot be resolved in double precision (too small, too large or "
               "too far from the origin for its size)", "M0528")
        # every other check that reads a dimension (wheel sizes, meshes, belts, slots) is
        # check_model's own, run per design by check_designs: one set of checks, one order
        valid = np.array([not w for w in why], dtype=bool)
        unassembled = soft & ~hard
        return DesignSet(xy, radii, initials, phi, valid, tuple(why), tuple(codes), teeth,
                         modules, unassembled,
                         read_constructions(self, m, _part, _Vec, NotVectorizable), shared)

    def _gears(self, reject) -> tuple[np.ndarray, np.ndarray]:
        """Each gear's tooth count and module per design (NaN for a wheel given by its
        radius); a tooth count that is not whole is rejected as resolve rejects it (M0407)."""
        m = self.m
        teeth = np.full((self.D, len(m.wheels)), np.nan)
        modules = np.full((self.D, len(m.wheels)), np.nan)
        for k, w in enumerate(m.wheels):
            node = self.decl(w.name, ast.WheelDecl)
            if node.radius is not None or node.teeth is None or node.module is None:
                continue
            z = self._full(self.eval(node.teeth, None))
            with np.errstate(invalid="ignore"):
                reject(np.isfinite(z) & (z != np.round(z)), f"wheel `{w.name}` has a tooth "
                       "count that is not a whole number", "M0407")
            teeth[:, k] = z
            modules[:, k] = self._full(self.eval(node.module, None))
        return teeth, modules


def check_designs(model: Model, ds: DesignSet) -> dict[int, Diagnostic]:
    """``check_model``'s first error for each design of ``ds`` that has one and was not
    rejected already: each design's Model is the file's with that design's sketch, wheel sizes,
    tooth counts and modules, so a batch gets the very checks (and diagnostics) of a single run
    -- gears that cannot mesh (M0526), an internal pair of equal wheels (M0519), centers that
    do not fit the wheels (M0515), slots whose ends coincide (M0506) … Designs with the same
    dimensions are checked once."""
    import dataclasses

    from .checks import check_model
    from .diagnostics import Diagnostics
    from .model import Point, Wheel

    D = ds.xy.shape[0]
    W = len(model.wheels)
    teeth = ds.teeth if ds.teeth is not None else np.full((D, W), np.nan)
    modules = ds.modules if ds.modules is not None else np.full((D, W), np.nan)
    key = np.concatenate([ds.xy.reshape(D, -1), ds.radii.reshape(D, -1), teeth, modules],
                         axis=1)
    key = np.where(np.isnan(key), np.inf, key)  # np.unique sees each NaN as its own value
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    fields = {f.name: getattr(model, f.name) for f in dataclasses.fields(model)
              if f.init and f.name not in ("points", "wheels")}
    by_sketch: dict[int, Diagnostic] = {}
    for u, d in enumerate(first.tolist()):
        if not ds.valid[d]:
            continue
        at, r = ds.xy[d].tolist(), ds.radii[d].tolist()
        points = tuple(Point(p.name, p.kind, x, y, p.origin)
                       for p, (x, y) in zip(model.points, at))
        wheels = tuple(
            Wheel(w.name, w.center, rk, w.body, w.own_body,
                  int(z) if math.isfinite(z) else w.teeth,
                  float(mod) if math.isfinite(mod) else w.module, w.origin)
            for w, rk, z, mod in zip(model.wheels, r, teeth[d].tolist(), modules[d].tolist()))
        diags = Diagnostics()
        check_model(Model(**fields, points=points, wheels=wheels), diags)
        errors = [x for x in diags if x.is_error]
        if errors:
            by_sketch[u] = errors[0]
    return {d: by_sketch[u] for d, u in enumerate(inverse.tolist()) if u in by_sketch}


def _col(v):
    return np.asarray(v)[:, None] if np.ndim(v) == 1 else v


def _binary(op: str, a, b):
    if isinstance(a, _Vec) or isinstance(b, _Vec):
        if op in "+-":
            sign = 1.0 if op == "+" else -1.0
            return _Vec(a.x + sign * b.x, a.y + sign * b.y)
        if op == "*":
            v, k = (a, b) if isinstance(a, _Vec) else (b, a)
            return _Vec(v.x * k, v.y * k)
        if op == "/":
            return _Vec(a.x / b, a.y / b)
        raise NotVectorizable(f"`{op}` on vectors")
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        if op == "+":
            return a + b
        if op == "-":
            return a - b
        if op == "*":
            return a * b
        if op == "/":
            return a / b
        return np.power(a, b)


def _pow2(*values) -> np.ndarray:
    """Per design, the power of two at the largest magnitude among ``values`` (1 where that
    is 0 or not finite): dividing by it is exact."""
    with np.errstate(invalid="ignore"):
        big = np.max(np.abs(np.broadcast_arrays(*(np.asarray(v, dtype=float)
                                                   for v in values))), axis=0)
    ok = np.isfinite(big) & (big > 0)
    return np.where(ok, np.ldexp(1.0, np.frexp(np.where(ok, big, 1.0))[1]), 1.0)


def _nearest(near: _Vec, a: _Vec, b: _Vec) -> _Vec:
    da = np.hypot(a.x - near.x, a.y - near.y)
    db = np.hypot(b.x - near.x, b.y - near.y)
    pick_a = da <= db
    return _Vec(np.where(pick_a, a.x, b.x), np.where(pick_a, a.y, b.y))


def _initial(d, xy: np.ndarray) -> np.ndarray:
    """The drive's value in each design's sketch (as resolve computes it for one)."""
    i, j, k = d.points
    if d.kind is DriveKind.ROTARY:
        v = xy[:, k] - xy[:, j]
        a = np.arctan2(v[:, 1], v[:, 0])
        if i >= 0:
            u = xy[:, i] - xy[:, j]
            a = a - np.arctan2(u[:, 1], u[:, 0])
        a = np.arctan2(np.sin(a), np.cos(a))
        return np.where(a <= -np.pi + 1e-12, np.pi, a)
    if d.kind is DriveKind.LINEAR_SLOT:
        e = xy[:, k] - xy[:, i]
        c = xy[:, j] - xy[:, i]
        return (c * e).sum(axis=1) / np.hypot(e[:, 0], e[:, 1])
    v = xy[:, j] - xy[:, i]
    return np.hypot(v[:, 0], v[:, 1])


# ---- parts (`use`): each part's sketch evaluated in its own frame and unit, then placed -------
# As the resolver does (instance.py): a use's param arguments are evaluated in the outer
# mechanism and converted to the part's unit, its point arguments (ports) are the outer points
# taken into the part's frame, the part's sketch is evaluated there, and its points are placed
# back (mirror, scale, rotate, move). A design's value for a part's param (`front.a`, in the
# outer mechanism's units) replaces the use's argument.


@dataclass(frozen=True)
class _InPart:
    """An expression of a used part (a wheel's size), evaluated in the part and scaled."""

    part: _Designs
    expr: object
    scale: float


def _setup_parts(ev: _Designs, unit: str, mech: ast.Mechanism, params: dict,
                 outer: _Designs | None = None) -> None:
    """The part bookkeeping of one evaluator (the designed mechanism's, or a part's)."""
    ev.unit = unit
    ev.uses = {s.name.name: s for s in mech.body if isinstance(s, ast.UseDecl)}
    ev.parts = {}
    ev.params = params  # the parts' params (dotted, relative to ev) -> the Model's ParamValue
    ev.ports = {}  # a point of this part bound to an outer point -> that point's value
    ev.placement = (0.0, 0.0, 0.0, False, 1.0)  # dx, dy, angle, mirror, scale
    if outer is None:  # the designed mechanism
        own = {n for n, s in ev.local.items() if isinstance(s, ast.Param)}
        ev.top = (ev.file_scope, own, {k: v for k, v in ev.over.items() if "." not in k})
        ev.rejections = []
        ev.to_top = 1.0  # a length in this evaluator's unit, in the designed mechanism's
        ev.prefix = ""  # the names of this part's things in the designed mechanism
    else:
        ev.top, ev.rejections = outer.top, outer.rejections


def _part(ev: _Designs, name: str) -> _Designs:
    child = ev.parts.get(name)
    if child is None:
        child = ev.parts[name] = _instance(ev, ev.uses[name])
    return child


def _trig(angle):
    if isinstance(angle, float):  # as the resolver's Placement computes it for one design
        return math.cos(angle), math.sin(angle)
    return np.cos(angle), np.sin(angle)


def _instance(ev: _Designs, u: ast.UseDecl) -> _Designs:
    """The evaluator of the part that ``u`` uses, with its arguments and placement."""
    d = ev.file_scope.find(u.part.name)
    if d is None or d.kind != "mechanism" or not isinstance(d.node, ast.Mechanism):
        raise NotVectorizable(f"the part of `use {u.name.name}`")
    part: ast.Mechanism = d.node
    pre = u.name.name + "."
    child = object.__new__(_Designs)
    child.m, child.D, child.t, child.file_scope = ev.m, ev.D, ev.t, d.scope
    child.local = {}
    for s in part.body:
        name = getattr(s, "name", None)
        if isinstance(name, ast.Ident) and name.name not in child.local:
            child.local[name.name] = s
    child.memo, child.active = {}, set()
    child.over = {}
    _setup_parts(child, part_unit(part), part,
                 {k[len(pre):]: v for k, v in ev.params.items() if k.startswith(pre)}, ev)
    scale = LENGTH_UNITS[child.unit] / LENGTH_UNITS[ev.unit]
    child.to_top = ev.to_top * scale
    child.prefix = ev.prefix + pre
    dx = dy = angle = 0.0
    if u.at is not None:
        at = ev.eval(u.at, None)
        if not isinstance(at, _Vec):
            raise NotVectorizable(f"`use {u.name.name}` placed at something not a vector")
        dx, dy = at.x, at.y
    if u.rotate is not None:
        angle = ev.eval(u.rotate, None)
    child.placement = (dx, dy, angle, u.mirror, scale)
    given: dict[str, object] = {}  # values in ev's units
    from_args = set()
    for arg in u.args:
        n = arg.name.name
        target = child.local.get(n)
        if isinstance(target, ast.Param):
            given[n] = ev.eval(arg.value, None)
            from_args.add(n)
        elif isinstance(target, ast.PointDecl):
            outer_name = dotted_name(arg.value)
            if outer_name is None:
                raise NotVectorizable(f"a point of `use {u.name.name}` bound to an expression")
            pt = ev._vec(ev.lookup(outer_name, None, False))
            child.ports[n] = pt
            X, Y = pt.x - dx, pt.y - dy
            c, s = _trig(angle)
            x, y = (c * X + s * Y) / scale, (-s * X + c * Y) / scale
            child.memo[("m", n)] = _Vec(-x if u.mirror else x, y)
        else:
            raise NotVectorizable(f"`{n}` of `use {u.name.name}`")
    for k, design_v in ev.over.items():  # the design's own values for this part's params
        if k.startswith(pre):
            given[k[len(pre):]] = design_v
            from_args.discard(k[len(pre):])
    for n, given_v in given.items():
        if isinstance(given_v, _Vec):  # a vector param (no ParamValue: its kind is not known)
            if scale != 1.0:
                raise NotVectorizable(f"a vector param `{pre}{n}` of a part in another "
                                      "length unit")
            child.over[n] = child._vec(given_v)
            continue
        v: Any = given_v
        pv = child.params.get(n)
        dim = pv.dimension if pv is not None else None
        e = dim.length if dim is not None else None
        if scale != 1.0 and (dim is None or dim.is_none):
            raise NotVectorizable(f"`{pre}{n}`, a plain number, in a part of another length "
                                  "unit")
        value: Any = child._full(v) / scale ** (e or 0)
        child.over[n] = value
        if n in from_args and pv is not None and pv.low is not None and np.ndim(v):
            k_top = ev.to_top ** (e or 0)  # the range is in the designed mechanism's units
            lo, hi = pv.low / k_top, pv.high / k_top
            v_outer = child._full(v)
            out = (v_outer < lo - 1e-12 * abs(lo)) | (v_outer > hi + 1e-12 * abs(hi))
            ev.rejections.append((out, f"`{child.prefix}{n}`, set by `use "
                                       f"{ev.prefix}{u.name.name}`, lies "
                                       f"outside its range {pv.low:g} .. {pv.high:g}", "M0406"))
    file_scope, own, file_over = ev.top
    if child.file_scope is file_scope:  # the designed file's params reach its parts too
        for k, v in file_over.items():
            if k not in own and k not in child.local and k not in child.over:
                if child.to_top != 1.0:
                    raise NotVectorizable(f"file param `{k}` read by a part of another unit")
                child.over[k] = v
    return child


def _part_point(ev: _Designs, name: str) -> _Vec:
    """The placed position of a part's point (`front.T`, `leg.knee.B`) in ev's frame."""
    head, rest = name.split(".", 1)
    child = _part(ev, head)
    if rest in child.ports:
        return child.ports[rest]
    v = child._vec(child.lookup(rest, None, False))
    dx, dy, angle, mirror, scale = child.placement
    x = -v.x if mirror else v.x
    x, y = x * scale, v.y * scale
    c, s = _trig(angle)
    return _Vec(dx + c * x - s * y, dy + s * x + c * y)


def _part_wheel(ev: _Designs, name: str) -> ast.WheelDecl:
    """A part's wheel declaration whose sizes evaluate in the part, in ev's unit."""
    head, rest = name.split(".", 1)
    if head not in ev.uses:
        raise NotVectorizable(f"`{name}` is not declared in the mechanism itself")
    child = _part(ev, head)
    node = child.decl(rest, ast.WheelDecl)
    k = child.placement[4]
    sizes: dict[str, Any] = {  # expressions _Designs.eval reads (not AST nodes)
        "radius": None if node.radius is None else _InPart(child, node.radius, k),
        "module": None if node.module is None else _InPart(child, node.module, k),
        "teeth": None if node.teeth is None else _InPart(child, node.teeth, 1.0)}
    return dataclasses.replace(node, **sizes)


def _part_rejections(ev: _Designs) -> list:
    """The designs that set a part's param outside its range (through a use's argument that
    depends on a design's param): (mask, reason, code), every part evaluated first."""
    stack = [ev]
    while stack:
        e = stack.pop()
        stack.extend(_part(e, n) for n in e.uses)
    return ev.rejections
