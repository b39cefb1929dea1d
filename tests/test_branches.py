"""Numeric blocks keep their assembly whatever the sampling (issue 12, items 1 and 3).

Every result is checked against the brute-force solver in ``reference_solver.py`` (its own
continuation, sub-stepped at 3°), never against mechc's own output: at any sampling density, in
a single run, a batch of designs and with ``allow_partial``; a genuine singular position (a
parallelogram's change point) is an M0607 error, never a silent switch; a sketch drawn 10⁻¹¹ of
the unit across is solved as exactly as one 100 units across, and one double precision cannot
resolve is refused with M0608.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from block_solvers import block_solver  # noqa: F401  (autouse: both block solvers)
from reference_solver import solve_reference

import mechc

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
TRIAD = (EXAMPLES / "class3_triad.mech").read_text()
#: the issue's triad: the crank lengthened to 14, where near crank 182° both assemblies of the
#: triad are close and a coarse continuation used to jump to the other one
TRIAD14 = TRIAD.replace("polar(10, 90 deg)", "polar(14, 90 deg)")


def triad(law: str = "speed 60 rpm", text: str = TRIAD14) -> mechc.Mechanism:
    return mechc.loads(text.replace("{ speed 60 rpm }", "{ " + law + " }"))


def against_reference(mech, result, every: int = 1, tol: float = 1e-7) -> None:
    ref = solve_reference(mech.model, result.times[::every])
    assert ref["valid"].all()
    P = result.P[::every]
    size = np.abs(ref["P"]).max()
    assert np.abs(ref["P"] - P).max() < tol * size


def test_a_coarse_run_keeps_the_triad_on_its_assembly():
    """720 samples over two turns: one turn later the plate is back where it started (it was
    47 mm away), and every tenth sample agrees with the reference."""
    mech = triad()
    r = mech.simulate(steps=720, duration=2)
    assert r.valid.all()
    P = r.point("P")
    assert np.hypot(*(P[360] - P[0])) < 1e-9
    against_reference(mech, r, every=10)


def test_a_reversing_drive_keeps_the_assembly():
    """A crank swung to 290° and back (360 samples): it used to come back in the other
    assembly, 47 mm away."""
    mech = triad("angle = initial + 100 deg * (1 - cos(360 deg/s * t))")
    r = mech.simulate(steps=360, duration=1)
    assert r.valid.all()
    P = r.point("P")
    assert np.hypot(*(P[-1] - P[0])) < 0.5  # one sample short of the start
    against_reference(mech, r, every=6)


BATCH = TRIAD.replace("mechanism class3_triad {", "param r = 10\nmechanism class3_triad {") \
    .replace("polar(10, 90 deg)", "polar(r, 90 deg)")


def test_a_batch_of_designs_keeps_every_design_on_its_assembly():
    mech = mechc.loads(BATCH)
    rs = mech.simulate(params={"r": [10.0, 14.0]}, steps=720, duration=2)
    assert rs.valid.all()
    for d, r in enumerate((10.0, 14.0)):
        one = mechc.loads(BATCH.replace("param r = 10", f"param r = {r}"))
        res = rs.design(d)
        P = res.point("P")
        assert np.hypot(*(P[360] - P[0])) < 1e-9
        against_reference(one, res, every=20)


PARALLELOGRAM = """
mechanism para {
    ground O2 = (0, 0); ground O4 = (60, 0)
    joint A = (0, 20)
    joint B = (60, 20)
    link crank = [O2, A]; link coupler = [A, B]; link rocker = [O4, B]
    drive d rotary at A from O2 to B { speed 60 rpm }
}
"""


@pytest.mark.parametrize("steps", [71, 72, 73, 360])
def test_a_change_point_is_an_error_not_a_silent_switch(steps):
    """A parallelogram (one numeric block: the drive is between two moving links) passes its
    change point, where it may go on as a parallelogram or as an antiparallelogram, at t =
    0.25 s; at 72 samples a sample lands on it exactly and the run used to switch there."""
    mech = mechc.loads(PARALLELOGRAM)
    with pytest.raises(mechc.SimulationError) as err:
        mech.simulate(steps=steps, duration=1)
    text = str(err.value)
    assert "M0607" in text and "`crank`, `coupler`, `rocker`" in text
    t = float(re.search(r"at t = ([0-9.]+) s", text).group(1))
    assert abs(t - 0.25) <= 1.5 / steps
    r = mech.simulate(steps=steps, duration=1, allow_partial=True)
    stop = int(np.argmin(r.valid))
    assert r.valid[:stop].all() and not r.valid[stop:].any()  # never followed past it
    assert abs(r.times[stop] - 0.25) <= 1.5 / steps
    ref = solve_reference(mech.model, r.times[:stop])
    assert np.abs(ref["P"] - r.P[:stop]).max() < 1e-7 * 80


def test_a_change_point_in_one_design_of_a_batch():
    """Design 0 turns its drive 60° (clear of the change point), design 1 a whole turn."""
    text = PARALLELOGRAM.replace("mechanism para {", "param turn = 360 deg\nmechanism para {") \
        .replace("{ speed 60 rpm }", "{ angle = initial + turn * t / 1 s }")
    mech = mechc.loads(text)
    turns = {"turn": np.radians([60.0, 360.0])}
    with pytest.raises(mechc.SimulationError, match=r"M0607.*in design 1, at t = 0\.25 s"):
        mech.simulate(params=turns, steps=72, duration=1)
    rs = mech.simulate(params=turns, steps=72, duration=1, allow_partial=True)
    assert rs.valid[0].all()
    assert rs.valid[1, :18].all() and not rs.valid[1, 18:].any()
    one = mechc.loads(text.replace("= 360 deg", "= 60 deg"))
    ref = solve_reference(one.model, rs.design(0).times)
    assert np.abs(ref["P"] - rs.P[0]).max() < 1e-7 * 80


@pytest.mark.parametrize("scale", [1e-11, 1e-15, 1e12])
def test_a_tiny_or_huge_sketch_is_solved_as_exactly(scale):
    """The triad drawn `scale` of the unit across: the Newton tolerance was absolute (10⁻¹²),
    so at 10⁻¹¹ it accepted poses 15 % off."""
    text = re.sub(r"\((\d+), (\d+)\)",
                  lambda m: f"({float(m.group(1)) * scale!r}, {float(m.group(2)) * scale!r})",
                  TRIAD).replace("polar(10,", f"polar({10 * scale!r},")
    mech = mechc.loads(text)
    r = mech.simulate(steps=90, duration=1)
    assert r.valid.all()
    ref = solve_reference(mechc.load(EXAMPLES / "class3_triad.mech").model, r.times)
    assert np.abs(ref["P"] * scale - r.P).max() < 1e-8 * 130 * scale


def test_a_block_double_precision_cannot_resolve_is_refused():
    """A triad a thousandth of a millimetre across placed a kilometre from the origin: the
    check lets it through, but rounding alone is 10⁻⁷ of the block's size; it is M0608, not a
    wrong answer or "no solution". Ten times smaller, the check itself refuses it (M0528)."""
    tiny = re.sub(r"\((\d+), (\d+)\)", lambda m: f"(1e6 + {m.group(1)}e-6, {m.group(2)}e-6)",
                  TRIAD).replace("polar(10, 90 deg)", "(1e6 + 0, 10e-6)")
    with pytest.raises(mechc.MechcError, match="M0528"):  # so small the check refuses it
        mechc.loads(tiny)
    text = re.sub(r"\((\d+), (\d+)\)", lambda m: f"(1e6 + {m.group(1)}e-5, {m.group(2)}e-5)",
                  TRIAD).replace("polar(10, 90 deg)", "(1e6 + 0, 10e-5)")
    mech = mechc.loads(text)
    with pytest.raises(mechc.SimulationError, match="M0608"):
        mech.simulate(steps=10)
    r = mech.simulate(steps=10, allow_partial=True)
    assert not r.valid.any()


FOURBAR_45 = """
mechanism f {{
    ground O2 = (0, 0); ground O4 = ({60}, 0)
    joint A = polar({45}, 90 deg)
    joint B = intersect(circle(A, {70}), circle(O4, {50}), left)
    link crank = [O2, A]; link coupler = [A, B]; link rocker = [O4, B]
    drive d rotary at O2 from ground to A {{ speed 60 rpm }}
}}"""
SLIDER_HIGH_RAIL = """
mechanism s {{
    ground O = (0, 0); ground R1 = ({40}, {60}); ground R2 = ({140}, {60})
    joint A = polar({25}, 90 deg)
    joint C = intersect(circle(A, {50}), line(R1, R2), near ({100}, {60}))
    link crank = [O, A]; link rod = [A, C]
    slot rail on ground from R1 to R2 carries C
    drive d rotary at O from ground to A {{ speed 60 rpm }}
}}"""


@pytest.mark.parametrize("text, a, b, length, k", [(FOURBAR_45, "A", "B", 70, 1e-11),
                                                   (SLIDER_HIGH_RAIL, "A", "C", 50, 1e-8)])
def test_closed_forms_refuse_the_same_samples_at_any_size(text, a, b, length, k):
    """A four-bar that is not Grashof and a slider whose rail is out of the rod's reach for part
    of the turn: drawn 10⁻¹¹ (10⁻⁸) of the unit across, the circle–circle and circle–line
    kernels' tolerances were absolute and accepted every sample (the coupler 25 % off). (Smaller
    still, the compile-time checks of "same point" decide; they are not the runtime's.)"""
    def fill(k: float) -> str:
        out = re.sub(r"\{(\d+)\}", lambda m: repr(float(m.group(1)) * k), text)
        return out.replace("{{", "{").replace("}}", "}")

    ref = mechc.loads(fill(1.0)).simulate(steps=36, allow_partial=True)
    assert 0 < ref.valid.sum() < 36
    r = mechc.loads(fill(k)).simulate(steps=36, allow_partial=True)
    assert (r.valid == ref.valid).all()
    d = np.hypot(*(r.point(b) - r.point(a))[r.valid].T)
    assert np.abs(d / k - length).max() < 1e-9 * length


def test_a_run_that_stops_at_its_first_failure_does_not_solve_past_it():
    """Without allow_partial a run stops at its first unsolved sample, so the numeric block
    stops there too (it used to try every later sample, 40 Newton iterations each: a check of
    a triad that cannot close took 10 s); with allow_partial every sample is still tried."""
    from mechc.compiler import compile_file
    from mechc.compiler.plan import compile_plan
    from mechc.runtime.execute import run_plan
    from mechc.simulate import sample_times

    path = Path(__file__).parent / "diagnostics" / "simulation" / "m0602_triad_cannot_close.mech"
    model = compile_file(path).models[0]
    plan = compile_plan(model)
    times = sample_times(48, 1.0)
    every = run_plan(plan, times)
    first = min(f.sample for f in every.failures)
    stopped = run_plan(plan, times, stop_on_failure=True)
    assert min(f.sample for f in stopped.failures) == first
    assert np.array_equal(stopped.valid[:, :first], every.valid[:, :first])
    assert not stopped.valid[:, first:].any()
    assert every.valid[:, first:].any()  # it comes back later, which allow_partial keeps
    assert np.array_equal(stopped.P[:, :first], every.P[:, :first], equal_nan=True)
