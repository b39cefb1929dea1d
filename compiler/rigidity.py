"""Rigidity analysis: degrees of freedom, what still moves, what is redundant — in words.

``analyze_rigidity`` plays the (2,3) pebble game twice over the constraint graph: once with the
static links only (the mobility before drives), once with the drives' dynamic links too (the
mobility left after the drives). It compares the first figure with Grübler–Kutzbach's count and
reports, on the declarations involved:

- M0301 free motions left after the drives, which points and bodies still move, and where a
  drive would go;
- M0302 a redundant link, and which declarations already hold its points rigid;
- M0303 a drive on a structure that cannot move;
- M0304 more drives than degrees of freedom;
- M0305 a part not connected to ground (naming the `use` that left it floating, and its
  ports that are bound to nothing held);
- M0306 a part that cannot move at all (a warning) while bodies there were declared to move;
- M0307 a drive on a pair of bodies that is already rigid;
- M0308 (a note) a building block: a mechanism with no ground point of its own, which floats
  as a whole and is judged where a mechanism uses it; ``cannot_run`` is M0309, what `run`,
  `plan`, `animate` and the API say when asked to move one alone.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass

from .diagnostics import Diagnostic, Diagnostics, Label, Severity
from .lower import ConstraintGraph, EdgeKind, VertexKind
from .model import GROUND, BodyKind, DriveKind, Model, PartUse, PointKind
from .pebble import PebbleGame

__all__ = ["Mobility", "analyze_rigidity", "cannot_run", "grubler"]


@dataclass(frozen=True, slots=True)
class Mobility:
    dof_free: int  # degrees of freedom before drives (pebble game)
    grubler: int  # Grübler–Kutzbach's count of the same
    dof: int  # degrees of freedom left after the drives
    drives: int
    redundant: tuple[int, ...]  # ids of redundant edges (static pass, then the drive pass)
    moving: tuple[int, ...]  # point indices still free after the drives
    floating: tuple[tuple[int, ...], ...]  # point sets not connected to ground
    grubler_note: str | None = None  # why Grübler–Kutzbach's count differs, when it does
    #: no ground point at all: a building block, judged where a mechanism uses it (M0308)
    block: bool = False
    ports: tuple[str, ...] = ()  # a block's suggested ports: the points a user would bind
    held_dof: int = 0  # a block's degrees of freedom with its ``ports`` held

    @property
    def verdict(self) -> str:
        if self.block:
            return "building block (no ground point), judged where it is used"
        if self.floating:
            return "a part floats free of ground"
        if self.redundant:
            return "over-constrained"
        if self.dof > 0:
            return "under-actuated" if self.drives else "no drive"
        if self.dof_free == 0:
            return "rigid structure"
        return "well constrained"

    def block_text(self) -> str:
        """A building block's figures: `4 DOF as a whole, 0 with `A` and `C` held`."""
        held = (f", {self.held_dof} with {_names([f'`{p}`' for p in self.ports])} held"
                if self.ports else "")
        return f"DOF {self.dof_free} as a whole{held}"

    def summary(self) -> str:
        if self.block:
            return f"building block (no ground point): {self.block_text()}; judged where " \
                   "it is used"
        d = "drive" if self.drives == 1 else "drives"
        figure = f"DOF {self.dof_free}"
        if self.grubler != self.dof_free:
            figure += f" (Grübler–Kutzbach {self.grubler})"
        return f"{figure}, {self.drives} {d}: {self.verdict}"


def grubler(model: Model) -> int:
    """Grübler–Kutzbach: 3(n−1) − 2·j1 − j2 over bodies n, lower pairs j1, higher pairs j2."""
    n = len(model.bodies)
    revolute = model.revolute_joints()
    prismatic = sum(1 for s in model.slots if s.is_prismatic)
    pins = len(model.slots) - prismatic  # a pin in a slot slides and turns: removes 1
    rolling = len(model.pairs)
    centers = sum(1 for p in model.pairs if not _carrier(model, p.first, p.second))
    return 3 * (n - 1) - 2 * (revolute + prismatic) - (pins + rolling + centers)


def cannot_run(model: Model, mobility: Mobility, users: str = "") -> Diagnostic:
    """M0309: what `run`, `plan`, `animate` and the API say about a building block alone
    (``users``: the mechanisms that use it, as `Analysis.users_text` writes them)."""
    args = _bindings(mobility.ports)
    run = f"run {users}, which {'uses' if ',' not in users else 'use'} it" if users else \
        f"run a mechanism that uses it (`use NAME = {model.name}({args})`)"
    return Diagnostic(
        "M0309", f"`{model.name}` is a building block with no ground point: it cannot run "
                 "alone", model.origin, "nothing to move against",
        notes=(f"{mobility.block_text()}: its points move only against each other, and a "
               "mechanism that uses it gives it its frame",),
        help=f"{run}, or add `ground` points to it")


def _bindings(ports) -> str:
    """`A = ..., C = ...`: the arguments of a `use` binding ``ports`` (the first six)."""
    ports = list(ports)
    return ", ".join([f"{p} = ..." for p in ports[:6]] + (["..."] if len(ports) > 6 else []))


def _carrier(model: Model, w1: int, w2: int) -> bool:
    a, b = model.wheels[w1].center, model.wheels[w2].center
    return any(a in body.points and b in body.points for body in model.bodies)


def _game(graph: ConstraintGraph, edges) -> tuple[PebbleGame, dict[int, frozenset[int]]]:
    game = PebbleGame(len(graph.vertices))
    redundant: dict[int, frozenset[int]] = {}
    for e in edges:
        r = game.add_edge(e.u, e.v)
        if not r.independent:
            redundant[e.id] = r.rigid_set
    return game, redundant


def analyze_rigidity(model: Model, graph: ConstraintGraph, diags: Diagnostics) -> Mobility:
    """Degrees of freedom of ``model`` before and after its drives, with diagnostics."""
    return _Analysis(model, graph, diags).run()


def _verb(items, one: str, many: str) -> str:
    return one if len(list(dict.fromkeys(items))) == 1 else many


_ROLLING_REPEATS = (
    "a wheel rolling on two wheels that already turn together (a second planet between one sun "
    "and one ring) gets the same turn from either: its second mesh repeats the first. With one "
    "of the two meshes it turns exactly as it would with both, so remove one")

_GENERIC = ("this is a count of constraints: a special shape (equal or parallel links) may still "
            "move, but mechc cannot solve a mechanism whose constraints repeat each other")


def _names(items) -> str:
    items = list(dict.fromkeys(items))
    if len(items) > 8:
        items = items[:7] + [f"{len(items) - 7} more"]
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + " and " + items[-1]


class _Analysis:
    def __init__(self, model: Model, graph: ConstraintGraph, diags: Diagnostics):
        self.m = model
        self.g = graph
        self.d = diags

    # -- naming

    def point_names(self, vertices, moving_only: bool = False) -> list[str]:
        """The declared points among ``vertices``, in declaration order (without the ground
        points when ``moving_only``)."""
        ground = set(self.g.ground) if moving_only else set()
        return [f"`{self.g.vertices[v].name}`" for v in sorted(vertices)
                if self.g.vertices[v].kind is VertexKind.POINT and v not in ground]

    def own_label(self, e) -> str:
        """How ``holders`` names the declaration an edge came from."""
        what, _, name = e.owner.partition(" ")
        return f"`{name}`" if e.kind is EdgeKind.STATIC else f"{what} `{name}`"

    def holders(self, vertices, skip_edge: int | None = None) -> list[str]:
        """The declarations whose edges lie inside ``vertices``."""
        out = []
        for e in self.g.edges:
            if e.id == skip_edge or e.u not in vertices or e.v not in vertices:
                continue
            if e.kind is EdgeKind.STATIC and e.body == GROUND:
                continue
            what, _, name = e.owner.partition(" ")
            out.append(f"`{name}`" if e.kind is EdgeKind.STATIC else f"{what} `{name}`")
        return list(dict.fromkeys(out))

    def body_span(self, body: int):
        return self.m.bodies[body].origin

    # -- the analysis

    def run(self) -> Mobility:
        g = self.g
        static = [e for e in g.edges if e.kind is not EdgeKind.DYNAMIC]
        dynamic = [e for e in g.edges if e.kind is EdgeKind.DYNAMIC]
        sgame, sredundant = _game(g, static)
        # the three motions of the plane are fixed by the ground (when there is one)
        trivial = 3 if g.ground else 0
        dof_free = sgame.free - trivial
        gr = grubler(self.m)
        # no ground point at all: a building block (M0308), whose users give it a frame
        block = not g.ground and any(v.kind is VertexKind.POINT for v in g.vertices)
        floating = self.floating()
        ports: list[int] = []
        held_dof = 0
        if block:
            ports, held_dof = self.ports_of(range(len(self.m.points)))
            self.block_note(dof_free, ports, held_dof, len(floating))
        for eid, rigid in sredundant.items():
            self.redundant_static(eid, rigid)
        fgame = sgame.copy()
        fredundant: dict[int, frozenset[int]] = {}
        for e in dynamic:
            r = fgame.add_edge(e.u, e.v)
            if not r.independent:
                fredundant[e.id] = r.rigid_set
                self.redundant_drive(e, r.rigid_set, dof_free, sgame)
        dof = fgame.free - trivial
        moving: tuple[int, ...] = ()
        if not floating and len(g.ground) >= 2:
            held = fgame.rigid_with(g.ground[0], g.ground[1])
            moving = tuple(sorted(v.point for v in g.vertices if v.kind is VertexKind.POINT
                                  and v.point is not None and v.id not in held))
            if dof > 0:
                self.under_actuated(dof, dof_free, moving, held)
            if dof_free > 0:
                self.immobile(sgame)
            elif not dynamic and not sredundant:
                self.rigid_structure(gr)
        elif not g.vertices and not dynamic:  # an empty mechanism: as a ground-only one
            self.rigid_structure(gr)
        note = None
        if gr != dof_free and not floating:
            note = self.why_grubler_differs(gr, dof_free, sredundant)
        return Mobility(dof_free, gr, dof, len(self.m.drives),
                        tuple(sorted(sredundant) + sorted(fredundant)), moving, floating, note,
                        block, tuple(self.m.points[p].name for p in ports), held_dof)

    def rigid_structure(self, gr: int) -> None:
        self.d.warning("M0306", f"`{self.m.name}` cannot move: it is a rigid structure",
                       self.m.origin, "no free motion",
                       notes=[f"Grübler–Kutzbach gives {gr}", _GENERIC],
                       help="remove a link or a joint constraint to let it move")

    def floating(self) -> tuple[tuple[int, ...], ...]:
        g = self.g
        parent = list(range(len(g.vertices)))

        def find(x: int) -> int:
            while parent[x] != x:
                parent[x] = parent[parent[x]]
                x = parent[x]
            return x

        for e in g.edges:
            parent[find(e.u)] = find(e.v)
        roots = {find(v) for v in g.ground}
        parts: dict[int, list[int]] = {}
        for v in g.vertices:
            if v.kind is VertexKind.POINT and v.point is not None and find(v.id) not in roots:
                parts.setdefault(find(v.id), []).append(v.point)
        out = tuple(tuple(p) for p in parts.values())
        if not g.ground and out:
            return out  # a building block as a whole: a note (block_note), not an error
        for part in out:
            use = self.unbound_use(part)
            if use is not None:
                self.floating_use(part, use)
                continue
            names = [f"`{self.m.points[p].name}`" for p in part]
            bodies = [f"`{b.name}`" for b in self.m.bodies[1:]
                      if any(p in b.points for p in part)]
            first = self.m.points[part[0]]
            hint = ("no point is fixed to the frame: declare a pivot with `ground`"
                    if not g.ground else
                    "join it to the rest with a shared joint, or pivot it on a `ground` point")
            self.d.error("M0305", f"{_names(names)} {'is' if len(names) == 1 else 'are'} not "
                                  "connected to ground", first.origin,
                         "part of a floating group",
                         notes=[f"the group {_names(bodies) or _names(names)} can drift and "
                                "turn as a whole"] if bodies else [],
                         secondary=[Label(self.m.bodies[b].origin, "floats")
                                    for b in range(1, len(self.m.bodies))
                                    if any(p in self.m.bodies[b].points for p in part)][:3],
                         help=hint)
        return out

    # -- building blocks and the uses that leave them floating

    def ports_of(self, points: Iterable[int], prefix: str = "",
                 drives: bool = False) -> tuple[list[int], int]:
        """Ports to hold among the ``points`` (declaration indices) named ``prefix``... and the
        degrees of freedom left (before drives, unless ``drives``) once they are held: pinned to
        a frame, with every ground point and the other ``points``.

        Greedy, in the order a user would bind them: points on one body (a dyad's ends) before
        points shared by two, joints before tracers, then declaration order; a point is a port
        when pinning it takes a degree of freedom away."""
        g, m = self.g, self.m
        n = len(g.vertices)
        game = PebbleGame(n + 2)
        a, b = n, n + 1
        game.add_edge(a, b)
        for e in g.edges:
            if drives or e.kind is not EdgeKind.DYNAMIC:
                game.add_edge(e.u, e.v)
        for v in g.ground:
            game.add_edge(v, a)
            game.add_edge(v, b)
        vertex = {v.point: v.id for v in g.vertices if v.kind is VertexKind.POINT}
        on: dict[int, int] = {}
        for body in m.bodies:
            for p in body.points:
                on[p] = on.get(p, 0) + 1
        points = [p for p in points if p in vertex]
        for p in points:  # the others are the user's to hold (bound, or the user's own)
            if not m.points[p].name.startswith(prefix):
                game.add_edge(vertex[p], a)
                game.add_edge(vertex[p], b)
        order = sorted((p for p in points if m.points[p].name.startswith(prefix)),
                       key=lambda p: (on.get(p, 0), m.points[p].kind is PointKind.TRACER, p))
        ports = []
        for p in order:
            first = game.add_edge(vertex[p], a).independent
            if game.add_edge(vertex[p], b).independent or first:
                ports.append(p)
        return sorted(ports), game.free - 3

    def block_note(self, dof_free: int, ports: list[int], held: int, pieces: int) -> None:
        m = self.m
        names = [f"`{m.points[p].name}`" for p in ports]
        own = dof_free - 3 * pieces
        dof = f"{dof_free} degree{'s' if dof_free != 1 else ''} of freedom"
        whole = (f"as a whole it has {dof}: 3 move it about the plane (drift and turn)"
                 if pieces == 1 else
                 f"its {pieces} separate pieces have {dof}: 3 each move them about the plane")
        whole += f", {own} {'moves' if own == 1 else 'move'} its links against each other" \
            if own > 0 else ""
        args = _bindings([m.points[p].name for p in ports])
        after = "it is rigid" if held == 0 else \
            f"{held} degree{'s' if held != 1 else ''} of freedom remain{'s' if held == 1 else ''}" \
            " for the user's drives"
        self.d.add(Diagnostic(
            "M0308", f"`{m.name}` has no ground point: it is a building block, judged where a "
                     "mechanism uses it", m.origin, "no ground point of its own",
            Severity.NOTE,
            (whole, f"its ports are the points a user binds, e.g. {_names(names)}: held "
                    f"there, {after}"),
            f"use it from a mechanism that has ground points (`use NAME = {m.name}({args})`) "
            "and check them together; to run it alone, give it `ground` points"))

    def unbound_use(self, points) -> tuple[PartUse, str, str, list[str]] | None:
        """The innermost `use` without ground points of its own that brought in some of
        ``points`` and leaves ports among them unbound: (the use, its name, its part's name,
        the unbound ports in the part's names), or None."""
        m = self.m
        ground = [m.points[p].name for p in m.bodies[GROUND].points]
        uses = sorted((pu for pu in m.parts
                       if any(m.points[p].name.startswith(pu.prefix) for p in points)
                       and not any(n.startswith(pu.prefix) for n in ground)),
                      key=lambda pu: -len(pu.prefix))
        for pu in uses:
            ports, _ = self.ports_of(points, pu.prefix, drives=True)
            if ports:
                found = re.match(r"`[^`]*` uses `([^`]*)`", pu.label)
                name = pu.prefix[:-1]
                return (pu, name, found.group(1) if found else name,
                        [m.points[p].name[len(pu.prefix):] for p in ports])
        return None

    def floating_use(self, part: tuple[int, ...],
                     use: tuple[PartUse, str, str, list[str]]) -> None:
        """M0305 on a `use` whose part is left floating: which of its ports nothing binds."""
        m = self.m
        pu, name, part_name, unbound = use
        bodies = [f"`{b.name}`" for b in m.bodies[1:] if any(p in b.points for p in part)]
        group = _names(bodies) or _names([f"`{m.points[p].name}`" for p in part])
        args = _bindings(unbound)
        word = "port" if len(unbound) == 1 else "ports"
        # the mechanism whose `use` this is: a part's, for a use inside a part (`p.d`)
        where = m.name
        outer = next((o for o in m.parts if "." in name
                      and o.prefix == name.rsplit(".", 1)[0] + "."), None)
        found = re.match(r"`[^`]*` uses `([^`]*)`", outer.label) if outer is not None else None
        if found:
            where = found.group(1)
        self.d.error(
            "M0305", f"`{name}` (a use of `{part_name}`) is not connected to ground: "
                     f"nothing holds its {word} {_names([f'`{u}`' for u in unbound])}",
            pu.use, "floats free of ground",
            notes=[f"the group {group} can drift and turn as a whole", pu.note],
            help=f"bind {'it' if len(unbound) == 1 else 'them'} to points of `{where}` that "
                 f"are held: `use {name.rsplit('.', 1)[-1]} = {part_name}({args})`")

    def loose_use(self, moving) -> tuple[str, str] | None:
        """A `use` of a part without ground whose ports the still-moving points include: the
        note and the help (bind them) for M0301."""
        use = self.unbound_use(moving)
        if use is None:
            return None
        _, name, part_name, unbound = use
        word = "port" if len(unbound) == 1 else "ports"
        args = _bindings(unbound)
        return (f"`{name}` (a use of `{part_name}`) binds nothing to its {word} "
                f"{_names([f'`{u}`' for u in unbound])}",
                f"bind {'it to a held point' if len(unbound) == 1 else 'them to held points'}: "
                f"`use {name.rsplit('.', 1)[-1]} = {part_name}(..., {args})`")

    def redundant_static(self, eid: int, rigid: frozenset[int]) -> None:
        e = self.g.edges[eid]
        what, _, name = e.owner.partition(" ")
        pts = self.point_names(rigid)
        by = self.holders(rigid, skip_edge=eid)
        own = self.own_label(e)
        by = [b for b in by if b != own] or by
        self.d.error("M0302", f"{what} `{name}` is redundant: {_names(pts)} are already held "
                              f"rigid by {_names(by)}", e.origin, "adds no constraint",
                     notes=[_GENERIC] + ([_ROLLING_REPEATS] if what in ("mesh", "belt") else []),
                     help=f"remove `{name}`, or free a joint in the part it braces")

    def redundant_drive(self, e, rigid: frozenset[int], dof_free: int,
                        sgame: PebbleGame) -> None:
        name = e.owner.split(" ", 1)[1]
        pts = self.point_names(rigid)
        by = self.holders(rigid, skip_edge=e.id)
        if dof_free <= 0:
            extra = self.extra_link_with_drive(e)
            notes = [f"{_names(by)} {_verb(by, 'holds', 'hold')} {_names(pts)} rigid", _GENERIC]
            helptext = "remove the drive, or remove a link so that the structure can move"
            if extra:
                notes.append(extra[0])
                helptext = f"remove {extra[1]}, or the drive"
                if extra[1].startswith(("mesh ", "belt ")):
                    notes.append(_ROLLING_REPEATS)
            self.d.error("M0303", f"drive `{name}` cannot move anything: the mechanism is rigid "
                                  "without it", e.origin, "drives a structure that cannot move",
                         notes=notes, help=helptext)
            return
        test = sgame.copy()
        if not test.add_edge(e.u, e.v).independent:
            d = next(d for d in self.m.drives if d.name == name)
            pair = [f"`{self.m.bodies[b].name}`" for b in (d.reference, d.driven)]
            self.d.error("M0307", f"drive `{name}` drives a pair that is already rigid: "
                                  f"{_names(pair)} cannot move against each other",
                         e.origin, "nothing for this drive to turn",
                         notes=[f"{_names(by)} already hold them rigid"],
                         help="move the drive to a joint between bodies that can move "
                              "relative to each other")
            return
        self.d.error("M0304", f"drive `{name}` is one drive too many: the mechanism has "
                              f"{dof_free} degree{'s' if dof_free != 1 else ''} of freedom and "
                              f"{len(self.m.drives)} drives", e.origin, "over-drives the mechanism",
                     notes=[f"the earlier drives already fix "
                            f"{_names(self.point_names(rigid, moving_only=True)) or 'them'}"],
                     help="remove this drive, or free another motion for it to drive")

    def extra_link_with_drive(self, drive_edge) -> tuple[str, str] | None:
        """With the drives counted first, which link becomes redundant? (For the help line.)"""
        g = self.g
        ground = [e for e in g.edges if e.kind is EdgeKind.STATIC and e.body == GROUND]
        rest = [e for e in g.edges if e.kind is not EdgeKind.DYNAMIC and e not in ground]
        dyn = [e for e in g.edges if e.kind is EdgeKind.DYNAMIC]
        _, redundant = _game(g, ground + dyn + rest)
        for eid, rigid in redundant.items():
            e = g.edges[eid]
            if e.kind is EdgeKind.DYNAMIC:
                continue
            what, _, name = e.owner.partition(" ")
            by = [b for b in self.holders(rigid, skip_edge=eid)
                  if b != self.own_label(e) and not b.startswith("drive ")]
            pts = self.point_names(rigid)
            one = "one link too many" if what == "link" else "one constraint too many"
            if not by:
                return (f"with the drive turning, {what} `{name}` is {one}: "
                        f"{_names(pts)} are already held in place", f"{what} `{name}`")
            return (f"with the drive turning, {what} `{name}` is {one}: "
                    f"{_names(by)} already {_verb(by, 'holds', 'hold')} {_names(pts)} in place",
                    f"{what} `{name}`")
        return None

    def under_actuated(self, dof: int, dof_free: int, moving, held) -> None:
        m = self.m
        moving_set = set(moving)
        pts = [f"`{m.points[p].name}`" for p in moving]
        bodies = [b for b in range(1, len(m.bodies))
                  if any(p in moving_set for p in m.bodies[b].points)]
        bnames = [f"`{m.bodies[b].name}`" for b in bodies]
        motions = "1 free motion remains" if dof == 1 else f"{dof} free motions remain"
        suggestion = self.suggest_drive(moving_set, held)
        if m.drives:
            span = m.drives[-1].origin
            label = f"drives {len(m.drives)} of {dof_free} degrees of freedom"
            msg = (f"the mechanism can still move: {motions} after the "
                   f"drive{'s' if len(m.drives) != 1 else ''}")
        else:
            span = m.origin
            label = f"{dof_free} degree{'s' if dof_free != 1 else ''} of freedom, no drive"
            msg = f"the mechanism has no drive: {motions}"
        kinds = {m.bodies[b].kind for b in bodies}
        word = "links" if kinds == {BodyKind.LINK} else \
            "wheels" if kinds == {BodyKind.WHEEL} else "bodies"
        notes = [f"it moves {_names(pts)}" + (f" ({word} {_names(bnames)})" if bnames else "")]
        loose = self.loose_use(moving)
        if loose is not None:
            notes.append(loose[0])
        if not m.drives:
            notes.append(f"a part that other mechanisms `use` needs no drive of its own: check "
                         f"`{m.name}` together with a file that uses it (`mechc check DIR`)")
        helptext = (f"add a drive, e.g. `{suggestion}`" if suggestion else
                    "add a drive at a joint of the moving part, or a link that braces it")
        if dof > 1 and suggestion:
            helptext = f"add {dof} drives; one could be `{suggestion}`"
        if loose is not None:
            helptext = f"{loose[1]}; or {helptext}"
        self.d.error("M0301", msg, span, label, notes=notes, help=helptext,
                     secondary=[Label(m.bodies[b].origin, "can still move") for b in bodies][:3])

    def suggest_drive(self, moving: set[int], held) -> str | None:
        """A rotary drive at a ground pivot (or a held joint) into a moving body."""
        m = self.m
        held_points = {self.g.vertices[v].point for v in held
                       if self.g.vertices[v].kind is VertexKind.POINT}
        taken = {d.name for d in m.drives} | {p.name for p in m.points} | \
            {b.name for b in m.bodies}
        name = next(f"m{i}" for i in range(2 if m.drives else 1, 100) if f"m{i}" not in taken)
        for prefer_ground in (True, False):
            for b in range(1, len(m.bodies)):
                body = m.bodies[b]
                if body.kind is BodyKind.GROUND or not any(p in moving for p in body.points):
                    continue
                for j in body.points:
                    if j not in held_points:
                        continue
                    on_ground = j in m.bodies[GROUND].points
                    if prefer_ground and not on_ground:
                        continue
                    k = next((p for p in body.points if p != j and p in moving), None)
                    if k is None:
                        continue
                    frm: str | None
                    if on_ground:
                        frm = "ground"
                    else:
                        ref = next((b2 for b2 in range(len(m.bodies)) if b2 != b and
                                    j in m.bodies[b2].points), None)
                        if ref is None:
                            continue
                        frm = next((m.points[p].name for p in m.bodies[ref].points if p != j),
                                   None)
                        if frm is None:
                            continue
                    already = any(d.kind is DriveKind.ROTARY and d.points[1] == j
                                  and d.points[2] == k for d in m.drives)
                    if already:
                        continue
                    return (f"drive {name} rotary at {m.points[j].name} from {frm} to "
                            f"{m.points[k].name} {{ speed 30 rpm }}")
        return None

    def immobile(self, sgame: PebbleGame) -> None:
        """Links held rigid to ground before any drive, in a mechanism that otherwise moves."""
        g = self.g
        game = sgame.copy()
        held = game.rigid_with(g.ground[0], g.ground[1])
        # (a body of one point, such as a wheel that carries nothing, spins unseen: not stuck)
        stuck = [b for b in range(1, len(self.m.bodies))
                 if len(self.m.bodies[b].points) >= 2
                 and all(p in held for p in self.m.bodies[b].points)]
        if not stuck:
            return
        names = [f"`{self.m.bodies[b].name}`" for b in stuck]
        self.d.warning("M0306", f"{_names(names)} cannot move: "
                                f"{'it is' if len(stuck) == 1 else 'they are'} held rigid with "
                                "the ground", self.m.bodies[stuck[0]].origin,
                       "rigid with the frame",
                       secondary=[Label(self.m.bodies[b].origin, "also rigid")
                                  for b in stuck[1:3]],
                       help="if it should move, free one of its joints (a link fewer, or a "
                            "slot instead of a pivot)")

    def why_grubler_differs(self, gr: int, dof_free: int, sredundant) -> str:
        if sredundant:
            owners = [f"`{self.g.edges[e].owner.split(' ', 1)[-1]}`" for e in sredundant]
            return (f"Grübler–Kutzbach counts {gr}; the pebble game finds {dof_free} because "
                    f"{_names(owners)} {_verb(owners, 'adds', 'add')} no constraint")
        spinning = [f"`{w.name}`" for w in self.m.wheels
                    if w.own_body and len(self.m.bodies[w.body].points) == 1
                    and not any(w_i in (p.first, p.second)
                                for p in self.m.pairs
                                for w_i in [self.m.wheels.index(w)])]
        if spinning and gr > dof_free:
            return (f"Grübler–Kutzbach counts {gr}, including the free spin of "
                    f"{_names(spinning)}, which moves no point")
        return (f"Grübler–Kutzbach counts {gr}; the pebble game finds {dof_free}: a part of the "
                "mechanism is specially braced or special in shape, which counting cannot see")
