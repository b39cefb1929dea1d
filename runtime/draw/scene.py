"""What the scene is: the geometry of every element of a mechanism, from a Result alone.

This module owns the reading of a Result for drawing (`topology`: the kind of each point, the
traced points, each body's points, the wheels and the rolling pairs, from the metadata that
``mechc/simulate.py`` writes or else from the structure matrices), the picture's geometry
(`Layout`: the fixed limits at equal scale, sizes in points as data units, data to pixels, the
body colours, the drives' directions, the readout's decimals), the shapes that do not depend on
matplotlib (convex hulls, arrows, gear outlines, gear phases that interlock) and which samples
become frames (`default_frames`, `frame_indices`, `sample_at`). It imports no matplotlib and
no other mechc module: the Result is taken duck-typed (`ResultLike`). The artists are made in
``figure.py``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

__all__ = [
    "DEFAULT_DPI",
    "DEFAULT_FPS",
    "DEFAULT_SIZE",
    "MAX_DEFAULT_FRAMES",
    "MAX_PLAY_SECONDS",
    "MIN_FPS",
    "MIN_PLAY_SECONDS",
    "Add",
    "Indices",
        "Progress",
    "ResultLike",
    "TooLargeToDraw",
    "Topology",
    "Wheel",
    "arrow",
    "convex_hull",
    "default_frames",
    "frame_indices",
    "gear_outline",
    "gear_phases",
    "sample_at",
    "topology",
    "unit",
]

DEFAULT_SIZE = (640, 480)
DEFAULT_DPI = 100.0
DEFAULT_FPS = 30.0
#: The slowest an animation plays: a frame every 1,000 s (a GIF holds a frame 655.35 s at most)
MIN_FPS = 0.001
#: Without ``frames``, an animation plays the simulated time at its fps, but for at least
#: MIN_PLAY_SECONDS (a motion of one second gets 60 frames at 30 fps, half speed) and at most
#: MAX_PLAY_SECONDS, with at most MAX_DEFAULT_FRAMES frames and never more than the samples
#: (`default_frames`). Every sample a frame made the planetary example's GIF 720 frames (24 s
#: of play for 2 s of motion) and 21 MB; docs/animation.md has the measurements.
MIN_PLAY_SECONDS = 2.0
MAX_PLAY_SECONDS = 10.0
MAX_DEFAULT_FRAMES = 600

#: how an element module hands an artist to the figure: ``add(artist)`` for the background,
#: ``add(artist, update)`` for a moving one (``update(sample)`` moves it)
Add = Callable[..., Any]
#: the samples drawn as frames, in order (what `frame_indices` returns)
Indices = Sequence[int] | np.ndarray
#: called with the fraction of the frames drawn so far
Progress = Callable[[float], object]


class TooLargeToDraw(ValueError):
    """The mechanism's extent cannot be drawn in double precision (coordinates near the
    largest float: the picture's limits overflow). The CLI reports it as M0703."""


def frame_indices(samples: int, frames: int | None = None) -> np.ndarray:
    """The samples shown as frames: every sample, or ``frames`` of them evenly spaced (sample
    ``k·samples // frames``, so a periodic motion loops without a repeated frame)."""
    if samples < 1:
        raise ValueError("there are no samples to draw")
    if frames is None:
        frames = min(samples, MAX_DEFAULT_FRAMES)
    frames = int(frames)
    if frames < 1:
        raise ValueError(f"frames must be at least 1, not {frames}")
    if frames > samples:
        raise ValueError(f"{frames} frames are more than the {samples} samples simulated: "
                         "simulate more steps")
    return (np.arange(frames, dtype=np.int64) * samples) // frames


def default_frames(times: np.ndarray, fps: float) -> int:
    """How many frames an animation of samples at ``times`` (s, evenly spaced) gets without
    ``frames``: the simulated time played at ``fps``, clamped to MIN_PLAY_SECONDS ..
    MAX_PLAY_SECONDS, at most MAX_DEFAULT_FRAMES and at most one frame per sample."""
    samples = int(np.size(times))
    if samples < 2:
        return max(samples, 1)
    span = float(times[-1] - times[0]) * samples / (samples - 1)  # (the last step's time too)
    seconds = min(max(span if math.isfinite(span) else 0.0, MIN_PLAY_SECONDS), MAX_PLAY_SECONDS)
    return max(1, min(samples, MAX_DEFAULT_FRAMES, round(seconds * fps)))


def sample_at(result: ResultLike, t: float) -> int:
    """The sample nearest to time ``t`` (in s)."""
    times = np.asarray(result.Phi[0], float)
    return int(np.argmin(np.abs(times - float(t))))


class ResultLike(Protocol):
    """What drawing reads of a :class:`~mechc.runtime.result.Result` (it is never imported
    here): positions, times and drive values, validity, names, wheel angles, the structure
    matrices and the drawing metadata."""

    @property
    def P(self) -> np.ndarray: ...
    @property
    def Phi(self) -> np.ndarray: ...
    @property
    def valid(self) -> np.ndarray: ...
    @property
    def point_names(self) -> tuple[str, ...]: ...
    @property
    def wheel_angles(self) -> np.ndarray: ...
    @property
    def structure(self) -> dict[str, Any]: ...
    @property
    def metadata(self) -> dict[str, Any]: ...

# ---- the mechanism's structure, from the Result ------------------------------------------------

@dataclass(frozen=True)
class Wheel:
    name: str
    center: int
    radius: float
    body: int
    teeth: int | None
    module: float | None
    column: int | None  # its column of wheel_angles


@dataclass(frozen=True)
class Topology:
    kinds: tuple[str, ...]  # "ground", "joint" or "point", per point
    traced: tuple[int, ...]
    bodies: tuple[tuple[str, str, tuple[int, ...]], ...]  # (name, kind, points), 0 = ground
    wheels: tuple[Wheel, ...]
    pairs: tuple[tuple[int, int, int], ...]  # (first wheel, second wheel, kind 0..3)
    S: np.ndarray  # (slots, 4): from, carried, to, block
    I: np.ndarray  # (drives, 4): kind, i, j, k
    W: np.ndarray  # (pairs, 8)


def topology(result: ResultLike) -> Topology:
    """What the drawing needs, from the metadata when mechc wrote it (else from B and W)."""
    meta = result.metadata or {}
    st = result.structure or {}
    n = len(result.point_names)
    B = np.asarray(st.get("B", np.zeros((1, n), np.int8)))
    B = B.reshape(-1, n) if n else np.zeros((max(1, B.shape[0] if B.ndim == 2 else 1), 0))
    if meta.get("bodies"):
        bodies = tuple((b["name"], b["kind"], tuple(int(p) for p in b["points"]))
                       for b in meta["bodies"])
    else:
        bodies = tuple(("ground" if r == 0 else f"body {r}", "ground" if r == 0 else "link",
                        tuple(int(p) for p in np.flatnonzero(B[r]))) for r in range(B.shape[0]))
        if not bodies:
            bodies = (("ground", "ground", ()),)
    ground = set(bodies[0][2])
    kinds = tuple(meta.get("point_kinds") or
                  ["ground" if i in ground else "joint" for i in range(n)])
    traced = tuple(int(i) for i in meta.get("traced", ()))
    W = np.asarray(st.get("W", np.zeros((0, 8))), float).reshape(-1, 8)
    radii_by_design = meta.get("wheel_radii")
    design = meta.get("design")
    wheels: list[Wheel] = []
    if meta.get("wheels") is not None:
        for k, w in enumerate(meta["wheels"]):
            r = float(w["radius"])
            if radii_by_design is not None and design is not None:
                r = float(radii_by_design[design][k])
            module = w.get("module")
            teeth = w.get("teeth")
            if teeth and radii_by_design is not None and design is not None:
                module = 2 * r / teeth  # this design's size
            wheels.append(Wheel(w["name"], int(w["center"]), r, int(w["body"]),
                                 int(teeth) if teeth else None,
                                 float(module) if module else None, k))
        pairs = tuple((int(p["first"]), int(p["second"]), int(p["kind"]))
                      for p in meta.get("pairs", ()))
    else:  # a Result made by hand: the wheels of the rolling pairs, as W describes them
        index: dict[tuple[int, int], int] = {}
        plist = []
        for row in W:
            ends = []
            for c, r, b in ((row[0], row[2], row[4]), (row[1], row[3], row[5])):
                key = (int(c), int(b))
                if key not in index:
                    index[key] = len(wheels)
                    wheels.append(Wheel(f"wheel {len(wheels)}", int(c), float(r), int(b),
                                         None, None, None))
                ends.append(index[key])
            plist.append((ends[0], ends[1], int(row[7])))
        pairs = tuple(plist)
    S = np.asarray(st.get("S", np.zeros((0, 4))), np.int64).reshape(-1, 4)
    I = np.asarray(st.get("I", np.zeros((0, 4))), np.int64).reshape(-1, 4)
    return Topology(kinds, traced, bodies, tuple(wheels), pairs, S, I, W)


def convex_hull(points: np.ndarray) -> list[int]:
    """Indices (into ``points``) of the convex hull, counter-clockwise (monotone chain)."""
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    if len(order) <= 2:
        return order
    # on coordinates scaled to the points' spread, so that huge and tiny mechanisms neither
    # overflow nor underflow (the hull does not change with scale)
    points = np.asarray(points, float)
    with np.errstate(over="ignore", invalid="ignore"):
        lo, hi = points.min(axis=0), points.max(axis=0)
        spread = float(np.max(hi / 2 - lo / 2)) * 2
        if np.isfinite(spread) and spread > 0:
            points = (points - (lo / 2 + hi / 2)) / spread
    scale = 1.0

    def cross(o, a, b):
        return ((points[a][0] - points[o][0]) * (points[b][1] - points[o][1])
                - (points[a][1] - points[o][1]) * (points[b][0] - points[o][0]))

    tol = 1e-9 * scale * scale
    lower: list[int] = []
    for i in order:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], i) <= tol:
            lower.pop()
        lower.append(i)
    upper: list[int] = []
    for i in reversed(order):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], i) <= tol:
            upper.pop()
        upper.append(i)
    return lower[:-1] + upper[:-1]


def unit(v: np.ndarray) -> np.ndarray:
    n = math.hypot(v[0], v[1])
    return v / n if n > 0 else np.array([np.nan, np.nan])


def arrow(tail: np.ndarray, tip: np.ndarray, head: float, both: bool = False) -> np.ndarray:
    """A polyline (NaN-separated) for an arrow from ``tail`` to ``tip``."""
    d = unit(tip - tail)
    n = np.array([-d[1], d[0]])
    parts = [tail, tip, [np.nan, np.nan],
             tip - head * d + 0.45 * head * n, tip, tip - head * d - 0.45 * head * n]
    if both:
        parts += [[np.nan, np.nan], tail + head * d + 0.45 * head * n, tail,
                  tail + head * d - 0.45 * head * n]
    return np.array(parts, float)


def gear_outline(teeth: int, radius: float, module: float, phase: float,
                  internal: bool) -> tuple[np.ndarray, np.ndarray]:
    """Angles and radii of a ring of teeth (a tooth centred at ``phase``), closed."""
    pitch = 2 * math.pi / teeth
    tip, root = (radius - module, radius + 1.25 * module) if internal else \
        (radius + module, radius - 1.25 * module)
    base = np.array([-0.5, -0.28, -0.16, 0.16, 0.28]) * pitch
    rad = np.array([root, root, tip, tip, root])
    angles = (phase + np.arange(teeth)[:, None] * pitch + base[None, :]).ravel()
    radii = np.tile(rad, teeth)
    return np.append(angles, angles[0]), np.append(radii, radii[0])


def gear_phases(top: Topology, P0: np.ndarray) -> dict[int, float]:
    """A tooth phase for each gear so that meshing gears interlock in the sketch (a tooth of
    one in a gap of the other at the contact point); rolling keeps them so."""
    phases: dict[int, float] = {}
    toothed = {k for k, w in enumerate(top.wheels) if w.teeth}
    meshes = [(a, b, kind) for a, b, kind in top.pairs if kind in (0, 1)
              and a in toothed and b in toothed]
    for start in sorted(toothed):
        if start in phases:
            continue
        phases[start] = 0.0
        grew = True
        while grew:
            grew = False
            for a, b, kind in meshes:
                if (a in phases) == (b in phases):
                    continue
                known, new = (a, b) if a in phases else (b, a)
                wk, wn = top.wheels[known], top.wheels[new]
                ck, cn = P0[wk.center], P0[wn.center]
                if kind == 0:  # external: contact toward the other wheel; the arc flips side
                    phi_k = math.atan2(cn[1] - ck[1], cn[0] - ck[0])
                    phi_n, flip = phi_k + math.pi, -1.0
                else:  # internal: contact on the side away from the ring's centre, for both
                    ring, pin = (wk, wn) if wk.radius > wn.radius else (wn, wk)
                    cr, cp = P0[ring.center], P0[pin.center]
                    phi_k = phi_n = math.atan2(cp[1] - cr[1], cp[0] - cr[0])
                    flip = 1.0
                assert wk.teeth and wn.teeth  # both are in `toothed`
                pk, pn = 2 * math.pi / wk.teeth, 2 * math.pi / wn.teeth
                delta = (phi_k - phases[known]) % pk  # a tooth of `known` this far before
                beta = delta * wk.radius / wn.radius
                phases[new] = phi_n - flip * beta - pn / 2  # ... faces a gap of `new`
                grew = True
    return phases
