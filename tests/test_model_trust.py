"""Issue 12 (compile side): no silent wrong answer from the sketch, the model checks or the
evaluator of expressions and laws.

- non-finite sketch values (vectors too) are errors at check time, and a construction that
  fits double precision is computed without overflowing;
- "same place" decisions and the plan scale with the mechanism: a four-bar drawn 10⁻¹⁵ or 10⁹⁰
  times as large plans the same closed-form steps and gives the same (scaled) motion; what
  double precision cannot resolve is refused (M0528), also per batch design;
- meshing gears need one module (M0526), also per batch design;
- laws and definitions as deep as the parser allows evaluate without RecursionError (the
  walks keep their own stacks), deeper laws are refused (M0413);
- messages: a drive naming one point twice (M0527), numbers written as numbers (no `nan mm`),
  the reason a batch design is not valid, no numpy warning from the planner.

Every numeric expectation is computed here, independently of mechc (closed forms).
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import mechc
from mechc.compiler.driver import compile_text
from mechc.compiler.law import evaluate_law, law_from_json, law_to_json
from mechc.compiler.values import fmt, fmt_len
from mechc.errors import SimulationError


def _fourbar(k: str = "1", extra: str = "", drive: str = "{ speed 60 rpm }") -> str:
    return f"""mechanism fourbar {{
    param k = {k}
    ground O2 = (0, 0)
    ground O4 = (60 * k, 0)
    joint  A  = (0, 20 * k)
    joint  B  = intersect(circle(A, 70 * k), circle(O4, 50 * k), left)
    point  P  = intersect(circle(A, 30 * k), circle(B, 45 * k), left)
{extra}
    link crank   = [O2, A]
    link coupler = [A, B, P]
    link rocker  = [O4, B]
    drive motor rotary at O2 from ground to A {drive}
    simulate {{ duration 1 s  steps 36 }}
}}
"""


def _codes(text: str) -> list[str]:
    return [d.code for d in compile_text(text).diagnostics if d.is_error]


def _left(ax, ay, r1, bx, by, r2):
    """The intersection left of a -> b of two circles (written here, not mechc's)."""
    d = math.hypot(bx - ax, by - ay)
    a = (r1 ** 2 - r2 ** 2 + d ** 2) / (2 * d)
    h = math.sqrt(r1 ** 2 - a ** 2)
    ux, uy = (bx - ax) / d, (by - ay) / d
    return ax + a * ux - h * uy, ay + a * uy + h * ux


def _fourbar_motion(times):
    """A, B, P of the unit four-bar at each time (crank at 90° + 360°/s · t)."""
    out = []
    for t in times:
        th = math.pi / 2 + 2 * math.pi * t
        A = (20 * math.cos(th), 20 * math.sin(th))
        B = _left(*A, 70, 60, 0, 50)
        P = _left(*A, 30, *B, 45)
        out.append((A, B, P))
    return np.array(out)


# -- non-finite sketch values


def test_a_vector_that_overflows_is_an_error():
    r = compile_text(_fourbar(extra="    point Q = (1e308, 0) * 2\n    link extra = [O2, Q]"))
    errs = [d for d in r.diagnostics if d.is_error]
    assert [d.code for d in errs] == ["M0404"] and "not a finite number" in errs[0].message
    assert not r.models


@pytest.mark.parametrize("expr", ["(1e308, 0) + (1e308, 0)", "polar(1e308 * 1.5, 45 deg) * 2",
                                  "rotate((1.5e308, 1.5e308), 45 deg)", "(1e308, 1) / 1e-300"])
def test_every_vector_operation_that_overflows_is_an_error(expr):
    assert "M0404" in _codes(_fourbar(extra=f"    point Q = {expr}\n    link extra = [O2, Q]"))


def test_a_wheel_whose_size_overflows_is_an_error():
    text = """mechanism g {
    ground O1 = (0, 0)
    point  P1 = (0, 10)
    wheel pinion center O1 teeth 20 module 1e308 mm carries [P1]
    drive motor rotary at O1 from ground to P1 { speed 60 rpm }
}"""
    assert "M0404" in _codes(text)


@pytest.mark.parametrize("k", ["1e90", "1e-90"])
def test_intersections_of_huge_and_tiny_sketches_do_not_overflow(k):
    r = compile_text(_fourbar(k))
    assert r.ok, [d.message for d in r.diagnostics]
    m = r.models[0]
    s = float(k)
    ref = _fourbar_motion([0.0])[0]
    for name, (x, y) in zip("ABP", ref):
        p = m.points[m.point_index(name)]
        assert p.x / s == pytest.approx(x, rel=1e-12, abs=1e-12)
        assert p.y / s == pytest.approx(y, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("s", ["1e200", "1e-200"])
@pytest.mark.parametrize("shape, pick", [("circle((60 * s, 0), 50 * s)", "left"),
                                         ("line((60 * s, 0), (60 * s, 90 * s))",
                                          "near (60 * s, 40 * s)")])
def test_a_construction_whose_squares_overflow_is_computed(s, shape, pick):
    """Shapes of size 10²⁰⁰ (or 10⁻²⁰⁰): their squares overflow (underflow), the answer does
    not; read through a ratio, the mechanism itself is of ordinary size."""
    extra = (f"    param s = {s}\n"
             f"    param y = (intersect(circle((0, 20 * s), 70 * s), {shape}, {pick})).y / s")
    r = compile_text(_fourbar(extra=extra))
    assert r.ok, [d.message for d in r.diagnostics]
    y = next(p.value for p in r.models[0].params if p.name == "y")
    if shape.startswith("circle"):
        expect = _left(0, 20, 70, 60, 0, 50)[1]
    else:  # the circle around (0, 20) of radius 70 meets x = 60 at y = 20 ± sqrt(70² - 60²)
        expect = 20 + math.sqrt(70 ** 2 - 60 ** 2)
    assert y == pytest.approx(expect, rel=1e-12)


def test_different_circles_of_huge_radius_are_not_the_same_circle():
    text = _fourbar().replace("circle(A, 70 * k), circle(O4, 50 * k)",
                              "circle(A, 1e300), circle(O4, 1e300)")
    r = compile_text(text)
    errs = [d for d in r.diagnostics if d.is_error]
    assert errs[0].code == "M0414"
    assert "same circle" not in errs[0].message
    # the very same circle twice is still M0412
    same = _fourbar().replace("circle(A, 70 * k), circle(O4, 50 * k)",
                              "circle(A, 1e300), circle(A, 1e300)")
    assert _codes(same)[0] == "M0412"


# -- tolerances relative to the mechanism


@pytest.mark.parametrize("k", ["1e-15", "1e-11", "1e11", "1e90"])
def test_the_plan_and_the_motion_do_not_depend_on_the_sketch_size(k):
    s = float(k)
    base = mechc.loads(_fourbar("1"))
    m = mechc.loads(_fourbar(k))
    assert [st.kind for st in m.plan.steps] == [st.kind for st in base.plan.steps]
    assert all(st.kind.value != "numeric" for st in m.plan.steps)
    r = m.simulate()
    assert r.valid.all()
    ref = _fourbar_motion(r.times)
    names = list(r.point_names)
    got = np.stack([r.P[:, names.index(n)] for n in "ABP"], axis=1) / s
    assert np.max(np.abs(got - ref)) < 1e-9


@pytest.mark.parametrize("k", ["1e-120", "1e120"])
def test_a_sketch_beyond_double_precision_is_refused(k):
    assert _codes(_fourbar(k)) == ["M0528"]


def test_a_small_mechanism_far_from_the_origin_is_refused():
    text = _fourbar().replace("(0, 0)", "(1e12, 0)").replace("(60 * k, 0)", "(1e12 + 60, 0)") \
        .replace("(0, 20 * k)", "(1e12, 20)")
    assert _codes(text) == ["M0528"]


def test_a_batch_design_beyond_double_precision_is_not_valid_with_its_reason():
    m = mechc.loads(_fourbar("1"))
    res = m.simulate(steps=4, params={"k": [1.0, 1e-120, 1e-11]}, allow_partial=True)
    assert [bool(res[d].valid.all()) for d in range(3)] == [True, False, True]
    with pytest.raises(SimulationError, match="double precision"):
        m.simulate(steps=4, params={"k": [1.0, 1e-120]})


def test_a_nan_param_in_a_batch_names_the_param_not_an_intersection():
    text = """mechanism slider {
    param r = 20
    ground O = (0, 0)
    joint  A = (0, r)
    link crank = [O, A]
    drive motor rotary at O from ground to A { speed 60 rpm }
}"""
    m = mechc.loads(text)
    with pytest.raises(ValueError) as exc:
        m.simulate(steps=4, params={"r": [20.0, float("nan")]})
    assert "`r` = nan is not a finite number" in str(exc.value)
    assert "intersection" not in str(exc.value)


# -- gears


_GEARS = """mechanism gear_pair {{
    param m2 = {m2}
    ground O1 = (0, 0)
    ground O2 = (30 + 20 * m2, 0)
    point  P1 = O1 + polar(15 mm, 90 deg)
    point  P2 = O2 + polar(30 mm, 90 deg)
    wheel pinion center O1 teeth 20 module 3 carries [P1]
    wheel gear   center O2 teeth 40 module m2 carries [P2]
    mesh  pinion with gear {kind}
    drive motor rotary at O1 from ground to P1 {{ speed 120 rpm }}
}}"""


def test_gears_with_different_modules_cannot_mesh():
    r = compile_text(_GEARS.format(m2=2, kind="external"))
    errs = [d for d in r.diagnostics if d.is_error]
    assert [d.code for d in errs] == ["M0526"]
    assert len(errs[0].secondary) == 2  # both wheel declarations are shown
    assert compile_text(_GEARS.format(m2=3, kind="external")).ok


def test_an_internal_pair_with_different_modules_cannot_mesh():
    text = """mechanism ring_and_pinion {
    ground O = (0, 0)
    joint  A = (15, 0)
    point  M = (15, 20)
    link  carrier = [O, A]
    wheel ring   center O teeth 40 module 2 on ground
    wheel pinion center A teeth 50 module 1 carries [M]
    mesh ring with pinion internal
    drive spin rotary at O from ground to A { speed 10 rpm }
}"""
    assert _codes(text) == ["M0526"]


def test_a_batch_design_with_different_modules_is_not_valid():
    m = mechc.loads(_GEARS.format(m2=3, kind="external"))
    res = m.simulate(steps=4, params={"m2": [3.0, 2.0]}, allow_partial=True)
    assert [bool(res[d].valid.all()) for d in range(2)] == [True, False]
    with pytest.raises(SimulationError, match="cannot mesh: their modules differ"):
        m.simulate(steps=4, params={"m2": [3.0, 2.0]})


# -- depth: laws and definitions as deep as the parser allows


def test_a_schedule_of_2000_chained_terms_runs():
    terms = " + ".join(["1 deg/s * t"] * 1998)
    m = mechc.loads(_fourbar(drive="{ angle = initial + " + terms + " }"))
    r = m.simulate(steps=4, duration=0.2)
    expect = math.pi / 2 + np.radians(1998.0) * r.times
    assert np.allclose(r.Phi[1], expect, rtol=1e-12)  # row 0: the times
    again = type(m.plan).from_json(m.plan.to_json())  # the plan's JSON round trip too
    assert again.laws[0](0.15) == pytest.approx(float(expect[0] + np.radians(1998.0) * 0.15))


def test_law_walks_keep_their_own_stack():
    law: tuple = ("t",)
    for _ in range(20000):
        law = ("add", law, ("mul", ("const", 2.0), ("t",)))
    t = np.array([0.0, 1.0])
    assert list(evaluate_law(law, t)) == [0.0, 40001.0]
    again = law_from_json(law_to_json(law))  # (== on tuples this deep would recurse)
    assert list(evaluate_law(again, t)) == [0.0, 40001.0]


def test_a_schedule_deeper_than_the_runtime_evaluates_is_refused():
    chain = " + ".join(["0.01 deg/s * t"] * 1998)
    law = "0 deg"
    for _ in range(3):
        law = f"({law}) + {chain}"
    assert _codes(_fourbar(drive="{ angle = initial + (" + law + ") }")) == ["M0413"]


def test_a_param_chain_200_deep_in_a_batch():
    chain = "\n".join(f"    param p{i} = p{i - 1} + 0.1" for i in range(1, 200))
    text = _fourbar(extra=f"    param p0 = 0.1\n{chain}").replace("param k = 1", "param k = 1")
    text = text.replace("joint  A  = (0, 20 * k)", "joint  A  = (0, p199)")
    m = mechc.loads(text)
    res = m.simulate(steps=4, params={"p0": [0.1, 0.2]})
    names = list(res[0].point_names)
    assert res[0].P[0, names.index("A"), 1] == pytest.approx(20.0)
    assert res[1].P[0, names.index("A"), 1] == pytest.approx(20.1)


# -- messages


def test_a_drive_from_a_point_to_itself_says_so():
    r = compile_text(_fourbar(drive="{ speed 60 rpm }").replace(
        "at O2 from ground to A", "at A from O2 to A"))
    errs = [d for d in r.diagnostics if d.is_error]
    assert [d.code for d in errs] == ["M0527"]
    assert "names `A` twice" in errs[0].message


@pytest.mark.parametrize("value, text", [(float("nan"), "NaN"), (float("inf"), "∞"),
                                         (-float("inf"), "-∞"), (1.5e300, "1.5e+300"),
                                         (-2.5e-300, "-2.5e-300"), (63.2971, "63.2971")])
def test_numbers_in_messages(value, text):
    assert fmt(value) == text
    assert "nan" not in fmt_len(value, "mm") and "inf" not in fmt_len(value, "mm")


def test_the_planner_warns_nothing_about_designs_it_marks_not_valid():
    m = mechc.loads(_fourbar("1"))
    from mechc.compiler.plan import plan_constants
    from mechc.compiler.plan_state import Geometry

    xy = np.array([[(p.x, p.y) for p in m.model.points]] * 2)
    xy[1] *= 1e300  # overflows in the planner's products
    geo = Geometry(xy, np.zeros((2, 0)), np.array([[d.law.initial] for d in m.model.drives] * 2))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        consts = plan_constants(m.plan, m.model, geo)
    assert np.isfinite(consts[0]).all()


def test_a_nan_param_in_a_batch_resolved_design_by_design_is_refused_by_name():
    """A mechanism with parts is resolved one design at a time: the same rule holds there (the
    API refuses the value first; the resolver refuses it too, for any other caller)."""
    m = mechc.load(Path(__file__).resolve().parent.parent / "examples" / "uses_std.mech")
    with pytest.raises((SimulationError, ValueError), match=r"`extension`.*not a finite number"):
        m.simulate(steps=4, params={"extension": [1.6, float("nan")]})


def test_a_batch_design_that_joins_the_points_orienting_a_body_is_not_valid():
    """A design r = 0 puts A on O2: the plan (made from r = 20) orients the crank by O2 -> A.
    Before, its positions were NaN in samples marked valid."""
    text = _fourbar().replace("param k = 1", "param k = 1\n    param r = 20").replace(
        "(0, 20 * k)", "(0, r)").replace("link crank   = [O2, A]", "point C = (5, 5)\n"
                                         "    link crank   = [O2, A, C]")
    m = mechc.loads(text)
    res = m.simulate(steps=4, params={"r": [20.0, 0.0]}, allow_partial=True)
    for d in range(2):
        assert np.isfinite(res[d].P[res[d].valid]).all()  # NaN only where not valid
    assert res[0].valid.all() and not res[1].valid.any()
    with pytest.raises(SimulationError, match="design 1"):
        m.simulate(steps=4, params={"r": [20.0, 0.0]})
    assert compile_text(text.replace("param r = 20", "param r = 0")).ok  # as written: fine


@pytest.mark.parametrize("s", ["1", "1e-11"])
def test_a_port_that_stretches_a_tiny_part_is_reported(s):
    """M0217's tolerance was 10⁻⁶ of the length unit at least: a part 10⁻¹¹ across was never
    reported stretched, whatever the ports did to it."""
    text = f"""mechanism arm {{
    param s = 1
    ground O  = (0, 0)
    ground O4 = (60 * s, 0)
    joint  A  = (0, 20 * s)
    joint  B  = intersect(circle(A, 70 * s), circle(O4, 50 * s), left)
    link crank   = [O, A]
    link coupler = [A, B]
    link rocker  = [O4, B]
}}

mechanism press {{
    ground O = (0, 0)
    joint  A = (0, 25 * {s})
    link crank = [O, A]
    use four = arm(s = {s}, O = O, A = A)
    drive motor rotary at O from ground to A {{ speed 60 rpm }}
}}
"""
    assert "M0217" in [d.code for d in compile_text(text).diagnostics]


def test_the_resolver_refuses_a_design_value_that_is_not_finite():
    """The design-by-design resolver checks a design's value as a param written in the file
    would be (before: NaN positions, reported later as `nan mm` short)."""
    from mechc.compiler.driver import resolve_design

    m = mechc.load(Path(__file__).resolve().parent.parent / "examples" / "uses_std.mech")
    with pytest.raises(ValueError, match=r"M0404.*`extension` the value NaN"):
        resolve_design(m, {"extension": float("nan")})
