"""The on-disk cache of the LALR parser, so that a cold start does not rebuild it.

Building the parser of ``grammar/mech.lark`` (the grammar's analysis and the LALR tables) takes
a few hundred milliseconds; loading it back from Lark's serialized form takes a few. The
serialized parser is kept in the user's cache folder, ``$XDG_CACHE_HOME/mechc`` or
``~/.cache/mechc``, in a file whose name is a digest of everything the parser depends on: the
grammar's text, the options it is built with, Lark's version and Python's (major, minor). A
changed grammar or an upgraded Lark therefore finds no file and builds (and writes) a new one;
old files are left alone (each is about 60 KB).

The file is written atomically (a temporary file beside it, renamed into place), so a reader
sees no file or a whole one, and two processes filling the cache at once are harmless. A cache
that cannot be used, for whatever reason (no home folder, a folder that may not be written, a
read-only file system, a damaged or foreign file), is skipped: the parser is built in memory
and mechc goes on. ``MECHC_NO_CACHE=1`` turns the cache off.

This module knows nothing of mechc's grammar: :func:`cached_lark` takes the grammar's text and
the options, and ``lexer.parser()`` calls it.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import os
import pickle
import sys
from pathlib import Path
from typing import Any

import lark
from lark import Lark

__all__ = ["cache_folder", "cache_path", "cached_lark"]

#: The options that are objects, not data: passed to the loaded parser, never part of the key.
_LIVE_OPTIONS = ("postlex", "transformer", "lexer_callbacks")

#: The file is the SHA-256 of the serialized parser, then the serialized parser: a file whose
#: digest does not match is damaged and is not used.
_DIGEST = 32


def cache_folder() -> Path | None:
    """Where mechc keeps its cache: ``$XDG_CACHE_HOME/mechc``, else ``~/.cache/mechc``; None
    when there is no such place (no home folder) or ``MECHC_NO_CACHE`` is set."""
    if os.environ.get("MECHC_NO_CACHE"):
        return None
    base = os.environ.get("XDG_CACHE_HOME", "")
    if not os.path.isabs(base):  # (the XDG spec: a relative value is to be ignored)
        try:
            base = str(Path.home() / ".cache")
        except (RuntimeError, KeyError, OSError):
            return None
    return Path(base) / "mechc"


def cache_path(grammar: str, options: dict[str, Any]) -> Path | None:
    """The cache file of the parser of ``grammar`` built with ``options`` (or None: no cache,
    or an option that is not plain data, such as an ``edit_terminals`` function)."""
    folder = cache_folder()
    if folder is None:
        return None
    data = {k: v for k, v in options.items() if k not in _LIVE_OPTIONS}
    if not all(_plain(v) for v in data.values()):  # (a callable's repr changes every run)
        return None
    key = "\0".join((lark.__version__, f"{sys.version_info[0]}.{sys.version_info[1]}",
                     repr(sorted(data.items())), grammar))
    digest = hashlib.sha256(key.encode("utf-8")).hexdigest()[:32]
    return folder / f"parser-{digest}.lark"


def _plain(value: Any) -> bool:
    """Whether ``value`` is data whose ``repr`` is the same in every process."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return True
    if isinstance(value, (list, tuple, frozenset, set)):
        return all(_plain(v) for v in value)
    if isinstance(value, dict):
        return all(_plain(k) and _plain(v) for k, v in value.items())
    return False


def cached_lark(grammar: str, **options: Any) -> Lark:
    """``Lark(grammar, parser="lalr", **options)``, loaded from the cache when it is there and
    written into it when it is not; never fails because of the cache."""
    path = cache_path(grammar, options)
    live = {k: v for k, v in options.items() if k in _LIVE_OPTIONS}
    if path is not None:
        loaded = _load(path, live, options.get("propagate_positions", False))
        if loaded is not None:
            return loaded
    parser = Lark(grammar, parser="lalr", **options)
    if path is not None:
        _store(path, parser)
    return parser


def _load(path: Path, live: dict[str, Any], positions: Any) -> Lark | None:
    try:
        with open(path, "rb") as f:
            content = f.read()
        digest, payload = content[:_DIGEST], content[_DIGEST:]
        if len(content) <= _DIGEST or hashlib.sha256(payload).digest() != digest:
            return None  # (damaged: a flipped bit may still unpickle, into another parser)
        data = pickle.loads(payload)
        return Lark.__new__(Lark)._load(data, propagate_positions=positions, **live)
    except Exception:  # a missing, unreadable, damaged or foreign file: build it instead
        return None


def _store(path: Path, parser: Lark) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}-{os.urandom(4).hex()}.part")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        buffer = io.BytesIO()
        parser.save(buffer, exclude_options=_LIVE_OPTIONS)
        payload = buffer.getvalue()
        with open(tmp, "xb") as f:
            f.write(hashlib.sha256(payload).digest() + payload)
        os.replace(tmp, path)
    except Exception:  # (an unwritable cache is no error: the parser is in memory)
        with contextlib.suppress(OSError):
            tmp.unlink()
