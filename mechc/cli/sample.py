"""`mechc sample`: simulate N designs of a mechanism (or of several topologies) drawn from its
params' ranges and store them as a Zarr dataset (docs/datasets.md). It owns the command's
options, their checks, the diagnostics of the run (M0680–M0684) and the progress display; the
sampling plans, the store and the engine are ``mechc.dataset``.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path
from typing import Any

from .common import (
    EXIT_ERRORS,
    EXIT_INTERNAL,
    EXIT_OK,
    Number,
    add_color_option,
    add_mechanism_option,
    add_param_option,
    add_root_option,
    add_sampling_options,
    collect,
    import_roots,
    numbers_usage,
    report_output_error,
    sampling_usage,
    usage,
    use_color,
)

__all__ = ["add_parser", "run"]

_EPILOG = """\
examples:
  mechc sample examples/drag_link.mech -n 64 -o links.zarr
  mechc sample examples/drag_link.mech -n 32 --keep valid --method lhs --seed 7 -o ok.zarr
  mechc sample examples/drag_link.mech -n 64 --steps 90 --dtype float32 --workers 1 -o small.zarr

on a cluster (docs/datasets.md: `dask scheduler`, then `dask worker tcp://HOST:8786`):
  mechc sample FILE -n 1000000 --scheduler tcp://HOST:8786 -o /shared/big.zarr

The same command again completes what is missing (after an interruption) and changes nothing
that is there; another command on the same OUT is refused unless --force. Several files, or
a folder, give one dataset over several topologies (each design tagged with its own).

exit status: 0 written, 1 errors reported, 2 bad usage
"""


def add_parser(sub: Any) -> argparse.ArgumentParser:
    from ..dataset import KEEPS, METHODS

    p = sub.add_parser(
        "sample", help="simulate many designs drawn from the params' ranges into a dataset",
        description="Sample N designs of a mechanism from its params' `in LO .. HI` ranges, "
                    "simulate each and store them as a Zarr dataset (P, valid, Phi, params, "
                    "measures M, structure, labels, constraint graphs; see docs/datasets.md).",
        epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("files", nargs="+", metavar="FILE",
                   help="a `.mech` file, or several, or folders (every `.mech` file below): "
                        "one topology each")
    p.add_argument("-n", metavar="N", required=True,
                   help="designs per topology (with --keep: designs that pass)")
    p.add_argument("-o", "--output", metavar="OUT", required=True,
                   help="the dataset: a folder ending in .zarr, or a URL zarr accepts "
                        "(s3://…)")
    p.add_argument("--method", choices=METHODS, default="sobol",
                   help="sobol (scrambled), lhs (scrambled, per chunk), uniform, or grid "
                        "(N = m^k) (default: %(default)s)")
    p.add_argument("--seed", metavar="S", default="0",
                   help="the seed of the draws (default: %(default)s): the same command gives "
                        "the same dataset, whatever the number of workers")
    add_sampling_options(p)
    add_mechanism_option(p)
    add_param_option(p)
    p.add_argument("--dtype", choices=("float64", "float32"), default="float64",
                   help="of the positions and drive values (float32: half the size; "
                        "default: %(default)s)")
    p.add_argument("--codec", choices=("lz4", "zstd", "none"), default="lz4",
                   help="the arrays' compression: Blosc lz4 (fast), zstd (about 1.6× smaller "
                        "for float64, several times slower) or none (default: %(default)s)")
    p.add_argument("--keep", choices=KEEPS, default="all",
                   help="which designs count: all, valid (assembled at every sample) or "
                        "partly (at some); sampling goes on until N pass (default: "
                        "%(default)s)")
    p.add_argument("--max-invalid-fraction", metavar="F",
                   help="keep only designs that fail at no more than this fraction of "
                        "samples (0 .. 1)")
    p.add_argument("--max-candidates", metavar="M",
                   help="with a filter: give up after M candidates per topology (default: "
                        "1000 × N)")
    p.add_argument("--chunk", metavar="C",
                   help="designs per chunk (default: about 48 MB of positions)")
    p.add_argument("--workers", metavar="W",
                   help="local worker processes (1: in this process; default: one a core, "
                        "forked from this one, or this process for a run of one chunk)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on an existing dask cluster (tcp://HOST:PORT) instead")
    p.add_argument("--force", action="store_true",
                   help="replace a dataset of another command at OUT")
    add_color_option(p)
    add_root_option(p)
    p.add_argument("-q", "--quiet", action="store_true", help="print only diagnostics")
    return p


def _numbers(args: argparse.Namespace) -> int | None:
    bad = sampling_usage(args)
    if bad is not None:
        return bad
    return numbers_usage(
        args,
        Number("-n", True, 1, 10**12),
        Number("--seed", True, 0, 2**63 - 1),
        Number("--chunk", True, 1, 10**9),
        Number("--workers", True, 1, 4096),
        Number("--max-invalid-fraction", False, 0, 1),
        Number("--max-candidates", True, 1, 10**15))


def run(args: argparse.Namespace) -> int:
    bad = _numbers(args)
    if bad is not None:
        return bad
    url = str(args.output)
    if "://" not in url and not url.rstrip("/").endswith(".zarr"):
        return usage(f"`{url}` must be a folder ending in .zarr (or a URL zarr accepts)")
    if "-" in args.files:
        return usage("`mechc sample` reads files, not standard input: name the `.mech` file")
    if args.workers is not None and args.scheduler is not None:
        return usage("--workers is for local processes; a --scheduler's cluster has its own "
                     "workers: give one of them")
    filtered = args.keep != "all" or args.max_invalid_fraction is not None
    if args.method == "grid" and filtered:
        return usage("--method grid has exactly N designs; --keep and --max-invalid-fraction "
                     "need a method that can draw more (sobol, lhs, uniform)")
    if args.max_candidates is not None and not filtered:
        return usage("--max-candidates limits a filtered run: give --keep valid or partly, "
                     "or --max-invalid-fraction")
    files, problems = collect(args.files)
    if problems:
        return usage(problems[0])
    got = _topologies(args, files)
    if isinstance(got, int):
        return got
    return _build(args, url, got)


def _diag(code: str, message: str, where: str, help: str, notes: tuple[str, ...] = ()):
    from ..compiler.diagnostics import Diagnostic
    from ..compiler.source import SourceMap, Span

    sources = SourceMap()
    sf = sources.add(where, "")
    return Diagnostic(code, message, Span(sf.id, 0, 0), notes=notes, help=help,
                      snippet=False), sources


def _print(args, diags, sources) -> None:
    from ..compiler.render import print_diagnostics

    print_diagnostics(diags, sources, sys.stderr, color=use_color(args.color, sys.stderr))


def _topologies(args: argparse.Namespace, files: list[Path]):
    """(the spec's topologies, mechanisms, ranges, steps, durations) or an exit code."""
    from ..api import Mechanism
    from ..compiler.diagnostics import Diagnostic
    from ..compiler.steps import PlanError
    from ..dataset.spec import Topology, compile_topology

    roots = tuple(str(r) for r in import_roots(args, [str(f) for f in files]))
    fixed = {s.split("=", 1)[0].strip() for s in args.param}
    out = []
    for f in files:
        result, analysis = compile_topology(str(f), tuple(args.param), args.mechanism, roots)
        _print(args, result.diagnostics.sorted(), result.sources)
        if result.diagnostics.has_errors:
            return EXIT_ERRORS
        if analysis is None:
            known = ", ".join(f"`{a.model.name}`" for a in result.analyses) or "none"
            print(f"mechc: error: no mechanism `{args.mechanism}` in `{f}` (it has {known})",
                  file=sys.stderr)
            return EXIT_ERRORS
        if analysis.mobility.block or analysis.is_part:
            print(f"mechc: error: `{analysis.model.name}` in `{f}` cannot run alone (a part or "
                  "a building block): sample the mechanism that uses it (--mechanism)",
                  file=sys.stderr)
            return EXIT_ERRORS
        mech = Mechanism(analysis.model, result)
        try:
            mech.plan  # noqa: B018  (planned here, before any worker starts)
        except PlanError as exc:
            print(f"mechc: internal error: the planner could not break `{mech.name}` into "
                  f"solving steps ({exc}): please report it", file=sys.stderr)
            return EXIT_INTERNAL
        ranged = [(n, p.range) for n, p in mech.params.items()
                  if p.range is not None and n not in fixed]
        if not ranged:
            m = analysis.model
            diag = Diagnostic(
                "M0682", f"`{m.name}` has no param to sample: none has an `in LO .. HI` range"
                + (" that --param leaves free" if fixed else ""), m.origin,
                label="every design would be the same",
                help="give the params to vary a range (`param r = 20 mm in 15 mm .. 25 mm`), "
                     "or use `mechc run` for one design")
            _print(args, [diag], result.sources)
            return EXIT_ERRORS
        ranges = (tuple(n for n, _ in ranged), tuple(float(r[0]) for _, r in ranged),
                  tuple(float(r[1]) for _, r in ranged))
        top = Topology(str(f), f.read_text(encoding="utf-8"), mech.name, tuple(args.param),
                       roots)
        out.append((top, mech, ranges, args.steps or mech.model.steps,
                    args.duration or mech.model.duration, result))
    steps = {s for _, _, _, s, _, _ in out}
    if len(steps) > 1:
        (a, ma, *_), (b, mb, _, sb, _, rb) = out[0], next(o for o in out if o[3] != out[0][3])
        diag = Diagnostic(
            "M0683", f"the files sample their motion at different numbers of steps: "
                     f"`{a.file}` {ma.model.steps}, `{b.file}` {sb}", mb.model.origin,
            label=f"samples {sb} steps",
            notes=("a dataset's arrays have one sample axis for every design",),
            help="give every file the same `simulate { steps }`, or pass --steps N")
        _print(args, [diag], rb.sources)
        return EXIT_ERRORS
    return out


def _build(args: argparse.Namespace, url: str, tops) -> int:
    from ..dataset.build import Hopeless, build
    from ..dataset.engine import EngineError, WorkerDied
    from ..dataset.sampling import SOBOL_BITS, SOBOL_MAX, default_chunk, grid_side
    from ..dataset.spec import SampleSpec
    from ..dataset.store import StoreProblem
    from ..errors import MechcError
    from ..runtime.files import OutputError

    n = args.n
    if args.method == "grid":
        for _top, mech, ranges, *_ in tops:
            k = len(ranges[0])
            if grid_side(n, k) is None:
                m = max(1, round(n ** (1 / k)))
                return usage(f"--method grid takes N = m^{k} for the {k} params of "
                             f"`{mech.name}`: -n {max(1, m - 1) ** k}, {m ** k} or "
                             f"{(m + 1) ** k}, not {n}")
    if args.method == "sobol" and n > SOBOL_MAX:
        return usage(f"--method sobol draws at most 2^{SOBOL_BITS} = {SOBOL_MAX:,} designs "
                     "a topology: ask for fewer, or use --method uniform or lhs")
    steps = tops[0][3]
    points = max(len(m.model.points) for _, m, *_ in tops)
    drives = max(len(m.model.drives) for _, m, *_ in tops)
    measures = len({x.name for _, m, *_ in tops for x in m.model.measures})
    chunk = args.chunk or default_chunk(
        steps * (points * 16 + (drives + 1) * 8 + measures * 8 + 1), n)
    filtered = args.keep != "all" or args.max_invalid_fraction is not None
    spec = SampleSpec(
        topologies=tuple(t for t, *_ in tops), n=n, method=args.method, seed=args.seed,
        steps=steps, durations=tuple(float(d) for *_, d, _ in tops), dtype=args.dtype,
        keep=args.keep, max_invalid_fraction=args.max_invalid_fraction, chunk=chunk,
        max_candidates=_candidate_limit(args, n) if filtered else 0,
        ranges=tuple(r for _, _, r, *_ in tops), codec=args.codec,
        command=_command(args, n, chunk))
    workers = 1 if args.scheduler else args.workers  # (None: build decides)
    show = _Progress(args, url)
    try:
        outcome = build(spec, url, workers=workers, scheduler=args.scheduler,
                        force=args.force, progress=show)
    except StoreProblem as exc:
        show.close()
        return _store_problem(args, url, exc)
    except Hopeless as exc:
        show.close()
        top = tops[exc.topology][1]
        frac = f"{exc.kept / exc.tried:.2%}" if exc.tried else "none"
        diag, sources = _diag(
            "M0681", f"only {exc.kept:,} of {exc.tried:,} candidates of `{top.name}` pass "
                     f"--keep {args.keep}"
            + (f" --max-invalid-fraction {args.max_invalid_fraction:g}"
               if args.max_invalid_fraction is not None else "")
            + f" ({frac}); {exc.wanted:,} were asked for", spec.topologies[exc.topology].file,
            "narrow the params' ranges to where the mechanism assembles, ask for fewer "
            "designs, or raise --max-candidates (now "
            f"{exc.limit:,})",
            notes=("the candidates tried so far are kept in OUT: the same command with a larger "
                   "--max-candidates goes on from them",))
        _print(args, [diag], sources)
        return EXIT_ERRORS
    except EngineError as exc:
        show.close()
        diag, sources = _diag(
            "M0684", f"cannot reach the dask scheduler at `{args.scheduler}`: {exc}",
            str(args.scheduler or "the local cluster"),
            "start one (`dask scheduler` and `dask worker tcp://HOST:8786`, docs/datasets.md) "
            "and check the address, or leave --scheduler out to run on this machine")
        _print(args, [diag], sources)
        return EXIT_ERRORS
    except WorkerDied:
        show.close()
        print("mechc: error: a worker process ended in the middle of a chunk (killed, or out "
              f"of memory?): the chunks written are kept in `{url}`; the same command writes "
              "the others (with fewer --workers or a smaller --chunk if memory ran out)",
              file=sys.stderr)
        return EXIT_ERRORS
    except MechcError as exc:  # (a worker compiled a file that changed meanwhile)
        show.close()
        print(str(exc), file=sys.stderr)
        return EXIT_ERRORS
    except OutputError as exc:
        show.close()
        return report_output_error(exc, use_color(args.color, sys.stderr))
    except OSError as exc:
        show.close()
        return report_output_error(exc, use_color(args.color, sys.stderr), Path(url))
    finally:
        show.close()
    if not args.quiet:
        _table(outcome, url, spec)
    return EXIT_OK


def _candidate_limit(args: argparse.Namespace, n: int) -> int:
    """A filtered run's candidates per topology: --max-candidates, else 1000 × N; a Sobol
    sequence has no more than SOBOL_MAX points."""
    from ..dataset.sampling import SOBOL_MAX

    limit = args.max_candidates or 1000 * n
    return min(limit, SOBOL_MAX) if args.method == "sobol" else limit


def _command(args: argparse.Namespace, n: int, chunk: int) -> str:
    """The command, written out in full (what the dataset records)."""
    words = ["mechc", "sample", *map(str, args.files), "-n", str(n), "-o", str(args.output),
             "--method", args.method, "--seed", str(args.seed), "--dtype", args.dtype,
             "--keep", args.keep, "--chunk", str(chunk), "--codec", args.codec]
    for flag, value in (("--steps", args.steps), ("--duration", args.duration),
                        ("--mechanism", args.mechanism),
                        ("--max-invalid-fraction", args.max_invalid_fraction),
                        ("--max-candidates", args.max_candidates)):
        if value is not None:
            words += [flag, str(value)]
    for s in args.param:
        words += ["--param", s]
    return shlex.join(words)


def _store_problem(args: argparse.Namespace, url: str, exc) -> int:
    if exc.kind == "mismatch":
        help = (f"run the command that made `{url}` to complete it, name another OUT with -o, "
                "or pass --force to replace it")
        notes = tuple(f"differs: {d}" for d in exc.differences[:8])
    else:
        help = ("name another OUT with -o (--force replaces only a dataset that `mechc "
                "sample` wrote)")
        notes = ()
    diag, sources = _diag("M0680", exc.reason, url, help, notes)
    _print(args, [diag], sources)
    return EXIT_ERRORS


class _Progress:
    """A rich bar with the chunks done, the rate in designs/s, the time and an ETA on a
    terminal; else one line per chunk on stderr."""

    def __init__(self, args: argparse.Namespace, url: str):
        self.quiet, self.url = args.quiet, url
        self.tty = sys.stderr.isatty() and not args.quiet
        self.bar: Any = None
        self.task: Any = None
        self.total = self.designs = 0
        import time

        self.start = time.perf_counter()

    def __call__(self, event: dict) -> None:
        kind = event["event"]
        if kind == "start":
            self.total = event["chunks"]
            if self.tty and event["todo"]:
                from rich.console import Console
                from rich.progress import (
                    BarColumn,
                    MofNCompleteColumn,
                    Progress,
                    TimeElapsedColumn,
                    TimeRemainingColumn,
                )

                self.bar = Progress("[progress.description]{task.description}", BarColumn(),
                                    MofNCompleteColumn(), "chunks", TimeElapsedColumn(),
                                    "ETA", TimeRemainingColumn(),
                                    console=Console(stderr=True), transient=True)
                self.bar.start()
                self.task = self.bar.add_task(f"sampling into `{self.url}`",
                                              total=event["chunks"],
                                              completed=event["chunks"] - event["todo"])
            return
        if self.bar is not None:
            if kind == "chunk":
                import time

                self.designs += event["designs"]
                rate = self.designs / max(time.perf_counter() - self.start, 1e-9)
                self.bar.update(self.task, completed=event["done"],
                                description=f"sampling into `{self.url}`: {rate:,.0f} designs/s")
            else:
                self.bar.update(self.task, description=f"candidates: {event['kept_total']:,}"
                                f" of {event['wanted']:,} kept")
            return
        if self.quiet:
            return
        if kind == "chunk":
            print(f"mechc: chunk {event['done']}/{self.total} written ({event['designs']} "
                  f"designs: {event['always']} assemble always, {event['partly']} partly, "
                  f"{event['never']} never)", file=sys.stderr, flush=True)
        else:
            print(f"mechc: candidates {event['chunk']} of topology {event['topology']}: "
                  f"{event['kept']} of {event['candidates']} kept ({event['kept_total']:,} of "
                  f"{event['wanted']:,})", file=sys.stderr, flush=True)

    def close(self) -> None:
        bar, self.bar = self.bar, None
        if bar is not None:
            bar.stop()


def _table(outcome, url: str, spec) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"`{url}` sampled", show_header=False, box=None)
    table.add_column(justify="right", style="bold")
    table.add_column()
    tops = len(spec.topologies)
    table.add_row("designs", f"{outcome.designs:,}" + (
        f" ({spec.n:,} for each of {tops} topologies, {outcome.distinct} distinct)"
        if tops > 1 else ""))
    table.add_row("samples", f"{spec.steps} each ({spec.method}, seed {spec.seed})")
    a = outcome.assembly
    table.add_row("assemble", f"{a.get('always', 0):,} always, {a.get('partly', 0):,} partly, "
                  f"{a.get('never', 0):,} never")
    if outcome.candidates:
        table.add_row("candidates", ", ".join(f"{c:,}" for c in outcome.candidates))
    table.add_row("chunks", f"{outcome.chunks} of {spec.chunk:,} designs: {outcome.written} "
                  f"written now, {outcome.already} were there")
    rate = outcome.designs / outcome.seconds if outcome.seconds > 0 else 0
    table.add_row("time", f"{outcome.seconds:.1f} s" + (
        f" ({rate:,.0f} designs/s)" if outcome.written == outcome.chunks else ""))
    if outcome.slow:
        table.add_row("note", "some designs were resolved one by one (slow path, see "
                              "docs/api.md)")
    Console(highlight=False).print(table)
