"""A cache of the code that ``dataclasses`` generates for mechc's own classes, so that a cold
start does not compile it again.

The compiler defines about 75 frozen, slotted dataclasses (the AST's nodes, the Model, the
Plan's steps, ...). For each class the standard library writes the source of ``__init__``,
``__repr__``, ``__eq__``, ``__hash__``, ``__setattr__`` and ``__delattr__`` and compiles it
with ``exec``: some 400 small compilations, half of what creating the classes costs, and about
a fifth of `mechc check`'s own time at start. The source it writes is the same from run to run,
so its compiled form can be kept, as Python keeps a module's ``.pyc``.

:func:`install` gives the ``dataclasses`` module its own ``exec`` (a module-level name, which
Python looks up before the builtin): for a class defined in a ``mechc.`` module, the generated
text is looked up in a table of code objects (keyed by the text itself) and compiled only when
it is not there; for every other class, the builtin ``exec`` is called with the very same
arguments. The code run is ``compile(text, "<string>", "exec", dont_inherit=True)``, which is
what ``exec`` of the text gives in the dataclasses module (it has no ``__future__`` imports), so
the classes are the same. The table is read, at the first mechc dataclass, from
``dataclasses-<python>-<magic>.marshal`` in the parser cache's folder (``$XDG_CACHE_HOME/mechc``
or ``~/.cache/mechc``; the name carries Python's bytecode magic number, so another Python never
reads it), and written back atomically at exit when something was added; the file is the CRC-32
of the marshalled table, then the table. A missing, unreadable or damaged table (its CRC-32 does
not match: a flipped bit may still unmarshal, into other code) is an empty one (an entry that is
not code is compiled again); an unwritable folder keeps the table in memory;
``MECHC_NO_CACHE=1`` turns it off. Like a ``.pyc``, the table is trusted as the user's own file:
it lives in the user's own cache folder, never in a shared one.
"""

# (No `from __future__ import annotations` here: the builtin exec, called from this module,
# compiles with this module's __future__ flags, and other code's dataclasses must not get them.)

import builtins
import contextlib
import os
import sys
from pathlib import Path
from types import CodeType
from typing import Any

__all__ = ["install"]

_table: dict[str, Any] | None = None
_used: set[str] = set()
_added = False
#: A table grown past this (old versions' classes piling up) is written back with only the
#: entries this process used.
_MAX_ENTRIES = 2000


def _folder() -> Path | None:
    if os.environ.get("MECHC_NO_CACHE"):
        return None
    base = os.environ.get("XDG_CACHE_HOME", "")
    if not os.path.isabs(base):
        try:
            base = str(Path.home() / ".cache")
        except (RuntimeError, KeyError, OSError):
            return None
    return Path(base) / "mechc"


def _path() -> Path | None:
    folder = _folder()
    if folder is None:
        return None
    from importlib.util import MAGIC_NUMBER

    tag = sys.implementation.cache_tag or "python"
    return folder / f"dataclasses-{tag}-{MAGIC_NUMBER.hex()}.marshal"


def _load() -> dict[str, Any]:
    import marshal

    path = _path()
    if path is None:
        return {}
    import zlib

    try:
        with open(path, "rb") as f:
            content = f.read()
        payload = content[4:]
        if len(content) <= 4 or zlib.crc32(payload).to_bytes(4, "big") != content[:4]:
            return {}  # (a flipped bit may still unmarshal, into other code)
        table = marshal.loads(payload)
    except Exception:  # missing, unreadable or damaged: start again
        return {}
    return table if isinstance(table, dict) else {}


def _store() -> None:
    import marshal
    import zlib

    path = _path()
    if path is None or not _added or _table is None:
        return
    table = _table if len(_table) <= _MAX_ENTRIES else {k: _table[k] for k in _used}
    tmp = path.with_name(f".{path.name}.{os.getpid()}-{os.urandom(4).hex()}.part")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        payload = marshal.dumps(table)
        with open(tmp, "xb") as f:
            f.write(zlib.crc32(payload).to_bytes(4, "big") + payload)
        os.replace(tmp, path)
    except Exception:  # (an unwritable cache is no error)
        with contextlib.suppress(OSError):
            tmp.unlink()


def _exec(source: Any, globals: Any = None, locals: Any = None, /, **kw: Any) -> None:
    """``exec`` for the dataclasses module: compiled code from the table for mechc's
    classes, the builtin for everything else."""
    global _table, _added
    if (kw or not isinstance(source, str) or not isinstance(globals, dict)
            or not str(globals.get("__name__", "")).startswith("mechc.")):
        return builtins.exec(source, globals, locals, **kw)
    if _table is None:
        _table = _load()
        import atexit

        atexit.register(_store)
    code = _table.get(source)
    if not isinstance(code, CodeType):  # (not there, or a damaged entry)
        code = compile(source, "<string>", "exec", dont_inherit=True)  # (no __future__ here)
        _table[source] = code
        _added = True
    _used.add(source)
    return builtins.exec(code, globals, locals)


def install() -> None:
    """Give the dataclasses module the caching ``exec`` (once; idempotent)."""
    import dataclasses

    if getattr(dataclasses, "exec", None) is not _exec:
        dataclasses.exec = _exec  # type: ignore[attr-defined]
