"""Singular poses along a run, as warnings for `mechc check` and the language server: a
closed-form dyad within 5° of straight or folded (``M0612``, ``singular_dyads``) and a numeric
block whose Jacobian at the solved poses loses rank (``M0613``, ``singular_blocks``, with
``runtime/blocks.py``'s Jacobian); ``singular_poses`` gives both, pointing at the use of a part
when a part's bodies are concerned. It reads the Plan and the Result only."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .compiler import Diagnostic, Model, Plan
    from .runtime.result import Result

__all__ = ["BLOCK_CONDITION_GROWTH", "BLOCK_CONDITION_MAX", "SINGULAR_DEG", "singular_blocks",
           "singular_dyads", "singular_poses"]


def singular_poses(model: Model, plan: Plan, res: Result) -> list[Diagnostic]:
    """M0612 and M0613 of one run, each annotated with the part it is in."""
    from .compiler.instance import annotate_parts

    return [annotate_parts(model, d) for d in (*singular_dyads(model, plan, res),
                                                *singular_blocks(model, plan, res))]


#: a dyad within this of straight (180°) or folded (0°) is reported (M0612): there its joint's
#: position is ill-conditioned (the error of the inputs is multiplied by about 1/sin μ, 11.5
#: at 5°) and the branch may flip at the dead point. 5°, not 10°: Jansen's leg (stdlib,
#: examples/walker.mech) folds its knee to 8.7° by design and runs well, and a warning there
#: would be noise. The textbook rule for good force transmission, μ ≥ 40° (Norton, Design of
#: Machinery, §3.3), is a design judgement, not a singularity: the note cites it, and
#: `measure mu = angle(coupler, rocker)` shows it
SINGULAR_DEG = 5.0


def singular_dyads(model: Model, plan: Plan, res: Result) -> list[Diagnostic]:
    """M0612 for each closed-form dyad whose angle at the solved point (between its two links)
    comes within SINGULAR_DEG of 0° or 180° at some valid sample: the first such time, the
    bodies, and the extreme angle."""
    import numpy as np

    from .compiler.diagnostics import Diagnostic, Label, Severity
    from .compiler.steps import StepKind
    from .compiler.values import fmt

    out: list[Diagnostic] = []
    names = res.point_names
    for st in plan.steps:
        if st.kind is not StepKind.DYAD:
            continue
        a, c, x = st.points
        u = res.P[:, a] - res.P[:, x]
        w = res.P[:, c] - res.P[:, x]
        with np.errstate(invalid="ignore"):
            mu = np.degrees(np.arctan2(np.abs(u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]),
                                       (u * w).sum(-1)))
        off = np.minimum(mu, 180.0 - mu)
        near = res.valid & (off < SINGULAR_DEG)
        if not near.any():
            continue
        k = int(np.argmax(near))
        worst = int(np.nanargmin(np.where(res.valid, off, np.nan)))
        first = next((b for b in model.bodies_of(x) if a in model.bodies[b].points), None)
        second = next((b for b in model.bodies_of(x) if c in model.bodies[b].points), None)
        bodies = [model.bodies[b] for b in (first, second) if b is not None and b > 0]
        where = bodies[0].origin if bodies else model.origin
        shape = "folded" if mu[worst] < 90 else "straight"
        words = " and ".join(f"`{b.name}`" for b in bodies) or f"the links at `{names[x]}`"
        out.append(Diagnostic(
            "M0612", f"{words} come within {fmt(SINGULAR_DEG)}° of {shape} at "
                     f"`{names[x]}` at t = {fmt(float(res.times[k]))} s (sample {k})",
            where, f"{fmt(float(mu[worst]), 3)}° at t = {fmt(float(res.times[worst]))} s",
            Severity.WARNING,
            (f"the angle at `{names[x]}` between {names[x]}→{names[a]} and "
             f"{names[x]}→{names[c]} is within {fmt(SINGULAR_DEG)}° of 0° or 180° at "
             f"{int(near.sum())} of {len(near)} samples: the joint is near a dead point, its "
             "position ill-conditioned, and force transmission poor (the textbook rule is a "
             "transmission angle of at least 40°)",),
            "change the link lengths so that the two links stay further from one line; "
            "`measure mu = angle(...)` plots the angle",
            tuple(Label(b.origin, "") for b in bodies[1:2])))
    return out


#: a numeric block whose Jacobian's condition number grows this many times beyond its best
#: over the run is reported (M0613): its bodies come near a singular pose (the Jacobian losing
#: rank). A dyad's conditioning goes as 1/sin μ, so this is the dyads' 5° (1/sin 5° ≈ 11.5
#: over a right angle); a block's Jacobian mixes lengths and turns, so its own best pose is
#: the yardstick, and an absolute ceiling keeps a block that is ill-conditioned throughout
#: in view
BLOCK_CONDITION_GROWTH = 1 / math.sin(math.radians(SINGULAR_DEG))
BLOCK_CONDITION_MAX = 1e8
#: the samples of one block's Jacobian evaluated at once (the complex-step Jacobian widens
#: the batch by the block's unknowns)
_CHUNK = 2048


def singular_blocks(model: Model, plan: Plan, res: Result) -> list[Diagnostic]:
    """M0613 for each numeric block whose Jacobian (runtime/blocks.py's, at the solved poses)
    nearly loses rank at some valid sample: the first such time and the block's bodies. A block
    whose bodies' poses cannot be read back from the points (a body with one point, a rolling
    pair) is not judged."""
    import numpy as np

    from .compiler.diagnostics import Diagnostic, Severity
    from .compiler.steps import EqKind, StepKind
    from .compiler.values import fmt
    from .runtime.blocks import Block

    out: list[Diagnostic] = []
    S = res.P.shape[0]
    valid = np.flatnonzero(res.valid)
    if not valid.size:
        return out
    for st in plan.steps:
        if st.kind is not StepKind.NUMERIC or any(
                e.kind in (EqKind.ROLLING, EqKind.DISTANCE) for e in st.equations):
            continue
        conds = np.full(S, np.nan)
        try:
            for lo in range(0, valid.size, _CHUNK):
                rows = valid[lo:lo + _CHUNK]
                conds[rows] = _conditions(np, Block, plan, st, res, rows)
        except (KeyError, ValueError, IndexError, np.linalg.LinAlgError):
            continue
        finite = conds[np.isfinite(conds)]
        best = float(finite.min()) if finite.size else math.nan
        if not best > 0:
            continue
        limit = min(BLOCK_CONDITION_GROWTH * best, BLOCK_CONDITION_MAX)
        bad = np.isfinite(conds) & (conds > limit) | (res.valid & ~np.isfinite(conds))
        if not bad.any():
            continue
        k = int(np.argmax(bad))
        worst = int(np.nanargmax(np.where(np.isfinite(conds), conds, -1.0)))
        bodies = [model.bodies[b] for b in st.bodies if 0 < b < len(model.bodies)]
        words = ", ".join(f"`{b.name}`" for b in bodies)
        out.append(Diagnostic(
            "M0613", f"the numeric block of {words} comes near a singular pose at "
                     f"t = {fmt(float(res.times[k]))} s (sample {k})",
            bodies[0].origin if bodies else model.origin,
            f"condition number {fmt(float(conds[worst]), 3)} at t = "
            f"{fmt(float(res.times[worst]))} s", Severity.WARNING,
            (f"the Jacobian of its equations is {fmt(float(conds[worst] / best), 3)} times "
             f"worse conditioned there than at its best ({fmt(best, 3)}): the bodies "
             "are near a pose where they could move without the drives (a dead point, a change "
             "point), their positions ill-conditioned and the branch uncertain",),
            "change the dimensions so that the group stays away from that pose; check the "
            "motion near that time (`mechc animate --frame t=...`)"))
    return out


def _conditions(np, Block, plan, st, res, rows):
    """The condition numbers of one numeric block's Jacobian at the samples ``rows``: each
    body's pose read back from two of its points (local frame: the plan's constants)."""
    n = rows.size
    C = np.broadcast_to(np.asarray(plan.constants, float), (n, len(plan.constants)))
    P = res.P[rows]  # (n, points, 2)
    size = np.full(n, float(np.ptp(res.P[rows[0]], axis=0).max()) or 1.0)
    block = Block(st, plan.body_points, C, size)
    X = np.empty((n, 3 * len(st.bodies)))
    for i, b in enumerate(st.bodies):
        pts = [p for p in plan.body_points[b] if (i, p) in block.local]
        if len(pts) < 2:
            raise ValueError("a body with one point")
        p, q = pts[0], pts[1]
        (lpx, lpy), (lqx, lqy) = block.local[(i, p)], block.local[(i, q)]
        wp, wq = P[:, p], P[:, q]
        th = (np.arctan2(wq[:, 1] - wp[:, 1], wq[:, 0] - wp[:, 0])
              - np.arctan2(lqy - lpy, lqx - lpx))
        c, s = np.cos(th), np.sin(th)
        X[:, 3 * i] = wp[:, 0] - (c * lpx - s * lpy)
        X[:, 3 * i + 1] = wp[:, 1] - (s * lpx + c * lpy)
        X[:, 3 * i + 2] = th
    Pk = np.transpose(P, (1, 2, 0))  # (points, 2, n)
    phi = res.Phi[1:, rows].T  # (n, drives)
    J = block.jacobian(X, Pk, phi)
    sv = np.linalg.svd(J, compute_uv=False)
    with np.errstate(divide="ignore", invalid="ignore"):
        return sv[:, 0] / sv[:, -1]
