"""The GIF writer and its quantizer.

This module owns the writing of an animation as a GIF: one global palette for every frame
(:class:`Quantizer`: the most frequent colours of a few frames exactly, the anti-aliased rest
by median cut, and a lookup table over all 2^24 colours filled as colours are met), each frame
cut to the box where it differs from the one before, the frame delays in GIF's hundredths of a
second averaging exactly 1/fps, and the loop count. Inside that box, the pixels that did not
change are the transparent index (255, which the palette of 255 colours leaves free), so that
the frame is drawn over the one before (disposal 1) and the encoder sees long runs of one
index: the planetary example's GIF is 4.5 times smaller for it, with the same pixels. It
streams the frames of a :class:`~mechc.runtime.draw.figure.Scene` to Pillow's GIF encoder
through ``atomic_write``.
The HTML player uses the same quantizer for its PNG frames.
"""

from __future__ import annotations

import itertools
import math
from contextlib import closing
from pathlib import Path

import numpy as np

from ..files import atomic_write
from .figure import Scene
from .scene import Indices, Progress

__all__ = ["Quantizer", "write_gif"]


class Quantizer:
    """Map RGBA frames to one palette of 255 colours, exactly where a pixel's colour is in it
    and to the nearest entry otherwise, through a table over all 2^24 colours filled as
    colours are met (an animation has a few thousand; 255 marks a colour not met yet). The
    palette: the 128 most frequent colours of a few frames (the white ground, the flat fills,
    the lines' cores) exactly, the rest by median cut (the anti-aliased edges)."""

    UNSEEN = 255
    #: the palette is taken from at most this many pixels of the sample frames (evenly
    #: strided beyond that: a 8192x8192 picture would otherwise spend a minute and gigabytes
    #: on it; colours met later find their nearest entry as always)
    PALETTE_PIXELS = 2_000_000

    def __init__(self, samples: list[np.ndarray]):
        from PIL import Image

        total = sum(f.shape[0] * f.shape[1] for f in samples)
        if total > self.PALETTE_PIXELS:
            step = math.ceil(math.sqrt(total / self.PALETTE_PIXELS))
            samples = [np.ascontiguousarray(f[::step, ::step]) for f in samples]

        strip = np.ascontiguousarray(np.concatenate([f[:, :, :3] for f in samples], axis=0))
        keys = self._keys(np.concatenate(list(samples), axis=0))
        values, first, counts = np.unique(keys.ravel(), return_index=True, return_counts=True)
        order = np.argsort(-counts, kind="stable")[:128]
        flat = strip.reshape(-1, 3)
        colors = [tuple(int(c) for c in flat[first[i]]) for i in order]
        if len(values) > len(colors):
            rest = self.UNSEEN - len(colors)
            cut = Image.fromarray(strip, "RGB").quantize(
                colors=rest, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
            palette = cut.getpalette()
            assert palette is not None  # a quantized image has one
            pal = palette[:3 * rest]
            seen = set(colors)
            for i in range(0, len(pal) - 2, 3):
                c = (pal[i], pal[i + 1], pal[i + 2])
                if c not in seen:
                    seen.add(c)
                    colors.append(c)
        colors = colors[:self.UNSEEN]
        self.n = len(colors)
        colors = (colors + [colors[0]] * 256)[:256]
        self.colors = np.array(colors, float)
        self.palette = [c for rgb in colors for c in rgb]
        self.table = np.full(1 << 24, self.UNSEEN, np.uint8)  # colour key -> palette index
        rgba = np.zeros((self.n, 1, 4), np.uint8)
        rgba[:, 0, :3] = self.colors[:self.n]
        for i, key in enumerate(self._keys(rgba).ravel()):
            if self.table[key] == self.UNSEEN:
                self.table[key] = i

    _MASK = None

    @classmethod
    def _keys(cls, rgba: np.ndarray) -> np.ndarray:
        """Each pixel's colour as one integer below 2^24 (whatever the byte order)."""
        if cls._MASK is None:
            cls._MASK = np.array([255, 255, 255, 0], np.uint8).view(np.uint32)[0]
        key = np.ascontiguousarray(rgba).view(np.uint32)[..., 0] & cls._MASK
        if cls._MASK > 0xFFFFFF:  # big-endian: the colour is in the high bytes
            key >>= 8
        return key

    def __call__(self, rgba: np.ndarray):
        """The frame as a palette ("P") image."""
        from PIL import Image

        key = self._keys(rgba)
        index = self.table[key]
        missing = index == self.UNSEEN
        if missing.any():  # colours met for the first time: their nearest entries
            where = np.flatnonzero(missing.ravel())
            new, pick = np.unique(key.ravel()[where], return_index=True)
            rgb = rgba.reshape(-1, 4)[where[pick], :3].astype(float)
            d = ((rgb[:, None, :] - self.colors[None, :self.n, :]) ** 2).sum(axis=-1)
            self.table[new] = d.argmin(axis=1)
            index = self.table[key]
        image = Image.fromarray(index, "L")
        image.putpalette(self.palette)
        return image


def _indexed(index: np.ndarray, palette: list[int]):
    """Palette indices as a "P" image with ``palette``."""
    from PIL import Image

    image = Image.fromarray(np.ascontiguousarray(index, np.uint8), "L")
    image.putpalette(palette)
    return image


def _gif_delays(frames: int, fps: float) -> list[int]:
    """Each frame's delay in hundredths of a second (GIF's unit), so that the average is
    exactly 1/fps: 30 fps is 3, 3, 4, 3, 3, 4, ... At least 2, since browsers show shorter
    delays as 10 (a GIF plays at most 50 frames per second), and at most 65,535 (655.35 s, the
    16 bits a GIF has for it: slower than about 0.0015 fps, each frame is shown that long)."""
    edges = [round(k * 100.0 / fps) for k in range(frames + 1)]
    return [min(65535, max(2, b - a)) for a, b in itertools.pairwise(edges)]


def write_gif(scene: Scene, indices: Indices, path: Path, fps: float, loop: int,
              progress: Progress | None) -> None:
    """Stream the GIF frame by frame: one global palette (from the first, middle and last
    frames: the colours are few and flat), each frame cut to the box where it differs from the
    one before, the unchanged pixels in the box transparent."""
    from PIL import GifImagePlugin

    probe = sorted({0, len(indices) // 2, len(indices) - 1})
    with closing(scene.frames([indices[k] for k in probe])) as sample:
        quantize = Quantizer([f.copy() for f in sample])
    delays = _gif_delays(len(indices), fps)
    info = {"optimize": False, "duration": delays[0] * 10}
    if loop == 0:
        info["loop"] = 0  # for ever
    elif loop > 1:
        info["loop"] = loop - 1  # the repeats after the first play
    W, H = scene.size

    def write(f) -> None:
        before = None
        report = (lambda x: progress(0.98 * x)) if progress else None
        with closing(scene.frames(indices, report)) as frames:  # (closed here, not by the GC)
            for k, rgba in enumerate(frames):
                im = quantize(rgba)
                now = np.asarray(im)
                if before is None:
                    header, _ = GifImagePlugin.getheader(im, None, dict(info))
                    f.write(b"".join(header))
                    box = (0, 0, W, H)
                else:
                    diff = now != before
                    rows = np.flatnonzero(diff.any(axis=1))
                    cols = np.flatnonzero(diff.any(axis=0))
                    box = (int(cols[0]), int(rows[0]), int(cols[-1]) + 1, int(rows[-1]) + 1) \
                        if rows.size else (0, 0, 1, 1)  # the same picture: one pixel, kept
                extra: dict[str, int] = {}
                if before is None:
                    part = im
                else:  # inside the box, what did not change is transparent: long runs
                    x0, y0, x1, y1 = box
                    same = ~diff[y0:y1, x0:x1]
                    if same.any():
                        part = _indexed(np.where(same, Quantizer.UNSEEN, now[y0:y1, x0:x1]),
                                        quantize.palette)
                        extra = {"transparency": Quantizer.UNSEEN}
                    else:
                        part = im.crop(box)
                for chunk in GifImagePlugin.getdata(part, box[:2], duration=delays[k] * 10,
                                                    disposal=1, **extra):
                    f.write(chunk)
                before = now
        f.write(b";")

    atomic_write(path, write)
    if progress:
        progress(1.0)
