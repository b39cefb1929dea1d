"""Numeric blocks at run time: the residual, the Newton solve, and following one assembly.

A numeric block's unknowns are the poses (x, y, θ) of its bodies. This module owns the block's
residual (:class:`Block`), its exact Jacobian (complex step), the damped Newton iteration batched
over designs × samples (:func:`newton`), and the continuation over the samples
(:func:`solve_block`) that keeps every design on the assembly it was sketched in:

* tolerances are relative to each design's own size (the extent of the block's sketched points
  and the ground), and angle equations are weighed by that size, so a sketch drawn 10⁻¹¹ of the
  unit across is solved as exactly as one 100 units across; a block that cannot be resolved in
  double precision is refused (cause ``PRECISION``, diagnostic M0608);
* the branch check, on every sample of every design: the solution must have the same sign of
  det J as the sample before (two assemblies that can be reached from each other without
  passing a singular pose have opposite signs, or are told apart by the next test), its
  Jacobian's determinant must not change by more than ``MAX_LOGDET_CHANGE`` (conditioning
  changing fast), and it must agree with the tangent prediction from the sample before
  (``PREDICT_RATIO``);
* step-size control: a sample that fails the check is reached again from the sample before in
  4, 16, … up to ``MAX_SUBSTEPS`` sub-steps, the inputs (the block's known points and the drive
  values) interpolated between the two samples;
* a design that still cannot be followed (its Jacobian singular between the two samples: a
  change point or a dead point) stops there (cause ``BRANCH``, diagnostic M0607): it is never
  switched to the other assembly silently.

It imports only the compiler's plain Plan data.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from ..compiler.steps import EqKind, Step

__all__ = ["BRANCH", "MAX_CHUNK", "NEWTON_TOL", "PRECISION", "Block", "newton", "solve_block"]

#: Newton stops when every residual is below this, relative to the design's size.
NEWTON_TOL = 1e-12
NEWTON_MAX_ITER = 40
#: Complex-step size, relative to the size for lengths (the derivative is exact to rounding).
CSTEP = 1e-30
#: Samples solved together in one batched Newton (continuation predicts each from the last two
#: solutions); a chunk that fails the branch check is solved again one sample at a time.
MAX_CHUNK = 64
#: The corrector may differ from the tangent (Euler) prediction by this fraction of its step.
PREDICT_RATIO = 0.25
#: |Δ log|det J|| allowed between samples (a factor of 4).
MAX_LOGDET_CHANGE = math.log(4.0)
#: The most sub-steps taken between two samples (4, 16, 64, 256, 1024).
MAX_SUBSTEPS = 1024
#: The largest change of a block's inputs taken in one step: a drive's angle (or a known
#: body's) by 5°, a known point or a drive's length by 5 % of the block's size. A sample
#: farther from the one before (or sample 0 far from the sketch) is reached in sub-steps that
#: small at most, whatever the branch check says of the whole step (a large step can pass it
#: and land on the other assembly).
MAX_ANGLE_STEP = math.radians(5.0)
MAX_MOVE_STEP = 0.05

#: A block is resolvable when its size is at least this fraction of its distance from the
#: origin (the rounding of a coordinate is then at most ~3·10⁻⁸ of the size) and its squares
#: neither underflow nor overflow.
MIN_RELATIVE_SIZE = 1e-8
SIZE_RANGE = (1e-150, 1e150)
#: the causes of a failure beyond "no solution": a branch that cannot be followed, a block
#: too small (or too large) for double precision
BRANCH, PRECISION = "branch", "precision"
_EPS = float(np.finfo(float).eps)


class Block:
    """The residual of one numeric block for a batch of rows (designs, or designs × samples)."""

    def __init__(self, step: Step, plan_body_points: Sequence[Sequence[int]], C: np.ndarray,
                 size: np.ndarray):
        self.step = step
        self.bodies = step.bodies
        self.size = size  # (rows,) the design's size: weighs angle rows, scales complex steps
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
        # the block's inputs in the sketch (numeric_blocks._sketch_inputs; absent from a plan
        # written before them): known points' places and the drives' sketched values
        self.sketch_points: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self.sketch_drives: dict[int, np.ndarray] = {}
        self.has_sketch = k < len(step.consts)
        #: what the block reads: known points, drives turning it, drives moving it by a length
        self.read_points = sorted({p for e in step.equations for b, p in e.refs if b < 0}
                                  | {x for u, v, _ in self.angle_refs.values() for x in (u, v)
                                     if x >= 0})
        self.angle_drives = sorted({e.drive for e in step.equations
                                    if e.kind is EqKind.ROTARY})
        self.length_drives = sorted({e.drive for e in step.equations
                                     if e.kind in (EqKind.ALONG, EqKind.LENGTH)})
        if self.has_sketch:
            for pt in self.read_points:
                self.sketch_points[pt] = (C[:, step.consts[k]], C[:, step.consts[k + 1]])
                k += 2
            for drive in sorted({e.drive for e in step.equations if e.kind in
                                 (EqKind.ROTARY, EqKind.ALONG, EqKind.LENGTH)}):
                self.sketch_drives[drive] = C[:, step.consts[k]]
                k += 1
        self.index = {b: n for n, b in enumerate(step.bodies)}
        # set by the caller for each sample: known bodies' unwrapped angles, and each rolling
        # pair's center direction at the sample before (to keep φ continuous)
        self.th_now: dict[int, np.ndarray] = {}
        self.phi_ref: dict[int, np.ndarray] = {}

    @property
    def rolling(self) -> bool:
        return bool(self.pair_consts)

    def take(self, rows: np.ndarray) -> Block:
        """The same block for the rows ``rows`` of this one's batch (repeats allowed)."""
        out = Block.__new__(Block)
        out.__dict__ = dict(self.__dict__)
        out.size = self.size[rows]
        out.local = {k: (a[rows], b[rows]) for k, (a, b) in self.local.items()}
        out.angle_refs = {k: (p, q, a0[rows]) for k, (p, q, a0) in self.angle_refs.items()}
        out.initials = {k: v[rows] for k, v in self.initials.items()}
        out.pair_consts = {k: tuple(c[rows] for c in v) for k, v in self.pair_consts.items()}
        out.sketch_points = {k: (a[rows], b[rows]) for k, (a, b) in self.sketch_points.items()}
        out.sketch_drives = {k: v[rows] for k, v in self.sketch_drives.items()}
        out.th_now = {k: v[rows] for k, v in self.th_now.items()}
        out.phi_ref = {k: v[rows] for k, v in self.phi_ref.items()}
        return out

    def shifted(self, cx: np.ndarray, cy: np.ndarray) -> Block:
        """The same block with every sketched place moved by (−cx, −cy) per row: solved about
        its own center, a body's turn and its shift are told apart as well 1 km from the
        origin as at it (about the origin they differ in the last digits there)."""
        out = Block.__new__(Block)
        out.__dict__ = dict(self.__dict__)
        out.local = {k: (a - cx, b - cy) for k, (a, b) in self.local.items()}
        out.sketch_points = {k: (a - cx, b - cy) for k, (a, b) in self.sketch_points.items()}
        return out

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
        """Every row a length: angle equations are weighed by the design's size."""
        rows = []
        for n, e in enumerate(self.step.equations):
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
                rows.append(self.size * 2 * np.sin((self.theta(X, Pk, a)
                                                    - self.theta(X, Pk, b)) / 2))
            elif e.kind is EqKind.ROTARY:
                a, b = e.angle_bodies
                rows.append(self.size * 2 * np.sin(
                    (self.theta(X, Pk, a) - self.theta(X, Pk, b)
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
                r1, r2, sign, phi0 = self.pair_consts[n]
                a, b = e.angle_bodies
                f = self.phi(X, Pk, n)
                rows.append(r1 * (self.theta(X, Pk, a) - f) + sign * r2 * (self.theta(X, Pk, b) - f)
                            + (r1 + sign * r2) * phi0)
            elif e.kind is EqKind.DISTANCE:
                (px, py), (qx, qy) = (self.pos(X, Pk, *r) for r in refs)
                rows.append(np.sqrt((qx - px) ** 2 + (qy - py) ** 2) - self.pair_consts[n][0])
        return np.stack(rows, axis=1)

    def jacobian(self, X: np.ndarray, Pk: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """Exact derivatives by complex-step differentiation, all columns in one evaluation:
        the batch is widened m times, each copy stepped in one unknown."""
        B, m = X.shape
        h = np.empty((B, m))
        h[:] = CSTEP * self.size[:, None]
        h[:, 2::3] = CSTEP
        Xc = np.repeat(X[:, None, :], m, axis=1).astype(complex)
        Xc[:, np.arange(m), np.arange(m)] += 1j * h
        Pc = np.repeat(Pk[..., None], m, axis=-1).reshape(Pk.shape[0], 2, B * m)
        wide = self.take(np.repeat(np.arange(B), m))
        R = wide.residual(Xc.reshape(B * m, m), Pc.astype(complex), np.repeat(phi, m, axis=0))
        return (R.imag.reshape(B, m, -1) / h[:, :, None]).transpose(0, 2, 1)


def newton(block: Block, X: np.ndarray, Pk: np.ndarray, phi: np.ndarray,
           tol: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Damped Newton from X for a batch (``tol`` per row); returns (solution, converged mask,
    the Jacobian at the solution, or at the last iterate before it)."""
    B, m = X.shape
    F = block.residual(X, Pk, phi)
    norm = np.abs(F).max(axis=1)
    done = norm < tol
    Jlast = np.full((B, m, m), np.nan)
    for _ in range(NEWTON_MAX_ITER):
        if done.all():
            break
        J = block.jacobian(X, Pk, phi)
        Jlast[~done] = J[~done]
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
    fresh = np.isnan(Jlast[:, 0, 0])  # converged without an iteration: no Jacobian yet
    if fresh.any():
        rows = np.flatnonzero(fresh)
        Jlast[rows] = block.take(rows).jacobian(X[rows], Pk[..., rows], phi[rows])
    # one chord step with the last Jacobian: below the tolerance Newton's error is still up to
    # the tolerance times the conditioning; one more step brings it to rounding (the compiled
    # solver, newton.py, takes the same step, so both agree to rounding, not to the tolerance)
    with np.errstate(all="ignore"):
        try:
            dx = np.linalg.solve(Jlast, -F[..., None])[..., 0]
        except np.linalg.LinAlgError:
            dx = np.zeros_like(X)
        dx[~(done & np.isfinite(dx).all(axis=1))] = 0.0
        trial = X + dx
        nt = np.abs(block.residual(trial, Pk, phi)).max(axis=1)
    X = np.where((nt <= norm)[:, None], trial, X)
    return X, done & np.isfinite(norm), Jlast


def _measure(X: np.ndarray, size: np.ndarray) -> np.ndarray:
    """The largest component of pose differences X (rows, m), lengths relative to the size."""
    out = np.abs(X)
    out[:, 0::3] /= size[:, None]
    out[:, 1::3] /= size[:, None]
    return out.max(axis=1)


def _check(block: Block, Xprev: np.ndarray, Xs: np.ndarray, J: np.ndarray, Pk: np.ndarray,
           phi: np.ndarray, sign: np.ndarray, ld: np.ndarray, sign_prev: np.ndarray,
           ld_prev: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The branch check of solutions Xs reached from Xprev, with ``sign`` and ``ld`` det J's
    sign and log|det| at Xs: (passed, on the same side, det J steady). ``sign_prev`` 0:
    nothing to compare with."""
    with np.errstate(all="ignore"):
        F = block.residual(Xprev, Pk, phi)  # the old pose under the new inputs
        try:
            e = np.linalg.solve(J, -F[..., None])[..., 0]
        except np.linalg.LinAlgError:
            e = np.einsum("bij,bj->bi", np.linalg.pinv(J), -F)
        size = block.size
        dev = _measure(Xs - Xprev - e, size)
        smooth = dev <= PREDICT_RATIO * _measure(e, size) + 1e-9
        same = ((sign == sign_prev) | (sign_prev == 0)) & (sign != 0)
        steady = ~(np.abs(ld - ld_prev) > MAX_LOGDET_CHANGE)
    return same & smooth & steady, same, steady


def _slogdet(J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    with np.errstate(all="ignore"):
        sign, ld = np.linalg.slogdet(J)
    return np.nan_to_num(sign), ld


def _sizes(block: Block, ground: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per design: the size (the bounding-box diagonal of the block's sketched points and the
    ground points), the tolerance, and whether double precision resolves it."""
    xs = [a for a, _ in block.local.values()] + [ground[:, g, 0] for g in range(ground.shape[1])]
    ys = [b for _, b in block.local.values()] + [ground[:, g, 1] for g in range(ground.shape[1])]
    x, y = np.stack(xs, axis=1), np.stack(ys, axis=1)
    with np.errstate(all="ignore"):
        size = np.hypot(x.max(axis=1) - x.min(axis=1), y.max(axis=1) - y.min(axis=1))
        mag = np.maximum(np.abs(x).max(axis=1), np.abs(y).max(axis=1))
        ok = (np.isfinite(size) & (size >= SIZE_RANGE[0]) & (size <= SIZE_RANGE[1])
              & (size >= MIN_RELATIVE_SIZE * mag))
    size = np.where(ok, size, 1.0)
    tol = np.maximum(NEWTON_TOL * size, 32 * _EPS * np.where(ok, mag, 1.0))
    return size, tol, ok


def solve_block(step: Step, P: np.ndarray, C: np.ndarray, Phi: np.ndarray,
                ground: np.ndarray, body_points: Sequence[Sequence[int]],
                series: dict[int, np.ndarray],
                progress: Callable[[float], None] | None = None,
                TH: np.ndarray | None = None,
                stop_on_failure: bool = False,
                lead_in: int = 0) -> tuple[np.ndarray, dict[int, tuple[int, str]]]:
    """Solve one block at every sample. ``P`` is the (n, 2, D, S) position array (the block's
    points are written into it), ``ground`` the (D, g, 2) ground points, ``series`` the known
    bodies' unwrapped angles a rolling block needs. Returns the (D, S) mask of solved samples
    and, per design that stopped for a cause other than "no solution", (sample, cause).
    The first ``lead_in`` samples lead from the sketch to the run's first: one unsolved there
    does not stop a design, even with ``stop_on_failure`` (sample 0 is then reached after a
    gap, on the same side, as any sample after unsolved ones).
    With ``stop_on_failure`` (a run that stops at its first failure anyway) a design is not
    followed past its first unsolved sample, and the block ends when no design is followed."""
    D, S = P.shape[2], P.shape[3]
    m = 3 * len(step.bodies)
    one = Block(step, body_points, C, np.ones(D))
    size, tol, resolvable = _sizes(one, ground)
    # the block is solved about its own sketched center (each design's): known points are
    # read, and its points written, relative to it
    with np.errstate(all="ignore"):
        cx = np.mean(np.stack([a for a, _ in one.local.values()], axis=1), axis=1)
        cy = np.mean(np.stack([b for _, b in one.local.values()], axis=1), axis=1)
    cx, cy = np.where(np.isfinite(cx), cx, 0.0), np.where(np.isfinite(cy), cy, 0.0)
    center = np.stack([cx, cy])[None, :, :]  # (1, 2, D): subtracted from (n, 2, D) places
    one = one.shifted(cx, cy)
    blocks: dict[int, Block] = {}

    def block_for(K: int) -> Block:
        if K not in blocks:
            blocks[K] = Block(step, body_points, np.repeat(C, K, axis=0),
                              np.repeat(size, K)).shifted(np.repeat(cx, K), np.repeat(cy, K))
        return blocks[K]

    rolling = one.rolling
    phi_last: dict[int, np.ndarray] = {}
    phi_before: dict[int, np.ndarray] = {}
    if rolling:
        for n, consts in one.pair_consts.items():
            if len(consts) == 4:
                phi_last[n] = consts[3].copy()
    owner = {p: next(b for b in step.bodies if p in body_points[b]) for p in step.solves}
    ok_all = np.zeros((D, S), dtype=bool)
    causes: dict[int, tuple[int, str]] = {int(d): (0, PRECISION)
                                          for d in np.flatnonzero(~resolvable)}
    lost = ~resolvable  # designs no longer followed
    X1 = np.zeros((D, m))  # the last solution
    X0 = None  # the one before
    sign1 = np.zeros(D)  # det J's sign at the last solution (0: none yet)
    ld1 = np.full(D, np.nan)
    had = np.zeros(D, dtype=bool)  # the sample before was solved
    sketch = None
    if one.has_sketch:  # sample 0 is reached from the sketch, checked as any other sample
        sketch = _sketch_inputs(one, P, Phi, series)
        at_sketch = block_for(1)  # weighed by each design's size, as every sample is
        at_sketch.th_now = sketch[2]
        at_sketch.phi_ref = {n: v.copy() for n, v in phi_last.items()}
        with np.errstate(all="ignore"):
            sign1, ld1 = _slogdet(at_sketch.jacobian(X1, sketch[0], sketch[1]))
        had = resolvable.copy()

    def inputs(k: int):
        """The block's inputs at sample k (the sketch's at k = -1): every point's place
        (n, 2, D), the drive values (D, drives), the known bodies' angles."""
        if k < 0:
            assert sketch is not None
            return sketch
        return P[:, :, :, k] - center, Phi[:, :, k], {b: v[:, k] for b, v in series.items()}

    s, chunk = 0, 1
    while s < S:
        K = min(chunk, S - s)
        if X0 is None or (_measure(X1 - X0, size) > 0.01).any():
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
        Pk = (P[:, :, :, s:s + K] - center[..., None]).reshape(P.shape[0], 2, D * K)
        phi = Phi[:, :, s:s + K].transpose(0, 2, 1).reshape(D * K, -1)
        Xs, ok, J = newton(block, guess, Pk, phi, np.repeat(tol, K))
        # a body's angle is only known up to whole turns: keep each next to its prediction
        Xs[:, 2::3] -= 2 * np.pi * np.round((Xs[:, 2::3] - guess[:, 2::3]) / (2 * np.pi))
        if K == 1 and X0 is not None and not ok.all():
            # the extrapolated guess may overshoot near a turning point: start from the last
            # solution instead
            again, ok_again, J_again = newton(block, X1.copy(), Pk, phi, tol)
            again[:, 2::3] -= 2 * np.pi * np.round((again[:, 2::3] - X1[:, 2::3]) / (2 * np.pi))
            Xs = np.where(ok[:, None], Xs, again)
            J = np.where(ok[:, None, None], J, J_again)
            ok = ok | ok_again
        sign, ld = _slogdet(J)
        singular = np.zeros(0, dtype=int)  # designs stuck at a singular pose at this sample
        if s > 0 or sketch is not None:
            prev = np.concatenate([X1[:, None, :], Xs.reshape(D, K, m)[:, :-1]],
                                  axis=1).reshape(D * K, m)
            sprev = np.concatenate([sign1[:, None], sign.reshape(D, K)[:, :-1]], 1).reshape(-1)
            lprev = np.concatenate([ld1[:, None], ld.reshape(D, K)[:, :-1]], 1).reshape(-1)
            passed, same, _ = _check(block, prev, Xs, J, Pk, phi, sign, ld, sprev, lprev)
            # after a sample that was not solved there is no path to follow: only the sign
            gap = np.repeat(~had, K)
            passed = np.where(gap, same, passed) & ok
            if K > 1 and not passed.all():
                chunk = 1  # solve this stretch sample by sample
                continue
            if K == 1:  # rows are designs
                # a step longer than the largest input step is taken in sub-steps even when
                # the whole step passes the check
                far = _input_steps(block, inputs(s - 1), inputs(s), size) > 1.0
                redo = np.flatnonzero((~passed | far) & had & ~lost)
                if redo.size:
                    outer = (inputs(s - 2) if s >= 2 else None,
                             inputs(s + 1) if 0 < s < S - 1 else None)
                    Xr, okr, sr, lr, stuck, ref = _substeps(block, redo, X1, inputs(s - 1),
                                                            inputs(s), sign1, ld1, tol, outer)
                    for e, v in ref.items():  # the directions where the sub-steps ended
                        block.phi_ref[e] = block.phi_ref[e].copy()
                        block.phi_ref[e][redo] = np.where(okr, v, block.phi_ref[e][redo])
                    plain = ok[redo]
                    # no convergence at s, yet nearly a solution: a singular pose at the sample
                    # itself (where Newton converges slowly), not the end of the reach
                    with np.errstate(all="ignore"):
                        near = np.abs(block.take(redo).residual(Xs[redo], Pk[..., redo],
                                                                phi[redo])).max(axis=1)
                    plain |= near < 1e-6 * size[redo]
                    Xs[redo] = np.where(okr[:, None], Xr, Xs[redo])
                    sign[redo] = np.where(okr, sr, sign[redo])
                    ld[redo] = np.where(okr, lr, ld[redo])
                    ok[redo] = okr
                    # an assembly exists at s, but not one reached from s - 1 by moving
                    for d in redo[stuck & plain]:
                        causes.setdefault(int(d), (s, BRANCH))
                    lost[redo[stuck & plain]] = True
                    singular = redo[stuck & plain]
                    at_singular = Xr[stuck & plain]
                flipped = gap & ok & ~same  # back after a gap, but in the other assembly
                for d in np.flatnonzero(flipped & ~lost):
                    causes.setdefault(int(d), (s, BRANCH))
                lost |= flipped
        ok = ok & np.repeat(~lost, K)
        Xs3 = Xs.reshape(D, K, m)
        ok2 = ok.reshape(D, K)
        if rolling:  # keep each pair's direction continuous
            for n in list(phi_last):
                got = np.where(ok, block.phi(Xs, Pk, n), block.phi_ref[n]).reshape(D, K)
                phi_before[n] = got[:, -2] if K > 1 else phi_last[n]
                phi_last[n] = got[:, -1]
        if TH is not None:  # the block's angles, followed from the sketch (whole turns too):
            # a rolling step after the block reads them, not the nearest turn of a direction
            for k_b, b in enumerate(step.bodies):
                TH[b][:, s:s + K] = np.where(ok2, Xs3[:, :, 3 * k_b + 2], np.nan)
        ok_all[:, s:s + K] = ok2
        for p, b in owner.items():
            x, y = block.pos(Xs, Pk, b, p)
            P[p, 0, :, s:s + K] = np.where(ok, x, np.nan).reshape(D, K) + cx[:, None]
            P[p, 1, :, s:s + K] = np.where(ok, y, np.nan).reshape(D, K) + cy[:, None]
        if singular.size:  # the sample is not valid: its raw positions show the pose where
            # the block was stuck, the nearest to the singular one (for explaining M0607)
            part = block.take(singular)
            for p, b in owner.items():
                x, y = part.pos(at_singular, Pk[..., singular], b, p)
                P[p, 0, singular, s] = x + cx[singular]
                P[p, 1, singular, s] = y + cy[singular]
        last = ok2[:, -1]
        sign1 = np.where(last, sign.reshape(D, K)[:, -1], sign1)
        ld1 = np.where(last, ld.reshape(D, K)[:, -1], ld1)
        X0 = X1 if last.all() else None
        X1 = np.where(last[:, None], Xs3[:, -1], X1)
        had = last
        s += K
        chunk = min(MAX_CHUNK, chunk * 2) if ok.all() else 1
        if progress is not None:
            progress(s / S)
        if stop_on_failure and s > lead_in:  # samples s - K … s - 1, past the lead-in
            lost |= ~ok2[:, max(0, lead_in - (s - K)):].all(axis=1)
        if lost.all() and s < S:  # nothing left to follow: the rest is not solved
            for p in owner:
                P[p, :, :, s:] = np.nan
            if TH is not None:
                for b in step.bodies:
                    TH[b][:, s:] = np.nan
            break
    return ok_all, causes


def _sketch_inputs(block: Block, P: np.ndarray, Phi: np.ndarray,
                   series: dict[int, np.ndarray]):
    """The block's inputs in the sketch, shaped as one sample's (see ``inputs`` in
    solve_block): points it does not read are NaN; the known bodies' angles are 0 there."""
    n, D = P.shape[0], P.shape[2]
    Pk = np.full((n, 2, D), np.nan)
    for p, (x, y) in block.sketch_points.items():
        Pk[p, 0], Pk[p, 1] = x, y
    phi = np.full((D, Phi.shape[1]), np.nan)
    for k, v in block.sketch_drives.items():
        phi[:, k] = v
    return Pk, phi, {b: np.zeros(D) for b in series}


def _input_steps(block: Block, before, after, size: np.ndarray) -> np.ndarray:
    """Per row, how many of the largest steps (MAX_ANGLE_STEP, MAX_MOVE_STEP) the block's
    inputs take from ``before`` to ``after`` (inputs as solve_block's ``inputs`` gives them;
    ``size`` per row)."""
    (Pa, fa, tha), (Pb, fb, thb) = before, after
    out = np.zeros(size.shape[0])
    with np.errstate(all="ignore"):
        for k in block.angle_drives:
            out = np.fmax(out, np.abs(fb[:, k] - fa[:, k]) / MAX_ANGLE_STEP)
        for k in block.length_drives:
            out = np.fmax(out, np.abs(fb[:, k] - fa[:, k]) / (MAX_MOVE_STEP * size))
        for b in tha:
            out = np.fmax(out, np.abs(thb[b] - tha[b]) / MAX_ANGLE_STEP)
        for p in block.read_points:
            move = np.hypot(Pb[p, 0] - Pa[p, 0], Pb[p, 1] - Pa[p, 1])
            out = np.fmax(out, move / (MAX_MOVE_STEP * size))
    return out


def path_weights(g: np.ndarray, mode: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per row, the weights of the inputs at samples s − 2, s − 1, s, s + 1 at the fraction g
    of the way from s − 1 to s: mode 0 linear, 1 quadratic over s − 2 … s, 2 quadratic over
    s − 1 … s + 1, 3 cubic over all four (Lagrange; at g = 1 exactly the sample's own)."""
    a, b, c, e = g + 1.0, g, g - 1.0, g - 2.0
    zero = np.zeros_like(g)
    w = [np.select([mode == 3, mode == 1, mode == 2], [x, y, z], o) for x, y, z, o in (
        (-(b * c * e) / 6.0, (b * c) / 2.0, zero, zero),
        ((a * c * e) / 2.0, -(a * c), (c * e) / 2.0, 1.0 - g),
        (-(a * b * e) / 2.0, (a * b) / 2.0, -(b * e), g),
        ((a * b * c) / 6.0, zero, (b * c) / 2.0, zero))]
    return tuple(w)


def _on_path(Q: list, g: np.ndarray, mode: np.ndarray) -> np.ndarray:
    """The inputs on the path through the nodes Q (s − 2, s − 1, s, s + 1; rows last, None
    where absent) at g per row: linear (mode 0) as a + g(b − a), else ``path_weights``."""
    w0, w1, w2, w3 = path_weights(g, mode)
    with np.errstate(all="ignore"):
        v = w1 * Q[1] + w2 * Q[2]
        if Q[0] is not None:
            v = np.where(w0 != 0.0, v + w0 * Q[0], v)
        if Q[3] is not None:
            v = np.where(w3 != 0.0, v + w3 * Q[3], v)
        return np.where(mode == 0, Q[1] + g * (Q[2] - Q[1]), v)


def _finite_inputs(block: Block, inp, rows: np.ndarray) -> np.ndarray:
    """Per row of ``rows``, whether the block's inputs ``inp`` (as solve_block's ``inputs``)
    are all finite: a sample the path may be drawn through."""
    Pk, ph, th = inp
    ok = np.ones(rows.size, dtype=bool)
    for p in block.read_points:
        ok &= np.isfinite(Pk[p, :, rows]).all(axis=-1)
    for k in block.angle_drives + block.length_drives:
        ok &= np.isfinite(ph[rows, k])
    for v in th.values():
        ok &= np.isfinite(v[rows])
    return ok


def _substeps(block: Block, rows: np.ndarray, X1: np.ndarray, before, after,
              sign1: np.ndarray, ld1: np.ndarray, tol: np.ndarray, outer=(None, None)):
    """Reach a sample from the one before (``before``, ``after``: the inputs at both, as
    solve_block's ``inputs`` gives them; before sample 0 comes the sketch) for the designs
    ``rows`` in sub-steps: the inputs (known
    points, drive values, known bodies' angles) on the path through the samples around
    (``outer``: the inputs at s − 2 and s + 1, or None; a cubic through the four, where their
    inputs are finite, else a quadratic or the line: ``path_weights``),
    each sub-step checked as a sample is, a quarter of the way to begin with, halved when it
    fails, doubled when it passes, down to 1/``MAX_SUBSTEPS``. Returns (poses, reached, sign,
    log|det|, stuck, each rolling pair's direction there): stuck where even the finest
    sub-step cannot follow the assembly (it does not converge on the same side of a singular
    Jacobian, or det J changes fast within it)."""
    sub = block.take(rows)
    Pa, Pb = before[0][:, :, rows], after[0][:, :, rows]
    fa, fb = before[1][rows], after[1][rows]
    tha = {b: v[rows] for b, v in before[2].items()}
    thb = {b: v[rows] for b, v in after[2].items()}
    R = rows.size
    mode = np.zeros(R, dtype=np.int64)  # path_weights': which samples around are nodes
    nodes: list = []
    for bit, inp in ((1, outer[0]), (2, outer[1])):
        if inp is None:
            nodes.append(None)
            continue
        mode += bit * _finite_inputs(block, inp, rows)
        nodes.append((inp[0][:, :, rows], inp[1][rows], {b: v[rows] for b, v in inp[2].items()}))
    x, sg, ld, tl = X1[rows].copy(), sign1[rows].copy(), ld1[rows].copy(), tol[rows]
    f = np.zeros(R)  # how far each design has come, as a fraction of the sample interval
    hmin = 1.0 / MAX_SUBSTEPS
    # no sub-step longer than the largest input step (nor than a quarter of the way)
    hmax = np.clip(1.0 / np.maximum(_input_steps(sub, (Pa, fa, tha), (Pb, fb, thb),
                                                 sub.size), 1e-300), hmin, 0.25)
    h = hmax.copy()
    stuck = np.zeros(R, dtype=bool)
    active = np.ones(R, dtype=bool)
    while active.any():
        a = np.flatnonzero(active)
        g = np.minimum(f[a] + h[a], 1.0)
        part = sub.take(a)
        m, (lo, hi) = mode[a], nodes
        Pk = _on_path([None if lo is None else lo[0][..., a], Pa[..., a], Pb[..., a],
                       None if hi is None else hi[0][..., a]], g, m)
        phi = _on_path([None if lo is None else lo[1][a].T, fa[a].T, fb[a].T,
                        None if hi is None else hi[1][a].T], g, m).T
        part.th_now = {b: _on_path([None if lo is None else lo[2][b][a], tha[b][a], thb[b][a],
                                    None if hi is None else hi[2][b][a]], g, m) for b in tha}
        xa = x[a]
        xs, okj, J = newton(part, xa.copy(), Pk, phi, tl[a])
        xs[:, 2::3] -= 2 * np.pi * np.round((xs[:, 2::3] - xa[:, 2::3]) / (2 * np.pi))
        sgj, ldj = _slogdet(J)
        passed, same, steady = _check(part, xa, xs, J, Pk, phi, sgj, ldj, sg[a], ld[a])
        finest = h[a] <= hmin
        # at the finest sub-step a solution on the same side, det J steady, is accepted even
        # if it does not agree with the tangent prediction (a sharp turn)
        take = okj & ((passed & same) | (finest & same & steady))
        t_, n_ = a[take], a[~take]
        x[t_], sg[t_], ld[t_], f[t_] = xs[take], sgj[take], ldj[take], g[take]
        for e in sub.phi_ref:  # each rolling pair's direction, continuous sub-step by sub-step
            sub.phi_ref[e][t_] = part.phi(xs, Pk, e)[take]
        h[t_] = np.minimum(h[t_] * 2, hmax[t_])
        stuck[a[~take & finest]] = True
        h[n_] /= 2
        active = ~stuck & (f < 1.0)
    return x, ~stuck, sg, ld, stuck, sub.phi_ref
