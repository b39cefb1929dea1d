"""Faults while running (issue 12, items 7, 9 and 11).

- Output problems are the user's environment, not a bug: a missing folder, `-o` naming a
  folder, a read-only folder, a full disk (simulated by a write that fails with ENOSPC half
  way, and for real on a tiny tmpfs where root may mount one) give M0702 "cannot write OUT:
  reason", exit 1, the old file intact and no temporary; the API raises ``OutputError`` (an
  ``OSError``) with the same words.
- An interrupt (SIGINT, SIGTERM) at any moment of `mechc animate` is exit 130 (143), the last
  line "mechc: interrupted" (or "terminated"), no traceback and no file; ffmpeg is stopped.
- Degenerate mechanisms and samplings draw: an empty mechanism (with the ground-only warning),
  one point, one sample, one frame, all samples invalid, tiny pictures.
"""

from __future__ import annotations

import dataclasses
import errno
import os
import shutil
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

import mechc
from mechc.cli import main
from mechc.runtime import files
from mechc.runtime.draw.figure import held
from mechc.runtime.files import OutputError

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
FOURBAR = EXAMPLES / "fourbar.mech"
QUICK = ["--steps", "12", "--color", "never", "-q"]

#: (the command's arguments before -o, the output's suffix, further arguments)
WRITERS = {
    "run-npz": (["run", str(FOURBAR), *QUICK], ".npz", []),
    "run-csv": (["run", str(FOURBAR), *QUICK, "--format", "csv"], ".csv", []),
    "animate-gif": (["animate", str(FOURBAR), *QUICK, "--size", "40x30"], ".gif", []),
    "animate-html": (["animate", str(FOURBAR), *QUICK, "--size", "40x30"], ".html", []),
    "animate-png": (["animate", str(FOURBAR), *QUICK, "--size", "40x30", "--frame", "0"],
                    ".png", []),
    "animate-svg": (["animate", str(FOURBAR), *QUICK, "--size", "40x30", "--frame", "0"],
                    ".svg", []),
    "graph-png": (["graph", str(FOURBAR), "--color", "never"], ".png", []),
    "graph-svg": (["graph", str(FOURBAR), "--color", "never"], ".svg", []),
}


def _run(capsys, argv) -> tuple[int, str]:
    capsys.readouterr()
    rc = main(argv)
    return rc, capsys.readouterr().err


def _is_m0702(rc: int, err: str, path: Path | str, reason: str) -> None:
    assert rc == 1, err
    assert f"error[M0702]: cannot write `{path}`: {reason}" in err, err
    assert "help:" in err and "internal error" not in err and "Traceback" not in err


# ---- item 7: output problems ---------------------------------------------------------------

@pytest.mark.parametrize("writer", sorted(WRITERS))
def test_a_missing_folder_is_m0702_before_anything_runs(writer, tmp_path, capsys):
    head, suffix, tail = WRITERS[writer]
    out = tmp_path / "renders" / f"x{suffix}"
    rc, err = _run(capsys, [*head, "-o", str(out), *tail])
    _is_m0702(rc, err, out, f"there is no folder `{out.parent}`")
    assert f"mkdir -p {out.parent}" in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("writer", sorted(WRITERS))
def test_an_output_that_is_a_folder_is_m0702(writer, tmp_path, capsys):
    head, suffix, tail = WRITERS[writer]
    out = tmp_path / f"x{suffix}"
    out.mkdir()
    (out / "keep").write_text("mine")
    rc, err = _run(capsys, [*head, "-o", str(out), *tail])
    _is_m0702(rc, err, out, "it is a folder")
    assert sorted(p.name for p in tmp_path.iterdir()) == [out.name]
    assert (out / "keep").read_text() == "mine"


def test_csv_and_an_npz_name_is_a_usage_error_before_anything_is_written(tmp_path, capsys):
    # (--format csv writes the CSV instead of the .npz: there is no second file to refuse)
    rc, err = _run(capsys, [*WRITERS["run-csv"][0], "-o", str(tmp_path / "x.npz")])
    assert rc == 2 and "--format csv does not write" in err
    assert list(tmp_path.iterdir()) == []


class _FillsUp:
    """A file whose disk fills up after ``room`` bytes: every later write raises ENOSPC."""

    def __init__(self, f, room: int):
        self.f, self.room = f, room

    def write(self, data) -> int:
        n = len(memoryview(data).cast("B"))
        if n > self.room:
            self.f.write(bytes(memoryview(data).cast("B")[:self.room]))
            self.room = 0
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self.room -= n
        return self.f.write(data)

    def __getattr__(self, name):
        return getattr(self.f, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.f.close()


@pytest.fixture
def full_disk(monkeypatch):
    """Every file that mechc writes fills the disk after 300 bytes."""
    real = os.fdopen
    monkeypatch.setattr(files.os, "fdopen", lambda fd, *a, **k: _FillsUp(real(fd, *a, **k),
                                                                        300))


@pytest.mark.parametrize("writer", sorted(WRITERS))
def test_a_disk_that_fills_up_half_way_is_m0702_and_keeps_the_old_file(
        writer, tmp_path, capsys, full_disk):
    head, suffix, tail = WRITERS[writer]
    out = tmp_path / f"x{suffix}"
    out.write_bytes(b"the old file")
    rc, err = _run(capsys, [*head, "-o", str(out), *tail])
    _is_m0702(rc, err, out, "No space left on device")
    assert "free some space" in err
    assert out.read_bytes() == b"the old file"
    assert sorted(p.name for p in tmp_path.iterdir()) == [out.name]


def test_fmt_on_a_full_disk_or_a_read_only_file_is_m0702(tmp_path, capsys, monkeypatch):
    src = tmp_path / "a.mech"
    ugly = FOURBAR.read_text().replace("    ", "  ")
    src.write_text(ugly)
    src.chmod(0o444)
    rc, err = _run(capsys, ["fmt", "--color", "never", str(src)])
    _is_m0702(rc, err, src, "the file is read-only")
    src.chmod(0o644)
    real = os.fdopen
    monkeypatch.setattr(files.os, "fdopen", lambda fd, *a, **k: _FillsUp(real(fd, *a, **k),
                                                                        10))
    rc, err = _run(capsys, ["fmt", "--color", "never", str(src)])
    _is_m0702(rc, err, src, "No space left on device")
    assert src.read_text() == ugly
    assert [p.name for p in tmp_path.iterdir()] == ["a.mech"]


def test_an_mp4_on_a_full_disk_is_m0702(tmp_path, capsys, monkeypatch):
    fake = _fake_ffmpeg(tmp_path, "sys.stdin.buffer.read()\n"
                                  "print('av_interleaved_write_frame(): No space left on "
                                  "device', file=sys.stderr)\nsys.exit(1)")
    monkeypatch.setattr(shutil, "which", lambda name, *a, **k: fake if name == "ffmpeg"
                        else None)
    out = tmp_path / "out" / "x.mp4"
    out.parent.mkdir()
    rc, err = _run(capsys, ["animate", str(FOURBAR), *QUICK, "--size", "40x30", "-o",
                            str(out)])
    _is_m0702(rc, err, out, "No space left on device")
    assert list(out.parent.iterdir()) == []


@pytest.fixture
def fourbar():
    return mechc.load(FOURBAR).simulate(steps=8)


def test_the_api_raises_an_oserror_with_the_same_words(fourbar, tmp_path, full_disk):
    (tmp_path / "d.npz").mkdir()
    with pytest.raises(OutputError, match=r"cannot write `.*d\.npz`: it is a folder") as exc:
        fourbar.save(tmp_path / "d.npz")
    assert isinstance(exc.value, OSError) and exc.value.errno == errno.EISDIR
    missing = tmp_path / "none" / "r.csv"
    with pytest.raises(OSError, match=r"cannot write `.*r\.csv`: there is no folder"):
        fourbar.save_csv(missing)
    for name in ("a.gif", "a.html", "a.npz", "a.csv"):
        with pytest.raises(OutputError, match="No space left on device"):
            if name.endswith(".npz"):
                fourbar.save(tmp_path / name)
            elif name.endswith(".csv"):
                fourbar.save_csv(tmp_path / name)
            else:
                fourbar.animate(tmp_path / name, size=(40, 30))
    with pytest.raises(OutputError, match="No space left on device"):
        fourbar.plot(path=tmp_path / "a.png", size=(40, 30))
    batch = mechc.load(EXAMPLES / "slider_crank.mech").simulate(
        steps=4, params={"r": [25.0, 26.0]})
    with pytest.raises(OutputError, match="No space left on device"):
        batch.save(tmp_path / "b.npz")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.npz"]


def test_output_error_pickles_and_keeps_its_words():
    import pickle

    e = pickle.loads(pickle.dumps(OutputError("a/b.gif", "it is a folder", errno.EISDIR)))
    assert str(e) == "cannot write `a/b.gif`: it is a folder" and e.errno == errno.EISDIR


@pytest.fixture
def tiny_disk(tmp_path):
    """A real 64 KiB tmpfs (root only; skipped elsewhere)."""
    where = tmp_path / "tiny"
    where.mkdir()
    if os.geteuid() != 0 or not shutil.which("mount"):
        pytest.skip("mounting a tmpfs needs root")
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(where)],
                       capture_output=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.decode(errors='replace')}")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], capture_output=True)


def test_a_real_full_disk_and_a_read_only_one(tiny_disk, capsys, monkeypatch):
    out = tiny_disk / "fb.html"
    out.write_bytes(b"old")
    rc, err = _run(capsys, ["animate", str(FOURBAR), "--steps", "120", "--color", "never",
                            "-q", "-o", str(out)])
    _is_m0702(rc, err, out, "No space left on device")
    assert out.read_bytes() == b"old" and os.listdir(tiny_disk) == ["fb.html"]
    r = subprocess.run(["mount", "-o", "remount,ro", str(tiny_disk)], capture_output=True)
    if r.returncode != 0:
        pytest.skip("cannot remount read-only")
    monkeypatch.chdir(tiny_disk)  # the default output goes to an unwritable current folder
    rc, err = _run(capsys, ["run", str(FOURBAR), *QUICK])
    _is_m0702(rc, err, "fourbar.npz", "`.` is on a read-only file system")
    assert "the current folder" not in err or "writable disk" in err


# ---- item 9: interrupts ----------------------------------------------------------------------

def _fake_ffmpeg(tmp_path: Path, body: str) -> str:
    script = tmp_path / "bin" / "ffmpeg"
    script.parent.mkdir(exist_ok=True)
    script.write_text(f"#!{sys.executable}\nimport sys\n{body}\n")
    script.chmod(0o755)
    return str(script)


def test_held_defers_an_interrupt_to_the_end_of_the_block():
    done = []
    with pytest.raises(KeyboardInterrupt), held():
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)  # (Python runs its handlers between bytecodes: here)
        done.append("the block ran to its end")
    assert done == ["the block ran to its end"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_an_error_raised_while_an_interrupt_unwinds_is_the_interrupt(monkeypatch, capsys):
    from mechc.cli import plan

    def run(args):
        try:
            raise KeyboardInterrupt
        finally:
            raise ValueError("Invalid affine transformation matrix")

    monkeypatch.setattr(plan, "run", run)
    rc, err = _run(capsys, ["plan", str(FOURBAR)])
    assert rc == 130 and err == "mechc: interrupted\n"


def test_an_interrupt_while_the_options_are_built_is_one_line(monkeypatch, capsys):
    """The first moments of a process on a loaded machine are the CLI's options being built:
    an interrupt there was a traceback from inside argparse and exit -2 (seen under load)."""
    import mechc.cli as cli

    def build_parser():
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "build_parser", build_parser)
    rc, err = _run(capsys, ["check", str(FOURBAR)])
    assert rc == 130 and err == "mechc: interrupted\n"


@pytest.mark.parametrize("writer", ["atomic_write", "atomic_path"])
def test_an_interrupt_just_after_the_temporary_is_made_leaves_nothing(writer, tmp_path,
                                                                      monkeypatch):
    """Python raises a pending KeyboardInterrupt as the next Python function starts: one that
    came just after the temporary was created, as ``_commit`` started, left the `.part` file
    behind (seen under load in the test below, a PNG interrupted at that moment)."""
    def commit(*args, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(files, "_commit", commit)
    out = tmp_path / "out.png"
    with pytest.raises(KeyboardInterrupt):
        if writer == "atomic_write":
            files.atomic_write(out, lambda f: f.write(b"x"))
        else:
            files.atomic_path(out, lambda name: Path(name).write_bytes(b"x"))
    assert list(tmp_path.iterdir()) == []


def _wait_for(predicate, timeout: float = 20.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.01)
    return False


@pytest.mark.parametrize("suffix, moment, signum", [
    (".gif", "early", signal.SIGINT),
    (".gif", "frames", signal.SIGINT),
    (".gif", "frames", signal.SIGTERM),
    (".html", "frames", signal.SIGINT),
    (".png", "frames", signal.SIGINT),
    (".mp4", "frames", signal.SIGINT),
    (".mp4", "encoding", signal.SIGINT),
    (".mp4", "encoding", signal.SIGTERM),
])
def test_an_interrupt_at_any_moment_is_exit_130_and_no_file(suffix, moment, signum, tmp_path):
    marks = tmp_path / "marks"
    marks.mkdir()
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    fake = _fake_ffmpeg(tmp_path, f"""import os, time
open({str(marks / 'pid')!r}, 'w').write(str(os.getpid()))
data = sys.stdin.buffer.read()
open(sys.argv[-1], 'wb').write(data[:100])
open({str(marks / 'encoding')!r}, 'w').close()
time.sleep(30)""")
    env = dict(os.environ, PATH=f"{Path(fake).parent}{os.pathsep}{os.environ['PATH']}")
    env.pop("MECHC_BACKTRACE", None)
    out = out_dir / f"leg{suffix}"
    args = [sys.executable, "-m", "mechc", "animate", str(EXAMPLES / "jansen_leg.mech"),
            "-o", str(out), "--color", "never", "--size", "200x150"]
    if suffix == ".png":  # one still, large enough to take a while in matplotlib
        args += ["--frame", "0.5", "--size", "3000x2000"]
    elif moment == "encoding":
        args += ["--steps", "200"]
    else:
        args += ["--steps", "4000", "--frames", "2000"]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
                            cwd=tmp_path)
    try:
        if moment == "early":
            time.sleep(0.3)
        elif moment == "encoding":
            assert _wait_for(lambda: (marks / "encoding").exists()), "ffmpeg never finished"
        elif suffix == ".mp4":
            assert _wait_for(lambda: (marks / "pid").exists())
            time.sleep(0.3)
        elif suffix == ".gif":  # the frames stream into the temporary
            assert _wait_for(lambda: any(p.stat().st_size > 2000 for p in out_dir.iterdir()))
        elif suffix == ".png":  # matplotlib is writing the still into the temporary
            assert _wait_for(lambda: any(out_dir.iterdir()))
        else:  # the HTML player's frames are drawn in memory
            time.sleep(1.5)
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
        proc.wait()
    text = err.decode("utf-8", "replace")
    assert proc.returncode == (130 if signum == signal.SIGINT else 143), text
    assert text.strip().splitlines()[-1] == ("mechc: interrupted" if signum == signal.SIGINT
                                             else "mechc: terminated"), text
    assert "Traceback" not in text and "internal error" not in text, text
    assert list(out_dir.iterdir()) == []
    if (marks / "pid").exists():  # ffmpeg was stopped, not left to finish
        pid = int((marks / "pid").read_text())
        assert _wait_for(lambda: not Path(f"/proc/{pid}").exists(), 5.0), "ffmpeg still runs"


# ---- item 11: degenerate mechanisms and samplings --------------------------------------------

EMPTY = "mechanism e {}\n"
GROUND_ONLY = "mechanism g {\n    ground O = (0, 0)\n}\n"


@pytest.mark.parametrize("text", [EMPTY, GROUND_ONLY])
def test_an_empty_mechanism_draws_and_warns_as_a_ground_only_one(text, tmp_path, capsys):
    src = tmp_path / "m.mech"
    src.write_text(text)
    rc, err = _run(capsys, ["check", "--color", "never", str(src)])
    assert rc == 0 and "warning[M0306]" in err and "it is a rigid structure" in err
    commands = [["run", "-o", "m.npz"], ["run", "--steps", "1", "-o", "m1.npz"], ["plan"],
                ["graph", "-o", "m.png"], ["animate", "-o", "m.gif"],
                ["animate", "-o", "m.html", "--frames", "1"],
                ["animate", "-o", "m.png", "--frame", "0", "--size", "16x16"],
                ["animate", "-o", "m.svg", "--frame", "0"],
                ["animate", "-o", "m1.gif", "--steps", "1", "--size", "16x8192"]]
    for cmd in commands:
        argv = [cmd[0], str(src), "--color", "never", *cmd[1:]]
        argv = [str(tmp_path / a) if b == "-o" else a for b, a in zip([""] + argv, argv)]
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            rc, err = _run(capsys, argv)
        assert rc == 0, (cmd, err)
        assert "internal error" not in err and "Warning" not in err, (cmd, err)


def test_one_sample_one_frame_and_no_valid_sample_draw_through_the_api(fourbar, tmp_path):
    one = dataclasses.replace(fourbar, P=fourbar.P[:1], Phi=fourbar.Phi[:, :1],
                              valid=fourbar.valid[:1], wheel_angles=fourbar.wheel_angles[:1])
    none = dataclasses.replace(fourbar, P=np.full_like(fourbar.P, np.nan),
                               valid=np.zeros_like(fourbar.valid))
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        for k, res in enumerate((one, none, fourbar)):
            for suffix in (".gif", ".html"):
                res.animate(tmp_path / f"{k}{suffix}", size=(16, 16), frames=1)
            res.plot(path=tmp_path / f"{k}.png", size=(16, 16))
            res.plot(path=tmp_path / f"{k}.svg")
    assert len(list(tmp_path.iterdir())) == 12


def test_one_frame_is_said_in_the_singular(tmp_path, capsys):
    capsys.readouterr()
    rc = main(["animate", str(FOURBAR), "--steps", "3", "--frames", "1", "--size", "32x32",
               "-o", str(tmp_path / "a.gif")])
    assert rc == 0 and "1 frame," in capsys.readouterr().out


# ---- numpy's warnings: never a path inside the package on a user's screen --------------------

HUGE = """\
mechanism m {
    ground O2 = (0, 0)
    ground O4 = (6e307, 0)
    joint  A  = (0, 2e307)
    joint  B  = intersect(circle(A, 7e307), circle(O4, 5e307), left)
    link crank   = [O2, A]
    link coupler = [A, B]
    link rocker  = [O4, B]
    drive motor rotary at O2 from ground to A { speed 60 rpm }
}
"""


def test_numpy_warnings_inside_mechc_do_not_reach_the_cli_user(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("MECHC_BACKTRACE", raising=False)
    src = tmp_path / "huge.mech"
    src.write_text(HUGE)
    with warnings.catch_warnings(record=True) as shown:
        warnings.simplefilter("always")
        for argv in (["run", "-o", str(tmp_path / "h.npz")],
                     ["animate", "--size", "32x32", "-o", str(tmp_path / "h.gif")]):
            _, err = _run(capsys, [argv[0], str(src), "--steps", "8", "--allow-partial",
                                   "-q", "--color", "never", *argv[1:]])
            assert "Warning" not in err and "mechc/" not in err, err
    assert [f"{w.filename}:{w.lineno}: {w.message}" for w in shown] == []


@pytest.mark.parametrize("scale", [1e-200, 1e-150, 1.0, 1e150, 1e200, 1e250, 1e300])
def test_huge_and_tiny_mechanisms_draw_without_warnings(fourbar, scale, tmp_path):
    from mechc.runtime.draw.scene import convex_hull

    P = (fourbar.P - fourbar.P.mean()) * scale
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert convex_hull(P[0]) == convex_hull(fourbar.P[0] - fourbar.P.mean())
        dataclasses.replace(fourbar, P=P).animate(tmp_path / "a.gif", size=(32, 32))


def test_a_mechanism_too_large_for_double_precision_is_refused_in_words(fourbar):
    from mechc.runtime.draw import TooLargeToDraw

    P = (fourbar.P - fourbar.P.mean()) * 1e306
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(TooLargeToDraw, match="too large to be drawn"):
            dataclasses.replace(fourbar, P=P).plot()


def test_a_huge_picture_takes_its_palette_from_a_sample_of_its_pixels():
    """(8192x8192 spent 50 s and 4 GB on the palette alone.) The strided sample keeps the flat
    colours exact, and a colour it missed still finds its nearest entry."""
    from mechc.runtime.draw.gif import Quantizer

    frame = np.full((1500, 1500, 4), 255, np.uint8)
    colours = [(0, 114, 178), (230, 159, 0), (0, 158, 115), (213, 94, 0)]
    for k, c in enumerate(colours):
        frame[300 * k:300 * k + 200, :, :3] = c
    frame[1499, 1499, :3] = (1, 113, 179)  # one pixel, off the sample's grid
    quantize = Quantizer([frame])
    rgb = np.asarray(quantize(frame).convert("RGB"))
    for k, c in enumerate(colours):
        assert tuple(rgb[300 * k + 5, 7]) == c
    assert tuple(rgb[1499, 1499]) == colours[0]


def _drop_dac_override() -> None:
    """In a child: give up root's right to write anywhere (Linux capabilities)."""
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    for cap in (1, 2):  # CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH
        if libc.prctl(24, cap, 0, 0, 0) != 0:  # PR_CAPBSET_DROP
            raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP) failed")


def test_an_unwritable_current_folder_is_m0702(tmp_path):
    folder = tmp_path / "shared"
    folder.mkdir()
    (folder / "fourbar.npz").write_bytes(b"old")
    folder.chmod(0o555)
    root = hasattr(os, "geteuid") and os.geteuid() == 0
    if root and not sys.platform.startswith("linux"):
        pytest.skip("dropping root's write permission needs Linux capabilities")
    env = {k: v for k, v in os.environ.items() if k != "MECHC_BACKTRACE"}
    try:
        r = subprocess.run([sys.executable, "-m", "mechc", "run", str(FOURBAR), "--steps", "4",
                            "-q", "--color", "never"], cwd=folder, capture_output=True,
                           text=True, env=env, timeout=120,
                           preexec_fn=_drop_dac_override if root else None)
    finally:
        folder.chmod(0o755)
    if root and "Operation not permitted" in r.stderr:
        pytest.skip("cannot drop CAP_DAC_OVERRIDE here")
    _is_m0702(r.returncode, r.stderr, "fourbar.npz", "no permission to write in `.`")
    assert "write permission on the current folder" in r.stderr
    assert sorted(p.name for p in folder.iterdir()) == ["fourbar.npz"]
    assert (folder / "fourbar.npz").read_bytes() == b"old"


@pytest.mark.parametrize("interrupt, code", [("KeyboardInterrupt", 130), ("Terminated", 143)])
def test_graph_interrupted_while_writing_leaves_nothing(interrupt, code, tmp_path, capsys,
                                                       monkeypatch):
    import matplotlib.figure

    import mechc.cli as cli

    exc = KeyboardInterrupt if interrupt == "KeyboardInterrupt" else cli.Terminated

    def savefig(self, f, **kw):
        f.write(b"half a picture")
        raise exc

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig)
    out = tmp_path / "g.png"
    rc, err = _run(capsys, ["graph", str(FOURBAR), "-o", str(out), "--color", "never"])
    assert rc == code and err.endswith(("mechc: interrupted\n", "mechc: terminated\n"))
    assert list(tmp_path.iterdir()) == []


def test_an_output_error_is_also_the_oserror_of_its_errno(fourbar, tmp_path):
    import pickle

    with pytest.raises(IsADirectoryError):
        fourbar.save(tmp_path)
    with pytest.raises(FileNotFoundError, match="there is no folder"):
        files.atomic_write(tmp_path / "none" / "a.bin", lambda f: f.write(b"x"))
    ro = tmp_path / "ro.mech"
    ro.write_text("x")
    ro.chmod(0o444)
    with pytest.raises(PermissionError) as exc:
        files.replace_contents(ro, b"y")
    again = pickle.loads(pickle.dumps(exc.value))
    assert type(again) is type(exc.value) and str(again) == str(exc.value)
    assert isinstance(again, OutputError)


def test_a_folder_that_takes_no_new_files_is_not_told_to_be_created(capsys):
    """/proc exists but refuses new files (ENOENT): the help must not say `mkdir -p /proc`."""
    from mechc.cli import main

    if not Path("/proc").is_dir():
        pytest.skip("no /proc here")
    code = main(["run", str(EXAMPLES / "fourbar.mech"), "-o", "/proc/mechc-probe.npz", "-q"])
    err = capsys.readouterr().err
    assert code == 1 and "M0702" in err
    assert "mkdir" not in err and "takes no new files" in err


# ---- an interrupt while the command line is still being imported ------------------------------

@pytest.mark.parametrize("raised, code, line", [
    (KeyboardInterrupt, 130, "mechc: interrupted"),
    ("terminated", 143, "mechc: terminated"),
])
def test_an_interrupt_while_the_cli_is_imported_is_the_cli_s_answer(raised, code, line,
                                                                     monkeypatch, capsys):
    import builtins

    from mechc import _entry

    exc = _entry._Terminated if raised == "terminated" else raised
    real = builtins.__import__

    def importing(name, globals=None, locals=None, fromlist=(), level=0):
        if level == 1 and name == "cli" and (globals or {}).get("__name__") == "mechc._entry":
            raise exc
        return real(name, globals, locals, fromlist, level)

    monkeypatch.setattr(builtins, "__import__", importing)
    assert _entry.main() == code
    assert capsys.readouterr().err == line + "\n"
    assert signal.getsignal(signal.SIGTERM) is not _entry._on_term  # put back
