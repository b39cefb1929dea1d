"""Sketch constructions: `intersect`, `near`, `rotate`, `dist`, `.x`/`.y`, references, cycles.

Reference coordinates are computed here with formulas independent of mechc's (law of
cosines and polar angles for two circles, a quadratic in the line parameter for a circle and a
line, Cramer's rule for two lines).
"""

from __future__ import annotations

import math
import re

import pytest

from mechc.compiler import compile_text
from mechc.compiler.render import render_text

# ---- helpers -----------------------------------------------------------------------------------

def mech(body: str, unit: str | None = None) -> str:
    head = f"    units {unit}\n" if unit else ""
    return f"mechanism m {{\n{head}{body}\n}}\n"


def one_point(expr: str, *, grounds: str = "", unit: str | None = None,
              params: str = "") -> str:
    """Ground O (plus extra ground points), and joint A = expr on a driven crank [O, A]."""
    return mech(f"""{params}
    ground O = (0, 0)
{grounds}
    joint A = {expr}
    link crank = [O, A]
    drive d rotary at O from ground to A {{ speed 60 rpm }}""", unit)


def compile_ok(src: str):
    r = compile_text(src)
    errs = [d for d in r.diagnostics if d.is_error]
    assert not errs, render_text(errs, r.sources)
    return r


def errors_of(src: str, code: str):
    r = compile_text(src)
    errs = [d for d in r.diagnostics if d.is_error]
    found = [d for d in errs if d.code == code]
    assert found, f"expected {code}, got:\n" + render_text(errs, r.sources)
    return r, found[0]


def xy(r, name: str) -> tuple[float, float]:
    m = r.models[-1]
    p = m.points[m.point_index(name)]
    return p.x, p.y


def span_text(r, span) -> str:
    return r.sources[span.file].text[span.start:span.end]


def number_before(text: str, suffix: str) -> float:
    """The number written right before `suffix` in `text` (e.g. `cm apart`)."""
    m = re.search(r"([0-9]+(?:\.[0-9]+)?(?:e[-+]?[0-9]+)?) " + re.escape(suffix), text)
    assert m is not None, f"no number before {suffix!r} in {text!r}"
    return float(m.group(1))


def circle_circle_reference(c1, r1, c2, r2):
    """(left, right) of the directed line c1 -> c2, by the law of cosines."""
    dx, dy = c2[0] - c1[0], c2[1] - c1[1]
    d = math.hypot(dx, dy)
    alpha = math.acos((r1 ** 2 + d ** 2 - r2 ** 2) / (2 * r1 * d))  # angle at c1
    phi = math.atan2(dy, dx)
    left = (c1[0] + r1 * math.cos(phi + alpha), c1[1] + r1 * math.sin(phi + alpha))
    right = (c1[0] + r1 * math.cos(phi - alpha), c1[1] + r1 * math.sin(phi - alpha))
    return left, right


def circle_line_reference(c, r, p, q):
    """Both solutions of |p + s (q - p) - c| = r, from the quadratic in s."""
    ux, uy = q[0] - p[0], q[1] - p[1]
    wx, wy = p[0] - c[0], p[1] - c[1]
    a = ux * ux + uy * uy
    b = 2 * (ux * wx + uy * wy)
    cc = wx * wx + wy * wy - r * r
    disc = math.sqrt(b * b - 4 * a * cc)
    return [(p[0] + s * ux, p[1] + s * uy) for s in ((-b - disc) / (2 * a), (-b + disc) / (2 * a))]


C1, R1, C2, R2 = (10.0, 20.0), 50.0, (70.0, 45.0), 40.0
CC_GROUNDS = "    ground C1 = (10, 20)\n    ground C2 = (70, 45)"


# ---- circle-circle -----------------------------------------------------------------------------

def test_circle_circle_left():
    r = compile_ok(one_point("intersect(circle(C1, 50), circle(C2, 40), left)",
                             grounds=CC_GROUNDS))
    left, _ = circle_circle_reference(C1, R1, C2, R2)
    assert xy(r, "A") == pytest.approx(left, rel=1e-12, abs=1e-9)


def test_circle_circle_right():
    r = compile_ok(one_point("intersect(circle(C1, 50), circle(C2, 40), right)",
                             grounds=CC_GROUNDS))
    _, right = circle_circle_reference(C1, R1, C2, R2)
    assert xy(r, "A") == pytest.approx(right, rel=1e-12, abs=1e-9)


def test_left_is_on_the_left_of_the_directed_line_between_centres():
    r = compile_ok(one_point("intersect(circle(C1, 50), circle(C2, 40), left)",
                             grounds=CC_GROUNDS))
    x, y = xy(r, "A")
    # the cross product of C1->C2 and C1->A is positive for a point on the left
    cross = (C2[0] - C1[0]) * (y - C1[1]) - (C2[1] - C1[1]) * (x - C1[0])
    assert cross > 0
    # and it lies on both circles
    assert math.hypot(x - C1[0], y - C1[1]) == pytest.approx(R1)
    assert math.hypot(x - C2[0], y - C2[1]) == pytest.approx(R2)


def test_swapping_the_circles_swaps_left_and_right():
    a = compile_ok(one_point("intersect(circle(C1, 50), circle(C2, 40), left)",
                             grounds=CC_GROUNDS))
    b = compile_ok(one_point("intersect(circle(C2, 40), circle(C1, 50), right)",
                             grounds=CC_GROUNDS))
    assert xy(a, "A") == pytest.approx(xy(b, "A"))


def test_the_spec_fourbar_coupler_point():
    # README four-bar: A = (0, 20), O4 = (60, 0), B on |AB| = 70, |O4 B| = 50, left of A->O4
    r = compile_ok(mech("""
    ground O2 = (0, 0)
    ground O4 = (60, 0)
    joint  A  = (0, 20)
    joint  B  = intersect(circle(A, 70), circle(O4, 50), left)
    link crank = [O2, A]; link coupler = [A, B]; link rocker = [O4, B]
    drive motor rotary at O2 from ground to A { speed 60 rpm }"""))
    left, _ = circle_circle_reference((0.0, 20.0), 70.0, (60.0, 0.0), 50.0)
    assert xy(r, "B") == pytest.approx(left, rel=1e-12)


@pytest.mark.parametrize("near, which", [("(0, 100)", 0), ("(100, -20)", 1)])
def test_circle_circle_near(near, which):
    r = compile_ok(one_point(f"intersect(circle(C1, 50), circle(C2, 40), near {near})",
                             grounds=CC_GROUNDS))
    sols = circle_circle_reference(C1, R1, C2, R2)
    nx, ny = eval(near)  # a literal pair written above
    dists = [math.hypot(s[0] - nx, s[1] - ny) for s in sols]
    assert dists.index(min(dists)) == which  # the test itself is what it claims
    assert xy(r, "A") == pytest.approx(sols[which], rel=1e-12)


def test_circle_circle_with_params_and_units():
    r = compile_ok(one_point("intersect(circle(C1, ra), circle(C2, 4 cm), left)",
                             grounds=CC_GROUNDS, params="    param ra = 5 cm"))
    left, _ = circle_circle_reference(C1, R1, C2, R2)
    assert xy(r, "A") == pytest.approx(left, rel=1e-12)


@pytest.mark.parametrize("c1, r1, c2, r2, touch", [
    ((0, 0), 5, (10, 0), 5, (5, 0)),  # external
    ((0, 0), 15, (10, 0), 5, (15, 0)),  # internal
    ((1, 2), 2, (1 + 6 * 0.6, 2 + 6 * 0.8), 4, (1 + 2 * 0.6, 2 + 2 * 0.8)),  # slanted, inexact
    ((0, 0), 0.1, (0.3, 0), 0.2, (0.1, 0)),  # 0.1 + 0.2 != 0.3 in floating point
])
def test_tangent_circles_meet_in_one_point(c1, r1, c2, r2, touch):
    expr = (f"intersect(circle(({c1[0]}, {c1[1]}), {r1}), circle(({c2[0]}, {c2[1]}), {r2}), "
            "left)")
    r = compile_ok(one_point(expr))
    assert xy(r, "A") == pytest.approx(touch, abs=1e-6)


# ---- circle-line and line-line -----------------------------------------------------------------

@pytest.mark.parametrize("near, which", [("(100, 0)", 1), ("(-100, 0)", 0)])
def test_circle_line_near(near, which):
    r = compile_ok(one_point(f"intersect(circle(C1, 30), line((0, 0), (100, 0)), near {near})",
                             grounds=CC_GROUNDS))
    # on the x axis: (x - 10)^2 + 20^2 = 30^2, x = 10 -/+ sqrt(500)
    xs = [10 - math.sqrt(500), 10 + math.sqrt(500)]
    assert xy(r, "A") == pytest.approx((xs[which], 0.0), abs=1e-9)


def test_circle_line_slanted():
    c, rad, p, q = (40.0, 60.0), 45.0, (0.0, 0.0), (100.0, 50.0)
    expr = "intersect(circle((40, 60), 45), line((0, 0), (100, 50)), near (0, 0))"
    r = compile_ok(one_point(expr))
    sols = circle_line_reference(c, rad, p, q)
    best = min(sols, key=lambda s: math.hypot(*s))
    assert xy(r, "A") == pytest.approx(best, rel=1e-12)


def test_line_then_circle_order_does_not_matter():
    a = compile_ok(one_point("intersect(line((0, 0), (100, 50)), circle((40, 60), 45), "
                             "near (100, 100))"))
    sols = circle_line_reference((40.0, 60.0), 45.0, (0.0, 0.0), (100.0, 50.0))
    best = min(sols, key=lambda s: math.hypot(s[0] - 100, s[1] - 100))
    assert xy(a, "A") == pytest.approx(best, rel=1e-12)


def test_circle_tangent_to_a_line():
    r = compile_ok(one_point("intersect(circle(O, 10), line((-5, 10), (5, 10)), near (0, 0))"))
    assert xy(r, "A") == pytest.approx((0.0, 10.0), abs=1e-6)


def test_line_line():
    r = compile_ok(one_point("intersect(line(C1, C2), line((0, 0), (100, 0)))",
                             grounds=CC_GROUNDS))
    # C1 + s (C2 - C1) on y = 0: 20 + 25 s = 0, s = -0.8, x = 10 - 48 = -38
    assert xy(r, "A") == pytest.approx((-38.0, 0.0), abs=1e-9)


def test_line_line_slanted_by_cramers_rule():
    p1, q1, p2, q2 = (1.0, 2.0), (7.0, 5.0), (0.0, 9.0), (8.0, 1.0)
    r = compile_ok(one_point("intersect(line((1, 2), (7, 5)), line((0, 9), (8, 1)))"))
    # solve p1 + s d1 = p2 + u d2
    d1 = (q1[0] - p1[0], q1[1] - p1[1])
    d2 = (q2[0] - p2[0], q2[1] - p2[1])
    det = d1[0] * (-d2[1]) - (-d2[0]) * d1[1]
    bx, by = p2[0] - p1[0], p2[1] - p1[1]
    s = (bx * (-d2[1]) - (-d2[0]) * by) / det
    assert xy(r, "A") == pytest.approx((p1[0] + s * d1[0], p1[1] + s * d1[1]), rel=1e-12)


# ---- no solution, degenerate, bad picks ----------------------------------------------------------

def test_circles_too_far_apart_say_how_far_and_by_how_much():
    src = one_point("intersect(circle(O, 3), circle((10, 10), 4), left)", unit="cm")
    r, d = errors_of(src, "M0405")
    text = " ".join(d.notes)
    dist = math.sqrt(10 ** 2 + 10 ** 2)
    assert "`O`" in text and "`(10, 10)`" in text  # names both circles as written
    assert number_before(text, "cm apart") == pytest.approx(dist, rel=1e-5)
    assert float(re.search(r"miss by ([0-9.]+) cm", text).group(1)) == \
        pytest.approx(dist - 7, rel=1e-5)
    assert span_text(r, d.span).startswith("intersect(")


def test_circle_inside_the_other_says_how_far_and_by_how_much():
    src = one_point("intersect(circle(O, 30), circle((10, 10), 5), left)")
    _r, d = errors_of(src, "M0405")
    text = " ".join(d.notes)
    dist = math.sqrt(200)
    assert number_before(text, "mm apart") == pytest.approx(dist, rel=1e-5)
    assert float(re.search(r"miss by ([0-9.]+) mm", text).group(1)) == \
        pytest.approx(25 - dist, rel=1e-5)


def test_circle_and_line_that_miss():
    src = one_point("intersect(circle((0, 20), 10), line((0, 0), (100, 0)), near (0, 0))")
    _r, d = errors_of(src, "M0405")
    text = " ".join(d.notes)
    # the line y = 0 passes 20 from the centre (0, 20): it misses the radius 10 by 10
    assert float(re.search(r"passes ([0-9.]+) mm", text).group(1)) == pytest.approx(20.0)
    assert float(re.search(r"misses the circle by ([0-9.]+) mm", text).group(1)) == \
        pytest.approx(10.0)


def test_concentric_circles_of_different_radii_never_meet():
    errors_of(one_point("intersect(circle((5, 5), 10), circle((5, 5), 20), left)"), "M0405")


def test_parallel_lines_never_meet():
    errors_of(one_point("intersect(line((0, 0), (1, 0)), line((0, 1), (1, 1)))"), "M0405")


def test_coincident_circles():
    _r, d = errors_of(one_point("intersect(circle(C1, 10), circle(C1, 10), left)",
                               grounds=CC_GROUNDS), "M0412")
    assert "same circle" in d.message


def test_coincident_lines():
    errors_of(one_point("intersect(line((0, 0), (1, 1)), line((2, 2), (3, 3)))"), "M0412")


def test_line_through_one_point_twice():
    errors_of(one_point("intersect(circle(O, 10), line((1, 1), (1, 1)), near (0, 0))"),
              "M0412")


def test_circle_circle_without_a_pick():
    _r, d = errors_of(one_point("intersect(circle(C1, 50), circle(C2, 40))",
                               grounds=CC_GROUNDS), "M0411")
    assert "left" in (d.help or "") and "right" in (d.help or "")


def test_circle_line_without_a_pick():
    errors_of(one_point("intersect(circle(C1, 30), line((0, 0), (100, 0)))",
                        grounds=CC_GROUNDS), "M0411")


def test_circle_line_with_left_is_a_bad_pick():
    r, d = errors_of(one_point("intersect(circle(C1, 30), line((0, 0), (100, 0)), left)",
                               grounds=CC_GROUNDS), "M0411")
    assert span_text(r, d.span) == "left"
    assert "near" in d.message


def test_intersect_of_a_point_is_not_a_shape():
    errors_of(one_point("intersect(O, circle((10, 10), 4), left)"), "M0411")


def test_circle_needs_a_positive_radius():
    errors_of(one_point("intersect(circle(O, 0), circle((10, 0), 4), left)"), "M0404")


# ---- rotate, dist, .x/.y -----------------------------------------------------------------------

def test_rotate():
    r = compile_ok(mech("""
    ground O = (0, 0)
    point  P = (3, 4)
    joint  A = rotate((10, 0), 30 deg)
    joint  B = rotate(P, 90 deg)
    joint  C = rotate(P, -0.5 rev)
    link body = [O, A, B, C, P]
    drive d rotary at O from ground to A { speed 60 rpm }"""))
    assert xy(r, "A") == pytest.approx((10 * math.sqrt(3) / 2, 5.0))
    assert xy(r, "B") == pytest.approx((-4.0, 3.0))
    assert xy(r, "C") == pytest.approx((-3.0, -4.0))


def test_dist_and_components():
    r = compile_ok(mech("""
    param half = dist(O, A) / 2
    ground O = (0, 0)
    joint  A = (30, 40)
    joint  B = polar(half, 0 deg) + (A.y, -A.x)
    joint  C = (dist(A, B), O.y + A.x)
    link body = [O, A, B, C]
    drive d rotary at O from ground to A { speed 60 rpm }"""))
    # |OA| = 50, half = 25; B = (25 + 40, -30)
    assert xy(r, "B") == pytest.approx((65.0, -30.0))
    assert xy(r, "C") == pytest.approx((math.hypot(65 - 30, -30 - 40), 30.0))
    assert r.models[0].params[0].value == pytest.approx(25.0)


def test_vector_arithmetic():
    r = compile_ok(one_point("(1, 2) * 3 + 2 * (1, 1) - (0.5, 0.5) / 0.5"))
    assert xy(r, "A") == pytest.approx((3 + 2 - 1, 6 + 2 - 1))


def test_unknown_attribute():
    errors_of(one_point("(O.z, 1)"), "M0213")


# ---- references and cycles ---------------------------------------------------------------------

def test_forward_references_between_points():
    r = compile_ok(mech("""
    ground O = (0, 0)
    joint  B = A + rotate((10, 0), 90 deg)
    joint  A = (P.x, O.y + dist(O, P))
    point  P = (3, 4)
    link body = [O, A, B, P]
    drive d rotary at O from ground to A { speed 60 rpm }"""))
    assert xy(r, "A") == pytest.approx((3.0, 5.0))
    assert xy(r, "B") == pytest.approx((3.0, 15.0))


def test_forward_reference_from_param_to_point():
    r = compile_ok(one_point("(k, 0)", params="    param k = Q.x * 2\n    ground Q = (7, 1)"))
    assert xy(r, "A") == pytest.approx((14.0, 0.0))


def test_cycle_of_points():
    _r, d = errors_of(mech("""
    ground O = (0, 0)
    joint A = B + (1, 0)
    joint B = C + (1, 0)
    joint C = A
    link body = [O, A, B, C]
    drive d rotary at O from ground to A { speed 60 rpm }"""), "M0209")
    cycle = " ".join(d.notes)
    for name in ("`A`", "`B`", "`C`"):
        assert name in cycle


def test_cycle_of_params():
    r, d = errors_of(one_point("(a, 0)", params="    param a = b + 1\n    param b = a * 2"),
                     "M0209")
    assert span_text(r, d.span) in ("a", "b")


def test_point_defined_by_itself():
    errors_of(one_point("A + (1, 0)"), "M0209")


def test_cycle_through_a_param_and_a_point():
    _r, d = errors_of(mech("""
    param r = dist(O, A)
    ground O = (0, 0)
    joint A = polar(r, 0 deg)
    link crank = [O, A]
    drive d rotary at O from ground to A { speed 60 rpm }"""), "M0209")
    cycle = " ".join(d.notes)
    assert "`r`" in cycle and "`A`" in cycle
