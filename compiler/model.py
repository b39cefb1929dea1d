"""The semantic model of one mechanism: what ``resolve`` produces and later stages consume.

Everything here is evaluated: positions are numbers in the mechanism's length unit, angles are in
radians, times in seconds, and every reference is an index. Each element keeps ``origin``, the
span of the declaration it came from, for diagnostics in later stages.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from .law import DriveLaw
from .measure_tree import MeasureDef
from .source import Span
from .units import Dim

__all__ = [
    "GROUND",
    "Body",
    "BodyKind",
    "Drive",
    "DriveKind",
    "Model",
    "Pair",
    "PairKind",
    "ParamValue",
    "PartUse",
    "Point",
    "PointKind",
    "Slot",
    "Wheel",
]

#: Index of the ground body in :attr:`Model.bodies` (always present, possibly with no points).
GROUND = 0


class PointKind(enum.Enum):
    GROUND = "ground"
    JOINT = "joint"
    TRACER = "point"


class BodyKind(enum.Enum):
    GROUND = "ground"
    LINK = "link"
    WHEEL = "wheel"


class PairKind(enum.IntEnum):
    """A rolling pair; the values are the ``kind`` column of the result file's ``W``."""

    EXTERNAL = 0  # mesh, wheels turn in opposite directions
    INTERNAL = 1  # mesh of a pinion inside a ring
    OPEN = 2  # belt, same direction
    CROSSED = 3  # crossed belt, opposite directions

    @property
    def is_mesh(self) -> bool:
        return self in (PairKind.EXTERNAL, PairKind.INTERNAL)


class DriveKind(enum.IntEnum):
    """The ``kind`` column of the result file's ``I``."""

    ROTARY = 0
    LINEAR_SLOT = 1
    LINEAR_BETWEEN = 2


@dataclass(frozen=True, slots=True)
class Point:
    name: str
    kind: PointKind
    x: float
    y: float
    origin: Span


@dataclass(frozen=True, slots=True)
class Body:
    """A rigid body: ground, a link, or a wheel that pivots on its own."""

    name: str
    kind: BodyKind
    points: tuple[int, ...]
    origin: Span


@dataclass(frozen=True, slots=True)
class Wheel:
    """A wheel (gear or pulley). ``body`` is its own body or the body it is fixed ``on``."""

    name: str
    center: int
    radius: float
    body: int
    own_body: bool
    teeth: int | None
    module: float | None
    origin: Span


@dataclass(frozen=True, slots=True)
class Slot:
    """A pin in a slot, or (with ``block`` set) a prismatic joint.

    ``carried`` slides on the line ``start``→``end`` of ``body``; for a prismatic it is the point
    S of the sliding body ``block``.
    """

    name: str
    body: int
    start: int
    end: int
    carried: int
    block: int | None
    origin: Span
    #: where each part is named: (body, start, end, carried point, block)
    spans: tuple[Span, ...] = ()

    def span_of(self, part: str) -> Span:
        names = ("body", "start", "end", "carried", "block")
        return self.spans[names.index(part)] if self.spans else self.origin

    @property
    def is_prismatic(self) -> bool:
        return self.block is not None


@dataclass(frozen=True, slots=True)
class Pair:
    """A mesh or belt between two wheels (indices into :attr:`Model.wheels`)."""

    kind: PairKind
    first: int
    second: int
    origin: Span


@dataclass(frozen=True, slots=True)
class Drive:
    """An input. For ROTARY, ``points`` is ``(i, j, k)``: the angle at j from ray j→i (i = -1:
    the +x axis of ground) to ray j→k. For LINEAR_SLOT it is the slot's (start, carried, end)
    and ``slot`` is set; for LINEAR_BETWEEN it is ``(p, q, -1)``."""

    name: str
    kind: DriveKind
    points: tuple[int, int, int]
    reference: int  # body index; for linear drives, the slot's body or the first point's body
    driven: int  # body index
    slot: int | None
    law: DriveLaw
    origin: Span


@dataclass(frozen=True, slots=True)
class ParamValue:
    name: str
    value: float
    dim: str  # the quantity in words, e.g. "a length"
    low: float | None
    high: float | None
    origin: Span
    #: the quantity as exponents (length, angle, time); None where it was not recorded
    dimension: Dim | None = None


@dataclass(frozen=True, slots=True)
class PartUse:
    """A `use` whose names (``prefix`` + name) are in the model, for pointing diagnostics about
    them to the use as well as into the part."""

    prefix: str  # "leg." (nested uses: "leg.knee.")
    use: Span  # the use's name, where it is written
    label: str  # "`leg` uses `jansen_leg` here"
    note: str  # "in part `jansen_leg` (std/jansen.mech:12) used at walker.mech:30:5"


@dataclass(frozen=True, slots=True)
class Model:
    """One mechanism, resolved and evaluated."""

    name: str
    unit: str
    points: tuple[Point, ...]
    bodies: tuple[Body, ...]
    wheels: tuple[Wheel, ...]
    slots: tuple[Slot, ...]
    pairs: tuple[Pair, ...]
    drives: tuple[Drive, ...]
    traced: tuple[int, ...]
    params: tuple[ParamValue, ...]
    duration: float
    steps: int
    path: str
    origin: Span
    parts: tuple[PartUse, ...] = ()
    #: the params of the parts it uses, named under the use (`front.a`, nested `leg.knee.r`),
    #: their values and ranges in this mechanism's units (for the API's Mechanism.params and
    #: batches that set a part's param)
    part_params: tuple[ParamValue, ...] = ()
    #: the `measure`s, lowered to plain data (compiler/measures.py); a part's are not copied
    measures: tuple[MeasureDef, ...] = ()

    def point_index(self, name: str) -> int:
        for i, p in enumerate(self.points):
            if p.name == name:
                return i
        raise KeyError(name)

    def bodies_of(self, point: int) -> tuple[int, ...]:
        """Indices of the bodies that hold ``point``."""
        return tuple(b for b, body in enumerate(self.bodies) if point in body.points)

    @property
    def moving_bodies(self) -> int:
        return len(self.bodies) - 1

    def revolute_joints(self) -> int:
        """Revolute joints counted as Grübler does: a point on k bodies is k-1 joints."""
        held = {p for body in self.bodies for p in body.points}
        return sum(len(body.points) for body in self.bodies) - len(held)

    def summary(self) -> str:
        """Bodies and joints in one line, e.g. `3 moving bodies + ground, 4 joints
        (4 revolute)`."""
        meshes = sum(1 for p in self.pairs if p.kind.is_mesh)
        slots = sum(1 for s in self.slots if not s.is_prismatic)
        kinds = [(self.revolute_joints(), "revolute", "revolute"), (slots, "slot", "slots"),
                 (len(self.slots) - slots, "prismatic", "prismatic"),
                 (meshes, "mesh", "meshes"), (len(self.pairs) - meshes, "belt", "belts")]
        total = sum(k for k, _, _ in kinds)
        parts = ", ".join(f"{k} {one if k == 1 else many}" for k, one, many in kinds if k)
        return (f"{_count(self.moving_bodies, 'moving body', 'moving bodies')} + ground, "
                f"{_count(total, 'joint', 'joints')}" + (f" ({parts})" if parts else ""))


def _count(n: int, one: str, many: str) -> str:
    return f"{n} {one if n == 1 else many}"
