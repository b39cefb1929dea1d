"""Minimal numeric blocks: the equations left when no closed form applies, and the block.

This module owns :class:`NumericBlocks`: ``equations`` writes every constraint that still
involves an unknown body as an equation over body poses (PIN, ON_LINE, ANGLE, ROTARY, ALONG,
LENGTH, and ROLLING and DISTANCE for a rolling pair no closed form took), and ``numeric`` picks
the smallest set of unknown bodies (up to ``MAX_BLOCK_BODIES``) whose equations determine them
by counting rows, and adds it as one NUMERIC step with its sketched positions as constants. The
Newton iteration that solves the block is ``runtime/execute.py``'s; when to fall back to a block
is ``compiler/plan.py``'s.
"""

from __future__ import annotations

import itertools
from typing import TypeAlias

import numpy as np

from .model import GROUND, DriveKind
from .plan_state import PlannerState, _angle
from .steps import EQ_ROWS, EqKind, Equation, PlanError, Step, StepKind

__all__ = ["MAX_BLOCK_BODIES", "NumericBlocks"]

#: one constraint before it becomes an :class:`Equation`: (kind, refs, unknown bodies, drive,
#: angle bodies), refs being (body, point) pairs
_Constraint: TypeAlias = tuple[EqKind, tuple[tuple[int, int], ...], frozenset[int], int,
                               tuple[int, ...]]

#: The largest set of bodies the planner looks through for a minimal numeric block.
MAX_BLOCK_BODIES = 6


class NumericBlocks(PlannerState):
    """The numeric-block assembly, as methods over the planner's state."""

    def equations(self) -> list[_Constraint]:
        """Every constraint of the model as (kind, refs, unknown bodies, drive, angle bodies),
        with refs (body, point); body -1 stands for a known point's position."""
        m = self.m
        unknown_body = {b for b in range(len(m.bodies)) if not self._body_known(b)}
        out: list[_Constraint] = []
        refs: tuple[tuple[int, int], ...]

        def ref(b: int, p: int) -> tuple[int, int]:
            return (b, p) if b in unknown_body and p not in self.known else (-1, p)

        def some_holder(p: int, prefer: int | None = None) -> int:
            hs = self.holders[p]
            if prefer is not None and prefer in hs:
                return prefer
            unk = [b for b in hs if b in unknown_body]
            return unk[0] if unk else hs[0]

        for p in range(len(m.points)):
            hs = self.holders[p]
            unk = [b for b in hs if b in unknown_body]
            if not unk:
                continue
            if p in self.known:
                for b in unk:
                    out.append((EqKind.PIN, ((b, p), (-1, p)), frozenset((b,)), -1, ()))
            else:
                for b in unk[1:]:
                    out.append((EqKind.PIN, ((unk[0], p), (b, p)), frozenset((unk[0], b)), -1,
                                ()))
        for s in m.slots:
            carrier = s.block if s.block is not None else some_holder(s.carried)
            refs = (ref(carrier, s.carried), ref(s.body, s.start), ref(s.body, s.end))
            bodies = frozenset(b for b, _ in refs if b >= 0)
            if bodies:
                out.append((EqKind.ON_LINE, refs, bodies, -1, ()))
            if s.block is not None:  # a prismatic block keeps its angle to its guide
                bodies = frozenset(b for b in (s.block, s.body) if b in unknown_body)
                if bodies:
                    out.append((EqKind.ANGLE, (), bodies, -1, (s.block, s.body)))
        for k, d in enumerate(m.drives):
            i, j, _ = d.points
            if d.kind is DriveKind.ROTARY:
                bodies = frozenset(b for b in (d.driven, d.reference) if b in unknown_body)
                if bodies:
                    out.append((EqKind.ROTARY, (), bodies, k, (d.driven, d.reference)))
            elif d.kind is DriveKind.LINEAR_SLOT:
                assert d.slot is not None  # a `linear on` drive names its slot
                s = m.slots[d.slot]
                carrier = s.block if s.block is not None else some_holder(s.carried)
                refs = (ref(s.body, s.start), ref(carrier, s.carried), ref(s.body, s.end))
                bodies = frozenset(b for b, _ in refs if b >= 0)
                if bodies:
                    out.append((EqKind.ALONG, refs, bodies, k, ()))
            else:
                refs = (ref(some_holder(i), i), ref(some_holder(j), j))
                bodies = frozenset(b for b, _ in refs if b >= 0)
                if bodies:
                    out.append((EqKind.LENGTH, refs, bodies, k, ()))
        # rolling pairs that no closed-form step has taken (drive = the pair's index)
        for n, pair in enumerate(m.pairs):
            if n in self.done_pairs:
                continue
            w1, w2 = m.wheels[pair.first], m.wheels[pair.second]
            refs = (ref(some_holder(w1.center, w1.body), w1.center),
                    ref(some_holder(w2.center, w2.body), w2.center))
            angle_bodies = (w1.body, w2.body)
            bodies = frozenset({b for b, _ in refs if b >= 0} |
                               {b for b in angle_bodies if b in unknown_body})
            out.append((EqKind.ROLLING, refs, bodies, n, angle_bodies))
            if not any(w1.center in body.points and w2.center in body.points
                       for body in m.bodies):
                cb = frozenset(b for b, _ in refs if b >= 0)
                if cb:
                    out.append((EqKind.DISTANCE, refs, cb, n, ()))
        return out

    def _sketch_inputs(self, equations, angle_refs) -> list[int]:
        """The block's inputs in the sketch, where its bodies' poses are 0: each known point it
        reads (sorted) at its sketched place, then each drive it reads (sorted) at its sketched
        value. The runtime moves the block from there to sample 0 in checked sub-steps, as from
        one sample to the next (the law at t = 0 can be far from the sketch). A plan without
        them (an older JSON plan) jumps to sample 0 unchecked."""
        known = sorted({p for e in equations for b, p in e.refs if b < 0}
                       | {x for _, p, q in angle_refs for x in (p, q) if x >= 0})
        out = []
        for p in known:
            x, y = self.xy(p)
            out += [self.c.add(x, f"{self.name(p)}.sketch.x"),
                    self.c.add(y, f"{self.name(p)}.sketch.y")]
        for k in sorted({e.drive for e in equations
                         if e.kind in (EqKind.ROTARY, EqKind.ALONG, EqKind.LENGTH)}):
            out.append(self.c.add(self.initial(k), f"{self.m.drives[k].name}.sketch"))
        return out

    def _body_known(self, b: int) -> bool:
        return all(p in self.known for p in self.m.bodies[b].points) and (
            len(self.m.bodies[b].points) >= 2 or b == GROUND)

    def numeric(self) -> None:
        m = self.m
        eqs = self.equations()
        unknown = sorted({b for e in eqs for b in e[2]})
        if not unknown:
            raise PlanError("nothing left to solve but points are unknown")
        best = None
        for size in range(1, min(MAX_BLOCK_BODIES, len(unknown)) + 1):
            for combo in itertools.combinations(unknown, size):
                cs = set(combo)
                inside = [e for e in eqs if e[2] <= cs]
                rows = sum(EQ_ROWS[e[0]] for e in inside)
                if rows == 3 * size and all(any(b in e[2] for e in inside) for b in cs):
                    best = (combo, inside)
                    break
            if best:
                break
        if best is None:
            combo = tuple(unknown)
            best = (combo, [e for e in eqs if e[2] <= set(combo)])
        combo, inside = best
        index = {b: n for n, b in enumerate(combo)}
        equations = tuple(Equation(kind, refs, tuple(sorted(index[b] for b in bodies)), drive,
                                   angle_bodies)
                          for kind, refs, bodies, drive, angle_bodies in inside)
        solves = tuple(sorted({p for b in combo for p in m.bodies[b].points} - self.known))
        consts = []
        for b in combo:
            for p in m.bodies[b].points:
                x, y = self.xy(p)
                consts += [self.c.add(x, f"{self.name(p)}.x"), self.c.add(y, f"{self.name(p)}.y")]
        # known bodies (other than ground, which never turns) whose orientation enters:
        # two of their points and the sketched direction between them
        angle_refs: list[tuple[int, int, int]] = []  # (body, p, q)
        for e in equations:
            for b in e.angle_bodies:
                if b != GROUND and b not in index and b not in [a for a, _, _ in angle_refs]:
                    pts = list(m.bodies[b].points)
                    if b in self.angle_known:
                        angle_refs.append((b, -1, -1))  # the runtime's angle state
                    elif len(pts) >= 2:
                        angle_refs.append((b, pts[0], pts[1]))
                    else:
                        raise PlanError(f"the orientation of `{self.bname(b)}` is not known "
                                        "to the numeric block that needs it")
        pts_all = tuple(p for b in combo for p in m.bodies[b].points)
        extra = []
        for b, p, q in angle_refs:
            extra += [b, p, q]
            if p < 0:
                consts.append(self.c.add(0.0, f"{self.bname(b)}.angle0"))
                continue
            (px, py), (qx, qy) = self.xy(p), self.xy(q)
            consts.append(self.c.add(_angle(qx - px, qy - py), f"{self.bname(b)}.angle0"))
        for k in sorted({e.drive for e in equations if e.kind is EqKind.ROTARY}):
            consts.append(self.c.add(self.initial(k), f"{m.drives[k].name}.initial"))
        for e in equations:  # each rolling pair: r1, r2, sign, sketched center direction
            if e.kind is EqKind.ROLLING or e.kind is EqKind.DISTANCE:
                pair = m.pairs[e.drive]
                w1, w2 = m.wheels[pair.first], m.wheels[pair.second]
                (c1x, c1y), (c2x, c2y) = self.xy(w1.center), self.xy(w2.center)
                if e.kind is EqKind.DISTANCE:
                    consts.append(self.c.add(np.hypot(c2x - c1x, c2y - c1y),
                                             f"{w1.name}-{w2.name}.distance"))
                    continue
                consts += [self.c.add(self.radius(pair.first), f"{w1.name}.r"),
                           self.c.add(self.radius(pair.second), f"{w2.name}.r"),
                           self.c.add(1.0 if pair.kind.value in (0, 3) else -1.0,
                                      f"{w1.name}-{w2.name}.sign"),
                           self.c.add(_angle(c2x - c1x, c2y - c1y),
                                      f"{w1.name}-{w2.name}.phi0")]
                self.done_pairs.add(e.drive)
        consts += self._sketch_inputs(equations, angle_refs)
        self.add(Step(StepKind.NUMERIC, solves, pts_all + tuple(extra), tuple(consts),
                      bodies=combo, equations=equations,
                      note="together (no closed form applies)"))
        for b in combo:
            pts = list(m.bodies[b].points)
            if len(pts) >= 2:
                self.frame[b] = (pts[0], pts[0], pts[1])

