"""Stills: one picture of a mechanism at one sample, as PNG or SVG, or as a Figure.

This module owns the still formats (`STILL_FORMATS`) and the two ways to make a still: at the
sample nearest to a time (the first by default), with the whole traced paths and every artist
drawn normally (not the frame loop's glyphs). `write_still` writes the file through
``atomic_write`` and says what it wrote; `plot` returns the ``matplotlib.figure.Figure`` (with
its ``scene``) and writes it too when given a path. Animations are in ``animation.py``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..files import atomic_write
from .figure import Scene, save_picture
from .scene import DEFAULT_DPI, DEFAULT_SIZE, ResultLike, sample_at

__all__ = ["STILL_FORMATS", "plot", "write_still"]

STILL_FORMATS = (".png", ".svg")


def write_still(result: ResultLike, path: str | Path, t: float | None = None, *,
                size: tuple[int, int] = DEFAULT_SIZE, dpi: float = DEFAULT_DPI,
                trace: Any = None, labels: Any = False, vectors: str | None = None,
                at: Any = None, vector_values: Any = None) -> dict[str, Any]:
    """Write one still (.png or .svg, atomically) at the sample nearest to ``t`` (default: the
    first), with the whole traced paths; returns what was written (sample, time, size)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in STILL_FORMATS:
        raise ValueError(f"`{path}`: a still is written as .png or .svg, "
                         f"not `{path.suffix or path.name}`")
    s = 0 if t is None else sample_at(result, t)
    scene = Scene(result, size=size, dpi=dpi, trace=trace, labels=labels, full_trace=True,
                  vectors=vectors, at=at, vector_values=vector_values, label_samples=[s])
    fig = scene.still(s)

    def write(f) -> None:  # (signals held; the same still writes the same bytes)
        save_picture(fig, f, suffix[1:], dpi=scene.dpi)

    atomic_write(path, write)
    return {"path": path, "sample": s, "time": float(scene.times[s]), "size": scene.size}


def plot(result: ResultLike, t: float | None = None, *, size: tuple[int, int] = DEFAULT_SIZE,
         dpi: float = DEFAULT_DPI, trace: Any = None, labels: Any = False,
         path: str | Path | None = None, vectors: str | None = None, at: Any = None,
         vector_values: Any = None) -> Any:
    """A still of the mechanism at the sample nearest to ``t`` (default: the first), with the
    whole traced paths: a ``matplotlib.figure.Figure`` (also written to ``path``, .png or
    .svg, when given)."""
    if path is not None and Path(path).suffix.lower() not in STILL_FORMATS:
        raise ValueError(f"`{path}`: a still is written as .png or .svg")
    s = 0 if t is None else sample_at(result, t)
    scene = Scene(result, size=size, dpi=dpi, trace=trace, labels=labels, full_trace=True,
                  vectors=vectors, at=at, vector_values=vector_values, label_samples=[s])
    fig = scene.still(s)
    if path is not None:
        fmt = Path(path).suffix.lower()[1:]

        def write(f) -> None:
            save_picture(fig, f, fmt, dpi=scene.dpi)

        atomic_write(path, write)
    fig.scene = scene
    return fig
