"""Sampling plans: which designs a dataset holds, drawn from the params' `in LO .. HI` ranges.

A plan is a stream of *candidates* per topology, numbered 0, 1, 2, …; candidate ``i`` is a
fixed function of (method, seed, topology, i) and of the chunk size for the methods that draw a
chunk at a time, never of the number of workers or of the order chunks are computed in:

- ``sobol``: scipy's scrambled Sobol sequence (``scipy.stats.qmc.Sobol(k, scramble=True)``:
  Joe and Kuo's direction numbers, a linear matrix scramble and a digital shift), one per
  topology (seeded from (seed, topology)); candidate i is point i of the whole sequence, so a
  chunk's rows are exactly those of the whole sequence;
- ``lhs``: scipy's scrambled Latin hypercube (``qmc.LatinHypercube(k, scramble=True)``) per
  chunk of candidates (seeded from (seed, topology, chunk)): stratified within each chunk;
- ``uniform``: independent uniform draws per chunk (seeded from (seed, topology, chunk));
- ``grid``: every combination of ``m`` evenly spaced values per param (N = m^k; the seed is
  not used), in C order (the last param varies fastest).

The two qmc plans are computed here, in numpy, point for point as scipy's qmc engines make
them (tests/test_sample.py compares them with scipy's): ``import scipy.stats`` (which
``scipy.stats.qmc`` cannot be imported without) takes about 2 s, and a run would pay it in
every process, more than the simulation of a few thousand designs. Only the direction
numbers are read from scipy's own file (``import scipy`` alone: tens of milliseconds).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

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


def _spawned(*parts: int) -> np.random.Generator:
    """The generator a scipy qmc engine draws from when given ``_seed(*parts)``: its first
    spawned child (scipy spawns one, so that the engine owns its stream)."""
    ss = np.random.SeedSequence([int(p) for p in parts])
    return np.random.Generator(np.random.PCG64(ss.spawn(1)[0]))


#: Sobol points have this many bits (scipy's default): at most 2**30 points a sequence
SOBOL_BITS = 30
SOBOL_MAX = 2 ** SOBOL_BITS


def _direction_numbers(d: int) -> tuple[np.ndarray, np.ndarray]:
    """(poly, vinit) of the first d dimensions, from scipy's file of Joe and Kuo's numbers."""
    from pathlib import Path

    import scipy  # (the package alone, a few tens of milliseconds: not scipy.stats)

    path = Path(scipy.__file__).parent / "stats" / "_sobol_direction_numbers.npz"
    with np.load(path) as z:
        return z["poly"][:d].astype(np.int64), z["vinit"][:d].astype(np.int64)


@lru_cache(maxsize=8)
def _sobol_matrix(d: int) -> np.ndarray:
    """The (d, bits) direction numbers of the unscrambled sequence, as integers of ``bits``
    bits (Bratley and Fox's recurrence; column c scaled by 2**(bits − 1 − c))."""
    bits = SOBOL_BITS
    v = np.zeros((d, bits), dtype=np.int64)
    if d == 0:
        return v
    v[0, :] = 1
    poly, vinit = _direction_numbers(d)
    for i in range(1, d):
        p = int(poly[i])
        m = p.bit_length() - 1
        row = [int(x) for x in vinit[i, :m]]
        for j in range(m, bits):
            new = row[j - m]
            for q in range(m):
                if (p >> (m - 1 - q)) & 1:
                    new ^= row[j - q - 1] << (q + 1)
            row.append(new)
        v[i] = row[:bits]
    out = v << (bits - 1 - np.arange(bits))
    out.flags.writeable = False
    return out


@lru_cache(maxsize=64)
def _scrambled(d: int, parts: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(the scrambled direction numbers (d, bits), the digital shift (d,)): Owen's linear
    matrix scramble (a random lower-triangular binary matrix with a unit diagonal per
    dimension) and a random shift, drawn in scipy's order (shift bits first) from the
    generator a qmc engine seeded with ``_seed(*parts)`` draws from. (Cached: every chunk of
    a topology's sequence has the same.)"""
    rng = _spawned(*parts)
    bits = SOBOL_BITS
    shift_bits = rng.integers(2, size=(d, bits), dtype=np.uint32)
    shift = (shift_bits.astype(np.int64) << np.arange(bits)).sum(axis=1)
    ltm = np.tril(rng.integers(2, size=(d, bits, bits), dtype=np.uint32)).astype(np.int64)
    ltm[:, np.arange(bits), np.arange(bits)] = 1
    # row r of a dimension's matrix, read as a number (column 0 the highest bit)
    rows = (ltm << (bits - 1 - np.arange(bits))).sum(axis=2)  # (d, bits)
    v = _sobol_matrix(d)
    out = np.zeros_like(v)
    for r in range(bits):  # (bit bits − 1 − r of each scrambled number: a parity)
        both = rows[:, r, None] & v
        parity = np.zeros_like(both)
        for b in range(bits):
            parity ^= (both >> b) & 1
        out |= parity << (bits - 1 - r)
    out.flags.writeable = False
    shift.flags.writeable = False
    return out, shift


def sobol(d: int, parts: tuple[int, ...], start: int, stop: int) -> np.ndarray:
    """Points ``start`` … ``stop − 1`` (as floats in [0, 1), (stop − start, d)) of the
    scrambled Sobol sequence of ``scipy.stats.qmc.Sobol(d, scramble=True,
    rng=_seed(*parts))``: point i is the shift XOR-ed with the direction numbers of the bits
    of i's Gray code."""
    if stop > SOBOL_MAX:
        raise ValueError(f"a Sobol sequence has at most 2**{SOBOL_BITS} points")
    v, shift = _scrambled(d, tuple(int(p) for p in parts))
    if stop <= start:
        return np.zeros((0, d))
    first = shift.copy()
    gray = start ^ (start >> 1)
    for b in range(SOBOL_BITS):
        if (gray >> b) & 1:
            first ^= v[:, b]
    # then point i + 1 is point i with the bit that i + 1's Gray code flips: bit ctz(i + 1)
    i = np.arange(start + 1, stop, dtype=np.int64)
    ctz = np.log2(i & -i).astype(np.int64)
    steps = np.concatenate([first[None, :], v[:, ctz].T])
    return np.bitwise_xor.accumulate(steps, axis=0) * (1.0 / SOBOL_MAX)


def latin_hypercube(d: int, rng: np.random.Generator, n: int) -> np.ndarray:
    """The n × d scrambled Latin hypercube of ``scipy.stats.qmc.LatinHypercube(d)`` (strength
    1, no optimization): a random point in each of n strata per axis, the strata shuffled per
    axis."""
    u = rng.uniform(size=(n, d))
    perms = np.tile(np.arange(1, n + 1), (d, 1))
    for i in range(d):
        rng.shuffle(perms[i, :])
    return (perms.T - u) / n


def draw(ranges: Ranges, method: str, seed: int, topology: int, start: int, stop: int,
         chunk: int, grid_n: int = 0) -> np.ndarray:
    """Candidates ``start`` … ``stop − 1`` of a topology as a (stop − start, k) array of
    param values. ``[start, stop)`` is one chunk of candidates: ``start`` is a multiple of
    ``chunk`` (the lhs and uniform draws are per chunk)."""
    k, count = len(ranges), stop - start
    if method == "grid":
        m = grid_side(grid_n, k) or 1
        idx = np.unravel_index(np.arange(start, stop), (m,) * k)
        u = (np.stack(idx, axis=1).astype(float) / (m - 1) if m > 1
             else np.full((count, k), 0.5))
    elif method == "uniform":
        u = _seed(seed, topology, start // chunk).random((count, k))
    elif method == "sobol":
        u = sobol(k, (seed, topology), start, stop)
    elif method == "lhs":
        u = latin_hypercube(k, _spawned(seed, topology, start // chunk), count)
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

