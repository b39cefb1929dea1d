"""Regression tests for the gaps left in issue 12 (trustworthy results).

Each test failed before its fix. Numeric results are compared with independent computations
(tests/reference_solver.py, closed forms), diagnostics with what a single run of the same
dimensions says.
"""

from __future__ import annotations

import itertools
import re
from pathlib import Path

import numpy as np
import pytest

import mechc

ROOT = Path(__file__).resolve().parent.parent
EX = ROOT / "examples"

# -- 1. every batch design gets a single run's model checks ---------------------------------

GEARS = """mechanism g2 {
    param z1 = 20
    param z2 = 40
    param m1 = 2 mm
    param m2 = 2 mm
    param cd = 60 mm

    ground O1 = (0, 0)
    ground O2 = (cd, 0)
    point  P1 = O1 + polar(15 mm, 90 deg)
    point  P2 = O2 + polar(30 mm, 90 deg)

    wheel pinion center O1 teeth z1 module m1 carries [P1]
    wheel gear   center O2 teeth z2 module m2 carries [P2]
    mesh  pinion with gear external

    drive motor rotary at O1 from ground to P1 { speed 120 rpm }
}
"""


def _single(source: str, values: dict) -> tuple[str, str] | None:
    """(code, message) of the first error a single run with ``values`` gets, or None."""
    for name, v in values.items():
        source, n = re.subn(rf"(param {name}\s*=\s*)[^\n]*?(\s*(mm)?)\n",
                            lambda m, v=v: f"{m.group(1)}{v!r}{m.group(2)}\n", source, count=1)
        assert n == 1, name
    try:
        mechc.loads(source)
    except mechc.MechcError as exc:
        d = exc.diagnostics[0]
        return d.code, d.message
    return None


def _batch_vs_single(source: str, path: Path, grid: dict) -> int:
    path.write_text(source, encoding="utf-8")
    m = mechc.load(path)
    combos = list(itertools.product(*grid.values()))
    params = {n: [c[i] for c in combos] for i, n in enumerate(grid)}
    r = m.simulate(steps=4, params=params, allow_partial=True, check_ranges=False)
    bad = {x["design"]: x for x in r.metadata["invalid_designs"]}
    rejected = 0
    for d, c in enumerate(combos):
        values = dict(zip(grid, c))
        single = _single(source, values)
        got = bad.get(d)
        if single is None:
            assert got is None, (values, got)
            assert r.valid[d].all(), values
            continue
        rejected += 1
        assert got is not None, (values, single)
        # the same check, the same words (the batch adds nothing but "design d (...)")
        assert (got["code"], got["message"]) == single, (values, got, single)
        assert not r.valid[d].any()
    return rejected


def test_batch_gears_get_the_single_runs_mesh_checks(tmp_path):
    """Batches that vary teeth and modules: module mismatch (M0526), negative tooth counts
    (M0518: the radius m·z/2 is positive when both are negative), centre distance (M0515)."""
    n = _batch_vs_single(GEARS, tmp_path / "g2.mech", {
        "z1": [20, -20, 21], "m1": [2, -2, 3], "cd": [60, 61, 0]})
    assert n > 10


def test_batch_internal_pair_of_equal_wheels_is_m0519(tmp_path):
    """A ring and a pinion of one size: the single run says M0519 (an internal mesh needs two
    sizes), the batch said M0515 from its own copy of the mesh check."""
    src = (EX / "planetary.mech").read_text(encoding="utf-8")
    n = _batch_vs_single(src, tmp_path / "planetary.mech", {
        "z_ring": [80, 20, 40], "z_planet": [20, 40], "mod": [1, 2]})
    assert n >= 4


def test_batch_module_mismatch_raises_the_full_diagnostic(tmp_path):
    p = tmp_path / "g2.mech"
    p.write_text(GEARS, encoding="utf-8")
    m = mechc.load(p)
    with pytest.raises(mechc.SimulationError) as info:
        m.simulate(steps=4, params={"m2": [2.0, 3.0]})
    d = info.value.diagnostics[0]
    assert d.code == "M0526"
    assert d.message.startswith("design 1 (`m2` = 3): gears `pinion` and `gear` cannot mesh")
    assert "2 mm and 3 mm" in d.message and len(d.secondary) == 2
    ok = m.simulate(steps=4, params={"m2": [2.0, 2.0], "m1": [2.0, 2.0]})
    assert ok.valid.all()


# -- 4. the move from the sketch to sample 0 is checked as any other -------------------------

from block_solvers import block_solver  # noqa: E402, F401  (autouse: both block solvers)
from reference_solver import solve_reference  # noqa: E402  (tests/ is on the path)
from test_branches import PARALLELOGRAM, TRIAD14, triad  # noqa: E402


@pytest.mark.parametrize("law", ["angle = 200 deg", "angle = -20 deg",
                                 "angle = initial + 170 deg + 10 deg/s * t"])
def test_a_first_sample_past_a_change_point_from_the_sketch_is_m0607(law):
    """The parallelogram sketched at 90° with its law at t = 0 beyond 180° (or below 0°): its
    links line up on the way from the sketch, where it can go on as a parallelogram or an
    antiparallelogram. Sample 0 used to be solved by one unchecked Newton jump, silently in
    one of them."""
    mech = mechc.loads(PARALLELOGRAM.replace("{ speed 60 rpm }", "{ " + law + " }"))
    with pytest.raises(mechc.SimulationError) as err:
        mech.simulate(steps=3, duration=1)
    d = err.value.diagnostics[0]
    assert d.code == "M0607" and "sample 0" in d.message
    assert "from the sketch" in " ".join(d.notes)
    # item 5: the links that line up, where, and what to change
    assert re.search(r"`(crank|coupler|rocker)` and `(coupler|rocker)` line up at `[AB]`",
                     d.message)
    near = float(re.search(r"near `d` = (-?[0-9.]+) deg", d.message).group(1))
    assert min(abs(near - 180), abs(near)) < 0.5, d.message  # to the finest sub-step
    assert "change the length of" in d.help


@pytest.mark.parametrize("law", ["angle = 200 deg", "angle = initial + 170 deg",
                                 "angle = initial - 150 deg + 90 deg/s * t"])
def test_a_first_sample_far_from_the_sketch_keeps_the_triads_assembly(law):
    """The triad (crank 14) with its first sample far from the sketch: every sample agrees
    with the reference solver's continuation in fine steps from the sketch."""
    mech = triad(law, TRIAD14)
    r = mech.simulate(steps=4, duration=1)
    assert r.valid.all()
    # the reference reaches t = 0 from the sketch by continuation in 3° sub-steps
    ref = solve_reference(mech.model, r.times)
    assert ref["valid"].all()
    assert np.abs(ref["P"] - r.P).max() < 1e-7 * np.abs(ref["P"]).max()


def test_a_plan_without_sketch_inputs_still_runs():
    """A plan written before the blocks recorded their sketched inputs (older JSON) runs as
    before: sample 0 from the sketch pose, unchecked."""
    import dataclasses

    from mechc.runtime.execute import run_plan

    mech = mechc.loads(TRIAD14)
    plan = mech.plan
    step = next(s for s in plan.steps if s.kind.value == "numeric")
    names = plan.const_names
    keep = tuple(c for c in step.consts if ".sketch" not in names[c])
    assert len(keep) < len(step.consts)
    old = dataclasses.replace(plan, steps=tuple(dataclasses.replace(s, consts=keep)
                                                if s is step else s for s in plan.steps))
    times = np.linspace(0, 1, 8)
    a, b = run_plan(old, times), run_plan(plan, times)
    assert a.valid.all() and np.abs(a.P - b.P).max() < 1e-9


# -- 2. at the precision edge the refusal is for precision, and what can be solved is -------


def _scaled(path: Path, k: float, off: float) -> str:
    """The example with every point placed explicitly at ``off + k·(x, y)`` of its sketch."""
    src = path.read_text(encoding="utf-8")
    pos = {p.name: (p.x, p.y) for p in mechc.load(path).model.points}

    def place(mt):
        x, y = pos[mt.group(2)]
        return f"    {mt.group(1)} {mt.group(2)} = ({off + k * x!r}, {off + k * y!r})"

    src = re.sub(r"^\s*(ground|joint|point)\s+(\w+)\s*=.*$", place, src, flags=re.M)
    return re.sub(r"^\s*(simulate|param).*$", "", src, flags=re.M)


@pytest.mark.parametrize("example", ["class3_triad", "offset_slider_crank", "quick_return",
                                     "inverted_slider_crank", "scotch_yoke", "fourbar"])
@pytest.mark.parametrize("k,off", [(1e-4, 1e6), (1e-9, 1.0)])
def test_a_mechanism_near_the_precision_edge_is_solved_to_its_precision(example, k, off):
    """10⁻⁸ of its distance from the origin across (the triad: 1.6 cm at 1 km; 1.6·10⁻⁷ at 1
    unit) is still resolvable: the triad's block used to fail there (M0602, its bodies turned
    about the origin, 10⁸ of their size away), the slots' ends were "at the same place"
    (M0506, a tolerance of 10⁻⁷ of the distance from the origin, not of the size). Each result
    agrees with the unscaled run to the rounding of its coordinates."""
    base = mechc.load(EX / f"{example}.mech").simulate(steps=60, duration=1)
    r = mechc.loads(_scaled(EX / f"{example}.mech", k, off)).simulate(steps=60, duration=1)
    assert r.valid.all() and base.valid.all()
    size = np.ptp(base.P.reshape(-1, 2), axis=0).max()
    err = np.abs((r.P - off) / k - base.P).max() / size
    # the coordinates' rounding is 2⁻⁵² of `off`, 10⁻⁸ of the size here: a few 10⁻⁶ at most
    assert err < 1e-5


def test_a_triad_too_far_out_for_double_precision_is_m0608_not_m0602():
    """The brief's case: the triad about 5·10⁻³ mm across, 1 km (10⁶ mm) from the origin."""
    k = 5e-3 / 130
    with pytest.raises(mechc.SimulationError) as err:
        mechc.loads(_scaled(EX / "class3_triad.mech", k, 1e6)).simulate(steps=20)
    assert err.value.diagnostics[0].code == "M0608"
    with pytest.raises(mechc.MechcError) as err2:  # 10 times smaller: the sketch itself
        mechc.loads(_scaled(EX / "class3_triad.mech", k / 10, 1e6))
    assert err2.value.diagnostics[0].code == "M0528"


# -- 3. M0606 says overflow where it is one ---------------------------------------------------

_SWING = """mechanism swing {{
    ground O = (0, 0)
    joint  A = (0, 20)
    link crank = [O, A]
    drive motor rotary at O from ground to A {{ angle = {law} }}
}}
"""


@pytest.mark.parametrize("law,part", [
    # (an angle that grows smoothly is refused earlier, M0609: these overflow at once)
    ("90 deg + 1 deg * (exp(1000 * t / 1 s) - exp(1000 * t / 1 s))", "`exp` of"),
    ("90 deg + 1e300 deg * (1e300 * t / 1 s)", "a product"),
    ("90 deg + 0 deg * (10 ^ (400 * t / 1 s))", "a power")])
def test_an_overflowing_schedule_is_called_an_overflow(law, part):
    mech = mechc.loads(_SWING.format(law=law))
    with pytest.raises(mechc.SimulationError) as err:
        mech.simulate(steps=10, duration=1)
    d = err.value.diagnostics[0]
    assert d.code == "M0606" and "overflows" in d.message
    assert part in d.notes[0] and "left its domain" not in d.notes[0]
    assert "1e308" in d.help


def test_a_schedule_outside_its_domain_still_says_so():
    mech = mechc.loads(_SWING.format(law="90 deg + asin(2 * t / 1 s - 0.5)"))
    with pytest.raises(mechc.SimulationError) as err:
        mech.simulate(steps=10, duration=1)
    d = err.value.diagnostics[0]
    assert d.code == "M0606" and "left its domain" in d.notes[0]


def test_a_batch_design_whose_schedule_overflows_gets_the_single_runs_m0606():
    """It used to be rejected whole before running ("the value of drive `motor` is not a
    finite number", M0404), where a single run says M0606 at the sample, and keeps the samples
    before it with allow_partial."""
    src = "param g = 1\n" + _SWING.format(
        law="90 deg + 1 deg * (exp(g * t / 1 s) - exp(g * t / 1 s))")
    mech = mechc.loads(src)
    with pytest.raises(mechc.SimulationError) as err:
        mech.simulate(steps=10, duration=1, params={"g": [1.0, 1000.0]})
    d = err.value.diagnostics[0]
    assert d.code == "M0606" and "in design 1" in d.message and "overflows" in d.message
    r = mech.simulate(steps=10, duration=1, params={"g": [1.0, 1000.0]}, allow_partial=True)
    one = mechc.loads(src.replace("g = 1\n", "g = 1000\n")).simulate(
        steps=10, duration=1, allow_partial=True)
    assert (r.valid[1] == one.valid).all() and r.valid[0].all()
    assert np.allclose(r.P[1][one.valid], one.P[one.valid])


# -- 7. found by trying to break it ------------------------------------------------------------


@pytest.mark.parametrize("law", ["angle = initial + 1e300 deg * t / 1 s", "speed 1e12 rpm"])
def test_a_drive_angle_too_large_to_place_is_m0609_not_valid_noise(law):
    """`initial + 1e300 deg * t` gave every sample valid, at angles whose direction is
    rounding (doubles 10²⁸¹ rad apart there)."""
    mech = mechc.loads(_SWING.format(law="0 deg").replace("{ angle = 0 deg }", "{ " + law + " }"))
    with pytest.raises(mechc.SimulationError) as err:
        mech.simulate(steps=5, duration=1)
    d = err.value.diagnostics[0]
    assert d.code == "M0609" and "sample 1" in d.message
    r = mech.simulate(steps=5, duration=1, allow_partial=True)
    assert r.valid[0] and not r.valid[1:].any() and np.isnan(r.P[1:]).all()
    fine = mechc.loads(_SWING.format(law="0 deg").replace("{ angle = 0 deg }",
                                                          "{ speed 1e6 rpm }"))
    assert fine.simulate(steps=5, duration=1).valid.all()  # 2·10⁴ rad: fine


@pytest.mark.parametrize("law", ["angle = initial - 170 deg + 45 deg/s * t",
                                 "angle = initial + 120 deg + 45 deg/s * t"])
def test_wheels_after_a_block_keep_their_turns_from_the_sketch(law):
    """wheel_linkage_1 with its twist starting far from the sketch: the block turns `w3` by
    200°, and the gear train after it (w3 → w2 → w1) read w3's angle from its points, taking
    the turn nearest the sketch: `M1` on w1 was placed a quarter turn off (16 mm), all samples
    valid. The block now records the angles it followed."""
    mech = mechc.loads((EX / "wheel_linkage_1.mech").read_text(encoding="utf-8")
                       .replace("{ speed 45 deg/s }", "{ " + law + " }"))
    r = mech.simulate(steps=12, duration=1)
    ref = solve_reference(mech.model, r.times, wheel_angles=True)
    assert ref["valid"].all() and r.valid.all()
    assert np.abs(r.P - ref["P"]).max() < 1e-7 * 100
    assert np.abs(r.wheel_angles - ref["wheel_angles"]).max() < 1e-7


_GEARED_DRAG = (EX / "drag_link.mech").read_text(encoding="utf-8").replace(
    "link output_crank = [O4, B]", """link output_crank = [O4, B]
    ground O5 = (frame_len + 3 cm, 0)
    joint  M = O5 + (0, 1 cm)
    wheel g1 center O4 radius 1 cm on output_crank
    wheel g2 center O5 radius 2 cm carries [M]
    mesh g1 with g2""")


@pytest.mark.parametrize("law", ["angle = initial + 360 deg + 180 deg/s * t",
                                 "angle = initial - 540 deg + 180 deg/s * t",
                                 "angle = initial + 200 deg + 180 deg/s * t"])
def test_a_run_that_starts_turns_from_the_sketch_turns_its_gears_as_far(law):
    """A drag link (both cranks turn fully) with a gear on its output crank meshing a gear of
    twice its size: the crank's law starts one turn (or one and a half) past the sketch. The
    output crank turned with it, so the big gear turned half a turn: `M` on it was placed 2 cm
    off (the output crank's angle was read from its points, the turn nearest the sketch),
    every sample valid. The run now leads in from the sketch."""
    mech = mechc.loads(_GEARED_DRAG.replace("{ speed 30 rpm }", "{ " + law + " }"))
    r = mech.simulate(steps=40, duration=1)
    ref = solve_reference(mech.model, r.times, wheel_angles=True)
    assert ref["valid"].all() and r.valid.all()
    assert np.abs(r.P - ref["P"]).max() < 1e-9
    assert np.abs(r.wheel_angles - ref["wheel_angles"]).max() < 1e-9


def test_a_start_too_many_turns_from_the_sketch_is_m0611_where_turns_matter():
    """Where whole turns matter (a gear train read from a crank's points), a start 10 000
    turns out is refused; where they do not (a four-bar, or gears turned by the drive itself)
    it runs."""
    far = "angle = initial + 3600000 deg + 180 deg/s * t"
    mech = mechc.loads(_GEARED_DRAG.replace("{ speed 30 rpm }", "{ " + far + " }"))
    with pytest.raises(mechc.SimulationError) as err:
        mech.simulate(steps=20, duration=1)
    assert err.value.diagnostics[0].code == "M0611"
    r = mech.simulate(steps=20, duration=1, allow_partial=True)
    assert not r.valid.any() and np.isnan(r.P).all()
    for name, drive in (("fourbar", "{ speed 60 rpm }"), ("gear_pair", "{ speed 120 rpm }")):
        src = (EX / f"{name}.mech").read_text(encoding="utf-8").replace(drive, "{ " + far + " }")
        assert mechc.loads(src).simulate(steps=20, duration=1).valid.all()


def test_a_gap_on_the_way_from_the_sketch_does_not_stop_a_strict_run():
    """The triad with a crank of 16 cannot assemble between about 150° and 210°; started at
    240° it is reached after that gap on the way from the sketch, as after a gap between
    samples: a run without allow_partial said M0602 at sample 0, one with it said valid."""
    mech = triad("angle = initial + 150 deg + 60 deg/s * t",
                 TRIAD14.replace("polar(14, 90 deg)", "polar(16, 90 deg)"))
    a = mech.simulate(steps=10, duration=1)
    b = mech.simulate(steps=10, duration=1, allow_partial=True)
    assert a.valid.all() and b.valid.all()
    ref = solve_reference(mech.model, a.times)
    assert np.abs(ref["P"] - a.P).max() < 1e-9 * 130
