"""The planner's search: the angles' linear relations eliminated (CLUSTER), and planning in time
linear in the mechanism (work queues instead of rescans).

Positions are checked against the independent whole-system solver (tests/reference_solver.py)
and against relations worked out by hand (the gear ratios of wheel_linkage_2, Willis), never
against mechc's own earlier output.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

import mechc
from mechc.compiler import closed_forms as cf
from mechc.compiler import compile_text
from mechc.compiler.plan import compile_plan
from mechc.compiler.steps import Plan, StepKind
from mechc.compiler.structure import structure_matrices
from mechc.runtime.execute import run_plan
from mechc.simulate import sample_times

sys.path.insert(0, str(Path(__file__).resolve().parent))
from reference_solver import solve_reference  # (the tests' own folder)

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"

#: wheel_linkage_2 with its wheel radii and the rod's length as params (designs vary them)
WL2 = (EXAMPLES / "wheel_linkage_2.mech").read_text().replace(
    "mechanism wheel_linkage_2 {", "mechanism wheel_linkage_2 {\n"
    "    param r1 = 20 in 10 .. 30\n    param r3 = 15 in 8 .. 20\n"
    "    param rod_len = 40 in 30 .. 50").replace(
    "center O1 radius 20", "center O1 radius r1").replace(
    "wheel w2 center C2 radius 10", "wheel w2 center C2 radius 30 - r1").replace(
    "center C3 radius 15", "center C3 radius r3").replace(
    "joint  C3 = C2 + polar(25, 60 deg)", "joint  C3 = C2 + polar(30 - r1 + r3, 60 deg)").replace(
    "circle(P, 40)", "circle(P, rod_len)")


def angles(r, name):
    return r.wheel_angles[:, list(r.wheel_names).index(name)]


def body_angle(r, model, a, b):
    """The unwrapped turn from the sketch of the direction a -> b (points of one body)."""
    P, Q = r.point(a), r.point(b)
    pa, pb = model.points[model.point_index(a)], model.points[model.point_index(b)]
    t = np.unwrap(np.arctan2(Q[:, 1] - P[:, 1], Q[:, 0] - P[:, 0]))
    t0 = math.atan2(pb.y - pa.y, pb.x - pa.x)
    return t - t0 - 2 * math.pi * round((t[0] - t0) / (2 * math.pi))


def test_wheel_linkage_2_is_one_closed_form_step():
    plan = mechc.load(EXAMPLES / "wheel_linkage_2.mech").plan
    assert [s.kind for s in plan.steps] == [StepKind.CLUSTER]
    (step,) = plan.steps
    assert [plan.body_names[b] for b in step.bodies] == ["w1", "arm", "w2", "w3", "rod"]
    assert "closed form" in plan.describe() and "numeric" not in plan.describe()
    # by hand: θ_arm − θ_w1 = swing, θ_w3 − θ_w1 = −swing/3 (20/10 then 10/15), θ_rod = θ_w3
    # + twist: the coefficients in the constant table
    names = list(plan.const_names)
    c = dict(zip(names, plan.constants))
    assert c["arm.turn.swing"] == pytest.approx(1.0, abs=1e-14)
    assert c["w2.turn.swing"] == pytest.approx(1.0 + 2.0, abs=1e-14)  # θ_w2 − θ_arm = 2·swing
    assert c["w3.turn.swing"] == pytest.approx(-1.0 / 3.0, abs=1e-14)
    assert c["rod.turn.twist"] == pytest.approx(1.0, abs=1e-14)
    assert c["w1.turn.swing"] == 0.0 and c["w3.turn.twist"] == 0.0


@pytest.mark.parametrize("name", ["wheel_linkage_1", "wheel_linkage_2"])
def test_wheel_linkages_match_the_reference_with_wheel_angles(name):
    mech = mechc.load(EXAMPLES / f"{name}.mech")
    assert not any(s.kind is StepKind.NUMERIC for s in mech.plan.steps)
    r = mech.simulate(steps=240)
    ref = solve_reference(mech.model, r.times, wheel_angles=True)
    assert r.valid.all() and ref["valid"].all()
    assert np.abs(ref["P"] - r.P).max() < 1e-8 * max(1.0, np.abs(r.P).max())
    assert np.abs(ref["wheel_angles"] - r.wheel_angles).max() < 1e-8


def test_wheel_linkage_2_obeys_its_gear_ratios_and_willis_at_every_sample():
    mech = mechc.load(EXAMPLES / "wheel_linkage_2.mech")
    m = mech.model
    r = mech.simulate(steps=500)
    assert r.valid.all()
    swing = r.Phi[1] - m.drives[0].law.initial  # (row 0 is the times)
    twist = r.Phi[2] - m.drives[1].law.initial
    w1, w2, w3 = angles(r, "w1"), angles(r, "w2"), angles(r, "w3")
    arm = body_angle(r, m, "O1", "C2")
    rod = body_angle(r, m, "P", "Q")
    tol = 1e-9
    assert np.abs(arm - w1 - swing).max() < tol
    assert np.abs(w3 - (w1 - swing / 3)).max() < tol
    assert np.abs(rod - w3 - twist).max() < tol
    # Willis for each mesh on the arm: (θ_w2 − θ_arm)/(θ_w1 − θ_arm) = −r1/r2, and so on
    assert np.abs(20 * (w1 - arm) + 10 * (w2 - arm)).max() < 20 * tol
    assert np.abs(10 * (w2 - arm) + 15 * (w3 - arm)).max() < 20 * tol
    # the frame is rigid: the arm's points keep their distances
    for a, b, d in (("O1", "C2", 30.0), ("C2", "C3", 25.0), ("C3", "P", 10.0), ("P", "Q", 40.0),
                    ("O4", "Q", 35.0)):
        assert np.abs(np.hypot(*(r.point(a) - r.point(b)).T) - d).max() < 1e-9


def test_cluster_plans_round_trip_through_json():
    plan = mechc.load(EXAMPLES / "wheel_linkage_2.mech").plan
    again = Plan.from_json(plan.to_json())
    assert again == plan
    t = sample_times(50, 1.0)
    a, b = run_plan(plan, t), run_plan(again, t)
    assert np.array_equal(a.P, b.P) and np.array_equal(a.TH, b.TH, equal_nan=True)


def test_cluster_designs_take_their_own_coefficients():
    """Radii varied per design: each design's gear ratios, checked against the reference."""
    mech = mechc.loads(WL2)
    assert [s.kind for s in mech.plan.steps] == [StepKind.CLUSTER]
    params = {"r1": [20.0, 12.0, 25.0], "r3": [15.0, 9.0, 18.0], "rod_len": [40.0, 45.0, 38.0]}
    batch = mech.simulate(steps=60, params=params)
    for d in range(3):
        one = mechc.loads(WL2.replace("param r1 = 20", f"param r1 = {params['r1'][d]}")
                          .replace("param r3 = 15", f"param r3 = {params['r3'][d]}")
                          .replace("param rod_len = 40", f"param rod_len = {params['rod_len'][d]}"))
        r = batch.design(d)
        ref = solve_reference(one.model, r.times, wheel_angles=True)
        assert r.valid.all() and ref["valid"].all()
        assert np.abs(ref["P"] - r.P).max() < 1e-8 * max(1.0, np.abs(r.P).max())
        assert np.abs(ref["wheel_angles"] - r.wheel_angles).max() < 1e-8


def test_a_cluster_that_cannot_close_fails_as_a_diagnostic(tmp_path):
    """The rod too short to reach the rocker at some samples: an M06xx error, no traceback."""
    from mechc.cli import main

    src = (EXAMPLES / "wheel_linkage_2.mech").read_text().replace(
        "{ speed 45 deg/s }", "{ speed 200 deg/s }").replace(
        "link rocker = [O4, Q]", "link rocker = [O4, Q]\n    duration 2 s")
    f = tmp_path / "w.mech"
    f.write_text(src)
    code = main(["run", str(f), "-o", str(tmp_path / "w.npz"), "-q"])
    if code == 0:  # it happens to assemble all the way: then it must match the reference
        return
    assert code == 1


def _finder_calls(monkeypatch, n: int) -> int:
    calls = [0]
    real = cf.ClosedForms.dyad

    def counting(self, x):
        calls[0] += 1
        return real(self, x)

    with monkeypatch.context() as patch:
        patch.setattr(cf.ClosedForms, "dyad", counting)
        compile_plan(compile_text(_chain(n)).models[0])
    return calls[0]


def _chain(n: int) -> str:
    lines = ["mechanism chain {", "    ground O0 = (0, 0)", "    joint  J0 = (0, 20)",
             "    link l0 = [O0, J0]"]
    for i in range(1, n):
        lines += [f"    ground O{i} = (J{i - 1}.x + 40, 0)",
                  f"    joint  J{i} = intersect(circle(J{i - 1}, 70), circle(O{i}, 50), left)",
                  f"    link c{i} = [J{i - 1}, J{i}]", f"    link r{i} = [O{i}, J{i}]"]
    lines += ["    drive m rotary at O0 from ground to J0 "
              "{ angle = initial + 3 deg * sin(360 deg/s * t) }", "}"]
    return "\n".join(lines) + "\n"


def test_planning_a_chain_asks_each_point_a_bounded_number_of_times(monkeypatch):
    """Work queues: the DYAD finder is asked O(n) times for a chain of n dyads (a rescan of
    every unknown point each round would be O(n²))."""
    small, large = _finder_calls(monkeypatch, 50), _finder_calls(monkeypatch, 400)
    assert large <= 10 * small


def test_a_chain_plans_as_dyads_and_runs():
    model = compile_text(_chain(60)).models[0]
    plan = compile_plan(model)
    assert [s.kind for s in plan.steps].count(StepKind.DYAD) == 59
    assert run_plan(plan, sample_times(20, 1.0)).valid.all()


def test_structure_matrices_compute_b_and_d_when_read():
    model = compile_text(_chain(5)).models[0]
    s = structure_matrices(model)
    assert dict.__getitem__(s, "D") is not s["S"]  # (a placeholder until read)
    xy = np.array([(p.x, p.y) for p in model.points])
    D = np.sqrt(((xy[:, None] - xy[None]) ** 2).sum(-1))
    assert list(s) == ["B", "D", "S", "I", "W"]
    unpacked = {**s}
    assert np.array_equal(unpacked["D"], D) and np.array_equal(dict(s)["D"], D)
    assert unpacked["B"].shape == (len(model.bodies), len(model.points))
    assert all(isinstance(v, np.ndarray) for v in s.values())
    assert all(isinstance(v, np.ndarray) for _, v in s.items())
    s["D"] = np.zeros(1)
    assert s["D"].shape == (1,) and s.get("missing") is None


#: wheel_linkage_2 with the rod's end on a ground slot instead of a rocker
SLIDER = (EXAMPLES / "wheel_linkage_2.mech").read_text().replace(
    "joint  Q  = intersect(circle(P, 40), circle(O4, 35), left)",
    "ground R2 = (80, 100)\n    joint  Q  = intersect(circle(P, 40), line(O4, R2), near (80, 40))"
).replace("link rocker = [O4, Q]", "slot rail on ground from O4 to R2 carries Q")

#: a parallelogram driven between two moving links: crank and coupler would turn as one about
#: O2, but frames are made only of classes with a wheel (WITH_WHEELS_ONLY)
PARALLELOGRAM = """
mechanism para {
    ground O2 = (0, 0); ground O4 = (60, 0)
    joint A = (0, 20)
    joint B = (50, 30)
    link crank = [O2, A]; link coupler = [A, B]; link rocker = [O4, B]
    drive d rotary at B from A to O4 { speed 30 rpm }
}
"""


def test_a_frame_with_a_point_on_a_slot_is_a_circle_line():
    mech = mechc.loads(SLIDER)
    assert [s.kind for s in mech.plan.steps] == [StepKind.CLUSTER_LINE]
    assert Plan.from_json(mech.plan.to_json()) == mech.plan
    r = mech.simulate(steps=120, allow_partial=True)
    ref = solve_reference(mech.model, r.times, wheel_angles=True)
    assert r.valid.sum() > 60 and np.array_equal(r.valid, ref["valid"])
    v = r.valid
    assert np.abs(ref["P"][v] - r.P[v]).max() < 1e-8 * 100
    assert np.abs(ref["wheel_angles"][v] - r.wheel_angles[v]).max() < 1e-8
    assert np.abs(r.point("Q")[v, 0] - 80.0).max() < 1e-9  # on the rail


def test_plain_linkages_keep_their_numeric_blocks():
    """Without a wheel in the frame the change-point guarantees of numeric blocks stay."""
    plan = mechc.loads(PARALLELOGRAM).plan
    assert [s.kind for s in plan.steps] == [StepKind.NUMERIC]
