"""Used parts merged into the outer mechanism: each part's points (a bound port is the outer
point it is bound to, the others placed), its bodies (right after ground), wheels, slots, pairs
and traces, with every index renumbered; a part's link whose points all lie on one body already
there is folded into that body. Resolving the parts themselves is ``instance.py``'s job.
"""

from __future__ import annotations

import dataclasses

from .building import ModelBuilder
from .instance import Instance
from .model import GROUND, BodyKind, Pair, PartUse, Point, Slot, Wheel

__all__ = ["PartMerging"]


class PartMerging(ModelBuilder):
    """The passes that copy the used parts' elements into the outer Model."""

    def _part_uses(self, instances: list[Instance]) -> tuple[PartUse, ...]:
        """The uses in the finished model, the nested ones with their full prefix."""
        out = []
        for inst in instances:
            if inst.part_use is not None:
                out.append(inst.part_use)
            out += [dataclasses.replace(inner, prefix=inst.prefix + inner.prefix)
                    for inner in inst.model.parts]
        return tuple(out)

    def _merge_points(self, instances: list[Instance]) -> None:
        for inst in instances:
            for i, p in enumerate(inst.model.points):
                dn = inst.prefix + p.name
                if p.name in inst.ports:
                    j = self.point(inst.ports[p.name])
                    if j is None:
                        self.incomplete = True
                        continue
                else:
                    x, y = inst.placement.forward(p.x, p.y)
                    j = len(self.points)
                    self.points.append(Point(dn, p.kind, x, y, p.origin))
                inst.points[i] = j
                self.point_index[dn] = j

    def _merge_bodies(self, instances: list[Instance]) -> None:
        """The part's links and wheel bodies, right after ground."""
        for inst in instances:
            inst.bodies[GROUND] = GROUND
            for bi, b in enumerate(inst.model.bodies):
                if bi == GROUND:
                    continue
                nb = self._new_body(inst.prefix + b.name, b.kind, b.origin)
                self.body_points[nb] = [inst.points[i] for i in b.points if i in inst.points]
                inst.bodies[bi] = nb

    def _merge_wheels(self, instances: list[Instance]) -> None:
        for inst in instances:
            for wi, w in enumerate(inst.model.wheels):
                if w.center not in inst.points or w.body not in inst.bodies:
                    continue
                inst.wheels[wi] = len(self.wheels)
                sc = inst.placement.scale
                self.wheels.append(Wheel(inst.prefix + w.name, inst.points[w.center],
                                         w.radius * sc, inst.bodies[w.body], w.own_body,
                                         w.teeth, None if w.module is None else w.module * sc,
                                         w.origin))

    def _fold_bodies(self, instances: list[Instance]) -> None:
        """A part's link (or a wheel's own body) whose points all lie on one other body is that
        body; a wheel so folded is then fixed on that body."""
        part_links = {nb for inst in instances for bi, nb in inst.bodies.items()
                      if bi != GROUND and self.bodies[nb].kind in (BodyKind.LINK, BodyKind.WHEEL)}
        target: dict[int, int] = {}
        for nb in sorted(part_links):
            pts = set(self.body_points[nb])
            if len(pts) < 2:  # a bare wheel's own body is its center: it turns on it
                continue
            for c in range(len(self.bodies)):
                other = set(self.body_points[c])
                # into a body holding more, or one of the mechanism's own holding the same
                # points, or the first part's of several that do
                if c != nb and c not in target and pts <= other and (
                        pts != other or c not in part_links or c < nb):
                    target[nb] = c
                    break
        if not target:
            return

        def final(b: int) -> int:
            while b in target:
                b = target[b]
            return b

        keep = [b for b in range(len(self.bodies)) if b not in target]
        new_index = {b: i for i, b in enumerate(keep)}
        remap = {b: new_index[final(b)] for b in range(len(self.bodies))}
        self.bodies = [self.bodies[b] for b in keep]
        self.body_points = [self.body_points[b] for b in keep]
        self.body_index = {name: remap[b] for name, b in self.body_index.items()}
        self.wheels = [dataclasses.replace(w, body=remap[w.body],
                                           own_body=w.own_body and w.body not in target)
                       for w in self.wheels]
        for inst in instances:
            inst.bodies = {bi: remap[nb] for bi, nb in inst.bodies.items()}

    def _merge_slots(self, instances: list[Instance]) -> None:
        for inst in instances:
            P, B = inst.points, inst.bodies
            for s in inst.model.slots:
                if not all(i in P for i in (s.start, s.end, s.carried)) or s.body not in B:
                    continue
                block = None if s.block is None else B.get(s.block)
                self.slot_index[inst.prefix + s.name] = len(self.slots)
                self.slots.append(Slot(inst.prefix + s.name, B[s.body], P[s.start], P[s.end],
                                       P[s.carried], block, s.origin, s.spans))

    def _merged_pairs(self, instances: list[Instance]) -> list[Pair]:
        return [Pair(p.kind, inst.wheels[p.first], inst.wheels[p.second], p.origin)
                for inst in instances for p in inst.model.pairs
                if p.first in inst.wheels and p.second in inst.wheels]

    def _merged_traces(self, instances: list[Instance]) -> list[int]:
        return [inst.points[i] for inst in instances for i in inst.model.traced
                if i in inst.points]


