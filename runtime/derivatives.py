"""Velocities and accelerations through a solving plan, after the positions are known.

:func:`derivatives` takes a run's positions ``P`` (from either backend), the plan, the
constants and the drive laws, and walks the plan's steps once more on second-order jets
(``runtime/jets.py``: a value with its first and second time derivatives):

* the drives' jets come from their laws' exact derivative rules (``law_rates`` in
  ``compiler/law.py``);
* a closed-form step's outputs are its kernel's formula applied to its inputs' jets
  (``runtime/derivative_steps.py``), so ẋ and ẍ follow by the chain rule;
* a numeric block F(q, u) = 0 (poses q, inputs u: known points, drive values, known bodies'
  angles) by the implicit function theorem: J·q̇ = −∂F/∂u·u̇ and J·q̈ = −(F̈ with q̈ = 0). Both
  right-hand sides are the block's own residual (``Block.residual``) evaluated on jets, once
  with q̇ = 0 and once with q̈ = 0; J is its complex-step Jacobian, as the solver's.

Every value is the run's (a point's position from ``P``, a body's unwrapped angle from the
run's angle state): only the derivatives are computed here. Samples that are not valid (NaN in
``P``) give NaN. At a singular pose (a dyad's links in line, a block's J singular) the
velocity is unbounded: it comes out inf or NaN, never a finite guess.

Bodies' angular velocities: a body with two points or more turns as the line between its two
points farthest apart; a body of one point (a wheel on its own, a slider block) has the
orientation jet the plan gave it (a drive, a rolling step, a numeric block), else NaN.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..compiler.law import DriveLaw, law_rates
from ..compiler.steps import Plan, Step, StepKind
from .blocks import Block, _sizes, newton
from .derivative_steps import KERNELS, Frame
from .jets import Jet, atan2

__all__ = ["Derivatives", "derivatives", "drive_rates"]

#: rows (design × sample pairs) of a numeric block differentiated at once (its complex-step
#: Jacobian widens each row by the block's unknowns)
BLOCK_ROWS = 4096


@dataclass
class Derivatives:
    """V, A (D, S, n, 2) in the length unit per s (per s²); Omega, Alpha (D, S, bodies) in
    rad/s (rad/s²), bodies 1 … (every body but the ground, in the plan's order)."""

    V: np.ndarray
    A: np.ndarray
    Omega: np.ndarray
    Alpha: np.ndarray
    body_names: tuple[str, ...]


def drive_rates(plan: Plan, times: np.ndarray, D: int,
                laws: Sequence[Sequence[DriveLaw]] | None = None,
                Phi: np.ndarray | None = None) -> list[Jet]:
    """Each drive's jet (D, S) at ``times``: its rate and acceleration from its law (per design
    when ``laws`` is given, else the plan's), its value the run's ``Phi`` (D, drives, S) when
    given, else the law's."""
    S = times.shape[0]
    out = []
    for k in range(len(plan.laws)):
        parts = np.empty((3, D, S))
        done: dict[int, tuple] = {}
        for d in range(D):
            law = laws[d][k] if laws is not None else plan.laws[k]
            key = id(law.expr)
            if key not in done:
                done[key] = law_rates(law.expr, times)
            for m in range(3):
                parts[m, d] = np.broadcast_to(np.asarray(done[key][m], float), (S,))
        if Phi is not None:
            parts[0] = Phi[:, k]
        out.append(Jet(parts[0], parts[1], parts[2]))
    return out


def derivatives(plan: Plan, P: np.ndarray, C, times: np.ndarray,
                laws: Sequence[Sequence[DriveLaw]] | None = None,
                TH: np.ndarray | None = None, valid: np.ndarray | None = None,
                Phi: np.ndarray | None = None) -> Derivatives:
    """The derivatives of a run: ``P`` (D, S, n, 2) its positions, ``C`` (D, consts) its
    constants, ``times`` (S,), ``laws`` per design (default: the plan's), ``TH`` (bodies, D, S)
    its angle state (``RunOutput.TH``), ``valid`` (D, S), ``Phi`` (D, drives, S) its drive
    values (default: the laws')."""
    with np.errstate(all="ignore"):
        times = np.asarray(times, float)
        phi = drive_rates(plan, times, P.shape[0], laws, Phi)
        return _derivatives(plan, P, np.atleast_2d(np.asarray(C, float)), phi, TH, valid)


def _derivatives(plan: Plan, P: np.ndarray, C: np.ndarray, phi: list[Jet],
                 TH: np.ndarray | None, valid: np.ndarray | None) -> Derivatives:
    D, S, n = P.shape[0], P.shape[1], P.shape[2]
    X = np.ascontiguousarray(P.transpose(2, 3, 0, 1))  # (n, 2, D, S): each plane contiguous
    f = Frame(C, phi, X, TH)
    zero = np.zeros((D, S))
    for g in plan.ground_points:
        f.points[g] = (Jet(X[g, 0], zero, zero), Jet(X[g, 1], zero, zero))
    f.angles[0] = Jet(np.zeros((D, S)), zero, zero)
    for step in plan.steps:
        if step.kind is StepKind.NUMERIC:
            _numeric(step, plan, f)
        else:
            KERNELS[step.kind](step, f)
    V = np.full((D, S, n, 2), np.nan)
    A = np.full((D, S, n, 2), np.nan)
    for i, (x, y) in f.points.items():
        for c, j in enumerate((x, y)):
            V[:, :, i, c] = j.d
            A[:, :, i, c] = j.a
    bodies = range(1, len(plan.body_names))
    Omega = np.full((D, S, len(bodies)), np.nan)
    Alpha = np.full((D, S, len(bodies)), np.nan)
    for col, b in enumerate(bodies):
        th = f.angles.get(b)
        if th is None:
            pair = _farthest(plan.body_points[b] if b < len(plan.body_points) else (), X, f)
            if pair is not None:
                (px, py), (qx, qy) = f.point(pair[0]), f.point(pair[1])
                th = atan2(qy - py, qx - px)
        if th is not None:
            Omega[:, :, col] = th.d
            Alpha[:, :, col] = th.a
    bad = ~np.isfinite(P).all(axis=(2, 3))
    if valid is not None:
        bad |= ~valid
    for arr in (V, A, Omega, Alpha):
        arr[bad] = np.nan
    return Derivatives(V, A, Omega, Alpha, tuple(plan.body_names[1:]))


def _farthest(points: Sequence[int], X: np.ndarray, f: Frame) -> tuple[int, int] | None:
    """The two points of a body farthest apart (at the first sample of any design with them
    all placed), or None."""
    pts = [p for p in points if p in f.points]
    if len(pts) < 2:
        return None
    xy = X[pts].reshape(len(pts), 2, -1)  # (k, 2, D·S)
    ok = np.isfinite(xy).all(axis=(0, 1))
    if not ok.any():
        return None
    at = xy[:, :, int(np.argmax(ok))]  # the first design and sample with them all placed
    d = np.hypot(at[:, None, 0] - at[None, :, 0], at[:, None, 1] - at[None, :, 1])
    i, j = np.unravel_index(int(np.nanargmax(np.where(np.isfinite(d), d, -1.0))), d.shape)
    return (pts[i], pts[j]) if i != j else None


# ---- numeric blocks ---------------------------------------------------------------------------


def _numeric(step: Step, plan: Plan, f: Frame) -> None:
    """A numeric block's points and bodies by the implicit function theorem, in chunks of
    BLOCK_ROWS (design, sample) rows; rows whose positions are not known stay NaN."""
    X = f.P
    D, S = X.shape[2], X.shape[3]
    m = 3 * len(step.bodies)
    owner = {p: next(b for b in step.bodies if p in plan.body_points[b]) for p in step.solves}
    out = {p: np.full((4, D * S), np.nan) for p in owner}  # ẋ, ẏ, ẍ, ÿ
    turn = {b: np.full((3, D * S), np.nan) for b in step.bodies}  # θ, θ̇, θ̈
    one = Block(step, plan.body_points, f.C, np.ones(D))
    ground = np.stack([f.C[:, [cx, cy]] for cx, cy in zip(plan.ground_consts[::2],
                                                           plan.ground_consts[1::2])], axis=1) \
        if plan.ground_points else np.zeros((D, 0, 2))
    size, tol, _ = _sizes(one, ground)
    one = Block(step, plan.body_points, f.C, size)
    # the rows' inputs: every point's jets (known points only are read), the drives', the
    # known bodies' angles
    nP = X.shape[0]
    Pv = X.reshape(nP, 2, D * S)
    Pd = np.zeros((nP, 2, D * S))
    Pa = np.zeros((nP, 2, D * S))
    for p in one.read_points:
        jx, jy = f.point(p)
        for c, j in enumerate((jx, jy)):
            Pd[p, c] = np.broadcast_to(j.d, (D, S)).reshape(-1)
            Pa[p, c] = np.broadcast_to(j.a, (D, S)).reshape(-1)
    phis = [np.stack([np.broadcast_to(getattr(j, part), (D, S)).reshape(-1) for j in f.phi],
                     axis=1) if f.phi else np.zeros((D * S, 0)) for part in "vda"]
    known = {b: _known_angle(f, b, p, q, one.angle_refs[b][2]) for b, (p, q, _) in
             one.angle_refs.items()} if one.rolling else {}
    rows_ok = np.isfinite(Pv[list(owner)]).all(axis=(0, 1)) if owner else np.ones(D * S, bool)
    for p in one.read_points:
        rows_ok &= np.isfinite(Pv[p]).all(axis=0)
    rows = np.flatnonzero(rows_ok)
    design = np.repeat(np.arange(D), S)
    for start in range(0, rows.size, BLOCK_ROWS):
        r = rows[start:start + BLOCK_ROWS]
        _block_rows(step, plan, f, one, r, design[r], owner, Pv, Pd, Pa, phis, known, out, turn,
                    m, tol)
    for p, v in out.items():
        xv, yv = X[p, 0], X[p, 1]
        f.points[p] = (Jet(xv, v[0].reshape(D, S), v[2].reshape(D, S)),
                       Jet(yv, v[1].reshape(D, S), v[3].reshape(D, S)))
    for b, v in turn.items():
        f.set_angle(b, Jet(v[0].reshape(D, S), v[1].reshape(D, S), v[2].reshape(D, S)))


def _known_angle(f: Frame, b: int, p: int, q: int, a0: np.ndarray) -> Jet:
    """A known body's orientation jet that a rolling block reads (as the run's
    ``_known_angles``: the angle state, else the direction of two of its points)."""
    if b in f.angles:
        return f.angles[b]
    (px, py), (qx, qy) = f.point(p), f.point(q)
    th = atan2(qy - py, qx - px) - a0[:, None]
    if f.TH is not None and np.isfinite(f.TH[b]).any():
        th = Jet(f.TH[b], th.d, th.a)
    return th


def _block_rows(step, plan, f, one, r, design, owner, Pv, Pd, Pa, phis, known, out, turn,
                m, tol) -> None:
    block = one.take(design)
    # about the block's sketched center, as the solver works
    cx = np.mean(np.stack([a for a, _ in block.local.values()], axis=1), axis=1)
    cy = np.mean(np.stack([b for _, b in block.local.values()], axis=1), axis=1)
    cx, cy = np.where(np.isfinite(cx), cx, 0.0), np.where(np.isfinite(cy), cy, 0.0)
    block = block.shifted(cx, cy)
    Pk = Pv[:, :, r] - np.stack([cx, cy])[None]
    phi = phis[0][r]
    D, S = f.P.shape[2], f.P.shape[3]
    if block.rolling:
        block.th_now = {b: np.broadcast_to(j.v, (D, S)).reshape(-1)[r] for b, j in known.items()}
    q = _poses(step, plan, f, block, r, Pk, m)
    if block.rolling:  # the directions of the pairs' centers at the solution
        block.phi_ref = {}
        for e in block.pair_consts:
            if len(block.pair_consts[e]) != 4:
                continue
            (ax, ay), (bx, by) = (block.pos(q, Pk, *ref) for ref in step.equations[e].refs)
            block.phi_ref[e] = np.arctan2(by - ay, bx - ax)
    if not block.rolling and any(len(plan.body_points[b]) < 2 for b in step.bodies):
        q, _, J = newton(block, q, Pk, phi, tol[design])  # a lone point's body's turn
    else:
        J = block.jacobian(q, Pk, phi)
    Pj = Jet(Pk, Pd[:, :, r], Pa[:, :, r])
    phij = Jet(phi, phis[1][r], phis[2][r])
    if block.rolling:
        block.th_now = {b: Jet(np.broadcast_to(j.v, (D, S)).reshape(-1)[r],
                               np.broadcast_to(j.d, (D, S)).reshape(-1)[r],
                               np.broadcast_to(j.a, (D, S)).reshape(-1)[r])
                        for b, j in known.items()}
    zero = np.zeros_like(q)
    F1 = block.residual(Jet(q, zero, zero), Pj, phij).d  # ∂F/∂u·u̇
    qd = _solve(J, -F1)
    F2 = block.residual(Jet(q, qd, zero), Pj, phij).a  # F̈ with q̈ = 0
    qa = _solve(J, -F2)
    qj = Jet(q, qd, qa)
    for p, b in owner.items():
        x, y = block.pos(qj, Pj, b, p)
        out[p][0, r], out[p][1, r], out[p][2, r], out[p][3, r] = x.d, y.d, x.a, y.a
    for k, b in enumerate(step.bodies):
        turn[b][:, r] = q[:, 3 * k + 2], qd[:, 3 * k + 2], qa[:, 3 * k + 2]


def _poses(step, plan, f, block, r, Pk, m) -> np.ndarray:
    """The block's unknowns (x, y, θ per body, from the sketch) at the rows' solved positions:
    each body's θ from its two points farthest apart in the sketch, its shift from one of
    them; a body of one point turned by the angle state (or 0, polished by Newton)."""
    q = np.zeros((r.size, m))
    for n, b in enumerate(step.bodies):
        pts = list(plan.body_points[b])
        if f.TH is not None and np.isfinite(f.TH[b]).any():
            th = f.TH[b].reshape(-1)[r]
        elif len(pts) >= 2:
            best, pair = -1.0, (pts[0], pts[1])
            for i in pts:
                for j in pts:
                    li, lj = block.local[(n, i)], block.local[(n, j)]
                    d = float(np.hypot(lj[0][0] - li[0][0], lj[1][0] - li[1][0]))
                    if d > best:
                        best, pair = d, (i, j)
            i, j = pair
            (lix, liy), (ljx, ljy) = block.local[(n, i)], block.local[(n, j)]
            th = (np.arctan2(Pk[j, 1] - Pk[i, 1], Pk[j, 0] - Pk[i, 0])
                  - np.arctan2(ljy - liy, ljx - lix))
        else:
            th = np.zeros(r.size)
        p = pts[0]
        lx, ly = block.local[(n, p)]
        c, s = np.cos(th), np.sin(th)
        q[:, 3 * n] = Pk[p, 0] - (c * lx - s * ly)
        q[:, 3 * n + 1] = Pk[p, 1] - (s * lx + c * ly)
        q[:, 3 * n + 2] = th
    return q


def _solve(J: np.ndarray, b: np.ndarray) -> np.ndarray:
    """J⁻¹·b per row; NaN for rows whose J is singular or not finite."""
    good = np.isfinite(J).all(axis=(1, 2)) & np.isfinite(b).all(axis=1)
    out = np.full(b.shape, np.nan)
    if good.any():
        Jg, bg = J[good], b[good]
        try:
            out[good] = np.linalg.solve(Jg, bg[..., None])[..., 0]
        except np.linalg.LinAlgError:  # one exactly singular row: each on its own
            for k, (Jk, bk) in zip(np.flatnonzero(good), zip(Jg, bg)):
                try:
                    out[k] = np.linalg.solve(Jk, bk)
                except np.linalg.LinAlgError:
                    out[k] = np.inf
    return out
