"""Generate the source of the compiled backend's kernels from a Plan (no numba here).

A plan's closed-form steps are cut into *segments*, the maximal runs of steps between numeric
blocks, and each segment becomes one function of plain Python over scalars: a loop over the
designs, inside it a loop over the samples in order, and in the body every step of the segment
inlined, each point's coordinates held in local variables and written once into the run's
``X (n, 2, D, S)``. ``runtime/compiled.py`` JIT-compiles the module with numba and caches it.

The kernels compute exactly what ``runtime/execute.py``'s numpy kernels compute, operation for
operation in the same order (so results agree to the last bit where the math library agrees):
the same tolerances and ``ok`` rules, the same validity mask (``valid`` and-ed step after step),
the first failure of each step (the earliest sample, then the lowest design), the drive check
(a non-finite drive value, a rotary drive beyond ``MAX_DRIVE_ANGLE``) and, for rolling steps,
the angles unwrapped along the samples as ``unwrap_angles`` does (incrementally: the last
finite value carried over gaps, the first finite sample turned nearest its reference).

Drive laws are inlined too (``runtime/lawcode.py``'s :func:`law_code`): a law's *shape* (its
ops and tables) is part of the kernel, its constants are data (``LC (D, n)``,
:func:`law_constants`), so designs that differ only in a drive's numbers share one kernel.

Each segment's sample loop has no branch in its body, so that LLVM vectorizes it over the
samples (the same IEEE operations four samples at a time: the same bits); what cannot be
vectorized (the laws, the drives' cos and sin) runs in loops before it, per design, or once
for all designs when they share their drive values. The plan's last segment also makes the
samples that are not valid NaN as it stores them (``execute._not_valid_nan``'s work) and flags
the designs placed at NaN where valid (``simulate._settle``'s scan).

One emitter function per step kind (``_EMITTERS``): a new closed-form step kind gets its kernel
by adding an emitter that reads its inputs with ``ctx.point``/``ctx.const``/``ctx.phi`` and
writes its outputs with ``ctx.put``; ``ctx.fail`` records a sample it cannot solve.

This module imports only the compiler's plain data (the Plan and its laws).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..compiler.steps import EqKind, Plan, Step, StepKind
from .frames import HUGE, SCALE_DOWN, SCALE_UP, TINY, frame_lengths
from .lawcode import SELECT, law_code, law_constants, law_shape, sel
from .lawcode import mx as _mx

__all__ = ["CODEGEN_VERSION", "SELECT", "KernelModule", "Segment", "default_known", "generate",
           "law_code", "law_constants", "law_shape", "needs_angles", "segments", "zero_turns"]

#: bump when the generated code changes meaning (part of the cache key of every kernel)
CODEGEN_VERSION = 4

#: kept equal to runtime/execute.py's MAX_DRIVE_ANGLE (tests/test_compiled.py checks it)
MAX_DRIVE_ANGLE = 2.0 ** 32

#: the kernels' argument types (numba's notation): X, C, Phi, LC, times, TH, valid, first,
#: skip, pd (Phi's design stride: 0 when every design has the same drive values, read from
#: Phi[0]), evl (evaluate the laws, writing Phi), raw (keep the positions of samples that are
#: not valid; else NaN), unplaced (D,) and TRIG (room for the cos and sin of the drives a
#: POLAR turns from the +x axis, (drives, 2, S)). The first segment (at step 0) also checks the
#: drive values and writes the ground points; the last (at the plan's end) stores every point
#: at each sample's end, NaN unless valid or raw, and flags the designs with a valid sample
#: whose positions are not all finite in ``unplaced``.
SIGNATURE = ("void(f8[:, :, :, ::1], f8[:, ::1], f8[:, :, ::1], f8[:, ::1], f8[::1], "
             "f8[:, :, ::1], b1[:, ::1], i8[:, ::1], i8, i8, b1, b1, b1[::1], f8[:, :, ::1])")


@dataclass(frozen=True)
class Segment:
    """Steps ``start`` … ``stop - 1`` of the plan, all closed forms, as function ``name``."""

    start: int
    stop: int
    name: str
    failing: tuple[int, ...] = ()  # the steps that can fail: rows 1… of the kernel's `first`
    trigs: int = 0  # the drives whose cos and sin the kernel tabulates (TRIG's first axis)


@dataclass(frozen=True)
class KernelModule:
    """The generated source of one plan's kernels and what the executor needs to call them."""

    source: str
    segments: tuple[Segment, ...]
    n_law_consts: int
    key: str = field(default="")  # a hash of the source (with the versions: compiled.py)


def needs_angles(plan: Plan) -> bool:
    """Whether the run keeps bodies' angles (TH): a plan with rolling steps or equations."""
    return any(s.kind in (StepKind.ROLL, StepKind.EPICYCLIC, StepKind.CLUSTER,
                          StepKind.CLUSTER_LINE)
               or any(e.kind is EqKind.ROLLING for e in s.equations) for s in plan.steps)


def zero_turns(plan: Plan, C=None) -> frozenset[int]:
    """The slots of the CLUSTER steps' turn coefficients that are 0 in every design of ``C``
    (D, n_consts) (default: the plan's own constants): ``clusters._shape`` leaves them out of
    a body's turn, and so does the kernel (it is part of the generated source)."""
    A = len(plan.laws)
    slots = sorted({a for st in plan.steps if st.kind in (StepKind.CLUSTER, StepKind.CLUSTER_LINE)
                    for a in st.consts[2 + A:2 + A + len(st.bodies) * A]})
    if not slots:
        return frozenset()
    table = np.asarray(plan.constants if C is None else C, dtype=float).reshape(
        -1, len(plan.constants))
    nonzero = np.any(table[:, slots] != 0.0, axis=0)
    return frozenset(a for a, nz in zip(slots, nonzero.tolist()) if not nz)


def segments(plan: Plan) -> list[tuple[int, int]]:
    """The maximal runs [start, stop) of closed-form steps that have an emitter (a step of a
    kind without one, like a numeric block, runs with numpy between the kernels)."""
    out: list[tuple[int, int]] = []
    start = None
    for i, st in enumerate(plan.steps):
        if st.kind not in _EMITTERS:
            if start is not None:
                out.append((start, i))
            start = None
        elif start is None:
            start = i
    if start is not None:
        out.append((start, len(plan.steps)))
    return out


# ---- the emitters' context -------------------------------------------------------------------


class _Ctx:
    """What an emitter writes with: per-design lines (constants, unwrap state), per-sample
    lines, and the locals of the points, drive values and angles the segment has."""

    def __init__(self, plan: Plan, known: set[int], angles: bool, final: bool = False,
                 zero: frozenset[int] = frozenset()):
        self.plan = plan
        self.zero = zero  # the turn coefficients of CLUSTER steps that are 0 in every design
        self.final = final  # the plan's last steps: every point is stored at the sample's end
        self.trigs: list[int] = []  # the drives whose cos and sin a POLAR reads
        self.design: list[str] = []
        self.body: list[str] = []
        self.consts: set[int] = set()
        self.points: dict[int, tuple[str, str]] = {}
        self.known = set(known)  # bodies whose angle state is set (TH finite somewhere)
        self.th: dict[int, str] = {0: "0.0"}
        self.angles = angles
        self.failing: list[int] = []  # the steps of the segment that can fail, in order
        self.index = 0
        self.lengths = frame_lengths(plan)  # how each step's frame length is known
        for g, cx, cy in zip(plan.ground_points, plan.ground_consts[::2],
                             plan.ground_consts[1::2]):
            self.points[g] = (self.const(cx), self.const(cy))

    def const(self, slot: int) -> str:
        """A constant of the plan's table (this design's)."""
        if slot not in self.consts:
            self.consts.add(slot)
            self.design.append(f"c{slot} = C[d, {slot}]")
        return f"c{slot}"

    def point(self, i: int) -> tuple[str, str]:
        """Point i's coordinates: a local, loaded from X if an earlier segment solved it."""
        if i not in self.points:
            self.body.append(f"p{i}x = X[{i}, 0, d, s]")
            self.body.append(f"p{i}y = X[{i}, 1, d, s]")
            self.points[i] = (f"p{i}x", f"p{i}y")
        return self.points[i]

    def put(self, i: int, x: str, y: str) -> None:
        """Solve point i: its coordinates are the expressions x and y (stored in X at once,
        or, in the plan's last segment, with every point at the sample's end)."""
        self.body.append(f"p{i}x = {x}")
        self.body.append(f"p{i}y = {y}")
        if not self.final:
            self.body.append(f"X[{i}, 0, d, s] = p{i}x")
            self.body.append(f"X[{i}, 1, d, s] = p{i}y")
        self.points[i] = (f"p{i}x", f"p{i}y")

    def phi(self, k: int) -> str:
        return f"f{k}"

    def trig(self, k: int) -> tuple[str, str]:
        """The cos and sin of drive k's value: computed per sample, or (every design driven
        alike) read from a table the kernel fills once for all designs."""
        if k not in self.trigs:
            self.trigs.append(k)
        return f"tc{k}", f"ts{k}"

    def let(self, name: str, expr: str) -> str:
        """A step-local scalar (named after the step)."""
        v = f"k{self.index}_{name}"
        self.body.append(f"{v} = {expr}")
        return v

    def dlet(self, name: str, expr: str) -> str:
        """A step-local scalar of the design (``expr`` reads constants only): computed once
        before the design's samples."""
        v = f"k{self.index}_{name}"
        self.design.append(f"{v} = {expr}")
        return v

    def fail(self, ok: str) -> None:
        """Record the samples where ``ok`` is false as this step's (not valid from here): the
        design's first such sample is kept in a local (no branch, no store in the loop) and
        merged into ``first`` (the earliest sample, then the lowest design) after it. A min
        of a select, which LLVM vectorizes (a conditional store or `s < fs` would not)."""
        j = len(self.failing) + 1
        self.failing.append(self.index)
        self.design.append(f"fs{j} = S")
        self.body += [f"at{j} = {sel(f'v & (not {ok}) & (s >= skip)', 's', 'S')}",
                      f"fs{j} = {sel(f'at{j} < fs{j}', f'at{j}', f'fs{j}')}", f"v = v & {ok}"]

    def angle(self, b: int) -> str:
        """Body b's angle state (NaN when nothing set it)."""
        if b not in self.th:
            self.body.append(f"th{b} = TH[{b}, d, s]")
            self.th[b] = f"th{b}"
        return self.th[b]

    def set_angle(self, b: int, expr: str) -> None:
        self.body.append(f"th{b} = {expr}")
        self.body.append(f"TH[{b}, d, s] = th{b}")
        self.th[b] = f"th{b}"
        self.known.add(b)

    def unwrapped(self, raw: str, near: str) -> str:
        """``raw`` unwrapped along the samples of this design as ``unwrap_angles`` does."""
        u = f"k{self.index}_{len(self.body)}u"
        self.design += [f"{u}p = 0.0", f"{u}c = 0.0", f"{u}h = 0.0", f"{u}st = False"]
        # (without a branch, as the other steps: each `if` was blocks for numba to type; at
        # s = 0 the carried value p is still 0.0 and the correction c is not touched)
        self.body += [
            f"{u}r = {raw}",
            f"{u}fin = math.isfinite({u}r)",
            f"{u}f = {sel(f'{u}fin', f'{u}r', f'{u}p')}",
            f"{u}dd = {u}f - {u}p",
            f"{u}m = ({u}dd + PI) % TWO_PI + -PI",
            f"{u}m = {sel(f'({u}m == -PI) & ({u}dd > 0)', 'PI', f'{u}m')}",
            f"{u}k = {sel(f'(abs({u}dd) < PI) | (s == 0)', '0.0', f'{u}m - {u}dd')}",
            f"{u}c = {u}c + {u}k",
            f"{u}v = {sel('s == 0', f'{u}f', f'{u}f + {u}c')}",
            f"{u}p = {u}f",
            f"{u}h = " + sel(f"{u}fin & (not {u}st)",
                             f"TWO_PI * np.rint(({u}v - {near}) / TWO_PI)", f"{u}h"),
            f"{u}st = {u}st | {u}fin",
            f"{u}o = {sel(f'{u}fin', f'{u}v - {u}h', 'NAN')}"]
        return f"{u}o"


def _unit(ctx: _Ctx, p: int, q: int) -> tuple[str, str]:
    """The unit vector from p to q, as ``frames.direction`` computes it: divided by a
    constant length the plan knows, or by the overflow-safe norm (both of its square roots
    computed and one selected: a branch would keep LLVM from vectorizing the samples); once
    per design when p and q are ground points."""
    how = ctx.lengths[ctx.index]
    (px, py), (qx, qy) = ctx.point(p), ctx.point(q)
    let = ctx.dlet if isinstance(how, tuple) else ctx.let
    dx = let("dx", f"{qx} - {px}")
    dy = let("dy", f"{qy} - {py}")
    if isinstance(how, int) and how >= 0:
        L = ctx.dlet("L", f"abs({ctx.const(how)})")
    else:
        L2 = let("L2", f"{dx} * {dx} + {dy} * {dy}")
        sc = let("sc", sel(f"{L2} >= {HUGE!r}", repr(SCALE_DOWN), repr(SCALE_UP)))
        xs = let("xs", f"{dx} * {sc}")
        ys = let("ys", f"{dy} * {sc}")
        big = let("Lb", f"math.sqrt({xs} * {xs} + {ys} * {ys}) / {sc}")
        L = let("L", sel(f"({L2} > {TINY!r}) & ({L2} < {HUGE!r})", f"math.sqrt({L2})", big))
    return let("ex", f"{dx} / {L}"), let("ey", f"{dy} / {L}")


# ---- one emitter per step kind ----------------------------------------------------------------


def _put_targets(ctx: _Ctx, step: Step, ex: str, ey: str) -> None:
    a, _, _, *targets = step.points
    ax, ay = ctx.point(a)
    for n, t in enumerate(targets):
        u, v = ctx.const(step.consts[2 * n]), ctx.const(step.consts[2 * n + 1])
        ctx.put(t, f"{ax} + {u} * {ex} - {v} * {ey}", f"{ay} + {u} * {ey} + {v} * {ex}")


def emit_place(ctx: _Ctx, step: Step) -> None:
    if step.points[1] < 0:  # on a body turned by its angle state
        th = ctx.angle(step.bodies[0])
        _put_targets(ctx, step, ctx.let("c", f"math.cos({th})"),
                     ctx.let("s", f"math.sin({th})"))
        return
    _put_targets(ctx, step, *_unit(ctx, step.points[1], step.points[2]))


def emit_polar(ctx: _Ctx, step: Step) -> None:
    i, j, t = step.points
    phi = ctx.phi(step.drive)
    if ctx.angles and len(step.bodies) == 2 and step.bodies[1] == 0:
        ctx.set_angle(step.bodies[0], f"{phi} - {ctx.const(step.consts[1])}")
    jx, jy = ctx.point(j)
    r = ctx.const(step.consts[0])
    if i >= 0:
        ix, iy = ctx.point(i)
        phi = ctx.let("phi", f"{phi} + math.atan2({iy} - {jy}, {ix} - {jx})")
        ctx.put(t, f"{jx} + {r} * math.cos({phi})", f"{jy} + {r} * math.sin({phi})")
        return
    c, s = ctx.trig(step.drive)
    ctx.put(t, f"{jx} + {r} * {c}", f"{jy} + {r} * {s}")


def emit_slide(ctx: _Ctx, step: Step) -> None:
    p, q, s = step.points
    ex, ey = _unit(ctx, p, q)
    px, py = ctx.point(p)
    law = ctx.phi(step.drive)
    ctx.put(s, f"{px} + {law} * {ex}", f"{py} + {law} * {ey}")


def emit_dyad(ctx: _Ctx, step: Step) -> None:
    a, c, x = step.points
    r1 = ctx.const(step.consts[0])
    r2 = ctx.phi(step.drive) if step.drive >= 0 else ctx.const(step.consts[1])
    br = ctx.const(step.consts[2])
    (ax, ay), (cx, cy) = ctx.point(a), ctx.point(c)
    dx = ctx.let("dx", f"{cx} - {ax}")
    dy = ctx.let("dy", f"{cy} - {ay}")
    inv = ctx.let("inv", f"1.0 / ({dx} * {dx} + {dy} * {dy})")
    r1sq = ctx.let("r1sq", f"{r1} * {r1}")
    k = ctx.let("k", f"(({r1sq} - {r2} * {r2}) * {inv} + 1.0) * 0.5")
    h2 = ctx.let("h2", f"{r1sq} * {inv} - {k} * {k}")
    m = ctx.let("m", f"{r1sq} * {inv}")
    ok = f"{h2} >= -1e-10 * {_mx(m, '1.0')}"
    if step.drive >= 0:
        ok = f"({ok}) & ({r2} >= 0)"
    ok = ctx.let("ok", ok)
    hd = ctx.let("hd", f"math.sqrt({_mx(h2, '0.0')}) * {br}")
    ctx.put(x, f"{k} * {dx} + {ax} - {hd} * {dy}", f"{k} * {dy} + {ay} + {hd} * {dx}")
    ctx.fail(ok)


def emit_circle_line(ctx: _Ctx, step: Step) -> None:
    a, p, q, x = step.points
    r, off, br = (ctx.const(k) for k in step.consts)
    ex, ey = _unit(ctx, p, q)
    (px, py), (ax, ay) = ctx.point(p), ctx.point(a)
    bx = ctx.let("bx", f"{px} - {off} * {ey}")
    by = ctx.let("by", f"{py} + {off} * {ex}")
    s = ctx.let("s", f"({ax} - {bx}) * {ex} + ({ay} - {by}) * {ey}")
    fx = ctx.let("fx", f"{bx} + {s} * {ex}")
    fy = ctx.let("fy", f"{by} + {s} * {ey}")
    gx = ctx.let("gx", f"{ax} - {fx}")
    gy = ctx.let("gy", f"{ay} - {fy}")
    dist2 = ctx.let("dist2", f"{gx} * {gx} + {gy} * {gy}")
    rr = ctx.let("rr", f"{r} * {r}")
    h2 = ctx.let("h2", f"{rr} - {dist2}")
    ok = ctx.let("ok", f"{h2} >= -1e-10 * {_mx(rr, dist2)}")
    h = ctx.let("h", f"{br} * math.sqrt({_mx(h2, '0.0')})")
    ctx.put(x, f"{fx} + {h} * {ex}", f"{fy} + {h} * {ey}")
    ctx.fail(ok)


def emit_slot_turn(ctx: _Ctx, step: Step) -> None:
    k, a, *targets = step.points
    fx, fy, dx, dy, br = (ctx.const(i) for i in step.consts[:5])
    (kx, ky), (ax, ay) = ctx.point(k), ctx.point(a)
    vx = ctx.let("vx", f"{ax} - {kx}")
    vy = ctx.let("vy", f"{ay} - {ky}")
    rho2 = ctx.let("rho2", f"{vx} * {vx} + {vy} * {vy}")
    f2 = ctx.let("f2", f"{fx} * {fx} + {fy} * {fy}")
    h2 = ctx.let("h2", f"{rho2} - {f2}")
    ok = ctx.let("ok", f"{h2} >= -1e-10 * {_mx(rho2, f2)}")
    lam = ctx.let("lam", f"{br} * math.sqrt({_mx(h2, '0.0')})")
    wx = ctx.let("wx", f"{fx} + {lam} * {dx}")
    wy = ctx.let("wy", f"{fy} + {lam} * {dy}")
    th = ctx.let("th", f"math.atan2({vy}, {vx}) - math.atan2({wy}, {wx})")
    c = ctx.let("c", f"math.cos({th})")
    s = ctx.let("s", f"math.sin({th})")
    for n, t in enumerate(targets):
        u, v = ctx.const(step.consts[5 + 2 * n]), ctx.const(step.consts[6 + 2 * n])
        ctx.put(t, f"{kx} + {c} * {u} - {s} * {v}", f"{ky} + {s} * {u} + {c} * {v}")
    ctx.fail(ok)


def emit_line_line(ctx: _Ctx, step: Step) -> None:
    p, q, a, x = step.points
    g0x, g0y, e0x, e0y, off, wx0, wy0 = (ctx.const(k) for k in step.consts)
    gx, gy = _unit(ctx, p, q)
    c = ctx.let("c", f"{gx} * {g0x} + {gy} * {g0y}")
    s = ctx.let("s", f"{g0x} * {gy} - {g0y} * {gx}")
    ex = ctx.let("e_x", f"{c} * {e0x} - {s} * {e0y}")
    ey = ctx.let("e_y", f"{s} * {e0x} + {c} * {e0y}")
    wx = ctx.let("wx", f"{c} * {wx0} - {s} * {wy0}")
    wy = ctx.let("wy", f"{s} * {wx0} + {c} * {wy0}")
    (px, py), (ax, ay) = ctx.point(p), ctx.point(a)
    ox = ctx.let("ox", f"{px} - {off} * {gy}")
    oy = ctx.let("oy", f"{py} + {off} * {gx}")
    rx = ctx.let("rx", f"{ax} + {wx} - {ox}")
    ry = ctx.let("ry", f"{ay} + {wy} - {oy}")
    lam = ctx.let("lam", f"({rx} * {ey} - {ry} * {ex}) / ({gx} * {ey} - {gy} * {ex})")
    ctx.put(x, f"{ox} + {lam} * {gx}", f"{oy} + {lam} * {gy}")


def _known_angle(ctx: _Ctx, b: int, p: int, q: int, a0: str) -> str:
    """Body b's angle: its state when it has one, else read from p -> q and unwrapped (then
    kept as its state), as execute.py's ``_known_angle``."""
    if p < 0 or b in ctx.known:
        return ctx.angle(b)
    (px, py), (qx, qy) = ctx.point(p), ctx.point(q)
    raw = ctx.let(f"raw{b}", f"math.atan2({qy} - {py}, {qx} - {px}) - {a0}")
    ctx.set_angle(b, ctx.unwrapped(raw, "0.0"))
    return ctx.angle(b)


def emit_roll(ctx: _Ctx, step: Step) -> None:
    c1, c2, p, q = step.points
    b1, b2 = step.bodies[:2]
    carrier = step.bodies[2] if len(step.bodies) > 2 else -1
    r1, r2, sign, phi0, a0 = (ctx.const(k) for k in step.consts)
    th1 = _known_angle(ctx, b1, p, q, a0)
    if carrier >= 0 and carrier in ctx.known:
        phi = ctx.let("phi", f"{phi0} + {ctx.angle(carrier)}")
    else:
        (ax, ay), (bx, by) = ctx.point(c1), ctx.point(c2)
        phi = ctx.unwrapped(f"math.atan2({by} - {ay}, {bx} - {ax})", phi0)
    const = ctx.let("const", f"-({r1} + {sign} * {r2}) * {phi0}")
    ctx.set_angle(b2, f"{phi} + ({const} - {r1} * ({th1} - {phi})) / ({sign} * {r2})")


def emit_epicyclic(ctx: _Ctx, step: Step) -> None:
    _, _, p1, q1, p2, q2 = step.points
    b1, b2, carrier, planet = step.bodies
    r1, r2, rp, s1, s2, a1, a2 = (ctx.const(k) for k in step.consts)
    th1 = _known_angle(ctx, b1, p1, q1, a1)
    th2 = _known_angle(ctx, b2, p2, q2, a2)
    m1 = ctx.let("m1", f"{r1} + {s1} * {rp}")
    m2 = ctx.let("m2", f"{r2} + {s2} * {rp}")
    n1 = ctx.let("n1", f"{s1} * {rp}")
    n2 = ctx.let("n2", f"{s2} * {rp}")
    det = ctx.let("det", f"-{m1} * {n2} + {m2} * {n1}")
    ctx.set_angle(carrier, f"(-{n2} * {r1} * {th1} + {n1} * {r2} * {th2}) / {det}")
    ctx.set_angle(planet, f"({m1} * {r2} * {th2} - {m2} * {r1} * {th1}) / {det}")


def _cluster_frame(ctx: _Ctx, step: Step, head: int) -> tuple[list[str], dict, dict]:
    """``clusters._shape`` transcribed: each body's turn from the root (a sum over the drives
    whose coefficient is not zero in every design of the run: ``ctx.zero``; "0.0" for a body
    with none) and each point's vector from O in the root's sketch orientation."""
    O, entries, k0 = step.points[0], step.points[head:], step.consts
    A = len(ctx.plan.laws)
    turns: list[str] = []
    for j in range(len(step.bodies)):
        expr = ""
        for k in range(A):
            a = k0[2 + A + j * A + k]
            if a not in ctx.zero:
                expr = f"{expr or '0.0'} + {ctx.const(a)} * ({ctx.phi(k)} - {ctx.const(k0[2 + k])})"
        turns.append(ctx.let(f"d{j}", expr) if expr else "")
    cs: dict[int, tuple[str, str]] = {}
    for j in sorted(set(entries[2::3])):
        cs[j] = ((ctx.let(f"c{j}", f"math.cos({turns[j]})"),
                  ctx.let(f"s{j}", f"math.sin({turns[j]})")) if turns[j] else ("1.0", "0.0"))
    vx, vy = {O: "0.0"}, {O: "0.0"}
    base = 2 + A + len(step.bodies) * A
    for n in range(len(entries) // 3):
        p, parent, j = entries[3 * n:3 * n + 3]
        wx, wy = ctx.const(k0[base + 2 * n]), ctx.const(k0[base + 2 * n + 1])
        c, s = cs[j]
        vx[p] = ctx.let(f"vx{p}", f"{vx[parent]} + {c} * {wx} - {s} * {wy}")
        vy[p] = ctx.let(f"vy{p}", f"{vy[parent]} + {s} * {wx} + {c} * {wy}")
    return turns, vx, vy


def _cluster_place(ctx: _Ctx, step: Step, head: int, turns: list[str], vx: dict, vy: dict,
                   qx: str, qy: str) -> None:
    """``clusters._turn_and_place``: the root's turn from Q, every point, the angle state."""
    O, Q = step.points[0], step.points[head - 1]
    ox, oy = ctx.point(O)
    th = ctx.let("th", f"math.atan2({qy} - {oy}, {qx} - {ox}) - math.atan2({vy[Q]}, {vx[Q]})")
    c, s = ctx.let("c", f"math.cos({th})"), ctx.let("s", f"math.sin({th})")
    entries = step.points[head:]
    for n in range(len(entries) // 3):
        p = entries[3 * n]
        if p == Q:
            ctx.put(p, qx, qy)
        else:
            ctx.put(p, f"{ox} + {c} * {vx[p]} - {s} * {vy[p]}",
                    f"{oy} + {s} * {vx[p]} + {c} * {vy[p]}")
    if ctx.angles:
        root = ctx.unwrapped(th, "0.0")
        for j, b in enumerate(step.bodies):
            ctx.set_angle(b, f"{root} + {turns[j] or '0.0'}")


def emit_cluster(ctx: _Ctx, step: Step) -> None:
    O, E, Q = step.points[:3]
    turns, vx, vy = _cluster_frame(ctx, step, 3)
    r2, br = ctx.const(step.consts[0]), ctx.const(step.consts[1])
    (ox, oy), (ex, ey) = ctx.point(O), ctx.point(E)
    dx = ctx.let("dx", f"{ex} - {ox}")
    dy = ctx.let("dy", f"{ey} - {oy}")
    inv = ctx.let("inv", f"1.0 / ({dx} * {dx} + {dy} * {dy})")
    r1sq = ctx.let("r1sq", f"{vx[Q]} * {vx[Q]} + {vy[Q]} * {vy[Q]}")
    k = ctx.let("k", f"0.5 * (1.0 + ({r1sq} - {r2} * {r2}) * {inv})")
    h2 = ctx.let("h2", f"{r1sq} * {inv} - {k} * {k}")
    ok = ctx.let("ok", f"{h2} >= -1e-10 * {_mx(f'({r1sq} * {inv})', '1.0')}")
    hd = ctx.let("hd", f"{br} * math.sqrt({_mx(h2, '0.0')})")
    qx = ctx.let("qx", f"{ox} + {k} * {dx} - {hd} * {dy}")
    qy = ctx.let("qy", f"{oy} + {k} * {dy} + {hd} * {dx}")
    _cluster_place(ctx, step, 3, turns, vx, vy, qx, qy)
    ctx.fail(ok)


def emit_cluster_line(ctx: _Ctx, step: Step) -> None:
    O, P, R, Q = step.points[:4]
    turns, vx, vy = _cluster_frame(ctx, step, 4)
    off, br = ctx.const(step.consts[0]), ctx.const(step.consts[1])
    (px, py), (rx, ry), (ox, oy) = ctx.point(P), ctx.point(R), ctx.point(O)
    ux = ctx.let("ux", f"{rx} - {px}")
    uy = ctx.let("uy", f"{ry} - {py}")
    L = ctx.let("L", f"math.hypot({ux}, {uy})")  # (numpy's hypot: libm's, as numba's)
    ex, ey = ctx.let("ex", f"{ux} / {L}"), ctx.let("ey", f"{uy} / {L}")
    bx = ctx.let("bx", f"{px} - {off} * {ey}")
    by = ctx.let("by", f"{py} + {off} * {ex}")
    s = ctx.let("sp", f"({ox} - {bx}) * {ex} + ({oy} - {by}) * {ey}")
    fx, fy = ctx.let("fx", f"{bx} + {s} * {ex}"), ctx.let("fy", f"{by} + {s} * {ey}")
    gx, gy = ctx.let("gx", f"{ox} - {fx}"), ctx.let("gy", f"{oy} - {fy}")
    dist2 = ctx.let("dist2", f"{gx} * {gx} + {gy} * {gy}")
    r2 = ctx.let("r2", f"{vx[Q]} * {vx[Q]} + {vy[Q]} * {vy[Q]}")
    h2 = ctx.let("h2", f"{r2} - {dist2}")
    ok = ctx.let("ok", f"{h2} >= -1e-10 * {_mx(r2, dist2)}")
    h = ctx.let("h", f"{br} * math.sqrt({_mx(h2, '0.0')})")
    qx, qy = ctx.let("qx", f"{fx} + {h} * {ex}"), ctx.let("qy", f"{fy} + {h} * {ey}")
    _cluster_place(ctx, step, 4, turns, vx, vy, qx, qy)
    ctx.fail(ok)


_EMITTERS: dict[StepKind, Callable[[_Ctx, Step], None]] = {
    StepKind.PLACE: emit_place, StepKind.POLAR: emit_polar, StepKind.SLIDE: emit_slide,
    StepKind.DYAD: emit_dyad, StepKind.CIRCLE_LINE: emit_circle_line,
    StepKind.SLOT_TURN: emit_slot_turn, StepKind.LINE_LINE: emit_line_line,
    StepKind.ROLL: emit_roll, StepKind.EPICYCLIC: emit_epicyclic,
    StepKind.CLUSTER: emit_cluster, StepKind.CLUSTER_LINE: emit_cluster_line}


# ---- a whole module --------------------------------------------------------------------------


def _indent(lines: list[str], n: int) -> list[str]:
    return [" " * n + line for line in lines]


def _stores(ctx: _Ctx) -> list[str]:
    """The plan's last segment's end of a sample: every point stored, NaN where the sample is
    not valid unless ``raw`` (as ``execute._not_valid_nan`` makes them), and the design's
    ``unplaced`` flag set by a valid sample with a point that is not finite."""
    # (a select, not x * NaN: a NaN x would keep its own bits, numpy writes np.nan's)
    lines = ["keep = v | raw", "fz = 0.0"]
    for i in range(ctx.plan.n_points):
        x, y = ctx.point(i)
        lines += [f"fz = fz + {x} * 0.0 + {y} * 0.0", f"X[{i}, 0, d, s] = {sel('keep', x, 'NAN')}",
                  f"X[{i}, 1, d, s] = {sel('keep', y, 'NAN')}"]
    return lines + ["nf = nf | (v & (s >= skip) & (not (fz == 0.0)))"]


def _segment(plan: Plan, start: int, stop: int, name: str, known: set[int],
             tables: list[str], zero: frozenset[int]) -> tuple[str, tuple[int, ...], int]:
    final = stop == len(plan.steps)
    ctx = _Ctx(plan, known, needs_angles(plan), final, zero)
    for index in range(start, stop):
        ctx.index = index
        _EMITTERS[plan.steps[index].kind](ctx, plan.steps[index])
    A = len(plan.laws)
    phis = [f"f{k}" for k in range(A)]
    nlc = len(law_constants(plan.laws))
    # only the first segment (at step 0) evaluates the laws, checks the drive values and
    # writes the ground; the others read what the steps before them left
    first_run = start == 0
    lcs = [f"lc{j} = LC[d, {j}]" for j in range(nlc)] if first_run else []
    evaluate = ["t = times[s]"] + law_code(plan.laws, phis, "t", lambda j: f"lc{j}", tables) \
        + [f"Phi[d, {k}, s] = f{k}" for k in range(A)]
    read = [f"f{k} = Phi[dp, {k}, s]" for k in range(A)]
    table = [line for n, k in enumerate(ctx.trigs) for line in (f"tc{k} = TRIG[{n}, 0, s]",
                                                                f"ts{k} = TRIG[{n}, 1, s]")]
    if first_run:
        check = ["v = True"]
        for k, law in enumerate(plan.laws):
            check += [f"v = v & math.isfinite(f{k})"]
            if law.quantity == "angle":
                check += [f"v = v & (not (abs(f{k}) > {MAX_DRIVE_ANGLE!r}))"]
        check += [f"at0 = {sel('(not v) & (s >= skip)', 's', 'S')}",
                  f"fs0 = {sel('at0 < fs0', 'at0', 'fs0')}"]
        if not final:
            check += [f"X[{g}, {a}, d, s] = c{c}" for g, cx, cy in zip(
                plan.ground_points, plan.ground_consts[::2], plan.ground_consts[1::2])
                for a, c in ((0, cx), (1, cy))]
    else:
        check = ["v = valid[d, s]"]
    stores = _stores(ctx) if final else []  # (first: it may load points into the body)
    # One sample loop, without a branch in its body, so that LLVM vectorizes it over the
    # samples (the same operations, the same bits, four samples at a time). What it cannot
    # vectorize runs before it, per design: the laws (writing Phi) and the drives' cos and
    # sin (into TRIG: once for every design when they are all driven alike).
    pre = []
    if first_run:
        pre += ["if evl:", "    for s in range(S):"] + _indent(evaluate, 8)
    if ctx.trigs:
        pre += ["if evl or not shared or d == 0:", "    for s in range(S):"] + _indent(
            [line for n, k in enumerate(ctx.trigs) for line in (
                f"TRIG[{n}, 0, s] = math.cos(Phi[dp, {k}, s])",
                f"TRIG[{n}, 1, s] = math.sin(Phi[dp, {k}, s])")], 8)
    loop = ["for s in range(S):"] + _indent(read + table + check + ctx.body + stores
                                            + ["valid[d, s] = v"], 4)
    lines = [f"@numba.njit({SIGNATURE!r}, cache=_CACHE, fastmath=False, error_model='numpy',"
             " nogil=True)",
             f"def {name}(X, C, Phi, LC, times, TH, valid, first, skip, pd, evl, raw, "
             "unplaced, TRIG):",
             f"    # steps {start + 1}-{stop} of `{plan.mechanism}`: "
             + ", ".join(plan.steps[i].kind.value for i in range(start, stop)),
             "    D = valid.shape[0]",
             "    S = valid.shape[1]",
             "    shared = pd == 0 and not evl",
             "    for d in range(D):"] + _indent(["fs0 = S", "nf = False", "dp = d * pd"]
                                                 + ctx.design + lcs + pre + loop, 8) \
        + _indent([line for j in range(len(ctx.failing) + 1) for line in (
            f"if fs{j} < first[{j}, 0]:", f"    first[{j}, 0] = fs{j}",
            f"    first[{j}, 1] = d")] + (["unplaced[d] = nf"] if final else []), 8)
    return "\n".join(lines) + "\n", tuple(ctx.failing), len(ctx.trigs)


def default_known(plan: Plan) -> list[frozenset[int]]:
    """The bodies whose angle state each segment finds set, as the steps before it set them
    (a numeric block sets its bodies'); the executor checks it against the run's TH."""
    state = {0}
    out: list[frozenset[int]] = []
    runs = dict(segments(plan))
    for i, st in enumerate(plan.steps):
        if i in runs:
            out.append(frozenset(state))
        if st.kind is StepKind.NUMERIC:
            state.update(st.bodies)
        elif st.kind is StepKind.POLAR and len(st.bodies) == 2 and st.bodies[1] == 0:
            state.add(st.bodies[0])
        elif st.kind is StepKind.ROLL:
            state.update(st.bodies[:2] if st.points[2] >= 0 else st.bodies[1:2])
        elif st.kind in (StepKind.CLUSTER, StepKind.CLUSTER_LINE):
            state.update(st.bodies)
        elif st.kind is StepKind.EPICYCLIC:
            b1, b2, carrier, planet = st.bodies
            state.update(b for b, p in ((b1, st.points[2]), (b2, st.points[4]),
                                        (carrier, 0), (planet, 0)) if p >= 0)
    return out


def generate(plan: Plan, known: Sequence[frozenset[int]] | None = None,
             zero: frozenset[int] | None = None) -> KernelModule:
    """The kernels of every closed-form segment of ``plan``; ``known[i]`` the bodies whose
    angle state is set when segment i starts (default: :func:`default_known`; the executor
    passes what the numeric blocks before it left); ``zero`` the CLUSTER turn coefficients
    that are 0 in every design (default: :func:`zero_turns` of the plan's constants)."""
    runs = segments(plan)
    known = known if known is not None else default_known(plan)
    zero = zero if zero is not None else zero_turns(plan)
    tables: list[str] = []
    funcs, segs = [], []
    for i, ((start, stop), k) in enumerate(zip(runs, known)):
        name = f"segment{i}"
        text, failing, trigs = _segment(plan, start, stop, name, set(k) | {0}, tables,
                                       zero)
        funcs.append(text)
        segs.append(Segment(start, stop, name, failing, trigs))
    head = ['"""mechc kernels (generated by runtime/codegen.py: do not edit)."""',
            "import math", "import numba", "import numpy as np", "NAN = math.nan",
            "_CACHE = globals().get('_MECHC_CACHE', True)",
            f"PI = {math.pi!r}", f"TWO_PI = {2 * math.pi!r}", SELECT] + tables
    source = "\n".join(head) + "\n\n\n" + "\n\n".join(funcs)
    key = hashlib.sha256(source.encode()).hexdigest()
    return KernelModule(source, tuple(segs), len(law_constants(plan.laws)), key)
