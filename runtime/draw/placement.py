"""Where each name goes: label boxes placed clear of the links, the joints and each other.

This module owns the placement search of the labels (`place`): every label has an anchor (its
point, or the middle of its link) and a box of known size in pixels; a few candidate places
around the anchor (`candidates`: above right first, as before, then right, above left, ...,
then the same farther out; a link's label may also sit on its middle) are scored, label after
label, by what the box would cover, and the best is kept (a label that would cover an earlier
one wherever it goes is left out at that sample): another label's box costs most, then a
joint's circle, then each segment drawn (a link's bar or edge, a slot's channel), and a later
candidate a little, so that a label keeps the first place that is free. It is vectorised over
samples (every sample is placed on its own: a label moves only when it must) and works in
pixels, y up; it imports no matplotlib and no other mechc module. The artists are made in
``text.py``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["box_hits_dots", "box_hits_segments", "boxes_overlap", "candidates", "place"]

#: what a candidate's box costs for each thing it covers
LABEL_COST, DOT_COST, SEGMENT_COST, ORDER_COST = 100.0, 4.0, 1.0, 0.01
#: candidates per ring around the anchor (three rings, each farther out)
RING = 8


def candidates(w: float, h: float, gap: float, centre: bool = False) -> np.ndarray:
    """(C, 2): the lower left corners of the candidate boxes (``w`` × ``h`` pixels) relative to
    the anchor, ``gap`` pixels clear of it, in order of preference (the centre first when
    ``centre``: a link's label on its middle)."""
    out = []
    if centre:
        out.append((-w / 2, -h / 2))
    for g in (gap, 2.4 * gap + 2.0, 4.2 * gap + 4.0):
        d = 0.72 * g
        out += [(d, d), (g, -h / 2), (-w - d, d), (-w - g, -h / 2),
                (d, -h - d), (-w - d, -h - d), (-w / 2, g), (-w / 2, -h - g)]
    return np.array(out, float)


def _near(boxes: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray | None:
    """(S, K) indices of the obstacles (boxes ``lo`` .. ``hi``, (S, N, 2)) that come near the
    union of each sample's candidate boxes (``boxes`` (S, C, 4)), padded with -1; K is the
    most of them at any sample (None when none is near anywhere). The exact tests then run on
    those few rather than on every obstacle."""
    u0 = boxes[..., :2].min(axis=1)[:, None, :]  # (S, 1, 2); NaN where the anchor is
    u1 = boxes[..., 2:].max(axis=1)[:, None, :]
    with np.errstate(invalid="ignore"):
        near = ((lo <= u1) & (hi >= u0)).all(axis=-1)  # (S, N)
    k = int(near.sum(axis=1).max()) if near.size else 0
    if k == 0:
        return None
    order = np.argsort(~near, axis=1, kind="stable")[:, :k]
    return np.where(np.take_along_axis(near, order, axis=1), order, -1)


def box_hits_segments(boxes: np.ndarray, segs: np.ndarray, thick: np.ndarray) -> np.ndarray:
    """(S, C): how many of the segments each box meets. ``boxes`` (S, C, 4) as x0, y0, x1, y1;
    ``segs`` (S, N, 4) as x0, y0, x1, y1; ``thick`` (N,) each segment's half width (the box is
    grown by it). Segments with a NaN end meet nothing (Liang-Barsky clipping)."""
    if segs.shape[1] == 0:
        return np.zeros(boxes.shape[:2])
    grow = thick[None, :, None]
    idx = _near(boxes, np.minimum(segs[..., :2], segs[..., 2:]) - grow,
                np.maximum(segs[..., :2], segs[..., 2:]) + grow)
    if idx is None:
        return np.zeros(boxes.shape[:2])
    segs = np.where((idx >= 0)[..., None],
                    np.take_along_axis(segs, np.maximum(idx, 0)[..., None], axis=1), np.nan)
    b = boxes[:, :, None, :]  # (S, C, 1, 4)
    s = segs[:, None, :, :]  # (S, 1, K, 4)
    t = thick[np.maximum(idx, 0)][:, None, :]  # (S, 1, K)
    t_in = np.zeros(np.broadcast_shapes(b.shape[:3], s.shape[:3]))
    t_out = np.ones_like(t_in)
    ok = np.ones(t_in.shape, bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        for a in (0, 1):
            p, d = s[..., a], s[..., a + 2] - s[..., a]
            lo, hi = b[..., a] - t, b[..., a + 2] + t
            flat = d == 0
            ok &= ~flat | ((p >= lo) & (p <= hi))
            ta, tb = (lo - p) / d, (hi - p) / d
            t1 = np.where(flat, -np.inf, np.minimum(ta, tb))
            t2 = np.where(flat, np.inf, np.maximum(ta, tb))
            t_in = np.maximum(t_in, t1)
            t_out = np.minimum(t_out, t2)
        hit = ok & (t_in <= t_out) & np.isfinite(s).all(axis=-1)
    return hit.sum(axis=-1)


def box_hits_dots(boxes: np.ndarray, dots: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """(S, C): how many of the circles (``dots`` (S, M, 2), ``radius`` (M,)) each box meets."""
    if dots.shape[1] == 0:
        return np.zeros(boxes.shape[:2])
    r = radius[None, :, None]
    idx = _near(boxes, dots - r, dots + r)
    if idx is None:
        return np.zeros(boxes.shape[:2])
    dots = np.where((idx >= 0)[..., None],
                    np.take_along_axis(dots, np.maximum(idx, 0)[..., None], axis=1), np.nan)
    b = boxes[:, :, None, :]
    q = dots[:, None, :, :]
    with np.errstate(invalid="ignore"):
        dx = np.maximum(np.maximum(b[..., 0] - q[..., 0], q[..., 0] - b[..., 2]), 0.0)
        dy = np.maximum(np.maximum(b[..., 1] - q[..., 1], q[..., 1] - b[..., 3]), 0.0)
        hit = dx * dx + dy * dy < radius[np.maximum(idx, 0)][:, None, :] ** 2
    return hit.sum(axis=-1)


def boxes_overlap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Whether boxes ``a`` (..., 4) and ``b`` (..., 4) overlap (NaN boxes overlap nothing)."""
    with np.errstate(invalid="ignore"):
        return ((a[..., 0] < b[..., 2]) & (b[..., 0] < a[..., 2])
                & (a[..., 1] < b[..., 3]) & (b[..., 1] < a[..., 3]))


def place(anchors: np.ndarray, sizes: np.ndarray, gaps: np.ndarray, centred: np.ndarray,
          segs: np.ndarray, thick: np.ndarray, dots: np.ndarray,
          radius: np.ndarray, chunk: int = 256) -> np.ndarray:
    """The lower left corner of each label's box relative to its anchor, (S, L, 2) pixels.

    ``anchors`` (S, L, 2) pixels; ``sizes`` (L, 2) each box's width and height; ``gaps`` (L,)
    how far a box keeps from its anchor; ``centred`` (L,) whether the anchor's own place is a
    candidate; the obstacles as in `box_hits_segments` and `box_hits_dots`. Labels are placed
    in order (an earlier one has the first choice); a label whose anchor is NaN at a sample
    gets its first candidate there (it is not drawn), and one with no candidate clear of the
    earlier labels' boxes gets NaN there (it is left out: on a small canvas the later names
    give way rather than cover the earlier ones)."""
    S, L = anchors.shape[:2]
    out = np.zeros((S, L, 2))
    for start in range(0, S, chunk):
        sl = slice(start, min(start + chunk, S))
        n = sl.stop - sl.start
        placed = np.full((n, 0, 4), np.nan)
        for k in range(L):
            cand = candidates(float(sizes[k, 0]), float(sizes[k, 1]), float(gaps[k]),
                              bool(centred[k]))
            # the rings one after another, each only where the nearer ones found no free place
            rings = np.split(np.arange(len(cand)), [RING + bool(centred[k]),
                                                    2 * RING + bool(centred[k])])
            best = np.zeros(n, np.int64)
            best_cost = np.full(n, np.inf)
            rows = np.arange(n)
            for ring in rings:
                if not rows.size:
                    break
                a = anchors[sl][rows, k]  # (r, 2)
                lo = a[:, None, :] + cand[ring][None, :, :]  # (r, C, 2)
                boxes = np.concatenate([lo, lo + sizes[k][None, None, :]], axis=-1)
                cost = (SEGMENT_COST * box_hits_segments(boxes, segs[sl][rows], thick)
                        + DOT_COST * box_hits_dots(boxes, dots[sl][rows], radius)
                        + ORDER_COST * ring[None, :])
                if placed.shape[1]:
                    mine = placed[rows]
                    idx = _near(boxes, mine[..., :2], mine[..., 2:])
                    if idx is not None:
                        near = np.where((idx >= 0)[..., None], np.take_along_axis(
                            mine, np.maximum(idx, 0)[..., None], axis=1), np.nan)
                        over = boxes_overlap(boxes[:, :, None, :], near[:, None, :, :])
                        cost = cost + LABEL_COST * over.sum(axis=-1)
                pick = np.argmin(cost, axis=1)
                got = cost[np.arange(rows.size), pick]
                better = got < best_cost[rows]
                best[rows[better]] = ring[pick[better]]
                best_cost[rows[better]] = got[better]
                rows = rows[best_cost[rows] >= SEGMENT_COST]  # (still covering something)
            # no place clear of the earlier names (a small canvas): left out at that sample,
            # rather than drawn over another name, and no obstacle to the later ones
            crowded = best_cost >= LABEL_COST
            out[sl, k] = np.where(crowded[:, None], np.nan, cand[best])
            lo = anchors[sl, k] + out[sl, k]
            chosen = np.concatenate([lo, lo + sizes[k]], axis=-1)
            placed = np.concatenate([placed, chosen[:, None, :]], axis=1)
    return out
