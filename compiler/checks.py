"""Checks of a resolved Model that need no rigidity analysis.

Each check reports in the user's words, on the declarations involved. They run after
``resolve`` has built the Model; a Model with any error here does not go on to later stages.
"""

from __future__ import annotations

import math

from .diagnostics import Diagnostics, Label
from .model import GROUND, BodyKind, DriveKind, Model, PairKind, PointKind, Wheel
from .values import fmt

__all__ = ["SKETCH_RANGE", "check_model", "sketch_extent", "sketch_scale", "sketch_tolerance"]

#: The sizes of sketch double precision resolves (length unit): the solvers square lengths, so
#: a sketch must stay well inside the square root of the floating-point range (M0528).
SKETCH_RANGE = (1e-100, 1e100)

#: The fewest significant digits a sketch must keep between its size and its distance from
#: the origin (M0528): 10⁻⁹ of the coordinates is the finest difference the checks resolve.
_DIGITS = 1e-9
_EPS = 2.0 ** -52


def sketch_scale(model: Model) -> float:
    """The mechanism's size (length unit): the largest coordinate or wheel radius; 1 for a
    sketch that is all at the origin. Every "same place" decision scales with it, so that a
    mechanism drawn 10⁻¹¹ or 10¹¹ times as large is judged the same."""
    sizes = [abs(c) for p in model.points for c in (p.x, p.y) if math.isfinite(c)]
    sizes += [w.radius for w in model.wheels if math.isfinite(w.radius) and w.radius > 0]
    big = max(sizes, default=0.0)
    return big if big > 0 else 1.0


def sketch_extent(model: Model) -> float:
    """The mechanism's extent (length unit): its bounding box's larger side, or its largest
    wheel radius; 0 for a sketch all at one place."""
    xs = [p.x for p in model.points if math.isfinite(p.x)]
    ys = [p.y for p in model.points if math.isfinite(p.y)]
    box = max(max(xs) - min(xs), max(ys) - min(ys)) if xs and ys else 0.0
    return max([box] + [w.radius for w in model.wheels if math.isfinite(w.radius)])


def sketch_tolerance(model: Model) -> float:
    """How far apart two sketched places may be and still count as the same (length unit):
    10⁻⁷ of the mechanism's extent, but never below the rounding of its coordinates (a
    mechanism 1 cm across 1 km from the origin is judged by its centimetre, not by the
    kilometre, and not finer than its coordinates' last digits)."""
    far, extent = sketch_scale(model), sketch_extent(model)
    if not extent > 0:
        return 1e-7 * far
    return max(1e-7 * extent, 64 * _EPS * far)


def check_model(model: Model, diags: Diagnostics) -> None:
    """Report every structural and sketch problem of ``model`` into ``diags``."""
    _Checker(model, diags).run()


class _Checker:
    def __init__(self, model: Model, diags: Diagnostics):
        self.m = model
        self.d = diags
        self.tol = sketch_tolerance(model)
        self.u = model.unit
        self.holders: list[list[int]] = [[] for _ in model.points]
        for b, body in enumerate(model.bodies):
            for p in body.points:
                self.holders[p].append(b)

    def L(self, v: float) -> str:
        return f"{fmt(v)} {self.u}"

    def pname(self, i: int) -> str:
        return self.m.points[i].name

    def bname(self, b: int) -> str:
        return self.m.bodies[b].name

    def dist(self, a: int, b: int) -> float:
        p, q = self.m.points[a], self.m.points[b]
        return math.hypot(q.x - p.x, q.y - p.y)

    def run(self) -> None:
        if not self.finite() or not self.resolvable():
            return  # every later check measures the sketch
        self.points()
        self.links()
        self.slots()
        self.wheels()
        self.pairs()
        self.drives()

    def finite(self) -> bool:
        """No position or wheel size that is not a finite number (a placed part can overflow
        where each expression did not)."""
        ok = True
        for p in self.m.points:
            if not (math.isfinite(p.x) and math.isfinite(p.y)):
                self.d.error("M0404", f"the position of `{p.name}` is not a finite number",
                             p.origin, f"at ({fmt(p.x)}, {fmt(p.y)})",
                             help="check the magnitudes that place this point")
                ok = False
        for w in self.m.wheels:
            if not math.isfinite(w.radius):
                self.d.error("M0404", f"the size of wheel `{w.name}` is not a finite number",
                             w.origin, f"radius {self.L(w.radius)}",
                             help="check the magnitudes of its radius, teeth and module")
                ok = False
        return ok

    def resolvable(self) -> bool:
        """The sketch's size is one double precision can simulate (M0528)."""
        m = self.m
        coords = [(p.x, p.y) for p in m.points]
        if not coords:
            return True
        xs, ys = [c[0] for c in coords], [c[1] for c in coords]
        extent = max(max(xs) - min(xs), max(ys) - min(ys),
                     max((w.radius for w in m.wheels), default=0.0))
        far = max(max(abs(v) for v in xs), max(abs(v) for v in ys))
        lo, hi = SKETCH_RANGE
        if extent == 0:
            return True  # all at one place: the structural checks say what is wrong
        if extent < lo or far > hi:
            why = (f"its size is {self.L(extent)}, below {self.L(lo)}" if extent < lo else
                   f"its coordinates reach {self.L(far)}, beyond {self.L(hi)}")
        elif extent < _DIGITS * far:
            why = (f"it is {self.L(extent)} across but {self.L(far)} from the origin: its "
                   "points differ only in their last digits")
        else:
            return True
        self.d.error("M0528", f"the sketch of `{m.name}` cannot be resolved in double "
                              "precision", m.origin, "this mechanism", notes=[why],
                     help="choose a length unit that gives the mechanism a size nearer 1 "
                          "(`units mm`, `units m`), and place it near the origin")
        return False

    def points(self) -> None:
        m = self.m
        for i, p in enumerate(m.points):
            bodies = self.holders[i]
            if not bodies:
                used = [s.name for s in m.slots if s.carried == i]
                notes = [f"slot `{used[0]}` carries it, but a slot only guides a point that a "
                         "body holds"] if used else []
                self.d.error("M0501", f"`{p.name}` belongs to no body", p.origin,
                             "not part of any link, wheel or ground", notes=notes,
                             help=f"list `{p.name}` in a link, e.g. `link l = [{p.name}, ...]`, "
                                  "or remove it")
            elif p.kind is PointKind.TRACER and len(bodies) > 1:
                names = ", ".join(f"`{self.bname(b)}`" for b in bodies)
                self.d.error("M0502", f"tracer point `{p.name}` is on {len(bodies)} bodies "
                                      f"({names})", p.origin, "a `point` rides on one body",
                             secondary=[Label(m.bodies[b].origin, "holds it")
                                        for b in bodies if b != GROUND][:3],
                             help=f"declare it as `joint {p.name} = ...` if it joins these "
                                  "bodies")

    def links(self) -> None:
        m = self.m
        for body in m.bodies:
            if body.kind is not BodyKind.LINK:
                continue
            if len(body.points) < 2:
                have = "no points" if not body.points else \
                    f"only `{self.pname(body.points[0])}`"
                self.d.error("M0503", f"link `{body.name}` has {have}", body.origin,
                             "a link needs at least two points",
                             help="list two or more points: `link l = [A, B]`")
            elif all(m.points[p].kind is PointKind.GROUND for p in body.points):
                self.d.error("M0504", f"link `{body.name}` joins only ground points",
                             body.origin, "all its points are fixed to the frame",
                             notes=["ground points already form one rigid body"],
                             help="remove the link, or declare its moving points with `joint`")

    def slots(self) -> None:
        m = self.m
        for s in m.slots:
            what = "prismatic" if s.is_prismatic else "slot"
            body = m.bodies[s.body]
            for p, part in ((s.start, "start"), (s.end, "end")):
                if p in body.points:
                    continue
                fix = (f"declare `{self.pname(p)}` with `ground`" if s.body == GROUND else
                       f"add `{self.pname(p)}` to `{body.name}`")
                self.d.error("M0507", f"{what} `{s.name}` runs on `{body.name}`, which does not "
                                      f"hold `{self.pname(p)}`", s.span_of(part),
                             f"`{self.pname(p)}` is not a point of `{body.name}`",
                             secondary=[Label(s.span_of("body"), "the guiding body")],
                             help=f"{fix}, or run the {what} between points of that body")
            if any(p not in body.points for p in (s.start, s.end)):
                continue  # its line is not known on its body: nothing more to check
            length = self.dist(s.start, s.end)
            if length <= self.tol:
                self.d.error("M0506", f"the ends of {what} `{s.name}` are at the same place",
                             s.origin, f"`{self.pname(s.start)}` and `{self.pname(s.end)}` "
                                       "coincide",
                             help="the two ends give the slot its direction: move one of them")
                continue
            if s.block is not None:  # a prismatic joint
                block = m.bodies[s.block]
                if s.block == s.body:
                    self.d.error("M0511", f"prismatic `{s.name}` slides `{block.name}` along "
                                          "itself", s.span_of("block"),
                                 "block and guide are one body",
                                 secondary=[Label(s.span_of("body"), "the guide")],
                                 help="the block must be a different body from the guide")
                elif s.carried not in block.points:
                    self.d.error("M0510", f"`{block.name}` does not hold "
                                          f"`{self.pname(s.carried)}`", s.span_of("carried"),
                                 f"the point after `at` must be on `{block.name}`",
                                 secondary=[Label(s.span_of("block"), "the block")],
                                 help=f"add `{self.pname(s.carried)}` to `{block.name}`")
            elif s.carried in body.points:
                self.d.error("M0508", f"slot `{s.name}` carries `{self.pname(s.carried)}`, a "
                                      f"point of its own body `{body.name}`",
                             s.span_of("carried"),
                             "a point cannot slide on its own body",
                             help="the carried point belongs to another body (a pin in the "
                                  "slot)")
            off = self._off_line(s.carried, s.start, s.end)
            if off > self.tol:
                self.d.error("M0509", f"`{self.pname(s.carried)}` is {self.L(off)} off the line "
                                      f"of {what} `{s.name}` in the sketch",
                             s.span_of("carried"),
                             f"not on the line through `{self.pname(s.start)}` and "
                             f"`{self.pname(s.end)}`",
                             secondary=[Label(m.points[s.carried].origin, "placed here")],
                             help=f"place `{self.pname(s.carried)}` on the line, e.g. with "
                                  f"`intersect(circle(...), line({self.pname(s.start)}, "
                                  f"{self.pname(s.end)}), near ...)`")

    def _off_line(self, c: int, a: int, b: int) -> float:
        p, q, r = self.m.points[a], self.m.points[b], self.m.points[c]
        lx, ly = q.x - p.x, q.y - p.y
        return abs((r.x - p.x) * ly - (r.y - p.y) * lx) / math.hypot(lx, ly)

    def wheels(self) -> None:
        m = self.m
        for w in m.wheels:
            if not (w.radius > 0) and not (w.teeth is not None and w.teeth <= 0):
                self.d.error("M0518", f"wheel `{w.name}` must have a positive size, found "
                                      f"radius {self.L(w.radius)}", w.origin, "not positive",
                             help="give a positive `radius`, or `teeth` and `module`")
            if w.teeth is not None and w.teeth <= 0:
                self.d.error("M0518", f"wheel `{w.name}` has {w.teeth} teeth", w.origin,
                             "needs at least one tooth", help="give the gear a positive number "
                                                             "of teeth")
            if w.own_body and len(self.holders[w.center]) < 2:
                c = self.pname(w.center)
                self.d.error("M0516", f"the center `{c}` of wheel `{w.name}` is on no other "
                                      "body", w.origin, "the wheel has nothing to pivot on",
                             help=f"make `{c}` a ground point or a point of a link, or fix the "
                                  f"wheel to a body with `on`")

    def pairs(self) -> None:
        m = self.m
        seen: dict[frozenset, int] = {}
        for n, pair in enumerate(m.pairs):
            a, b = m.wheels[pair.first], m.wheels[pair.second]
            what = "mesh" if pair.kind.is_mesh else "belt"
            if pair.first == pair.second:
                self.d.error("M0514", f"wheel `{a.name}` is paired with itself", pair.origin,
                             f"a {what} joins two different wheels",
                             help="name the other wheel")
                continue
            key = frozenset((pair.first, pair.second))
            if key in seen:
                self.d.error("M0524", f"`{a.name}` and `{b.name}` are paired twice",
                             pair.origin, "again here",
                             secondary=[Label(m.pairs[seen[key]].origin, "first here")],
                             help="remove one of them")
                continue
            seen[key] = n
            if a.body == b.body:
                self.d.error("M0523", f"`{a.name}` and `{b.name}` are fixed to one body "
                                      f"(`{self.bname(a.body)}`)", pair.origin,
                             "they turn together and cannot roll on each other",
                             help="let one of them pivot on its own (drop its `on`)")
                continue
            if not (a.radius > 0 and b.radius > 0):
                continue
            if pair.kind.is_mesh and not self._modules_match(pair.origin, a, b):
                continue
            d = self.dist(a.center, b.center)
            ra, rb = a.radius, b.radius
            if pair.kind is PairKind.EXTERNAL or pair.kind is PairKind.INTERNAL:
                if pair.kind is PairKind.INTERNAL and abs(ra - rb) <= self.tol:
                    self.d.error("M0519", f"an internal mesh needs wheels of different sizes; "
                                          f"`{a.name}` and `{b.name}` both have radius "
                                          f"{self.L(ra)}", pair.origin, "equal radii",
                                 help="an internal mesh puts a small pinion inside a larger "
                                      "ring")
                    continue
                need = ra + rb if pair.kind is PairKind.EXTERNAL else abs(ra - rb)
                if abs(d - need) > self.tol:
                    rule = (f"r1 + r2 = {self.L(ra)} + {self.L(rb)}" if pair.kind is
                            PairKind.EXTERNAL else f"|r1 - r2| = |{self.L(ra)} - {self.L(rb)}|")
                    kind = "externally" if pair.kind is PairKind.EXTERNAL else "internally"
                    self.d.error("M0515", f"wheels `{a.name}` and `{b.name}` do not touch: "
                                          f"their centers are {self.L(d)} apart, but meshing "
                                          f"{kind} needs {self.L(need)}", pair.origin,
                                 f"centers {self.L(d)} apart, {self.L(need)} needed",
                                 notes=[f"{kind} meshing wheels have their centers {rule} "
                                        "apart"],
                                 secondary=[Label(a.origin, f"radius {self.L(ra)}"),
                                            Label(b.origin, f"radius {self.L(rb)}")],
                                 help=self._mesh_help(a, b, need, d))
            else:
                need = ra + rb if pair.kind is PairKind.CROSSED else abs(ra - rb)
                if d <= need + self.tol:
                    how = "a crossed belt" if pair.kind is PairKind.CROSSED else "a belt"
                    self.d.error("M0520", f"the pulleys `{a.name}` and `{b.name}` are too close "
                                          f"for {how}: centers {self.L(d)} apart, more than "
                                          f"{self.L(need)} needed", pair.origin,
                                 "the belt cannot wrap both pulleys",
                                 help="move the pulleys apart or make them smaller")

    def _modules_match(self, origin, a: Wheel, b: Wheel) -> bool:
        """Gear teeth mesh only with teeth of one size: two gears (teeth and module) in a mesh
        need the same module (a wheel given by its radius is a friction wheel: any size)."""
        if a.module is None or b.module is None:
            return True
        if abs(a.module - b.module) <= 1e-9 * max(a.module, b.module):
            return True
        self.d.error("M0526", f"gears `{a.name}` and `{b.name}` cannot mesh: their modules "
                              f"differ ({self.L(a.module)} and {self.L(b.module)})", origin,
                     "teeth of different sizes",
                     secondary=[Label(a.origin, f"module {self.L(a.module)}"),
                                Label(b.origin, f"module {self.L(b.module)}")],
                     notes=["meshing gears have teeth of one size: the same module"],
                     help=f"give both gears one module, e.g. `module {fmt(a.module)} "
                          f"{self.u}` for `{b.name}`")
        return False

    def _mesh_help(self, a: Wheel, b: Wheel, need: float, d: float) -> str:
        if d > 0 and math.isfinite(d):
            return (f"move `{self.pname(b.center)}` to {self.L(need)} from "
                    f"`{self.pname(a.center)}`, or change the radii to match {self.L(d)}")
        return "move the centers apart"

    def drives(self) -> None:
        m = self.m
        seen: dict[tuple, int] = {}
        for n, dr in enumerate(m.drives):
            key: tuple
            if dr.slot is not None:
                key = (dr.kind, dr.slot)
            elif dr.kind is DriveKind.LINEAR_BETWEEN:
                key = (dr.kind, frozenset(dr.points[:2]))
            else:  # the same two bodies turned against each other at the same joint
                key = (dr.kind, frozenset((dr.reference, dr.driven)), dr.points[1])
            if key in seen:
                first = m.drives[seen[key]]
                self.d.error("M0525", f"drives `{first.name}` and `{dr.name}` drive the same "
                                      "motion", dr.origin, "a second drive here",
                             secondary=[Label(first.origin, "the first drive")],
                             help="remove one of them; one motion takes one drive")
                continue
            seen[key] = n
