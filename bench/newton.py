"""Benchmarks of the compiled numeric block solver (runtime/newton.py), as paired ratios.

    python3 bench/newton.py            # all sections
    python3 bench/newton.py triad      # one section; `--samples N` to change the size,
                                       # `--compiled-only`: not the numpy solver's row

Sections:
  triad   the class-III triad (examples/class3_triad.mech) at 36 000 samples through mechc's
          runtime (run_plan with the compiled block solver) against a hand-written numba Newton
          of the same system: the six coordinates of B1, B2, B3, six distance residuals, their
          analytic Jacobian, a linear predictor from the two samples before, Gaussian
          elimination with partial pivoting, the tolerance 1e-12 of the size. Also mechc with
          the numpy block solver (blocks.py) against the same reference.
  blocks  every example with a numeric block (wheel_linkage_2, hydraulic_boom,
          wheel_linkage_1, the triad) through run_plan: the compiled solver against numpy
          blocks.py (a block the compiled solver leaves to blocks.py shows about 1.0)
  compile the first run with an empty numba cache (the solver, once per machine, and the
          triad's generated residual compiled), a new topology's first run with the solver
          cached (hydraulic_boom: its residual, LU and solve only), then in fresh processes
          with the cache warm (loaded), against numba's floor: the first call of a trivial
          cached function, which pays for numba starting its compiler and target

Each ratio is the median over paired runs (A, B, A, B …) of reference time / mechc time: above
1 is faster than the reference. The machine is noisy: read the medians, not single runs.
"""

from __future__ import annotations

import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

EXAMPLES = ROOT / "examples"
PAIRS = 7


def paired(a, b, pairs: int = PAIRS) -> tuple[float, float, float]:
    """(median of time(a) / time(b), median time a, median time b), a and b alternated, wall
    time; the same ratio in CPU time (``time.process_time``: what another process's load does
    not steal) is kept in ``CPU_RATIO[0]``."""
    a(), b()  # warm up
    ratios, ta, tb, cpu = [], [], [], []
    for _ in range(pairs):
        t0, c0 = time.perf_counter(), time.process_time()
        a()
        t1, c1 = time.perf_counter(), time.process_time()
        b()
        t2, c2 = time.perf_counter(), time.process_time()
        ta.append(t1 - t0)
        tb.append(t2 - t1)
        ratios.append((t1 - t0) / (t2 - t1))
        cpu.append((c1 - c0) / max(c2 - c1, 1e-9))
    CPU_RATIO[0] = float(np.median(cpu))
    return float(np.median(ratios)), float(np.median(ta)), float(np.median(tb))


#: the triad's section also times the numpy solver (off with ``--compiled-only``)
NUMPY_TOO = [True]
#: the last ``paired`` call's median ratio in CPU time
CPU_RATIO = [math.nan]


def _triad_reference():
    from numba import njit

    @njit(cache=True)
    def solve(T, w, O1, r, a0, G2, G3, X0, L, tol):
        """A crank at O1 (radius r, angle a0 + w t), the triad's B1, B2, B3 (X0 the sketch),
        L the six lengths: drag, stay2, stay3, plate B1B2, B2B3, B1B3."""
        n = T.size
        out = np.empty((n, 5, 2))
        x = X0.copy()
        xp = X0.copy()
        J = np.empty((6, 6))
        F = np.empty(6)
        dx = np.empty(6)
        pairs = ((-1, 0), (-2, 1), (-3, 2), (0, 1), (1, 2), (0, 2))
        for k in range(n):
            th = a0 + w * T[k]
            ax, ay = O1[0] + r * math.cos(th), O1[1] + r * math.sin(th)
            fixed = ((ax, ay), (G2[0], G2[1]), (G3[0], G3[1]))
            if k >= 2:
                for i in range(6):
                    g = 2 * x[i] - xp[i]
                    xp[i] = x[i]
                    x[i] = g
            else:
                for i in range(6):
                    xp[i] = x[i]
            for _it in range(30):
                J[:, :] = 0.0
                norm = 0.0
                for e in range(6):
                    i, j = pairs[e]
                    if i < 0:
                        px, py = fixed[-1 - i]
                    else:
                        px, py = x[2 * i], x[2 * i + 1]
                    qx, qy = x[2 * j], x[2 * j + 1]
                    vx, vy = qx - px, qy - py
                    d = math.sqrt(vx * vx + vy * vy)
                    F[e] = d - L[e]
                    norm = max(norm, abs(F[e]))
                    J[e, 2 * j], J[e, 2 * j + 1] = vx / d, vy / d
                    if i >= 0:
                        J[e, 2 * i], J[e, 2 * i + 1] = -vx / d, -vy / d
                if norm < tol:
                    break
                for i in range(6):  # Gaussian elimination, partial pivoting
                    dx[i] = -F[i]
                for c in range(6):
                    p = c
                    for i in range(c + 1, 6):
                        if abs(J[i, c]) > abs(J[p, c]):
                            p = i
                    if p != c:
                        for m in range(6):
                            J[c, m], J[p, m] = J[p, m], J[c, m]
                        dx[c], dx[p] = dx[p], dx[c]
                    for i in range(c + 1, 6):
                        f = J[i, c] / J[c, c]
                        for m in range(c, 6):
                            J[i, m] -= f * J[c, m]
                        dx[i] -= f * dx[c]
                for i in range(5, -1, -1):
                    s = dx[i]
                    for m in range(i + 1, 6):
                        s -= J[i, m] * dx[m]
                    dx[i] = s / J[i, i]
                for i in range(6):
                    x[i] += dx[i]
            out[k, 0, 0], out[k, 0, 1] = ax, ay
            for i in range(3):
                out[k, 1 + i, 0], out[k, 1 + i, 1] = x[2 * i], x[2 * i + 1]
            out[k, 4, 0] = (x[0] + x[2] + x[4]) / 3
            out[k, 4, 1] = (x[1] + x[3] + x[5]) / 3
        return out

    O1, G2, G3 = np.array([0.0, 0.0]), np.array([130.0, 0.0]), np.array([10.0, 90.0])
    A, B1, B2, B3 = (np.array(p) for p in ([0.0, 10.0], [60.0, 30.0], [100.0, 30.0],
                                            [85.0, 75.0]))
    L = np.array([np.hypot(*(B1 - A)), np.hypot(*(B2 - G2)), np.hypot(*(B3 - G3)),
                  np.hypot(*(B2 - B1)), np.hypot(*(B3 - B2)), np.hypot(*(B3 - B1))])
    X0 = np.concatenate([B1, B2, B3])
    size = float(np.hypot(130.0, 90.0))

    def run(T):
        return solve(T, 2 * np.pi, O1, 10.0, np.pi / 2, G2, G3, X0, L, 1e-12 * size)
    return run


def _plan(name: str):
    import mechc
    from mechc.compiler import compile_plan

    mech = mechc.load(EXAMPLES / name)
    return mech, compile_plan(mech.model)


def _run(plan, T, solver):
    from mechc.runtime import execute

    execute.solve_block = solver
    return execute.run_plan(plan, T)


def bench_triad(samples: int) -> None:
    from mechc.runtime import blocks, newton

    _, plan = _plan("class3_triad.mech")
    T = np.linspace(0.0, 1.0, samples, endpoint=False)
    ref = _triad_reference()
    got = _run(plan, T, newton.solve_block_compiled)
    want = ref(T)
    names = list(plan.point_names)
    idx = [names.index(p) for p in ("A", "B1", "B2", "B3", "P")]
    err = np.abs(np.asarray(got.P)[0][:, idx] - want).max() / 130.0
    r, tm, tr = paired(lambda: _run(plan, T, newton.solve_block_compiled), lambda: ref(T))
    print(f"triad {samples} samples: mechc (compiled blocks) {samples / tm / 1e3:8.1f} k/s, "
          f"hand-written numba Newton {samples / tr / 1e3:8.1f} k/s: "
          f"ratio {1 / r:.2f}x (target >= 0.5x; CPU time {1 / CPU_RATIO[0]:.2f}x); max "
          f"difference {err:.1e} of the size")
    if NUMPY_TOO[0] is False:
        return
    small = T[: max(1, samples // 10)]
    r2, tm2, _ = paired(lambda: _run(plan, small, blocks.solve_block), lambda: ref(small),
                          pairs=3)
    print(f"triad {small.size} samples: mechc (numpy blocks)    {small.size / tm2 / 1e3:8.1f} "
          f"k/s: ratio {1 / r2:.3f}x the same reference")


def bench_blocks(samples: int) -> None:
    from mechc.runtime import blocks, newton

    for name in ("wheel_linkage_2.mech", "hydraulic_boom.mech", "wheel_linkage_1.mech",
                 "class3_triad.mech"):
        mech, plan = _plan(name)
        T = np.linspace(0.0, float(mech.model.duration or 1.0), samples)
        step = next(s for s in plan.steps if s.kind.value == "numeric")
        enc = newton.encode(step, plan.body_points, np.array([plan.constants]))
        r, tc, tn = paired(lambda p=plan, t=T: _run(p, t, newton.solve_block_compiled),
                           lambda p=plan, t=T: _run(p, t, blocks.solve_block), pairs=3)
        how = "point unknowns" if enc is not None else "left to blocks.py"
        print(f"{name:<22} {samples} samples: compiled {samples / tc / 1e3:8.1f} k/s, numpy "
              f"{samples / tn / 1e3:8.1f} k/s: {1 / r:6.1f}x  ({how})")


_FIRST_RUN = """import sys, time, numpy as np
t0 = time.perf_counter()
import numba
t1 = time.perf_counter()
import mechc
from mechc.compiler import compile_plan
from mechc.runtime import execute, newton
plan = compile_plan(mechc.load('examples/' + sys.argv[1]).model)
T = np.linspace(0, 1, 10)
execute.solve_block = newton.solve_block_compiled
t2, c2 = time.perf_counter(), time.process_time()
execute.run_plan(plan, T)
t3, c3 = time.perf_counter(), time.process_time()
execute.run_plan(plan, T)
t4 = time.perf_counter()
print(t1 - t0, t3 - t2, t4 - t3, c3 - c2)
"""

#: numba's own floor: the first call of a trivial cached function (numba starts its compiler
#: and target on the first call of any dispatcher, cached or not)
_FLOOR = """import time, numpy as np
import numba
from floor_kernel import f
t0 = time.perf_counter()
f(np.ones(3), 2.0)
print(time.perf_counter() - t0)
"""


def _fresh(code: str, env: dict[str, str], cwd: Path, *args: str) -> list[float]:
    import os

    out = subprocess.run([sys.executable, "-c", code, *args], cwd=cwd, capture_output=True,
                         text=True, check=False, env={**os.environ, **env})
    if out.returncode:
        raise RuntimeError(out.stderr.strip()[-400:])
    return [float(v) for v in out.stdout.split()]


def bench_compile(repeats: int = 3) -> None:
    """The kernels' first compile (empty numba cache: the solver, once per machine, and the
    triad's generated residual), a new topology's (the solver cached: hydraulic_boom's
    residual only), and the load in a fresh process (warm cache), against numba's floor (a
    trivial cached function's first call)."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        env = {"NUMBA_CACHE_DIR": tmp, "MECHC_CACHE_DIR": tmp}
        imp, first, again, cpu = _fresh(_FIRST_RUN, env, ROOT, "class3_triad.mech")
        print(f"compile: import numba {imp:.2f} s, first run with an empty cache {first:.2f} s "
              f"({cpu:.2f} s CPU; numba compiling the solver and the triad's module), then "
              f"{1e3 * again:.1f} ms")
        _, new, _, ncpu = _fresh(_FIRST_RUN, env, ROOT, "hydraulic_boom.mech")
        _, warm, _, wcpu = _fresh(_FIRST_RUN, env, ROOT, "hydraulic_boom.mech")
        print(f"compile: a new topology (hydraulic_boom, the solver cached) {new:.2f} s "
              f"({ncpu:.2f} s CPU); the same cached {warm:.2f} s ({wcpu:.2f} s CPU): "
              f"{new - warm:.2f} s ({ncpu - wcpu:.2f} s CPU) compiling its module")
        loads = [_fresh(_FIRST_RUN, env, ROOT, "class3_triad.mech")[1] for _ in range(repeats)]
        Path(tmp, "floor_kernel.py").write_text(
            "import numba\n\n\n@numba.njit(cache=True)\ndef f(x, y):\n    s = 0.0\n"
            "    for i in range(x.shape[0]):\n        s += x[i] * y\n    return s\n")
        _fresh(_FLOOR, env, Path(tmp))
        floors = [_fresh(_FLOOR, env, Path(tmp))[0] for _ in range(repeats)]
    load, floor = float(np.median(loads)), float(np.median(floors))
    print(f"compile: first run in a fresh process, cache warm {1e3 * load:.0f} ms (median of "
          f"{repeats}); numba's floor (a trivial cached function's first call) "
          f"{1e3 * floor:.0f} ms: {1e3 * (load - floor):.0f} ms beyond it")


def main(argv: list[str]) -> int:
    samples = 36_000
    if "--samples" in argv:
        i = argv.index("--samples")
        samples = int(argv[i + 1])
        del argv[i:i + 2]
    if "--compiled-only" in argv:
        argv.remove("--compiled-only")
        NUMPY_TOO[0] = False
    which = argv or ["triad", "blocks", "compile"]
    for name in which:
        if name == "triad":
            bench_triad(samples)
        elif name == "blocks":
            bench_blocks(min(samples, 3600))
        elif name == "compile":
            bench_compile()
        else:
            print(f"unknown section {name!r}", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
