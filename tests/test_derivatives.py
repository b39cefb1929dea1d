"""Velocities and accelerations (runtime/derivatives.py): V, A, Omega, Alpha against independent
computations — central differences of the reference solver's positions for every example,
textbook closed forms for the four-bar and the slider-crank, Willis' equation for every rolling
pair, finite differences and closed forms for the drive laws — and their plumbing: the API,
batches, the result file, the CLI flag, both backends."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import mechc
from mechc.cli import main
from mechc.compiler.law import evaluate_law, law_rates
from mechc.compiler.model import PairKind
from mechc.runtime.derivative_steps import KERNELS, Frame
from mechc.runtime.jets import Jet
from tests.reference_solver import solve_reference

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
SPEC = ROOT.parent / "shared" / "spec" / "examples"
FILES = sorted(EXAMPLES.glob("*.mech")) + sorted(SPEC.glob("*.mech"))

# 5-point central differences: f′ ≈ (f₋₂ − 8f₋₁ + 8f₁ − f₂)/12h, f″ ≈ (−f₋₂ + 16f₋₁ − 30f₀ +
# 16f₁ − f₂)/12h². Their truncation errors are O(h⁴) (h⁴ f⁽⁵⁾/30, h⁴ f⁽⁶⁾/90), their rounding
# errors O(δ/h) and O(δ/h²) for positions accurate to δ (the reference's are good to ~10⁻¹⁶ of
# the size). h is H_TURN rad of the fastest drive (or H_TURN of the size for a linear one):
# the double rocker, whose pose changes fast near its extreme positions, is off by 1.4·10⁻⁵ at
# 0.02 rad and 5·10⁻⁸ at 0.005 (the h⁴ truncation); at 0.002 truncation is ~10⁻⁹ and rounding
# ~10⁻¹⁰ for the accelerations (δ/(h²ω²·size) ≈ 10⁻¹⁶/4·10⁻⁶).
H_TURN = 0.002
WEIGHTS_V = np.array([1.0, -8.0, 0.0, 8.0, -1.0]) / 12.0
WEIGHTS_A = np.array([-1.0, 16.0, -30.0, 16.0, -1.0]) / 12.0


def _stencil(model, r, picks):
    """The stencil step h (s) and the times t ± h, ± 2h around the picked samples."""
    times = r.times
    rate = 1.0 / max(float(times[-1]), 1e-9)
    size = float(np.nanmax(np.abs(r.P))) or 1.0
    for dr in model.drives:
        _, d1, _ = law_rates(dr.law.expr, times)
        w = float(np.nanmax(np.abs(np.broadcast_to(d1, times.shape))))
        rate = max(rate, w if dr.law.quantity == "angle" else w / size)
    h = H_TURN / rate
    at = np.concatenate([times[k] + h * np.arange(-2, 3) for k in picks])
    return h, at


def _smooth_laws(model, t, h) -> bool:
    """Whether every drive law is smooth across t ± 2h (its 5-point differences agree with
    its exact rates): no stencil across a knot of an `interp` or an end of a `smoothstep`."""
    at = t + h * np.arange(-2, 3)
    for dr in model.drives:
        f = np.broadcast_to(np.asarray(evaluate_law(dr.law.expr, at), float), at.shape)
        _, d1, d2 = (float(np.broadcast_to(x, (1,))[0]) for x in law_rates(dr.law.expr,
                                                                            np.array([t])))
        fd1 = WEIGHTS_V @ f / h
        fd2 = WEIGHTS_A @ f / h ** 2
        if abs(fd1 - d1) > 1e-7 * (1 + abs(d1)) or abs(fd2 - d2) > 1e-5 * (1 + abs(d2)):
            return False
    return True


@pytest.mark.parametrize("path", FILES, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_every_example_against_central_differences_of_the_reference(path):
    mech = mechc.load(path)
    model = mech.model
    r = mech.simulate(steps=48, derivatives=True)
    picks = list(range(3, 48, 7))
    h, at = _stencil(model, r, picks)
    ref = solve_reference(model, at)
    P = ref["P"].reshape(len(picks), 5, *ref["P"].shape[1:])
    th = ref["theta"].reshape(len(picks), 5, -1)
    names = [b.name for b in model.bodies]
    assert r.body_names == tuple(names[1:])
    # the scales errors are relative to (an acceleration's at least a velocity's times the
    # fastest drive's rate: a body turning steadily has no angular acceleration to scale by)
    rate = H_TURN / h
    vscale = np.nanmax(np.abs(r.V))
    ascale = max(np.nanmax(np.abs(r.A)), vscale * rate)
    wscale = max(np.nanmax(np.abs(r.Omega), initial=0.0), rate)
    bscale = max(np.nanmax(np.abs(r.Alpha), initial=0.0), wscale * rate)
    checked = 0
    for n, k in enumerate(picks):
        if not (r.valid[k] and ref["valid"][5 * n:5 * n + 5].all()
                and _smooth_laws(model, r.times[k], h)):
            continue
        checked += 1
        V = np.tensordot(WEIGHTS_V, P[n], axes=1) / h
        A = np.tensordot(WEIGHTS_A, P[n], axes=1) / h ** 2
        assert np.abs(r.V[k] - V).max() <= 1e-6 * vscale, (k, r.V[k], V)
        assert np.abs(r.A[k] - A).max() <= 1e-6 * ascale, (k, r.A[k], A)
        W = np.tensordot(WEIGHTS_V, th[n], axes=1)[1:] / h
        B = np.tensordot(WEIGHTS_A, th[n], axes=1)[1:] / h ** 2
        assert np.abs(r.Omega[k] - W).max() <= 1e-6 * wscale, (k, r.Omega[k], W)
        assert np.abs(r.Alpha[k] - B).max() <= 1e-6 * bscale, (k, r.Alpha[k], B)
    assert checked >= len(picks) // 2


# ---- textbook closed forms -------------------------------------------------------------------

#: the four-bar of examples/fourbar.mech, driven with a varying speed (so that α2 ≠ 0)
FOURBAR = (EXAMPLES / "fourbar.mech").read_text().replace(
    "{ speed 60 rpm }", "{ angle = initial + 3 rad/s * t + 2 rad/s * t * t / 1 s }")


def test_fourbar_against_nortons_vector_loop_equations():
    """Norton, *Design of Machinery* (McGraw-Hill), the four-bar's vector loop
    a·e^{jθ2} + b·e^{jθ3} − c·e^{jθ4} − d = 0 differentiated: the angular velocities of
    eq. 6.18 (§6.7), ω3 = a·ω2·sin(θ4 − θ2) / (b·sin(θ3 − θ4)) and
    ω4 = a·ω2·sin(θ2 − θ3) / (c·sin(θ4 − θ3)), the point velocities V_A = a·ω2·j·e^{jθ2} and
    V_B = c·ω4·j·e^{jθ4} (eq. 6.19), and the angular accelerations of eq. 7.12 (§7.3),
    α3 = (C·D − A·F)/(A·E − B·D), α4 = (C·E − B·F)/(A·E − B·D) with A = c·sin θ4,
    B = b·sin θ3, C = a·α2·sin θ2 + a·ω2²·cos θ2 + b·ω3²·cos θ3 − c·ω4²·cos θ4, D = c·cos θ4,
    E = b·cos θ3, F = a·α2·cos θ2 − a·ω2²·sin θ2 − b·ω3²·sin θ3 + c·ω4²·sin θ4. The angles
    are read from mechc's positions; the equations give the rates from them alone."""
    r = mechc.loads(FOURBAR).simulate(steps=90, derivatives=True)
    t = r.times
    O2, O4, A, B = (r.point(n) for n in ("O2", "O4", "A", "B"))
    a, b, c = 20.0, 70.0, 50.0
    th2 = np.arctan2(*(A - O2).T[::-1])
    th3 = np.arctan2(*(B - A).T[::-1])
    th4 = np.arctan2(*(B - O4).T[::-1])
    w2, al2 = 3.0 + 4.0 * t, 4.0 + 0 * t
    w3 = a * w2 * np.sin(th4 - th2) / (b * np.sin(th3 - th4))
    w4 = a * w2 * np.sin(th2 - th3) / (c * np.sin(th4 - th3))
    cA, cB, cD, cE = c * np.sin(th4), b * np.sin(th3), c * np.cos(th4), b * np.cos(th3)
    cC = (a * al2 * np.sin(th2) + a * w2 ** 2 * np.cos(th2) + b * w3 ** 2 * np.cos(th3)
          - c * w4 ** 2 * np.cos(th4))
    cF = (a * al2 * np.cos(th2) - a * w2 ** 2 * np.sin(th2) - b * w3 ** 2 * np.sin(th3)
          + c * w4 ** 2 * np.sin(th4))
    al3 = (cC * cD - cA * cF) / (cA * cE - cB * cD)
    al4 = (cC * cE - cB * cF) / (cA * cE - cB * cD)
    crank, coupler, rocker = (r.body_names.index(n) for n in ("crank", "coupler", "rocker"))
    for got, want in ((r.Omega[:, crank], w2), (r.Omega[:, coupler], w3),
                      (r.Omega[:, rocker], w4), (r.Alpha[:, crank], al2),
                      (r.Alpha[:, coupler], al3), (r.Alpha[:, rocker], al4)):
        assert np.abs(got - want).max() <= 1e-9 * np.abs(want).max()
    VA = a * w2[:, None] * np.stack([-np.sin(th2), np.cos(th2)], axis=1)
    VB = c * w4[:, None] * np.stack([-np.sin(th4), np.cos(th4)], axis=1)
    assert np.abs(r.V[:, r.point_names.index("A")] - VA).max() <= 1e-9 * np.abs(VA).max()
    assert np.abs(r.V[:, r.point_names.index("B")] - VB).max() <= 1e-9 * np.abs(VB).max()


SLIDER = (EXAMPLES / "offset_slider_crank.mech").read_text().replace(
    "{ speed 60 rpm }", "{ angle = initial + 5 rad/s * t + 1.5 rad/s * t * t / 1 s }")


def test_offset_slider_crank_against_its_vector_loop():
    """The offset slider-crank by the same vector-loop method (Norton, *Design of
    Machinery*, §6.7 and §7.3, the offset crank-slider), written out from the loop
    a·e^{jθ2} + b·e^{jθ3} = d + j·e (crank a, rod b, slider at (d, e)): the imaginary part
    gives a·ω2·cos θ2 + b·ω3·cos θ3 = 0, so ω3 = −a·ω2·cos θ2 / (b·cos θ3), and
    α3 = (a·ω2²·sin θ2 + b·ω3²·sin θ3 − a·α2·cos θ2) / (b·cos θ3); the real part the slider's
    ḋ = −a·ω2·sin θ2 − b·ω3·sin θ3 and d̈ = −a·α2·sin θ2 − a·ω2²·cos θ2 − b·α3·sin θ3 −
    b·ω3²·cos θ3."""
    r = mechc.loads(SLIDER).simulate(steps=90, derivatives=True)
    t = r.times
    O, A, C = (r.point(n) for n in ("O", "A", "C"))
    a, b = 25.0, 90.0
    th2 = np.arctan2(*(A - O).T[::-1])
    th3 = np.arctan2(*(C - A).T[::-1])
    w2, al2 = 5.0 + 3.0 * t, 3.0
    w3 = -a * w2 * np.cos(th2) / (b * np.cos(th3))
    al3 = (a * w2 ** 2 * np.sin(th2) + b * w3 ** 2 * np.sin(th3) - a * al2 * np.cos(th2)) \
        / (b * np.cos(th3))
    dd = -a * w2 * np.sin(th2) - b * w3 * np.sin(th3)
    ddd = (-a * al2 * np.sin(th2) - a * w2 ** 2 * np.cos(th2) - b * al3 * np.sin(th3)
           - b * w3 ** 2 * np.cos(th3))
    rod = r.body_names.index("rod")
    assert np.abs(r.Omega[:, rod] - w3).max() <= 1e-9 * np.abs(w3).max()
    assert np.abs(r.Alpha[:, rod] - al3).max() <= 1e-9 * np.abs(al3).max()
    c = r.point_names.index("C")
    assert np.abs(r.V[:, c, 0] - dd).max() <= 1e-9 * np.abs(dd).max()
    assert np.abs(r.A[:, c, 0] - ddd).max() <= 1e-9 * np.abs(ddd).max()
    assert np.abs(r.V[:, c, 1]).max() <= 1e-9 * np.abs(dd).max()  # along the rail


# ---- rolling pairs: Willis' equation ----------------------------------------------------------

WHEELED = [p for p in FILES if " mesh " in p.read_text() or "belt " in p.read_text()]


@pytest.mark.parametrize("path", WHEELED, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_rolling_pairs_obey_willis_equation(path):
    """For every pair, r1·(ω1 − ω_c) ± r2·(ω2 − ω_c) = 0 at every sample, ω_c the turning rate
    of the line from the first center to the second (the carrier's), + for an external mesh
    and a crossed belt, − for an internal mesh and an open belt: Willis' equation of each
    pair, from the wheels' Omega and the centers' V."""
    mech = mechc.load(path)
    model = mech.model
    r = mech.simulate(steps=60, derivatives=True)
    assert model.pairs

    def omega(w):
        body = model.wheels[w].body
        return np.zeros(len(r.times)) if body == 0 else r.Omega[:, body - 1]

    for pair in model.pairs:
        w1, w2 = model.wheels[pair.first], model.wheels[pair.second]
        sign = 1.0 if pair.kind in (PairKind.EXTERNAL, PairKind.CROSSED) else -1.0
        d = r.P[:, w2.center] - r.P[:, w1.center]
        dv = r.V[:, w2.center] - r.V[:, w1.center]
        wc = (d[:, 0] * dv[:, 1] - d[:, 1] * dv[:, 0]) / (d * d).sum(axis=1)
        lhs = w1.radius * (omega(pair.first) - wc) + sign * w2.radius * (omega(pair.second) - wc)
        scale = max(w1.radius * np.abs(omega(pair.first)).max(),
                    w2.radius * np.abs(omega(pair.second)).max())
        assert np.abs(lhs).max() <= 1e-10 * scale, (pair, lhs)


def test_planetary_ratios():
    """examples/planetary.mech: with the sun fixed the planet turns 3 times and the ring 1.5
    times as fast as the arm (its header's known property, Willis' equation)."""
    r = mechc.load(EXAMPLES / "planetary.mech").simulate(steps=40, derivatives=True)
    arm, planet, ring = (r.Omega[:, r.body_names.index(n)] for n in ("arm", "planet", "ring"))
    assert np.allclose(arm, np.pi, rtol=1e-12)
    assert np.allclose(planet, 3 * arm, rtol=1e-12) and np.allclose(ring, 1.5 * arm, rtol=1e-12)
    assert np.abs(r.Alpha).max() < 1e-9


# ---- drive laws ------------------------------------------------------------------------------

def _num(t, expr):
    return np.broadcast_to(np.asarray(evaluate_law(expr, t), float), t.shape)


def _check_rates(expr, t, h=1e-4, rtol=1e-6):
    v, d1, d2 = (np.broadcast_to(np.asarray(x, float), t.shape) for x in law_rates(expr, t))
    assert np.array_equal(v, _num(t, expr), equal_nan=True)
    f = np.stack([_num(t + k * h, expr) for k in range(-2, 3)])
    fd1 = np.tensordot(WEIGHTS_V, f, axes=1) / h
    fd2 = np.tensordot(WEIGHTS_A, f, axes=1) / h ** 2
    ok = np.isfinite(fd1) & np.isfinite(d1)
    scale1 = 1.0 + np.abs(d1[ok]).max(initial=0.0)
    scale2 = 1.0 + np.abs(d2[ok]).max(initial=0.0)
    return (np.abs(fd1 - d1)[ok] / scale1, np.abs(fd2 - d2)[ok] / scale2)


T = ("t",)


def c(v):
    return ("const", float(v))


@pytest.mark.parametrize("expr, d1, d2", [
    (("add", c(0.3), ("mul", c(2 * math.pi), T)), lambda t: 2 * math.pi + 0 * t, lambda t: 0 * t),
    (("mul", c(0.5), ("fn", "sin", ("mul", c(3.0), T))),
     lambda t: 1.5 * np.cos(3 * t), lambda t: -4.5 * np.sin(3 * t)),
    (("pow", T, c(3.0)), lambda t: 3 * t ** 2, lambda t: 6 * t),
    (("fn", "exp", ("neg", T)), lambda t: -np.exp(-t), lambda t: np.exp(-t)),
    (("div", c(1.0), ("add", c(2.0), T)), lambda t: -1 / (2 + t) ** 2, lambda t: 2 / (2 + t) ** 3),
    (("fn", "atan2", ("fn", "sin", T), ("fn", "cos", T)), lambda t: 1 + 0 * t, lambda t: 0 * t),
    (("smoothstep", c(0.2), c(0.6), T),  # 3u² − 2u³, u = (t − 0.2)/0.4
     lambda t: np.where((t >= 0.2) & (t < 0.6), 6 * ((t - .2) / .4) * (1 - (t - .2) / .4) / .4, 0),
     lambda t: np.where((t >= 0.2) & (t < 0.6), (6 - 12 * (t - .2) / .4) / .16, 0)),
])
def test_law_rates_closed_forms(expr, d1, d2):
    t = np.linspace(0.01, 0.99, 37)
    _, g1, g2 = (np.broadcast_to(np.asarray(x, float), t.shape) for x in law_rates(expr, t))
    assert np.allclose(g1, d1(t), rtol=1e-12, atol=1e-12)
    assert np.allclose(g2, d2(t), rtol=1e-12, atol=1e-10)


def test_interp_rates_are_the_segment_slopes():
    """Piecewise linear: the segment's slope, 0 beyond the table; at a knot the slope of the
    segment that starts there; the second derivative 0."""
    expr = ("interp", T, (0.0, 2.0, 3.0, 5.0), (0.0, 20.0, 20.0, 0.0))
    t = np.array([-1.0, 0.0, 1.0, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0])
    _, d1, d2 = law_rates(expr, t)
    assert list(d1) == [0.0, 10.0, 10.0, 0.0, 0.0, -10.0, -10.0, 0.0, 0.0]
    assert not np.any(d2)
    # inside an operand: the chain rule (d/dt interp(2t) = 2·slope)
    _, d1, _ = law_rates(("interp", ("mul", c(2.0), T), (0.0, 1.0), (0.0, 3.0)), np.array([0.25]))
    assert d1[0] == 6.0


def test_min_max_clamp_abs_take_the_picked_operand():
    t = np.array([0.2, 0.8])
    _, d1, _ = law_rates(("min", ("mul", c(2.0), T), c(1.0)), t)
    assert list(d1) == [2.0, 0.0]
    _, d1, _ = law_rates(("max", ("mul", c(2.0), T), c(1.0)), t)
    assert list(d1) == [0.0, 2.0]
    _, d1, _ = law_rates(("clamp", ("mul", c(3.0), T), c(1.0), c(2.0)), np.array([0.1, 0.5, 0.9]))
    assert list(d1) == [0.0, 3.0, 0.0]
    # a clamp whose bounds cross is min(max(x, lo), hi) = hi, as evaluate_law has it
    expr = ("clamp", ("mul", c(3.0), T), ("mul", c(5.0), T), ("mul", c(2.0), T))
    v, d1, _ = law_rates(expr, np.array([0.5]))
    assert v[0] == _num(np.array([0.5]), expr)[0] == 1.0 and d1[0] == 2.0
    _, d1, d2 = law_rates(("fn", "abs", ("sub", T, c(0.5))), t)
    assert list(d1) == [-1.0, 1.0] and not np.any(d2)


_LEAF = st.one_of(st.just(T), st.floats(-2, 2, allow_nan=False).map(c))


def _node(kids):
    smooth1 = st.sampled_from(["sin", "cos", "atan", "exp"])
    return st.one_of(
        st.tuples(st.sampled_from(["add", "sub", "mul"]), kids, kids),
        st.tuples(st.just("neg"), kids),
        st.tuples(st.just("fn"), smooth1, kids),
        st.builds(lambda a: ("div", a, ("add", c(3.0), ("fn", "sin", a))), kids),
        st.builds(lambda a: ("fn", "sqrt", ("add", c(2.0), ("fn", "cos", a))), kids),
        st.builds(lambda a: ("pow", ("add", c(2.5), ("fn", "sin", a)), c(1.5)), kids),
        # (its argument kept inside the interval: smoothstep is only C¹ at its ends, where
        # 5-point differences of the second derivative straddle the kink; the ends have a
        # test of their own)
        st.builds(lambda a, b: ("smoothstep", c(-5.0), c(5.0),
                                ("add", ("fn", "sin", a), ("fn", "sin", b))), kids, kids))


@settings(max_examples=60, deadline=None)
@given(st.recursive(_LEAF, _node, max_leaves=8))
def test_random_smooth_laws_against_finite_differences(expr):
    """Random law trees of smooth operations: the exact rates against 5-point differences.
    A random tree can be steep (exp of a power, inside a sine: its fifth derivative ~10¹³),
    where differences at h = 10⁻³ have not converged: each sample's difference error is
    bounded by how much the differences at h and h/2 disagree, and the exact rate must lie
    within that of the finer one (a wrong rate rule is off by far more, at every sample)."""
    t = np.linspace(0.05, 0.95, 7)
    e1, e2 = _check_rates(expr, t, h=1e-3)
    f1, f2 = _check_rates(expr, t, h=5e-4)
    # (the errors are scaled alike: e - f bounds the differences' own disagreement)
    assert (f1 <= 1e-6 + 2 * np.abs(e1 - f1)).all() and (f2 <= 1e-4 + 2 * np.abs(e2 - f2)).all()


# ---- every kind of step, the singular pose ---------------------------------------------------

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
    drive s rotary at O from ground to S { angle = initial + 2 rad/s * t + 1 rad/s * t * t / 1 s }
    drive r rotary at O from ground to K { speed -20 rpm }
}"""

#: wheel_linkage_2 with the rod's end on a ground slot (tests/test_planner.py): CLUSTER_LINE
ON_SLOT = (EXAMPLES / "wheel_linkage_2.mech").read_text().replace(
    "joint  Q  = intersect(circle(P, 40), circle(O4, 35), left)",
    "ground R2 = (80, 100)\n    joint  Q  = intersect(circle(P, 40), line(O4, R2), near (80, 40))"
).replace("link rocker = [O4, Q]", "slot rail on ground from O4 to R2 carries Q")

#: a drive between two moving links: a numeric block with a ROTARY row between unknown bodies
BETWEEN = """
mechanism para {
    ground O2 = (0, 0); ground O4 = (60, 0)
    joint A = (0, 20)
    joint B = (50, 30)
    link crank = [O2, A]; link coupler = [A, B]; link rocker = [O4, B]
    drive d rotary at A from O2 to B { angle = initial + 15 deg * sin(180 deg/s * t) }
}
"""


def _against_mechc_differences(mech, kind, steps=40):
    """V, A of a mechanism against 5-point differences of mechc's own positions on a finer
    grid (the kinds of step the examples do not reach; the reference is checked on them by
    the planner's tests)."""
    assert kind in [s.kind.value for s in mech.plan.steps]
    from mechc.runtime.derivatives import derivatives
    from mechc.runtime.execute import run_plan

    plan = mech.plan
    T_ = mech.model.duration
    t = np.linspace(0.1 * T_, 0.9 * T_, steps)
    h = 1e-3 * T_
    out = run_plan(plan, t, backend="numpy")
    d = derivatives(plan, out.P, np.asarray(plan.constants), t, TH=out.TH, valid=out.valid)
    P = np.stack([run_plan(plan, t + k * h, backend="numpy").P[0] for k in range(-2, 3)])
    V = np.tensordot(WEIGHTS_V, P, axes=1) / h
    A = np.tensordot(WEIGHTS_A, P, axes=1) / h ** 2
    ok = out.valid[0] & np.isfinite(V).all(axis=(1, 2)) & np.isfinite(A).all(axis=(1, 2))
    assert ok.sum() >= 8
    assert np.abs(d.V[0][ok] - V[ok]).max() <= 1e-6 * np.abs(V[ok]).max()
    assert np.abs(d.A[0][ok] - A[ok]).max() <= 1e-5 * np.abs(A[ok]).max()
    return d


def test_epicyclic_steps():
    mech = mechc.loads(EPICYCLIC)
    d = _against_mechc_differences(mech, "epicyclic")
    # the carrier's and the planet's rates obey Willis' equation with the sun's and the ring's
    names = d.body_names
    arm, planet = d.Omega[0][:, names.index("arm")], d.Omega[0][:, names.index("planet")]
    sun, ring = d.Omega[0][:, names.index("sun_shaft")], d.Omega[0][:, names.index("ring_shaft")]
    assert np.allclose((sun - arm) / (ring - arm), -50 / 10, rtol=1e-10)
    assert np.allclose(planet - arm, -10 / 20 * (sun - arm), rtol=1e-10)


def test_cluster_line_steps():
    _against_mechc_differences(mechc.loads(ON_SLOT), "cluster-line")


def test_a_numeric_block_driven_between_moving_links():
    _against_mechc_differences(mechc.loads(BETWEEN), "numeric")


def test_a_numeric_block_with_rolling_pairs(monkeypatch):
    """wheel_linkage_2 as a numeric block with rolling rows (its cluster turned off, as
    tests/test_newton.py does): the block's known bodies' angles enter its inputs."""
    from mechc.compiler.angle_clusters import AngleClusters

    monkeypatch.setattr(AngleClusters, "cluster", lambda self: False)
    mech = mechc.load(EXAMPLES / "wheel_linkage_2.mech")
    assert any(e.kind.value == "rolling" for s in mech.plan.steps for e in s.equations)
    d = _against_mechc_differences(mech, "numeric")
    monkeypatch.undo()
    closed = mechc.load(EXAMPLES / "wheel_linkage_2.mech").simulate(derivatives=True)
    r = mech.simulate(derivatives=True)
    assert np.abs(r.Omega - closed.Omega).max() <= 1e-8 * np.abs(closed.Omega).max()
    assert np.abs(r.A - closed.A).max() <= 1e-8 * np.abs(closed.A).max()
    assert d.Omega.shape[-1] == len(closed.body_names)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_a_dyad_with_its_links_in_line_has_no_finite_velocity():
    """At a singular pose (h = 0: the two circles touch) the velocity is unbounded: inf or
    NaN, never a finite number."""
    from mechc.compiler.steps import Step, StepKind

    D, S = 1, 1
    C = np.array([[1.0, 1.0, 1.0]])
    P = np.zeros((3, 2, D, S))
    P[1, 0] = 2.0  # a = (0, 0), c = (2, 0), the output at (1, 0)
    P[2, 0] = 1.0
    f = Frame(C, [], P, None)
    f.points[0] = (Jet(P[0, 0], 0.0, 0.0), Jet(P[0, 1], 0.0, 0.0))
    f.points[1] = (Jet(P[1, 0], np.ones((1, 1)), 0.0), Jet(P[1, 1], 0.0, 0.0))
    KERNELS[StepKind.DYAD](Step(StepKind.DYAD, (2,), (0, 1, 2), (0, 1, 2)), f)
    _, y = f.points[2]
    assert not np.isfinite(y.d).all()


# ---- the API, batches, the file, the CLI, both backends --------------------------------------

def test_off_by_default_and_round_trip(tmp_path):
    mech = mechc.load(EXAMPLES / "jansen_leg.mech")
    plain = mech.simulate(steps=30)
    assert plain.V is None and plain.Omega is None and plain.body_names == ()
    path = plain.save(tmp_path / "plain.npz")
    back = mechc.load_result(path)
    assert back.V is None and back.body_names == ()
    r = mech.simulate(steps=30, derivatives=True)
    assert r.V.shape == r.P.shape and r.A.shape == r.P.shape
    assert r.Omega.shape == (30, len(r.body_names)) == r.Alpha.shape
    back = mechc.load_result(r.save(tmp_path / "r.npz"))
    for k in ("V", "A", "Omega", "Alpha"):
        assert np.array_equal(getattr(back, k), getattr(r, k), equal_nan=True)
    assert back.body_names == r.body_names
    assert "derivatives" in repr(r)


def test_a_file_with_part_of_the_arrays_is_refused(tmp_path):
    r = mechc.load(EXAMPLES / "fourbar.mech").simulate(steps=10, derivatives=True)
    arrays = r.arrays()
    del arrays["Alpha"]
    np.savez(tmp_path / "x.npz", **arrays)
    with pytest.raises(ValueError, match="Alpha"):
        mechc.load_result(tmp_path / "x.npz")
    arrays = r.arrays()
    arrays["V"] = arrays["V"][:, :2]
    np.savez(tmp_path / "y.npz", **arrays)
    with pytest.raises(ValueError, match="`V`"):
        mechc.load_result(tmp_path / "y.npz")


def test_compiled_backend_gives_the_same_derivatives():
    pytest.importorskip("numba")
    for name in ("jansen_leg", "class3_triad", "planetary"):
        mech = mechc.load(EXAMPLES / f"{name}.mech")
        a = mech.simulate(steps=60, derivatives=True, backend="numpy")
        b = mech.simulate(steps=60, derivatives=True, backend="compiled")
        for k in ("V", "A", "Omega", "Alpha"):
            x, y = getattr(a, k), getattr(b, k)
            assert np.abs(x - y).max() <= 1e-12 * max(np.abs(x).max(), 1.0), (name, k)


def test_batches_have_each_designs_derivatives():
    mech = mechc.load(EXAMPLES / "offset_slider_crank.mech")
    batch = mech.simulate(steps=40, params={"r": [20.0, 25.0, 30.0]}, derivatives=True)
    assert batch.V.shape == batch.P.shape and batch.Omega.shape[:2] == (3, 40)
    for d, rr in enumerate((20.0, 25.0, 30.0)):
        one = mechc.loads((EXAMPLES / "offset_slider_crank.mech").read_text().replace(
            "param r = 25 mm", f"param r = {rr} mm")).simulate(steps=40, derivatives=True)
        assert np.abs(batch.design(d).V - one.V).max() <= 1e-10 * np.abs(one.V).max()
        assert np.abs(batch.Alpha[d] - one.Alpha).max() <= 1e-10 * np.abs(one.Alpha).max()


def test_a_batch_whose_schedule_has_a_param():
    """A param in a drive's schedule: each design's own rates (the batch's drive values are
    not laws: its laws are resolved for the designs whose values differ from the file's)."""
    src = (EXAMPLES / "fourbar.mech").read_text().replace(
        "mechanism fourbar {", "param rpm = 60\nmechanism fourbar {").replace(
        "{ speed 60 rpm }", "{ speed rpm * 1 rpm }")
    batch = mechc.loads(src).simulate(steps=20, params={"rpm": [60.0, 120.0]}, derivatives=True)
    crank = batch.body_names.index("crank")
    assert np.allclose(batch.Omega[0, :, crank], 2 * np.pi, rtol=1e-12)
    assert np.allclose(batch.Omega[1, :, crank], 4 * np.pi, rtol=1e-12)


def test_cli_flag(tmp_path):
    out = tmp_path / "r.npz"
    assert main(["run", str(EXAMPLES / "planetary.mech"), "-o", str(out), "-q",
                 "--derivatives"]) == 0
    with np.load(out) as f:
        assert {"V", "A", "Omega", "Alpha", "body_names"} <= set(f.files)
        assert list(f["body_names"]) == ["arm", "planet", "ring"]
    plain = tmp_path / "p.npz"
    assert main(["run", str(EXAMPLES / "planetary.mech"), "-o", str(plain), "-q"]) == 0
    with np.load(plain) as f:
        assert "V" not in f.files
    assert main(["run", str(EXAMPLES / "planetary.mech"), "-o", str(tmp_path / "r.csv"),
                 "--derivatives"]) == 2


def test_unbounded_rates_are_a_warning_not_a_number():
    """M0620: a change point exactly on a sample (coupler and rocker in line) has no finite
    velocity there: inf or NaN in the arrays and a warning; the positions are unaffected, and
    the samples on either side are finite."""
    case = ROOT / "tests" / "diagnostics" / "simulation" / "m0620_change_point_on_a_sample.mech"
    r = mechc.load(case).simulate(derivatives=True)
    assert r.valid.all()
    bad = ~np.isfinite(r.V).all(axis=(1, 2))
    assert list(np.flatnonzero(bad)) == [5]
    assert [w.code for w in r.warnings] == ["M0620"]
    assert mechc.load(case).simulate().warnings == []  # without derivatives: nothing to say


def test_a_batch_whose_first_design_does_not_assemble():
    """Design 0's crank (400) is far too long: it assembles nowhere, and the other design's
    bodies still have their turning rates (each body's two points are found in any design)."""
    mech = mechc.load(EXAMPLES / "offset_slider_crank.mech")
    b = mech.simulate(steps=30, params={"r": [400.0, 25.0]}, derivatives=True,
                      allow_partial=True, check_ranges=False)
    assert b.valid[1].all()
    assert np.isnan(b.V[0][~b.valid[0]]).all()
    assert np.isfinite(b.Omega[1]).all() and np.isfinite(b.A[1]).all()
