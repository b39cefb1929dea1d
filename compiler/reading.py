"""Reading a `.mech` file: its bytes to a registered :class:`~.source.SourceFile`, or a diagnostic.

This module owns ``read_source`` (a path, with the size limit ``MAX_FILE_BYTES``, ``M0003``, and
unreadable files, ``M0004``) and ``source_from_bytes`` (strict UTF-8 with an optional BOM; UTF-16,
invalid UTF-8 and NUL bytes are ``M0001``). It parses nothing: that is :mod:`.parse`'s.
"""

from __future__ import annotations

from pathlib import Path

from .diagnostics import Diagnostic, Diagnostics
from .source import SourceFile, SourceMap, Span

__all__ = ["MAX_FILE_BYTES", "read_source", "source_from_bytes"]

#: Files larger than this are refused (M0003): a mechanism is never this big, a mistake often is.
MAX_FILE_BYTES = 8 * 1024 * 1024


def read_source(path: str | Path, sources: SourceMap, diags: Diagnostics,
                display: str | None = None) -> SourceFile | None:
    """Read ``path`` as UTF-8 text and register it in ``sources``.

    Returns None (with a diagnostic) for a file that cannot be read, is too large or is not text.
    """
    name = display or str(path)
    existing = sources.by_path(name)
    if existing is not None:
        return existing
    try:
        size = Path(path).stat().st_size
        if size > MAX_FILE_BYTES:
            sf = sources.add(name, "")
            diags.add(Diagnostic("M0003", f"file is too large to be a mechanism ({_mib(size)})",
                                 Span(sf.id, 0, 0),
                                 notes=(f"mechc reads files of up to {_mib(MAX_FILE_BYTES)}",),
                                 help="check that this is the file you meant; split a large "
                                      "library into several files that import each other",
                                 snippet=False))
            return None
        data = Path(path).read_bytes()
    except OSError as exc:
        sf = sources.add(name, "")
        diags.add(Diagnostic("M0004", f"cannot read `{name}`: {exc.strerror or exc}",
                             Span(sf.id, 0, 0), help="check the path and the file's permissions",
                             snippet=False))
        return None
    return source_from_bytes(name, data, sources, diags)


def source_from_bytes(name: str, data: bytes, sources: SourceMap,
                      diags: Diagnostics) -> SourceFile | None:
    """Decode ``data`` strictly as UTF-8 (a leading BOM is allowed) and register it."""
    if len(data) > MAX_FILE_BYTES:
        sf = sources.add(name, "")
        diags.add(Diagnostic("M0003", f"file is too large to be a mechanism ({_mib(len(data))})",
                             Span(sf.id, 0, 0),
                             notes=(f"mechc reads files of up to {_mib(MAX_FILE_BYTES)}",),
                             help="check that this is the file you meant", snippet=False))
        return None
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        sf = sources.add(name, "")
        diags.add(Diagnostic("M0001", "file is UTF-16 text, not UTF-8", Span(sf.id, 0, 0),
                             help="save the file as UTF-8 (most editors offer it under "
                                  "'encoding')", snippet=False))
        return None
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        shown = data.decode("utf-8", errors="replace")
        sf = sources.add(name, shown)
        at = len(data[:exc.start].decode("utf-8", errors="replace"))
        diags.error("M0001", "file is not UTF-8 text", Span(sf.id, at, at + 1),
                    f"byte 0x{data[exc.start]:02x} at offset {exc.start} is not valid UTF-8",
                    help="save the file as UTF-8; a `.mech` file is plain text")
        return None
    nul = text.find("\0")
    if nul >= 0:
        sf = sources.add(name, text.replace("\0", "\ufffd"))
        diags.error("M0001", "file is not text: it contains NUL bytes", Span(sf.id, nul, nul + 1),
                    "a NUL byte", help="a `.mech` file is plain UTF-8 text; is this the file "
                                       "you meant?")
        return None
    return sources.add(name, text)


def _mib(n: int) -> str:
    return f"{n:,} bytes"
