"""The Python API: load a mechanism, check it, plan it and simulate it.

>>> import mechc
>>> m = mechc.load("examples/fourbar.mech")
>>> r = m.simulate(steps=8, duration=1.0)
>>> r.P.shape, r.point("B").shape
((8, 5, 2), (8, 2))
>>> link = mechc.load("examples/drag_link.mech")
>>> batch = link.simulate(steps=8, params={"input_len": [3.9, 4.0, 4.1]})  # 3 designs, cm
>>> batch.P.shape, bool(batch.valid.all())
((3, 8, 5, 2), True)
>>> print(m.plan.describe().splitlines()[0])
solving path of `fourbar`: 3 steps

(``tests/test_docs.py`` runs this example from the repository's root; see ``docs/api.md``.)
"""

from __future__ import annotations

import math
import numbers
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import NamedTuple

from .compiler import CompileResult, Diagnostic, Model, Session
from .compiler.driver import Roots
from .compiler.plan import compile_plan
from .compiler.steps import Plan, PlanError
from .errors import MechcError, RunTooLarge, SimulationError

__all__ = ["Mechanism", "MechcError", "Param", "PlanError", "RunTooLarge", "SimulationError",
           "load", "load_result", "loads"]


def _steps(steps) -> int:
    """``steps`` as the CLI's --steps takes it: a whole number (an int or a numpy integer,
    not a bool, a float or a string), at least 1 and at most MAX_STEPS."""
    from .simulate import MAX_STEPS

    if isinstance(steps, (bool, float)) or not isinstance(steps, numbers.Integral):
        raise TypeError(f"steps must be a whole number (an int), not {steps!r} "
                        f"({type(steps).__name__})")
    n = int(steps)
    if n < 1:
        raise ValueError(f"steps must be at least 1, not {n}")
    if n > MAX_STEPS:
        raise ValueError(f"steps {n:,} is more than mechc runs at once ({MAX_STEPS:,}): run "
                         "in several shorter durations")
    return n


def _duration(duration) -> float:
    """``duration`` in seconds: a real number (not a bool or a string), finite and positive."""
    if isinstance(duration, bool) or not isinstance(duration, numbers.Real):
        raise TypeError(f"duration must be a number of seconds, not {duration!r} "
                        f"({type(duration).__name__})")
    t = float(duration)
    if not (t > 0 and math.isfinite(t)):
        raise ValueError(f"duration must be positive and finite, not {t}")
    return t


def _flag(name: str, value) -> bool:
    import numpy as np

    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be True or False, not {value!r} ({type(value).__name__})")
    return bool(value)


class Param(NamedTuple):
    """A design parameter: its value in the mechanism's units (``unit``: its length unit, rad,
    s, or "" for a plain number), its `in LO .. HI` range (or None) and what kind of quantity
    it is (``doc``, e.g. "a length")."""

    name: str
    value: float
    unit: str
    range: tuple[float, float] | None
    doc: str


def _backend(backend) -> str | None:
    """``backend`` checked: None (``$MECHC_BACKEND``, else auto) or one of BACKENDS."""
    from .runtime.execute import BACKENDS, backend_name

    if backend is None:
        backend_name(None)  # a bad $MECHC_BACKEND is a ValueError here, not mid-run
        return None
    if not isinstance(backend, str):
        raise TypeError(f"backend must be a string ({', '.join(BACKENDS)}), not "
                        f"{type(backend).__name__}")
    return backend_name(backend)


def _unit_words(dim, length_unit: str) -> str:
    """The unit a value of dimension ``dim`` is held in: "mm", "rad", "mm/s", "rad/s", ""."""
    if dim is None:
        return ""
    num: list[str] = []
    den: list[str] = []
    for name, e in ((length_unit, dim.length), ("rad", dim.angle), ("s", dim.time)):
        (num if e > 0 else den).extend([name if abs(e) == 1 else f"{name}^{abs(e)}"] if e else [])
    text = "·".join(num) or ("1" if den else "")
    return text + ("/" + "·".join(den) if den else "")


@dataclass(repr=False)
class Mechanism:
    """One compiled, valid mechanism."""

    model: Model
    result: CompileResult
    _plan: Plan | None = None

    @property
    def name(self) -> str:
        return self.model.name

    @property
    def params(self) -> Mapping[str, Param]:
        """Every design parameter, read-only: name → :class:`Param`, in the file's order: the
        mechanism's own params, then its file's, then those of the parts it uses under the
        use's name (`front.a`, in this mechanism's units). Each name is a key that
        ``simulate(params=...)`` takes, in the same units."""
        out = {}
        for p in (*self.model.params, *self.model.part_params):
            rng = None if p.low is None or p.high is None else (p.low, p.high)
            out[p.name] = Param(p.name, p.value, _unit_words(p.dimension, self.model.unit),
                                rng, p.dim)
        return MappingProxyType(out)

    def __repr__(self) -> str:
        m = self.model
        return (f"<mechc.Mechanism `{m.name}` from {m.path}: {len(m.points)} points, "
                f"{len(m.bodies) - 1} bodies, {len(m.drives)} drive"
                f"{'s' * (len(m.drives) != 1)}, {len(self.params)} params, unit {m.unit}, "
                f"{m.steps} steps over {m.duration:g} s>")

    def check(self) -> list[Diagnostic]:
        """The diagnostics (warnings included) of compiling the file this mechanism came from;
        problems of its schedule are raised by :meth:`simulate`."""
        return list(self.result.diagnostics)

    @property
    def plan(self) -> Plan:
        if self._plan is None:
            self._refuse_block()
            self._plan = compile_plan(self.model)
        return self._plan

    def _refuse_block(self) -> None:
        """A building block (no ground point) cannot be planned or run alone (M0309)."""
        from .compiler.rigidity import cannot_run

        a = next((a for a in self.result.analyses if a.model is self.model), None)
        if a is not None and a.mobility.block:
            raise MechcError(self.result, [cannot_run(self.model, a.mobility,
                                                         a.users_text(run=True))])

    def simulate(self, steps: int | None = None, duration: float | None = None, *,
                 params: dict | None = None, allow_partial: bool = False,
                 check_ranges: bool = True, backend: str | None = None,
                 derivatives: bool = False):
        """Simulate the mechanism's own schedule (or ``steps``/``duration``, in s).

        With ``params`` (a dict of param name → a sequence of values, one per design, in the
        mechanism's units: its length unit, rad, s), every design is run through the same plan
        at once and a :class:`DesignResults` is returned (arrays with a leading design axis;
        ``results[d]`` is design d as a plain Result). The values must lie in the params'
        `in LO .. HI` ranges unless ``check_ranges=False``.

        ``backend``: ``"numpy"``, ``"compiled"`` (numba kernels, the same results; raises
        ``BackendUnavailable`` without numba) or ``"auto"`` (compiled when it pays); default
        ``$MECHC_BACKEND``, else auto ([performance.md](performance.md)).

        ``derivatives=True`` adds the velocities and accelerations: ``V``, ``A`` of every
        point and ``Omega``, ``Alpha`` of every body (exact, through the plan; in the length
        unit and rad per s and per s²; docs/results.md), on the Result or the batch.

        Arguments are checked as the CLI checks its flags (TypeError, ValueError); a run
        whose arrays would not fit in memory raises :class:`RunTooLarge` before it starts.
        """
        from .simulate import simulate_designs, simulate_model

        steps = self.model.steps if steps is None else _steps(steps)
        duration = self.model.duration if duration is None else _duration(duration)
        allow_partial = _flag("allow_partial", allow_partial)
        check_ranges = _flag("check_ranges", check_ranges)
        backend = _backend(backend)
        derivatives = _flag("derivatives", derivatives)
        plan = self.plan  # a PlanError here is a limitation of mechc: please report it
        if params is not None:
            return simulate_designs(self, params, steps, duration, allow_partial, check_ranges,
                                    backend, derivatives=derivatives)
        return simulate_model(self.model, plan, self.result, steps, duration, allow_partial,
                              backend=backend, derivatives=derivatives)


def _pick(result: CompileResult, mechanism: str | None) -> Mechanism:
    if result.diagnostics.has_errors:
        raise MechcError(result)
    models = result.models
    if not models:
        raise MechcError(result, list(result.diagnostics))
    if mechanism is None:
        return Mechanism(models[-1], result)
    for m in models:
        if m.name == mechanism:
            return Mechanism(m, result)
    for a in result.analyses:  # the words of the CLI's --mechanism for a part
        if a.model.name == mechanism and a.ok and a.mobility.block:
            return Mechanism(a.model, result)  # a building block: simulate says M0309
        if a.model.name == mechanism and a.is_part:
            users = a.users_text()
            raise KeyError(f"`{mechanism}` is a part used by {users} and has no drive of its "
                           f"own, so it cannot run alone; load {a.users_text(run=True)} "
                           "(mechanism=), or give "
                           f"`{mechanism}` a drive")
    raise KeyError(f"no mechanism `{mechanism}`; the file has "
                   + ", ".join(f"`{m.name}`" for m in models))


def load(path: str | Path, mechanism: str | None = None, *,
         root: Roots | None = None) -> Mechanism:
    """Compile a `.mech` file; the last mechanism unless ``mechanism`` names one.

    Its imports may read the `.mech` files below ``root`` (a folder or a list of folders;
    default: the file's folder) and `std/...`. Raises :class:`MechcError` (with the rendered
    diagnostics) when the file has errors.
    """
    if isinstance(path, bytes) or not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"load takes a file's path (a str or a Path), not "
                        f"{type(path).__name__}" + ("; to compile source text use loads"
                                                     if isinstance(path, bytes) else ""))
    if mechanism is not None and not isinstance(mechanism, str):
        raise TypeError(f"mechanism must be a mechanism's name (a str), not {mechanism!r}")
    s = Session(root)
    s.add_file(path, str(path))
    return _pick(s.result(), mechanism)


def loads(text: str, mechanism: str | None = None, name: str = "<string>", *,
          root: Roots | None = None) -> Mechanism:
    """Compile `.mech` source text. Its imports are relative to the current folder and may read
    the `.mech` files below ``root`` (default: the current folder) and `std/...`; text from
    someone else should be given ``root=`` a folder of its own (or one with no `.mech` files)."""
    if not isinstance(text, str):
        raise TypeError(f"loads takes the source as a str, not {type(text).__name__}"
                        + ("; decode it first: loads(data.decode('utf-8'))"
                           if isinstance(text, (bytes, bytearray)) else ""))
    if not isinstance(name, str):
        raise TypeError(f"name must be a str (what diagnostics call the text), not "
                        f"{type(name).__name__}")
    if mechanism is not None and not isinstance(mechanism, str):
        raise TypeError(f"mechanism must be a mechanism's name (a str), not {mechanism!r}")
    s = Session(root)
    s.add_text(text, name)
    return _pick(s.result(), mechanism)



def load_result(path: str | Path):
    """Read a result file (`.npz`, written by ``mechc run``, ``Result.save`` or
    ``DesignResults.save``) back: a Result, or a DesignResults for a batch's file. A missing
    file, a file that is not an `.npz`, one that mechc did not write or that a newer mechc
    wrote raises :class:`mechc.ResultFileError` (a ValueError) naming the path and the reason."""
    from .runtime.result import read_result

    return read_result(path)
