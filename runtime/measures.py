"""Evaluating measures (``compiler/measure_tree.py``) over simulated poses, exactly.

Every node of a measure's tree is evaluated as a truncated Taylor jet in time: its value and,
as far as some ``rate`` above it asks, its first and second time derivatives, from the
positions ``P``, velocities ``V`` and accelerations ``A`` with the chain rule (no finite
differences). Each node is evaluated once, at the highest order any of its users asks for, with
an explicit stack (a tree is as deep as its expression). This module owns
:func:`evaluate_measures` and :class:`MeasureError` (a measure that needs ``V`` or ``A`` the
caller did not give).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..compiler.measure_tree import MeasureDef, measure_children

__all__ = ["MeasureError", "evaluate_measures"]

Jet = list  # [value, d/dt, d²/dt²] truncated: arrays (or floats) over the samples


class MeasureError(ValueError):
    """A measure needs velocities or accelerations that were not computed."""


def evaluate_measures(measures: Sequence[MeasureDef], P: np.ndarray, V: np.ndarray | None = None,
                      A: np.ndarray | None = None, times: np.ndarray | None = None,
                      params: dict[str, Any] | None = None, *,
                      missing: str = "raise") -> dict[str, np.ndarray]:
    """Each measure's values over the samples: name → array shaped like ``P[..., 0, 0]``.

    ``P``, ``V``, ``A`` are (…, samples, points, 2) (``V``/``A`` may be None when no measure
    needs them), ``times`` (samples,) in s; ``params`` overrides a param's value (a number, or
    an array broadcasting against the samples: a batch's per-design values). A measure that
    needs ``V`` or ``A`` when it is None raises :class:`MeasureError`, or with
    ``missing="nan"`` is all NaN."""
    P = np.asarray(P, dtype=float)
    shape = P.shape[:-2]
    sources = [P, V, A]
    skipped: set[str] = set()
    for m in measures:
        for k in range(m.order + 1):
            if sources[k] is None:
                if missing == "nan":
                    skipped.add(m.name)
                    break
                what = "velocities" if k == 1 else "accelerations"
                raise MeasureError(f"the measure `{m.name}` needs the points' {what}, which "
                                   "were not computed (simulate with derivatives=True)")
    if times is None:
        times = np.zeros(shape[-1] if shape else 0)
    roots = [m.expr for m in measures]
    # a skipped measure's users need at least its order: they are skipped too
    order = _post_order([r for m, r in zip(measures, roots) if m.name not in skipped], roots)
    need: dict[int, int] = {id(r): 0 for r in roots}
    jets: dict[int, Jet] = {}
    for node in reversed(order):  # parents before children
        k = need.get(id(node), 0)
        for child in _children(node, roots):
            want = k + 1 if node[0] == "rate" else k
            need[id(child)] = max(need.get(id(child), 0), want)
    with np.errstate(all="ignore"):
        for node in order:
            k = need.get(id(node), 0)
            kids = [jets[id(c)] for c in _children(node, roots)]
            jets[id(node)] = _node(node, kids, k, sources, times, params or {})
    return {m.name: np.full(shape, np.nan) if m.name in skipped else
            np.broadcast_to(np.asarray(jets[id(r)][0], dtype=float), shape).copy()
            for m, r in zip(measures, roots)}


def _children(node: tuple, roots: list[tuple]) -> list[tuple]:
    if node[0] == "m":
        return [roots[node[1]]]
    return measure_children(node)


def _post_order(start: list[tuple], roots: list[tuple]) -> list[tuple]:
    """Every node reachable from ``start``, children before parents, each once (``roots``: the
    trees ``("m", j)`` names)."""
    out: list[tuple] = []
    seen: set[int] = set()
    stack: list[tuple[tuple, bool]] = [(r, False) for r in reversed(start)]
    while stack:
        node, ready = stack.pop()
        if ready:
            out.append(node)
            continue
        if id(node) in seen:
            continue
        seen.add(id(node))
        stack.append((node, True))
        stack.extend((c, False) for c in _children(node, roots) if id(c) not in seen)
    return out


def _cut(j: Jet, k: int) -> Jet:
    return j[:k + 1]


def _node(node: tuple, kids: list[Jet], k: int, sources, times, params) -> Jet:
    op = node[0]
    if op == "const":
        return [node[1], 0.0, 0.0][:k + 1]
    if op == "param":
        v = params.get(node[1], node[2])
        return [np.asarray(v, dtype=float), 0.0, 0.0][:k + 1]
    if op == "t":
        return [times, 1.0, 0.0][:k + 1]
    if op == "p":
        _, i, axis, o = node
        return [sources[o + n][..., i, axis] for n in range(k + 1)]
    if op in ("m",):
        return _cut(kids[0], k)
    if op == "rate":
        return kids[0][1:k + 2]
    a = [_cut(x, k) for x in kids]
    if op == "neg":
        return [-x for x in a[0]]
    if op == "add":
        return [x + y for x, y in zip(a[0], a[1])]
    if op == "sub":
        return [x - y for x, y in zip(a[0], a[1])]
    if op == "mul":
        return _mul(a[0], a[1])
    if op == "div":
        return _div(a[0], a[1])
    if op == "pow":
        return _pow(a[0], a[1], node[2][0] in ("const", "param"))
    if op == "hypot":
        return _sqrt(_add(_mul(a[0], a[0]), _mul(a[1], a[1])))
    if op == "fn":
        if node[1] == "atan2":
            return _atan2(a[0], a[1])
        return _fn(node[1], a[0])
    if op in ("min", "max"):
        out = a[0]
        for other in a[1:]:
            pick = (other[0] < out[0]) if op == "min" else (other[0] > out[0])
            out = _where(pick, other, out)
        return out
    if op == "clamp":
        x, lo, hi = a
        return _where(x[0] > hi[0], hi, _where(x[0] < lo[0], lo, x))
    if op == "interp":
        xs, ys = np.asarray(node[2], dtype=float), np.asarray(node[3], dtype=float)
        x = a[0]
        value = np.interp(x[0], xs, ys)
        if k == 0:
            return [value]
        slopes = np.diff(ys) / np.where(np.diff(xs) == 0, np.inf, np.diff(xs))
        seg = np.clip(np.searchsorted(xs, x[0], side="right") - 1, 0, max(len(xs) - 2, 0))
        inside = (x[0] >= xs[0]) & (x[0] < xs[-1])
        slope = np.where(inside, slopes[seg] if len(slopes) else 0.0, 0.0)
        return [value, *(slope * d for d in x[1:])]
    if op == "smoothstep":
        t0, t1, x = a
        u = _div(_sub(x, t0), _sub(t1, t0))
        zero, one = [0.0] * (k + 1), [1.0] + [0.0] * k
        u = _where(u[0] < 0, zero, _where(u[0] > 1, one, u))
        three_minus = _sub([3.0] + [0.0] * k, _mul([2.0] + [0.0] * k, u))
        return _mul(_mul(u, u), three_minus)
    raise ValueError(f"unknown measure op {op!r}")


def _where(cond, a: Jet, b: Jet) -> Jet:
    return [np.where(cond, x, y) for x, y in zip(a, b)]


def _add(a: Jet, b: Jet) -> Jet:
    return [x + y for x, y in zip(a, b)]


def _sub(a: Jet, b: Jet) -> Jet:
    return [x - y for x, y in zip(a, b)]


def _mul(a: Jet, b: Jet) -> Jet:
    out = [a[0] * b[0]]
    if len(a) > 1:
        out.append(a[1] * b[0] + a[0] * b[1])
    if len(a) > 2:
        out.append(a[2] * b[0] + 2 * a[1] * b[1] + a[0] * b[2])
    return out


def _div(a: Jet, b: Jet) -> Jet:
    q = a[0] / b[0]
    out = [q]
    if len(a) > 1:
        q1 = (a[1] - q * b[1]) / b[0]
        out.append(q1)
    if len(a) > 2:
        out.append((a[2] - 2 * q1 * b[1] - q * b[2]) / b[0])
    return out


def _chain(f: Any, f1: Any, f2: Any, a: Jet) -> Jet:
    """f(a) with f' and f'' at a's value (each computed only when needed: callables)."""
    out = [f()]
    if len(a) > 1:
        d1 = f1()
        out.append(d1 * a[1])
        if len(a) > 2:
            out.append(f2() * a[1] * a[1] + d1 * a[2])
    return out


def _sqrt(a: Jet) -> Jet:
    x = a[0]
    r = np.sqrt(x)
    return _chain(lambda: r, lambda: 0.5 / r, lambda: -0.25 / (r * x), a)


def _fn(name: str, a: Jet) -> Jet:
    x = a[0]
    if name == "sin":
        return _chain(lambda: np.sin(x), lambda: np.cos(x), lambda: -np.sin(x), a)
    if name == "cos":
        return _chain(lambda: np.cos(x), lambda: -np.sin(x), lambda: -np.cos(x), a)
    if name == "tan":
        t = np.tan(x)
        return _chain(lambda: t, lambda: 1 + t * t, lambda: 2 * t * (1 + t * t), a)
    if name in ("asin", "acos"):
        s = -1.0 if name == "acos" else 1.0
        w = 1 - x * x
        return _chain(lambda: np.arcsin(x) if s > 0 else np.arccos(x),
                      lambda: s / np.sqrt(w), lambda: s * x / w ** 1.5, a)
    if name == "atan":
        w = 1 + x * x
        return _chain(lambda: np.arctan(x), lambda: 1 / w, lambda: -2 * x / (w * w), a)
    if name == "sqrt":
        return _sqrt(a)
    if name == "abs":
        sign = np.sign(x)
        return [sign * d for d in a]
    if name == "exp":
        e = np.exp(x)
        return _chain(lambda: e, lambda: e, lambda: e, a)
    if name == "log":
        return _chain(lambda: np.log(x), lambda: 1 / x, lambda: -1 / (x * x), a)
    raise ValueError(f"unknown function {name!r}")


def _pow(a: Jet, b: Jet, constant_exponent: bool) -> Jet:
    if constant_exponent:
        x, c = a[0], b[0]
        return _chain(lambda: np.power(x, c), lambda: c * np.power(x, c - 1),
                      lambda: c * (c - 1) * np.power(x, c - 2), a)
    ln = _fn("log", a)
    return _fn("exp", _mul(b, ln))


def _atan2(y: Jet, x: Jet) -> Jet:
    out = [np.arctan2(y[0], x[0])]
    if len(y) > 1:
        d = x[0] * x[0] + y[0] * y[0]
        n = x[0] * y[1] - y[0] * x[1]
        out.append(n / d)
        if len(y) > 2:
            n1 = x[0] * y[2] - y[0] * x[2]
            d1 = 2 * (x[0] * x[1] + y[0] * y[1])
            out.append((n1 * d - n * d1) / (d * d))
    return out
