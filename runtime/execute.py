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

from dataclasses import dataclass

import numpy as np

from ..compiler.law import evaluate_law
from ..compiler.plan import EqKind, Plan, Step, StepKind

__all__ = ["Failure", "RunOutput", "run_plan"]

#: Newton stops when every residual is below this, relative to the mechanism's size.
NEWTON_TOL = 1e-13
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


def run_plan(plan: Plan, times: np.ndarray, constants: np.ndarray | None = None,
             laws=None) -> RunOutput:
    """Solve every sample. ``constants`` is (D, n_consts) for D designs (default: the plan's
    own sketch); ``laws`` per design (a list of D tuples of DriveLaw; default: the plan's)."""
    times = np.asarray(times, dtype=float)
    C = np.asarray(plan.constants if constants is None else constants, dtype=float)
    if C.ndim == 1:
        C = C[None, :]
    D, S, n = C.shape[0], times.shape[0], plan.n_points
    design_laws = laws if laws is not None else [plan.laws] * D
    Phi = np.empty((D, len(plan.laws), S))
    for d in range(D):
        for k, law in enumerate(design_laws[d]):
            Phi[d, k] = np.broadcast_to(np.asarray(evaluate_law(law.expr, times), float), (S,))
    P = np.full((D, S, n, 2), np.nan)
    for g, (cx, cy) in zip(plan.ground_points, zip(plan.ground_consts[::2],
                                                    plan.ground_consts[1::2])):
        P[:, :, g, 0] = C[:, cx, None]
        P[:, :, g, 1] = C[:, cy, None]
    valid = np.ones((D, S), dtype=bool)
    failures: list[Failure] = []
    scale = max(1.0, float(np.nanmax(np.abs(C))) if C.size else 1.0)
    for index, step in enumerate(plan.steps):
        if step.kind is StepKind.NUMERIC:
            ok = _numeric(step, P, C, Phi, scale, plan.body_points)
        else:
            ok = _KERNELS[step.kind](step, P, C, Phi, scale)
        bad = ~ok & valid
        if bad.any():
            d, s = np.argwhere(bad)[np.argsort(np.argwhere(bad)[:, 1], kind="stable")][0]
            failures.append(Failure(index, int(d), int(s)))
        valid &= ok
    raw = P.copy() if failures else P
    P[~valid] = np.nan
    return RunOutput(P, Phi, valid, failures, raw)


def _col(C: np.ndarray, slot: int) -> np.ndarray:
    """A constant per design, shaped to broadcast over samples: (D, 1)."""
    return C[:, slot, None]


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.hypot(v[..., 0], v[..., 1])[..., None]


def _place(step: Step, P, C, Phi, scale) -> np.ndarray:
    a, p, q, *targets = step.points
    e = _unit(P[:, :, q] - P[:, :, p])
    en = np.stack((-e[..., 1], e[..., 0]), axis=-1)
    A = P[:, :, a]
    for n, t in enumerate(targets):
        u = _col(C, step.consts[2 * n])[..., None]
        v = _col(C, step.consts[2 * n + 1])[..., None]
        P[:, :, t] = A + u * e + v * en
    return np.isfinite(P[:, :, targets[0], 0])


def _polar(step: Step, P, C, Phi, scale) -> np.ndarray:
    i, j, t = step.points
    J = P[:, :, j]
    ref = 0.0 if i < 0 else np.arctan2(P[:, :, i, 1] - J[..., 1], P[:, :, i, 0] - J[..., 0])
    phi = ref + Phi[:, step.drive]
    r = _col(C, step.consts[0])
    P[:, :, t, 0] = J[..., 0] + r * np.cos(phi)
    P[:, :, t, 1] = J[..., 1] + r * np.sin(phi)
    return np.isfinite(P[:, :, t, 0])


def _slide(step: Step, P, C, Phi, scale) -> np.ndarray:
    p, q, s = step.points
    e = _unit(P[:, :, q] - P[:, :, p])
    P[:, :, s] = P[:, :, p] + Phi[:, step.drive][..., None] * e
    return np.isfinite(P[:, :, s, 0])


def _dyad(step: Step, P, C, Phi, scale) -> np.ndarray:
    a, c, x = step.points
    r1 = _col(C, step.consts[0])
    r2 = Phi[:, step.drive] if step.drive >= 0 else _col(C, step.consts[1])
    br = _col(C, step.consts[2])
    A, B = P[:, :, a], P[:, :, c]
    dv = B - A
    d = np.hypot(dv[..., 0], dv[..., 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        along = (r1 * r1 - r2 * r2 + d * d) / (2 * d)
        h2 = r1 * r1 - along * along
        tol = 1e-10 * np.maximum(r1 * r1, 1.0)
        ok = (h2 >= -tol) & (d > 0) & (r2 >= 0)
        h = np.sqrt(np.maximum(h2, 0.0))
        ex, ey = dv[..., 0] / d, dv[..., 1] / d
    P[:, :, x, 0] = A[..., 0] + along * ex - br * h * ey
    P[:, :, x, 1] = A[..., 1] + along * ey + br * h * ex
    return ok & np.isfinite(P[:, :, x, 0])


def _circle_line(step: Step, P, C, Phi, scale) -> np.ndarray:
    a, p, q, x = step.points
    r, off, br = (_col(C, k) for k in step.consts)
    e = _unit(P[:, :, q] - P[:, :, p])
    ex, ey = e[..., 0], e[..., 1]
    bx = P[:, :, p, 0] - off * ey
    by = P[:, :, p, 1] + off * ex
    A = P[:, :, a]
    s = (A[..., 0] - bx) * ex + (A[..., 1] - by) * ey
    fx, fy = bx + s * ex, by + s * ey
    d2 = (A[..., 0] - fx) ** 2 + (A[..., 1] - fy) ** 2
    h2 = r * r - d2
    ok = h2 >= -1e-10 * np.maximum(r * r, 1.0)
    h = np.sqrt(np.maximum(h2, 0.0))
    P[:, :, x, 0] = fx + br * h * ex
    P[:, :, x, 1] = fy + br * h * ey
    return ok & np.isfinite(P[:, :, x, 0])


# ---- numeric blocks ----------------------------------------------------------------------------

class _Block:
    """The residual of one numeric block for a batch of designs at one sample."""

    def __init__(self, step: Step, plan_body_points, C: np.ndarray):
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
        self.index = {b: n for n, b in enumerate(step.bodies)}

    def pos(self, X, Pk, body: int, p: int):
        if body < 0:
            return Pk[:, p, 0], Pk[:, p, 1]
        n = self.index[body] if body in self.index else body
        lx, ly = self.local[(n, p)]
        tx, ty, th = X[:, 3 * n], X[:, 3 * n + 1], X[:, 3 * n + 2]
        c, s = np.cos(th), np.sin(th)
        return c * lx - s * ly + tx, s * lx + c * ly + ty

    def theta(self, X, Pk, body: int):
        if body in self.index:
            return X[:, 3 * self.index[body] + 2]
        if body == 0:
            return np.zeros(X.shape[0])
        p, q, a0 = self.angle_refs[body]
        return np.arctan2(Pk[:, q, 1] - Pk[:, p, 1], Pk[:, q, 0] - Pk[:, p, 0]) - a0

    def residual(self, X, Pk, phi) -> np.ndarray:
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
                a, b = e.angle_bodies
                rows.append(np.sin(self.theta(X, Pk, a) - self.theta(X, Pk, b)))
            elif e.kind is EqKind.ROTARY:
                a, b = e.angle_bodies
                rows.append(np.sin(self.theta(X, Pk, a) - self.theta(X, Pk, b)
                                   - (phi[:, e.drive] - self.initials[e.drive])))
            elif e.kind is EqKind.ALONG:
                (sx, sy), (cx, cy), (ex, ey) = (self.pos(X, Pk, *r) for r in refs)
                L = np.sqrt((ex - sx) ** 2 + (ey - sy) ** 2)
                rows.append(((cx - sx) * (ex - sx) + (cy - sy) * (ey - sy)) / L
                            - phi[:, e.drive])
            elif e.kind is EqKind.LENGTH:
                (px, py), (qx, qy) = (self.pos(X, Pk, *r) for r in refs)
                rows.append(np.sqrt((qx - px) ** 2 + (qy - py) ** 2) - phi[:, e.drive])
        return np.stack(rows, axis=1)

    def jacobian(self, X, Pk, phi) -> np.ndarray:
        m = X.shape[1]
        J = np.empty((X.shape[0], m, m))
        Xc = X.astype(complex)
        for k in range(m):
            Xc[:, k] += 1j * CSTEP
            J[:, :, k] = self.residual(Xc, Pk.astype(complex), phi).imag / CSTEP
            Xc[:, k] -= 1j * CSTEP
        return J


def _numeric(step: Step, P, C, Phi, scale, body_points) -> np.ndarray:
    block = _Block(step, body_points, C)
    D, S = P.shape[0], P.shape[1]
    m = 3 * len(step.bodies)
    X = np.zeros((D, m))
    ok_all = np.zeros((D, S), dtype=bool)
    tol = NEWTON_TOL * scale
    for s in range(S):
        Pk = P[:, s]
        phi = Phi[:, :, s]
        Xs = X.copy()
        F = block.residual(Xs, Pk, phi)
        norm = np.abs(F).max(axis=1)
        done = norm < tol
        for _ in range(NEWTON_MAX_ITER):
            if done.all():
                break
            J = block.jacobian(Xs, Pk, phi)
            try:
                dx = np.linalg.solve(J, -F[..., None])[..., 0]
            except np.linalg.LinAlgError:
                dx = np.einsum("dij,dj->di", np.linalg.pinv(J), -F)
            dx[done] = 0.0
            dx[~np.isfinite(dx)] = 0.0
            step_len = np.ones(D)
            for _halve in range(8):  # damping: accept a step only if it lowers the residual
                trial = Xs + step_len[:, None] * dx
                Ft = block.residual(trial, Pk, phi)
                nt = np.abs(Ft).max(axis=1)
                better = (nt < norm) | done
                if better.all():
                    break
                step_len = np.where(better, step_len, step_len / 2)
            Xs = np.where(better[:, None], trial, Xs)
            F = np.where(better[:, None], Ft, F)
            norm = np.where(better, nt, norm)
            done = norm < tol
        ok = done & np.isfinite(norm)
        ok_all[:, s] = ok
        X = np.where(ok[:, None], Xs, X)  # continue from the last good pose
        for p in step.solves:
            n = next(k for k, b in enumerate(step.bodies) if p in body_points[b])
            x, y = block.pos(Xs, Pk, step.bodies[n], p)
            P[:, s, p, 0] = np.where(ok, x, np.nan)
            P[:, s, p, 1] = np.where(ok, y, np.nan)
    return ok_all


_KERNELS = {StepKind.PLACE: _place, StepKind.POLAR: _polar, StepKind.SLIDE: _slide,
            StepKind.DYAD: _dyad, StepKind.CIRCLE_LINE: _circle_line}
