"""Benchmarks of the planner's search: each figure a median of paired ratios in one process.

    python3 bench/plan.py            # both sections
    python3 bench/plan.py chain      # one
    python3 bench/plan.py chain --quick   # small sizes (a smoke run)

Sections:
  chain   plan + run (360 samples) of a chain of 200 dyads against one of 2 000, runs paired
          (A, B, A, B, ...): the ratio should stay near 10 (linear; target <= 12)
  wheels  examples/wheel_linkage_2.mech through plan + runtime (the compiled backend, then the
          numpy one) against a numpy closed form of the same system written here by hand (the
          gear ratios eliminated: theta_arm = theta_w1 + swing, theta_w3 = theta_w1 - swing/3,
          the rod turning with w3 + twist, Q a circle-circle from O1 and O4); target mechc >=
          0.5x the numpy closed form; wall time, and CPU time (a loaded machine's figure)
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))


def _time(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def _cpu(fn) -> float:
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


def _paired(a, b, pairs: int, clock=_time) -> tuple[float, float, float]:
    """Median time of a, of b, and the median of the ratios b/a over runs paired a, b, a, b
    (``clock``: wall time, or ``_cpu`` on a loaded machine)."""
    ta, tb, ratios = [], [], []
    for _ in range(pairs):
        x, y = clock(a), clock(b)
        ta.append(x)
        tb.append(y)
        ratios.append(y / x)
    return statistics.median(ta), statistics.median(tb), statistics.median(ratios)


def bench_chain(quick: bool) -> list[tuple]:
    from run import chain_source

    from mechc.compiler import compile_text
    from mechc.compiler.plan import compile_plan
    from mechc.runtime.execute import run_plan
    from mechc.simulate import sample_times

    small, large = (20, 200) if quick else (200, 2000)
    t = sample_times(360, 1.0)
    models = {n: compile_text(chain_source(n)).models[0] for n in (small, large)}

    def plan_and_run(n):
        def go():
            out = run_plan(compile_plan(models[n]), t)
            assert out.valid.all()
        return go

    def check(n):
        return lambda: compile_text(chain_source(n))

    rows = []
    a, b, r = _paired(plan_and_run(small), plan_and_run(large), 3 if quick else 5)
    rows.append((f"plan + run, {small} vs {large} dyads", f"{a:.3f} s", f"{b:.3f} s",
                 f"{r:.1f}x for {large // small}x the stages", "target <= 12x"))
    a, b, r = _paired(check(small), check(large), 3)
    rows.append((f"check (parse … rigidity), {small} vs {large} dyads", f"{a:.3f} s",
                 f"{b:.3f} s", f"{r:.1f}x for {large // small}x the stages", ""))
    return rows


def numpy_wheel_linkage_2(t: np.ndarray) -> np.ndarray:
    """wheel_linkage_2 in closed form, by hand: (S, 7, 2) for O1, O4, M1, C2, C3, P, Q."""
    deg = np.pi / 180
    s = 30 * deg * np.sin(180 * deg * t)  # swing from its sketched value
    tau = 45 * deg * t  # twist from its sketched value
    C2s = np.array([30.0, 0.0])
    C3s = C2s + 25 * np.array([np.cos(60 * deg), np.sin(60 * deg)])
    Ps = C3s + np.array([0.0, 10.0])
    O4 = np.array([80.0, 0.0])
    d = np.hypot(*(O4 - Ps))  # Q = intersect(circle(P, 40), circle(O4, 35), left)
    k = (40.0 ** 2 - 35.0 ** 2 + d * d) / (2 * d)
    e = (O4 - Ps) / d
    Qs = Ps + k * e + np.sqrt(40.0 ** 2 - k * k) * np.array([-e[1], e[0]])
    M1s = np.array([0.0, 12.0])

    def rot(a, v):
        c, sn = np.cos(a), np.sin(a)
        return c * v[0] - sn * v[1], sn * v[0] + c * v[1]

    # the frame with w1 unturned: arm turned by swing, w3 by -swing/3, the rod by that + twist
    ax, ay = rot(s, C3s)
    bx, by = rot(-s / 3, Ps - C3s)
    px, py = ax + bx, ay + by
    cx, cy = rot(-s / 3 + tau, Qs - Ps)
    qx, qy = px + cx, py + cy
    # Q: circle about O1 of radius |v_Q| and circle about O4 of radius 35, left of O1 -> O4
    r1sq = qx * qx + qy * qy
    kk = (r1sq - 35.0 ** 2 + 80.0 ** 2) / (2 * 80.0)
    h = np.sqrt(np.maximum(r1sq - kk * kk, 0.0))
    Qx, Qy = kk, h
    th = np.arctan2(Qy, Qx) - np.arctan2(qy, qx)
    c, sn = np.cos(th), np.sin(th)
    out = np.zeros((t.shape[0], 7, 2))
    out[:, 1, 0] = 80.0
    out[:, 2, 0], out[:, 2, 1] = -sn * M1s[1], c * M1s[1]
    c2x, c2y = rot(th + s, C2s)
    out[:, 3, 0], out[:, 3, 1] = c2x, c2y
    out[:, 4, 0], out[:, 4, 1] = c * ax - sn * ay, sn * ax + c * ay
    out[:, 5, 0], out[:, 5, 1] = c * px - sn * py, sn * px + c * py
    out[:, 6, 0], out[:, 6, 1] = Qx, Qy
    return out


def bench_wheels(quick: bool) -> list[tuple]:
    import mechc
    from mechc.runtime.execute import run_plan
    from mechc.simulate import sample_times

    mech = mechc.load(ROOT / "examples" / "wheel_linkage_2.mech")
    plan = mech.plan
    rows = []
    kinds = ", ".join(s.kind.value for s in plan.steps)
    for n in ((3_600,) if quick else (3_600, 36_000, 360_000)):
        t = sample_times(n, 2.0)
        ref = numpy_wheel_linkage_2(t)
        for backend in ("compiled", "numpy"):
            ours = run_plan(plan, t, backend=backend)  # (also compiles or loads the kernel)
            assert ours.valid.all()
            err = float(np.abs(ours.P[0] - ref).max())
            assert err < 1e-9, err
            a, b, r = _paired(lambda t=t, be=backend: run_plan(plan, t, backend=be),
                              lambda t=t: numpy_wheel_linkage_2(t), 5 if quick else 9)
            _, _, rc = _paired(lambda t=t, be=backend: run_plan(plan, t, backend=be),
                               lambda t=t: numpy_wheel_linkage_2(t), 5 if quick else 9, _cpu)
            rows.append((f"wheel_linkage_2, {n:,} samples ({kinds}; {backend})",
                         f"{n / a / 1e6:.2f} M/s", f"numpy {n / b / 1e6:.2f} M/s",
                         f"{r:.2f}x numpy (CPU time {rc:.2f}x)", f"max |Δ| {err:.1e}"))
    return rows


SECTIONS = {"chain": ("chains of dyads: plan + run, 10x the stages", bench_chain),
            "wheels": ("wheel_linkage_2 against its numpy closed form", bench_wheels)}


def main(argv: list[str]) -> int:
    quick = "--quick" in argv
    names = [a for a in argv if a != "--quick"]
    if any(a in ("-h", "--help") for a in names):
        print(__doc__)
        return 0
    unknown = [a for a in names if a not in SECTIONS]
    if unknown:
        print(f"unknown section {', '.join(unknown)}; the sections are {', '.join(SECTIONS)}",
              file=sys.stderr)
        return 2
    for key in names or list(SECTIONS):
        title, fn = SECTIONS[key]
        rows = fn(quick)
        print(f"\n## {key}: {title}\n")
        head = ("case", "A / mechc", "B / reference", "ratio (median of pairs)", "")
        widths = [max(len(str(r[i])) for r in [*rows, head]) for i in range(len(head))]
        print("| " + " | ".join(str(h).ljust(w) for h, w in zip(head, widths)) + " |")
        print("|" + "|".join("-" * (w + 2) for w in widths) + "|")
        for r in rows:
            print("| " + " | ".join(str(c).ljust(w) for c, w in zip(r, widths)) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
