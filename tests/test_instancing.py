"""Parts (`use`): params by name, ports, placement, units, folding, names, diagnostics.

Numbers are checked against geometry computed here (the placement's transform written out,
loop-closure distances, circle intersections), against the same part run on its own (a second
route through the compiler, with its own drive), and against the brute-force reference solver.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from reference_solver import solve_reference

from mechc.cli import main
from mechc.compiler import compile_file, compile_text
from mechc.compiler.render import render_text

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"

ROCKER = """
mechanism rocker {
    units UNIT
    param crank   = 20 in 5 .. 40
    param coupler = 70
    param rocker  = 50
    param frame   = 60

    ground O2 = (0, 0)
    ground O4 = (frame, 0)
    joint  A  = polar(crank, 90 deg)
    joint  B  = intersect(circle(A, coupler), circle(O4, rocker), left)
    point  P  = A + (B - A) * 0.5 + rotate(B - A, 90 deg) * 0.3

    link crank_link   = [O2, A]
    link coupler_link = [A, B, P]
    link rocker_link  = [O4, B]

    drive motor rotary at O2 from ground to A { speed 60 rpm }
}
"""


def ok(result):
    errs = [d for d in result.diagnostics if d.is_error]
    assert not errs, render_text(errs, result.sources)
    return result


def model_of(result, name):
    return next(m for m in result.models if m.name == name)


def positions(model, steps=72):
    """The model simulated over its duration, as a Result."""
    from mechc.compiler.plan import compile_plan
    from mechc.simulate import simulate_model

    return simulate_model(model, compile_plan(model), None, steps, model.duration)


def rot(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s], [s, c]])


# ---- placement ---------------------------------------------------------------------------------

@pytest.mark.parametrize("mirror", [False, True])
@pytest.mark.parametrize("angle", [0.0, 30.0, -135.0])
def test_placed_part_closes_its_loop_in_its_own_frame(angle, mirror):
    """A rotated, moved (and mirrored) four-bar: every sample, taken back into the part's own
    frame with the transform written out here, has the part's link lengths and its crank at
    the driven angle."""
    text = ROCKER.replace("UNIT", "mm") + f"""
mechanism machine {{
    use arm = rocker() at (100, 50) rotate {angle} deg {"mirror" if mirror else ""}
    drive motor rotary at arm.O2 from ground to arm.A {{ speed 60 rpm }}
}}
"""
    r = ok(compile_text(text))
    m = model_of(r, "machine")
    res = positions(m, 90)
    assert res.valid.all()
    P = {n: res.P[:, i] for i, n in enumerate(res.point_names)}
    back = {}
    R = rot(-math.radians(angle))
    for n, xy in P.items():
        q = (xy - np.array([100.0, 50.0])) @ R.T
        if mirror:
            q[:, 0] = -q[:, 0]
        back[n] = q
    O2, O4, A, B = back["arm.O2"], back["arm.O4"], back["arm.A"], back["arm.B"]
    np.testing.assert_allclose(O2, 0, atol=1e-9)
    np.testing.assert_allclose(O4, [[60, 0]] * len(O4), atol=1e-9)
    for p, q, d in ((O2, A, 20), (A, B, 70), (O4, B, 50)):
        np.testing.assert_allclose(np.linalg.norm(p - q, axis=1), d, atol=1e-9)
    # the crank angle in the part's frame: 90 deg at the sketch, then turning at 1 rev/s
    # (counter-clockwise in the outer frame, so clockwise in a mirrored part)
    phi = np.unwrap(np.arctan2(A[:, 1], A[:, 0]))
    sense = -1 if mirror else 1
    np.testing.assert_allclose(phi, math.pi / 2 + sense * 2 * math.pi * res.times, atol=1e-9)
    # B stays on the sketched side of A -> O4 (left, in the part's frame)
    cross = (O4[:, 0] - A[:, 0]) * (B[:, 1] - A[:, 1]) - (O4[:, 1] - A[:, 1]) * (B[:, 0] - A[:, 0])
    assert (cross > 0).all()


@pytest.mark.parametrize("unit,given,expect_mm", [("cm", "25 mm", 25.0), ("cm", "2.5 cm", 25.0),
                                                  ("mm", "25", 25.0), ("inch", "1 inch", 25.4)])
def test_params_by_name_across_units(unit, given, expect_mm):
    """A part in cm or inch used in a mm mechanism: a param given in any length unit (a bare
    number is in the outer mechanism's unit) becomes the part's value, and the part's sketch
    arrives in mm."""
    part = ROCKER.replace("UNIT", unit)
    if unit != "mm":  # a part in cm or inch keeps its numbers: scale them to stay assemblable
        part = part.replace("in 5 .. 40", "in 0.5 .. 4").replace("= 20 ", "= 2 ") \
            .replace("= 70", "= 7").replace("= 50", "= 5").replace("= 60", "= 6")
    r = ok(compile_text(part + f"""
mechanism machine {{
    use arm = rocker(crank = {given})
    drive motor rotary at arm.O2 from ground to arm.A {{ speed 60 rpm }}
}}
"""))
    m = model_of(r, "machine")
    pts = {p.name: (p.x, p.y) for p in m.points}
    assert pts["arm.A"] == pytest.approx((0.0, expect_mm))
    size = {"cm": 10.0, "inch": 25.4, "mm": 1.0}[unit] * (6 if unit != "mm" else 60)
    assert pts["arm.O4"] == pytest.approx((size, 0.0))


def test_a_bound_port_takes_the_outer_points_place():
    """A bound point is where the outer point is; what the part derives from it follows (the
    leg's joints are intersections computed from the crank pin)."""
    r = ok(compile_text(ROCKER.replace("UNIT", "mm") + """
mechanism machine {
    ground O = (0, 0)
    joint  X = polar(20, 30 deg)
    link crank = [O, X]
    use arm = rocker(O2 = O, A = X)
    drive motor rotary at O from ground to X { speed 60 rpm }
}
"""))
    m = model_of(r, "machine")
    names = [p.name for p in m.points]
    assert "arm.A" not in names and "arm.O2" not in names  # bound: the outer points serve
    A = np.array([20 * math.cos(math.radians(30)), 20 * math.sin(math.radians(30))])
    B = np.array(next((p.x, p.y) for p in m.points if p.name == "arm.B"))
    O4 = np.array([60.0, 0.0])
    assert np.linalg.norm(B - A) == pytest.approx(70)
    assert np.linalg.norm(B - O4) == pytest.approx(50)
    # the part's crank [O2, A] is the outer crank [O, X]: folded, not a second body
    assert [b.name for b in m.bodies].count("arm.crank_link") == 0
    assert len(m.bodies) == 4


# ---- the walker: one leg definition, three uses on one crank ---------------------------------

def test_walker_legs_follow_the_single_leg_phase_shifted():
    walker = ok(compile_file(EXAMPLES / "walker.mech")).models[-1]
    leg = ok(compile_file(EXAMPLES / "jansen_leg.mech")).models[-1]
    steps = 360
    w = positions(walker, steps)
    one = positions(leg, steps)
    assert w.valid.all() and one.valid.all()
    F = one.P[:, one.point_names.index("F")]
    k = steps // 3  # a third of a turn (the drive turns once per second, clockwise)
    front = w.P[:, w.point_names.index("front.F")]
    middle = w.P[:, w.point_names.index("middle.F")]
    back = w.P[:, w.point_names.index("back.F")]
    np.testing.assert_allclose(front, F, atol=1e-8)
    # middle's pin is 120 deg ahead (counter-clockwise) of front's: it is where the single leg
    # was a third of a second earlier
    np.testing.assert_allclose(middle, np.roll(F, k, axis=0), atol=1e-8)
    # back is mirrored (x -> -x) and its pin at 330 deg is, mirrored, at 210 deg: where the
    # single leg is at crank angle 210 deg + 360 deg * t, i.e. at sample -(k + i)
    idx = (-(k + np.arange(steps))) % steps
    mirrored = F[idx] * np.array([-1.0, 1.0])
    np.testing.assert_allclose(back, mirrored, atol=1e-8)


def test_walker_against_the_reference_solver():
    walker = ok(compile_file(EXAMPLES / "walker.mech")).models[-1]
    res = positions(walker, 48)
    ref = solve_reference(walker, res.times)
    assert ref["valid"].all()
    assert np.nanmax(np.abs(ref["P"] - res.P)) < 1e-7


def test_walker_folds_the_legs_cranks_into_one():
    walker = ok(compile_file(EXAMPLES / "walker.mech")).models[-1]
    names = [b.name for b in walker.bodies]
    assert "crank" in names and not any(n.endswith(".crank") for n in names)
    assert len(walker.bodies) == 1 + 1 + 3 * 6
    assert len(walker.drives) == 1  # the legs' own drives stay in the leg file


# ---- names -------------------------------------------------------------------------------------

def test_part_points_in_outer_expressions_and_statements():
    r = ok(compile_text(ROCKER.replace("UNIT", "mm") + """
mechanism machine {
    use arm = rocker() at (10, 0)
    joint  E = arm.B + (0, 20)
    point  Q = (arm.B.x, arm.B.y + 40)
    link ext = [arm.B, E, Q]
    link tie = [E, arm.O4]
    drive motor rotary at arm.O2 from ground to arm.A { speed 60 rpm }
    trace E
}
"""))
    m = model_of(r, "machine")
    pts = {p.name: np.array([p.x, p.y]) for p in m.points}
    np.testing.assert_allclose(pts["E"], pts["arm.B"] + [0, 20])
    np.testing.assert_allclose(pts["Q"], pts["arm.B"] + [0, 40])
    traced = {m.points[i].name for i in m.traced}
    assert {"E", "Q", "arm.P"} <= traced


def test_nested_parts_have_nested_names():
    r = ok(compile_text(ROCKER.replace("UNIT", "mm") + """
mechanism pair {
    ground G = (0, 0)
    use one = rocker(O2 = G)
    use two = rocker(crank = 15) at (0, -100)
}
mechanism machine {
    use p = pair() at (5, 5)
    drive m1 rotary at p.G from ground to p.one.A { speed 60 rpm }
    drive m2 rotary at p.two.O2 from ground to p.two.A { speed 30 rpm }
}
"""))
    m = model_of(r, "machine")
    pts = {p.name: (p.x, p.y) for p in m.points}
    assert pts["p.one.A"] == pytest.approx((5.0, 25.0))
    assert pts["p.two.A"] == pytest.approx((5.0, -80.0))
    res = positions(m, 36)
    assert res.valid.all()


def test_part_drive_and_simulate_stay_with_the_part():
    r = ok(compile_text(ROCKER.replace("UNIT", "mm").replace(
        "speed 60 rpm }", "speed 60 rpm }\n    simulate { duration 5 s steps 10 }") + """
mechanism machine {
    use arm = rocker()
    drive motor rotary at arm.O2 from ground to arm.A { speed 120 rpm }
}
"""))
    m = model_of(r, "machine")
    assert [d.name for d in m.drives] == ["motor"]
    assert (m.duration, m.steps) == (1.0, 360)


@settings(max_examples=25, deadline=None)
@given(st.floats(-180, 180), st.floats(-200, 200), st.floats(-200, 200), st.booleans(),
       st.floats(8, 35))
def test_placement_is_a_rigid_motion_of_the_sketch(angle, dx, dy, mirror, crank):
    """Property: placing a part moves its sketch rigidly (distances kept, handedness flipped
    exactly when mirrored), with the params given."""
    placement = f"at ({dx!r}, {dy!r}) rotate {angle!r} deg {'mirror' if mirror else ''}"
    text = ROCKER.replace("UNIT", "mm") + f"""
mechanism machine {{
    use arm = rocker(crank = {crank!r}) {placement}
    drive motor rotary at arm.O2 from ground to arm.A {{ speed 60 rpm }}
}}
"""
    r = compile_text(text)
    if any(d.is_error for d in r.diagnostics):  # a crank the four-bar cannot close with
        assert any(d.code == "M0405" for d in r.diagnostics)
        return
    m = model_of(r, "machine")
    pts = {p.name: np.array([p.x, p.y]) for p in m.points}
    assert np.linalg.norm(pts["arm.A"] - pts["arm.O2"]) == pytest.approx(crank)
    assert np.linalg.norm(pts["arm.O4"] - pts["arm.O2"]) == pytest.approx(60)
    assert pts["arm.O2"] == pytest.approx(np.array([dx, dy]), abs=1e-9)
    a, b, c = pts["arm.O2"], pts["arm.O4"], pts["arm.A"]
    turn = (b - a)[0] * (c - a)[1] - (b - a)[1] * (c - a)[0]
    assert (turn < 0) == mirror  # A is to the left of O2 -> O4 in the part's own sketch


# ---- diagnostics -------------------------------------------------------------------------------

def test_error_inside_a_part_points_to_both_places():
    here = ROOT / "tests" / "diagnostics" / "units" / "m0405_no_intersection_inside_part.mech"
    r = compile_file(here)
    d = next(d for d in r.diagnostics if d.code == "M0405")
    part_file = r.sources.get(d.span.file).path
    assert part_file.endswith("_parts/rocker.mech")
    use_labels = [lab for lab in d.secondary if r.sources.get(lab.span.file).path == str(here)]
    assert use_labels and "`first` uses `rocker`" in use_labels[0].message
    assert any(n.startswith("in part `rocker` (") and "used at" in n and n.endswith(":7:5")
               for n in d.notes)


def test_a_part_without_drive_is_not_an_error_and_does_not_run_alone(tmp_path, capsys):
    f = tmp_path / "p.mech"
    f.write_text("""
mechanism arm {
    ground O = (0, 0)
    joint  A = (10, 0)
    link crank = [O, A]
}
mechanism machine {
    use a = arm()
    drive motor rotary at a.O from ground to a.A { speed 60 rpm }
}
""")
    assert main(["check", str(f)]) == 0
    out = capsys.readouterr().out
    assert "`arm`: part used by `machine`: 1 degree of freedom" in out
    assert main(["run", str(f), "--mechanism", "arm", "-o", str(tmp_path / "x.npz")]) != 0
    assert "is a part used by `machine`" in capsys.readouterr().err
    assert not (tmp_path / "x.npz").exists()
    assert main(["run", str(f), "-o", str(tmp_path / "y.npz")]) == 0
    with np.load(tmp_path / "y.npz") as z:
        assert list(z["point_names"]) == ["a.O", "a.A"]


def test_two_stage_gear_train_ratio_is_the_product_of_the_stages():
    """Closed form: each external mesh turns the next wheel by -z_in/z_out; the compound
    (second pinion on the first gear's shaft) turns with the first gear."""
    m = ok(compile_file(EXAMPLES / "two_stage_gear_train.mech")).models[-1]
    res = positions(m, m.steps)
    assert res.valid.all()
    w = {n: res.wheel_angles[:, i] for i, n in enumerate(res.wheel_names)}
    theta = 2 * math.pi * res.times  # 60 rpm
    np.testing.assert_allclose(w["first.pinion"], theta, atol=1e-9)
    np.testing.assert_allclose(w["first.gear"], -theta * 12 / 36, atol=1e-9)
    np.testing.assert_allclose(w["second.pinion"], w["first.gear"], atol=1e-12)
    np.testing.assert_allclose(w["second.gear"], theta * (12 / 36) * (15 / 45), atol=1e-9)
    # the second stage is turned 90 deg: its output pivot is straight above the first's
    pts = {p.name: (p.x, p.y) for p in m.points}
    assert pts["second.C2"] == pytest.approx((48.0, 60.0))
    names = [b.name for b in m.bodies]
    assert names.count("first.shaft_out") == 1 and "second.shaft_in" not in names


def test_a_parts_wheel_on_a_body_already_there_folds_into_it():
    """A belt stage mounted on another stage's output pulley: the second stage's driving
    pulley (a wheel pivoting on its own, carrying a key point) lies on the first stage's driven
    pulley and becomes fixed to it, so the ratios multiply (closed form: r1/r2 per open belt)."""
    r = ok(compile_text("""
mechanism pulley_stage {
    ground O1 = (0, 0)
    ground O2 = O1 + (150, 0)
    joint  K  = O1 + (10, 0)
    joint  B  = O2 + (0, 36)
    wheel driver center O1 radius 15 carries [K]
    wheel driven center O2 radius 45 carries [B]
    belt  driver with driven open
}
mechanism two {
    use first  = pulley_stage()
    use second = pulley_stage(O1 = first.O2, K = first.B) rotate 90 deg
    drive motor rotary at first.O1 from ground to first.K { speed 90 rpm }
}
"""))
    m = model_of(r, "two")
    w = {x.name: x for x in m.wheels}
    assert not w["second.driver"].own_body
    assert w["second.driver"].body == w["first.driven"].body
    res = positions(m, 180)
    a = {n: res.wheel_angles[:, i] for i, n in enumerate(res.wheel_names)}
    theta = 1.5 * 2 * math.pi * res.times
    np.testing.assert_allclose(a["first.driven"], theta / 3, atol=1e-9)
    np.testing.assert_allclose(a["second.driven"], theta / 9, atol=1e-9)


# ---- found in review ---------------------------------------------------------------------------

ARM = """
mechanism arm {
    ground O = (0, 0)
    joint  A = (0, 10)
    link crank = [O, A]
}
"""


def test_a_bare_wheel_of_a_part_still_turns_on_its_center():
    """A wheel carrying nothing is a body of its center alone: it must not fold into the
    ground it pivots on (the same train written inline has 1 degree of freedom too)."""
    r = ok(compile_text("""
mechanism gp {
    ground O1 = (0, 0)
    ground O2 = (30, 0)
    joint  A = (0, 5)
    wheel p center O1 radius 10 carries [A]
    wheel g center O2 radius 20
    mesh p with g
}
mechanism outer {
    use a = gp()
    drive m1 rotary at a.O1 from ground to a.A { speed 60 rpm }
}"""))
    m = model_of(r, "outer")
    res = positions(m, 36)
    g = res.wheel_angles[:, res.wheel_names.index("a.g")]
    np.testing.assert_allclose(g, -2 * math.pi * res.times * 10 / 20, atol=1e-9)


def test_a_param_may_be_defined_from_a_parts_point():
    r = ok(compile_text(ARM + """
mechanism m {
    use b = arm()
    param h = b.A.y * 2
    ground G = (50, 0)
    joint  T = (50, h)
    link post = [G, T]
    drive d1 rotary at b.O from ground to b.A { speed 60 rpm }
    drive d2 rotary at G from ground to T { speed 60 rpm }
}"""))
    m = model_of(r, "m")
    assert next(p.y for p in m.points if p.name == "T") == pytest.approx(20.0)


def test_a_broken_part_fails_every_use_and_names_each():
    r = compile_text("""
mechanism arm {
    param L = 5
    ground O = (0, 0)
    joint  A = (0, 10)
    joint  B = intersect(circle(A, L), circle(O, 50), left)
    link crank = [O, A, B]
}
mechanism machine {
    use a = arm()
    use b = arm(L = 45) at (100, 0)
    use c = arm() at (200, 0)
    drive m rotary at b.O from ground to b.A { speed 60 rpm }
}""")
    assert not r.models
    (d,) = [d for d in r.diagnostics if d.code == "M0405"]
    used = [n for n in d.notes if n.startswith("in part `arm`")]
    assert len(used) == 2 and used[0].endswith(":10:5") and used[1].endswith(":12:5")


def test_a_design_does_not_reach_into_a_parts_file(tmp_path):
    (tmp_path / "lib.mech").write_text("""param k = 10 mm
mechanism arm {
    ground O = (0, 0)
    joint  A = polar(k, 90 deg)
    link crank = [O, A]
}
""")
    (tmp_path / "main.mech").write_text("""import "lib.mech"
mechanism m {
    param k = 25 mm
    use a = arm()
    ground O = (100, 0)
    joint  B = O + (k, 0)
    link l = [O, B]
    drive m1 rotary at a.O from ground to a.A { speed 60 rpm }
    drive m2 rotary at O from ground to B { speed 60 rpm }
}
""")
    import mechc

    r = mechc.load(tmp_path / "main.mech").simulate(params={"k": [30.0, 40.0]}, steps=4)
    A = r.P[:, 0, r.point_names.index("a.A")]
    B = r.P[:, 0, r.point_names.index("B")]
    np.testing.assert_allclose(A[:, 1], 10.0, atol=1e-9)  # the library's own k
    np.testing.assert_allclose(B[:, 0], [130.0, 140.0], atol=1e-9)  # the design's k


def test_a_param_set_by_a_use_ignores_its_default():
    """The default's value (and whether it lies in the range) does not matter once a use sets
    the param; the given value must lie in the range."""
    r = ok(compile_text("""
mechanism arm {
    param a = 10 mm
    param b = 2 * a in 0 mm .. 30 mm
    param c = 5 mm
    param d = 1 / c
    ground O = (0, 0)
    joint  A = (0, b)
    link crank = [O, A]
}
mechanism m {
    use u = arm(a = 20 mm, b = 25 mm)
    use v = arm(c = 0 mm, d = 1) at (100, 0)
    drive d1 rotary at u.O from ground to u.A { speed 60 rpm }
    drive d2 rotary at v.O from ground to v.A { speed 60 rpm }
}"""))
    m = model_of(r, "m")
    assert next(p.y for p in m.points if p.name == "u.A") == pytest.approx(25.0)


def test_two_unrelated_cranks_are_not_one_drive_twice():
    r = compile_text("""
mechanism m {
    ground O = (0, 0)
    ground G = (120, 10)
    joint  A = (0, 10)
    joint  C = (120, 20)
    link a = [O, A]
    link c = [G, C]
    drive d1 rotary at O from ground to A { speed 60 rpm }
    drive d2 rotary at G from ground to C { speed 60 rpm }
}""")
    assert r.ok


def test_two_points_of_a_part_cannot_share_one_outer_point():
    r = compile_text("""
mechanism arm {
    ground O = (0, 0)
    joint  A = (0, 10)
    joint  B = (10, 10)
    link crank = [O, A, B]
}
mechanism m {
    ground G = (0, 0)
    joint  H = (0, 10)
    use a = arm(O = G, A = H, B = H)
    link l = [G, H]
    drive d rotary at G from ground to H { speed 60 rpm }
}""")
    (d,) = [d for d in r.diagnostics if d.code == "M0216"]
    assert "`A` and `B` of part `arm` are both bound to `H`" in d.message


def test_a_use_may_have_its_parts_name():
    r = ok(compile_text(ARM + """
mechanism m {
    use arm = arm()
    drive d rotary at arm.O from ground to arm.A { speed 60 rpm }
}"""))
    assert [p.name for p in model_of(r, "m").points] == ["arm.O", "arm.A"]


def test_a_library_of_parts_checks_with_the_machines_using_it(tmp_path, capsys):
    """`mechc check DIR` reads every file first: a part without drive in one file, used by a
    machine in another, is a part; checked alone it is under-actuated, with a note why."""
    (tmp_path / "legs.mech").write_text(ARM)
    (tmp_path / "machine.mech").write_text("""import "legs.mech"
mechanism machine {
    use a = arm()
    drive d rotary at a.O from ground to a.A { speed 60 rpm }
}
""")
    assert main(["check", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "`arm`: part used by `machine` (" in out and "machine.mech)" in out
    assert main(["check", str(tmp_path / "legs.mech")]) == 1
    err = capsys.readouterr().err
    assert "error[M0301]" in err and "check `arm` together with a file that uses it" in err


def test_a_plain_vector_given_to_a_vector_param_of_another_kind_is_reported():
    """Regression (found by mypy): a bare vector given to a part's vector param that is not a
    length (a time here) crashed the resolver while it wrote the help; it is M0402."""
    part = """
mechanism part {
    param off = (1, 2) * 1 s
    ground O = (0, 0)
    joint  A = (10, 0)
    link l = [O, A]
}
mechanism m {
    use p = part(off = GIVEN)
    drive d rotary at p.O from ground to p.A { speed 60 rpm }
}"""
    r = compile_text(part.replace("GIVEN", "(1, 2)"))
    (d,) = [d for d in r.diagnostics if d.is_error]
    assert d.code == "M0402"
    assert d.message == "`off` is a time, but the use gives a plain vector"
    assert d.help == "write its unit, as in `off = (1, 2) * 1 s`"
    ok(compile_text(part.replace("GIVEN", "(1, 2) * 1 s")))
