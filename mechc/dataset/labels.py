"""Labels per design, computed from its run: whether it assembles at every sample, at some or
never; the sample where it locks up; how many separate runs of assembled samples it has (more
than one is a branch defect: to go from one to the next the linkage must come apart); and, for
a four-bar, its Grashof class from its link lengths.
"""

from __future__ import annotations

import numpy as np

__all__ = ["ASSEMBLY", "GRASHOF", "fourbar_joints", "grashof", "labels"]

#: the codes of the `assembly` label
ASSEMBLY = ("never", "partly", "always")
#: the codes of the `grashof` label (−1: not a four-bar). The first four are Grashof linkages
#: (s + l < p + q) named by their shortest link: the input (crank-rocker), the frame
#: (double-crank, a drag link), the coupler (double-rocker), the output (rocker-crank);
#: change-point is s + l = p + q, triple-rocker s + l > p + q.
GRASHOF = ("crank-rocker", "double-crank", "double-rocker", "rocker-crank", "change-point",
           "triple-rocker")


def labels(valid: np.ndarray) -> dict[str, np.ndarray]:
    """``assembly`` (codes of ASSEMBLY), ``lockup`` (the first sample that fails after one
    that assembled, −1 if none), ``valid_runs`` (maximal runs of assembled samples) and
    ``branch_defect`` (valid_runs > 1), for ``valid`` (designs, samples)."""
    v = valid.astype(bool)
    designs = v.shape[0]
    n_valid = v.sum(axis=1)
    assembly = np.where(n_valid == v.shape[1], 2, np.where(n_valid > 0, 1, 0)).astype(np.int8)
    falls = v[:, :-1] & ~v[:, 1:]  # (sample k valid, k + 1 not)
    has = falls.any(axis=1)
    lockup = np.where(has, falls.argmax(axis=1) + 1, -1).astype(np.int32)
    starts = v[:, 0].astype(np.int32) + (~v[:, :-1] & v[:, 1:]).sum(axis=1) \
        if v.shape[1] else np.zeros(designs, np.int32)
    runs = np.asarray(starts, dtype=np.int32)
    return {"assembly": assembly, "lockup": lockup, "valid_runs": runs,
            "branch_defect": runs > 1}


def fourbar_joints(model) -> tuple[int, int, int, int] | None:
    """For a four-bar (ground and three links, four revolutes, one rotary drive turning a
    link about a ground pivot, no slots, wheels or pairs): the point indices (input pivot,
    output pivot, input–coupler joint, coupler–output joint); else None."""
    if model.slots or model.wheels or model.pairs or len(model.drives) != 1:
        return None
    if len(model.bodies) != 4:
        return None
    from ..compiler.model import DriveKind

    drive = model.drives[0]
    if drive.kind is not DriveKind.ROTARY:
        return None
    bodies = [set(b.points) for b in model.bodies]
    ground, links = bodies[0], bodies[1:]
    pivot, driven = drive.points[1], drive.points[2]
    if pivot not in ground:
        return None
    inp = [b for b in links if pivot in b and driven in b]
    if len(inp) != 1:
        return None
    rest = [b for b in links if b is not inp[0]]
    for coupler, out in (rest, rest[::-1]):
        a = inp[0] & coupler
        b = coupler & out
        o = (out & ground) - {pivot}
        if len(a) == 1 and len(b) == 1 and len(o) == 1 and not (inp[0] & out) - ground:
            return pivot, next(iter(o)), next(iter(a)), next(iter(b))
    return None


def grashof(D: np.ndarray, joints: tuple[int, int, int, int] | None) -> np.ndarray:
    """The Grashof class (codes of GRASHOF, −1 without ``joints``) of each design from its
    sketch's distance matrix ``D`` (designs, n, n)."""
    designs = D.shape[0]
    if joints is None:
        return np.full(designs, -1, dtype=np.int8)
    o2, o4, a, b = joints
    lengths = np.stack([D[:, o2, a], D[:, o2, o4], D[:, a, b], D[:, o4, b]], axis=1)
    # columns: input, frame, coupler, output
    s, l = lengths.min(axis=1), lengths.max(axis=1)
    pq = lengths.sum(axis=1) - s - l
    tol = 1e-9 * l
    shortest = lengths.argmin(axis=1)
    by_shortest = np.array([0, 1, 2, 3], dtype=np.int8)[shortest]
    out = np.where(s + l < pq - tol, by_shortest, np.where(s + l > pq + tol, 5, 4))
    return out.astype(np.int8)
