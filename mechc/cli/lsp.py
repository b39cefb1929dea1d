"""`mechc lsp`: run the language server for `.mech` files over standard input and output, for
an editor to start (docs/editors.md). It owns the command's options only; the server is
``mechc/lsp/``.
"""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "lsp", help="run the language server (for editors, over stdio)",
        description="Run the Language Server Protocol server for `.mech` files on standard "
                    "input and output: diagnostics as you type, hover, go to definition, "
                    "references, completion, symbols, formatting and rename. An editor starts "
                    "it; docs/editors.md says how (VS Code, Neovim, Helix).",
        epilog="examples:\n"
               "  VS Code: the extension in editors/vscode/ starts it\n"
               "  Neovim:  vim.lsp.start({ name = 'mechc', cmd = { 'mechc', 'lsp' } })\n"
               "  Helix:   [language-server.mechc] command = 'mechc', args = ['lsp']\n",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--stdio", action="store_true",
                   help="talk over standard input and output (the default and only transport; "
                        "accepted because many clients pass it)")
    return p


def run(args: argparse.Namespace) -> int:
    from ..lsp.server import serve

    return serve()
