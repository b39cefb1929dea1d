"""The pebble game against brute-force Laman counting (independent of the implementation).

A set of edges is independent in the generic 2-D rigidity matroid exactly when every subset of
k >= 2 vertices spans at most 2k - 3 of them (Laman). Matroid greedy over the same edge order
keeps exactly the edges the pebble game calls independent, so both must agree edge by edge.
"""

import itertools

from hypothesis import given, settings
from hypothesis import strategies as st

from mechc.compiler.pebble import PebbleGame


def laman_independent(n: int, edges: list[tuple[int, int]]) -> bool:
    for k in range(2, n + 1):
        for subset in itertools.combinations(range(n), k):
            s = set(subset)
            if sum(1 for a, b in edges if a in s and b in s) > 2 * k - 3:
                return False
    return True


def laman_independent_with(n: int, kept: list[tuple[int, int]], e: tuple[int, int]) -> bool:
    """``laman_independent(n, kept + [e])`` for an independent ``kept``: a subset that spans
    too many edges must hold both ends of ``e`` (without ``e`` it would already be one of
    ``kept``'s), so only those subsets are counted (a quarter of them, the same verdict)."""
    a, b = e
    others = [v for v in range(n) if v not in (a, b)]
    for k in range(2, n + 1):
        for rest in itertools.combinations(others, k - 2):
            s = {a, b, *rest}
            if 1 + sum(1 for x, y in kept if x in s and y in s) > 2 * k - 3:
                return False
    return True


def greedy(n: int, edges):
    kept, verdicts = [], []
    for e in edges:
        ok = e[0] != e[1] and laman_independent_with(n, kept, e)
        verdicts.append(ok)
        if ok:
            kept.append(e)
    return kept, verdicts


@st.composite
def graphs(draw):
    n = draw(st.integers(2, 7))
    m = draw(st.integers(0, 16))
    # (one integer per edge, not a tuple of two: the same pairs, uniformly, for half the
    # drawing, which is most of these tests' time)
    codes = draw(st.lists(st.integers(0, n * n - 1), min_size=m, max_size=m))
    return n, [divmod(c, n) for c in codes]


@settings(max_examples=1500, deadline=None)
@given(graphs())
def test_pebble_game_agrees_with_laman_counting(graph):
    n, edges = graph
    game = PebbleGame(n)
    results = [game.add_edge(a, b) for a, b in edges]
    kept, verdicts = greedy(n, edges)
    assert [r.independent for r in results] == verdicts
    assert game.free == 2 * n - len(kept)
    # every redundant edge's reported rigid set is a genuine tight set holding both ends
    for idx, ((a, b), r) in enumerate(zip(edges, results)):
        if r.independent or a == b:
            continue
        before = [e for e, ok in zip(edges[:idx], verdicts[:idx]) if ok]
        s = set(r.rigid_set)
        assert {a, b} <= s
        assert sum(1 for x, y in before if x in s and y in s) == 2 * len(s) - 3


@settings(max_examples=100, deadline=None)
@given(graphs())
def test_the_shortcut_of_the_counting_is_the_counting(graph):
    """The greedy's shortcut (only subsets holding the new edge) against the full count."""
    n, edges = graph
    kept = []
    for e in edges:
        ok = e[0] != e[1] and laman_independent(n, kept + [e])
        assert laman_independent_with(n, kept, e) == ok or e[0] == e[1]
        if ok:
            kept.append(e)


def test_triangle_is_rigid_and_a_fourth_bar_is_redundant():
    game = PebbleGame(3)
    assert all(game.add_edge(a, b).independent for a, b in [(0, 1), (1, 2), (0, 2)])
    assert game.free == 3  # only the three motions of the plane remain
    r = game.add_edge(0, 1)
    # the smallest rigid set holding the doubled bar is the bar itself
    assert not r.independent and r.rigid_set == {0, 1}


def test_fourbar_has_one_degree_of_freedom():
    # ground 0-1, crank 0-2, coupler 2-3, rocker 1-3
    game = PebbleGame(4)
    for e in [(0, 1), (0, 2), (2, 3), (1, 3)]:
        assert game.add_edge(*e).independent
    assert game.free - 3 == 1
    assert game.rigid_with(0, 1) == {0, 1}


def test_rigid_with_finds_the_braced_part():
    # a rigid triangle 0-1-2 with a dangling bar 2-3
    game = PebbleGame(4)
    for e in [(0, 1), (1, 2), (0, 2), (2, 3)]:
        game.add_edge(*e)
    assert game.rigid_with(0, 1) == {0, 1, 2}


def test_long_chain_needs_no_recursion():
    n = 5000
    game = PebbleGame(n)
    for i in range(n - 1):
        assert game.add_edge(i, i + 1).independent
    assert game.free == 2 * n - (n - 1)


def rank(n, edges):
    return len(greedy(n, edges)[0])


@settings(max_examples=600, deadline=None)
@given(graphs())
def test_rigid_with_matches_laman_closure(graph):
    n, edges = graph
    edges = [(0, 1)] + edges
    game = PebbleGame(n)
    for a, b in edges:
        game.add_edge(a, b)
    r = rank(n, edges)
    expected = {0, 1} | {w for w in range(2, n)
                         if rank(n, edges + [(0, w)]) == r and rank(n, edges + [(1, w)]) == r}
    assert game.rigid_with(0, 1) == expected
