"""The figure of a mechanism: a matplotlib Figure on the Agg canvas, every artist made once.

This module owns :class:`Scene`, which adds to a :class:`~mechc.runtime.draw.scene.Layout`
the ``matplotlib.figure.Figure`` (on a ``FigureCanvasAgg``; pyplot is never imported, so this
works without a display and leaves the caller's backend alone), the order in which the
element modules add their artists (the ground, wheels, belts, links, slots, traces, drives,
points, arrows, labels, the readout), and the moving of those artists: :meth:`Scene.update` to
one sample, :meth:`Scene.frames` as the blitting loop on the Agg buffer (the background is
drawn once, then only the moving artists, frame after frame) and :meth:`Scene.still`. How each
element looks is in ``bodies.py``, ``wheels.py``, ``motion.py`` and ``text.py``; the files are
written by the writer modules. matplotlib is imported when a Scene is made.

Interruptions: Ctrl-C (SIGINT) and SIGTERM are held while matplotlib builds or draws (`held`)
and acted on as soon as it is done, between two frames, so that an interrupt never lands inside
matplotlib (where it left half-updated transforms behind: "Invalid affine transformation
matrix" from the next draw) and always unwinds the same way: the file is not written, its
temporary is removed, `mechc` exits 130 (143 for SIGTERM).
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Callable, Generator, Iterator
from typing import Any

import numpy as np

from .bodies import draw_ground, draw_links, draw_points, draw_slots
from .layout import Layout
from .motion import draw_drives, draw_traces
from .scene import DEFAULT_DPI, DEFAULT_SIZE, Indices, Progress, ResultLike
from .text import draw_labels, draw_readout
from .vectors import draw_vectors
from .wheels import draw_belts, draw_wheels

__all__ = ["Scene", "held", "save_picture"]

_HELD_SIGNALS = tuple(s for s in (getattr(signal, "SIGINT", None),
                                  getattr(signal, "SIGTERM", None)) if s is not None)


@contextlib.contextmanager
def held() -> Iterator[None]:
    """Hold SIGINT and SIGTERM for the duration (in the main thread; elsewhere nothing is
    held, as Python delivers signals to the main thread only), then act on the first that
    came, through the handler that was in place: Ctrl-C raises KeyboardInterrupt there, after
    the block, never inside it. Nested uses hold until the outermost ends."""
    if threading.current_thread() is not threading.main_thread() or _held_state["depth"]:
        yield  # (another thread, or inside an outer `held`, which acts on what comes)
        return
    came: list[int] = []
    previous: dict[int, Any] = {}
    for signum in _HELD_SIGNALS:
        before = signal.signal(signum, lambda n, f: came.append(n))
        previous[signum] = signal.SIG_DFL if before is None else before
    _held_state["depth"] = 1
    try:
        yield
    finally:
        _held_state["depth"] = 0
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        if came:
            _deliver(came[0], previous[came[0]])


_held_state = {"depth": 0}


def save_picture(fig: Any, f: Any, fmt: str, **kw: Any) -> None:
    """``fig.savefig`` to ``f`` as ``fmt`` (png, svg) with the same bytes for the same picture:
    no date or matplotlib version in the file, and an SVG's ids (random by default) salted
    with a constant. Signals are held while it writes (:func:`held`)."""
    import matplotlib

    metadata = {"Software": None} if fmt == "png" else {"Date": None, "Creator": None}
    with held(), matplotlib.rc_context({"svg.hashsalt": "mechc"}):
        fig.savefig(f, format=fmt, metadata=metadata, facecolor="white", **kw)


def _deliver(signum: int, handler: Any) -> None:
    """Act on a held signal as its handler would have."""
    if callable(handler):
        handler(signum, None)
    elif handler == signal.SIG_IGN:
        return
    elif signum == signal.SIGINT:
        raise KeyboardInterrupt
    else:  # the default action: end the process by that signal
        os.kill(os.getpid(), signum)


class Scene(Layout):
    """One figure of a mechanism with every artist created once; :meth:`update` moves them to a
    sample. ``fig`` is a ``matplotlib.figure.Figure`` on an Agg canvas (``canvas``), ``ax`` fills
    it, and data map to pixels with equal scale in x and y (:meth:`to_pixels`)."""

    def __init__(self, result: ResultLike, *, size: tuple[int, int] = DEFAULT_SIZE,
                 dpi: float = DEFAULT_DPI, trace: Any = None, labels: Any = False,
                 full_trace: bool = False, vectors: str | None = None, at: Any = None,
                 vector_values: np.ndarray | None = None, label_samples: Any = None):
        super().__init__(result, size=size, dpi=dpi, trace=trace, labels=labels,
                         vectors=vectors, at=at, vector_values=vector_values,
                         label_samples=label_samples)
        with held():
            self._make_figure(full_trace)

    def _make_figure(self, full_trace: bool) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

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
        ax, add, on_moving = self.ax, self._add, self.on_moving
        draw_ground(self, ax, add, self.ground, on_moving)
        #: each wheel's artists (`wheels.draw_wheels`)
        self.wheel_artists = draw_wheels(self, ax, add)
        draw_belts(self, ax, add)
        draw_links(self, ax, add)
        draw_slots(self, ax, add)
        self.trace_lines = draw_traces(self, ax, add, full_trace)
        self.drive_lines = draw_drives(self, ax, add)
        draw_points(self, ax, add, on_moving)
        #: the arrows' shafts and heads, and the caption's artists
        self.vector_artists = draw_vectors(self, ax, add) if self.vectors is not None else {}
        #: the labels' texts, in the order of ``label_names``
        self.label_texts = draw_labels(self, ax, add) if self.labels else []
        self.readout, self.glyphs = draw_readout(self, ax, add)

    # -- moving the artists

    def update(self, s: int) -> list:
        """Move every moving artist to sample ``s``; returns them (for FuncAnimation)."""
        s = int(s)
        for _, fn in self.dynamic:
            fn(s)
        return self._ordered

    def frames(self, indices: Indices,
               progress: Progress | None = None) -> Generator[np.ndarray, None, None]:
        """Yield each frame as an (H, W, 4) uint8 RGBA array (a view of the canvas's buffer,
        valid until the next frame): the background is drawn once, then only the moving
        artists, frame after frame (blitting on the Agg buffer)."""
        canvas, ax = self.canvas, self.ax
        try:
            with held():
                for a in self._ordered:
                    a.set_animated(True)
                self.glyphs.fast(True)  # the readout from cached glyphs, not a Text laid out
                self.readout.set_visible(False)
                self.update(indices[0])
                canvas.draw()
                background = canvas.copy_from_bbox(self.fig.bbox)
            total = len(indices)
            for k, s in enumerate(indices):
                with held():  # (an interrupt waits for the frame: never inside matplotlib)
                    canvas.restore_region(background)
                    self.update(s)
                    for a in self._ordered:
                        ax.draw_artist(a)
                    frame = np.asarray(canvas.buffer_rgba())
                yield frame
                if progress is not None:
                    progress((k + 1) / total)
        finally:
            with held():
                for a in self._ordered:
                    a.set_animated(False)
                self.glyphs.fast(False)
                self.readout.set_visible(True)

    def still(self, s: int):
        """The whole figure at sample ``s`` (every artist drawn normally)."""
        with held():
            for a in self._ordered:
                a.set_animated(False)
            self.update(s)
        return self.fig
