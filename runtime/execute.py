"""Execute a solving plan with numpy, vectorised over designs × samples.

Positions are held in one array ``P`` of shape ``(D, S, n, 2)``: D designs (sets of
dimensions for the same topology), S samples, n points. Every closed-form step is one kernel
over the whole ``(D, S)`` batch, with no Python loop over samples or designs. Numeric blocks run
a damped Newton iteration batched over designs, sample after sample, each sample starting from
the previous solution (continuation); their Jacobians are exact, by complex-step
differentiation of the residuals.

A sample where a step has no real solution is not smeared into NaN silently: each step reports
a validity mask, the first failure of each step is kept (:class:`Failure`), and ``valid`` is
false for the sample.

This module imports only the compiler's plain data types (the Plan and its drive laws).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TypeAlias

import numpy as np

from ..compiler.law import DriveLaw, evaluate_law
from ..compiler.steps import EqKind, Plan, Step, StepKind

__all__ = ["Failure", "RunOutput", "run_plan", "unwrap_angles"]

#: what a kernel returns: a (D, S) mask of the samples it solved, or True when it cannot fail
Solved: TypeAlias = np.ndarray | bool

#: Newton stops when every residual is below this, relative to the mechanism's size.
NEWTON_TOL = 1e-12
NEWTON_MAX_ITER = 40
#: Complex-step size (the derivative is exact to rounding for any small step).
CSTEP = 1e-30


@dataclass(frozen=True)
class Failure:
    """The first sample at which one step could not be solved."""

    step: int
    design: int
    sample: int


@dataclass
class RunOutput:
    P: np.ndarray  # (D, S, n, 2), NaN where a sample is not valid
    Phi: np.ndarray  # (D, a, S) drive values
    valid: np.ndarray  # (D, S)
    failures: list[Failure]
    P_raw: np.ndarray  # positions as far as each step got (for explaining failures)
    TH: np.ndarray | None = None  # (bodies, D, S) unwrapped orientations that ROLL computed


def run_plan(plan: Plan, times: np.ndarray, constants: np.ndarray | None = None,
             laws: Sequence[Sequence[DriveLaw]] | None = None,
             progress: Callable[[float], None] | None = None,
             phi: np.ndarray | None = None) -> RunOutput:
    """Solve every sample. ``constants`` is (D, n_consts) for D designs (default: the plan's
    own sketch); ``laws`` per design (a list of D tuples of DriveLaw; default: the plan's).
    ``progress(fraction)`` is called as the steps (and a numeric block's samples) are done."""
    times = np.asarray(times, dtype=float)
    C = np.asarray(plan.constants if constants is None else constants, dtype=float)
    if C.ndim == 1:
        C = C[None, :]
    D, S, n = C.shape[0], times.shape[0], plan.n_points
    if phi is not None:  # the drive values of every design, already evaluated
        Phi = np.asarray(phi, dtype=float)
    else:
        design_laws = laws if laws is not None else [plan.laws] * D
        Phi = np.empty((D, len(plan.laws), S))
        for d in range(D):
            for k, law in enumerate(design_laws[d]):
                Phi[d, k] = np.broadcast_to(np.asarray(evaluate_law(law.expr, times), float),
                                            (S,))
    # Internally each coordinate of each point is one contiguous (D, S) array: X[i, 0], X[i, 1].
    # Every point is written by the ground or by a step (the planner solves them all), so the
    # array need not be filled first.
    X = np.empty((n, 2, D, S))
    for g, (cx, cy) in zip(plan.ground_points, zip(plan.ground_consts[::2],
                                                    plan.ground_consts[1::2])):
        X[g, 0] = C[:, cx, None]
        X[g, 1] = C[:, cy, None]
    # a drive whose schedule has no value (NaN, inf) at a sample: nothing can be placed there
    valid = np.isfinite(Phi).all(axis=1) if Phi.shape[1] else np.ones((D, S), dtype=bool)
    failures: list[Failure] = []
    if not valid.all():
        where = np.argwhere(~valid)
        d, s = where[np.argsort(where[:, 1], kind="stable")][0]
        failures.append(Failure(-1, int(d), int(s)))
    scale = max(1.0, float(np.nanmax(np.abs(C))) if C.size else 1.0)
    # bodies' orientations relative to the sketch, unwrapped over the samples (ground: 0); only
    # plans with rolling pairs need them (the POLAR steps then record the angles they set)
    TH: np.ndarray | None = None
    if any(s.kind in (StepKind.ROLL, StepKind.EPICYCLIC)
           or any(e.kind is EqKind.ROLLING for e in s.equations) for s in plan.steps):
        TH = np.full((len(plan.body_names), D, S), np.nan)
        TH[0] = 0.0
    total = max(1, len(plan.steps))
    ok: Solved
    for index, step in enumerate(plan.steps):
        if progress is not None:
            progress(index / total)
        if step.kind is StepKind.NUMERIC:
            done_before = index / total
            block_progress: Callable[[float], None] | None = (
                None if progress is None else
                (lambda f, b=done_before: progress(b + f / total)))
            ok = _numeric(step, X, C, Phi, scale, plan.body_points, block_progress, TH)
        elif step.kind in (StepKind.ROLL, StepKind.EPICYCLIC) or (
                step.kind is StepKind.PLACE and step.points[1] < 0):
            assert TH is not None  # allocated above for every plan with rolling steps
            if step.kind is StepKind.ROLL:
                ok = _roll(step, X, C, TH)
            elif step.kind is StepKind.EPICYCLIC:
                ok = _epicyclic(step, X, C, TH)
            else:
                ok = _place_turned(step, X, C, TH)
        elif step.kind is StepKind.POLAR:
            ok = _polar(step, X, C, Phi, TH)
        else:
            ok = _KERNELS[step.kind](step, X, C, Phi)
        if ok is True:
            continue
        bad = ~ok & valid
        if bad.any():
            where = np.argwhere(bad)
            d, s = where[np.argsort(where[:, 1], kind="stable")][0]
            failures.append(Failure(index, int(d), int(s)))
        valid &= ok
    P = X.transpose(2, 3, 0, 1)  # (D, S, n, 2), a view
    raw = P  # the positions as far as each step got (X is not touched again)
    if failures:
        P = P.copy()
        P[~valid] = np.nan
    return RunOutput(P, Phi, valid, failures, raw, TH)


def _col(C: np.ndarray, slot: int) -> np.ndarray:
    """A constant per design, shaped to broadcast over samples: (D, 1)."""
    return C[:, slot, None]


def _dir(X: np.ndarray, p: int, q: int) -> tuple[np.ndarray, np.ndarray]:
    """The unit vector from p to q."""
    dx = X[q, 0] - X[p, 0]
    dy = X[q, 1] - X[p, 1]
    L = np.hypot(dx, dy)
    return dx / L, dy / L


def _place(step: Step, X: np.ndarray, C: np.ndarray, Phi: np.ndarray) -> Solved:
    _, p, q, *_ = step.points
    _put(step, X, C, *_dir(X, p, q))
    return True  # NaN in means an earlier step already failed


def _put(step: Step, X: np.ndarray, C: np.ndarray, ex: np.ndarray | float,
         ey: np.ndarray | float) -> None:
    """Place a PLACE step's targets at their local coordinates (u along e, v across it) from
    its anchor."""
    a, _, _, *targets = step.points
    ax, ay = X[a, 0], X[a, 1]
    for n, t in enumerate(targets):
        u = _col(C, step.consts[2 * n])
        v = _col(C, step.consts[2 * n + 1])
        X[t, 0] = ax + u * ex - v * ey
        X[t, 1] = ay + u * ey + v * ex


def unwrap_angles(angle: np.ndarray, near: np.ndarray | float) -> np.ndarray:
    """``angle`` (D, S) made continuous along the samples over its finite values (a failed
    sample in between does not spoil the ones after it), its first sample the turn nearest to
    ``near`` (per design)."""
    finite = np.isfinite(angle)
    if finite.all():
        out = np.unwrap(angle, axis=-1)
    else:  # carry the last finite value over the gaps, unwrap, then put the gaps back
        idx = np.where(finite, np.arange(angle.shape[-1]), 0)
        np.maximum.accumulate(idx, axis=-1, out=idx)
        filled = np.take_along_axis(np.where(finite, angle, 0.0), idx, axis=-1)
        out = np.unwrap(filled, axis=-1)
        out[~finite] = np.nan
    first = np.take_along_axis(out, np.argmax(finite, axis=-1)[..., None], axis=-1)
    return out - 2 * np.pi * np.round((first - near) / (2 * np.pi))


def _roll(step: Step, X: np.ndarray, C: np.ndarray, TH: np.ndarray) -> Solved:
    """The second wheel's orientation from the first's: r1·(θ1 − φ) ± r2·(θ2 − φ) = const
    (± is + for an external mesh and a crossed belt), exact for any number of turns."""
    c1, c2, p, q = step.points
    b1, b2 = step.bodies[:2]
    carrier = step.bodies[2] if len(step.bodies) > 2 else -1
    r1, r2, sign, phi0, a0 = (_col(C, k) for k in step.consts)
    if p < 0 or np.isfinite(TH[b1]).any():
        th1 = TH[b1]  # the angle state: exact (set by a drive, a rolling step or a block)
    else:
        raw = np.arctan2(X[q, 1] - X[p, 1], X[q, 0] - X[p, 0]) - a0
        th1 = unwrap_angles(raw, 0.0)
    if carrier >= 0 and np.isfinite(TH[carrier]).any():
        phi = phi0 + TH[carrier]  # the line of centers turns with the body that holds both
    else:
        phi = unwrap_angles(np.arctan2(X[c2, 1] - X[c1, 1], X[c2, 0] - X[c1, 0]), phi0)
    # at the sketch both angles are 0 and phi = phi0
    const = -(r1 + sign * r2) * phi0
    TH[b2] = phi + (const - r1 * (th1 - phi)) / (sign * r2)
    return True


def _known_angle(TH: np.ndarray, X: np.ndarray, b: int, p: int, q: int,
                 a0: np.ndarray) -> np.ndarray:
    """Body b's orientation relative to the sketch: the angle state when it has one, else read
    from its known direction p -> q (sketched at a0), unwrapped."""
    if p < 0 or np.isfinite(TH[b]).any():
        return TH[b]
    return unwrap_angles(np.arctan2(X[q, 1] - X[p, 1], X[q, 0] - X[p, 0]) - a0, 0.0)


def _epicyclic(step: Step, X: np.ndarray, C: np.ndarray, TH: np.ndarray) -> Solved:
    """A carrier's and its planet's orientations from the two wheels the planet rolls on, both
    centered where the carrier pivots: with φ = φ0 + θ_carrier the line of centers of both
    pairs, the relations r_i·(θ_i − φ) ± r_p·(θ_p − φ) = const are
    (r_i ± r_p)·θ_carrier ∓ r_p·θ_p = r_i·θ_i, two linear equations, exact for any turns."""
    _, _, p1, q1, p2, q2 = step.points
    b1, b2, carrier, planet = step.bodies
    r1, r2, rp, s1, s2, a1, a2 = (_col(C, k) for k in step.consts)
    th1 = _known_angle(TH, X, b1, p1, q1, a1)
    th2 = _known_angle(TH, X, b2, p2, q2, a2)
    m1, m2 = r1 + s1 * rp, r2 + s2 * rp
    n1, n2 = s1 * rp, s2 * rp
    det = -m1 * n2 + m2 * n1
    TH[carrier] = (-n2 * r1 * th1 + n1 * r2 * th2) / det
    TH[planet] = (m1 * r2 * th2 - m2 * r1 * th1) / det
    return True


def _place_turned(step: Step, X: np.ndarray, C: np.ndarray, TH: np.ndarray) -> Solved:
    """PLACE on a body whose orientation comes from the angle state."""
    th = TH[step.bodies[0]]
    _put(step, X, C, np.cos(th), np.sin(th))
    return True


def _slot_turn(step: Step, X: np.ndarray, C: np.ndarray, Phi: np.ndarray) -> Solved:
    """Turn a body about its known point K until its slot passes through the known pin A."""
    k, a, *targets = step.points
    fx, fy, dx, dy, br = (_col(C, i) for i in step.consts[:5])
    vx, vy = X[a, 0] - X[k, 0], X[a, 1] - X[k, 1]
    rho2 = vx * vx + vy * vy
    h2 = rho2 - (fx * fx + fy * fy)
    ok = h2 >= -1e-10 * np.maximum(rho2, 1.0)
    lam = br * np.sqrt(np.maximum(h2, 0.0))
    wx, wy = fx + lam * dx, fy + lam * dy  # the pin in the body's sketch frame, from K
    th = np.arctan2(vy, vx) - np.arctan2(wy, wx)
    c, s = np.cos(th), np.sin(th)
    kx, ky = X[k, 0], X[k, 1]
    for n, t in enumerate(targets):
        u = _col(C, step.consts[5 + 2 * n])
        v = _col(C, step.consts[6 + 2 * n])
        X[t, 0] = kx + c * u - s * v
        X[t, 1] = ky + s * u + c * v
    return ok


def _polar(step: Step, X: np.ndarray, C: np.ndarray, Phi: np.ndarray,
           TH: np.ndarray | None = None) -> Solved:
    i, j, t = step.points
    phi = Phi[:, step.drive]
    if TH is not None and len(step.bodies) == 2 and step.bodies[1] == 0:
        # turned against the ground: the body's angle from the sketch, exact for any turn
        TH[step.bodies[0]] = phi - _col(C, step.consts[1])
    if i >= 0:
        phi = phi + np.arctan2(X[i, 1] - X[j, 1], X[i, 0] - X[j, 0])
    r = _col(C, step.consts[0])
    X[t, 0] = X[j, 0] + r * np.cos(phi)
    X[t, 1] = X[j, 1] + r * np.sin(phi)
    return True


def _slide(step: Step, X: np.ndarray, C: np.ndarray, Phi: np.ndarray) -> Solved:
    p, q, s = step.points
    ex, ey = _dir(X, p, q)
    law = Phi[:, step.drive]
    X[s, 0] = X[p, 0] + law * ex
    X[s, 1] = X[p, 1] + law * ey
    return True


def _dyad(step: Step, X: np.ndarray, C: np.ndarray, Phi: np.ndarray) -> Solved:
    a, c, x = step.points
    r1 = _col(C, step.consts[0])
    r2 = Phi[:, step.drive] if step.drive >= 0 else _col(C, step.consts[1])
    br = _col(C, step.consts[2])
    ax, ay = X[a, 0], X[a, 1]
    dx = X[c, 0] - ax
    dy = X[c, 1] - ay
    inv = dx * dx
    inv += dy * dy
    np.reciprocal(inv, out=inv)  # 1 / d²
    r1sq = r1 * r1
    with np.errstate(divide="ignore", invalid="ignore"):
        # along the line a->c as a fraction of d (k), and across it (h / d)
        k = (r1sq - r2 * r2) * inv
        k += 1.0
        k *= 0.5
        h2 = r1sq * inv
        h2 -= k * k
        ok = h2 >= -1e-10 * np.maximum(r1sq, 1.0) * inv
        np.maximum(h2, 0.0, out=h2)
        hd = np.sqrt(h2, out=h2)
        hd *= br
    xo = X[x, 0]
    np.multiply(k, dx, out=xo)
    xo += ax
    xo -= hd * dy
    yo = X[x, 1]
    np.multiply(k, dy, out=yo)
    yo += ay
    yo += hd * dx
    if step.drive >= 0:
        ok &= r2 >= 0
    return ok


def _circle_line(step: Step, X: np.ndarray, C: np.ndarray, Phi: np.ndarray) -> Solved:
    a, p, q, x = step.points
    r, off, br = (_col(C, k) for k in step.consts)
    ex, ey = _dir(X, p, q)
    bx = X[p, 0] - off * ey
    by = X[p, 1] + off * ex
    s = (X[a, 0] - bx) * ex + (X[a, 1] - by) * ey
    fx, fy = bx + s * ex, by + s * ey
    h2 = r * r - ((X[a, 0] - fx) ** 2 + (X[a, 1] - fy) ** 2)
    ok = h2 >= -1e-10 * np.maximum(r * r, 1.0)
    h = br * np.sqrt(np.maximum(h2, 0.0))
    X[x, 0] = fx + h * ex
    X[x, 1] = fy + h * ey
    return ok


def _line_line(step: Step, X: np.ndarray, C: np.ndarray, Phi: np.ndarray) -> Solved:
    """A sliding block's point x on its guide's line (shifted by its offset) where the block's
    slot, turned as the guide turns, passes through the pin a: two lines meet."""
    p, q, a, x = step.points
    g0x, g0y, e0x, e0y, off, wx0, wy0 = (_col(C, k) for k in step.consts)
    gx, gy = _dir(X, p, q)
    c, s = gx * g0x + gy * g0y, g0x * gy - g0y * gx  # the guide's turn since the sketch
    ex, ey = c * e0x - s * e0y, s * e0x + c * e0y
    wx, wy = c * wx0 - s * wy0, s * wx0 + c * wy0
    ox, oy = X[p, 0] - off * gy, X[p, 1] + off * gx  # a point of the shifted guide line
    rx, ry = X[a, 0] + wx - ox, X[a, 1] + wy - oy  # to a point of the line along the slot
    lam = (rx * ey - ry * ex) / (gx * ey - gy * ex)
    X[x, 0] = ox + lam * gx
    X[x, 1] = oy + lam * gy
    return True


# ---- numeric blocks ----------------------------------------------------------------------------

class _Block:
    """The residual of one numeric block for a batch of designs at one sample."""

    def __init__(self, step: Step, plan_body_points: Sequence[Sequence[int]], C: np.ndarray):
        self.step = step
        self.bodies = step.bodies
        self.local: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
        k = 0
        for n, b in enumerate(step.bodies):
            for p in plan_body_points[b]:
                self.local[(n, p)] = (C[:, step.consts[k]], C[:, step.consts[k + 1]])
                k += 2
        npts = k // 2
        extra = step.points[npts:]
        self.angle_refs: dict[int, tuple[int, int, np.ndarray]] = {}
        for m in range(0, len(extra), 3):
            b, p, q = extra[m:m + 3]
            self.angle_refs[b] = (p, q, C[:, step.consts[k]])
            k += 1
        self.initials: dict[int, np.ndarray] = {}
        for drive in sorted({e.drive for e in step.equations if e.kind is EqKind.ROTARY}):
            self.initials[drive] = C[:, step.consts[k]]
            k += 1
        # per rolling equation: (r1, r2, sign, phi0); per distance equation: (d0,)
        self.pair_consts: dict[int, tuple] = {}
        for n, e in enumerate(step.equations):
            if e.kind is EqKind.ROLLING:
                self.pair_consts[n] = tuple(C[:, step.consts[k + i]] for i in range(4))
                k += 4
            elif e.kind is EqKind.DISTANCE:
                self.pair_consts[n] = (C[:, step.consts[k]],)
                k += 1
        self.index = {b: n for n, b in enumerate(step.bodies)}
        # set by the caller for each sample: known bodies' unwrapped angles, and each rolling
        # pair's center direction at the sample before (to keep φ continuous)
        self.th_now: dict[int, np.ndarray] = {}
        self.phi_ref: dict[int, np.ndarray] = {}

    @property
    def rolling(self) -> bool:
        return bool(self.pair_consts)

    def widened(self, m: int) -> _Block:
        """The same block for a batch repeated m times (each design m times in a row)."""
        wide = _Block.__new__(_Block)
        wide.__dict__ = dict(self.__dict__)
        wide.local = {k: (np.repeat(a, m), np.repeat(b, m)) for k, (a, b) in self.local.items()}
        wide.angle_refs = {k: (p, q, np.repeat(a0, m)) for k, (p, q, a0) in
                           self.angle_refs.items()}
        wide.initials = {k: np.repeat(v, m) for k, v in self.initials.items()}
        wide.pair_consts = {k: tuple(np.repeat(c, m) for c in v)
                            for k, v in self.pair_consts.items()}
        wide.th_now = {k: np.repeat(v, m) for k, v in self.th_now.items()}
        wide.phi_ref = {k: np.repeat(v, m) for k, v in self.phi_ref.items()}
        return wide

    def phi(self, X: np.ndarray, Pk: np.ndarray, e: int) -> np.ndarray:
        """The direction from the pair's first center to its second, continuous from the
        sample before (an arctangent of the turn since then: complex-step friendly)."""
        (ax, ay), (bx, by) = (self.pos(X, Pk, *r) for r in self.step.equations[e].refs)
        ref = self.phi_ref[e]
        c, s = np.cos(ref), np.sin(ref)
        vx, vy = bx - ax, by - ay
        return ref + np.arctan((-vx * s + vy * c) / (vx * c + vy * s))

    def pos(self, X: np.ndarray, Pk: np.ndarray, body: int,
            p: int) -> tuple[np.ndarray, np.ndarray]:
        if body < 0:
            return Pk[p, 0], Pk[p, 1]
        n = self.index.get(body, body)
        lx, ly = self.local[(n, p)]
        tx, ty, th = X[:, 3 * n], X[:, 3 * n + 1], X[:, 3 * n + 2]
        c, s = np.cos(th), np.sin(th)
        return c * lx - s * ly + tx, s * lx + c * ly + ty

    def theta(self, X: np.ndarray, Pk: np.ndarray, body: int) -> np.ndarray:
        if body in self.index:
            return X[:, 3 * self.index[body] + 2]
        if body == 0:
            return np.zeros(X.shape[0])
        if body in self.th_now:
            return self.th_now[body]
        p, q, a0 = self.angle_refs[body]
        return np.arctan2(Pk[q, 1] - Pk[p, 1], Pk[q, 0] - Pk[p, 0]) - a0

    def residual(self, X: np.ndarray, Pk: np.ndarray, phi: np.ndarray) -> np.ndarray:
        rows = []
        for e in self.step.equations:
            refs = e.refs
            if e.kind is EqKind.PIN:
                (ax, ay), (bx, by) = (self.pos(X, Pk, *refs[0]), self.pos(X, Pk, *refs[1]))
                rows += [ax - bx, ay - by]
            elif e.kind is EqKind.ON_LINE:
                (cx, cy), (sx, sy), (ex, ey) = (self.pos(X, Pk, *r) for r in refs)
                L = np.sqrt((ex - sx) ** 2 + (ey - sy) ** 2)
                rows.append(((cx - sx) * (ey - sy) - (cy - sy) * (ex - sx)) / L)
            elif e.kind is EqKind.ANGLE:
                # 2·sin(d/2): zero only at whole turns, not also at half turns as sin(d) is
                a, b = e.angle_bodies
                rows.append(2 * np.sin((self.theta(X, Pk, a) - self.theta(X, Pk, b)) / 2))
            elif e.kind is EqKind.ROTARY:
                a, b = e.angle_bodies
                rows.append(2 * np.sin((self.theta(X, Pk, a) - self.theta(X, Pk, b)
                                        - (phi[:, e.drive] - self.initials[e.drive])) / 2))
            elif e.kind is EqKind.ALONG:
                (sx, sy), (cx, cy), (ex, ey) = (self.pos(X, Pk, *r) for r in refs)
                L = np.sqrt((ex - sx) ** 2 + (ey - sy) ** 2)
                rows.append(((cx - sx) * (ex - sx) + (cy - sy) * (ey - sy)) / L
                            - phi[:, e.drive])
            elif e.kind is EqKind.LENGTH:
                (px, py), (qx, qy) = (self.pos(X, Pk, *r) for r in refs)
                rows.append(np.sqrt((qx - px) ** 2 + (qy - py) ** 2) - phi[:, e.drive])
            elif e.kind is EqKind.ROLLING:
                n = self.step.equations.index(e)
                r1, r2, sign, phi0 = self.pair_consts[n]
                a, b = e.angle_bodies
                f = self.phi(X, Pk, n)
                rows.append(r1 * (self.theta(X, Pk, a) - f) + sign * r2 * (self.theta(X, Pk, b) - f)
                            + (r1 + sign * r2) * phi0)
            elif e.kind is EqKind.DISTANCE:
                n = self.step.equations.index(e)
                (px, py), (qx, qy) = (self.pos(X, Pk, *r) for r in refs)
                rows.append(np.sqrt((qx - px) ** 2 + (qy - py) ** 2) - self.pair_consts[n][0])
        return np.stack(rows, axis=1)

    def jacobian(self, X: np.ndarray, Pk: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """Exact derivatives by complex-step differentiation, all columns in one evaluation:
        the batch is widened m times, each copy stepped in one unknown."""
        B, m = X.shape
        Xc = np.repeat(X[:, None, :], m, axis=1).astype(complex)
        Xc[:, np.arange(m), np.arange(m)] += 1j * CSTEP
        Pc = np.repeat(Pk[..., None], m, axis=-1).reshape(Pk.shape[0], 2, B * m)
        wide = self.widened(m)
        R = wide.residual(Xc.reshape(B * m, m), Pc.astype(complex), np.repeat(phi, m, axis=0))
        return (R.imag / CSTEP).reshape(B, m, -1).transpose(0, 2, 1)


def _newton(block: _Block, X: np.ndarray, Pk: np.ndarray, phi: np.ndarray,
            tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Damped Newton from X for a batch; returns (solution, converged mask)."""
    B = X.shape[0]
    F = block.residual(X, Pk, phi)
    norm = np.abs(F).max(axis=1)
    done = norm < tol
    for _ in range(NEWTON_MAX_ITER):
        if done.all():
            break
        J = block.jacobian(X, Pk, phi)
        try:
            dx = np.linalg.solve(J, -F[..., None])[..., 0]
        except np.linalg.LinAlgError:
            dx = np.einsum("bij,bj->bi", np.linalg.pinv(J), -F)
        dx[done] = 0.0
        dx[~np.isfinite(dx)] = 0.0
        step_len = np.ones(B)
        for _halve in range(8):  # damping: accept a step only if it lowers the residual
            trial = X + step_len[:, None] * dx
            Ft = block.residual(trial, Pk, phi)
            nt = np.abs(Ft).max(axis=1)
            better = (nt < norm) | done
            if better.all():
                break
            step_len = np.where(better, step_len, step_len / 2)
        X = np.where(better[:, None], trial, X)
        F = np.where(better[:, None], Ft, F)
        norm = np.where(better, nt, norm)
        # converged, or at the floor of rounding: no step lowers a residual that is tiny
        done = (norm < tol) | (~better & (norm < 1e3 * tol))
    return X, done & np.isfinite(norm)


#: Samples solved together in one batched Newton (continuation predicts each from the last two
#: solutions); a chunk that fails or jumps is solved again one sample at a time.
MAX_CHUNK = 64


def _numeric(step: Step, P: np.ndarray, C: np.ndarray, Phi: np.ndarray, scale: float,
             body_points: Sequence[Sequence[int]],
             progress: Callable[[float], None] | None = None,
             TH: np.ndarray | None = None) -> np.ndarray:
    """``P`` is the (n, 2, D, S) position array. Samples are taken in order (continuation);
    up to MAX_CHUNK of them at once in one batch when the motion is smooth. A block holding a
    rolling relation keeps each pair's center direction continuous: every sample of a chunk
    measures it from the direction extrapolated for that sample from the two before."""
    D, S = P.shape[2], P.shape[3]
    m = 3 * len(step.bodies)
    blocks: dict[int, _Block] = {}

    def block_for(K: int) -> _Block:
        if K not in blocks:
            blocks[K] = _Block(step, body_points, np.repeat(C, K, axis=0))
        return blocks[K]

    rolling = block_for(1).rolling
    series: dict[int, np.ndarray] = {}
    # each rolling pair's center direction at the last two solved samples, per design
    phi_last: dict[int, np.ndarray] = {}
    phi_before: dict[int, np.ndarray] = {}
    if rolling:
        one = block_for(1)
        for b, (p, q, a0) in one.angle_refs.items():
            if p < 0:
                assert TH is not None  # run_plan allocates it for a block with rolling pairs
                series[b] = TH[b]
            else:  # a known body's orientation, unwrapped over the samples
                raw = np.arctan2(P[q, 1] - P[p, 1], P[q, 0] - P[p, 0]) - a0[:, None]
                series[b] = unwrap_angles(raw, 0.0)
        for n, consts in one.pair_consts.items():
            if len(consts) == 4:
                phi_last[n] = consts[3].copy()

    owner = {p: next(b for b in step.bodies if p in body_points[b]) for p in step.solves}
    ok_all = np.zeros((D, S), dtype=bool)
    tol = NEWTON_TOL * scale
    X1 = np.zeros((D, m))  # the last solution
    X0 = None  # the one before
    s, chunk = 0, 1
    while s < S:
        K = min(chunk, S - s)
        if X0 is None or np.abs(X1 - X0).max() > 0.01 * scale:
            K = 1  # no trend yet, or coarse steps: one sample at a time
        block = block_for(K)
        ks = np.arange(1, K + 1)
        if rolling:
            block.th_now = {b: v[:, s:s + K].reshape(D * K) for b, v in series.items()}
            block.phi_ref = {}
            for n, last in phi_last.items():
                step_ = (last - phi_before[n]) if n in phi_before and K > 1 else 0.0
                block.phi_ref[n] = (last[:, None] + ks[None, :] * np.asarray(step_)[..., None]
                                    if K > 1 else last[:, None]).reshape(D * K)
        if X0 is None:
            guess = np.repeat(X1[:, None, :], K, axis=1)
        else:
            guess = X1[:, None, :] + ks[None, :, None] * (X1 - X0)[:, None, :]
        guess = guess.reshape(D * K, m)
        Pk = P[:, :, :, s:s + K].reshape(P.shape[0], 2, D * K)
        phi = Phi[:, :, s:s + K].transpose(0, 2, 1).reshape(D * K, -1)
        Xs, ok = _newton(block, guess, Pk, phi, tol)
        # a body's angle is only known up to whole turns: keep each next to its prediction
        th = slice(2, None, 3)
        Xs[:, th] -= 2 * np.pi * np.round((Xs[:, th] - guess[:, th]) / (2 * np.pi))
        jump = False
        if K > 1 and X0 is not None:
            # a solution that leaps much further than the motion so far has changed branch
            path = np.concatenate([X1[:, None, :], Xs.reshape(D, K, m)], axis=1)
            leap = np.abs(np.diff(path, axis=1)).max(axis=(1, 2))
            usual = np.abs(X1 - X0).max(axis=1)
            jump = bool((leap > 2 * usual + 1e-9 * scale).any())
        if K > 1 and (not ok.all() or jump):
            chunk = 1  # solve this stretch sample by sample
            continue
        if K == 1 and not ok.all() and X0 is not None:
            # the extrapolated guess may overshoot near a turning point: start from the last
            # solution instead
            again, ok_again = _newton(block, X1.copy(), Pk, phi, tol)
            again[:, 2::3] -= 2 * np.pi * np.round((again[:, 2::3] - X1[:, 2::3]) / (2 * np.pi))
            Xs = np.where(ok[:, None], Xs, again)
            ok = ok | ok_again
        Xs3 = Xs.reshape(D, K, m)
        ok2 = ok.reshape(D, K)
        if rolling:  # keep each pair's direction continuous, and record the block's angles
            for n in list(phi_last):
                got = np.where(ok, block.phi(Xs, Pk, n), block.phi_ref[n]).reshape(D, K)
                phi_before[n] = got[:, -2] if K > 1 else phi_last[n]
                phi_last[n] = got[:, -1]
            if TH is not None:
                for k_b, b in enumerate(step.bodies):
                    TH[b][:, s:s + K] = np.where(ok2, Xs3[:, :, 3 * k_b + 2], np.nan)
        ok_all[:, s:s + K] = ok2
        for p, b in owner.items():
            x, y = block.pos(Xs, Pk, b, p)
            x = np.where(ok, x, np.nan).reshape(D, K)
            y = np.where(ok, y, np.nan).reshape(D, K)
            P[p, 0, :, s:s + K] = x
            P[p, 1, :, s:s + K] = y
        last_good = np.where(ok2[:, -1:, None], Xs3[:, -1:, :], X1[:, None, :])[:, 0]
        X0 = X1 if ok2[:, -1].all() else None
        X1 = last_good
        s += K
        chunk = min(MAX_CHUNK, chunk * 2) if ok.all() else 1
        if progress is not None:
            progress(s / S)
    return ok_all


_KERNELS = {StepKind.PLACE: _place, StepKind.POLAR: _polar, StepKind.SLIDE: _slide,
            StepKind.DYAD: _dyad, StepKind.CIRCLE_LINE: _circle_line,
            StepKind.SLOT_TURN: _slot_turn, StepKind.LINE_LINE: _line_line}
