"""The compiled backend's kernels: JIT-compiled with numba, kept in an on-disk cache.

``runtime/codegen.py`` writes a plan's kernels as Python source; this module turns that source
into callable kernels (:func:`kernels`) and runs one segment of a plan with them
(:func:`run_segment`). The source is written to the per-user cache folder
(:func:`cache_dir`: ``$MECHC_CACHE_DIR``, else ``$XDG_CACHE_HOME/mechc/kernels``, else
``~/.cache/mechc/kernels``) as a module named by a hash of the source, numba's version, mechc's
version and ``CODEGEN_VERSION``, and imported from there; numba's own cache (``cache=True``)
then sits beside it in ``__pycache__``, so a topology is compiled once per machine. The module
is created with a hard link from a complete temporary file (two processes compiling one
topology at once both succeed, and neither replaces a file the other's numba cache refers to);
a file whose content is not its name's source is rewritten. A cache folder that cannot be
written degrades to compiling in memory (no cache), never to an error.

numba is imported here only, and only when a kernel is asked for: ``mechc check`` and the
numpy backend never import it. ``available()`` says whether it can be imported, without
importing it.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import os
import sys
import threading
import types
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..compiler.law import DriveLaw
from ..compiler.steps import Plan, StepKind
from .codegen import (
    CODEGEN_VERSION,
    KernelModule,
    default_known,
    generate,
    law_constants,
    law_shape,
    segments,
    zero_turns,
)

__all__ = ["AUTO_COMPILE", "AUTO_DISK", "AUTO_MAX_STEPS", "AUTO_MEMORY", "AUTO_WARM",
           "STEP_WEIGHT", "BackendUnavailable",
           "Inputs", "Kernels", "available", "cache_dir", "cached", "kernels", "pays", "run",
           "run_segment", "setup"]


class BackendUnavailable(RuntimeError):
    """The compiled backend was asked for, but numba cannot be imported."""


#: "auto" runs the compiled backend from this much work (designs × samples × closed-form
#: steps, a CLUSTER step counting as STEP_WEIGHT of them) when the plan's kernels are loaded in
#: this process; from AUTO_WARM when they are in the cache folder and this process has loaded
#: kernels before (numba imported and started: loading costs 15-30 ms), from AUTO_DISK when it
#: has not (importing numba and starting it cost ~0.5-0.8 s more), from AUTO_COMPILE when they
#: must be compiled (~1.5-2.5 s more); never for a plan of more than AUTO_MAX_STEPS closed-form
#: steps, whose one function LLVM would take long to compile. The compiled kernels save some
#: 9-30 ns per sample-step against numpy (200-300 for a CLUSTER step): docs/performance.md
#: ("The compiled backend") has the measurements behind the break-evens.
AUTO_MEMORY, AUTO_WARM, AUTO_DISK, AUTO_COMPILE = 2_000, 2_000_000, 40_000_000, 200_000_000
AUTO_MAX_STEPS = 150
#: what a step of these kinds weighs in the work (others 1): what numpy spends on it against
#: a dyad's (its trig per sample, its frame's points)
STEP_WEIGHT = {StepKind.CLUSTER: 10, StepKind.CLUSTER_LINE: 10}
#: what a numeric block weighs in the same work: numpy's Newton (blocks.py) spends 0.1-0.5 ms a
#: sample on a triad, the compiled one ~1 µs, so a block saves thousands of times a dyad's
#: 15 ns; counted low (its module and, once per machine, the solver take longer to compile
#: than closed forms: performance.md, "Numeric blocks (compiled)")
NUMERIC_WEIGHT = 5_000
#: a plan with numeric blocks runs compiled from this much work, whatever the cache holds: the
#: two backends' blocks agree to rounding, not to the bit (closed forms do), so a choice that
#: followed the cache would give one command different bytes on a warm and a cold machine
AUTO_BLOCKS = 100_000_000

_MISSING = ("the compiled backend needs numba, which cannot be imported here: install it "
            "(pip install numba) or use the numpy backend")


def available() -> bool:
    """Whether numba can be imported (found on the path; not imported)."""
    if sys.modules.get("numba") is not None:
        return True
    try:
        return importlib.util.find_spec("numba") is not None
    except (ImportError, ValueError):
        return False


def cache_dir() -> Path:
    """The folder of the compiled kernels."""
    env = os.environ.get("MECHC_CACHE_DIR")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "mechc" / "kernels"


@functools.lru_cache(maxsize=1)
def _versions() -> str:
    from .. import __version__

    try:
        from importlib.metadata import version

        nb = version("numba")
    except Exception:  # any failure: the key just lacks it (importing numba decides)
        nb = "?"
    return f"numba {nb}; mechc {__version__}; codegen {CODEGEN_VERSION}"


class Kernels:
    """One plan's compiled segments: ``functions[name]``, with the generated module."""

    def __init__(self, module: KernelModule, functions: dict, path: Path | None):
        self.module = module
        self.functions = functions
        self.path = path  # the cached source, or None when compiled in memory


_memo: dict[str, Kernels] = {}
_lock = threading.Lock()


_generated: dict[tuple[int, tuple | None, frozenset | None], tuple[Plan, KernelModule, str]] = {}


def _module(plan: Plan, known, zero=None) -> tuple[KernelModule, str]:
    """The plan's generated kernels and their module name (memoised per plan object)."""
    key = (id(plan), tuple(known) if known is not None else None, zero)
    got = _generated.get(key)
    if got is None or got[0] is not plan:
        km = generate(plan, known, zero)
        if len(_generated) > 256:
            _generated.clear()
        got = _generated[key] = (plan, km, _name(km.source))
    return got[1], got[2]


def _name(source: str) -> str:
    digest = hashlib.sha256((_versions() + "\n" + source).encode()).hexdigest()
    return "mechc_kernel_" + digest[:32]


def cached(plan: Plan, known=None) -> str:
    """How far this plan's kernels are from ready: ``"memory"`` (loaded in this process),
    ``"disk"`` (compiled before, in the cache folder) or ``"none"`` (to compile)."""
    _, name = _module(plan, known)
    if name in _memo:
        return "memory"
    folder = cache_dir() / "__pycache__"
    try:
        hit = any(e.startswith(name + ".") and e.endswith(".nbi") for e in os.listdir(folder))
    except OSError:
        hit = False
    return "disk" if hit else "none"


def kernels(plan: Plan, known=None, zero=None) -> Kernels:
    """The compiled kernels of ``plan`` (generated, then loaded from the cache or compiled);
    ``known`` and ``zero`` as :func:`codegen.generate` takes them."""
    if not available():
        raise BackendUnavailable(_MISSING)
    km, name = _module(plan, known, zero)
    with _lock:
        got = _memo.get(name)
        if got is None:
            got = _memo[name] = _load(name, km)
    return got


def _write(path: Path, source: str) -> bool:
    """Create ``path`` with ``source`` unless it already holds it; False when impossible."""
    data = source.encode()
    try:
        if path.read_bytes() == data:
            return True
    except OSError:
        pass
    try:
        path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
        tmp = path.with_name(f".{path.name}.{os.getpid()}-{threading.get_ident()}.part")
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        try:
            os.link(tmp, path)  # created complete, or not at all: never a half file
        except FileExistsError:  # another process made it meanwhile (or a damaged one)
            if path.read_bytes() != data:
                os.replace(tmp, path)
                return True
        except OSError:  # a file system without hard links: a rename, atomic too
            os.replace(tmp, path)
        finally:
            if tmp.exists():
                tmp.unlink()
        return True
    except OSError:
        return False


def _load(name: str, km: KernelModule) -> Kernels:
    import numba  # noqa: F401 (imported here, and only here: the price of the backend)

    mod, path = load_generated(name, km.source)
    return Kernels(km, {s.name: getattr(mod, s.name) for s in km.segments}, path)


def load_generated(name: str, source: str) -> tuple[types.ModuleType, Path | None]:
    """Generated source run as the module ``name``, and its file: written into the cache
    folder and imported from there (so numba caches what it compiles beside it), or, where
    the folder cannot be written, executed in memory (file None, numba's cache off)."""
    path = cache_dir() / f"{name}.py"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # numba's cache warnings: a cache miss is not news
        if _write(path, source):
            try:
                spec = importlib.util.spec_from_file_location(name, path)
                assert spec is not None and spec.loader is not None
                mod = importlib.util.module_from_spec(spec)
                sys.modules[name] = mod
                spec.loader.exec_module(mod)
                return mod, path
            except OSError:
                sys.modules.pop(name, None)
        mod = types.ModuleType(name)
        mod.__dict__["_MECHC_CACHE"] = False  # no file: numba cannot cache it
        exec(compile(source, f"<{name}>", "exec"), mod.__dict__)  # our generated source
        return mod, None


def run_segment(k: Kernels, index: int, X: np.ndarray, C: np.ndarray, Phi: np.ndarray,
                LC: np.ndarray, times: np.ndarray, TH: np.ndarray, valid: np.ndarray,
                skip: int, evl: bool, raw: bool = True,
                unplaced: np.ndarray | None = None) -> list[tuple[int, int, int]]:
    """Run segment ``index`` over every design and sample (``X``, ``Phi``, ``TH`` and ``valid``
    written in place); its failures as (step, design, sample after ``skip``), the drive check
    (step -1) first, then the segment's steps in order. ``Phi`` may be one design's drive
    values broadcast to all (a stride of 0 along the designs): the kernel reads its row 0.
    The plan's last segment makes the samples that are not valid NaN unless ``raw``, and
    sets ``unplaced[d]`` (D,) for a design with a valid sample whose positions are not all
    finite."""
    seg = k.module.segments[index]
    S = valid.shape[1]
    first = np.full((len(seg.failing) + 1, 2), S, dtype=np.int64)
    if not evl and Phi.shape[0] > 1 and Phi.strides[0] == 0:
        phi, pd = np.array(Phi[:1], order="C"), 0  # (1, drives, S), writable: no copy per design
    else:
        phi, pd = np.ascontiguousarray(Phi), 1  # (written in place when evl: contiguous)
        assert not evl or phi is Phi
    if unplaced is None:
        unplaced = np.zeros(valid.shape[0], dtype=bool)
    trig = np.empty((seg.trigs, 2, S))
    k.functions[seg.name](X, C, phi, LC, times, TH, valid, first, skip, pd, evl, raw, unplaced,
                          trig)
    failing = (-1, *seg.failing)
    return [(step, int(first[j, 1]), int(first[j, 0]) - skip)
            for j, step in enumerate(failing) if first[j, 0] < S]


def pays(plan: Plan, D: int, S: int) -> bool:
    """Whether "auto" runs ``plan`` compiled: numba is there and the work saved pays for
    loading (or compiling) the kernels. A numeric block counts as NUMERIC_WEIGHT steps (before,
    not at all: a batch of 10 000 triads ran numpy's Newton, some 40× slower), and a plan with
    blocks is judged by AUTO_BLOCKS alone, whatever the cache holds (the same command, the
    same bytes)."""
    runs = [plan.steps[i].kind for a, b in segments(plan) for i in range(a, b)]
    blocks = sum(st.kind is StepKind.NUMERIC for st in plan.steps)
    work = D * S * (sum(STEP_WEIGHT.get(k, 1) for k in runs) + NUMERIC_WEIGHT * blocks)
    if blocks:
        return work >= AUTO_BLOCKS and len(runs) <= AUTO_MAX_STEPS and available()
    if work < AUTO_MEMORY or len(runs) > AUTO_MAX_STEPS or not available():
        return False
    disk = AUTO_WARM if _memo else AUTO_DISK  # (numba started by the kernels loaded before)
    need = {"memory": AUTO_MEMORY, "disk": disk}.get(cached(plan), AUTO_COMPILE)
    return work >= need


@dataclass
class Inputs:
    """What the compiled backend's run needs beside the numpy one's."""

    times: np.ndarray
    LC: np.ndarray  # (D, law constants): each design's laws' constants
    evaluate: bool  # the first kernel evaluates the laws (Phi is still to be written)


def setup(plan: Plan, times: np.ndarray, D: int, laws: Sequence[Sequence[DriveLaw]] | None,
          phi: np.ndarray | None, path_dependent: bool) -> Inputs:
    """The compiled backend's inputs: whether its first kernel evaluates the laws (nothing
    gave the drive values, no lead-in is possible, and every design's laws have the plan's
    shape: their constants are data, so one kernel serves all designs)."""
    if not available():
        raise BackendUnavailable(_MISSING)
    n = len(law_constants(plan.laws))
    evaluate = phi is None and not path_dependent and 0 in dict(segments(plan))
    LC = np.zeros((D, n))
    if evaluate and laws is None:
        LC[:] = np.asarray(law_constants(plan.laws), dtype=float)
    elif evaluate:
        assert laws is not None
        shape = law_shape(plan.laws)
        evaluate = all(law_shape(ls) == shape for ls in laws)
        if evaluate:
            for d in range(D):
                LC[d] = law_constants(laws[d])
    return Inputs(np.ascontiguousarray(times, dtype=float), LC, evaluate)


def run(plan: Plan, inputs: Inputs, k: int, X: np.ndarray, C: np.ndarray, Phi: np.ndarray,
        TH: np.ndarray | None, valid: np.ndarray, skip: int, first: bool, raw: bool = True,
        unplaced: np.ndarray | None = None) -> list[tuple[int, int, int]]:
    """Segment k of the plan's kernels over the whole run (``first``: it starts the plan, at
    step 0, so it checks the drives and writes the ground; ``raw`` and ``unplaced``: see
    :func:`run_segment`); its failures as (step, design, sample)."""
    known = default_known(plan)
    if TH is not None and k:  # what the blocks before it left (TH finite somewhere)
        known[k] = frozenset(b for b in range(TH.shape[0]) if np.isfinite(TH[b]).any())
    kern = kernels(plan, known, zero_turns(plan, C))
    th = TH if TH is not None else np.empty((0, 0, 0))
    assert len(segments(plan)) == len(kern.module.segments)
    assert first == (kern.module.segments[k].start == 0)
    return run_segment(kern, k, X, C, Phi, inputs.LC, inputs.times, th, valid, skip,
                       first and inputs.evaluate, raw, unplaced)
