"""The dataset's Zarr v3 store: its layout, creating it, checking that a second command is the
same run, and the chunk writes that make a run resumable.

Layout (every array has ``dimension_names``, so xarray reads it as is; docs/datasets.md):

- per design, chunked along ``design`` (``spec.chunk`` designs a chunk): ``P`` (design,
  sample, point, xy), ``valid`` (design, sample), ``Phi`` (design, phi, sample; row 0 the
  times), ``wheel_angles`` (design, sample, wheel; when a topology has wheels), ``params``
  (design, param), ``D`` (design, point, point_to), ``M`` (design, measure, sample: the files'
  measures, by name; when a topology has measures), ``design_topology``, ``candidate`` and the
  labels ``assembly``, ``lockup``, ``valid_runs``, ``branch_defect``, ``grashof``;
- per topology: ``B``, ``S``, ``I``, ``W`` and the constraint graph (``graph_vertex_kind``,
  ``graph_vertex_point``, ``graph_edges``, ``graph_edge_kind``), ``topology_class``;
- ``_done`` (chunk,): a chunk's marker, written after all its arrays (a chunk without its
  marker is written again on resume); ``_staging/``: a filtered run's candidate chunks, until
  the kept designs are compacted into the arrays.

The root's ``mechc`` attribute holds the format, the state (``creating``, ``ready``,
``complete``), the spec (``SampleSpec``), the command, mechc's version, the names per
topology and the codes of kinds and labels.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

__all__ = ["CODECS", "FORMAT", "Layout", "StoreProblem", "codec", "create", "done_chunks",
           "missing_arrays", "open_store",
           "read_state", "set_state"]

#: the store's format version (the root's attrs["mechc"]["format"])
FORMAT = 1


class StoreProblem(Exception):
    """OUT cannot be used: ``reason`` says why, ``kind`` is "not-dataset", "mismatch",
    "newer" or "unreadable"; ``differences`` lists the settings that differ."""

    def __init__(self, kind: str, reason: str, differences: tuple[str, ...] = ()):
        super().__init__(reason)
        self.kind, self.reason, self.differences = kind, reason, differences


#: --codec: Blosc lz4 (fast, the default), Blosc zstd level 3 (smaller), or none
CODECS = ("lz4", "zstd", "none")

#: the arrays stored unshuffled: a symmetric D's repeats are whole values, which lz4 finds as
#: they are (1.5×; byte-shuffled 1.2×); the measures (a slider-crank's travel and speed)
#: hardly compress either way (1.05×), and lz4 goes through them at 720 MB/s unshuffled, 580
#: shuffled. Positions are shuffled, in the runtime's order (``ENCODED_ORDER``)
UNSHUFFLED = frozenset({"D", "wheel_angles", "M"})

#: the order of the axes in which an array's chunks are encoded (zarr's ``transpose`` codec;
#: a reader sees the array's own dims): positions as the runtime makes them, (point, xy,
#: design, sample), so that a chunk is encoded from the runtime's memory with no reordering
#: copy, and each point's coordinate is a smooth series over the samples, which byte
#: shuffle and lz4 compress 2.3× (the dataset's own order, unshuffled: 1.6×) at 1 000 MB/s
#: (480 MB/s). docs/datasets.md §5 has the table
ENCODED_ORDER = {"P": (2, 3, 0, 1)}


def codec(name: str = "lz4", array: str = "P"):
    """The compressor of ``array``, chosen by measurement (a four-bar's float64 chunk of
    positions in their ``ENCODED_ORDER``, docs/datasets.md §5): Blosc lz4 level 5,
    byte-shuffled except for ``UNSHUFFLED``: positions 2.3× smaller at about 1 000 MB/s a
    core (the runtime makes them at about 550 MB/s), the times in ``Phi`` 120×; ``zstd``:
    Blosc zstd level 3, positions 2.4× smaller at about 300 MB/s (plain zstd level 1: 2.0×
    at 400 MB/s) — the choice for an archive, best with float32."""
    from zarr.codecs import BloscCodec

    if name == "none":
        return None
    shuffle: Literal["noshuffle", "shuffle"] = "noshuffle" if array in UNSHUFFLED else "shuffle"
    if name == "zstd":
        return BloscCodec(cname="zstd", clevel=3, shuffle=shuffle)
    return BloscCodec(cname="lz4", clevel=5, shuffle=shuffle)


def filters(array: str) -> tuple:
    """The array-to-array codecs of ``array``: the transpose to its ``ENCODED_ORDER``."""
    from zarr.codecs import TransposeCodec

    order = ENCODED_ORDER.get(array)
    return (TransposeCodec(order=order),) if order else ()


@dataclass(frozen=True)
class Layout:
    """The sizes of the dataset's dimensions."""

    designs: int
    samples: int
    points: int
    drives: int
    wheels: int
    bodies: int
    slots: int
    pairs: int
    vertices: int
    edges: int
    params: int
    topologies: int
    chunk: int
    #: the measures (``measure NAME = EXPR``) of all topologies, by name
    measures: int = 0

    @property
    def chunks(self) -> int:
        return -(-self.designs // self.chunk)

    def arrays(self, dtype: str) -> dict[str, tuple[tuple[str, ...], str, Any]]:
        """name -> (dimension names, dtype, fill value)."""
        f = dtype
        out: dict[str, tuple[tuple[str, ...], str, Any]] = {
            "P": (("design", "sample", "point", "xy"), f, np.nan),
            "valid": (("design", "sample"), "bool", False),
            "Phi": (("design", "phi", "sample"), f, np.nan),
            "params": (("design", "param"), "float64", np.nan),
            "D": (("design", "point", "point_to"), f, np.nan),
            "design_topology": (("design",), "int16", -1),
            "candidate": (("design",), "int64", -1),
            "assembly": (("design",), "int8", -1),
            "lockup": (("design",), "int32", -1),
            "valid_runs": (("design",), "int32", -1),
            "branch_defect": (("design",), "bool", False),
            "grashof": (("design",), "int8", -1),
            "B": (("topology", "body", "point"), "int8", 0),
            "S": (("topology", "slot", "slot_field"), "int64", -1),
            "I": (("topology", "drive", "drive_field"), "int64", -1),
            "W": (("topology", "pair", "pair_field"), "float64", np.nan),
            "graph_vertex_kind": (("topology", "vertex"), "int8", -1),
            "graph_vertex_point": (("topology", "vertex"), "int32", -1),
            "graph_edges": (("topology", "edge", "uv"), "int32", -1),
            "graph_edge_kind": (("topology", "edge"), "int8", -1),
            "topology_class": (("topology",), "int32", -1),
        }
        if self.wheels:
            out["wheel_angles"] = (("design", "sample", "wheel"), f, np.nan)
        if self.measures:
            out["M"] = (("design", "measure", "sample"), f, np.nan)
        return out

    def size(self, dim: str) -> int:
        return {"design": self.designs, "sample": self.samples, "point": self.points,
                "point_to": self.points, "xy": 2, "phi": self.drives + 1,
                "param": self.params, "topology": self.topologies, "body": self.bodies,
                "slot": self.slots, "slot_field": 4, "drive": self.drives, "drive_field": 4,
                "pair": self.pairs, "pair_field": 8, "vertex": self.vertices,
                "edge": self.edges, "uv": 2, "wheel": self.wheels,
                "measure": self.measures}[dim]


def _open(url: str, mode: str):
    import zarr

    return zarr.open_group(url, mode=mode, zarr_format=3)  # type: ignore[arg-type]  # (a str)


def _is_local(url: str) -> bool:
    return "://" not in url


def read_state(url: str) -> dict | None:
    """The root's ``mechc`` attribute, or None when there is nothing at ``url``; raises
    StoreProblem when something is there that is not a mechc dataset."""
    if _is_local(url):
        p = Path(url)
        if not p.exists():
            return None
        if not p.is_dir():
            raise StoreProblem("not-dataset", f"`{url}` is a file, not a dataset")
        if not (p / "zarr.json").exists():
            if not any(p.iterdir()):
                return None
            raise StoreProblem("not-dataset", f"`{url}` is a folder that is not a Zarr store")
    try:
        g = _open(url, "r")
    except FileNotFoundError:
        return None
    except Exception as exc:  # (a store zarr cannot read: its message says why)
        raise StoreProblem("unreadable", f"`{url}` cannot be read as a Zarr store: {exc}") \
            from None
    meta = g.attrs.get("mechc")
    if not isinstance(meta, dict) or "spec" not in meta:
        raise StoreProblem("not-dataset", f"`{url}` is a Zarr store that `mechc sample` did "
                                          "not write")
    if int(meta.get("format", 0)) > FORMAT:
        raise StoreProblem("newer", f"`{url}` was written by a newer mechc (store format "
                                    f"{meta['format']}; this one reads {FORMAT})")
    return meta


def differences(stored: dict, wanted: dict) -> tuple[str, ...]:
    """The settings in which two specs' identities differ, in words."""
    out = []
    st, wt = stored.get("topologies", []), wanted.get("topologies", [])
    if len(st) != len(wt):
        out.append(f"{len(st)} topologies there, {len(wt)} asked for")
    else:
        for a, b in zip(st, wt):
            for key, words in (("file", "file"), ("mechanism", "mechanism"),
                               ("settings", "--param settings"), ("source", "source text")):
                if a.get(key) != b.get(key):
                    out.append(f"the {words} of `{b.get('file')}`" + (
                        " changed" if key == "source" else f": {a.get(key)!r} there, "
                                                            f"{b.get(key)!r} now"))
    for key in sorted(set(stored) | set(wanted)):
        if key == "topologies" or stored.get(key) == wanted.get(key):
            continue
        out.append(f"{key}: {stored.get(key)!r} there, {wanted.get(key)!r} now")
    return tuple(out)


def create(url: str, layout: Layout, meta: dict, per_topology: dict[str, np.ndarray]) -> None:
    """Create the store (replacing what is there: the caller has decided it may), its arrays
    empty, the per-topology arrays written; the state becomes ``ready`` last. The arrays are
    created together in one call into zarr's event loop (one after another, two dozen of them
    took 0.1–0.15 s, a tenth of the 10 000-design example)."""
    from zarr.core.sync import sync

    g = _open(url, "w")
    g.attrs["mechc"] = dict(meta, state="creating")
    which = meta["spec"].get("codec", "lz4")
    specs: dict[str, dict[str, Any]] = {}
    for name, (dims, dtype, fill) in layout.arrays(meta["spec"]["dtype"]).items():
        shape = tuple(layout.size(d) for d in dims)
        if dims[0] == "design":
            chunks = (layout.chunk, *(max(1, s) for s in shape[1:]))
        else:
            chunks = tuple(max(1, s) for s in shape)
        specs[name] = {"shape": shape, "chunks": chunks, "dtype": dtype, "fill_value": fill,
                       "filters": filters(name), "compressors": codec(which, name),
                       "dimension_names": dims}
    specs["_done"] = {"shape": (layout.chunks,), "chunks": (1,), "dtype": "uint8",
                      "fill_value": 0, "compressors": None, "dimension_names": ("chunk",)}
    data = {name: a for name, a in per_topology.items()
            if name in specs and np.prod(specs[name]["shape"])}
    sync(_create_all(url, specs, data))
    set_state(url, "ready")


async def _create_all(url: str, specs: dict[str, dict[str, Any]],
                      data: dict[str, np.ndarray]) -> None:
    import asyncio

    from zarr.api.asynchronous import open_group

    group = await open_group(store=url, mode="r+", zarr_format=3)
    made = await asyncio.gather(*(group.create_array(name, **kw) for name, kw in specs.items()))
    arrays = dict(zip(specs, made))
    await asyncio.gather(*(arrays[name].setitem(..., a) for name, a in data.items()))


def set_state(url: str, state: str) -> None:
    set_meta(url, "state", state)


def set_meta(url: str, key: str, value: Any) -> None:
    """One entry of the store's ``mechc`` metadata set (the others kept)."""
    g = _open(url, "r+")
    meta = dict(g.attrs["mechc"])
    meta[key] = value
    g.attrs["mechc"] = meta


def open_store(url: str, mode: str = "r+"):
    """The root group (opened anew: a store replaced with --force has other arrays)."""
    return _open(url, mode)


def missing_arrays(url: str, layout: Layout) -> list[str]:
    """The arrays of ``layout`` that the store at ``url`` lacks (an older mechc's store)."""
    have = set(_open(url, "r").array_keys())
    return [name for name in layout.arrays("float64") if name not in have]


def done_chunks(url: str) -> np.ndarray:
    """The markers (chunk,), 1 where the chunk is written whole."""
    return np.asarray(_open(url, "r")["_done"][...])


def write_chunk(url: str, j: int, start: int, arrays: dict[str, np.ndarray]) -> None:
    """Write the rows ``start`` … of each array (a whole chunk), then chunk ``j``'s marker.

    The arrays are written together, in one call into zarr's event loop (``asyncio.gather``):
    written one after another, each array cost a round trip through zarr's loop and thread
    pool, about 2 ms of CPU for a chunk of a few bytes, a third of a chunk's write over the
    dozen small per-design arrays. zarr's ``write_empty_chunks`` is on for these arrays: off
    (zarr's default), every chunk is first compared with the fill value, a pass over it that
    cost 40 % of a chunk's write (NaN fill: ``isnan`` of all of it); an all-NaN chunk stored
    is a few bytes after lz4."""
    from zarr.core.sync import sync

    target = _writable(url)
    sync(_write_all(target, start, arrays))
    target["_done"][j] = 1  # (last: the chunk's marker)


async def _write_all(target: dict, start: int, arrays: dict[str, np.ndarray]) -> None:
    import asyncio

    await asyncio.gather(*(
        target[name].async_array.setitem(slice(start, start + data.shape[0]),
                                         data.astype(target[name].dtype, copy=False))
        for name, data in arrays.items()))


#: per process: (url, the root's zarr.json stamp) -> its arrays, opened for writing
_OPENED: dict[tuple, dict] = {}


def _writable(url: str) -> dict:
    """The store's arrays, opened once per process and store (opening one reads its metadata:
    about 1 ms, thirteen times a chunk). A store created anew (``create``, --force, another
    process) has a new root ``zarr.json``: its stamp (mtime, size) keys the cache, so no array
    of a replaced store is written through its predecessor's metadata. A remote store is
    opened at every chunk."""
    stamp: tuple = ()
    if _is_local(url):
        st = (Path(url) / "zarr.json").stat()
        stamp = (st.st_mtime_ns, st.st_size, st.st_ino)
    key = (url, stamp)
    got = _OPENED.get(key) if stamp else None
    if got is None:
        g = open_store(url)
        got = {name: a.with_config({"write_empty_chunks": True}) for name, a in g.arrays()}
        if stamp:
            _OPENED.clear()  # (one store at a time: a run writes one)
            _OPENED[key] = got
    return got


def meta_json(meta: dict) -> str:
    return json.dumps(meta)
