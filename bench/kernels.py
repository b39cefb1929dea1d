"""Benchmarks of the compiled backend (runtime/codegen.py, runtime/compiled.py).

Each row times mechc's compiled backend against a reference in the same process, in paired
runs (mechc, reference, mechc, reference, ...), and prints the median of the per-pair ratios:

- the four-bar and Jansen's leg of examples/ at 360 000 samples against a hand-written numba
  closed form of the same mechanism (one njit loop over the samples, scalars, the same branch,
  writing every point and a validity mask);
- 10 000 random four-bar designs × 360 samples (lengths U(10, 100)) against the numpy
  broadcast closed form, both backends and "auto" (in this process, where the kernels are
  loaded by then: it should pick the faster);
- per topology: the first compile (in a subprocess with a fresh cache folder, so nothing is
  cached) and the cached load (another subprocess on the same folder), with ``import numba``
  timed apart.

    python3 bench/kernels.py            # everything
    python3 bench/kernels.py --quick    # small sizes (a check that it runs)
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _paired(ours, ref, pairs: int = 7) -> tuple[float, float, float]:
    """Median time of each and the median ratio ref/ours (> 1: mechc is faster)."""
    ours()
    ref()  # warm both (compile, caches)
    a, b, r = [], [], []
    for _ in range(pairs):
        t0 = time.perf_counter()
        ours()
        t1 = time.perf_counter()
        ref()
        t2 = time.perf_counter()
        a.append(t1 - t0)
        b.append(t2 - t1)
        r.append((t2 - t1) / (t1 - t0))
    return statistics.median(a), statistics.median(b), statistics.median(r)


def _references():
    import math

    import numba

    @numba.njit(cache=True, fastmath=False, nogil=True, error_model="numpy")
    def fourbar(t, w, th0, r2, r3, r4, d, u, v):
        """Crank O2-A, dyad A-B-O4 (left), coupler point P at (u, v) in A -> B."""
        S = t.shape[0]
        P = np.empty((S, 5, 2))
        ok = np.empty(S, dtype=np.bool_)
        for s in range(S):
            th = th0 + w * t[s]
            ax, ay = r2 * math.cos(th), r2 * math.sin(th)
            dx, dy = d - ax, -ay
            L2 = dx * dx + dy * dy
            k = 0.5 * (1.0 + (r3 * r3 - r4 * r4) / L2)
            h2 = r3 * r3 / L2 - k * k
            ok[s] = h2 >= 0.0
            h = math.sqrt(max(h2, 0.0))
            bx, by = ax + k * dx - h * dy, ay + k * dy + h * dx
            ex, ey = (bx - ax) / r3, (by - ay) / r3
            P[s, 0, 0], P[s, 0, 1] = 0.0, 0.0
            P[s, 1, 0], P[s, 1, 1] = d, 0.0
            P[s, 2, 0], P[s, 2, 1] = ax, ay
            P[s, 3, 0], P[s, 3, 1] = bx, by
            P[s, 4, 0], P[s, 4, 1] = ax + u * ex - v * ey, ay + u * ey + v * ex
        return P, ok

    @numba.njit(cache=True, fastmath=False, nogil=True, error_model="numpy", inline="always")
    def cc(px, py, r1, qx, qy, r2, side):
        dx, dy = qx - px, qy - py
        L2 = dx * dx + dy * dy
        k = 0.5 * (1.0 + (r1 * r1 - r2 * r2) / L2)
        h2 = r1 * r1 / L2 - k * k
        h = side * math.sqrt(max(h2, 0.0))
        return px + k * dx - h * dy, py + k * dy + h * dx, h2 >= 0.0

    @numba.njit(cache=True, fastmath=False, nogil=True, error_model="numpy")
    def jansen(t, w):
        a, b, c, d, e, f, g, h, i, j, k, l, m = (38.0, 41.5, 39.3, 40.1, 55.8, 39.4, 36.7,
                                                 65.7, 49.0, 50.0, 61.9, 7.8, 15.0)
        S = t.shape[0]
        P = np.empty((S, 8, 2))
        ok = np.empty(S, dtype=np.bool_)
        zx, zy = -a, -l
        for s in range(S):
            th = math.pi / 2 + w * t[s]
            xx, xy = m * math.cos(th), m * math.sin(th)
            tx, ty, o1 = cc(xx, xy, j, zx, zy, b, -1.0)
            wx, wy, o2 = cc(zx, zy, d, tx, ty, e, 1.0)
            mx, my, o3 = cc(xx, xy, k, zx, zy, c, 1.0)
            nx, ny, o4 = cc(wx, wy, f, mx, my, g, -1.0)
            fx, fy, o5 = cc(nx, ny, h, mx, my, i, -1.0)
            ok[s] = o1 and o2 and o3 and o4 and o5
            P[s, 0, 0], P[s, 0, 1] = 0.0, 0.0
            P[s, 1, 0], P[s, 1, 1] = zx, zy
            P[s, 2, 0], P[s, 2, 1] = xx, xy
            P[s, 3, 0], P[s, 3, 1] = tx, ty
            P[s, 4, 0], P[s, 4, 1] = wx, wy
            P[s, 5, 0], P[s, 5, 1] = mx, my
            P[s, 6, 0], P[s, 6, 1] = nx, ny
            P[s, 7, 0], P[s, 7, 1] = fx, fy
        return P, ok

    return fourbar, jansen


def bench_closed(n: int) -> list[tuple]:
    import mechc
    from mechc.runtime.execute import run_plan
    from mechc.simulate import sample_times

    fourbar, jansen = _references()
    t = sample_times(n, 1.0)
    fb = mechc.load(ROOT / "examples" / "fourbar.mech")
    jl = mechc.load(ROOT / "examples" / "jansen_leg.mech")
    # the coupler point of examples/fourbar.mech in the frame A -> B (its sketch)
    pts = {p.name: (p.x, p.y) for p in fb.model.points}
    (ax, ay), (bx, by), (px, py) = pts["A"], pts["B"], pts["P"]
    ex, ey = (bx - ax) / 70.0, (by - ay) / 70.0
    u, v = (px - ax) * ex + (py - ay) * ey, -(px - ax) * ey + (py - ay) * ex
    rows = []
    for label, mech, ref in (
            ("four-bar", fb, lambda: fourbar(t, 2 * np.pi, np.pi / 2, 20.0, 70.0, 50.0,
                                             60.0, u, v)),
            ("Jansen's leg", jl, lambda: jansen(t, -2 * np.pi))):
        plan = mech.plan
        a, b, r = _paired(lambda plan=plan: run_plan(plan, t, backend="compiled"), ref)
        rows.append((f"{label}, {n:,} samples", f"{n / a / 1e6:.1f} M/s",
                     f"hand-written numba {n / b / 1e6:.1f} M/s", f"{r:.2f}x"))
        a, b, r = _paired(lambda plan=plan: run_plan(plan, t, backend="numpy"), ref)
        rows.append((f"{label}, {n:,} samples (numpy backend)", f"{n / a / 1e6:.1f} M/s",
                     f"hand-written numba {n / b / 1e6:.1f} M/s", f"{r:.2f}x"))
    return rows


DESIGNS = """
mechanism fourbar {
    units mm
    param crank = 20 mm
    param coupler = 70 mm
    param rocker = 50 mm
    param frame = 60 mm
    ground O2 = (0, 0)
    ground O4 = (frame, 0)
    joint A = (0, crank)
    joint B = intersect(circle(A, coupler), circle(O4, rocker), left)
    link crank_link = [O2, A]
    link coupler_link = [A, B]
    link rocker_link = [O4, B]
    drive motor rotary at O2 from ground to A { speed 60 rpm }
    simulate { duration 1 s  steps 360 }
}
"""


def numpy_designs(t, cr, co, ro, fr):
    """The four-bar's joints for D designs × S samples, broadcast; B on the left branch."""
    th = np.pi / 2 + 2 * np.pi * t[None, :]
    ax, ay = cr[:, None] * np.cos(th), cr[:, None] * np.sin(th)
    dx, dy = fr[:, None] - ax, -ay
    L2 = dx * dx + dy * dy
    k = 0.5 * (1 + (co * co - ro * ro)[:, None] / L2)
    h2 = (co * co)[:, None] / L2 - k * k
    h = np.sqrt(h2)
    return ax, ay, ax + k * dx - h * dy, ay + k * dy + h * dx


def bench_designs(D: int) -> list[tuple]:
    import warnings

    import mechc
    from mechc.simulate import sample_times

    mech = mechc.loads(DESIGNS)
    rng = np.random.default_rng(7)
    cr, co, ro, fr = (rng.uniform(10, 100, D) for _ in range(4))
    params = {"crank": cr, "coupler": co, "rocker": ro, "frame": fr}
    t = sample_times(360, 1.0)
    rows = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for backend in ("compiled", "numpy", "auto"):
            def ours(backend=backend):
                return mech.simulate(params=params, allow_partial=True, check_ranges=False,
                                     backend=backend)
            a, b, r = _paired(ours, lambda: numpy_designs(t, cr, co, ro, fr), pairs=5)
            res = ours()
            ref = np.isfinite(numpy_designs(t, cr, co, ro, fr)[2])
            kept = (res.valid & ref).sum() / max(1, ref.sum())
            rows.append((f"{D:,} random four-bars × 360 ({backend})",
                         f"{D * 360 / a / 1e6:.2f} M/s", f"numpy {D * 360 / b / 1e6:.2f} M/s",
                         f"{r:.2f}x", f"keeps {kept:.1%} of numpy's states"))
    return rows


_PROBE = """
import json, os, sys, time
sys.path.insert(0, {root!r})
import mechc
from mechc.runtime import compiled
from mechc.runtime.execute import run_plan
from mechc.simulate import sample_times
mech = mechc.load({path!r})
plan = mech.plan
t0 = time.perf_counter(); import numba; t1 = time.perf_counter()
numba.njit("f8(f8)")(lambda x: x + 1.0)  # numba's own start (its CPU target), once a process
t2 = time.perf_counter(); c2 = time.process_time()
k = compiled.kernels(plan)
t3 = time.perf_counter(); c3 = time.process_time()
run_plan(plan, sample_times(36, 1.0), backend="compiled")
print(json.dumps({{"numba": t1 - t0, "start": t2 - t1, "kernels": t3 - t2, "cpu": c3 - c2}}))
"""


def bench_compile(names) -> list[tuple]:
    rows = []
    for name in names:
        path = ROOT / "examples" / f"{name}.mech"
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, MECHC_CACHE_DIR=cache)
            code = _PROBE.format(root=str(ROOT), path=str(path))
            got = []
            for _ in range(2):  # compiled, then loaded from the cache
                out = subprocess.run([sys.executable, "-c", code], env=env, check=True,
                                     capture_output=True, text=True).stdout
                got.append(json.loads(out.strip().splitlines()[-1]))
        for label, g, target in (("first compile", got[0], "target ≤ 2 s"),
                                 ("cached load", got[1], "target ≤ 50 ms")):
            rows.append((f"{name}: {label}", f"{g['kernels'] * 1000:.0f} ms "
                         f"(CPU {g['cpu'] * 1000:.0f} ms)", target,
                         f"import numba {g['numba']:.2f} s, its start {g['start']:.2f} s"))
    return rows


def _table(title: str, rows: list[tuple]) -> None:
    print(f"\n## {title}\n")
    w = max(len(r) for r in rows)
    widths = [max(len(str(r[i])) if i < len(r) else 0 for r in rows) for i in range(w)]
    for r in rows:
        print("| " + " | ".join(str(c).ljust(x) for c, x in zip(r, widths)) + " |")


def main(argv: list[str]) -> int:
    quick = "--quick" in argv
    _table("closed forms vs hand-written numba", bench_closed(36_000 if quick else 360_000))
    _table("random designs vs numpy broadcast", bench_designs(500 if quick else 10_000))
    _table("compile and cached load", bench_compile(
        ["fourbar"] if quick else ["fourbar", "jansen_leg", "planetary_train" if (
            ROOT / "examples" / "planetary_train.mech").exists() else "slider_crank",
            "wheel_linkage_2"]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
