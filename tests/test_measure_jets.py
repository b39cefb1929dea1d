"""The runtime's measure jets (runtime/measures.py) on random trees: the first and second time
derivatives of a random expression over points moving on known curves, against central
differences of the values (hypothesis), and the plain-data tree's JSON round trip."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mechc.compiler.measure_tree import MeasureDef, tree_from_json, tree_order, tree_to_json
from mechc.runtime.measures import evaluate_measures

T0 = np.linspace(0.1, 0.9, 9)


def _motion(t):
    """Two points on smooth curves: positions, velocities, accelerations (samples, 2, 2)."""
    w = 2.0
    P = np.stack([np.stack([3 + np.cos(w * t), 2 + np.sin(w * t)], -1),
                  np.stack([1 + 0.5 * t * t, 4 + t], -1)], 1)
    V = np.stack([np.stack([-w * np.sin(w * t), w * np.cos(w * t)], -1),
                  np.stack([t, np.ones_like(t)], -1)], 1)
    A = np.stack([np.stack([-w * w * np.cos(w * t), -w * w * np.sin(w * t)], -1),
                  np.stack([np.ones_like(t), np.zeros_like(t)], -1)], 1)
    return P, V, A


LEAVES = st.sampled_from([("p", 0, 0, 0), ("p", 0, 1, 0), ("p", 1, 0, 0), ("p", 1, 1, 0),
                          ("t",), ("const", 1.5), ("param", "k", 0.7)])


def _extend(children):
    pos = children.map(lambda a: ("add", ("fn", "exp", ("mul", ("const", 0.1), a)),
                                  ("const", 0.5)))  # a positive operand
    return st.one_of(
        st.tuples(st.sampled_from(["add", "sub", "mul"]), children, children),
        st.tuples(st.just("div"), children, pos),
        st.tuples(st.just("fn"), st.sampled_from(["sin", "cos", "atan"]), children),
        st.tuples(st.just("fn"), st.just("sqrt"), pos),
        st.tuples(st.just("fn"), st.just("log"), pos),
        st.tuples(st.just("fn"), st.just("atan2"), children, pos),
        st.tuples(st.just("hypot"), children, pos),
        st.tuples(st.just("pow"), pos, st.just(("const", 1.5))),
        st.tuples(st.just("neg"), children),
    )


TREES = st.recursive(LEAVES, _extend, max_leaves=8)


def _values(tree, t):
    P, V, A = _motion(t)
    m = MeasureDef("m", (0, 0, 0), "1", tree, tree_order(tree))
    return evaluate_measures([m], P, V, A, t)["m"]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(TREES)
def test_rates_match_central_differences(tree):
    trees = [tree, ("rate", tree), ("rate", ("rate", tree))]
    P, V, A = _motion(T0)
    ms = [MeasureDef(f"m{i}", (0, 0, 0), "1", x, tree_order(x)) for i, x in enumerate(trees)]
    got = evaluate_measures(ms, P, V, A, T0)
    f0 = got["m0"]
    if not np.isfinite(f0).all() or np.abs(f0).max() > 1e6:
        return
    h = 1e-3
    f = [_values(tree, T0 + k * h) for k in (-2, -1, 1, 2)]
    d1 = (f[0] - 8 * f[1] + 8 * f[2] - f[3]) / (12 * h)
    d2 = (-f[0] + 16 * f[1] - 30 * f0 + 16 * f[2] - f[3]) / (12 * h * h)
    scale1 = 1 + np.abs(d1).max()
    scale2 = 1 + np.abs(d2).max()
    np.testing.assert_allclose(got["m1"], d1, atol=1e-5 * scale1 + 1e-4 * np.abs(f0).max())
    np.testing.assert_allclose(got["m2"], d2, atol=1e-3 * scale2 + 1e-2 * np.abs(f0).max())
    assert tree_from_json(tree_to_json(trees[2])) == trees[2]


def test_a_measure_used_by_another_is_evaluated_once_at_the_order_asked():
    P, V, A = _motion(T0)
    base = MeasureDef("x", (1, 0, 0), "mm", ("p", 1, 0, 0), 0)
    use = MeasureDef("xdd", (1, 0, -2), "mm/s^2", ("rate", ("rate", ("m", 0))), 2)
    got = evaluate_measures([base, use], P, V, A, T0)
    np.testing.assert_allclose(got["x"], 1 + 0.5 * T0 * T0)
    np.testing.assert_allclose(got["xdd"], 1.0)
    both = evaluate_measures([base, use], P, V, A, T0, {"k": 2.0})
    np.testing.assert_allclose(both["xdd"], 1.0)
