"""Writing files atomically: the one place every file mechc writes goes through.

Results (`.npz`, `.csv`), pictures and animations, the constraint-graph drawing and the sources
that `mechc fmt` rewrites are all written to a temporary file beside the target and renamed
into place, so a reader sees the old file or the whole new one, and a failing or interrupted
run (an exception, Ctrl-C, a full disk) leaves no partial file and no temporary behind. The
file and the rename are also fsynced (durable against a crash of the machine), except where
the caller asks for ``sync=False``: result files, which their run can write again
(docs/results.md, "Durability").

The temporary file is created with `O_CREAT | O_EXCL` and mode 0o666, so the kernel applies
the process's umask exactly as it does for an ordinary new file. Nothing here reads or sets
the process-wide umask, so writes from several threads at once are safe; each temporary
name is unique (process id, thread id and a random part), and a name that exists is never
reused.

A process killed outright (SIGKILL, a power cut) cannot clean up. Its temporaries are
recognisable by their name, `.<target>.<pid>-<thread>-<random>.part[<suffix>]`, and the next
write to the same target removes those whose process no longer runs.

What goes wrong while writing is the user's environment, not a bug: a full disk, a read-only
or unwritable folder, a missing folder, an output path that names a folder. Every such
``OSError`` comes out of these functions as :class:`OutputError` (an ``OSError`` with the errno
kept), whose text is "cannot write `OUT`: reason"; the CLI reports it as M0702, and the API lets
it through as it is. The old file, if any, is left as it was.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import threading
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

__all__ = ["OutputError", "atomic_path", "atomic_write", "check_writable", "output_error",
           "remove_stale_temporaries", "replace_contents"]

_FLAGS = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0) \
    | getattr(os, "O_NOFOLLOW", 0)


class OutputError(OSError):
    """A file could not be written because of where it goes (a full disk, a read-only or
    unwritable folder, no such folder, a folder in the way): ``filename`` is the path asked
    for, ``strerror`` the reason, ``errno`` the system's error number (or None). Its text is
    "cannot write `OUT`: reason"."""

    def __init__(self, path: str | Path, reason: str, code: int | None = None):
        super().__init__(code, reason, str(path))

    def __str__(self) -> str:
        return f"cannot write `{self.filename}`: {self.strerror}"

    def __reduce__(self):  # (OSError's would pass the arguments in the wrong order)
        return (type(self), (self.filename, self.strerror, self.errno))


# OutputError is also the OSError subclass of its errno, so `except PermissionError` and the
# like keep working: `output_error` picks the class.
class OutputIsAFolder(OutputError, IsADirectoryError):
    """OutputError: the path names a folder."""


class OutputFolderMissing(OutputError, FileNotFoundError):
    """OutputError: there is no folder to write in."""


class OutputNotPermitted(OutputError, PermissionError):
    """OutputError: the folder (or the file) may not be written."""


class OutputNotAFolder(OutputError, NotADirectoryError):
    """OutputError: what should be the folder is a file."""


_KINDS: dict[int, type[OutputError]] = {
    errno.EISDIR: OutputIsAFolder, errno.ENOENT: OutputFolderMissing,
    errno.EACCES: OutputNotPermitted, errno.EPERM: OutputNotPermitted,
    errno.ENOTDIR: OutputNotAFolder}


def output_error(path: str | Path, reason: str, code: int | None = None) -> OutputError:
    """The OutputError for ``path`` (of the OSError subclass that ``code`` names)."""
    return _KINDS.get(code or 0, OutputError)(path, reason, code)


def _reason(exc: OSError, path: Path) -> str:
    """The reason a write failed, in words: the system's, or plainer ones for a folder in the
    way or no folder to write in."""
    folder = path.parent if str(path.parent) else Path(".")
    if exc.errno in (errno.EISDIR, errno.ENOTEMPTY, errno.EEXIST) and path.is_dir():
        return "it is a folder"
    if exc.errno == errno.ENOENT and not folder.is_dir():
        return f"there is no folder `{folder}` to write `{path.name}` in"
    if exc.errno == errno.ENOTDIR and not folder.is_dir():
        return f"`{folder}` is not a folder"
    return exc.strerror or str(exc)


def _as_output_error(exc: OSError, path: Path) -> OutputError:
    if isinstance(exc, OutputError):
        return exc
    return output_error(path, _reason(exc, path), exc.errno)


def check_writable(path: str | Path) -> OutputError | None:
    """Why ``path`` cannot be written, found before any work is done (so that a long run does
    not end in a refusal), or None when it looks writable: no folder to write in, the path a
    folder, a folder that may not be written. The write itself can still fail (a full disk);
    it then raises :class:`OutputError` too."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        return output_error(path, "it is a folder", errno.EISDIR)
    if not folder.exists():
        return output_error(path, f"there is no folder `{folder}` to write `{path.name}` in",
                            errno.ENOENT)
    if not folder.is_dir():
        return output_error(path, f"`{folder}` is not a folder", errno.ENOTDIR)
    if not os.access(folder, os.W_OK | os.X_OK):
        try:
            readonly = bool(os.statvfs(folder).f_flag & os.ST_RDONLY)
        except (OSError, AttributeError):
            readonly = False
        if readonly:
            return output_error(path, f"`{folder}` is on a read-only file system", errno.EROFS)
        return output_error(path, f"no permission to write in `{folder}`", errno.EACCES)
    return None


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    except OSError:
        return True
    return True


def remove_stale_temporaries(path: str | Path) -> list[Path]:
    """Remove the temporaries of earlier writes to ``path`` whose process is gone (killed
    before it could clean up); return what was removed. Temporaries of running processes,
    this one's included, are left alone."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    pattern = re.compile(rf"\.{re.escape(path.name)}\.(\d+)-\d+-[0-9a-f]{{8}}\.part(\.\w+)?")
    removed: list[Path] = []
    try:
        entries = os.listdir(folder)
    except OSError:
        return removed
    for entry in entries:
        m = pattern.fullmatch(entry)
        if m is None:
            continue
        pid = int(m.group(1))
        if pid == os.getpid() or _running(pid):
            continue
        try:
            (folder / entry).unlink()
        except OSError:
            continue
        removed.append(folder / entry)
    return removed


def _create_temporary(path: Path, suffix: str, mode: int | None) -> tuple[int, Path]:
    try:
        return _open_temporary(path, suffix, mode)
    except OSError as exc:
        raise _as_output_error(exc, path) from None


def _open_temporary(path: Path, suffix: str, mode: int | None) -> tuple[int, Path]:
    folder = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise output_error(path, "it is a folder", errno.EISDIR)
    remove_stale_temporaries(path)
    while True:  # (os.urandom, not secrets: importing secrets costs a cold start 5 ms)
        name = (f".{path.name}.{os.getpid()}-{threading.get_ident()}-{os.urandom(4).hex()}"
                f".part{suffix}")
        tmp = folder / name
        try:
            fd = os.open(tmp, _FLAGS, 0o666)
        except FileExistsError:
            continue
        except BaseException:  # (an interrupt as the open returns: the file is ours)
            _unlink_quietly(tmp)
            raise
        if mode is not None:
            try:
                os.fchmod(fd, mode)
            except BaseException:
                os.close(fd)
                _unlink_quietly(tmp)
                raise
        return fd, tmp


def _sync_folder(folder: Path) -> None:
    """Make the rename durable (best effort: not every file system opens folders)."""
    try:
        fd = os.open(folder if str(folder) else ".", os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _commit(tmp: Path, path: Path, fill: Callable[[], object], sync: bool = True) -> None:
    """Run ``fill`` (which writes ``tmp``, and fsyncs it when ``sync``), rename ``tmp`` over
    ``path`` and (``sync``) make the rename durable; on an ``OSError`` remove ``tmp`` and raise
    :class:`OutputError` (an interruption or any other exception: the callers, whose handler
    also covers the moment before this function starts, remove ``tmp``)."""
    try:
        fill()
        os.replace(tmp, path)
    except OSError as exc:
        _unlink_quietly(tmp)
        raise _as_output_error(exc, path) from None
    if sync:
        _sync_folder(path.parent)


def _unlink_quietly(tmp: Path) -> None:
    with contextlib.suppress(OSError):
        tmp.unlink(missing_ok=True)


def atomic_write(path: str | Path, write: Callable[[BinaryIO], object],
                 mode: int | None = None, *, sync: bool = True) -> None:
    """Call ``write(file)`` on a temporary binary file beside ``path``, flush and (``sync``)
    fsync it, then rename it into place. The file gets permission bits ``mode``, or by default
    those of an ordinary new file (0o666 less the umask).

    Without ``sync`` the file is as safe from a failing, interrupted or killed writer (the
    rename comes after the last byte), but not from a crash of the machine: the rename may
    then reach the disk before the data, leaving an empty or short file under the name (what
    ``numpy.savez`` and most writers of data give). Results, which their run writes again,
    are written so; a user's own text (`mechc fmt`) is always synced."""
    path = Path(path)
    fd, tmp = _create_temporary(path, "", mode)

    def fill() -> None:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            if sync:
                os.fsync(f.fileno())

    try:  # (here, not in a helper: an interrupt is raised as the next Python function starts)
        _commit(tmp, path, fill, sync)
    except BaseException:  # one just after the temporary was made, before _commit's own
        _unlink_quietly(tmp)
        raise


def atomic_path(path: str | Path, write: Callable[[str], object],
                mode: int | None = None) -> None:
    """Call ``write(tmp)`` with the name of a temporary file beside ``path`` that has the same
    suffix (for programs that write by name and choose the format from it, such as ffmpeg),
    then rename it into place. The temporary file exists, empty, when ``write`` is called."""
    path = Path(path)
    fd, tmp = _create_temporary(path, path.suffix, mode)

    def fill() -> None:
        write(str(tmp))
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())

    try:  # (as in atomic_write)
        os.close(fd)
        _commit(tmp, path, fill)
    except BaseException:
        _unlink_quietly(tmp)
        raise


def replace_contents(path: str | Path, data: bytes) -> None:
    """Replace an existing file's contents with ``data`` atomically, keeping its permission
    bits and writing through a symlink rather than over it. A file that may not be written,
    or is marked read-only, is refused with :class:`OutputError` (root too keeps off it, as
    an editor would)."""
    target = Path(os.path.realpath(path))
    try:
        st_mode = target.stat().st_mode & 0o7777
    except OSError as exc:
        raise _as_output_error(exc, Path(path)) from None
    if not os.access(target, os.W_OK) or not st_mode & 0o222:
        raise output_error(path, "the file is read-only", errno.EACCES)
    atomic_write(target, lambda f: f.write(data), mode=st_mode)
