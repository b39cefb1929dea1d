"""The `mechc lsp` server: the Language Server Protocol over standard input and output, built
on pygls, wiring the editor's requests to the workspace (``analysis.py``) and the features
(``features.py``, ``completion.py``).

Diagnostics are computed when a document is opened or saved, at once after a change to a
document left alone for ``IDLE`` (0.2 s), and otherwise once typing pauses (``debounce``, 0.03 s
by default; ``initializationOptions.debounce_ms``). A change
re-analyses the changed document and the open documents that import it. Each analysis is
published in two steps: the compiler's diagnostics at once, then, for the mechanisms without
errors, the diagnostics of running their own schedule (lock-up, M0601 …) as `mechc check`
does. Every request first brings the document's analysis up to date. A bug inside the
analysis is a diagnostic (M0670) and a bug inside a request an empty answer with the error in
the log: the session lives on.
"""

from __future__ import annotations

import asyncio
import logging
import math
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Any

from lsprotocol import types
from pygls.lsp.server import LanguageServer

from .._version import __version__
from . import features
from .analysis import FileAnalysis, Workspace, crash_diagnostic
from .completion import complete

__all__ = ["MechServer", "build_server", "serve"]

log = logging.getLogger("mechc.lsp")
#: a document whose last change is older than this (s) is analysed at once on a change
IDLE = 0.2


class MechServer(LanguageServer):
    """The language server, with the mechc workspace beside pygls's."""

    def __init__(self) -> None:
        super().__init__("mechc", __version__,
                         text_document_sync_kind=types.TextDocumentSyncKind.Incremental)
        self.mech = Workspace()
        self.debounce = 0.03
        self.pending: dict[str, asyncio.TimerHandle] = {}
        self.runner = ThreadPoolExecutor(max_workers=1, thread_name_prefix="mechc-run")
        self.changed: dict[str, float] = {}  # key -> when it last changed (monotonic)

    # ---- analysis ----

    def sync(self, uri: str) -> str:
        """The document's key, its buffer copied from pygls's workspace when it is open (a
        request about a file the editor has not opened answers from nothing: the file on
        disk is not taken for a buffer)."""
        if uri not in self.workspace.text_documents:
            return self.mech.key_of(uri)
        doc = self.workspace.get_text_document(uri)
        return self.mech.open(uri, doc.source, doc.version)

    def schedule(self, uri: str, delay: float | None = None) -> None:
        """Analyse the document after ``delay``; by default at once when it was idle (its
        last change over ``IDLE`` s ago: a single edit is answered without waiting) and
        after the debounce while the user types (a burst of changes is analysed once)."""
        key = self.sync(uri)
        now = time.monotonic()
        idle = now - self.changed.get(key, -math.inf) > IDLE
        self.changed[key] = now
        old = self.pending.pop(key, None)
        if old is not None:
            old.cancel()
        if delay is None:
            delay = 0.0 if idle and old is None else self.debounce
        loop = asyncio.get_running_loop()
        self.pending[key] = loop.call_later(delay, self.refresh, key)

    def flush(self, uri: str) -> str:
        """Bring the document's analysis up to date now (before answering a request)."""
        key = self.sync(uri)
        fa = self.mech.latest.get(key)
        if key in self.mech.texts and (key in self.pending or fa is None
                                       or fa.text != self.mech.texts[key]):
            self.refresh(key)
        return key

    def refresh(self, key: str) -> None:
        handle = self.pending.pop(key, None)
        if handle is not None:
            handle.cancel()
        if key not in self.mech.texts:
            return
        self.analyse(key)
        for other in self.mech.dependents(key):
            self.analyse(other)

    def analyse(self, key: str) -> None:
        fa = self.mech.analyse(key, run=False)
        self.publish(key)
        if fa.file is not None and any(a.ok for a in fa.analyses):
            try:
                loop = asyncio.get_running_loop()
            except RuntimeError:
                return
            # the schedules run in a thread of their own (numpy, no parser), so that requests
            # are answered meanwhile; one at a time, the newest analysis's
            future = loop.run_in_executor(self.runner, self.run_schedules, key, fa)
            future.add_done_callback(lambda f: self.ran(key, fa, f))

    def run_schedules(self, key: str, fa: FileAnalysis) -> bool:
        """Run ``fa``'s schedules (in the runner thread); whether its diagnostics changed."""
        if self.mech.latest.get(key) is not fa:
            return False  # the text changed since: a newer analysis runs its own
        before = list(fa.diagnostics)
        try:
            self.mech.run_schedules(fa)
        except Exception as exc:  # a bug in the run: said in the editor, as the analysis's are
            log.exception("running the schedules of %s failed", key)
            fa.diagnostics = [*fa.diagnostics, crash_diagnostic(exc)]
        return fa.diagnostics != before

    def ran(self, key: str, fa: FileAnalysis, future: asyncio.Future) -> None:
        if not future.cancelled() and future.exception() is None and future.result() and \
                self.mech.latest.get(key) is fa:
            self.publish(key)

    def publish(self, key: str) -> None:
        fa = self.mech.latest.get(key)
        if fa is None:
            return
        self.text_document_publish_diagnostics(types.PublishDiagnosticsParams(
            uri=fa.uri, diagnostics=fa.diagnostics, version=fa.version))

    def offset(self, uri: str, key: str, pos: types.Position) -> int:
        lines = self.mech.lines(key)
        return lines.offset(pos) if lines is not None else 0


def _guard(default: Any = None, reraise: tuple[type[BaseException], ...] = ()):
    """A request's handler that fails answers ``default`` and logs why."""
    def wrap(f):
        def handler(ls: MechServer, params: Any) -> Any:
            try:
                return f(ls, params)
            except reraise:
                raise
            except Exception:
                log.exception("%s failed", f.__name__)
                return default
        handler.__name__ = f.__name__
        return handler
    return wrap


def build_server() -> MechServer:
    server = MechServer()

    @server.feature(types.INITIALIZE)
    def initialize(ls: MechServer, params: types.InitializeParams) -> None:
        from .analysis import path_of_uri

        folders = [f.uri for f in params.workspace_folders or ()]
        if not folders and params.root_uri:
            folders = [params.root_uri]
        ls.mech.folders = [path_of_uri(u) for u in folders if u.startswith("file:")]
        opts = params.initialization_options
        if isinstance(opts, dict) and isinstance(opts.get("debounce_ms"), int | float):
            ls.debounce = max(0.0, min(float(opts["debounce_ms"]) / 1000, 5.0))

    @server.feature(types.INITIALIZED)
    def initialized(ls: MechServer, params: types.InitializedParams) -> None:
        encoding = ls.workspace.position_encoding
        ls.mech.encoding = str(getattr(encoding, "value", encoding) or "utf-16")

    @server.feature(types.TEXT_DOCUMENT_DID_OPEN)
    def did_open(ls: MechServer, params: types.DidOpenTextDocumentParams) -> None:
        ls.schedule(params.text_document.uri, 0.0)

    @server.feature(types.TEXT_DOCUMENT_DID_CHANGE)
    def did_change(ls: MechServer, params: types.DidChangeTextDocumentParams) -> None:
        ls.schedule(params.text_document.uri)

    @server.feature(types.TEXT_DOCUMENT_DID_SAVE)
    def did_save(ls: MechServer, params: types.DidSaveTextDocumentParams) -> None:
        ls.schedule(params.text_document.uri, 0.0)

    @server.feature(types.TEXT_DOCUMENT_DID_CLOSE)
    def did_close(ls: MechServer, params: types.DidCloseTextDocumentParams) -> None:
        key = ls.mech.close(params.text_document.uri)
        handle = ls.pending.pop(key, None)
        if handle is not None:
            handle.cancel()
        ls.text_document_publish_diagnostics(types.PublishDiagnosticsParams(
            uri=params.text_document.uri, diagnostics=[]))
        for other in ls.mech.dependents(key):  # they read the file from disk again
            ls.analyse(other)

    @server.feature(types.WORKSPACE_DID_CHANGE_WATCHED_FILES)
    def watched(ls: MechServer, params: types.DidChangeWatchedFilesParams) -> None:
        """A `.mech` file changed on disk (saved elsewhere, a checkout): the open files that
        read it from disk are analysed again."""
        done: set[str] = set()
        for change in params.changes:
            key = ls.mech.key_of(change.uri)
            if key in ls.mech.texts:
                continue  # open: its buffer counts, not the disk
            others = ls.mech.dependents(key)
            if change.type == types.FileChangeType.Created:  # an import that was missing
                others += [k for k, fa in ls.mech.latest.items() if k in ls.mech.texts and any(
                    d.code in ("M0205", "M0207") for d in fa.diagnostics)]
            for other in others:
                if other not in done:
                    done.add(other)
                    ls.analyse(other)

    @server.feature(types.TEXT_DOCUMENT_HOVER)
    @_guard()
    def hover(ls: MechServer, params: types.HoverParams) -> types.Hover | None:
        key = ls.flush(params.text_document.uri)
        return features.hover(ls.mech, key, ls.offset(params.text_document.uri, key,
                                                      params.position))

    @server.feature(types.TEXT_DOCUMENT_DEFINITION)
    @_guard([])
    def definition(ls: MechServer, params: types.DefinitionParams) -> list[types.Location]:
        key = ls.flush(params.text_document.uri)
        return features.definition(ls.mech, key, ls.offset(params.text_document.uri, key,
                                                           params.position))

    @server.feature(types.TEXT_DOCUMENT_REFERENCES)
    @_guard([])
    def references(ls: MechServer, params: types.ReferenceParams) -> list[types.Location]:
        key = ls.flush(params.text_document.uri)
        return features.references(ls.mech, key, ls.offset(params.text_document.uri, key,
                                                           params.position),
                                   params.context.include_declaration)

    @server.feature(types.TEXT_DOCUMENT_PREPARE_RENAME)
    @_guard(None, (ValueError,))
    def prepare_rename(ls: MechServer, params: types.PrepareRenameParams
                       ) -> types.Range | None:
        key = ls.flush(params.text_document.uri)
        return features.prepare_rename(ls.mech, key, ls.offset(params.text_document.uri, key,
                                                               params.position))

    @server.feature(types.TEXT_DOCUMENT_RENAME)
    @_guard(None, (ValueError,))
    def rename(ls: MechServer, params: types.RenameParams) -> types.WorkspaceEdit | None:
        key = ls.flush(params.text_document.uri)
        return features.rename(ls.mech, key, ls.offset(params.text_document.uri, key,
                                                       params.position), params.new_name)

    @server.feature(types.TEXT_DOCUMENT_COMPLETION,
                    types.CompletionOptions(trigger_characters=[".", "/", '"', "["]))
    @_guard([])
    def completion(ls: MechServer, params: types.CompletionParams
                   ) -> list[types.CompletionItem]:
        key = ls.sync(params.text_document.uri)  # (the last good analysis is enough)
        if key not in ls.mech.latest and key in ls.mech.texts:
            ls.refresh(key)
        return complete(ls.mech, key, ls.offset(params.text_document.uri, key,
                                                params.position))

    @server.feature(types.TEXT_DOCUMENT_DOCUMENT_SYMBOL)
    @_guard([])
    def symbols(ls: MechServer, params: types.DocumentSymbolParams
                ) -> list[types.DocumentSymbol]:
        key = ls.flush(params.text_document.uri)
        return features.document_symbols(ls.mech, key)

    @server.feature(types.TEXT_DOCUMENT_FORMATTING)
    @_guard(None)
    def formatting(ls: MechServer, params: types.DocumentFormattingParams
                   ) -> list[types.TextEdit] | None:
        key = ls.sync(params.text_document.uri)
        return features.formatting(ls.mech, key)

    return server


def serve() -> int:
    """Run the server on standard input and output until the client says exit."""
    logging.basicConfig(stream=sys.stderr, level=logging.WARNING,
                        format="mechc lsp: %(levelname)s %(message)s")
    stdin, stdout = sys.stdin.buffer, sys.stdout.buffer
    sys.stdout = sys.stderr  # (a stray print must not break the protocol's stream)
    build_server().start_io(stdin, stdout)
    return 0
