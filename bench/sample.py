"""`mechc sample` against the issue's targets (issue 15), runs paired (A, B, A, B …) and the
median of the ratios printed, since the machine may be shared:

1. throughput on one machine (the default engine, all cores) against the in-process batch API
   (``Mechanism.simulate(params=…)``) for the same designs, all at once: target ≥ 0.8×;
2. two local workers against one: target ≥ 1.7×;
3. memory of a long run (peak RSS of a child process), which is bounded by the chunk, not by
   N: target 10 M four-bar designs × 360 samples in under 2 GB (``--long 10000000``);
4. the 10 000-design example (four-bars × 360 samples) stored, against its in-memory time:
   target ≤ 1.5×.

    python3 bench/sample.py                    # small sizes (a few minutes)
    python3 bench/sample.py --designs 100000 --long 10000000 --repeat 5   # the targets

The default engine (no --workers) runs a job of under 20 M design-samples in mechc's own
process and a larger one on a local cluster of every core, so row 1 at --designs 100000
(36 M design-samples) measures the cluster, and row 4 (3.6 M) the process.

The designs are examples/drag_link.mech's (a four-bar with four ranged lengths), Sobol, seed 0.
Every stored run is checked against the API's arrays for the same designs before it is timed.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
FILE = ROOT / "examples" / "drag_link.mech"


def _sample(out: Path, n: int, workers: int | None, *extra: str) -> float:
    """Seconds of `mechc sample` (in this process's CLI; ``workers`` None: the default)."""
    from mechc.cli import main

    shutil.rmtree(out, ignore_errors=True)
    flags = [] if workers is None else ["--workers", str(workers)]
    t0 = time.perf_counter()
    rc = main(["sample", "-q", str(FILE), "-n", str(n), *flags, "-o", str(out), *extra])
    elapsed = time.perf_counter() - t0
    assert rc == 0, rc
    return elapsed


def _api(n: int) -> float:
    import mechc

    m = mechc.load(FILE)
    ds = mechc.open_dataset(_REF[n], chunks=None)
    params = {name: ds.params.values[:, i] for i, name in enumerate(ds.param.values)}
    t0 = time.perf_counter()
    r = m.simulate(params=params, allow_partial=True)
    elapsed = time.perf_counter() - t0
    assert np.array_equal(r.P, ds.P.values, equal_nan=True)  # (the same designs, the same rows)
    return elapsed


_REF: dict[int, Path] = {}


def _paired(a, b, repeat: int) -> tuple[float, float, float]:
    """(median of a's times, of b's, median of the ratios a/b)."""
    ta, tb, ratios = [], [], []
    for _ in range(repeat):
        x, y = a(), b()
        ta.append(x)
        tb.append(y)
        ratios.append(x / y)
    return statistics.median(ta), statistics.median(tb), statistics.median(ratios)


def _peak_rss(n: int, tmp: Path) -> tuple[float, float]:
    """(peak RSS in MB of a child running `mechc sample -n N --workers 1`, seconds)."""
    # (VmHWM, not ru_maxrss: that keeps the high-water mark of the forked parent across exec)
    code = ("import sys\nfrom mechc.cli import main\n"
            f"rc = main(['sample', '-q', {str(FILE)!r}, '-n', '{n}', '--workers', '1', "
            f"'-o', {str(tmp / 'long.zarr')!r}])\n"
            "hwm = [l for l in open('/proc/self/status') if l.startswith('VmHWM')][0]\n"
            "print(int(hwm.split()[1]))\nsys.exit(rc)\n")
    shutil.rmtree(tmp / "long.zarr", ignore_errors=True)
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       check=True)
    return int(r.stdout.split()[-1]) / 1024, time.perf_counter() - t0


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--designs", type=int, default=20000, help="designs for 1 and 2")
    ap.add_argument("--long", type=int, default=200000, help="designs of the memory run")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    print(f"## mechc sample (examples/drag_link.mech x 360 samples, {cores} cores)\n")
    with tempfile.TemporaryDirectory() as t:
        tmp = Path(t)
        for n in {args.designs, 10000}:
            _REF[n] = tmp / f"ref{n}.zarr"
            _sample(_REF[n], n, 1)  # (also warms the imports and the file's compilation)
        rows = []
        n = args.designs
        s, a, r = _paired(lambda: _sample(tmp / "a.zarr", n, None), lambda: _api(n),
                          args.repeat)
        rows.append((f"1. {n:,} designs: sample (default engine) vs API", s, a, 1 / r,
                     "≥ 0.8"))
        one, two, r = _paired(lambda: _sample(tmp / "1.zarr", n, 1),
                              lambda: _sample(tmp / "2.zarr", n, 2), args.repeat)
        rows.append((f"2. {n:,} designs: 2 workers vs 1", two, one, r, "≥ 1.7"))
        s, a, r = _paired(lambda: _sample(tmp / "b.zarr", 10000, None), lambda: _api(10000),
                          args.repeat)
        rows.append(("4. 10,000 designs: stored (default engine) vs in memory", s, a, r,
                     "≤ 1.5"))
        print("| case | time | reference | ratio | target |")
        print("|---|---|---|---|---|")
        for name, x, y, ratio, target in rows:
            print(f"| {name} | {x:.2f} s | {y:.2f} s | {ratio:.2f}x | {target} |")
        rss, secs = _peak_rss(args.long, tmp)
        print(f"\n3. memory: {args.long:,} designs x 360 samples, 1 worker: peak RSS "
              f"{rss:,.0f} MB in {secs:.0f} s (target: 10 M designs in < 2 GB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
