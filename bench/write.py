"""Writing results: `mechc run` and `Result.save` against numpy writing the same arrays.

    python3 bench/write.py              # 3 M samples, 5 rounds per figure
    python3 bench/write.py 1000000 9    # samples, rounds

Two references, both in this process, to a file beside mechc's:

- **plain**: ``np.savez(f, P=P, valid=valid, Phi=Phi)`` of the result's own arrays, what one
  writes by hand;
- **careful**: the same ``np.savez`` to a temporary file beside the target, flushed, fsynced
  and renamed into place (and the folder fsynced): what a careful engineer writes so that no
  crash, of the program or of the machine, leaves a partial file under the name.

Each figure is the median of the per-round ratios, with the smallest and largest ratio as the
spread: each round runs mechc's side and both references, in an order that rotates from round
to round, so that a burst of load from elsewhere hits every side about equally.

Rows (each against both references):
  run end to end   `mechc run examples/fourbar.mech --steps N -q` as a subprocess (Python's
                   start, compiling, simulating and writing), its bytecode cached as an
                   installed package's is (PYTHONPYCACHEPREFIX; one warm-up run first)
  save, write only ``Result.save`` (the whole result file: P, Phi, valid, the structure
                   matrices, the names, the metadata; atomic, see docs/results.md)
and, against the plain reference only:
  save compressed  ``Result.save(compress=True)`` (one round: deflate is slow) and the size
                   against the uncompressed file
  savez_compressed what mechc used to write, ``np.savez_compressed`` of the whole file
  save_csv         ``Result.save_csv`` against the csv-module writer mechc used before, on the
                   first 200 000 samples (the old one takes minutes on 3 M); and the time for all
"""

from __future__ import annotations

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

FOURBAR = ROOT / "examples" / "fourbar.mech"


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def _rounds(fns, n: int) -> list[tuple[float, ...]]:
    """``n`` rounds of every function in ``fns``, in an order rotated each round: the times,
    in the order of ``fns``."""
    out = []
    for i in range(n):
        times = [0.0] * len(fns)
        for k in range(len(fns)):
            j = (k + i) % len(fns)
            times[j] = _timed(fns[j])
        out.append(tuple(times))
    return out


def _pairs(a, b, n: int) -> list[tuple[float, float]]:
    return [(ta, tb) for ta, tb in _rounds([a, b], n)]


def _against(label: str, got: list[tuple[float, ...]], names: list[str]) -> list[str]:
    """One row per reference: mechc's times (the first of each round) against each."""
    return [_row(label if k == 0 else "", [(r[0], r[k + 1]) for r in got], f"vs {name}")
            for k, name in enumerate(names)]


def _row(label: str, got: list[tuple[float, float]], note: str = "") -> str:
    ratios = [a / b for a, b in got]
    ma = statistics.median(a for a, _ in got)
    mb = statistics.median(b for _, b in got)
    spread = f"{min(ratios):.2f} .. {max(ratios):.2f}" if len(ratios) > 1 else "one pair"
    return (f"{label:<18} {ma:8.2f} s {mb:8.2f} s {statistics.median(ratios):7.2f}  "
            f"({spread}) {note}")


def _careful_savez(path: Path, **arrays) -> None:
    """np.savez to a temporary file beside ``path``, fsynced, renamed into place, the folder
    fsynced: the careful engineer's reference."""
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as f:
        np.savez(f, **arrays)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _subprocess_env(pycache: str) -> dict[str, str]:
    """This environment with bytecode cached in ``pycache``, as an installed package has its
    .pyc files (with PYTHONDONTWRITEBYTECODE every run would compile mechc from source: 0.3 s
    of Python's compiler, not mechc's work)."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONDONTWRITEBYTECODE", "PYTHONPYCACHEPREFIX")}
    env["PYTHONPYCACHEPREFIX"] = pycache
    return env


def _old_csv(res, path: Path, samples: int) -> None:
    """The csv-module writer of mechc 0.1 (one writerow per (time, point))."""
    import csv

    with open(path, "w", encoding="utf-8", newline="") as text:
        w = csv.writer(text)
        w.writerow(["time", "point", "x", "y"])
        for s, t in enumerate(res.times[:samples]):
            for i, name in enumerate(res.point_names):
                x, y = res.P[s, i]
                w.writerow([f"{t:.9g}", name, f"{x:.12g}", f"{y:.12g}"])


def main(argv: list[str]) -> int:
    import mechc

    samples = int(argv[0]) if argv else 3_000_000
    n = int(argv[1]) if len(argv) > 1 else 5
    res = mechc.load(FOURBAR).simulate(steps=samples)
    P, valid, Phi = res.P, res.valid, res.Phi
    script = Path(sys.executable).parent / "mechc"
    mechc_cmd = ([sys.executable, str(script)] if script.is_file() else
                 [sys.executable, "-m", "mechc"])
    lines = [f"writing {samples:,} four-bar samples ({P.nbytes / 1e6:.0f} MB of P), "
             f"{n} rounds; median mechc, median reference, median ratio (min .. max)"]
    with tempfile.TemporaryDirectory(prefix="mechc-bench-write-") as tmp:
        ref = Path(tmp) / "reference.npz"
        careful = Path(tmp) / "careful.npz"
        out = Path(tmp) / "mechc.npz"
        env = _subprocess_env(str(Path(tmp) / "pycache"))

        def reference() -> None:
            with open(ref, "wb") as f:
                np.savez(f, P=P, valid=valid, Phi=Phi)

        def reference_careful() -> None:
            _careful_savez(careful, P=P, valid=valid, Phi=Phi)

        def run() -> None:
            subprocess.run([*mechc_cmd, "run", str(FOURBAR), "--steps", str(samples), "-q",
                            "-o", str(out)], check=True, cwd=tmp, env=env)

        run()  # (the warm-up: bytecode, caches)
        names = ["plain np.savez", "careful (temp + fsync + rename)"]
        lines += _against("run end to end", _rounds([run, reference, reference_careful], n),
                          names)
        lines += _against("save, write only",
                          _rounds([lambda: res.save(out), reference, reference_careful], n),
                          names)
        plain = out.stat().st_size
        packed = Path(tmp) / "packed.npz"
        got = _pairs(lambda: res.save(packed, compress=True), reference, 1)
        lines.append(_row("save compressed", got,
                          f"size {packed.stat().st_size / plain:.2f} of uncompressed"))
        arrays = res.arrays()
        got = _pairs(lambda: np.savez_compressed(packed, **arrays), reference, 1)
        lines.append(_row("savez_compressed", got, "(what mechc wrote before)"))
        first = min(samples, 200_000)
        part = type(res)(P[:first], Phi[:, :first], valid[:first], res.point_names,
                         res.drive_names, res.wheel_angles[:first], res.wheel_names,
                         res.structure, res.metadata)
        csv_new, csv_old = Path(tmp) / "new.csv", Path(tmp) / "old.csv"
        got = _pairs(lambda: part.save_csv(csv_new), lambda: _old_csv(res, csv_old, first), 1)
        same = csv_new.read_bytes() == csv_old.read_bytes()
        lines.append(_row("save_csv", got, f"(vs the old writer, {first:,} samples; "
                                           f"{'same bytes' if same else 'BYTES DIFFER'})"))
        t = _timed(lambda: res.save_csv(csv_new))
        lines.append(f"{'save_csv, all':<18} {t:8.2f} s   ({csv_new.stat().st_size / 1e6:.0f} MB)")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
