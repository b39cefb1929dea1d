"""Lower a Model to its constraint graph (the paper's §2–§3 conversions).

Vertices are the model's points, plus:

- a ground reference vertex when ground has a single point (so that the frame is fixed);
- one marker per wheel and rolling pair (the paper's p2/p3: a point on the wheel at its radius);
- conceptual vertices: a far joint per slot (its conceptual prismatic joint), an angle joint per
  prismatic (the block keeps its orientation on the guide), a rolling joint per mesh or belt.

Edges are static links (a body of k points gives 2k−3 independent edges: a triangulation, so
that redundancy means something), the center distance of a rolling pair when no body holds both
centers already, dynamic links (one per drive) and conceptual links (three per slot, per
prismatic angle and per rolling pair), which carry no length. Every vertex and edge keeps its
``origin``: the declaration it came from.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from .model import GROUND, DriveKind, Model
from .source import Span

__all__ = ["ConstraintGraph", "Edge", "EdgeKind", "Vertex", "VertexKind", "lower"]


class VertexKind(enum.Enum):
    POINT = "point"  # a declared point
    GROUND_REF = "ground-ref"  # fixes the frame when ground has one point
    MARKER = "marker"  # a point on a wheel at its radius, one per rolling pair
    FAR_JOINT = "far-joint"  # conceptual prismatic joint of a slot (paper §2.4–2.5)
    ANGLE_JOINT = "angle-joint"  # conceptual joint keeping a prismatic block's orientation
    ROLLING_JOINT = "rolling-joint"  # conceptual rolling joint of a mesh or belt (paper §3.3)

    @property
    def conceptual(self) -> bool:
        return self in (VertexKind.FAR_JOINT, VertexKind.ANGLE_JOINT, VertexKind.ROLLING_JOINT)


class EdgeKind(enum.Enum):
    STATIC = "static"  # a fixed distance inside one body
    CENTER = "center"  # the kept center distance of a rolling pair no body holds
    DYNAMIC = "dynamic"  # a drive's distance, set by its law
    CONCEPTUAL = "conceptual"  # one of three links standing for an angle relation


@dataclass(frozen=True, slots=True)
class Vertex:
    id: int
    kind: VertexKind
    name: str
    point: int | None  # index into Model.points for POINT vertices
    x: float | None  # sketch position (None for conceptual vertices)
    y: float | None
    origin: Span


@dataclass(frozen=True, slots=True)
class Edge:
    """An edge; ``owner`` names the declaration (``link crank``, ``drive motor``) it came from;
    ``body`` is the body index for STATIC edges."""

    id: int
    kind: EdgeKind
    u: int
    v: int
    owner: str
    body: int | None
    origin: Span


@dataclass(frozen=True, slots=True)
class ConstraintGraph:
    model: str
    vertices: tuple[Vertex, ...]
    edges: tuple[Edge, ...]
    ground: tuple[int, ...]  # vertices fixed to the frame
    markers: tuple[tuple[int, int], ...]  # per rolling pair: (marker on first, on second)

    def dump(self) -> str:
        """A stable text form (``mechc check --emit graph``)."""
        lines = [f"graph {self.model}: {len(self.vertices)} vertices, {len(self.edges)} edges"]
        for v in self.vertices:
            pos = (f" @ ({_num(v.x)}, {_num(v.y)})" if v.x is not None and v.y is not None
                   else "")
            lines.append(f"  v{v.id} {v.kind.value} {v.name}{pos}")
        for e in self.edges:
            lines.append(f"  e{e.id} {e.kind.value} {self.vertices[e.u].name} -- "
                         f"{self.vertices[e.v].name}  ({e.owner})")
        lines.append("  ground: " + " ".join(self.vertices[g].name for g in self.ground))
        return "\n".join(lines)


def _num(v: float) -> str:
    text = f"{v:.6g}"
    return "0" if text == "-0" else text


def lower(model: Model) -> ConstraintGraph:
    """Build the constraint graph of ``model``."""
    return _Lowering(model).run()


class _Lowering:
    def __init__(self, model: Model):
        self.m = model
        self.vertices: list[Vertex] = []
        self.edges: list[Edge] = []

    def vertex(self, kind: VertexKind, name: str, origin: Span, point: int | None = None,
               x: float | None = None, y: float | None = None) -> int:
        self.vertices.append(Vertex(len(self.vertices), kind, name, point, x, y, origin))
        return len(self.vertices) - 1

    def edge(self, kind: EdgeKind, u: int, v: int, owner: str, origin: Span,
             body: int | None = None) -> None:
        self.edges.append(Edge(len(self.edges), kind, u, v, owner, body, origin))

    def run(self) -> ConstraintGraph:
        m = self.m
        for i, pt in enumerate(m.points):
            self.vertex(VertexKind.POINT, pt.name, pt.origin, i, pt.x, pt.y)
        body_vertices = [list(b.points) for b in m.bodies]
        ground = body_vertices[GROUND]
        if len(ground) == 1:
            g0 = m.points[ground[0]]
            ground.append(self.vertex(VertexKind.GROUND_REF, "ground-ref", m.bodies[0].origin,
                                      None, g0.x + 1.0, g0.y))
        # markers: one per wheel per rolling pair, on the wheel's body at its radius
        markers: list[tuple[int, int]] = []
        for n, pair in enumerate(m.pairs):
            ids: list[int] = []
            for w_index, other in ((pair.first, pair.second), (pair.second, pair.first)):
                w = m.wheels[w_index]
                c = m.points[w.center]
                o = m.points[m.wheels[other].center]
                dist = math.hypot(o.x - c.x, o.y - c.y) or 1.0
                x = c.x + w.radius * (o.x - c.x) / dist
                y = c.y + w.radius * (o.y - c.y) / dist
                v = self.vertex(VertexKind.MARKER, f"{w.name}.m{n}", w.origin, None, x, y)
                body_vertices[w.body].append(v)
                ids.append(v)
            markers.append((ids[0], ids[1]))  # (marker on first, on second)
        # static links: a triangulation of each body
        for b, verts in enumerate(body_vertices):
            body = m.bodies[b]
            owner = "ground" if b == GROUND else f"{body.kind.value} {body.name}"
            for k, v in enumerate(verts[1:], start=1):
                self.edge(EdgeKind.STATIC, verts[0], v, owner, body.origin, b)
                if k >= 2:
                    self.edge(EdgeKind.STATIC, verts[1], v, owner, body.origin, b)
        # slots and prismatic joints
        for s in m.slots:
            what = "prismatic" if s.is_prismatic else "slot"
            f = self.vertex(VertexKind.FAR_JOINT, f"{s.name}.far", s.origin)
            for p in (s.start, s.end, s.carried):
                self.edge(EdgeKind.CONCEPTUAL, f, p, f"{what} {s.name}", s.origin)
            if s.block is not None:  # prismatic: the block keeps its angle to the guide
                block = [p for p in m.bodies[s.block].points if p != s.carried]
                if block:
                    a = self.vertex(VertexKind.ANGLE_JOINT, f"{s.name}.angle", s.origin)
                    for p in (s.start, s.carried, block[0]):
                        self.edge(EdgeKind.CONCEPTUAL, a, p, f"{what} {s.name}", s.origin)
        # rolling pairs: the four-point model
        for n, pair in enumerate(m.pairs):
            wa, wb = m.wheels[pair.first], m.wheels[pair.second]
            what = "mesh" if pair.kind.is_mesh else "belt"
            owner = f"{what} {wa.name}-{wb.name}"
            if not any(wa.center in body.points and wb.center in body.points
                       for body in m.bodies):
                self.edge(EdgeKind.CENTER, wa.center, wb.center, owner, pair.origin)
            r = self.vertex(VertexKind.ROLLING_JOINT, f"{wa.name}-{wb.name}.roll", pair.origin)
            p2, p3 = markers[n]
            for v in (wa.center, p2, p3):
                self.edge(EdgeKind.CONCEPTUAL, r, v, owner, pair.origin)
        # drives: dynamic links
        for d in m.drives:
            i, j, k = d.points
            owner = f"drive {d.name}"
            if d.kind is DriveKind.ROTARY:
                if i < 0:  # from ground: the reference ray is ground's +x axis
                    i = next(g for g in ground if g != j)
                self.edge(EdgeKind.DYNAMIC, i, k, owner, d.origin)
            elif d.kind is DriveKind.LINEAR_SLOT:
                self.edge(EdgeKind.DYNAMIC, i, j, owner, d.origin)
            else:
                self.edge(EdgeKind.DYNAMIC, i, j, owner, d.origin)
        return ConstraintGraph(m.name, tuple(self.vertices), tuple(self.edges), tuple(ground),
                               tuple(markers))

