"""The abstract syntax tree of a `.mech` file.

Every node is a frozen dataclass with tuple children and a required ``span`` (see
``source.Span``). The tree is exactly what was written: no names are resolved and no values are
evaluated here (that is ``resolve``'s job).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

from .source import Span

__all__ = [
    "Attr",
    "Binary",
    "Call",
    "DriveDecl",
    "Expr",
    "Ident",
    "Import",
    "Intersect",
    "LinearBetweenForm",
    "LinearOnForm",
    "LinkDecl",
    "ListExpr",
    "MeasureDecl",
    "Mechanism",
    "Module",
    "Name",
    "Number",
    "PairDecl",
    "Param",
    "Pick",
    "PointDecl",
    "PrismaticDecl",
    "RotaryForm",
    "Schedule",
    "SimItem",
    "SimulateDecl",
    "SlotDecl",
    "Stmt",
    "TraceDecl",
    "Unary",
    "Units",
    "UseArg",
    "UseDecl",
    "Vector",
    "WheelDecl",
    "iter_exprs",
]


@dataclass(frozen=True, slots=True)
class Ident:
    """A name as written, with its place."""

    name: str
    span: Span


# ---- expressions -------------------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class Number:
    """A numeric literal; ``unit`` is the suffix as written (``"deg/s"``) or None."""

    value: float
    unit: str | None
    text: str
    span: Span


@dataclass(frozen=True, slots=True)
class Name:
    """A name read as a value: a param, a point, `t`, `pi`, `initial`."""

    name: str
    span: Span


@dataclass(frozen=True, slots=True)
class Attr:
    """``base.attr`` (``P.x``)."""

    base: Expr
    attr: Ident
    span: Span


@dataclass(frozen=True, slots=True)
class Unary:
    """`-x` or `+x`."""

    op: str  # "-" or "+"
    operand: Expr
    span: Span


@dataclass(frozen=True, slots=True)
class Binary:
    """`a op b` for one of `+ - * / ^`."""

    op: str  # one of + - * / ^
    left: Expr
    right: Expr
    op_span: Span
    span: Span


@dataclass(frozen=True, slots=True)
class Vector:
    """`(x, y)`."""

    x: Expr
    y: Expr
    span: Span


@dataclass(frozen=True, slots=True)
class ListExpr:
    """`[a, b, ...]`, the tables of `interp`."""

    items: tuple[Expr, ...]
    span: Span


@dataclass(frozen=True, slots=True)
class Call:
    """A call of a built-in function: `sqrt(x)`, `polar(r, a)`, `circle(C, r)`."""

    func: Ident
    args: tuple[Expr, ...]
    span: Span


@dataclass(frozen=True, slots=True)
class Pick:
    """How an intersection chooses between its two solutions."""

    kind: str  # "left", "right" or "near"
    near: Expr | None
    span: Span


@dataclass(frozen=True, slots=True)
class Intersect:
    """`intersect(first, second[, pick])`."""

    first: Expr
    second: Expr
    pick: Pick | None
    span: Span


Expr = Number | Name | Attr | Unary | Binary | Vector | ListExpr | Call | Intersect


# ---- statements --------------------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class Import:
    """`import "path"`."""

    path: str
    path_span: Span
    span: Span


@dataclass(frozen=True, slots=True)
class Param:
    """`param NAME = VALUE [in LOW .. HIGH]`."""

    name: Ident
    value: Expr
    low: Expr | None
    high: Expr | None
    span: Span


@dataclass(frozen=True, slots=True)
class Units:
    """`units mm` (the mechanism's length unit)."""

    unit: Ident
    span: Span


@dataclass(frozen=True, slots=True)
class PointDecl:
    """`ground|joint|point NAME = VEC`."""

    kind: str  # "ground", "joint" or "point"
    name: Ident
    value: Expr
    span: Span


@dataclass(frozen=True, slots=True)
class LinkDecl:
    """`link NAME = [P1, P2, ...]`."""

    name: Ident
    points: tuple[Ident, ...]
    list_span: Span
    span: Span


@dataclass(frozen=True, slots=True)
class WheelDecl:
    """`wheel NAME center C (radius R | teeth Z module M) [on BODY] [carries [...]]`."""

    name: Ident
    center: Ident
    radius: Expr | None
    teeth: Expr | None
    module: Expr | None
    on: tuple[Ident, ...]  # more than one is an error, reported by resolve
    carries: tuple[tuple[Ident, ...], ...]
    span: Span


@dataclass(frozen=True, slots=True)
class SlotDecl:
    """`slot NAME on BODY from P to Q carries S`."""

    name: Ident
    body: Ident
    start: Ident
    end: Ident
    carried: Ident
    span: Span


@dataclass(frozen=True, slots=True)
class PrismaticDecl:
    """`prismatic NAME on BODY from P to Q carries BLOCK at S`."""

    name: Ident
    guide: Ident
    start: Ident
    end: Ident
    block: Ident
    at: Ident
    span: Span


@dataclass(frozen=True, slots=True)
class PairDecl:
    """``mesh A with B [external|internal]`` or ``belt A with B [open|crossed]``."""

    what: str  # "mesh" or "belt"
    first: Ident
    second: Ident
    kind: Ident | None
    span: Span


@dataclass(frozen=True, slots=True)
class RotaryForm:
    """The `rotary at J from I to K` form of a drive."""

    at: Ident
    reference: Ident  # the name `ground` when written `from ground`
    to: Ident
    span: Span


@dataclass(frozen=True, slots=True)
class LinearOnForm:
    """The `linear on SLOT` form of a drive."""

    slot: Ident
    span: Span


@dataclass(frozen=True, slots=True)
class LinearBetweenForm:
    """The `linear between P and Q` form of a drive."""

    first: Ident
    second: Ident
    span: Span


@dataclass(frozen=True, slots=True)
class Schedule:
    """A drive's schedule: `speed EXPR` or `angle|offset|length = EXPR`."""

    kind: str  # "speed", "angle", "offset" or "length"
    value: Expr
    span: Span


@dataclass(frozen=True, slots=True)
class DriveDecl:
    """`drive NAME FORM { SCHEDULE }`."""

    name: Ident
    form: RotaryForm | LinearOnForm | LinearBetweenForm
    schedule: Schedule
    span: Span


@dataclass(frozen=True, slots=True)
class TraceDecl:
    """`trace P, Q, ...`."""

    points: tuple[Ident, ...]
    span: Span


@dataclass(frozen=True, slots=True)
class MeasureDecl:
    """`measure NAME = EXPR`: a quantity evaluated at every sample over the simulated pose."""

    name: Ident
    value: Expr
    span: Span


@dataclass(frozen=True, slots=True)
class SimItem:
    """One item of `simulate { ... }`: `duration EXPR` or `steps EXPR`."""

    key: str  # "duration" or "steps"
    value: Expr
    span: Span


@dataclass(frozen=True, slots=True)
class SimulateDecl:
    """`simulate { duration EXPR  steps EXPR }`."""

    items: tuple[SimItem, ...]
    span: Span


@dataclass(frozen=True, slots=True)
class UseArg:
    """``NAME = EXPR`` in a use: a param of the part set to a value, or a point of the part bound
    to an outer point (which one is decided by the part's declaration of NAME)."""

    name: Ident
    value: Expr
    span: Span


@dataclass(frozen=True, slots=True)
class UseDecl:
    """``use NAME = PART(ARGS) [at VEC] [rotate ANGLE] [mirror]``: a copy of mechanism PART."""

    name: Ident
    part: Ident
    args: tuple[UseArg, ...]
    at: Expr | None
    rotate: Expr | None
    mirror: bool
    span: Span
    #: placement options written again: (word, where again, where first); the first counts
    repeated: tuple[tuple[str, Span, Span], ...] = ()


Stmt = (Param | Units | PointDecl | LinkDecl | WheelDecl | SlotDecl | PrismaticDecl | PairDecl
        | DriveDecl | TraceDecl | MeasureDecl | SimulateDecl | UseDecl)


@dataclass(frozen=True, slots=True)
class Mechanism:
    """`mechanism NAME { STATEMENTS }`."""

    name: Ident
    body: tuple[Stmt, ...]
    span: Span


@dataclass(frozen=True, slots=True)
class Module:
    """One parsed file."""

    imports: tuple[Import, ...]
    params: tuple[Param, ...]
    mechanisms: tuple[Mechanism, ...]
    span: Span


def iter_exprs(expr: Expr) -> Iterator[Expr]:
    """Yield ``expr`` and every sub-expression, parents first (iteratively, any depth)."""
    stack = [expr]
    while stack:
        e = stack.pop()
        yield e
        match e:
            case Attr(base=b):
                stack.append(b)
            case Unary(operand=o):
                stack.append(o)
            case Binary(left=l, right=r):
                stack.extend((r, l))
            case Vector(x=x, y=y):
                stack.extend((y, x))
            case ListExpr(items=items) | Call(args=items):
                stack.extend(reversed(items))
            case Intersect(first=a, second=b, pick=p):
                if p is not None and p.near is not None:
                    stack.append(p.near)
                stack.extend((b, a))
