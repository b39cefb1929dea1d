"""What the planner knows while it searches: the bookkeeping shared by every step finder.

This module owns :class:`PlannerState`, the planner's state for one Model (which points are
known, which bodies have a frame or an angle state, which drives, pairs and slots are done, which
bodies to look at again) and its helpers (the sketch's positions, distances, radii and drive
initials, read from the Model or, for many designs at once, from a :class:`Geometry`; the frame
of a body; adding a step), and the plan's constant table as it fills (``_Consts``). It finds no
step itself: the closed forms are ``compiler/closed_forms.py``, the numeric blocks
``compiler/numeric_blocks.py`` and the order in which they are tried ``compiler/plan.py``.
"""

from __future__ import annotations

import heapq
import itertools
import math
from dataclasses import dataclass
from typing import TypeAlias

import numpy as np

from .checks import sketch_extent, sketch_scale
from .model import GROUND, DriveKind, Model
from .steps import Step

__all__ = ["Agenda", "Geometry", "PlannerState", "Value"]

#: a number of one design's sketch, or an array of it over the designs of a Geometry
Value: TypeAlias = float | np.ndarray


def _angle(dx: Value, dy: Value) -> Value:
    return np.arctan2(dy, dx)


def _sign(x: Value) -> np.ndarray:
    """+1 where x >= 0, else -1 (per design when x is an array)."""
    return np.where(np.asarray(x) >= 0, 1.0, -1.0)


@dataclass(frozen=True)
class Geometry:
    """The sketch of many designs of one topology: (D, n, 2) positions, (D, wheels) radii and
    (D, drives) sketched drive values. The planner computes a plan's constants from it."""

    xy: np.ndarray
    radii: np.ndarray
    initials: np.ndarray


class _Consts:
    """The plan's constant table, filled from one model's sketch (or from a Geometry of many
    designs: then each value is an array over the designs)."""

    def __init__(self) -> None:
        self.values: list[Value] = []
        self.names: list[str] = []

    def add(self, value: Value, name: str) -> int:
        array = np.asarray(value, dtype=float)
        self.values.append(float(array) if array.ndim == 0 else array)
        self.names.append(name)
        return len(self.values) - 1



class _Queue:
    """A set of item indices taken smallest first (a heap beside a set): adding is O(log n),
    and only the items a finder is asked about are ever taken out."""

    def __init__(self, items) -> None:
        self.heap = sorted(set(items))
        self.members = set(self.heap)

    def add(self, items) -> None:
        for x in items:
            if x not in self.members:
                self.members.add(x)
                heapq.heappush(self.heap, x)

    def first(self, finder) -> bool:
        """Ask ``finder`` about the items in index order until one says yes; those that said
        no leave the queue (the one that said yes stays, and those after it)."""
        while self.heap:
            x = self.heap[0]
            if finder(x):
                return True
            heapq.heappop(self.heap)
            self.members.discard(x)
        return False


class Agenda:
    """Which drives and points the step finders must look at again, so that planning stays
    linear in the size of the mechanism: a finder that said no about an item is asked again
    only when something that item reads has changed (a point of it became known, a body through
    it was touched). The greedy loop asks the pending items in index order and stops at the
    first yes, so the plan is the one a full rescan in index order finds.

    ``drives``: a drive is pending when one of its points became known. ``points`` (for DYAD)
    and ``on_line`` (for CIRCLE_LINE): a point is pending when a body holding it was touched,
    when the other end of a `linear between` drive on it became known, or when an end of a
    slot whose line it may sit on became known."""

    def __init__(self, model: Model, holders: list[list[int]]):
        self.drives = _Queue(range(len(model.drives)))
        self.points = _Queue(range(len(model.points)))  # for DYAD
        self.on_line = _Queue(range(len(model.points)))  # for CIRCLE_LINE
        self.body_points = [body.points for body in model.bodies]
        self.drives_at: dict[int, list[int]] = {}  # point -> drives that read it
        for k, d in enumerate(model.drives):
            for p in set(d.points):
                if p >= 0:
                    self.drives_at.setdefault(p, []).append(k)
        self.points_at: dict[int, set[int]] = {}  # point -> points whose finders read it
        for d in model.drives:
            if d.kind is DriveKind.LINEAR_BETWEEN:
                a, b = d.points[:2]
                self.points_at.setdefault(a, set()).add(b)
                self.points_at.setdefault(b, set()).add(a)
        for s in model.slots:
            on_line = model.bodies[s.block].points if s.block is not None else (s.carried,)
            for end in (s.start, s.end):
                self.points_at.setdefault(end, set()).update(on_line)

    def point_known(self, p: int) -> None:
        self.drives.add(self.drives_at.get(p, ()))
        self.points.add(self.points_at.get(p, ()))
        self.on_line.add(self.points_at.get(p, ()))

    def body_touched(self, b: int) -> None:
        self.points.add(self.body_points[b])
        self.on_line.add(self.body_points[b])


class PlannerState:
    """The planner's state for one Model (and, optionally, the Geometry of many designs)."""

    def __init__(self, model: Model, geometry: Geometry | None = None):
        self.m = model
        self.geo = geometry
        self.c = _Consts()
        #: below this distance two sketched points are one place: 10⁻⁹ of the mechanism's
        #: extent (not of the length unit: a sketch 10⁻¹¹ units across plans as one of 1;
        #: nor of its distance from the origin), never below the rounding of its coordinates
        extent, far = sketch_extent(model), sketch_scale(model)
        self.same_place = max(1e-9 * extent, 16 * 2.0 ** -52 * far) if extent > 0 \
            else 1e-9 * far
        self.steps: list[Step] = []
        self.known: set[int] = set(model.bodies[GROUND].points)
        self.frame: dict[int, tuple[int, int, int]] = {}  # body -> (anchor, dir from, dir to)
        # the bodies holding each point, in body order: one pass over the bodies' points
        self.holders: list[list[int]] = [[] for _ in model.points]
        for b, body in enumerate(model.bodies):
            for p in body.points:
                if not self.holders[p] or self.holders[p][-1] != b:
                    self.holders[p].append(b)
        self.oriented: dict[int, tuple[int, int]] = {}  # body -> direction (p, q) it keeps
        self.done_drives: set[int] = set()
        # bodies whose orientation is computed by a ROLL step (the runtime's angle state)
        self.angle_known: set[int] = {GROUND}
        self.done_pairs: set[int] = set()
        self.touched: set[int] = set(range(len(model.bodies)))
        # point -> the `linear between` drives on it, in drive order
        self.between: dict[int, list[int]] = {}
        for k, d in enumerate(model.drives):
            if d.kind is DriveKind.LINEAR_BETWEEN:
                for p in dict.fromkeys(d.points[:2]):
                    self.between.setdefault(p, []).append(k)
        # work queues (see ``Agenda``): the drives and the points whose step finders must be
        # asked again, because something they read changed since they last said no
        self.agenda = Agenda(model, self.holders)
        self.done_slots: set[int] = set()
        for s in model.slots:
            if s.block is not None:  # a prismatic block keeps its guide's direction
                self.oriented.setdefault(s.block, (s.start, s.end))
        # guide point -> the blocks that keep their orientation from it
        self.oriented_by: dict[int, list[int]] = {}
        for block, (p, q) in self.oriented.items():
            for g in {p, q}:
                self.oriented_by.setdefault(g, []).append(block)
        self.ground_consts: list[int] = []
        for g in model.bodies[GROUND].points:
            x, y = self.xy(g)
            self.ground_consts += [self.c.add(x, f"{self.name(g)}.x"),
                                   self.c.add(y, f"{self.name(g)}.y")]

    # -- geometry helpers

    def xy(self, i: int) -> tuple[Value, Value]:
        """A point's sketch position: numbers, or arrays over the designs of a Geometry."""
        if self.geo is not None:
            return self.geo.xy[:, i, 0], self.geo.xy[:, i, 1]
        p = self.m.points[i]
        return p.x, p.y

    def dist(self, a: int, b: int) -> float:
        """The distance in the model's own sketch: topology decisions are taken from it."""
        p, q = self.m.points[a], self.m.points[b]
        return math.hypot(q.x - p.x, q.y - p.y)

    def radius(self, w: int) -> Value:
        return self.m.wheels[w].radius if self.geo is None else self.geo.radii[:, w]

    def initial(self, k: int) -> Value:
        return self.m.drives[k].law.initial if self.geo is None else self.geo.initials[:, k]

    def name(self, i: int) -> str:
        return self.m.points[i].name

    def bname(self, b: int) -> str:
        return self.m.bodies[b].name

    # -- frames

    def frame_of(self, b: int) -> tuple[int, int, int] | None:
        """(anchor, p, q): a known anchor point and a known direction p->q fixed to body b."""
        if b in self.frame:
            return self.frame[b]
        pts = [p for p in self.m.bodies[b].points if p in self.known]
        for a, c in itertools.combinations(pts, 2):
            if self.dist(a, c) > self.same_place:
                self.frame[b] = (a, a, c)
                return self.frame[b]
        if pts and b in self.oriented:
            p, q = self.oriented[b]
            if p in self.known and q in self.known:
                self.frame[b] = (pts[0], p, q)
                return self.frame[b]
        if pts and b in self.angle_known and b != GROUND:
            self.frame[b] = (pts[0], -1, -1)  # turned by the body's angle state
            return self.frame[b]
        return None

    def has_angle(self, b: int) -> bool:
        if b in self.angle_known:
            return True
        fr = self.frame_of(b)
        return fr is not None and fr[1] >= 0

    # -- steps

    def add(self, step: Step) -> None:
        self.steps.append(step)
        self.known.update(step.solves)
        # a body can become placeable only when one of its points (or of the guide it keeps
        # its orientation from) has just become known
        for p in step.solves:
            self.touch(*self.holders[p])
            self.agenda.point_known(p)
            for block in self.oriented_by.get(p, ()):
                self.touch(block)

    def touch(self, *bodies: int) -> None:
        """Something about these bodies changed (a point became known, a frame or an angle):
        look at them, and at the points they hold, again."""
        self.touched.update(bodies)
        for b in bodies:
            self.agenda.body_touched(b)
