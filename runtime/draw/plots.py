"""Plots of quantities against time or a drive's value (`mechc plot`), as PNG or SVG.

This module owns what a plot can show (:func:`quantity`: a measure of the mechanism by name, a
point's ``B.x``/``B.y`` and, when the Result has velocities and accelerations, ``B.vx``,
``B.vy``, ``B.v``, ``B.ax``, ``B.ay``, ``B.a``, a drive's value), the units shown (angles in
degrees; lengths in the mechanism's unit; per second), the figure (one panel per unit, the
curves of one unit together, sharing the x axis) and :func:`write_plot`, which writes it
through ``atomic_write``. It is named ``plots`` so that the package's ``plot`` (a still) stays
the function it is. matplotlib is imported only when a figure is drawn, on the Agg canvas.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..files import atomic_write
from .figure import save_picture

__all__ = ["PLOT_FORMATS", "Curve", "UnknownQuantity", "curve", "plot_figure", "write_plot"]

PLOT_FORMATS = (".png", ".svg")

_POINT_ATTRS = {"x": (0, 0), "y": (1, 0), "vx": (0, 1), "vy": (1, 1), "v": (None, 1),
                "ax": (0, 2), "ay": (1, 2), "a": (None, 2)}


class UnknownQuantity(KeyError):
    """A name that is no quantity of the Result: ``known`` lists what there is; ``why`` says
    more when the name is right but its values were not computed."""

    def __init__(self, name: str, known: list[str], why: str = ""):
        super().__init__(name)
        self.name, self.known, self.why = name, known, why


@dataclass(frozen=True)
class Curve:
    """One quantity over the samples, in the unit shown (``unit``)."""

    label: str
    unit: str
    values: np.ndarray


def _shown(values: np.ndarray, unit: str) -> tuple[np.ndarray, str]:
    """Radians shown as degrees (`rad`, `rad/s`, `rad/s^2` and their powers)."""
    head, sep, rest = unit.partition("/")
    power = 0
    for part in head.split("·"):
        if part == "rad":
            power += 1
        elif part.startswith("rad^"):
            power += int(part[4:])
    if not power:
        return values, unit
    head = "·".join("deg" if p == "rad" else "deg^" + p[4:] if p.startswith("rad^") else p
                    for p in head.split("·"))
    return values * math.degrees(1.0) ** power, head + sep + rest


def known_quantities(result: Any) -> list[str]:
    """Every name :func:`curve` takes for this Result (points' velocities when it has them)."""
    out = list(getattr(result, "measures", {}) or {})
    attrs = ("x", "y") + (("vx", "vy", "v") if getattr(result, "V", None) is not None else ()) \
        + (("ax", "ay", "a") if getattr(result, "A", None) is not None else ())
    out += [f"{p}.{a}" for p in result.point_names for a in attrs]
    return out + list(result.drive_names)


def curve(result: Any, name: str, drive_units: dict[str, str] | None = None) -> Curve:
    """The quantity ``name`` of ``result``: a measure, ``B.x`` … ``B.a``, or a drive's value
    (``drive_units``: each drive's unit, `rad` or the length unit; rad by default)."""
    length = result.metadata.get("length_unit", "mm")
    measures = getattr(result, "measures", {}) or {}
    if name in measures:
        unit = result.metadata.get("measure_units", {}).get(name, "")
        values, shown = _shown(np.asarray(measures[name], float), unit)
        return Curve(name, shown, values)
    if name in result.drive_names:
        unit = (drive_units or {}).get(name, "rad")
        values, shown = _shown(result.Phi[1 + result.drive_names.index(name)], unit)
        return Curve(name, shown, values)
    point, _, attr = name.rpartition(".")
    if point in result.point_names and attr in _POINT_ATTRS:
        axis, order = _POINT_ATTRS[attr]
        source = (result.P, getattr(result, "V", None), getattr(result, "A", None))[order]
        if source is None:
            what = "velocities" if order == 1 else "accelerations"
            raise UnknownQuantity(name, known_quantities(result),
                                  f"this run did not compute the points' {what}")
        xy = source[:, result.point_names.index(point)]
        values = np.hypot(xy[:, 0], xy[:, 1]) if axis is None else xy[:, axis]
        unit = (length, f"{length}/s", f"{length}/s^2")[order]
        return Curve(name, unit, values)
    raise UnknownQuantity(name, known_quantities(result))


def x_axis(result: Any, name: str, drive_units: dict[str, str] | None = None) -> Curve:
    """The x axis: ``t`` (the times, s) or a drive's value."""
    if name == "t":
        return Curve("t", "s", result.times)
    if name in result.drive_names:
        return curve(result, name, drive_units)
    raise UnknownQuantity(name, ["t", *result.drive_names])


def plot_figure(result: Any, y: list[str], x: str = "t", *,
                drive_units: dict[str, str] | None = None, size: tuple[int, int] = (800, 500),
                dpi: float = 100.0):
    """The matplotlib Figure (Agg canvas): one panel per unit, its curves together."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    xs = x_axis(result, x, drive_units)
    curves = [curve(result, n, drive_units) for n in y]
    groups: dict[str, list[Curve]] = {}
    for c in curves:
        groups.setdefault(c.unit, []).append(c)
    valid = np.asarray(result.valid, bool)
    fig = Figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(groups), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (unit, group) in zip(axes, groups.items()):
        for c in group:
            ax.plot(xs.values, np.where(valid, c.values, np.nan), label=c.label, lw=1.5)
        ax.set_ylabel(unit if unit != "1" else "(plain number)")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    axes[-1].set_xlabel("t (s)" if x == "t" else f"{x} ({xs.unit})")
    name = result.metadata.get("mechanism", "")
    if name:
        axes[0].set_title(f"`{name}`", fontsize="medium")
    fig.tight_layout()
    return fig


def write_plot(result: Any, path: str | Path, y: list[str], x: str = "t", *,
               drive_units: dict[str, str] | None = None, size: tuple[int, int] = (800, 500),
               dpi: float = 100.0) -> Path:
    """Write the plot (.png or .svg, atomically)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in PLOT_FORMATS:
        raise ValueError(f"`{path}`: a plot is written as .png or .svg")
    fig = plot_figure(result, y, x, drive_units=drive_units, size=size, dpi=dpi)

    def write(f) -> None:  # (the same run writes the same bytes: no date, no random ids)
        save_picture(fig, f, suffix[1:])

    atomic_write(path, write)
    return path
