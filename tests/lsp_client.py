"""A small synchronous driver of the real `mechc lsp` server over stdio, for the tests and the
benchmark: pygls's LanguageClient in an event loop of its own, each call run to completion."""

from __future__ import annotations

import asyncio
import os
import sys
import time
from pathlib import Path
from typing import Any

from lsprotocol import types
from pygls.lsp.client import LanguageClient


class Server:
    """`mechc lsp` in a subprocess and a client talking to it."""

    def __init__(self, root: Path | None = None, env: dict[str, str] | None = None,
                 debounce_ms: float | None = 0,
                 capabilities: types.ClientCapabilities | None = None) -> None:
        self.loop = asyncio.new_event_loop()
        self.client = LanguageClient("mechc-tests", "1")
        self.diagnostics: dict[str, list[types.Diagnostic]] = {}
        self.published: dict[str, int] = {}
        self.stamps: dict[str, float] = {}
        self.marks: dict[str, int] = {}

        @self.client.feature(types.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
        def _on(params: types.PublishDiagnosticsParams) -> None:
            self.diagnostics[params.uri] = list(params.diagnostics)
            self.published[params.uri] = self.published.get(params.uri, 0) + 1
            self.stamps[params.uri] = time.perf_counter()

        full_env = {**os.environ, **(env or {})}
        self.run(self.client.start_io(sys.executable, "-m", "mechc", "lsp", env=full_env))
        folders = [types.WorkspaceFolder(uri=root.as_uri(), name=root.name)] if root else None
        self.init = self.run(self.client.initialize_async(types.InitializeParams(
            capabilities=capabilities or types.ClientCapabilities(), workspace_folders=folders,
            root_uri=root.as_uri() if root else None,
            initialization_options=None if debounce_ms is None
            else {"debounce_ms": debounce_ms})))
        self.client.initialized(types.InitializedParams())
        self.versions: dict[str, int] = {}

    def run(self, coro: Any, timeout: float = 60) -> Any:
        return self.loop.run_until_complete(asyncio.wait_for(coro, timeout))

    def pump(self, seconds: float) -> None:
        self.loop.run_until_complete(asyncio.sleep(seconds))

    def wait_for(self, uri: str, predicate=lambda d: True, timeout: float = 30,
                 after: int | None = None) -> list[types.Diagnostic]:
        """The diagnostics of ``uri`` once a publication after the ``after``-th (default: the
        last one before the latest open or change) satisfies ``predicate``."""
        if after is None:
            after = self.marks.get(uri, 0)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self.published.get(uri, 0) > after and predicate(self.diagnostics[uri]):
                return self.diagnostics[uri]
            self.pump(0.005)
        raise AssertionError(f"no matching diagnostics for {uri}: "
                             f"{self.diagnostics.get(uri)}")

    def open(self, uri: str, text: str) -> None:
        self.marks[uri] = self.published.get(uri, 0)
        self.versions[uri] = 1
        self.client.text_document_did_open(types.DidOpenTextDocumentParams(
            types.TextDocumentItem(uri=uri, language_id="mech", version=1, text=text)))

    def change(self, uri: str, text: str) -> None:
        self.marks[uri] = self.published.get(uri, 0)
        self.versions[uri] = self.versions.get(uri, 0) + 1
        self.client.text_document_did_change(types.DidChangeTextDocumentParams(
            types.VersionedTextDocumentIdentifier(uri=uri, version=self.versions[uri]),
            [types.TextDocumentContentChangeWholeDocument(text=text)]))

    def edit(self, uri: str, start: tuple[int, int], end: tuple[int, int], new: str) -> None:
        """An incremental change: the text between two (line, column) positions replaced."""
        self.marks[uri] = self.published.get(uri, 0)
        self.versions[uri] = self.versions.get(uri, 0) + 1
        rng = types.Range(start=types.Position(line=start[0], character=start[1]),
                          end=types.Position(line=end[0], character=end[1]))
        self.client.text_document_did_change(types.DidChangeTextDocumentParams(
            types.VersionedTextDocumentIdentifier(uri=uri, version=self.versions[uri]),
            [types.TextDocumentContentChangePartial(range=rng, text=new)]))

    def close(self, uri: str) -> None:
        """Close ``uri`` and wait for the server's clearing of its diagnostics."""
        self.marks[uri] = self.published.get(uri, 0)
        self.client.text_document_did_close(types.DidCloseTextDocumentParams(
            types.TextDocumentIdentifier(uri=uri)))
        self.wait_for(uri, lambda d: not d)
        self.versions.pop(uri, None)

    def _pos(self, uri: str, line: int, character: int) -> dict:
        return {"text_document": types.TextDocumentIdentifier(uri=uri),
                "position": types.Position(line=line, character=character)}

    def hover(self, uri: str, line: int, character: int) -> types.Hover | None:
        return self.run(self.client.text_document_hover_async(
            types.HoverParams(**self._pos(uri, line, character))))

    def definition(self, uri: str, line: int, character: int) -> Any:
        return self.run(self.client.text_document_definition_async(
            types.DefinitionParams(**self._pos(uri, line, character))))

    def references(self, uri: str, line: int, character: int) -> Any:
        return self.run(self.client.text_document_references_async(types.ReferenceParams(
            context=types.ReferenceContext(include_declaration=True),
            **self._pos(uri, line, character))))

    def completion(self, uri: str, line: int, character: int) -> list[types.CompletionItem]:
        out = self.run(self.client.text_document_completion_async(
            types.CompletionParams(**self._pos(uri, line, character))))
        if out is None:
            return []
        return list(out.items if isinstance(out, types.CompletionList) else out)

    def rename(self, uri: str, line: int, character: int, new: str) -> Any:
        return self.run(self.client.text_document_rename_async(types.RenameParams(
            new_name=new, **self._pos(uri, line, character))))

    def symbols(self, uri: str) -> Any:
        return self.run(self.client.text_document_document_symbol_async(
            types.DocumentSymbolParams(types.TextDocumentIdentifier(uri=uri))))

    def formatting(self, uri: str) -> Any:
        return self.run(self.client.text_document_formatting_async(
            types.DocumentFormattingParams(
                types.TextDocumentIdentifier(uri=uri),
                types.FormattingOptions(tab_size=4, insert_spaces=True))))

    def alive(self) -> bool:
        """The server still answers a request."""
        return self.run(self.client.text_document_document_symbol_async(
            types.DocumentSymbolParams(types.TextDocumentIdentifier(uri="file:///nowhere.mech"))),
            timeout=30) is not None or True

    def stop(self) -> None:
        try:
            self.run(self.client.shutdown_async(None), timeout=10)
            self.client.exit(None)
            self.pump(0.05)
            self.run(self.client.stop(), timeout=10)
        finally:
            self.loop.close()


def position(text: str, needle: str, occurrence: int = 1, into: int = 0) -> tuple[int, int]:
    """(line, column) of the ``occurrence``-th ``needle`` in ``text``, ``into`` characters in."""
    at = -1
    for _ in range(occurrence):
        at = text.index(needle, at + 1)
    at += into
    line = text.count("\n", 0, at)
    return line, at - (text.rfind("\n", 0, at) + 1)
