"""Simulation results: the result file of spec §6, written atomically."""

from __future__ import annotations

import csv
import errno
import json
import math
import numbers
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .files import atomic_write, check_writable, output_error
from .npz import Progress, write_npz

__all__ = ["DesignResults", "Result"]


def _target(path, what: str, suffix: str) -> Path:
    """``path`` checked before anything is written: a str or a Path ending in ``suffix``,
    not a folder, in a folder that exists and may be written (TypeError, ValueError, or the
    OutputError, an OSError, that the writing would raise: "cannot write `OUT`: reason")."""
    if isinstance(path, bytes) or not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"{what} takes a file's path (a str or a Path), not "
                        f"{type(path).__name__}")
    path = Path(path)
    if path.is_dir():
        raise output_error(path, f"it is a folder: give the file's name, e.g. "
                                 f"`{path / ('result' + suffix)}`", errno.EISDIR)
    if path.suffix.lower() != suffix:
        raise ValueError(f"`{path}` must end in {suffix}")
    problem = check_writable(path)
    if problem is not None:
        raise problem
    return path


def _save_npz(path: Path, arrays: dict[str, Any], compress: bool,
              progress: Progress | None) -> None:
    if not isinstance(compress, bool):
        raise TypeError(f"compress is True or False, not {compress!r}")
    atomic_write(path, lambda f: write_npz(f, arrays, compress=compress, progress=progress))


#: Rows per block of the CSV writer (a block is one string of about 10 MB, and three Python
#: objects per row while it is formatted).
_CSV_BLOCK = 250_000


def _write_csv(f, times: np.ndarray, P: np.ndarray, names: tuple[str, ...],
               progress: Progress | None) -> None:
    """The tidy CSV (time, point, x, y; CRLF line ends, as the csv module writes them): a
    block of samples at a time through one `%` format of the whole block, which formats the
    same digits as ``f"{t:.9g}"`` and ``f"{x:.12g}"`` but without a Python call per row."""
    f.write(b"time,point,x,y\r\n")
    samples, points = P.shape[:2]
    if any(_needs_quoting(n) for n in names):  # (never a mechc name: kept for safety)
        _write_csv_rows(f, times, P, names)
        return
    row = "".join(f"%s,{n.replace('%', '%%')},%.12g,%.12g\r\n" for n in names)
    block = max(1, _CSV_BLOCK // max(1, points))  # (samples)
    for start in range(0, samples, block):
        n = min(samples, start + block) - start
        stamps = ("%.9g\n" * n % tuple(times[start:start + n].tolist())).split("\n")
        values = np.empty((n, points, 3), dtype=object)
        values[:, :, 0] = np.array(stamps[:n], dtype=object)[:, None]
        values[:, :, 1:] = P[start:start + n]
        f.write(((row * n) % tuple(values.reshape(-1).tolist())).encode("utf-8"))
        if progress is not None:
            progress(start + n, samples)


def _needs_quoting(name: str) -> bool:
    return any(c in name for c in ',"\r\n')


def _write_csv_rows(f, times: np.ndarray, P: np.ndarray, names: tuple[str, ...]) -> None:
    import io

    text = io.TextIOWrapper(f, encoding="utf-8", newline="")
    w = csv.writer(text)
    for s, t in enumerate(times):
        for i, name in enumerate(names):
            x, y = P[s, i]
            w.writerow([f"{t:.9g}", name, f"{x:.12g}", f"{y:.12g}"])
    text.flush()
    text.detach()


def _time(t):
    """A time in s to draw at: None, or a finite real number."""
    if t is not None and (isinstance(t, bool) or not isinstance(t, numbers.Real)):
        raise TypeError(f"t must be a time in s (a number) or None, not {t!r}")
    if t is not None and not math.isfinite(float(t)):
        raise ValueError(f"t must be a finite time in s, not {t}")
    return t


def _index(names: tuple[str, ...], name: str) -> int:
    if not isinstance(name, str):
        raise TypeError(f"a point is named by a str, not {type(name).__name__} ({name!r})")
    try:
        return names.index(name)
    except ValueError:
        raise KeyError(f"no point `{name}`; the points are " + ", ".join(names)) from None


@dataclass
class Result:
    """Positions and drive values of one design over time.

    ``P`` is (samples, points, 2) in the mechanism's length unit; ``Phi`` is (drives + 1,
    samples): row 0 the times in s, then each drive's value (rad, or the length unit).
    """

    P: np.ndarray
    Phi: np.ndarray
    valid: np.ndarray
    point_names: tuple[str, ...]
    drive_names: tuple[str, ...]
    wheel_angles: np.ndarray
    wheel_names: tuple[str, ...]
    structure: dict = field(default_factory=dict)  # B, D, S, I, W
    metadata: dict = field(default_factory=dict)
    #: the run's warnings (the compiler's M06xx diagnostics, such as slot overruns), set by
    #: mechc/simulate.py; kept in memory only, not written to the result file
    warnings: list = field(default_factory=list, repr=False, compare=False)

    @property
    def times(self) -> np.ndarray:
        return self.Phi[0]

    def point(self, name: str) -> np.ndarray:
        """The path of one point: (samples, 2)."""
        return self.P[:, _index(self.point_names, name)]

    def arrays(self) -> dict[str, np.ndarray]:
        return {"P": self.P, "point_names": np.array(self.point_names, dtype=str),
                "Phi": self.Phi, "drive_names": np.array(self.drive_names, dtype=str),
                "wheel_angles": self.wheel_angles,
                "wheel_names": np.array(self.wheel_names, dtype=str), **self.structure,
                "valid": self.valid, "metadata": np.array(json.dumps(self.metadata))}

    def save(self, path: str | Path, compress: bool = False, *,
             progress: Progress | None = None) -> Path:
        """Write the `.npz` result file (atomically). It is not compressed unless
        ``compress`` (deflate halves a result's size and takes 30 times longer);
        ``progress(done, total)`` is called with the bytes of array data written so far."""
        path = _target(path, "save", ".npz")
        _save_npz(path, self.arrays(), compress, progress)
        return path

    def save_csv(self, path: str | Path, *, progress: Progress | None = None) -> Path:
        """Write a tidy CSV: one row per (time, point) with x and y; ``progress(done,
        total)`` is called with the samples written so far."""
        path = _target(path, "save_csv", ".csv")
        atomic_write(path, lambda f: _write_csv(f, self.times, self.P, self.point_names,
                                                progress))
        return path

    def animate(self, path: str | Path | None = None, **opts):
        """The motion as a matplotlib animation (a ``FuncAnimation``, which a notebook shows as
        a player); with ``path`` (.gif, .mp4 or .html) the file is written too. Options:
        ``fps``, ``frames``, ``size`` (pixels), ``dpi``, ``loop``, ``trace``, ``labels``
        (docs/animation.md)."""
        from .draw import animate

        return animate(self, path, **opts)

    def plot(self, t: float | None = None, **opts):
        """A still at the sample nearest to time ``t`` (default: the first) as a matplotlib
        ``Figure``; ``path=`` (.png or .svg) writes it too."""
        from .draw import plot

        return plot(self, _time(t), **opts)


@dataclass
class DesignResults:
    """Many designs of one mechanism, simulated together: every array has a leading design
    axis. ``P`` is (designs, samples, points, 2); ``Phi`` (designs, drives + 1, samples);
    ``valid`` (designs, samples); ``params`` the design values (name -> (designs,))."""

    P: np.ndarray
    Phi: np.ndarray
    valid: np.ndarray
    point_names: tuple[str, ...]
    drive_names: tuple[str, ...]
    wheel_angles: np.ndarray
    wheel_names: tuple[str, ...]
    params: dict
    structure: dict = field(default_factory=dict)  # B, S, I, W (shared) and D per design
    metadata: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return self.P.shape[0]

    def point(self, name: str) -> np.ndarray:
        """The paths of one point in every design: (designs, samples, 2)."""
        return self.P[:, :, _index(self.point_names, name)]

    def design(self, d: int) -> Result:
        """One design as a plain Result (``d`` counts from 0; negative counts from the end)."""
        if isinstance(d, bool) or not isinstance(d, numbers.Integral):
            raise TypeError(f"a design is chosen by its index (an int), not {d!r}")
        if not -len(self) <= d < len(self):
            raise IndexError(f"no design {d}: there are {len(self)} (0 .. {len(self) - 1})")
        d = int(d) % len(self)
        structure = {k: (v[d] if k == "D" else v) for k, v in self.structure.items()}
        meta = dict(self.metadata, design=d,
                    params={k: float(v[d]) for k, v in self.params.items()})
        return Result(self.P[d], self.Phi[d], self.valid[d], self.point_names,
                      self.drive_names, self.wheel_angles[d], self.wheel_names, structure, meta)

    def __getitem__(self, d: int) -> Result:
        return self.design(d)

    def _one(self, design: int | None) -> Result:
        if design is None:
            if len(self) != 1:
                raise ValueError(f"these are {len(self)} designs: pass design=d to draw one")
            design = 0
        return self.design(design)

    def animate(self, path: str | Path | None = None, *, design: int | None = None, **opts):
        """The animation of one design (``design=d``); see :meth:`Result.animate`."""
        return self._one(design).animate(path, **opts)

    def plot(self, t: float | None = None, *, design: int | None = None, **opts):
        """A still of one design (``design=d``); see :meth:`Result.plot`."""
        return self._one(design).plot(t, **opts)

    def save(self, path: str | Path, compress: bool = False, *,
             progress: Progress | None = None) -> Path:
        """Write one `.npz` with a leading design axis, plus a `param_names`/`params` table
        (``compress`` and ``progress`` as in :meth:`Result.save`)."""
        path = _target(path, "save", ".npz")
        names = sorted(self.params)
        arrays = {"P": self.P, "point_names": np.array(self.point_names, dtype=str),
                  "Phi": self.Phi, "drive_names": np.array(self.drive_names, dtype=str),
                  "wheel_angles": self.wheel_angles,
                  "wheel_names": np.array(self.wheel_names, dtype=str), **self.structure,
                  "valid": self.valid, "param_names": np.array(names, dtype=str),
                  "params": np.stack([self.params[n] for n in names], axis=1)
                  if names else np.zeros((len(self), 0)),
                  "metadata": np.array(json.dumps(self.metadata))}
        _save_npz(path, arrays, compress, progress)
        return path
