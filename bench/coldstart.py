"""Cold start: `mechc check examples/fourbar.mech` against `python -c "import numpy"`.

    python3 bench/coldstart.py            # 21 pairs
    python3 bench/coldstart.py 41         # more pairs on a noisy machine
    python3 bench/coldstart.py parts 9    # where the time goes: the minimum of 9 runs

Each pair runs the two commands as fresh subprocesses, one right after the other, in
alternating order (A B, B A, A B, ...), so that a burst of load from elsewhere hits both sides
of a pair about equally. The figure is the median of the per-pair ratios, with the quartiles of
the ratios as the spread; the wall times of each side are printed too. Both commands run with
the same interpreter (this one) and the same environment, from the repository's root, with
their bytecode cached in a temporary folder (PYTHONPYCACHEPREFIX; PYTHONDONTWRITEBYTECODE is
dropped: an installed package has its .pyc files); the first run of each is a warm-up (it
writes the bytecode and mechc's parser cache, and fills the file cache) and is not counted.

The target (issue 13) is a median ratio of at most 1.6.

``parts`` times the pieces inside one process instead (numpy's import, the generated parser's
module, the CLI's modules, then `check` itself, and within it the creation of dataclasses, the
loading of the parser and its first parse, where the lexers' scanners are made), and prints
the minimum over the runs of each piece. To compare two
checkouts, run it from each (``PYTHONPATH=/path/to/other python3 bench/coldstart.py parts``
times the other one with the same interpreter).
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_SCRIPT = Path(sys.executable).parent / "mechc"  # the console script, as a user runs it
MECHC = ([sys.executable, str(_SCRIPT)] if _SCRIPT.is_file() else
         [sys.executable, "-c", "import sys; from mechc.cli import main; sys.exit(main())"]) \
    + ["check", "examples/fourbar.mech"]
NUMPY = [sys.executable, "-c", "import numpy"]


def _env(pycache: str | None) -> dict[str, str]:
    """This environment, with compiled bytecode kept in ``pycache`` (a user's installed
    package has its .pyc files; PYTHONDONTWRITEBYTECODE would compile every module of mechc
    from source on every run and measure the compiler of Python, not mechc)."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONDONTWRITEBYTECODE", "PYTHONPYCACHEPREFIX")}
    if pycache is not None:
        env["PYTHONPYCACHEPREFIX"] = pycache
    return env


ENV = _env(None)


def _wall(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                          env=ENV)
    t = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{proc.stderr.decode()}")
    return t


def pairs(n: int, a: list[str] = MECHC, b: list[str] = NUMPY) -> list[tuple[float, float]]:
    """``n`` paired wall times (a, b), in alternating order, after one warm-up of each."""
    _wall(a)
    _wall(b)
    out = []
    for i in range(n):
        if i % 2:
            tb, ta = _wall(b), _wall(a)
        else:
            ta, tb = _wall(a), _wall(b)
        out.append((ta, tb))
    return out


_PARTS = r"""
import contextlib, functools, io, json, time
T = time.perf_counter
r = {}
t = T(); import numpy; r["numpy"] = T() - t
t = T(); import mechc.compiler.generated_parser; r["parser module"] = T() - t
import dataclasses
made = [0.0]
process = dataclasses._process_class
def timed(*a, **k):
    s = T(); x = process(*a, **k); made[0] += T() - s; return x
dataclasses._process_class = timed
t = T(); import mechc.cli; r["cli modules"] = T() - t
import mechc.compiler.lexer as lexer, mechc.compiler.parse as parse
build = lexer.parser.__wrapped__
def parser():
    s = T(); x = build(); r["of which: loading the parser"] = T() - s
    lark = x[0]; first = lark.parse
    def parse_once(text):
        s = T(); got = first(text); r["of which: the first parse"] = T() - s
        lark.parse = first; return got
    lark.parse = parse_once
    return x
lexer.parser = parse.parser = functools.lru_cache(maxsize=1)(parser)
t = T()
with contextlib.redirect_stdout(io.StringIO()):
    mechc.cli.main(["check", "examples/fourbar.mech"])
r["check itself"] = T() - t
r["of which: dataclasses"] = made[0]
print(json.dumps(r))
"""


def parts(n: int) -> int:
    """The minimum over ``n`` runs of each piece of a cold `mechc check`, in ms."""
    import json

    with tempfile.TemporaryDirectory(prefix="mechc-bench-pyc-") as pycache:
        env = _env(pycache)
        runs = []
        for _ in range(n + 1):  # (the first fills the bytecode and the caches)
            proc = subprocess.run([sys.executable, "-c", _PARTS], cwd=ROOT, env=env,
                                  capture_output=True, text=True)
            if proc.returncode != 0:
                raise SystemExit(proc.stderr)
            runs.append(json.loads(proc.stdout))
    runs = runs[1:]
    print(f"cold start by piece, minimum of {n} runs (ms)")
    order = ["numpy", "parser module", "cli modules", "check itself", "of which: dataclasses",
             "of which: loading the parser", "of which: the first parse"]
    for key in order:
        print(f"  {key:<32} {min(r[key] for r in runs) * 1e3:7.1f}")
    return 0


def quartiles(xs: list[float]) -> tuple[float, float, float]:
    q = statistics.quantiles(xs, n=4) if len(xs) > 1 else [xs[0]] * 3
    return q[0], statistics.median(xs), q[2]


def main(argv: list[str]) -> int:
    global ENV
    if argv and argv[0] == "parts":
        return parts(int(argv[1]) if len(argv) > 1 else 9)
    n = int(argv[0]) if argv else 21
    with tempfile.TemporaryDirectory(prefix="mechc-bench-pyc-") as pycache:
        ENV = _env(pycache)
        got = pairs(n)
    ratios = [a / b for a, b in got]
    lo, med, hi = quartiles(ratios)
    ma = statistics.median(a for a, _ in got)
    mb = statistics.median(b for _, b in got)
    print(f"cold start, {n} pairs (python {sys.version.split()[0]}, {os.cpu_count()} cores)")
    print(f"  mechc check examples/fourbar.mech   median {ma * 1e3:7.1f} ms")
    print(f"  python -c 'import numpy'            median {mb * 1e3:7.1f} ms")
    print(f"  ratio (median of pairs)             {med:.2f}  (quartiles {lo:.2f} .. {hi:.2f},"
          f" min {min(ratios):.2f}, max {max(ratios):.2f})")
    print(f"  target <= 1.6: {'met' if med <= 1.6 else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
