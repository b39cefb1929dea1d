"""`mechc run`: simulate a mechanism's schedule and write the result file (.npz, or with
--format csv, or `-o` ending in .csv, the tidy CSV instead), then print a short table of what
was run. It owns the command's options, its output checks (the format and the output's name
agree) and the table; compiling, planning and simulating are
``common.run_setup`` and ``common.simulate_or_report``, shared with `mechc animate`, and the file
is written by the runtime's ``Result``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .common import (
    EXIT_ERRORS,
    EXIT_OK,
    LazyProgress,
    add_color_option,
    add_mechanism_option,
    add_param_option,
    add_root_option,
    add_sampling_options,
    output_path,
    report_output_error,
    run_setup,
    sampling_usage,
    simulate_or_report,
    usage,
    use_color,
)

if TYPE_CHECKING:
    from ..compiler import Model, Plan
    from ..runtime.result import Result

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "run", help="simulate a mechanism and write its positions",
        description="Simulate the mechanism's schedule and write the result file (.npz: P, "
                    "Phi, valid, the structure matrices; see docs/results.md).",
        epilog="examples:\n  mechc run examples/fourbar.mech -o fourbar.npz\n"
               "  mechc run examples/jansen_leg.mech --steps 3600 --duration 2 -o leg.npz\n"
               "  mechc run examples/fourbar.mech --format csv        fourbar.csv, here\n"
               "  mechc run examples/fourbar.mech --derivatives       with V, A, Omega, Alpha\n"
               "  mechc run examples/slider_crank.mech --param l=23mm --allow-partial "
               "-o partial.npz\n"
               "  mechc run - -o out.npz < examples/fourbar.mech       from standard input\n"
               "\nexit status: 0 written, 1 errors reported (nothing written), 2 bad usage\n",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("file", metavar="FILE",
                   help="a `.mech` file (`-`: standard input, called `<stdin>`; then -o is "
                        "needed)")
    p.add_argument("-o", "--output", metavar="OUT",
                   help="the result file, .npz or .csv (default: the file's name with the "
                        "format's suffix, here)")
    add_sampling_options(p)
    p.add_argument("--allow-partial", action="store_true",
                   help="write samples that cannot be assembled as NaN with valid false, "
                        "instead of stopping")
    add_mechanism_option(p)
    add_param_option(p)
    p.add_argument("--format", choices=("npz", "csv"), default=None,
                   help="npz: every array (docs/results.md); csv: a tidy CSV (time, point, x, "
                        "y) instead (default: from the suffix of -o, else npz)")
    p.add_argument("--derivatives", action="store_true",
                   help="also write the velocities and accelerations: V, A of every point, "
                        "Omega, Alpha of every body, body_names (exact, through the plan; "
                        "docs/results.md)")
    p.add_argument("--compress", action="store_true",
                   help="deflate the .npz (about half the size, many times slower to write)")
    add_color_option(p)
    add_root_option(p)
    p.add_argument("-q", "--quiet", action="store_true", help="print only diagnostics")
    return p


def run(args: argparse.Namespace) -> int:
    import time as _time

    bad = sampling_usage(args)
    if bad is not None:
        return bad
    got_out = _output(args)
    if isinstance(got_out, int):
        return got_out
    out, form = got_out
    if args.compress and form == "csv":
        return usage("--compress deflates an .npz; a CSV is plain text: leave --compress out, "
                     "or write an .npz")
    if args.derivatives and form == "csv":
        return usage("--derivatives adds arrays to the .npz; the CSV holds positions only: "
                     "write an .npz, or leave --derivatives out")
    got = run_setup(args, out)
    if isinstance(got, int):
        return got
    result, model, plan, steps, duration = got
    t0 = _time.perf_counter()
    res = simulate_or_report(args, result, model, plan, steps, duration,
                             "--allow-partial writes the file with NaN there")
    if res is None:
        return EXIT_ERRORS
    elapsed = _time.perf_counter() - t0
    from ..runtime.files import OutputError

    try:
        if form == "csv":
            writes = [(out, _save(args, out, lambda p: res.save_csv(out, progress=p)))]
        else:
            writes = [(out, _save(args, out,
                                  lambda p: res.save(out, args.compress, progress=p)))]
    except OutputError as exc:
        return report_output_error(exc, use_color(args.color, sys.stderr))
    if not args.quiet:
        _run_table(model, plan, res, elapsed, writes)
    return EXIT_OK


def _output(args: argparse.Namespace) -> tuple[Path, str] | int:
    """The file to write and its format ("npz" or "csv"): --format, else -o's suffix; the
    default name is the file's with the format's suffix, in the current folder. A usage error
    (its exit code) when they disagree, or when there is no name to take (standard input)."""
    suffixes = {".npz": "npz", ".csv": "csv"}
    if args.output is None and args.file != "-":
        form = args.format or "npz"
        return Path(Path(args.file).stem + "." + form), form
    out = output_path(args, "", "(.npz or .csv) to name the result file")
    if isinstance(out, int):
        return out
    implied = suffixes.get(out.suffix.lower())
    if implied is None:
        return usage(f"`{out}` must end in .npz or .csv")
    if args.format is not None and args.format != implied:
        return usage(f"--format {args.format} does not write `{out}`, a .{implied} name: "
                     f"name a .{args.format} file, or leave --format out")
    return out, implied


def _save(args: argparse.Namespace, path: Path, save: Any) -> float:
    """Run ``save(progress)``, with a progress bar on stderr (a terminal, not -q) if it takes
    more than a second; return the seconds it took."""
    import time as _time

    bar = LazyProgress(f"writing `{path}`", enabled=sys.stderr.isatty() and not args.quiet)
    t0 = _time.perf_counter()
    try:
        # (the data's bytes fill 95 %: flushing to the disk, fsync, comes after them)
        save(lambda done, total: bar.update(0.95 * done / total if total else 0.95))
    finally:  # (an interrupt or an error takes the bar away too)
        bar.close()
    return _time.perf_counter() - t0


def _size(path: Path) -> str:
    try:
        size = path.stat().st_size
    except OSError:
        return "?"
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if size >= scale:
            return f"{size / scale:.1f} {unit}"
    return f"{size} B"


def _seconds(s: float) -> str:
    return f"{s * 1e3:.0f} ms" if s < 1 else f"{s:.1f} s"


def _run_table(model: Model, plan: Plan, res: Result, elapsed: float,
               writes: list[tuple[Path, float]]) -> None:
    from rich.console import Console
    from rich.table import Table

    from ..compiler.steps import StepKind

    numeric = [s for s in plan.steps if s.kind is StepKind.NUMERIC]
    table = Table(title=f"`{model.name}` simulated", show_header=False, box=None)
    table.add_column(justify="right", style="bold")
    table.add_column()
    s = res.P.shape[0]
    valid = int(res.valid.sum())
    span = res.times[-1] + (res.times[1] - res.times[0] if s > 1 else 0)
    table.add_row("samples", f"{s} over {span:g} s ({valid} assembled)")
    table.add_row("points", str(res.P.shape[1]) + (
        " (with velocities and accelerations)" if res.V is not None else ""))
    table.add_row("plan", f"{len(plan.steps)} steps, {len(plan.steps) - len(numeric)} closed "
                  f"form" + (f", {len(numeric)} numeric" if numeric else ""))
    rate = s / elapsed if elapsed > 0 else float("inf")
    wrote = sum(seconds for _, seconds in writes)
    sizes = " + ".join(_size(path) for path, _ in writes)
    table.add_row("time", f"{elapsed * 1e3:.1f} ms ({rate:,.0f} samples/s)")
    table.add_row("write", f"{_seconds(wrote)} ({sizes})")
    table.add_row("written", ", ".join(str(path) for path, _ in writes))
    Console(highlight=False).print(table)
