"""What a worker does with one chunk: draw its designs, simulate them with the batch API
(``Mechanism.simulate(params=…, allow_partial=True)``), label them, pad them to the dataset's
dimensions and write them to the store, the chunk's marker last. A filtered run first
*stages* each chunk of candidates (the kept designs of that chunk, in their topology's own
shapes, as one `.npz` blob in ``_staging/``), then *compacts* the first N kept designs of each
topology, in candidate order, into the arrays.

Every function here takes the run's context as a JSON string (``Context``), so that a task is
a plain call with small arguments on any dask worker.
"""

from __future__ import annotations

import contextlib
import io
import json
import warnings
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .labels import fourbar_joints, grashof, labels
from .sampling import Ranges, draw
from .spec import SampleSpec, load_topology
from .store import ENCODED_ORDER, Layout, open_store, write_chunk

__all__ = ["Context", "choose_backends", "compact_chunk", "compute_chunk", "load_kernels",
           "run_chunk", "simulate_candidates",
           "stage_chunk", "write_rows"]


@dataclass(frozen=True)
class Context:
    url: str
    spec: SampleSpec
    layout: Layout
    #: per topology: the column of each of its sampled params in ``params``
    columns: tuple[tuple[int, ...], ...]
    #: per topology: the row of each of its measures (in its own order) in ``M``
    measure_rows: tuple[tuple[int, ...], ...] = ()
    #: per topology: the backend every chunk runs on, chosen once for the run
    #: (:func:`choose_backends`; empty: each chunk's own "auto")
    backends: tuple[str, ...] = ()

    def to_json(self) -> str:
        return json.dumps({"url": self.url, "spec": json.loads(self.spec.to_json()),
                           "layout": self.layout.__dict__, "columns": self.columns,
                           "measure_rows": self.measure_rows, "backends": self.backends})

    def backend(self, t: int) -> str:
        return self.backends[t] if self.backends else "auto"


@lru_cache(maxsize=8)
def _context(text: str) -> Context:
    d = json.loads(text)
    return Context(d["url"], SampleSpec.from_json(json.dumps(d["spec"])), Layout(**d["layout"]),
                   tuple(tuple(c) for c in d["columns"]),
                   tuple(tuple(r) for r in d.get("measure_rows", ())),
                   tuple(d.get("backends", ())))


def _ranges(spec: SampleSpec, t: int) -> Ranges:
    names, low, high = spec.ranges[t]
    return Ranges(tuple(names), tuple(low), tuple(high))


def candidates(spec: SampleSpec, t: int, start: int, stop: int) -> np.ndarray:
    """The param values of candidates ``start`` … ``stop − 1`` of topology t, drawn chunk by
    chunk of candidates (as the sampling plan numbers them)."""
    c = spec.chunk
    parts = []
    for a in range(start - start % c, stop, c):
        rows = draw(_ranges(spec, t), spec.method, spec.seed, t, a, a + c, c, spec.n)
        parts.append(rows[max(start - a, 0):stop - a])
    k = len(spec.ranges[t][0])
    return np.concatenate(parts) if parts else np.zeros((0, k))


def choose_backends(spec: SampleSpec, designs: int) -> tuple[str, ...]:
    """The backend of each topology for the whole run: ``$MECHC_BACKEND`` if set, else
    "compiled" where the run's work (``designs`` × samples) pays for loading or compiling its
    kernels (``compiled.pays``, as "auto" judges one batch), else "numpy". Chosen once, not
    per chunk: a chunk is too small to pay for them alone, so each chunk's own "auto" ran
    numpy even where the whole run pays many times over; and every chunk on the same
    backend keeps the run's bytes the same whatever the workers."""
    from ..runtime.backends import backend_name, choose_backend

    asked = backend_name(None)  # ($MECHC_BACKEND, else "auto")
    return tuple(choose_backend(load_topology(top).plan, designs, spec.steps, asked)
                 for top in spec.topologies)


def load_kernels(spec: SampleSpec, t: int) -> None:
    """Topology t's compiled kernels (closed forms and numeric blocks) loaded in this process:
    one tiny compiled run of its sketch (a sketch that does not run is left to the chunks)."""
    from ..errors import MechcError

    mech = load_topology(spec.topologies[t])
    with warnings.catch_warnings(), contextlib.suppress(MechcError):
        warnings.simplefilter("ignore")
        mech.simulate(2, spec.durations[t], allow_partial=True, backend="compiled")


def simulate_candidates(spec: SampleSpec, t: int, values: np.ndarray,
                        backend: str = "auto") -> dict[str, np.ndarray]:
    """Simulate the designs ``values`` (designs, k) of topology t on ``backend``: their arrays
    in the topology's own shapes, with their labels."""
    from ..errors import SimulationError

    mech = load_topology(spec.topologies[t])
    names = spec.ranges[t][0]
    steps, duration = spec.steps, spec.durations[t]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # (SlowBatchWarning: the chunk's summary says so)
        try:
            res = [_arrays(mech.simulate(steps, duration, allow_partial=True,
                                         params={n: values[:, i] for i, n in enumerate(names)},
                                         backend=backend),
                           mech.model)]
        except SimulationError:  # (a failure that allow_partial does not cover: M0605 …)
            res = [_alone(mech, steps, duration, names, row, backend) for row in values]
    out = res[0] if len(res) == 1 else _concat(res)
    out["params"] = np.asarray(values, dtype=float).reshape(len(values), len(names))
    out.update(labels(out["valid"]))
    out["grashof"] = grashof(out["D"], fourbar_joints(mech.model))
    return out


def _arrays(r, model) -> dict[str, np.ndarray]:
    D = r.structure["D"]
    out = {"P": r.P, "valid": r.valid, "Phi": r.Phi, "wheel_angles": r.wheel_angles,
           "D": np.broadcast_to(D, (len(r), *D.shape[-2:])),
           "path": np.full(len(r), r.path == "one-by-one")}
    if model.measures:  # (designs, the model's measures in its order, samples)
        out["M"] = np.stack([np.broadcast_to(np.asarray(r.measures[m.name], float),
                                             r.valid.shape) for m in model.measures], axis=1)
    return out


def _alone(mech, steps, duration, names, row, backend: str = "auto") -> dict[str, np.ndarray]:
    """One design on its own; one that cannot be run at all is kept as never assembled, its
    arrays NaN (the times kept)."""
    from ..errors import SimulationError
    from ..simulate import sample_times

    try:
        return _arrays(mech.simulate(steps, duration, allow_partial=True,
                                     params={n: [row[i]] for i, n in enumerate(names)},
                                     backend=backend),
                       mech.model)
    except SimulationError:
        m = mech.model
        n, a, w = len(m.points), len(m.drives), len(m.wheels)
        Phi = np.full((1, a + 1, steps), np.nan)
        Phi[0, 0] = sample_times(steps, duration)
        out = {"P": np.full((1, steps, n, 2), np.nan), "valid": np.zeros((1, steps), bool),
               "Phi": Phi, "wheel_angles": np.full((1, steps, w), np.nan),
               "D": np.full((1, n, n), np.nan), "path": np.zeros(1, bool)}
        if m.measures:
            out["M"] = np.full((1, len(m.measures), steps), np.nan)
        return out


def _fit(a: np.ndarray, shape: tuple[int, ...], order: tuple[int, ...] | None = None
         ) -> np.ndarray:
    """``a`` padded with NaN to ``shape`` (``a`` itself when it has that shape); ``order``:
    the new array is laid out in memory in that order of its axes (``ENCODED_ORDER``)."""
    if a.shape == shape:
        return a
    out = _empty(shape, order, np.nan)
    out[tuple(slice(0, s) for s in a.shape)] = a
    return out


def _empty(shape: tuple[int, ...], order: tuple[int, ...] | None, fill) -> np.ndarray:
    """An array of ``shape`` whose memory is in the axes' ``order`` (the store encodes it
    from there with no copy), filled with ``fill``."""
    if order is None:
        return np.full(shape, fill)
    inverse = tuple(int(i) for i in np.argsort(order))
    return np.full(tuple(shape[i] for i in order), fill).transpose(inverse)


def _pad(ctx: Context, t: int, got: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The topology's arrays padded to the dataset's dimensions (NaN, or −1 for integers)."""
    L = ctx.layout
    c = got["valid"].shape[0]
    columns = list(ctx.columns[t])
    if columns == list(range(L.params)):
        params = got["params"]
    else:
        params = np.full((c, L.params), np.nan)
        params[:, columns] = got["params"]
    out = {"P": _fit(got["P"], (c, L.samples, L.points, 2), ENCODED_ORDER["P"]),
           "valid": got["valid"],
           "Phi": _fit(got["Phi"], (c, L.drives + 1, L.samples)),
           "D": _fit(got["D"], (c, L.points, L.points)), "params": params,
           "design_topology": np.full(c, t, dtype=np.int16), "candidate": got["candidate"]}
    if L.wheels:
        out["wheel_angles"] = _fit(got["wheel_angles"], (c, L.samples, L.wheels))
    if L.measures:
        out["M"] = _rows(got.get("M"), list(ctx.measure_rows[t]), (c, L.measures, L.samples))
    for k in ("assembly", "lockup", "valid_runs", "branch_defect", "grashof"):
        out[k] = got[k]
    return out


def _rows(m: np.ndarray | None, rows: list[int], shape: tuple[int, ...]) -> np.ndarray:
    """A topology's measures ``m`` (designs, its measures, samples) at their ``rows`` of the
    dataset's ``M`` (NaN for the measures it does not have)."""
    if m is not None and rows == list(range(shape[1])):
        return m
    out = np.full(shape, np.nan)
    if m is not None and rows:
        out[:, rows] = m
    return out


def _concat(parts: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    if len(parts) == 1:
        return parts[0]
    out = {}
    for k in parts[0]:
        order = ENCODED_ORDER.get(k)
        if order is None:
            out[k] = np.concatenate([p[k] for p in parts])
            continue
        rows = sum(p[k].shape[0] for p in parts)
        whole = _empty((rows, *parts[0][k].shape[1:]), order, 0.0)
        at = 0
        for p in parts:
            whole[at:at + p[k].shape[0]] = p[k]
            at += p[k].shape[0]
        out[k] = whole
    return out


def _summary(j: int, rows: dict[str, np.ndarray], slow: bool) -> dict:
    a = rows["assembly"]
    return {"chunk": j, "designs": len(a), "always": int((a == 2).sum()),
            "partly": int((a == 1).sum()), "never": int((a == 0).sum()), "slow": slow}


def compute_chunk(ctx_json: str, j: int) -> tuple[int, dict[str, np.ndarray], bool]:
    """An unfiltered run's chunk j, computed: (its first design, its rows, whether a design
    took the batch API's slow path). Global designs j·C … are topology-major, N a topology."""
    ctx = _context(ctx_json)
    spec, C = ctx.spec, ctx.layout.chunk
    start, stop = j * C, min(ctx.layout.designs, (j + 1) * C)
    parts, slow = [], False
    for t in range(start // spec.n, (stop - 1) // spec.n + 1):
        la, lb = max(start - t * spec.n, 0), min(stop - t * spec.n, spec.n)
        got = simulate_candidates(spec, t, candidates(spec, t, la, lb), ctx.backend(t))
        slow |= bool(got.pop("path").any())
        got["candidate"] = np.arange(la, lb, dtype=np.int64)
        parts.append(_pad(ctx, t, got))
    return start, _concat(parts), slow


def run_chunk(ctx_json: str, j: int) -> dict:
    """An unfiltered run's chunk j, computed and written (its marker last)."""
    start, rows, slow = compute_chunk(ctx_json, j)
    write_chunk(_context(ctx_json).url, j, start, rows)
    return _summary(j, rows, slow)


def write_rows(ctx_json: str, j: int, start: int, rows: dict[str, np.ndarray],
               slow: bool) -> dict:
    """Write a chunk computed by ``compute_chunk`` (its marker last); its summary."""
    write_chunk(_context(ctx_json).url, j, start, rows)
    return _summary(j, rows, slow)


def keep_mask(spec: SampleSpec, valid: np.ndarray) -> np.ndarray:
    """Which designs a filtered run keeps (--keep, --max-invalid-fraction)."""
    frac = 1.0 - valid.mean(axis=1) if valid.shape[1] else np.zeros(len(valid))
    keep = np.ones(len(valid), dtype=bool)
    if spec.keep == "valid":
        keep &= valid.all(axis=1)
    elif spec.keep == "partly":
        keep &= valid.any(axis=1)
    if spec.max_invalid_fraction is not None:
        keep &= frac <= spec.max_invalid_fraction
    return keep


def _staged(t: int, c: int) -> str:
    return f"t{t}_c{c}"


def stage_chunk(ctx_json: str, t: int, c: int) -> dict:
    """A filtered run's candidate chunk c of topology t: simulate it, keep what the filter
    keeps, write those designs under ``_staging/`` (the blob's ``kept`` attribute last)."""
    ctx = _context(ctx_json)
    spec, C = ctx.spec, ctx.spec.chunk
    got = simulate_candidates(spec, t, candidates(spec, t, c * C, (c + 1) * C), ctx.backend(t))
    slow = bool(got.pop("path").any())
    keep = keep_mask(spec, got["valid"])
    got["candidate"] = np.arange(c * C, (c + 1) * C, dtype=np.int64)
    # one object per staged chunk (an .npz's bytes): a chunk of candidates is a few writes
    buf = io.BytesIO()
    np.savez(buf, **{name: arr[keep] for name, arr in got.items()})
    data = np.frombuffer(buf.getvalue(), dtype=np.uint8)
    g = staging(ctx.url)
    a = g.create_array(_staged(t, c), shape=data.shape, chunks=data.shape, dtype="uint8",
                       compressors=None, overwrite=True, dimension_names=("byte",))
    a[...] = data
    a.attrs["kept"] = int(keep.sum())  # (last: the staged chunk's marker)
    return {"topology": t, "chunk": c, "kept": int(keep.sum()), "candidates": C, "slow": slow}


def staging(url: str):
    """The ``_staging`` group, created if need be (two workers may both find it missing:
    the one that loses the race opens the winner's)."""
    from zarr.errors import ContainsGroupError

    root = open_store(url)
    try:
        return root.require_group("_staging")
    except ContainsGroupError:
        return open_store(url)["_staging"]


def staged_counts(url: str, topologies: int) -> list[dict[int, int]]:
    """Per topology: candidate chunk -> designs kept, for the chunks staged whole."""
    out: list[dict[int, int]] = [{} for _ in range(topologies)]
    g = open_store(url, "r")
    if "_staging" not in g:
        return out
    for name, sub in g["_staging"].arrays():
        kept = sub.attrs.get("kept")
        t, c = (int(x[1:]) for x in name.split("_"))
        if kept is not None and t < topologies:
            out[t][c] = int(kept)
    return out


def compact_chunk(ctx_json: str, j: int, pieces: list[tuple[int, int, int, int]]) -> dict:
    """A filtered run's output chunk j from the staged rows ``pieces``: (topology, candidate
    chunk, first row, end row) in order."""
    ctx = _context(ctx_json)
    g = open_store(ctx.url, "r")["_staging"]
    parts = []
    for t, c, lo, hi in pieces:
        with np.load(io.BytesIO(np.asarray(g[_staged(t, c)][...]).tobytes())) as z:
            got = {name: z[name][lo:hi] for name in z.files}
        parts.append(_pad(ctx, t, got))
    rows = _concat(parts)
    write_chunk(ctx.url, j, j * ctx.layout.chunk, rows)
    return _summary(j, rows, False)
