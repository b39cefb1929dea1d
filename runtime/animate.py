"""Draw a simulated mechanism: animations (GIF, MP4, HTML) and stills (PNG, SVG).

Everything is drawn from a :class:`~mechc.runtime.result.Result` alone: the positions ``P``,
the wheel angles, the structure matrices (``B``, ``S``, ``I``, ``W``) and the plain drawing data
that ``mechc/simulate.py`` puts in ``Result.metadata`` (the kind of each point, the traced
points, each body's points in declared order, the wheels with their radius and teeth, the
rolling pairs). The runtime never sees the AST or the Model.

matplotlib is imported inside the functions that draw, and only its Agg canvas is used (a
``matplotlib.figure.Figure`` on a ``FigureCanvasAgg``; pyplot is never imported), so this works
on a machine with no display and does not change the backend of the caller's session.

Speed: the figure is drawn in full once, without its moving parts; each frame then restores that
background and draws only the moving artists, which are created once and updated in place
(``set_data``, ``set_xy``) -- the classic blitting loop, on the Agg buffer. GIFs are quantised to
one palette taken from a few frames and written by Pillow; MP4s are piped to ffmpeg as raw
RGB; an HTML page embeds the frames as PNG images with a small player (play/pause, a scrubber,
single steps). Every file is written to a temporary file beside its destination and renamed
into place when complete.

Drawing conventions (docs/animation.md): ground pivots hatched; two-point links as rounded
bars; links of three or more points as translucent polygons (their convex hull); joints as open
circles, tracer points as dots; slots as a channel with a slider block; prismatic joints as a
channel (the guide) with the block; wheels as discs with spokes (gears with a ring of teeth when
``teeth`` is given; a ring gear has its teeth inside); belts as their two tangent lines (outer
for open, inner for crossed); drives as an arc arrow at the joint (rotary) or a straight arrow
(linear); traced paths as they grow; point names on request; the time top left. Colours are
the Okabe-Ito palette (colour-blind safe) on white.
"""

from __future__ import annotations

import base64
import io
import json
import math
import shutil
import subprocess
import tempfile
import uuid
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .files import atomic_path, atomic_write

__all__ = [
    "ANIMATION_FORMATS", "AnimationError", "DEFAULT_DPI", "DEFAULT_FPS", "DEFAULT_SIZE",
    "EncoderFailed", "EncoderMissing", "MAX_DEFAULT_FRAMES", "STILL_FORMATS", "Scene", "animate",
    "find_ffmpeg", "frame_indices", "plot", "sample_at", "write_animation", "write_still",
]

ANIMATION_FORMATS = (".gif", ".mp4", ".html")
STILL_FORMATS = (".png", ".svg")
DEFAULT_SIZE = (640, 480)
DEFAULT_DPI = 100.0
DEFAULT_FPS = 30.0
#: Without ``frames``, one frame per sample, but at most this many (evenly spaced).
MAX_DEFAULT_FRAMES = 720

# ---- the palette (Okabe & Ito, "Color Universal Design"; colour-blind safe, legible on white) --

BLUE, ORANGE, GREEN, SKY = "#0072B2", "#E69F00", "#009E73", "#56B4E9"
PURPLE, VERMILLION, BLACK = "#CC79A7", "#D55E00", "#000000"
#: bodies (links and wheels), in declaration order
BODY_COLORS = (BLUE, ORANGE, GREEN, SKY)
#: traced paths, in the order of the trace list
TRACE_COLORS = (PURPLE, VERMILLION, BLACK, SKY)
DRIVE_COLOR = VERMILLION
INK = "#1A1A1A"  # outlines, joints, text
GROUND_GREY = "#6E6E6E"
RAIL_FACE = "#EDEDED"
BLOCK_FACE = "#D4D4D4"

# sizes in points, for a 480-pixel-high picture at 100 dpi (scaled with the picture)
BAR_PT = 5.5
OUTLINE_PT = 1.1
JOINT_PT = 6.5
DOT_PT = 4.5
TRACE_PT = 1.6
CHANNEL_PT = 6.5  # half the width of a slot's channel
BLOCK_L_PT, BLOCK_H_PT = 19.0, 9.5
PIVOT_PT = 12.0
ARC_PT = 11.0
ARROW_PT = 20.0
LABEL_PT = 8.5
READOUT_PT = 10.0
MARGIN_PX = 26.0


class AnimationError(Exception):
    """A picture could not be written (the CLI turns these into diagnostics)."""


class EncoderMissing(AnimationError):
    """An MP4 was asked for and ffmpeg is not installed."""


class EncoderFailed(AnimationError):
    """ffmpeg ran but could not encode the video; ``detail`` is the end of what it said."""

    def __init__(self, message: str, detail: str = ""):
        super().__init__(message)
        self.detail = detail


def find_ffmpeg() -> str | None:
    """The ffmpeg program on PATH (None when it is not installed)."""
    return shutil.which("ffmpeg")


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


def sample_at(result, t: float) -> int:
    """The sample nearest to time ``t`` (in s)."""
    times = np.asarray(result.Phi[0], float)
    return int(np.argmin(np.abs(times - float(t))))


# ---- the mechanism's structure, from the Result ------------------------------------------------

@dataclass(frozen=True)
class _Wheel:
    name: str
    center: int
    radius: float
    body: int
    teeth: int | None
    module: float | None
    column: int | None  # its column of wheel_angles


@dataclass(frozen=True)
class _Topology:
    kinds: tuple[str, ...]  # "ground", "joint" or "point", per point
    traced: tuple[int, ...]
    bodies: tuple[tuple[str, str, tuple[int, ...]], ...]  # (name, kind, points), 0 = ground
    wheels: tuple[_Wheel, ...]
    pairs: tuple[tuple[int, int, int], ...]  # (first wheel, second wheel, kind 0..3)
    S: np.ndarray  # (slots, 4): from, carried, to, block
    I: np.ndarray  # (drives, 4): kind, i, j, k
    W: np.ndarray  # (pairs, 8)


def _topology(result) -> _Topology:
    """What the drawing needs, from the metadata when mechc wrote it (else from B and W)."""
    meta = result.metadata or {}
    st = result.structure or {}
    n = len(result.point_names)
    B = np.asarray(st.get("B", np.zeros((1, n), np.int8))).reshape(-1, n)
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
    wheels: list[_Wheel] = []
    if meta.get("wheels") is not None:
        for k, w in enumerate(meta["wheels"]):
            r = float(w["radius"])
            if radii_by_design is not None and design is not None:
                r = float(radii_by_design[design][k])
            module = w.get("module")
            teeth = w.get("teeth")
            if teeth and radii_by_design is not None and design is not None:
                module = 2 * r / teeth  # this design's size
            wheels.append(_Wheel(w["name"], int(w["center"]), r, int(w["body"]),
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
                    wheels.append(_Wheel(f"wheel {len(wheels)}", int(c), float(r), int(b),
                                         None, None, None))
                ends.append(index[key])
            plist.append((ends[0], ends[1], int(row[7])))
        pairs = tuple(plist)
    S = np.asarray(st.get("S", np.zeros((0, 4))), np.int64).reshape(-1, 4)
    I = np.asarray(st.get("I", np.zeros((0, 4))), np.int64).reshape(-1, 4)
    return _Topology(kinds, traced, bodies, tuple(wheels), pairs, S, I, W)


def _hull(points: np.ndarray) -> list[int]:
    """Indices (into ``points``) of the convex hull, counter-clockwise (monotone chain)."""
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    if len(order) <= 2:
        return order
    scale = float(np.ptp(points, axis=0).max()) or 1.0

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


def _unit(v: np.ndarray) -> np.ndarray:
    n = math.hypot(v[0], v[1])
    return v / n if n > 0 else np.array([np.nan, np.nan])


def _arrow(tail: np.ndarray, tip: np.ndarray, head: float, both: bool = False) -> np.ndarray:
    """A polyline (NaN-separated) for an arrow from ``tail`` to ``tip``."""
    d = _unit(tip - tail)
    n = np.array([-d[1], d[0]])
    parts = [tail, tip, [np.nan, np.nan],
             tip - head * d + 0.45 * head * n, tip, tip - head * d - 0.45 * head * n]
    if both:
        parts += [[np.nan, np.nan], tail + head * d + 0.45 * head * n, tail,
                  tail + head * d - 0.45 * head * n]
    return np.array(parts, float)


def _gear_outline(teeth: int, radius: float, module: float, phase: float,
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


def _gear_phases(top: _Topology, P0: np.ndarray) -> dict[int, float]:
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
                pk, pn = 2 * math.pi / wk.teeth, 2 * math.pi / wn.teeth
                delta = (phi_k - phases[known]) % pk  # a tooth of `known` this far before
                beta = delta * wk.radius / wn.radius
                phases[new] = phi_n - flip * beta - pn / 2  # ... faces a gap of `new`
                grew = True
    return phases


# ---- the scene ---------------------------------------------------------------------------------

class Scene:
    """One figure of a mechanism with every artist created once; :meth:`update` moves them to a
    sample. ``fig`` is a ``matplotlib.figure.Figure`` on an Agg canvas (``canvas``), ``ax`` fills
    it, and data map to pixels with equal scale in x and y (:meth:`to_pixels`)."""

    def __init__(self, result, *, size: tuple[int, int] = DEFAULT_SIZE,
                 dpi: float = DEFAULT_DPI, trace=None, labels: bool = False,
                 full_trace: bool = False):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        W, H = int(size[0]), int(size[1])
        if W < 16 or H < 16:
            raise ValueError(f"the picture must be at least 16×16 pixels, not {W}×{H}")
        if not dpi > 0:
            raise ValueError(f"dpi must be positive, not {dpi}")
        self.result = result
        self.size = (W, H)
        self.dpi = float(dpi)
        self.P = np.asarray(result.P, float)
        S, n = self.P.shape[0], self.P.shape[1]
        self.times = np.asarray(result.Phi[0], float)
        self.valid = np.asarray(result.valid, bool).reshape(S)
        self.angles = np.asarray(result.wheel_angles, float).reshape(S, -1)
        self.top = _topology(result)
        self.names = tuple(result.point_names)
        self.traced = self._traced(trace)
        self.labels = labels
        # lines and marks grow and shrink with the picture, text less so (it must stay legible)
        self.scale = min(max(min(W, H) / 480.0, 0.6), 2.5)
        self.text_scale = min(max(min(W, H) / 480.0, 0.85), 2.5)
        # the sketch pose: the first sample that assembled (rigid shapes are the same at all)
        ok = np.flatnonzero(self.valid & np.isfinite(self.P).all(axis=(1, 2)))
        self.P0 = self.P[ok[0]] if ok.size else np.zeros((n, 2))

        fig = Figure(figsize=((W + 1e-3) / dpi, (H + 1e-3) / dpi), dpi=dpi, facecolor="white")
        self.canvas = FigureCanvasAgg(fig)
        self.fig = fig
        ax = fig.add_axes((0, 0, 1, 1))
        ax.set_axis_off()
        self.ax = ax
        self._limits()
        self.dynamic: list = []  # (artist, update(sample))
        self.static: list = []
        self._color = {}
        k = 0
        for b, (_, kind, _) in enumerate(self.top.bodies):
            if b == 0:
                continue
            self._color[b] = BODY_COLORS[k % len(BODY_COLORS)]
            k += 1
        self._sign = self._drive_signs()
        self._build(full_trace)
        self._ordered = sorted((a for a, _ in self.dynamic), key=lambda a: a.get_zorder())
        self.time_decimals(self.times[1] - self.times[0] if S > 1 else 1.0)

    # -- geometry helpers

    def px(self, points: float) -> float:
        """A size in points as data units."""
        return points * self.scale * self.dpi / 72.0 * self.upp

    def to_pixels(self, xy) -> np.ndarray:
        """Data coordinates → pixel coordinates of the picture (x right, y down from the top)."""
        xy = np.asarray(xy, float)
        out = np.empty_like(xy)
        out[..., 0] = (xy[..., 0] - self.xlim[0]) / self.upp
        out[..., 1] = (self.ylim[1] - xy[..., 1]) / self.upp
        return out

    def _traced(self, trace) -> tuple[int, ...]:
        if trace is None:
            return self.top.traced
        if isinstance(trace, str):
            trace = [t for t in trace.replace(" ", "").split(",") if t]
        out = []
        for name in trace:
            if name not in self.names:
                raise KeyError(f"no point `{name}` to trace; the points are "
                               + ", ".join(self.names))
            i = self.names.index(name)
            if i not in out:
                out.append(i)
        return tuple(out)

    def _limits(self) -> None:
        """Fixed limits covering every valid sample (and the wheels), equal scale, a margin."""
        W, H = self.size
        pts = [self.P[self.valid].reshape(-1, 2)]
        for w in self.top.wheels:
            c = self.P[self.valid, w.center]
            extra = w.radius + (2.5 * (w.module or 0.0) if w.teeth else 0.0)
            pts += [c - extra, c + extra]
        xy = np.concatenate(pts) if pts else np.zeros((0, 2))
        xy = xy[np.isfinite(xy).all(axis=1)]
        if xy.size == 0:
            lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
        else:
            lo, hi = xy.min(axis=0), xy.max(axis=0)
        span = hi - lo
        if span.max() <= 0:
            lo, hi, span = lo - 1, hi + 1, np.array([2.0, 2.0])
        margin = MARGIN_PX * self.scale * self.dpi / 100.0
        top = READOUT_PT * 2.0 * self.text_scale * self.dpi / 72.0
        avail_w = max(W - 2 * margin, W * 0.3)
        avail_h = max(H - 2 * margin - top, H * 0.3)
        upp = max(span[0] / avail_w, span[1] / avail_h)
        cx, cy = (lo + hi) / 2
        x0 = cx - W / 2 * upp
        y0 = cy - (margin + avail_h / 2) * upp
        self.upp = upp
        self.xlim = (x0, x0 + W * upp)
        self.ylim = (y0, y0 + H * upp)
        self.ax.set_xlim(*self.xlim)
        self.ax.set_ylim(*self.ylim)

    def _drive_signs(self) -> np.ndarray:
        """(drives, samples): the direction each drive moves at each sample (+1, -1; 0 if it
        never moves)."""
        Phi = np.asarray(self.result.Phi, float)
        S = Phi.shape[1]
        out = np.zeros((Phi.shape[0] - 1, S))
        for d in range(Phi.shape[0] - 1):
            v = Phi[d + 1]
            diff = np.diff(v) if S > 1 else np.zeros(0)
            sgn = np.sign(np.append(diff, diff[-1] if diff.size else 0.0))
            sgn[~np.isfinite(sgn)] = 0
            last = 0.0  # carry the last direction over samples where it stands still
            for s in range(S):
                if sgn[s] == 0:
                    sgn[s] = last
                last = sgn[s]
            first = next((x for x in sgn if x != 0), 0.0)
            sgn[sgn == 0] = first
            out[d] = sgn
        return out

    def time_decimals(self, step: float) -> None:
        """Show the time with enough decimals that frames ``step`` s apart read differently."""
        step = abs(float(step)) or 1.0
        d = max(1, math.ceil(-math.log10(step) - 1e-9))
        while d < 6 and abs(round(step, d) - step) > 0.15 * step:  # 0.25 s apart: 2 decimals
            d += 1
        self._decimals = int(min(6, d))

    def _add(self, artist, update=None):
        if update is None:
            self.static.append(artist)
        else:
            self.dynamic.append((artist, update))
        return artist

    # -- the artists

    def _build(self, full_trace: bool) -> None:
        from matplotlib import patheffects as pe
        from matplotlib.lines import Line2D
        from matplotlib.patches import Circle, Polygon

        ax, P, top, sc, ts = self.ax, self.P, self.top, self.scale, self.text_scale
        S, n = P.shape[0], P.shape[1]
        on_moving = set()
        for b, (_, _, pts) in enumerate(top.bodies):
            if b:
                on_moving.update(pts)
        for w in top.wheels:
            if w.body:
                on_moving.add(w.center)
        ground = [i for i in range(n) if top.kinds[i] == "ground"]

        # ground pivots: a hatched base under a triangle (static)
        h = self.px(PIVOT_PT)
        for i in ground:
            x, y = self.P0[i]
            if i in on_moving:
                tri = Polygon([[x, y], [x - 0.6 * h, y - h], [x + 0.6 * h, y - h]],
                              closed=True, facecolor="#F4F4F4", edgecolor=GROUND_GREY,
                              lw=OUTLINE_PT * sc, zorder=1.0)
                ax.add_patch(tri)
                base = Polygon([[x - h, y - h], [x + h, y - h], [x + h, y - 1.45 * h],
                                [x - h, y - 1.45 * h]], closed=True, fill=False, hatch="////",
                               edgecolor=GROUND_GREY, lw=0, zorder=1.0)
                ax.add_patch(base)
                ax.add_line(Line2D([x - h, x + h], [y - h, y - h], color=GROUND_GREY,
                                   lw=1.4 * sc, solid_capstyle="butt", zorder=1.0))
                self.static += [tri, base]
            else:
                self._add(ax.add_line(Line2D([x], [y], ls="none", marker="o",
                                             ms=DOT_PT * 0.8 * sc, color=GROUND_GREY,
                                             zorder=1.0)))

        self._build_wheels(Circle, Line2D, Polygon)

        # belts: the two tangent lines
        for row in top.W:
            c1, c2, r1, r2, kind = int(row[0]), int(row[1]), row[2], row[3], int(row[7])
            if kind not in (2, 3):
                continue
            line = ax.add_line(Line2D([], [], color=INK, lw=1.8 * sc, zorder=1.8,
                                      solid_capstyle="round"))

            def belt(s, line=line, c1=c1, c2=c2, r1=r1, r2=r2, crossed=kind == 3):
                a, b = P[s, c1], P[s, c2]
                v = b - a
                d = math.hypot(v[0], v[1])
                k = ((r1 + r2) if crossed else (r1 - r2)) / d if d > 0 else 2.0
                if not np.isfinite(k) or abs(k) >= 1:
                    line.set_visible(False)
                    return
                u = v / d
                nrm = np.array([-u[1], u[0]])
                q = math.sqrt(1 - k * k)
                segs = []
                for sgn in (1, -1):
                    e = k * u + sgn * q * nrm
                    p1 = a + r1 * e
                    p2 = b - r2 * e if crossed else b + r2 * e
                    segs += [p1, p2, [np.nan, np.nan]]
                xy = np.array(segs)
                line.set_data(xy[:, 0], xy[:, 1])
                line.set_visible(True)
            self._add(line, belt)

        # links: bars (two points, or all on one line) and translucent polygons; a two-point
        # link that is exactly a slot's from -> to is drawn as the slot's channel instead
        wheel_bodies = {w.body for w in top.wheels}
        channels = {frozenset((int(r[0]), int(r[2]))) for r in top.S}
        for b, (name, kind, pts) in enumerate(top.bodies):
            if b == 0 or kind == "ground" or (kind == "wheel" and b in wheel_bodies):
                continue
            pts = list(pts)
            if len(pts) < 2 or (len(pts) == 2 and frozenset(pts) in channels):
                continue
            color = self._color[b]
            hull = [pts[i] for i in _hull(self.P0[pts])] if len(pts) > 2 else pts
            if len(hull) <= 2:
                ends = hull if len(hull) == 2 else pts[:2]
                line = ax.add_line(Line2D([], [], color=color, lw=BAR_PT * sc,
                                          solid_capstyle="round", zorder=3.0,
                                          path_effects=[pe.Stroke(linewidth=(BAR_PT + 2 *
                                                                             OUTLINE_PT) * sc,
                                                                  foreground=INK),
                                                        pe.Normal()]))

                def bar(s, line=line, ends=ends):
                    xy = P[s, ends]
                    line.set_data(xy[:, 0], xy[:, 1])
                self._add(line, bar)
            else:
                poly = ax.add_patch(Polygon(self.P0[hull], closed=True,
                                            facecolor=_rgba(color, 0.32), edgecolor=color,
                                            lw=2.2 * sc, joinstyle="round", zorder=2.0))

                def polygon(s, poly=poly, hull=hull):
                    xy = P[s, hull]
                    ok = bool(np.isfinite(xy).all())
                    poly.set_visible(ok)
                    if ok:
                        poly.set_xy(xy)
                self._add(poly, polygon)

        # slots and prismatic joints: a channel along from -> to, and the block
        for row in top.S:
            f, c, t, block = (int(v) for v in row)
            body = next((b for b, (_, _, pts) in enumerate(top.bodies)
                         if f in pts and t in pts and b != block), 0)
            edge = GROUND_GREY if body == 0 else self._color.get(body, INK)
            face = RAIL_FACE if body == 0 else _tint(edge, 0.22)
            hw = self.px(CHANNEL_PT)
            chan = ax.add_patch(Polygon(np.zeros((4, 2)), closed=True, facecolor=face,
                                        edgecolor=edge, lw=1.8 * sc, joinstyle="round",
                                        zorder=2.8))
            if body == 0:  # a rail on the ground: hatched on one side (static)
                a, b = self.P0[f], self.P0[t]
                u = _unit(b - a)
                nrm = np.array([-u[1], u[0]])
                if nrm[1] > 0 or (nrm[1] == 0 and nrm[0] < 0):
                    nrm = -nrm  # hatch below (or right of) the rail
                quad = [a - u * hw + nrm * hw, b + u * hw + nrm * hw,
                        b + u * hw + nrm * 1.9 * hw, a - u * hw + nrm * 1.9 * hw]
                hatch = ax.add_patch(Polygon(quad, closed=True, fill=False, hatch="////",
                                             edgecolor=GROUND_GREY, lw=0, zorder=1.0))
                self.static.append(hatch)
            bface = self._color.get(block, BLOCK_FACE) if block >= 0 else BLOCK_FACE
            blk = ax.add_patch(Polygon(np.zeros((4, 2)), closed=True, facecolor=bface,
                                       edgecolor=INK, lw=OUTLINE_PT * sc, zorder=4.0))
            L, Hh = self.px(BLOCK_L_PT) / 2, self.px(BLOCK_H_PT) / 2

            def slot(s, chan=chan, blk=blk, f=f, c=c, t=t, hw=hw, L=L, Hh=Hh):
                a, b, p = P[s, f], P[s, t], P[s, c]
                u = _unit(b - a)
                ok = bool(np.isfinite(u).all() and np.isfinite(p).all())
                chan.set_visible(ok)
                blk.set_visible(ok)
                if not ok:
                    return
                nrm = np.array([-u[1], u[0]])
                chan.set_xy([a - u * hw + nrm * hw, b + u * hw + nrm * hw,
                             b + u * hw - nrm * hw, a - u * hw - nrm * hw])
                blk.set_xy([p - u * L + nrm * Hh, p + u * L + nrm * Hh,
                            p + u * L - nrm * Hh, p - u * L - nrm * Hh])
            self._add(chan, slot)
            self._add(blk, lambda s: None)

        # traced paths, as they grow (or whole, for a still)
        self.trace_lines = {}
        for k, i in enumerate(self.traced):
            color = TRACE_COLORS[k % len(TRACE_COLORS)]
            line = ax.add_line(Line2D([], [], color=color, lw=TRACE_PT * sc, zorder=4.5,
                                      solid_joinstyle="round", solid_capstyle="round"))
            self.trace_lines[self.names[i]] = line
            path = P[:, i]

            def grow(s, line=line, path=path):
                seen = path if full_trace else path[:s + 1]
                line.set_data(seen[:, 0], seen[:, 1])
            self._add(line, grow)

        # drives
        arc = np.linspace(math.pi / 4, 7 * math.pi / 4, 25)
        for d, (kind, i, j, k) in enumerate(top.I):
            line = ax.add_line(Line2D([], [], color=DRIVE_COLOR, lw=1.7 * sc, zorder=5.0,
                                      solid_capstyle="round", solid_joinstyle="round"))
            sign = self._sign[d] if d < self._sign.shape[0] else np.zeros(S)
            if kind == 0:
                R = self.px(ARC_PT)

                def rotary(s, line=line, j=j, k=k, R=R, sign=sign):
                    c, q = P[s, j], P[s, k]
                    g = math.atan2(q[1] - c[1], q[0] - c[0])
                    if not np.isfinite(g):
                        line.set_visible(False)
                        return
                    a = arc + g
                    xy = c + R * np.stack([np.cos(a), np.sin(a)], axis=1)
                    head = R * 0.55
                    if sign[s] >= 0:  # counter-clockwise: the head at the arc's end
                        tip, back = xy[-1], xy[-3]
                    else:
                        tip, back = xy[0], xy[2]
                    hd = _arrow(back, tip, head)[2:]
                    out = np.concatenate([xy, hd])
                    line.set_data(out[:, 0], out[:, 1])
                    line.set_visible(True)
                self._add(line, rotary)
            else:
                L, off = self.px(ARROW_PT), self.px(ARC_PT + 3)

                def linear(s, line=line, kind=kind, i=i, j=j, k=k, L=L, off=off, sign=sign):
                    if kind == 1:  # on a slot: beside the carried point, along the slot
                        u = _unit(P[s, k] - P[s, i])
                        mid = P[s, j]
                        both = sign[s] == 0
                        u = u * (sign[s] or 1)
                    else:  # between two points: beside the middle, both ways
                        u = _unit(P[s, j] - P[s, i])
                        mid = (P[s, i] + P[s, j]) / 2
                        both = True
                    if not (np.isfinite(u).all() and np.isfinite(mid).all()):
                        line.set_visible(False)
                        return
                    nrm = np.array([-u[1], u[0]])
                    c = mid + nrm * off
                    xy = _arrow(c - u * L / 2, c + u * L / 2, L * 0.3, both=both)
                    line.set_data(xy[:, 0], xy[:, 1])
                    line.set_visible(True)
                self._add(line, linear)

        # points: joints as open circles, tracer points as dots
        joints = [i for i in range(n) if (top.kinds[i] == "joint")
                  or (top.kinds[i] == "ground" and i in on_moving)]
        dots = [i for i in range(n) if top.kinds[i] == "point" and i not in self.traced]
        if joints:
            line = ax.add_line(Line2D([], [], ls="none", marker="o", ms=JOINT_PT * sc,
                                      mfc="white", mec=INK, mew=1.2 * sc, zorder=6.0))
            self._add(line, lambda s, line=line: line.set_data(P[s, joints, 0],
                                                               P[s, joints, 1]))
        if dots:
            line = ax.add_line(Line2D([], [], ls="none", marker="o", ms=DOT_PT * sc,
                                      color=INK, zorder=6.5))
            self._add(line, lambda s, line=line: line.set_data(P[s, dots, 0], P[s, dots, 1]))
        for k, i in enumerate(self.traced):
            if top.kinds[i] != "point":
                continue  # a traced joint keeps its circle
            color = TRACE_COLORS[k % len(TRACE_COLORS)]
            line = ax.add_line(Line2D([], [], ls="none", marker="o", ms=(DOT_PT + 1) * sc,
                                      mfc=color, mec=INK, mew=0.9 * sc, zorder=6.5))
            self._add(line, lambda s, line=line, i=i: line.set_data(P[s, i:i + 1, 0],
                                                                    P[s, i:i + 1, 1]))

        # point names
        if self.labels:
            halo = [pe.withStroke(linewidth=2.5 * sc, foreground="white")]
            for i, name in enumerate(self.names):
                ann = ax.annotate(name, xy=tuple(self.P0[i]), xytext=(4 * sc, 4 * sc),
                                  textcoords="offset points", fontsize=LABEL_PT * ts,
                                  color=INK, zorder=7.0, path_effects=halo,
                                  annotation_clip=False)

                def label(s, ann=ann, i=i):
                    p = P[s, i]
                    ok = bool(np.isfinite(p).all())
                    ann.set_visible(ok)
                    if ok:
                        ann.xy = (float(p[0]), float(p[1]))
                self._add(ann, label)

        # the time, and the mechanism's name
        self.readout = ax.text(0.012, 0.985, "", transform=ax.transAxes, ha="left", va="top",
                               fontsize=READOUT_PT * ts, family="monospace", color=INK,
                               zorder=8.0)
        title = (self.result.metadata or {}).get("mechanism")
        if title:
            self.static.append(ax.text(0.988, 0.985, title, transform=ax.transAxes,
                                       ha="right", va="top", fontsize=READOUT_PT * ts,
                                       color=GROUND_GREY, zorder=8.0))

        self.glyphs = _GlyphText(ax, READOUT_PT * ts, self.dpi,
                                 (0.012 * self.size[0], 0.985 * self.size[1]), zorder=8.0)

        def readout(s):
            text = f"t = {self.times[s]:.{self._decimals}f} s"
            if not self.valid[s]:
                text += "  (not assembled)"
            color = INK if self.valid[s] else VERMILLION
            self.readout.set_text(text)
            self.readout.set_color(color)
            self.glyphs.set(text, color)
        self._add(self.readout, readout)
        self._add(self.glyphs.patch, lambda s: None)

    def _build_wheels(self, Circle, Line2D, Polygon) -> None:
        ax, P, top, sc = self.ax, self.P, self.top, self.scale
        phases = _gear_phases(top, self.P0)
        ring = set()
        for a, b, kind in top.pairs:
            if kind == 1:
                wa, wb = top.wheels[a], top.wheels[b]
                ring.add(a if wa.radius > wb.radius else b)
        spoke_angles = np.arange(3) * (2 * math.pi / 3)
        for k, w in enumerate(top.wheels):
            color = self._color.get(w.body, GROUND_GREY)
            col = w.column
            angle = self.angles[:, col] if col is not None and col < self.angles.shape[1] \
                else np.full(P.shape[0], np.nan)
            if w.body == 0:
                angle = np.zeros(P.shape[0])
            internal = k in ring
            module = w.module or (2 * w.radius / w.teeth if w.teeth else 0.0)
            teeth = w.teeth
            if teeth and 2 * math.pi * w.radius / self.upp / teeth < 3.5:
                teeth = None  # too small to see: a plain disc
            if internal:
                disc = None
            else:
                r_disc = w.radius - 1.25 * module if teeth else w.radius
                disc = ax.add_patch(Circle((0, 0), r_disc, facecolor=_rgba(color, 0.16),
                                           edgecolor=color if not teeth else "none",
                                           lw=1.5 * sc, zorder=1.5))
            outline = None
            if teeth:
                ang, rad = _gear_outline(teeth, w.radius, module, phases.get(k, 0.0), internal)
                outline = ax.add_line(Line2D([], [], color=color, lw=1.1 * sc, zorder=1.6,
                                             solid_joinstyle="miter"))
            rim = None
            if internal:
                r_rim = w.radius + (2.5 * module if teeth else 0.0)
                rim = ax.add_patch(Circle((0, 0), r_rim, fill=False, edgecolor=color,
                                          lw=2.0 * sc, zorder=1.6))
            spokes = ax.add_line(Line2D([], [], color=color, lw=1.6 * sc, zorder=1.6,
                                        solid_capstyle="round"))
            if internal:  # short ticks outside the ring's teeth
                r_in = w.radius + (1.25 * module if teeth else 0.0)
                r_out = r_in + self.px(6)
            else:
                r_in, r_out = 0.0, (w.radius - 1.25 * module if teeth else w.radius) * 0.92

            def wheel(s, w=w, disc=disc, outline=outline, rim=rim, spokes=spokes,
                      angle=angle, r_in=r_in, r_out=r_out,
                      ang=ang if teeth else None, rad=rad if teeth else None):
                c = P[s, w.center]
                ok = bool(np.isfinite(c).all())
                for a in (disc, outline, rim):
                    if a is not None:
                        a.set_visible(ok)
                if not ok:
                    spokes.set_visible(False)
                    return
                if disc is not None:
                    disc.set_center((float(c[0]), float(c[1])))
                if rim is not None:
                    rim.set_center((float(c[0]), float(c[1])))
                th = angle[s]
                if outline is not None:
                    t0 = th if np.isfinite(th) else 0.0
                    outline.set_data(c[0] + rad * np.cos(ang + t0), c[1] + rad * np.sin(ang + t0))
                if not np.isfinite(th):
                    spokes.set_visible(False)
                    return
                a = spoke_angles + th
                cs, sn = np.cos(a), np.sin(a)
                nan = np.full(3, np.nan)
                xs = np.stack([c[0] + r_in * cs, c[0] + r_out * cs, nan], axis=1).ravel()
                ys = np.stack([c[1] + r_in * sn, c[1] + r_out * sn, nan], axis=1).ravel()
                spokes.set_data(xs, ys)
                spokes.set_visible(True)
            first = disc or outline or rim or spokes
            self._add(first, wheel)
            for a in (disc, outline, rim, spokes):
                if a is not None and a is not first:
                    self._add(a, lambda s: None)

    # -- moving the artists

    def update(self, s: int) -> list:
        """Move every moving artist to sample ``s``; returns them (for FuncAnimation)."""
        s = int(s)
        for _, fn in self.dynamic:
            fn(s)
        return self._ordered

    def frames(self, indices, progress=None):
        """Yield each frame as an (H, W, 4) uint8 RGBA array (a view of the canvas's buffer,
        valid until the next frame): the background is drawn once, then only the moving
        artists, frame after frame (blitting on the Agg buffer)."""
        canvas, ax = self.canvas, self.ax
        for a in self._ordered:
            a.set_animated(True)
        self.glyphs.fast(True)  # the readout from cached glyphs, not a Text laid out anew
        self.readout.set_visible(False)
        try:
            self.update(indices[0])
            canvas.draw()
            background = canvas.copy_from_bbox(self.fig.bbox)
            total = len(indices)
            for k, s in enumerate(indices):
                canvas.restore_region(background)
                self.update(s)
                for a in self._ordered:
                    ax.draw_artist(a)
                yield np.asarray(canvas.buffer_rgba())
                if progress is not None:
                    progress((k + 1) / total)
        finally:
            for a in self._ordered:
                a.set_animated(False)
            self.glyphs.fast(False)
            self.readout.set_visible(True)

    def still(self, s: int):
        """The whole figure at sample ``s`` (every artist drawn normally)."""
        for a in self._ordered:
            a.set_animated(False)
        self.update(s)
        return self.fig


class _GlyphText:
    """A one-line text in pixels drawn as one path of cached glyph outlines (``TextPath``, one
    per character, made once): drawing it costs a tenth of laying out a ``Text`` every frame.
    Used by the frame loop only (its pixels are those of the Agg canvas); stills use the Text.
    ``anchor`` is the top left corner, in pixels from the bottom left."""

    def __init__(self, ax, size_pt: float, dpi: float, anchor, zorder: float):
        from matplotlib.font_manager import FontProperties
        from matplotlib.patches import PathPatch
        from matplotlib.path import Path
        from matplotlib.textpath import TextPath
        from matplotlib.transforms import IdentityTransform

        self._Path, self._TextPath = Path, TextPath
        self.prop = FontProperties(family="monospace")
        self.size = size_pt * dpi / 72.0
        one = TextPath((0, 0), "0", size=self.size, prop=self.prop).get_extents()
        two = TextPath((0, 0), "00", size=self.size, prop=self.prop).get_extents()
        self.advance = two.x1 - one.x1
        ascent = TextPath((0, 0), "0tl", size=self.size, prop=self.prop).get_extents().y1
        self.origin = np.array([anchor[0], anchor[1] - ascent * 1.12])
        self.cache: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self.text = None
        self.on = False
        self.patch = PathPatch(Path(np.zeros((1, 2))), transform=IdentityTransform(),
                               facecolor=INK, edgecolor="none", zorder=zorder, visible=False)
        ax.add_patch(self.patch)

    def _glyph(self, ch: str):
        got = self.cache.get(ch)
        if got is None:
            empty = (np.zeros((0, 2)), np.zeros(0, dtype=np.uint8))
            if ch.isspace():
                got = empty
            else:
                try:
                    path = self._TextPath((0, 0), ch, size=self.size, prop=self.prop)
                except (AttributeError, ValueError):  # a glyph with no outline
                    path = None
                if path is None or not len(path.vertices):
                    got = empty
                else:
                    codes = path.codes if path.codes is not None else \
                        np.full(len(path.vertices), self._Path.LINETO, dtype=np.uint8)
                    got = (np.asarray(path.vertices, float), np.asarray(codes, np.uint8))
            self.cache[ch] = got
        return got

    def fast(self, on: bool) -> None:
        self.on = on
        self.patch.set_visible(on)
        if on and self.text is not None:
            self._build(self.text)

    def set(self, text: str, color: str) -> None:
        self.patch.set_facecolor(color)
        if text != self.text:
            self.text = text
            if self.on:
                self._build(text)

    def _build(self, text: str) -> None:
        verts, codes = [], []
        for k, ch in enumerate(text):
            v, c = self._glyph(ch)
            if len(v):
                verts.append(v + self.origin + [k * self.advance, 0.0])
                codes.append(c)
        if verts:
            self.patch.set_path(self._Path(np.concatenate(verts), np.concatenate(codes)))


def _tint(color: str, amount: float) -> tuple[float, float, float]:
    """``color`` mixed with white (opaque): ``amount`` of the colour."""
    from matplotlib.colors import to_rgb

    return tuple(1 - amount * (1 - c) for c in to_rgb(color))


def _rgba(color: str, alpha: float) -> tuple[float, float, float, float]:
    from matplotlib.colors import to_rgb

    r, g, b = to_rgb(color)
    return (r, g, b, alpha)


# ---- writing files -----------------------------------------------------------------------------

class _Quantizer:
    """Map RGBA frames to one palette of 255 colours, exactly where a pixel's colour is in it
    and to the nearest entry otherwise, through a table over all 2^24 colours filled as
    colours are met (an animation has a few thousand; 255 marks a colour not met yet). The
    palette: the 128 most frequent colours of a few frames (the white ground, the flat fills,
    the lines' cores) exactly, the rest by median cut (the anti-aliased edges)."""

    UNSEEN = 255

    def __init__(self, samples: list[np.ndarray]):
        from PIL import Image

        strip = np.ascontiguousarray(np.concatenate([f[:, :, :3] for f in samples], axis=0))
        keys = self._keys(np.concatenate([f for f in samples], axis=0))
        values, first, counts = np.unique(keys.ravel(), return_index=True, return_counts=True)
        order = np.argsort(-counts, kind="stable")[:128]
        flat = strip.reshape(-1, 3)
        colors = [tuple(int(c) for c in flat[first[i]]) for i in order]
        if len(values) > len(colors):
            rest = self.UNSEEN - len(colors)
            cut = Image.fromarray(strip, "RGB").quantize(
                colors=rest, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
            pal = cut.getpalette()[:3 * rest]
            seen = set(colors)
            for i in range(0, len(pal) - 2, 3):
                c = (pal[i], pal[i + 1], pal[i + 2])
                if c not in seen:
                    seen.add(c)
                    colors.append(c)
        colors = colors[:self.UNSEEN]
        self.n = len(colors)
        colors = (colors + [colors[0]] * 256)[:256]
        self.colors = np.array(colors, float)
        self.palette = [c for rgb in colors for c in rgb]
        self.table = np.full(1 << 24, self.UNSEEN, np.uint8)  # colour key -> palette index
        rgba = np.zeros((self.n, 1, 4), np.uint8)
        rgba[:, 0, :3] = self.colors[:self.n]
        for i, key in enumerate(self._keys(rgba).ravel()):
            if self.table[key] == self.UNSEEN:
                self.table[key] = i

    _MASK = None

    @classmethod
    def _keys(cls, rgba: np.ndarray) -> np.ndarray:
        """Each pixel's colour as one integer below 2^24 (whatever the byte order)."""
        if cls._MASK is None:
            cls._MASK = np.array([255, 255, 255, 0], np.uint8).view(np.uint32)[0]
        key = np.ascontiguousarray(rgba).view(np.uint32)[..., 0] & cls._MASK
        if cls._MASK > 0xFFFFFF:  # big-endian: the colour is in the high bytes
            key >>= 8
        return key

    def __call__(self, rgba: np.ndarray):
        """The frame as a palette ("P") image."""
        from PIL import Image

        key = self._keys(rgba)
        index = self.table[key]
        missing = index == self.UNSEEN
        if missing.any():  # colours met for the first time: their nearest entries
            where = np.flatnonzero(missing.ravel())
            new, pick = np.unique(key.ravel()[where], return_index=True)
            rgb = rgba.reshape(-1, 4)[where[pick], :3].astype(float)
            d = ((rgb[:, None, :] - self.colors[None, :self.n, :]) ** 2).sum(axis=-1)
            self.table[new] = d.argmin(axis=1)
            index = self.table[key]
        image = Image.fromarray(index, "L")
        image.putpalette(self.palette)
        return image


def _gif_delays(frames: int, fps: float) -> list[int]:
    """Each frame's delay in hundredths of a second (GIF's unit), so that the average is
    exactly 1/fps: 30 fps is 3, 3, 4, 3, 3, 4, ... At least 2, since browsers show shorter
    delays as 10 (a GIF plays at most 50 frames per second)."""
    edges = [round(k * 100.0 / fps) for k in range(frames + 1)]
    return [max(2, b - a) for a, b in zip(edges, edges[1:])]


def _write_gif(scene: Scene, indices, path: Path, fps: float, loop: int, progress) -> None:
    """Stream the GIF frame by frame: one global palette (from the first, middle and last
    frames: the colours are few and flat), each frame cut to the box where it differs from the
    one before."""
    from PIL import GifImagePlugin

    probe = sorted({0, len(indices) // 2, len(indices) - 1})
    quantize = _Quantizer([f.copy() for f in scene.frames([indices[k] for k in probe])])
    delays = _gif_delays(len(indices), fps)
    info = {"optimize": False, "duration": delays[0] * 10}
    if loop == 0:
        info["loop"] = 0  # for ever
    elif loop > 1:
        info["loop"] = loop - 1  # the repeats after the first play
    W, H = scene.size

    def write(f) -> None:
        before = None
        report = (lambda x: progress(0.98 * x)) if progress else None
        for k, rgba in enumerate(scene.frames(indices, report)):
            im = quantize(rgba)
            now = np.asarray(im)
            if before is None:
                header, _ = GifImagePlugin.getheader(im, None, dict(info))
                f.write(b"".join(header))
                box = (0, 0, W, H)
            else:
                diff = now != before
                rows, cols = np.flatnonzero(diff.any(axis=1)), np.flatnonzero(diff.any(axis=0))
                box = (int(cols[0]), int(rows[0]), int(cols[-1]) + 1, int(rows[-1]) + 1) \
                    if rows.size else (0, 0, 1, 1)  # the same picture: one pixel, kept
            part = im if box == (0, 0, W, H) else im.crop(box)
            for chunk in GifImagePlugin.getdata(part, box[:2], duration=delays[k] * 10,
                                                disposal=1):
                f.write(chunk)
            before = now
        f.write(b";")

    atomic_write(path, write)
    if progress:
        progress(1.0)


def _write_mp4(scene: Scene, indices, path: Path, fps: float, progress) -> None:
    ffmpeg = find_ffmpeg()
    if ffmpeg is None:
        raise EncoderMissing("an MP4 needs ffmpeg, which is not installed")
    W, H = scene.size

    def encode(tmp: str) -> None:
        cmd = [ffmpeg, "-hide_banner", "-loglevel", "error", "-y", "-f", "rawvideo",
               "-pix_fmt", "rgba", "-s", f"{W}x{H}", "-r", f"{fps:g}", "-i", "-", "-an",
               "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2:color=white", "-c:v", "libx264",
               "-pix_fmt", "yuv420p", "-movflags", "+faststart", "-f", "mp4", tmp]
        with tempfile.TemporaryFile() as err:
            try:
                proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                        stderr=err)
            except OSError as exc:
                raise EncoderFailed(f"ffmpeg could not be started: {exc.strerror or exc}")
            broken = False
            try:
                for rgba in scene.frames(indices, progress):
                    try:
                        proc.stdin.write(memoryview(np.ascontiguousarray(rgba)).cast("B"))
                    except (BrokenPipeError, OSError):
                        broken = True
                        break
            finally:
                try:
                    proc.stdin.close()
                except OSError:
                    broken = True
                rc = proc.wait()
            if rc != 0 or broken:
                err.seek(0)
                said = err.read().decode("utf-8", "replace").strip().splitlines()
                raise EncoderFailed(f"ffmpeg could not encode the video (exit status {rc})",
                                    said[-1] if said else "")

    atomic_path(path, encode)


PLAYER_CSS = """\
.mechc-anim{font-family:system-ui,sans-serif;display:inline-block}
.mechc-anim img{display:block;border:1px solid #ddd}
.mechc-anim .mechc-controls{display:flex;align-items:center;gap:6px;margin-top:6px}
.mechc-anim button{min-width:2.4em}
.mechc-anim input[type=range]{flex:1}
.mechc-anim .mechc-time{font-family:monospace;min-width:10ch}
"""

PLAYER_JS = """\
(function(){
var id=%(id)s, frames=%(frames)s, times=%(times)s, fps=%(fps)s, loop=%(loop)s;
var root=document.getElementById(id), img=root.querySelector('img');
var play=root.querySelector('.mechc-play'), scrub=root.querySelector('.mechc-scrub');
var clock=root.querySelector('.mechc-time'), timer=null, k=0, plays=0;
function show(i){k=i;img.src='data:image/png;base64,'+frames[i];scrub.value=i;
  clock.textContent='t = '+times[i];}
function stop(){if(timer){clearInterval(timer);timer=null;}play.textContent='\\u25B6';
  play.title='play';}
function tick(){if(k+1<frames.length){show(k+1);return;}
  plays+=1; if(loop===0||plays<loop){show(0);}else{stop();}}
function start(){if(timer)return; if(k+1>=frames.length){show(0);plays=0;}
  timer=setInterval(tick,1000/fps);play.textContent='\\u23F8';play.title='pause';}
play.onclick=function(){if(timer){stop();}else{start();}};
scrub.oninput=function(){stop();show(parseInt(scrub.value,10));};
root.querySelector('.mechc-prev').onclick=function(){stop();
  show((k+frames.length-1)%%frames.length);};
root.querySelector('.mechc-next').onclick=function(){stop();show((k+1)%%frames.length);};
show(0); start();
})();
"""


def _player_html(pngs: list[bytes], times: list[str], fps: float, loop: int, size, title: str,
                 page: bool) -> str:
    """A self-contained player: the frames as base64 PNG images, play/pause, a scrubber."""
    ident = "mechc-" + uuid.uuid4().hex[:12]
    frames = [base64.b64encode(p).decode("ascii") for p in pngs]
    W, H = size
    body = (f'<div class="mechc-anim" id="{ident}">\n'
            f'<img width="{W}" height="{H}" alt="{_esc(title)}" '
            f'src="data:image/png;base64,{frames[0]}">\n'
            '<div class="mechc-controls">'
            '<button class="mechc-prev" title="previous frame">&#x23EE;</button>'
            '<button class="mechc-play" title="play">&#x25B6;</button>'
            '<button class="mechc-next" title="next frame">&#x23ED;</button>'
            f'<input class="mechc-scrub" type="range" min="0" max="{len(frames) - 1}" '
            'value="0" step="1" aria-label="frame">'
            f'<span class="mechc-time">t = {_esc(times[0])}</span></div>\n'
            f'<style>{PLAYER_CSS}</style>\n'
            '<script>\n' + PLAYER_JS % {"id": json.dumps(ident), "frames": json.dumps(frames),
                                        "times": json.dumps(times), "fps": f"{fps:g}",
                                        "loop": int(loop)} + '</script>\n</div>\n')
    if not page:
        return body
    return ('<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
            f'<title>{_esc(title)}</title>\n</head>\n<body>\n{body}</body>\n</html>\n')


def _esc(text: str) -> str:
    return (text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
            .replace('"', "&quot;"))


def _html(scene: Scene, indices, fps: float, loop: int, progress, page: bool = True) -> str:
    probe = sorted({0, len(indices) // 2, len(indices) - 1})
    quantize = _Quantizer([f.copy() for f in scene.frames([indices[k] for k in probe])])
    pngs = []
    report = (lambda f: progress(0.95 * f)) if progress else None
    for rgba in scene.frames(indices, report):
        im = quantize(rgba)
        buf = io.BytesIO()
        im.save(buf, format="PNG", compress_level=6)
        pngs.append(buf.getvalue())
    d = scene._decimals
    times = [f"{scene.times[s]:.{d}f} s" for s in indices]
    title = (scene.result.metadata or {}).get("mechanism") or "mechanism"
    return _player_html(pngs, times, fps, loop, scene.size, f"{title} (mechc)", page)


def write_animation(result, path, *, fps: float = DEFAULT_FPS, frames: int | None = None,
                    size=DEFAULT_SIZE, dpi: float = DEFAULT_DPI, loop: int = 0, trace=None,
                    labels: bool = False, progress=None, scene: Scene | None = None) -> dict:
    """Write ``path`` (.gif, .mp4 or .html) atomically; returns what was written (frames,
    size, fps). Raises :class:`EncoderMissing` for an MP4 without ffmpeg (before drawing)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in ANIMATION_FORMATS:
        raise ValueError(f"`{path}`: an animation is written as "
                         + ", ".join(ANIMATION_FORMATS) + f", not `{path.suffix or path.name}`")
    if not fps > 0:
        raise ValueError(f"fps must be positive, not {fps}")
    if loop < 0:
        raise ValueError(f"loop must be 0 (for ever) or a number of plays, not {loop}")
    if suffix == ".mp4" and find_ffmpeg() is None:
        raise EncoderMissing("an MP4 needs ffmpeg, which is not installed")
    indices = frame_indices(result.P.shape[0], frames)
    if scene is None:
        scene = Scene(result, size=size, dpi=dpi, trace=trace, labels=labels)
    if len(indices) > 1:
        scene.time_decimals(scene.times[indices[1]] - scene.times[indices[0]])
    if suffix == ".gif":
        _write_gif(scene, indices, path, fps, loop, progress)
    elif suffix == ".mp4":
        _write_mp4(scene, indices, path, fps, progress)
    else:
        text = _html(scene, indices, fps, loop, progress)
        atomic_write(path, lambda f: f.write(text.encode("utf-8")))
        if progress:
            progress(1.0)
    return {"path": path, "frames": len(indices), "size": scene.size, "fps": fps,
            "seconds": len(indices) / fps}


def write_still(result, path, t: float | None = None, *, size=DEFAULT_SIZE,
                dpi: float = DEFAULT_DPI, trace=None, labels: bool = False) -> dict:
    """Write one still (.png or .svg, atomically) at the sample nearest to ``t`` (default: the
    first), with the whole traced paths; returns what was written (sample, time, size)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in STILL_FORMATS:
        raise ValueError(f"`{path}`: a still is written as .png or .svg, "
                         f"not `{path.suffix or path.name}`")
    s = 0 if t is None else sample_at(result, t)
    scene = Scene(result, size=size, dpi=dpi, trace=trace, labels=labels, full_trace=True)
    fig = scene.still(s)
    atomic_write(path, lambda f: fig.savefig(f, format=suffix[1:], dpi=scene.dpi,
                                             facecolor="white"))
    return {"path": path, "sample": s, "time": float(scene.times[s]), "size": scene.size}


def plot(result, t: float | None = None, *, size=DEFAULT_SIZE, dpi: float = DEFAULT_DPI,
         trace=None, labels: bool = False, path=None):
    """A still of the mechanism at the sample nearest to ``t`` (default: the first), with the
    whole traced paths: a ``matplotlib.figure.Figure`` (also written to ``path``, .png or
    .svg, when given)."""
    if path is not None and Path(path).suffix.lower() not in STILL_FORMATS:
        raise ValueError(f"`{path}`: a still is written as .png or .svg")
    s = 0 if t is None else sample_at(result, t)
    scene = Scene(result, size=size, dpi=dpi, trace=trace, labels=labels, full_trace=True)
    fig = scene.still(s)
    if path is not None:
        fmt = Path(path).suffix.lower()[1:]
        atomic_write(path, lambda f: fig.savefig(f, format=fmt, dpi=scene.dpi,
                                                 facecolor="white"))
    fig.scene = scene
    return fig


_ANIMATION_CLASS = None


def _animation_class():
    """A FuncAnimation that a notebook shows as the player of the HTML output."""
    global _ANIMATION_CLASS
    if _ANIMATION_CLASS is None:
        from matplotlib.animation import FuncAnimation

        class MechcAnimation(FuncAnimation):
            """The animation of a mechanism: a ``matplotlib.animation.FuncAnimation`` (save it
            with ``save``, show it in a notebook), plus ``scene`` and the fast ``write``."""

            def write(self, path, progress=None) -> dict:
                """Write .gif, .mp4 or .html with mechc's renderer (faster than ``save``)."""
                o = self.mechc_options
                return write_animation(self.scene.result, path, fps=o["fps"],
                                       frames=o["frames"], loop=o["loop"], progress=progress,
                                       scene=self.scene)

            def to_mechc_html(self) -> str:
                """The player, as an HTML fragment."""
                o = self.mechc_options
                indices = frame_indices(self.scene.result.P.shape[0], o["frames"])
                return _html(self.scene, indices, o["fps"], o["loop"], None, page=False)

            def _repr_html_(self):
                import matplotlib as mpl

                if mpl.rcParams["animation.html"] in ("html5", "jshtml"):
                    return super()._repr_html_()
                return self.to_mechc_html()

        _ANIMATION_CLASS = MechcAnimation
    return _ANIMATION_CLASS


def animate(result, path=None, *, fps: float = DEFAULT_FPS, frames: int | None = None,
            size=DEFAULT_SIZE, dpi: float = DEFAULT_DPI, loop: int = 0, trace=None,
            labels: bool = False, progress=None):
    """The animation of ``result`` as a matplotlib ``FuncAnimation`` (a notebook shows it as a
    player); with ``path`` (.gif, .mp4 or .html) the file is written too."""
    indices = frame_indices(result.P.shape[0], frames)
    scene = Scene(result, size=size, dpi=dpi, trace=trace, labels=labels)
    if len(indices) > 1:
        scene.time_decimals(scene.times[indices[1]] - scene.times[indices[0]])
    if path is not None:
        write_animation(result, path, fps=fps, frames=frames, loop=loop, progress=progress,
                        scene=scene)
    cls = _animation_class()
    anim = cls(scene.fig, scene.update, frames=[int(s) for s in indices],
               init_func=lambda: scene.update(int(indices[0])), interval=1000.0 / fps,
               blit=True, repeat=loop == 0, cache_frame_data=False)
    anim.scene = scene
    anim.mechc_options = {"fps": fps, "frames": frames, "loop": loop}
    return anim
