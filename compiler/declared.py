"""What a batch's designs declare, beside their sketches: the constants a sketch cannot give.

A design whose sketch does not assemble (its `intersect(circle(A, r1), circle(B, r2), left)`
has no solution at the sketched drive value, as half of random four-bars have at crank angle
0) is still a mechanism: its links have the lengths the file declares, and its joints the
branches its constructions name. This module reads those from the mechanism as written
(:func:`read_constructions`, over compiler/designs.py's evaluator) and puts them into the
plan's constant table where the sketch gave none (:func:`fill_declared`, for
``plan_constants``):

- a DYAD step whose point is declared by two circles about the step's two known points takes
  its radii from the circles (where the sketch has no distance) and its branch from the pick:
  ``left``/``right`` of the first center → second, as written, or for ``near V`` the side of
  the line of centers that V is on (on the line: ``left``, as the sketch breaks that tie), for
  every design, not re-derived from each sketch;
- a PLACE step's point declared by two circles about the step's two frame points gets its
  local coordinates from the triangle the three lengths make (the frame's own length taken
  from the sketch, else from a circle that declares it);
- any other constant that needs the sketch of a design without one stays NaN (a branch sign
  read from a NaN sketch is made NaN too, never a silent -1), and the caller rejects that
  design as before.

Nothing changes for a design whose sketch assembles but the branch, which the construction
names (the same as its sketch's, but for a sketch at a tangent pose).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from . import ast
from .steps import Plan, StepKind
from .values import dotted_name

__all__ = ["Circles", "Declared", "fill_declared", "read_constructions"]


@dataclass(frozen=True)
class Circles:
    """A point declared as ``intersect(circle(c1, r1), circle(c2, r2), pick)``, per design:
    ``side`` +1 for the solution left of c1→c2, -1 right, NaN where the pick is unknown."""

    c1: int
    c2: int
    r1: np.ndarray
    r2: np.ndarray
    side: np.ndarray


@dataclass(frozen=True)
class CircleLine:
    """A point declared as ``intersect(circle(c, r), line(p, q), near V)``, per design: ``side``
    +1 for the solution beyond the foot of c on the line in the direction p→q, -1 before it
    (where V is; the first, -1, when V is at the foot, as the sketch breaks that tie)."""

    c: int
    p: int
    q: int
    r: np.ndarray
    side: np.ndarray


@dataclass(frozen=True)
class Declared:
    """The constructions of a batch's points that determine a constant without a sketch.

    ``local(t, p, q, d)``: point t's coordinates (u, v) per design in the frame from p towards
    q (|pq| = d per design), when its declaration places it alike wherever p and q are (an
    expression of p and q only, as `A + (B - A) / 3` or an intersection of circles about
    them); NaN where it does not; None when it cannot say."""

    circles: dict[int, Circles] = field(default_factory=dict)
    lines: dict[int, CircleLine] = field(default_factory=dict)
    local: Callable[[int, int, int, np.ndarray], tuple[np.ndarray, np.ndarray] | None] | None \
        = None


def read_constructions(ev, model, part, vec: type, refused: type[Exception]) -> Declared:
    """The points declared by two circles about two points (named, not expressions), in the
    mechanism and in the parts it uses, read with ``ev`` (compiler/designs.py's evaluator of
    the designed mechanism; ``part(ev, name)`` the evaluator of a use, ``vec`` its vector type,
    ``refused`` the exception of what it does not evaluate). A part's circles are
    evaluated in its frame and unit: their radii are scaled to the designed mechanism's unit,
    and a mirrored use swaps left and right."""
    index = {p.name: i for i, p in enumerate(model.points)}
    circles: dict[int, Circles] = {}
    lines: dict[int, CircleLine] = {}

    def walk(e, names, mirrored: bool) -> None:
        for name, decl in e.local.items():
            if isinstance(decl, ast.PointDecl) and isinstance(decl.value, ast.Intersect):
                i = index.get(names(name))
                if i is not None:
                    found = _circles(e, decl.value, names, index, mirrored)
                    if found is not None and i not in (found.c1, found.c2):
                        circles[i] = found
                    on_line = _circle_line(e, decl.value, names, index)
                    if on_line is not None and i not in (on_line.c, on_line.p, on_line.q):
                        lines[i] = on_line
        for uname, u in e.uses.items():
            child = part(e, uname)
            binds = {a.name.name: dotted_name(a.value) for a in u.args
                     if isinstance(child.local.get(a.name.name), ast.PointDecl)}

            def child_names(n, binds=binds, uname=uname, names=names):
                outer = binds.get(n)
                return names(outer) if outer is not None else names(f"{uname}.{n}")
            walk(child, child_names, mirrored != bool(u.mirror))

    walk(ev, lambda n: n, False)
    return Declared(circles, lines,
                    lambda t, p, q, d: _in_frame(ev, model, t, p, q, d, vec, refused))


def _circle_line(e, x: ast.Intersect, names, index: dict) -> CircleLine | None:
    """``x`` as a :class:`CircleLine` in the designed mechanism's terms, or None. The side
    along the line is the same in any placement of the part (mirrored too)."""
    shapes = [x.first, x.second]
    if not all(isinstance(s, ast.Call) and len(s.args) == 2 for s in shapes) or \
            x.pick is None or x.pick.kind != "near" or x.pick.near is None:
        return None
    kinds = [s.func.name for s in shapes]  # type: ignore[union-attr]
    if sorted(kinds) != ["circle", "line"]:
        return None
    circle, line = shapes if kinds[0] == "circle" else shapes[::-1]
    local = [dotted_name(a) for a in (circle.args[0], *line.args)]  # type: ignore[union-attr]
    if None in local:
        return None
    c, p, q = (index.get(names(n)) for n in local)
    if c is None or p is None or q is None or p == q:
        return None
    r = np.abs(e._full(e.eval(circle.args[1], None))) * e.to_top  # type: ignore[union-attr]
    v = e._vec(e.eval(x.pick.near, None))
    a, P, Q = (e._vec(e.lookup(n, None, False)) for n in local)
    with np.errstate(invalid="ignore", divide="ignore"):
        ux, uy = Q.x - P.x, Q.y - P.y
        along = (v.x - a.x) * ux + (v.y - a.y) * uy  # V beyond the foot of a, along p→q
    side = np.where(along > 0, 1.0, np.where(along <= 0, -1.0, np.nan))
    return CircleLine(c, p, q, r, side)


#: the placements of a frame p→q (origin in units of |pq|, direction) in which a point's
#: declaration is evaluated: a declaration that reads only p and q places it alike in all
_FRAMES = ((0.0, 0.0, 0.0), (2.0, -3.0, 2.0943951023931957), (-5.0, 1.0, 4.1887902047863905))


def _in_frame(ev, model, t: int, p: int, q: int, d: np.ndarray, vec: type,
              refused: type[Exception]):
    """``Declared.local`` over the designed mechanism's evaluator ``ev``: t's declaration
    evaluated with p and q placed in each of ``_FRAMES`` (every other point evaluated again
    from its own declaration), taken back to the frame; where the placements disagree (the
    declaration reads where the sketch put something else), NaN."""
    names = [pt.name for pt in model.points]
    decl = ev.local.get(names[t])
    if not isinstance(decl, ast.PointDecl):
        return None
    points = set(names)
    found = []
    for x0, y0, angle in _FRAMES:
        c, s = math.cos(angle), math.sin(angle)
        e = copy.copy(ev)  # the params' values kept, every point's forgotten
        e.memo = {k: v for k, v in ev.memo.items() if k[0] == "f"
                  or (k[0] == "m" and k[1] not in points)}
        e.active, e.parts = set(), {}
        for i, (fx, fy) in ((p, (0.0, 0.0)), (q, (1.0, 0.0))):
            key = ("m" if names[i] in ev.local else "u", names[i])
            e.memo[key] = vec((x0 + c * fx - s * fy) * d, (y0 + s * fx + c * fy) * d)
        try:
            with np.errstate(all="ignore"):
                v = e._vec(e.eval(decl.value, None))
        except refused:  # (a construct it does not handle: no local place, as no sketch)
            return None
        X, Y = v.x - x0 * d, v.y - y0 * d
        found.append((c * X + s * Y, -s * X + c * Y))
    (u, w), *others = found
    with np.errstate(invalid="ignore"):
        same = np.ones(np.shape(u), dtype=bool)
        for u2, w2 in others:
            same &= (np.abs(u2 - u) <= 1e-9 * d) & (np.abs(w2 - w) <= 1e-9 * d)
    return np.where(same, u, np.nan), np.where(same, w, np.nan)


def _circles(e, x: ast.Intersect, names, index: dict, mirrored: bool) -> Circles | None:
    """``x`` as a :class:`Circles` in the designed mechanism's terms, or None."""
    shapes = (x.first, x.second)
    if x.pick is None or not all(isinstance(s, ast.Call) and s.func.name == "circle"
                                 and len(s.args) == 2 for s in shapes):
        return None
    local = [dotted_name(s.args[0]) for s in shapes]  # type: ignore[union-attr]
    if None in local:
        return None
    c1, c2 = (index.get(names(n)) for n in local)
    if c1 is None or c2 is None or c1 == c2:
        return None
    r1, r2 = (np.abs(e._full(e.eval(s.args[1], None))) * e.to_top  # type: ignore[union-attr]
              for s in shapes)
    if x.pick.kind in ("left", "right"):
        side = np.full(r1.shape, 1.0 if x.pick.kind == "left" else -1.0)
    elif x.pick.near is not None:  # the side of c1→c2 that V is on, in the part's own frame
        v = e._vec(e.eval(x.pick.near, None))
        a, b = (e._vec(e.lookup(n, None, False)) for n in local)
        with np.errstate(invalid="ignore"):
            cross = (b.x - a.x) * (v.y - a.y) - (b.y - a.y) * (v.x - a.x)
        side = np.where(cross < 0, -1.0, np.where(cross >= 0, 1.0, np.nan))
    else:
        return None
    return Circles(c1, c2, r1, r2, -side if mirrored else side)


def _length(xy: np.ndarray, decl: Declared, p: int, q: int) -> np.ndarray:
    """|pq| per design: the sketch's, else a circle's that declares one about the other."""
    with np.errstate(invalid="ignore"):
        d = np.hypot(xy[:, q, 0] - xy[:, p, 0], xy[:, q, 1] - xy[:, p, 1])
    for a, b in ((p, q), (q, p)):
        c = decl.circles.get(b)
        if c is not None and a in (c.c1, c.c2):
            d = np.where(np.isfinite(d), d, c.r1 if a == c.c1 else c.r2)
        on = decl.lines.get(b)
        if on is not None and a == on.c:
            d = np.where(np.isfinite(d), d, on.r)
    return d


def _keep(old: np.ndarray, new: np.ndarray | float) -> np.ndarray:
    return np.where(np.isfinite(old), old, new)


def fill_declared(plan: Plan, table: np.ndarray, xy: np.ndarray, decl: Declared) -> None:
    """Put into ``table`` (D, n_consts), in place, the constants ``decl`` gives (see the module's
    docstring); make NaN the branch signs read from a sketch that is not finite."""
    sketched = np.isfinite(xy).all(axis=2)  # (D, n) points the sketch placed
    names = plan.const_names
    for st in plan.steps:
        ins = [p for p in st.points if p >= 0]
        unsketched = ~sketched[:, ins].all(axis=1)
        if st.kind is StepKind.DYAD:
            a, c, x = st.points
            r1, r2, br = st.consts
            dec = decl.circles.get(x)
            if dec is not None and {dec.c1, dec.c2} == {a, c}:
                first = dec.c1 == a
                table[:, r1] = _keep(table[:, r1], dec.r1 if first else dec.r2)
                if st.drive < 0:
                    table[:, r2] = _keep(table[:, r2], dec.r2 if first else dec.r1)
                table[:, br] = dec.side if first else -dec.side
                continue
        elif st.kind is StepKind.CIRCLE_LINE:
            a, p, q, x = st.points
            r, off, br = st.consts
            on = decl.lines.get(x)
            if on is not None and on.c == a and {on.p, on.q} == {p, q}:
                table[:, r] = _keep(table[:, r], on.r)
                table[:, off] = _keep(table[:, off], 0.0)  # on the line, as declared
                table[:, br] = on.side if (on.p, on.q) == (p, q) else -on.side
                continue
        elif st.kind is StepKind.PLACE and st.points[1] >= 0 and unsketched.any():
            _place(st, table, xy, decl, unsketched)
            continue
        for k in st.consts:  # a branch read from a NaN sketch is no branch
            if names and names[k].endswith(".branch"):
                table[unsketched, k] = np.nan


def _place(st, table: np.ndarray, xy: np.ndarray, decl: Declared, rows: np.ndarray) -> None:
    """A PLACE step's local coordinates (u along its frame p→q, v to the left of it) of each
    point declared by two circles about p and q, in the designs ``rows`` without a sketch."""
    a, p, q, *todo = st.points
    if a != p:
        return
    d = _length(xy, decl, p, q)
    for n, t in enumerate(todo):
        ku, kv = st.consts[2 * n], st.consts[2 * n + 1]
        dec = decl.circles.get(t)
        if dec is None or {dec.c1, dec.c2} != {p, q}:
            at = decl.local(t, p, q, d) if decl.local is not None else None
            if at is not None:
                table[rows, ku] = _keep(table[rows, ku], at[0][rows])
                table[rows, kv] = _keep(table[rows, kv], at[1][rows])
            continue
        rp, rq = (dec.r1, dec.r2) if dec.c1 == p else (dec.r2, dec.r1)
        side = dec.side if dec.c1 == p else -dec.side
        with np.errstate(invalid="ignore", divide="ignore"):
            u = (rp * rp - rq * rq + d * d) / (2 * d)
            h2 = rp * rp - u * u
            tol = 1e-9 * np.maximum(rp, rq) ** 2  # as designs.py's intersections
            v = side * np.sqrt(np.where(h2 < 0, np.where(h2 > -tol, 0.0, np.nan), h2))
        table[rows, ku] = _keep(table[rows, ku], u[rows])
        table[rows, kv] = _keep(table[rows, kv], v[rows])
