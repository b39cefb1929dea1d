"""The cost of velocities and accelerations: positions + derivatives against positions alone.

    python3 bench/derivatives.py            # every mechanism, 3 600 samples
    python3 bench/derivatives.py --quick    # 360 samples, fewer pairs (a smoke run)

For each of fourbar, jansen_leg, class3_triad (a numeric block), wheel_linkage_2 (a CLUSTER
with rolling pairs) and planetary (ROLL, EPICYCLIC): the whole API call
``Mechanism.simulate(steps=S)`` against ``simulate(steps=S, derivatives=True)``, and the
runtime alone (``run_plan``) against ``run_plan`` + ``runtime.derivatives.derivatives``, on the
numpy backend; runs paired (A, B, A, B, ...), each figure the median of the ratios B/A. The
ratio is what derivatives cost on top of positions (1.0: nothing).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from plan import _paired  # noqa: E402  (bench/plan.py: runs paired a, b, a, b …)

NAMES = ("fourbar", "jansen_leg", "class3_triad", "wheel_linkage_2", "planetary")


def main(argv: list[str]) -> None:
    quick = "--quick" in argv
    steps = 360 if quick else 3600
    pairs = 5 if quick else 15
    print(f"derivatives: {steps} samples, numpy backend, median of {pairs} paired ratios\n")
    print("| mechanism | API positions | API + derivatives | ratio | runtime positions "
          "| runtime + derivatives | ratio |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    for name in NAMES:
        print(_row(name, steps, pairs))


def _row(name: str, steps: int, pairs: int) -> str:
    import mechc
    from mechc.runtime.derivatives import derivatives
    from mechc.runtime.execute import run_plan
    from mechc.simulate import sample_times

    mech = mechc.load(ROOT / "examples" / f"{name}.mech")
    plan = mech.plan
    times = sample_times(steps, mech.model.duration)
    C = np.asarray(plan.constants)

    def api_plain():
        mech.simulate(steps=steps, backend="numpy")

    def api_rates():
        mech.simulate(steps=steps, backend="numpy", derivatives=True)

    def run_plain():
        run_plan(plan, times, backend="numpy")

    def run_rates():
        out = run_plan(plan, times, backend="numpy")
        derivatives(plan, out.P, C, times, TH=out.TH, valid=out.valid, Phi=out.Phi)

    api_rates()  # warm up (imports, caches)
    a0, a1, ar = _paired(api_plain, api_rates, pairs)
    r0, r1, rr = _paired(run_plain, run_rates, pairs)
    return (f"| {name} | {a0 * 1e3:.1f} ms | {a1 * 1e3:.1f} ms | {ar:.2f}× "
            f"| {r0 * 1e3:.1f} ms | {r1 * 1e3:.1f} ms | {rr:.2f}× |")

if __name__ == "__main__":
    main(sys.argv[1:])
