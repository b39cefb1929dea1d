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

__all__ = ["RESULT_FORMAT", "DesignResults", "Result", "ResultFileError", "read_result"]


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
              progress: Progress | None, sync: bool) -> None:
    _flag(compress, "compress")
    _flag(sync, "sync")
    atomic_write(path, lambda f: write_npz(f, arrays, compress=compress, progress=progress),
                 sync=sync)


def _flag(value: Any, name: str) -> None:
    if not isinstance(value, bool):
        raise TypeError(f"{name} is True or False, not {value!r}")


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
    #: velocities and accelerations (``simulate(derivatives=True)``, ``mechc run
    #: --derivatives``), else None: ``V``, ``A`` (samples, points, 2) in the length unit per s
    #: (per s²); ``Omega``, ``Alpha`` (samples, bodies) in rad/s (rad/s²) of the bodies
    #: ``body_names`` (docs/results.md)
    V: np.ndarray | None = field(default=None, repr=False, compare=False)
    A: np.ndarray | None = field(default=None, repr=False, compare=False)
    Omega: np.ndarray | None = field(default=None, repr=False, compare=False)
    Alpha: np.ndarray | None = field(default=None, repr=False, compare=False)
    body_names: tuple[str, ...] = field(default=(), compare=False)
    #: the mechanism's `measure`s: name -> (samples,), in ``metadata["measure_units"]``
    measures: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def times(self) -> np.ndarray:
        return self.Phi[0]

    @classmethod
    def load(cls, path: str | Path) -> Result:
        """Read a result file written by ``mechc run`` or :meth:`save` (ResultFileError, a
        ValueError naming the path and the reason, for anything else; a batch's file is
        read by ``DesignResults.load`` or ``mechc.load_result``)."""
        r = read_result(path)
        if not isinstance(r, cls):
            raise ResultFileError(path, "it holds a batch of designs (DesignResults.save): "
                                        "read it with DesignResults.load or mechc.load_result")
        return r

    def __repr__(self) -> str:
        return "\n".join(_summary(self))

    def _repr_html_(self) -> str:
        return _html(self)

    def to_xarray(self):
        """The arrays as an ``xarray.Dataset``: ``P`` (time, point, xy), ``valid`` (time),
        ``Phi`` (drive, time: the drive values without the times row), ``wheel_angles``
        (time, wheel), the measures as ``M`` (measure, time; a ``measure_unit`` coordinate),
        named coordinates, and units and the mechc version in ``attrs``."""
        return _dataset(self)

    def point(self, name: str) -> np.ndarray:
        """The path of one point: (samples, 2)."""
        return self.P[:, _index(self.point_names, name)]

    def arrays(self) -> dict[str, np.ndarray]:
        return {"P": self.P, "point_names": np.array(self.point_names, dtype=str),
                "Phi": self.Phi, "drive_names": np.array(self.drive_names, dtype=str),
                "wheel_angles": self.wheel_angles,
                "wheel_names": np.array(self.wheel_names, dtype=str), **self.structure,
                "valid": self.valid, **_measure_arrays(self.measures, self.P.shape[:1]),
                "metadata": np.array(json.dumps(self.metadata)), **_derivative_arrays(self)}

    def save(self, path: str | Path, compress: bool = False, *,
             progress: Progress | None = None, sync: bool = False) -> Path:
        """Write the `.npz` result file (atomically: a failing or interrupted save leaves no
        partial file under the name). It is not compressed unless ``compress`` (deflate
        halves a result's size and takes 30 times longer); ``progress(done, total)`` is
        called with the bytes of array data written so far; ``sync`` waits until the file
        is on the disk (fsync), safe from a crash of the machine too (docs/results.md)."""
        path = _target(path, "save", ".npz")
        _save_npz(path, self.arrays(), compress, progress, sync)
        return path

    def save_csv(self, path: str | Path, *, progress: Progress | None = None,
                 sync: bool = False) -> Path:
        """Write a tidy CSV: one row per (time, point) with x and y; ``progress(done,
        total)`` is called with the samples written so far; ``sync`` as in :meth:`save`."""
        path = _target(path, "save_csv", ".csv")
        _flag(sync, "sync")
        atomic_write(path, lambda f: _write_csv(f, self.times, self.P, self.point_names,
                                                progress), sync=sync)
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
    #: how the designs were computed: "vectorised" (every sketch at once, with numpy) or
    #: "one-by-one" (the compiler per design; ``metadata["path_reason"]`` says why)
    path: str = "vectorised"
    #: as Result's, with a leading design axis (None when not computed)
    V: np.ndarray | None = field(default=None, repr=False, compare=False)
    A: np.ndarray | None = field(default=None, repr=False, compare=False)
    Omega: np.ndarray | None = field(default=None, repr=False, compare=False)
    Alpha: np.ndarray | None = field(default=None, repr=False, compare=False)
    body_names: tuple[str, ...] = field(default=(), compare=False)
    #: the `measure`s: name -> (designs, samples)
    measures: dict = field(default_factory=dict, repr=False, compare=False)

    def __len__(self) -> int:
        return self.P.shape[0]

    @classmethod
    def load(cls, path: str | Path) -> DesignResults:
        """Read a file written by :meth:`save` (ResultFileError otherwise)."""
        r = read_result(path)
        if not isinstance(r, cls):
            raise ResultFileError(path, "it holds one design (Result.save, mechc run): read "
                                        "it with Result.load or mechc.load_result")
        return r

    def __repr__(self) -> str:
        return "\n".join(_summary(self))

    def _repr_html_(self) -> str:
        return _html(self)

    def to_xarray(self):
        """As :meth:`Result.to_xarray`, with a leading ``design`` dimension and each design
        param as a coordinate along it."""
        return _dataset(self)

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
        rates = {k: (None if getattr(self, k) is None else getattr(self, k)[d])
                 for k in _RATES}
        return Result(self.P[d], self.Phi[d], self.valid[d], self.point_names,
                      self.drive_names, self.wheel_angles[d], self.wheel_names, structure, meta,
                      body_names=self.body_names, **rates,
                      measures={k: v[d] for k, v in self.measures.items()})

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
             progress: Progress | None = None, sync: bool = False) -> Path:
        """Write one `.npz` with a leading design axis, plus a `param_names`/`params` table
        (``compress``, ``progress`` and ``sync`` as in :meth:`Result.save`)."""
        path = _target(path, "save", ".npz")
        names = sorted(self.params)
        arrays = {"P": self.P, "point_names": np.array(self.point_names, dtype=str),
                  "Phi": self.Phi, "drive_names": np.array(self.drive_names, dtype=str),
                  "wheel_angles": self.wheel_angles,
                  "wheel_names": np.array(self.wheel_names, dtype=str), **self.structure,
                  "valid": self.valid, "param_names": np.array(names, dtype=str),
                  "params": np.stack([self.params[n] for n in names], axis=1)
                  if names else np.zeros((len(self), 0)),
                  **_measure_arrays(self.measures, self.P.shape[:2]),
                  "metadata": np.array(json.dumps(self.metadata)), **_derivative_arrays(self)}
        _save_npz(path, arrays, compress, progress, sync)
        return path


# ---- reading a result file back, summaries, xarray -------------------------------------------

#: the result file's format: files without ``format_version`` in their metadata are format 1;
#: a file of a later format is refused (a newer mechc wrote it)
RESULT_FORMAT = 1

_NAMES = ("point_names", "drive_names", "wheel_names")
#: the derivative arrays: in a file only when they were computed (with ``body_names``)
_RATES = ("V", "A", "Omega", "Alpha")


def _derivative_arrays(r) -> dict[str, np.ndarray]:
    """The derivative arrays of a Result or DesignResults for its file (none when absent)."""
    if r.V is None:
        return {}
    return {"V": r.V, "A": r.A, "Omega": r.Omega, "Alpha": r.Alpha,
            "body_names": np.array(r.body_names, dtype=str)}
_REQUIRED = ("P", "Phi", "valid", "wheel_angles", "metadata", *_NAMES)


class ResultFileError(ValueError):
    """A file that cannot be read as a mechc result file: ``path`` and ``reason``."""

    def __init__(self, path, reason: str):
        self.path, self.reason = path, reason
        super().__init__(f"cannot read `{path}` as a mechc result: {reason}")


def read_result(path: str | Path) -> Result | DesignResults:
    """A result file (`.npz`) read back as the Result (or, for a batch, the DesignResults)
    that was saved: arrays, names, metadata and structure matrices."""
    import zipfile

    if isinstance(path, bytes) or not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"a result file is named by a path (a str or a Path), not "
                        f"{type(path).__name__}")
    p = Path(path)
    if p.is_dir():
        raise ResultFileError(path, "it is a folder")
    if not p.exists():
        raise ResultFileError(path, "no such file")
    try:
        z = np.load(p, allow_pickle=False)
    except PermissionError as exc:
        raise ResultFileError(path, exc.strerror or str(exc)) from None
    except (zipfile.BadZipFile, EOFError, OSError, ValueError):
        raise ResultFileError(path, "it is not an .npz file") from None
    if not isinstance(z, np.lib.npyio.NpzFile):  # a single array (.npy)
        raise ResultFileError(path, "it is a single array (.npy), not an .npz file")
    try:
        with z:
            arrays = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, EOFError, OSError, ValueError) as exc:
        raise ResultFileError(path, f"mechc did not write it (an array in it cannot be "
                                    f"read: {exc})") from None
    missing = [k for k in _REQUIRED if k not in arrays]
    if missing:
        raise ResultFileError(path, "mechc did not write it (no " + ", ".join(
            f"`{k}`" for k in missing) + " array)")
    try:
        meta = json.loads(str(arrays["metadata"][()]))
        if not isinstance(meta, dict) or "mechc_version" not in meta:
            raise ValueError
    except (ValueError, TypeError, IndexError):
        raise ResultFileError(path, "mechc did not write it (its `metadata` is not mechc's)") \
            from None
    version = meta.get("format_version", 1)
    if not isinstance(version, int) or version > RESULT_FORMAT:
        raise ResultFileError(path, f"it is in result format {version}, written by mechc "
                                    f"{meta.get('mechc_version')}; this mechc reads format "
                                    f"{RESULT_FORMAT} and older: upgrade mechc")
    for k in (*_NAMES, *(("param_names",) if "param_names" in arrays else ())):
        if arrays[k].ndim != 1 or arrays[k].dtype.kind != "U":
            raise ResultFileError(path, f"mechc did not write it (its `{k}` is not a list of "
                                        f"names)")
    names = {k: tuple(str(x) for x in arrays[k].tolist()) for k in _NAMES}
    structure = {k: arrays[k] for k in ("B", "D", "S", "I", "W") if k in arrays}
    P = arrays["P"]
    batch = "param_names" in arrays
    if P.ndim != (4 if batch else 3) or P.shape[-2:] != (len(names["point_names"]), 2):
        raise ResultFileError(path, f"its `P` has shape {P.shape}, not (samples, "
                                    f"{len(names['point_names'])} points, 2)"
                              + (" with a leading design axis" if batch else ""))
    misfit = _misfit(arrays, P.shape[:-2], len(names["drive_names"]),
                     len(names["wheel_names"]), len(names["point_names"]))
    if misfit:
        raise ResultFileError(path, f"mechc did not write it (its {misfit})")
    rates = _read_rates(path, arrays, P.shape[:-2], len(names["point_names"]))
    common = (P, arrays["Phi"], arrays["valid"], names["point_names"], names["drive_names"],
              arrays["wheel_angles"], names["wheel_names"])
    measures = _read_measures(path, arrays, P.shape[:-2])
    if not batch:
        return Result(*common, structure, meta, measures=measures, **rates)
    pnames = [str(x) for x in arrays["param_names"].tolist()]
    table = arrays.get("params", np.zeros((P.shape[0], 0)))
    params = {n: table[:, i] for i, n in enumerate(pnames)}
    return DesignResults(*common, params, structure, meta,
                         path="one-by-one" if "path_reason" in meta else "vectorised",
                         measures=measures, **rates)


def _read_rates(path, arrays: dict[str, np.ndarray], lead: tuple[int, ...],
                points: int) -> dict:
    """The derivative arrays of a file (none in a file written without them), checked
    against its `P` and its `body_names`."""
    present = [k for k in (*_RATES, "body_names") if k in arrays]
    if not present:
        return {}
    if len(present) < len(_RATES) + 1:
        missing = ", ".join(f"`{k}`" for k in (*_RATES, "body_names") if k not in arrays)
        raise ResultFileError(path, f"mechc did not write it (it has {present[0]} but no "
                                    f"{missing})")
    bn = arrays["body_names"]
    if bn.ndim != 1 or bn.dtype.kind != "U":
        raise ResultFileError(path, "mechc did not write it (its `body_names` is not a list "
                                    "of names)")
    bodies = tuple(str(x) for x in bn.tolist())
    want = {"V": (*lead, points, 2), "A": (*lead, points, 2), "Omega": (*lead, len(bodies)),
            "Alpha": (*lead, len(bodies))}
    for k, shape in want.items():
        a = arrays[k]
        if a.shape != shape or a.dtype.kind != "f":
            raise ResultFileError(path, f"mechc did not write it (its `{k}` has shape "
                                        f"{a.shape}, {a.dtype}, not shape {shape} as its `P` "
                                        f"and names say)")
    return {"V": arrays["V"], "A": arrays["A"], "Omega": arrays["Omega"],
            "Alpha": arrays["Alpha"], "body_names": bodies}


def _measure_arrays(measures: dict, lead: tuple[int, ...]) -> dict[str, np.ndarray]:
    """The result file's `measure_names` and `M` ((designs,) measures, samples), when there are
    measures (a file without them has neither)."""
    if not measures:
        return {}
    names = list(measures)
    M = np.stack([np.broadcast_to(np.asarray(measures[n], float), lead) for n in names],
                 axis=len(lead) - 1)
    return {"measure_names": np.array(names, dtype=str), "M": M}


def _read_measures(path, arrays: dict[str, np.ndarray], lead: tuple[int, ...]) -> dict:
    if "measure_names" not in arrays and "M" not in arrays:
        return {}
    names, M = arrays.get("measure_names"), arrays.get("M")
    if names is None or M is None or names.ndim != 1 or names.dtype.kind != "U":
        raise ResultFileError(path, "mechc did not write it (its `measure_names` and `M` do "
                                    "not go together)")
    want = (*lead[:-1], names.shape[0], lead[-1])
    if M.shape != want or M.dtype.kind != "f":
        raise ResultFileError(path, f"mechc did not write it (its `M` has shape {M.shape}, "
                                    f"not {want})")
    axis = len(lead) - 1
    return {str(n): np.take(M, i, axis=axis) for i, n in enumerate(names.tolist())}


def _misfit(arrays: dict[str, np.ndarray], lead: tuple[int, ...], drives: int, wheels: int,
            points: int) -> str | None:
    """What of a result file's arrays does not fit its `P` (``lead``: its shape before the
    points, (samples,) or (designs, samples)) and its names, or None: a file that mechc did
    not write whole must not load into a Result that fails later."""
    designs, samples = lead[:-1], lead[-1]
    want = {"Phi": ((*designs, drives + 1, samples), "f"), "valid": (lead, "b"),
            "wheel_angles": ((*lead, wheels), "f")}
    if "B" in arrays:
        want["B"] = ((arrays["B"].shape[:1] or (-1,)) + (points,), "iub")
    if "D" in arrays:
        want["D"] = ((*designs, points, points), "f")
    for k in ("S", "I", "W"):
        if k in arrays:
            want[k] = (arrays[k].shape if arrays[k].ndim == 2 else (-1, -1), "iufb")
    if "param_names" in arrays:
        want["params"] = ((*designs, len(arrays["param_names"])), "f")
    for k, (shape, kinds) in want.items():
        a = arrays.get(k)
        if a is None and k == "params":
            continue
        if a is None or a.shape != shape or a.dtype.kind not in kinds:
            got = "no array" if a is None else f"shape {a.shape}, {a.dtype}"
            return f"`{k}` has {got}, not shape {shape} as its `P` and names say"
    return None


def _names(names, most: int = 8) -> str:
    shown = ", ".join(names[:most])
    return shown + (f", … ({len(names)} in all)" if len(names) > most else "")


def _rows(r) -> list[tuple[str, str]]:
    """The summary of a Result or DesignResults as (what, value) rows."""
    meta = r.metadata
    batch = isinstance(r, DesignResults)
    times = r.Phi[0, 0] if batch else r.Phi[0]
    unit = meta.get("length_unit", "?")
    span = f"t = {times[0]:g} .. {times[-1]:g} s" if times.size else "no samples"
    rows = [("mechanism", f"`{meta.get('mechanism', '?')}` ({meta.get('source', '?')})")]
    if batch:
        bad = len(meta.get("invalid_designs", []))
        rows.append(("designs", f"{len(r)} ({r.path}" + (f", {bad} rejected" if bad else "")
                     + ")"))
        rows.append(("params", ", ".join(
            f"{k} {np.min(v):g} .. {np.max(v):g}" if len(v) and np.ptp(v) else
            f"{k} {v[0]:g}" if len(v) else k for k, v in r.params.items()) or "none"))
    n_valid, n_all = int(r.valid.sum()), int(r.valid.size)
    frac = f"{100 * n_valid / n_all:.4g} %" if n_all else "-"
    rows.append(("samples", f"{times.shape[0]}{' each' if batch else ''}, {span}"))
    rows.append(("valid", f"{n_valid}/{n_all} samples ({frac})"))
    rows.append(("points", f"{len(r.point_names)} in {unit}: {_names(r.point_names)}"))
    if r.drive_names:
        rows.append(("drives", f"{len(r.drive_names)} (rad, or {unit} for a linear one): "
                               f"{_names(r.drive_names)}"))
    if r.wheel_names:
        rows.append(("wheels", f"{len(r.wheel_names)} (angles in rad): "
                               f"{_names(r.wheel_names)}"))
    if r.V is not None:
        rows.append(("derivatives", f"V, A of every point ({unit}/s, {unit}/s²); Omega, "
                                    f"Alpha of {len(r.body_names)} bodies (rad/s, rad/s²)"))
    return rows


def _summary(r) -> list[str]:
    rows = _rows(r)
    return [f"mechc.{type(r).__name__}"] + [f"  {k}: {v}" for k, v in rows]


def _html(r) -> str:
    import html

    body = "".join(f"<tr><th style=\"text-align:left\">{html.escape(k)}</th>"
                   f"<td style=\"text-align:left\">{html.escape(v)}</td></tr>" for k, v in _rows(r))
    return (f"<table><caption style=\"text-align:left\"><b>mechc."
            f"{html.escape(type(r).__name__)}</b></caption>{body}</table>")


def _dataset(r):
    try:
        import xarray as xr
    except ImportError:
        raise ImportError("to_xarray needs xarray, which is not installed: "
                          "pip install 'mechc[xarray]' (or pip install xarray)") from None
    meta = r.metadata
    unit = meta.get("length_unit", "")
    batch = isinstance(r, DesignResults)
    lead = ("design",) if batch else ()
    times = r.Phi[0, 0] if batch else r.Phi[0]
    phi = r.Phi[:, 1:] if batch else r.Phi[1:]
    coords = {"time": ("time", times, {"units": "s"}),
                              "point": np.array(r.point_names, dtype=str), "xy": ["x", "y"],
                              "drive": np.array(r.drive_names, dtype=str),
                              "wheel": np.array(r.wheel_names, dtype=str)}
    if batch:
        coords["design"] = np.arange(len(r))
        for k, v in r.params.items():
            coords[k] = ("design", np.asarray(v))
    data = {"P": (lead + ("time", "point", "xy"), r.P, {"units": unit}),
            "valid": (lead + ("time",), r.valid),
            "Phi": (lead + ("drive", "time"), phi,
                    {"units": f"rad (rotary drives) or {unit} (linear drives)"}),
            "wheel_angles": (lead + ("time", "wheel"), r.wheel_angles, {"units": "rad"})}
    if r.V is not None:
        coords["body"] = np.array(r.body_names, dtype=str)
        data.update({
            "V": (lead + ("time", "point", "xy"), r.V, {"units": f"{unit}/s"}),
            "A": (lead + ("time", "point", "xy"), r.A, {"units": f"{unit}/s^2"}),
            "Omega": (lead + ("time", "body"), r.Omega, {"units": "rad/s"}),
            "Alpha": (lead + ("time", "body"), r.Alpha, {"units": "rad/s^2"})})
    if r.measures:  # (as the result file's `M`: a `measure` dimension, units beside it)
        names = list(r.measures)
        units = meta.get("measure_units", {})
        coords["measure"] = np.array(names, dtype=str)
        if "measure_unit" not in coords:  # (a batch's param of that name keeps it)
            coords["measure_unit"] = ("measure", np.array([units.get(n, "") for n in names],
                                                          dtype=str))
        M = _measure_arrays(r.measures, r.P.shape[:-2])["M"]
        data["M"] = (lead + ("measure", "time"), M,
                     {"units": [units.get(n, "") for n in names]})
    attrs = {k: meta[k] for k in ("mechanism", "source", "length_unit", "steps")
             if isinstance(meta.get(k), (str, int, float))}
    attrs["mechc_version"] = str(meta.get("mechc_version", "unknown"))
    return xr.Dataset(data, coords=coords, attrs=attrs)
