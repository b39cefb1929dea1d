"""The command line's entry point (``mechc`` and ``python -m mechc``): import the CLI, then run it.

Importing the CLI takes a moment (the commands, the compiler's classes); an interrupt (Ctrl-C)
or a SIGTERM that arrives during it is still the CLI's answer to an interrupt — exit 130 or
143 and one line, ``mechc: interrupted`` — not a traceback from inside the import. Once
:func:`mechc.cli.main` runs, it handles both itself. When it returns, the process ends without
the interpreter's tear-down (:func:`_leave`).
"""

import atexit
import os
import signal
import sys


class _Terminated(Exception):
    """SIGTERM while the CLI is being imported."""


def _on_term(signum: int, frame: object) -> None:
    raise _Terminated


def main() -> int:
    # lark imports the third-party `regex` module whenever it is installed (many data-science
    # environments have it), only to offer it as an option mechc never uses: some 10 ms of a
    # 200 ms `mechc check`. In the command's own process it is not imported (a library user's
    # `import mechc` changes nothing).
    sys.modules.setdefault("regex", None)  # type: ignore[arg-type]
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
    code = cli_main()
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
    ``MECHC_FULL_EXIT=1`` keeps the ordinary exit (for profilers and leak checkers)."""
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (`mechc check | head -1`): nothing to add
            if code == 0:
                code = 1
    os._exit(code)
