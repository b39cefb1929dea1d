"""The drawing's style: the palette and the sizes of lines, marks and text.

The colours are the Okabe-Ito palette (colour-blind safe) on white; the sizes are in points for
a 480-pixel-high picture at 100 dpi, and the scene scales them with the picture. This module
owns the constants and the two colour mixers (`tint`, `rgba`); what is drawn with them is in
the element modules (bodies, wheels, motion, text).
"""

from __future__ import annotations

# ---- the palette (Okabe & Ito, "Color Universal Design"; colour-blind safe, legible on white) --

BLUE, ORANGE, GREEN, SKY = "#0072B2", "#E69F00", "#009E73", "#56B4E9"
PURPLE, VERMILLION, BLACK = "#CC79A7", "#D55E00", "#000000"
#: bodies (links and wheels), in declaration order
BODY_COLORS = (BLUE, ORANGE, GREEN, SKY)
#: traced paths, in the order of the trace list
TRACE_COLORS = (PURPLE, VERMILLION, BLACK, SKY)
DRIVE_COLOR = VERMILLION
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
READOUT_PT = 10.0
MARGIN_PX = 26.0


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
