"""Batches that keep every state (issue 14): random four-bar designs through the batch API
against a numpy broadcast closed form with the same branch sign, in one process.

    python3 bench/batch.py               # 10 000 designs x 360 samples, 7 pairs, both backends
    python3 bench/batch.py 1000 360 5    # designs, samples, pairs
    python3 bench/batch.py --backend compiled

Each design has its four link lengths drawn from U(10, 100) (one param each in the file), its
crank sketched at angle 0, so about half of them have no sketch (their circles miss there)
and assemble only at some crank angles. Printed:

- the speed ratio (the reference's time over mechc's: above 1 mechc is faster), the median of
  ratios of runs paired A, B, A, B …;
- the fraction of the states the reference assembles that mechc keeps (valid, and equal to
  the reference's positions to 1e-9 of the size), and the states mechc keeps that the
  reference does not (tangent poses its tolerance accepts);
- peak memory over the output arrays, for mechc (tracemalloc over ``simulate``: the arrays
  it returns are `P`, `Phi`, `valid`, `wheel_angles` and the designs' distances `D`) and for
  the reference (over its own output, the crank's and the rocker's pins).

Both backends are measured, one table each (``--backend numpy`` or ``--backend compiled`` for
one); the compiled one is warmed first (its kernels compiled or loaded), as "auto" would run
it in a process that has them.
"""

from __future__ import annotations

import inspect
import statistics
import sys
import time
import tracemalloc
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

SOURCE = """
param frame = 60 mm
param crank = 20 mm
param coupler = 70 mm
param rocker = 50 mm
mechanism fourbar {
    ground O2 = (0, 0)
    ground O4 = (frame, 0)
    joint A = polar(crank, 0 deg)
    joint B = intersect(circle(A, coupler), circle(O4, rocker), left)
    link crank_link = [O2, A]
    link coupler_link = [A, B]
    link rocker_link = [O4, B]
    drive motor rotary at O2 from ground to A { speed 60 rpm }
}"""


def reference(S: int, f, a, b, c):
    """The crank's and the rocker's pins, (D, S) each, NaN where the circles miss: the drive's
    trig once per sample, each design's lengths once, B left of A→O4 (the pick's sign)."""
    th = 2 * np.pi * np.arange(S) / S
    cos, sin = np.cos(th), np.sin(th)
    f, a = f[:, None], a[:, None]
    ax, ay = a * cos, a * sin
    dx, dy = f - ax, -ay
    d2 = dx * dx + dy * dy
    k = ((b * b - c * c)[:, None] / d2 + 1.0) * 0.5
    h2 = (b * b)[:, None] / d2 - k * k
    with np.errstate(invalid="ignore"):
        h = np.sqrt(h2, out=h2)
    bx = ax + k * dx - h * dy
    by = ay + k * dy + h * dx
    return ax, ay, bx, by


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def _peak(fn) -> tuple[int, object]:
    """The bytes ``fn`` holds at its peak beyond what was held before, and what it returned."""
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        out = fn()
        return tracemalloc.get_traced_memory()[1] - before, out
    finally:
        tracemalloc.stop()


def main(argv: list[str]) -> int:
    backends = ["numpy", "compiled"]
    if "--backend" in argv:
        i = argv.index("--backend")
        backends = [argv[i + 1]]
        argv = argv[:i] + argv[i + 2:]
    for backend in backends:
        _measure(argv, backend)
    return 0


def _measure(argv: list[str], backend: str) -> None:
    import mechc

    D = int(argv[0]) if argv else 10_000
    S = int(argv[1]) if len(argv) > 1 else 360
    pairs = int(argv[2]) if len(argv) > 2 else 7
    rng = np.random.default_rng(14)
    f, a, b, c = (rng.uniform(10, 100, D) for _ in range(4))
    params = {"frame": f, "crank": a, "coupler": b, "rocker": c}
    mech = mechc.loads(SOURCE)
    extra = {"backend": backend} if "backend" in inspect.signature(mech.simulate).parameters \
        else {}

    def ours():
        return mech.simulate(steps=S, duration=1.0, params=params, allow_partial=True, **extra)

    def ref():
        return reference(S, f, a, b, c)

    warnings.simplefilter("ignore")
    batch, (ax, ay, bx, by) = ours(), ref()  # (and a warm-up of both)
    ratios, times = [], []
    for _ in range(pairs):
        t_ours = _timed(ours)
        t_ref = _timed(ref)
        ratios.append(t_ref / t_ours)
        times.append(t_ours)
    assembles = np.isfinite(bx) & np.isfinite(by)
    B = batch.point("B")
    kept = batch.valid & assembles
    same = kept & (np.abs(B[..., 0] - bx) <= 1e-9 * 100) & (np.abs(B[..., 1] - by) <= 1e-9 * 100)
    beyond = int((batch.valid & ~assembles).sum())
    del batch, ax, ay, bx, by
    peak_ours, out = _peak(ours)
    size = sum(x.nbytes for x in (out.P, out.Phi, out.valid, out.wheel_angles,
                                  out.structure["D"]))
    del out
    peak_ref, pins = _peak(ref)
    ref_size = sum(x.nbytes for x in pins)
    del pins
    n = D * S
    print(f"\n## batches: {D:,} random four-bar designs x {S} samples "
          f"({'backend=' + backend if extra else 'numpy runtime'})\n")
    print("| measure | value |")
    print("|---|---|")
    print(f"| speed vs numpy broadcast reference (median of {pairs} pairs) | "
          f"{statistics.median(ratios):.2f}x (range {min(ratios):.2f} .. {max(ratios):.2f}) |")
    print(f"| mechc design-samples/s | {n / statistics.median(times) / 1e6:.2f} M |")
    print(f"| states the reference assembles | {int(assembles.sum()):,} of {n:,} "
          f"({assembles.mean():.1%}) |")
    print(f"| of them kept by mechc (same positions to 1e-9 of the size) | "
          f"{same.sum() / max(1, assembles.sum()):.4%} |")
    print(f"| kept by mechc, not by the reference (tangent poses) | {beyond:,} |")
    print(f"| mechc peak memory / its output arrays | {peak_ours / size:.2f} "
          f"({peak_ours / 2**20:.0f} MiB / {size / 2**20:.0f} MiB) |")
    print(f"| reference peak memory / its output | {peak_ref / ref_size:.2f} "
          f"({peak_ref / 2**20:.0f} MiB / {ref_size / 2**20:.0f} MiB) |")


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
