"""The drawing's style: the palette and the sizes of lines, marks and text.

The colours are the Okabe-Ito palette (colour-blind safe) on white; the sizes are in points for
a 480-pixel-high picture at 100 dpi, and the scene scales them with the picture. This module
owns the constants and the colour mixers (`shade`, `tint`, `rgba`); what is drawn with them is in
the element modules (bodies, wheels, motion, text).
"""

from __future__ import annotations

# ---- the palette (Okabe & Ito, "Color Universal Design"; colour-blind safe, legible on white) --

BLUE, ORANGE, GREEN, SKY = "#0072B2", "#E69F00", "#009E73", "#56B4E9"
PURPLE, VERMILLION, BLACK, YELLOW = "#CC79A7", "#D55E00", "#000000", "#F0E442"
#: bodies (links and wheels), in declaration order, in a mechanism without parts (`use`)
BODY_COLORS = (BLUE, ORANGE, GREEN, SKY)
#: with parts, the hue of each part in the order of its first body (its bodies are shades of
#: it: `SHADES`), then of the mechanism's own bodies; sky blue, the hue of blue, comes last
#: (yellow is darkened to be seen on white)
USE_HUES = (BLUE, ORANGE, GREEN, PURPLE, "#B4AB32", SKY)
#: the shades of one part's hue for its successive bodies: the hue mixed with black (> 0 is
#: darker) or with white (< 0 is lighter); lightness stays readable to every colour vision
SHADES = (0.0, 0.38, -0.45)
#: traced paths whose point is on no moving body, in the order of the trace list (a traced
#: point on a body is drawn in a darker shade of the body's colour: `TRACE_DARKEN`)
TRACE_COLORS = (PURPLE, VERMILLION, BLACK, SKY)
TRACE_DARKEN = 0.3
DRIVE_COLOR = VERMILLION
#: velocity and acceleration arrows (near black, and a dark reddish purple)
VECTOR_COLORS = {"v": "#1A1A1A", "a": "#8E3F72"}
INK = "#1A1A1A"  # outlines, joints, text
GROUND_GREY = "#6E6E6E"
RAIL_FACE = "#EDEDED"
BLOCK_FACE = "#D4D4D4"

# sizes in points, for a 480-pixel-high picture at 100 dpi (scaled with the picture)
BAR_PT = 5.5
OUTLINE_PT = 1.1
JOINT_PT = 6.5
DOT_PT = 4.5
TRACE_PT = 1.6
CHANNEL_PT = 6.5  # half the width of a slot's channel
BLOCK_L_PT, BLOCK_H_PT = 19.0, 9.5
PIVOT_PT = 12.0
ARC_PT = 11.0
ARROW_PT = 20.0
LABEL_PT = 8.5
LINK_LABEL_PT = 8.0
READOUT_PT = 10.0
MARGIN_PX = 26.0
VECTOR_PT = 1.6  # an arrow's line width
VECTOR_HEAD_PT = 7.0
#: the longest velocity or acceleration arrow of a run, as a fraction of the mechanism's extent
VECTOR_FRACTION = 0.22


def shade(color: str, amount: float) -> str:
    """``color`` mixed with black (``amount`` > 0, that much black) or with white (< 0), as
    ``#RRGGBB`` (plain arithmetic: no matplotlib)."""
    rgb = [int(color[k:k + 2], 16) / 255.0 for k in (1, 3, 5)]
    mixed = [c * (1 - amount) if amount >= 0 else c + (1 - c) * -amount for c in rgb]
    return "#" + "".join(f"{round(min(max(c, 0.0), 1.0) * 255):02X}" for c in mixed)


def tint(color: str, amount: float) -> tuple[float, float, float]:
    """``color`` mixed with white (opaque): ``amount`` of the colour."""
    from matplotlib.colors import to_rgb

    r, g, b = to_rgb(color)
    return (1 - amount * (1 - r), 1 - amount * (1 - g), 1 - amount * (1 - b))


def rgba(color: str, alpha: float) -> tuple[float, float, float, float]:
    """``color`` with opacity ``alpha`` (for the translucent fills)."""
    from matplotlib.colors import to_rgb

    r, g, b = to_rgb(color)
    return (r, g, b, alpha)


def body_colors(names: list[str] | tuple[str, ...]) -> list[str]:
    """The colour of each moving body, by its name (the names after the ground's, in order).

    In a mechanism without parts the bodies cycle through `BODY_COLORS`. A body made by a
    `use` is named by its path (`front.upper`): the bodies of one top-level use share a hue,
    each use has its own (`USE_HUES`, in the order of its first body) and the mechanism's own
    bodies take the hues no use took; within a use, the bodies cycle through the `SHADES` of
    its hue."""
    groups = [n.split(".", 1)[0] if "." in n else None for n in names]
    uses = list(dict.fromkeys(g for g in groups if g is not None))
    if not uses:
        return [BODY_COLORS[k % len(BODY_COLORS)] for k in range(len(names))]
    hue = {u: USE_HUES[k % len(USE_HUES)] for k, u in enumerate(uses)}
    own = [h for h in USE_HUES if h not in hue.values()] or list(BODY_COLORS)
    seen: dict[str | None, int] = {}
    out = []
    for g in groups:
        k = seen.get(g, 0)
        seen[g] = k + 1
        if g is None:
            out.append(own[k % len(own)])
        else:
            out.append(shade(hue[g], SHADES[k % len(SHADES)]))
    return out
