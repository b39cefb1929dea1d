"""Benchmarks: each figure is a ratio against a reference run in the same process.

    python3 bench/run.py            # all sections
    python3 bench/run.py rigidity   # one section

Sections:
  rigidity  lowering + the pebble game on chains of N bodies, against the rank of the numeric
            rigidity matrix at a random pose (numpy SVD: the "just compute it" reference)
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # noqa: E402  (a source checkout)


def _best(fn, repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def chain_source(n: int) -> str:
    """A crank followed by n-1 dyads: each new joint hangs from the last one and a ground pivot."""
    lines = ["mechanism chain {", "    ground O0 = (0, 0)", "    joint  J0 = (0, 20)",
             "    link l0 = [O0, J0]"]
    for i in range(1, n):
        lines += [f"    ground O{i} = (J{i - 1}.x + 40, 0)",
                  f"    joint  J{i} = intersect(circle(J{i - 1}, 70), circle(O{i}, 50), left)",
                  f"    link c{i} = [J{i - 1}, J{i}]", f"    link r{i} = [O{i}, J{i}]"]
    lines += ["    drive m rotary at O0 from ground to J0 { speed 60 rpm }", "}"]
    return "\n".join(lines) + "\n"


def numeric_rank_dof(graph) -> int:
    """DOF from the rank of the rigidity matrix at a random pose (generic with probability 1)."""
    import numpy as np

    rng = np.random.default_rng(0)
    n = len(graph.vertices)
    pos = rng.standard_normal((n, 2))
    rows = np.zeros((len(graph.edges), 2 * n))
    for k, e in enumerate(graph.edges):
        d = pos[e.u] - pos[e.v]
        rows[k, 2 * e.u:2 * e.u + 2] = d
        rows[k, 2 * e.v:2 * e.v + 2] = -d
    sv = np.linalg.svd(rows, compute_uv=False)
    return 2 * n - int((sv > 1e-9 * sv.max()).sum()) - 3


def bench_rigidity() -> list[tuple]:
    from mechc.compiler import compile_text
    from mechc.compiler.diagnostics import Diagnostics
    from mechc.compiler.lower import lower
    from mechc.compiler.rigidity import analyze_rigidity

    rows = []
    for n in (10, 100, 300, 1000):
        model = compile_text(chain_source(n)).models[0]

        def ours():
            g = lower(model)
            return analyze_rigidity(model, g, Diagnostics())

        graph = lower(model)
        t_ours = _best(ours)
        t_ref = _best(lambda: numeric_rank_dof(graph), repeat=1 if n >= 300 else 3)
        # with its drive nothing may be left to move; the numeric rank loses this on long
        # chains (tiny singular values), which is why the combinatorial count is used
        assert ours().dof == 0, n
        agrees = "yes" if numeric_rank_dof(graph) == 0 else "no (ill-conditioned)"
        rows.append((f"chain of {n} bodies", f"{t_ours * 1e3:.1f} ms",
                     f"{t_ref * 1e3:.1f} ms", f"{t_ref / t_ours:.1f}x", agrees))
    return rows


SECTIONS = {"rigidity": ("lowering + rigidity analysis vs numeric rank (SVD)", bench_rigidity)}


def main(argv: list[str]) -> int:
    wanted = argv or list(SECTIONS)
    for key in wanted:
        title, fn = SECTIONS[key]
        rows = fn()
        print(f"\n## {key}: {title}\n")
        head = ("case", "mechc", "reference", "speed-up", "reference agrees")
        widths = [max(len(str(r[i])) for r in rows + [head]) for i in range(len(head))]
        print("| " + " | ".join(h.ljust(w) for h, w in zip(head, widths)) + " |")
        print("|" + "|".join("-" * (w + 2) for w in widths) + "|")
        for r in rows:
            print("| " + " | ".join(str(c).ljust(w) for c, w in zip(r, widths)) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
