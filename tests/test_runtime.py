"""The plan and runtime against independent solutions.

Closed forms are written out here (not taken from mechc); where no closed form is practical
(a class-III triad, a hydraulic boom, Jansen's leg) the brute-force solver of
``tests/reference_solver.py`` (all equations at once, scipy) is the reference.
"""

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from reference_solver import solve_reference

import mechc
from mechc.compiler import compile_file, compile_text
from mechc.compiler.plan import compile_plan
from mechc.compiler.steps import Plan, StepKind
from mechc.runtime.execute import run_plan
from mechc.simulate import sample_times

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def run(model, steps=None, duration=None):
    steps = steps or model.steps
    duration = duration or model.duration
    t = sample_times(steps, duration)
    out = run_plan(compile_plan(model), t)
    return t, out.P[0], out.valid[0]


def model_of(text: str):
    r = compile_text(text)
    assert r.ok, [d.message for d in r.diagnostics]
    return r.models[0]


def idx(model, name):
    return model.point_index(name)


FOURBAR = """
mechanism m {
    ground O2 = (0, 0)
    ground O4 = (60, 0)
    joint  A  = (0, 20)
    joint  B  = intersect(circle(A, 70), circle(O4, 50), SIDE)
    point  P  = intersect(circle(A, 30), circle(B, 45), left)
    link crank = [O2, A]
    link coupler = [A, B, P]
    link rocker = [O4, B]
    drive motor rotary at O2 from ground to A { speed 60 rpm }
}"""


@pytest.mark.parametrize("side, sign", [("left", 1.0), ("right", -1.0)])
def test_fourbar_both_branches_against_the_closed_form(side, sign):
    m = model_of(FOURBAR.replace("SIDE", side))
    t, P, valid = run(m)
    assert valid.all()
    th = math.pi / 2 + 2 * math.pi * t  # 60 rpm from the sketched 90 deg
    A = np.stack([20 * np.cos(th), 20 * np.sin(th)], axis=1)
    O4 = np.array([60.0, 0.0])
    d = np.linalg.norm(O4 - A, axis=1)
    a = (70 ** 2 - 50 ** 2 + d ** 2) / (2 * d)
    h = np.sqrt(70 ** 2 - a ** 2)
    e = (O4 - A) / d[:, None]
    n = np.stack([-e[:, 1], e[:, 0]], axis=1)
    B = A + a[:, None] * e + sign * h[:, None] * n
    assert np.abs(P[:, idx(m, "A")] - A).max() < 1e-9
    assert np.abs(P[:, idx(m, "B")] - B).max() < 1e-9


def test_slider_crank_against_the_closed_form():
    m = compile_file(EXAMPLES / "slider_crank.mech").models[0]
    _t, P, valid = run(m)
    assert valid.all()
    A = P[:, idx(m, "A")]
    crank = math.dist((m.points[idx(m, "A")].x, m.points[idx(m, "A")].y),
                      (m.points[idx(m, "O")].x, m.points[idx(m, "O")].y))
    rod = math.dist((m.points[idx(m, "A")].x, m.points[idx(m, "A")].y),
                    (m.points[idx(m, "C")].x, m.points[idx(m, "C")].y))
    th = np.arctan2(A[:, 1], A[:, 0])
    x = crank * np.cos(th) + np.sqrt(rod ** 2 - (crank * np.sin(th)) ** 2)
    C = P[:, idx(m, "C")]
    assert np.abs(C[:, 0] - x).max() < 1e-9 and np.abs(C[:, 1]).max() < 1e-9


def test_offset_slider_on_a_tilted_rail():
    m = model_of("""
mechanism tilted {
    ground O = (0, 0)
    ground R1 = polar(-100, 30 deg) + (0, 15)
    ground R2 = polar(200, 30 deg) + (0, 15)
    joint  A = polar(20, 0 deg)
    joint  C = intersect(circle(A, 80), line(R1, R2), near (80, 60))
    link crank = [O, A]
    link rod = [A, C]
    slot rail on ground from R1 to R2 carries C
    drive motor rotary at O from ground to A { speed 30 rpm }
}""")
    _t, P, valid = run(m)
    assert valid.all()
    # closed form in rail coordinates: u along the rail, w across it
    e = np.array([math.cos(math.radians(30)), math.sin(math.radians(30))])
    nrm = np.array([-e[1], e[0]])
    base = np.array([0.0, 15.0])
    A = P[:, idx(m, "A")]
    wa = (A - base) @ nrm
    ua = (A - base) @ e
    u = ua + np.sqrt(80 ** 2 - wa ** 2)
    C = base + u[:, None] * e
    assert np.abs(P[:, idx(m, "C")] - C).max() < 1e-9


def test_inverted_slider_crank_slot_on_a_moving_link():
    m = compile_file(EXAMPLES / "inverted_slider_crank.mech").models[0]
    t, P, valid = run(m)
    assert valid.all()
    s = m.slots[0]
    # the pin lies on the slot line of the moving link at every sample, and the slotted link
    # turns about its ground pivot as atan2 of the pin seen from it
    a, b, c = P[:, s.start], P[:, s.end], P[:, s.carried]
    cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    assert np.abs(cross / np.linalg.norm(b - a, axis=1)).max() < 1e-9
    ref = solve_reference(m, t)
    assert np.nanmax(np.abs(ref["P"] - P)) < 1e-8


def test_scotch_yoke_prismatic_and_slot():
    m = compile_file(ROOT / "examples" / "scotch_yoke.mech").models[0]
    _t, P, valid = run(m)
    assert valid.all()
    A = P[:, idx(m, "A")]
    Y = P[:, idx(m, "Y")]
    y0 = m.points[idx(m, "Y")]
    a0 = m.points[idx(m, "A")]
    # the yoke translates only horizontally, by exactly the pin's x displacement
    assert np.abs(Y[:, 1] - y0.y).max() < 1e-9
    assert np.abs((Y[:, 0] - y0.x) - (A[:, 0] - a0.x)).max() < 1e-9


def test_five_bar_with_two_drives():
    m = compile_file(EXAMPLES / "five_bar.mech").models[0]
    t, P, valid = run(m)
    assert valid.all()
    ref = solve_reference(m, t)
    assert np.nanmax(np.abs(ref["P"] - P)) < 1e-8


@pytest.mark.parametrize("name", ["class3_triad", "hydraulic_boom", "jansen_leg",
                                  "quick_return", "tilted_slider", "watt_six_bar",
                                  "stephenson_six_bar", "cam_follower_like"])
def test_against_the_brute_force_reference(name):
    m = compile_file(EXAMPLES / f"{name}.mech").models[0]
    t, P, valid = run(m, steps=90)
    ref = solve_reference(m, t)
    assert valid.all() and ref["valid"].all()
    assert np.abs(ref["P"] - P).max() < 1e-8 * max(1.0, np.abs(P).max())


def test_class3_triad_is_one_numeric_block():
    m = compile_file(EXAMPLES / "class3_triad.mech").models[0]
    plan = compile_plan(m)
    numeric = [s for s in plan.steps if s.kind is StepKind.NUMERIC]
    assert len(numeric) == 1 and len(numeric[0].bodies) == 4


@pytest.mark.parametrize("law, expected", [
    ("angle = interp(t, [0 s, 0.5 s, 1 s], [0 deg, 90 deg, 45 deg])",
     lambda t: np.radians(np.interp(t, [0, 0.5, 1], [0, 90, 45]))),
    ("angle = 90 deg * smoothstep(0.2 s, 0.8 s, t)",
     lambda t: np.radians(90) * (lambda x: x * x * (3 - 2 * x))(np.clip((t - 0.2) / 0.6, 0, 1))),
    ("angle = initial + 30 deg * sin(360 deg/s * t)",
     lambda t: np.radians(0) + np.radians(30) * np.sin(2 * np.pi * t)),
])
def test_schedules_drive_the_crank(law, expected):
    m = model_of(f"""
mechanism c {{
    ground O = (0, 0); ground O4 = (60, 0)
    joint A = (20, 0)
    joint B = intersect(circle(A, 70), circle(O4, 50), left)
    link crank = [O, A]; link coupler = [A, B]; link rocker = [O4, B]
    drive d rotary at O from ground to A {{ {law} }}
}}""")
    t, P, _valid = run(m, steps=101)
    th = expected(t)
    A = P[:, idx(m, "A")]
    assert np.abs(A - 20 * np.stack([np.cos(th), np.sin(th)], axis=1)).max() < 1e-9


def every_example_model():
    for path in sorted(EXAMPLES.glob("*.mech")):
        for m in compile_file(path).models:
            if not m.pairs:
                yield m


@pytest.mark.parametrize("model", list(every_example_model()), ids=lambda m: m.name)
def test_every_distance_holds_at_every_valid_sample(model):
    _t, P, valid = run(model)
    assert valid.all()
    size = max(1.0, np.abs(P[valid]).max())
    for body in model.bodies:
        pts = list(body.points)
        for i, j in zip(pts, pts[1:] + pts[:1]):
            if i == j:
                continue
            d0 = math.dist((model.points[i].x, model.points[i].y),
                           (model.points[j].x, model.points[j].y))
            d = np.linalg.norm(P[:, i] - P[:, j], axis=1)
            assert np.abs(d - d0).max() < 1e-9 * size


@pytest.mark.parametrize("model", list(every_example_model()), ids=lambda m: m.name)
def test_plan_json_round_trip(model):
    plan = compile_plan(model)
    again = Plan.from_json(plan.to_json())
    assert again == plan
    t = sample_times(20, 1.0)
    assert np.array_equal(run_plan(plan, t).P, run_plan(again, t).P, equal_nan=True)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(st.floats(15, 25), st.floats(65, 75), st.floats(45, 55)),
                min_size=1, max_size=4))
def test_a_batch_of_designs_equals_one_at_a_time(designs):
    mech = mechc.loads("""
param crank = 20 mm
param coupler = 70 mm
param rocker = 50 mm
mechanism f {
    ground O2 = (0, 0); ground O4 = (60, 0)
    joint A = polar(crank, 90 deg)
    joint B = intersect(circle(A, coupler), circle(O4, rocker), left)
    link l1 = [O2, A]; link l2 = [A, B]; link l3 = [O4, B]
    drive d rotary at O2 from ground to A { speed 60 rpm }
}""")
    cr, co, ro = (np.array(v) for v in zip(*designs))
    batch = mech.simulate(steps=36, params={"crank": cr, "coupler": co, "rocker": ro},
                          allow_partial=True)
    for k, (a, b, c) in enumerate(designs):
        one = mechc.loads(f"""
mechanism f {{
    ground O2 = (0, 0); ground O4 = (60, 0)
    joint A = polar({a}, 90 deg)
    joint B = intersect(circle(A, {b}), circle(O4, {c}), left)
    link l1 = [O2, A]; link l2 = [A, B]; link l3 = [O4, B]
    drive d rotary at O2 from ground to A {{ speed 60 rpm }}
}}""").simulate(steps=36, allow_partial=True)
        assert np.array_equal(batch[k].valid, one.valid)
        assert np.allclose(batch[k].P, one.P, atol=1e-9, equal_nan=True)


def test_the_vectorised_designs_agree_with_the_compiler_one_by_one():
    from mechc import simulate as sim

    mech = mechc.loads("""
param crank = 20 mm
param coupler = 70 mm
mechanism f {
    ground O2 = (0, 0); ground O4 = (60, 0)
    joint A = polar(crank, 90 deg)
    joint B = intersect(circle(A, coupler), circle(O4, 50), left)
    point P = intersect(circle(A, 30), circle(B, 45), right)
    link l1 = [O2, A]; link l2 = [A, B, P]; link l3 = [O4, B]
    drive d rotary at O2 from ground to A { angle = initial + 20 deg * sin(360 deg/s * t) }
}""")
    values = {"crank": np.array([18.0, 20.0, 23.0, 40.0]),
              "coupler": np.array([68.0, 70.0, 72.0, 45.0])}
    source = mech.result.session.source_of(mech.model)
    fast = sim._designs_at_once(mech, values, 50, 1.0, True, *source)
    slow = sim._designs_one_by_one(mech, values, 50, 1.0, True)
    assert np.array_equal(fast.valid, slow.valid)
    assert np.allclose(fast.P, slow.P, atol=1e-9, equal_nan=True)
    assert np.allclose(fast.Phi, slow.Phi, atol=1e-12)
    assert np.allclose(fast.structure["D"], slow.structure["D"], atol=1e-9)


def _circles(p, r1, q, r2, left=True):
    """The circle-circle intersection, written here for the tests: left of p->q or right."""
    d = np.linalg.norm(q - p, axis=-1)
    a = (r1 ** 2 - r2 ** 2 + d ** 2) / (2 * d)
    h = np.sqrt(r1 ** 2 - a ** 2) * (1 if left else -1)
    e = (q - p) / d[..., None]
    n = np.stack([-e[..., 1], e[..., 0]], axis=-1)
    return p + a[..., None] * e + h[..., None] * n


def test_five_bar_with_two_drives_closed_form():
    m = compile_file(EXAMPLES / "five_bar.mech").models[0]
    t, P, valid = run(m)
    assert valid.all()
    th1 = np.radians(120) + 2 * np.pi * t  # 60 rpm
    th2 = np.radians(60) - np.pi * t  # -30 rpm
    A = 30 * np.stack([np.cos(th1), np.sin(th1)], 1)
    B = np.array([70.0, 0.0]) + 30 * np.stack([np.cos(th2), np.sin(th2)], 1)
    C = _circles(A, 70, B, 70, left=True)
    assert np.abs(P[:, idx(m, "C")] - C).max() < 1e-9


def test_hydraulic_boom_closed_form():
    m = compile_file(EXAMPLES / "hydraulic_boom.mech").models[0]
    t, P, valid = run(m)
    assert valid.all()
    Q = np.array([30.0, -50.0])
    q = np.hypot(*Q)
    L0 = np.hypot(*(90 * np.array([np.cos(np.radians(20)), np.sin(np.radians(20))]) - Q))
    L = np.interp(t, [0, 2, 3, 5], [L0, L0 + 20, L0 + 20, L0])  # the drive's law, by hand
    beta = np.arctan2(Q[1], Q[0]) + np.arccos((q ** 2 + 90 ** 2 - L ** 2) / (2 * 90 * q))
    H = 220 * np.stack([np.cos(beta), np.sin(beta)], 1)
    assert np.abs(P[:, idx(m, "H")] - H).max() < 1e-9


def test_jansen_leg_closed_form():
    m = compile_file(EXAMPLES / "jansen_leg.mech").models[0]
    t, P, valid = run(m)
    assert valid.all()
    a, b, c, d, e, f, g, h, i, j, k, l, mm = (38, 41.5, 39.3, 40.1, 55.8, 39.4, 36.7, 65.7, 49,
                                              50, 61.9, 7.8, 15)
    th = np.pi / 2 - 2 * np.pi * t  # -60 rpm from 90 degrees
    X = mm * np.stack([np.cos(th), np.sin(th)], 1)
    Z = np.broadcast_to(np.array([-a, -l]), X.shape)
    T = _circles(X, j, Z, b, left=False)
    W = _circles(Z, d, T, e, left=True)
    M = _circles(X, k, Z, c, left=True)
    N = _circles(W, f, M, g, left=False)
    F = _circles(N, h, M, i, left=False)
    for name, ref in zip("XTWMNF", (X, T, W, M, N, F)):
        assert np.abs(P[:, idx(m, name)] - ref).max() < 1e-9, name


def test_block_on_a_tilted_guide_with_an_offset_tracer():
    m = model_of("""
mechanism block {
    ground O = (0, 0)
    ground R1 = polar(40 mm, 30 deg)
    ground R2 = polar(140 mm, 30 deg)
    joint A = polar(20, 120 deg)
    joint C = intersect(circle(A, 80), line(R1, R2), near polar(90 mm, 30 deg))
    point K = C + rotate((15, 8), 30 deg)
    link crank = [O, A]
    link rod = [A, C]
    link block = [C, K]
    prismatic guide on ground from R1 to R2 carries block at C
    drive motor rotary at O from ground to A { speed 120 rpm }
}""")
    t, P, valid = run(m, steps=180, duration=0.5)
    assert valid.all()
    e = np.array([np.cos(np.radians(30)), np.sin(np.radians(30))])
    nrm = np.array([-e[1], e[0]])
    th = np.radians(120) + 4 * np.pi * t
    A = 20 * np.stack([np.cos(th), np.sin(th)], 1)
    s = A @ e + np.sqrt(80 ** 2 - (A @ nrm) ** 2)  # C = s e on the guide through O
    C = s[:, None] * e
    K = C + 15 * e + 8 * nrm  # the block never turns: the tracer keeps its offset
    assert np.abs(P[:, idx(m, "C")] - C).max() < 1e-9
    assert np.abs(P[:, idx(m, "K")] - K).max() < 1e-9


def test_a_numeric_block_does_not_stop_half_a_turn_away():
    """A drive between two moving links (one numeric block) asked for 180 degrees more than the
    sketch: a residual with roots at half turns would accept the sketch as it is."""
    m = model_of("""
mechanism f {
    ground O2 = (0, 0); ground O4 = (60, 0)
    joint A = (0, 20)
    joint B = intersect(circle(A, 70), circle(O4, 50), left)
    link crank = [O2, A]; link coupler = [A, B]; link rocker = [O4, B]
    drive d rotary at A from O2 to B { angle = initial + 100 deg + 5 deg/s * t }
}""")
    t, P, valid = run(m, steps=20)
    ref = solve_reference(m, t)
    both = valid & ref["valid"]
    assert both.any()
    assert np.abs(ref["P"][both] - P[both]).max() < 1e-8


def test_a_schedule_without_a_value_stops_the_run():
    mech = mechc.loads("""
mechanism s {
    ground O = (0, 0); joint A = (0, 20)
    link crank = [O, A]
    drive d rotary at O from ground to A { angle = 90 deg + asin(2 * t / 1 s - 0.5) }
    simulate { steps 10 }
}""")
    with pytest.raises(mechc.SimulationError, match="M0606"):
        mech.simulate()
    r = mech.simulate(allow_partial=True)
    assert r.valid[:8].all() and not r.valid[8:].any()


YOKE_ON_A_TURNING_GUIDE = """
mechanism yoke {
    ground O = (0, 0)
    ground H = (-60, 10)
    joint  A = polar(20, 60 deg)
    joint  G2 = H + polar(150, 10 deg)
    joint  Y  = H + polar(70, 10 deg)
    joint  S1 = A - polar(25, 75 deg)
    joint  S2 = A + polar(30, 75 deg)
    link crank = [O, A]
    link arm   = [H, G2]
    link block = [Y, S1, S2]
    prismatic guide on arm from H to G2 carries block at Y
    slot groove on block from S1 to S2 carries A
    drive motor rotary at O from ground to A { speed 60 rpm }
    drive tilt rotary at H from ground to G2 { angle = initial + 15 deg * sin(360 deg/s * t) }
}
"""


@pytest.mark.parametrize("text", ["tilted", "turning"])
def test_a_sliding_block_placed_by_its_slot_pin_is_closed_form(text):
    """The block's point on its guide where its own slot passes the crank pin (LINE_LINE): on a
    fixed tilted guide with a slanted slot, and on a guide that turns; against the reference."""
    src = YOKE_ON_A_TURNING_GUIDE
    if text == "tilted":
        src = src.replace("link arm   = [H, G2]\n", "").replace("joint  G2", "ground G2") \
            .replace("prismatic guide on arm", "prismatic guide on ground") \
            .replace("    drive tilt", "    # drive tilt")
    m = compile_text(src).models[0]
    kinds = [s.kind for s in compile_plan(m).steps]
    assert StepKind.LINE_LINE in kinds and StepKind.NUMERIC not in kinds
    t, P, valid = run(m)
    assert valid.all()
    ref = solve_reference(m, t)
    assert ref["valid"].all()
    assert np.nanmax(np.abs(ref["P"] - P)) < 1e-8


def test_every_result_has_warnings_even_a_design_of_a_batch():
    """`Result.warnings` is a declared field: a design taken from a batch has it too (it used
    to be set only on single runs, so `batch[d].warnings` raised AttributeError)."""
    import mechc

    mech = mechc.loads("""\
param r = 20 in 10 .. 30
mechanism crank {
    ground O = (0, 0)
    joint  A = polar(r, 0 deg)
    link arm = [O, A]
    drive d rotary at O from ground to A { speed 60 rpm }
}
""")
    batch = mech.simulate(params={"r": [15, 25]}, steps=8)
    assert batch[1].warnings == []
    assert mech.simulate(steps=8).warnings == []


def test_an_overflowing_schedule_gives_a_reason_and_no_numpy_warning():
    """A schedule that overflows is not a number at those samples: the run says so (M0606)
    and numpy's RuntimeWarning, which names a file inside mechc, never reaches the user."""
    import warnings

    import mechc

    mech = mechc.loads("""\
mechanism crank {
    ground O = (0, 0)
    joint  A = polar(20, 0 deg)
    link arm = [O, A]
    drive d rotary at O from ground to A {
        angle = initial + 1 deg * (exp(1000 / 1 s * t) - exp(1000 / 1 s * t))
    }
}
""")  # (the two exponentials cancel until they overflow: a smooth growth is M0609 earlier)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = mech.simulate(steps=50, allow_partial=True)
        with pytest.raises(mechc.SimulationError, match="M0606"):
            mech.simulate(steps=50)
    assert res.valid[:3].all() and not res.valid[-1]
