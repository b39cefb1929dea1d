"""The command line's entry point (``mechc`` and ``python -m mechc``): import the CLI, then run it.

Importing the CLI takes a moment (the commands, the compiler's classes); an interrupt (Ctrl-C)
or a SIGTERM that arrives during it is still the CLI's answer to an interrupt — exit 130 or
143 and one line, ``mechc: interrupted`` — not a traceback from inside the import. Once
:func:`mechc.cli.main` runs, it handles both itself.
"""

import signal
import sys


class _Terminated(Exception):
    """SIGTERM while the CLI is being imported."""


def _on_term(signum: int, frame: object) -> None:
    raise _Terminated


def main() -> int:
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
    return cli_main()
