"""Draw a simulated mechanism: animations (GIF, MP4, HTML) and stills (PNG, SVG).

Everything is drawn from a :class:`~mechc.runtime.result.Result` alone: the positions ``P``,
the wheel angles, the structure matrices (``B``, ``S``, ``I``, ``W``) and the plain drawing data
that ``mechc/simulate.py`` puts in ``Result.metadata`` (the kind of each point, the traced
points, each body's points in declared order, the wheels with their radius and teeth, the
rolling pairs). The runtime never sees the AST or the Model, and nothing here imports the
Result's module: ``Result.animate`` and ``Result.plot`` come here, never the other way.

matplotlib is imported inside the functions that draw, and only its Agg canvas is used (a
``matplotlib.figure.Figure`` on a ``FigureCanvasAgg``; pyplot is never imported), so this works
on a machine with no display and does not change the backend of the caller's session.

Speed: the figure is drawn in full once, without its moving parts; each frame then restores that
background and draws only the moving artists, which are created once and updated in place
(``set_data``, ``set_xy``) -- the classic blitting loop, on the Agg buffer. GIFs are quantised to
one palette taken from a few frames and written by Pillow; MP4s are piped to ffmpeg as raw
RGB; an HTML page embeds the frames as PNG images with a small player (play/pause, a scrubber,
single steps). Every file is written to a temporary file beside its destination and renamed
into place when complete (``runtime/files.py``).

Drawing conventions (docs/animation.md): ground pivots hatched; two-point links as rounded
bars; links of three or more points as translucent polygons (their convex hull); joints as open
circles, tracer points as dots; slots as a channel with a slider block; prismatic joints as a
channel (the guide) with the block; wheels as discs with spokes (gears with a ring of teeth when
``teeth`` is given; a ring gear has its teeth inside); belts as their two tangent lines (outer
for open, inner for crossed); drives as an arc arrow at the joint (rotary) or a straight arrow
(linear); traced paths as they grow; point names on request; the time top left. Colours are
the Okabe-Ito palette (colour-blind safe) on white.

The package's rooms: ``scene.py`` (what the scene is: topology and geometry, no matplotlib),
``style.py`` (colours and sizes), ``figure.py`` (the Scene: the Figure, its artists, the frame
loop), ``bodies.py``, ``wheels.py``, ``motion.py`` and ``text.py`` (how each element is drawn),
``gif.py``, ``mp4.py``, ``player.py`` (one writer per format), ``animation.py`` and
``still.py`` (the public entry points). This module only gathers the public names.
"""

from __future__ import annotations

from .animation import ANIMATION_FORMATS, animate, write_animation
from .figure import Scene
from .mp4 import AnimationError, EncoderFailed, EncoderMissing, find_ffmpeg
from .scene import (
    DEFAULT_DPI,
    DEFAULT_FPS,
    DEFAULT_SIZE,
    MAX_DEFAULT_FRAMES,
    MAX_PLAY_SECONDS,
    MIN_FPS,
    MIN_PLAY_SECONDS,
    TooLargeToDraw,
    default_frames,
    frame_indices,
    sample_at,
)
from .still import STILL_FORMATS, plot, write_still
from .style import BODY_COLORS, DRIVE_COLOR, TRACE_COLORS

__all__ = [
    "ANIMATION_FORMATS",
    "BODY_COLORS",
    "DEFAULT_DPI",
    "DEFAULT_FPS",
    "DEFAULT_SIZE",
    "DRIVE_COLOR",
    "MAX_DEFAULT_FRAMES",
    "MAX_PLAY_SECONDS",
    "MIN_FPS",
    "MIN_PLAY_SECONDS",
    "STILL_FORMATS",
    "TRACE_COLORS",
    "AnimationError",
    "EncoderFailed",
    "EncoderMissing",
    "Scene",
    "TooLargeToDraw",
    "animate",
    "default_frames",
    "find_ffmpeg",
    "frame_indices",
    "plot",
    "sample_at",
    "write_animation",
    "write_still",
]
