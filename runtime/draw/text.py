"""How text is drawn: the point names, the time readout and the mechanism's name.

This module owns the text artists: each point's or link's name beside it on request (with a
white halo, where ``layout.py`` placed it),
the readout top left (``t = 0.250 s``, in the error colour with "(not assembled)" where a
sample did not assemble) and the mechanism's name top right. The readout is a matplotlib
``Text`` in stills; in the frame loop it is drawn by :class:`GlyphText`, one path of cached
glyph outlines, which costs a tenth of laying out a ``Text`` every frame.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .layout import Layout
from .scene import Add
from .style import GROUND_GREY, INK, READOUT_PT, VERMILLION

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.text import Text

__all__ = ["GlyphText", "draw_labels", "draw_readout"]

def draw_labels(scene: Layout, ax: Axes, add: Add) -> list[Any]:
    """Each point's (or link's) name beside it, moving with it, where the layout placed its
    box (clear of the links, the joints and the other names); hidden where it did not
    assemble, and where the layout found no place clear of the other names."""
    from matplotlib import patheffects as pe

    sc = scene.scale
    halo = [pe.withStroke(linewidth=2.5 * sc, foreground="white")]
    to_pt = 72.0 / scene.dpi
    pad = 2.5 * sc / 2 * scene.dpi / 72.0 + 0.5  # the halo's half width, in pixels
    anns = []
    for k, name in enumerate(scene.label_names):
        anns.append(ax.annotate(name, xy=(0.0, 0.0), xytext=(0.0, 0.0),
                                textcoords="offset points", fontsize=scene.label_font[k],
                                ha="left", va="bottom", color=INK, zorder=7.0,
                                path_effects=halo, annotation_clip=False))

    def labels(s):
        xy = scene.label_anchor(s)
        off = scene.label_offsets(s)
        for k, ann in enumerate(anns):
            p = xy[k]
            ok = (bool(np.isfinite(p).all()) and bool(np.isfinite(off[k]).all())
                  and bool(scene.valid[s]))
            ann.set_visible(ok)
            if ok:
                ann.xy = (float(p[0]), float(p[1]))
                ann.set_position(((off[k, 0] + pad) * to_pt, (off[k, 1] + pad) * to_pt))
    if anns:
        add(anns[0], labels)
        for ann in anns[1:]:
            add(ann, lambda s: None)
    return anns


def draw_readout(scene: Layout, ax: Axes, add: Add) -> tuple[Text, GlyphText]:
    """The time (as a Text and as glyphs for the frame loop) and the mechanism's name."""
    ts = scene.text_scale
    readout = ax.text(0.012, 0.985, "", transform=ax.transAxes, ha="left", va="top",
                      fontsize=READOUT_PT * ts, family="monospace", color=INK, zorder=8.0)
    title = (scene.result.metadata or {}).get("mechanism")
    if title:
        add(ax.text(0.988, 0.985, title, transform=ax.transAxes, ha="right", va="top",
                    fontsize=READOUT_PT * ts, color=GROUND_GREY, zorder=8.0))

    glyphs = GlyphText(ax, READOUT_PT * ts, scene.dpi,
                       (0.012 * scene.size[0], 0.985 * scene.size[1]), zorder=8.0)

    def update(s):
        text = f"t = {scene.times[s]:.{scene._decimals}f} s"
        if not scene.valid[s]:
            text += "  (not assembled)"
        color = INK if scene.valid[s] else VERMILLION
        readout.set_text(text)
        readout.set_color(color)
        glyphs.set(text, color)
    add(readout, update)
    add(glyphs.patch, lambda s: None)
    return readout, glyphs


class GlyphText:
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
        self.text: str | None = None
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
