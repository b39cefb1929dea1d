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

from dataclasses import dataclass, field

import numpy as np

from . import ast
from .steps import Plan, StepKind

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
class Declared:
    """The constructions of a batch's points that determine a constant without a sketch."""

    circles: dict[int, Circles] = field(default_factory=dict)


def read_constructions(ev, model, xy: np.ndarray) -> Declared:
    """The mechanism's own points declared by two circles about two of its points (names, not
    expressions), read with ``ev`` (a compiler/designs.py evaluator) over its designs."""
    index = {p.name: i for i, p in enumerate(model.points)}
    circles = {}
    for i, p in enumerate(model.points):
        decl = ev.local.get(p.name)
        if not (isinstance(decl, ast.PointDecl) and isinstance(decl.value, ast.Intersect)):
            continue
        e = decl.value
        shapes = (e.first, e.second)
        if not all(isinstance(s, ast.Call) and s.func.name == "circle" and len(s.args) == 2
                   and isinstance(s.args[0], ast.Name) and s.args[0].name in index
                   for s in shapes) or e.pick is None:
            continue
        c1, c2 = (index[s.args[0].name] for s in shapes)  # type: ignore[union-attr]
        if c1 == c2 or i in (c1, c2):
            continue
        r1, r2 = (np.abs(ev._full(ev.eval(s.args[1], None))) for s in shapes)  # type: ignore
        if e.pick.kind in ("left", "right"):
            side = np.full(xy.shape[0], 1.0 if e.pick.kind == "left" else -1.0)
        elif e.pick.near is not None:
            v = ev._vec(ev.eval(e.pick.near, None))
            a, b = xy[:, c1], xy[:, c2]
            cross = (b[:, 0] - a[:, 0]) * (v.y - a[:, 1]) - (b[:, 1] - a[:, 1]) * (v.x - a[:, 0])
            side = np.where(cross < 0, -1.0, np.where(cross >= 0, 1.0, np.nan))
        else:
            continue
        circles[i] = Circles(c1, c2, r1, r2, side)
    return Declared(circles)


def _length(xy: np.ndarray, decl: Declared, p: int, q: int) -> np.ndarray:
    """|pq| per design: the sketch's, else a circle's that declares one about the other."""
    with np.errstate(invalid="ignore"):
        d = np.hypot(xy[:, q, 0] - xy[:, p, 0], xy[:, q, 1] - xy[:, p, 1])
    for a, b in ((p, q), (q, p)):
        c = decl.circles.get(b)
        if c is not None and a in (c.c1, c.c2):
            d = np.where(np.isfinite(d), d, c.r1 if a == c.c1 else c.r2)
    return d


def _keep(old: np.ndarray, new: np.ndarray) -> np.ndarray:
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
        dec = decl.circles.get(t)
        if dec is None or {dec.c1, dec.c2} != {p, q}:
            continue
        rp, rq = (dec.r1, dec.r2) if dec.c1 == p else (dec.r2, dec.r1)
        side = dec.side if dec.c1 == p else -dec.side
        with np.errstate(invalid="ignore", divide="ignore"):
            u = (rp * rp - rq * rq + d * d) / (2 * d)
            h2 = rp * rp - u * u
            tol = 1e-9 * np.maximum(rp, rq) ** 2  # as designs.py's intersections
            v = side * np.sqrt(np.where(h2 < 0, np.where(h2 > -tol, 0.0, np.nan), h2))
        ku, kv = st.consts[2 * n], st.consts[2 * n + 1]
        table[rows, ku] = _keep(table[rows, ku], u[rows])
        table[rows, kv] = _keep(table[rows, kv], v[rows])
