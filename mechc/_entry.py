"""The command line's entry point (``mechc`` and ``python -m mechc``): import the CLI, then run it.

Importing the CLI takes a moment (the commands, the compiler's classes); an interrupt (Ctrl-C)
or a SIGTERM that arrives during it is still the CLI's answer to an interrupt — exit 130 or
143 and one line, ``mechc: interrupted`` — not a traceback from inside the import. Once
:func:`mechc.cli.main` runs, it handles both itself. When it returns, the process ends without
the interpreter's tear-down (:func:`_leave`).
"""

import atexit
import contextlib
import errno
import io
import os
import signal
import sys


class _Terminated(Exception):
    """SIGTERM while the CLI is being imported."""


def _on_term(signum: int, frame: object) -> None:
    raise _Terminated


class _ClosedOutput(io.TextIOBase):
    """What ``sys.stdout`` is when the command was started with it closed (``>&-``): writing
    is the usual error of a closed descriptor, which the CLI reports in one line (exit 1)."""

    def writable(self) -> bool:
        return True

    refused = False  # (read by the CLI: the error is standard output's)

    def write(self, text: str) -> int:
        type(self).refused = True
        raise OSError(errno.EBADF, "it is closed")

    def flush(self) -> None:
        pass

    def isatty(self) -> bool:
        return False


def _mind_closed_streams() -> None:
    """A standard stream that was closed when the process started: its descriptor is given
    ``/dev/null``, so that no file opened later becomes descriptor 1 or 2 (where a write meant
    for the terminal would land in a result file); a closed stdout says so when written to, a
    closed stderr takes what is written (there is nowhere to say anything). A closed stdin is
    left to the commands (M0004)."""
    for fd in (0, 1, 2):  # (in order: each os.open takes the lowest free descriptor)
        try:
            os.fstat(fd)
        except OSError:
            with contextlib.suppress(OSError):
                os.open(os.devnull, os.O_RDWR)
    if sys.stdout is None:
        sys.stdout = _ClosedOutput()
    if sys.stderr is None:
        sys.stderr = open(os.devnull, "w")  # noqa: SIM115  (for the life of the process)


def main() -> int:
    _mind_closed_streams()
    previous = signal.signal(signal.SIGTERM, _on_term)
    try:
        from .cli import main as cli_main
    except KeyboardInterrupt:
        print("mechc: interrupted", file=sys.stderr)
        return 130
    except _Terminated:
        print("mechc: terminated", file=sys.stderr)
        return 128 + signal.SIGTERM
    finally:
        signal.signal(signal.SIGTERM, previous)
    try:
        code = cli_main()
    except KeyboardInterrupt:  # (one that came as cli_main started, before its own handler)
        print("mechc: interrupted", file=sys.stderr)
        code = 130
    if os.environ.get("MECHC_FULL_EXIT"):
        return code
    _leave(code)
    return code  # (not reached)


def _leave(code: int) -> None:
    """End the process at once, as a command that has done its work: the exit handlers run
    (the caches write themselves there) and the standard streams are flushed, but the
    interpreter's tear-down of every module and object, some 20 ms that nobody waits for, is
    skipped. Every file mechc writes is complete and closed before the command returns (the
    atomic writer syncs and renames it), so there is nothing left for the tear-down to do.
    ``MECHC_FULL_EXIT=1`` keeps the ordinary exit (for profilers and leak checkers). The
    command's work and its exit code are settled by now: an interrupt or a SIGTERM during the
    exit handlers (a cache being written) is ignored, not a traceback from inside one."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError) as exc:  # a closed pipe (`mechc check | head -1`)
            if stream is sys.stdout and not isinstance(exc, BrokenPipeError):  # a full disk
                with contextlib.suppress(OSError):
                    print(f"mechc: cannot write to standard output: "
                          f"{getattr(exc, 'strerror', None) or exc}", file=sys.stderr)
                    sys.stderr.flush()
            if code == 0:
                code = 1
    os._exit(code)
