"""The language server for `.mech` files (`mechc lsp`): diagnostics as the user types, hover,
go to definition, references, completion, document symbols, formatting and rename, over the
compiler's own stages. ``server.py`` is the protocol (pygls), ``analysis.py`` the cache of
compiled documents, ``index.py`` the names each file declares and uses, ``features.py`` and
``completion.py`` the answers, ``positions.py`` the conversion of spans to the editor's
positions; ``server.serve`` runs it. docs/editors.md says how to use it from VS Code,
Neovim and Helix.
"""
