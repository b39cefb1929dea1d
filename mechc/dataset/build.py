"""A `mechc sample` run from its spec to a complete store: deciding whether OUT is new, the
same run to complete, or another run (refused unless ``force``); describing each topology
(names, structure matrices, constraint graph, which topologies are the same up to renaming);
and driving the chunks through an Engine, unfiltered (each chunk written directly) or
filtered (candidate chunks staged in order, then the first N kept designs of each topology
compacted). Progress is reported through a callback; nothing here prints.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .._version import __version__
from .engine import Engine
from .labels import ASSEMBLY, GRASHOF
from .spec import SampleSpec, load_topology
from .store import (
    FORMAT,
    Layout,
    StoreProblem,
    create,
    differences,
    done_chunks,
    missing_arrays,
    open_store,
    read_state,
    set_meta,
    set_state,
)
from .work import (
    Context,
    choose_backends,
    compact_chunk,
    compute_chunk,
    load_kernels,
    run_chunk,
    stage_chunk,
    staged_counts,
    staging,
    write_rows,
)

__all__ = ["Hopeless", "Outcome", "build", "describe"]


class Hopeless(Exception):
    """A filtered run cannot find N designs within its candidate limit: the topology, the
    candidates tried and the designs kept."""

    def __init__(self, topology: int, tried: int, kept: int, wanted: int, limit: int):
        super().__init__(f"topology {topology}: {kept} of {tried} candidates kept")
        self.topology, self.tried, self.kept, self.wanted, self.limit = (
            topology, tried, kept, wanted, limit)


@dataclass
class Outcome:
    designs: int
    chunks: int
    written: int  # chunks written by this command
    already: int  # chunks that were there
    seconds: float
    assembly: dict[str, int] = field(default_factory=dict)
    candidates: list[int] = field(default_factory=list)  # per topology, a filtered run's
    distinct: int = 1  # topologies up to renaming
    slow: bool = False


def _names(items) -> list[str]:
    return [x.name for x in items]


def describe(spec: SampleSpec) -> tuple[Layout, dict, dict[str, np.ndarray], tuple, tuple]:
    """The layout, the root's metadata, the per-topology arrays, each topology's param
    columns and the rows of its measures in ``M``, from the compiled topologies."""
    from ..compiler.graph_export import EDGE_KINDS, VERTEX_KINDS, edge_lists, same_topology
    from ..compiler.structure import structure_matrices

    mechs = [load_topology(t) for t in spec.topologies]
    names: list[str] = []
    for r in spec.ranges:
        names.extend(n for n in r[0] if n not in names)
    columns = tuple(tuple(names.index(n) for n in r[0]) for r in spec.ranges)
    measures: list[str] = []  # (every topology's measures, by name, in the files' order)
    for m in mechs:
        measures.extend(x.name for x in m.model.measures if x.name not in measures)
    rows = tuple(tuple(measures.index(x.name) for x in m.model.measures) for m in mechs)
    analyses = [next(a for a in m.result.analyses if a.model is m.model) for m in mechs]
    graphs = [edge_lists(a.graph) for a in analyses]
    structures = [structure_matrices(m.model) for m in mechs]
    T = len(mechs)
    dims = {
        "points": max(len(m.model.points) for m in mechs),
        "drives": max(len(m.model.drives) for m in mechs),
        "wheels": max(len(m.model.wheels) for m in mechs),
        "bodies": max(len(m.model.bodies) for m in mechs),
        "slots": max(len(m.model.slots) for m in mechs),
        "pairs": max(len(m.model.pairs) for m in mechs),
        "vertices": max(len(g["vertex_kind"]) for g in graphs),
        "edges": max(len(g["edges"]) for g in graphs),
    }
    layout = Layout(designs=spec.n * T, samples=spec.steps, params=len(names), topologies=T,
                    chunk=spec.chunk, measures=len(measures), **dims)
    arrays = {name: np.full(tuple(layout.size(d) for d in dd), fill, dtype=dt)
              for name, (dd, dt, fill) in layout.arrays("float64").items()
              if dd[0] == "topology"}
    classes: list[int] = []
    for t, (g, st) in enumerate(zip(graphs, structures)):
        for key in ("B", "S", "I", "W"):
            a = st[key]
            arrays[key][t][_upto(a.shape)] = a
        for key, src in (("graph_vertex_kind", "vertex_kind"),
                         ("graph_vertex_point", "vertex_point"),
                         ("graph_edge_kind", "edge_kind"), ("graph_edges", "edges")):
            a = g[src]
            arrays[key][t][_upto(a.shape)] = a
        same = next((u for u in range(t) if classes[u] == u
                     and same_topology(analyses[u].graph, analyses[t].graph)), t)
        classes.append(same)
    arrays["topology_class"][:] = classes
    from ..compiler.graph_export import topology_hash

    tops = []
    for t, (m, a, g) in enumerate(zip(mechs, analyses, graphs)):
        model = m.model
        sampled = spec.ranges[t][0]
        tops.append({
            "file": spec.topologies[t].file, "mechanism": model.name,
            "length_unit": model.unit, "points": _names(model.points),
            "drives": _names(model.drives), "wheels": _names(model.wheels),
            "bodies": _names(model.bodies), "graph_vertices": g["vertex_names"],
            "params": list(sampled), "param_units": [m.params[n].unit for n in sampled],
            "measures": [x.name for x in model.measures],
            "measure_units": [x.unit for x in model.measures],
            "measure_orders": [x.order for x in model.measures],
            "fixed": {n: p.value for n, p in m.params.items() if n not in sampled},
            "duration": spec.durations[t], "wl_hash": topology_hash(a.graph),
            "same_as": classes[t]})
    meta = {"format": FORMAT, "spec": spec.identity(), "command": spec.command,
            "mechc_version": __version__, "seed": spec.seed, "method": spec.method,
            "param_names": names, "measure_names": measures,
            "measure_units": [_unit(tops, x) for x in measures], "topologies": tops,
            "distinct_topologies": len(set(classes)),
            "codes": {"assembly": list(ASSEMBLY), "grashof": list(GRASHOF),
                      "vertex_kind": list(VERTEX_KINDS), "edge_kind": list(EDGE_KINDS)}}
    return layout, meta, arrays, columns, rows


def _unit(tops: list[dict], name: str) -> str:
    """A measure's unit: that of every topology that has it ("" where they disagree: a
    length in mm in one file, in cm in another; each topology's own are in its entry)."""
    units = {t["measure_units"][t["measures"].index(name)] for t in tops
             if name in t["measures"]}
    return units.pop() if len(units) == 1 else ""


def _upto(shape: tuple[int, ...]) -> tuple[slice, ...]:
    return tuple(slice(0, s) for s in shape)


def prepare(spec: SampleSpec, url: str, force: bool) -> tuple[Context, dict, bool]:
    """(the run's context, the metadata, whether the store is new). Raises StoreProblem for
    OUT that is not a dataset, or another run's without ``force``."""
    state = read_state(url)  # (StoreProblem for what is not a dataset, even with force)
    layout, meta, arrays, columns, rows = describe(spec)
    ctx = Context(url, spec, layout, columns, rows)
    if state is not None:
        same = state["spec"] == meta["spec"]
        if same and state.get("state") in ("ready", "complete"):
            missing = missing_arrays(url, layout)
            if not missing:
                return ctx, state, False
            if not force:  # (an older mechc's store of this run: it has no `M`, say)
                raise StoreProblem("mismatch", f"`{url}` holds this run's dataset as an older "
                                               "mechc wrote it", tuple(
                    f"it has no `{name}` array" for name in missing))
        if not same and not force:
            raise StoreProblem("mismatch", f"`{url}` holds another run's dataset",
                               differences(state["spec"], meta["spec"]))
    create(url, layout, meta, arrays)
    return ctx, meta, True


Progress = Callable[[dict], None]


#: without fork (not Linux), the pool is a dask LocalCluster, whose start (seconds: workers
#: importing numpy, scipy and zarr) costs more than a second core gives below this many
#: design-samples: a run without --workers that small stays in this process
LOCAL_CLUSTER_FROM = 20_000_000


def build(spec: SampleSpec, url: str, *, workers: int | None = 1, scheduler: str | None = None,
          force: bool = False, progress: Progress | None = None) -> Outcome:
    """Make (or complete) the dataset of ``spec`` at ``url``: on ``workers`` local processes
    (1: in this process; None: every core, forked), or on the dask
    cluster at ``scheduler``."""
    t0 = time.perf_counter()
    ctx, meta, _new = prepare(spec, url, force)
    ctx = _with_backends(ctx, meta, url)
    report = progress or (lambda event: None)
    done = done_chunks(url)
    out = Outcome(ctx.layout.designs, ctx.layout.chunks, 0, int(done.sum()), 0.0,
                  distinct=meta.get("distinct_topologies", 1))
    todo = [j for j in range(ctx.layout.chunks) if not done[j]]
    start = {"event": "start", "chunks": ctx.layout.chunks, "todo": len(todo),
             "designs": ctx.layout.designs, "filtered": spec.filtered}
    if workers is None:  # (the default: every core; forked workers start in milliseconds)
        from .engine import _forking, default_workers

        small = len(todo) * ctx.layout.chunk * spec.steps < LOCAL_CLUSTER_FROM
        workers = 1 if small and not _forking() else default_workers()
    if scheduler is None and not spec.filtered:  # (no processes to start for one chunk)
        workers = max(1, min(workers, len(todo)))
    if todo or spec.filtered:
        for t, backend in enumerate(ctx.backends):  # (before the workers fork: they inherit
            if backend == "compiled":                # the kernels; a finished run loads none)
                load_kernels(spec, t)
        with Engine(workers, scheduler) as engine:
            # (reported once the pool's workers are forked: the progress bar's thread, which
            # writes to the terminal, starts after them)
            report(start)
            if spec.filtered:
                out.candidates = _filtered(engine, ctx, todo, out, report)
            else:
                _unfiltered(engine, ctx, todo, out, report)
    else:
        report(start)
    if meta.get("state") != "complete":
        set_state(url, "complete")
    g = open_store(url)
    if "_staging" in g:
        del g["_staging"]
    a = np.asarray(g["assembly"][...])
    out.assembly = {name: int((a == k).sum()) for k, name in enumerate(ASSEMBLY)}
    out.seconds = time.perf_counter() - t0
    return out


def _with_backends(ctx: Context, meta: dict, url: str) -> Context:
    """The context with each topology's backend for the whole run: the one the store records
    (a resumed run computes what is missing as the first run computed the rest), else chosen
    now for the run's designs (``work.choose_backends``) and recorded."""
    from ..runtime import compiled

    spec = ctx.spec
    got = meta.get("backends")
    if isinstance(got, list) and len(got) == len(spec.topologies):
        # (numba gone since: numpy, the same bits for closed forms, rounding for blocks)
        backends = tuple("numpy" if b == "compiled" and not compiled.available() else str(b)
                         for b in got)
    else:
        backends = choose_backends(spec, ctx.layout.designs)
        set_meta(url, "backends", list(backends))
    return dataclasses.replace(ctx, backends=backends)


def _window(engine: Engine) -> int:
    return 1 if engine.inline else 2 * engine.workers


def _unfiltered(engine: Engine, ctx: Context, todo: list[int], out: Outcome,
                report: Progress) -> None:
    text = ctx.to_json()
    if engine.inline:
        return _overlapped(text, todo, out, report)
    queue = list(todo)
    while queue and engine.busy() < _window(engine):
        engine.submit(run_chunk, text, queue.pop(0))
    for _h, summary in engine.finished():
        _done(out, summary, report)
        if queue:
            engine.submit(run_chunk, text, queue.pop(0))


def _done(out: Outcome, summary: dict, report: Progress) -> None:
    out.written += 1
    out.slow |= summary["slow"]
    report(dict(summary, event="chunk", done=out.written + out.already))


def _overlapped(text: str, todo: list[int], out: Outcome, report: Progress) -> None:
    """In this process: chunk j is compressed and written by a thread while chunk j + 1 is
    computed (Blosc and the file system let go of the GIL); two chunks in memory at most."""
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(1, thread_name_prefix="mechc-write") as pool:
        pending = None
        for j in todo:
            start, rows, slow = compute_chunk(text, j)
            if pending is not None:
                _done(out, pending.result(), report)
            pending = pool.submit(write_rows, text, j, start, rows, slow)
            del rows
        if pending is not None:
            _done(out, pending.result(), report)


def _prefix(counts: dict[int, int], n: int) -> tuple[int, int, bool]:
    """(candidate chunks in the contiguous prefix used, designs kept there, whether they
    reach n)."""
    c = kept = 0
    while c in counts:
        kept += counts[c]
        c += 1
        if kept >= n:
            return c, kept, True
    return c, kept, False


def _filtered(engine: Engine, ctx: Context, todo: list[int], out: Outcome,
              report: Progress) -> list[int]:
    spec, C = ctx.spec, ctx.spec.chunk
    T = len(spec.topologies)
    text = ctx.to_json()
    counts = staged_counts(ctx.url, T)
    limit = -(-spec.max_candidates // C)  # candidate chunks a topology may use
    flying: set[tuple[int, int]] = set()
    handles: dict[int, tuple[int, int]] = {}

    def satisfied(t: int) -> bool:
        return _prefix(counts[t], spec.n)[2]

    def check_hopeless(t: int) -> None:
        used, kept, ok = _prefix(counts[t], spec.n)
        tried = used * C
        if ok:
            return
        projected = tried * spec.n / kept if kept else float("inf")
        if used >= limit or (used >= 10 and projected > spec.max_candidates):
            raise Hopeless(t, tried, kept, spec.n, spec.max_candidates)

    def top_up() -> None:
        for t in range(T):
            if satisfied(t):
                continue
            used, kept, _ = _prefix(counts[t], spec.n)
            rate = kept / (used * C) if used else 1.0
            want = max(1, int(np.ceil((spec.n - kept) / max(rate * C, 1e-9))))
            mine = sum(1 for tt, _ in flying if tt == t)
            c = used
            while (engine.busy() < _window(engine) and mine < want and c < limit):
                if c not in counts[t] and (t, c) not in flying:
                    handles[engine.submit(stage_chunk, text, t, c)] = (t, c)
                    flying.add((t, c))
                    mine += 1
                c += 1

    if todo:  # (every output chunk written: the staging is not needed any more)
        staging(ctx.url)  # (here, once, before any worker looks for it)
        top_up()
        for h, summary in engine.finished():
            t, c = handles.pop(h)
            flying.discard((t, c))
            counts[t][c] = summary["kept"]
            out.slow |= summary["slow"]
            report(dict(summary, event="stage", kept_total=_prefix(counts[t], spec.n)[1],
                        wanted=spec.n))
            if not satisfied(t):
                check_hopeless(t)
            top_up()
        for t in range(T):
            check_hopeless(t)
    used = [_prefix(counts[t], spec.n)[0] * C for t in range(T)]
    pieces = _pieces(counts, spec.n, C, T, ctx.layout.chunk) if todo else {}
    for j in todo:
        engine.submit(compact_chunk, text, j, pieces[j])
    for _h, summary in engine.finished():
        out.written += 1
        report(dict(summary, event="chunk", done=out.written + out.already))
    return used


def _pieces(counts: list[dict[int, int]], n: int, C: int, T: int,
            chunk: int) -> dict[int, list[tuple[int, int, int, int]]]:
    """Per output chunk: the staged rows that fill it, (topology, candidate chunk, lo, hi)."""
    rows: list[tuple[int, int, int, int]] = []  # the whole order, as runs
    for t in range(T):
        left, c = n, 0
        while left:
            take = min(left, counts[t][c])
            if take:
                rows.append((t, c, 0, take))
            left -= take
            c += 1
    out: dict[int, list[tuple[int, int, int, int]]] = {}
    pos = 0
    for t, c, lo, hi in rows:
        a = lo
        while a < hi:
            j = pos // chunk
            room = (j + 1) * chunk - pos
            b = min(hi, a + room)
            out.setdefault(j, []).append((t, c, a, b))
            pos += b - a
            a = b
    return out

