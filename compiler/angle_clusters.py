"""Linear relations among the bodies' angles, eliminated: clusters that turn as one, closed form.

A rotary drive between two bodies (θ_driven − θ_reference = law − initial), a prismatic
(θ_block − θ_guide = 0) and a rolling pair whose centers one body holds (with φ − φ0 = θ_carrier:
r1·θ1 ± r2·θ2 − (r1 ± r2)·θ_carrier = 0, all angles from the sketch) are linear in the bodies'
orientations. This module owns :class:`AngleClusters`, the planner's finder ``cluster``: it
writes those relations over the bodies whose orientation is not known yet, finds by Gaussian
elimination (the null space of the relations, on the model's own sketch) the bodies whose
orientations differ by a known, drive-dependent amount (an *angle class*), and takes the bodies
of one class that share points as one rigid frame for given drive values: every point p of it
is O + R(θ)·v_p(drives), O its one known point and θ its root body's turn. When one of its
points Q is also held by a body with one known point E (and no angle relation), Q is where the
circle about O of radius |v_Q| (drive-dependent) meets the circle about E: one ``CLUSTER`` step
places Q, turns the frame and places the rest, in closed form. Only classes that hold a wheel
are made frames (``WITH_WHEELS_ONLY`` says why). ``examples/wheel_linkage_2.mech`` is the
case: θ_arm = θ_w1 + swing, θ_w3 = θ_w1 − swing/3, θ_rod = θ_w3 + twist, so {w1, arm, w2,
w3, rod} turns about O1 and Q is a dyad from O1 and O4.

When instead a point Q of the frame is carried by a slot whose line is known, Q is where the
circle about O meets that line: a ``CLUSTER_LINE`` step (a slider on a line driven through a
gear train on a linkage). The step's layout (what ``runtime/clusters.py`` reads): ``points`` = (O,
E, Q, or for CLUSTER_LINE O, the line's two ends, Q; then for each point it places, in an
order where each parent comes first: the point, its parent point and the number of its body
in ``bodies``); ``bodies`` the cluster's bodies, the root first; ``consts`` = (|EQ| or Q's
offset from the line, the branch sign, each drive's sketched value, for each body and each
drive of the plan the coefficient α of that drive in the body's turn from the root, then each
placed point's sketched offset from its parent (x, y)). A body's turn from the root is
δ_b = Σ_k α_b,k·(drive_k − its sketched value); v_p = v_parent + R(δ_b)·offset_p, v_O = 0.
The coefficients depend on the wheels' radii, so they are computed per design; which bodies form
a class is decided on the model's own sketch.
"""

from __future__ import annotations

import numpy as np

from .model import GROUND, DriveKind
from .plan_state import PlannerState, Value, _sign
from .steps import Step, StepKind

__all__ = ["WITH_WHEELS_ONLY", "AngleClusters"]

#: Frames are made only of classes that hold a wheel. A frame of plain links (a four-bar or a
#: slider-crank driven between two moving links) would be a closed form too, but a closed
#: form keeps its side of O→E at a change point (a parallelogram's, where the circles touch)
#: and so goes on in the other assembly, where the numeric block it is now stops with M0607
#: (the branch guarantees of tests/test_branches.py and test_trust_gaps.py); wheels in a
#: linkage are what made blocks slow (rolling relations on unwrapped angles).
WITH_WHEELS_ONLY = True

#: a relation: ({body: coefficient}, drive or -1): Σ c_b·θ_b = drive_k − its initial (or 0)
_Relation = tuple[dict[int, Value], int]


class AngleClusters(PlannerState):
    """The angle-elimination step finder, as methods over the planner's state."""

    def _relations(self, radius) -> tuple[list[_Relation], list[int]]:
        """The linear relations among the bodies' angles (ground's left out: it never turns),
        with ``radius(w)`` each wheel's radius; and the rolling pairs they came from."""
        m = self.m
        out: list[_Relation] = []
        pairs: list[int] = []

        def add(coeffs: dict[int, Value], drive: int) -> None:
            row = {b: c for b, c in coeffs.items() if b != GROUND}
            if row:
                out.append((row, drive))

        for k, d in enumerate(m.drives):
            if d.kind is DriveKind.ROTARY and d.driven != d.reference:
                add({d.driven: 1.0, d.reference: -1.0}, k)
        for s in m.slots:
            if s.block is not None and s.block != s.body:
                add({s.block: 1.0, s.body: -1.0}, -1)
        for n, pair in enumerate(m.pairs):
            if n in self.done_pairs:
                continue
            w1, w2 = m.wheels[pair.first], m.wheels[pair.second]
            carriers = set(self.holders[w1.center]) & set(self.holders[w2.center])
            if not carriers:
                continue  # the line of centers is no body's: not linear in the angles
            c = min(carriers)
            sign = 1.0 if pair.kind.value in (0, 3) else -1.0
            r1, r2 = radius(pair.first), radius(pair.second)
            row: dict[int, Value] = {}
            for b, v in ((w1.body, r1), (w2.body, sign * r2), (c, -(r1 + sign * r2))):
                row[b] = row.get(b, 0.0) + v
            add(row, -1)
            pairs.append(n)
        return out, pairs

    def cluster(self) -> bool:
        rels, pairs = self._relations(lambda w: self.m.wheels[w].radius)
        free = {b for row, _ in rels for b in row if not self.has_angle(b)}
        if len(free) < 2:
            return False
        # the free bodies joined by relations, one group at a time (each group's elimination
        # is small even when the mechanism is large)
        parent = {b: b for b in free}

        def find(b: int) -> int:
            while parent[b] != b:
                parent[b] = parent[parent[b]]
                b = parent[b]
            return b

        for row, _ in rels:
            fb = [b for b in row if b in free]
            for b in fb[1:]:
                parent[find(b)] = find(fb[0])
        groups: dict[int, list[int]] = {}
        for b in sorted(free):
            groups.setdefault(find(b), []).append(b)
        return any(self._cluster_in(group, rels, pairs)
                   for group in sorted(groups.values()) if len(group) >= 2)

    def _cluster_in(self, free: list[int], rels: list[_Relation], pairs: list[int]) -> bool:
        """A CLUSTER step among the bodies ``free`` (one group joined by relations)."""
        col = {b: i for i, b in enumerate(free)}
        rows = [(row, k) for row, k in rels if any(b in col for b in row)]
        A = np.zeros((len(rows), len(free)))
        for i, (row, _) in enumerate(rows):
            for b, v in row.items():
                if b in col:
                    A[i, col[b]] = v
        if not np.isfinite(A).all():
            return False
        # the null space: bodies with equal rows in it differ by what the relations fix
        _, sv, vt = np.linalg.svd(A) if A.size else (None, np.zeros(0), np.eye(len(free)))
        scale = float(sv.max()) if sv.size else 1.0
        rank = int(np.sum(sv > 1e-9 * scale)) if scale > 0 else 0
        N = vt[rank:].T  # (free, nullity)
        if N.shape[1] == 0:
            return False
        classes: list[list[int]] = []
        for b in free:
            for cl in classes:
                if np.max(np.abs(N[col[b]] - N[col[cl[0]]])) < 1e-8:
                    cl.append(b)
                    break
            else:
                classes.append([b])
        wheel_bodies = {w.body for w in self.m.wheels}
        for cl in classes:
            if len(cl) < 2 or np.max(np.abs(N[col[cl[0]]])) < 1e-8:
                continue  # (a class with a null row is turned by known angles alone)
            if WITH_WHEELS_ONLY and not wheel_bodies & set(cl):
                continue
            for comp in self._components(cl):
                if self._cluster_step(comp, rows, free, pairs):
                    return True
        return False

    def _components(self, bodies: list[int]) -> list[list[int]]:
        """The bodies of one class grouped by the points they share."""
        parent = {b: b for b in bodies}

        def find(b: int) -> int:
            while parent[b] != b:
                parent[b] = parent[parent[b]]
                b = parent[b]
            return b

        inside = set(bodies)
        for b in bodies:
            for p in self.m.bodies[b].points:
                for h in self.holders[p]:
                    if h in inside:
                        parent[find(h)] = find(b)
        groups: dict[int, list[int]] = {}
        for b in bodies:
            groups.setdefault(find(b), []).append(b)
        return sorted(groups.values())

    def _cluster_step(self, comp: list[int], rows, free: list[int], pairs: list[int]) -> bool:
        m = self.m
        pts = sorted({p for b in comp for p in m.bodies[b].points})
        known = [p for p in pts if p in self.known]
        if len(known) != 1 or len(known) == len(pts):
            return False
        O = known[0]
        # the bodies and points of the frame must form a tree (a loop inside it would be a
        # closure the turns alone do not satisfy: left to a numeric block)
        if sum(len(set(m.bodies[b].points)) for b in comp) != len(comp) + len(pts) - 1:
            return False
        related = {b for row, _ in rows for b in row}
        inside = set(comp)
        if any(sl.body in inside and (sl.carried in pts or sl.block in inside)
               for sl in m.slots):
            return False  # a slot inside the frame: a closure the turns do not make
        for q in pts:
            if q in self.known:
                continue
            for b in self.holders[q]:
                if b in inside or b in related or self.frame_of(b) is not None:
                    continue
                kp = [p for p in m.bodies[b].points if p in self.known]
                if len(kp) != 1 or self.dist(O, kp[0]) <= self.same_place or \
                        len(set(m.bodies[b].points) & set(pts)) != 1:
                    continue  # (an arm through two points of the frame is no dyad)
                return self._add_cluster(comp, O, (kp[0],), q, free, pairs)
        for sl in m.slots:  # or a point of the frame on a known slot's line (circle–line)
            q = sl.carried
            if sl.block is None and q in pts and q not in self.known and sl.body not in inside \
                    and sl.start in self.known and sl.end in self.known:
                return self._add_cluster(comp, O, (sl.start, sl.end), q, free, pairs, sl.name)
        return False

    def _alphas(self, comp: list[int], free: list[int]) -> list[list[Value]] | None:
        """For each body of ``comp``, each drive's coefficient in its turn from the root
        (comp[0]), per design; None when a turn also reads a known body's angle."""
        m = self.m
        A_drives = len(m.drives)
        col = {b: i for i, b in enumerate(free)}
        root = comp[0]

        def matrices(radius):
            rel, _ = self._relations(radius)
            rel = [(row, k) for row, k in rel if any(b in col for b in row)]
            D = 1 if self.geo is None else self.geo.xy.shape[0]
            AU = np.zeros((D, len(rel), len(free)))
            AK = np.zeros((D, len(rel), len(m.bodies)))
            for i, (row, _) in enumerate(rel):
                for b, v in row.items():
                    if b in col:
                        AU[:, i, col[b]] = v
                    else:
                        AK[:, i, b] = v
            drive_of = np.array([k for _, k in rel])
            return AU, AK, drive_of

        # decided on the model's sketch: the known bodies' angles must cancel
        AU, AK, drive_of = matrices(lambda w: m.wheels[w].radius)
        pinv = np.linalg.pinv(np.swapaxes(AU, 1, 2))  # (1, rows, free)
        for b in comp[1:]:
            e = np.zeros(len(free))
            e[col[b]], e[col[root]] = 1.0, -1.0
            y = pinv[0] @ e
            if np.max(np.abs(AU[0].T @ y - e)) > 1e-9 or np.max(np.abs(AK[0].T @ y)) > 1e-9:
                return None
        bad = np.zeros(1, dtype=bool)
        if self.geo is not None:
            AU, AK, drive_of = matrices(self.radius)
            bad = ~np.isfinite(AU).all(axis=(1, 2))  # designs not valid (NaN radii)
            AU[bad] = 0.0
            pinv = np.linalg.pinv(np.swapaxes(AU, 1, 2))
        out: list[list[Value]] = []
        for b in comp:
            e = np.zeros(len(free))
            if b != root:
                e[col[b]], e[col[root]] = 1.0, -1.0
            y = pinv @ e  # (D, rows)
            alphas: list[Value] = []
            for k in range(A_drives):
                a = y[:, drive_of == k].sum(axis=1)
                a = np.where(np.abs(a) < 1e-12, 0.0, a)  # (rounding of an exact 0)
                a = np.where(bad, np.nan, a)
                alphas.append(float(a[0]) if self.geo is None else a)
            out.append(alphas)
        return out

    def _add_cluster(self, comp: list[int], O: int, to: tuple[int, ...], Q: int,
                     free: list[int], pairs: list[int], slot: str = "") -> bool:
        """The step: ``to`` is (E,) for a circle–circle (CLUSTER), or the two ends of the slot
        ``slot`` whose line Q is on (CLUSTER_LINE)."""
        m = self.m
        # the root: the body through O (the lowest such), then the others by how they connect
        root = min(b for b in comp if O in m.bodies[b].points)
        order = [root] + [b for b in comp if b != root]
        alphas = self._alphas(order, free)
        if alphas is None:
            return False
        number = {b: j for j, b in enumerate(order)}
        # each point from a parent already reached (breadth first from O)
        entries: list[tuple[int, int, int]] = []
        reached = {O}
        seen_bodies: set[int] = set()
        frontier = [O]
        while frontier:
            nxt = []
            for a in frontier:
                for b in self.holders[a]:
                    if b not in number or b in seen_bodies:
                        continue
                    seen_bodies.add(b)
                    for p in m.bodies[b].points:
                        if p not in reached:
                            reached.add(p)
                            entries.append((p, a, number[b]))
                            nxt.append(p)
            frontier = nxt
        (ox, oy), (qx, qy) = self.xy(O), self.xy(Q)
        names = ", ".join(f"`{self.bname(b)}`" for b in order)
        if len(to) == 1:
            E = to[0]
            ex, ey = self.xy(E)
            consts = [self.c.add(np.hypot(qx - ex, qy - ey), f"|{self.name(E)}{self.name(Q)}|")]
            side = (ex - ox) * (qy - oy) - (ey - oy) * (qx - ox)
            consts.append(self.c.add(_sign(side), f"{self.name(Q)}.branch"))
            left = bool(np.all(np.asarray(side) >= 0))
            kind = StepKind.CLUSTER
            note = (f"from {self.name(O)} and {self.name(E)} (circle–circle, "
                    f"{'left' if left else 'right'} of {self.name(O)}→{self.name(E)}); "
                    f"{names} turn as one about {self.name(O)}")
        else:  # as CIRCLE_LINE: Q's side offset from the line, and its side of the foot
            (px, py), (rx, ry) = self.xy(to[0]), self.xy(to[1])
            L = np.hypot(rx - px, ry - py)
            ux, uy = (rx - px) / L, (ry - py) / L
            off = -(qx - px) * uy + (qy - py) * ux
            bx, by = px - off * uy, py + off * ux
            along = (qx - bx) * ux + (qy - by) * uy - ((ox - bx) * ux + (oy - by) * uy)
            consts = [self.c.add(off, f"{self.name(Q)}.offset"),
                      self.c.add(_sign(along), f"{self.name(Q)}.branch")]
            kind = StepKind.CLUSTER_LINE
            note = (f"on the line of `{slot}` at a drive-dependent distance from "
                    f"{self.name(O)} (circle–line); {names} turn as one about {self.name(O)}")
        for k, d in enumerate(m.drives):
            consts.append(self.c.add(self.initial(k), f"{d.name}.initial"))
        for j, b in enumerate(order):
            for k, d in enumerate(m.drives):
                consts.append(self.c.add(alphas[j][k], f"{self.bname(b)}.turn.{d.name}"))
        flat: list[int] = [O, *to, Q]
        for p, a, j in entries:
            (px, py), (ax, ay) = self.xy(p), self.xy(a)
            consts += [self.c.add(px - ax, f"{self.name(p)}.dx"),
                       self.c.add(py - ay, f"{self.name(p)}.dy")]
            flat += [p, a, j]
        self.add(Step(kind, tuple(p for p, _, _ in entries), tuple(flat),
                      tuple(consts), bodies=tuple(order), note=note))
        for b in order:
            self.angle_known.add(b)
            self.frame.pop(b, None)
        self.touch(*order)
        for n in pairs:  # the rolling relations inside the cluster hold by construction
            pair = m.pairs[n]
            if m.wheels[pair.first].body in number and m.wheels[pair.second].body in number:
                self.done_pairs.add(n)
        return True
