"""Sampling plans: which designs a dataset holds, drawn from the params' `in LO .. HI` ranges.

A plan is a stream of *candidates* per topology, numbered 0, 1, 2, …; candidate ``i`` is a
fixed function of (method, seed, topology, i) and of the chunk size for the methods that draw a
chunk at a time, never of the number of workers or of the order chunks are computed in:

- ``sobol``: scipy's scrambled Sobol sequence, one per topology (seeded from (seed,
  topology)), ``fast_forward`` to a chunk's first candidate: the rows of a chunk are exactly
  those of the whole sequence;
- ``lhs``: a scrambled Latin hypercube per chunk of candidates (seeded from (seed, topology,
  chunk)): stratified within each chunk;
- ``uniform``: independent uniform draws per chunk (seeded from (seed, topology, chunk));
- ``grid``: every combination of ``m`` evenly spaced values per param (N = m^k; the seed is
  not used), in C order (the last param varies fastest).

scipy is imported when a chunk is drawn.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import METHODS

__all__ = ["METHODS", "Ranges", "chunks", "default_chunk", "draw", "grid_side"]


@dataclass(frozen=True)
class Ranges:
    """The params a topology samples: names, lows and highs (in the mechanism's units)."""

    names: tuple[str, ...]
    low: tuple[float, ...]
    high: tuple[float, ...]

    def __len__(self) -> int:
        return len(self.names)


def grid_side(n: int, k: int) -> int | None:
    """m with m**k == n, or None when n is not a k-th power."""
    if k == 0:
        return None
    m = max(1, round(n ** (1.0 / k)))
    for c in (m - 1, m, m + 1):
        if c >= 1 and c ** k == n:
            return c
    return None


def _seed(*parts: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([int(p) for p in parts]))


def draw(ranges: Ranges, method: str, seed: int, topology: int, start: int, stop: int,
         chunk: int, grid_n: int = 0) -> np.ndarray:
    """Candidates ``start`` … ``stop − 1`` of a topology as a (stop − start, k) array of
    param values. ``[start, stop)`` is one chunk of candidates: ``start`` is a multiple of
    ``chunk`` (the lhs and uniform draws are per chunk)."""
    import warnings

    k, count = len(ranges), stop - start
    if method == "grid":
        m = grid_side(grid_n, k) or 1
        idx = np.unravel_index(np.arange(start, stop), (m,) * k)
        u = (np.stack(idx, axis=1).astype(float) / (m - 1) if m > 1
             else np.full((count, k), 0.5))
    elif method == "uniform":
        u = _seed(seed, topology, start // chunk).random((count, k))
    else:
        from scipy.stats import qmc

        with warnings.catch_warnings():  # (Sobol's "balance" warning for n not a power of 2)
            warnings.simplefilter("ignore")
            if method == "sobol":
                engine = qmc.Sobol(k, scramble=True, rng=_seed(seed, topology))
                if start:
                    engine.fast_forward(start)
                u = engine.random(count)
            elif method == "lhs":
                u = qmc.LatinHypercube(k, scramble=True,
                                       rng=_seed(seed, topology, start // chunk)).random(count)
            else:
                raise ValueError(f"no sampling method {method!r}")
    low = np.array(ranges.low, dtype=float)
    span = np.array(ranges.high, dtype=float) - low
    out = low + u * span
    # (rounding may step a hair past HI; the range is what the file vouches for)
    return np.clip(out, low, low + span) if k else np.zeros((count, 0))


def chunks(total: int, size: int) -> list[tuple[int, int]]:
    """[start, stop) of each chunk of ``size`` over ``total`` rows."""
    return [(a, min(total, a + size)) for a in range(0, total, size)] if total else []


def default_chunk(bytes_per_design: float, n: int, target: float = 48e6) -> int:
    """Designs per chunk: about ``target`` bytes of positions, at least 1, at most n."""
    return max(1, min(n, int(target // max(bytes_per_design, 1.0)))) if n else 1

