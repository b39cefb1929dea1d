"""Simulation glue between the compiler's Model/Plan and the runtime (used by the API and CLI).

It raises the API's `SimulationError` (from ``errors.py``) and never imports ``api.py``: the API
calls down into this module, not the other way round."""

from __future__ import annotations

import math

import numpy as np

from ._version import __version__
from .compiler import CompileResult, Model
from .compiler.assembly import coarse_wheels, explain_failure, slot_overruns
from .compiler.plan import plan_constants
from .compiler.steps import Plan
from .compiler.structure import structure_matrices
from .errors import SimulationError
from .runtime.execute import run_plan, unwrap_angles
from .runtime.result import DesignResults, Result

__all__ = ["sample_times", "simulate_designs", "simulate_model"]


def sample_times(steps: int, duration: float) -> np.ndarray:
    """t_k = k·duration/steps, k = 0 … steps−1 (spec §3)."""
    return np.arange(steps, dtype=float) * (duration / steps)


def _wheel_angles(model: Model, P: np.ndarray, TH: np.ndarray | None = None) -> np.ndarray:
    """Each wheel's orientation, unwrapped, 0 in the sketch: the rolling relation's angle where
    the plan computed one, else from a point on the wheel (NaN when the wheel has none)."""
    out = np.full((P.shape[0], len(model.wheels)), np.nan)
    for w_i, w in enumerate(model.wheels):
        if TH is not None and w.body > 0 and np.isfinite(TH[w.body]).any():
            out[:, w_i] = TH[w.body]
            continue
        if w.body == 0:
            out[:, w_i] = 0.0
            continue
        others = [p for p in model.bodies[w.body].points if p != w.center]
        if not others:
            continue
        q = others[0]
        c0, q0 = model.points[w.center], model.points[q]
        a0 = math.atan2(q0.y - c0.y, q0.x - c0.x)
        v = P[:, q] - P[:, w.center]
        out[:, w_i] = unwrap_angles((np.arctan2(v[:, 1], v[:, 0]) - a0)[None], 0.0)[0]
    return out


def simulate_model(model: Model, plan: Plan, result: CompileResult, steps: int,
                   duration: float, allow_partial: bool = False, progress=None) -> Result:
    """Run one design; raise SimulationError at the first sample that cannot be assembled."""
    times = sample_times(steps, duration)
    out = run_plan(plan, times, progress=progress)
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
    return res


def _drawing(model: Model) -> dict:
    """Plain data for drawing the mechanism (runtime/animate.py), beside the structure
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


def simulate_designs(mech, params: dict, steps: int, duration: float,
                     allow_partial: bool = False) -> DesignResults:
    """Run many designs of one topology through one plan: the params override the file's
    (values in the mechanism's units), one design per index."""
    from .compiler.designs import NotVectorizable

    values = {k: np.atleast_1d(np.asarray(v, dtype=float)) for k, v in params.items()}
    sizes = {len(v) for v in values.values()}
    if len(sizes) != 1:
        raise ValueError("every param needs the same number of designs")
    known = {p.name for p in mech.model.params}
    session = mech.result.session
    unit, ast_mech = session.source_of(mech.model)
    known |= {n for n, d in unit.scope.names.items() if d.kind == "param"}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f"`{mech.name}` has no param " + ", ".join(f"`{n}`" for n in unknown))
    for p in mech.model.params:  # a declared range is a contract for the designs
        if p.name in values and p.low is not None:
            v = values[p.name]
            outside = np.flatnonzero((v < p.low) | (v > p.high))
            if outside.size:
                d = int(outside[0])
                raise ValueError(f"design {d}: `{p.name}` = {v[d]:g} is outside its range "
                                 f"{p.low:g} .. {p.high:g}")
    try:
        return _designs_at_once(mech, values, steps, duration, allow_partial, unit, ast_mech)
    except NotVectorizable:
        return _designs_one_by_one(mech, values, steps, duration, allow_partial)


def _designs_at_once(mech, values, steps, duration, allow_partial, unit, ast_mech):
    """Evaluate every design's sketch with numpy in one pass, then run them as one batch."""
    from .compiler.designs import evaluate_designs
    from .compiler.diagnostics import Diagnostic
    from .compiler.plan import Geometry

    plan = mech.plan
    times = sample_times(steps, duration)
    ds = evaluate_designs(mech.model, unit, ast_mech, values, times)
    C = plan_constants(plan, mech.model, Geometry(ds.xy, ds.radii, ds.initials))
    out = run_plan(plan, times, C, phi=ds.phi)
    out.valid &= ds.valid[:, None]
    out.P[~out.valid] = np.nan
    if not allow_partial:
        bad = np.flatnonzero(~ds.valid)
        if bad.size:
            d = int(bad[0])
            raise SimulationError(mech.result, [Diagnostic(
                "M0405" if "intersection" in ds.why[d] else "M0515" if "touch" in ds.why[d]
                else "M0520" if "belt" in ds.why[d] else "M0506" if "coincide" in ds.why[d]
                else "M0518" if "size" in ds.why[d] else "M0407",
                f"design {d} is not a valid mechanism: {ds.why[d]}, with "
                + ", ".join(f"`{k}` = {v[d]:g}" for k, v in values.items()),
                mech.model.origin, "no sketch for these dimensions",
                help="pass allow_partial=True to keep the other designs (this one is marked "
                     "not valid)")])
        if out.failures:
            first = min(out.failures, key=lambda f: (f.sample, f.step))
            model = _design_model(mech, values, first.design)
            diag = explain_failure(model, plan, out.P_raw, out.Phi, times, first.step,
                                   first.sample, first.design, of_many=True,
                                   cause=first.cause)
            raise SimulationError(mech.result, [diag])
    return _batch(mech.model, out, times, values, ds.xy, ds.radii)


def _batch(model: Model, out, times, values: dict, sketches: np.ndarray,
           radii: np.ndarray | None = None) -> DesignResults:
    D = out.P.shape[0]
    Phi = np.concatenate([np.broadcast_to(times, (D, 1, times.shape[0])), out.Phi], axis=1)
    wheels = np.stack([_wheel_angles(model, out.P[d], out.TH[:, d] if out.TH is not None
                                     else None) for d in range(D)]) \
        if model.wheels else np.zeros((D, times.shape[0], 0))
    wheels[~out.valid] = np.nan
    structure = structure_matrices(model)
    structure["D"] = np.sqrt(((sketches[:, :, None, :] - sketches[:, None, :, :]) ** 2).sum(-1))
    meta = {"length_unit": model.unit, "source": model.path, "mechanism": model.name,
            "mechc_version": __version__, "steps": int(times.shape[0]), "designs": D,
            **_drawing(model)}
    if radii is not None and model.wheels:  # each design's own wheel sizes, for drawing
        meta["wheel_radii"] = np.asarray(radii, float).reshape(D, -1).tolist()
    return DesignResults(out.P, Phi, out.valid, tuple(p.name for p in model.points),
                         tuple(dr.name for dr in model.drives), wheels,
                         tuple(w.name for w in model.wheels), values, structure, meta)


def _design_model(mech, values, d: int) -> Model:
    from .compiler.driver import resolve_design

    return resolve_design(mech, {k: float(v[d]) for k, v in values.items()})


def _designs_one_by_one(mech, values, steps, duration, allow_partial) -> DesignResults:
    """The slow path: resolve each design with the compiler, then run them as one batch."""
    from .compiler.driver import resolve_design

    (D,) = {len(v) for v in values.values()}
    plan = mech.plan
    models, consts = [], []
    for d in range(D):
        model = resolve_design(mech, {k: float(v[d]) for k, v in values.items()})
        models.append(model)
        consts.append(plan_constants(plan, model))
    times = sample_times(steps, duration)
    out = run_plan(plan, times, np.array(consts), laws=[tuple(dr.law for dr in m.drives)
                                                        for m in models])
    if out.failures and not allow_partial:
        first = min(out.failures, key=lambda f: (f.sample, f.step))
        diag = explain_failure(models[first.design], plan, out.P_raw, out.Phi, times,
                               first.step, first.sample, first.design, of_many=True,
                               cause=first.cause)
        raise SimulationError(mech.result, [diag])
    sketches = np.stack([np.array([(p.x, p.y) for p in m.points]) for m in models])
    radii = np.array([[w.radius for w in m.wheels] for m in models]).reshape(D, -1)
    return _batch(mech.model, out, times, values, sketches, radii)
