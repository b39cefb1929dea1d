"""Running each valid mechanism's own schedule (specification §5), as `mechc check` and the
language server do: a file that checks clean but cannot be assembled somewhere along its own
schedule gets the run's diagnostics (M0601, M0602, M0605, M0603, …), the run's warnings and the
singular poses (M0612, M0613). One function, so the editor and the command line say the same
thing about the same file.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .compiler import CompileResult
    from .compiler.driver import FileResult

__all__ = ["CHECK_RUN_LIMIT", "ScheduleRuns", "run_own_schedules"]

#: a mechanism's own schedule is run when it has at most this many samples
CHECK_RUN_LIMIT = 200_000


@dataclass
class ScheduleRuns:
    """The names of the mechanisms of one file whose run failed, and of those not run (too
    many samples, a plan mechc cannot simulate yet, or a run too large for this machine)."""

    failed: set[str] = field(default_factory=set)
    skipped: set[str] = field(default_factory=set)


def run_own_schedules(result: CompileResult, fr: FileResult) -> ScheduleRuns:
    """Run the schedule of each valid mechanism of ``fr`` on the numpy backend (whatever
    ``MECHC_BACKEND`` says: these runs are small, and `check` never imports numba; the
    compiled backend gives the same results), adding the runs' diagnostics to ``result``'s.
    Parts and mechanisms without ground (M0309) are not run and not counted."""
    from .compiler.plan import compile_plan
    from .compiler.steps import PlanError
    from .errors import RunTooLarge, SimulationError
    from .simulate import simulate_model
    from .singular import singular_poses

    runs = ScheduleRuns()
    for a in fr.analyses:
        if not a.ok or a.is_part or a.mobility.block:
            continue
        if a.model.steps > CHECK_RUN_LIMIT:
            runs.skipped.add(a.model.name)
            continue
        try:
            plan = compile_plan(a.model)
        except PlanError:  # checks clean; `run` says what it cannot simulate yet
            runs.skipped.add(a.model.name)
            continue
        try:
            res = simulate_model(a.model, plan, result, a.model.steps, a.model.duration,
                                 backend="numpy", measures=False)
        except RunTooLarge:  # not on this machine: `run` says why (M0610)
            runs.skipped.add(a.model.name)
            continue
        except SimulationError as exc:
            result.diagnostics.extend(exc.diagnostics)
            runs.failed.add(a.model.name)
            continue
        result.diagnostics.extend(res.warnings)
        result.diagnostics.extend(singular_poses(a.model, plan, res))
    return runs
