"""What a dataset is made of: its topologies (a file, its source text, the mechanism chosen,
the --param settings that fix params) and the run's settings (N, method, seed, samples, dtype,
filter, chunk size). ``SampleSpec.identity()`` is what must agree for a second command to
complete an existing dataset (the engine's settings, workers and scheduler, are not in it).

``load_topology`` compiles a topology, the same way on the command line and on a worker (a
worker compiles the file once per process and keeps it).
"""

from __future__ import annotations

import json
import threading
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["KEEPS", "SampleSpec", "Topology", "compile_topology", "load_topology"]

from . import KEEPS


@dataclass(frozen=True)
class Topology:
    """One mechanism of the dataset: ``file`` as named, its ``source`` text, the mechanism's
    name, the --param settings (``NAME=VALUE`` as typed) and the folders imports may read."""

    file: str
    source: str
    mechanism: str
    settings: tuple[str, ...] = ()
    roots: tuple[str, ...] = ()


@dataclass(frozen=True)
class SampleSpec:
    topologies: tuple[Topology, ...]
    n: int  # designs per topology
    method: str
    seed: int
    steps: int
    durations: tuple[float, ...]  # per topology (the file's, or --duration)
    dtype: str  # float64 or float32
    keep: str
    max_invalid_fraction: float | None
    chunk: int
    max_candidates: int  # per topology, for a filtered run
    #: per topology: the sampled params (names, lows, highs) and the fixed params' values
    ranges: tuple[tuple[tuple[str, ...], tuple[float, ...], tuple[float, ...]], ...] = ()
    codec: str = "lz4"  # (store.CODECS)
    command: str = field(default="", compare=False)

    @property
    def filtered(self) -> bool:
        return self.keep != "all" or self.max_invalid_fraction is not None

    def identity(self) -> dict[str, Any]:
        """Everything that decides the arrays (not the roots, which only say where imports
        are read, not the command's text, and not the candidate limit: a run stopped by it
        goes on from its candidates with a larger one)."""
        d = asdict(self)
        d.pop("command")
        d.pop("max_candidates")  # (the first N kept, in candidate order, whatever the limit)
        d["topologies"] = [{k: v for k, v in t.items() if k != "roots"}
                           for t in d["topologies"]]
        return json.loads(json.dumps(d))  # (tuples as lists: comparable with the stored JSON)

    def to_json(self) -> str:
        return json.dumps(asdict(self))

    @classmethod
    def from_json(cls, text: str) -> SampleSpec:
        d = json.loads(text)
        d["topologies"] = tuple(Topology(t["file"], t["source"], t["mechanism"],
                                         tuple(t["settings"]), tuple(t["roots"]))
                                for t in d["topologies"])
        d["durations"] = tuple(d["durations"])
        d["ranges"] = tuple((tuple(a), tuple(b), tuple(c)) for a, b, c in d["ranges"])
        return cls(**d)


def compile_topology(file: str, settings: tuple[str, ...], mechanism: str | None,
                     roots: tuple[str, ...], source: str | None = None):
    """(CompileResult, the chosen Analysis or None): the file (or, where it is not there, as on
    a worker of a cluster without the file, its ``source``) compiled with the settings, its
    mechanism chosen as `mechc run` chooses (``mechanism``, else the last one that is not
    only a part)."""
    from ..compiler import Session
    from ..compiler.overrides import parse_settings

    session = Session([Path(r) for r in roots] or None)
    parsed = parse_settings(list(settings), session.sources, session.diagnostics) \
        if settings else []
    if not session.diagnostics.has_errors:
        if source is not None and not _same_text(file, source):
            session.add_text(source, file, params=parsed, mechanism=mechanism)
        else:
            session.add_file(file, file, params=parsed, mechanism=mechanism)
    result = session.result()
    if result.diagnostics.has_errors or not result.analyses:
        return result, None
    if mechanism is None:
        runnable = [a for a in result.analyses if not a.is_part]
        return result, (runnable or result.analyses)[-1]
    return result, next((a for a in result.analyses if a.model.name == mechanism), None)


def _same_text(file: str, source: str) -> bool:
    try:
        return Path(file).read_text(encoding="utf-8") == source
    except (OSError, UnicodeDecodeError):
        return False


#: per process: a topology's JSON -> its Mechanism (compiled, planned); the lock keeps the
#: worker threads of one process (a cluster of threads) from compiling at the same time
_LOADED: dict[str, Any] = {}
_LOCK = threading.Lock()


def load_topology(top: Topology):
    """The topology's ``mechc.Mechanism`` (compiled once per process)."""
    key = json.dumps(asdict(top))
    with _LOCK:
        return _LOADED.get(key) or _load(key, top)


def _load(key: str, top: Topology):
    from ..api import Mechanism
    from ..errors import MechcError

    result, analysis = compile_topology(top.file, top.settings, top.mechanism, top.roots,
                                        top.source)
    if analysis is None:
        raise MechcError(result)
    mech = Mechanism(analysis.model, result)
    mech.plan  # noqa: B018  (compiled once, here)
    if len(_LOADED) > 16:
        _LOADED.clear()
    _LOADED[key] = mech
    return mech
