"""Draw a constraint graph in the style of the paper's figures (``mechc graph``).

Real vertices sit at their sketch positions; conceptual vertices (far joints, angle joints,
rolling joints) are placed beside what they constrain and drawn hollow; static links are solid,
center distances grey, dynamic links (drives) dashed red, conceptual links faint dotted blue.
matplotlib is imported here only, and only when a graph is drawn.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from .compiler.lower import ConstraintGraph, EdgeKind, VertexKind
from .runtime.files import atomic_write

__all__ = ["draw_graph"]

#: matplotlib line keywords per kind of edge
_EDGE_STYLE: dict[EdgeKind, dict[str, Any]] = {
    EdgeKind.STATIC: {"color": "#222222", "lw": 1.8, "ls": "-", "alpha": 1.0},
    EdgeKind.CENTER: {"color": "#888888", "lw": 1.8, "ls": "-", "alpha": 1.0},
    EdgeKind.DYNAMIC: {"color": "#d62728", "lw": 1.8, "ls": "--", "alpha": 1.0},
    EdgeKind.CONCEPTUAL: {"color": "#1f77b4", "lw": 1.2, "ls": ":", "alpha": 0.6},
}


def _positions(graph: ConstraintGraph) -> dict[int, tuple[float, float]]:
    # (a vertex has both coordinates or neither)
    pos = {v.id: (v.x, v.y) for v in graph.vertices if v.x is not None and v.y is not None}
    known = list(pos.values()) or [(0.0, 0.0)]
    span = max(max(abs(a - b) for a, _ in known for b, _ in known),
               max(abs(a - b) for _, a in known for _, b in known), 1.0)
    neighbours: dict[int, list[int]] = {v.id: [] for v in graph.vertices}
    for e in graph.edges:
        neighbours[e.u].append(e.v)
        neighbours[e.v].append(e.u)
    for v in graph.vertices:
        if v.id in pos:
            continue
        around = [pos[n] for n in neighbours[v.id] if n in pos] or known
        cx = sum(p[0] for p in around) / len(around)
        cy = sum(p[1] for p in around) / len(around)
        # step away from the points it joins, perpendicular to their spread
        if len(around) >= 2:
            dx, dy = around[-1][0] - around[0][0], around[-1][1] - around[0][1]
            norm = math.hypot(dx, dy) or 1.0
            ox, oy = -dy / norm, dx / norm
        else:
            ox, oy = 0.0, -1.0
        pos[v.id] = (cx + 0.18 * span * ox, cy + 0.18 * span * oy)
    return pos


def draw_graph(graph: ConstraintGraph, out: str | Path, *, title: str | None = None) -> None:
    """Write the drawing to ``out`` (.png or .svg), atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    out = Path(out)
    pos = _positions(graph)
    fig, ax = plt.subplots(figsize=(7, 6), dpi=120)
    for e in graph.edges:
        (x1, y1), (x2, y2) = pos[e.u], pos[e.v]
        ax.plot([x1, x2], [y1, y2], zorder=1, **_EDGE_STYLE[e.kind])
    ground = set(graph.ground)
    for v in graph.vertices:
        x, y = pos[v.id]
        if v.kind.conceptual:
            ax.scatter([x], [y], s=70, facecolors="white", edgecolors="#1f77b4", zorder=3,
                       linewidths=1.5)
        elif v.id in ground:
            ax.scatter([x], [y], s=90, marker="^", color="#444444", zorder=3)
        elif v.kind is VertexKind.MARKER:
            ax.scatter([x], [y], s=30, color="#2ca02c", zorder=3)
        else:
            ax.scatter([x], [y], s=50, color="#222222", zorder=3)
        if v.kind in (VertexKind.POINT, VertexKind.GROUND_REF) or v.kind.conceptual:
            ax.annotate(v.name, (x, y), textcoords="offset points", xytext=(5, 5), fontsize=8)
    legend = [Line2D([0], [0], **_EDGE_STYLE[k], label=k.value) for k in EdgeKind
              if any(e.kind is k for e in graph.edges)]
    if legend:
        ax.legend(handles=legend, loc="best", fontsize=8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(title or f"constraint graph of `{graph.model}`", fontsize=10)
    ax.axis("off")
    try:
        atomic_write(out, lambda f: fig.savefig(f, format=out.suffix[1:], bbox_inches="tight"))
    finally:
        plt.close(fig)
