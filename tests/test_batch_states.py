"""Batches keep every state the mechanism has (issue 14): a design whose sketch does not
assemble is solved wherever it assembles, with the branch its construction names and the
lengths its file declares, exactly as a numpy closed form with the same branch sign does.

The reference here is written independently of mechc: the crank's angle at each sample, the
circle–circle intersection about the crank pin and the rocker's pivot, the sign of the branch
taken from the pick as written.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import mechc

FOURBAR = """
param frame = 60 mm
param crank = 20 mm
param coupler = 70 mm
param rocker = 50 mm
mechanism f {{
    ground O2 = (0, 0)
    ground O4 = (frame, 0)
    joint A = polar(crank, {start})
    joint B = intersect(circle({c1}, {r1}), circle({c2}, {r2}), {pick})
    {extra}
    link l1 = [O2, A]
    link l2 = [A, B{on_coupler}]
    link l3 = [O4, B]
    drive d rotary at O2 from ground to A {{ {schedule} }}
}}"""

S = 72


def fourbar(start="0 deg", pick="left", order="AB", extra="", on_coupler="",
            schedule="speed 60 rpm"):
    c1, r1, c2, r2 = ("A", "coupler", "O4", "rocker") if order == "AB" else \
        ("O4", "rocker", "A", "coupler")
    return mechc.loads(FOURBAR.format(start=start, pick=pick, c1=c1, r1=r1, c2=c2, r2=r2,
                                      extra=extra, on_coupler=on_coupler, schedule=schedule))


def designs(n: int, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {k: rng.uniform(10, 100, n) for k in ("frame", "crank", "coupler", "rocker")}


def reference(p: dict, theta: np.ndarray, side) -> tuple[np.ndarray, np.ndarray]:
    """B per design and sample: left (side +1) or right (-1) of the directed line A→O4."""
    f, a, b, c = (p[k][:, None] for k in ("frame", "crank", "coupler", "rocker"))
    ax, ay = a * np.cos(theta), a * np.sin(theta)
    dx, dy = f - ax, -ay
    d2 = dx * dx + dy * dy
    with np.errstate(all="ignore"):  # NaN where the circles miss (or the centers coincide)
        k = (b * b - c * c + d2) / (2 * d2)
        h = np.sqrt(b * b / d2 - k * k) * np.asarray(side, float).reshape(-1, 1)
        return np.stack([ax + k * dx - h * dy, ay + k * dy + h * dx], axis=-1), \
            np.stack([ax, ay], axis=-1)


def _compare(batch, ref_b, scale=100.0):
    """The states the reference assembles that mechc keeps (a fraction), after checking that
    every state mechc keeps is the reference's, to 1e-9 of the size."""
    ok = np.isfinite(ref_b).all(axis=-1)
    kept = batch.valid & ok
    assert np.isfinite(batch.P[batch.valid]).all() and np.isnan(batch.P[~batch.valid]).all()
    err = np.abs(batch.point("B")[kept] - ref_b[kept]).max(initial=0.0)
    assert err < 1e-9 * scale
    # mechc's kernel accepts a tangent pose to 1e-10 of d², the reference's sqrt does not:
    # a state it keeps that the reference does not is such a pose, and rare
    assert (batch.valid & ~ok).sum() <= 1e-3 * ok.sum()
    return kept.sum() / ok.sum()


def test_random_fourbars_keep_the_states_the_reference_assembles():
    """Before: 40 % of them were NaN (the designs whose circles miss at crank angle 0)."""
    p = designs(300)
    batch = fourbar().simulate(steps=S, duration=1.0, params=p, allow_partial=True)
    theta = 2 * np.pi * np.arange(S) / S
    ref_b, ref_a = reference(p, theta[None, :], 1.0)
    no_sketch = ~np.isfinite(ref_b[:, 0]).all(axis=1)
    assert no_sketch.mean() > 0.3  # the case of the issue: many designs without a sketch
    assert _compare(batch, ref_b) >= 0.99
    assert batch.valid[no_sketch].any()
    np.testing.assert_allclose(batch.point("A")[batch.valid], ref_a[batch.valid], atol=1e-9)
    # the rejected designs are those that assemble at no sample, each with its reason
    rejected = {r["design"] for r in batch.metadata["invalid_designs"]}
    assert rejected == set(np.flatnonzero(~batch.valid.any(axis=1)).tolist())
    assert all(r["code"] == "M0405" for r in batch.metadata["invalid_designs"])


@pytest.mark.parametrize("pick, order, side", [("left", "AB", 1.0), ("right", "AB", -1.0),
                                               ("left", "BA", -1.0), ("right", "BA", 1.0)])
def test_the_branch_is_the_one_the_construction_names(pick, order, side):
    """`left` of the first center → the second, as written: the step's own order of the two
    known points does not matter."""
    p = designs(120, seed=1)
    batch = fourbar(pick=pick, order=order).simulate(steps=S, duration=1.0, params=p,
                                                     allow_partial=True)
    ref_b, _ = reference(p, 2 * np.pi * np.arange(S)[None, :] / S, side)
    assert _compare(batch, ref_b) >= 0.99


def test_near_picks_the_side_of_the_line_of_centers_its_point_is_on():
    """`near V` where the circles miss: V's side of A→O4 in the sketch (V is far above the
    frame: the left of A→O4 where the frame is longer than the crank, else the right)."""
    p = designs(120, seed=2)
    left = np.where(p["frame"] > p["crank"], 1.0, -1.0)
    theta = 2 * np.pi * np.arange(S)[None, :] / S
    for y, side in ((1000, left), (-1000, -left)):
        batch = fourbar(pick=f"near (frame / 2, {y})").simulate(steps=S, duration=1.0,
                                                                params=p, allow_partial=True)
        ref_b, _ = reference(p, theta, side)
        assert _compare(batch, ref_b) >= 0.99


def test_a_coupler_point_declared_by_two_circles_is_kept():
    """P = intersect(circle(A, 0.6 coupler), circle(B, 0.7 coupler), left) on the coupler:
    its place on the link comes from the three lengths, not from a sketch of B."""
    p = designs(200, seed=3)
    batch = fourbar(extra="point P = intersect(circle(A, 0.6 * coupler), "
                          "circle(B, 0.7 * coupler), left)", on_coupler=", P") \
        .simulate(steps=S, duration=1.0, params=p, allow_partial=True)
    ref_b, ref_a = reference(p, 2 * np.pi * np.arange(S)[None, :] / S, 1.0)
    assert _compare(batch, ref_b) >= 0.99
    b = p["coupler"][:, None]
    u, v = 0.5 * (0.36 - 0.49 + 1) * b, None
    v = np.sqrt((0.6 * b) ** 2 - u ** 2)
    ex, ey = ((ref_b - ref_a) / b[..., None]).transpose(2, 0, 1)
    ref_p = np.stack([ref_a[..., 0] + u * ex - v * ey, ref_a[..., 1] + u * ey + v * ex], -1)
    kept = batch.valid
    assert np.abs(batch.point("P")[kept] - ref_p[kept]).max() < 1e-9 * 100


def test_a_point_placed_in_the_sketch_frame_needs_the_sketch():
    """P = B + (10, 0) says where P is in the sketch's pose, which a design without a sketch
    does not have: that design is rejected (its reason kept), the others run."""
    p = {"frame": [60.0, 60.0], "crank": [20.0, 20.0], "coupler": [70.0, 70.0],
         "rocker": [50.0, 18.0]}
    mech = fourbar(extra="point P = B + (10, 0)", on_coupler=", P")
    batch = mech.simulate(steps=S, duration=1.0, params=p, allow_partial=True)
    assert batch.valid[0].all() and not batch.valid[1].any()
    (why,) = batch.metadata["invalid_designs"]
    assert why["design"] == 1 and why["code"] == "M0405"
    plain = fourbar().simulate(steps=S, duration=1.0, params=p, allow_partial=True)
    assert plain.valid[1].any() and not plain.valid[1].all()


def test_without_allow_partial_a_design_without_a_sketch_is_refused_as_before():
    """It fails at its sketched angle (sample 0 of a `speed` schedule): the error is its
    sketch's, naming the design, as before."""
    p = {"frame": [60.0, 60.0], "crank": [20.0, 20.0], "coupler": [70.0, 70.0],
         "rocker": [50.0, 18.0]}
    with pytest.raises(mechc.SimulationError, match=r"design 1 .*has no solution") as e:
        fourbar().simulate(steps=S, duration=1.0, params=p)
    assert e.value.diagnostics[0].code == "M0405"


def test_a_design_without_a_sketch_that_assembles_at_every_sample_runs():
    """Sketched at crank angle 0, where its circles miss, but run from 90° to 135°, where
    they meet: every sample is valid, with or without allow_partial."""
    p = {"frame": [60.0], "crank": [30.0], "coupler": [80.0], "rocker": [20.0]}
    mech = fourbar(schedule="angle = 90 deg + 45 deg * t / 1 s")
    one = FOURBAR.format(start="0 deg", pick="left", c1="A", r1="coupler", c2="O4",
                         r2="rocker", extra="", on_coupler="", schedule="speed 60 rpm")
    for k, v in p.items():
        one = one.replace(f"param {k} = ", f"param {k} = {v[0]} mm #")
    with pytest.raises(mechc.MechcError, match="M0405"):  # a single run: it has no sketch
        mechc.loads(one)
    batch = mech.simulate(steps=S, duration=1.0, params=p)
    assert batch.valid.all() and not batch.metadata["invalid_designs"]
    theta = np.radians(90 + 45 * np.arange(S) / S)
    ref_b, _ = reference({k: np.asarray(v) for k, v in p.items()}, theta[None, :], 1.0)
    assert np.abs(batch.point("B") - ref_b).max() < 1e-9 * 100
    one = batch[0]  # its distances: those of its first assembled pose (it has no sketch)
    D = one.structure["D"]
    assert np.isfinite(D).all()
    assert D[2, 3] == pytest.approx(80.0) and D[1, 3] == pytest.approx(20.0)


def test_a_coupler_point_written_from_its_link_s_points_is_kept():
    """M = A + (B - A) / 3 reads only the points of its link: it is where the three lengths
    put it in any pose (the same wherever A and B are), so a design without a sketch has it."""
    p = designs(200, seed=4)
    batch = fourbar(extra="point M = A + (B - A) / 3 + (B - A) * 0.25", on_coupler=", M") \
        .simulate(steps=S, duration=1.0, params=p, allow_partial=True)
    ref_b, ref_a = reference(p, 2 * np.pi * np.arange(S)[None, :] / S, 1.0)
    assert _compare(batch, ref_b) >= 0.99
    kept = batch.valid
    ref_m = ref_a + (ref_b - ref_a) * (1 / 3 + 0.25)
    assert np.abs(batch.point("M")[kept] - ref_m[kept]).max() < 1e-9 * 100


def _cc(p, r1, q, r2, side):
    """The circle–circle intersection left (side +1) or right (-1) of p→q, NaN where none."""
    dx, dy = q[..., 0] - p[..., 0], q[..., 1] - p[..., 1]
    d2 = dx * dx + dy * dy
    with np.errstate(all="ignore"):
        k = (r1 * r1 - r2 * r2 + d2) / (2 * d2)
        h = np.sqrt(r1 * r1 / d2 - k * k) * side
    return np.stack([p[..., 0] + k * dx - h * dy, p[..., 1] + k * dy + h * dx], axis=-1)


def test_parts_name_their_branches_as_written():
    """examples/dyad_part.mech with random arms of its first dyad (a part's params): its
    points, the ternary rocker's E and the tracer T on the output rocker, where the reference
    assembles them, though many of the designs have no sketch."""
    from pathlib import Path

    m = mechc.load(Path(__file__).resolve().parents[1] / "examples" / "dyad_part.mech")
    rng = np.random.default_rng(5)
    n = 150
    l1, l2 = rng.uniform(30, 110, n), rng.uniform(20, 90, n)
    batch = m.simulate(steps=S, duration=1.0, params={"first.l1": l1, "first.l2": l2},
                       allow_partial=True)
    th = np.pi / 2 + 2 * np.pi * np.arange(S)[None, :] / S
    A = np.stack(np.broadcast_arrays(20 * np.cos(th), 20 * np.sin(th)), axis=-1)
    A = np.broadcast_to(A, (n, S, 2))
    O4, O6 = np.array([60.0, 0.0]), np.array([140.0, 30.0])
    B1 = _cc(A, l1[:, None], O4 + 0 * A, l2[:, None], 1.0)
    E = _cc(O4 + 0 * A, 40.0, B1, 45.0, -1.0)
    B2 = _cc(E, 50.0, O6 + 0 * A, 40.0, 1.0)
    T = O6 + (B2 - O6) * 1.5
    ok = np.isfinite(T).all(axis=-1)
    assert (~np.isfinite(B1[:, 0]).all(axis=1)).mean() > 0.05  # designs without a sketch
    kept = batch.valid & ok
    assert kept.sum() >= 0.99 * ok.sum()
    for name, ref in (("first.B", B1), ("E", E), ("second.B", B2), ("T", T)):
        assert np.abs(batch.point(name)[kept] - ref[kept]).max() < 1e-8 * 100, name


def test_slider_cranks_whose_rod_misses_the_rail_in_the_sketch():
    """examples/slider_crank.mech with random crank and rod lengths: C = intersect(circle(A,
    l), line(R1, R2), near (100, 0)) is the solution on V's side of A's foot on the rail, and
    M = A + (C - A) / 3 rides on the rod; a rod shorter than the crank pin's height in the
    sketch (60°) has no sketch, and runs where it reaches the rail."""
    from pathlib import Path

    m = mechc.load(Path(__file__).resolve().parents[1] / "examples" / "slider_crank.mech")
    rng = np.random.default_rng(6)
    n = 200
    r, rod = rng.uniform(10, 60, n), rng.uniform(5, 90, n)
    batch = m.simulate(steps=S, duration=0.1, params={"r": r, "l": rod}, allow_partial=True,
                       check_ranges=False)
    th = np.radians(60) + 2 * np.pi * np.arange(S)[None, :] / S
    ax, ay = r[:, None] * np.cos(th), r[:, None] * np.sin(th)
    with np.errstate(invalid="ignore"):
        cx = ax + np.sqrt(rod[:, None] ** 2 - ay * ay)  # the rail is y = 0; V is ahead
    A = np.stack([ax, ay], axis=-1)
    C = np.stack([cx, 0 * cx], axis=-1)
    M = A + (C - A) / 3
    ok = np.isfinite(cx)
    assert (~ok[:, 0]).mean() > 0.1  # designs without a sketch
    kept = batch.valid & ok
    assert kept.sum() >= 0.99 * ok.sum()
    assert (batch.valid & ~ok).sum() <= 1e-3 * ok.sum()
    for name, ref in (("A", A), ("C", C), ("M", M)):
        assert np.abs(batch.point(name)[kept] - ref[kept]).max() < 1e-9 * 100, name


_LEFT, _RIGHT = fourbar(pick="left"), fourbar(pick="right")


@settings(max_examples=12, deadline=None)
@given(st.lists(st.tuples(*[st.floats(10, 100)] * 4), min_size=1, max_size=6),
       st.booleans())
def test_every_design_is_solved_where_the_reference_assembles(lengths, left):
    """Any four lengths, either pick: mechc's states are the reference's (but tangent poses,
    which its tolerance accepts), at the reference's positions."""
    p = {k: np.array(v) for k, v in zip(("frame", "crank", "coupler", "rocker"),
                                          zip(*lengths))}
    batch = (_LEFT if left else _RIGHT).simulate(steps=24, duration=1.0, params=p,
                                                 allow_partial=True)
    ref_b, _ = reference(p, 2 * np.pi * np.arange(24)[None, :] / 24, 1.0 if left else -1.0)
    ok = np.isfinite(ref_b).all(axis=-1)
    assert not (ok & ~batch.valid).any()
    kept = batch.valid & ok
    assert np.abs(batch.point("B")[kept] - ref_b[kept]).max(initial=0.0) < 1e-9 * 100
    extra = batch.valid & ~ok  # a tangent pose: the circles miss by rounding only
    assert np.isfinite(batch.P[extra]).all()


def test_a_batch_holds_little_more_than_its_output_at_its_peak():
    """The samples that are not valid are made NaN in place, not in copies of the positions:
    peak memory within 1.2x the arrays returned (it was 2x), half the designs without a
    sketch."""
    import tracemalloc

    p = designs(3000, seed=7)
    mech = fourbar()
    mech.simulate(steps=120, duration=1.0, params=p, allow_partial=True)  # (warm caches)
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        b = mech.simulate(steps=120, duration=1.0, params=p, allow_partial=True)
        peak = tracemalloc.get_traced_memory()[1] - before
    finally:
        tracemalloc.stop()
    size = sum(x.nbytes for x in (b.P, b.Phi, b.valid, b.wheel_angles, b.structure["D"]))
    assert peak <= 1.2 * size, (peak / size)


def test_designs_without_a_sketch_get_the_checks_of_a_single_run():
    """A four-bar driven through a gear pair: a design whose B has no sketch runs where it
    assembles, checked at its first assembled pose (a tooth count that is not whole is still
    refused, as in a single run)."""
    src = """
param rocker = 50 mm
mechanism g {
    param z2  = 40
    ground O1 = (0, 0)
    ground O2 = (2 mm * (20 + z2) / 2, 0)
    ground O4 = (60, 80)
    point  P1 = O1 + polar(15 mm, 90 deg)
    joint  A = O2 + polar(20 mm, 90 deg)
    joint  B = intersect(circle(A, 70 mm), circle(O4, rocker), left)
    wheel pinion center O1 teeth 20 module 2 mm carries [P1]
    wheel gear   center O2 teeth z2 module 2 mm carries [A]
    mesh  pinion with gear external
    link l2 = [A, B]
    link l3 = [O4, B]
    drive motor rotary at O1 from ground to P1 { speed 120 rpm }
}"""
    m = mechc.loads(src)
    b = m.simulate(steps=36, params={"rocker": [50.0, 5.0, 5.0], "z2": [40, 40, 41.5]},
                   allow_partial=True, check_ranges=False)
    assert b.valid[0].all() and 0 < b.valid[1].sum() < 36 and not b.valid[2].any()
    (why,) = b.metadata["invalid_designs"]
    assert why["design"] == 2 and why["code"] == "M0407"
    assert np.isfinite(b.wheel_angles[b.valid]).all()
    # the rocker's length is the declared one wherever design 1 assembles
    B, O4 = b.point("B")[1][b.valid[1]], np.array([60.0, 80.0])
    np.testing.assert_allclose(np.linalg.norm(B - O4, axis=1), 5.0, rtol=1e-12)
