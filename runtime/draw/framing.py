"""The picture's framing: one scale and one view that hold everything drawn, centred.

This module owns the arithmetic of the fixed axes of an animation. What is drawn is described
as `Extent`s: the data-space box of a group of positions (every sample of some points, the tips
of arrows, the centres of labels) and the pixels that a mark drawn there reaches beyond it on
each side (a joint's circle, a ground pivot's hatched base, a label's box). `fit` finds the
smallest data-units-per-pixel at which the whole drawing fits inside the picture less its
margins, and `view` places the picture so that the free space left and right of the drawing is
equal, and above and below it too. Pixels do not scale with the data while positions do, so
the fit is solved by bisection (the width the drawing needs falls as the scale grows). No
matplotlib here, and no other mechc module.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["Extent", "centre", "each", "extent", "fit", "view"]


@dataclass(frozen=True)
class Extent:
    """Positions whose marks reach some pixels beyond them: ``lo`` and ``hi`` (k, 2), the data
    box of each of k groups, and ``pad`` (k, 4), how far each group's marks reach beyond its
    box, in pixels: (left, below, right, above)."""

    lo: np.ndarray
    hi: np.ndarray
    pad: np.ndarray


def extent(xy: np.ndarray, pad: Sequence[float] | float = 0.0) -> Extent | None:
    """The Extent of the finite rows of ``xy`` (any shape ending in 2) as one group, or None if
    none is finite. ``pad``: one number for every side, or (left, below, right, above)."""
    xy = np.asarray(xy, float).reshape(-1, 2)
    xy = xy[np.isfinite(xy).all(axis=1)]
    if not xy.size:
        return None
    p = np.broadcast_to(np.asarray(pad, float), (4,)).reshape(1, 4)
    return Extent(xy.min(axis=0)[None], xy.max(axis=0)[None], p)


def each(xy: np.ndarray, pads: np.ndarray) -> Extent | None:
    """The Extent of every finite row of ``xy`` (k, 2) with its own pad (k, 4), or None."""
    xy = np.asarray(xy, float).reshape(-1, 2)
    pads = np.asarray(pads, float).reshape(-1, 4)
    keep = np.isfinite(xy).all(axis=1) & np.isfinite(pads).all(axis=1)
    if not keep.any():
        return None
    return Extent(xy[keep], xy[keep], pads[keep])


def _axis(extents: Sequence[Extent], a: int, centre: float):
    """The positions (relative to ``centre``) and pads of one axis, as arrays."""
    lo = np.concatenate([e.lo[:, a] for e in extents]) - centre
    hi = np.concatenate([e.hi[:, a] for e in extents]) - centre
    pad_lo = np.concatenate([e.pad[:, a] for e in extents])
    pad_hi = np.concatenate([e.pad[:, a + 2] for e in extents])
    return lo, hi, pad_lo, pad_hi


def centre(extents: Sequence[Extent]) -> np.ndarray:
    lo = np.min([e.lo.min(axis=0) for e in extents], axis=0)
    hi = np.max([e.hi.max(axis=0) for e in extents], axis=0)
    return lo / 2 + hi / 2


def _needed(lo, hi, pad_lo, pad_hi, upp: float) -> float:
    """The pixels the drawing spans along one axis at ``upp`` data units per pixel."""
    return float(np.max(hi / upp + pad_hi) - np.min(lo / upp - pad_lo))


def _fit_axis(lo, hi, pad_lo, pad_hi, avail: float, size: float) -> float:
    span = float(np.max(hi) - np.min(lo))
    if span <= 0:
        return 0.0  # nothing to fit along this axis: any scale holds it
    fixed = float(np.max(pad_hi) + np.max(pad_lo))  # the most the marks alone can need
    if fixed >= avail:  # a picture too small for its marks: the positions in 30 % of it
        return span / (0.3 * size)
    u_lo, u_hi = span / avail, span / (avail - fixed)
    if _needed(lo, hi, pad_lo, pad_hi, u_lo) <= avail:
        return u_lo
    for _ in range(60):  # bisection in log space: needed(u) <= avail from some u* on
        mid = math.sqrt(u_lo * u_hi)
        if _needed(lo, hi, pad_lo, pad_hi, mid) <= avail:
            u_hi = mid
        else:
            u_lo = mid
        if u_hi <= u_lo * (1 + 1e-12):
            break
    return u_hi


def fit(extents: Sequence[Extent], size: tuple[int, int],
        margins: tuple[float, float]) -> float:
    """The smallest data units per pixel (equal in x and y) at which every extent, with its
    pads, fits in the picture of ``size`` pixels less ``margins`` (x, y) pixels on each side.
    ``extents`` must not be empty, and must not all be one point."""
    c = centre(extents)
    ups = []
    for a in (0, 1):
        avail = max(size[a] - 2 * margins[a], size[a] * 0.3)
        lo, hi, pad_lo, pad_hi = _axis(extents, a, float(c[a]))
        ups.append(_fit_axis(lo, hi, pad_lo, pad_hi, avail, size[a]))
    return max(ups)


def view(extents: Sequence[Extent], upp: float,
         size: tuple[int, int]) -> tuple[tuple[float, float], tuple[float, float]]:
    """The data limits (xlim, ylim) of a picture of ``size`` pixels at ``upp`` that leave as
    much room left of the drawing as right of it, and above as below."""
    c = centre(extents)
    out = []
    for a in (0, 1):
        lo, hi, pad_lo, pad_hi = _axis(extents, a, float(c[a]))
        first = float(np.min(lo / upp - pad_lo))  # pixels from the centre, at this scale
        last = float(np.max(hi / upp + pad_hi))
        start = first - (size[a] - (last - first)) / 2
        x0 = float(c[a]) + start * upp
        out.append((x0, x0 + size[a] * upp))
    return out[0], out[1]
