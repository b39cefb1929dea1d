"""Parts: `use NAME = PART(ARGS) [at VEC] [rotate ANGLE] [mirror]` (LANGUAGE.md §4).

A use places a copy of another mechanism (the part) inside the one being resolved. The part is
resolved again, on its own scope, with the use's arguments given from outside: a param argument
replaces the param's value (checked against its kind of quantity and its range); a point argument
binds the part's point to an outer point (a port), so the part's sketch is computed from where
that outer point is. The part's sketch is then placed: mirrored in its own y axis (left and
right swapped), rotated, moved by the offset, and converted to the outer mechanism's length
unit.

What the part brings in is named under the use: its points, links, wheels and slots become
`NAME.B`, `NAME.crank`, ...; its meshes, belts and traces come along; its drives and `simulate`
do not (the outer mechanism drives the machine). A link of the part whose points all lie on one
body already there (the outer crank a leg is hung on, the ground) is that body, not a second copy.

Diagnostics raised while resolving the part point into the part and, through a note and a
secondary label, to the use (``annotate_parts`` does the same for the later stages).

This module resolves the parts and names what they bring in; copying their points, bodies,
wheels, slots, pairs and traces into the outer Model is ``merge.py``'s job.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass, field

from . import ast
from .building import ModelBuilder
from .diagnostics import Diagnostic, Diagnostics, Label
from .imports import FileUnit
from .model import BodyKind, Model, PartUse
from .names import NAMED_STMTS, Def, Given
from .suggest import closest
from .units import ANGLE, LENGTH, LENGTH_UNITS
from .values import EvalFail, Vec, dotted_name, fmt

__all__ = ["Instance", "Instancing", "Placement", "annotate_parts", "part_unit"]


@dataclass(frozen=True, slots=True)
class Placement:
    """Part frame → outer frame: mirror (x → −x, left and right swapped), scale to the outer
    unit, rotate, move."""

    dx: float = 0.0
    dy: float = 0.0
    angle: float = 0.0
    mirror: bool = False
    scale: float = 1.0  # the part's length unit in the outer one

    def forward(self, x: float, y: float) -> tuple[float, float]:
        if self.mirror:
            x = -x
        x, y = x * self.scale, y * self.scale
        c, s = math.cos(self.angle), math.sin(self.angle)
        return self.dx + c * x - s * y, self.dy + s * x + c * y

    def inverse(self, X: float, Y: float) -> tuple[float, float]:
        x, y = X - self.dx, Y - self.dy
        c, s = math.cos(self.angle), math.sin(self.angle)
        x, y = (c * x + s * y) / self.scale, (-s * x + c * y) / self.scale
        return (-x, y) if self.mirror else (x, y)


@dataclass(eq=False)
class _PartItem:
    """The node of a name brought in by a use (``leg.B``): it has no expression of its own."""

    use: ast.UseDecl
    name: str


@dataclass(eq=False)
class Instance:
    """One use resolved: the part's Model, where it is placed and how its indices map into the
    outer Model (filled in by ``merge.py``)."""

    decl: ast.UseDecl
    model: Model
    placement: Placement
    ports: dict[str, ast.Ident]  # part point name -> the outer point it is bound to
    prefix: str
    part_use: PartUse | None
    points: dict[int, int] = field(default_factory=dict)  # part point -> outer point
    bodies: dict[int, int] = field(default_factory=dict)  # part body -> outer body
    wheels: dict[int, int] = field(default_factory=dict)  # part wheel -> outer wheel


def part_unit(part: ast.Mechanism) -> str:
    """The length unit a part's own `units` statement sets (default mm)."""
    for s in part.body:
        if isinstance(s, ast.Units) and s.unit.name in LENGTH_UNITS:
            return s.unit.name
    return "mm"


class Instancing(ModelBuilder):
    """The passes that resolve the parts a mechanism uses and name what they bring in."""

    def _instances(self, uses: list[ast.UseDecl]) -> list[Instance]:
        out = []
        for u in self._use_order(uses):
            inst = self._instance(u)
            if inst is None:
                self.scope.failed_uses.add(u.name.name)
                self.incomplete = True
            else:
                out.append(inst)
        return out

    def _use_order(self, uses: list[ast.UseDecl]) -> list[ast.UseDecl]:
        """Uses in an order where each comes after the uses its arguments refer to (through
        outer points defined from a part's points, too)."""
        mine = {u.name.name: u for u in uses if self.scope.names[u.name.name].node is u}

        def deps(u: ast.UseDecl) -> set[str]:
            found: set[str] = set()
            seen: set[int] = set()
            stack = [a.value for a in u.args] + [e for e in (u.at, u.rotate) if e is not None]
            while stack:
                for sub in ast.iter_exprs(stack.pop()):
                    if not isinstance(sub, ast.Name):
                        continue
                    d = self.scope.names.get(sub.name)
                    if d is None or id(d) in seen:
                        continue
                    seen.add(id(d))
                    if d.kind == "use":
                        found.add(sub.name)
                    elif isinstance(d.node, (ast.PointDecl, ast.Param)):
                        stack.append(d.node.value)
            return found & set(mine)

        order: list[ast.UseDecl] = []
        state: dict[str, int] = {}  # 1 visiting, 2 done

        def visit(name: str, path: list[str]) -> None:
            if state.get(name) == 2:
                return
            if state.get(name) == 1:
                cycle = path[path.index(name):] + [name]
                u = mine[name]
                self.diags.error("M0209", f"`{name}` is placed in terms of itself",
                                 u.name.span, "part of the cycle",
                                 notes=["the cycle: " + " → ".join(f"`{c}`" for c in cycle)],
                                 help="bind the parts to points that do not depend on each "
                                      "other")
                self.scope.failed_uses.update(cycle)
                return
            state[name] = 1
            for dep in sorted(deps(mine[name])):
                visit(dep, path + [name])
            state[name] = 2
            if name not in self.scope.failed_uses:
                order.append(mine[name])

        for name in mine:
            visit(name, [])
        return [u for u in order if u.name.name not in self.scope.failed_uses]

    def _instance(self, u: ast.UseDecl) -> Instance | None:
        res = self.res
        assert self.scope.parent is not None  # a mechanism's scope is inside its file's
        d = self.scope.parent.find(u.part.name)  # mechanisms live in the file's scope
        if d is None:
            res.unknown(self.scope, u.part, "mechanism", ("mechanism",), self.name)
            return None
        if d.kind != "mechanism":
            res.wrong_kind(d, u.part, "mechanism")
            return None
        part: ast.Mechanism = d.node
        chain = [*self.users, self.mech]
        if part in chain:
            names = [m.name.name for m in chain[chain.index(part):]] + [part.name.name]
            self.diags.error("M0215", f"`{part.name.name}` is used inside itself",
                             u.part.span, "used here",
                             notes=["the chain of uses: " + " → ".join(f"`{n}`" for n in names)],
                             help="a part cannot contain itself; split out what both share")
            return None
        part_file = next((f for f in res.files.values() if f.scope is d.scope), None)
        if part_file is None:  # pragma: no cover - every mechanism comes from a loaded file
            return None
        placement = self._placement(u, part)
        if placement is None:
            return None
        overrides, ports = self._arguments(u, part, part_file, placement)
        if overrides is None:
            return None
        # the part's reports go to a list of their own first: each gets the use's note, and one
        # already reported (the part checked on its own) is enriched with it, not dropped
        outer_diags, found = res.diags, Diagnostics()
        res.diags = found
        try:
            builder = type(self)(res, part_file, part, overrides=overrides,
                                 users=(*self.users, self.mech))
            builder.scope.prefix = self.scope.prefix + u.name.name + "."
            model = builder.run()
        finally:
            res.diags = outer_diags
        pu = self._part_use(u, part)
        for diag in found:
            outer_diags.add_or_enrich(_with_use(diag, pu) if pu is not None else diag)
        if model is None or found.has_errors:
            return None
        if ports:
            self._check_shape(u, part, part_file, model, overrides, ports)
        inst = Instance(u, model, placement, ports, u.name.name + ".", pu)
        self._register(inst)
        return inst

    def _check_shape(self, u: ast.UseDecl, part: ast.Mechanism, part_file: FileUnit,
                     model: Model, overrides: dict[str, Given],
                     ports: dict[str, ast.Ident]) -> None:
        """Warn when the bound points make a link of the part longer or shorter than the part's
        own sketch (with the use's params) has it: the part's params then no longer say what
        the part is (a 25 mm crank in a part whose `crank_length` is 18 mm)."""
        res = self.res
        outer_diags, res.diags = res.diags, Diagnostics()
        try:
            own = type(self)(res, part_file, part, overrides={
                k: v for k, v in overrides.items() if k not in ports},
                users=(*self.users, self.mech)).run()
        finally:
            res.diags = outer_diags
        if own is None:
            return
        where = {p.name: (p.x, p.y) for p in own.points}
        changed = []
        # relative to the part's size, not to its length unit (a part 1e-11 units across)
        size = max((abs(c) for xy in where.values() for c in xy), default=0.0) or 1.0
        for b in model.bodies[1:]:
            names = [model.points[i].name for i in b.points]
            here = {n: (model.points[i].x, model.points[i].y) for n, i in zip(names, b.points)}
            for n1, n2 in itertools.combinations(names, 2):
                if n1 not in where or n2 not in where:
                    continue
                d_here = math.dist(here[n1], here[n2])
                d_own = math.dist(where[n1], where[n2])
                if abs(d_here - d_own) > 1e-6 * max(1e-3 * size, d_own):
                    changed.append((b, n1, n2, d_here, d_own))
                    break
        if not changed:
            return
        unit = part_unit(part)
        b, n1, n2, d_here, d_own = changed[0]
        more = f" (and {len(changed) - 1} more link{'s' * (len(changed) > 2)})" \
            if len(changed) > 1 else ""
        bound = ", ".join(f"`{n}`" for n in ports)
        self.diags.warning(
            "M0217", f"the points bound in `use {u.name.name}` make `{b.name}` of part "
                     f"`{part.name.name}` {fmt(d_here)} {unit} from {n1} to {n2}, where the "
                     f"part's own sketch has {fmt(d_own)} {unit}{more}", u.span,
            f"binds {bound}", secondary=[Label(b.origin, f"`{b.name}` in the part")],
            help="set the part's params to fit the points it is bound to, or bind points "
                 "that fit the part")

    def _placement(self, u: ast.UseDecl, part: ast.Mechanism) -> Placement | None:
        for word, again, first in u.repeated:
            self.diags.error("M0210", f"`{word}` is given twice in `use {u.name.name}`", again,
                             "again here", secondary=[Label(first, "first given here")],
                             help=f"keep one `{word}`")
        if u.repeated:
            return None
        ev = self.ev(where=f"in `use {u.name.name}`")
        dx = dy = angle = 0.0
        try:
            if u.at is not None:
                v = ev.expect_vec(ev.eval(u.at), u.at.span, "where a part is placed (`at`)")
                dx, dy = v.x, v.y
            if u.rotate is not None:
                angle = ev.const(ev.expect(ev.eval(u.rotate), ANGLE, u.rotate.span,
                                           "a part's rotation"), u.rotate.span,
                                 "a part's rotation")
        except EvalFail:
            return None
        if not all(math.isfinite(x) for x in (dx, dy, angle)):
            return None
        scale = LENGTH_UNITS[part_unit(part)] / LENGTH_UNITS[self.unit]
        return Placement(dx, dy, angle, u.mirror, scale)

    def _arguments(self, u: ast.UseDecl, part: ast.Mechanism, part_file: FileUnit,
                   placement: Placement,
                   ) -> tuple[dict[str, Given] | None, dict[str, ast.Ident]]:
        res = self.res
        decls = {s.name.name: s for s in part.body if isinstance(s, NAMED_STMTS)}
        settable = [n for n, s in decls.items() if isinstance(s, (ast.Param, ast.PointDecl))]
        overrides: dict[str, Given] = {}
        ports: dict[str, ast.Ident] = {}
        given: dict[str, ast.UseArg] = {}
        ok = True
        ev = self.ev(where=f"in `use {u.name.name}`")
        for arg in u.args:
            name = arg.name.name
            if name in given:
                self.diags.error("M0210", f"`{name}` is given twice", arg.name.span,
                                 "again here", secondary=[Label(given[name].name.span,
                                                                "first given here")],
                                 help=f"keep one `{name} = ...`")
                ok = False
                continue
            given[name] = arg
            target = decls.get(name)
            if target is None and "." in name:
                inner = name.split(".", 1)[0]
                self.diags.error("M0216", f"`{name}` is inside part `{inner}` of "
                                          f"`{part.name.name}`: a use binds the part's own "
                                          "points only", arg.name.span, "a point of a part's part",
                                 help=f"in `{part.name.name}`, bind `{name}` to a point of "
                                      f"`{part.name.name}`, and bind that point here")
                ok = False
                continue
            if target is None:
                fd = part_file.scope.names.get(name)
                if fd is not None and fd.kind == "param":
                    assert part_file.sf is not None  # it holds the part: it was read
                    self.diags.error("M0216", f"`{name}` is a file-level param of "
                                              f"`{part_file.sf.path}`, not a param of part "
                                              f"`{part.name.name}`", arg.name.span,
                                     "not the part's own param",
                                     secondary=[Label(fd.ident.span, "declared here")],
                                     help="a use sets the params declared inside the part's "
                                          "`mechanism { ... }`; move the param there")
                else:
                    guess = closest(name, settable)
                    self.diags.error("M0201", f"part `{part.name.name}` has no param or point "
                                              f"`{name}`", arg.name.span, "not in the part",
                                     secondary=[Label(part.name.span, "the part")],
                                     help=f"did you mean `{guess}`?" if guess else
                                     "its params and points are: " +
                                     ", ".join(f"`{n}`" for n in settable))
                ok = False
                continue
            if isinstance(target, ast.Param):
                try:
                    overrides[name] = (ev.eval(arg.value), arg.value.span, self.unit)
                except EvalFail:
                    ok = False
                continue
            if not isinstance(target, ast.PointDecl):
                kind = type(target).__name__.replace("Decl", "").lower()
                self.diags.error("M0216", f"`{name}` is a {kind} of part `{part.name.name}`; "
                                          "a use sets params and binds points", arg.name.span,
                                 "neither a param nor a point",
                                 secondary=[Label(target.name.span, "declared here")],
                                 help="bind the points of that body instead")
                ok = False
                continue
            outer = dotted_name(arg.value)
            if outer is None:
                self.diags.error("M0216", f"`{name}` is a point of part `{part.name.name}`; it "
                                          "is bound to a point, not set to a value",
                                 arg.value.span, "not a point's name",
                                 secondary=[Label(target.name.span, "the part's point")],
                                 help=f"name a point of this mechanism, as in `{name} = "
                                      f"{name}`; to move the part use `at` and `rotate`")
                ok = False
                continue
            ident = ast.Ident(outer, arg.value.span)
            od = self.ref(ident, ("ground", "joint", "point"), "point")
            if od is None:
                ok = False
                continue
            if target.kind == "ground" and od.kind != "ground":
                self.diags.error("M0216", f"`{name}` is a ground point of part "
                                          f"`{part.name.name}`, but `{outer}` is not a ground "
                                          "point", arg.value.span, "not on ground",
                                 secondary=[Label(target.span, "a ground point of the part")],
                                 help="the part's ground is this mechanism's ground: bind "
                                      f"`{name}` to a `ground` point")
                ok = False
                continue
            try:
                v = res.value_of(od, self.unit, self.name)
            except EvalFail:
                ok = False
                continue
            twin = next((n for n, other in ports.items() if
                         self.scope.find(other.name) is od), None)
            if twin is not None:
                self.diags.error("M0216", f"`{twin}` and `{name}` of part `{part.name.name}` are "
                                          f"both bound to `{outer}`", arg.value.span,
                                 f"`{outer}` again", secondary=[Label(ports[twin].span,
                                                                      "bound here first")],
                                 help="bind each point of the part to its own point")
                ok = False
                continue
            assert isinstance(v, Vec)  # the value of a point is its position
            x, y = placement.inverse(v.x, v.y)
            overrides[name] = (Vec(x, y, LENGTH), arg.value.span, self.unit)
            ports[name] = ident
        return (overrides if ok else None), ports

    def _part_use(self, u: ast.UseDecl, part: ast.Mechanism) -> PartUse | None:
        sources = self.res.sources
        psf, osf = sources.get(part.span.file), sources.get(u.span.file)
        if psf is None or osf is None:
            return None
        pline, _ = psf.line_col(part.span.start)
        uline, ucol = osf.line_col(u.span.start)
        return PartUse(u.name.name + ".", u.name.span,
                       f"`{u.name.name}` uses `{part.name.name}` here",
                       f"in part `{part.name.name}` ({psf.path}:{pline}) used at "
                       f"{osf.path}:{uline}:{ucol}")

    def _register(self, inst: Instance) -> None:
        """Make the part's names visible as `use.NAME`, its points with their placed values."""
        m, pre = inst.model, inst.prefix
        for p in m.points:
            dn = pre + p.name
            if p.name in inst.ports:
                od = self.scope.find(inst.ports[p.name].name)
                assert od is not None  # a port is bound to a point found in this scope
                kind = od.kind
                value = self.res.value_of(od, self.unit, self.name)
            else:
                kind = p.kind.value
                x, y = inst.placement.forward(p.x, p.y)
                value = Vec(x, y, LENGTH)
            self.scope.names[dn] = Def(kind, ast.Ident(dn, p.origin), _PartItem(inst.decl, dn),
                                       self.scope)
            self.res.memo[(self.scope, dn, self.unit)] = value
        for b in m.bodies[1:]:
            if b.kind is BodyKind.LINK:
                self.scope.names[pre + b.name] = Def(
                    "link", ast.Ident(pre + b.name, b.origin), _PartItem(inst.decl, b.name),
                    self.scope)
        for w in m.wheels:
            self.scope.names[pre + w.name] = Def(
                "wheel", ast.Ident(pre + w.name, w.origin), _PartItem(inst.decl, w.name),
                self.scope)
        for s in m.slots:
            self.scope.names[pre + s.name] = Def(
                "prismatic" if s.is_prismatic else "slot", ast.Ident(pre + s.name, s.origin),
                _PartItem(inst.decl, s.name), self.scope)


def _with_use(diag: Diagnostic, pu: PartUse) -> Diagnostic:
    if pu.note in diag.notes:
        return diag
    return dataclasses.replace(diag, notes=diag.notes + (pu.note,),
                               secondary=diag.secondary + (Label(pu.use, pu.label),))


def annotate_parts(model: Model, diag: Diagnostic) -> Diagnostic:
    """``diag`` (from a later stage: checks, rigidity, simulation) with a note and a label at
    the use when it is about something a part brought in: its primary place is outside the
    mechanism's own text and it names the part's points (`leg.B`)."""
    if not model.parts:
        return diag
    o, s = model.origin, diag.span
    if s.file == o.file and o.start <= s.start <= o.end:
        return diag
    text = " ".join((diag.message, diag.label, *diag.notes,
                     *(lab.message for lab in diag.secondary)))
    hits = [pu for pu in model.parts if f"`{pu.prefix}" in text or f" {pu.prefix}" in text]
    if not hits:
        return diag
    for pu in sorted(hits, key=lambda p: -len(p.prefix)):  # the innermost use first
        diag = _with_use(diag, pu)
    return diag
