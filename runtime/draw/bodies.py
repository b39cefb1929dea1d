"""How the bodies are drawn: ground pivots, links, slots with their blocks, joints and points.

This module owns the artists of the rigid parts: a ground pivot as a hatched base under a
triangle (a ground point that nothing moving uses, as a grey dot); a two-point link (or one
whose points are all on a line) as a rounded bar with an outline, a larger link as a
translucent polygon over its convex hull; a slot or prismatic joint as a channel along its from
-> to points with the block on the carried point (a rail on the ground is hatched on one side);
joints as open circles and tracer points as dots (a traced one in its trace's colour). Each
function adds its artists to the figure through ``add(artist, update)``: ``update(sample)``
moves a moving artist, and an artist added without one is drawn once in the background. Wheels
and belts are in ``wheels.py``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .layout import Layout
from .scene import Add, unit
from .style import (
    BAR_PT,
    BLOCK_FACE,
    BLOCK_H_PT,
    BLOCK_L_PT,
    CHANNEL_PT,
    DOT_PT,
    GROUND_GREY,
    INK,
    JOINT_PT,
    OUTLINE_PT,
    PIVOT_PT,
    RAIL_FACE,
    rgba,
    tint,
)

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = ["draw_ground", "draw_links", "draw_points", "draw_slots"]

def draw_ground(scene: Layout, ax: Axes, add: Add, ground: list[int],
                on_moving: set[int]) -> None:
    """The ground pivots (static): hatched under a triangle where a moving body turns."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Polygon

    sc = scene.scale
    # ground pivots: a hatched base under a triangle (static)
    h = scene.px(PIVOT_PT)
    for i in ground:
        x, y = scene.P0[i]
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
            add(tri)
            add(base)
        else:
            add(ax.add_line(Line2D([x], [y], ls="none", marker="o", ms=DOT_PT * 0.8 * sc,
                                   color=GROUND_GREY, zorder=1.0)))


def draw_links(scene: Layout, ax: Axes, add: Add) -> None:
    """The links, moving: bars and translucent polygons."""
    from matplotlib import patheffects as pe
    from matplotlib.lines import Line2D
    from matplotlib.patches import Polygon

    P, sc = scene.P, scene.scale
    # links: bars (two points, or all on one line) and translucent polygons; a two-point
    # link that is exactly a slot's from -> to is drawn as the slot's channel instead
    for b, pts, polygon, channel in scene.links:
        if channel:
            continue
        color = scene.colors[b]
        if not polygon:
            line = ax.add_line(Line2D([], [], color=color, lw=BAR_PT * sc,
                                      solid_capstyle="round", zorder=3.0,
                                      path_effects=[pe.Stroke(linewidth=(BAR_PT + 2 *
                                                                         OUTLINE_PT) * sc,
                                                              foreground=INK),
                                                    pe.Normal()]))

            def bar(s, line=line, ends=pts):
                xy = P[s, ends]
                line.set_data(xy[:, 0], xy[:, 1])
            add(line, bar)
        else:
            poly = ax.add_patch(Polygon(scene.P0[pts], closed=True,
                                        facecolor=rgba(color, 0.32), edgecolor=color,
                                        lw=2.2 * sc, joinstyle="round", zorder=2.0))

            def polygon_at(s, poly=poly, hull=pts):
                xy = P[s, hull]
                ok = bool(np.isfinite(xy).all())
                poly.set_visible(ok)
                if ok:
                    poly.set_xy(xy)
            add(poly, polygon_at)


def draw_slots(scene: Layout, ax: Axes, add: Add) -> None:
    """The slots and prismatic joints, moving: the channel and the block."""
    from matplotlib.patches import Polygon

    P, top, sc = scene.P, scene.top, scene.scale
    # slots and prismatic joints: a channel along from -> to, and the block
    for row in top.S:
        f, c, t, block = (int(v) for v in row)
        body = next((b for b, (_, _, pts) in enumerate(top.bodies)
                     if f in pts and t in pts and b != block), 0)
        edge = GROUND_GREY if body == 0 else scene.colors.get(body, INK)
        face = RAIL_FACE if body == 0 else tint(edge, 0.22)
        hw = scene.px(CHANNEL_PT)
        chan = ax.add_patch(Polygon(np.zeros((4, 2)), closed=True, facecolor=face,
                                    edgecolor=edge, lw=1.8 * sc, joinstyle="round",
                                    zorder=2.8))
        if body == 0:  # a rail on the ground: hatched on one side (static)
            a, b = scene.P0[f], scene.P0[t]
            u = unit(b - a)
            nrm = np.array([-u[1], u[0]])
            if nrm[1] > 0 or (nrm[1] == 0 and nrm[0] < 0):
                nrm = -nrm  # hatch below (or right of) the rail
            quad = [a - u * hw + nrm * hw, b + u * hw + nrm * hw,
                    b + u * hw + nrm * 1.9 * hw, a - u * hw + nrm * 1.9 * hw]
            hatch = ax.add_patch(Polygon(quad, closed=True, fill=False, hatch="////",
                                         edgecolor=GROUND_GREY, lw=0, zorder=1.0))
            add(hatch)
        bface = scene.colors.get(block, BLOCK_FACE) if block >= 0 else BLOCK_FACE
        blk = ax.add_patch(Polygon(np.zeros((4, 2)), closed=True, facecolor=bface,
                                   edgecolor=INK, lw=OUTLINE_PT * sc, zorder=4.0))
        L, Hh = scene.px(BLOCK_L_PT) / 2, scene.px(BLOCK_H_PT) / 2

        def slot(s, chan=chan, blk=blk, f=f, c=c, t=t, hw=hw, L=L, Hh=Hh):
            a, b, p = P[s, f], P[s, t], P[s, c]
            u = unit(b - a)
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
        add(chan, slot)
        add(blk, lambda s: None)


def draw_points(scene: Layout, ax: Axes, add: Add, on_moving: set[int]) -> None:
    """The joints (open circles) and the points (dots; a traced point in its trace's colour)."""
    from matplotlib.lines import Line2D

    P, top, sc = scene.P, scene.top, scene.scale
    n = P.shape[1]
    # points: joints as open circles, tracer points as dots
    joints = [i for i in range(n) if (top.kinds[i] == "joint")
              or (top.kinds[i] == "ground" and i in on_moving)]
    dots = [i for i in range(n) if top.kinds[i] == "point" and i not in scene.traced]
    if joints:
        line = ax.add_line(Line2D([], [], ls="none", marker="o", ms=JOINT_PT * sc,
                                  mfc="white", mec=INK, mew=1.2 * sc, zorder=6.0))
        add(line, lambda s, line=line: line.set_data(P[s, joints, 0], P[s, joints, 1]))
    if dots:
        line = ax.add_line(Line2D([], [], ls="none", marker="o", ms=DOT_PT * sc,
                                  color=INK, zorder=6.5))
        add(line, lambda s, line=line: line.set_data(P[s, dots, 0], P[s, dots, 1]))
    for k, i in enumerate(scene.traced):
        if top.kinds[i] != "point":
            continue  # a traced joint keeps its circle
        color = scene.trace_colors[k]
        line = ax.add_line(Line2D([], [], ls="none", marker="o", ms=(DOT_PT + 1) * sc,
                                  mfc=color, mec=INK, mew=0.9 * sc, zorder=6.5))
        add(line, lambda s, line=line, i=i: line.set_data(P[s, i:i + 1, 0],
                                                          P[s, i:i + 1, 1]))
