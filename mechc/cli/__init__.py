"""The `mechc` command line: `build_parser` puts the commands' sub-parsers together in one
argparse parser, and `main` runs the chosen command and turns what escapes it (an interrupt, a
closed pipe, a bug) into an exit code. Each command, its options and its work live in a module
of its own (``check``, ``graph``, ``run``, ``plan``, ``fmt``, ``animate``, ``plot``,
``sample``); what they share is
``common``. This is the only module that imports the commands. Exit codes: 0 no errors, 1
errors were reported, 2 bad usage, 70 an internal error (a bug); diagnostics go to stderr,
results to stdout.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
import warnings
from collections.abc import Sequence

from .. import _dataclass_cache

# The command line's process is mechc's own: there, and only there, the dataclasses' generated
# code comes from the cache (a library user's `import mechc` leaves the dataclasses module as
# it is). Before the commands are imported, which define the compiler's classes.
_dataclass_cache.install()

from . import animate, check, fmt, graph, lsp, plan, plot, run, sample  # noqa: E402  (after the install above)
from .common import EXIT_ERRORS, EXIT_INTERNAL, EXIT_OK, EXIT_USAGE, Parser, report_output_error  # noqa: E402

__all__ = ["build_parser", "main"]

_EPILOG = """\
examples:
  mechc check examples/fourbar.mech          check one file
  mechc check examples/                      check every .mech file below a folder
  mechc check --format json examples/fourbar.mech examples/walker.mech
                                             diagnostics as JSON, for editors and CI
  mechc check --emit graph examples/fourbar.mech   print the constraint graph as text
  mechc check - < examples/fourbar.mech      the file from standard input (`<stdin>`)
  mechc run examples/slider_crank.mech --param r=30mm -o slider.npz   one param set
  mechc graph examples/fourbar.mech -o fourbar-graph.png   draw the constraint graph
  mechc animate examples/fourbar.mech -o fourbar.gif       animate the motion (.gif, .mp4, .html)
  mechc plot examples/fourbar.mech --y mu -o mu.png       plot a measure against time
  mechc fmt --check examples/ stdlib/        which files are not in the canonical layout

exit status: 0 no errors, 1 errors reported, 2 bad usage
"""

#: the commands in the order `mechc --help` lists them
_COMMANDS = {"check": check, "graph": graph, "run": run, "plan": plan, "fmt": fmt,
             "animate": animate, "plot": plot, "sample": sample, "lsp": lsp}


def build_parser() -> argparse.ArgumentParser:
    from .._version import __version__

    p = Parser(prog="mechc", description="A compiler toolchain for planar mechanisms: "
               "check, simulate and animate `.mech` files.",
               epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"mechc {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for command in _COMMANDS.values():
        command.add_parser(sub)
    return p


class Terminated(BaseException):
    """SIGTERM (what `timeout`, CI runners and `docker stop` send), raised where the program
    is, so that it unwinds as Ctrl-C does: every file being written is removed, not left as a
    temporary."""


def _terminate(signum: int, frame: object) -> None:
    raise Terminated


def _interruption(exc: BaseException) -> type[BaseException] | None:
    """KeyboardInterrupt or Terminated when ``exc`` was raised while one of them unwound (it
    is in the chain of causes and contexts), else None."""
    seen: set[int] = set()
    link: BaseException | None = exc
    while link is not None and id(link) not in seen:
        seen.add(id(link))
        if isinstance(link, (KeyboardInterrupt, Terminated)):
            return type(link)
        link = link.__cause__ or link.__context__
    return None


def _stdout_failed(exc: OSError) -> bool:
    """Whether standard output is what failed: it was closed at the start (``>&-``, see
    ``mechc._entry``), or it cannot be written (``> /dev/full``). Every file mechc writes
    reports its own errors (OutputError, M0702) and every file read its own (M0004), so a
    full disk that reaches here is standard output's."""
    import errno

    if getattr(sys.stdout, "refused", False) or exc.errno in (
            errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EIO):
        return True
    try:
        sys.stdout.flush()
    except (OSError, ValueError):
        return True
    return False


def main(argv: Sequence[str] | None = None) -> int:
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        # (inside the handlers: an interrupt while the commands' options are being built,
        # the first moments of a process on a loaded machine, is the same one line)
        parser = build_parser()
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help(sys.stderr)
            return EXIT_USAGE
        with warnings.catch_warnings():
            if not os.environ.get("MECHC_BACKTRACE"):
                # numpy's overflow and invalid-value warnings inside mechc (a NaN or inf that
                # the code then handles: the sample is not valid, with a reason) say nothing
                # a user can act on, and name files inside the package: never shown
                warnings.filterwarnings("ignore", category=RuntimeWarning,
                                        module=r"mechc(\.|$)")
            return _COMMANDS[args.command].run(args)
    except KeyboardInterrupt:
        print("mechc: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print("mechc: terminated", file=sys.stderr)
        return 128 + signal.SIGTERM
    except BrokenPipeError:
        return EXIT_OK
    except Exception as exc:  # a bug in mechc, never the user's input
        from ..runtime.files import OutputError

        cause = _interruption(exc)
        if cause is not None:  # raised while an interrupt unwound: the interrupt is the news
            print(f"mechc: {'interrupted' if cause is KeyboardInterrupt else 'terminated'}",
                  file=sys.stderr)
            return 130 if cause is KeyboardInterrupt else 128 + signal.SIGTERM
        if isinstance(exc, OSError) and _stdout_failed(exc):  # (a full disk, `>&-`)
            print(f"mechc: cannot write to standard output: {exc.strerror or exc}",
                  file=sys.stderr)
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115  (what is left there is lost)
            return EXIT_ERRORS
        if isinstance(exc, OutputError):  # (every command reports its own; this is the net)
            return report_output_error(exc, False)
        if os.environ.get("MECHC_BACKTRACE"):
            raise
        print(f"mechc: internal error (this is a bug in mechc, not in your file): "
              f"{type(exc).__name__}: {exc}\n"
              "  run again with MECHC_BACKTRACE=1 to see where, and please report it",
              file=sys.stderr)
        return EXIT_INTERNAL
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
