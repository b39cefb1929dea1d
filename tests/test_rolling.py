"""Gears and belts in the runtime: the rolling relation against closed forms (Willis, speed
ratios over many turns) and against the brute-force reference solver."""

import math
from pathlib import Path

import numpy as np
import pytest
from reference_solver import solve_reference

import mechc

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def angles(r, name):
    return r.wheel_angles[:, r.wheel_names.index(name)]


def test_gear_pair_turns_at_minus_r1_over_r2_for_many_turns():
    m = mechc.loads("""
mechanism g {
    ground O1 = (0, 0); ground O2 = (60, 0); joint M = (0, 10); joint N = (60, 15)
    wheel a center O1 radius 20 carries [M]
    wheel b center O2 radius 40 carries [N]
    mesh a with b
    drive d rotary at O1 from ground to M { speed 600 rpm }
}""")
    r = m.simulate(steps=20000, duration=10.0)  # 100 turns of the driving gear
    th1, th2 = angles(r, "a"), angles(r, "b")
    assert abs(th1[-1] - th1[0]) > 99 * 2 * math.pi
    assert np.abs(th2 - (-(20 / 40) * th1)).max() < 1e-9 * np.abs(th1).max()
    # a point on the driven gear sits where its angle says
    N = r.point("N")
    expect = np.stack([60 + 15 * np.cos(np.pi / 2 + th2), 15 * np.sin(np.pi / 2 + th2)], 1)
    assert np.abs(N - expect).max() < 1e-9


@pytest.mark.parametrize("kind, ratio", [("open", 0.5), ("crossed", -0.5)])
def test_belt_keeps_its_ratio_without_drift(kind, ratio):
    m = mechc.loads(f"""
mechanism b {{
    ground O1 = (0, 0); ground O2 = (100, 0); joint M = (0, 10)
    wheel a center O1 radius 20 carries [M]
    wheel b center O2 radius 40
    belt a with b {kind}
    drive d rotary at O1 from ground to M {{ speed 600 rpm }}
}}""")
    r = m.simulate(steps=20000, duration=10.0)
    th1, th2 = angles(r, "a"), angles(r, "b")
    assert np.abs(th2 - ratio * th1).max() < 1e-9 * np.abs(th1).max()


def test_willis_fixed_sun_planet_on_a_driven_arm():
    mech = mechc.load(ROOT.parent / "shared" / "spec" / "examples" / "planetary.mech") \
        if (ROOT.parent / "shared").is_dir() else None
    if mech is None:
        pytest.skip("../shared is not here")
    r = mech.simulate(steps=7200, duration=20.0)
    arm = np.unwrap(np.arctan2(r.point("A")[:, 1], r.point("A")[:, 0]))
    arm -= arm[0]
    planet = angles(r, "planet")
    # Willis with the sun fixed: the planet turns (1 + r_sun / r_planet) times the arm
    assert np.abs(planet - (1 + 20 / 10) * arm).max() < 1e-9 * np.abs(arm).max()


def test_willis_planetary_with_a_ring():
    r = mechc.load(EXAMPLES / "planetary.mech").simulate(steps=3600, duration=10.0)
    model = mechc.load(EXAMPLES / "planetary.mech").model
    radius = {w.name: w.radius for w in model.wheels}
    assert "ring" in r.wheel_names
    arm = r.Phi[1] - r.Phi[1][0]
    # the ring turns at (1 + r_sun / r_ring) times the carrier when the sun is fixed
    ring = angles(r, "ring")
    assert np.abs(ring - (1 + radius["sun"] / radius["ring"]) * arm).max() < 1e-9 * 100


@pytest.mark.parametrize("name", ["planetary", "belt_drive", "gear_pair", "geared_five_bar",
                                  "crossed_belt", "differential", "hypocycloid",
                                  "wheel_linkage_1", "wheel_linkage_2"])
def test_gear_examples_against_the_reference(name):
    mech = mechc.load(EXAMPLES / f"{name}.mech")
    r = mech.simulate(steps=120)
    ref = solve_reference(mech.model, r.times, wheel_angles=True)
    assert r.valid.all() and ref["valid"].all()
    assert np.abs(ref["P"] - r.P).max() < 1e-8 * max(1.0, np.abs(r.P).max())
    assert np.nanmax(np.abs(ref["wheel_angles"] - r.wheel_angles)) < 1e-8


@pytest.mark.parametrize("name", ["planetary", "belt_drive", "gear_pair", "geared_five_bar",
                                  "crossed_belt", "differential", "hypocycloid",
                                  "wheel_linkage_1", "wheel_linkage_2"])
def test_rolling_condition_holds_at_every_sample(name):
    """Arc lengths rolled: r1·(θ1 − φ) ± r2·(θ2 − φ) stays at its sketched value."""
    mech = mechc.load(EXAMPLES / f"{name}.mech")
    m = mech.model
    r = mech.simulate(steps=400)
    for pair in m.pairs:
        w1, w2 = m.wheels[pair.first], m.wheels[pair.second]
        c1, c2 = r.P[:, w1.center], r.P[:, w2.center]
        phi = np.unwrap(np.arctan2(c2[:, 1] - c1[:, 1], c2[:, 0] - c1[:, 0]))
        p0 = m.points[w1.center], m.points[w2.center]
        phi0 = math.atan2(p0[1].y - p0[0].y, p0[1].x - p0[0].x)
        phi += 2 * math.pi * round((phi0 - phi[0]) / (2 * math.pi))
        sign = 1 if pair.kind.value in (0, 3) else -1
        t1 = angles(r, w1.name)
        t2 = angles(r, w2.name)
        rolled = w1.radius * (t1 - phi) + sign * w2.radius * (t2 - phi)
        start = w1.radius * (0 - phi0) + sign * w2.radius * (0 - phi0)
        assert np.abs(rolled - start).max() < 1e-9 * max(1.0, np.abs(rolled).max())


def _unwrapped_angle(v):
    a = np.unwrap(np.arctan2(v[:, 1], v[:, 0]))
    return a - a[0]


@pytest.mark.parametrize("sun_rpm, arm_rpm", [(60, -20), (60, 0), (0, 30), (45, 45)])
def test_willis_differential_two_inputs(sun_rpm, arm_rpm):
    """(θ_ring − θ_arm) / (θ_sun − θ_arm) = −r_sun / r_ring, for any pair of inputs: a fixed
    carrier (arm 0), a fixed sun (sun 0) and both turning together (a locked train)."""
    src = (EXAMPLES / "differential.mech").read_text()
    src = src.replace("speed 60 rpm", f"speed {sun_rpm} rpm").replace(
        "speed -20 rpm", f"speed {arm_rpm} rpm")
    r = mechc.loads(src).simulate(steps=3600, duration=10.0)
    t = r.times
    sun = 2 * np.pi * sun_rpm / 60 * t
    arm = 2 * np.pi * arm_rpm / 60 * t
    ring = arm + (-20 / 40) * (sun - arm)
    planet = arm - (20 / 10) * (sun - arm)  # the planet seen from the arm turns opposite
    assert np.abs(angles(r, "ring") - ring).max() < 1e-9 * max(1.0, np.abs(ring).max())
    assert np.abs(angles(r, "planet") - planet).max() < 1e-9 * max(1.0, np.abs(planet).max())


def test_hypocycloid_traces_its_curve():
    r = mechc.load(EXAMPLES / "hypocycloid.mech").simulate()
    phi = 2 * np.pi * r.times  # the arm, from 0 at 60 rpm
    R, rr = 60.0, 20.0
    x = (R - rr) * np.cos(phi) + rr * np.cos((R - rr) / rr * phi)
    y = (R - rr) * np.sin(phi) - rr * np.sin((R - rr) / rr * phi)
    assert np.abs(r.point("P") - np.stack([x, y], 1)).max() < 1e-9
    # three cusps on the ring: the pen touches radius 60 three times a turn
    radius = np.hypot(*r.point("P").T)
    assert np.sum(np.isclose(radius, 60.0, atol=1e-9)) == 3


def test_the_two_wheel_and_linkage_systems_take_different_paths():
    """The paper's Fig. 7 and Fig. 8: the same parts, the left drive moved, other solving paths.
    Both are closed form since the planner eliminates the angles' linear relations."""
    one = mechc.load(EXAMPLES / "wheel_linkage_1.mech").plan
    two = mechc.load(EXAMPLES / "wheel_linkage_2.mech").plan
    kinds1 = [s.kind.value for s in one.steps]
    kinds2 = [s.kind.value for s in two.steps]
    assert kinds1 != kinds2 and "numeric" not in kinds1 + kinds2
    # system 1 closes its linkage loop (w3 and rod turn as one about C3) and passes the angle
    # down the gear train
    assert kinds1.count("roll") == 2 and kinds1.count("cluster") == 1
    # system 2 turns the wheels, the arm and the rod as one frame about O1
    assert kinds2 == ["cluster"]


def test_willis_fixed_ring():
    """A ring fixed to ground, the arm driven: the sun turns (1 + r_ring / r_sun) times the arm."""
    r = mechc.loads("""
mechanism fixed_ring {
    ground O = (0, 0)
    joint  S = (0, 10)
    joint  A = (30, 0)
    wheel ring   center O radius 50 on ground
    wheel sun    center O radius 10 carries [S]
    link  arm    = [O, A]
    wheel planet center A radius 20
    mesh  sun with planet external
    mesh  ring with planet internal
    drive d rotary at O from ground to A { speed 30 rpm }
}""").simulate(steps=3600, duration=10.0)
    arm = np.pi * r.times
    assert np.abs(angles(r, "sun") - (1 + 50 / 10) * arm).max() < 1e-9 * (6 * np.pi * 10)


def test_gear_trains_with_too_few_or_too_many_drives_name_the_wheels():
    free = mechc.compile_text("""
mechanism g {
    ground O1 = (0, 0); ground O2 = (30, 0); joint M = (0, 5); joint N = (30, 5)
    wheel a center O1 radius 20 carries [M]
    wheel b center O2 radius 10 carries [N]
    mesh a with b
}""")
    (d,) = [d for d in free.diagnostics if d.code == "M0301"]
    assert "wheels `a` and `b`" in d.notes[0]
    both = mechc.compile_text("""
mechanism g {
    ground O1 = (0, 0); ground O2 = (30, 0); joint M = (0, 5); joint N = (30, 5)
    wheel a center O1 radius 20 carries [M]
    wheel b center O2 radius 10 carries [N]
    mesh a with b
    drive da rotary at O1 from ground to M { speed 60 rpm }
    drive db rotary at O2 from ground to N { speed 60 rpm }
}""")
    (d,) = [d for d in both.diagnostics if d.code == "M0304"]
    assert "`db`" in d.message


def test_a_drive_that_starts_whole_turns_from_the_sketch_keeps_them_in_the_train():
    m = mechc.loads("""
mechanism g {
    ground O1 = (0, 0); ground O2 = (50, 0); joint M = (0, 10); joint N = (50, 15)
    wheel a center O1 radius 20 carries [M]
    wheel b center O2 radius 30 carries [N]
    mesh a with b
    drive d rotary at O1 from ground to M { angle = initial + 720 deg + 360 deg/s * t }
}""")
    r = m.simulate(steps=36)
    th1 = 4 * np.pi + 2 * np.pi * r.times
    assert np.abs(angles(r, "a") - th1).max() < 1e-9
    assert np.abs(angles(r, "b") - (-(20 / 30) * th1)).max() < 1e-9
    ref = solve_reference(m.model, r.times)
    assert np.abs(ref["P"] - r.P).max() < 1e-8


def test_a_fast_drive_with_gears_asks_for_more_samples():
    m = mechc.loads("""
mechanism g {
    ground O1 = (0, 0); ground O2 = (50, 0); joint M = (0, 10)
    wheel a center O1 radius 20 carries [M]
    wheel b center O2 radius 30
    mesh a with b
    drive d rotary at O1 from ground to M { speed 288 deg/s }
}""")
    with pytest.raises(mechc.SimulationError, match="M0605"):
        m.simulate(steps=10, duration=10.0)


def test_designs_that_break_a_model_check_are_not_valid():
    m = mechc.loads("""
param r1 = 20 mm
mechanism gp {
    ground O1 = (0, 0); ground O2 = (60, 0); joint M = (0, 5); joint N = (60, 5)
    wheel a center O1 radius r1 carries [M]
    wheel b center O2 radius 40 carries [N]
    mesh a with b
    drive d rotary at O1 from ground to M { speed 60 rpm }
}""")
    r = m.simulate(steps=10, params={"r1": [20, 35]}, allow_partial=True)
    assert r.valid[0].all() and not r.valid[1].any()
    with pytest.raises(mechc.SimulationError, match="M0515"):
        m.simulate(steps=10, params={"r1": [20, 35]})


def test_a_carrier_that_starts_whole_turns_from_the_sketch_keeps_them_in_the_planet():
    text = """
mechanism planetary {
    ground O = (0, 0)
    joint  A = (30, 0)
    point  M = (30, 10)
    link  arm = [O, A]
    wheel sun    center O radius 20 on ground
    wheel planet center A radius 10 carries [M]
    mesh  sun with planet external
    drive spin rotary at O from ground to A { angle = initial + 720 deg + 180 deg/s * t }
}"""
    m = mechc.loads(text)
    r = m.simulate(steps=90)
    arm = 4 * np.pi + np.pi * r.times
    assert np.abs(angles(r, "planet") - 3 * arm).max() < 1e-9
    ref = solve_reference(m.model, r.times)
    assert np.abs(ref["P"] - r.P).max() < 1e-8


EPICYCLIC = """
mechanism carrier_out {
    ground O = (0, 0)
    joint  S = (0, 10)
    joint  K = (0, 48)
    joint  A = (30, 0)
    point  M = (30, 12)
    link  sun_shaft  = [O, S]
    link  ring_shaft = [O, K]
    link  arm        = [O, A]
    wheel sun    center O radius 10 on sun_shaft
    wheel ring   center O radius 50 on ring_shaft
    wheel planet center A radius 20 carries [M]
    mesh  sun with planet external
    mesh  ring with planet internal
    drive s rotary at O from ground to S { speed SUN rpm }
    drive r rotary at O from ground to K { speed RING rpm }
}"""


@pytest.mark.parametrize("sun_rpm, ring_rpm", [(60, 0), (60, -20), (0, 30), (45, 45), (-600, 7)])
def test_carrier_and_planet_from_a_driven_sun_and_ring_in_closed_form(sun_rpm, ring_rpm):
    """Sun and ring given (either may stand still), the carrier and planet unknown: one
    EPICYCLIC step solves both from the two rolling relations. Willis:
    (θ_sun − θ_arm) / (θ_ring − θ_arm) = −r_ring / r_sun, and the planet seen from the arm turns
    −r_sun / r_planet times the sun seen from the arm; also against the reference solver."""
    mech = mechc.loads(EPICYCLIC.replace("SUN", str(sun_rpm)).replace("RING", str(ring_rpm)))
    kinds = [s.kind.value for s in mech.plan.steps]
    assert "epicyclic" in kinds and "numeric" not in kinds
    r = mech.simulate(steps=3600, duration=10.0)
    t = r.times
    sun = 2 * np.pi * sun_rpm / 60 * t
    ring = 2 * np.pi * ring_rpm / 60 * t
    arm = (10 * sun + 50 * ring) / 60
    planet = arm - (10 / 20) * (sun - arm)
    A = r.point("A")
    got_arm = np.unwrap(np.arctan2(A[:, 1], A[:, 0]))
    scale = max(1.0, np.abs(sun).max(), np.abs(ring).max())
    assert np.abs(got_arm - arm).max() < 1e-9 * scale
    assert np.abs(angles(r, "planet") - planet).max() < 1e-9 * scale
    assert np.abs(np.hypot(*(r.point("M") - A).T) - 12).max() < 1e-9
    if abs(sun_rpm) < 100:  # the reference solver follows slow trains sample by sample
        some = slice(0, 3600, 90)
        ref = solve_reference(mech.model, t[some])
        assert np.nanmax(np.abs(ref["P"] - r.P[some])) < 1e-7


def test_a_second_planet_meshing_with_the_sun_only_turns_as_the_first():
    """The ring mesh of a second planet repeats its sun mesh (M0303 with a note saying so);
    without it the second planet turns exactly as the first (Willis for both)."""
    both = """
mechanism two_planets {
    ground O  = (0, 0)
    joint  S  = (0, 10)
    joint  A  = (30, 0)
    joint  A2 = (-30, 0)
    link  sun_shaft = [O, S]
    link  arm       = [O, A, A2]
    wheel sun     center O  radius 20 on sun_shaft
    wheel ring    center O  radius 40 on ground
    wheel planet  center A  radius 10
    wheel planet2 center A2 radius 10
    mesh  sun  with planet external
    mesh  ring with planet internal
    mesh  sun  with planet2 external
    mesh  ring with planet2 internal
    drive input rotary at O from ground to S { speed 90 rpm }
}"""
    from mechc.compiler import compile_text

    r = compile_text(both)
    (d,) = [d for d in r.diagnostics if d.is_error]
    assert d.code == "M0303" and any("second planet" in n for n in d.notes)
    one = mechc.loads(both.replace("    mesh  ring with planet2 internal\n", ""))
    res = one.simulate(steps=720, duration=2.0)
    sun = 3 * np.pi * res.times
    arm = sun * 20 / 60
    planet = arm - 2.0 * (sun - arm)
    for name in ("planet", "planet2"):
        assert np.abs(angles(res, name) - planet).max() < 1e-9 * np.abs(sun).max()
