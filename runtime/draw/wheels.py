"""How wheels, gears and belts are drawn.

This module owns the artists of the rolling parts: a wheel given a radius only as a roller (a
translucent disc with a thick tyre and four spokes that turn with its angle); a gear (a wheel
with ``teeth``, when the teeth are large enough to see) as a ring of teeth phased so that
meshing gears interlock, with three spokes; a ring gear (the larger wheel of an internal pair)
as a rim with its teeth inside and short ticks outside; a belt as its two tangent lines (the
outer ones for an open belt, the inner ones for a crossed belt), hidden where the wheels are
too close for them. The tooth phases and outlines are computed in ``scene.py``; the artists are
added through ``add(artist, update)`` as in ``bodies.py``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from .layout import Layout
from .scene import Add, gear_outline, gear_phases
from .style import GROUND_GREY, INK, rgba, shade

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = ["draw_belts", "draw_wheels"]

def draw_wheels(scene: Layout, ax: Axes, add: Add) -> list[dict[str, Any]]:
    """The wheels and gears, moving: disc or ring, teeth, spokes; returns each wheel's
    artists (``disc``, ``outline`` (the teeth), ``rim``, ``spokes``; None where it has none)."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle

    P, top, sc = scene.P, scene.top, scene.scale
    phases = gear_phases(top, scene.P0)
    ring: set[int] = set()
    for a, b, kind in top.pairs:
        if kind == 1:
            wa, wb = top.wheels[a], top.wheels[b]
            ring.add(a if wa.radius > wb.radius else b)
    made: list[dict[str, Any]] = []
    for k, w in enumerate(top.wheels):
        color = scene.colors.get(w.body, GROUND_GREY)
        col = w.column
        angle = scene.angles[:, col] if col is not None and col < scene.angles.shape[1] \
            else np.full(P.shape[0], np.nan)
        if w.body == 0:
            angle = np.zeros(P.shape[0])
        internal = k in ring
        module = w.module or (2 * w.radius / w.teeth if w.teeth else 0.0)
        teeth = w.teeth
        if teeth and 2 * math.pi * w.radius / scene.upp / teeth < 3.5:
            teeth = None  # too small to see: a plain disc
        # a gear: three spokes inside its teeth; a roller (a wheel with a radius only): a
        # tyre (a thick rim, darker) and four spokes, so that its turning shows
        spoke_angles = np.arange(3 if teeth else 4) * (2 * math.pi / (3 if teeth else 4))
        if internal:
            disc = None
        else:
            r_disc = w.radius - 1.25 * module if teeth else w.radius
            disc = ax.add_patch(Circle((0, 0), r_disc, facecolor=rgba(color, 0.16),
                                       edgecolor=shade(color, 0.2) if not teeth else "none",
                                       lw=(1.5 if teeth else 2.6) * sc, zorder=1.5))
        outline = None
        if teeth:
            ang, rad = gear_outline(teeth, w.radius, module, phases.get(k, 0.0), internal)
            outline = ax.add_line(Line2D([], [], color=color, lw=1.1 * sc, zorder=1.6,
                                         solid_joinstyle="miter"))
        rim = None
        if internal:
            r_rim = w.radius + (2.5 * module if teeth else 0.0)
            rim = ax.add_patch(Circle((0, 0), r_rim, fill=False,
                                      edgecolor=color if teeth else shade(color, 0.2),
                                      lw=(2.0 if teeth else 2.6) * sc, zorder=1.6))
        spokes = ax.add_line(Line2D([], [], color=color, lw=1.6 * sc, zorder=1.6,
                                    solid_capstyle="round"))
        if internal:  # short ticks outside the ring's teeth
            r_in = w.radius + (1.25 * module if teeth else 0.0)
            r_out = r_in + scene.px(6)
        else:
            r_in, r_out = 0.0, (w.radius - 1.25 * module if teeth else w.radius) * 0.92

        def wheel(s, w=w, disc=disc, outline=outline, rim=rim, spokes=spokes,
                  angle=angle, r_in=r_in, r_out=r_out, spoke_angles=spoke_angles,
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
            nan = np.full(len(a), np.nan)
            xs = np.stack([c[0] + r_in * cs, c[0] + r_out * cs, nan], axis=1).ravel()
            ys = np.stack([c[1] + r_in * sn, c[1] + r_out * sn, nan], axis=1).ravel()
            spokes.set_data(xs, ys)
            spokes.set_visible(True)
        first = disc or outline or rim or spokes
        add(first, wheel)
        for artist in (disc, outline, rim, spokes):
            if artist is not None and artist is not first:
                add(artist, lambda s: None)
        made.append({"disc": disc, "outline": outline, "rim": rim, "spokes": spokes})
    return made


def draw_belts(scene: Layout, ax: Axes, add: Add) -> None:
    """The belts, moving: the two tangent lines between their wheels."""
    from matplotlib.lines import Line2D

    P, top, sc = scene.P, scene.top, scene.scale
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
        add(line, belt)
