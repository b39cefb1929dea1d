"""The picture's geometry, before any artist: what is drawn where, in which colour, at what scale.

This module owns :class:`Layout`: the samples and the topology of a Result, the traced points,
the scale of lines and text, the sketch pose, the parts of the drawing every element shares
(the ground pivots, the links' outlines, the rotary drives standing on a pivot), each body's
colour (`style.body_colors`: one hue per part use) and each trace's (its body's, darker), the
drives' directions, the velocity or acceleration arrows (`VectorPlan`: which points, one scale
for the whole run, the caption's reference value), the labels (which names, where each box
goes: ``placement.py``) and the fixed limits: every mark drawn, with the pixels it reaches
beyond its point, fitted in the picture with equal room left and right and above and below
(``framing.py``). :class:`~mechc.runtime.draw.figure.Scene` draws it. No matplotlib here but
the measuring of the labels' text (lazily).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .framing import Extent, each, extent, fit, view
from .placement import place
from .scene import DEFAULT_DPI, DEFAULT_SIZE, ResultLike, TooLargeToDraw, convex_hull, topology
from .style import (
    ARC_PT,
    ARROW_PT,
    BAR_PT,
    BLOCK_H_PT,
    BLOCK_L_PT,
    CHANNEL_PT,
    DOT_PT,
    JOINT_PT,
    LABEL_PT,
    LINK_LABEL_PT,
    MARGIN_PX,
    OUTLINE_PT,
    PIVOT_PT,
    READOUT_PT,
    TRACE_COLORS,
    TRACE_DARKEN,
    VECTOR_FRACTION,
    VECTOR_HEAD_PT,
    VECTOR_PT,
    body_colors,
    shade,
)

__all__ = ["LABEL_MODES", "Layout", "VectorPlan", "label_mode", "nice_value"]

#: what ``labels`` may be: the names of points, of links (and wheels), or both
LABEL_MODES = ("points", "links", "all")
#: the angles of a rotary drive's arc on a ground pivot: over the top, clear of the pivot
PIVOT_ARC = (math.radians(-35.0), math.radians(215.0))


def label_mode(labels: Any) -> frozenset[str]:
    """``labels`` (False/None, True, "points", "links" or "all") as the set of what is named."""
    if labels is None or labels is False:
        return frozenset()
    if labels is True:
        return frozenset({"points"})
    if isinstance(labels, str) and labels.strip().lower() in LABEL_MODES:
        mode = labels.strip().lower()
        return frozenset({"points", "links"}) if mode == "all" else frozenset({mode})
    raise ValueError(f"labels must be True, False, or one of {', '.join(LABEL_MODES)}, "
                     f"not {labels!r}")


def nice_value(x: float) -> float:
    """The largest of 1, 2, 5 × 10^k that is at most ``x`` (> 0)."""
    e = math.floor(math.log10(x))
    for m in (5.0, 2.0, 1.0):
        v = m * 10.0 ** e
        if v <= x * (1 + 1e-12):
            return v
    return 10.0 ** e


@dataclass(frozen=True)
class VectorPlan:
    """The arrows of ``kind`` "v" (velocity) or "a" (acceleration): ``values`` (samples,
    points, 2) in the length unit per s (per s²), drawn at ``points``, ``gain`` data units of
    arrow per unit of value (the same for every frame: the largest value of the run, ``peak``,
    is VECTOR_FRACTION of the mechanism's extent), and the caption's reference arrow
    ``reference`` (a round value) in ``unit``."""

    kind: str
    values: np.ndarray
    points: tuple[int, ...]
    gain: float
    peak: float
    reference: float
    unit: str


class Layout:
    """The geometry of one picture of a mechanism, before any artist: the samples, the
    topology, the traced points, the scale of lines and text, the sketch pose ``P0``, the fixed
    limits (``xlim``, ``ylim``, ``upp`` data units per pixel, equal in x and y), each body's
    colour and each trace's, each drive's direction, the arrows and the labels'
    places. :class:`~mechc.runtime.draw.figure.Scene` draws it."""

    def __init__(self, result: ResultLike, *, size: tuple[int, int] = DEFAULT_SIZE,
                 dpi: float = DEFAULT_DPI, trace: Any = None, labels: Any = False,
                 vectors: str | None = None, at: Any = None,
                 vector_values: np.ndarray | None = None,
                 label_samples: Any = None):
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
        angles = np.asarray(result.wheel_angles, float)
        self.angles = angles.reshape(S, angles.size // S if S else 0)
        self.top = topology(result)
        self.names = tuple(result.point_names)
        self.traced = self._points(trace, self.top.traced, "trace")
        self.label_mode = label_mode(labels)
        self.labels = bool(self.label_mode)
        # lines and marks grow and shrink with the picture, text less so (it must stay legible)
        self.scale = min(max(min(W, H) / 480.0, 0.6), 2.5)
        self.text_scale = min(max(min(W, H) / 480.0, 0.85), 2.5)
        # the sketch pose: the first sample that assembled (rigid shapes are the same at all)
        ok = np.flatnonzero(self.valid & np.isfinite(self.P).all(axis=(1, 2)))
        self.P0 = self.P[ok[0]] if ok.size else np.zeros((n, 2))
        self._parts()
        #: each moving body's colour: one hue per part use, shades within it
        names = [b[0] for b in self.top.bodies[1:]]
        self.colors: dict[int, str] = dict(enumerate(body_colors(names), start=1))
        #: each traced point's colour: a darker shade of its body's
        self.trace_colors = self._trace_colors()
        #: (drives, samples): the direction each drive moves
        self.signs = self._drive_signs()
        self.vectors = self._vectors(vectors, at, vector_values)
        self.upp = 1.0
        self._limits([])
        self.label_names: list[str] = []
        self._label_cache: dict[int, np.ndarray] = {}
        if self.labels:
            self._plan_labels(label_samples)
        self.time_decimals(self.times[1] - self.times[0] if S > 1 else 1.0)

    # -- sizes and coordinates

    def pt(self, points: float) -> float:
        """A size in points (of the reference picture) as pixels."""
        return points * self.scale * self.dpi / 72.0

    def px(self, points: float) -> float:
        """A size in points as data units."""
        return self.pt(points) * self.upp

    def to_pixels(self, xy) -> np.ndarray:
        """Data coordinates → pixel coordinates of the picture (x right, y down from the top)."""
        xy = np.asarray(xy, float)
        out = np.empty_like(xy)
        out[..., 0] = (xy[..., 0] - self.xlim[0]) / self.upp
        out[..., 1] = (self.ylim[1] - xy[..., 1]) / self.upp
        return out

    # -- what is drawn

    def _points(self, names, default: tuple[int, ...], what: str) -> tuple[int, ...]:
        if names is None:
            return default
        if isinstance(names, str):
            names = [t for t in names.replace(" ", "").split(",") if t]
        out: list[int] = []
        for name in names:
            if name not in self.names:
                raise KeyError(f"no point `{name}` to {what}; the points are "
                               + ", ".join(self.names))
            i = self.names.index(name)
            if i not in out:
                out.append(i)
        return tuple(out)

    def _parts(self) -> None:
        """The shared parts: which points move, the ground pivots, each link's outline (a bar
        between two points or a polygon, its convex hull), the drives on a pivot."""
        top, n = self.top, self.P.shape[1]
        on_moving: set[int] = set()
        for b, (_, _, pts) in enumerate(top.bodies):
            if b:
                on_moving.update(pts)
        for w in top.wheels:
            if w.body:
                on_moving.add(w.center)
        self.on_moving = on_moving
        self.ground = [i for i in range(n) if top.kinds[i] == "ground"]
        self.pivots = [i for i in self.ground if i in on_moving]
        wheel_bodies = {w.body for w in top.wheels}
        channels = {frozenset((int(r[0]), int(r[2]))) for r in top.S}
        #: (body, points of the bar or the polygon, is a polygon, is drawn as a slot's channel)
        self.links: list[tuple[int, list[int], bool, bool]] = []
        for b, (_, kind, members) in enumerate(top.bodies):
            if b == 0 or kind == "ground" or (kind == "wheel" and b in wheel_bodies):
                continue
            own = [int(p) for p in members]
            if len(own) < 2:
                continue
            hull = [own[i] for i in convex_hull(self.P0[own])] if len(own) > 2 else own
            if len(hull) <= 2:
                ends = hull if len(hull) == 2 else own[:2]
                self.links.append((b, ends, False, len(own) == 2 and frozenset(own) in channels))
            else:
                self.links.append((b, hull, True, False))
        pivots = set(self.pivots)
        #: the rotary drives whose joint is a ground pivot: their arc goes over the top
        self.pivot_drives = {d for d, (kind, _, j, _) in enumerate(top.I)
                             if kind == 0 and int(j) in pivots}

    def _trace_colors(self) -> list[str]:
        """A traced point on a moving body: a darker shade of that body's colour (a second
        trace on the same body darker still); on none, the trace palette."""
        out: list[str] = []
        used: dict[int, int] = {}
        spare = 0
        for i in self.traced:
            body = next((b for b, (_, _, pts) in enumerate(self.top.bodies)
                         if b and i in pts), None)
            if body is None:
                out.append(TRACE_COLORS[spare % len(TRACE_COLORS)])
                spare += 1
                continue
            k = used.get(body, 0)
            used[body] = k + 1
            out.append(shade(self.colors[body], min(TRACE_DARKEN + 0.2 * k, 0.8)))
        return out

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

    def _vectors(self, vectors, at, values) -> VectorPlan | None:
        if vectors is None:
            return None
        kind = {"v": "v", "velocity": "v", "a": "a", "acceleration": "a"}.get(
            str(vectors).strip().lower())
        if kind is None:
            raise ValueError(f"vectors must be 'v' (velocity) or 'a' (acceleration), "
                             f"not {vectors!r}")
        word = "velocities" if kind == "v" else "accelerations"
        if values is None:
            values = getattr(self.result, "V" if kind == "v" else "A", None)
        if values is None:
            raise ValueError(f"the result has no {word}: simulate with derivatives=True, or "
                             "pass the array as vector_values")
        arr = np.asarray(values, float)
        if arr.shape != self.P.shape:
            raise ValueError(f"the {word} must be one 2-vector per sample and point, "
                             f"{self.P.shape}, not {arr.shape}")
        moving = tuple(i for i in range(self.P.shape[1]) if self.top.kinds[i] != "ground")
        pts = self._points(at, self.traced or moving, "draw an arrow at")
        mags = np.hypot(arr[self.valid][:, list(pts), 0], arr[self.valid][:, list(pts), 1]) \
            if pts else np.zeros(0)
        mags = mags[np.isfinite(mags)]
        peak = float(mags.max()) if mags.size else 0.0
        xy = self.P[self.valid].reshape(-1, 2)
        xy = xy[np.isfinite(xy).all(axis=1)]
        with np.errstate(over="ignore", invalid="ignore"):
            span = float(np.max(xy.max(axis=0) - xy.min(axis=0))) if xy.size else 0.0
        if not (math.isfinite(span) and span > 0):
            span = 1.0
        ok = math.isfinite(peak) and peak > 0
        gain = VECTOR_FRACTION * span / peak if ok else 0.0
        length = (self.result.metadata or {}).get("length_unit") or "units"
        unit = f"{length}/s" if kind == "v" else f"{length}/s²"
        return VectorPlan(kind, arr, pts, gain, peak, nice_value(peak) if ok else 0.0, unit)

    # -- the fixed limits

    def _extents(self, teeth_visible) -> list[Extent]:
        """Everything drawn, as positions with the pixels their marks reach beyond them."""
        pt, top = self.pt, self.top
        P = self.P[self.valid]
        n = P.shape[1]
        out: list[Extent | None] = []
        joint = pt(JOINT_PT / 2 + 0.6) + 1.0  # a joint's circle and its edge, anti-aliased
        mark = max(joint, pt(BAR_PT / 2 + OUTLINE_PT) + 1.0)  # ... or a bar's rounded end
        ground = set(self.ground)
        out.append(extent(P[:, [i for i in range(n) if i not in ground]], mark))
        h = pt(PIVOT_PT)
        out.append(extent(self.P0[self.pivots], (h + 1, 1.45 * h + 1, h + 1, joint)))
        out.append(extent(self.P0[[i for i in self.ground if i not in self.pivots]],
                                  pt(DOT_PT * 0.4) + 1.0))
        ring = {a if top.wheels[a].radius > top.wheels[b].radius else b
                for a, b, kind in top.pairs if kind == 1}
        for k, w in enumerate(top.wheels):
            c = P[:, w.center]
            module = w.module or (2 * w.radius / w.teeth if w.teeth else 0.0)
            teeth = bool(w.teeth) and teeth_visible(w)
            if k in ring:  # the rim, and the ticks outside it that turn with the ring
                r, pad = w.radius + (2.5 * module if teeth else 0.0), pt(1.3) + 1.0
                out += self._tick_extents(w, c, w.radius + (1.25 * module if teeth else 0.0),
                                          3 if teeth else 4)
            else:
                r, pad = w.radius + (module if teeth else 0.0), pt(1.3) + 1.0
            out += [extent(c - r, pad), extent(c + r, pad)]
        lw = pt(1.7 / 2) + 1.0
        R = pt(ARC_PT)
        for d, (kind, i, j, k) in enumerate(top.I):
            if kind == 0:
                if d in self.pivot_drives:
                    out.append(extent(P[:, j], (R + lw, 0.0, R + lw, R + lw)))
                else:
                    out.append(extent(P[:, j], 1.25 * R + lw))
            else:
                out.append(self._linear_drive_extent(int(kind), int(i), int(j), int(k), lw))
        hw = pt(CHANNEL_PT)
        L, Hh = pt(BLOCK_L_PT) / 2, pt(BLOCK_H_PT) / 2
        edge = pt(1.8 / 2) + 1.0
        for f, c, t, _ in top.S:
            body = next((b for b, (_, _, pts) in enumerate(top.bodies)
                         if f in pts and t in pts), 0)
            u = _directions(P[:, t] - P[:, f])
            nrm = np.stack([-u[:, 1], u[:, 0]], axis=1)
            across = [1.0, -1.0]
            if body == 0:  # the hatch on the rail's lower side, as bodies.py draws it
                down = np.where((nrm[:, 1] > 0) | ((nrm[:, 1] == 0) & (nrm[:, 0] < 0)),
                                -1.0, 1.0)[:, None]
                across += [1.9]
                nrm_h = nrm * down
            for end, sign in ((f, -1.0), (t, 1.0)):
                offs = [sign * u * hw + nrm * a * hw for a in across[:2]]
                if body == 0:
                    offs.append(sign * u * hw + nrm_h * 1.9 * hw)
                out.append(_offset_extent(P[:, end], np.stack(offs, axis=1), edge))
            offs = [u * a * L + nrm * b * Hh for a in (1, -1) for b in (1, -1)]
            out.append(_offset_extent(P[:, c], np.stack(offs, axis=1),
                                      pt(OUTLINE_PT) / 2 + 1.0))
        if self.vectors is not None and self.vectors.gain > 0:
            v = self.vectors
            tips = P[:, list(v.points)] + v.gain * v.values[self.valid][:, list(v.points)]
            out.append(extent(tips, pt(VECTOR_HEAD_PT) * 0.6 + pt(VECTOR_PT) + 1.0))
        return [e for e in out if e is not None]

    def _tick_extents(self, w, c: np.ndarray, r_in: float,
                      count: int) -> list[Extent | None]:
        """A ring's ticks: ``count`` of them from ``r_in`` out by 6 points, at its angle."""
        if not w.body:
            theta = np.zeros(c.shape[0])
        elif w.column is not None and w.column < self.angles.shape[1]:
            theta = self.angles[self.valid][:, w.column]
        else:
            return []
        out = []
        for k in range(count):
            a = theta + 2 * math.pi * k / count
            d = np.stack([np.cos(a), np.sin(a)], axis=1)
            out.append(_offset_extent(c + r_in * d, (self.pt(6.0) * d)[:, None, :],
                                      self.pt(0.8) + 1.0))
        return out

    def _linear_drive_extent(self, kind: int, i: int, j: int, k: int,
                             lw: float) -> Extent | None:
        """A linear drive's arrow: beside the carried point (or the middle of two points),
        offset and long by pixels along the slot's (or the points') direction."""
        P = self.P[self.valid]
        if kind == 1:
            mid, u = P[:, j], _directions(P[:, k] - P[:, i])
        else:
            mid, u = (P[:, i] + P[:, j]) / 2, _directions(P[:, j] - P[:, i])
        nrm = np.stack([-u[:, 1], u[:, 0]], axis=1)
        L, off = self.pt(ARROW_PT), self.pt(ARC_PT + 3)
        offs = [nrm * off + u * along * L + nrm * across * L  # the shaft's ends and barbs
                for along, across in ((-0.5, 0.0), (0.5, 0.0), (0.2, 0.135), (0.2, -0.135),
                                      (-0.2, 0.135), (-0.2, -0.135))]
        return _offset_extent(mid, np.stack(offs, axis=1), lw)

    def _limits(self, extra: list[Extent]) -> None:
        """Fixed limits that hold every mark (and ``extra``), equal scale, equal room on
        opposite sides: twice, the second time knowing which gears show their teeth."""
        W, H = self.size
        margin = MARGIN_PX * self.scale * self.dpi / 100.0
        band = READOUT_PT * 2.0 * self.text_scale * self.dpi / 72.0  # the readout's row
        margins = (margin, margin + band)  # (the same row free below: the arrows' caption)
        upp = None
        for _ in range(2):
            def visible(w, upp=upp):
                return upp is None or 2 * math.pi * w.radius / upp / w.teeth >= 3.5
            ext = self._extents(visible) + extra
            if not ext:
                ext = [extent(np.array([[-1.0, -1.0], [1.0, 1.0]]))]  # type: ignore[list-item]
            with np.errstate(over="ignore", invalid="ignore"):
                lo = np.min([e.lo.min(axis=0) for e in ext], axis=0)
                hi = np.max([e.hi.max(axis=0) for e in ext], axis=0)
                span = hi - lo
            if not np.isfinite(span).all():
                raise TooLargeToDraw(f"the mechanism spans more than "
                                     f"{np.finfo(float).max:.3g} length units, which cannot "
                                     "be drawn")
            if span.max() <= 0:
                ext.append(extent(np.array([lo - 1, hi + 1])))  # type: ignore[arg-type]
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                upp = fit(ext, (W, H), margins)
                fits = math.isfinite(upp) and upp > 0
                if fits:
                    self.xlim, self.ylim = view(ext, upp, (W, H))
                    # matplotlib works in pixels of the whole figure: that too must stay finite
                    fits = bool(np.isfinite([*self.xlim, *self.ylim, W * upp * 16]).all())
            if not fits:
                raise TooLargeToDraw(f"the mechanism spans {float(span.max()):.3g} length "
                                     "units near coordinates of "
                                     f"{float(np.abs(np.concatenate([lo, hi])).max()):.3g}, "
                                     "too large to be drawn in double precision")
            self.upp = upp

    # -- the labels

    def _label_specs(self) -> None:
        """Each label's name, anchor (samples, 2) and font size, points first."""
        names, anchors, sizes, centred = [], [], [], []
        if "points" in self.label_mode:
            for i, name in enumerate(self.names):
                names.append(name)
                anchors.append(self.P[:, i])
                sizes.append(LABEL_PT)
                centred.append(False)
        if "links" in self.label_mode:
            for b, pts, polygon, _ in self.links:
                names.append(self.top.bodies[b][0])
                xy = self.P[:, pts]
                anchors.append(xy.mean(axis=1) if polygon else (xy[:, 0] + xy[:, -1]) / 2)
                sizes.append(LINK_LABEL_PT)
                centred.append(polygon)
            for w in self.top.wheels:
                if w.body:
                    names.append(w.name)
                    anchors.append(self.P[:, w.center] + [0.0, w.radius * 0.5])
                    sizes.append(LINK_LABEL_PT)
                    centred.append(True)
        self.label_names = names
        self.label_font = [s * self.text_scale for s in sizes]  # points
        self._label_anchors = np.stack(anchors, axis=1) if anchors else \
            np.zeros((self.P.shape[0], 0, 2))
        self._label_centred = np.array(centred, bool)
        self._label_boxes = np.array([text_box(n, f, self.dpi, self.scale)
                                      for n, f in zip(names, self.label_font, strict=True)],
                                     float).reshape(-1, 2)

    def _plan_labels(self, samples) -> None:
        """Place the labels at ``samples`` (default: every sample, or 2,000 of them), and fit
        the limits to hold them (the scale changes with them, and where they go with it)."""
        self._label_specs()
        S = self.P.shape[0]
        if samples is None:
            samples = np.arange(S) if S <= 2000 else np.unique(
                np.linspace(0, S - 1, 2000).round().astype(np.int64))
        samples = np.unique(np.asarray(samples, np.int64).reshape(-1))
        samples = samples[(samples >= 0) & (samples < S)]
        # the scale with the labels, from a few of the samples (placed, framed, twice), then
        # every sample placed at that scale and framed once more
        few = samples[np.unique(np.linspace(0, len(samples) - 1, min(len(samples), 24))
                                .round().astype(np.int64))] if len(samples) else samples
        for chosen in (few, few, samples):
            offsets = self._place(chosen)
            keep = self.valid[chosen]
            lo = offsets[keep]
            box = self._label_boxes[None, :, :]
            pads = np.concatenate([-lo, lo + box], axis=-1) if lo.size else np.zeros((0, 4))
            ext = each(self._label_anchors[chosen][keep].reshape(-1, 2), pads.reshape(-1, 4))
            self._limits([ext] if ext is not None else [])
        self._label_cache = {int(s): offsets[k] for k, s in enumerate(samples)}

    def _place(self, samples: np.ndarray) -> np.ndarray:
        """(len(samples), labels, 2): each label box's lower left corner from its anchor, in
        pixels, at the current scale."""
        pt, upp = self.pt, self.upp
        P = self.P[samples] / upp  # pixels, y up (only differences matter)
        segs, thick = [], []
        for _, pts, polygon, channel in self.links:
            ends = list(zip(pts, pts[1:] + pts[:1], strict=True)) if polygon else \
                [(pts[0], pts[-1])]
            for a, b in ends:
                segs.append(np.concatenate([P[:, a], P[:, b]], axis=1))
                thick.append(pt(CHANNEL_PT) if channel else
                             pt(1.1) if polygon else pt(BAR_PT / 2 + OUTLINE_PT))
        for f, _, t, _ in self.top.S:
            segs.append(np.concatenate([P[:, f], P[:, t]], axis=1))
            thick.append(pt(CHANNEL_PT))
        seg = np.stack(segs, axis=1) if segs else np.zeros((len(samples), 0, 4))
        dots, radius = [], []
        ground = set(self.ground)
        for i in range(P.shape[1]):
            if i in self.pivots:
                dots.append(P[:, i] - [0.0, 0.75 * pt(PIVOT_PT)])
                radius.append(pt(PIVOT_PT))
            elif i not in ground or i in self.on_moving:
                dots.append(P[:, i])
                radius.append(pt(JOINT_PT / 2 + 0.6))
        for d, (kind, _, j, _) in enumerate(self.top.I):
            if kind == 0:
                dots.append(P[:, j] + ([0.0, 0.3 * pt(ARC_PT)] if d in self.pivot_drives
                                       else [0.0, 0.0]))
                radius.append(pt(ARC_PT) * 1.1)
        dot = np.stack(dots, axis=1) if dots else np.zeros((len(samples), 0, 2))
        gaps = np.array([pt(JOINT_PT / 2 + 0.6) + 2.0] * len(self.label_names))
        return place(self._label_anchors[samples] / upp, self._label_boxes, gaps,
                               self._label_centred, seg, np.array(thick), dot,
                               np.array(radius))

    def label_offsets(self, s: int) -> np.ndarray:
        """(labels, 2): each label box's lower left corner from its anchor at sample ``s``,
        in pixels (placed now if ``s`` was not among the samples planned)."""
        got = self._label_cache.get(int(s))
        if got is None:
            got = self._place(np.array([int(s)]))[0]
            self._label_cache[int(s)] = got
        return got

    def label_anchor(self, s: int) -> np.ndarray:
        """(labels, 2): the labels' anchors at sample ``s``, in data units."""
        return self._label_anchors[int(s)]

    def time_decimals(self, step: float) -> None:
        """Show the time with enough decimals that frames ``step`` s apart read differently."""
        step = abs(float(step)) or 1.0
        d = max(1, math.ceil(-math.log10(step) - 1e-9))
        while d < 6 and abs(round(step, d) - step) > 0.15 * step:  # 0.25 s apart: 2 decimals
            d += 1
        self._decimals = int(min(6, d))


def _directions(d: np.ndarray) -> np.ndarray:
    """The unit vectors of (S, 2) differences (NaN where a difference is zero or NaN)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return d / np.hypot(d[:, 0], d[:, 1])[:, None]


def _offset_extent(anchor: np.ndarray, offsets: np.ndarray,
                   extra: float) -> Extent | None:
    """Marks at pixel ``offsets`` (S, K, 2) from ``anchor`` (S, 2), ``extra`` pixels wide."""
    pads = np.stack([-offsets[..., 0].min(axis=1), -offsets[..., 1].min(axis=1),
                     offsets[..., 0].max(axis=1), offsets[..., 1].max(axis=1)], axis=1)
    return each(anchor, pads + extra)


def text_box(text: str, size_pt: float, dpi: float, scale: float) -> tuple[float, float]:
    """The pixels (width, height) of a label as matplotlib lays it out (the height of a line,
    as for "lp"), with its white halo."""
    from matplotlib.font_manager import FontProperties
    from matplotlib.textpath import TextToPath

    prop = FontProperties(size=size_pt)
    t2p = TextToPath()
    w, _, _ = t2p.get_text_width_height_descent(text or " ", prop, ismath=False)
    _, h, _ = t2p.get_text_width_height_descent("lp", prop, ismath=False)
    halo = 2.5 * scale / 2
    return ((w + 2 * halo) * dpi / 72.0 + 1.0, (h + 2 * halo) * dpi / 72.0 + 1.0)
