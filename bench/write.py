"""Writing results: `mechc run` and `Result.save` against numpy writing the same arrays.

    python3 bench/write.py              # 3 M samples, 5 pairs per figure
    python3 bench/write.py 1000000 9    # samples, pairs

The reference is what a careful engineer writes by hand: ``np.savez(f, P=P, valid=valid,
Phi=Phi)`` of the result's own arrays, in this process, to a file beside mechc's. Each figure
is the median of paired ratios (mechc, then the reference, then the other way round, ...), with
the smallest and largest ratio as the spread: the machine may be shared, and a pair sees about
the same load on both sides.

Rows:
  run end to end   `mechc run examples/fourbar.mech --steps N -q` as a subprocess (Python's
                   start, compiling, simulating and writing) against the reference's write
  save, write only ``Result.save`` (the whole result file: P, Phi, valid, the structure
                   matrices, the names, the metadata; atomic and fsynced) against the reference
  save compressed  ``Result.save(compress=True)`` (one pair: deflate is slow) and the size
                   against the uncompressed file
  savez_compressed what mechc used to write, ``np.savez_compressed`` of the whole file (one
                   pair), against the reference
  save_csv         ``Result.save_csv`` against the csv-module writer mechc used before, on the
                   first 200 000 samples (the old one takes minutes on 3 M); and the time for all
"""

from __future__ import annotations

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


def _pairs(a, b, n: int) -> list[tuple[float, float]]:
    out = []
    for i in range(n):
        if i % 2:
            tb = _timed(b)
            ta = _timed(a)
        else:
            ta = _timed(a)
            tb = _timed(b)
        out.append((ta, tb))
    return out


def _row(label: str, got: list[tuple[float, float]], note: str = "") -> str:
    ratios = [a / b for a, b in got]
    ma = statistics.median(a for a, _ in got)
    mb = statistics.median(b for _, b in got)
    spread = f"{min(ratios):.2f} .. {max(ratios):.2f}" if len(ratios) > 1 else "one pair"
    return (f"{label:<18} {ma:8.2f} s {mb:8.2f} s {statistics.median(ratios):7.2f}  "
            f"({spread}) {note}")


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
             f"{n} pairs; median mechc, median reference, median ratio (min .. max)"]
    with tempfile.TemporaryDirectory(prefix="mechc-bench-write-") as tmp:
        ref = Path(tmp) / "reference.npz"
        out = Path(tmp) / "mechc.npz"

        def reference() -> None:
            with open(ref, "wb") as f:
                np.savez(f, P=P, valid=valid, Phi=Phi)

        def run() -> None:
            subprocess.run([*mechc_cmd, "run", str(FOURBAR), "--steps", str(samples), "-q",
                            "-o", str(out)], check=True, cwd=tmp)

        lines.append(_row("run end to end", _pairs(run, reference, n)))
        lines.append(_row("save, write only", _pairs(lambda: res.save(out), reference, n)))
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
