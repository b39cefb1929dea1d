"""The compiled numeric block solver: a drop-in for ``blocks.solve_block`` over point unknowns.

``blocks.py`` (numpy) stays the reference; this module is the fast path. It owns:

* :func:`encode`: a NUMERIC step rewritten once (cached per step) from body poses to **point
  coordinates**. The unknowns are the block's points that are shared between its bodies or that
  an equation reads (6 for the class-III triad, against 12 pose unknowns), plus the angle of a
  body of a single point whose orientation enters (a slider block, a wheel). Each body of two
  points or more is held by two of its points, its *anchors* (a known point first, else the
  pair farthest apart in the sketch): one row keeps their distance, and each other point of the
  body that is an unknown (or known) is written in the anchors' frame,
  ``a + λ(b − a) + μ·perp(b − a)`` (two linear rows), so collinear points never make the system
  singular and a body cannot be mirrored. Pins between the block's bodies vanish (a shared point
  is one unknown); slot lines, prismatic angles, rotary and linear drives and lengths are rows
  over the points, a body's angle the direction of its anchors. Points not needed as unknowns
  are placed afterwards from their body's anchors, as PLACE does. Every residual and the
  Jacobian are analytic (``newton_table.residual``).
* :func:`solve_block_compiled`: the same arguments, return value, in-place writes, progress
  calls, ``stop_on_failure`` and lead-in semantics as ``blocks.solve_block``, and the same branch
  guarantees (det-sign check, log-det change, agreement with the tangent prediction, sub-steps
  up to MAX_SUBSTEPS within MAX_ANGLE_STEP / MAX_MOVE_STEP, cause BRANCH where a design cannot
  be followed, PRECISION where double precision cannot resolve it), with a secant predictor
  from the two samples before, sample by sample per design in one numba kernel.

A block this formulation does not cover — rolling pairs (whose unwrapped angles and pair
directions the pose formulation carries), a known body read from the angle state, a count of
rows that does not match the unknowns — is handed to ``blocks.solve_block`` unchanged, as is
every block when numba cannot be imported.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..compiler.steps import EqKind, Step
from . import blocks

__all__ = ["Encoded", "available", "encode", "solve_block_compiled"]

#: samples per kernel call (a progress call between two)
PROGRESS_SAMPLES = 4096
#: generate each block's residual (newton_codegen); False: the table-driven kernel for all
GENERATE = True


@dataclass(frozen=True)
class Encoded:
    """One block's point formulation (design-independent; constants come from ``consts``)."""

    eq: np.ndarray  # (rows, 8) int64: kind, r0, r1, r2, k0, k1, drive slot, first row
    asrc: np.ndarray  # (sources, 4) int64: type, r1, r2, k
    consts: tuple  # per constant column: how to compute it from the Block (see _constants)
    inputs: np.ndarray  # model point indices of the inputs (blocks.Block.read_points)
    drives: np.ndarray  # model drive indices read (phi slots)
    is_angle: np.ndarray  # per drive slot: an angle drive
    var_points: tuple[int, ...]  # model point of each variable point
    theta_bodies: tuple[int, ...]  # step body index of each angle unknown
    place: np.ndarray  # (points, 6) int64: model point, 0 copy | 1 framed, a, b, kλ, kμ
    th_out: np.ndarray  # (bodies, 2) int64: model body, angle source
    isth: np.ndarray  # per unknown: an angle
    nrows: int


_cache: dict[tuple, Encoded | None] = {}


def available() -> bool:
    """numba can be imported, and the sample step's source can be made: it is written from the
    solver functions' own lines (``newton_sample.specialised_source``), which an install
    without its ``.py`` files does not have; then the blocks run on numpy (blocks.py), the
    same results to rounding, rather than failing."""
    try:
        from . import newton_kernel  # noqa: F401  (the import is the test)
        from .newton_sample import specialised_source
    except ImportError:  # pragma: no cover - numba is installed wherever the suite runs
        return False
    try:
        specialised_source()
    except (IndexError, OSError, AssertionError):
        return False
    return True


def encode(step: Step, body_points: Sequence[Sequence[int]], C: np.ndarray) -> Encoded | None:
    """The point formulation of ``step``, or None where it does not apply (see the module's
    docstring). ``C``'s first design chooses the anchors (the pair farthest apart)."""
    key = (step, tuple(tuple(b) for b in body_points))
    if key not in _cache:
        try:
            _cache[key] = _encode(step, body_points, C)
        except _NotCovered:
            _cache[key] = None
    return _cache[key]


class _NotCovered(Exception):
    pass


def _encode(step: Step, body_points: Sequence[Sequence[int]], C: np.ndarray) -> Encoded:
    if any(e.kind is EqKind.ROLLING for e in step.equations):
        raise _NotCovered
    one = blocks.Block(step, body_points, C[:1], np.ones(1))
    if any(p < 0 for p, _, _ in one.angle_refs.values()):
        raise _NotCovered
    bodies = step.bodies
    solves = set(step.solves)
    pts = {b: list(body_points[b]) for b in bodies}
    holders: dict[int, list[int]] = {}
    for b in bodies:
        for p in pts[b]:
            holders.setdefault(p, []).append(b)
    read = {p for e in step.equations if e.kind is not EqKind.PIN for _, p in e.refs}
    sketch = {p: (float(one.local[(n, p)][0][0]), float(one.local[(n, p)][1][0]))
              for n, b in enumerate(bodies) for p in pts[b]}

    def dist(p: int, q: int) -> float:
        (ax, ay), (bx, by) = sketch[p], sketch[q]
        d = math.hypot(bx - ax, by - ay)
        return d if math.isfinite(d) else 0.0

    needed: dict[int, list[int]] = {}
    anchors: dict[int, tuple[int, int]] = {}
    theta_bodies = []
    for b in bodies:
        known = [p for p in pts[b] if p not in solves]
        need = [p for p in pts[b] if p not in solves or len(holders[p]) > 1 or p in read]
        if len(pts[b]) == 1:
            theta_bodies.append(b)
            needed[b] = list(pts[b])
            continue
        if len(known) >= 2 or not need:
            raise _NotCovered
        if known:
            a = known[0]
            others = [p for p in need if p != a] or [p for p in pts[b] if p != a]
            anchor = (a, max(others, key=lambda q: dist(a, q)))
        else:
            cands = need if len(need) >= 2 else pts[b]
            pairs = [(p, q) for i, p in enumerate(cands) for q in cands[i + 1:]]
            if len(need) == 1:
                pairs = [pq for pq in pairs if need[0] in pq]
            anchor = max(pairs, key=lambda pq: dist(*pq))
        anchors[b] = anchor
        needed[b] = sorted(set(need) | set(anchor), key=pts[b].index)
    var_points = sorted({p for b in bodies for p in needed[b] if p in solves})
    vindex = {p: n for n, p in enumerate(var_points)}
    inputs = list(one.read_points)
    iindex = {p: n for n, p in enumerate(inputs)}
    nth0 = 2 * len(var_points)

    def ref(p: int) -> int:
        if p in vindex:
            return vindex[p]
        if p in iindex:
            return -1 - iindex[p]
        raise _NotCovered  # a point neither unknown nor read

    consts: list[tuple] = []  # ("dist", n, p, q) | ("lam"/"mu", n, a, b, p) | ("angle", …)

    def const(c: tuple) -> int:
        consts.append(c)
        return len(consts) - 1

    sidx = {b: n for n, b in enumerate(bodies)}
    asrc: list[list[int]] = [[0, 0, 0, 0]]  # source 0: the ground
    source: dict[int, int] = {0: 0}
    for b in bodies:
        if b in anchors:
            a, q = anchors[b]
            source[b] = len(asrc)
            asrc.append([1, ref(a), ref(q), const(("dir", sidx[b], a, q))])
        else:
            source[b] = len(asrc)
            asrc.append([2, nth0 + theta_bodies.index(b), 0, 0])
    for b, (p, q, _) in one.angle_refs.items():
        source[b] = len(asrc)
        asrc.append([1, ref(p), ref(q), const(("angle0", b))])
    drives = sorted({e.drive for e in step.equations if e.kind in
                     (EqKind.ROTARY, EqKind.ALONG, EqKind.LENGTH)})
    dslot = {k: n for n, k in enumerate(drives)}
    rows: list[list[int]] = []
    nrow = 0

    def row(kind: int, r0=0, r1=0, r2=0, k0=0, k1=0, drv=0, width=1) -> None:
        nonlocal nrow
        rows.append([kind, r0, r1, r2, k0, k1, drv, nrow])
        nrow += width

    for b in bodies:
        if b not in anchors:
            continue
        a, q = anchors[b]
        n = sidx[b]
        row(0, ref(a), ref(q), k0=const(("dist", n, a, q)))
        for p in needed[b]:
            if p not in (a, q):
                row(1, ref(a), ref(q), ref(p), const(("lam", n, a, q, p)),
                    const(("mu", n, a, q, p)), width=2)
    for e in step.equations:
        r = [ref(p) for _, p in e.refs]
        if e.kind is EqKind.PIN:
            continue
        if e.kind is EqKind.ON_LINE:
            row(2, r[0], r[1], r[2])
        elif e.kind is EqKind.ANGLE:
            row(3, source[e.angle_bodies[0]], source[e.angle_bodies[1]])
        elif e.kind is EqKind.ROTARY:
            row(4, source[e.angle_bodies[0]], source[e.angle_bodies[1]],
                k0=const(("initial", e.drive)), drv=dslot[e.drive])
        elif e.kind is EqKind.ALONG:
            row(5, r[0], r[1], r[2], drv=dslot[e.drive])
        elif e.kind is EqKind.LENGTH:
            row(6, r[0], r[1], drv=dslot[e.drive])
        elif e.kind is EqKind.DISTANCE:
            row(0, r[0], r[1], k0=const(("pair", step.equations.index(e))))
        else:  # pragma: no cover - every kind but ROLLING is above
            raise _NotCovered
    nv = nth0 + len(theta_bodies)
    if nrow != nv or any(source.get(b) is None for e in step.equations
                         for b in e.angle_bodies):
        raise _NotCovered
    place = []
    for p in step.solves:
        b = next(b for b in bodies if p in pts[b])
        if p in vindex:
            place.append([p, 0, vindex[p], 0, 0, 0])
        else:
            a, q = anchors[b]
            place.append([p, 1, ref(a), ref(q), const(("lam", sidx[b], a, q, p)),
                          const(("mu", sidx[b], a, q, p))])
    isang = np.array([any(e.kind is EqKind.ROTARY and e.drive == k for e in step.equations)
                      for k in drives], dtype=bool)
    isth = np.array([False] * nth0 + [True] * len(theta_bodies), dtype=bool)
    return Encoded(np.array(rows, dtype=np.int64).reshape(-1, 8),
                   np.array(asrc, dtype=np.int64), tuple(consts),
                   np.array(inputs, dtype=np.int64), np.array(drives, dtype=np.int64), isang,
                   tuple(var_points), tuple(theta_bodies),
                   np.array(place, dtype=np.int64).reshape(-1, 6),
                   np.array([[b, source[b]] for b in bodies], dtype=np.int64).reshape(-1, 2),
                   isth, nrow)


def _constants(enc: Encoded, one: blocks.Block, D: int) -> np.ndarray:
    """The (D, k) constant table of the encoded rows, from the block's sketch (``one``)."""
    K = np.zeros((D, max(1, len(enc.consts))))
    with np.errstate(all="ignore"):
        for c, spec in enumerate(enc.consts):
            kind = spec[0]
            if kind in ("dist", "dir", "lam", "mu"):
                n, a, q = spec[1:4]
                ax, ay = one.local[(n, a)]
                bx, by = one.local[(n, q)]
                vx, vy = bx - ax, by - ay
                if kind == "dist":
                    K[:, c] = np.hypot(vx, vy)
                elif kind == "dir":
                    K[:, c] = np.arctan2(vy, vx)
                else:
                    px, py = one.local[(n, spec[4])]
                    wx, wy = px - ax, py - ay
                    q2 = vx * vx + vy * vy
                    K[:, c] = ((wx * vx + wy * vy) if kind == "lam" else (vx * wy - vy * wx)) / q2
            elif kind == "angle0":
                K[:, c] = one.angle_refs[spec[1]][2]
            elif kind == "initial":
                K[:, c] = one.initials[spec[1]]
            else:  # "pair": a rolling pair's kept center distance
                K[:, c] = one.pair_consts[spec[1]][0]
    return K


def _functions(enc: Encoded):
    """What ``newton_kernel.run_block`` calls for ``enc``'s block, (residual, LU, solve): the
    ones generated for its table, unless generating is off or the block is too large for it
    (newton_codegen.MAX_GENERATED_ROWS); else the table-driven ones."""
    from . import newton_codegen, newton_table

    if not (GENERATE and enc.nrows <= newton_codegen.MAX_GENERATED_ROWS):
        return newton_table.table_functions()
    got = _generated.get(id(enc))  # (the source written and hashed once per Encoded)
    if got is None or got[0] is not enc:
        got = _generated[id(enc)] = (enc, newton_codegen.kernel(enc))
    return got[1]


#: id(Encoded) -> (the Encoded, its generated functions)
_generated: dict[int, tuple] = {}


def solve_block_compiled(step: Step, P: np.ndarray, C: np.ndarray, Phi: np.ndarray,
                         ground: np.ndarray, body_points: Sequence[Sequence[int]],
                         series: dict[int, np.ndarray],
                         progress: Callable[[float], None] | None = None,
                         TH: np.ndarray | None = None,
                         stop_on_failure: bool = False,
                         lead_in: int = 0) -> tuple[np.ndarray, dict[int, tuple[int, str]]]:
    """``blocks.solve_block`` in point coordinates, compiled (see the module's docstring)."""
    enc = encode(step, body_points, C) if available() else None
    if enc is None:
        return blocks.solve_block(step, P, C, Phi, ground, body_points, series, progress, TH,
                                  stop_on_failure, lead_in)
    from numba.core.errors import NumbaExperimentalFeatureWarning

    from . import newton_kernel as nk

    R = _functions(enc)
    D, S = P.shape[2], P.shape[3]
    one = blocks.Block(step, body_points, C, np.ones(D))
    size, tol, resolvable = blocks._sizes(one, ground)
    with np.errstate(all="ignore"):  # the block's sketched center, as blocks.solve_block's
        cx = np.mean(np.stack([a for a, _ in one.local.values()], axis=1), axis=1)
        cy = np.mean(np.stack([b for _, b in one.local.values()], axis=1), axis=1)
    cx, cy = np.where(np.isfinite(cx), cx, 0.0), np.where(np.isfinite(cy), cy, 0.0)
    one = one.shifted(cx, cy)
    K = _constants(enc, one, D)
    anchored = [c for c, spec in enumerate(enc.consts) if spec[0] == "dist"]
    with np.errstate(invalid="ignore"):
        if anchored and (K[:, anchored] <= 1e-6 * size[:, None]).any():
            # two anchors drawn (nearly) on one place: no frame to hold the body's other points
            # by; the pose formulation does not need one
            return blocks.solve_block(step, P, C, Phi, ground, body_points, series, progress,
                                      TH, stop_on_failure, lead_in)
    n = enc.isth.size
    X1 = np.zeros((D, n))
    index = {p: k for k, b in enumerate(step.bodies) for p in body_points[b]}
    for r, p in enumerate(enc.var_points):
        X1[:, 2 * r], X1[:, 2 * r + 1] = one.local[(index[p], p)]
    ni, nd = enc.inputs.size, enc.drives.size
    sku, skphi = np.full((D, 2 * ni), np.nan), np.full((D, nd), np.nan)
    if one.has_sketch:
        for k, p in enumerate(enc.inputs):
            sku[:, 2 * k], sku[:, 2 * k + 1] = one.sketch_points[int(p)]
        for k, dr in enumerate(enc.drives):
            skphi[:, k] = one.sketch_drives[int(dr)]
    sign1, ld1 = np.zeros(D), np.full(D, np.nan)
    had = np.zeros(D, dtype=bool)
    if one.has_sketch:  # and run_block's first call sets sign1, ld1 at the sketch
        had = resolvable.copy()
    lost = ~resolvable
    X0, hasx0 = X1.copy(), np.zeros(D, dtype=bool)
    thu = np.zeros((D, enc.th_out.shape[0]))
    ok_all = np.zeros((D, S), dtype=bool)
    cause_s, cause_k = np.full(D, -1, dtype=np.int64), np.where(resolvable, 0, 2)
    cause_s[~resolvable] = 0
    th = TH if TH is not None else np.empty((0, D, S))
    dims = np.array([n, 2 * ni, nd, enc.eq.shape[0], enc.asrc.shape[0], K.shape[1]],
                    dtype=np.int64)
    # one kernel call for all the samples unless progress is reported (every
    # PROGRESS_SAMPLES): each call costs numba's typing of its arguments, ~1 ms
    chunk = S if progress is None else PROGRESS_SAMPLES
    s0 = 0
    with warnings.catch_warnings():  # numba's note that first-class functions are new
        warnings.simplefilter("ignore", NumbaExperimentalFeatureWarning)
        while s0 < S:
            s1 = min(S, s0 + chunk)
            nk.run_block(R[0], R[1], R[2], R[3], dims, P, Phi, th, TH is not None, enc.eq,
                         enc.asrc, K, enc.inputs, enc.drives, enc.is_angle, sku, skphi,
                         one.has_sketch, cx, cy, size, tol, enc.place, enc.th_out, enc.isth,
                         X1, X0, hasx0, sign1, ld1, had, lost, thu, ok_all, cause_s, cause_k,
                         s0, s1, stop_on_failure, lead_in, enc.nrows,
                         s0 == 0 and one.has_sketch)
            s0 = s1
            if progress is not None:
                progress(s0 / S)
    causes = {int(d): (int(cause_s[d]), blocks.BRANCH if cause_k[d] == 1 else blocks.PRECISION)
              for d in np.flatnonzero(cause_k)}
    return ok_all, causes
