"""Units and dimensions: conversions against hand-computed values, and dimension errors.

Every expected number is worked out here by hand (or with a closed form), never taken from
mechc's own output.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from mechc.compiler import compile_text
from mechc.compiler.render import render_text

# ---- helpers -----------------------------------------------------------------------------------

def compile_ok(src: str):
    r = compile_text(src)
    errors = [d for d in r.diagnostics if d.is_error]
    assert not errors, render_text(errors, r.sources)
    return r


def errors_of(src: str):
    r = compile_text(src)
    errs = [d for d in r.diagnostics if d.is_error]
    assert errs, "expected at least one error"
    return r, errs


def span_text(r, span) -> str:
    return r.sources[span.file].text[span.start:span.end]


def sketch(points: dict[str, str], unit: str | None = None, *, extra: str = "",
           drive: str = "speed 60 rpm", prelude: str = "") -> str:
    """A one-link mechanism: ground O and the given joints on one rigid link, driven at O."""
    first = next(iter(points))
    lines = [prelude, "mechanism m {"]
    if unit:
        lines.append(f"    units {unit}")
    lines.append(extra)
    lines.append("    ground O = (0, 0)")
    for name, expr in points.items():
        lines.append(f"    joint {name} = {expr}")
    lines.append(f"    link body = [O, {', '.join(points)}]")
    lines.append(f"    drive d rotary at O from ground to {first} {{ {drive} }}")
    lines.append("}")
    return "\n".join(lines) + "\n"


def xy(result, name: str, mechanism: str | None = None) -> tuple[float, float]:
    models = result.models
    model = models[-1] if mechanism is None else next(m for m in models if m.name == mechanism)
    p = model.points[model.point_index(name)]
    return p.x, p.y


# ---- length units ------------------------------------------------------------------------------

def test_polar_in_cm_and_deg_gives_mm():
    r = compile_ok(sketch({"A": "polar(3 cm, 30 deg)"}, "mm"))
    # 30 mm at 30 degrees: x = 30 * sqrt(3)/2, y = 30 * 1/2
    assert xy(r, "A") == pytest.approx((15 * math.sqrt(3), 15.0), rel=1e-12, abs=1e-12)
    assert xy(r, "A") == pytest.approx((25.98076211353316, 15.0), rel=1e-12)


def test_default_unit_is_mm():
    r = compile_ok(sketch({"A": "(1 cm, 2 cm)"}))
    assert r.models[0].unit == "mm"
    assert xy(r, "A") == pytest.approx((10.0, 20.0))


def test_inch_in_a_cm_mechanism():
    r = compile_ok(sketch({"A": "(2 inch, 1 inch)"}, "cm"))
    # 1 inch = 2.54 cm exactly
    assert xy(r, "A") == pytest.approx((5.08, 2.54), rel=1e-12)


def test_metre_in_a_mm_mechanism():
    r = compile_ok(sketch({"A": "(1 m, 0.25 m)"}, "mm"))
    assert xy(r, "A") == pytest.approx((1000.0, 250.0), rel=1e-12)


def test_mm_in_a_metre_mechanism():
    r = compile_ok(sketch({"A": "(1 mm, 1.5e-3 m)"}, "m"))
    assert xy(r, "A") == pytest.approx((0.001, 0.0015), rel=1e-12)


def test_mm_in_an_inch_mechanism():
    r = compile_ok(sketch({"A": "(1 inch, 25.4 mm)"}, "inch"))
    assert xy(r, "A") == pytest.approx((1.0, 1.0), rel=1e-12)


def test_unit_written_without_space_and_with_exponent():
    r = compile_ok(sketch({"A": "(20mm, 1e1 cm)"}, "mm"))
    assert xy(r, "A") == pytest.approx((20.0, 100.0))


@pytest.mark.parametrize("unit", ["mm", "cm", "m", "inch"])
def test_bare_numbers_are_lengths_in_the_mechanism_unit(unit):
    # the output is in the mechanism's unit, so a bare 3 stays 3 whatever the unit
    r = compile_ok(sketch({"A": "(3, 4)", "B": "polar(5, 90 deg)"}, unit))
    assert r.models[0].unit == unit
    assert xy(r, "A") == pytest.approx((3.0, 4.0))
    assert xy(r, "B") == pytest.approx((0.0, 5.0), abs=1e-12)


def test_bare_number_added_to_a_length_takes_the_mechanism_unit():
    # in cm: 2 + 1 cm = 3 cm; in mm: 2 mm + 10 mm = 12 mm
    r = compile_ok(sketch({"A": "(2 + 1 cm, 1)"}, "cm"))
    assert xy(r, "A") == pytest.approx((3.0, 1.0))
    r = compile_ok(sketch({"A": "(2 + 1 cm, 1)"}, "mm"))
    assert xy(r, "A") == pytest.approx((12.0, 1.0))


def test_unit_names_stay_free_as_names():
    r = compile_ok(sketch({"A": "(m, s)"}, extra="    param m = 15\n    param s = 2 mm"))
    assert xy(r, "A") == pytest.approx((15.0, 2.0))


def test_file_level_param_with_bare_number_takes_the_unit_of_the_mechanism_using_it():
    src = """
param L = 5
param M = L + 1 cm
mechanism a {
    units cm
    ground O = (0, 0)
    joint A = (L, M)
    link l = [O, A]
    drive d rotary at O from ground to A { speed 60 rpm }
}
mechanism b {
    units mm
    ground O = (0, 0)
    joint A = (L, M)
    link l = [O, A]
    drive d rotary at O from ground to A { speed 60 rpm }
}
mechanism c {
    units inch
    ground O = (0, 0)
    joint A = (L, M)
    link l = [O, A]
    drive d rotary at O from ground to A { speed 60 rpm }
}
"""
    r = compile_ok(src)
    assert {m.name for m in r.models} == {"a", "b", "c"}
    # a: L = 5 cm, M = 5 cm + 1 cm = 6 cm
    assert xy(r, "A", "a") == pytest.approx((5.0, 6.0))
    # b: L = 5 mm, M = 5 mm + 10 mm = 15 mm
    assert xy(r, "A", "b") == pytest.approx((5.0, 15.0))
    # c: L = 5 inch, M = 5 inch + 10/25.4 inch
    assert xy(r, "A", "c") == pytest.approx((5.0, 5.0 + 10.0 / 25.4))


def test_file_level_param_with_a_unit_is_converted():
    src = sketch({"A": "(k, 0)"}, "cm", prelude="param k = 30 mm")
    r = compile_ok(src)
    assert xy(r, "A") == pytest.approx((3.0, 0.0))


def test_area_units_scale_with_the_square():
    # (2 cm * 3 cm) / 1 cm = 6 cm = 60 mm
    r = compile_ok(sketch({"A": "(2 cm * 3 cm / 1 cm, 0)"}, "mm"))
    assert xy(r, "A") == pytest.approx((60.0, 0.0))


def test_file_level_param_failing_only_in_the_mechanism_unit_is_reported():
    # In mm, L*L - 90 = 100 - 90 > 0; in cm, 1 - 90 < 0 (the bare 90 is an area in cm^2):
    # sqrt of a negative number, which must be an error, not a silent NaN.
    src = sketch({"A": "(p, 0)"}, "cm", prelude="param L = 1 cm\nparam p = sqrt(L*L - 90)")
    r = compile_text(src)
    if r.ok:
        x, y = xy(r, "A")
        assert math.isfinite(x) and math.isfinite(y), "ok model with a NaN position"
    assert not r.ok


# ---- angles, times and speeds ------------------------------------------------------------------

def test_rev_as_an_angle():
    r = compile_ok(sketch({"A": "polar(10, 0.25 rev)", "B": "polar(10, 0.5 rad)"}))
    assert xy(r, "A") == pytest.approx((0.0, 10.0), abs=1e-12)
    assert xy(r, "B") == pytest.approx((10 * math.cos(0.5), 10 * math.sin(0.5)))


def _rate(law) -> float:
    t = np.array([0.0, 1.0])
    v = law(t)
    return float(v[1] - v[0])


@pytest.mark.parametrize("speed, rad_per_s", [
    ("60 rpm", 2 * math.pi),
    ("360 deg/s", 2 * math.pi),
    ("1 rev/s", 2 * math.pi),
    ("2 rad/s", 2.0),
    ("90 deg/s", math.pi / 2),
    ("30 rpm", math.pi),
])
def test_angular_speed_units(speed, rad_per_s):
    r = compile_ok(sketch({"A": "(0, 20)"}, drive=f"speed {speed}"))
    law = r.models[0].drives[0].law
    assert law.quantity == "angle"
    assert _rate(law) == pytest.approx(rad_per_s, rel=1e-12)


def test_angle_law_with_deg_per_s():
    r = compile_ok(sketch({"A": "(20, 0)"}, drive="angle = initial + 360 deg/s * t"))
    law = r.models[0].drives[0].law
    t = np.linspace(0.0, 2.0, 9)
    np.testing.assert_allclose(law(t), 0.0 + 2 * math.pi * t, rtol=1e-12, atol=1e-12)


def _slot_drive(unit: str, schedule: str) -> str:
    return f"""
mechanism m {{
    units {unit}
    ground R1 = (0, 0)
    ground R2 = (100, 0)
    ground O = (30, 40)
    joint C = (30, 0)
    joint A = (30, 20)
    link l = [C, A]
    link k = [O, A]
    slot s on ground from R1 to R2 carries C
    drive d linear on s {{ {schedule} }}
}}
"""


@pytest.mark.parametrize("unit, speed, per_s", [
    ("mm", "5 cm/s", 50.0),
    ("mm", "5 mm/s", 5.0),
    ("mm", "0.1 m/s", 100.0),
    ("cm", "5 mm/s", 0.5),
    ("cm", "5 cm/s", 5.0),
    ("m", "5 cm/s", 0.05),
])
def test_linear_speed_units(unit, speed, per_s):
    r = compile_ok(_slot_drive(unit, f"speed {speed}"))
    law = r.models[0].drives[0].law
    assert law.quantity == "length"
    assert _rate(law) == pytest.approx(per_s, rel=1e-12)


@pytest.mark.parametrize("duration, seconds", [("100 ms", 0.1), ("2 s", 2.0), ("1500 ms", 1.5)])
def test_time_units_in_simulate(duration, seconds):
    extra = f"    simulate {{ duration {duration} steps 10 }}"
    r = compile_ok(sketch({"A": "(0, 20)"}, extra=extra))
    m = r.models[0]
    assert m.duration == pytest.approx(seconds, rel=1e-12)
    assert m.steps == 10


def test_simulate_defaults():
    r = compile_ok(sketch({"A": "(0, 20)"}))
    assert (r.models[0].duration, r.models[0].steps) == (1.0, 360)


def test_time_in_ms_inside_a_law():
    # 1000 ms in the denominator: 90 deg per second, as rad: pi/2 per s
    r = compile_ok(sketch({"A": "(20, 0)"}, drive="angle = initial + 90 deg * t / 1000 ms"))
    law = r.models[0].drives[0].law
    assert _rate(law) == pytest.approx(math.pi / 2, rel=1e-12)


# ---- dimension errors --------------------------------------------------------------------------

def test_length_plus_angle_is_a_dimension_error_pointing_at_both_operands():
    r, errs = errors_of(sketch({"A": "(10 mm + 30 deg, 0)"}))
    d = next(d for d in errs if d.code == "M0401")
    assert "length" in d.message and "angle" in d.message
    assert span_text(r, d.span) == "+"
    shown = sorted(span_text(r, lab.span) for lab in d.secondary)
    assert shown == ["10 mm", "30 deg"]


def test_angle_minus_time_is_a_dimension_error():
    _r, errs = errors_of(sketch({"A": "(20, 0)"}, drive="angle = initial + 1 deg - t"))
    assert any(d.code == "M0401" for d in errs)


def test_bare_number_in_an_angle_position():
    r, errs = errors_of(sketch({"A": "polar(20, 90)"}))
    d = next(d for d in errs if d.code == "M0402")
    assert span_text(r, d.span) == "90"
    assert "`90 deg`" in (d.help or "")
    assert "angle" in d.message


def test_bare_number_added_to_an_angle():
    r, errs = errors_of(sketch({"A": "(20, 0)"}, drive="angle = initial + 30"))
    d = next(d for d in errs if d.code == "M0402")
    assert span_text(r, d.span) == "30"
    assert "`30 deg`" in (d.help or "")


def test_bare_number_as_a_speed():
    r, errs = errors_of(sketch({"A": "(20, 0)"}, drive="speed 60"))
    d = next(d for d in errs if d.code == "M0402")
    assert span_text(r, d.span) == "60"
    assert "`60 rpm`" in (d.help or "")


def test_bare_number_as_a_duration():
    _r, errs = errors_of(sketch({"A": "(20, 0)"}, extra="    simulate { duration 2 }"))
    d = next(d for d in errs if d.code == "M0402")
    assert "`2 s`" in (d.help or "")


def test_angular_speed_on_a_linear_drive_is_the_wrong_quantity():
    _r, errs = errors_of(_slot_drive("mm", "speed 60 rpm"))
    assert any(d.code == "M0403" for d in errs)


def test_spaced_compound_unit_is_not_a_unit():
    # compound units have no spaces around `/`; the error says how to write it
    _r, errs = errors_of(sketch({"A": "(20, 0)"}, drive="speed 360 deg / s"))
    assert any("deg/s" in (d.help or "") + d.message for d in errs), [d.code for d in errs]


def test_bare_angle_help_converts_the_value_to_radians():
    # LANGUAGE.md §1: the help shows the fix, `write 30 deg or 0.52 rad`.
    _r, errs = errors_of(sketch({"A": "polar(20, 30)"}))
    d = next(d for d in errs if d.code == "M0402")
    assert "`30 deg`" in (d.help or "")


def test_bare_angle_help_rad_alternative_is_the_same_angle():
    # LANGUAGE.md: `write 30 deg or 0.52 rad`, the same angle in both units
    _r, errs = errors_of(sketch({"A": "polar(20, 30)"}))
    d = next(d for d in errs if d.code == "M0402")
    rads = [float(x) for x in re.findall(r"`([0-9.]+) rad`", d.help or "")]
    assert rads, d.help
    assert rads[0] == pytest.approx(math.radians(30), abs=0.01)


def test_angle_as_a_coordinate_blames_the_angle():
    r, errs = errors_of(sketch({"A": "(90 deg, 0)"}))
    d = errs[0]
    assert d.code == "M0403"
    assert span_text(r, d.span) == "90 deg"


@pytest.mark.parametrize("where", [
    {"A": "(1e400, 0)"},
    {"A": "(0, 20)", "extra": "    simulate { duration 1e400 s }"},
    {"A": "(0, 20)", "drive": "speed 1e400 rpm"},
], ids=["position", "duration", "speed"])
def test_a_literal_too_large_for_a_float_is_an_error(where):
    # `1e400` is beyond a float: an error, never a silent infinity
    where = dict(where)
    points = {"A": where.pop("A")}
    r = compile_text(sketch(points, **where))
    assert any(d.code == "M0404" for d in r.diagnostics), [d.code for d in r.diagnostics]


def test_an_overflowing_product_is_an_error():
    r = compile_text(sketch({"A": "(1e308 * 10, 0)"}))
    assert any(d.code == "M0404" for d in r.diagnostics)
