"""Simulation glue between the compiler's Model/Plan and the runtime (used by the API and CLI).

It owns what a run must satisfy before it starts: the cap on steps (the file's ``MAX_STEPS``)
and the size estimate against the memory available (``check_size``, M0610, for one design or a
batch); the validation of a batch's ``params`` (``design_values``: names, flat finite numbers,
the params' ranges); the model checks of every design of a batch (``check_model`` per distinct
sketch) and the contract that a batch's positions are NaN only where ``valid`` is false, each
rejected design with its reason; and the packing of the runtime's arrays into Results.

It raises the API's `SimulationError` (from ``errors.py``) and never imports ``api.py``: the API
calls down into this module, not the other way round."""

from __future__ import annotations

import dataclasses
import math
import os

import numpy as np

from ._version import __version__
from .compiler import CompileResult, Model
from .compiler.assembly import coarse_wheels, explain_failure, slot_overruns
from .compiler.diagnostics import Diagnostic
from .compiler.drives import MAX_STEPS
from .compiler.model import Point, Wheel
from .compiler.plan import plan_constants
from .compiler.steps import EqKind, Plan, StepKind
from .compiler.structure import structure_matrices
from .errors import RunTooLarge, SimulationError
from .rates import add_rates, design_laws, rates_of, unbounded_rates
from .runtime.execute import run_plan, unwrap_angles
from .runtime.result import DesignResults, Result

__all__ = ["MAX_STEPS", "SKETCH_CHECKED_PARTS", "SlowBatchWarning", "available_memory",
           "check_size",
           "design_values", "estimate_bytes", "sample_times", "simulate_designs",
           "simulate_model"]


def sample_times(steps: int, duration: float) -> np.ndarray:
    """t_k = k·duration/steps, k = 0 … steps−1 (spec §3)."""
    return np.arange(steps, dtype=float) * (duration / steps)


# ---- how big a run is ------------------------------------------------------------------------

#: bytes per design and sample that every run needs besides its points, wheels and drives: the
#: times, `valid`, and the runtime's working arrays (a kernel holds about eight (D, S) float
#: temporaries at once)
_WORKING_BYTES = 8 * 8 + 8 + 2


def estimate_bytes(model: Model, plan: Plan | None, steps: int, designs: int = 1,
                   derivatives: bool = False) -> dict:
    """The memory a run takes at its peak, by what it holds (bytes): the positions (the
    runtime's array and the NaN-filled copy a run with failing samples makes), the drive values
    (the runtime's and the Result's, which adds the times), the wheel angles, the bodies'
    orientations of a plan with rolling pairs, and the working arrays."""
    n, a, w = len(model.points), len(model.drives), len(model.wheels)
    rolling = plan is not None and any(
        st.kind in (StepKind.ROLL, StepKind.EPICYCLIC, StepKind.CLUSTER, StepKind.CLUSTER_LINE)
        or any(e.kind is EqKind.ROLLING for e in st.equations) for st in plan.steps)
    per = {"positions": 2 * n * 2 * 8, "drive values": (2 * a + 1) * 8,
           "wheel angles": 2 * w * 8 + (len(model.bodies) * 8 if rolling else 0),
           "working arrays": _WORKING_BYTES}
    if derivatives:  # V, A; Omega, Alpha; the jets of every point while the plan is walked
        per["derivatives"] = 2 * n * 2 * 8 + 2 * len(model.bodies) * 8 + 3 * n * 2 * 8
    k = steps * designs
    out = {name: b * k for name, b in per.items()}
    out["total"] = sum(out.values())
    return out


def available_memory() -> int | None:
    """The bytes this process can still allocate: the machine's available memory
    (/proc/meminfo's MemAvailable, else sysconf), capped by a cgroup limit (a container); None
    when neither can be read."""
    avail: int | None = None
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    avail = int(line.split()[1]) * 1024
                    break
    except (OSError, ValueError, IndexError):
        pass
    if avail is None:
        try:
            avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (OSError, ValueError, AttributeError):
            avail = None
    for limit_file, used_file in (("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
                                  ("/sys/fs/cgroup/memory/memory.limit_in_bytes",
                                   "/sys/fs/cgroup/memory/memory.usage_in_bytes")):
        try:
            with open(limit_file) as f:
                raw = f.read().strip()
            if raw == "max":
                continue
            with open(used_file) as f:
                room = int(raw) - int(f.read().strip())
        except (OSError, ValueError):
            continue
        if 0 <= room < (1 << 60):  # cgroup v1 writes a huge number for "no limit"
            avail = room if avail is None else min(avail, room)
    return avail


def _size(b: float) -> str:
    for unit, scale in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if b >= scale:
            return f"{b / scale:.3g} {unit}"
    return f"{b:.0f} bytes"


def check_size(model: Model, plan: Plan | None, result: CompileResult, steps: int,
               designs: int = 1, derivatives: bool = False) -> None:
    """Refuse a run over MAX_STEPS samples (as the file's `steps` is refused), and one whose
    arrays would not fit in the memory available, with RunTooLarge (M0610), before anything
    is allocated."""
    if steps > MAX_STEPS:
        raise ValueError(f"steps {steps:,} is more than mechc runs at once ({MAX_STEPS:,})")
    need = estimate_bytes(model, plan, steps, designs, derivatives)
    avail = available_memory()
    if avail is None or need["total"] <= avail:
        return
    fit = _round_down(steps * 0.8 * avail / need["total"])
    what = f"{steps:,} samples" + (f" × {designs:,} designs" if designs > 1 else "")
    parts = ", ".join(f"{k} {_size(v)}" for k, v in need.items() if k != "total" and v)
    counts = ", ".join(_count(len(xs), one) for xs, one in (
        (model.points, "point"), (model.drives, "drive"), (model.wheels, "wheel")) if xs)
    raise RunTooLarge(result, [Diagnostic(
        "M0610", f"simulating `{model.name}` over {what} needs about {_size(need['total'])} of "
                 f"memory, more than the {_size(avail)} available",
        model.origin, "too large to simulate at once",
        notes=(f"{counts}: {parts}",
               "--allow-partial (allow_partial=True) does not help: it keeps every sample"),
        help=(f"use fewer steps (at most about {fit:,} fit"
              + (" with this many designs), or fewer designs at once" if designs > 1 else ")")
              + "; the coming `mechc sample` dataset command streams samples to disk instead "
                "of holding them all"))])


def _count(n: int, one: str) -> str:
    return f"{n:,} {one}" + ("" if n == 1 else "s")


def _round_down(x: float) -> int:
    """``x`` rounded down to two significant digits (a number of steps to suggest)."""
    if x < 100:
        return max(0, int(x))
    scale = 10 ** (int(math.log10(x)) - 1)
    return int(x // scale * scale)


def _wheel_angles(model: Model, P: np.ndarray, TH: np.ndarray | None = None) -> np.ndarray:
    """Each wheel's orientation, unwrapped, 0 in the sketch: the rolling relation's angle where
    the plan computed one, else from a point on the wheel (NaN when the wheel has none). ``P``
    is one design's (S, n, 2) with ``TH`` (bodies, S), or a batch's (D, S, n, 2) with ``TH``
    (bodies, D, S): each design's angles then come out as one design's would, (D, S, w)."""
    out = np.full((*P.shape[:-2], len(model.wheels)), np.nan)
    for w_i, w in enumerate(model.wheels):
        if TH is not None and w.body > 0 and np.isfinite(TH[w.body]).any():
            out[..., w_i] = TH[w.body]
            continue
        if w.body == 0:
            out[..., w_i] = 0.0
            continue
        others = [p for p in model.bodies[w.body].points if p != w.center]
        if not others:
            continue
        q = others[0]
        c0, q0 = model.points[w.center], model.points[q]
        a0 = math.atan2(q0.y - c0.y, q0.x - c0.x)
        v = P[..., q, :] - P[..., w.center, :]
        angle = np.arctan2(v[..., 1], v[..., 0]) - a0
        out[..., w_i] = unwrap_angles(angle.reshape(-1, angle.shape[-1]), 0.0).reshape(
            angle.shape)
    return out


def simulate_model(model: Model, plan: Plan, result: CompileResult, steps: int,
                   duration: float, allow_partial: bool = False, progress=None,
                   backend: str | None = None, derivatives: bool = False,
                   measures: bool = True) -> Result:
    """Run one design; raise SimulationError at the first sample that cannot be assembled, and
    RunTooLarge (before running) when the run would not fit in memory. ``derivatives``: add
    V, A, Omega and Alpha (runtime/derivatives.py) to the Result; ``measures``: evaluate the
    file's measures (``check`` does not need them)."""
    check_size(model, plan, result, steps, derivatives=derivatives)
    times = sample_times(steps, duration)
    out = run_plan(plan, times, progress=progress, stop_on_failure=not allow_partial,
                   backend=backend)
    warnings = slot_overruns(model, out.P[0], times, out.valid[0])
    if out.failures and not allow_partial:
        first = min(out.failures, key=lambda f: (f.sample, f.step))
        diag = explain_failure(model, plan, out.P_raw, out.Phi, times, first.step,
                               first.sample, cause=first.cause)
        raise SimulationError(result, [diag])
    res = _result(model, out, times, 0, warnings)
    coarse = coarse_wheels(model, res.wheel_angles, steps, out.Phi[0])
    if coarse:
        raise SimulationError(result, coarse)
    # a measure of velocities or accelerations has them computed even when the run does not
    # keep them (``derivatives`` adds them to the Result)
    rates = rates_of(plan, out, times) \
        if derivatives or (measures and needs_rates(model)) else None
    if measures:
        res.measures = _measures(model, res.P, None if rates is None else rates.V[0],
                                 None if rates is None else rates.A[0], times)
    if derivatives and rates is not None:
        res.V, res.A, res.Omega, res.Alpha = (rates.V[0], rates.A[0], rates.Omega[0],
                                              rates.Alpha[0])
        res.body_names = rates.body_names
        res.warnings.extend(unbounded_rates(model, res))
    return res


def needs_rates(model: Model) -> bool:
    """Whether one of the model's measures uses velocities or accelerations."""
    from .compiler.measure_tree import measure_order

    return bool(model.measures) and measure_order(model.measures) > 0


def _measures(model: Model, P, V, A, times, params: dict | None = None) -> dict:
    """The model's measures over the positions and the velocities and accelerations (which the
    callers compute whenever a measure needs them: ``needs_rates``); ``params``: a batch's
    per-design param values, (D, 1) each."""
    if not model.measures:
        return {}
    from .runtime.measures import evaluate_measures

    return evaluate_measures(model.measures, P, V, A, times, params)


def _drawing(model: Model) -> dict:
    """Plain data for drawing the mechanism (runtime/draw/), beside the structure
    matrices: each point's kind, the traced points, each body's points in declared order, the
    wheels (with their teeth) and the rolling pairs by wheel."""
    return {"point_kinds": [p.kind.value for p in model.points],
            "traced": list(model.traced),
            "bodies": [{"name": b.name, "kind": b.kind.value, "points": list(b.points)}
                       for b in model.bodies],
            "wheels": [{"name": w.name, "center": w.center, "radius": w.radius,
                        "body": w.body, "teeth": w.teeth, "module": w.module}
                       for w in model.wheels],
            "pairs": [{"first": p.first, "second": p.second, "kind": int(p.kind)}
                      for p in model.pairs]}


def _result(model: Model, out, times, d: int, warnings, sketch=None) -> Result:
    """The Result of design ``d`` (``sketch``: its (n, 2) sketch, when it is not the model's)."""
    P = out.P[d]
    Phi = np.vstack([times[None, :], out.Phi[d]])
    meta = {"length_unit": model.unit, "source": model.path, "mechanism": model.name,
            "mechc_version": __version__, "steps": int(times.shape[0]),
            "samples_valid": int(out.valid[d].sum()), **_drawing(model)}
    if model.measures:
        meta["measure_units"] = {m.name: m.unit for m in model.measures}
    TH = out.TH[:, d] if out.TH is not None else None
    wheels = _wheel_angles(model, P, TH)
    wheels[~out.valid[d]] = np.nan
    structure = structure_matrices(model)
    if sketch is not None:  # this design's own distances
        structure["D"] = np.sqrt(((sketch[:, None, :] - sketch[None, :, :]) ** 2).sum(-1))
        structure["W"] = structure["W"].copy()
    r = Result(P, Phi, out.valid[d].copy(), tuple(p.name for p in model.points),
               tuple(dr.name for dr in model.drives), wheels,
               tuple(w.name for w in model.wheels), structure, meta, warnings=list(warnings))
    return r


def design_values(mech, params, check_ranges: bool = True) -> dict[str, np.ndarray]:
    """``params`` checked and made arrays: a dict of param name → a flat sequence of finite
    numbers, one per design, all of one length, naming params of the mechanism (within their
    `in LO .. HI` ranges unless ``check_ranges`` is false). TypeError or ValueError otherwise."""
    if not isinstance(params, dict):
        raise TypeError("params must be a dict of param name → values (one per design), not "
                        f"{type(params).__name__}")
    if not params:
        raise ValueError("params is empty: name at least one param, or leave params out for "
                         "a single run")
    values: dict[str, np.ndarray] = {}
    for k, v in params.items():
        if not isinstance(k, str):
            raise TypeError(f"params are named by strings, not {type(k).__name__} ({k!r})")
        if isinstance(v, (str, bytes)):
            raise TypeError(f"`{k}`: the values must be numbers (in the mechanism's units), "
                            f"not {type(v).__name__}")
        try:
            arr = np.asarray(v)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"`{k}`: the values must be a flat sequence of numbers ({exc})") \
                from None
        if arr.dtype == bool or not (np.issubdtype(arr.dtype, np.integer)
                                     or np.issubdtype(arr.dtype, np.floating)):
            raise TypeError(f"`{k}`: the values must be numbers (in the mechanism's units), "
                            "not " + ("text" if arr.dtype.kind in "US" else "True/False"
                                      if arr.dtype == bool else f"{arr.dtype} values"))
        arr = np.atleast_1d(arr.astype(float))
        if arr.ndim != 1:
            raise ValueError(f"`{k}`: the values must be a flat sequence, one number per "
                             f"design, not an array of shape {arr.shape}")
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            raise ValueError(f"design {int(bad[0])}: `{k}` = {arr[bad[0]]} is not a finite "
                             "number")
        values[k] = arr
    sizes = {len(v) for v in values.values()}
    if len(sizes) != 1:
        raise ValueError("every param needs the same number of designs")
    if sizes == {0}:
        raise ValueError("params give no designs: every sequence of values is empty")
    known = {p.name for p in mech.model.params} | {p.name for p in mech.model.part_params}
    unit, _ = mech.result.session.source_of(mech.model)
    known |= {n for n, d in unit.scope.names.items() if d.kind == "param"}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f"`{mech.name}` has no param " + ", ".join(f"`{n}`" for n in unknown)
                         + _param_hint(mech, unknown[0]))
    for p in (*mech.model.params, *mech.model.part_params) if check_ranges else ():
        # the designer's range of validity
        if p.name in values and p.low is not None:
            v = values[p.name]
            outside = np.flatnonzero((v < p.low) | (v > p.high))
            if outside.size:
                d = int(outside[0])
                raise ValueError(f"design {d}: `{p.name}` = {v[d]:g} is outside its range "
                                 f"{p.low:g} .. {p.high:g} (pass check_ranges=False to "
                                 "simulate outside the file's ranges)")
    return values


def _param_hint(mech, name: str) -> str:
    """"; did you mean `front.a`?" for a misspelt param, else the params there are."""
    from .compiler.suggest import closest

    names = [p.name for p in (*mech.model.params, *mech.model.part_params)]
    guess = closest(name, names)
    if guess:
        return f"; did you mean `{guess}`?"
    return ("; its params are " + ", ".join(f"`{n}`" for n in names[:12])
            + (", …" if len(names) > 12 else "")) if names else ""


class SlowBatchWarning(UserWarning):
    """A batch of designs took the one-by-one path (the compiler per design, in a Python loop)
    because the vectorised evaluator does not handle something in the mechanism; the message
    says what. The results are the same, only slower (DesignResults.path is "one-by-one")."""


def simulate_designs(mech, params: dict, steps: int, duration: float,
                     allow_partial: bool = False, check_ranges: bool = True,
                     backend: str | None = None, derivatives: bool = False) -> DesignResults:
    """Run many designs of one topology through one plan: the params override the file's
    (values in the mechanism's units), one design per index. Every design gets the model
    checks of a single run (``check_model``); a design that fails them, or whose sketch has no
    solution, raises SimulationError naming it, or with ``allow_partial`` is kept with
    ``valid`` false everywhere and its reason in ``metadata["invalid_designs"]``.

    The sketches are evaluated at once (compiler/designs.py, parts included; a part's param is
    named `use.param`); what that evaluator refuses is resolved one design at a time, with a
    SlowBatchWarning saying why and ``path`` "one-by-one" on the result."""
    from .compiler.designs import NotVectorizable

    values = design_values(mech, params, check_ranges)
    D = len(next(iter(values.values())))
    check_size(mech.model, mech.plan, mech.result, steps, D, derivatives)
    unit, ast_mech = mech.result.session.source_of(mech.model)
    try:
        with np.errstate(all="ignore"):  # a design without a sketch is reported, not warned
            return _designs_at_once(mech, values, steps, duration, allow_partial, unit,
                                    ast_mech, backend, derivatives)
    except NotVectorizable as exc:
        reason = str(exc) or type(exc).__name__
    import warnings

    warnings.warn(f"`{mech.name}`: {D:,} designs are resolved one by one (about 1 ms each), "
                  f"not at once: the batch evaluator does not handle {reason}",
                  SlowBatchWarning, stacklevel=3)
    with np.errstate(all="ignore"):
        res = _designs_one_by_one(mech, values, steps, duration, allow_partial, backend,
                                  derivatives)
    res.path, res.metadata["path_reason"] = "one-by-one", reason
    return res


def _with_params(values: dict, d: int) -> str:
    return ", ".join(f"`{k}` = {v[d]:g}" for k, v in values.items())


def _rejected(mech, values: dict, d: int, diag: Diagnostic) -> Diagnostic:
    """``diag`` (a problem of design d's model) as a problem of design d of the batch."""
    return Diagnostic(diag.code, f"design {d} ({_with_params(values, d)}): {diag.message}",
                      diag.span, diag.label, notes=diag.notes,
                      help=(diag.help + "; or " if diag.help else "")
                      + "pass allow_partial=True to keep the other designs (this one is marked "
                        "not valid)", secondary=diag.secondary)


def _design_model(mech, values, d: int, xy=None, radii=None, fields=None) -> Model:
    """Design d's Model: resolved by the compiler, or (``xy``, ``radii``) the file's Model with
    this design's sketch (``fields``: the file's Model's fields, to build it quickly)."""
    if xy is None:
        from .compiler.driver import resolve_design

        return resolve_design(mech, {k: float(v[d]) for k, v in values.items()})
    m = mech.model
    at, r = xy[d].tolist(), radii[d].tolist()  # (dataclasses.replace is slow per point)
    points = tuple(Point(p.name, p.kind, x, y, p.origin) for p, (x, y) in zip(m.points, at))
    wheels = tuple(Wheel(w.name, w.center, rk, w.body, w.own_body, w.teeth, w.module, w.origin)
                   for w, rk in zip(m.wheels, r))
    if fields is None:
        return dataclasses.replace(m, points=points, wheels=wheels)
    return Model(**fields, points=points, wheels=wheels)


#: the Model's parts whose checks in ``check_model`` read dimensions (the slots' ends and
#: pins, the wheels' sizes, the pairs' distances); a Model with none of them passes the same
#: checks for every design as the file did, so a batch of it skips the per-design loop.
#: tests/test_api.py reads compiler/checks.py to hold this list to what the checks read.
SKETCH_CHECKED_PARTS = ("slots", "wheels", "pairs")


def _model_checks(mech, values, ds) -> dict[int, Diagnostic]:
    """The first error of ``check_model`` for each design whose sketch has one (none when no
    check reads a dimension of this Model): compiler/designs.py's ``check_designs``, which
    gives each design's Model its own wheel sizes, tooth counts and modules."""
    from .compiler.designs import check_designs

    if not any(getattr(mech.model, part) for part in SKETCH_CHECKED_PARTS):
        return {}
    return check_designs(mech.model, ds)


def _not_placed(mech, out, d: int) -> Diagnostic:
    """The reason of a design that the plan placed at NaN although every check passed (its
    dimensions make a step of the file's plan degenerate: two points that coincide, say)."""
    model, plan = mech.model, mech.plan
    P = out.P_raw[d][out.valid[d]]
    bad = [i for i in range(P.shape[1]) if not np.isfinite(P[:, i]).all()]
    step = next((s for s in plan.steps if bad[0] in s.solves), None)
    notes = (f"the plan places {model.points[bad[0]].name} {step.note}",) \
        if step is not None and step.note else ()
    return Diagnostic("M0601", ", ".join(f"`{model.points[i].name}`" for i in bad)
                      + " cannot be placed with these dimensions: a step of the file's solving "
                        "plan is degenerate for them", model.origin,
                      "no position for these dimensions", notes=notes,
                      help="change the dimensions (two points of one body at the same place, "
                           "a link of length 0)")


def _settle(mech, out, values, reasons: dict[int, Diagnostic], allow_partial: bool) -> list:
    """Finish a batch's arrays: a design placed at NaN where it counts as valid (its dimensions
    make a step of the file's plan degenerate: a body placed from two points at one place) is
    rejected too; rejected designs are marked not valid (NaN everywhere) and, without
    ``allow_partial``, the first raises SimulationError. So NaN appears only where ``valid``
    is false, always with a reason. Returns the rejected designs' records.

    The runtime's positions are already NaN where its samples are not valid (in place, or in
    its copy), so only the rejected designs' are written here, and every check reads the
    positions as the runtime holds them: one (D, S) plane per coordinate."""
    if out.unplaced is not None:  # (the compiled kernels flag them as they go)
        unplaced = out.unplaced & out.valid.any(axis=1)
    else:
        placed = out.valid.copy()  # (D, S): valid, and every point placed
        planes = out.P_raw.transpose(2, 3, 0, 1)
        for i in range(planes.shape[0]):
            for k in range(planes.shape[1]):
                placed &= np.isfinite(planes[i, k])
        unplaced = (out.valid & ~placed).any(axis=1)
    for bad in np.flatnonzero(unplaced).tolist():
        reasons.setdefault(bad, _not_placed(mech, out, bad))
    if reasons and not allow_partial:
        first = min(reasons)
        raise SimulationError(mech.result, [_rejected(mech, values, first, reasons[first])])
    if reasons:
        rows = np.array(sorted(reasons))
        out.valid[rows] = False
        out.P[rows] = np.nan
    order = sorted(reasons)
    columns = {k: np.asarray(v, float)[order].tolist() for k, v in values.items()}
    return [{"design": d, "params": {k: col[n] for k, col in columns.items()},
             "code": reasons[d].code, "message": reasons[d].message}
            for n, d in enumerate(order)]


def _designs_at_once(mech, values, steps, duration, allow_partial, unit, ast_mech,
                     backend=None, derivatives=False):
    """Evaluate every design's sketch with numpy in one pass, then run them as one batch."""
    from .compiler.designs import evaluate_designs
    from .compiler.plan import Geometry

    plan = mech.plan
    times = sample_times(steps, duration)
    ds = evaluate_designs(mech.model, unit, ast_mech, values, times)
    C = plan_constants(plan, mech.model, Geometry(ds.xy, ds.radii, ds.initials), ds.declared)
    # a design whose sketch does not assemble runs from what it declares where the plan's
    # constants do not need its sketch (compiler/declared.py): solved where it assembles
    revived = ds.unassembled & np.isfinite(C).all(axis=1) if ds.unassembled is not None \
        else np.zeros(len(ds.valid), dtype=bool)
    accepted = ds.valid | revived
    # (with allow_partial no failure is explained: the samples that are not valid are made
    # NaN in place, not in a copy of every position)
    phi = ds.phi
    if phi.shape[0] > 1 and phi.size and (ds.shared_phi or (phi == phi[:1]).all()):
        phi = np.broadcast_to(phi[:1], phi.shape)  # every design driven alike: its trig once
    out = run_plan(plan, times, C, phi=phi, raw=not allow_partial,
                   backend=backend)
    counts = out.valid.sum(axis=1)  # (D,) each design's valid samples, reduced once
    some, every = counts > 0, counts == len(times)
    reasons = {}  # design -> the diagnostic that rejects it
    for d in np.flatnonzero(~ds.valid).tolist():
        if revived[d] and (every[d] or (allow_partial and some[d])):
            continue  # kept: every sample, or with allow_partial those where it assembles
        why = ds.why[d]
        at = int(counts[d]) if revived[d] else 0
        reasons[d] = Diagnostic(
            ds.codes[d], f"not a valid mechanism: {why}", mech.model.origin,
            "no sketch for these dimensions",
            notes=(f"it assembles at {at:,} of its {len(times):,} samples (the branches its "
                   "constructions name, the lengths it declares): allow_partial=True keeps it "
                   "there",) if at else ())
    # a design kept without a sketch is checked (and its distances D given) at its first
    # assembled pose: the slots, wheels and pairs of its geometry, as a sketch's
    xy, posed = ds.xy, np.flatnonzero(revived & some)
    if posed.size:
        xy = ds.xy.copy()
        xy[posed] = out.P_raw[posed, np.argmax(out.valid[posed], axis=1)]
    checked = dataclasses.replace(ds, xy=xy, valid=ds.valid | revived & some)
    for k, diag in _model_checks(mech, values, checked).items():
        reasons.setdefault(k, diag)
    # a design that fails where the plan cannot take a constant from its sketch (a single
    # run's PlanError: the crank of walker.mech with its three pins at the axle)
    failed = {f.design for f in out.failures}
    for d in np.flatnonzero(ds.valid & ~np.isfinite(C).all(axis=1)).tolist():
        if d in failed:
            reasons.setdefault(d, _another_plan(mech))
    out.valid &= accepted[:, None]
    rejected = _settle(mech, out, values, reasons, allow_partial)
    if out.failures and not allow_partial:
        _raise_failure(mech, plan, out, times, values, set(reasons), ds=ds)
    whole = ds.phi.base if out.Phi is phi else None  # the times and the drives, as made
    res = _batch(mech.model, out, times, values, xy, ds.radii, rejected, whole)
    rates = None
    if derivatives or needs_rates(mech.model):
        laws, unknown = design_laws(plan, out.Phi, times,
                                    lambda d: _design_model(mech, values, d))
        rates = rates_of(plan, out, times, C, laws, unknown)
    _batch_measures(res, mech.model, times, values, rates)
    if derivatives and rates is not None:
        add_rates(res, rates)
    return res


def _raise_failure(mech, plan, out, times, values, skip, models=None, ds=None) -> None:
    """SimulationError for the earliest failing sample of a design not rejected already
    (``ds``: the designs' sketches, for a batch that sets a part's param, which the compiler
    does not resolve per design)."""
    first = min((f for f in out.failures if f.design not in skip),
                key=lambda f: (f.sample, f.step), default=None)
    if first is None:
        return
    if models:
        model = models[first.design]
    elif ds is not None and any("." in k for k in values):
        model = _design_model(mech, values, first.design, ds.xy, ds.radii)
    else:
        model = _design_model(mech, values, first.design)
    diag = explain_failure(model, plan, out.P_raw, out.Phi, times, first.step, first.sample,
                           first.design, of_many=True, cause=first.cause)
    raise SimulationError(mech.result, [diag])


def _batch(model: Model, out, times, values: dict, sketches: np.ndarray,
           radii: np.ndarray | None = None, rejected: list | None = None,
           whole: np.ndarray | None = None) -> DesignResults:
    """The DesignResults of a run (``whole``: a (D, 1 + drives, S) array whose rows 1: are
    ``out.Phi`` and row 0 the times, used as the result's Phi instead of a new one)."""
    D = out.P.shape[0]
    if whole is not None and whole.shape == (D, 1 + out.Phi.shape[1], times.shape[0]):
        Phi = whole
    else:
        Phi = np.concatenate([np.broadcast_to(times, (D, 1, times.shape[0])), out.Phi], axis=1)
    wheels = _wheel_angles(model, out.P, out.TH) if model.wheels \
        else np.zeros((D, times.shape[0], 0))  # (every design at once, as one design's)
    if wheels.size:  # (a mask over no wheels still costs a pass: 80 ms at 3.6 M samples)
        np.copyto(wheels, np.nan, where=~out.valid[:, :, None])
    structure = structure_matrices(model)
    structure["D"] = np.sqrt(((sketches[:, :, None, :] - sketches[:, None, :, :]) ** 2).sum(-1))
    meta = {"length_unit": model.unit, "source": model.path, "mechanism": model.name,
            "mechc_version": __version__, "steps": int(times.shape[0]), "designs": D,
            "invalid_designs": rejected or [], **_drawing(model)}
    if model.measures:
        meta["measure_units"] = {m.name: m.unit for m in model.measures}
    if radii is not None and model.wheels:  # each design's own wheel sizes, for drawing
        meta["wheel_radii"] = np.asarray(radii, float).reshape(D, -1).tolist()
    return DesignResults(out.P, Phi, out.valid, tuple(p.name for p in model.points),
                         tuple(dr.name for dr in model.drives), wheels,
                         tuple(w.name for w in model.wheels), values, structure, meta)


def _batch_measures(res: DesignResults, model: Model, times, values: dict, rates) -> None:
    """A batch's measures, each design with its own params (``rates``: the derivatives, when
    computed)."""
    per_design = {k: np.asarray(v, float)[:, None] for k, v in values.items()}
    res.measures = _measures(model, res.P, None if rates is None else rates.V,
                             None if rates is None else rates.A, times, per_design)


def _another_plan(mech) -> Diagnostic:
    """The reason of a design whose dimensions make the file's plan degenerate (its constant
    table cannot be computed: a body placed from two points at one place)."""
    return Diagnostic("M0601", "these dimensions need another solving plan than the file's "
                               "(two points that coincide, say)", mech.model.origin,
                      "another plan for these dimensions",
                      help="simulate this design on its own (load a file with these values)")


def _designs_one_by_one(mech, values, steps, duration, allow_partial,
                        backend=None, derivatives=False) -> DesignResults:
    """The slow path: resolve each design with the compiler (its model checks included), then
    run them as one batch; a design the compiler rejects, or that needs another plan, is
    rejected with the compiler's diagnostic."""
    from .compiler.steps import PlanError

    (D,) = {len(v) for v in values.values()}
    plan = mech.plan
    models, consts = [], []
    reasons: dict[int, Diagnostic] = {}
    for d in range(D):
        try:
            model = _design_model(mech, values, d)
            consts.append(plan_constants(plan, model))
        except ValueError as exc:  # the compiler's diagnostics for this design
            diags = getattr(exc, "diagnostics", None)
            reasons[d] = diags[0] if diags else Diagnostic(
                "M0407", f"not a valid mechanism: {str(exc).splitlines()[0]}",
                mech.model.origin, "not valid for these dimensions")
            model = mech.model
            consts.append(np.full(len(plan.constants), np.nan))
        except PlanError:  # degenerate for the file's plan: two points at one place, say
            reasons[d] = _another_plan(mech)
            model = mech.model
            consts.append(np.full(len(plan.constants), np.nan))
        models.append(model)
    if reasons and not allow_partial:
        d = min(reasons)
        raise SimulationError(mech.result, [_rejected(mech, values, d, reasons[d])])
    times = sample_times(steps, duration)
    out = run_plan(plan, times, np.array(consts), laws=[tuple(dr.law for dr in m.drives)
                                                        for m in models],
                   backend=backend)
    rejected = _settle(mech, out, values, reasons, allow_partial)
    if out.failures and not allow_partial:
        _raise_failure(mech, plan, out, times, values, set(reasons), models)
    sketches = np.stack([np.array([(p.x, p.y) for p in m.points]) for m in models])
    radii = np.array([[w.radius for w in m.wheels] for m in models]).reshape(D, -1)
    res = _batch(mech.model, out, times, values, sketches, radii, rejected)
    rates = None
    if derivatives or needs_rates(mech.model):
        rates = rates_of(plan, out, times, np.array(consts),
                         [tuple(dr.law for dr in m.drives) for m in models])
    _batch_measures(res, mech.model, times, values, rates)
    if derivatives and rates is not None:
        add_rates(res, rates)
    return res
