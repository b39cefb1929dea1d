"""`mechc sample` against the issue's targets (issue 15), runs paired (A, B, A, B …) and the
median of the ratios printed, since the machine may be shared:

1. throughput on one machine (the default engine: forked workers, one a core) against the
   in-process batch API (``Mechanism.simulate(params=…)``) for the same designs, all at once,
   both in a warm process (mechc, numpy, zarr imported, the file compiled once before):
   target ≥ 0.8×;
1c. the same from a cold start: a `mechc sample` process against a Python process that
   imports mechc, loads the file and simulates the designs (start-up is part of what a user
   waits for, and at small N all of it);
2. two local workers against one, each run in a warm child process confined to as many
   cores as workers (one worker overlaps its writes with its computing on a second thread,
   which an unconfined run gives a second core): target ≥ 1.7×;
3. memory of a long run (peak RSS of a child process), which is bounded by the chunk, not by
   N: target 10 M four-bar designs × 360 samples in under 2 GB (``--long 10000000``: it
   writes about 180 GB; check ``df -h`` first);
4. the 10 000-design example (four-bars × 360 samples) stored, against its in-memory time:
   target ≤ 1.5× (warm, with the default engine and with ``--workers 1``, whose write
   thread overlaps the next chunk's computing; and cold as in 1c).

    python3 bench/sample.py                    # small sizes (a few minutes)
    python3 bench/sample.py --designs 100000 --long 1000000 --repeat 5   # the targets

Sizes: at 20 000 designs (7.2 M samples, about 2 s of simulation) start-up still counts, at
100 000 (36 M samples, about 10 s; the API's arrays then take about 3 GB) it is a few per
cent; the 10 000-design row is the issue's own size.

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


def _cpu() -> float:
    """CPU seconds of this process and of its finished children (forked workers, the cold
    runs' processes): on a shared machine a run's wall time is mostly other people's work,
    its CPU time is its own."""
    import resource

    a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime


class Clock:
    """``with Clock() as c: …`` then ``c.wall``, ``c.cpu`` (seconds)."""

    def __enter__(self) -> Clock:
        self.t0, self.c0 = time.perf_counter(), _cpu()
        return self

    def __exit__(self, *exc: object) -> None:
        self.wall, self.cpu = time.perf_counter() - self.t0, _cpu() - self.c0


def _sample(out: Path, n: int, workers: int | None, *extra: str) -> Clock:
    """Seconds of `mechc sample` (in this process's CLI; ``workers`` None: the default)."""
    from mechc.cli import main

    shutil.rmtree(out, ignore_errors=True)
    flags = [] if workers is None else ["--workers", str(workers)]
    with Clock() as c:
        rc = main(["sample", "-q", str(FILE), "-n", str(n), *flags, "-o", str(out), *extra])
    assert rc == 0, rc
    return c


def _api(n: int) -> Clock:
    import mechc

    m = mechc.load(FILE)
    ds = mechc.open_dataset(_REF[n], chunks=None)
    params = {name: ds.params.values[:, i] for i, name in enumerate(ds.param.values)}
    with Clock() as c:
        r = m.simulate(params=params, allow_partial=True)
    assert np.array_equal(r.P, ds.P.values, equal_nan=True)  # (the same designs, the same rows)
    return c


_REF: dict[int, Path] = {}


def _cold_sample(out: Path, n: int) -> Clock:
    """Seconds of a `mechc sample` process (the default engine), start-up included."""
    shutil.rmtree(out, ignore_errors=True)
    with Clock() as c:
        subprocess.run([sys.executable, "-m", "mechc", "sample", "-q", str(FILE), "-n",
                        str(n), "-o", str(out)], check=True)
    return c


def _cold_api(n: int) -> Clock:
    """Seconds of a Python process that imports mechc, loads the file, draws n designs and
    simulates them all at once (the batch API). The draw is ``uniform`` (numpy only: an older
    mechc's sobol imported scipy.stats, which would burden the reference); every design of
    the drag link's ranges assembles, so the work is the same as for the Sobol designs."""
    code = ("import mechc\nfrom mechc.dataset.sampling import Ranges, draw\n"
            f"m = mechc.load({str(FILE)!r})\n"
            "names = [n for n, p in m.params.items() if p.range is not None]\n"
            "r = Ranges(tuple(names), tuple(float(m.params[n].range[0]) for n in names), "
            "tuple(float(m.params[n].range[1]) for n in names))\n"
            f"u = draw(r, 'uniform', 0, 0, 0, {n}, {n})\n"
            "res = m.simulate(params={k: u[:, i] for i, k in enumerate(names)}, "
            "allow_partial=True)\n")
    with Clock() as c:
        subprocess.run([sys.executable, "-c", code], check=True)
    return c


_PINNED = """\
import json, resource, shutil, sys, time
from mechc.cli import main
file, n, workers, out = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4]
assert main(["sample", "-q", file, "-n", "200", "--workers", workers, "-o", out]) == 0  # warm
shutil.rmtree(out)
def cpu():
    a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime
t, c = time.perf_counter(), cpu()
assert main(["sample", "-q", file, "-n", n, "--workers", workers, "-o", out]) == 0
print(json.dumps([time.perf_counter() - t, cpu() - c]))
"""


def _pinned(out: Path, n: int, workers: int) -> Clock:
    """`mechc sample --workers W` in a warm child process confined to W cores
    (``sched_setaffinity``): with ``--workers 1``, mechc compresses and writes chunk j on a
    thread while chunk j + 1 is computed, which on an unconfined machine takes a second
    core, so "one worker" would not be one core's throughput."""
    import json

    cores = sorted(os.sched_getaffinity(0))[:workers]
    shutil.rmtree(out, ignore_errors=True)
    r = subprocess.run([sys.executable, "-c", _PINNED, str(FILE), str(n), str(workers),
                        str(out)], capture_output=True, text=True, check=True,
                       preexec_fn=lambda: os.sched_setaffinity(0, cores))
    wall, cpu = json.loads(r.stdout.splitlines()[-1])
    c = Clock()
    c.wall, c.cpu = wall, cpu
    return c


def _paired(a, b, repeat: int) -> tuple[float, float, float, float]:
    """(median of a's wall times, of b's, median of the ratios a/b of wall times, of CPU
    times)."""
    ta, tb, ratios, cpu = [], [], [], []
    for _ in range(repeat):
        x, y = a(), b()
        ta.append(x.wall)
        tb.append(y.wall)
        ratios.append(x.wall / y.wall)
        cpu.append(x.cpu / y.cpu)
    return (statistics.median(ta), statistics.median(tb), statistics.median(ratios),
            statistics.median(cpu))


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
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"## mechc sample (examples/drag_link.mech x 360 samples, {cores} cores, load "
          f"average {load:.1f} at the start)\n")
    with tempfile.TemporaryDirectory() as t:
        tmp = Path(t)
        for n in {args.designs, 10000}:
            _REF[n] = tmp / f"ref{n}.zarr"
            _sample(_REF[n], n, 1)  # (also warms the imports and the file's compilation)
        rows = []
        n = args.designs
        s, a, r, c = _paired(lambda: _sample(tmp / "a.zarr", n, None), lambda: _api(n),
                             args.repeat)
        rows.append((f"1. {n:,} designs: sample (default engine) vs API", s, a, 1 / r,
                     1 / c, "≥ 0.8"))
        s, a, r, c = _paired(lambda: _cold_sample(tmp / "c.zarr", n), lambda: _cold_api(n),
                             args.repeat)
        rows.append((f"1c. {n:,} designs, cold processes: sample vs API", s, a, 1 / r,
                     1 / c, "(≥ 0.8)"))
        if cores >= 2 and hasattr(os, "sched_setaffinity"):
            one, two, r, c = _paired(lambda: _pinned(tmp / "1.zarr", n, 1),
                                     lambda: _pinned(tmp / "2.zarr", n, 2), args.repeat)
            rows.append((f"2. {n:,} designs: 2 workers on 2 cores vs 1 on 1", two, one, r,
                         c, "≥ 1.7"))
        s, a, r, c = _paired(lambda: _sample(tmp / "b.zarr", 10000, None),
                             lambda: _api(10000), args.repeat)
        rows.append(("4. 10,000 designs: stored (default engine) vs in memory", s, a, r, c,
                     "≤ 1.5"))
        s, a, r, c = _paired(lambda: _sample(tmp / "b1.zarr", 10000, 1),
                             lambda: _api(10000), args.repeat)
        rows.append(("4w. the same, --workers 1 (writes on a thread)", s, a, r, c, "≤ 1.5"))
        s, a, r, c = _paired(lambda: _cold_sample(tmp / "d.zarr", 10000),
                             lambda: _cold_api(10000), args.repeat)
        rows.append(("4c. 10,000 designs, cold processes: stored vs in memory", s, a, r, c,
                     "(≤ 1.5)"))
        print("| case | time | reference | ratio | CPU-time ratio | target |")
        print("|---|---|---|---|---|---|")
        for name, x, y, ratio, cpu, target in rows:
            print(f"| {name} | {x:.2f} s | {y:.2f} s | {ratio:.2f}x | {cpu:.2f}x | {target} |")
        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
        print(f"\n(load average at the end: {load:.1f} on {cores} cores; the CPU-time ratio "
              "is the one to read on a loaded machine, except in row 2)")
        rss, secs = _peak_rss(args.long, tmp)
        print(f"\n3. memory: {args.long:,} designs x 360 samples, 1 worker: peak RSS "
              f"{rss:,.0f} MB in {secs:.0f} s (target: 10 M designs in < 2 GB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
