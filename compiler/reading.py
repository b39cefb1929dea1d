"""Reading a `.mech` file: its bytes to a registered :class:`~.source.SourceFile`, or a diagnostic.

This module owns ``read_bytes`` (a path's bytes, read only from a regular file and only up to the
size limit ``MAX_FILE_BYTES``, counted in bytes actually read, not in what ``stat`` claims),
``read_source`` (the same, as diagnostics: too large ``M0003``, unreadable ``M0004``, a folder, a
pipe or a device ``M0008``) and ``source_from_bytes`` (strict UTF-8 with an optional BOM; UTF-16,
invalid UTF-8 and NUL bytes are ``M0001``). It parses nothing: that is :mod:`.parse`'s.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

from .diagnostics import Diagnostic, Diagnostics
from .source import SourceFile, SourceMap, Span

__all__ = ["MAX_FILE_BYTES", "NO_FOLLOW_OPEN", "LinkRefused", "NotAFile", "TooLarge",
           "file_kind", "open_below", "read_bytes", "read_source", "source_from_bytes"]

#: Files larger than this are refused (M0003): a mechanism is never this big, a mistake often is.
MAX_FILE_BYTES = 8 * 1024 * 1024

_CHUNK = 1 << 16


class NotAFile(OSError):
    """The path is a folder, a pipe, a socket or a device, not a regular file (``kind``)."""

    def __init__(self, path: str, kind: str):
        super().__init__(errno.EINVAL, f"is {kind}, not a file", path)
        self.kind = kind


class LinkRefused(OSError):
    """Opening a file below a root met a symbolic link (one that appeared after the import's
    path was checked): the file is not read."""

    def __init__(self, path: str):
        super().__init__(errno.ELOOP, "a symbolic link appeared on its path", path)


#: Whether this platform opens a path component by component without following links
#: (``dir_fd`` and ``O_NOFOLLOW``: Linux, macOS, the BSDs). Where it does not (Windows), an
#: import's path is checked with its links resolved and then opened by that path: a link
#: swapped in between the two is followed (see docs/language.md, "Imports").
NO_FOLLOW_OPEN = hasattr(os, "O_NOFOLLOW") and os.open in os.supports_dir_fd


def open_below(root: str | Path, path: str | Path, flags: int) -> int:
    """Open ``path`` (links resolved, below the folder ``root``) one component at a time from
    ``root``, following no link: each folder with ``O_DIRECTORY | O_NOFOLLOW`` relative to the
    one before (``dir_fd``), the file with ``O_NOFOLLOW``. What was checked is what is opened:
    a folder or the file replaced by a link after the check raises :class:`LinkRefused`. The
    root's own path is trusted (it is the folder the user named)."""
    rel = Path(path).relative_to(root).parts
    if not rel:
        raise NotAFile(str(path), "a folder")
    if not NO_FOLLOW_OPEN:
        return os.open(path, flags)
    folder = os.O_RDONLY | getattr(os, "O_DIRECTORY", 0) | os.O_NOFOLLOW
    fd = os.open(root, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        for part in rel[:-1]:
            inner = os.open(part, folder, dir_fd=fd)
            os.close(fd)
            fd = inner
        return os.open(rel[-1], flags | os.O_NOFOLLOW, dir_fd=fd)
    except OSError as exc:
        # ELOOP (Linux, macOS), EMLINK (FreeBSD): a link where none was; ENOTDIR: a folder
        # replaced by a link to a file (or by a file)
        if exc.errno in (errno.ELOOP, errno.EMLINK, errno.ENOTDIR):
            raise LinkRefused(str(path)) from exc
        raise
    finally:
        os.close(fd)


class TooLarge(OSError):
    """The file holds more than the limit; ``size`` is its size when known (else None)."""

    def __init__(self, path: str, size: int | None):
        super().__init__(errno.EFBIG, "file is too large", path)
        self.size = size


def file_kind(mode: int) -> str | None:
    """None for a regular file, else what the path is, in words (`a folder`, …)."""
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a pipe (FIFO)"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def read_bytes(path: str | Path, limit: int | None = None,
               root: str | Path | None = None) -> bytes:
    """The bytes of the regular file ``path`` (links followed; with ``root``, a path below
    that folder opened by :func:`open_below`, following none), at most ``limit`` of them
    (default ``MAX_FILE_BYTES``).

    Raises :class:`NotAFile` at once for a folder, a pipe, a socket or a device (nothing is
    opened that could block), :class:`TooLarge` when the file holds more than ``limit`` bytes
    (whatever its size claims: a file under /proc, one still growing), and ``OSError`` when the
    file cannot be read.
    """
    name = str(path)
    limit = MAX_FILE_BYTES if limit is None else limit
    kind = file_kind(os.stat(path).st_mode)
    if kind is not None:
        raise NotAFile(name, kind)
    # O_NONBLOCK: should the path become a pipe between the stat and the open, opening it does
    # not wait for a writer; the fstat below then refuses it.
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0) \
        | getattr(os, "O_BINARY", 0)
    fd = os.open(path, flags) if root is None else open_below(root, path, flags)
    try:
        st = os.fstat(fd)
        kind = file_kind(st.st_mode)
        if kind is not None:
            raise NotAFile(name, kind)
        if st.st_size > limit:
            raise TooLarge(name, st.st_size)
        chunks: list[bytes] = []
        got = 0
        while got <= limit:
            chunk = os.read(fd, min(_CHUNK, limit + 1 - got))
            if not chunk:
                break
            chunks.append(chunk)
            got += len(chunk)
        if got > limit:
            raise TooLarge(name, None)
        return b"".join(chunks)
    finally:
        os.close(fd)


def read_source(path: str | Path, sources: SourceMap, diags: Diagnostics,
                display: str | None = None,
                root: str | Path | None = None) -> SourceFile | None:
    """Read ``path`` as UTF-8 text and register it in ``sources`` (with ``root``: opened
    below that folder without following links, see :func:`open_below`).

    Returns None (with a diagnostic) for a file that cannot be read, is too large, is not a
    regular file or is not text.
    """
    name = display or str(path)
    existing = sources.by_path(name)
    if existing is not None:
        return existing
    try:
        data = read_bytes(path, root=root)
    except LinkRefused:
        sf = sources.add(name, "")
        diags.add(Diagnostic("M0007", f"import `{name}` is refused: a symbolic link appeared "
                                      "on its path after it was checked", Span(sf.id, 0, 0),
                             notes=("mechc opens an import one folder at a time from its root, "
                                    "following no link, so that a link swapped in cannot lead "
                                    "it outside the folders imports may read; nothing of the "
                                    "file was read",),
                             help="check who changes this folder while mechc runs; import "
                                  "the file by a path without links", snippet=False))
        return None
    except NotAFile as exc:
        sf = sources.add(name, "")
        diags.add(Diagnostic("M0008", f"`{name}` is {exc.kind}, not a file", Span(sf.id, 0, 0),
                             notes=("mechc reads `.mech` files; it opens no folder, pipe or "
                                    "device, so that nothing can make it wait or read without "
                                    "end",),
                             help=_not_a_file_help(exc.kind), snippet=False))
        return None
    except TooLarge as exc:
        sf = sources.add(name, "")
        size = _mib(exc.size) if exc.size is not None else f"more than {_mib(MAX_FILE_BYTES)}"
        diags.add(Diagnostic("M0003", f"file is too large to be a mechanism ({size})",
                             Span(sf.id, 0, 0),
                             notes=(f"mechc reads files of up to {_mib(MAX_FILE_BYTES)}",),
                             help="check that this is the file you meant; split a large "
                                  "library into several files that import each other",
                             snippet=False))
        return None
    except OSError as exc:
        sf = sources.add(name, "")
        diags.add(Diagnostic("M0004", f"cannot read `{name}`: {exc.strerror or exc}",
                             Span(sf.id, 0, 0), help="check the path and the file's permissions",
                             snippet=False))
        return None
    return source_from_bytes(name, data, sources, diags)


def _not_a_file_help(kind: str) -> str:
    if kind == "a folder":
        return "name a `.mech` file in it (`mechc check` also takes a folder and checks every " \
               "`.mech` file below it)"
    return "save the text to a `.mech` file and name that file"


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
