"""The values an expression evaluates to, and how numbers are written in messages.

This module owns :class:`Scalar` (a number with a :class:`~.units.Dim`, or a law tree over
``t``), :class:`Vec` (a 2-D vector), ``Value`` (either), :class:`EvalFail` (the signal that an
expression's evaluation stopped after its diagnostic was reported), ``dotted_name`` (``a.b.c`` as
one name) and the number formatting of diagnostics, ``fmt`` and ``fmt_len``, which other passes
use too. It evaluates nothing: that is :mod:`.evaluate`'s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from . import ast
from .units import Dim

__all__ = ["EvalFail", "Scalar", "Value", "Vec", "dotted_name", "fmt", "fmt_len"]


class EvalFail(Exception):
    """Evaluation of the current expression stopped; the diagnostic is already recorded."""


@dataclass(frozen=True, slots=True)
class Scalar:
    """A number with a dimension; ``sym`` is set (and ``value`` is None) when it depends on t."""

    value: float | None
    dim: Dim
    sym: tuple | None = None
    bare: bool = False

    @property
    def law(self) -> tuple:
        return self.sym if self.sym is not None else ("const", self.value)

    @property
    def const(self) -> bool:
        return self.sym is None

    @property
    def number(self) -> float:
        """The value of a constant scalar; ask only once ``const`` holds."""
        assert self.value is not None, "a value that changes with `t` has no single number"
        return self.value


@dataclass(frozen=True, slots=True)
class Vec:
    x: float
    y: float
    dim: Dim
    bare: bool = False


Value = Scalar | Vec


def dotted_name(e: ast.Expr) -> str | None:
    """``a.b.c`` as one name, when the expression is only names and dots."""
    parts = []
    while isinstance(e, ast.Attr):
        parts.append(e.attr.name)
        e = e.base
    if not isinstance(e, ast.Name):
        return None
    parts.append(e.name)
    return ".".join(reversed(parts))


def fmt(v: float, digits: int = 6) -> str:
    """A number for a message: up to 6 significant digits (or ``digits``), no trailing zeros
    (``1.5e+300`` for a huge one, ``∞`` and ``NaN`` for what is not a number: never Python's
    ``inf``/``nan``)."""
    if v == 0:
        return "0"
    if math.isnan(v):
        return "NaN"
    if math.isinf(v):
        return "∞" if v > 0 else "-∞"
    text = f"{v:.{digits}g}"
    if "e" not in text and "." in text:
        text = text.rstrip("0").rstrip(".")
    return text


def fmt_len(v: float, unit: str) -> str:
    return f"{fmt(v)} {unit}"
