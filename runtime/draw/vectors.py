"""How velocities and accelerations are drawn: an arrow at each chosen point, and a caption.

This module owns the artists of `Layout.vectors` (a ``VectorPlan``): at every frame, an arrow
from each chosen point along its velocity (or acceleration), as long as the value times the
plan's gain, which is the same for the whole run (the largest value of the run is a fixed
fraction of the mechanism's extent, so arrows compare across frames); and the caption bottom
left, in the row the layout keeps free below the drawing as it keeps one above for the time:
"velocity", a reference arrow, and its value in the mechanism's units per second ("= 200
mm/s"). The arrays are the Result's ``V`` or ``A`` or those passed to the drawing; nothing
here computes a derivative. Added through ``add(artist, update)`` as in ``bodies.py``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .layout import Layout, text_box
from .scene import Add
from .style import INK, READOUT_PT, VECTOR_COLORS, VECTOR_HEAD_PT, VECTOR_PT

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = ["arrow_shapes", "draw_vectors"]

WORDS = {"v": "velocity", "a": "acceleration"}


def arrow_shapes(tails: np.ndarray, vecs: np.ndarray, head: float):
    """Shafts (a NaN-separated polyline, (3k, 2)) and filled heads (k triangles, (k, 3, 2)) of
    arrows from ``tails`` (k, 2) along ``vecs`` (k, 2), heads ``head`` long (shorter arrows get
    a head as long as themselves). Arrows of zero or non-finite length are left out."""
    length = np.hypot(vecs[:, 0], vecs[:, 1])
    keep = np.isfinite(length) & np.isfinite(tails).all(axis=1) & (length > 0)
    tails, vecs, length = tails[keep], vecs[keep], length[keep]
    if not len(tails):
        return np.zeros((0, 2)), np.zeros((0, 3, 2))
    u = vecs / length[:, None]
    nrm = np.stack([-u[:, 1], u[:, 0]], axis=1)
    h = np.minimum(head, length)[:, None]
    tips = tails + vecs
    base = tips - u * h
    nan = np.full_like(tails, np.nan)
    shafts = np.stack([tails, base + u * h * 0.2, nan], axis=1).reshape(-1, 2)
    heads = np.stack([tips, base + nrm * h * 0.42, base - nrm * h * 0.42], axis=1)
    return shafts, heads


def draw_vectors(scene: Layout, ax: Axes, add: Add) -> dict[str, Any]:
    """The arrows, moving, and their caption (static); returns the artists: ``shafts`` (a
    line), ``heads`` (a path), ``caption`` (the texts and the reference arrow)."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import PathPatch
    from matplotlib.path import Path

    plan = scene.vectors
    assert plan is not None
    color = VECTOR_COLORS[plan.kind]
    sc = scene.scale
    shafts = ax.add_line(Line2D([], [], color=color, lw=VECTOR_PT * sc, zorder=5.8,
                                solid_capstyle="butt"))
    heads = ax.add_patch(PathPatch(Path(np.zeros((1, 2))), facecolor=color,
                                   edgecolor="none", zorder=5.8))
    pts = list(plan.points)
    head = scene.px(VECTOR_HEAD_PT)
    codes1 = [Path.MOVETO, Path.LINETO, Path.LINETO, Path.CLOSEPOLY]

    def arrows(s):
        if not scene.valid[s] or plan.gain <= 0 or not pts:
            shafts.set_visible(False)
            heads.set_visible(False)
            return
        line, tri = arrow_shapes(scene.P[s, pts], plan.values[s, pts] * plan.gain, head)
        shafts.set_data(line[:, 0], line[:, 1])
        shafts.set_visible(bool(len(line)))
        if len(tri):
            verts = np.concatenate([tri, tri[:, :1]], axis=1).reshape(-1, 2)
            heads.set_path(Path(verts, codes1 * len(tri)))
        heads.set_visible(bool(len(tri)))
    add(shafts, arrows)
    add(heads, lambda s: None)
    return {"shafts": shafts, "heads": heads, "caption": _caption(scene, ax, add, color)}


def _caption(scene: Layout, ax: Axes, add: Add, color: str) -> list[Any]:
    """Bottom left: "velocity ⟶ = 200 mm/s", the arrow as long as 200 mm/s is drawn."""
    from matplotlib.patches import Polygon

    plan = scene.vectors
    assert plan is not None
    W, H = scene.size
    fs = READOUT_PT * scene.text_scale
    word = WORDS[plan.kind]
    x = 0.012 * W
    y = 0.015 * H
    upp = scene.upp

    def data(px: float, py: float) -> tuple[float, float]:
        return scene.xlim[0] + px * upp, scene.ylim[0] + py * upp

    tx, ty = data(x, y)
    made = [add(ax.text(tx, ty, word, ha="left", va="bottom", fontsize=fs, color=INK,
                        zorder=8.0))]
    w, h = text_box(word, fs, scene.dpi, 0.0)
    x += w + 6.0
    if plan.gain <= 0:
        tx, ty = data(x, y)
        made.append(add(ax.text(tx, ty, f"0 {plan.unit} everywhere", ha="left",
                                va="bottom", fontsize=fs, color=INK, zorder=8.0)))
        return made
    length = plan.gain * plan.reference / upp  # pixels
    mid = y + h * 0.42
    hd = min(scene.pt(VECTOR_HEAD_PT), length)
    shaft = [data(x, mid - VECTOR_PT * scene.scale * scene.dpi / 144),
             data(x + length - hd, mid - VECTOR_PT * scene.scale * scene.dpi / 144),
             data(x + length - hd, mid - hd * 0.42), data(x + length, mid),
             data(x + length - hd, mid + hd * 0.42),
             data(x + length - hd, mid + VECTOR_PT * scene.scale * scene.dpi / 144),
             data(x, mid + VECTOR_PT * scene.scale * scene.dpi / 144)]
    made.append(add(ax.add_patch(Polygon(shaft, closed=True, facecolor=color,
                                         edgecolor="none", zorder=8.0))))
    tx, ty = data(x + length + 6.0, y)
    made.append(add(ax.text(tx, ty, f"= {plan.reference:g} {plan.unit}", ha="left",
                            va="bottom", fontsize=fs, color=INK, zorder=8.0)))
    return made
