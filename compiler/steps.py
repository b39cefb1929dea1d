"""The solving plan as plain data: what a runtime needs to execute a plan read from JSON.

This module owns the step and equation kinds (:class:`StepKind`, :class:`EqKind` and the rows
each equation contributes, ``EQ_ROWS``), one step (:class:`Step`) and one equation of a numeric
block (:class:`Equation`), the :class:`Plan` itself with its JSON round trip (``SCHEMA_VERSION``)
and its text form (``describe``), and :class:`PlanError`. Everything here is enums, integer
index tuples and floats; it imports nothing of mechc but the drive laws (``compiler/law.py``)
and the measures' trees (``compiler/measure_tree.py``),
so ``runtime/execute.py`` can run a plan without the Model, the parser or the planner. How a
plan is found from a Model is ``compiler/plan.py``'s business, not this module's.
"""

from __future__ import annotations

import enum
import json
from dataclasses import dataclass, field

from .law import DriveLaw, json_room
from .measure_tree import MeasureDef

__all__ = ["EQ_ROWS", "SCHEMA_VERSION", "EqKind", "Equation", "Plan", "PlanError", "Step",
           "StepKind"]

#: 2: the ROLL and SLOT_TURN step kinds; 3: EPICYCLIC and LINE_LINE; 4: CLUSTER, CLUSTER_LINE;
#: 5: the measures
SCHEMA_VERSION = 5


class PlanError(Exception):
    """The model cannot be planned (it is not well constrained, or uses what is not built)."""


class StepKind(enum.Enum):
    PLACE = "place"
    POLAR = "polar"
    SLIDE = "slide"
    DYAD = "dyad"
    CIRCLE_LINE = "circle-line"
    ROLL = "roll"
    EPICYCLIC = "epicyclic"
    SLOT_TURN = "slot-turn"
    LINE_LINE = "line-line"
    #: bodies whose angles differ by drive-dependent amounts turn as one frame about a known
    #: point O, and a point Q of it is a dyad from O and a known point E (compiler/angle_clusters
    #: .py documents its points and constants; runtime/clusters.py executes it)
    CLUSTER = "cluster"
    #: the same frame, a point of it on a known slot's line (circle–line)
    CLUSTER_LINE = "cluster-line"
    NUMERIC = "numeric"


class EqKind(enum.Enum):
    """Equations of a numeric block, over body poses (x, y, θ) relative to the sketch."""

    PIN = "pin"  # a point of two bodies (or of a body and a known place) coincides: 2 rows
    ON_LINE = "on-line"  # a point lies on a slot line: 1 row
    ANGLE = "angle"  # θ_a − θ_b = const (prismatic): 1 row
    ROTARY = "rotary"  # θ_driven − θ_reference = law − initial: 1 row
    ALONG = "along"  # signed distance along a slot = law: 1 row
    LENGTH = "length"  # distance between two points = law: 1 row
    ROLLING = "rolling"  # r1·(θ1 − φ) ± r2·(θ2 − φ) = its sketched value: 1 row
    DISTANCE = "distance"  # a rolling pair's kept center distance: 1 row


#: rows each equation kind contributes
EQ_ROWS = {EqKind.PIN: 2, EqKind.ON_LINE: 1, EqKind.ANGLE: 1, EqKind.ROTARY: 1,
           EqKind.ALONG: 1, EqKind.LENGTH: 1, EqKind.ROLLING: 1, EqKind.DISTANCE: 1}


@dataclass(frozen=True, slots=True)
class Equation:
    """One constraint inside a numeric block.

    ``refs`` are (body, point) pairs: body -1 means "the point's known position". Their meaning
    per kind: PIN (p on body a, p on body b); ON_LINE (carried, line start, line end); ANGLE and
    ROTARY (body a, body b) with refs of known points giving a known body's direction;
    ALONG (start, carried, end); LENGTH (p, q). ``drive`` indexes the model's drives.
    """

    kind: EqKind
    refs: tuple[tuple[int, int], ...]
    bodies: tuple[int, ...]  # the unknown bodies it involves (indices into the step's bodies)
    drive: int = -1
    angle_bodies: tuple[int, ...] = ()  # model body indices whose θ enters (ANGLE, ROTARY)


@dataclass(frozen=True, slots=True)
class Step:
    """One step of the plan.

    ``points`` are point indices: for closed forms the inputs then the outputs, as each
    kernel in ``runtime/execute.py`` reads them; ``solves`` the points it determines; ``consts``
    slots
    into the plan's constant table; ``drive`` a drive index (or -1).
    """

    kind: StepKind
    solves: tuple[int, ...]
    points: tuple[int, ...]
    consts: tuple[int, ...]
    drive: int = -1
    bodies: tuple[int, ...] = ()  # NUMERIC: the bodies it solves; PLACE: the body placed
    equations: tuple[Equation, ...] = ()
    note: str = ""  # how the step was found, in words (for `mechc plan`)


@dataclass(frozen=True)
class Plan:
    schema: int
    mechanism: str
    point_names: tuple[str, ...]
    body_names: tuple[str, ...]
    drive_names: tuple[str, ...]
    laws: tuple[DriveLaw, ...]
    steps: tuple[Step, ...]
    constants: tuple[float, ...]
    const_names: tuple[str, ...] = field(default=())
    ground_points: tuple[int, ...] = ()
    ground_consts: tuple[int, ...] = ()  # (x, y) slots of each ground point
    body_points: tuple[tuple[int, ...], ...] = ()
    length_unit: str = "mm"
    #: the mechanism's `measure`s (compiler/measure_tree.py), evaluated by runtime/measures.py
    measures: tuple[MeasureDef, ...] = ()

    @property
    def n_points(self) -> int:
        return len(self.point_names)

    def to_json(self) -> str:
        def step(s: Step) -> dict:
            return {"kind": s.kind.value, "solves": list(s.solves), "points": list(s.points),
                    "consts": list(s.consts), "drive": s.drive, "bodies": list(s.bodies),
                    "note": s.note,
                    "equations": [{"kind": e.kind.value, "refs": [list(r) for r in e.refs],
                                   "bodies": list(e.bodies), "drive": e.drive,
                                   "angle_bodies": list(e.angle_bodies)}
                                  for e in s.equations]}
        data = {
            "schema": self.schema, "mechanism": self.mechanism,
            "point_names": list(self.point_names), "body_names": list(self.body_names),
            "drive_names": list(self.drive_names), "laws": [law.to_json() for law in self.laws],
            "steps": [step(s) for s in self.steps], "constants": list(self.constants),
            "const_names": list(self.const_names), "ground_points": list(self.ground_points),
            "ground_consts": list(self.ground_consts),
            "body_points": [list(b) for b in self.body_points],
            "length_unit": self.length_unit,
            "measures": [m.to_json() for m in self.measures]}
        with json_room():  # a law nests as deep as its expression (MAX_LAW_DEPTH)
            return json.dumps(data, indent=1)

    @staticmethod
    def from_json(text: str) -> Plan:
        with json_room():
            data = json.loads(text)
        if data.get("schema") != SCHEMA_VERSION:
            raise PlanError(f"plan schema {data.get('schema')} is not {SCHEMA_VERSION}")

        def step(d: dict) -> Step:
            eqs = tuple(Equation(EqKind(e["kind"]), tuple(tuple(r) for r in e["refs"]),
                                 tuple(e["bodies"]), e["drive"], tuple(e["angle_bodies"]))
                        for e in d["equations"])
            return Step(StepKind(d["kind"]), tuple(d["solves"]), tuple(d["points"]),
                        tuple(d["consts"]), d["drive"], tuple(d["bodies"]), eqs, d["note"])
        return Plan(data["schema"], data["mechanism"], tuple(data["point_names"]),
                    tuple(data["body_names"]), tuple(data["drive_names"]),
                    tuple(DriveLaw.from_json(x) for x in data["laws"]),
                    tuple(step(s) for s in data["steps"]), tuple(data["constants"]),
                    tuple(data["const_names"]), tuple(data["ground_points"]),
                    tuple(data["ground_consts"]), tuple(tuple(b) for b in data["body_points"]),
                    data["length_unit"],
                    tuple(MeasureDef.from_json(m) for m in data.get("measures", [])))

    def describe(self) -> str:
        """The solving path in the user's names (``mechc plan``)."""
        P = self.point_names
        lines = [f"solving path of `{self.mechanism}`: {len(self.steps)} steps"]
        for n, s in enumerate(self.steps, 1):
            what = ", ".join(P[i] for i in s.solves) or (
                f"∠{self.body_names[s.bodies[2]]}, ∠{self.body_names[s.bodies[3]]}"
                if s.kind is StepKind.EPICYCLIC else f"∠{self.body_names[s.bodies[1]]}")
            if s.kind is StepKind.NUMERIC:
                unknowns = 3 * len(s.bodies)
                bodies = "body" if len(s.bodies) == 1 else "bodies"
                how = (f"numeric block of {unknowns} unknowns ({len(s.bodies)} {bodies}: "
                       + ", ".join(f"`{self.body_names[b]}`" for b in s.bodies) + ")")
            else:
                how = "closed form"
            lines.append(f"  {n:>2}. {what:<16} {s.note}  [{how}]")
        return "\n".join(lines)
