"""Dimensions and units.

Internally every value is held in the mechanism's length unit, radians and seconds. A dimension
is a triple of exponents (length, angle, time); angle is kept as a dimension of its own so that a
bare number where an angle is expected can be caught (`polar(20, 90)`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "ANGLE",
    "ANGULAR_SPEED",
    "LENGTH",
    "LENGTH_UNITS",
    "LINEAR_SPEED",
    "NONE",
    "TIME",
    "UNITS",
    "Dim",
    "unit_factor",
]


@dataclass(frozen=True, slots=True)
class Dim:
    length: int = 0
    angle: int = 0
    time: int = 0

    def __mul__(self, other: Dim) -> Dim:
        return Dim(self.length + other.length, self.angle + other.angle, self.time + other.time)

    def __truediv__(self, other: Dim) -> Dim:
        return Dim(self.length - other.length, self.angle - other.angle, self.time - other.time)

    def __pow__(self, n: int) -> Dim:
        return Dim(self.length * n, self.angle * n, self.time * n)

    def root(self) -> Dim | None:
        """The square root of this dimension, or None when an exponent is odd."""
        if self.length % 2 or self.angle % 2 or self.time % 2:
            return None
        return Dim(self.length // 2, self.angle // 2, self.time // 2)

    @property
    def is_none(self) -> bool:
        return self == NONE

    @property
    def is_pure_length(self) -> bool:
        """A power of length only (length, area): bare numbers adopt it, in the mechanism unit."""
        return self.length != 0 and self.angle == 0 and self.time == 0

    def describe(self) -> str:
        """The quantity in words: `a length`, `an angular speed`, `a length^2/time`."""
        named = {
            NONE: "a plain number", LENGTH: "a length", ANGLE: "an angle", TIME: "a time",
            ANGULAR_SPEED: "an angular speed", LINEAR_SPEED: "a linear speed",
            Dim(2, 0, 0): "an area", Dim(0, 0, -1): "a frequency (1/time)",
        }
        if self in named:
            return named[self]
        return "a quantity of " + self.formula()

    def formula(self) -> str:
        num = []
        den = []
        for name, e in (("length", self.length), ("angle", self.angle), ("time", self.time)):
            if e > 0:
                num.append(name if e == 1 else f"{name}^{e}")
            elif e < 0:
                den.append(name if e == -1 else f"{name}^{-e}")
        text = "·".join(num) or "1"
        if den:
            text += "/" + "·".join(den)
        return text


NONE = Dim()
LENGTH = Dim(1, 0, 0)
ANGLE = Dim(0, 1, 0)
TIME = Dim(0, 0, 1)
ANGULAR_SPEED = Dim(0, 1, -1)
LINEAR_SPEED = Dim(1, 0, -1)

#: Length units and their size in millimetres.
LENGTH_UNITS: dict[str, float] = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "inch": 25.4}

#: Every unit suffix: its dimension and its size in (mm, rad, s); lengths are rescaled to the
#: mechanism's unit by :func:`unit_factor`.
UNITS: dict[str, tuple[Dim, float]] = {
    "mm": (LENGTH, 1.0), "cm": (LENGTH, 10.0), "m": (LENGTH, 1000.0), "inch": (LENGTH, 25.4),
    "deg": (ANGLE, math.pi / 180), "rad": (ANGLE, 1.0), "rev": (ANGLE, 2 * math.pi),
    "s": (TIME, 1.0), "ms": (TIME, 1e-3),
    "rpm": (ANGULAR_SPEED, 2 * math.pi / 60), "deg/s": (ANGULAR_SPEED, math.pi / 180),
    "rad/s": (ANGULAR_SPEED, 1.0), "rev/s": (ANGULAR_SPEED, 2 * math.pi),
    "mm/s": (LINEAR_SPEED, 1.0), "cm/s": (LINEAR_SPEED, 10.0), "m/s": (LINEAR_SPEED, 1000.0),
    "inch/s": (LINEAR_SPEED, 25.4),
}


def unit_factor(unit: str, length_unit: str) -> tuple[Dim, float]:
    """The dimension of ``unit`` and the factor converting it to (length_unit, rad, s)."""
    dim, size = UNITS[unit]
    if dim.length:
        size = size / LENGTH_UNITS[length_unit] ** dim.length
    return dim, size
