"""Drive laws: schedules as data, evaluated vectorised over arrays of times.

Each law is compared with a numpy reference written here, and `initial` with the sketched
value computed here from the coordinates (atan2 of cross and dot products, signed distances).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mechc.compiler import DriveKind, DriveLaw, compile_text
from mechc.compiler.render import render_text

T = np.linspace(-0.5, 2.5, 61)  # includes times before 0 and after the tables end


def compile_ok(src: str):
    r = compile_text(src)
    errs = [d for d in r.diagnostics if d.is_error]
    assert not errs, render_text(errs, r.sources)
    return r


def crank(schedule: str, a: tuple[float, float] = (0.0, 20.0)) -> str:
    return f"""
mechanism m {{
    ground O = (0, 0)
    joint  A = ({a[0]}, {a[1]})
    link crank = [O, A]
    drive d rotary at O from ground to A {{ {schedule} }}
}}
"""


def law_of(src: str) -> DriveLaw:
    r = compile_ok(src)
    (drive,) = r.models[0].drives
    return drive.law


def ccw_angle(j, i, k) -> float:
    """The signed counter-clockwise angle at j from ray j->i to ray j->k, in (-pi, pi]."""
    u = (i[0] - j[0], i[1] - j[1])
    v = (k[0] - j[0], k[1] - j[1])
    return math.atan2(u[0] * v[1] - u[1] * v[0], u[0] * v[0] + u[1] * v[1])


# ---- speed and angle laws ----------------------------------------------------------------------

def test_speed_60_rpm_is_initial_plus_two_pi_t():
    law = law_of(crank("speed 60 rpm", (20.0, 20.0)))
    initial = math.pi / 4  # A = (20, 20) seen from O
    assert law.quantity == "angle"
    assert law.initial == pytest.approx(initial)
    np.testing.assert_allclose(law(T), initial + 2 * np.pi * T, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("schedule", [
    "angle = initial + 30 deg * sin(2 * pi * t / 2 s)",
    "angle = initial + 30 deg * sin(pi * t * 1 rad / 1 s)",
    "angle = initial + 30 deg * sin(180 deg/s * t)",
])
def test_an_oscillation_in_radians_or_in_degrees_is_the_same_law(schedule):
    """`sin` of a plain number of `t` is in radians: the three spellings of a 2 s period are
    one law, ±30 deg about the sketch (A at 90 deg), through the plan's JSON as well."""
    law = law_of(crank(schedule))
    closed = math.pi / 2 + math.radians(30) * np.sin(np.pi * T)
    np.testing.assert_allclose(law(T), closed, rtol=0, atol=1e-12)
    again = DriveLaw.from_json(json.loads(json.dumps(law.to_json())))
    np.testing.assert_allclose(again(T), closed, rtol=0, atol=1e-12)


def test_angle_equals_initial_plus_360_deg_per_s_times_t():
    law = law_of(crank("angle = initial + 360 deg/s * t", (0.0, 20.0)))
    np.testing.assert_allclose(law(T), np.pi / 2 + 2 * np.pi * T, rtol=1e-12, atol=1e-12)


def test_speed_is_negative_for_clockwise():
    law = law_of(crank("speed -30 rpm", (20.0, 0.0)))
    np.testing.assert_allclose(law(T), -np.pi * T, atol=1e-12)


def test_constant_law_is_broadcast_to_the_shape_of_t():
    law = law_of(crank("angle = 30 deg"))
    out = law(T)
    assert out.shape == T.shape
    np.testing.assert_allclose(out, np.full_like(T, np.pi / 6))
    assert float(law(0.25)) == pytest.approx(np.pi / 6)


def test_law_evaluates_a_two_dimensional_array_of_times():
    law = law_of(crank("speed 60 rpm", (20.0, 0.0)))
    t = np.arange(12.0).reshape(3, 4) / 10
    out = law(t)
    assert out.shape == (3, 4)
    np.testing.assert_allclose(out, 2 * np.pi * t, atol=1e-12)


# ---- `initial` is the sketched value -----------------------------------------------------------

@pytest.mark.parametrize("a", [(20.0, 0.0), (0.0, 20.0), (-10.0, 10.0), (-10.0, -17.0),
                               (3.0, -4.0)])
def test_initial_of_a_rotary_drive_from_ground(a):
    law = law_of(crank("speed 60 rpm", a))
    assert law.initial == pytest.approx(math.atan2(a[1], a[0]), abs=1e-12)


def fourbar(drive: str) -> str:
    return f"""
mechanism m {{
    ground O2 = (0, 0)
    ground O4 = (60, 0)
    joint  A  = (0, 20)
    joint  B  = (45, 48)
    link crank   = [O2, A]
    link coupler = [A, B]
    link rocker  = [O4, B]
    {drive}
}}
"""


O2, O4, A, B = (0.0, 0.0), (60.0, 0.0), (0.0, 20.0), (45.0, 48.0)


def test_initial_of_a_rotary_drive_between_two_links():
    r = compile_ok(fourbar("drive d rotary at A from O2 to B { speed 60 rpm }"))
    (d,) = r.models[0].drives
    assert d.kind is DriveKind.ROTARY
    m = r.models[0]
    assert [m.points[i].name for i in d.points] == ["O2", "A", "B"]
    assert m.bodies[d.reference].name == "crank"
    assert m.bodies[d.driven].name == "coupler"
    # ray A->O2 points straight down, ray A->B up and to the right: +90 + atan(28/45)
    expected = ccw_angle(A, O2, B)
    assert expected == pytest.approx(math.pi / 2 + math.atan2(28, 45))
    assert d.law.initial == pytest.approx(expected, abs=1e-12)
    np.testing.assert_allclose(d.law(T), expected + 2 * np.pi * T, atol=1e-12)


def test_rotary_between_links_is_measured_counter_clockwise():
    # from B to O2 is the other way round: the negative of the angle above
    r = compile_ok(fourbar("drive d rotary at A from B to O2 { speed 60 rpm }"))
    (d,) = r.models[0].drives
    assert d.law.initial == pytest.approx(ccw_angle(A, B, O2), abs=1e-12)
    assert d.law.initial == pytest.approx(-(math.pi / 2 + math.atan2(28, 45)), abs=1e-12)


def test_rotary_at_the_rocker_pivot_from_ground_point():
    # at O4, from the frame ray O4->O2 (pointing -x) to the rocker ray O4->B
    r = compile_ok(fourbar("drive d rotary at O4 from O2 to B { speed 60 rpm }"))
    (d,) = r.models[0].drives
    assert d.law.initial == pytest.approx(ccw_angle(O4, O2, B), abs=1e-12)


def slotted(slot_from: str, slot_to: str, c: tuple[float, float], schedule: str) -> str:
    return f"""
mechanism m {{
    ground R1 = (10, 10)
    ground R2 = (70, 90)
    ground O  = ({c[0] - 40}, {c[1]})
    joint  C  = ({c[0]}, {c[1]})
    joint  A  = ({c[0]}, {c[1] + 30})
    link l = [C, A]
    link k = [O, A]
    slot s on ground from {slot_from} to {slot_to} carries C
    drive d linear on s {{ {schedule} }}
}}
"""


# R1 -> R2 is (60, 80), unit direction (0.6, 0.8); points on the line R1 + u (0.6, 0.8)
@pytest.mark.parametrize("u", [30.0, -20.0, 5.0, 125.0])
def test_initial_of_a_linear_drive_on_a_slot_is_the_signed_distance_along_from_to(u):
    c = (10 + 0.6 * u, 10 + 0.8 * u)
    law = law_of(slotted("R1", "R2", c, "speed 5 mm/s"))
    assert law.quantity == "length"
    assert law.initial == pytest.approx(u, abs=1e-9)
    np.testing.assert_allclose(law(T), u + 5 * T, atol=1e-9)


def test_linear_drive_on_a_reversed_slot_measures_from_its_from_point():
    u = 30.0
    c = (10 + 0.6 * u, 10 + 0.8 * u)
    law = law_of(slotted("R2", "R1", c, "speed 5 mm/s"))
    # from R2, along R2 -> R1: |R1 R2| = 100, so the distance is 100 - 30
    assert law.initial == pytest.approx(70.0, abs=1e-9)


def test_linear_drive_on_a_prismatic_measures_from_p_to_s():
    src = """
mechanism m {
    ground O  = (0, 0)
    ground G1 = (-100, 40)
    ground G2 = (100, 40)
    joint  A  = polar(20, 90 deg)
    joint  Y  = (10, 40)
    joint  S1 = (0, -30)
    joint  S2 = (0, 30)
    link crank = [O, A]
    link yoke  = [Y, S1, S2]
    prismatic guide on ground from G1 to G2 carries yoke at Y
    slot  groove on yoke from S1 to S2 carries A
    drive push linear on guide { offset = initial + 2 mm/s * t }
}
"""
    law = law_of(src)
    # Y = (10, 40) is 110 along G1 -> G2 (the +x direction) from G1 = (-100, 40)
    assert law.initial == pytest.approx(110.0)
    np.testing.assert_allclose(law(T), 110.0 + 2 * T, atol=1e-12)


def test_linear_drive_between_two_points_is_their_distance():
    src = """
mechanism m {
    ground O = (0, 0)
    ground Q = (40, -10)
    joint  B = (30, 50)
    link arm = [O, B]
    drive d linear between Q and B { length = initial + 1 cm/s * t }
}
"""
    r = compile_ok(src)
    (d,) = r.models[0].drives
    assert d.kind is DriveKind.LINEAR_BETWEEN
    dist = math.hypot(30 - 40, 50 - -10)
    assert d.law.initial == pytest.approx(dist)
    np.testing.assert_allclose(d.law(T), dist + 10 * T, atol=1e-12)


# ---- functions in laws, against numpy references -----------------------------------------------

def test_interp_is_piecewise_linear_and_held_outside_the_table():
    law = law_of(crank("angle = interp(t, [0 s, 0.5 s, 1 s, 2 s], [0 deg, 90 deg, 45 deg, "
                       "45 deg])"))
    xs = np.array([0.0, 0.5, 1.0, 2.0])
    ys = np.radians([0.0, 90.0, 45.0, 45.0])
    ref = np.interp(T, xs, ys)  # np.interp also holds the end values outside the table
    np.testing.assert_allclose(law(T), ref, atol=1e-12)
    # by hand: a quarter of the way up the first ramp, and past the end
    assert float(law(0.125)) == pytest.approx(math.radians(22.5))
    assert float(law(5.0)) == pytest.approx(math.radians(45))
    assert float(law(-1.0)) == pytest.approx(0.0)


def test_interp_table_in_ms_is_converted_to_seconds():
    law = law_of(crank("angle = initial + interp(t, [0 ms, 500 ms], [0 deg, 90 deg])",
                       (20.0, 0.0)))
    ref = np.interp(T, [0.0, 0.5], [0.0, np.pi / 2])
    np.testing.assert_allclose(law(T), ref, atol=1e-12)


def _smoothstep(t0, t1, t):
    x = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
    return 3 * x ** 2 - 2 * x ** 3


def test_smoothstep():
    law = law_of(crank("angle = initial + 90 deg * smoothstep(0.5 s, 1.5 s, t)", (20.0, 0.0)))
    np.testing.assert_allclose(law(T), np.pi / 2 * _smoothstep(0.5, 1.5, T), atol=1e-12)
    assert float(law(1.0)) == pytest.approx(np.pi / 4)  # x = 1/2: 3/4 - 2/8 = 1/2


def test_smoothstep_with_edges_reversed():
    law = law_of(crank("angle = 1 rad * smoothstep(2 s, 0 s, t)", (20.0, 0.0)))
    np.testing.assert_allclose(law(T), _smoothstep(2.0, 0.0, T), atol=1e-12)


def test_sin_cos_in_a_law():
    law = law_of(crank("angle = initial + 30 deg * sin(360 deg/s * t) - 10 deg * cos(1 rad/s "
                       "* t)", (0.0, 20.0)))
    ref = np.pi / 2 + np.radians(30) * np.sin(2 * np.pi * T) - np.radians(10) * np.cos(T)
    np.testing.assert_allclose(law(T), ref, atol=1e-12)


def test_clamp_in_a_law():
    law = law_of(crank("angle = clamp(initial + 90 deg/s * t, 0 deg, 120 deg)", (20.0, 0.0)))
    ref = np.clip(np.pi / 2 * T, 0.0, np.radians(120))
    np.testing.assert_allclose(law(T), ref, atol=1e-12)


def test_min_and_max_in_a_law():
    law = law_of(crank("angle = min(t * 1 rad/s, 2 rad, 1.5 rad) + max(0 rad, -t * 1 rad/s, "
                       "t * 0.5 rad/s)"))
    ref = np.minimum(np.minimum(T, 2.0), 1.5) + np.maximum(np.maximum(0.0, -T), 0.5 * T)
    np.testing.assert_allclose(law(T), ref, atol=1e-12)


def test_sqrt_abs_exp_in_a_law():
    law = law_of(crank("angle = 1 rad * (sqrt(abs(t / 1 s)) + exp(-t / 1 s))"))
    ref = np.sqrt(np.abs(T)) + np.exp(-T)
    np.testing.assert_allclose(law(T), ref, atol=1e-12)


def test_atan2_in_a_law_is_an_angle():
    law = law_of(crank("angle = atan2(t, 1 s)"))
    np.testing.assert_allclose(law(T), np.arctan2(T, 1.0), atol=1e-12)


def test_power_in_a_law():
    law = law_of(crank("angle = 1 rad * (t / 1 s) ^ 2"))
    np.testing.assert_allclose(law(T), T ** 2, atol=1e-12)


def test_a_length_law_of_a_linear_drive():
    u = 30.0
    c = (10 + 0.6 * u, 10 + 0.8 * u)
    law = law_of(slotted("R1", "R2", c,
                         "offset = initial + 10 mm * sin(180 deg/s * t) * smoothstep(0 s, 1 s, t)"))
    ref = 30.0 + 10 * np.sin(np.pi * T) * _smoothstep(0.0, 1.0, T)
    np.testing.assert_allclose(law(T), ref, atol=1e-9)


# ---- schedule mismatches and misplaced t -------------------------------------------------------

def test_schedule_kind_must_fit_the_drive():
    r = compile_text(crank("length = 10 mm"))
    assert any(d.code == "M0410" for d in r.diagnostics)


def test_t_outside_a_drive_is_an_error():
    r = compile_text(crank("speed 60 rpm").replace("(0.0, 20.0)", "(0.0, 20 + t)"))
    assert any(d.code == "M0208" for d in r.diagnostics)


def test_speed_must_be_constant():
    r = compile_text(crank("speed 60 rpm * t / 1 s"))
    assert any(d.code == "M0409" for d in r.diagnostics)


# ---- JSON round trip ---------------------------------------------------------------------------

SCHEDULES = [
    "speed 60 rpm",
    "angle = initial + 360 deg/s * t",
    "angle = initial + interp(t, [0 s, 0.5 s, 1 s], [0 deg, 90 deg, 45 deg])",
    "angle = initial + 90 deg * smoothstep(0.5 s, 1.5 s, t)",
    "angle = initial + 30 deg * sin(360 deg/s * t) + atan2(t, 2 s)",
    "angle = clamp(initial + 90 deg/s * t, 0 deg, 120 deg)",
    "angle = min(t * 1 rad/s, 2 rad, 1.5 rad) + max(0 rad, -t * 1 rad/s)",
    "angle = -(1 rad * (t / 1 s) ^ 2) / 2",
    "angle = 30 deg",
]


@pytest.mark.parametrize("schedule", SCHEDULES)
def test_json_round_trip_gives_identical_values(schedule):
    law = law_of(crank(schedule, (20.0, 20.0)))
    text = json.dumps(law.to_json())  # must be plain JSON data
    back = DriveLaw.from_json(json.loads(text))
    assert back == law
    assert back.quantity == law.quantity and back.initial == law.initial
    np.testing.assert_array_equal(back(T), law(T))
