"""The bodies of one mechanism: its own links and wheels (a wheel with a body of its own, or
fixed `on` another body; radius or teeth and module; the points it carries), its slots and
prismatic joints, and its rolling pairs (`mesh` and `belt`). Ground and the parts' bodies are
placed around these by ``mechanism.py`` and ``merge.py``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from . import ast
from .building import ModelBuilder
from .diagnostics import Label
from .model import BodyKind, Pair, PairKind, Slot, Wheel
from .units import LENGTH, NONE
from .values import EvalFail, fmt

__all__ = ["BodyPasses", "whole_number_help"]


def whole_number_help(ev, span, value: float, word: str) -> str:
    """The help of M0407: the whole numbers either side of ``value`` written after ``word``
    (`teeth 40` or `teeth 41`), naming what the user wrote when it is not a plain number
    (`81 / 2` is 40.5)."""
    low, high = math.floor(value), math.ceil(value)
    near = [n for n in sorted((low, high), key=lambda n: (abs(n - value), n)) if n >= 1] or [1]
    fixes = " or ".join(f"`{word} {n}`" for n in near)
    node = ev.node(span)
    if isinstance(node, ast.Number) or (isinstance(node, ast.Unary) and
                                        isinstance(node.operand, ast.Number)):
        return f"write {fixes}"
    return f"`{ev.src(span)}` is {fmt(value)}: write {fixes}, or change it to come out whole"


class BodyPasses(ModelBuilder):
    """The passes that make a mechanism's own links, wheels, slots and pairs."""

    def _own_bodies(self, stmts: Sequence[ast.Stmt]) -> None:
        """The mechanism's links and wheels, the wheels in declaration order."""
        on_wheels = []
        for s in stmts:
            if not isinstance(s, (ast.LinkDecl, ast.WheelDecl)):
                continue
            if self.scope.names[s.name.name].node is not s:
                continue
            if isinstance(s, ast.LinkDecl):
                b = self._new_body(s.name.name, BodyKind.LINK, s.span)
                self._add_points(b, s.points)
                if len(self.body_points[b]) < 2:
                    self.incomplete = True  # reported as M0503 by the model checks
            elif s.on:
                on_wheels.append(s)
            else:
                self._wheel(s)
        # A wheel fixed `on` another wheel needs that wheel first, whatever the order written.
        while on_wheels:
            ready = [w for w in on_wheels if not self._waits_for_wheel(w, on_wheels)]
            for w in ready or on_wheels:
                self._wheel(w)
            on_wheels = [w for w in on_wheels if w not in (ready or on_wheels)]
        # wheels in declaration order (the result file's wheel_names), whatever was done first
        self.wheels.sort(key=lambda w: w.origin.start)

    def _waits_for_wheel(self, w: ast.WheelDecl, pending: list[ast.WheelDecl]) -> bool:
        target = w.on[0].name
        return any(p.name.name == target for p in pending if p is not w)

    def _wheel(self, s: ast.WheelDecl) -> None:
        ev = self.ev(where=f"in wheel `{s.name.name}`")
        radius = teeth = module = None
        try:
            if s.radius is not None:
                radius = ev.const(ev.expect(ev.eval(s.radius), LENGTH, s.radius.span,
                                            "a wheel's radius"), s.radius.span, "a radius")
            else:
                # the grammar gives `radius`, or `teeth` and `module`
                assert s.teeth is not None and s.module is not None
                z = ev.const(ev.expect(ev.eval(s.teeth), NONE, s.teeth.span,
                                       "a tooth count"), s.teeth.span, "a tooth count")
                if z != int(z):
                    raise ev.fail("M0407", f"a tooth count must be a whole number, found {fmt(z)}",
                                  s.teeth.span, "not a whole number",
                                  help=whole_number_help(ev, s.teeth.span, z, "teeth"))
                teeth = int(z)
                module = ev.const(ev.expect(ev.eval(s.module), LENGTH, s.module.span,
                                            "a gear's module"), s.module.span, "a module")
                radius = module * teeth / 2
        except EvalFail:
            radius = math.nan
        for extra in s.on[1:]:
            self.diags.error("M0210", f"wheel `{s.name.name}` is given `on` twice", extra.span,
                             "again here", help="a wheel is fixed to one body")
        for group in s.carries[1:]:
            if group:
                self.diags.error("M0210", f"wheel `{s.name.name}` is given `carries` twice",
                                 group[0].span, "again here",
                                 help="list every carried point in one `carries [...]`")
        center = self.point(s.center)
        if s.on:
            b = self.body(s.on[0])
            own = False
            if b is None:
                return
            if center is not None and center not in self.body_points[b]:
                self.diags.error("M0517", f"wheel `{s.name.name}` is on `{self.bodies[b].name}`, "
                                          f"which does not hold its center `{s.center.name}`",
                                 s.center.span, f"not a point of `{self.bodies[b].name}`",
                                 secondary=[Label(s.on[0].span, "the body it is fixed on")],
                                 help=f"add `{s.center.name}` to `{self.bodies[b].name}`, or "
                                      "drop `on` so that the wheel pivots on its center")
        else:
            b = self._new_body(s.name.name, BodyKind.WHEEL, s.span)
            own = True
            if center is not None:
                self.body_points[b].append(center)
        for group in s.carries[:1]:
            self._add_points(b, group)
        if center is None:
            return
        self.wheel_index[s.name.name] = len(self.wheels)
        self.wheels.append(Wheel(s.name.name, center, radius, b, own, teeth, module, s.span))

    def _slots(self, stmts: Sequence[ast.Stmt]) -> None:
        for s in stmts:
            if not isinstance(s, (ast.SlotDecl, ast.PrismaticDecl)):
                continue
            if self.scope.names[s.name.name].node is not s:
                continue
            if isinstance(s, ast.SlotDecl):
                body, start, end, carried = (self.body(s.body), self.point(s.start),
                                             self.point(s.end), self.point(s.carried))
                block = None
                spans = (s.body.span, s.start.span, s.end.span, s.carried.span, s.carried.span)
            else:
                body, start, end = self.body(s.guide), self.point(s.start), self.point(s.end)
                block, carried = self.body(s.block), self.point(s.at)
                spans = (s.guide.span, s.start.span, s.end.span, s.at.span, s.block.span)
                if block is None:
                    continue
            if body is None or start is None or end is None or carried is None:
                continue
            self.slot_index[s.name.name] = len(self.slots)
            self.slots.append(Slot(s.name.name, body, start, end, carried, block, s.span,
                                   spans))

    def _pairs(self, stmts: list[ast.PairDecl]) -> list[Pair]:
        out = []
        for s in stmts:
            a = self.ref(s.first, ("wheel",), "wheel")
            b = self.ref(s.second, ("wheel",), "wheel")
            if a is None or b is None:
                continue
            wa, wb = self.wheel_index.get(s.first.name), self.wheel_index.get(s.second.name)
            if wa is None or wb is None:
                continue
            if s.what == "mesh":
                kind = PairKind.INTERNAL if s.kind and s.kind.name == "internal" else \
                    PairKind.EXTERNAL
            else:
                kind = PairKind.CROSSED if s.kind and s.kind.name == "crossed" else PairKind.OPEN
            out.append(Pair(kind, wa, wb, s.span))
        return out

