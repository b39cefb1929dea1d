"""The errors of the Python API: `MechcError` (a file with errors, its diagnostics rendered),
`SimulationError` (a sample that cannot be assembled) and `RunTooLarge` (a run that would not
fit in memory, M0610); `OutputError` (a file that cannot be written there, M0702) is the
runtime's, re-exported here. They live apart from ``api.py`` so
that ``simulate.py``, which raises them, and ``api.py``, which calls the simulation, each
import them from here and never each other; this module owns nothing else.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .compiler import CompileResult, Diagnostic

from .runtime.files import OutputError

__all__ = ["MechcError", "OutputError", "RunTooLarge", "SimulationError"]


class MechcError(Exception):
    """The file has errors; ``diagnostics`` holds them and ``str()`` renders them."""

    def __init__(self, result: CompileResult, diagnostics: list[Diagnostic] | None = None):
        from .compiler.render import render_text

        self.result = result
        self.diagnostics = diagnostics if diagnostics is not None else [
            d for d in result.diagnostics if d.is_error]
        super().__init__(render_text(self.diagnostics, result.sources).rstrip())


class SimulationError(MechcError):
    """A sample could not be assembled (a lock-up, a dead point)."""


class RunTooLarge(MechcError, MemoryError):
    """A run whose arrays would not fit in the memory available (M0610), refused before
    anything is allocated; it is also a ``MemoryError``, and not a ``SimulationError``: no
    sample failed."""
