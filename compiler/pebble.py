"""The (2,3) pebble game of Jacobs and Hendrickson: generic rigidity of planar graphs.

Every vertex starts with two pebbles (its two degrees of freedom). An edge is independent when
four pebbles can be gathered on its two ends; it then takes one of them and is directed away
from the vertex that gave it. An edge for which four pebbles cannot be gathered is redundant:
the vertices reached by the failed search already form a rigid set holding both of its ends,
and the independent edges among them with the redundant edge form its circuit.

The game works on multigraphs (two bodies through the same two points give two edges) and runs
without recursion, so long chains of bodies are fine. See ``tests/test_pebble.py`` for the
comparison with brute-force Laman counting.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

__all__ = ["EdgeResult", "PebbleGame"]


@dataclass(frozen=True, slots=True)
class EdgeResult:
    """The outcome of adding one edge: independent, or redundant with its rigid vertex set."""

    independent: bool
    rigid_set: frozenset[int] = frozenset()


class PebbleGame:
    """Add edges one at a time; read off degrees of freedom and rigid sets."""

    def __init__(self, n: int):
        self.n = n
        self.pebbles = [2] * n
        # directed independent edges: out[u] lists v once per edge u -> v
        self.out: list[list[int]] = [[] for _ in range(n)]
        self.independent: list[tuple[int, int]] = []

    def copy(self) -> PebbleGame:
        """An independent copy of the game so far (what ``copy.deepcopy`` gives, without its
        memo: the rigidity analysis copies the game of a large mechanism several times)."""
        game = PebbleGame.__new__(PebbleGame)
        game.n = self.n
        game.pebbles = list(self.pebbles)
        game.out = [list(o) for o in self.out]
        game.independent = list(self.independent)
        return game

    @property
    def free(self) -> int:
        """Free pebbles: 2n minus the rank of the independent edges."""
        return sum(self.pebbles)

    def _search(self, start: int, blocked: set[int]) -> list[int] | None:
        """A path start -> ... -> w where w holds a free pebble, or None. The search passes
        through ``blocked`` vertices but never takes their pebbles.

        ``self._seen`` holds every vertex the search reached, for the rigid-set report.
        """
        seen = {start}
        self._seen = seen
        parent: dict[int, int] = {}
        stack = [start]
        while stack:
            x = stack.pop()
            for y in self.out[x]:
                if y in seen:
                    continue
                seen.add(y)
                parent[y] = x
                if self.pebbles[y] > 0 and y not in blocked:
                    path = [y]
                    while path[-1] != start:
                        path.append(parent[path[-1]])
                    path.reverse()
                    return path
                stack.append(y)
        return None

    def _pull(self, start: int, blocked: set[int]) -> bool:
        """Move one free pebble to ``start`` along a path, reversing its edges."""
        path = self._search(start, blocked)
        if path is None:
            return False
        w = path[-1]
        self.pebbles[w] -= 1
        for a, b in itertools.pairwise(path):  # edge a -> b becomes b -> a
            self.out[a].remove(b)
            self.out[b].append(a)
        self.pebbles[start] += 1
        return True

    def add_edge(self, u: int, v: int) -> EdgeResult:
        """Add the edge u-v: independent (kept) or redundant (dropped)."""
        if u == v:
            return EdgeResult(False, frozenset((u,)))
        while self.pebbles[u] < 2:
            if not self._pull(u, {v}):
                break
        while self.pebbles[v] < 2:
            if not self._pull(v, {u}):
                break
        if self.pebbles[u] + self.pebbles[v] == 4:
            self.pebbles[u] -= 1
            self.out[u].append(v)
            self.independent.append((u, v))
            return EdgeResult(True)
        # Redundant: with three pebbles on u, v the others reachable from them hold none.
        reached = {u, v}
        for x in (u, v):
            self._search(x, {u, v})
            reached |= self._seen
        return EdgeResult(False, frozenset(reached))

    def rigid_with(self, a: int, b: int) -> set[int]:
        """Every vertex rigidly connected to the pair a, b (which must be joined rigidly, e.g.
        by an independent edge between them)."""
        # gather three pebbles on a, b: the fourth is the one their rigid link took
        for x, other in ((a, b), (b, a)):
            while self.pebbles[x] < 2 and self._pull(x, {other}):
                pass
        # A vertex moves against a-b exactly when a directed path leads from it to a free
        # pebble other than the pinned ones; one backward sweep from those pebbles finds all.
        into: list[list[int]] = [[] for _ in range(self.n)]
        for x in range(self.n):
            for y in self.out[x]:
                into[y].append(x)
        floppy = {x for x in range(self.n) if self.pebbles[x] > 0 and x not in (a, b)}
        stack = list(floppy)
        while stack:
            y = stack.pop()
            for x in into[y]:
                if x not in floppy:
                    floppy.add(x)
                    stack.append(x)
        return (set(range(self.n)) - floppy) | {a, b}
