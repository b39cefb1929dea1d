"""Batches over a mechanism built from parts: examples/walker.mech (three std/jansen.mech legs),
its designs evaluated at once (compiler/designs.py, the vectorised path) against the same
designs resolved one by one by the compiler (the path batches over parts took before, and
still take for what the vectorised evaluator refuses).

    python3 bench/designs.py          # 1 000 designs x 360 samples

The one-by-one path cannot set a part's param (`front.a`), so both paths vary the walker's own
`crank_radius` for the ratio; the `front.a` row is the vectorised path alone. The one-by-one
path is forced by making the vectorised evaluator refuse, as a construct it does not handle
would.
"""

from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _once(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main(argv: list[str]) -> int:
    import mechc
    import mechc.compiler.designs as designs

    D = int(argv[0]) if argv else 1000
    walker = mechc.load(ROOT / "examples" / "walker.mech")
    radius = np.linspace(14.9, 15.1, D)
    front_a = np.linspace(37.8, 38.2, D)
    fast = min(_once(lambda: walker.simulate(params={"crank_radius": radius}))
               for _ in range(2))
    fast_a = min(_once(lambda: walker.simulate(params={"front.a": front_a})) for _ in range(2))

    def refuse(*args, **kwargs):
        raise designs.NotVectorizable("(forced by bench/designs.py)")

    saved = designs.evaluate_designs
    designs.evaluate_designs = refuse
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", mechc.SlowBatchWarning)
            slow = _once(lambda: walker.simulate(params={"crank_radius": radius}))
    finally:
        designs.evaluate_designs = saved
    print(f"\n## walker designs: {D:,} designs x 360 samples\n")
    print("| case | time | design-samples/s | vs one by one |")
    print("|---|---|---|---|")
    for label, t in (("`crank_radius`, vectorised", fast), ("`front.a`, vectorised", fast_a),
                     ("`crank_radius`, one by one", slow)):
        print(f"| {label} | {t:.2f} s | {D * 360 / t / 1e6:.2f} M | {slow / t:.1f}x |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
