"""Drive laws: a drive's value as a function of time, as plain data.

A law is a small expression tree over the time ``t`` with every constant already folded (params,
sketch values, ``initial``), in the mechanism's length unit, radians and seconds. It is plain
data (nested tuples of an op name and operands) so that a plan can carry it to JSON and the
runtime can evaluate it without the AST. Evaluation is vectorised over an array of times.

Ops: ``("const", v)``, ``("t",)``, ``("neg", a)``, ``("add"|"sub"|"mul"|"div"|"pow", a, b)``,
``("fn", name, a[, b])`` for the math functions, ``("min"|"max", a, b, ...)``,
``("clamp", x, lo, hi)``, ``("interp", x, xs, ys)`` with constant tables and
``("smoothstep", t0, t1, x)``.
"""

from __future__ import annotations

import collections
import contextlib
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

__all__ = [
    "FUNCTIONS",
    "MAX_LAW_DEPTH",
    "DriveLaw",
    "evaluate_law",
    "json_room",
    "law_children",
    "law_depth",
    "law_from_json",
    "law_rates",
    "law_to_json",
    "recursion_room",
    "walk_law",
]

#: The deepest law a drive may have (``M0413``): two chains of the parser's 2 000 terms, one
#: inside the other's brackets. Walks over laws keep their own stacks; only the JSON of a plan
#: (the standard library's encoder) recurses, within :func:`json_room`.
MAX_LAW_DEPTH = 4000

#: The math functions a law may call, with their arity.
FUNCTIONS = {"sin": 1, "cos": 1, "tan": 1, "asin": 1, "acos": 1, "atan": 1, "atan2": 2,
             "sqrt": 1, "abs": 1, "exp": 1, "log": 1}


@dataclass(frozen=True, slots=True)
class DriveLaw:
    """The value of one drive over time.

    ``quantity`` is ``"angle"`` (radians) or ``"length"`` (the mechanism's unit); ``initial`` is
    the drive's value in the sketch; ``expr`` is the folded expression tree.
    """

    quantity: str
    initial: float
    expr: tuple

    def __call__(self, t: Any):
        """The drive's value at time(s) ``t`` (a number or a numpy array, in seconds)."""
        import numpy as np

        t = np.asarray(t, dtype=float)
        out = evaluate_law(self.expr, t)
        return np.broadcast_to(np.asarray(out, dtype=float), t.shape).copy()

    @property
    def is_constant(self) -> bool:
        return self.expr[0] == "const"

    def to_json(self) -> dict:
        return {"quantity": self.quantity, "initial": self.initial,
                "expr": law_to_json(self.expr)}

    @staticmethod
    def from_json(data: dict) -> DriveLaw:
        return DriveLaw(data["quantity"], float(data["initial"]), law_from_json(data["expr"]))


def evaluate_law(expr: tuple, t):
    """Evaluate a law expression with numpy at times ``t`` (an array).

    The walk (:func:`walk_law`) keeps its own stack, so a law as deep as the parser allows (a
    chain of 2 000 terms folds to a tree 2 000 deep) needs no Python recursion."""
    import numpy as np

    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        (_, _, value), = collections.deque(walk_law(expr, t), maxlen=1)  # (expr's, the last)
    return value


def walk_law(expr: tuple, t) -> Iterator[tuple[tuple, list[Any], Any]]:
    """Evaluate ``expr`` at times ``t`` bottom up, each node once, yielding (node, its operands'
    values, its value); the last is ``expr``'s own. numpy's error state is the caller's."""
    import numpy as np

    return _bottom_up(expr, lambda node, args: _apply(np, node, args, t))


def _bottom_up(expr: tuple, apply) -> Iterator[tuple[tuple, list[Any], Any]]:
    """``apply(node, its operands' results)`` over the tree bottom up, each node once (an
    explicit stack: a law is as deep as its expression), yielding (node, operands' results,
    its result); the last is ``expr``'s own."""
    done: dict[int, Any] = {}  # id(node) -> its result, for the nodes done so far
    stack: list[tuple[tuple, bool]] = [(expr, False)]
    while stack:
        node, ready = stack.pop()
        if id(node) in done:
            continue
        kids = law_children(node)
        if not ready and kids:
            stack.append((node, True))
            stack.extend((k, False) for k in kids if id(k) not in done)
            continue
        args = [done[id(k)] for k in kids]
        done[id(node)] = value = apply(node, args)
        yield node, args, value


def law_children(node: tuple) -> list[tuple]:
    """The sub-laws of one law node (its operands that are laws themselves)."""
    op = node[0]
    if op in ("const", "t"):
        return []
    if op == "fn":
        return list(node[2:])
    if op == "interp":
        return [node[1]]
    return list(node[1:])


def _apply(np: Any, node: tuple, args: list, t):
    """One law node's value from its operands' values."""
    op = node[0]
    if op == "const":
        return node[1]
    if op == "t":
        return t
    if op == "neg":
        return np.negative(args[0])
    if op == "add":
        return np.add(args[0], args[1])
    if op == "sub":
        return np.subtract(args[0], args[1])
    if op == "mul":
        return np.multiply(args[0], args[1])
    if op == "div":
        return np.divide(args[0], args[1])
    if op == "pow":
        return np.power(args[0], args[1])
    if op == "fn":
        name = node[1]
        if name == "atan2":
            return np.arctan2(args[0], args[1])
        fn = {"asin": np.arcsin, "acos": np.arccos, "atan": np.arctan, "abs": np.abs}.get(
            name) or getattr(np, name)
        return fn(args[0])
    if op in ("min", "max"):
        fn = np.minimum if op == "min" else np.maximum
        out = args[0]
        for v in args[1:]:
            out = fn(out, v)
        return out
    if op == "clamp":
        x, lo, hi = args
        return np.minimum(np.maximum(x, lo), hi)
    if op == "interp":
        return np.interp(args[0], np.asarray(node[2], dtype=float),
                         np.asarray(node[3], dtype=float))
    if op == "smoothstep":
        t0, t1, x = args
        u = np.clip((np.subtract(x, t0)) / np.subtract(t1, t0), 0.0, 1.0)
        return u * u * (3.0 - 2.0 * u)
    raise ValueError(f"unknown law op {op!r}")


def law_depth(expr: tuple) -> int:
    """How deep a law's tree is (a constant is 1), without recursion."""
    deepest = 0
    stack = [(expr, 1)]
    while stack:
        node, depth = stack.pop()
        deepest = max(deepest, depth)
        stack.extend((k, depth + 1) for k in law_children(node))
    return deepest


@contextlib.contextmanager
def recursion_room(frames: int) -> Iterator[None]:
    """Raise Python's recursion limit to at least ``frames`` for the block, then restore it
    (Python 3.11 frames do not use the C stack): the one place mechc widens it."""
    old = sys.getrecursionlimit()
    sys.setrecursionlimit(max(old, frames))
    try:
        yield
    finally:
        sys.setrecursionlimit(old)


def json_room() -> contextlib.AbstractContextManager[None]:
    """Room for :mod:`json` to write or read laws up to MAX_LAW_DEPTH deep (it recurses)."""
    return recursion_room(3 * MAX_LAW_DEPTH + 1000)


def law_to_json(expr: tuple) -> list:
    """The law as nested JSON lists (built with an explicit stack: no recursion)."""
    return _convert(expr, _to_json_node)


def law_from_json(data: list) -> tuple:
    """The law of :func:`law_to_json`'s lists (built with an explicit stack: no recursion)."""
    return _convert(data, _from_json_node)


def _is_law_json(e: Any) -> bool:
    return isinstance(e, (list, tuple)) and bool(e) and isinstance(e[0], str)


def _to_json_node(node: tuple, kids: dict[int, Any]) -> list:
    return [kids[id(e)] if id(e) in kids else (list(e) if isinstance(e, tuple) else e)
            for e in node]


def _from_json_node(data: list, kids: dict[int, Any]) -> tuple:
    op = data[0]
    if op == "interp":
        return ("interp", kids[id(data[1])], tuple(data[2]), tuple(data[3]))
    if op == "const":
        return ("const", float(data[1]))
    if op == "t":
        return ("t",)
    if op == "fn":
        return ("fn", data[1], *(kids[id(e)] for e in data[2:]))
    return (op, *(kids[id(e)] for e in data[1:]))


def _sub_laws(node: Any) -> list:
    op = node[0]
    if op in ("const", "t"):
        return []
    if op == "interp":
        return [node[1]]
    return [e for e in node[(2 if op == "fn" else 1):] if _is_law_json(e)]


def _convert(root: Any, build) -> Any:
    """Rebuild a law tree bottom-up with ``build(node, converted children by id)``."""
    out: dict[int, Any] = {}
    keep: list[Any] = []  # holds every visited node, so that no id is reused meanwhile
    stack: list[tuple[Any, bool]] = [(root, False)]
    while stack:
        node, ready = stack.pop()
        if id(node) in out:
            continue
        kids = _sub_laws(node)
        if not ready and kids:
            stack.append((node, True))
            stack.extend((k, False) for k in kids if id(k) not in out)
            continue
        keep.append(node)
        out[id(node)] = build(node, {id(k): out[id(k)] for k in kids})
    return out[id(root)]


# ---- time derivatives -------------------------------------------------------------------------


def law_rates(expr: tuple, t) -> tuple[Any, Any, Any]:
    """A law's value and its first and second time derivatives at times ``t`` (an array),
    exact: each node's derivative rule applied bottom-up to its operands' (value, first,
    second) (forward-mode differentiation of the tree; no finite differences, and no
    derivative tree, which would grow with every product of a deep law).

    Piecewise laws: ``interp`` has its segment's slope and second derivative 0; at a knot the
    segment that starts there (the right-hand slope), beyond the table 0; ``min``/``max`` take
    the derivatives of the operand they pick (the first at a tie), ``clamp`` those of ``x``
    inside [lo, hi] and of the bound outside; ``abs`` at 0 has slope 0; ``smoothstep`` is
    differentiated inside [t0, t1) and is flat outside. Where a derivative is unbounded
    (``sqrt`` at 0) it is inf or NaN."""
    import numpy as np

    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        (_, _, rates), = collections.deque(
            _bottom_up(expr, lambda node, args: _rate(np, node, args, t)), maxlen=1)
    return rates


def _tmul(u, w):
    return (u[0] * w[0], u[1] * w[0] + u[0] * w[1], u[2] * w[0] + 2.0 * u[1] * w[1] + u[0] * w[2])


def _tdiv(u, w):
    q = u[0] / w[0]
    qd = (u[1] - q * w[1]) / w[0]
    return (q, qd, (u[2] - 2.0 * qd * w[1] - q * w[2]) / w[0])


def _tf(u, f, f1, f2):
    """f(u) from f and its first two derivatives at u."""
    return (f, f1 * u[1], f2 * u[1] * u[1] + f1 * u[2])


def _pick(np: Any, mask, u, w):
    return tuple(np.where(mask, a, b) for a, b in zip(u, w))


def _rate(np: Any, node: tuple, args: list, t):
    op = node[0]
    if op == "const":
        return (node[1], 0.0, 0.0)
    if op == "t":
        return (t, 1.0, 0.0)
    if op == "neg":
        return tuple(np.negative(a) for a in args[0])
    if op in ("add", "sub"):
        f = np.add if op == "add" else np.subtract
        return tuple(f(a, b) for a, b in zip(args[0], args[1]))
    if op == "mul":
        return _tmul(args[0], args[1])
    if op == "div":
        return _tdiv(args[0], args[1])
    if op == "pow":
        return _rate_pow(np, args[0], args[1])
    if op == "fn":
        return _rate_fn(np, node[1], args)
    if op in ("min", "max"):
        out = args[0]
        for w in args[1:]:
            out = _extreme(np, op, out, w)
        return out
    if op == "clamp":  # min(max(x, lo), hi), as evaluate_law
        x, lo, hi = args
        return _extreme(np, "min", _extreme(np, "max", x, lo), hi)
    if op == "interp":
        return _rate_interp(np, node, args[0])
    if op == "smoothstep":
        t0, t1, x = args
        u = _tdiv(tuple(np.subtract(a, b) for a, b in zip(x, t0)),
                  tuple(np.subtract(a, b) for a, b in zip(t1, t0)))
        inside = (u[0] >= 0.0) & (u[0] < 1.0)
        u = (np.clip(u[0], 0.0, 1.0), np.where(inside, u[1], 0.0), np.where(inside, u[2], 0.0))
        return _tmul(_tmul(u, u), (3.0 - 2.0 * u[0], -2.0 * u[1], -2.0 * u[2]))
    raise ValueError(f"unknown law op {op!r}")


def _extreme(np: Any, op: str, u, w):
    """min or max of two operands with the rates of the one picked (the first at a tie; NaN
    propagates, as numpy's minimum and maximum)."""
    keep = (u[0] <= w[0]) if op == "min" else (u[0] >= w[0])
    return _pick(np, keep | np.isnan(u[0]), u, w)


def _rate_pow(np: Any, u, w):
    constant_exponent = all(np.all(np.asarray(x) == 0.0) for x in w[1:])
    value = np.power(u[0], w[0])
    if constant_exponent:
        n = w[0]
        return _tf(u, value, n * np.power(u[0], n - 1.0), n * (n - 1.0) * np.power(u[0], n - 2.0))
    # u^w = exp(w ln u)
    lg = np.log(u[0])
    g1 = w[1] * lg + w[0] * u[1] / u[0]
    g2 = (w[2] * lg + 2.0 * w[1] * u[1] / u[0]
          + w[0] * (u[2] / u[0] - u[1] * u[1] / (u[0] * u[0])))
    return (value, value * g1, value * (g2 + g1 * g1))


def _rate_fn(np: Any, name: str, args: list):
    u = args[0]
    v = u[0]
    if name == "atan2":
        y, x = args
        r2 = x[0] * x[0] + y[0] * y[0]
        w = (x[0] * y[1] - y[0] * x[1]) / r2
        return (np.arctan2(y[0], x[0]), w,
                (x[0] * y[2] - y[0] * x[2]) / r2 - 2.0 * (x[0] * x[1] + y[0] * y[1]) * w / r2)
    if name == "sin":
        return _tf(u, np.sin(v), np.cos(v), -np.sin(v))
    if name == "cos":
        return _tf(u, np.cos(v), -np.sin(v), -np.cos(v))
    if name == "tan":
        tv = np.tan(v)
        return _tf(u, tv, 1.0 + tv * tv, 2.0 * tv * (1.0 + tv * tv))
    if name in ("asin", "acos"):
        g = 1.0 / np.sqrt(1.0 - v * v)
        sign = 1.0 if name == "asin" else -1.0
        f = np.arcsin(v) if name == "asin" else np.arccos(v)
        return _tf(u, f, sign * g, sign * v * g * g * g)
    if name == "atan":
        g = 1.0 / (1.0 + v * v)
        return _tf(u, np.arctan(v), g, -2.0 * v * g * g)
    if name == "sqrt":
        s = np.sqrt(v)
        return _tf(u, s, 0.5 / s, -0.25 / (s * v))
    if name == "abs":
        return _tf(u, np.abs(v), np.sign(v), 0.0)
    if name == "exp":
        e = np.exp(v)
        return _tf(u, e, e, e)
    if name == "log":
        return _tf(u, np.log(v), 1.0 / v, -1.0 / (v * v))
    raise ValueError(f"unknown law function {name!r}")


def _rate_interp(np: Any, node: tuple, x):
    xs = np.asarray(node[2], dtype=float)
    ys = np.asarray(node[3], dtype=float)
    value = np.interp(x[0], xs, ys)
    if xs.size < 2:
        return (value, 0.0 * x[1], 0.0 * x[2])
    with np.errstate(divide="ignore", invalid="ignore"):
        slopes = np.diff(ys) / np.diff(xs)
    i = np.searchsorted(xs, x[0], side="right") - 1  # the segment starting at or before x
    inside = (i >= 0) & (i < xs.size - 1)
    m = np.where(inside, slopes[np.clip(i, 0, xs.size - 2)], 0.0)
    m = np.where(np.isnan(x[0]), np.nan, m)
    return (value, m * x[1], m * x[2])
