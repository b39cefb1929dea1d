"""The drive laws of the compiled backend's kernels, as generated source (no numba here).

:func:`law_code` compiles a ``DriveLaw`` tree to statements over scalars, one local per node
(a law as deep as ``MAX_LAW_DEPTH`` needs no nesting), with ``evaluate_law``'s semantics:
numpy's for NaN, inf and division by zero (the kernels use ``error_model="numpy"``), its
NaN-propagating ``minimum``/``maximum``/``clip``, ``np.interp`` over tables stored as module
globals, and numpy's fast paths of ``power`` with one exponent for the whole array. A law's
*shape* (:func:`law_shape`: its ops and tables) is part of a kernel; its numbers are data
(:func:`law_constants`, one row per design), so designs that differ only in a drive's numbers
share one kernel. ``runtime/codegen.py`` puts the statements in its kernels.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence

from ..compiler.law import DriveLaw, law_children

__all__ = ["SELECT", "law_code", "law_constants", "law_shape", "lit", "mn", "mx", "sel"]

#: the source of ``sel(c, a, b)``, which every generated module defines: ``a if c else b`` as
#: one LLVM ``select`` of two values computed anyway. A conditional expression is a branch in
#: numba's IR (three blocks and a phi each), and a kernel with dozens of them spent a quarter
#: of its compile in rebuilding SSA form and typing the blocks; LLVM made them selects again
#: anyway, so the machine code is the same (docs/performance.md, "The compiled backend").
SELECT = (
    "from numba.core import types as _nbt\n"
    "from numba.extending import intrinsic as _intrinsic\n\n\n"
    "@_intrinsic\n"
    "def sel(typingctx, c, a, b):\n"
    "    t = typingctx.unify_types(a, b)\n"
    "    if t is None or not isinstance(c, _nbt.Boolean):\n"
    "        return None\n\n"
    "    def codegen(context, builder, sig, args):\n"
    "        x = context.cast(builder, args[1], a, t)\n"
    "        y = context.cast(builder, args[2], b, t)\n"
    "        return builder.select(args[0], x, y)\n"
    "    return t(c, a, b), codegen\n")


def _post_order(expr: tuple) -> Iterator[tuple[tuple, list[int]]]:
    """Each node of a law once, operands first, with its operands' ids (no recursion)."""
    seen: set[int] = set()
    stack: list[tuple[tuple, bool]] = [(expr, False)]
    while stack:
        node, ready = stack.pop()
        if id(node) in seen:
            continue
        kids = law_children(node)
        if not ready and kids:
            stack.append((node, True))
            stack.extend((k, False) for k in reversed(kids) if id(k) not in seen)
            continue
        seen.add(id(node))
        yield node, [id(k) for k in kids]


def law_shape(laws: Sequence[DriveLaw]) -> tuple:
    """The laws with their constants taken out: two designs whose laws have the same shape run
    on one kernel, with their own :func:`law_constants`."""
    out = []
    for law in laws:
        index: dict[int, int] = {}
        nodes: list[tuple] = []
        for node, kids in _post_order(law.expr):
            index[id(node)] = len(nodes)
            ks = tuple(index[k] for k in kids)
            if node[0] == "const":
                nodes.append(("const",))
            elif node[0] == "fn":
                nodes.append(("fn", node[1], ks))
            elif node[0] == "interp":
                nodes.append(("interp", ks, tuple(node[2]), tuple(node[3])))
            else:
                nodes.append((node[0], ks))
        out.append((law.quantity, tuple(nodes)))
    return tuple(out)


def law_constants(laws: Sequence[DriveLaw]) -> list[float]:
    """The constants of the laws, in the order :func:`law_code` reads them."""
    return [float(node[1]) for law in laws for node, _ in _post_order(law.expr)
            if node[0] == "const"]


_FN = {"sin": "math.sin", "cos": "math.cos", "tan": "math.tan", "asin": "math.asin",
       "acos": "math.acos", "atan": "math.atan", "sqrt": "math.sqrt", "exp": "math.exp",
       "log": "math.log", "abs": "abs", "atan2": "math.atan2"}
_BIN = {"add": "+", "sub": "-", "mul": "*", "div": "/", "pow": "**"}


def lit(x: float) -> str:
    """A float as Python source (inf and NaN too)."""
    x = float(x)
    if math.isfinite(x):
        return repr(x)
    return "math.nan" if math.isnan(x) else ("math.inf" if x > 0 else "-math.inf")


def sel(c: str, a: str, b: str) -> str:
    """``a if c else b`` without a branch (``c`` a boolean; both computed): :data:`SELECT`."""
    return f"sel({c}, {a}, {b})"


def mx(a: str, b: str) -> str:
    """np.maximum of two scalars (a NaN operand is the result)."""
    return sel(f"({a} >= {b}) | ({a} != {a})", a, b)


def mn(a: str, b: str) -> str:
    """np.minimum of two scalars."""
    return sel(f"({a} <= {b}) | ({a} != {a})", a, b)


def law_code(laws: Sequence[DriveLaw], out: Sequence[str], time: str, const: Callable[[int], str],
             tables: list[str]) -> list[str]:
    """Statements that set ``out[k]`` to law k's value at time ``time`` with evaluate_law's
    semantics (numpy's for NaN, inf and division by zero: the kernels use error_model numpy);
    ``const(j)`` names the j-th law constant, ``tables`` collects interp tables as module
    globals. One local per node, so a law as deep as MAX_LAW_DEPTH needs no nesting."""
    lines: list[str] = []
    j = 0
    for k, law in enumerate(laws):
        name: dict[int, str] = {}
        timed: dict[int, bool] = {}  # whether a node depends on t (numpy: an array)
        for n, (node, kids) in enumerate(_post_order(law.expr)):
            a = [name[i] for i in kids]
            v = f"w{k}_{n}"
            op = node[0]
            timed[id(node)] = op == "t" or any(timed[i] for i in kids)
            if op == "const":
                expr = const(j)
                j += 1
            elif op == "t":
                expr = time
            elif op == "neg":
                expr = f"-{a[0]}"
            elif op == "pow" and not timed[kids[1]]:
                # numpy's power with one exponent for the whole array takes fast paths:
                # 0.5 is sqrt (sqrt(-0.0) = -0.0, sqrt(-inf) = NaN), 2 a square, -1 1/x
                b = a[1]
                expr = (f"math.sqrt({a[0]}) if {b} == 0.5 else ({a[0]} * {a[0]} if {b} == 2.0 "
                        f"else (1.0 / {a[0]} if {b} == -1.0 else {a[0]} ** {b}))")
            elif op in _BIN:
                expr = f"{a[0]} {_BIN[op]} {a[1]}"
            elif op == "fn":
                expr = f"{_FN[node[1]]}({', '.join(a)})"
            elif op in ("min", "max"):
                expr = a[0]
                for b in a[1:]:
                    lines.append(f"{v} = {expr}")
                    expr = (mn if op == "min" else mx)(v, b)
            elif op == "clamp":
                lines.append(f"{v} = {mx(a[0], a[1])}")
                expr = mn(v, a[2])
            elif op == "interp":
                t = f"_T{len(tables)}"
                tables.append(f"{t}x = np.array([{', '.join(map(lit, node[2]))}], np.float64)\n"
                              f"{t}y = np.array([{', '.join(map(lit, node[3]))}], np.float64)")
                expr = f"np.interp({a[0]}, {t}x, {t}y)"
            elif op == "smoothstep":
                lines.append(f"{v} = ({a[2]} - {a[0]}) / ({a[1]} - {a[0]})")
                lines.append(f"{v} = {mx(v, '0.0')}")
                lines.append(f"{v} = {mn(v, '1.0')}")
                expr = f"{v} * {v} * (3.0 - 2.0 * {v})"
            else:
                raise ValueError(f"unknown law op {op!r}")
            lines.append(f"{v} = {expr}")
            name[id(node)] = v
        lines.append(f"{out[k]} = {name[id(law.expr)]}")
    return lines
