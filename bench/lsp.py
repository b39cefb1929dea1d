"""Latency of `mechc lsp` over stdio, as an editor sees it: diagnostics after a change of a
200-line file (target: 100 ms), hover and completion (target: 30 ms each).

The server runs in a subprocess driven by pygls's client (tests/lsp_client.py), with its
default debounce (30 ms, counted in the latency) unless ``--debounce MS``. Each round times
one change (a link length edited, alternately), one hover on a point and one completion in
a link list; in the same round, the compiler alone compiles the same text in this process
(``compile_text``), and the table gives the medians of the latencies and of their ratio to
that compile, which depends less on the machine. Run from a source checkout:

    python3 bench/lsp.py [--rounds N] [--lines N] [--debounce MS]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))
sys.path.insert(0, str(REPO / "bench"))

from run import chain_source  # noqa: E402  (bench/run.py's chain: 4 lines per dyad)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--lines", type=int, default=200)
    ap.add_argument("--debounce", type=float, default=None,
                    help="the server's debounce in ms (default: its own)")
    args = ap.parse_args()
    from lsp_client import Server, position

    from mechc.compiler import compile_text

    text = chain_source(max(2, (args.lines - 6) // 4 + 1))
    mid = (text.count("\n") // 8) * 4  # a dyad in the middle
    hover_at = position(text, f"joint  J{mid // 4}", 1, 7)
    list_at = position(text, f"link c{mid // 4} = [", 1, len(f"link c{mid // 4} = ["))
    variants = [text, text.replace("circle(J1, 70)", "circle(J1, 71)")]
    with tempfile.TemporaryDirectory() as folder:
        root = Path(folder)
        uri = (root / "chain.mech").as_uri()
        server = Server(root, debounce_ms=args.debounce)
        try:
            server.open(uri, text)
            server.wait_for(uri, timeout=60)
            for i in range(3):  # warm up: the parser, the numpy kernels
                server.change(uri, variants[i % 2])
                server.wait_for(uri)
                server.hover(uri, *hover_at)
                server.completion(uri, *list_at)
            diag, hov, comp, ratios = [], [], [], []
            for r in range(args.rounds):
                t0 = time.perf_counter()
                compile_text(variants[r % 2], "chain.mech")
                base = time.perf_counter() - t0
                server.change(uri, variants[(r + 1) % 2])
                sent = time.perf_counter()
                server.wait_for(uri)
                got = server.stamps[uri] - sent
                t0 = time.perf_counter()
                h = server.hover(uri, *hover_at)
                hov.append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                items = server.completion(uri, *list_at)
                comp.append(time.perf_counter() - t0)
                assert h is not None and items, "hover and completion answer"
                diag.append(got)
                ratios.append(got / base)
        finally:
            server.stop()
    ms = lambda xs: f"{1000 * statistics.median(xs):.1f} ms"  # noqa: E731
    print(f"`mechc lsp` over stdio, a {text.count(chr(10))}-line file, "
          f"{args.rounds} rounds (medians)\n")
    print("| measure | latency | target |\n| --- | --- | --- |")
    print(f"| diagnostics after a change | {ms(diag)} | 100 ms |")
    print(f"| hover on a point | {ms(hov)} | 30 ms |")
    print(f"| completion in a link list | {ms(comp)} | 30 ms |")
    print(f"\ndiagnostics latency / compile_text of the same text in-process: "
          f"{statistics.median(ratios):.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
