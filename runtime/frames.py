"""The unit vector along a step's frame p → q, computed alike by both backends.

``PLACE``, ``SLIDE``, ``CIRCLE_LINE`` and ``LINE_LINE`` read a direction from two known points
p → q. Its length |pq| is fixed (p and q are points of one body, or of a slot's line), and
:func:`frame_lengths` says, per step, how the plan knows it:

- both are ground points (the slots of their coordinates): the direction is a constant of
  the design, computed once per design (the same operations on the same numbers as per
  sample, so the same bits);
- a constant slot ``k ≥ 0``: the later of the two points was placed by a step that puts it at
  a constant distance from the other (a ``DYAD``'s radius, a ``POLAR``'s arm, a
  ``CIRCLE_LINE``'s radius), so |pq| is that constant (up to rounding) and the direction is
  (q − p) / |constant|: the division of a hand-written closed form, no square root;
- ``NORM``: the length is computed, as ``sqrt(dx² + dy²)`` where that neither overflows nor
  underflows (10⁻²⁹⁰ < dx² + dy² < 10²⁹⁰), else from dx, dy scaled by a power of two first
  (exact), so that a mechanism of 10³⁰⁰ mm still gets its directions.

Both backends write the same operations in the same order (``runtime/codegen.py`` transcribes
:func:`unit`), so their results agree to the bit. This module imports only the plan's data.
"""

from __future__ import annotations

from typing import TypeAlias

import numpy as np

from ..compiler.steps import Plan, Step, StepKind

__all__ = ["HUGE", "NORM", "SCALE_DOWN", "SCALE_UP", "TINY", "Known", "direction",
           "frame_lengths", "frame_of", "unit"]

#: the frame's length is computed from its two points
NORM = -1

#: how a step's frame length is known: NORM, a constant slot, or (both points on the ground)
#: the slots of p.x, p.y, q.x, q.y
Known: TypeAlias = int | tuple[int, int, int, int]

#: dx² + dy² strictly between these is safe to take the square root of directly
TINY, HUGE = 1e-290, 1e290
#: outside, dx and dy are scaled by one of these (powers of two: exact) before squaring
SCALE_DOWN, SCALE_UP = 2.0 ** -600, 2.0 ** 600


def frame_of(step: Step) -> tuple[int, int] | None:
    """The (p, q) whose direction the step reads, or None."""
    if step.kind is StepKind.PLACE:
        return (step.points[1], step.points[2]) if step.points[1] >= 0 else None
    if step.kind in (StepKind.SLIDE, StepKind.LINE_LINE):
        return step.points[0], step.points[1]
    if step.kind is StepKind.CIRCLE_LINE:
        return step.points[1], step.points[2]
    return None


def _distance_slot(step: Step, z: int, w: int) -> int:
    """The constant slot of |zw| when ``step`` places z at a constant distance from w."""
    if step.kind is StepKind.DYAD:
        a, c, x = step.points
        if x == z and a == w:
            return step.consts[0]
        if x == z and c == w and step.drive < 0:
            return step.consts[1]
    elif step.kind is StepKind.POLAR:
        _, j, t = step.points
        if t == z and j == w:
            return step.consts[0]
    elif step.kind is StepKind.CIRCLE_LINE:
        a, _, _, x = step.points
        if x == z and a == w:
            return step.consts[0]
    return NORM


def frame_lengths(plan: Plan) -> tuple[Known, ...]:
    """Per step: how its frame's length is known (a constant slot, the ground slots of p and
    q, or ``NORM``; ``NORM`` too for a step without a frame)."""
    by: dict[int, int] = dict.fromkeys(plan.ground_points, -1)  # point -> the step solving it
    slots = {g: (cx, cy) for g, cx, cy in zip(plan.ground_points, plan.ground_consts[::2],
                                              plan.ground_consts[1::2])}
    out: list[Known] = []
    for i, st in enumerate(plan.steps):
        how: Known = NORM
        fr = frame_of(st)
        if fr is not None:
            p, q = fr
            sp, sq = by.get(p), by.get(q)
            if sp == -1 and sq == -1:
                how = (*slots[p], *slots[q])
            elif sp is not None and sq is not None:
                z, w, k = (q, p, sq) if sq > sp else (p, q, sp)
                if k >= 0:
                    how = _distance_slot(plan.steps[k], z, w)
        out.append(how)
        for s in st.solves:
            by.setdefault(s, i)
    return tuple(out)


def unit(dx, dy, length=None):
    """(dx, dy) / |(dx, dy)|: divided by ``|length|`` when given (a constant of the plan),
    else by the overflow-safe norm (numpy arrays, or numbers)."""
    if length is not None:
        L = np.abs(length)
        return dx / L, dy / L
    L2 = dx * dx + dy * dy
    L = np.sqrt(L2)
    bad = np.logical_not((L2 > TINY) & (L2 < HUGE))  # (NaN too)
    if np.any(bad):
        sc = np.where(L2 >= HUGE, SCALE_DOWN, SCALE_UP)
        if np.ndim(L):
            sc = np.broadcast_to(sc, np.shape(L))[bad]
            xs = np.broadcast_to(dx, np.shape(L))[bad] * sc
            ys = np.broadcast_to(dy, np.shape(L))[bad] * sc
            L[bad] = np.sqrt(xs * xs + ys * ys) / sc
        else:
            xs, ys = dx * sc, dy * sc
            L = np.sqrt(xs * xs + ys * ys) / sc
    return dx / L, dy / L


def direction(X: np.ndarray, C: np.ndarray, p: int, q: int, how: Known):
    """The unit vector from p to q of positions ``X`` (n, 2, D, S): (D, S) arrays, or (D, 1)
    columns when both are ground points."""
    if isinstance(how, tuple):
        px, py, qx, qy = how
        return unit(C[:, qx, None] - C[:, px, None], C[:, qy, None] - C[:, py, None])
    dx = X[q, 0] - X[p, 0]
    dy = X[q, 1] - X[p, 1]
    return unit(dx, dy, C[:, how, None] if how >= 0 else None)
