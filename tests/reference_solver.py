"""A brute-force reference solver for mechc Models, for checking the runtime in tests.

This is deliberately the naive "solve everything at once" approach and shares no code or idea
with mechc's own plan: every moving body gets a pose (x, y, θ) relative to its sketched pose, a
point p of body b sits at ``R(θ_b)(p_sketch − c_b) + c_b + (x_b, y_b)`` (c_b is the sketch
position of the body's first point), so rigidity holds by construction, and every joint, slot,
drive and rolling pair is one or more residual equations of the stacked pose vector. Each sample
is solved by ``scipy.optimize.least_squares`` with an analytic Jacobian, warm-started from the
previous sample (the sketch for the first), and then polished with a few Gauss–Newton steps.

Only ``Model`` data is read: sketch positions, body point lists, wheels, slots, pairs and drive
laws. The drive's reference and driven bodies and the sketched drive values are recomputed here
from the points (``Drive.reference``/``driven`` and ``law.initial`` are cross-checked, and a
mismatch raises ``ReferenceModelError``).

Equations (all scaled to lengths, so one tolerance fits all):

* a point held by k ≥ 2 bodies: its position in each extra holder equals the one in the first
  holder (2 equations per extra holder);
* a slot: the carried point lies on the line start→end of the slot's body
  (``cross(E − S, C − S) / |E − S|_sketch = 0``); a prismatic also keeps
  ``θ_block − θ_guide = 0``;
* a rotary drive at j from i to k: ``θ_driven − θ_reference + a0 = law(t)``, with a0 the sketched
  angle (on the branch of ``law.initial``), exact for any number of turns;
* a linear drive on a slot: the signed distance ``(C − S)·(E − S)/|E − S|`` equals ``law(t)``;
  a linear drive between p and q: ``|pq| = law(t)``;
* a mesh or belt: the centre distance (when no body holds both centres) and the rolling relation
  ``r1·(θ1 − φ) ± r2·(θ2 − φ) = const`` from the sketch, φ the unwrapped direction from the first
  centre to the second (+ for external mesh and crossed belt, − for internal mesh and open belt).

Large changes of the drive values between samples (and from the sketch to the first sample) are
taken in sub-steps so that continuation keeps the sketched assembly branch. A sample whose final
residual norm exceeds ``1e-9 × size`` (size: the sketch's bounding-box diagonal, at least 1) is
invalid; its positions and angles are NaN, and the next sample starts again from the last valid
pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

__all__ = ["RESIDUAL_TOL", "ReferenceModelError", "solve_reference"]

#: A sample is valid when its residual norm is at most this times the mechanism's size.
RESIDUAL_TOL = 1e-9

# Sub-step limits for continuation between samples (drive value change per sub-step).
_MAX_ANGLE_STEP = math.radians(3.0)
_MAX_LENGTH_STEP = 0.02  # times the mechanism's size
_MAX_SUBSTEPS = 10_000

# Enum values of the Model (kept as plain numbers so that only the data is relied upon).
_ROTARY, _LINEAR_SLOT, _LINEAR_BETWEEN = 0, 1, 2
_EXTERNAL, _INTERNAL, _OPEN, _CROSSED = 0, 1, 2, 3


class ReferenceModelError(ValueError):
    """The Model is inconsistent with itself in a way the reference solver cannot accept."""


def _wrap(a: float) -> float:
    """``a`` wrapped to (−π, π]."""
    return math.atan2(math.sin(a), math.cos(a))


def _cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


@dataclass
class _Drive:
    kind: int
    law: object
    initial: float  # the drive's value in the sketch (rad or length), on law.initial's branch
    is_angle: bool
    # rotary
    ref_body: int = 0
    drv_body: int = 0
    # linear on slot: start, carried, end, and the sketched |E − S|
    pts: tuple = ()
    length0: float = 1.0


class _System:
    """The residual equations of one Model over the stacked poses of its moving bodies."""

    def __init__(self, model):
        self.model = model
        pts = model.points
        self.n_points = len(pts)
        self.n_bodies = len(model.bodies)
        self.sketch = np.array([[p.x, p.y] for p in pts], dtype=float).reshape(-1, 2)
        self.nvar = 3 * (self.n_bodies - 1)
        if self.n_points:
            span = self.sketch.max(axis=0) - self.sketch.min(axis=0)
            self.size = max(1.0, float(np.hypot(*span)))
        else:
            self.size = 1.0

        self.holders: list[list[int]] = [[] for _ in pts]
        self.ref_point = np.zeros((self.n_bodies, 2))
        for b, body in enumerate(model.bodies):
            if body.points:
                self.ref_point[b] = self.sketch[body.points[0]]
            for p in body.points:
                if b not in self.holders[p]:
                    self.holders[p].append(b)
        for i, h in enumerate(self.holders):
            if not h:
                raise ReferenceModelError(f"point `{pts[i].name}` belongs to no body")
            h.sort()  # ground first when it holds the point: exactly fixed

        self.joints = [(p, h[0], b) for p, h in enumerate(self.holders) for b in h[1:]]

        self.slots = []
        for s in model.slots:
            e = self.sketch[s.end] - self.sketch[s.start]
            L0 = float(np.hypot(*e))
            if L0 == 0.0:
                raise ReferenceModelError(f"slot `{s.name}` has zero length")
            for q in (s.start, s.end):
                if s.body not in self.holders[q]:
                    raise ReferenceModelError(
                        f"slot `{s.name}`: point `{pts[q].name}` is not on body "
                        f"`{model.bodies[s.body].name}`")
            if s.block is not None and s.block not in self.holders[s.carried]:
                raise ReferenceModelError(
                    f"prismatic `{s.name}`: carried point `{pts[s.carried].name}` is not on "
                    f"the block `{model.bodies[s.block].name}`")
            self.slots.append((s.body, s.start, s.end, s.carried, s.block, L0))

        self.drives = [self._drive(d) for d in model.drives]

        self.pairs = []
        for pr in model.pairs:
            w1, w2 = model.wheels[pr.first], model.wheels[pr.second]
            kind = int(pr.kind)
            sign = 1.0 if kind in (_EXTERNAL, _CROSSED) else -1.0
            d = self.sketch[w2.center] - self.sketch[w1.center]
            d0 = float(np.hypot(*d))
            if d0 == 0.0:
                raise ReferenceModelError(f"wheels `{w1.name}` and `{w2.name}` share a centre")
            phi0 = math.atan2(d[1], d[0])
            common = set(self.holders[w1.center]) & set(self.holders[w2.center])
            self.pairs.append({"c1": w1.center, "c2": w2.center, "r1": float(w1.radius),
                               "r2": float(w2.radius), "b1": w1.body, "b2": w2.body,
                               "sign": sign, "d0": d0, "phi0": phi0, "keep_distance": not common})

        self.n_eq = (2 * len(self.joints) + sum(2 if s[4] is not None else 1 for s in self.slots)
                     + len(self.drives)
                     + sum(2 if p["keep_distance"] else 1 for p in self.pairs))

    # -- set-up -------------------------------------------------------------------------------

    def _drive(self, d) -> _Drive:
        m = self.model
        kind = int(d.kind)
        law = d.law
        if kind == _ROTARY:
            i, j, k = d.points
            ref_cands = [0] if i < 0 else [b for b in self.holders[j] if b in self.holders[i]]
            drv_cands = [b for b in self.holders[j] if b in self.holders[k]]
            ref = d.reference if d.reference in ref_cands else (ref_cands or [None])[0]
            drv = d.driven if d.driven in drv_cands else (drv_cands or [None])[0]
            if ref is None or drv is None or ref != d.reference or drv != d.driven:
                raise ReferenceModelError(
                    f"drive `{d.name}`: reference/driven bodies {d.reference}/{d.driven} "
                    f"differ from the bodies holding the points ({ref_cands}/{drv_cands})")
            vk = self.sketch[k] - self.sketch[j]
            a_k = math.atan2(vk[1], vk[0])
            if i < 0:
                a_i = 0.0
            else:
                vi = self.sketch[i] - self.sketch[j]
                a_i = math.atan2(vi[1], vi[0])
            a0 = a_k - a_i
            init = float(law.initial)
            a0 += 2 * math.pi * round((init - a0) / (2 * math.pi))
            if abs(a0 - init) > 1e-9 * max(1.0, abs(init)):
                raise ReferenceModelError(
                    f"drive `{d.name}`: law.initial = {init!r} rad but the sketched angle is "
                    f"{a0!r} rad (mod 2π)")
            return _Drive(kind, law, a0, True, ref_body=ref, drv_body=drv)
        if kind == _LINEAR_SLOT:
            s = m.slots[d.slot]
            S, C, E = self.sketch[s.start], self.sketch[s.carried], self.sketch[s.end]
            L0 = float(np.hypot(*(E - S)))
            init = float(np.dot(C - S, E - S) / L0)
            self._check_initial(d, init)
            return _Drive(kind, law, init, False, pts=(s.start, s.carried, s.end), length0=L0)
        if kind == _LINEAR_BETWEEN:
            p, q = d.points[0], d.points[1]
            init = float(np.hypot(*(self.sketch[q] - self.sketch[p])))
            self._check_initial(d, init)
            return _Drive(kind, law, init, False, pts=(p, q))
        raise ReferenceModelError(f"drive `{d.name}`: unknown kind {d.kind!r}")

    def _check_initial(self, d, init: float) -> None:
        if abs(float(d.law.initial) - init) > 1e-9 * max(1.0, self.size):
            raise ReferenceModelError(
                f"drive `{d.name}`: law.initial = {float(d.law.initial)!r} but the sketched "
                f"value is {init!r}")

    # -- kinematics ---------------------------------------------------------------------------

    def _theta(self, q, b):
        return 0.0 if b == 0 else q[3 * (b - 1) + 2]

    def _pos(self, q, p, b):
        """Position of point p as a point of body b, and its 2 × nvar Jacobian (None: fixed)."""
        s = self.sketch[p]
        if b == 0:
            return s.copy(), None
        x, y, th = q[3 * (b - 1): 3 * b]
        c = self.ref_point[b]
        v = s - c
        ct, st = math.cos(th), math.sin(th)
        rv = np.array([ct * v[0] - st * v[1], st * v[0] + ct * v[1]])
        J = np.zeros((2, self.nvar))
        col = 3 * (b - 1)
        J[0, col] = 1.0
        J[1, col + 1] = 1.0
        J[0, col + 2] = -rv[1]
        J[1, col + 2] = rv[0]
        return rv + c + (x, y), J

    def point(self, q, p):
        return self._pos(q, p, self.holders[p][0])

    def positions(self, q) -> np.ndarray:
        return np.array([self.point(q, p)[0] for p in range(self.n_points)]).reshape(-1, 2)

    def phis(self, q, phi_prev):
        """Unwrapped direction of each pair's centre line, continued from ``phi_prev``."""
        out = []
        for pr, prev in zip(self.pairs, phi_prev):
            d = self.point(q, pr["c2"])[0] - self.point(q, pr["c1"])[0]
            out.append(prev + _wrap(math.atan2(d[1], d[0]) - prev))
        return out

    def residual(self, q, targets, phi_prev):
        """Residuals (length-scaled) and their Jacobian at pose ``q``."""
        L = self.size
        r = np.zeros(self.n_eq)
        J = np.zeros((self.n_eq, self.nvar))
        row = 0

        def put(val, jac_parts):
            nonlocal row
            r[row] = val
            for coef, jac in jac_parts:
                if jac is not None:
                    J[row] += coef * jac
            row += 1

        def theta_jac(b):
            if b == 0:
                return None
            g = np.zeros(self.nvar)
            g[3 * (b - 1) + 2] = 1.0
            return g

        for p, b0, b in self.joints:
            p0, J0 = self._pos(q, p, b0)
            p1, J1 = self._pos(q, p, b)
            for ax in range(2):
                put(p1[ax] - p0[ax], [(1.0, None if J1 is None else J1[ax]),
                                      (-1.0, None if J0 is None else J0[ax])])

        for body, s_i, e_i, c_i, block, L0 in self.slots:
            S, JS = self._pos(q, s_i, body)
            E, JE = self._pos(q, e_i, body)
            C, JC = self.point(q, c_i)
            a, bvec = E - S, C - S
            # cross(a, b) = a0 b1 − a1 b0; d/dq: b1 da0 − b0 da1 + a0 db1 − a1 db0
            parts = []
            if JE is not None:
                parts.append((1.0 / L0, bvec[1] * JE[0] - bvec[0] * JE[1]))
            if JS is not None:
                parts.append((1.0 / L0, -(bvec[1] * JS[0] - bvec[0] * JS[1])
                              - (a[0] * JS[1] - a[1] * JS[0])))
            if JC is not None:
                parts.append((1.0 / L0, a[0] * JC[1] - a[1] * JC[0]))
            put(_cross(a, bvec) / L0, parts)
            if block is not None:
                put(L * (self._theta(q, block) - self._theta(q, body)),
                    [(L, theta_jac(block)), (-L, theta_jac(body))])

        for dr, target in zip(self.drives, targets):
            if dr.kind == _ROTARY:
                val = self._theta(q, dr.drv_body) - self._theta(q, dr.ref_body) + dr.initial
                put(L * (val - target), [(L, theta_jac(dr.drv_body)),
                                         (-L, theta_jac(dr.ref_body))])
            elif dr.kind == _LINEAR_SLOT:
                s_i, c_i, e_i = dr.pts
                S, JS = self.point(q, s_i)
                C, JC = self.point(q, c_i)
                E, JE = self.point(q, e_i)
                a, bvec = E - S, C - S
                parts = []
                if JE is not None:
                    parts.append((1.0 / dr.length0, bvec @ JE))
                if JC is not None:
                    parts.append((1.0 / dr.length0, a @ JC))
                if JS is not None:
                    parts.append((-1.0 / dr.length0, (a + bvec) @ JS))
                put(float(a @ bvec) / dr.length0 - target, parts)
            else:
                P0, J0 = self.point(q, dr.pts[0])
                P1, J1 = self.point(q, dr.pts[1])
                d = P1 - P0
                n = float(np.hypot(*d))
                u = d / n if n > 0 else np.zeros(2)
                put(n - target, [(1.0, None if J1 is None else u @ J1),
                                 (-1.0, None if J0 is None else u @ J0)])

        for pr, prev in zip(self.pairs, phi_prev):
            P1, J1 = self.point(q, pr["c1"])
            P2, J2 = self.point(q, pr["c2"])
            d = P2 - P1
            n2 = float(d @ d)
            n = math.sqrt(n2)
            dd = []
            if J2 is not None:
                dd.append((1.0, J2))
            if J1 is not None:
                dd.append((-1.0, J1))
            if pr["keep_distance"]:
                u = d / n
                put(n - pr["d0"], [(c, u @ Jm) for c, Jm in dd])
            phi = prev + _wrap(math.atan2(d[1], d[0]) - prev)
            dphi = phi - pr["phi0"]
            # dφ = cross(d, dd) / |d|²
            phi_parts = [(c / n2, d[0] * Jm[1] - d[1] * Jm[0]) for c, Jm in dd]
            r1, r2, sg = pr["r1"], pr["r2"], pr["sign"]
            t1, t2 = self._theta(q, pr["b1"]), self._theta(q, pr["b2"])
            val = r1 * (t1 - dphi) + sg * r2 * (t2 - dphi)
            parts = [(r1, theta_jac(pr["b1"])), (sg * r2, theta_jac(pr["b2"]))]
            parts += [(-(r1 + sg * r2) * c, g) for c, g in phi_parts]
            put(val, parts)

        assert row == self.n_eq
        return r, J

    # -- solving ------------------------------------------------------------------------------

    def solve(self, q0, targets, phi_prev):
        """Solve from ``q0``; returns (q, residual norm)."""
        if self.nvar == 0:
            r, _ = self.residual(q0, targets, phi_prev)
            return q0, float(np.linalg.norm(r)) if r.size else 0.0
        cache = {}

        def both(q):
            key = q.tobytes()
            if key not in cache:
                cache.clear()
                cache[key] = self.residual(q, targets, phi_prev)
            return cache[key]

        method = "lm" if self.n_eq >= self.nvar else "trf"
        res = least_squares(lambda q: both(q)[0], q0, jac=lambda q: both(q)[1], method=method,
                            xtol=1e-14, ftol=1e-14, gtol=1e-14, max_nfev=200 * (self.nvar + 1))
        q = res.x
        r, J = self.residual(q, targets, phi_prev)
        norm = float(np.linalg.norm(r))
        for _ in range(4):  # Gauss–Newton polish; kept only while it helps
            step = np.linalg.lstsq(J, -r, rcond=None)[0]
            q_new = q + step
            r_new, J_new = self.residual(q_new, targets, phi_prev)
            n_new = float(np.linalg.norm(r_new))
            if not n_new < norm:
                break
            q, r, J, norm = q_new, r_new, J_new, n_new
        return q, norm

    def nearest_turns(self, q, q_prev, targets, phi_prev, tol):
        """After a jump (no continuation): take each body's θ by whole turns nearest to its
        previous value where the equations allow it (positions do not change)."""
        q = q.copy()
        r, _ = self.residual(q, targets, phi_prev)
        norm = float(np.linalg.norm(r))
        for b in range(1, self.n_bodies):
            i = 3 * (b - 1) + 2
            turns = round((q[i] - q_prev[i]) / (2 * math.pi))
            if turns == 0:
                continue
            trial = q.copy()
            trial[i] -= 2 * math.pi * turns
            r, _ = self.residual(trial, targets, phi_prev)
            n = float(np.linalg.norm(r))
            if n <= tol:
                q, norm = trial, n
        return q, norm

    def substeps(self, a, b) -> int:
        n = 1
        for dr, x, y in zip(self.drives, a, b):
            lim = _MAX_ANGLE_STEP if dr.is_angle else _MAX_LENGTH_STEP * self.size
            if np.isfinite(x) and np.isfinite(y):
                n = max(n, math.ceil(abs(y - x) / lim))
        return min(n, _MAX_SUBSTEPS)


def solve_reference(model, times, *, wheel_angles=False) -> dict:
    """Positions of every point at each time in `times`, by brute force.

    Returns {"P": array (len(times), n_points, 2), "valid": bool array, "theta": array
    (len(times), n_bodies) of body orientations unwrapped (0 in the sketch)}.

    Also in the result: ``"residual"`` (len(times),), each sample's final residual norm (in the
    mechanism's length unit), ``"size"`` (the length the tolerance is scaled by), ``"drives"``
    (len(times), n_drives), the drive values aimed at, and with ``wheel_angles=True``
    ``"wheel_angles"`` (len(times), n_wheels): each wheel's orientation (that of its body),
    unwrapped, 0 in the sketch, in the order of ``model.wheels``. Invalid samples hold NaN in
    ``P``, ``theta`` and ``wheel_angles``.
    """
    sysm = _System(model)
    times = np.asarray(times, dtype=float).reshape(-1)
    T = times.size
    targets_all = np.array([np.asarray(d.law(times), dtype=float).reshape(T)
                            for d in model.drives]).reshape(len(model.drives), T).T
    tol = RESIDUAL_TOL * sysm.size

    P = np.full((T, sysm.n_points, 2), np.nan)
    theta = np.full((T, sysm.n_bodies), np.nan)
    valid = np.zeros(T, dtype=bool)
    resid = np.full(T, np.nan)

    # The last valid state: pose, drive values, unwrapped pair directions.
    q_good = np.zeros(sysm.nvar)
    tgt_good = np.array([d.initial for d in sysm.drives], dtype=float)
    phi_good = [p["phi0"] for p in sysm.pairs]

    for k in range(T):
        target = targets_all[k]
        if not np.all(np.isfinite(target)):
            continue
        ok = False
        n_sub = sysm.substeps(tgt_good, target)
        if n_sub > 1:
            q, phi = q_good, phi_good
            for s in range(1, n_sub + 1):
                tgt = tgt_good + (target - tgt_good) * (s / n_sub)
                q, norm = sysm.solve(q, tgt, phi)
                if not norm <= tol:
                    break
                phi = sysm.phis(q, phi)
            else:
                ok = True
        if not ok:  # a single step, or straight from the last valid pose if continuation failed
            q, norm = sysm.solve(q_good, target, phi_good)
            ok = norm <= tol
            if ok and n_sub > 1:
                q, norm = sysm.nearest_turns(q, q_good, target, phi_good, tol)
            phi = sysm.phis(q, phi_good) if ok else phi_good
        resid[k] = norm
        if not ok:
            continue
        valid[k] = True
        q_good, tgt_good, phi_good = q, target.copy(), phi
        P[k] = sysm.positions(q)
        theta[k, 0] = 0.0
        theta[k, 1:] = q[2::3]

    out = {"P": P, "valid": valid, "theta": theta, "residual": resid, "size": sysm.size,
           "drives": targets_all}
    if wheel_angles:
        wb = [w.body for w in model.wheels]
        out["wheel_angles"] = theta[:, wb] if wb else np.zeros((T, 0))
    return out
