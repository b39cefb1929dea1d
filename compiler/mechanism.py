"""One mechanism resolved into a :class:`~.model.Model`: :class:`MechanismResolver` defines the
mechanism's names, runs its passes in order (units, the parts it uses, params, points, bodies,
slots, pairs, drives, traces, `simulate`) and assembles the Model. The units, params and points
passes are here; the others are in ``instance.py`` and ``merge.py`` (parts), ``bodies.py`` and
``drives.py``, all on the state kept by ``building.py``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

from . import ast
from .bodies import BodyPasses
from .diagnostics import Label
from .drives import DEFAULT_DURATION, DEFAULT_STEPS, DrivePasses
from .instance import Instance, Instancing
from .measures import resolve_measures
from .merge import PartMerging
from .model import Body, BodyKind, Model, ParamValue, Point, PointKind
from .names import DECL_KINDS, NAMED_STMTS
from .suggest import closest
from .units import LENGTH_UNITS, UNITS
from .values import EvalFail, Scalar, Vec

__all__ = ["MechanismResolver"]


class MechanismResolver(Instancing, PartMerging, BodyPasses, DrivePasses):
    """Resolves one mechanism (or one use of it as a part) into a Model."""

    def run(self) -> Model | None:
        stmts = self.mech.body
        mark = self.diags.errors_seen
        for s in stmts:
            if isinstance(s, NAMED_STMTS):
                kind = s.kind if isinstance(s, ast.PointDecl) else DECL_KINDS[type(s)]
                self.res.define(self.scope, kind, s.name, s)
        if self.diags.errors_seen > mark:
            self.incomplete = True  # a name defined twice: only the first counts
        self._units([s for s in stmts if isinstance(s, ast.Units)])
        uses = [s for s in stmts if isinstance(s, ast.UseDecl)]
        instances = self._instances(uses) if uses else []
        # after the uses, so that a param may be defined from a part's points
        params = self._params([s for s in stmts if isinstance(s, ast.Param)])
        self._points([s for s in stmts if isinstance(s, ast.PointDecl)])
        self._merge_points(instances)
        self._bodies(stmts, instances)
        self._slots(stmts)
        self._merge_slots(instances)
        pairs = self._pairs([s for s in stmts if isinstance(s, ast.PairDecl)])
        pairs += self._merged_pairs(instances)
        drives = [] if self.instanced else \
            self._drives([s for s in stmts if isinstance(s, ast.DriveDecl)])
        traced = self._traces([s for s in stmts if isinstance(s, ast.TraceDecl)])
        traced += [i for i in self._merged_traces(instances) if i not in traced]
        # (a body's points are partial after a failed reference: a measure over them would
        # only repeat that error in other words)
        measures = [] if self.instanced or self.incomplete else \
            resolve_measures(self, [s for s in stmts if isinstance(s, ast.MeasureDecl)])
        duration, steps = (DEFAULT_DURATION, DEFAULT_STEPS) if self.instanced else \
            self._simulate([s for s in stmts if isinstance(s, ast.SimulateDecl)])
        if self.diags.errors_seen > self.errors_before or self.scope.failed_uses:
            return None
        assert self.file.sf is not None  # the file holds this mechanism: it was read
        bodies = tuple(Body(b.name, b.kind, tuple(pts), b.origin)
                       for b, pts in zip(self.bodies, self.body_points))
        return Model(self.name, self.unit, tuple(self.points), bodies, tuple(self.wheels),
                     tuple(self.slots), tuple(pairs), tuple(drives), tuple(traced),
                     tuple(params), duration, steps, self.file.sf.path, self.mech.span,
                     self._part_uses(instances), _part_params(instances), tuple(measures))

    def _units(self, stmts: list[ast.Units]) -> None:
        if not stmts:
            return
        first, *rest = stmts
        for r in rest:
            self.diags.error("M0210", "`units` is given twice", r.span, "again here",
                             secondary=[Label(first.span, "first given here")],
                             help="a mechanism has one length unit; remove one")
        u = first.unit.name
        if u in LENGTH_UNITS:
            self.unit = u
            return
        guess = closest(u, list(LENGTH_UNITS), cutoff=0.5)
        kind = f" ({UNITS[u][0].describe()})" if u in UNITS else ""
        if kind:
            helptext = ("`units` sets the length unit; angles, times and speeds always carry "
                        "their own unit")
        elif guess:
            helptext = f"did you mean `{guess}`?"
        else:
            helptext = "write `units mm`, `units cm`, `units m` or `units inch`"
        self.diags.error("M0214", f"`{u}` is not a length unit{kind}", first.unit.span,
                         "expected `mm`, `cm`, `m` or `inch`", help=helptext)

    def _params(self, stmts: list[ast.Param]) -> list[ParamValue]:
        out = []
        for p in stmts:
            d = self.scope.names.get(p.name.name)
            if d is None or d.node is not p:
                continue
            try:
                self.res.warm(d, self.unit, self.name)
                v = self.res.value_of(d, self.unit, self.name)
            except EvalFail:
                continue
            if isinstance(v, Scalar):
                assert v.value is not None  # a param is evaluated without `t`
                lo, hi = self.res.ranges.get((id(p), self.unit), (None, None))
                out.append(ParamValue(p.name.name, v.value, v.dim.describe(), lo, hi, p.span,
                                      v.dim))
        # the file-level params it can see (its own shadow them), in this mechanism's unit:
        # they are design parameters too
        for name, d in self.file.scope.names.items():
            if d.kind != "param" or name in self.scope.names:
                continue
            try:
                v = self.res.value_of(d, self.unit, None)
            except EvalFail:
                continue
            if isinstance(v, Scalar):
                assert v.value is not None  # a param is evaluated without `t`
                lo, hi = self.res.ranges.get((id(d.node), self.unit), (None, None))
                out.append(ParamValue(name, v.value, v.dim.describe(), lo, hi, d.node.span,
                                      v.dim))
        return out

    def _points(self, stmts: list[ast.PointDecl]) -> None:
        for s in stmts:
            d = self.scope.names.get(s.name.name)
            if d is None or d.node is not s:
                continue
            try:
                self.res.warm(d, self.unit, self.name)
                v = self.res.value_of(d, self.unit, self.name)
                assert isinstance(v, Vec)  # the value of a point is its position
                x, y = v.x, v.y
            except EvalFail:
                x = y = math.nan
            self.point_index[s.name.name] = len(self.points)
            self.points.append(Point(s.name.name, PointKind(s.kind), x, y, s.span))

    def _bodies(self, stmts: Sequence[ast.Stmt], instances: list[Instance]) -> None:
        """Ground, the parts' bodies, the mechanism's own links and wheels, then the parts'
        wheels; a part's link that lies on one body already there is folded into it."""
        self.bodies.append(Body("ground", BodyKind.GROUND, (), self.mech.name.span))
        self.body_points.append([i for i, p in enumerate(self.points)
                                 if p.kind is PointKind.GROUND])
        self._merge_bodies(instances)
        self._own_bodies(stmts)
        self._merge_wheels(instances)  # then the parts' wheels, part by part
        self.wheel_index = {w.name: i for i, w in enumerate(self.wheels)}
        self._fold_bodies(instances)


def _part_params(instances) -> tuple[ParamValue, ...]:
    """The used parts' own params (not their files' params), and their parts' in turn, named
    under the use and converted to the outer mechanism's units (lengths by the unit's scale)."""
    out = []
    for inst in instances:
        m = inst.model
        own = [p for p in m.params if p.origin.file == m.origin.file
               and m.origin.start <= p.origin.start <= m.origin.end]
        for p in (*own, *m.part_params):
            k = inst.placement.scale ** (p.dimension.length if p.dimension else 0)
            out.append(dataclasses.replace(
                p, name=inst.prefix + p.name, value=p.value * k,
                low=None if p.low is None else p.low * k,
                high=None if p.high is None else p.high * k))
    return tuple(out)
