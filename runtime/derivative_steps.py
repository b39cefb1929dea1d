"""The closed-form steps on jets: each kernel of ``runtime/execute.py`` (and
``runtime/clusters.py``) written once more over :class:`~.jets.Jet` values, so that its
outputs' velocities and accelerations follow from its inputs' by the chain rule, exactly.

Each function reads its inputs from a :class:`Frame` (the points' and bodies' jets so far, the
constants, the drives' jets) and writes its outputs into it, in the kernel's own formulas (a
dyad is the same intersection of two circles, a rolling step the same linear relation), so
that a reader can hold the two side by side. The kernels' tolerances (``max(h², 0)``) are not
copied: where a square root's argument is 0 (a dyad with its links in line, a slot turned
tangent to its pin's circle) the velocity is unbounded and comes out inf or NaN.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..compiler.steps import Step, StepKind
from .jets import Jet, atan2, cos_sin, sqrt

__all__ = ["KERNELS", "Frame"]


class Frame:
    """The jets of one run's points and bodies while the plan is walked (each (D, S))."""

    def __init__(self, C: np.ndarray, phi: list[Jet], P: np.ndarray,
                 TH: np.ndarray | None):
        self.C = C  # (D, consts)
        self.phi = phi  # per drive
        self.P = P  # (n, 2, D, S) the run's positions: every output's value is taken from it
        self.TH = TH  # (bodies, D, S) the run's angle state, or None
        self.points: dict[int, tuple[Jet, Jet]] = {}
        self.angles: dict[int, Jet] = {}  # bodies whose orientation a step gave

    def point(self, i: int) -> tuple[Jet, Jet]:
        return self.points[i]

    def put(self, i: int, x: Jet, y: Jet) -> None:
        """Point i's jets; its value is the run's (the same formula, so the same to rounding,
        but the run's is the one every later step was computed from)."""
        self.points[i] = (Jet(self.P[i, 0], x.d, x.a), Jet(self.P[i, 1], y.d, y.a))

    def const(self, k: int) -> np.ndarray:
        return self.C[:, k, None]

    def set_angle(self, b: int, th: Jet) -> None:
        if self.TH is not None and np.isfinite(self.TH[b]).any():
            th = Jet(self.TH[b], th.d, th.a)  # the unwrapped value the run kept
        self.angles[b] = th


def _dir(f: Frame, p: int, q: int) -> tuple[Jet, Jet]:
    (px, py), (qx, qy) = f.point(p), f.point(q)
    dx, dy = qx - px, qy - py
    L = sqrt(dx * dx + dy * dy)
    return dx / L, dy / L


def _angle_of(f: Frame, p: int, q: int, a0) -> Jet:
    (px, py), (qx, qy) = f.point(p), f.point(q)
    return atan2(qy - py, qx - px) - a0


def _put_local(f: Frame, step: Step, ex, ey) -> None:
    a, _, _, *targets = step.points
    ax, ay = f.point(a)
    for n, t in enumerate(targets):
        u, v = f.const(step.consts[2 * n]), f.const(step.consts[2 * n + 1])
        f.put(t, ax + u * ex - v * ey, ay + u * ey + v * ex)


def place(step: Step, f: Frame) -> None:
    if step.points[1] < 0:  # turned by the angle state
        th = f.angles[step.bodies[0]]
        _put_local(f, step, *cos_sin(th))
        return
    _put_local(f, step, *_dir(f, step.points[1], step.points[2]))


def polar(step: Step, f: Frame) -> None:
    i, j, t = step.points
    phi = f.phi[step.drive]
    if len(step.bodies) == 2 and step.bodies[1] == 0:
        f.set_angle(step.bodies[0], phi - f.const(step.consts[1]))
    if i >= 0:
        (ix, iy), (jx, jy) = f.point(i), f.point(j)
        phi = phi + atan2(iy - jy, ix - jx)
    r = f.const(step.consts[0])
    jx, jy = f.point(j)
    cphi, sphi = cos_sin(phi)
    f.put(t, jx + r * cphi, jy + r * sphi)


def slide(step: Step, f: Frame) -> None:
    p, q, s = step.points
    ex, ey = _dir(f, p, q)
    law = f.phi[step.drive]
    px, py = f.point(p)
    f.put(s, px + law * ex, py + law * ey)


def dyad(step: Step, f: Frame) -> None:
    a, c, x = step.points
    r1 = f.const(step.consts[0])
    r2 = f.phi[step.drive] if step.drive >= 0 else Jet(f.const(step.consts[1]))
    br = f.const(step.consts[2])
    (ax, ay), (cx, cy) = f.point(a), f.point(c)
    dx, dy = cx - ax, cy - ay
    inv = 1.0 / (dx * dx + dy * dy)
    k = 0.5 * ((r1 * r1 - r2 * r2) * inv + 1.0)
    hd = br * sqrt(r1 * r1 * inv - k * k)
    f.put(x, ax + k * dx - hd * dy, ay + k * dy + hd * dx)


def circle_line(step: Step, f: Frame) -> None:
    a, p, q, x = step.points
    r, off, br = (f.const(k) for k in step.consts)
    ex, ey = _dir(f, p, q)
    (px, py), (ax, ay) = f.point(p), f.point(a)
    bx, by = px - off * ey, py + off * ex
    s = (ax - bx) * ex + (ay - by) * ey
    fx, fy = bx + s * ex, by + s * ey
    gx, gy = ax - fx, ay - fy
    h = br * sqrt(r * r - (gx * gx + gy * gy))
    f.put(x, fx + h * ex, fy + h * ey)


def roll(step: Step, f: Frame) -> None:
    c1, c2, p, q = step.points
    b1, b2 = step.bodies[:2]
    carrier = step.bodies[2] if len(step.bodies) > 2 else -1
    r1, r2, sign, phi0, a0 = (f.const(k) for k in step.consts)
    if b1 not in f.angles:  # read from its points (the run kept it as its angle state)
        f.set_angle(b1, _angle_of(f, p, q, a0))
    th1 = f.angles[b1]
    if carrier >= 0 and carrier in f.angles:
        phi = phi0 + f.angles[carrier]
    else:
        phi = _angle_of(f, c1, c2, 0.0)
    const = -(r1 + sign * r2) * phi0
    f.set_angle(b2, phi + (const - r1 * (th1 - phi)) / (sign * r2))


def _known_angle(f: Frame, b: int, p: int, q: int, a0) -> Jet:
    if b not in f.angles:
        f.set_angle(b, _angle_of(f, p, q, a0))
    return f.angles[b]


def epicyclic(step: Step, f: Frame) -> None:
    _, _, p1, q1, p2, q2 = step.points
    b1, b2, carrier, planet = step.bodies
    r1, r2, rp, s1, s2, a1, a2 = (f.const(k) for k in step.consts)
    th1 = _known_angle(f, b1, p1, q1, a1)
    th2 = _known_angle(f, b2, p2, q2, a2)
    m1, m2 = r1 + s1 * rp, r2 + s2 * rp
    n1, n2 = s1 * rp, s2 * rp
    det = -m1 * n2 + m2 * n1
    f.set_angle(carrier, (-n2 * r1 * th1 + n1 * r2 * th2) / det)
    f.set_angle(planet, (m1 * r2 * th2 - m2 * r1 * th1) / det)


def slot_turn(step: Step, f: Frame) -> None:
    k, a, *targets = step.points
    fx, fy, dx, dy, br = (f.const(i) for i in step.consts[:5])
    (kx, ky), (ax, ay) = f.point(k), f.point(a)
    vx, vy = ax - kx, ay - ky
    lam = br * sqrt(vx * vx + vy * vy - (fx * fx + fy * fy))
    wx, wy = fx + lam * dx, fy + lam * dy
    th = atan2(vy, vx) - atan2(wy, wx)
    c, s = cos_sin(th)
    for n, t in enumerate(targets):
        u, v = f.const(step.consts[5 + 2 * n]), f.const(step.consts[6 + 2 * n])
        f.put(t, kx + c * u - s * v, ky + s * u + c * v)


def line_line(step: Step, f: Frame) -> None:
    p, q, a, x = step.points
    g0x, g0y, e0x, e0y, off, wx0, wy0 = (f.const(k) for k in step.consts)
    gx, gy = _dir(f, p, q)
    c, s = gx * g0x + gy * g0y, g0x * gy - g0y * gx
    ex, ey = c * e0x - s * e0y, s * e0x + c * e0y
    wx, wy = c * wx0 - s * wy0, s * wx0 + c * wy0
    (px, py), (ax, ay) = f.point(p), f.point(a)
    ox, oy = px - off * gy, py + off * gx
    rx, ry = ax + wx - ox, ay + wy - oy
    lam = (rx * ey - ry * ex) / (gx * ey - gy * ex)
    f.put(x, ox + lam * gx, oy + lam * gy)


def _cluster_shape(step: Step, f: Frame, head: int):
    """runtime/clusters.py's ``_shape`` on jets: each body's turn from the root (a sum over
    the drives) and each placed point's vector from O."""
    O = step.points[0]
    entries = step.points[head:]
    A = len(f.phi)
    k0 = step.consts
    turns: list[Jet] = []
    base = 2 + A
    for j in range(len(step.bodies)):
        d = Jet(np.zeros((1, 1)))
        for k in range(A):
            a = f.const(k0[base + j * A + k])
            if np.any(a != 0.0):
                d = d + a * (f.phi[k] - f.const(k0[2 + k]))
        turns.append(d)
    base += len(step.bodies) * A
    vx: dict[int, Jet] = {O: Jet(0.0)}
    vy: dict[int, Jet] = {O: Jet(0.0)}
    for n in range(len(entries) // 3):
        p, parent, j = entries[3 * n:3 * n + 3]
        wx, wy = f.const(k0[base + 2 * n]), f.const(k0[base + 2 * n + 1])
        cs, sn = cos_sin(turns[j])
        vx[p] = vx[parent] + cs * wx - sn * wy
        vy[p] = vy[parent] + sn * wx + cs * wy
    return turns, vx, vy


def _cluster_place(step: Step, f: Frame, head: int, turns, vx, vy, qx: Jet, qy: Jet) -> None:
    O, Q = step.points[0], step.points[head - 1]
    ox, oy = f.point(O)
    th = atan2(qy - oy, qx - ox) - atan2(vy[Q], vx[Q])
    c, s = cos_sin(th)
    entries = step.points[head:]
    for n in range(len(entries) // 3):
        p = entries[3 * n]
        if p == Q:
            f.put(p, qx, qy)
        else:
            f.put(p, ox + c * vx[p] - s * vy[p], oy + s * vx[p] + c * vy[p])
    for j, b in enumerate(step.bodies):
        f.set_angle(b, th + turns[j])


def cluster(step: Step, f: Frame) -> None:
    O, E, Q = step.points[:3]
    turns, vx, vy = _cluster_shape(step, f, 3)
    r2, br = f.const(step.consts[0]), f.const(step.consts[1])
    (ox, oy), (ex, ey) = f.point(O), f.point(E)
    dx, dy = ex - ox, ey - oy
    inv = 1.0 / (dx * dx + dy * dy)
    r1sq = vx[Q] * vx[Q] + vy[Q] * vy[Q]
    k = 0.5 * (1.0 + (r1sq - r2 * r2) * inv)
    hd = br * sqrt(r1sq * inv - k * k)
    _cluster_place(step, f, 3, turns, vx, vy, ox + k * dx - hd * dy, oy + k * dy + hd * dx)


def cluster_line(step: Step, f: Frame) -> None:
    O, P, R, Q = step.points[:4]
    turns, vx, vy = _cluster_shape(step, f, 4)
    off, br = f.const(step.consts[0]), f.const(step.consts[1])
    ex, ey = _dir(f, P, R)
    (px, py), (ox, oy) = f.point(P), f.point(O)
    bx, by = px - off * ey, py + off * ex
    s = (ox - bx) * ex + (oy - by) * ey
    fx, fy = bx + s * ex, by + s * ey
    gx, gy = ox - fx, oy - fy
    h = br * sqrt(vx[Q] * vx[Q] + vy[Q] * vy[Q] - (gx * gx + gy * gy))
    _cluster_place(step, f, 4, turns, vx, vy, fx + h * ex, fy + h * ey)


KERNELS: dict[StepKind, Callable[[Step, Frame], None]] = {
    StepKind.PLACE: place, StepKind.POLAR: polar, StepKind.SLIDE: slide,
    StepKind.DYAD: dyad, StepKind.CIRCLE_LINE: circle_line, StepKind.ROLL: roll,
    StepKind.EPICYCLIC: epicyclic, StepKind.SLOT_TURN: slot_turn,
    StepKind.LINE_LINE: line_line, StepKind.CLUSTER: cluster,
    StepKind.CLUSTER_LINE: cluster_line}
