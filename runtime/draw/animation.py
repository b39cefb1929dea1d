"""Animations: `write_animation` (GIF, MP4 or HTML by the file's suffix) and `animate`.

This module owns what an animation is as a whole: the formats (`ANIMATION_FORMATS`), the
checks of the options before anything is drawn (the suffix, ``fps``, ``loop``, and ffmpeg for
an MP4, so that a missing encoder costs nothing), the choice of frames (by default the
simulated time played at the fps: ``scene.default_frames``) and the readout's decimals for
their spacing, the hand-off to the writer of the format (``gif.py``, ``mp4.py``,
``player.py``) and the matplotlib ``FuncAnimation`` that `animate` returns (``MechcAnimation``:
a notebook shows it as the HTML player, and its ``write`` uses mechc's fast writers). Stills are
in ``still.py``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .figure import Scene
from .gif import write_gif
from .mp4 import EncoderMissing, find_ffmpeg, write_mp4
from .player import render_html, write_html
from .scene import (
    DEFAULT_DPI,
    DEFAULT_FPS,
    DEFAULT_SIZE,
    MIN_FPS,
    Progress,
    ResultLike,
    default_frames,
    frame_indices,
)

__all__ = ["ANIMATION_FORMATS", "animate", "write_animation"]

ANIMATION_FORMATS = (".gif", ".mp4", ".html")


def write_animation(result: ResultLike, path: str | Path, *, fps: float = DEFAULT_FPS,
                    frames: int | None = None, size: tuple[int, int] = DEFAULT_SIZE,
                    dpi: float = DEFAULT_DPI, loop: int = 0, trace: Any = None,
                    labels: Any = False, progress: Progress | None = None,
                    scene: Scene | None = None, vectors: str | None = None, at: Any = None,
                    vector_values: Any = None) -> dict[str, Any]:
    """Write ``path`` (.gif, .mp4 or .html) atomically; returns what was written (frames,
    size, fps). Raises :class:`EncoderMissing` for an MP4 without ffmpeg (before drawing).
    The options are `animate`'s."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in ANIMATION_FORMATS:
        raise ValueError(f"`{path}`: an animation is written as "
                         + ", ".join(ANIMATION_FORMATS) + f", not `{path.suffix or path.name}`")
    _check_timing(fps, loop)
    if suffix == ".mp4" and find_ffmpeg() is None:
        raise EncoderMissing("an MP4 needs ffmpeg, which is not installed")
    indices = _indices(result, frames, fps)
    if scene is None:
        scene = Scene(result, size=size, dpi=dpi, trace=trace, labels=labels, vectors=vectors,
                      at=at, vector_values=vector_values, label_samples=indices)
    if len(indices) > 1:
        scene.time_decimals(scene.times[indices[1]] - scene.times[indices[0]])
    if suffix == ".gif":
        write_gif(scene, indices, path, fps, loop, progress)
    elif suffix == ".mp4":
        write_mp4(scene, indices, path, fps, progress)
    else:
        write_html(scene, indices, path, fps, loop, progress)
    return {"path": path, "frames": len(indices), "size": scene.size, "fps": fps,
            "seconds": len(indices) / fps}


def _indices(result: ResultLike, frames: int | None, fps: float):
    """The samples drawn: ``frames`` of them evenly spaced, or by default enough to play the
    simulated time at ``fps`` (``scene.default_frames``)."""
    if frames is None:
        frames = default_frames(result.Phi[0], fps)
    return frame_indices(result.P.shape[0], frames)


def _check_timing(fps: float, loop: int) -> None:
    if not MIN_FPS <= fps < float("inf"):  # (slower is no animation, and no GIF delay holds)
        raise ValueError(f"fps must be at least {MIN_FPS:g} (a frame every "
                         f"{1 / MIN_FPS:g} s) and finite, not {fps}")
    if loop < 0:
        raise ValueError(f"loop must be 0 (for ever) or a number of plays, not {loop}")


_ANIMATION_CLASS: type | None = None


def _animation_class() -> type:
    """A FuncAnimation that a notebook shows as the player of the HTML output."""
    global _ANIMATION_CLASS
    if _ANIMATION_CLASS is None:
        from matplotlib.animation import FuncAnimation

        class MechcAnimation(FuncAnimation):
            """The animation of a mechanism: a ``matplotlib.animation.FuncAnimation`` (save it
            with ``save``, show it in a notebook), plus ``scene`` and the fast ``write``."""

            scene: Scene
            mechc_options: dict[str, Any]

            def write(self, path: str | Path,
                      progress: Progress | None = None) -> dict[str, Any]:
                """Write .gif, .mp4 or .html with mechc's renderer (faster than ``save``)."""
                o = self.mechc_options
                return write_animation(self.scene.result, path, fps=o["fps"],
                                       frames=o["frames"], loop=o["loop"], progress=progress,
                                       scene=self.scene)

            def to_mechc_html(self) -> str:
                """The player, as an HTML fragment."""
                o = self.mechc_options
                indices = _indices(self.scene.result, o["frames"], o["fps"])
                return render_html(self.scene, indices, o["fps"], o["loop"], None, page=False)

            def _repr_html_(self):
                import matplotlib as mpl

                if mpl.rcParams["animation.html"] in ("html5", "jshtml"):
                    return super()._repr_html_()
                return self.to_mechc_html()

        _ANIMATION_CLASS = MechcAnimation
    return _ANIMATION_CLASS


def animate(result: ResultLike, path: str | Path | None = None, *, fps: float = DEFAULT_FPS,
            frames: int | None = None, size: tuple[int, int] = DEFAULT_SIZE,
            dpi: float = DEFAULT_DPI, loop: int = 0, trace: Any = None, labels: Any = False,
            progress: Progress | None = None, vectors: str | None = None, at: Any = None,
            vector_values: Any = None) -> Any:
    """The animation of ``result`` as a matplotlib ``FuncAnimation`` (a notebook shows it as a
    player); with ``path`` (.gif, .mp4 or .html) the file is written too. ``labels``: True or
    "points", "links", "all"; ``vectors``: "v" or "a", arrows at the points ``at`` (default:
    the traced points, else every moving one) from ``vector_values`` (samples, points, 2), by
    default the Result's ``V`` or ``A``."""
    _check_timing(fps, loop)
    indices = _indices(result, frames, fps)
    scene = Scene(result, size=size, dpi=dpi, trace=trace, labels=labels, vectors=vectors,
                  at=at, vector_values=vector_values, label_samples=indices)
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
