"""Velocities and accelerations for the API: the glue between a run and
``runtime/derivatives.py``.

``mechc/simulate.py`` calls it when ``derivatives=True``: ``rates_of`` differentiates a run
(one design or a batch) from its positions, whichever backend made them; ``design_laws`` finds
each design's drive laws for a batch (whose evaluator gives drive values, not laws);
``unbounded_rates`` is the warning M0620 for samples where they are not finite.
"""

from __future__ import annotations

import numpy as np

from .compiler.diagnostics import Diagnostic
from .compiler.model import Model
from .compiler.steps import Plan
from .runtime.result import DesignResults, Result

__all__ = ["add_rates", "design_laws", "rates_of", "unbounded_rates"]


def rates_of(plan: Plan, out, times: np.ndarray, C: np.ndarray | None = None, laws=None,
             unknown: np.ndarray | None = None):
    """The run's derivatives (runtime/derivatives.py) from its positions, whichever backend
    made them; ``laws`` per design (default: the plan's); ``unknown``: the (D,) designs whose
    laws are not known, NaN."""
    from .runtime.derivatives import derivatives

    rates = derivatives(plan, out.P, plan.constants if C is None else C, times, laws, out.TH,
                        out.valid, Phi=out.Phi)
    if unknown is not None and unknown.any():
        for arr in (rates.V, rates.A, rates.Omega, rates.Alpha):
            arr[unknown] = np.nan
    return rates


def add_rates(res: DesignResults, rates) -> None:
    """A batch's derivative arrays set from ``rates_of``'s."""
    res.V, res.A, res.Omega, res.Alpha = rates.V, rates.A, rates.Omega, rates.Alpha
    res.body_names = rates.body_names


def design_laws(plan: Plan, phi: np.ndarray, times: np.ndarray, resolve):
    """Each design's drive laws for its derivatives, and the (D,) designs whose laws are not
    known: the batch evaluator gives drive values, not laws. A design whose values differ
    from the plan's laws by a constant (a sketch's other initial angle) has the plan's rates;
    another (a param in its schedule) is resolved by the compiler (``resolve(d)``: design d's
    Model) for its laws. None when every design has the plan's."""
    from .compiler.law import evaluate_law

    D = phi.shape[0]
    unknown = np.zeros(D, dtype=bool)
    if not plan.laws:
        return None, unknown
    base = np.stack([np.broadcast_to(np.asarray(evaluate_law(law.expr, times), float),
                                     times.shape) for law in plan.laws])  # (drives, S)
    with np.errstate(all="ignore"):
        diff = phi - base[None]
        spread = np.nanmax(diff, axis=2, initial=-np.inf) - np.nanmin(diff, axis=2,
                                                                          initial=np.inf)
        scale = 1.0 + np.abs(base).max(axis=1, initial=0.0)
        same = ((spread <= 1e-9 * scale[None]) | ~np.isfinite(diff).any(axis=2)).all(axis=1)
    if same.all():
        return None, unknown
    laws = []
    for d in range(D):
        if same[d]:
            laws.append(plan.laws)
            continue
        try:
            laws.append(tuple(dr.law for dr in resolve(d).drives))
        except Exception:  # (its drives cannot be resolved alone: no rates, NaN)
            laws.append(plan.laws)
            unknown[d] = True
    return laws, unknown


def unbounded_rates(model: Model, res: Result) -> list[Diagnostic]:
    """M0620 (a warning): the samples that assembled where a velocity or an acceleration is
    not finite, with the first one's drives (a schedule without a derivative there) or
    points and bodies (a singular pose)."""
    from .compiler.diagnostics import Severity
    from .compiler.law import law_rates
    from .compiler.values import fmt

    assert res.V is not None and res.A is not None and res.Omega is not None \
        and res.Alpha is not None
    with np.errstate(all="ignore"):
        bad = res.valid & ~(np.isfinite(res.V).all(axis=(1, 2)) & np.isfinite(res.A).all(
            axis=(1, 2)) & np.isfinite(res.Omega).all(axis=1) & np.isfinite(res.Alpha).all(axis=1))
    if not bad.any():
        return []
    k = int(np.argmax(bad))
    t = float(res.times[k])
    when = f"at t = {fmt(t)} s (sample {k})"
    count = f"at {int(bad.sum())} of {int(res.valid.sum())} samples that assembled"
    for dr in model.drives:
        with np.errstate(all="ignore"):
            _, d1, d2 = law_rates(dr.law.expr, np.array([t]))
        if not (np.isfinite(d1).all() and np.isfinite(d2).all()):
            return [Diagnostic(
                "M0620", f"drive `{dr.name}`'s schedule has no derivative {when}: the "
                         "velocities and accelerations are not finite there", dr.origin,
                "no rate at this time", Severity.WARNING,
                (f"not finite {count}",),
                "give the schedule a derivative at every sample (start it past the point "
                "where it has none); the positions are not affected")]
    points = [i for i in range(len(model.points))
              if not (np.isfinite(res.V[k, i]).all() and np.isfinite(res.A[k, i]).all())]
    bodies = [n for j, n in enumerate(res.body_names)
              if not (np.isfinite(res.Omega[k, j]) and np.isfinite(res.Alpha[k, j]))]
    what = ", ".join(f"`{model.points[i].name}`" for i in points[:6]) + (
        ", …" if len(points) > 6 else "")
    span = model.points[points[0]].origin if points else model.origin
    notes = [f"not finite {count}"]
    if bodies:
        notes.append("the bodies: " + ", ".join(f"`{n}`" for n in bodies[:6])
                     + (", …" if len(bodies) > 6 else ""))
    return [Diagnostic(
        "M0620", f"the velocities are unbounded {when}: a singular pose"
                 + (f" (the velocity of {what} has no finite value)" if points else ""),
        span, "singular here", Severity.WARNING, tuple(notes),
        "a dyad with its links in line, a slot tangent to its pin's circle or a block at a "
        "dead point has no finite velocity: V, A, Omega and Alpha hold inf or NaN there; keep "
        "the schedule away from the pose, or sample it elsewhere")]
