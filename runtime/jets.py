"""Second-order jets: a value with its first and second time derivatives, as numpy arrays.

A :class:`Jet` ``(v, d, a)`` is a quantity x(t) at some times with ẋ and ẍ there. Arithmetic on
jets applies the chain rule exactly (forward-mode differentiation, not finite differences):
``u·w`` is ``(u w, u̇ w + u ẇ, ü w + 2 u̇ ẇ + u ẅ)``, a function ``f(u)`` is
``(f, f′ u̇, f″ u̇² + f′ ü)``. numpy's functions work on jets (``np.sin(j)``, ``np.sqrt(j)``,
``np.arctan2(y, x)``, ``np.stack([...])``: ``__array_ufunc__``/``__array_function__``), so
code written for arrays, such as a numeric block's residual (``runtime/blocks.py``), runs on
jets unchanged. A constant has derivatives 0 (the scalar 0.0, broadcast where it meets
arrays). ``runtime/derivatives.py`` pushes jets through a solving plan.

Where a function's derivative is unbounded (``sqrt`` at 0: a dyad with its links collinear)
the derivatives come out inf or NaN, never a finite guess.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["Jet", "atan2", "cos", "cos_sin", "sin", "sqrt"]


def _d(x: Any) -> tuple[Any, Any, Any]:
    """(value, first, second) of a jet or a constant."""
    if isinstance(x, Jet):
        return x.v, x.d, x.a
    return x, 0.0, 0.0


class Jet:
    """x, ẋ, ẍ of one quantity (arrays of one shape, or broadcastable to it)."""

    __slots__ = ("a", "d", "v")
    __array_priority__ = 1000.0

    def __init__(self, v: Any, d: Any = 0.0, a: Any = 0.0):
        self.v, self.d, self.a = v, d, a

    # -- shape and indexing ------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, ...]:
        return np.shape(self.v)

    def __getitem__(self, key: Any) -> Jet:
        return Jet(self.v[key], self.d if np.ndim(self.d) == 0 else self.d[key],
                   self.a if np.ndim(self.a) == 0 else self.a[key])

    def __repr__(self) -> str:
        return f"Jet({self.v!r}, {self.d!r}, {self.a!r})"

    # -- arithmetic --------------------------------------------------------------------------
    def __neg__(self) -> Jet:
        return Jet(-self.v, -self.d, -self.a)

    def __pos__(self) -> Jet:
        return self

    def __add__(self, o: Any) -> Jet:
        if not isinstance(o, Jet):  # a constant moves the value only
            return Jet(self.v + o, self.d, self.a)
        return Jet(self.v + o.v, self.d + o.d, self.a + o.a)

    __radd__ = __add__

    def __sub__(self, o: Any) -> Jet:
        if not isinstance(o, Jet):
            return Jet(self.v - o, self.d, self.a)
        return Jet(self.v - o.v, self.d - o.d, self.a - o.a)

    def __rsub__(self, o: Any) -> Jet:
        return Jet(o - self.v, -self.d, -self.a)

    def __mul__(self, o: Any) -> Jet:
        return _mul(self, o)

    def __rmul__(self, o: Any) -> Jet:
        return _mul(o, self)

    def __truediv__(self, o: Any) -> Jet:
        return _div(self, o)

    def __rtruediv__(self, o: Any) -> Jet:
        return _div(o, self)

    def __pow__(self, n: Any) -> Jet:
        if isinstance(n, Jet):
            raise TypeError("a jet to the power of a jet is not needed here")
        if n == 2:
            return _mul(self, self)
        return _unary(self, self.v ** n, n * self.v ** (n - 1), n * (n - 1) * self.v ** (n - 2))

    # -- numpy -------------------------------------------------------------------------------
    def __array_ufunc__(self, ufunc, method, *inputs, **kwargs):
        if method != "__call__" or kwargs.get("out") is not None:
            return NotImplemented
        fn = _UFUNCS.get(ufunc)
        if fn is None:
            return NotImplemented
        return fn(*inputs)

    def __array_function__(self, func, types, args, kwargs):
        if func is np.stack:
            items = args[0]
            axis = kwargs.get("axis", args[1] if len(args) > 1 else 0)
            vs = [_d(x) for x in items]
            shape = np.broadcast_shapes(*(np.shape(v) for v, _, _ in vs))
            return Jet(*(np.stack([np.broadcast_to(part[k], shape) for part in vs], axis=axis)
                         for k in range(3)))
        if func is np.where:
            cond, x, y = args
            (xv, xd, xa), (yv, yd, ya) = _d(x), _d(y)
            return Jet(np.where(cond, xv, yv), np.where(cond, xd, yd), np.where(cond, xa, ya))
        return NotImplemented


def _mul(u: Any, w: Any) -> Jet:
    if not isinstance(w, Jet):  # a constant factor (the common case: a dimension)
        if not isinstance(u, Jet):
            return Jet(u * w)
        return Jet(u.v * w, u.d * w, u.a * w)
    if not isinstance(u, Jet):
        return Jet(u * w.v, u * w.d, u * w.a)
    uv, ud, ua = u.v, u.d, u.a
    wv, wd, wa = w.v, w.d, w.a
    return Jet(uv * wv, ud * wv + uv * wd, ua * wv + 2.0 * ud * wd + uv * wa)


def _div(u: Any, w: Any) -> Jet:
    if not isinstance(w, Jet):
        uv, ud, ua = _d(u)
        return Jet(uv / w, ud / w, ua / w)
    uv, ud, ua = _d(u)
    wv, wd, wa = w.v, w.d, w.a
    q = uv / wv
    qd = (ud - q * wd) / wv
    return Jet(q, qd, (ua - 2.0 * qd * wd - q * wa) / wv)


def _unary(u: Any, f: Any, f1: Any, f2: Any) -> Jet:
    """f(u) from f, f′ and f″ at u's value."""
    _, ud, ua = _d(u)
    return Jet(f, f1 * ud, f2 * ud * ud + f1 * ua)


def _sqrt(u: Any) -> Jet:
    v = _d(u)[0]
    s = np.sqrt(v)
    f1 = 0.5 / s
    return _unary(u, s, f1, -0.5 * f1 / v)


def _sin(u: Any) -> Jet:
    v = _d(u)[0]
    s, c = np.sin(v), np.cos(v)
    return _unary(u, s, c, -s)


def _cos(u: Any) -> Jet:
    v = _d(u)[0]
    s, c = np.sin(v), np.cos(v)
    return _unary(u, c, -s, -c)


def _arctan(u: Any) -> Jet:
    v = _d(u)[0]
    g = 1.0 / (1.0 + v * v)
    return _unary(u, np.arctan(v), g, -2.0 * v * g * g)


def _arctan2(y: Any, x: Any) -> Jet:
    """θ = atan2(y, x): θ̇ = (x ẏ − y ẋ)/r², θ̈ = (x ÿ − y ẍ)/r² − 2 (x ẋ + y ẏ) θ̇ / r²."""
    yv, yd, ya = _d(y)
    xv, xd, xa = _d(x)
    r2 = xv * xv + yv * yv
    w = (xv * yd - yv * xd) / r2
    return Jet(np.arctan2(yv, xv), w, (xv * ya - yv * xa) / r2 - 2.0 * (xv * xd + yv * yd) * w / r2)


def _hypot(x: Any, y: Any) -> Jet:
    return _sqrt(_mul(x, x) + _mul(y, y))


def _power(u: Any, n: Any) -> Jet:
    if isinstance(u, Jet):
        return u ** n
    raise TypeError("a constant to the power of a jet is not needed here")


_UFUNCS = {np.add: lambda a, b: _as(a) + b, np.subtract: lambda a, b: _as(a) - b,
           np.multiply: _mul, np.true_divide: _div, np.negative: lambda a: -_as(a),
           np.sqrt: _sqrt, np.sin: _sin, np.cos: _cos, np.arctan: _arctan,
           np.arctan2: _arctan2, np.hypot: _hypot, np.power: _power,
           np.square: lambda a: _mul(a, a)}


def _as(x: Any) -> Jet:
    return x if isinstance(x, Jet) else Jet(x)


def sqrt(u: Any) -> Jet:
    """√u (typed for the kernels; ``np.sqrt`` on a jet is the same)."""
    return _sqrt(u)


def sin(u: Any) -> Jet:
    return _sin(u)


def cos(u: Any) -> Jet:
    return _cos(u)


def atan2(y: Any, x: Any) -> Jet:
    return _arctan2(y, x)


def cos_sin(u: Any) -> tuple[Jet, Jet]:
    """cos u and sin u, their trigonometry once."""
    v, d, a = _d(u)
    s, c = np.sin(v), np.cos(v)
    dd = d * d
    return Jet(c, -s * d, -c * dd - s * a), Jet(s, c * d, -s * dd + c * a)
