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

from dataclasses import dataclass
from typing import Any

__all__ = ["FUNCTIONS", "DriveLaw", "evaluate_law", "law_from_json", "law_to_json"]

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
    """Evaluate a law expression with numpy at times ``t`` (an array)."""
    import numpy as np

    op = expr[0]
    if op == "const":
        return expr[1]
    if op == "t":
        return t
    if op == "neg":
        return -evaluate_law(expr[1], t)
    if op in ("add", "sub", "mul", "div", "pow"):
        a = evaluate_law(expr[1], t)
        b = evaluate_law(expr[2], t)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            if op == "add":
                return np.add(a, b)
            if op == "sub":
                return np.subtract(a, b)
            if op == "mul":
                return np.multiply(a, b)
            if op == "div":
                return np.divide(a, b)
            return np.power(a, b)
    if op == "fn":
        name = expr[1]
        args = [evaluate_law(e, t) for e in expr[2:]]
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            if name == "atan2":
                return np.arctan2(args[0], args[1])
            fn = {"asin": np.arcsin, "acos": np.arccos, "atan": np.arctan, "abs": np.abs}.get(
                name) or getattr(np, name)
            return fn(args[0])
    if op in ("min", "max"):
        vals = [evaluate_law(e, t) for e in expr[1:]]
        fn = np.minimum if op == "min" else np.maximum
        out = vals[0]
        for v in vals[1:]:
            out = fn(out, v)
        return out
    if op == "clamp":
        x, lo, hi = (evaluate_law(e, t) for e in expr[1:])
        return np.minimum(np.maximum(x, lo), hi)
    if op == "interp":
        x = evaluate_law(expr[1], t)
        return np.interp(x, np.asarray(expr[2], dtype=float), np.asarray(expr[3], dtype=float))
    if op == "smoothstep":
        t0, t1, x = (evaluate_law(e, t) for e in expr[1:])
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.clip((np.subtract(x, t0)) / np.subtract(t1, t0), 0.0, 1.0)
        return u * u * (3.0 - 2.0 * u)
    raise ValueError(f"unknown law op {op!r}")


def law_to_json(expr: tuple) -> list:
    return [law_to_json(e) if isinstance(e, tuple) and e and isinstance(e[0], str) else
            (list(e) if isinstance(e, tuple) else e) for e in expr]


def law_from_json(data: list) -> tuple:
    op = data[0]
    if op == "interp":
        return ("interp", law_from_json(data[1]), tuple(data[2]), tuple(data[3]))
    if op in ("const",):
        return ("const", float(data[1]))
    if op == "t":
        return ("t",)
    if op == "fn":
        return ("fn", data[1], *(law_from_json(e) for e in data[2:]))
    return (op, *(law_from_json(e) for e in data[1:]))
