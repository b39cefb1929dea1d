"""The analysis cache of the language server: the open documents, each one compiled by the
compiler's own driver as `mechc check` compiles a file, with the open buffers read instead of
the files on disk (an import of an open file sees its unsaved text).

:class:`Workspace` keeps each open document's text and its latest :class:`FileAnalysis` (the
diagnostics in LSP form, the session, the index of names of every file the compilation read)
and the last analysis whose text parsed (what completion and symbols read while the buffer is
broken). A change re-analyses the changed file and the open files that import it, directly or
not (:meth:`Workspace.dependents`); nothing else is recompiled. ``run_schedules`` runs each
valid mechanism's own schedule, as `mechc check` does, for the lock-up diagnostics.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import unquote, urlparse

from lsprotocol import types

from ..compiler import Diagnostic, Session, Severity
from ..compiler.driver import Analysis, CompileResult, FileResult
from ..compiler.imports import FileUnit
from ..compiler.reading import source_from_bytes
from ..compiler.resolve import Resolver
from ..compiler.source import Span
from ..schedules import run_own_schedules
from .index import FileIndex, index_unit
from .positions import Lines

__all__ = ["FileAnalysis", "Workspace", "crash_diagnostic", "path_of_uri",
           "uri_of_path"]

#: what `mechc check` reads for more import roots (docs/language.md, "Imports")
PATH_VARIABLE = "MECHC_PATH"

_SEVERITY = {Severity.ERROR: types.DiagnosticSeverity.Error,
             Severity.WARNING: types.DiagnosticSeverity.Warning,
             Severity.NOTE: types.DiagnosticSeverity.Information}


def path_of_uri(uri: str) -> Path:
    """The file a `file:` URI names; any other URI gets a name of its own in the current
    folder (an untitled buffer: nothing is read there, its imports are relative to it)."""
    parsed = urlparse(uri)
    if parsed.scheme == "file":
        return Path(unquote(parsed.path)).absolute()
    name = "".join(c if c.isalnum() or c in "._-" else "_" for c in uri)[-80:]
    return (Path.cwd() / f"untitled-{name}").absolute()


def uri_of_path(path: str) -> str:
    return Path(path).as_uri() if Path(path).is_absolute() else path


class OverlayResolver(Resolver):
    """A Resolver that reads the open documents from their buffers, the rest from disk."""

    def __init__(self, *args, overlay: dict[str, str]):
        super().__init__(*args)
        self.overlay = overlay

    def load(self, path: str | Path, display: str | None = None,
             root: Path | None = None) -> FileUnit:
        key = str(Path(path).resolve())
        if key in self.files:
            return self.files[key]
        text = self.overlay.get(key)
        if text is None:
            return super().load(path, display, root)
        if text.startswith("\ufeff"):  # (a BOM: blanked, so that every offset stays the same)
            text = " " + text[1:]
        sf = source_from_bytes(display or str(path), text.encode("utf-8", "surrogatepass"),
                               self.sources, self.diags)
        return self._load_source(key, sf, Path(path))


@dataclass
class FileAnalysis:
    """One compilation of one open document."""

    uri: str
    key: str  # the resolved path
    text: str
    version: int | None
    diagnostics: list[types.Diagnostic] = field(default_factory=list)
    session: Session | None = None
    unit: FileUnit | None = None
    file: FileResult | None = None
    #: resolved path -> index, for this file and every file its compilation read
    indexes: dict[str, FileIndex] = field(default_factory=dict)
    #: resolved path -> the text the compilation read (for positions in other files)
    texts: dict[str, str] = field(default_factory=dict)
    parsed: bool = False
    crashed: bool = False

    @property
    def index(self) -> FileIndex:
        return self.indexes.get(self.key) or FileIndex(self.key)

    @property
    def analyses(self) -> list[Analysis]:
        return self.file.analyses if self.file is not None else []

    def analysis_of(self, mechanism: str | None) -> Analysis | None:
        return next((a for a in self.analyses if a.model.name == mechanism), None)


class Workspace:
    """The open documents and their analyses."""

    def __init__(self, encoding: str = "utf-16") -> None:
        self.encoding = encoding
        self.folders: list[Path] = []
        self.texts: dict[str, str] = {}  # resolved path -> buffer
        self.versions: dict[str, int | None] = {}
        self.uris: dict[str, str] = {}  # resolved path -> the client's URI
        self.latest: dict[str, FileAnalysis] = {}
        self.good: dict[str, FileAnalysis] = {}  # the latest analysis whose text parsed
        #: files not open, indexed for references and rename: path -> (mtime, index)
        self.disk: dict[str, tuple[float, FileIndex, str]] = {}
        #: a test hook: text containing it makes the analysis raise (MECHC_LSP_CRASH_ON)
        self.crash_marker = os.environ.get("MECHC_LSP_CRASH_ON") or None

    # ---- documents ----

    def key_of(self, uri: str) -> str:
        return str(path_of_uri(uri).resolve())

    def open(self, uri: str, text: str, version: int | None) -> str:
        key = self.key_of(uri)
        self.texts[key], self.versions[key], self.uris[key] = text, version, uri
        return key

    def close(self, uri: str) -> str:
        key = self.key_of(uri)
        for table in (self.texts, self.versions, self.uris, self.latest, self.good):
            table.pop(key, None)
        return key

    def uri(self, key: str) -> str:
        return self.uris.get(key) or uri_of_path(key)

    def dependents(self, key: str) -> list[str]:
        """The open files whose latest compilation read ``key`` (besides ``key`` itself)."""
        return [k for k, fa in self.latest.items() if k != key and key in fa.texts
                and k in self.texts]

    def lines(self, key: str, fa: FileAnalysis | None = None) -> Lines | None:
        text = self.texts.get(key)
        if text is None and fa is not None:
            text = fa.texts.get(key)
        if text is None:
            for other in self.latest.values():
                if key in other.texts:
                    text = other.texts[key]
                    break
        return Lines(text, self.encoding) if text is not None else None

    # ---- compiling ----

    def roots(self, path: Path) -> list[Path]:
        roots = [path.parent, *self.folders]
        for entry in os.environ.get(PATH_VARIABLE, "").split(os.pathsep):
            if entry and Path(entry).is_dir():
                roots.append(Path(entry))
        return [r for r in dict.fromkeys(roots) if r.is_dir()]

    def display(self, path: Path) -> str:
        for folder in self.folders:
            try:
                return str(path.relative_to(folder))
            except ValueError:
                continue
        return str(path)

    def analyse(self, key: str, run: bool = True) -> FileAnalysis:
        """Compile the open document ``key``; never raises (a crash is a diagnostic,
        M0670)."""
        text = self.texts.get(key, "")
        uri = self.uri(key)
        fa = FileAnalysis(uri, key, text, self.versions.get(key))
        try:
            self._compile(fa, key, run)
        except Exception as exc:  # a bug in mechc: said in the editor, the session lives on
            fa.crashed = True
            fa.diagnostics = [crash_diagnostic(exc)]
        self.latest[key] = fa
        if fa.parsed:
            self.good[key] = fa
        return fa

    def _compile(self, fa: FileAnalysis, key: str, run: bool) -> None:
        if self.crash_marker and self.crash_marker in fa.text:
            raise RuntimeError("the analysis was made to fail (MECHC_LSP_CRASH_ON)")
        path = Path(key)
        roots = self.roots(path)
        session = Session(roots or None)
        resolver = OverlayResolver(session.sources, session.diagnostics, overlay=self.texts)
        resolver.roots = session.resolver.roots
        session.resolver = resolver
        display = self.display(path_of_uri(fa.uri))
        fr = session.add_file(path, display)
        fa.session, fa.file = session, fr
        result = session.result()
        if run:
            run_schedules(result, fr)
        path_of = {u.sf.id: k for k, u in resolver.files.items() if u.sf is not None}
        for k, u in resolver.files.items():
            if u.sf is None:
                continue
            fa.texts[k] = u.sf.text
            fa.indexes[k] = index_unit(u, path_of)
        fa.unit = resolver.files.get(key)
        fa.parsed = fa.unit is not None and fa.unit.module is not None
        own = fa.unit.sf.id if fa.unit is not None and fa.unit.sf is not None else None
        if own is None:  # a file refused as it was read (not UTF-8, NUL): its text is kept
            refused = session.sources.by_path(display)
            own = refused.id if refused is not None else None
        fa.diagnostics = self._convert(result, own, path_of, fa)

    def _convert(self, result: CompileResult, own: int | None, path_of: dict[int, str],
                 fa: FileAnalysis) -> list[types.Diagnostic]:
        out: list[types.Diagnostic] = []
        here = Lines(fa.texts.get(fa.key, fa.text), self.encoding)
        for d in result.diagnostics.sorted():
            where: Span | None = d.span
            if own is not None and d.span.file not in (own, -1):
                # in another file (an imported part's): shown here at its label in this file,
                # else left to that file's own analysis
                where = next((lab.span for lab in d.secondary if lab.span.file == own), None)
                if where is None:
                    continue
            if where is None or own is None or where.file != own:
                rng = here.range(0, 0)  # (a problem with the whole file, or no place at all)
            else:
                rng = here.range(where.start, where.end)
            out.append(self.diagnostic(d, rng, path_of, fa))
        return out

    def diagnostic(self, d: Diagnostic, rng: types.Range, path_of: dict[int, str],
                   fa: FileAnalysis) -> types.Diagnostic:
        text = d.message
        for note in d.notes:
            text += f"\nnote: {note}"
        if d.help:
            text += f"\nhelp: {d.help}"
        related = []
        spots = [(d.span, d.label)] + [(lab.span, lab.message) for lab in d.secondary]
        for span, message in spots:
            key = path_of.get(span.file)
            if key is None or not message:
                continue
            lines = Lines(fa.texts[key], self.encoding) if key in fa.texts else None
            if lines is None:
                continue
            related.append(types.DiagnosticRelatedInformation(
                types.Location(self.uri(key), lines.range(span.start, span.end)), message))
        return types.Diagnostic(
            range=rng, message=text, severity=_SEVERITY[d.severity], code=d.code,
            source="mechc", related_information=related or None,
            data={"label": d.label} if d.label else None)

    def run_schedules(self, fa: FileAnalysis) -> None:
        """Add to ``fa`` the diagnostics of running its mechanisms' own schedules."""
        if fa.session is None or fa.file is None or fa.unit is None or fa.unit.sf is None:
            return
        result = fa.session.result()
        before = len(result.diagnostics.items)
        run_schedules(result, fa.file)
        if len(result.diagnostics.items) > before:
            path_of = {u.sf.id: k for k, u in fa.session.resolver.files.items()
                       if u.sf is not None}
            fa.diagnostics = self._convert(result, fa.unit.sf.id, path_of, fa)

    # ---- files not open (references and rename over a library) ----

    def library_indexes(self, needle: str | None = None, limit: int = 400,
                        budget: float = 3.0) -> dict[str, FileIndex]:
        """The index of every open file and of the `.mech` files below the workspace's
        folders that contain ``needle`` (the name looked for: a file without it cannot use
        it), at most ``limit`` files; each is compiled once per change on disk, and files
        not compiled yet are left out once ``budget`` seconds have passed (a first request
        over a large library answers in time; the next ones find more in the cache)."""
        deadline = time.monotonic() + budget
        out: dict[str, FileIndex] = {}
        ix: FileIndex | None
        for fa in self.latest.values():
            for k, ix in fa.indexes.items():
                if k == fa.key or k not in out:
                    out[k] = ix
        for fa in self.latest.values():
            out[fa.key] = fa.index
        count = 0
        for folder in self.folders:
            for p in sorted(folder.rglob("*.mech")):
                if any(part.startswith(".") for part in p.relative_to(folder).parts):
                    continue
                count += 1
                if count > limit:
                    return out
                key = str(p.resolve())
                if key in self.texts or (key in out and key in self.latest):
                    continue
                ix = self._disk_index(p, key, needle, time.monotonic() < deadline)
                if ix is not None:
                    out[key] = ix
        return out

    def _disk_index(self, p: Path, key: str, needle: str | None = None,
                    compile_now: bool = True) -> FileIndex | None:
        try:
            mtime = p.stat().st_mtime
        except OSError:
            return None
        cached = self.disk.get(key)
        if cached is not None and cached[0] == mtime:
            return cached[1]
        if not compile_now:
            return None
        if needle is not None:
            try:
                if needle not in p.read_text("utf-8", errors="replace"):
                    return None
            except OSError:
                return None
        try:
            session = Session(self.roots(p) or None)
            resolver = OverlayResolver(session.sources, session.diagnostics, overlay=self.texts)
            resolver.roots = session.resolver.roots
            session.resolver = resolver
            session.add_file(p, self.display(p))
            unit = resolver.files.get(key)
            if unit is None or unit.sf is None:
                return None
            path_of = {u.sf.id: k for k, u in resolver.files.items() if u.sf is not None}
            ix = index_unit(unit, path_of)
        except Exception:  # (a file that crashes the compiler is left out of the index)
            return None
        self.disk[key] = (mtime, ix, unit.sf.text)
        return ix

    def text_of(self, key: str) -> str | None:
        if key in self.texts:
            return self.texts[key]
        for fa in self.latest.values():
            if key in fa.texts:
                return fa.texts[key]
        cached = self.disk.get(key)
        if cached is not None:
            return cached[2]
        try:
            return Path(key).read_text("utf-8")
        except (OSError, UnicodeDecodeError):
            return None


def crash_diagnostic(exc: BaseException) -> types.Diagnostic:
    """M0670: the analysis of the file raised (a bug in mechc), on the file's first line."""
    what = "mechc failed while analysing this file"
    if isinstance(exc, RecursionError):
        what += ", nesting too deep for Python's stack"
    return types.Diagnostic(
        range=types.Range(types.Position(0, 0), types.Position(0, 0)),
        message=f"{what} (this is a bug in mechc, not in your file): "
                f"{type(exc).__name__}: {exc}\n"
                "help: run `mechc check` on the file for the full report, and please report "
                "this bug; the editor keeps working",
        severity=types.DiagnosticSeverity.Error, code="M0670", source="mechc")


def run_schedules(result: CompileResult, fr: FileResult) -> None:
    """Run each valid mechanism's own schedule (specification §5) and add the runs'
    diagnostics to the result's, exactly as `mechc check` does (``mechc/schedules.py``)."""
    run_own_schedules(result, fr)


