"""What one mechanism's Model holds while it is being built: :class:`ModelBuilder` keeps the
mechanism's scope, its length unit, the points, bodies, wheels and slots made so far with their
name → index tables, and the lookups every pass shares (a name of a point, a body, a kind of
declaration; the mechanism's evaluator). The passes themselves are in ``mechanism.py`` (units,
params, points and the order of all passes), ``instance.py`` and ``merge.py`` (parts),
``bodies.py`` (links, wheels, slots, pairs) and ``drives.py`` (drives, traces, `simulate`).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from . import ast
from .evaluate import Evaluator
from .imports import FileUnit, Loader
from .model import GROUND, Body, BodyKind, Model, Point, Slot, Wheel
from .names import POINT_KINDS, Def, Given, Scope
from .source import Span

__all__ = ["ModelBuilder"]


class ModelBuilder:
    """The state of one mechanism being resolved into a Model, and its lookups by name."""

    def __init__(self, res: Loader, unit: FileUnit, mech: ast.Mechanism, *,
                 overrides: dict[str, Given] | None = None,
                 users: tuple[ast.Mechanism, ...] = ()):
        self.res = res
        self.diags = res.diags
        self.file = unit
        self.mech = mech
        self.name = mech.name.name
        self.scope = Scope(f"mechanism `{self.name}`", unit.scope, self.name)
        # the mechanisms that use this one as a part, outermost first (a part may not use itself)
        self.users = users
        # resolved as a part of another mechanism (a `use`): its drives and `simulate` are not
        # part of the copy
        self.instanced = overrides is not None
        self.scope.overrides = overrides or {}
        self.scope.part = self.instanced
        self.unit = "mm"
        self.errors_before = res.diags.errors_seen
        # built up as we go
        self.points: list[Point] = []
        self.point_index: dict[str, int] = {}
        self.body_points: list[list[int]] = []
        self.bodies: list[Body] = []
        self.body_index: dict[str, int] = {}
        self.wheels: list[Wheel] = []
        self.wheel_index: dict[str, int] = {}
        self.slots: list[Slot] = []
        self.slot_index: dict[str, int] = {}
        # a reference failed: body membership is partial, so do not guess from it
        self.incomplete = False

    def run(self) -> Model | None:
        """The Model, or None if the mechanism has errors (the passes are in ``mechanism.py``)."""
        raise NotImplementedError

    def ev(self, **kw: Any) -> Evaluator:
        return self.res.evaluator(self.scope, self.unit, self.name, **kw)

    def ref(self, ident: ast.Ident, kinds: tuple[str, ...], what: str) -> Def | None:
        d = self.scope.names.get(ident.name)
        if d is None:
            self.res.unknown(self.scope, ident, what, kinds, self.name)
            self.incomplete = True
            return None
        if d.kind not in kinds:
            self.res.wrong_kind(d, ident, what)
            self.incomplete = True
            return None
        return d

    def point(self, ident: ast.Ident) -> int | None:
        d = self.ref(ident, POINT_KINDS, "point")
        if d is None:
            return None
        return self.point_index.get(ident.name)

    def body(self, ident: ast.Ident) -> int | None:
        if ident.name == "ground":
            return GROUND
        d = self.ref(ident, ("link", "wheel"), "body")
        if d is None:
            return None
        if d.kind == "wheel":
            w = self.wheel_index.get(ident.name)
            return self.wheels[w].body if w is not None else None
        return self.body_index.get(ident.name)

    def _new_body(self, name: str, kind: BodyKind, origin: Span) -> int:
        self.bodies.append(Body(name, kind, (), origin))
        self.body_points.append([])
        self.body_index[name] = len(self.bodies) - 1
        return len(self.bodies) - 1

    def _add_points(self, b: int, idents: Iterable[ast.Ident]) -> None:
        pts = self.body_points[b]
        have = set(pts)
        for ident in idents:
            i = self.point(ident)
            if i is None:
                continue
            if i in have:
                self.diags.error("M0505", f"`{ident.name}` is listed twice in "
                                          f"`{self.bodies[b].name}`", ident.span, "again here",
                                 help="list each point of a body once")
                continue
            pts.append(i)
            have.add(i)

    def _holder(self, a: int, b: int) -> int | None:
        """The first body that holds both points a and b."""
        for i, pts in enumerate(self.body_points):
            if a in pts and b in pts:
                return i
        return None

