"""Measures as plain data: what the runtime needs to evaluate a `measure` over a simulated pose.

A measure's expression is lowered by :mod:`.measures` to a tree of tuples like a drive law's
(:mod:`.law`), every name resolved to an index: the law ops (``const``, ``t``, ``neg``,
``add`` … ``pow``, ``fn``, ``min``, ``max``, ``clamp``, ``interp``, ``smoothstep``) and

* ``("p", point, axis, order)``: a point's coordinate (axis 0 = x, 1 = y) of order 0
  (position), 1 (velocity) or 2 (acceleration), in the mechanism's length unit and seconds;
* ``("hypot", a, b)``: ``sqrt(a² + b²)`` (distances, speeds);
* ``("rate", a)``: the time derivative of ``a``;
* ``("m", j)``: the value of the measure ``j`` of the same list (declared before or after:
  the measures of one mechanism form a graph without cycles, checked by the compiler);
* ``("param", name, value)``: a param's value (a batch may give each design its own).

Values are in the mechanism's length unit, radians and seconds (``MeasureDef.unit`` says which
combination). This module owns :class:`MeasureDef`, ``measure_children``, ``tree_order`` (the
highest derivative of the positions a tree needs) and the JSON round trip, without recursion.
It imports nothing of mechc but :mod:`.law`, so that the runtime may read it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .law import law_children

__all__ = ["MeasureDef", "measure_children", "measure_order", "measure_unit", "tree_from_json",
           "tree_to_json"]


@dataclass(frozen=True, slots=True)
class MeasureDef:
    """One measure: its name, dimension (exponents of length, angle, time), the unit its values
    are in, its tree and the highest derivative of the positions it needs (0, 1 or 2);
    ``origin`` is the statement's span in the compiler (for messages; not in the JSON)."""

    name: str
    dim: tuple[int, int, int]
    unit: str
    expr: tuple
    order: int
    origin: Any = field(default=None, compare=False)

    def to_json(self) -> dict:
        return {"name": self.name, "dim": list(self.dim), "unit": self.unit,
                "expr": tree_to_json(self.expr), "order": self.order}

    @staticmethod
    def from_json(data: dict) -> MeasureDef:
        dim = tuple(int(x) for x in data["dim"])
        assert len(dim) == 3, dim
        return MeasureDef(str(data["name"]), (dim[0], dim[1], dim[2]), str(data["unit"]),
                          tree_from_json(data["expr"]), int(data["order"]))


def measure_unit(dim: tuple[int, int, int], length_unit: str) -> str:
    """The unit of a measure's values: `mm`, `rad`, `mm/s`, `rad/s^2`, `mm^2`, `1` (plain)."""
    num: list[str] = []
    den: list[str] = []
    for name, e in zip((length_unit, "rad", "s"), dim):
        if e:
            text = name if abs(e) == 1 else f"{name}^{abs(e)}"
            (num if e > 0 else den).append(text)
    out = "·".join(num) or "1"
    if den:
        out += "/" + "·".join(den)
    return out


def measure_children(node: tuple) -> list[tuple]:
    """The sub-trees of one node (a ``("m", j)`` reference has none here: it names a root)."""
    op = node[0]
    if op in ("p", "m", "param"):
        return []
    if op in ("rate", "hypot"):
        return list(node[1:])
    return law_children(node)


def tree_order(expr: tuple, orders: dict[int, int] | None = None, *,
               every_leaf: bool = False) -> int:
    """The highest derivative of the positions ``expr`` needs: a position 0, a velocity 1, an
    acceleration 2, each ``rate`` above one adds 1; ``orders`` gives the referenced measures'.
    With ``every_leaf`` the ``rate`` nesting above ``t``, params and numbers counts too: the
    order of the Taylor jets that evaluating ``expr`` needs (runtime/measures.py stops at 2)."""
    best = 0
    stack = [(expr, 0)]
    while stack:
        node, depth = stack.pop()
        op = node[0]
        if op == "p":
            best = max(best, node[3] + depth)
        elif op == "m":
            best = max(best, (orders or {}).get(node[1], 0) + depth)
        elif every_leaf and not measure_children(node):
            best = max(best, depth)
        for k in measure_children(node):
            stack.append((k, depth + 1 if op == "rate" else depth))
    return best


def measure_order(measures: tuple[MeasureDef, ...] | list[MeasureDef]) -> int:
    """The highest derivative of the positions any of ``measures`` needs (0: positions only)."""
    return max((m.order for m in measures), default=0)


def _is_node(e: Any) -> bool:
    return isinstance(e, (list, tuple)) and bool(e) and isinstance(e[0], str)


def _convert(root: Any, leaf) -> Any:
    """Rebuild a tree bottom-up (an explicit stack: a tree is as deep as its expression)."""
    out: dict[int, Any] = {}
    keep: list[Any] = []
    stack: list[tuple[Any, bool]] = [(root, False)]
    while stack:
        node, ready = stack.pop()
        if id(node) in out:
            continue
        kids = [e for e in node[1:] if _is_node(e)]
        if not ready and kids:
            stack.append((node, True))
            stack.extend((k, False) for k in kids if id(k) not in out)
            continue
        keep.append(node)
        out[id(node)] = leaf(node[0], [out[id(e)] if _is_node(e) else
                                       (leaf(None, e) if isinstance(e, (list, tuple)) else e)
                                       for e in node[1:]])
    return out[id(root)]


def tree_to_json(expr: tuple) -> list:
    """The tree as nested JSON lists."""
    return _convert(expr, lambda op, items: list(items) if op is None else [op, *items])


def tree_from_json(data: list) -> tuple:
    """The tree of :func:`tree_to_json`'s lists (constants as floats, indices as ints)."""
    def build(op, items):
        if op is None:
            return tuple(float(x) for x in items)
        if op == "const":
            return ("const", float(items[0]))
        if op in ("p", "m"):
            return (op, *(int(x) for x in items))
        if op == "param":
            return ("param", str(items[0]), float(items[1]))
        return (op, *items)
    return _convert(data, build)
