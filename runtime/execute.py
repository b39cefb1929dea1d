"""Execute a solving plan with numpy, vectorised over designs × samples.

Positions are held in one array ``P`` of shape ``(D, S, n, 2)``: D designs (sets of
dimensions for the same topology), S samples, n points. Every closed-form step is one kernel
over the whole ``(D, S)`` batch, with no Python loop over samples or designs; its tolerances are
relative (a sketch of any size is treated alike). Numeric blocks are ``blocks.py``'s: a damped
Newton batched over designs, sample after sample, following each design's assembly.

A sample where a step has no real solution is not smeared into NaN silently: each step reports
a validity mask, the first failure of each step is kept (:class:`Failure`), and ``valid`` is
false for the sample.

This module imports only the compiler's plain data types (the Plan and its drive laws).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, TypeAlias

import numpy as np

from ..compiler.law import DriveLaw, evaluate_law
from ..compiler.steps import EqKind, Plan, Step, StepKind
from .backends import BACKENDS, backend_name, choose_backend
from .blocks import solve_block
from .clusters import cluster, cluster_line
from .frames import Known, direction, frame_lengths

if TYPE_CHECKING:
    from .compiled import Inputs

__all__ = ["BACKENDS", "MAX_DRIVE_ANGLE", "TOO_FAR", "Failure", "RunOutput", "backend_name",
           "choose_backend", "run_plan", "unwrap_angles"]

#: A rotary drive's angle beyond this (rad) is refused at its sample (M0609): past 2³² the
#: spacing of doubles passes 10⁻⁶ rad, and the drive's direction becomes rounding noise.
#: compiler/assembly.py explains it (a finite value in a sample refused before any step).
MAX_DRIVE_ANGLE = 2.0 ** 32

#: what a kernel returns: a (D, S) mask of the samples it solved, or True when it cannot fail
Solved: TypeAlias = np.ndarray | bool


@dataclass(frozen=True)
class Failure:
    """The first sample at which one step could not be solved. ``cause`` is empty for "no
    solution", ``"branch"`` for a numeric block that could not follow its assembly (a singular
    pose between two samples), ``"precision"`` for one too small for double precision."""

    step: int
    design: int
    sample: int
    cause: str = ""


@dataclass
class RunOutput:
    P: np.ndarray  # (D, S, n, 2), NaN where a sample is not valid
    Phi: np.ndarray  # (D, a, S) drive values
    valid: np.ndarray  # (D, S)
    failures: list[Failure]
    P_raw: np.ndarray  # positions as far as each step got (for explaining failures)
    TH: np.ndarray | None = None  # (bodies, D, S) unwrapped orientations that ROLL computed
    #: (D,) the designs with a valid sample whose positions are not all finite, when the
    #: compiled backend's last kernel found them (None: not looked for)
    unplaced: np.ndarray | None = None


def run_plan(plan: Plan, times: np.ndarray, constants: np.ndarray | None = None,
             laws: Sequence[Sequence[DriveLaw]] | None = None,
             progress: Callable[[float], None] | None = None,
             phi: np.ndarray | None = None, stop_on_failure: bool = False,
             raw: bool = True, backend: str | None = None) -> RunOutput:
    """Solve every sample. ``constants`` is (D, n_consts) for D designs (default: the plan's
    own sketch); ``laws`` per design (a list of D tuples of DriveLaw; default: the plan's).
    ``progress(fraction)`` is called as the steps (and a numeric block's samples) are done.
    ``stop_on_failure``: the caller stops at the first failure, so a numeric block need not
    follow a design past its first unsolved sample (its later samples are left unsolved).
    ``raw=False``: the caller does not read the positions of the samples that are not valid,
    so they are made NaN in place (``P`` is ``P_raw``) instead of in a copy of every position.

    numpy's floating-point warnings are off inside: a sample that cannot be placed (a schedule
    that overflows, circles that do not meet) becomes NaN and not valid, with its reason in
    ``failures``, so a warning would only show users a path inside mechc.

    ``backend``: ``"numpy"`` (these kernels), ``"compiled"`` (``runtime/compiled.py``'s, the
    same results), ``"auto"`` (compiled when numba is there and the run pays for loading or
    compiling its kernels: :func:`choose_backend`); default ``$MECHC_BACKEND``, else auto."""
    with np.errstate(all="ignore"):
        return _run_plan(plan, times, constants, laws, progress, phi, stop_on_failure, raw,
                         backend_name(backend))


def _run_plan(plan: Plan, times: np.ndarray, constants: np.ndarray | None,
              laws: Sequence[Sequence[DriveLaw]] | None,
              progress: Callable[[float], None] | None,
              phi: np.ndarray | None, stop_on_failure: bool, raw: bool,
              backend: str) -> RunOutput:
    times = np.asarray(times, dtype=float)
    C = np.asarray(plan.constants if constants is None else constants, dtype=float)
    if C.ndim == 1:
        C = C[None, :]
    D, S = C.shape[0], times.shape[0]
    fast = None
    if choose_backend(plan, D, S, backend) == "compiled":
        from . import compiled

        fast = compiled.setup(plan, times, D, laws, phi, _path_dependent(plan))
        C = np.ascontiguousarray(C)
    if fast is not None and fast.evaluate:  # the kernel evaluates the laws as it goes
        Phi = np.empty((D, len(plan.laws), S))
    elif phi is not None:  # the drive values of every design, already evaluated
        Phi = np.asarray(phi, dtype=float)
    else:
        design_laws = laws if laws is not None else [plan.laws] * D
        Phi = np.empty((D, len(plan.laws), S))
        for d in range(D):
            for k, law in enumerate(design_laws[d]):
                Phi[d, k] = np.broadcast_to(np.asarray(evaluate_law(law.expr, times), float),
                                            (S,))
    lead, too_far = _lead_in(plan, C, laws, Phi)
    L = lead.shape[2]
    if L:  # run from the sketch: the lead-in samples first, dropped from the output below
        out = _solve(plan, C, np.concatenate([lead, Phi], axis=2), progress, stop_on_failure,
                     skip=L, raw=raw, fast=fast)
        out = _without_lead_in(out, L)
    elif fast is None and D * S > 2 * TILE and _independent_samples(plan):
        out = _solve_tiled(plan, C, Phi, progress, raw)
    else:
        out = _solve(plan, C, Phi, progress, stop_on_failure, raw=raw, fast=fast)
    if out.unplaced is not None:
        out.unplaced &= ~too_far
    if too_far.any():  # whole turns from the sketch to sample 0 cannot be counted
        if out.P is out.P_raw and raw:
            out.P = out.P.copy()
        out.valid[too_far] = False
        out.P[too_far] = np.nan
        out.failures.insert(0, Failure(TOO_FAR, int(np.flatnonzero(too_far)[0]), 0))
    return out


#: the ``step`` of a Failure for a drive whose sample 0 is too far from the sketch to lead in
#: (M0611: its whole turns from the sketch cannot be counted)
TOO_FAR = -2


#: Rotary drives whose value at sample 0 is more than this from the sketch get lead-in samples
#: (at most this far apart) from the sketch to sample 0: bodies' and wheels' angles are then
#: unwrapped from the sketch, whole turns included (a crank started one turn on turns the
#: gears it drives one turn on), and numeric blocks follow their assembly there.
LEAD_IN_STEP = np.radians(5.0)
#: the most lead-in samples (beyond, they are spaced wider: up to 2 000 turns stay < ½ turn)
MAX_LEAD_IN = 4096


def _lead_in(plan: Plan, C: np.ndarray, laws, Phi: np.ndarray) -> tuple[np.ndarray,
                                                                          np.ndarray]:
    """(D, drives, L) drive values from the sketch (excluded) to sample 0 (excluded), evenly
    spaced so that no rotary drive moves more than LEAD_IN_STEP between two of them; L = 0
    when sample 0 is near the sketch. The sketch's angle of a rotary drive is its plan
    constant `NAME.initial` (per design), else its law's ``initial``. At most as many lead-in
    samples as the run has samples (and MAX_LEAD_IN), so the run's memory at most doubles;
    the (D,) mask of designs that would then step more than a quarter turn is returned too
    (they are not run: M0611)."""
    D, A = Phi.shape[0], Phi.shape[1]
    none = np.zeros(D, dtype=bool)
    if not A or Phi.shape[2] == 0 or not _path_dependent(plan):
        return np.zeros((D, A, 0)), none
    start = np.empty((D, A))
    names = list(plan.const_names)
    for k, name in enumerate(plan.drive_names):
        key = f"{name}.initial"
        if key in names:
            start[:, k] = C[:, names.index(key)]
        else:
            start[:, k] = [(laws[d][k] if laws is not None else plan.laws[k]).initial
                           for d in range(D)]
    first = Phi[:, :, 0]
    with np.errstate(all="ignore"):
        turn = np.zeros(D)
        for k, law in enumerate(plan.laws):
            if law.quantity == "angle":
                gap = np.abs(first[:, k] - start[:, k])
                turn = np.fmax(turn, np.where(np.isfinite(gap), gap, 0.0))
        need = float(np.max(turn, initial=0.0)) / LEAD_IN_STEP
    if not need > 1.0:
        return np.zeros((D, A, 0)), none
    L = min(int(np.ceil(need)) - 1, MAX_LEAD_IN, max(Phi.shape[2], 72))
    too_far = turn / (L + 1) > np.pi / 2
    if L < 1:
        return np.zeros((D, A, 0)), too_far
    f = np.arange(1, L + 1) / (L + 1)
    with np.errstate(all="ignore"):
        return start[:, :, None] + (first - start)[:, :, None] * f[None, None, :], too_far


def _path_dependent(plan: Plan) -> bool:
    """Whether the plan's results depend on the way from the sketch to sample 0: a numeric
    block (it follows its assembly), or a rolling step that reads an angle from points (the
    turn nearest the sketch); closed forms take their branch from the sketch, and angles that
    come from an angle state (a drive turning a body against the ground) are exact."""
    state = {0}
    for st in plan.steps:
        if st.kind in (StepKind.NUMERIC, StepKind.CLUSTER, StepKind.CLUSTER_LINE):
            # (a CLUSTER's turn is unwrapped from the sketch)
            return True
        if st.kind is StepKind.POLAR and len(st.bodies) == 2 and st.bodies[1] == 0:
            state.add(st.bodies[0])
        elif st.kind is StepKind.ROLL:
            _, _, p, _ = st.points
            carrier = st.bodies[2] if len(st.bodies) > 2 else -1
            if (p >= 0 and st.bodies[0] not in state) or carrier not in state:
                return True
            state.add(st.bodies[1])
        elif st.kind is StepKind.EPICYCLIC:
            _, _, p1, _, p2, _ = st.points
            b1, b2, carrier, planet = st.bodies
            if (p1 >= 0 and b1 not in state) or (p2 >= 0 and b2 not in state):
                return True
            state.update((carrier, planet))
    return False


#: Plans whose samples are independent are solved at most this many (design, sample) pairs at
#: a time: each step's temporaries then stay in the processor's caches instead of streaming
#: through memory (a four-bar's 3 M samples: 0.7 s whole, 0.35 s in tiles; 10 000 drag-link
#: designs × 360: 0.6–1.0 s whole, 0.5 s in tiles), and every number is the same to the bit
#: (the same operations on the same values).
TILE = 32768


def _independent_samples(plan: Plan) -> bool:
    """Whether each (design, sample) is solved from its own drive values alone: no numeric
    block (it continues from the sample before) and no rolling step (bodies' angles are
    unwrapped over the samples)."""
    return not any(st.kind in (StepKind.NUMERIC, StepKind.ROLL, StepKind.EPICYCLIC,
                               StepKind.CLUSTER, StepKind.CLUSTER_LINE)
                   or any(e.kind is EqKind.ROLLING for e in st.equations)
                   for st in plan.steps)


def _solve_tiled(plan: Plan, C: np.ndarray, Phi: np.ndarray,
                 progress: Callable[[float], None] | None, raw: bool = True) -> RunOutput:
    """``_solve`` over tiles of designs × samples of about TILE pairs, each writing its part of
    one position array in place: the same positions, validity and first failure of each step
    as one ``_solve`` of the whole."""
    D, S, n = C.shape[0], Phi.shape[2], plan.n_points
    ds = min(S, TILE)  # samples per tile: whole runs of samples where they fit
    dd = max(1, TILE // ds)  # designs per tile
    X = np.empty((n, 2, D, S))  # each tile's steps write their part of it in place
    valid = np.empty((D, S), dtype=bool)
    first: dict[int, Failure] = {}  # step -> its first failure (by sample, then design)
    tiles = [(a, b) for a in range(0, D, dd) for b in range(0, S, ds)]
    for k, (a, b) in enumerate(tiles):
        tile_progress = (None if progress is None else
                         (lambda f, k=k: progress((k + f) / len(tiles))))
        out = _solve(plan, C[a:a + dd], Phi[a:a + dd, :, b:b + ds], tile_progress, False,
                     X=X[:, :, a:a + dd, b:b + ds])
        valid[a:a + dd, b:b + ds] = out.valid
        for f in out.failures:
            f = Failure(f.step, f.design + a, f.sample + b, f.cause)
            old = first.get(f.step)
            if old is None or (f.sample, f.design) < (old.sample, old.design):
                first[f.step] = f
    failures = [first[k] for k in sorted(first, key=lambda step: (step != -1, step))]
    P = P_raw = X.transpose(2, 3, 0, 1)  # (D, S, n, 2), a view, as _solve's
    if failures:
        P = _not_valid_nan(X, valid, raw)
    return RunOutput(P, Phi, valid, failures, P_raw)


def _not_valid_nan(X: np.ndarray, valid: np.ndarray, raw: bool) -> np.ndarray:
    """The (D, S, n, 2) positions of ``X`` (n, 2, D, S), NaN where not ``valid``: a copy
    (``raw``: X keeps the positions as far as each step got), or X itself, NaN in place."""
    if raw:
        P = X.transpose(2, 3, 0, 1).copy()
        P[~valid] = np.nan
        return P
    np.copyto(X, np.nan, where=~valid)  # contiguous (D, S) planes, no copy
    return X.transpose(2, 3, 0, 1)


def _without_lead_in(out: RunOutput, L: int) -> RunOutput:
    """The run's output with its first L (lead-in) samples dropped (its failures are already
    counted from sample L: see ``_solve``'s ``skip``)."""
    P_raw = out.P_raw[:, L:]
    P = out.P[:, L:]
    TH = out.TH[:, :, L:] if out.TH is not None else None
    return RunOutput(P, out.Phi[:, :, L:], out.valid[:, L:], out.failures, P_raw, TH,
                     out.unplaced)


def _solve(plan: Plan, C: np.ndarray, Phi: np.ndarray,
           progress: Callable[[float], None] | None, stop_on_failure: bool,
           skip: int = 0, X: np.ndarray | None = None, raw: bool = True,
           fast: Inputs | None = None) -> RunOutput:
    """Every step of ``plan`` over the (D, drives, S) drive values ``Phi``; the first ``skip``
    samples are a lead-in: failures are looked for after them (and counted from there), a
    numeric block's stop in them (a branch it cannot follow) is its failure at the first
    sample after. With ``X`` given (a tile of a whole run's positions), ``P`` is left as
    ``P_raw``: the caller makes the whole run's NaN. With ``fast``, each run of closed-form
    steps is one compiled kernel (``runtime/compiled.py``), the numeric blocks between them
    as here."""
    D, S, n = C.shape[0], Phi.shape[2], plan.n_points
    tile = X is not None
    # Internally each coordinate of each point is one contiguous (D, S) array: X[i, 0], X[i, 1].
    # Every point is written by the ground or by a step (the planner solves them all), so the
    # array need not be filled first.
    if X is None:  # (else a tile's part of the whole run's, written in place)
        X = np.empty((n, 2, D, S))
    runs: dict[int, tuple[int, int]] = {}
    if fast is not None:
        from . import codegen

        runs = {a: (k, b) for k, (a, b) in enumerate(codegen.segments(plan))}
        if sum(b - a for a, b in runs.values()) < len(plan.steps):  # (numeric blocks read
            Phi = np.ascontiguousarray(Phi, dtype=float)  # it too; a kernel takes it as is)
    fused = 0 in runs  # the first kernel checks the drives and writes the ground
    failures: list[Failure] = []
    # (a fused first kernel writes valid; else the drive check here)
    valid = np.empty((D, S), dtype=bool) if fused else _start(plan, X, C, Phi, skip, failures)
    ground = np.stack([C[:, [cx, cy]] for cx, cy in zip(plan.ground_consts[::2],
                                                         plan.ground_consts[1::2])], axis=1) \
        if plan.ground_points else np.zeros((D, 0, 2))
    # bodies' orientations relative to the sketch, unwrapped over the samples (ground: 0); only
    # plans with rolling pairs need them (the POLAR steps then record the angles they set)
    TH: np.ndarray | None = None
    if any(s.kind in (StepKind.ROLL, StepKind.EPICYCLIC, StepKind.CLUSTER,
                      StepKind.CLUSTER_LINE)
           or any(e.kind is EqKind.ROLLING for e in s.equations) for s in plan.steps):
        TH = np.full((len(plan.body_names), D, S), np.nan)
        TH[0] = 0.0
    total = max(1, len(plan.steps))
    lengths = frame_lengths(plan)
    unplaced: np.ndarray | None = None
    nan_done = False  # the last kernel made the samples that are not valid NaN in place
    ok: Solved
    index = 0
    while index < len(plan.steps):
        step = plan.steps[index]
        if progress is not None:
            progress(index / total)
        if index in runs:
            assert fast is not None
            k, stop = runs[index]
            from . import compiled

            if stop == len(plan.steps):  # the last: it makes the samples not valid NaN itself
                unplaced, nan_done = np.zeros(D, dtype=bool), not raw
            failures.extend(Failure(*f) for f in compiled.run(
                plan, fast, k, X, C, Phi, TH, valid, skip, index == 0, raw or tile, unplaced))
            index = stop
            continue
        causes: dict[int, tuple[int, str]] = {}
        if step.kind is StepKind.NUMERIC:
            done_before = index / total
            block_progress: Callable[[float], None] | None = (
                None if progress is None else
                (lambda f, b=done_before: progress(b + f / total)))
            ok, causes = _numeric_step(step, X, C, Phi, ground, plan.body_points,
                                       _known_angles(step, plan, X, C, TH), block_progress, TH,
                                       stop_on_failure, skip, compiled=fast is not None)
        elif step.kind in (StepKind.ROLL, StepKind.EPICYCLIC) or (
                step.kind is StepKind.PLACE and step.points[1] < 0):
            assert TH is not None  # allocated above for every plan with rolling steps
            if step.kind is StepKind.ROLL:
                ok = _roll(step, X, C, TH)
            elif step.kind is StepKind.EPICYCLIC:
                ok = _epicyclic(step, X, C, TH)
            else:
                ok = _place_turned(step, X, C, TH)
        elif step.kind is StepKind.POLAR:
            ok = _polar(step, X, C, Phi, TH)
        elif step.kind is StepKind.CLUSTER:
            ok = cluster(step, X, C, Phi, TH)
        elif step.kind is StepKind.CLUSTER_LINE:
            ok = cluster_line(step, X, C, Phi, TH)
        else:
            ok = _KERNELS[step.kind](step, X, C, Phi, lengths[index])
        index += 1
        if ok is True:
            continue
        bad = (~ok & valid)[:, skip:]
        if bad.any():
            d, s = _first(bad)
            at, cause = causes.get(int(d), (-1, ""))
            # a block's stop in the lead-in is its failure at sample 0 (where it leads); its
            # raw positions there show the pose where it stopped (for explaining M0607)
            early = 0 <= at < skip and s == 0
            if early:
                X[:, :, int(d), skip] = X[:, :, int(d), at]
            failures.append(Failure(index - 1, int(d), int(s),
                                    cause if at == s + skip or early else ""))
        valid &= ok
    P = P_raw = X.transpose(2, 3, 0, 1)  # (D, S, n, 2), a view: as far as each step got
    if failures and not tile and not nan_done:
        P = _not_valid_nan(X, valid, raw)
    return RunOutput(P, Phi, valid, failures, P_raw, TH, unplaced)


def _first(bad: np.ndarray) -> tuple[int, int]:
    """The (design, sample) of the earliest sample of ``bad`` (D, S), then the first design
    there: two reductions, not a list of every failing pair (half of a random batch's)."""
    s = int(np.argmax(bad.any(axis=0)))
    return int(np.argmax(bad[:, s])), s


def _start(plan: Plan, X: np.ndarray, C: np.ndarray, Phi: np.ndarray, skip: int,
           failures: list[Failure]) -> np.ndarray:
    """The ground points written into X, and the (D, S) samples whose drive values can be
    used: a drive whose schedule has no value (NaN, inf) at a sample places nothing there,
    nor a rotary drive's angle too large for a double to say where it points (its first
    such sample is a failure of step -1)."""
    for g, (cx, cy) in zip(plan.ground_points, zip(plan.ground_consts[::2],
                                                    plan.ground_consts[1::2])):
        X[g, 0] = C[:, cx, None]
        X[g, 1] = C[:, cy, None]
    D, S = Phi.shape[0], Phi.shape[2]
    valid = np.isfinite(Phi).all(axis=1) if Phi.shape[1] else np.ones((D, S), dtype=bool)
    for k, law in enumerate(plan.laws):
        if law.quantity == "angle":
            valid &= ~(np.abs(Phi[:, k]) > MAX_DRIVE_ANGLE)
    if not valid[:, skip:].all():
        d, s = _first(~valid[:, skip:])
        failures.append(Failure(-1, int(d), int(s)))
    return valid


def _numeric_step(step: Step, X: np.ndarray, C: np.ndarray, Phi: np.ndarray,
                  ground: np.ndarray, body_points, series: dict[int, np.ndarray],
                  progress: Callable[[float], None] | None, TH: np.ndarray | None,
                  stop_on_failure: bool, skip: int, compiled: bool = False
                  ) -> tuple[np.ndarray, dict[int, tuple[int, str]]]:
    """One numeric block, for either backend: ``blocks.solve_block`` (numpy), or its compiled
    drop-in ``newton.solve_block_compiled`` (point unknowns, one numba kernel; it hands back
    to ``blocks.solve_block`` the blocks it does not encode), with the same arguments and
    return."""
    if compiled:
        from .newton import solve_block_compiled

        return solve_block_compiled(step, X, C, Phi, ground, body_points, series, progress, TH,
                                    stop_on_failure, skip)
    return solve_block(step, X, C, Phi, ground, body_points, series, progress, TH,
                       stop_on_failure, skip)




def _known_angles(step: Step, plan: Plan, X: np.ndarray, C: np.ndarray,
                  TH: np.ndarray | None) -> dict[int, np.ndarray]:
    """The unwrapped orientations of the known bodies a numeric block with rolling pairs
    reads: the angle state, or the direction between two of their points."""
    if not any(e.kind is EqKind.ROLLING for e in step.equations):
        return {}
    series = {}
    k = 2 * sum(len(plan.body_points[b]) for b in step.bodies)
    extra = step.points[k // 2:]
    for m in range(0, len(extra), 3):
        b, p, q = extra[m:m + 3]
        if p < 0:
            assert TH is not None  # run_plan allocates it for a block with rolling pairs
            series[b] = TH[b]
        else:
            a0 = C[:, step.consts[k], None]
            series[b] = unwrap_angles(np.arctan2(X[q, 1] - X[p, 1], X[q, 0] - X[p, 0]) - a0,
                                      0.0)
        k += 1
    return series


def _col(C: np.ndarray, slot: int) -> np.ndarray:
    """A constant per design, shaped to broadcast over samples: (D, 1)."""
    return C[:, slot, None]


def _place(step: Step, X: np.ndarray, C: np.ndarray, Phi: np.ndarray, how: Known) -> Solved:
    _, p, q, *_ = step.points
    _put(step, X, C, *direction(X, C, p, q, how))
    return True  # NaN in means an earlier step already failed


def _put(step: Step, X: np.ndarray, C: np.ndarray, ex: np.ndarray | float,
         ey: np.ndarray | float) -> None:
    """Place a PLACE step's targets at their local coordinates (u along e, v across it) from
    its anchor."""
    a, _, _, *targets = step.points
    ax, ay = X[a, 0], X[a, 1]
    for n, t in enumerate(targets):
        u = _col(C, step.consts[2 * n])
        v = _col(C, step.consts[2 * n + 1])
        X[t, 0] = ax + u * ex - v * ey
        X[t, 1] = ay + u * ey + v * ex


def unwrap_angles(angle: np.ndarray, near: np.ndarray | float) -> np.ndarray:
    """``angle`` (D, S) made continuous along the samples over its finite values (a failed
    sample in between does not spoil the ones after it), its first sample the turn nearest to
    ``near`` (per design)."""
    finite = np.isfinite(angle)
    if finite.all():
        out = np.unwrap(angle, axis=-1)
    else:  # carry the last finite value over the gaps, unwrap, then put the gaps back
        idx = np.where(finite, np.arange(angle.shape[-1]), 0)
        np.maximum.accumulate(idx, axis=-1, out=idx)
        filled = np.take_along_axis(np.where(finite, angle, 0.0), idx, axis=-1)
        out = np.unwrap(filled, axis=-1)
        out[~finite] = np.nan
    first = np.take_along_axis(out, np.argmax(finite, axis=-1)[..., None], axis=-1)
    return out - 2 * np.pi * np.round((first - near) / (2 * np.pi))


def _roll(step: Step, X: np.ndarray, C: np.ndarray, TH: np.ndarray) -> Solved:
    """The second wheel's orientation from the first's: r1·(θ1 − φ) ± r2·(θ2 − φ) = const
    (± is + for an external mesh and a crossed belt), exact for any number of turns."""
    c1, c2, p, q = step.points
    b1, b2 = step.bodies[:2]
    carrier = step.bodies[2] if len(step.bodies) > 2 else -1
    r1, r2, sign, phi0, a0 = (_col(C, k) for k in step.consts)
    if p < 0 or np.isfinite(TH[b1]).any():
        th1 = TH[b1]  # the angle state: exact (set by a drive, a rolling step or a block)
    else:  # read from its points, unwrapped from the sketch (the run's lead-in): kept as its
        # angle state, so that the result's wheel angles count its whole turns too
        raw = np.arctan2(X[q, 1] - X[p, 1], X[q, 0] - X[p, 0]) - a0
        th1 = unwrap_angles(raw, 0.0)
        TH[b1] = th1
    if carrier >= 0 and np.isfinite(TH[carrier]).any():
        phi = phi0 + TH[carrier]  # the line of centers turns with the body that holds both
    else:
        phi = unwrap_angles(np.arctan2(X[c2, 1] - X[c1, 1], X[c2, 0] - X[c1, 0]), phi0)
    # at the sketch both angles are 0 and phi = phi0
    const = -(r1 + sign * r2) * phi0
    TH[b2] = phi + (const - r1 * (th1 - phi)) / (sign * r2)
    return True


def _known_angle(TH: np.ndarray, X: np.ndarray, b: int, p: int, q: int,
                 a0: np.ndarray) -> np.ndarray:
    """Body b's orientation relative to the sketch: the angle state when it has one, else read
    from its known direction p -> q (sketched at a0), unwrapped."""
    if p < 0 or np.isfinite(TH[b]).any():
        return TH[b]
    TH[b] = unwrap_angles(np.arctan2(X[q, 1] - X[p, 1], X[q, 0] - X[p, 0]) - a0, 0.0)
    return TH[b]


def _epicyclic(step: Step, X: np.ndarray, C: np.ndarray, TH: np.ndarray) -> Solved:
    """A carrier's and its planet's orientations from the two wheels the planet rolls on, both
    centered where the carrier pivots: with φ = φ0 + θ_carrier the line of centers of both
    pairs, the relations r_i·(θ_i − φ) ± r_p·(θ_p − φ) = const are
    (r_i ± r_p)·θ_carrier ∓ r_p·θ_p = r_i·θ_i, two linear equations, exact for any turns."""
    _, _, p1, q1, p2, q2 = step.points
    b1, b2, carrier, planet = step.bodies
    r1, r2, rp, s1, s2, a1, a2 = (_col(C, k) for k in step.consts)
    th1 = _known_angle(TH, X, b1, p1, q1, a1)
    th2 = _known_angle(TH, X, b2, p2, q2, a2)
    m1, m2 = r1 + s1 * rp, r2 + s2 * rp
    n1, n2 = s1 * rp, s2 * rp
    det = -m1 * n2 + m2 * n1
    TH[carrier] = (-n2 * r1 * th1 + n1 * r2 * th2) / det
    TH[planet] = (m1 * r2 * th2 - m2 * r1 * th1) / det
    return True


def _place_turned(step: Step, X: np.ndarray, C: np.ndarray, TH: np.ndarray) -> Solved:
    """PLACE on a body whose orientation comes from the angle state."""
    th = TH[step.bodies[0]]
    _put(step, X, C, np.cos(th), np.sin(th))
    return True


def _slot_turn(step: Step, X: np.ndarray, C: np.ndarray, Phi: np.ndarray,
               how: Known) -> Solved:
    """Turn a body about its known point K until its slot passes through the known pin A."""
    k, a, *targets = step.points
    fx, fy, dx, dy, br = (_col(C, i) for i in step.consts[:5])
    vx, vy = X[a, 0] - X[k, 0], X[a, 1] - X[k, 1]
    rho2 = vx * vx + vy * vy
    h2 = rho2 - (fx * fx + fy * fy)
    ok = h2 >= -1e-10 * np.maximum(rho2, fx * fx + fy * fy)  # relative: any sketch size
    lam = br * np.sqrt(np.maximum(h2, 0.0))
    wx, wy = fx + lam * dx, fy + lam * dy  # the pin in the body's sketch frame, from K
    th = np.arctan2(vy, vx) - np.arctan2(wy, wx)
    c, s = np.cos(th), np.sin(th)
    kx, ky = X[k, 0], X[k, 1]
    for n, t in enumerate(targets):
        u = _col(C, step.consts[5 + 2 * n])
        v = _col(C, step.consts[6 + 2 * n])
        X[t, 0] = kx + c * u - s * v
        X[t, 1] = ky + s * u + c * v
    return ok


def _polar(step: Step, X: np.ndarray, C: np.ndarray, Phi: np.ndarray,
           TH: np.ndarray | None = None) -> Solved:
    i, j, t = step.points
    phi = Phi[:, step.drive]
    if phi.shape[0] > 1 and phi.strides[0] == 0:  # the same for every design (a broadcast
        phi = phi[:1]  # phi from the caller): its trig once, not once per design
    if TH is not None and len(step.bodies) == 2 and step.bodies[1] == 0:
        # turned against the ground: the body's angle from the sketch, exact for any turn
        TH[step.bodies[0]] = phi - _col(C, step.consts[1])
    if i >= 0:
        phi = phi + np.arctan2(X[i, 1] - X[j, 1], X[i, 0] - X[j, 0])
    r = _col(C, step.consts[0])
    X[t, 0] = X[j, 0] + r * np.cos(phi)
    X[t, 1] = X[j, 1] + r * np.sin(phi)
    return True


def _slide(step: Step, X: np.ndarray, C: np.ndarray, Phi: np.ndarray, how: Known) -> Solved:
    p, q, s = step.points
    ex, ey = direction(X, C, p, q, how)
    law = Phi[:, step.drive]
    X[s, 0] = X[p, 0] + law * ex
    X[s, 1] = X[p, 1] + law * ey
    return True


def _dyad(step: Step, X: np.ndarray, C: np.ndarray, Phi: np.ndarray, how: Known) -> Solved:
    a, c, x = step.points
    r1 = _col(C, step.consts[0])
    r2 = Phi[:, step.drive] if step.drive >= 0 else _col(C, step.consts[1])
    br = _col(C, step.consts[2])
    ax, ay = X[a, 0], X[a, 1]
    dx = X[c, 0] - ax
    dy = X[c, 1] - ay
    inv = dx * dx
    inv += dy * dy
    np.reciprocal(inv, out=inv)  # 1 / d²
    r1sq = r1 * r1
    with np.errstate(divide="ignore", invalid="ignore"):
        # along the line a->c as a fraction of d (k), and across it (h / d)
        k = (r1sq - r2 * r2) * inv
        k += 1.0
        k *= 0.5
        h2 = r1sq * inv
        h2 -= k * k
        ok = h2 >= -1e-10 * np.maximum(r1sq * inv, 1.0)  # h²/d² to 10⁻¹⁰: any sketch size
        np.maximum(h2, 0.0, out=h2)
        hd = np.sqrt(h2, out=h2)
        hd *= br
    xo = X[x, 0]
    np.multiply(k, dx, out=xo)
    xo += ax
    xo -= hd * dy
    yo = X[x, 1]
    np.multiply(k, dy, out=yo)
    yo += ay
    yo += hd * dx
    if step.drive >= 0:
        ok &= r2 >= 0
    return ok


def _circle_line(step: Step, X: np.ndarray, C: np.ndarray, Phi: np.ndarray,
                 how: Known) -> Solved:
    a, p, q, x = step.points
    r, off, br = (_col(C, k) for k in step.consts)
    ex, ey = direction(X, C, p, q, how)
    bx = X[p, 0] - off * ey
    by = X[p, 1] + off * ex
    s = (X[a, 0] - bx) * ex + (X[a, 1] - by) * ey
    fx, fy = bx + s * ex, by + s * ey
    dist2 = (X[a, 0] - fx) ** 2 + (X[a, 1] - fy) ** 2
    h2 = r * r - dist2
    ok = h2 >= -1e-10 * np.maximum(r * r, dist2)  # relative: any sketch size
    h = br * np.sqrt(np.maximum(h2, 0.0))
    X[x, 0] = fx + h * ex
    X[x, 1] = fy + h * ey
    return ok


def _line_line(step: Step, X: np.ndarray, C: np.ndarray, Phi: np.ndarray,
               how: Known) -> Solved:
    """A sliding block's point x on its guide's line (shifted by its offset) where the block's
    slot, turned as the guide turns, passes through the pin a: two lines meet."""
    p, q, a, x = step.points
    g0x, g0y, e0x, e0y, off, wx0, wy0 = (_col(C, k) for k in step.consts)
    gx, gy = direction(X, C, p, q, how)
    c, s = gx * g0x + gy * g0y, g0x * gy - g0y * gx  # the guide's turn since the sketch
    ex, ey = c * e0x - s * e0y, s * e0x + c * e0y
    wx, wy = c * wx0 - s * wy0, s * wx0 + c * wy0
    ox, oy = X[p, 0] - off * gy, X[p, 1] + off * gx  # a point of the shifted guide line
    rx, ry = X[a, 0] + wx - ox, X[a, 1] + wy - oy  # to a point of the line along the slot
    lam = (rx * ey - ry * ex) / (gx * ey - gy * ex)
    X[x, 0] = ox + lam * gx
    X[x, 1] = oy + lam * gy
    return True


#: the kernels of (step, X, C, Phi, how its frame length is known); POLAR is called apart
_KERNELS: dict[StepKind, Callable[[Step, np.ndarray, np.ndarray, np.ndarray, Known], Solved]] = {
    StepKind.PLACE: _place, StepKind.SLIDE: _slide, StepKind.DYAD: _dyad,
    StepKind.CIRCLE_LINE: _circle_line, StepKind.SLOT_TURN: _slot_turn,
    StepKind.LINE_LINE: _line_line}
