"""The structure matrices of the result file (spec §6, the paper's §5): B, D, S, I, W.

They describe the mechanism's topology and sketch for downstream tools (datasets for machine
learning keep them beside the simulated positions).
"""

from __future__ import annotations

from .model import DriveKind, Model

__all__ = ["structure_matrices"]


def structure_matrices(model: Model) -> dict:
    """``{"B", "D", "S", "I", "W"}`` as numpy arrays (integers, except D and W's radii)."""
    import numpy as np

    n = len(model.points)
    B = np.zeros((len(model.bodies), n), dtype=np.int8)
    for b, body in enumerate(model.bodies):
        B[b, list(body.points)] = 1
    xy = np.array([(p.x, p.y) for p in model.points], dtype=float).reshape(n, 2)
    with np.errstate(over="ignore", invalid="ignore"):  # beyond 1e154 apart: inf, not a warning
        D = np.sqrt(((xy[:, None, :] - xy[None, :, :]) ** 2).sum(axis=-1))
    S = np.array([[s.start, s.carried, s.end, -1 if s.block is None else s.block]
                  for s in model.slots], dtype=np.int64).reshape(len(model.slots), 4)
    rows = []
    for d in model.drives:
        i, j, k = d.points
        if d.kind is DriveKind.ROTARY:
            rows.append([0, i, j, k])
        elif d.kind is DriveKind.LINEAR_SLOT:
            rows.append([1, i, j, k])
        else:
            rows.append([2, i, j, -1])
    I = np.array(rows, dtype=np.int64).reshape(len(model.drives), 4)
    wrows = []
    for p in model.pairs:
        wa, wb = model.wheels[p.first], model.wheels[p.second]
        carrier = next((k for k, body in enumerate(model.bodies)
                        if wa.center in body.points and wb.center in body.points), -1)
        wrows.append([wa.center, wb.center, wa.radius, wb.radius, wa.body, wb.body, carrier,
                      int(p.kind)])
    W = np.array(wrows, dtype=float).reshape(len(model.pairs), 8)
    return {"B": B, "D": D, "S": S, "I": I, "W": W}
