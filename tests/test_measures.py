"""`measure` statements: their values and time derivatives against closed forms computed here
(a slider-crank and a four-bar by the law of cosines, their velocities and accelerations
differentiated by hand, and central differences of the closed forms on fine sampling), the
plain-data tree's JSON round trip, and the result file."""

from __future__ import annotations

import math

import numpy as np
import pytest

import mechc
from mechc.compiler.measure_tree import MeasureDef
from mechc.compiler.steps import Plan
from mechc.runtime.measures import MeasureError, evaluate_measures

R, L, W = 25.0, 90.0, 2 * math.pi * 10  # crank, rod, 600 rpm in rad/s

SLIDER = """
mechanism sc {
    param r = 25 mm
    param l = 90 mm
    ground O  = (0, 0)
    ground R1 = (40, 0)
    ground R2 = (140, 0)
    joint  A  = polar(r, 60 deg)
    joint  C  = intersect(circle(A, l), line(R1, R2), near (100, 0))
    link crank = [O, A]
    link rod   = [A, C]
    slot rail on ground from R1 to R2 carries C
    drive motor rotary at O from ground to A { speed 600 rpm }
    simulate { duration 0.1 s  steps 360 }
    measure x     = dist(O, C)
    measure speed = C.vx
    measure acc   = C.ax
    measure x_dot = rate(x)
    measure x_dd  = rate(rate(x))
    measure v_dot = rate(speed)
    measure beta  = angle(crank, rod)
    measure beta_dot = rate(beta)
    measure beta_dd  = rate(rate(beta))
    measure mix   = sqrt(x^2 + 1 mm^2) * sin(beta) / r + t / 1 s
    measure mix_dd = rate(rate(mix))
    measure pin   = A.v
    measure pin_a = A.a
    measure rel   = speed / (r * 600 rpm) * 1 rad
}
"""


def _slider(theta):
    """Positions, velocities and accelerations of O, A, C for crank angle theta (ω constant)."""
    s, c = np.sin(theta), np.cos(theta)
    root = np.sqrt(L * L - R * R * s * s)
    x = R * c + root
    # d/dθ and d²/dθ² of x, then times ω, ω²
    dx = -R * s - R * R * s * c / root
    ddx = -R * c - R * R * (c * c - s * s) / root - R ** 4 * s * s * c * c / root ** 3
    n = theta.shape[0]
    P, V, A = (np.zeros((n, 5, 2)) for _ in range(3))
    return P, V, A, x, dx * W, ddx * W * W, s, c


def _fill(plan, theta):
    P, V, A, x, xd, xdd, s, c = _slider(theta)
    names = plan.point_names
    i = {n: names.index(n) for n in names}
    P[:, i["R1"]] = (40, 0)
    P[:, i["R2"]] = (140, 0)
    P[:, i["A"]] = np.stack([R * c, R * s], -1)
    V[:, i["A"]] = np.stack([-R * W * s, R * W * c], -1)
    A[:, i["A"]] = np.stack([-R * W * W * c, -R * W * W * s], -1)
    P[:, i["C"], 0], V[:, i["C"], 0], A[:, i["C"], 0] = x, xd, xdd
    return P[:, :len(names)], V[:, :len(names)], A[:, :len(names)], x, xd, xdd


@pytest.fixture(scope="module")
def slider():
    return _load(SLIDER)


def _load(text):
    return mechc.loads(text)


def _beta(theta):
    """The angle at A between A→O and A→C, by the law of cosines."""
    x = R * np.cos(theta) + np.sqrt(L * L - (R * np.sin(theta)) ** 2)
    return np.arccos((R * R + L * L - x * x) / (2 * R * L))


def test_slider_crank_values_and_derivatives(slider):
    plan = slider.plan
    t = np.linspace(0.0013, 0.0987, 41)
    theta = math.radians(60) + W * t
    P, V, A, x, xd, xdd = _fill(plan, theta)
    m = evaluate_measures(plan.measures, P, V, A, t)
    np.testing.assert_allclose(m["x"], x, rtol=1e-12)
    np.testing.assert_allclose(m["speed"], xd, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(m["x_dot"], xd, rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(m["acc"], xdd, rtol=1e-12, atol=1e-7)
    np.testing.assert_allclose(m["x_dd"], xdd, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(m["v_dot"], xdd, rtol=1e-12, atol=1e-7)
    np.testing.assert_allclose(m["beta"], _beta(theta), rtol=1e-10)
    np.testing.assert_allclose(m["pin"], R * W, rtol=1e-12)
    np.testing.assert_allclose(m["pin_a"], R * W * W, rtol=1e-12)
    np.testing.assert_allclose(m["rel"], xd / (R * W), rtol=1e-12, atol=1e-12)
    # the angle's and the mixed measure's derivatives against central differences of the
    # closed forms on fine sampling (h = 1e-6 s: truncation ~ h² · β''' ≪ the tolerance)
    h = 1e-6

    def mix(tt):
        th = math.radians(60) + W * tt
        xx = R * np.cos(th) + np.sqrt(L * L - (R * np.sin(th)) ** 2)
        return np.sqrt(xx ** 2 + 1) * np.sin(_beta(th)) / R + tt

    def second(f, k=1e-4):
        """The fourth-order central second difference (truncation ~ k⁴)."""
        return (-f(t + 2 * k) + 16 * f(t + k) - 30 * f(t) + 16 * f(t - k) - f(t - 2 * k)) \
            / (12 * k * k)

    def beta(tt):
        return _beta(math.radians(60) + W * tt)

    np.testing.assert_allclose(m["beta_dot"], (beta(t + h) - beta(t - h)) / (2 * h), rtol=1e-6)
    bdd, mdd = second(beta), second(mix)
    np.testing.assert_allclose(m["beta_dd"], bdd, rtol=1e-6, atol=1e-6 * abs(bdd).max())
    np.testing.assert_allclose(m["mix"], mix(t), rtol=1e-12)
    np.testing.assert_allclose(m["mix_dd"], mdd, rtol=1e-6, atol=1e-6 * abs(mdd).max())


def test_slider_crank_simulated_positions(slider):
    """The positions measures see are the simulated ones: `x` and `beta` of a run against the
    closed forms of the run's own crank angles."""
    r = slider.simulate(steps=90)
    theta = r.Phi[1]
    np.testing.assert_allclose(r.measures["x"], R * np.cos(theta)
                               + np.sqrt(L * L - (R * np.sin(theta)) ** 2), rtol=1e-9)
    np.testing.assert_allclose(r.measures["beta"], _beta(theta), rtol=1e-8, atol=1e-9)
    assert r.metadata["measure_units"]["speed"] == "mm/s"
    assert r.metadata["measure_units"]["beta"] == "rad"
    assert r.metadata["measure_units"]["acc"] == "mm/s^2"
    # a measure of velocities has them computed, though the Result does not keep them: the
    # slider's speed is dx/dθ · ω of the closed form above
    assert r.V is None and not any(w.code == "M0615" for w in r.warnings)
    s = np.sin(theta)
    dx = -R * s - R * R * s * np.cos(theta) / np.sqrt(L * L - (R * s) ** 2)
    np.testing.assert_allclose(r.measures["speed"], dx * W, rtol=1e-8, atol=1e-9 * R * W)


FOURBAR = """
mechanism fb {
    ground O = (0, 0)
    ground D = (40, 0)
    joint  A = (10, 0)
    joint  B = (20, 30)
    link crank   = [O, A]
    link coupler = [A, B]
    link rocker  = [B, D]
    drive d rotary at O from ground to A { speed 60 rpm }
    measure mu = angle(coupler, rocker)
    measure mu_deg = mu / 1 deg
    measure same = angle(A, B, D)
    measure lines = angle(crank, rocker)
}
"""


def test_fourbar_transmission_angle():
    """μ by the law of cosines from the crank angle: cos μ = (b² + c² − a² − d² + 2ad cos θ)
    / (2bc) (Norton, Design of Machinery, eq. 4.32)."""
    mech = _load(FOURBAR)
    r = mech.simulate(steps=72)
    a, d = 10.0, 40.0
    b = math.hypot(10, 30)
    c = math.hypot(20, 30)
    th = r.Phi[1]
    mu = np.arccos((b * b + c * c - a * a - d * d + 2 * a * d * np.cos(th)) / (2 * b * c))
    np.testing.assert_allclose(r.measures["mu"], mu, rtol=1e-9)
    np.testing.assert_allclose(r.measures["same"], mu, rtol=1e-9)
    np.testing.assert_allclose(r.measures["mu_deg"], np.degrees(mu), rtol=1e-9)
    # links without a common point: the angle between their lines O→A and B→D
    P = r.P
    names = r.point_names
    O, A_, B, D = (P[:, names.index(n)] for n in ("O", "A", "B", "D"))
    u, w = A_ - O, D - B
    ang = np.arccos(np.clip((u * w).sum(-1) / np.linalg.norm(u, axis=-1)
                            / np.linalg.norm(w, axis=-1), -1, 1))
    np.testing.assert_allclose(r.measures["lines"], ang, rtol=1e-8, atol=1e-9)


def test_plan_json_round_trip(slider):
    plan = slider.plan
    back = Plan.from_json(plan.to_json())
    assert back.measures == plan.measures
    for m in plan.measures:
        assert MeasureDef.from_json(m.to_json()) == m
    assert [m.order for m in plan.measures][:6] == [0, 1, 2, 1, 2, 2]


def test_missing_derivatives(slider):
    plan = slider.plan
    t = np.linspace(0, 0.1, 5)
    P, V, *_ = _fill(plan, math.radians(60) + W * t)
    with pytest.raises(MeasureError, match="velocities"):
        evaluate_measures(plan.measures, P, None, None, t)
    with pytest.raises(MeasureError, match="accelerations"):
        evaluate_measures(plan.measures, P, V, None, t)
    got = evaluate_measures(plan.measures, P, V, None, t, missing="nan")
    assert np.isnan(got["acc"]).all() and np.isnan(got["mix_dd"]).all()
    assert np.isfinite(got["speed"]).all() and np.isfinite(got["beta_dot"]).all()


def test_result_file_round_trip(slider, tmp_path):
    r = slider.simulate(steps=16)
    path = r.save(tmp_path / "r.npz")
    z = np.load(path)
    assert list(z["measure_names"]) == list(r.measures)
    assert z["M"].shape == (len(r.measures), 16)
    back = mechc.load_result(path)
    for k, v in r.measures.items():
        np.testing.assert_array_equal(back.measures[k], v)


def test_batch_measures_take_each_designs_params(tmp_path):
    mech = _load(SLIDER)
    res = mech.simulate(steps=12, params={"r": [20.0, 25.0]})
    assert res.measures["x"].shape == (2, 12)
    th = res.Phi[:, 1]
    for d, r in enumerate((20.0, 25.0)):
        x = r * np.cos(th[d]) + np.sqrt(L * L - (r * np.sin(th[d])) ** 2)
        np.testing.assert_allclose(res.measures["x"][d], x, rtol=1e-9)
        # `mix` divides by the param r: each design's own value
        beta = np.arccos((r * r + L * L - x * x) / (2 * r * L))
        np.testing.assert_allclose(res.measures["mix"][d],
                                   np.sqrt(x ** 2 + 1) * np.sin(beta) / r + res.Phi[d, 0],
                                   rtol=1e-9)
    path = res.save(tmp_path / "b.npz")
    back = mechc.load_result(path)
    np.testing.assert_array_equal(back.measures["x"], res.measures["x"])
    one = res.design(1)
    np.testing.assert_array_equal(one.measures["x"], res.measures["x"][1])
