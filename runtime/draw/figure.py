"""The figure of a mechanism: a matplotlib Figure on the Agg canvas, every artist made once.

This module owns :class:`Scene`, which adds to a :class:`~mechc.runtime.draw.scene.Layout`
the ``matplotlib.figure.Figure`` (on a ``FigureCanvasAgg``; pyplot is never imported, so this
works without a display and leaves the caller's backend alone), the order in which the
element modules add their artists, and the moving of those artists: :meth:`Scene.update` to
one sample, :meth:`Scene.frames` as the blitting loop on the Agg buffer (the background is
drawn once, then only the moving artists, frame after frame) and :meth:`Scene.still`. How each
element looks is in ``bodies.py``, ``wheels.py``, ``motion.py`` and ``text.py``; the files are
written by the writer modules. matplotlib is imported when a Scene is made.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from .bodies import draw_ground, draw_links, draw_points, draw_slots
from .motion import draw_drives, draw_traces
from .scene import DEFAULT_DPI, DEFAULT_SIZE, Indices, Layout, Progress, ResultLike
from .text import draw_labels, draw_readout
from .wheels import draw_belts, draw_wheels

__all__ = ["Scene"]


class Scene(Layout):
    """One figure of a mechanism with every artist created once; :meth:`update` moves them to a
    sample. ``fig`` is a ``matplotlib.figure.Figure`` on an Agg canvas (``canvas``), ``ax`` fills
    it, and data map to pixels with equal scale in x and y (:meth:`to_pixels`)."""

    def __init__(self, result: ResultLike, *, size: tuple[int, int] = DEFAULT_SIZE,
                 dpi: float = DEFAULT_DPI, trace: Any = None, labels: bool = False,
                 full_trace: bool = False):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        super().__init__(result, size=size, dpi=dpi, trace=trace, labels=labels)
        W, H = self.size
        fig = Figure(figsize=((W + 1e-3) / self.dpi, (H + 1e-3) / self.dpi), dpi=self.dpi,
                     facecolor="white")
        self.canvas = FigureCanvasAgg(fig)
        self.fig = fig
        ax = fig.add_axes((0, 0, 1, 1))
        ax.set_axis_off()
        self.ax = ax
        ax.set_xlim(*self.xlim)
        ax.set_ylim(*self.ylim)
        self.dynamic: list[tuple[Any, Callable[[int], object]]] = []  # (artist, update(sample))
        self.static: list[Any] = []
        self._build(full_trace)
        self._ordered = sorted((a for a, _ in self.dynamic), key=lambda a: a.get_zorder())

    def _add(self, artist, update: Callable[[int], object] | None = None):
        if update is None:
            self.static.append(artist)
        else:
            self.dynamic.append((artist, update))
        return artist

    def _build(self, full_trace: bool) -> None:
        """Every element's artists, in drawing order (ties in z-order are drawn as added)."""
        ax, top, add = self.ax, self.top, self._add
        n = self.P.shape[1]
        on_moving: set[int] = set()
        for b, (_, _, pts) in enumerate(top.bodies):
            if b:
                on_moving.update(pts)
        for w in top.wheels:
            if w.body:
                on_moving.add(w.center)
        ground = [i for i in range(n) if top.kinds[i] == "ground"]

        draw_ground(self, ax, add, ground, on_moving)
        draw_wheels(self, ax, add)
        draw_belts(self, ax, add)
        draw_links(self, ax, add)
        draw_slots(self, ax, add)
        self.trace_lines = draw_traces(self, ax, add, full_trace)
        draw_drives(self, ax, add)
        draw_points(self, ax, add, on_moving)
        if self.labels:
            draw_labels(self, ax, add)
        self.readout, self.glyphs = draw_readout(self, ax, add)

    # -- moving the artists

    def update(self, s: int) -> list:
        """Move every moving artist to sample ``s``; returns them (for FuncAnimation)."""
        s = int(s)
        for _, fn in self.dynamic:
            fn(s)
        return self._ordered

    def frames(self, indices: Indices,
               progress: Progress | None = None) -> Iterator[np.ndarray]:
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
