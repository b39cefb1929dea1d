"""The kernels of the CLUSTER steps: bodies that turn as one frame about a known point.

``compiler/angle_clusters.py`` finds the step and documents its layout: O (known), E (known),
Q (the dyad), then (point, parent, body number) per placed point; the constants |EQ|, the
branch, the drives' sketched values, each body's coefficient of each drive in its turn from
the root, and each placed point's sketched offset from its parent. For every (design, sample):

    δ_j = Σ_k α_j,k·(φ_k − φ_k,sketch)          the turn of body j from the root
    v_O = 0,  v_p = v_parent + R(δ_j)·offset_p   the frame's shape for these drive values
    Q   = circle(O, |v_Q|) ∩ circle(E, |EQ|) on the recorded side of O→E
    θ   = atan2(Q − O) − atan2(v_Q)              the root's turn
    X_p = O + R(θ)·v_p                            every other point

and, when the plan keeps an angle state, each body's orientation θ + δ_j, θ unwrapped along
the samples. CLUSTER_LINE is the same with Q = circle(O, |v_Q|) ∩ the slot's line (points O,
the line's two ends, Q; its first constants Q's offset from the line and the branch).
``cluster`` and ``cluster_line`` are that, with numpy over whole (D, S) arrays, written as
plain arithmetic that ``runtime/codegen.py``'s ``emit_cluster`` and ``emit_cluster_line`` copy
operation for operation (the compiled kernels give the same bits). They fail (their mask) where
the circle does not reach the other circle or the line, as DYAD and CIRCLE_LINE do.
"""

from __future__ import annotations

import numpy as np

from ..compiler.steps import Step

__all__ = ["cluster", "cluster_line"]


def _unwrap(angle: np.ndarray) -> np.ndarray:
    """``angle`` (D, S) continuous along the samples over its finite values, its first finite
    sample in (−π, π] (runtime/execute.py's unwrap_angles with ``near`` = 0)."""
    finite = np.isfinite(angle)
    if finite.all():
        out = np.unwrap(angle, axis=-1)
    else:
        idx = np.where(finite, np.arange(angle.shape[-1]), 0)
        np.maximum.accumulate(idx, axis=-1, out=idx)
        out = np.unwrap(np.take_along_axis(np.where(finite, angle, 0.0), idx, axis=-1),
                        axis=-1)
        out[~finite] = np.nan
    first = np.take_along_axis(out, np.argmax(finite, axis=-1)[..., None], axis=-1)
    return out - 2 * np.pi * np.round(first / (2 * np.pi))


def _shape(step: Step, C: np.ndarray, Phi: np.ndarray, head: int):
    """The frame for these drive values: each body's turn from the root, and each point's
    vector v_p from O (O's own is 0), in the root's sketch orientation."""
    O = step.points[0]
    entries = step.points[head:]
    A = Phi.shape[1]
    k0 = step.consts
    # each body's turn from the root: a sum over the drives (a coefficient that is zero for
    # every design is skipped)
    turns: list[np.ndarray | float] = []
    base = 2 + A
    for j in range(len(step.bodies)):
        d: np.ndarray | float = 0.0
        for k in range(A):
            a = C[:, k0[base + j * A + k], None]
            if np.any(a != 0.0):
                d = d + a * (Phi[:, k] - C[:, k0[2 + k], None])
        turns.append(d)
    # cos and sin of the turns of the bodies that place points (a turn that is 0: 1 and 0)
    cs: dict[int, np.ndarray | float] = {}
    sn: dict[int, np.ndarray | float] = {}
    for j in set(entries[2::3]):
        d = turns[j]
        cs[j], sn[j] = (np.cos(d), np.sin(d)) if isinstance(d, np.ndarray) else (1.0, 0.0)
    base += len(step.bodies) * A
    vx: dict[int, np.ndarray | float] = {O: 0.0}
    vy: dict[int, np.ndarray | float] = {O: 0.0}
    for n in range(len(entries) // 3):
        p, parent, j = entries[3 * n:3 * n + 3]
        wx = C[:, k0[base + 2 * n], None]
        wy = C[:, k0[base + 2 * n + 1], None]
        vx[p] = vx[parent] + cs[j] * wx - sn[j] * wy
        vy[p] = vy[parent] + sn[j] * wx + cs[j] * wy
    return turns, vx, vy


def _turn_and_place(step: Step, X: np.ndarray, TH: np.ndarray | None, head: int, turns, vx,
                    vy, qx, qy) -> None:
    """Q is placed (qx, qy): the root's turn from it, then every other point, and the bodies'
    angle state."""
    O, Q = step.points[0], step.points[head - 1]
    ox, oy = X[O, 0], X[O, 1]
    th = np.arctan2(qy - oy, qx - ox) - np.arctan2(vy[Q], vx[Q])
    c, s = np.cos(th), np.sin(th)
    entries = step.points[head:]
    for n in range(len(entries) // 3):
        p = entries[3 * n]
        if p == Q:
            X[p, 0], X[p, 1] = qx, qy
        else:
            X[p, 0] = ox + c * vx[p] - s * vy[p]
            X[p, 1] = oy + s * vx[p] + c * vy[p]
    if TH is not None:
        root = _unwrap(th if th.shape == X.shape[2:] else np.broadcast_to(th, X.shape[2:]))
        for j, b in enumerate(step.bodies):
            np.add(root, turns[j], out=TH[b])


def cluster(step: Step, X: np.ndarray, C: np.ndarray, Phi: np.ndarray,
            TH: np.ndarray | None) -> np.ndarray:
    """Execute one CLUSTER step in place; the (D, S) mask of the samples it could solve."""
    O, E, Q = step.points[:3]
    turns, vx, vy = _shape(step, C, Phi, 3)
    r2 = C[:, step.consts[0], None]
    br = C[:, step.consts[1], None]
    # Q: circle about O of radius |v_Q| meets circle about E of radius |EQ| (as DYAD)
    ox, oy = X[O, 0], X[O, 1]
    dx, dy = X[E, 0] - ox, X[E, 1] - oy
    inv = 1.0 / (dx * dx + dy * dy)
    r1sq = vx[Q] * vx[Q] + vy[Q] * vy[Q]
    k = 0.5 * (1.0 + (r1sq - r2 * r2) * inv)
    h2 = r1sq * inv - k * k
    ok = h2 >= -1e-10 * np.maximum(r1sq * inv, 1.0)
    hd = br * np.sqrt(np.maximum(h2, 0.0))
    _turn_and_place(step, X, TH, 3, turns, vx, vy, ox + k * dx - hd * dy, oy + k * dy + hd * dx)
    return np.broadcast_to(ok, X.shape[2:])


def cluster_line(step: Step, X: np.ndarray, C: np.ndarray, Phi: np.ndarray,
                 TH: np.ndarray | None) -> np.ndarray:
    """Execute one CLUSTER_LINE step in place: Q where the circle about O of radius |v_Q|
    meets the slot's line P→R (shifted by Q's offset), on the recorded side (as CIRCLE_LINE)."""
    O, P, R, Q = step.points[:4]
    turns, vx, vy = _shape(step, C, Phi, 4)
    off = C[:, step.consts[0], None]
    br = C[:, step.consts[1], None]
    ex, ey = X[R, 0] - X[P, 0], X[R, 1] - X[P, 1]
    L = np.hypot(ex, ey)
    ex, ey = ex / L, ey / L
    bx, by = X[P, 0] - off * ey, X[P, 1] + off * ex
    ox, oy = X[O, 0], X[O, 1]
    s = (ox - bx) * ex + (oy - by) * ey
    fx, fy = bx + s * ex, by + s * ey
    dist2 = (ox - fx) ** 2 + (oy - fy) ** 2
    r2 = vx[Q] * vx[Q] + vy[Q] * vy[Q]
    h2 = r2 - dist2
    ok = h2 >= -1e-10 * np.maximum(r2, dist2)
    h = br * np.sqrt(np.maximum(h2, 0.0))
    _turn_and_place(step, X, TH, 4, turns, vx, vy, fx + h * ex, fy + h * ey)
    return np.broadcast_to(ok, X.shape[2:])
