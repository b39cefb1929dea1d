"""What every `mechc` command shares, and the only module of ``mechc.cli`` a command imports:
the exit codes, the argument parser's class and the options several commands repeat (colour,
--mechanism, --root, the sampling flags of `run` and `animate`), collecting `.mech` files from
the command line (a link below a folder that leads outside it is refused), the folders imports
may read (`import_roots`: the files' folders, --root, MECHC_PATH), compiling one file and
choosing its mechanism, planning it, simulating it with the progress bar (`LazyProgress`) and
reporting diagnostics, colour choice, usage errors and the output's problems (`output_problem`,
`report_output_error`: M0702, the user's environment). It owns no command: each command's
options and work are in its own module, and ``mechc/cli/__init__.py`` puts them together.
Everything heavy (the compiler, numpy, rich) is imported inside functions, so that `mechc
--help` stays quick.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn, TextIO

if TYPE_CHECKING:
    from ..compiler import Analysis, CompileResult, Model, Plan
    from ..runtime.result import Result

__all__ = ["EXIT_ERRORS", "EXIT_INTERNAL", "EXIT_OK", "EXIT_USAGE", "PATH_VARIABLE", "STDIN",
           "LazyProgress", "Number", "Parser", "RunSetup", "add_color_option",
           "add_format_option", "add_mechanism_option", "add_param_option", "add_root_option",
           "add_sampling_options", "add_stdin", "backend_usage", "choose", "collect",
           "compile_one",
           "import_roots", "numbers_usage", "output_problem", "plan_or_report", "planned",
           "read_stdin", "report_output_error", "run_setup", "sampling_usage",
           "simulate_or_report", "stdin_too_large", "usage", "use_color"]

EXIT_OK, EXIT_ERRORS, EXIT_USAGE, EXIT_INTERNAL = 0, 1, 2, 70

#: the environment variable of further folders imports may read (like --root), `:`-separated
PATH_VARIABLE = "MECHC_PATH"

#: what diagnostics call the text read from standard input (FILE given as `-`)
STDIN = "<stdin>"

#: what `run_setup` hands to `run` and `animate`: (result, model, plan, steps, duration)
RunSetup = tuple["CompileResult", "Model", "Plan", int, float]


# ---- options ---------------------------------------------------------------------------------


class Parser(argparse.ArgumentParser):
    """The parser of `mechc` and of each command: a usage error prints the usage and exits 2."""

    def error(self, message: str) -> NoReturn:  # argparse exits 2 on misuse, as we want
        self.print_usage(sys.stderr)
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def add_color_option(p: argparse.ArgumentParser,
                     help: str = "colour diagnostics (default: %(default)s)") -> None:
    """--color auto|always|never (read by `use_color`)."""
    p.add_argument("--color", choices=("auto", "always", "never"), default="auto", help=help)


def add_format_option(p: argparse.ArgumentParser, what: str) -> None:
    """--format text|json: how a command prints ``what`` (the one spelling of machine output)."""
    p.add_argument("--format", choices=("text", "json"), default="text",
                   help=f"print {what} as text or as JSON (default: %(default)s)")


def add_mechanism_option(p: argparse.ArgumentParser) -> None:
    """--mechanism NAME (read by `choose`)."""
    p.add_argument("--mechanism", metavar="NAME",
                   help="which mechanism of the file (default: the last one)")


def _folder(text: str) -> Path:
    p = Path(text)
    if not p.is_dir():
        raise argparse.ArgumentTypeError(f"`{text}` is not a folder")
    return p


def add_root_option(p: argparse.ArgumentParser) -> None:
    """--root DIR, repeatable (read by `import_roots`)."""
    p.add_argument("--root", action="append", type=_folder, default=[], metavar="DIR",
                   help="let imports also read the `.mech` files below DIR (repeatable; "
                        "without it imports may read only below the folder of each file "
                        f"named, or each folder checked, and `std/...`; {PATH_VARIABLE}, "
                        f"folders separated by `{os.pathsep}`, adds more)")


def add_sampling_options(p: argparse.ArgumentParser) -> None:
    """--steps, --duration and --backend, which `run` and `animate` share (checked by
    `sampling_usage`)."""
    p.add_argument("--steps", metavar="N", help="samples (overrides the file)")
    p.add_argument("--duration", metavar="T",
                   help="simulated time in seconds (overrides the file)")
    p.add_argument("--backend", choices=("auto", "numpy", "compiled"), default=None,
                   help="how to run the plan: numpy, compiled (numba kernels, the same "
                        "results) or auto (compiled when the run is large enough to pay for "
                        "loading its kernels; default: $MECHC_BACKEND, else auto)")


def add_param_option(p: argparse.ArgumentParser) -> None:
    """--param NAME=VALUE, repeatable (read by `compile_one`)."""
    p.add_argument("--param", action="append", type=_setting, default=[],
                   metavar="NAME=VALUE",
                   help="set a param of the mechanism for this run, e.g. `--param crank=25mm` "
                        "or `--param \"angle0=30 deg\"` (a value of the language, with its "
                        "unit, checked against the param's range as the file's own; USE.NAME "
                        "sets a param of a part; repeatable)")


def _setting(text: str) -> str:
    from ..compiler.overrides import split_setting

    got = split_setting(text)
    if isinstance(got, str):
        raise argparse.ArgumentTypeError(got)
    return text


# ---- numbers on the command line: one validator for every command ---------------------------


class Number:
    """What a numeric option takes: a whole number (``integer``) or a finite real, from
    ``low`` (excluded when ``above``) to ``high``; ``unit`` is said after the bounds,
    ``rule`` replaces the wording of the bounds, and ``too_high`` is said after the message
    of a value above ``high``."""

    def __init__(self, option: str, integer: bool, low: float, high: float | None = None, *,
                 above: bool = False, unit: str = "", rule: str | None = None,
                 too_high: str | None = None):
        self.option, self.integer, self.low, self.high = option, integer, low, high
        self.above, self.unit, self.rule, self.too_high = above, unit, rule, too_high

    @property
    def dest(self) -> str:
        return self.option.lstrip("-").replace("-", "_")

    def bounds(self) -> str:
        if self.rule is not None:
            return self.rule
        u = f" {self.unit}" if self.unit else ""
        text = (f"more than {_num(self.low)}" if self.above
                else f"at least {_num(self.low)}") + u
        if self.high is not None:
            text += f" and at most {_num(self.high)}{u}"
        return text + ("" if self.integer or self.high is not None else ", finite")

    def check(self, value: object) -> int | float | str:
        """The value (from the parser's string, or a default already a number), or the
        message of its usage error (a str)."""
        import math

        raw = value if isinstance(value, str) else repr(value)
        if len(raw) > 40:  # (a pasted wall of digits is not repeated whole)
            raw = raw[:20] + "…" + raw[-8:]
        kind = "a whole number" if self.integer else "a number"
        if isinstance(value, str):
            text = value.strip().replace("_", "")
            try:
                number: float = int(text) if self.integer else float(text)
            except ValueError:
                try:
                    number = float(text)
                except ValueError:
                    return f"{self.option} `{raw}` is not {kind}: it must be {self.bounds()}"
        else:
            number = float(value) if not isinstance(value, int) else value  # type: ignore[arg-type]
        if isinstance(number, float) and not math.isfinite(number):  # (an int is finite)
            return f"{self.option} must be {self.bounds()}, not {raw}"
        if self.integer and number != int(number):
            return f"{self.option} must be a whole number, {self.bounds()}, not {raw}"
        if self.integer:
            number = int(number)
        if self.high is not None and number > self.high:
            return f"{self.option} must be {self.bounds()}, not {raw}" + (
                f": {self.too_high}" if self.too_high else "")
        if number < self.low or (self.above and number == self.low):
            return f"{self.option} must be {self.bounds()}, not {raw}"
        return number


def _num(x: float) -> str:
    return f"{int(x):,}" if float(x).is_integer() else f"{x:g}"


def numbers_usage(args: argparse.Namespace, *numbers: Number) -> int | None:
    """Check (and convert, in ``args``) each numeric option given: the usage error of the
    first that is not a number in its bounds, or None. Every command's numbers pass here."""
    for n in numbers:
        value = getattr(args, n.dest, None)
        if value is None:
            continue
        got = n.check(value)
        if isinstance(got, str):
            return usage(got)
        setattr(args, n.dest, got)
    return None


def sampling_usage(args: argparse.Namespace) -> int | None:
    """The usage error of --steps / --duration / --backend ($MECHC_BACKEND), or None when
    they are fine (or not given)."""
    from ..compiler.drives import MAX_STEPS

    bad = backend_usage(getattr(args, "backend", None))
    if bad is not None:
        return bad
    return numbers_usage(
        args,
        Number("--steps", True, 1, MAX_STEPS,
               too_high=f"that is more than mechc runs at once ({MAX_STEPS:,}); run in "
                        "several shorter durations"),
        Number("--duration", False, 0, above=True, rule="positive and finite (in seconds)"))


def backend_usage(backend: str | None) -> int | None:
    """The usage error of a backend (--backend, else $MECHC_BACKEND) that is not one, or that
    is `compiled` where numba cannot be imported; None when it can run."""
    name = backend if backend is not None else os.environ.get("MECHC_BACKEND") or "auto"
    if name not in ("auto", "numpy", "compiled"):
        return usage(f"MECHC_BACKEND is `{name}`: use numpy, compiled or auto (or unset it)")
    if name == "compiled":
        from ..runtime.compiled import available

        if not available():
            where = "--backend compiled" if backend is not None else "MECHC_BACKEND=compiled"
            return usage(f"{where} needs numba, which cannot be imported here: install it "
                         "(`python3 -m pip install numba`) or use --backend numpy")
    return None


def use_color(choice: str, stream: TextIO) -> bool:
    """Whether to colour what goes to ``stream``: --color, then NO_COLOR, then a terminal."""
    if choice == "always":
        return True
    if choice == "never" or os.environ.get("NO_COLOR"):
        return False
    return hasattr(stream, "isatty") and stream.isatty()


def usage(message: str) -> int:
    """Print a usage error and return its exit code (2)."""
    print(f"mechc: error: {message}", file=sys.stderr)
    return EXIT_USAGE


# ---- files -----------------------------------------------------------------------------------


def import_roots(args: argparse.Namespace, named: Sequence[str]) -> list[Path]:
    """The folders whose `.mech` files imports may read (docs/language.md, "Imports"): each
    folder named and the folder of each file named, the --root folders, and the folders of
    MECHC_PATH (empty entries and entries that are no folder are ignored)."""
    roots = [p if p.is_dir() else p.parent for p in map(Path, named)]
    roots.extend(getattr(args, "root", None) or ())
    for entry in os.environ.get(PATH_VARIABLE, "").split(os.pathsep):
        if entry and Path(entry).is_dir():
            roots.append(Path(entry))
    return list(dict.fromkeys(r.absolute() for r in roots))


def collect(paths: Sequence[str]) -> tuple[list[Path], list[str]]:
    """The `.mech` files named or found below the folders named (hidden ones skipped), and the
    problems with the paths (each a usage error). A file named is taken as it is; one found
    below a folder is refused when it is a link that leads outside that folder (a project
    checked by CI must not make mechc read, show or rewrite a file elsewhere)."""
    files: list[Path] = []
    problems: list[str] = []
    for raw in paths:
        p = Path(raw)
        try:
            if p.is_dir():
                found = sorted(f for f in p.rglob("*.mech")
                               if not any(part.startswith(".")
                                          for part in f.relative_to(p).parts))
                if not found:
                    os.listdir(p)  # an unreadable folder says so here
                    problems.append(f"no `.mech` files under `{raw}`")
                real = p.resolve()
                for f in found:
                    if real in f.resolve().parents:
                        files.append(f)
                    else:
                        problems.append(f"`{f}` is a link to a file outside `{raw}`: not "
                                        "read (name it on the command line to check it "
                                        "anyway)")
            elif p.exists():
                files.append(p)
            else:
                problems.append(f"no such file or folder: `{raw}`")
        except OSError as exc:
            problems.append(f"cannot read `{raw}`: {exc.strerror or exc}")
    return files, problems


# ---- one file: compile, choose, plan, simulate -----------------------------------------------


def compile_one(args: argparse.Namespace,
                need_ok: bool = True) -> tuple[CompileResult, Analysis | None]:
    """Compile FILE (`-`: standard input, called `<stdin>`, its imports relative to the current
    folder) with the --param settings; print its diagnostics; return (result, the chosen
    Analysis, or None when there are errors and ``need_ok``)."""
    from ..compiler import Session
    from ..compiler.render import print_diagnostics

    stdin = args.file == "-"
    session = Session(import_roots(args, ["." if stdin else args.file]))
    params = getattr(args, "param", None) or []
    settings = []
    if params:  # (the settings' module is read only then)
        from ..compiler.overrides import parse_settings

        settings = parse_settings(params, session.sources, session.diagnostics)
    if not session.diagnostics.has_errors:
        if stdin:
            data = read_stdin(args)
            if data is None:
                return session.result(), None
            add_stdin(session, data, settings, args.mechanism)
        else:
            session.add_file(args.file, args.file, params=settings, mechanism=args.mechanism)
    result = session.result()
    print_diagnostics(result.diagnostics.sorted(), result.sources, sys.stderr,
                      color=use_color(args.color, sys.stderr))
    if (need_ok and result.diagnostics.has_errors) or not result.files:
        return result, None
    name = STDIN if stdin else args.file
    chosen = choose(result.analyses, args.mechanism, name)
    target = result.files[0].settings_target
    if settings and chosen is not None and target is not None and chosen.model.name != target:
        print(f"mechc: error: the --param settings went to `{target}`, not to "
              f"`{chosen.model.name}`, which runs: name the mechanism with --mechanism",
              file=sys.stderr)
        return result, None
    if need_ok and chosen is not None and chosen.mobility.block:  # M0309: no ground
        from ..compiler.rigidity import cannot_run
        diag = result.diagnostics.add(cannot_run(chosen.model, chosen.mobility,
                                                    chosen.users_text(run=True)))
        print_diagnostics([diag], result.sources, sys.stderr,
                          color=use_color(args.color, sys.stderr))
        return result, None
    if need_ok and chosen is not None and chosen.is_part:
        users = chosen.users_text()
        print(f"mechc: error: `{chosen.model.name}` is a part used by {users} and has no drive "
              f"of its own, so it cannot run alone; run {chosen.users_text(run=True)} "
              "(--mechanism), or give "
              f"`{chosen.model.name}` a drive", file=sys.stderr)
        return result, None
    return result, chosen


def read_stdin(args: argparse.Namespace, sources: Any = None,
               diags: Any = None) -> bytes | None:
    """Standard input's bytes, read as a file is: at most one byte over ``MAX_FILE_BYTES``
    (enough for M0003). None after M0004 when it cannot be read (closed, a folder): added to
    ``sources`` and ``diags`` when given (a session's, so that every output format has it),
    else printed."""
    import errno

    from ..compiler.diagnostics import Diagnostic, Diagnostics
    from ..compiler.reading import MAX_FILE_BYTES
    from ..compiler.source import SourceMap, Span

    stream = getattr(sys.stdin, "buffer", None)
    try:
        if stream is None:
            raise OSError(errno.EBADF, "standard input is closed")
        if stream.isatty():
            print("mechc: reading the file from standard input (end it with Ctrl-D)",
                  file=sys.stderr)
        data: bytes = stream.read(MAX_FILE_BYTES + 1)
        return data
    except (OSError, ValueError) as exc:  # (ValueError: a closed file object)
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else \
            "standard input is closed"
        shown = sources is None
        if shown:
            sources, diags = SourceMap(), Diagnostics()
        sf = sources.add(STDIN, "")
        diags.add(Diagnostic("M0004", f"cannot read `{STDIN}`: {reason}", Span(sf.id, 0, 0),
                             snippet=False, help="pipe the file in (`mechc check - < FILE`), "
                                                 "or name the file instead of `-`"))
        if shown:
            from ..compiler.render import print_diagnostics

            print_diagnostics(diags.sorted(), sources, sys.stderr,
                              color=use_color(args.color, sys.stderr))
        return None


def add_stdin(session: Any, data: bytes, settings: Sequence[Any] = (),
              mechanism: str | None = None) -> None:
    """Compile ``data`` (standard input's bytes) in ``session`` as the file `<stdin>`: bytes
    that are not a `.mech` file's (too large M0003, not UTF-8 or binary M0001) are reported as
    a file's are; text goes to the compiler's entry for source text."""
    from ..compiler.diagnostics import Diagnostics
    from ..compiler.reading import source_from_bytes
    from ..compiler.source import SourceMap

    if stdin_too_large(data, session.sources, session.diagnostics):
        return
    sf = source_from_bytes(STDIN, data, SourceMap(), Diagnostics())  # (a trial: the BOM off)
    if sf is None:  # reported in the session itself, so that every output format has it
        source_from_bytes(STDIN, data, session.sources, session.diagnostics)
        return
    session.add_text(sf.text, STDIN, params=settings, mechanism=mechanism)


def stdin_too_large(data: bytes, sources: Any, diags: Any) -> bool:
    """Report M0003 when ``data`` (from ``read_stdin``, one byte over the limit at most) is
    more than a file may hold, as for a file whose size is not known beforehand."""
    from ..compiler.diagnostics import Diagnostic
    from ..compiler.reading import MAX_FILE_BYTES
    from ..compiler.source import Span

    if len(data) <= MAX_FILE_BYTES:
        return False
    sf = sources.add(STDIN, "")
    diags.add(Diagnostic("M0003", f"file is too large to be a mechanism (more than "
                                  f"{MAX_FILE_BYTES:,} bytes)", Span(sf.id, 0, 0),
                         notes=(f"mechc reads files of up to {MAX_FILE_BYTES:,} bytes, from "
                                "standard input too",),
                         help="check that this is the file you meant", snippet=False))
    return True


def choose(analyses: Sequence[Analysis], name: str | None, path: str) -> Analysis | None:
    """The mechanism named with --mechanism, or the last one in the file that is not only a
    part of another."""
    if name is None:
        runnable = [a for a in analyses if not a.is_part]
        return (runnable or analyses)[-1] if analyses else None
    for a in analyses:
        if a.model.name == name:
            return a
    known = ", ".join(f"`{a.model.name}`" for a in analyses) or "none that compiled"
    print(f"mechc: error: no mechanism `{name}` in `{path}` (it has {known})", file=sys.stderr)
    return None


def plan_or_report(result: CompileResult, analysis: Analysis,
                   args: argparse.Namespace) -> Plan | None:
    """The plan, or None after saying why not. Every well-constrained mechanism plans, so a
    failure here is a limitation of mechc (a bug), not a mistake in the file."""
    from ..compiler.plan import compile_plan
    from ..compiler.steps import PlanError

    try:
        return compile_plan(analysis.model)
    except PlanError as exc:
        print(f"mechc: internal error: the planner could not break `{analysis.model.name}` into "
              f"solving steps ({exc}); this is a limitation of mechc, not a mistake in the "
              "file: please report it", file=sys.stderr)
        return None


def planned(args: argparse.Namespace) -> tuple[CompileResult, Analysis, Plan] | int:
    """Compile FILE and plan its chosen mechanism: (result, analysis, plan), or an exit code
    after the diagnostics have been printed."""
    if args.file != "-" and not Path(args.file).exists():  # (a folder, a pipe or a device:
        return usage(f"no such file: `{args.file}`")            # M0008 when it is read)
    result, analysis = compile_one(args)
    if analysis is None:
        return EXIT_ERRORS if result.diagnostics.has_errors else EXIT_USAGE
    plan = plan_or_report(result, analysis, args)
    if plan is None:
        return EXIT_INTERNAL
    return result, analysis, plan


def run_setup(args: argparse.Namespace, out: Path) -> RunSetup | int:
    """What `run` and `animate` share before simulating: the output's folder, the plan, and
    the sampling (the flags, else the file's `simulate`). (result, model, plan, steps,
    duration), or an exit code after saying why."""
    bad = output_problem(args, out)
    if bad is not None:
        return bad
    got = planned(args)
    if isinstance(got, int):
        return got
    result, analysis, plan = got
    model = analysis.model
    return result, model, plan, args.steps or model.steps, args.duration or model.duration


def simulate_or_report(args: argparse.Namespace, result: CompileResult, model: Model,
                       plan: Plan, steps: int, duration: float, partial: str) -> Result | None:
    """Simulate as `mechc run` does, with its progress bar; print the warnings. On a failing
    sample print the diagnostics and "nothing written" (``partial`` says what
    --allow-partial would do) and return None."""
    from ..compiler.render import print_diagnostics
    from ..errors import RunTooLarge, SimulationError
    from ..simulate import simulate_model

    color = use_color(args.color, sys.stderr)
    bar = LazyProgress(f"simulating `{model.name}`", enabled=sys.stderr.isatty())
    try:
        res = simulate_model(model, plan, result, steps, duration, args.allow_partial,
                             progress=bar.update, backend=getattr(args, "backend", None),
                             derivatives=getattr(args, "derivatives", False))
    except RunTooLarge as exc:  # M0610, refused before anything was allocated
        print_diagnostics(exc.diagnostics, result.sources, sys.stderr, color=color)
        return None
    except SimulationError as exc:
        bar.close()
        print_diagnostics(exc.diagnostics, result.sources, sys.stderr, color=color)
        print(f"mechc: nothing written: `{model.name}` cannot be assembled at every sample "
              f"({partial})", file=sys.stderr)
        return None
    finally:  # an interrupt too takes the bar away (and gives the cursor back)
        bar.close()
    warnings = res.warnings
    print_diagnostics(warnings, result.sources, sys.stderr, color=color)
    return res


# ---- the output: its problems are the user's environment, not a bug -------------------------


def output_path(args: argparse.Namespace, default_suffix: str, names: str) -> Path | int:
    """The file -o names, or by default FILE's name with ``default_suffix`` in the current
    folder; a usage error (its exit code) for an -o that names no file, or for standard input
    without -o (``names``: what -o would name, e.g. "(.png or .svg) to name the picture")."""
    bad = output_name_usage(args.output)
    if bad is not None:
        return bad
    if args.output is not None:
        return Path(args.output)
    if args.file == "-":
        return usage(f"`mechc {args.command} -` reads the file from standard input and needs "
                     f"-o OUT {names}")
    return Path(Path(args.file).stem + default_suffix)


def output_name_usage(text: str | None) -> int | None:
    """A usage error (its exit code) for an -o that cannot name a file, before it becomes a
    Path (which drops a trailing `/` and reads `.npz` as a name without a suffix): empty, ending
    in a separator (a folder), or only a suffix. None when it can (or when there is no -o)."""
    if text is None:
        return None
    if not text.strip():
        return usage("-o needs a file name")
    if text.endswith(("/", os.sep)):
        return usage(f"-o `{text}` ends in `/`, so it names a folder: name a file in it, "
                     f"e.g. `{text}result` with the suffix you want")
    name = Path(text).name
    if name.startswith(".") and Path(name).suffix == "":
        return usage(f"-o `{text}` is only a suffix: name the file, e.g. `result{name}`")
    return None


def output_problem(args: argparse.Namespace, out: Path) -> int | None:
    """Report (M0702) why ``out`` cannot be written, before any work is done, and return the
    exit code; None when it looks writable. An output that is the input file itself (a
    `.mech` file named `m.npz`, or -o naming it) is a usage error: the source is never
    replaced by what was made from it."""
    from ..runtime.files import check_writable

    source = getattr(args, "file", "-")
    try:
        same = source != "-" and os.path.samefile(source, out)
    except (OSError, ValueError):  # (no output there yet: nothing to overwrite)
        same = False
    if same:
        return usage(f"`{out}` is the input file: writing the output there would replace "
                     f"the mechanism's source; name another output with -o")
    problem = check_writable(out)
    if problem is None:
        return None
    return report_output_error(problem, use_color(args.color, sys.stderr))


def report_output_error(exc: OSError, color: bool, out: Path | None = None) -> int:
    """Print M0702 for an output that could not be written (the path and the reason, and
    what to do) and return the exit code (1). ``out``: the path asked for, when ``exc`` is not
    the runtime's ``OutputError`` (whose file name is that path; another error's may be a
    temporary, never shown)."""
    import errno

    from ..compiler.diagnostics import Diagnostic
    from ..compiler.render import print_diagnostics
    from ..compiler.source import SourceMap, Span
    from ..runtime.files import OutputError

    if out is not None:
        name = str(out)
    elif isinstance(exc, OutputError) and exc.filename is not None:
        name = str(exc.filename)
    else:
        name = "the output"
    reason = exc.strerror or str(exc)
    folder = Path(name).parent
    where = f"`{folder}`" if str(folder) not in ("", ".") else "the current folder"
    helps = {
        errno.ENOSPC: "free some space on that disk, or write elsewhere with `-o`",
        errno.EDQUOT: "free some of your disk quota, or write elsewhere with `-o`",
        errno.EROFS: "write to a folder on a writable disk with `-o`",
        errno.EACCES: f"write in a folder you may write in with `-o`, or ask for write "
                      f"permission on {where}",
        errno.EPERM: f"write in a folder you may write in with `-o`, or ask for write "
                     f"permission on {where}",
        errno.EISDIR: f"name a file with `-o`, in that folder (`-o {Path(name) / 'NAME'}"
                      f"{Path(name).suffix}`) or elsewhere",
        errno.ENOENT: (f"create the folder first (`mkdir -p {folder}`), or write elsewhere "
                       "with `-o`") if not folder.is_dir() else
                      f"{where} exists but takes no new files (a system folder, as /proc): write "
                      "elsewhere with `-o`",
        errno.ENOTDIR: "name a file in an existing folder with `-o`",
    }
    sources = SourceMap()
    sf = sources.add(name, "")
    diag = Diagnostic("M0702", f"cannot write `{name}`: {reason}", Span(sf.id, 0, 0),
                      notes=(f"`{Path(name).name}` is not written (a file already there is "
                             "left as it was)",),
                      help=helps.get(exc.errno or 0, "check the path, the folder's permissions "
                                                     "and the free space, or write elsewhere "
                                                     "with `-o`"),
                      snippet=False)
    print_diagnostics([diag], sources, sys.stderr, color=color)
    return EXIT_ERRORS


# ---- progress --------------------------------------------------------------------------------


class LazyProgress:
    """A rich progress bar on stderr that appears only once a run has taken a second."""

    DELAY = 1.0

    def __init__(self, title: str, enabled: bool):
        import time as _time

        self.title = title
        self.enabled = enabled
        self.start = _time.perf_counter()
        self.progress: Any = None  # a rich Progress, once shown (rich is imported only then)
        self.task: Any = None

    def update(self, fraction: float) -> None:
        import time as _time

        if not self.enabled:
            return
        if self.progress is None:
            if _time.perf_counter() - self.start < self.DELAY:
                return
            from rich.console import Console
            from rich.progress import BarColumn, Progress, TimeElapsedColumn

            self.progress = Progress("[progress.description]{task.description}", BarColumn(),
                                     "{task.percentage:>3.0f}%", TimeElapsedColumn(),
                                     console=Console(stderr=True), transient=True)
            self.progress.start()
            self.task = self.progress.add_task(self.title, total=1.0)
        self.progress.update(self.task, completed=min(1.0, fraction))

    def close(self) -> None:
        progress, self.progress = self.progress, None
        if progress is not None:
            progress.stop()
