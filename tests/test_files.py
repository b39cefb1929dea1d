"""`mechc.runtime.files`: the one atomic writer, its permissions, its clean-up and its threads."""

from __future__ import annotations

import errno
import os
import threading
from pathlib import Path

import pytest

from mechc.runtime.files import OutputError, atomic_path, atomic_write, replace_contents


@pytest.fixture
def umask_027():
    old = os.umask(0o027)
    try:
        yield 0o027
    finally:
        os.umask(old)


def test_new_file_gets_the_permissions_of_an_ordinary_new_file(tmp_path, umask_027):
    out = tmp_path / "a.bin"
    atomic_write(out, lambda f: f.write(b"data"))
    assert out.read_bytes() == b"data"
    assert out.stat().st_mode & 0o777 == 0o640
    assert os.listdir(tmp_path) == ["a.bin"]


def test_explicit_mode(tmp_path):
    out = tmp_path / "a.bin"
    atomic_write(out, lambda f: f.write(b"x"), mode=0o600)
    assert out.stat().st_mode & 0o777 == 0o600


@pytest.mark.parametrize("exc", [RuntimeError("boom"), KeyboardInterrupt(), OSError(28, "full")])
def test_a_failing_write_leaves_the_old_file_and_no_temporary(tmp_path, exc):
    out = tmp_path / "a.bin"
    out.write_bytes(b"old")

    def write(f):
        f.write(b"partial")
        raise exc

    with pytest.raises(type(exc)):
        atomic_write(out, write)
    assert out.read_bytes() == b"old"
    assert os.listdir(tmp_path) == ["a.bin"]


def test_atomic_path_hands_over_a_name_with_the_suffix(tmp_path, umask_027):
    out = tmp_path / "movie.mp4"
    seen = []

    def write(name: str):
        seen.append(name)
        assert Path(name).exists() and Path(name).parent == tmp_path
        Path(name).write_bytes(b"frames")

    atomic_path(out, write)
    assert seen[0].endswith(".mp4")
    assert out.read_bytes() == b"frames"
    assert out.stat().st_mode & 0o777 == 0o640
    assert os.listdir(tmp_path) == ["movie.mp4"]


def test_atomic_path_cleans_up_on_failure(tmp_path):
    def write(name: str):
        Path(name).write_bytes(b"half")
        raise RuntimeError("encoder died")

    with pytest.raises(RuntimeError):
        atomic_path(tmp_path / "movie.mp4", write)
    assert os.listdir(tmp_path) == []


def test_concurrent_writers_under_a_umask(tmp_path, umask_027):
    """Many threads writing at once: every file whole, every mode from the umask, no leftovers
    (the umask is never touched, so no thread sees another's temporary umask)."""
    errors: list[BaseException] = []

    def work(k: int) -> None:
        try:
            for j in range(20):
                data = bytes([k, j]) * 1000
                atomic_write(tmp_path / f"f{k}.bin", lambda f, data=data: f.write(data))
                atomic_write(tmp_path / "shared.bin", lambda f, k=k: f.write(bytes([k]) * 5000))
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert os.umask(0o027) == 0o027
    names = sorted(os.listdir(tmp_path))
    assert names == sorted([f"f{k}.bin" for k in range(8)] + ["shared.bin"])
    for k in range(8):
        p = tmp_path / f"f{k}.bin"
        assert p.read_bytes() == bytes([k, 19]) * 1000
        assert p.stat().st_mode & 0o777 == 0o640
    shared = (tmp_path / "shared.bin").read_bytes()
    assert len(shared) == 5000 and len(set(shared)) == 1


def test_replace_contents_keeps_mode_and_writes_through_a_symlink(tmp_path):
    real = tmp_path / "real.mech"
    real.write_bytes(b"old")
    real.chmod(0o751)
    link = tmp_path / "link.mech"
    link.symlink_to(real)
    replace_contents(link, b"new")
    assert link.is_symlink()
    assert real.read_bytes() == b"new"
    assert real.stat().st_mode & 0o777 == 0o751


def test_replace_contents_refuses_a_read_only_file(tmp_path):
    f = tmp_path / "ro.mech"
    f.write_bytes(b"keep")
    f.chmod(0o444)
    with pytest.raises(OutputError, match="the file is read-only") as exc:
        replace_contents(f, b"new")
    assert exc.value.errno == errno.EACCES
    assert f.read_bytes() == b"keep"


def _dead_pid() -> int:
    """The pid of a process that has exited (and been reaped)."""
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_leftovers_of_a_killed_writer_are_removed_by_the_next_write(tmp_path):
    """A SIGKILLed process cannot clean up; its temporaries carry its pid, and the next write
    to the same target removes them — and only them."""
    dead = _dead_pid()
    stale = [tmp_path / f".a.npz.{dead}-1-0123abcd.part",
             tmp_path / f".movie.mp4.{dead}-7-deadbeef.part.mp4"]
    live = tmp_path / f".a.npz.{os.getpid()}-1-feedf00d.part"  # a running writer's
    other = tmp_path / f".b.npz.{dead}-1-0123abcd.part"  # another target's
    unrelated = tmp_path / ".a.npz.notes"
    for f in [*stale, live, other, unrelated]:
        f.write_bytes(b"x" * 10)
    atomic_write(tmp_path / "a.npz", lambda f: f.write(b"new"))
    assert not stale[0].exists()
    assert stale[1].exists()  # only the target written is cleaned
    atomic_path(tmp_path / "movie.mp4", lambda name: Path(name).write_bytes(b"m"))
    assert not stale[1].exists()
    assert live.exists() and other.exists() and unrelated.exists()


def test_a_real_sigkill_leaves_a_temporary_that_the_next_write_cleans(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    target = tmp_path / "big.bin"
    code = (
        "import sys, time\n"
        "from mechc.runtime.files import atomic_write\n"
        "def write(f):\n"
        "    f.write(b'x' * 1000); f.flush(); print('writing', flush=True); time.sleep(60)\n"
        f"atomic_write({str(target)!r}, write)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE)
    assert proc.stdout is not None
    assert proc.stdout.readline().strip() == b"writing"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    time.sleep(0.05)
    left = [p for p in tmp_path.iterdir() if p.name.startswith(".big.bin.")]
    assert len(left) == 1 and not target.exists()
    atomic_write(target, lambda f: f.write(b"whole"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["big.bin"]
