"""The structure matrices of the result file (spec §6, the paper's §5): B, D, S, I, W.

They describe the mechanism's topology and sketch for downstream tools (datasets for machine
learning keep them beside the simulated positions). B (bodies × points) and D (points × points)
grow as the square of the mechanism's size, so they are computed when first read
(:class:`Structure`): `mechc check` builds a Result for its own run and never reads them.
"""

from __future__ import annotations

from .model import DriveKind, Model

__all__ = ["Structure", "structure_matrices"]

_LATER = object()  # the value of a key whose matrix is computed when first read


class Structure(dict):
    """A dict of the structure matrices whose costly ones are computed when first read, by
    any way of reading (``s["D"]``, ``get``, ``items``, ``values``, ``dict(s)``, ``**s``), then
    kept; setting a key replaces it as in any dict."""

    def __init__(self, later: dict, now: dict):
        super().__init__()
        self._make = dict(later)
        for key in ("B", "D", "S", "I", "W"):
            super().__setitem__(key, _LATER if key in later else now[key])

    def __getitem__(self, key):
        value = super().__getitem__(key)
        if value is _LATER:
            value = self._make.pop(key)()
            super().__setitem__(key, value)
        return value

    def get(self, key, default=None):
        return self[key] if key in self else default  # noqa: SIM401  # (self.get is this)

    def __iter__(self):  # (overriding it makes dict(s) and **s read through __getitem__)
        return iter(self.keys())

    def items(self):  # (a list of pairs, each matrix computed)
        return [(k, self[k]) for k in self.keys()]

    def values(self):  # (likewise)
        return [self[k] for k in self.keys()]

    def copy(self) -> dict:
        return dict(self.items())

    def __repr__(self) -> str:
        return repr(self.copy())

    def __eq__(self, other) -> bool:
        return self.copy() == other

    __hash__ = None  # (a dict is not hashable)


def structure_matrices(model: Model) -> Structure:
    """``{"B", "D", "S", "I", "W"}`` as numpy arrays (integers, except D and W's radii); B and
    D are computed when first read."""
    import numpy as np

    n = len(model.points)

    def body_matrix():
        B = np.zeros((len(model.bodies), n), dtype=np.int8)
        for b, body in enumerate(model.bodies):
            B[b, list(body.points)] = 1
        return B

    def distances():
        xy = np.array([(p.x, p.y) for p in model.points], dtype=float).reshape(n, 2)
        with np.errstate(over="ignore", invalid="ignore"):  # beyond 1e154 apart: inf
            return np.sqrt(((xy[:, None, :] - xy[None, :, :]) ** 2).sum(axis=-1))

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
        carrier = next((k for k, body in enumerate(model.bodies)  # (pairs are few)
                        if wa.center in body.points and wb.center in body.points), -1)
        wrows.append([wa.center, wb.center, wa.radius, wb.radius, wa.body, wb.body, carrier,
                      int(p.kind)])
    W = np.array(wrows, dtype=float).reshape(len(model.pairs), 8)
    return Structure({"B": body_matrix, "D": distances}, {"S": S, "I": I, "W": W})
