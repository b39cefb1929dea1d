"""The compiled backend (runtime/codegen.py, runtime/compiled.py) against the numpy one and
against independent solutions: every example, random four-bar and slider-crank designs
(hypothesis) against their closed forms, the CLUSTER steps to the bit and random wheel
linkages against the reference solver, the drive laws' ops against ``evaluate_law``, the
unwrapping of angles against ``unwrap_angles``, the drive check, numeric blocks between
kernels, the lead-in, the kernel cache (unwritable, concurrent, damaged) and the options."""

import functools
import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from reference_solver import ReferenceModelError, solve_reference

import mechc
from mechc.compiler.law import DriveLaw, evaluate_law
from mechc.runtime import codegen, compiled, execute
from mechc.runtime.execute import run_plan, unwrap_angles
from mechc.simulate import sample_times

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT.parent / "shared" / "spec" / "examples"
FILES = sorted(ROOT.glob("examples/*.mech")) + sorted(SPEC.glob("*.mech"))
SIZE_TOL = 1e-12


def _size(P):
    fin = np.isfinite(P)
    return max(1.0, float(np.abs(P[fin]).max())) if fin.any() else 1.0


def assert_same(a, b):
    """Two RunOutputs agree: positions (raw and NaN-ed) to 1e-12 of the size, masks, drive
    values, failures and angles."""
    size = _size(a.P_raw)
    assert a.P.shape == b.P.shape
    assert np.array_equal(np.isnan(a.P_raw), np.isnan(b.P_raw))
    assert np.nanmax(np.abs(a.P_raw - b.P_raw), initial=0.0) <= SIZE_TOL * size
    assert np.array_equal(np.isnan(a.P), np.isnan(b.P))
    assert np.array_equal(a.valid, b.valid)
    assert a.failures == b.failures
    assert np.array_equal(a.Phi, b.Phi, equal_nan=True) or np.nanmax(
        np.abs(a.Phi - b.Phi)) <= 1e-12 * max(1.0, np.nanmax(np.abs(a.Phi)))
    assert (a.TH is None) == (b.TH is None)
    if a.TH is not None:
        assert np.array_equal(np.isnan(a.TH), np.isnan(b.TH))
        assert np.nanmax(np.abs(a.TH - b.TH), initial=0.0) <= 1e-12 * max(
            1.0, np.nanmax(np.abs(a.TH), initial=0.0))


@pytest.mark.parametrize("path", FILES, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_every_example_agrees_with_numpy(path):
    mech = mechc.load(path)
    t = sample_times(mech.model.steps, mech.model.duration)
    assert_same(run_plan(mech.plan, t, backend="numpy"),
                run_plan(mech.plan, t, backend="compiled"))
    a = mech.simulate(backend="numpy", allow_partial=True)
    b = mech.simulate(backend="compiled", allow_partial=True)
    assert np.array_equal(a.valid, b.valid)
    assert np.allclose(a.P, b.P, rtol=0, atol=SIZE_TOL * _size(a.P), equal_nan=True)
    assert np.allclose(a.wheel_angles, b.wheel_angles, rtol=0, atol=1e-12, equal_nan=True)
    assert np.array_equal(a.Phi, b.Phi, equal_nan=True)


@pytest.mark.parametrize("path", FILES, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_every_example_against_the_reference_solver(path):
    mech = mechc.load(path)
    t = sample_times(24, mech.model.duration)
    try:
        ref = solve_reference(mech.model, t)
    except ReferenceModelError as exc:
        pytest.skip(f"the reference solver does not model it: {exc}")
    out = run_plan(mech.plan, t, backend="compiled")
    both = out.valid[0] & ref["valid"]
    assert both.any()
    assert np.abs(ref["P"][both] - out.P[0][both]).max() < 1e-8 * _size(out.P)


def test_start_off_the_sketch_leads_in_the_same():
    """A path-dependent plan started away from its sketch runs a lead-in first (numpy's)."""
    for name in ("wheel_linkage_1", "belt_drive"):
        mech = mechc.load(ROOT / "examples" / f"{name}.mech")
        t = sample_times(30, mech.model.duration) + 0.37 * mech.model.duration
        assert_same(run_plan(mech.plan, t, backend="numpy"),
                    run_plan(mech.plan, t, backend="compiled"))


FOURBAR = """
mechanism f {
    param crank = 20 mm
    param coupler = 70 mm
    param rocker = 50 mm
    param frame = 60 mm
    ground O2 = (0, 0); ground O4 = (frame, 0)
    joint A = polar(crank, 90 deg)
    joint B = intersect(circle(A, coupler), circle(O4, rocker), SIDE)
    link l1 = [O2, A]; link l2 = [A, B]; link l3 = [O4, B]
    drive d rotary at O2 from ground to A { speed 60 rpm }
}"""


def fourbar_closed_form(t, cr, co, ro, fr, sign):
    th = np.pi / 2 + 2 * np.pi * t[None, :]
    ax, ay = cr[:, None] * np.cos(th), cr[:, None] * np.sin(th)
    dx, dy = fr[:, None] - ax, -ay
    d = np.hypot(dx, dy)
    a = (co[:, None] ** 2 - ro[:, None] ** 2 + d ** 2) / (2 * d)
    with np.errstate(invalid="ignore"):
        h2 = co[:, None] ** 2 - a ** 2
        h = np.sqrt(h2)
        # away from the singular poses (A on O4, the links in line), where rounding decides
        far = (d > 1e-3 * fr[:, None]) & (h2 > 1e-4 * co[:, None] ** 2)
    bx = np.where(far, ax + (a * dx - sign * h * dy) / d, np.nan)
    return bx, np.where(far, ay + (a * dy + sign * h * dx) / d, np.nan)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(*[st.floats(10, 100)] * 4), min_size=1, max_size=6),
       st.sampled_from([("left", 1.0), ("right", -1.0)]))
def test_random_fourbars_against_the_closed_form(designs, branch):
    side, sign = branch
    mech = mechc.loads(FOURBAR.replace("SIDE", side))
    cr, co, ro, fr = (np.array(v) for v in zip(*designs))
    params = {"crank": cr, "coupler": co, "rocker": ro, "frame": fr}
    kw = {"steps": 48, "params": params, "allow_partial": True, "check_ranges": False}
    a = mech.simulate(backend="numpy", **kw)
    b = mech.simulate(backend="compiled", **kw)
    assert np.array_equal(a.valid, b.valid)
    size = max(1.0, float(np.abs(np.stack([cr, co, ro, fr])).max()))
    assert np.allclose(a.P, b.P, rtol=0, atol=SIZE_TOL * size * 10, equal_nan=True)
    t = sample_times(48, 1.0)
    bx, by = fourbar_closed_form(t, cr, co, ro, fr, sign)
    B = mech.model.point_index("B")
    ok = b.valid & np.isfinite(bx)
    assert np.abs(b.P[:, :, B, 0][ok] - bx[ok]).max(initial=0) < 1e-9 * size
    assert np.abs(b.P[:, :, B, 1][ok] - by[ok]).max(initial=0) < 1e-9 * size


SLIDER = """
mechanism s {
    param crank = 20 mm
    param rod = 60 mm
    param offset = 5 mm
    ground O = (0, 0)
    ground R1 = (-100, offset); ground R2 = (200, offset)
    joint A = polar(crank, 90 deg)
    joint B = intersect(circle(A, rod), line(R1, R2), near (80, offset))
    link crank_l = [O, A]
    link rod_l = [A, B]
    slot rail on ground from R1 to R2 carries B
    drive d rotary at O from ground to A { speed 60 rpm }
}"""


@settings(max_examples=20, deadline=None)
@given(st.lists(st.tuples(st.floats(10, 40), st.floats(10, 100), st.floats(-20, 20)),
                min_size=1, max_size=5))
def test_random_slider_cranks_against_the_closed_form(designs):
    mech = mechc.loads(SLIDER)
    cr, rod, off = (np.array(v) for v in zip(*designs))
    kw = {"steps": 40, "params": {"crank": cr, "rod": rod, "offset": off}, "allow_partial": True,
              "check_ranges": False}
    a = mech.simulate(backend="numpy", **kw)
    b = mech.simulate(backend="compiled", **kw)
    assert np.array_equal(a.valid, b.valid)
    assert np.allclose(a.P, b.P, rtol=0, atol=1e-10, equal_nan=True)
    t = sample_times(40, 1.0)
    th = np.pi / 2 + 2 * np.pi * t[None, :]
    ax, ay = cr[:, None] * np.cos(th), cr[:, None] * np.sin(th)
    h2 = rod[:, None] ** 2 - (off[:, None] - ay) ** 2
    with np.errstate(invalid="ignore"):
        bx = ax + np.sqrt(h2)
    B = mech.model.point_index("B")
    # near a tangent pose (the rod square to the rail) x is ill-conditioned: an error ε in h²
    # moves it by ε / (2·√h²), in the reference as in mechc; compared where that is small
    ok = b.valid & np.isfinite(bx) & (h2 > 1e-6 * rod[:, None] ** 2)
    assert np.abs(b.P[:, :, B, 0][ok] - bx[ok]).max(initial=0) < 1e-9 * 200
    assert np.abs(b.P[:, :, B, 1][ok] - off[:, None].repeat(40, 1)[ok]).max(initial=0) < 1e-9



# ---- CLUSTER and CLUSTER_LINE: frames that turn as one (compiler/angle_clusters.py) ----------

#: wheel_linkage_2 with its dimensions as params (the wheels' radii enter the turns' coefficients)
WHEELS = (ROOT / "examples" / "wheel_linkage_2.mech").read_text().replace(
    "mechanism wheel_linkage_2 {", "mechanism wheels {\n    param r1 = 20\n    param r2 = 10\n"
    "    param r3 = 15\n    param pin = 10\n    param rl = 40\n    param rk = 35").replace(
    "radius 20", "radius r1").replace("radius 10", "radius r2").replace(
    "radius 15", "radius r3").replace("C2 = (30, 0)", "C2 = (r1 + r2, 0)").replace(
    "polar(25, 60 deg)", "polar(r2 + r3, 60 deg)").replace("(0, 10)", "(0, pin)").replace(
    "circle(P, 40), circle(O4, 35)", "circle(P, rl), circle(O4, rk)")
#: the same with the rod's end on a ground slot instead of a rocker: a CLUSTER_LINE
WHEELS_ON_SLOT = WHEELS.replace(
    "joint  Q  = intersect(circle(P, rl), circle(O4, rk), left)",
    "ground R2 = (80, 100)\n    joint  Q  = intersect(circle(P, rl), line(O4, R2), near (80, 40))"
).replace("link rocker = [O4, Q]", "slot rail on ground from O4 to R2 carries Q")


def assert_bits(a, b):
    """Two RunOutputs are the same to the bit, signed zeros included; NaN where the other is
    NaN (a NaN's sign is libm's or numpy's own: cos(inf) is -NaN in one, +NaN in the other)."""
    for x, y in ((a.P_raw, b.P_raw), (a.P, b.P), (a.TH, b.TH), (a.Phi, b.Phi)):
        _same_bits(x, y)
    assert np.array_equal(a.valid, b.valid) and a.failures == b.failures


def _same_bits(x, y):
    nan = np.isnan(x)
    assert np.array_equal(nan, np.isnan(y))
    assert np.array_equal(np.ascontiguousarray(x).view(np.int64)[~nan],
                          np.ascontiguousarray(y).view(np.int64)[~nan])


@pytest.mark.parametrize("src", ["wheel_linkage_1", "wheel_linkage_2", WHEELS_ON_SLOT],
                         ids=["wheel_linkage_1", "wheel_linkage_2", "on_slot"])
def test_cluster_steps_are_compiled_to_the_bit(src):
    """Every step of the cluster plans is in a kernel (none drops to numpy between them), and
    the kernels give numpy's bits: at the sketch, started off it (a lead-in), raw or not."""
    mech = mechc.load(ROOT / "examples" / f"{src}.mech") if src.startswith("wheel") \
        else mechc.loads(src)
    kinds = {s.kind.value for s in mech.plan.steps}
    assert kinds & {"cluster", "cluster-line"}
    assert codegen.segments(mech.plan) == [(0, len(mech.plan.steps))]
    T_ = mech.model.duration
    for t in (sample_times(150, T_), sample_times(90, T_) + 0.37 * T_):
        for raw in (True, False):
            assert_bits(run_plan(mech.plan, t, backend="numpy", raw=raw),
                        run_plan(mech.plan, t, backend="compiled", raw=raw))


def test_cluster_turns_left_out_as_numpy_leaves_them():
    """A turn coefficient 0 in every design is left out of the kernel as clusters._shape
    leaves it out (a NaN drive value times it would be NaN): the same bits with one made
    nonzero in one design, one NaN, and drive values NaN, inf and beyond MAX_DRIVE_ANGLE."""
    plan = mechc.load(ROOT / "examples" / "wheel_linkage_2.mech").plan
    names = plan.const_names
    zero = codegen.zero_turns(plan)
    assert names.index("w1.turn.swing") in zero and names.index("rod.turn.twist") not in zero
    C = np.asarray(plan.constants, float)[None].repeat(3, axis=0)
    C[1, names.index("w1.turn.swing")] = 0.5
    C[2, names.index("arm.turn.swing")] = np.nan
    assert codegen.zero_turns(plan, C) == zero - {names.index("w1.turn.swing")}
    t = sample_times(60, 2.0)
    phi = np.stack([np.broadcast_to(np.asarray(evaluate_law(law.expr, t), float), t.shape)
                    for law in plan.laws])[None].repeat(3, axis=0)
    phi[:, 0, 10], phi[:, 1, 20], phi[:, 0, 30] = np.nan, np.inf, 1e12
    for raw in (True, False):
        assert_bits(run_plan(plan, t, C, phi=phi, backend="numpy", raw=raw),
                    run_plan(plan, t, C, phi=phi, backend="compiled", raw=raw))


_DIMS = st.tuples(st.floats(10, 30), st.floats(5, 15), st.floats(8, 20), st.floats(0, 15),
                  st.floats(25, 55), st.floats(20, 50))


@settings(max_examples=10, deadline=None)
@given(st.lists(_DIMS, min_size=1, max_size=5), st.booleans())
def test_random_cluster_designs_as_numpy_and_the_reference(designs, on_slot):
    """Random wheel-linkage designs (radii, pin, rod, rocker): the compiled batch gives the
    numpy batch's bits, and design 0 follows the independent solver up to its first failure."""
    src = WHEELS_ON_SLOT if on_slot else WHEELS
    mech = mechc.loads(src)
    cols = [np.array(v) for v in zip(*designs)]
    params = dict(zip(("r1", "r2", "r3", "pin", "rl", "rk"), cols))
    kw = {"steps": 24, "params": params, "allow_partial": True, "check_ranges": False}
    a = mech.simulate(backend="numpy", **kw)
    b = mech.simulate(backend="compiled", **kw)
    assert np.array_equal(a.valid, b.valid)
    _same_bits(a.P, b.P)
    one = src
    for name, col in params.items():
        one = one.replace(f"param {name} = ", f"param {name} = {float(col[0])!r} #", 1)
    try:
        ref = solve_reference(mechc.loads(one).model, b.Phi[0, 0])  # (row 0: the times)
    except (ReferenceModelError, mechc.MechcError):
        return  # (design 0 does not assemble as sketched: nothing to follow)
    v = b.valid[0]
    upto = int(np.argmin(v)) if not v.all() else v.size
    both = v[:upto] & ref["valid"][:upto]
    assert np.abs(ref["P"][:upto][both] - b.P[0, :upto][both]).max(initial=0.0) < 1e-7 * 100

# ---- drive laws ------------------------------------------------------------------------------

C = ("const",)
T = ("t",)
LAWS = [
    ("const", 1.5), T, ("neg", T), ("add", T, ("const", 2.0)), ("sub", ("const", 1.0), T),
    ("mul", T, ("const", -3.0)), ("div", ("const", 1.0), T), ("div", T, ("sub", T, T)),
    ("pow", T, ("const", 0.5)), ("pow", ("const", -8.0), T), ("pow", T, ("const", -1.0)),
    ("min", T, ("const", 0.25), ("neg", T)), ("max", T, ("const", math.nan)),
    ("clamp", T, ("const", -0.5), ("const", 0.5)), ("smoothstep", ("const", 0.0),
                                                      ("const", 1.0), T),
    ("smoothstep", ("const", 1.0), ("const", 1.0), T),
    ("interp", T, (0.0, 0.5, 1.0), (0.0, 2.0, -1.0)),
    ("interp", T, (0.0, 1.0), (math.inf, 1.0)),
    *[("fn", name, T) for name in ("sin", "cos", "tan", "asin", "acos", "atan", "sqrt", "abs",
                                  "exp", "log")],
    ("fn", "atan2", T, ("const", -1.0)), ("add", ("const", math.inf), ("neg", T)),
]
TIMES = np.array([-1e300, -2.0, -1.0, -0.5, -0.0, 0.0, 1e-320, 0.25, 0.5, 0.75, 1.0, 2.0,
                  710.0, 1e300, math.inf, -math.inf, math.nan])


def _law_function(laws):
    """A small njit function made of law_code's statements: laws at every time."""
    import numba

    tables: list[str] = []
    out = [f"o{k}" for k in range(len(laws))]
    lines = codegen.law_code(laws, out, "t", lambda j: f"LC[{j}]", tables)
    src = "\n".join(["import math", "import numpy as np", codegen.SELECT, *tables,
                     "def f(times, LC, O):", "    for s in range(times.shape[0]):",
                     "        t = times[s]", *["        " + x for x in lines],
                     *[f"        O[{k}, s] = o{k}" for k in range(len(laws))]])
    ns: dict = {}
    exec(src, ns)
    return numba.njit(fastmath=False, error_model="numpy")(ns["f"])


def test_every_law_op_as_evaluate_law():
    laws = [DriveLaw("angle", 0.0, e) for e in LAWS]
    f = _law_function(laws)
    O = np.empty((len(laws), TIMES.size))
    f(TIMES, np.array(codegen.law_constants(laws)), O)
    for k, law in enumerate(laws):
        ref = np.broadcast_to(np.asarray(evaluate_law(law.expr, TIMES), float), TIMES.shape)
        assert np.array_equal(O[k], ref, equal_nan=True), (law.expr, O[k], ref)


laws_st = st.recursive(
    st.one_of(st.just(T), st.floats(-5, 5).map(lambda v: ("const", v))),
    lambda kids: st.one_of(
        st.tuples(st.sampled_from(["add", "sub", "mul", "div", "pow", "min", "max"]), kids,
                  kids),
        st.tuples(st.just("neg"), kids),
        st.tuples(st.just("fn"), st.sampled_from(["sin", "cos", "sqrt", "log", "atan"]),
                  kids),
        st.tuples(st.just("clamp"), kids, kids, kids)),
    max_leaves=8)


@settings(max_examples=12, deadline=None)  # (each law is a numba compile)
@given(laws_st)
def test_random_laws_as_evaluate_law(expr):
    laws = [DriveLaw("angle", 0.0, expr)]
    O = np.empty((1, TIMES.size))
    _law_function(laws)(TIMES, np.array(codegen.law_constants(laws) or [0.0]), O)
    ref = np.broadcast_to(np.asarray(evaluate_law(expr, TIMES), float), TIMES.shape)
    assert np.allclose(O[0], ref, rtol=1e-14, atol=0, equal_nan=True)


def test_a_law_shape_is_its_ops_not_its_numbers():
    a = DriveLaw("angle", 0.0, ("add", ("const", 1.0), ("mul", ("const", 2.0), T)))
    b = DriveLaw("angle", 3.0, ("add", ("const", 7.0), ("mul", ("const", -2.0), T)))
    c = DriveLaw("angle", 0.0, ("add", ("const", 1.0), ("mul", T, ("const", 2.0))))
    assert codegen.law_shape([a]) == codegen.law_shape([b]) != codegen.law_shape([c])
    assert codegen.law_constants([b]) == [7.0, -2.0]


def test_laws_per_design_share_a_kernel_or_fall_back():
    mech = mechc.load(ROOT / "examples" / "fourbar.mech")
    plan, t = mech.plan, sample_times(50, 1.0)
    law = plan.laws[0]
    C = np.tile(np.asarray(plan.constants), (3, 1))
    faster = DriveLaw(law.quantity, law.initial, ("mul", ("const", 3.0), law.expr))
    same_shape = [(law,), (DriveLaw(law.quantity, law.initial, _scaled(law.expr)),), (law,)]
    other = [(law,), (faster,), (law,)]
    for laws in (same_shape, other):
        assert_same(run_plan(plan, t, C, laws=laws, backend="numpy"),
                    run_plan(plan, t, C, laws=laws, backend="compiled"))


def _scaled(expr):
    """The same law shape with other numbers."""
    if expr[0] == "const":
        return ("const", expr[1] * 1.5 + 0.25)
    if expr[0] == "t":
        return expr
    return (expr[0], *[_scaled(e) if isinstance(e, tuple) else e for e in expr[1:]])


@pytest.mark.parametrize("expr", [
    ("div", ("const", 1.0), ("sub", T, ("const", 0.5))),  # inf at t = 0.5
    ("mul", ("const", 1e10), T),  # past MAX_DRIVE_ANGLE from t = 0.43
    ("fn", "log", ("sub", T, ("const", 0.3))),  # NaN before t = 0.3
])
def test_drive_check_and_failures_as_numpy(expr):
    mech = mechc.load(ROOT / "examples" / "fourbar.mech")
    law = DriveLaw("angle", mech.plan.laws[0].initial, expr)
    t = sample_times(100, 1.0)
    a = run_plan(mech.plan, t, laws=[(law,)], backend="numpy")
    b = run_plan(mech.plan, t, laws=[(law,)], backend="compiled")
    assert a.failures and a.failures[0].step == -1
    assert_same(a, b)


def test_max_drive_angle_is_the_runtimes():
    assert codegen.MAX_DRIVE_ANGLE == execute.MAX_DRIVE_ANGLE


def test_the_first_failure_of_each_step_over_designs():
    """A batch in which designs fail at different samples and steps: the same Failures."""
    mech = mechc.loads(FOURBAR.replace("SIDE", "left"))
    rng = np.random.default_rng(3)
    values = {k: rng.uniform(10, 100, 40) for k in ("crank", "coupler", "rocker", "frame")}
    kw = {"steps": 72, "params": values, "allow_partial": True, "check_ranges": False}
    from mechc import simulate as sim

    seen = []
    real = sim.run_plan

    def spy(*args, **kwargs):
        out = real(*args, **kwargs)
        seen.append(out)
        return out

    sim.run_plan = spy
    try:
        mech.simulate(backend="numpy", **kw)
        mech.simulate(backend="compiled", **kw)
    finally:
        sim.run_plan = real
    a, b = seen
    assert a.failures
    assert_same(a, b)


# ---- unwrapping -------------------------------------------------------------------------------


@functools.cache
def _unwrap_function():
    import numba

    plan = mechc.load(ROOT / "examples" / "fourbar.mech").plan
    ctx = codegen._Ctx(plan, {0}, True)
    out = ctx.unwrapped("A[d, s]", "NEAR[d]")
    body = ctx.body + [f"O[d, s] = {out}"]
    src = "\n".join(["import math", "import numpy as np", codegen.SELECT, "NAN = math.nan",
                     f"PI = {math.pi!r}",
                     f"TWO_PI = {2 * math.pi!r}", "def f(A, NEAR, O):",
                     "    for d in range(A.shape[0]):",
                     *["        " + x for x in ctx.design if not x.startswith("c")],
                     "        for s in range(A.shape[1]):", *["            " + x for x in body]])
    ns: dict = {}
    exec(src, ns)
    return numba.njit(fastmath=False, error_model="numpy")(ns["f"])


@settings(max_examples=60, deadline=None)
@given(st.lists(st.one_of(st.floats(-7, 7), st.just(math.nan), st.just(math.inf),
                          st.sampled_from([math.pi, -math.pi, 2 * math.pi])),
                min_size=1, max_size=30),
       st.floats(-20, 20))
def test_unwrapping_as_unwrap_angles(angles, near):
    A = np.array([angles, angles[::-1]])
    NEAR = np.array([near, -near])
    O = np.empty_like(A)
    _unwrap_function()(A, NEAR, O)
    assert np.array_equal(O, unwrap_angles(A, NEAR[:, None]), equal_nan=True)


# ---- the cache and the options ------------------------------------------------------------


PROBE = textwrap.dedent("""
    import json, sys, warnings
    import mechc
    from mechc.runtime import compiled
    from mechc.runtime.execute import run_plan
    from mechc.simulate import sample_times
    mech = mechc.loads(sys.stdin.read())
    out = run_plan(mech.plan, sample_times(20, 1.0), backend="compiled")
    k = compiled.kernels(mech.plan)
    print(json.dumps({"valid": int(out.valid.sum()), "path": str(k.path)}))
""")


def _probe(src, cache):
    env = dict(os.environ, MECHC_CACHE_DIR=str(cache))
    return subprocess.Popen([sys.executable, "-c", PROBE], env=env, stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_two_processes_compile_one_topology_at_once(tmp_path):
    text = (ROOT / "examples" / "offset_slider_crank.mech").read_text()
    procs = [_probe(text, tmp_path) for _ in range(2)]
    outs = [p.communicate(text) for p in procs]
    assert all(p.returncode == 0 for p in procs), [o[1] for o in outs]
    got = [json.loads(o[0]) for o in outs]
    assert got[0] == got[1] and got[0]["valid"] == 20
    path = Path(got[0]["path"])
    assert path.parent == tmp_path and path.read_text().startswith('"""mechc kernels')
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".part")]
    again = _probe(text, tmp_path)  # and a third loads what they left
    out, err = again.communicate(text)
    assert again.returncode == 0, err and json.loads(out) == got[0]


def test_an_unwritable_cache_compiles_in_memory(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("MECHC_CACHE_DIR", str(blocker / "kernels"))
    mech = mechc.load(ROOT / "examples" / "slider_crank.mech")
    plan = mech.plan
    t = sample_times(30, 1.0)
    k = compiled.kernels(plan)
    assert k.path is None or k.path.parent != blocker / "kernels"
    assert_same(run_plan(plan, t, backend="numpy"), run_plan(plan, t, backend="compiled"))


def test_a_damaged_cached_module_is_rewritten(tmp_path, monkeypatch):
    monkeypatch.setenv("MECHC_CACHE_DIR", str(tmp_path))
    plan = mechc.load(ROOT / "examples" / "offset_slider_crank.mech").plan
    name = compiled._module(plan, None)[1]
    (tmp_path / f"{name}.py").write_text("raise SystemExit('damaged')\n")
    compiled._memo.pop(name, None)
    k = compiled.kernels(plan)
    assert k.path == tmp_path / f"{name}.py"
    assert k.path.read_text() == k.module.source


def test_the_cache_folder_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("MECHC_CACHE_DIR", str(tmp_path / "a"))
    assert compiled.cache_dir() == tmp_path / "a"
    monkeypatch.delenv("MECHC_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "x"))
    assert compiled.cache_dir() == tmp_path / "x" / "mechc" / "kernels"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert compiled.cache_dir() == Path.home() / ".cache" / "mechc" / "kernels"


def test_one_kernel_for_every_sketch_of_a_topology():
    a = mechc.loads(FOURBAR.replace("SIDE", "left")).plan
    b = mechc.loads(FOURBAR.replace("SIDE", "left").replace("= 70 mm", "= 65 mm")).plan
    assert codegen.generate(a).source == codegen.generate(b).source


def test_backend_names(monkeypatch):
    mech = mechc.load(ROOT / "examples" / "fourbar.mech")
    with pytest.raises(ValueError, match="backend"):
        mech.simulate(backend="fast")
    with pytest.raises(TypeError):
        mech.simulate(backend=1)
    monkeypatch.setenv("MECHC_BACKEND", "gpu")
    with pytest.raises(ValueError, match="MECHC_BACKEND"):
        mech.simulate()
    monkeypatch.setenv("MECHC_BACKEND", "numpy")
    assert execute.backend_name(None) == "numpy"
    assert execute.choose_backend(mech.plan, 1, 10 ** 9, "numpy") == "numpy"


def test_auto_keeps_small_runs_on_numpy():
    plan = mechc.load(ROOT / "examples" / "fourbar.mech").plan
    assert execute.choose_backend(plan, 1, 360) == "numpy"
    assert compiled.pays(plan, 1, 360) is False


def test_auto_break_evens(monkeypatch):
    """"auto" compiles from the work that pays for where the kernels are: loaded, on disk in a
    process that has loaded kernels before (numba started) or in a fresh one, or to compile;
    a CLUSTER step weighs STEP_WEIGHT steps."""
    fb = mechc.load(ROOT / "examples" / "fourbar.mech").plan  # 3 closed-form steps
    where = {"now": "disk"}
    monkeypatch.setattr(compiled, "cached", lambda plan, known=None: where["now"])
    monkeypatch.setattr(compiled, "_memo", {})
    assert compiled.AUTO_MEMORY < compiled.AUTO_WARM < compiled.AUTO_DISK < compiled.AUTO_COMPILE
    warm, cold = compiled.AUTO_WARM // 3 + 1, compiled.AUTO_DISK // 3 + 1
    assert not compiled.pays(fb, 1, warm) and compiled.pays(fb, 1, cold)
    monkeypatch.setitem(compiled._memo, "another plan's kernels", None)
    assert compiled.pays(fb, 1, warm) and not compiled.pays(fb, 1, warm - 2)
    where["now"] = "none"
    assert not compiled.pays(fb, 1, cold)
    assert compiled.pays(fb, 10, compiled.AUTO_COMPILE // 30 + 1)
    where["now"] = "memory"
    assert compiled.pays(fb, 1, compiled.AUTO_MEMORY // 3 + 1)
    wheels = mechc.load(ROOT / "examples" / "wheel_linkage_2.mech").plan  # one CLUSTER step
    where["now"] = "disk"
    n = compiled.AUTO_WARM // compiled.STEP_WEIGHT[wheels.steps[0].kind] + 1
    assert compiled.pays(wheels, 1, n) and not compiled.pays(wheels, 1, n - 2)


def test_auto_counts_numeric_blocks(monkeypatch):
    """A numeric block weighs NUMERIC_WEIGHT steps: a batch of 10 000 triads × 360 samples runs
    compiled even when its modules must be compiled (it counted nothing before, so "auto" ran
    numpy's Newton, some 40× slower, on 3.6 M samples), one run of 360 samples does not."""
    triad = mechc.load(ROOT / "examples" / "class3_triad.mech").plan
    assert any(st.kind.name == "NUMERIC" for st in triad.steps)
    monkeypatch.setattr(compiled, "_memo", {})
    # whatever the cache holds, the same answer (the blocks of the two backends agree to
    # rounding, not to the bit: the same command must give the same bytes warm or cold)
    for state in ("none", "disk", "memory"):
        monkeypatch.setattr(compiled, "cached", lambda plan, known=None, s=state: s)
        monkeypatch.setitem(compiled._memo, "another plan's kernels", None)
        assert compiled.pays(triad, 10_000, 360) and compiled.pays(triad, 1, 36_000)
        assert not compiled.pays(triad, 1, 360) and not compiled.pays(triad, 1, 3_600)


def _cli(args, code="", env=None):
    prog = ("import sys\n" + code + "\nfrom mechc.cli import main\nrc = main(sys.argv[1:])\n"
            "print('NUMBA' if sys.modules.get('numba') else 'NO-NUMBA', file=sys.stderr)\n"
            "sys.exit(rc)")
    return subprocess.run([sys.executable, "-c", prog, *args], capture_output=True, text=True,
                          cwd=ROOT, env=dict(os.environ, **(env or {})))


@pytest.mark.parametrize("backend", ["auto", "compiled"])
def test_check_does_not_import_numba(backend):
    got = _cli(["check", "examples/fourbar.mech", "examples/jansen_leg.mech"],
               env={"MECHC_BACKEND": backend})
    assert got.returncode == 0, got.stderr
    assert got.stderr.strip().endswith("NO-NUMBA")


def test_run_backend_option(tmp_path):
    out = tmp_path / "a.npz"
    got = _cli(["run", "examples/fourbar.mech", "--backend", "numpy", "-o", str(out)])
    assert got.returncode == 0 and got.stderr.strip().endswith("NO-NUMBA")
    got = _cli(["run", "examples/fourbar.mech", "--backend", "compiled", "-o",
                str(tmp_path / "b.npz")])
    assert got.returncode == 0 and got.stderr.strip().endswith("NUMBA"), got.stderr
    a, b = np.load(out), np.load(tmp_path / "b.npz")
    assert np.array_equal(a["P"], b["P"], equal_nan=True)
    bad = _cli(["run", "examples/fourbar.mech", "--backend", "fast", "-o", str(out)])
    assert bad.returncode == 2 and "invalid choice" in bad.stderr
    env = _cli(["run", "examples/fourbar.mech", "-o", str(out)], env={"MECHC_BACKEND": "x"})
    assert env.returncode == 2 and "MECHC_BACKEND" in env.stderr


@pytest.mark.parametrize("command", ["run", "animate"])
def test_compiled_without_numba_is_a_usage_error(tmp_path, command):
    out = tmp_path / ("a.npz" if command == "run" else "a.gif")
    got = _cli([command, "examples/fourbar.mech", "--backend", "compiled", "-o", str(out)],
               code="sys.modules['numba'] = None")
    assert got.returncode == 2, got.stderr
    assert "needs numba" in got.stderr and "Traceback" not in got.stderr
    assert not out.exists()


def test_a_step_kind_without_an_emitter_runs_with_numpy(monkeypatch):
    """Jansen's leg with the DYAD emitter taken away: its dyads run with numpy between the
    kernels of the other steps, and the run is the same."""
    from mechc.compiler.steps import StepKind

    mech = mechc.load(ROOT / "examples" / "jansen_leg.mech")
    t = sample_times(40, 1.0)
    before = codegen.segments(mech.plan)
    monkeypatch.delitem(codegen._EMITTERS, StepKind.DYAD)
    assert codegen.segments(mech.plan) != before
    assert_same(run_plan(mech.plan, t, backend="numpy"),
                run_plan(mech.plan, t, backend="compiled"))


# ---- frames, batches of designs and what the last kernel does (issue 14's speed targets) ----


def test_frame_lengths_are_the_constants_the_plan_knows():
    """The four-bar's coupler point divides by the dyad's radius |AB|; a slider's rail on the
    ground is a direction per design."""
    from mechc.runtime.frames import NORM, frame_lengths

    fb = mechc.load(ROOT / "examples" / "fourbar.mech").plan
    dyad, place = fb.steps[1], fb.steps[2]
    assert frame_lengths(fb) == (NORM, NORM, dyad.consts[0])
    assert fb.const_names[dyad.consts[0]] in ("|AB|", "|BA|")
    sc = mechc.load(ROOT / "examples" / "slider_crank.mech").plan
    assert any(isinstance(h, tuple) for h in frame_lengths(sc))
    assert place.kind.value == "place"


@settings(max_examples=200, deadline=None)
@given(st.floats(-1e308, 1e308), st.floats(-1e308, 1e308), st.integers(-320, 300))
def test_the_frame_norm_is_overflow_safe(x, y, e):
    """sqrt(dx² + dy²) where it is safe, scaled by a power of two elsewhere: a unit vector from
    10⁻³²⁰ to 10³⁰⁸ (hypot's, to rounding), for arrays and numbers alike."""
    from mechc.runtime.frames import unit

    dx, dy = x * 10.0 ** e if abs(e) < 300 else x, y * 10.0 ** (e % 7)
    if not (math.isfinite(dx) and math.isfinite(dy)) or (dx == 0 and dy == 0):
        return
    with np.errstate(all="ignore"):  # (squares that overflow, as run_plan has them)
        ex, ey = unit(dx, dy)
        ax, ay = unit(np.array([dx, 1.0]), np.array([dy, 0.0]))
    L = math.hypot(dx, dy)
    assert abs(ex - dx / L) <= 4e-16 and abs(ey - dy / L) <= 4e-16
    assert (ax[0], ay[0]) == (ex, ey) and (ax[1], ay[1]) == (1.0, 0.0)


@pytest.mark.parametrize("scale", [1.0, 1e150, 1e-150])
def test_computed_frames_agree_bitwise_at_any_scale(monkeypatch, scale):
    """The norm both backends compute (no plan of the examples needs it per sample: their
    frames are constants or the ground) gives the same bits in both, in and out of the range
    where squares are safe."""
    from mechc.runtime import frames

    def norm_only(plan):
        return tuple(frames.NORM for _ in plan.steps)

    monkeypatch.setattr(codegen, "frame_lengths", norm_only)
    monkeypatch.setattr(execute, "frame_lengths", norm_only)
    plan = mechc.load(ROOT / "examples" / "jansen_leg.mech").plan
    C = np.asarray(plan.constants, float)[None].copy()
    lengths = [i for i, n in enumerate(plan.const_names) if not n.endswith(
        (".branch", ".initial"))]
    C[0, lengths] *= scale
    t = sample_times(90, 1.0)
    a = run_plan(plan, t, C, backend="numpy")
    b = run_plan(plan, t, C, backend="compiled")
    assert a.valid.all() and np.isfinite(a.P).all()
    assert np.array_equal(a.P, b.P) and np.array_equal(a.valid, b.valid)
    base = run_plan(plan, t, backend="numpy").P * scale
    assert np.abs(a.P - base).max() <= 1e-13 * scale * _size(base / scale)


def test_designs_driven_alike_read_one_row_of_drive_values():
    """A broadcast Phi (every design driven alike: the kernel reads row 0 and tabulates its
    trig once) gives the bits of the same values written out per design, and numpy's."""
    plan = mechc.load(ROOT / "examples" / "jansen_leg.mech").plan
    D, t = 5, sample_times(72, 1.0)
    rng = np.random.default_rng(1)
    C = np.asarray(plan.constants, float)[None].repeat(D, axis=0)
    C *= rng.uniform(0.98, 1.02, C.shape) ** (np.arange(C.shape[1]) % 3 == 0)
    one = np.asarray(evaluate_law(plan.laws[0].expr, t), float)[None, None]
    shared = np.broadcast_to(one, (D, 1, t.size))
    a = run_plan(plan, t, C, phi=shared, backend="compiled", raw=False)
    b = run_plan(plan, t, C, phi=shared.copy(), backend="compiled", raw=False)
    c = run_plan(plan, t, C, phi=shared, backend="numpy", raw=False)
    for other in (b, c):
        assert np.array_equal(a.P, other.P, equal_nan=True)
        assert np.array_equal(a.valid, other.valid) and a.failures == other.failures


def test_the_last_kernel_nans_invalid_samples_and_flags_designs_placed_at_nan():
    """With raw=False the last kernel writes NaN where a sample is not valid (numpy makes
    them NaN after the steps), and RunOutput.unplaced names the designs that have a valid
    sample with a position that is not finite (here: a coupler point's constants NaN)."""
    plan = mechc.load(ROOT / "examples" / "fourbar.mech").plan
    C = np.asarray(plan.constants, float)[None].repeat(3, axis=0)
    C[1, plan.const_names.index("|AB|")] = 200.0  # fails where the circles miss
    C[2, plan.steps[2].consts[0]] = np.nan  # P's u: P is NaN at valid samples
    t = sample_times(120, 1.0)
    for raw in (False, True):
        a = run_plan(plan, t, C, backend="numpy", raw=raw)
        b = run_plan(plan, t, C, backend="compiled", raw=raw)
        assert np.array_equal(a.P, b.P, equal_nan=True) and a.failures == b.failures
        bits = [np.ascontiguousarray(o.P).view(np.int64) for o in (a, b)]  # NaN's bits too
        assert np.array_equal(*bits)
        assert np.array_equal(a.valid, b.valid) and not a.valid[1].all()
        assert (b.P is b.P_raw) == (not raw)
        scan = (a.valid & ~np.isfinite(a.P_raw).all(axis=(2, 3))).any(axis=1)
        assert a.unplaced is None and scan.tolist() == [False, False, True]
        assert b.unplaced is not None and b.unplaced.tolist() == scan.tolist()
