"""The closed-form step kinds: each finder looks for one step it can take from what is known.

This module owns :class:`ClosedForms`, the planner's step finders that solve points (or a body's
orientation) exactly from points already known: ``place`` (PLACE), ``polar`` (POLAR), ``slide``
(SLIDE), ``dyad`` (DYAD), ``circle_line`` (CIRCLE_LINE), ``line_line`` (LINE_LINE),
``slot_turn`` (SLOT_TURN), ``roll`` (ROLL) and ``epicyclic`` (EPICYCLIC). Each returns whether
it added a step, records the constants its kernel needs and, for a step with two solutions, the
branch the sketch is on. The order in which they are tried is ``compiler/plan.py``'s; the
kernels that execute them are in ``runtime/execute.py``.
"""

from __future__ import annotations

import itertools

import numpy as np

from .model import DriveKind
from .plan_state import PlannerState, Value, _angle, _sign
from .steps import Step, StepKind

__all__ = ["ClosedForms"]


class ClosedForms(PlannerState):
    """The closed-form step finders, as methods over the planner's state."""

    def place(self, b: int) -> bool:
        fr = self.frame_of(b)
        if fr is None:
            return False
        todo = [p for p in self.m.bodies[b].points if p not in self.known]
        if not todo:
            return False
        a, p, q = fr
        ax, ay = self.xy(a)
        ex: Value
        ey: Value
        if p < 0:
            ex, ey = 1.0, 0.0  # the body's angle is 0 in the sketch
        else:
            (px, py), (qx, qy) = self.xy(p), self.xy(q)
            L = np.hypot(qx - px, qy - py)
            ex, ey = (qx - px) / L, (qy - py) / L
        consts = []
        for t in todo:
            tx, ty = self.xy(t)
            dx, dy = tx - ax, ty - ay
            consts.append(self.c.add(dx * ex + dy * ey, f"{self.name(t)}.u"))
            consts.append(self.c.add(-dx * ey + dy * ex, f"{self.name(t)}.v"))
        if p < 0:
            how = f"on `{self.bname(b)}` from {self.name(a)}, turned as the wheels roll"
        elif a == p:
            how = f"on `{self.bname(b)}` from {self.name(p)}, {self.name(q)}"
        else:
            how = (f"on `{self.bname(b)}` from {self.name(a)}, turned as {self.name(p)}→"
                   f"{self.name(q)}")
        self.add(Step(StepKind.PLACE, tuple(todo), (a, p, q) + tuple(todo), tuple(consts),
                      bodies=(b,), note=how))
        return True

    def polar(self, k: int) -> bool:
        d = self.m.drives[k]
        if d.kind is not DriveKind.ROTARY:
            return False
        i, j, t = d.points
        if j not in self.known or t in self.known or (i >= 0 and i not in self.known):
            return False
        (jx, jy), (tx, ty) = self.xy(j), self.xy(t)
        r = self.c.add(np.hypot(tx - jx, ty - jy), f"|{self.name(j)}{self.name(t)}|")
        ref = "the +x axis" if i < 0 else f"ray {self.name(j)}→{self.name(i)}"
        init = self.c.add(self.initial(k), f"{d.name}.initial")
        # (the driven body's turn from the sketch is then known exactly, whole turns and all,
        # when the drive turns it against the ground: rolling steps read it)
        self.add(Step(StepKind.POLAR, (t,), (i, j, t), (r, init), drive=k,
                      bodies=(d.driven, d.reference),
                      note=f"turned by drive `{d.name}` about {self.name(j)} from {ref}"))
        return True

    def slide(self, k: int) -> bool:
        d = self.m.drives[k]
        if d.kind is not DriveKind.LINEAR_SLOT:
            return False
        p, s, q = d.points
        if s in self.known or p not in self.known or q not in self.known:
            return False
        self.add(Step(StepKind.SLIDE, (s,), (p, q, s), (), drive=k,
                      note=f"moved by drive `{d.name}` along {self.name(p)}→{self.name(q)}"))
        return True

    def dyad(self, x: int) -> bool:
        """x from two known distances: two bodies through x, each with one known point, or a
        linear drive between x and a known point."""
        if x in self.known:
            return False
        arms: list[tuple[int, int | None, int]] = []  # (known point, radius const, drive)
        for b in self.holders[x]:
            if self.frame_of(b) is not None:
                continue
            kp = [p for p in self.m.bodies[b].points if p in self.known]
            if len(kp) == 1:
                arms.append((kp[0], None, -1))
        for k in self.between.get(x, ()):
            d = self.m.drives[k]
            other = d.points[0] if d.points[1] == x else d.points[1]
            if other in self.known:
                arms.append((other, None, k))
        for (a, _, da), (c, _, dc) in itertools.combinations(arms, 2):
            if da >= 0 and dc >= 0:
                continue
            if self.dist(a, c) <= self.same_place:
                continue
            if da >= 0:  # keep the drive's arm second
                (a, da), (c, dc) = (c, dc), (a, da)
            (ax, ay), (cx, cy), (xx, xy_) = self.xy(a), self.xy(c), self.xy(x)
            r1 = self.c.add(np.hypot(xx - ax, xy_ - ay), f"|{self.name(a)}{self.name(x)}|")
            r2 = self.c.add(np.hypot(xx - cx, xy_ - cy), f"|{self.name(c)}{self.name(x)}|")
            side = (cx - ax) * (xy_ - ay) - (cy - ay) * (xx - ax)
            br = self.c.add(_sign(side), f"{self.name(x)}.branch")
            left = bool(np.all(np.asarray(side) >= 0))
            how = (f"from {self.name(a)} and {self.name(c)} (circle–circle, "
                   f"{'left' if left else 'right'} of {self.name(a)}→{self.name(c)})")
            if dc >= 0:
                how += f", length set by drive `{self.m.drives[dc].name}`"
            self.add(Step(StepKind.DYAD, (x,), (a, c, x), (r1, r2, br), drive=dc, note=how))
            return True
        return False

    def circle_line(self, x: int) -> bool:
        """x on a known line (a slot, or a prismatic block's line) at a known distance."""
        if x in self.known:
            return False
        for s in self.m.slots:
            p, q = s.start, s.end
            if p not in self.known or q not in self.known:
                continue
            if s.block is not None:  # a prismatic block's point, on its shifted line
                if x not in self.m.bodies[s.block].points or self.frame_of(s.block) is not None:
                    continue
                others = [b for b in self.holders[x] if b != s.block]
            else:
                if x != s.carried:
                    continue
                others = list(self.holders[x])
            for b in others:
                if self.frame_of(b) is not None:
                    continue
                kp = [p2 for p2 in self.m.bodies[b].points if p2 in self.known]
                if len(kp) != 1:
                    continue
                a = kp[0]
                (px, py), (qx, qy), (xx, xy_), (ax, ay) = (self.xy(p), self.xy(q), self.xy(x),
                                                           self.xy(a))
                L = np.hypot(qx - px, qy - py)
                ex, ey = (qx - px) / L, (qy - py) / L
                off = -(xx - px) * ey + (xy_ - py) * ex  # x's side offset from the line
                bx, by = px - off * ey, py + off * ex
                foot = (ax - bx) * ex + (ay - by) * ey
                along = (xx - bx) * ex + (xy_ - by) * ey - foot
                r = self.c.add(np.hypot(xx - ax, xy_ - ay), f"|{self.name(a)}{self.name(x)}|")
                o = self.c.add(off, f"{self.name(x)}.offset")
                br = self.c.add(_sign(along), f"{self.name(x)}.branch")
                self.add(Step(StepKind.CIRCLE_LINE, (x,), (a, p, q, x), (r, o, br),
                              note=f"on the line of `{s.name}` at a fixed distance from "
                                   f"{self.name(a)} (circle–line)"))
                return True
        return False

    def line_line(self, s_index: int) -> bool:
        """A prismatic block that only slides (its orientation is its guide's) and whose own
        slot carries a known pin: its point on the guide is where the guide's line meets the
        line through the pin along the block's slot (shifted by the point's offset from the
        slot), closed form. The angle between the two lines never changes, so it cannot fail."""
        s = self.m.slots[s_index]
        if s.block is None or s.carried in self.known:
            return False
        b, x = s.block, s.carried
        if s.start not in self.known or s.end not in self.known or \
                self.frame_of(b) is not None:
            return False
        for t in self.m.slots:
            if t.is_prismatic or t.body != b or t.carried not in self.known \
                    or t.carried in self.m.bodies[b].points:
                continue
            (gx, gy), (hx, hy) = self.xy(s.start), self.xy(s.end)
            (px, py), (qx, qy) = self.xy(t.start), self.xy(t.end)
            (xx, xy_) = self.xy(x)
            L, M = np.hypot(hx - gx, hy - gy), np.hypot(qx - px, qy - py)
            g0x, g0y = (hx - gx) / L, (hy - gy) / L
            e0x, e0y = (qx - px) / M, (qy - py) / M
            if np.min(np.abs(g0x * e0y - g0y * e0x)) < 1e-9:
                continue  # the slot runs along the guide: the pin does not fix the block
            # x's side offset from the guide's line, and from the slot's line (as a vector)
            off = -(xx - gx) * g0y + (xy_ - gy) * g0x
            wx, wy = xx - px, xy_ - py
            along = wx * e0x + wy * e0y
            wx, wy = wx - along * e0x, wy - along * e0y
            consts = tuple(self.c.add(v, f"{s.name}-{t.name}.{k}") for k, v in
                           (("g0.x", g0x), ("g0.y", g0y), ("e0.x", e0x), ("e0.y", e0y),
                            ("off", off), ("w.x", wx), ("w.y", wy)))
            self.add(Step(StepKind.LINE_LINE, (x,), (s.start, s.end, t.carried, x), consts,
                          bodies=(b,),
                          note=f"on the guide `{s.name}` where the slot `{t.name}` of "
                               f"`{self.bname(b)}` passes through {self.name(t.carried)} "
                               "(line–line)"))
            return True
        return False

    def slot_turn(self, s_index: int) -> bool:
        """A body with one known point K turns so that its slot's line passes through the
        known pin it carries: closed form (a circle about K meets the slot's line)."""
        s = self.m.slots[s_index]
        g = s.body
        if s.is_prismatic or self.frame_of(g) is not None or s.carried not in self.known:
            return False
        pts = self.m.bodies[g].points
        known = [p for p in pts if p in self.known]
        todo = [p for p in pts if p not in self.known]
        if len(known) != 1 or not todo or s.carried in pts:
            return False
        k = known[0]
        (kx, ky), (px, py), (qx, qy), (ax, ay) = (self.xy(k), self.xy(s.start), self.xy(s.end),
                                                  self.xy(s.carried))
        L = np.hypot(qx - px, qy - py)
        dx, dy = (qx - px) / L, (qy - py) / L
        rx, ry = px - kx, py - ky  # the slot's start seen from K, in the sketch
        along = rx * dx + ry * dy
        fx, fy = rx - along * dx, ry - along * dy  # the foot of the line seen from K
        lam = (ax - kx) * dx + (ay - ky) * dy  # where the pin sits along the line
        consts = [self.c.add(fx, f"{s.name}.foot.x"), self.c.add(fy, f"{s.name}.foot.y"),
                  self.c.add(dx, f"{s.name}.dir.x"), self.c.add(dy, f"{s.name}.dir.y"),
                  self.c.add(_sign(lam), f"{s.name}.branch")]
        for t in todo:
            tx, ty = self.xy(t)
            consts += [self.c.add(tx - kx, f"{self.name(t)}.u"),
                       self.c.add(ty - ky, f"{self.name(t)}.v")]
        self.add(Step(StepKind.SLOT_TURN, tuple(todo), (k, s.carried) + tuple(todo),
                      tuple(consts), bodies=(g,),
                      note=f"`{self.bname(g)}` turns about {self.name(k)} so that its slot "
                           f"`{s.name}` passes through {self.name(s.carried)}"))
        return True

    def roll(self, k: int) -> bool:
        """A wheel's orientation from its partner's, through mesh or belt k."""
        if k in self.done_pairs:
            return False
        pair = self.m.pairs[k]
        for src, dst in ((pair.first, pair.second), (pair.second, pair.first)):
            w1, w2 = self.m.wheels[src], self.m.wheels[dst]
            b1, b2 = w1.body, w2.body
            if w1.center not in self.known or w2.center not in self.known:
                continue
            if not self.has_angle(b1) or self.has_angle(b2):
                continue
            fr = self.frame_of(b1)  # (called either way: it caches the body's frame)
            if b1 in self.angle_known:
                p, q = -1, -1
            else:
                assert fr is not None  # has_angle(b1), and no angle state
                p, q = fr[1:]
            (c1x, c1y), (c2x, c2y) = self.xy(w1.center), self.xy(w2.center)
            # the relation holds with φ from either center to the other (only its constant
            # changes, and that is taken from the sketch), so it is written from src to dst
            sign = 1.0 if pair.kind.value in (0, 3) else -1.0  # external mesh, crossed belt
            phi0 = _angle(c2x - c1x, c2y - c1y)
            a0: Value = 0.0
            if p >= 0:
                (px, py), (qx, qy) = self.xy(p), self.xy(q)
                a0 = _angle(qx - px, qy - py)
            consts = (self.c.add(self.radius(src), f"{w1.name}.r"),
                      self.c.add(self.radius(dst), f"{w2.name}.r"),
                      self.c.add(sign, f"{w1.name}-{w2.name}.sign"),
                      self.c.add(phi0, f"{w1.name}-{w2.name}.phi0"),
                      self.c.add(a0, f"{self.bname(b1)}.angle0"))
            kind = "meshes with" if pair.kind.is_mesh else "is belted to"
            # a body holding both centers turns the line between them with it: its angle
            # state then gives φ exactly (whole turns too)
            carrier = min(set(self.holders[w1.center]) & set(self.holders[w2.center]),
                          default=-1)
            self.steps.append(Step(StepKind.ROLL, (), (w1.center, w2.center, p, q), consts,
                                   bodies=(b1, b2, carrier),
                                   note=f"`{w2.name}` turns as it rolls: it {kind} "
                                        f"`{w1.name}`"))
            self.angle_known.add(b2)
            self.done_pairs.add(k)
            self.frame.pop(b2, None)
            self.touch(b2)
            return True
        return False

    def epicyclic(self, w: int) -> bool:
        """Wheel ``w`` (the planet) on its own body, its center A held by a carrier that turns
        about a known point O, rolling on two wheels of known orientation both centered at O:
        the carrier's and the planet's angles from the two rolling relations at once."""
        m = self.m
        W = m.wheels[w]
        a, bw = W.center, W.body
        if a in self.known or self.has_angle(bw):
            return False
        pairs = [k for k, pr in enumerate(m.pairs) if k not in self.done_pairs
                 and w in (pr.first, pr.second)]
        for k1, k2 in itertools.combinations(pairs, 2):
            others = [m.pairs[k].second if m.pairs[k].first == w else m.pairs[k].first
                      for k in (k1, k2)]
            w1, w2 = (m.wheels[o] for o in others)
            o = w1.center
            if w2.center != o or o not in self.known or not (self.has_angle(w1.body)
                                                             and self.has_angle(w2.body)):
                continue
            carriers = [b for b in self.holders[a] if b != bw and o in m.bodies[b].points
                        and not self.has_angle(b)]
            if len(carriers) != 1:
                continue
            c = carriers[0]
            signs = [1.0 if m.pairs[k].kind.value in (0, 3) else -1.0 for k in (k1, k2)]
            r1, r2, rw = self.radius(others[0]), self.radius(others[1]), self.radius(w)
            # (r_i + s_i r_w) θ_carrier − s_i r_w θ_planet = r_i θ_i, for i = 1, 2
            det = -(r1 + signs[0] * rw) * signs[1] * rw + (r2 + signs[1] * rw) * signs[0] * rw
            if np.min(np.abs(det)) <= 1e-9 * np.max(np.abs(rw * (r1 + r2 + rw))):
                continue
            refs = []
            consts = []
            a0: Value
            for wi in (w1, w2):
                if wi.body in self.angle_known:
                    p, q, a0 = -1, -1, 0.0
                else:
                    fr = self.frame_of(wi.body)
                    assert fr is not None  # has_angle(wi.body), and no angle state
                    _, p, q = fr
                    (px, py), (qx, qy) = self.xy(p), self.xy(q)
                    a0 = _angle(qx - px, qy - py)
                refs += [p, q]
                consts.append(self.c.add(a0, f"{self.bname(wi.body)}.angle0"))
            consts = [self.c.add(r1, f"{w1.name}.r"), self.c.add(r2, f"{w2.name}.r"),
                      self.c.add(rw, f"{W.name}.r"), self.c.add(signs[0], f"{w1.name}.sign"),
                      self.c.add(signs[1], f"{w2.name}.sign")] + consts
            self.steps.append(Step(StepKind.EPICYCLIC, (), (o, a, *refs), tuple(consts),
                                   bodies=(w1.body, w2.body, c, bw),
                                   note=f"`{self.bname(c)}` and `{W.name}` turn together: "
                                        f"`{W.name}` rolls on `{w1.name}` and `{w2.name}`"))
            for b in (c, bw):
                self.angle_known.add(b)
                self.frame.pop(b, None)
                self.touch(b)
            self.done_pairs.update((k1, k2))
            return True
        return False
