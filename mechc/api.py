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

from dataclasses import dataclass
from pathlib import Path

from .compiler import CompileResult, Diagnostic, Model, Session
from .compiler.driver import Roots
from .compiler.plan import compile_plan
from .compiler.steps import Plan, PlanError
from .errors import MechcError, SimulationError

__all__ = ["Mechanism", "MechcError", "PlanError", "SimulationError", "load", "loads"]


@dataclass
class Mechanism:
    """One compiled, valid mechanism."""

    model: Model
    result: CompileResult
    _plan: Plan | None = None

    @property
    def name(self) -> str:
        return self.model.name

    def check(self) -> list[Diagnostic]:
        """The diagnostics (warnings included) of compiling the file this mechanism came from;
        problems of its schedule are raised by :meth:`simulate`."""
        return list(self.result.diagnostics)

    @property
    def plan(self) -> Plan:
        if self._plan is None:
            self._plan = compile_plan(self.model)
        return self._plan

    def simulate(self, steps: int | None = None, duration: float | None = None, *,
                 params: dict | None = None, allow_partial: bool = False):
        """Simulate the mechanism's own schedule (or ``steps``/``duration``, in s).

        With ``params`` (a dict of param name → a sequence of values, one per design, in the
        mechanism's units: its length unit, rad, s), every design is run through the same plan
        at once and a :class:`DesignResults` is returned (arrays with a leading design axis;
        ``results[d]`` is design d as a plain Result).
        """
        from .simulate import simulate_designs, simulate_model

        steps = self.model.steps if steps is None else int(steps)
        duration = self.model.duration if duration is None else float(duration)
        if steps < 1:
            raise ValueError(f"steps must be at least 1, not {steps}")
        if not duration > 0:
            raise ValueError(f"duration must be positive, not {duration}")
        plan = self.plan  # a PlanError here is a limitation of mechc: please report it
        if params:
            return simulate_designs(self, params, steps, duration, allow_partial)
        return simulate_model(self.model, plan, self.result, steps, duration, allow_partial)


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
    raise KeyError(f"no mechanism `{mechanism}`; the file has "
                   + ", ".join(f"`{m.name}`" for m in models))


def load(path: str | Path, mechanism: str | None = None, *,
         root: Roots | None = None) -> Mechanism:
    """Compile a `.mech` file; the last mechanism unless ``mechanism`` names one.

    Its imports may read the `.mech` files below ``root`` (a folder or a list of folders;
    default: the file's folder) and `std/...`. Raises :class:`MechcError` (with the rendered
    diagnostics) when the file has errors.
    """
    s = Session(root)
    s.add_file(path, str(path))
    return _pick(s.result(), mechanism)


def loads(text: str, mechanism: str | None = None, name: str = "<string>", *,
          root: Roots | None = None) -> Mechanism:
    """Compile `.mech` source text. Its imports are relative to the current folder and may read
    the `.mech` files below ``root`` (default: the current folder) and `std/...`; text from
    someone else should be given ``root=`` a folder of its own (or one with no `.mech` files)."""
    s = Session(root)
    s.add_text(text, name)
    return _pick(s.result(), mechanism)

