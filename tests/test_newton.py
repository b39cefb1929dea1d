"""The compiled numeric block solver (runtime/newton.py) against the numpy one (blocks.py) and
the independent reference solver (tests/reference_solver.py).

Both solvers must agree to 1e-12 of the block's size on every example with a numeric block, on
random triads (hypothesis), on batches of designs, and in what they report (the valid samples,
the failures and their causes). The branch guarantees are tested on both solvers by
test_branches.py and test_trust_gaps.py (the ``block_solver`` fixture of block_solvers.py).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from reference_solver import solve_reference

import mechc
from mechc.compiler import compile_file, compile_plan
from mechc.compiler.steps import StepKind
from mechc.runtime import blocks, execute, newton

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
TRIAD = (EXAMPLES / "class3_triad.mech").read_text()
NUMERIC = [p.name for p in sorted(EXAMPLES.glob("*.mech"))
           if any(s.kind is StepKind.NUMERIC for m in compile_file(p).models
                  for s in compile_plan(m).steps)]


def both(mech: mechc.Mechanism, monkeypatch, **kw):
    """The same simulation with each solver: (numpy's, compiled's)."""
    out = []
    for fn in (blocks.solve_block, newton.solve_block_compiled):
        monkeypatch.setattr(execute, "solve_block", fn)
        out.append(mech.simulate(**kw))
    return out


def agree(a, b, size: float, tol: float = 1e-12) -> None:
    assert np.array_equal(a.valid, b.valid)
    assert np.array_equal(np.isnan(a.P), np.isnan(b.P))
    diff = np.abs(a.P - b.P)
    assert np.nanmax(diff, initial=0.0) <= tol * size


def block_step(mech: mechc.Mechanism):
    plan = compile_plan(mech.model)
    return plan, next(s for s in plan.steps if s.kind is StepKind.NUMERIC)


def test_the_triad_has_six_point_unknowns():
    plan, step = block_step(mechc.loads(TRIAD))
    enc = newton.encode(step, plan.body_points, np.array([plan.constants]))
    assert enc is not None
    assert [plan.point_names[p] for p in enc.var_points] == ["B1", "B2", "B3"]
    assert enc.isth.size == 6 and enc.nrows == 6
    # P, a point of the plate only, is placed afterwards from the plate's anchors
    placed = {plan.point_names[p]: int(t) for p, t in enc.place[:, :2]}
    assert placed == {"B1": 0, "B2": 0, "B3": 0, "P": 1}


@pytest.mark.parametrize("name", NUMERIC)
def test_both_solvers_agree_on_every_example_with_a_block(name, monkeypatch):
    mech = mechc.load(EXAMPLES / name)
    a, b = both(mech, monkeypatch, steps=240)
    size = np.nanmax(np.abs(a.P))
    agree(a, b, size)
    ref = solve_reference(mech.model, a.times)
    assert ref["valid"].all() and b.valid.all()
    assert np.abs(ref["P"] - b.P).max() < 1e-9 * size


def test_without_the_solver_sources_the_blocks_run_on_numpy(monkeypatch):
    """The compiled sample step is written from the solver functions' own source lines: an
    install without its .py files has none, and the block is then left to blocks.py (the
    same results) rather than failing inside the code generator."""
    import linecache

    from mechc.runtime import newton_sample

    mech = mechc.loads(TRIAD)
    expected = both(mech, monkeypatch, steps=60)[0]
    monkeypatch.setattr(newton_sample, "_SOURCE", [])
    monkeypatch.setattr(linecache, "getlines", lambda *a, **k: [])
    assert not newton.available()
    monkeypatch.setattr(execute, "solve_block", newton.solve_block_compiled)
    got = mech.simulate(steps=60)
    assert np.array_equal(got.P, expected.P, equal_nan=True)


def test_a_rolling_block_is_left_to_the_reference(monkeypatch):
    """Rolling pairs keep body angles as unknowns: such a block goes to blocks.solve_block.
    (wheel_linkage_2 is a closed-form CLUSTER now: its block is made again by turning the
    planner's angle elimination off.)"""
    from mechc.compiler.angle_clusters import AngleClusters

    monkeypatch.setattr(AngleClusters, "cluster", lambda self: False)
    plan, step = block_step(mechc.load(EXAMPLES / "wheel_linkage_2.mech"))
    assert any(e.kind.value == "rolling" for e in step.equations)
    assert newton.encode(step, plan.body_points, np.array([plan.constants])) is None


BATCH = TRIAD.replace("mechanism class3_triad {", "param r = 10\nmechanism class3_triad {") \
    .replace("polar(10, 90 deg)", "polar(r, 90 deg)")


def test_a_batch_with_a_design_that_does_not_assemble(monkeypatch):
    """Design 2's crank (40) pulls the triad apart for part of the turn: both solvers report
    the same samples, the same first failure and the same positions."""
    mech = mechc.loads(BATCH)
    kw = {"params": {"r": [10.0, 14.0, 40.0, 6.0]}, "steps": 180, "duration": 1,
          "allow_partial": True, "check_ranges": False}
    a, b = both(mech, monkeypatch, **kw)
    assert not a.valid[2].all() and a.valid[[0, 1, 3]].all()
    agree(a, b, 200.0)
    for fn in (blocks.solve_block, newton.solve_block_compiled):
        monkeypatch.setattr(execute, "solve_block", fn)
        with pytest.raises(mechc.SimulationError) as err:
            mech.simulate(**{k: v for k, v in kw.items() if k != "allow_partial"})
        if fn is blocks.solve_block:
            first = str(err.value)
        else:
            assert str(err.value) == first


def test_a_far_and_tiny_triad(monkeypatch):
    """Drawn 10⁷ units from the origin, 0.13 across: centered and scaled alike."""
    import re
    text = re.sub(r"\((\d+), (\d+)\)",
                  lambda m: f"({1e7 + float(m.group(1)) * 1e-3!r}, {float(m.group(2)) * 1e-3!r})",
                  TRIAD).replace("polar(10, 90 deg)", "(1e7, 0.01)")
    mech = mechc.loads(text)
    a, b = both(mech, monkeypatch, steps=90, allow_partial=True)
    assert np.array_equal(a.valid, b.valid)
    ok = a.valid
    # far from the origin a coordinate is only known to its last digits: a few ulps of 10⁷
    assert np.abs(a.P[ok] - b.P[ok]).max() <= 4 * np.spacing(1e7)


@st.composite
def triads(draw):
    """The example's triad with every sketched point moved by up to 6 mm and the crank 6–14."""
    moves = draw(st.lists(st.tuples(st.floats(-6, 6), st.floats(-6, 6)), min_size=6,
                          max_size=6))
    r = draw(st.floats(6.0, 14.0))
    text = TRIAD.replace("polar(10, 90 deg)", f"polar({r!r}, 90 deg)")
    for (name, x, y), (dx, dy) in zip([("G2", 130, 0), ("G3", 10, 90), ("B1", 60, 30),
                                       ("B2", 100, 30), ("B3", 85, 75), ("O1", 0, 0)], moves):
        text = text.replace(f"{name} = ({x}, {y})", f"{name} = ({x + dx!r}, {y + dy!r})")
    return text


@settings(max_examples=12, deadline=None, suppress_health_check=list(HealthCheck),
          derandomize=True)  # the same 12 triads every run (CI stays reproducible)
@given(triads())
def test_random_triads_agree_with_each_other_and_the_reference(text):
    mech = mechc.loads(text)
    with pytest.MonkeyPatch.context() as mp:
        a, b = both(mech, mp, steps=60, allow_partial=True, check_ranges=False)
    agree(a, b, 200.0)
    ref = solve_reference(mech.model, a.times)
    # up to the first sample either cannot assemble: after a gap the reference starts again
    # from its last pose on whichever assembly it reaches, mechc only on the same side
    upto = int(np.argmin(b.valid & ref["valid"])) if not (b.valid & ref["valid"]).all() \
        else b.valid.size
    assert np.abs(ref["P"][:upto] - b.P[:upto]).max(initial=0.0) < 1e-8 * 200.0
    if ref["valid"].all():  # the reference follows the sketched assembly all the way: so does
        assert b.valid.all()  # mechc


def test_direct_calls_agree_on_the_stop_and_the_lead_in():
    """solve_block's own contract, called directly: the same mask, causes and writes with
    ``stop_on_failure`` and a lead-in."""
    mech = mechc.loads(BATCH.replace("param r = 10", "param r = 40"))
    plan, step = block_step(mech)
    T = np.linspace(0.0, 1.0, 120)
    outs = []
    for fn in (blocks.solve_block, newton.solve_block_compiled):
        seen: list[float] = []
        box = {}

        def capture(step_, X, C, Phi, ground, bp, series, progress, TH, stop, lead,
                    fn=fn, box=box, seen=seen):
            box["r"] = fn(step_, X, C, Phi, ground, bp, series, seen.append, TH, True, 7)
            box["X"] = X.copy()
            return box["r"]

        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(execute, "solve_block", capture)
            execute.run_plan(plan, T)
        assert seen and 0 < seen[-1] <= 1.0
        outs.append(box)
    (ok_a, causes_a), (ok_b, causes_b) = outs[0]["r"], outs[1]["r"]
    assert np.array_equal(ok_a, ok_b) and causes_a == causes_b
    sol = list(step.solves)
    Xa, Xb = outs[0]["X"][sol], outs[1]["X"][sol]
    assert np.array_equal(np.isnan(Xa), np.isnan(Xb))
    assert np.nanmax(np.abs(Xa - Xb), initial=0.0) <= 1e-12 * 200.0


SPLIT = Path(__file__).parent / "golden" / "branch_split_triad.mech"


def test_a_triad_that_passes_a_dead_point_between_two_samples(monkeypatch):
    """The triad found by hypothesis where mechc and the reference once took different
    assemblies from sample 15 on: between samples 14 and 15 (the motor at 177.7° and 183.7°)
    `crank` and `drag` come into line and no assembly exists for a while. mechc's sub-steps
    used to draw the block's input A along the chord between the two samples, which passes
    inside the crank's circle and around the dead point, and reached sample 15 on a pose
    that no motion of the mechanism leads to; the reference jumps there from its last pose
    after its sub-step fails. Both solvers now stop at sample 15 (M0607) instead."""
    mech = mechc.loads(SPLIT.read_text())
    a, b = both(mech, monkeypatch, steps=60, allow_partial=True, check_ranges=False)
    agree(a, b, 200.0)
    assert b.valid[:15].all() and not b.valid[15:].any()
    for fn in (blocks.solve_block, newton.solve_block_compiled):
        monkeypatch.setattr(execute, "solve_block", fn)
        with pytest.raises(mechc.SimulationError) as err:
            mech.simulate(steps=60, check_ranges=False)
        assert "M0607" in str(err.value) and "sample 15" in str(err.value)
    ref = solve_reference(mech.model, a.times)
    assert np.abs(ref["P"][:15] - b.P[:15]).max() < 1e-8 * 200.0
    # the independent evidence: the reference, following the motor in fine steps from the
    # sketch, finds no assembly at some times between the two samples
    fine = np.linspace(0.0, a.times[15], 1501)
    dense = solve_reference(mech.model, fine)
    between = (fine > a.times[14]) & (fine < a.times[15])
    assert dense["valid"][fine <= a.times[14]].all() and not dense["valid"][between].all()


@pytest.mark.parametrize("steps", [20, 23, 29, 41, 71])
def test_the_dead_point_is_never_passed_silently(steps, monkeypatch):
    """At any sampling the first sample past the dead point (177.7° < motor ≤ 183.1°: no
    assembly) is not valid: a sample in the gap has no solution, the first one after it
    cannot be reached (M0607)."""
    mech = mechc.loads(SPLIT.read_text())
    a, b = both(mech, monkeypatch, steps=steps, allow_partial=True, check_ranges=False)
    agree(a, b, 200.0)
    motor = np.degrees(np.arctan2(13.1875, -0.859375)) + 360.0 * b.times
    first = int(np.argmax(motor > 178.9))
    assert b.valid[:first].all() and not b.valid[first]


@settings(max_examples=40, deadline=None)
@given(st.floats(-1.0, 2.0), st.sampled_from([0, 1, 2, 3]),
       st.lists(st.floats(-1e3, 1e3), min_size=4, max_size=4))
def test_the_sub_step_path_is_exact_for_polynomials(g, mode, coef):
    """blocks.path_weights (and newton_kernel.weights, its transcription) are Lagrange
    weights over the samples s − 2 … s + 1 (nodes −1 … 2): exact for a polynomial of the
    degree the mode allows, and the sample's own inputs at g = 1."""
    degree = {0: 1, 1: 2, 2: 2, 3: 3}[mode]
    nodes = {0: (0, 1), 1: (-1, 0, 1), 2: (0, 1, 2), 3: (-1, 0, 1, 2)}[mode]
    w = blocks.path_weights(np.array([g]), np.array([mode]))
    poly = np.polynomial.Polynomial(coef[:degree + 1])
    got = sum(float(w[k + 1][0]) * poly(k) for k in (-1, 0, 1, 2) if k in nodes)
    assert all(float(w[k + 1][0]) == 0.0 for k in (-1, 0, 1, 2) if k not in nodes)
    assert abs(got - poly(g)) <= 1e-9 * (1 + np.abs(coef).sum())
    one = blocks.path_weights(np.array([1.0]), np.array([mode]))
    assert [float(v[0]) for v in one] == [0.0, 0.0, 1.0, 0.0]


def _call_residual(R, enc, x, u, phi, K, size, want_j=True):
    """A residual cfunc of newton_kernel.RESIDUAL_SIG called through ctypes: (F, J)."""
    import ctypes

    n = x.size
    F, J = np.zeros(n), np.zeros((n, n) if want_j else (0, n))
    arrays = [np.ascontiguousarray(a, dtype=float) for a in (x, u, phi)]
    ints = [np.ascontiguousarray(enc.eq), np.ascontiguousarray(enc.asrc)]
    K = np.ascontiguousarray(K, dtype=float)
    dims = np.array([n, u.size, phi.size, enc.eq.shape[0], enc.asrc.shape[0], K.size],
                    dtype=np.int64)

    def p(a):
        kind = ctypes.c_double if a.dtype == np.float64 else ctypes.c_int64
        return a.ctypes.data_as(ctypes.POINTER(kind))

    R.ctypes(p(arrays[0]), p(arrays[1]), p(arrays[2]), p(ints[0]), p(ints[1]), p(K), p(dims),
             float(size), p(F), p(J), bool(want_j))
    return F, J


@pytest.mark.parametrize("name", NUMERIC)
def test_the_generated_residual_is_the_table_driven_one(name):
    """newton_codegen's straight-line residual gives the table-driven residual's F and J
    (the same operations in the same order: to the last bit), and J is F's derivative
    (central differences, an independent computation)."""
    from mechc.runtime import newton_codegen, newton_table

    plan = compile_plan(mechc.load(EXAMPLES / name).model)
    step = next(s for s in plan.steps if s.kind is StepKind.NUMERIC)
    enc = newton.encode(step, plan.body_points, np.array([plan.constants]))
    if enc is None:
        pytest.skip("a block left to blocks.py")
    one = blocks.Block(step, plan.body_points, np.array([plan.constants]), np.ones(1))
    K = newton._constants(enc, one, 1)[0]
    rng = np.random.default_rng(7)
    gen, table = newton_codegen.kernel(enc)[0], newton_table.table_functions()[0]
    for _ in range(5):
        x = rng.uniform(-50, 50, enc.isth.size)
        u = rng.uniform(-50, 50, 2 * enc.inputs.size)
        phi = rng.uniform(-3, 3, enc.drives.size)
        Fg, Jg = _call_residual(gen, enc, x, u, phi, K, 120.0)
        Ft, Jt = _call_residual(table, enc, x, u, phi, K, 120.0)
        assert np.array_equal(Fg, Ft) and np.array_equal(Jg, Jt)
        F0 = _call_residual(gen, enc, x, u, phi, K, 120.0, want_j=False)[0]
        assert np.array_equal(F0, Fg)
        h = 1e-6
        for c in range(x.size):
            e = np.zeros(x.size)
            e[c] = h
            fd = (_call_residual(gen, enc, x + e, u, phi, K, 120.0, False)[0]
                  - _call_residual(gen, enc, x - e, u, phi, K, 120.0, False)[0]) / (2 * h)
            assert np.allclose(Jg[:, c], fd, rtol=1e-5, atol=1e-5 * (1 + np.abs(fd).max()))


def test_the_generated_and_the_table_driven_kernels_agree(monkeypatch):
    """The same runs with newton.GENERATE off (the table-driven residual): the same bits."""
    mech = mechc.loads(BATCH)
    kw = {"params": {"r": [10.0, 14.0, 40.0, 6.0]}, "steps": 90, "duration": 1,
          "allow_partial": True, "check_ranges": False}
    monkeypatch.setattr(execute, "solve_block", newton.solve_block_compiled)
    a = mech.simulate(**kw)
    monkeypatch.setattr(newton, "GENERATE", False)
    b = mech.simulate(**kw)
    assert np.array_equal(a.valid, b.valid)
    assert np.array_equal(a.P, b.P, equal_nan=True)
