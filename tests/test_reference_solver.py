"""The reference solver (tests/reference_solver.py) against closed forms written here.

Nothing here uses mechc's runtime: the Models come from the compiler, the expected motions are
solved by hand (circle–circle intersections, the slider-crank formula, gear ratios, Willis).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from reference_solver import ReferenceModelError, _System, solve_reference

from mechc.compiler import compile_file, compile_text

SPEC_EXAMPLES = Path("/work/shared/spec/examples")
TOL = 1e-9
TAU = 2 * math.pi


def model_of(text: str):
    r = compile_text(text)
    assert r.ok, [d.message for d in r.diagnostics]
    (m,) = r.models
    return m


def circles(c1, r1, c2, r2, left=True):
    """Intersection of circle(c1, r1) and circle(c2, r2), rows of c1/c2 one per sample; `left`
    of the directed line c1→c2 (as `intersect(..., left)`). NaN where they miss."""
    c1 = np.broadcast_to(np.asarray(c1, float), np.broadcast_shapes(np.shape(c1), np.shape(c2)))
    c2 = np.broadcast_to(np.asarray(c2, float), c1.shape)
    r1 = np.asarray(r1, float)[..., None] if np.ndim(r1) else r1
    r2 = np.asarray(r2, float)[..., None] if np.ndim(r2) else r2
    d = c2 - c1
    D = np.hypot(d[..., 0], d[..., 1])[..., None]
    u = d / D
    n = np.stack([-u[..., 1], u[..., 0]], axis=-1)
    a = (r1 ** 2 - r2 ** 2 + D ** 2) / (2 * D)
    with np.errstate(invalid="ignore"):
        h = np.sqrt(r1 ** 2 - a ** 2)
    return c1 + a * u + (h if left else -h) * n


def polar(r, a):
    a = np.asarray(a, float)
    return np.stack([r * np.cos(a), r * np.sin(a)], axis=-1)


def rotate(v, a):
    v = np.asarray(v, float)
    c, s = np.cos(a), np.sin(a)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], axis=-1)


def direction(v):
    return np.unwrap(np.arctan2(v[..., 1], v[..., 0]))


def assert_close(actual, expected, tol=TOL):
    actual, expected = np.asarray(actual), np.asarray(expected)
    assert actual.shape == expected.shape
    err = np.max(np.abs(actual - expected))
    assert err <= tol, f"max error {err:.3e} > {tol:.0e}"


# ---------------------------------------------------------------------------------------------

FOURBAR = """
mechanism fourbar {
    ground O2 = (0, 0)
    ground O4 = (60, 0)
    joint  A  = (0, 20)
    joint  B  = intersect(circle(A, 70), circle(O4, 50), left)
    point  P  = intersect(circle(A, 30), circle(B, 45), left)
    link crank   = [O2, A]
    link coupler = [A, B, P]
    link rocker  = [O4, B]
    drive motor rotary at O2 from ground to A { speed 60 rpm }
}
"""


def fourbar_closed_form(t):
    th = math.pi / 2 + TAU * t
    A = polar(20.0, th)
    B = circles(A, 70.0, [60.0, 0.0], 50.0, left=True)
    P = circles(A, 30.0, B, 45.0, left=True)
    return A, B, P


@pytest.fixture(scope="module")
def fourbar():
    return model_of(FOURBAR)


def test_fourbar_crank_rocker_full_turn(fourbar):
    m = fourbar
    t = np.arange(360) / 360.0
    res = solve_reference(m, t)
    assert res["valid"].all()
    A, B, P = fourbar_closed_form(t)
    ix = m.point_index
    assert_close(res["P"][:, ix("O2")], np.zeros((360, 2)))
    assert_close(res["P"][:, ix("O4")], np.tile([60.0, 0.0], (360, 1)))
    assert_close(res["P"][:, ix("A")], A)
    assert_close(res["P"][:, ix("B")], B)
    assert_close(res["P"][:, ix("P")], P)
    # Orientations: unwrapped, 0 in the sketch.
    names = [b.name for b in m.bodies]
    th = res["theta"]
    assert_close(th[:, 0], np.zeros(360))
    assert_close(th[:, names.index("crank")], TAU * t)
    coupler = direction(B - A)
    rocker = direction(B - [60.0, 0.0])
    assert_close(th[:, names.index("coupler")], coupler - coupler[0])
    assert_close(th[:, names.index("rocker")], rocker - rocker[0])
    assert res["residual"].max() <= 1e-9 * res["size"]


def test_fourbar_starts_far_from_the_sketch_and_keeps_the_branch(fourbar):
    # The first sample is half a turn from the sketch, and samples are 45° apart: continuation
    # in sub-steps must keep the left branch and the unwrapped angle.
    t = 0.5 + np.arange(17) / 8.0
    res = solve_reference(fourbar, t)
    assert res["valid"].all()
    _A, B, P = fourbar_closed_form(t)
    assert_close(res["P"][:, fourbar.point_index("B")], B)
    assert_close(res["P"][:, fourbar.point_index("P")], P)
    assert_close(res["theta"][:, 1], TAU * t)


def test_inline_slider_crank():
    m = compile_file(SPEC_EXAMPLES / "slider_crank.mech").models[0]
    r, l = 20.0, 70.0
    t = np.arange(360) / 360.0
    res = solve_reference(m, t)
    assert res["valid"].all()
    th = math.pi / 2 + TAU * t
    x = r * np.cos(th) + np.sqrt(l ** 2 - r ** 2 * np.sin(th) ** 2)
    assert_close(res["P"][:, m.point_index("C")], np.stack([x, np.zeros_like(x)], axis=-1))
    assert_close(res["P"][:, m.point_index("A")], polar(r, th))


def test_slider_crank_driven_by_the_slider():
    # A linear drive on a slot: the piston is pushed, the crank follows (upper branch).
    m = model_of("""
    mechanism s {
        param r = 20 mm
        param l = 70 mm
        ground O = (0, 0); ground R1 = (-200, 0); ground R2 = (200, 0)
        joint A = polar(r, 90 deg)
        joint C = intersect(circle(A, l), line(R1, R2), near (100, 0))
        link crank = [O, A]; link rod = [A, C]
        slot rail on ground from R1 to R2 carries C
        drive push linear on rail { offset = initial + 15 mm * sin(360 deg/s * t) }
    }""")
    t = np.arange(100) / 100.0
    res = solve_reference(m, t)
    assert res["valid"].all()
    x = math.sqrt(70.0 ** 2 - 20.0 ** 2) + 15.0 * np.sin(TAU * t)
    C = np.stack([x, np.zeros_like(x)], axis=-1)
    assert_close(res["P"][:, m.point_index("C")], C)
    assert_close(res["P"][:, m.point_index("A")], circles([0.0, 0.0], 20.0, C, 70.0, left=True))
    assert_close(res["drives"][:, 0], 200.0 + x)


def test_linear_drive_between_two_pins():
    m = model_of("""
    mechanism c {
        ground O = (0, 0); ground G = (40, 0); joint A = (0, 30)
        link arm = [O, A]
        drive push linear between G and A { length = initial + 10 mm * sin(360 deg/s * t) }
    }""")
    t = np.arange(60) / 60.0
    res = solve_reference(m, t)
    assert res["valid"].all()
    L = 50.0 + 10.0 * np.sin(TAU * t)
    A = circles([0.0, 0.0], 30.0, np.tile([40.0, 0.0], (60, 1)), L, left=True)
    assert_close(res["P"][:, m.point_index("A")], A)


def test_relative_rotary_drive():
    # The elbow drive's reference body is the upper arm, not ground.
    m = model_of("""
    mechanism arm {
        ground O = (0, 0); joint A = (30, 0); point B = (30, 20)
        link upper = [O, A]; link lower = [A, B]
        drive shoulder rotary at O from ground to A { angle = 30 deg * sin(360 deg/s * t) }
        drive elbow rotary at A from O to B { angle = initial + 720 deg/s * t }
    }""")
    t = np.arange(200) / 100.0
    res = solve_reference(m, t)
    assert res["valid"].all()
    alpha = math.radians(30) * np.sin(TAU * t)
    beta = -math.pi / 2 + 2 * TAU * t  # the sketched elbow angle is −90°
    A = polar(30.0, alpha)
    B = A + polar(20.0, alpha + math.pi + beta)
    assert_close(res["P"][:, m.point_index("A")], A)
    assert_close(res["P"][:, m.point_index("B")], B)
    assert_close(res["theta"][:, 1], alpha)
    assert_close(res["theta"][:, 2], alpha + 2 * TAU * t)  # four turns, unwrapped


def test_scotch_yoke_prismatic():
    m = compile_file(SPEC_EXAMPLES / "scotch_yoke.mech").models[0]
    t = np.arange(120) / 120.0
    res = solve_reference(m, t)
    assert res["valid"].all()
    th = math.pi / 2 + TAU * t
    dx = 20.0 * np.cos(th)
    zero = np.zeros_like(dx)
    ix = m.point_index
    assert_close(res["P"][:, ix("A")], polar(20.0, th))
    assert_close(res["P"][:, ix("Y")], np.stack([10.0 + dx, zero + 40.0], axis=-1))
    assert_close(res["P"][:, ix("S1")], np.stack([dx, zero - 30.0], axis=-1))
    assert_close(res["P"][:, ix("S2")], np.stack([dx, zero + 30.0], axis=-1))
    yoke = [b.name for b in m.bodies].index("yoke")
    assert_close(res["theta"][:, yoke], zero)


# --- rolling pairs ---------------------------------------------------------------------------

PAIRS = {
    # name: (declarations of g1 and g2 with centres O1=(0,0) and O2=(d,0), pair, θ2/θ1)
    "external mesh": ("radius 20", "teeth 30 module 2", 50.0, "mesh g1 with g2 external",
                      -20.0 / 30.0),
    "internal mesh": ("radius 30", "radius 10", 20.0, "mesh g1 with g2 internal", 3.0),
    "open belt": ("radius 20", "radius 40", 100.0, "belt g1 with g2 open", 0.5),
    "crossed belt": ("radius 20", "radius 40", 100.0, "belt g1 with g2 crossed", -0.5),
}


@pytest.mark.parametrize("case", list(PAIRS))
def test_fixed_axle_pairs_over_several_turns(case):
    w1, w2, d, pair, ratio = PAIRS[case]
    m = model_of(f"""
    mechanism pair {{
        ground O1 = (0, 0); ground O2 = ({d}, 0)
        joint A = (0, 7); point B = ({d}, 5)
        wheel g1 center O1 {w1} carries [A]
        wheel g2 center O2 {w2} carries [B]
        {pair}
        drive d rotary at O1 from ground to A {{ speed 60 rpm }}
    }}""")
    t = np.arange(3 * 90) / 90.0  # three turns of g1
    res = solve_reference(m, t, wheel_angles=True)
    assert res["valid"].all()
    th1 = TAU * t
    th2 = ratio * th1
    names = [w.name for w in m.wheels]
    assert_close(res["wheel_angles"][:, names.index("g1")], th1)
    assert_close(res["wheel_angles"][:, names.index("g2")], th2)
    assert_close(res["P"][:, m.point_index("A")], rotate([0.0, 7.0], th1))
    assert_close(res["P"][:, m.point_index("B")], [d, 0.0] + rotate([0.0, 5.0], th2))


PLANETARY = """
mechanism planetary {
    ground O = (0, 0)
    joint  A = (30, 0)
    point  M = (30, 10)
    link  arm = [O, A]
    wheel sun    center O radius 20 on ground
    wheel planet center A radius 10 carries [M]
    mesh  sun with planet external
    drive spin rotary at O from ground to A { speed 30 rpm }
}
"""


def test_planet_around_a_fixed_sun_willis():
    m = model_of(PLANETARY)
    t = np.arange(4 * 90) / 90.0  # arm: two turns
    res = solve_reference(m, t, wheel_angles=True)
    assert res["valid"].all()
    arm = math.pi * t
    planet = (1 + 20.0 / 10.0) * arm
    names = [w.name for w in m.wheels]
    assert_close(res["wheel_angles"][:, names.index("planet")], planet)
    assert_close(res["wheel_angles"][:, names.index("sun")], np.zeros_like(t))
    A = polar(30.0, arm)
    assert_close(res["P"][:, m.point_index("A")], A)
    assert_close(res["P"][:, m.point_index("M")], A + rotate([0.0, 10.0], planet))


def test_differential_with_driven_sun_and_arm():
    # Willis with both inputs: r_s(θ_s − α) + r_p(θ_p − α) = 0.
    m = model_of("""
    mechanism diff {
        ground O = (0, 0)
        joint  A = (30, 0)
        joint  S = (0, 12)
        point  M = (30, 10)
        link  arm = [O, A]
        wheel sun    center O radius 20 carries [S]
        wheel planet center A radius 10 carries [M]
        mesh  sun with planet
        drive spin rotary at O from ground to A { speed 30 rpm }
        drive sunny rotary at O from ground to S { angle = initial - 45 deg/s * t }
    }""")
    t = np.arange(200) / 50.0
    res = solve_reference(m, t, wheel_angles=True)
    assert res["valid"].all()
    alpha = math.pi * t
    sun = -math.radians(45) * t
    planet = alpha - 2.0 * (sun - alpha)
    names = [w.name for w in m.wheels]
    assert_close(res["wheel_angles"][:, names.index("sun")], sun)
    assert_close(res["wheel_angles"][:, names.index("planet")], planet)
    A = polar(30.0, alpha)
    assert_close(res["P"][:, m.point_index("M")], A + rotate([0.0, 10.0], planet))
    assert_close(res["P"][:, m.point_index("S")], rotate([0.0, 12.0], sun))


# --- assembly failure ------------------------------------------------------------------------

def test_lockup_is_invalid_past_the_dead_point():
    m = compile_file(SPEC_EXAMPLES / "bad" / "lockup.mech").models[0]
    # crank 40 at O2 = (0, 0), coupler 45, rocker 30 at O4 = (60, 0), starting at 90°.
    # |A − O4|² = 40² + 60² − 2·40·60·cos θ must stay ≤ (45 + 30)²: cos θ ≥ −425/4800.
    th_dead = math.acos(-425.0 / 4800.0)
    t = np.arange(360) / 360.0
    res = solve_reference(m, t)
    th = math.pi / 2 + TAU * t
    feasible = np.cos(th) >= -425.0 / 4800.0
    assert res["valid"].tolist() == feasible.tolist()
    first_bad = int(np.argmin(res["valid"]))
    assert th[first_bad - 1] < th_dead < th[first_bad]
    assert np.isnan(res["P"][~res["valid"]]).all()
    assert np.isnan(res["theta"][~res["valid"]]).all()
    # Up to the dead point the sketched (left) branch is followed exactly.
    before = th < th_dead
    A = polar(40.0, th)
    B = circles(A, 45.0, [60.0, 0.0], 30.0, left=True)
    assert_close(res["P"][before][:, m.point_index("B")], B[before], 1e-8)
    # Where the crank is back in range, the samples assemble again (on either branch).
    again = feasible & ~before
    assert again.any()
    P = res["P"][again]
    ix = m.point_index
    assert_close(P[:, ix("A")], A[again])
    assert_close(np.hypot(*(P[:, ix("B")] - P[:, ix("A")]).T), np.full(again.sum(), 45.0))
    assert_close(np.hypot(*(P[:, ix("B")] - [60.0, 0.0]).T), np.full(again.sum(), 30.0))


def test_lockup_close_to_the_dead_point():
    m = compile_file(SPEC_EXAMPLES / "bad" / "lockup.mech").models[0]
    th_dead = math.acos(-425.0 / 4800.0)
    offsets = np.array([-1e-2, -1e-3, -1e-4, 1e-4, 1e-3, 1e-2])
    t = (th_dead + offsets - math.pi / 2) / TAU
    res = solve_reference(m, t)
    assert res["valid"].tolist() == (offsets < 0).tolist()


# --- internals -------------------------------------------------------------------------------

def test_jacobian_matches_finite_differences():
    # One mechanism with every kind of equation: joints, slot, prismatic, rotary and linear
    # drives, a mesh with a moving centre line and a belt.
    m = model_of("""
    mechanism all {
        ground O  = (0, 0); ground G1 = (-100, 40); ground G2 = (100, 40)
        joint  A  = (0, 20); joint Y = (10, 40); joint S1 = (0, -30); joint S2 = (0, 30)
        joint  Q  = (30, 0); point M = (30, 10)
        link crank = [O, A, Q]
        link yoke  = [Y, S1, S2]
        prismatic guide on ground from G1 to G2 carries yoke at Y
        slot  groove on yoke from S1 to S2 carries A
        wheel sun    center O radius 20 on ground
        wheel planet center Q radius 10 carries [M]
        mesh  sun with planet external
        ground H = (60, 0); joint Z = (60, 50)
        link rocker = [H, Z]
        wheel p2 center Z radius 5
        belt planet with p2 crossed
        drive motor rotary at O from ground to A { speed 60 rpm }
    }""")
    sysm = _System(m)
    rng = np.random.default_rng(1)
    q = rng.normal(scale=0.3, size=sysm.nvar)
    targets = [d.law(0.3) for d in m.drives]
    phi = [p["phi0"] for p in sysm.pairs]
    _r, J = sysm.residual(q, targets, phi)
    h = 1e-6
    num = np.empty_like(J)
    for i in range(sysm.nvar):
        dq = np.zeros(sysm.nvar)
        dq[i] = h
        num[:, i] = (sysm.residual(q + dq, targets, phi)[0]
                     - sysm.residual(q - dq, targets, phi)[0]) / (2 * h)
    assert np.max(np.abs(num - J)) < 1e-6 * max(1.0, np.max(np.abs(J)))
    res = solve_reference(m, np.arange(20) / 20.0, wheel_angles=True)
    assert res["valid"].all()


def test_inconsistent_initial_is_refused(fourbar):
    from dataclasses import replace

    d = fourbar.drives[0]
    bad = replace(fourbar, drives=(replace(d, law=replace(d.law, initial=d.law.initial + 0.5)),))
    with pytest.raises(ReferenceModelError):
        solve_reference(bad, [0.0])
