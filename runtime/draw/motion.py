"""How the motion is marked: the traced paths and the drive arrows.

This module owns the artists that show what moves and what moves it: each traced point's path
as a line in its trace's colour (its body's, darker) (growing with the frames, or whole in a
still), and each drive as an arrow in the drive colour that turns with its direction of motion:
an arc arrow around the joint for a rotary drive (over the top of a ground pivot, clear of its
symbol; elsewhere open towards the driven link), a straight arrow beside the carried point
along the slot for a drive on a slot, a double arrow beside the middle of a drive between two
points. The arrow shapes are in ``scene.py``; the artists are added through ``add(artist,
update)`` as in ``bodies.py``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .layout import PIVOT_ARC, Layout
from .scene import Add, arrow, unit
from .style import ARC_PT, ARROW_PT, DRIVE_COLOR, TRACE_PT

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.lines import Line2D

__all__ = ["draw_drives", "draw_traces"]

def draw_traces(scene: Layout, ax: Axes, add: Add, full_trace: bool) -> dict[str, Line2D]:
    """The traced paths, as they grow (or whole, for a still); returns each point's line."""
    from matplotlib.lines import Line2D

    P, sc = scene.P, scene.scale
    # traced paths, as they grow (or whole, for a still)
    trace_lines: dict[str, Line2D] = {}
    for k, i in enumerate(scene.traced):
        color = scene.trace_colors[k]
        line = ax.add_line(Line2D([], [], color=color, lw=TRACE_PT * sc, zorder=4.5,
                                  solid_joinstyle="round", solid_capstyle="round"))
        trace_lines[scene.names[i]] = line
        path = P[:, i]

        def grow(s, line=line, path=path):
            seen = path if full_trace else path[:s + 1]
            line.set_data(seen[:, 0], seen[:, 1])
        add(line, grow)
    return trace_lines


def draw_drives(scene: Layout, ax: Axes, add: Add) -> list[Line2D]:
    """The drive arrows, moving with the drives and pointing the way they move; returns each
    drive's line."""
    from matplotlib.lines import Line2D

    P, top, sc = scene.P, scene.top, scene.scale
    S = P.shape[0]
    # drives
    lines: list[Line2D] = []
    arc = np.linspace(math.pi / 4, 7 * math.pi / 4, 25)
    over = np.linspace(PIVOT_ARC[0], PIVOT_ARC[1], 29)
    for d, (kind, i, j, k) in enumerate(top.I):
        line = ax.add_line(Line2D([], [], color=DRIVE_COLOR, lw=1.7 * sc, zorder=5.0,
                                  solid_capstyle="round", solid_joinstyle="round"))
        lines.append(line)
        sign = scene.signs[d] if d < scene.signs.shape[0] else np.zeros(S)
        if kind == 0:
            R = scene.px(ARC_PT)
            on_pivot = d in scene.pivot_drives

            def rotary(s, line=line, j=j, k=k, R=R, sign=sign, on_pivot=on_pivot):
                c, q = P[s, j], P[s, k]
                g = math.atan2(q[1] - c[1], q[0] - c[0])
                if not (np.isfinite(g) and np.isfinite(c).all()):
                    line.set_visible(False)
                    return
                # on a ground pivot the arc stands still over the top, clear of the pivot's
                # triangle and hatching; elsewhere it turns with the driven link, open to it
                a = over if on_pivot else arc + g
                xy = c + R * np.stack([np.cos(a), np.sin(a)], axis=1)
                head = R * 0.55
                if sign[s] >= 0:  # counter-clockwise: the head at the arc's end
                    tip, back = xy[-1], xy[-3]
                else:
                    tip, back = xy[0], xy[2]
                hd = arrow(back, tip, head)[2:]
                out = np.concatenate([xy, hd])
                line.set_data(out[:, 0], out[:, 1])
                line.set_visible(True)
            add(line, rotary)
        else:
            L, off = scene.px(ARROW_PT), scene.px(ARC_PT + 3)

            def linear(s, line=line, kind=kind, i=i, j=j, k=k, L=L, off=off, sign=sign):
                if kind == 1:  # on a slot: beside the carried point, along the slot
                    u = unit(P[s, k] - P[s, i])
                    mid = P[s, j]
                    both = sign[s] == 0
                    u = u * (sign[s] or 1)
                else:  # between two points: beside the middle, both ways
                    u = unit(P[s, j] - P[s, i])
                    mid = (P[s, i] + P[s, j]) / 2
                    both = True
                if not (np.isfinite(u).all() and np.isfinite(mid).all()):
                    line.set_visible(False)
                    return
                nrm = np.array([-u[1], u[0]])
                c = mid + nrm * off
                xy = arrow(c - u * L / 2, c + u * L / 2, L * 0.3, both=both)
                line.set_data(xy[:, 0], xy[:, 1])
                line.set_visible(True)
            add(line, linear)
    return lines
