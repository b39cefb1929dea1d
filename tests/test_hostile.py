"""What a hostile user found in the command line and its caches (issue 13's follow-ups): a
damaged cache file that still loads, a standard output that is full or closed. Each test
failed before its fix."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FOURBAR = ROOT / "examples" / "fourbar.mech"


# ---- a damaged cache never changes behaviour ------------------------------------------------


def test_a_dataclass_table_with_flipped_bits_is_not_used(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "MECHC_NO_CACHE")}
    env["XDG_CACHE_HOME"] = str(tmp_path)
    fill = [sys.executable, "-c", "import mechc._dataclass_cache as d; d.install(); "
            "import mechc.compiler.ast"]
    subprocess.run(fill, env=env, check=True, timeout=120)
    (path,) = (tmp_path / "mechc").glob("dataclasses-*")
    good = path.read_bytes()
    stored = _load_with(path, good)
    assert len(stored) > 100, "the table just written is read back"
    changed = 0
    for i in range(0, len(good), max(1, len(good) // 400)):  # one byte damaged at a time
        damaged = bytearray(good)
        damaged[i] ^= 0x01
        got = _load_with(path, bytes(damaged))
        changed += sum(key not in stored or code != stored[key] for key, code in got.items())
    assert changed == 0, f"{changed} damaged entries were taken from the table"


def _load_with(path: Path, content: bytes) -> dict:
    from mechc import _dataclass_cache

    path.write_bytes(content)
    old = os.environ.get("XDG_CACHE_HOME")
    os.environ["XDG_CACHE_HOME"] = str(path.parent.parent)
    try:
        return _dataclass_cache._load()
    finally:
        if old is None:
            del os.environ["XDG_CACHE_HOME"]
        else:
            os.environ["XDG_CACHE_HOME"] = old


# ---- a standard output that is full or closed ------------------------------------------------


def _env() -> dict[str, str]:
    return {k: v for k, v in os.environ.items() if k != "MECHC_BACKTRACE"}


def _mechc_sh(redirect: str, *args: str) -> subprocess.CompletedProcess:
    """`mechc ARGS REDIRECT` through the shell (so that a descriptor can be closed)."""
    words = " ".join(f"'{a}'" for a in args)
    return subprocess.run(["sh", "-c", f"'{sys.executable}' -m mechc {words} {redirect}"],
                          capture_output=True, text=True, env=_env(), cwd=ROOT, timeout=120)


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full")
@pytest.mark.parametrize("args", [("check", str(FOURBAR)),
                                  ("plan", "--format", "json", str(FOURBAR)),
                                  ("fmt", str(FOURBAR), "--diff")])
def test_a_full_standard_output_is_one_line_and_exit_1(args):
    proc = _mechc_sh(">/dev/full", *args)
    assert "internal error" not in proc.stderr and "Traceback" not in proc.stderr
    if args[0] == "fmt" and proc.returncode == 0:  # (nothing to print: nothing lost)
        return
    assert proc.returncode == 1, proc.stderr
    assert proc.stderr.strip().splitlines()[-1] == (
        "mechc: cannot write to standard output: No space left on device")


@pytest.mark.parametrize("args", [("check", str(FOURBAR)),
                                  ("plan", "--format", "json", str(FOURBAR))])
def test_a_closed_standard_output_is_one_line_and_exit_1(args):
    proc = _mechc_sh(">&-", *args)
    assert "Traceback" not in proc.stderr and "internal error" not in proc.stderr
    assert proc.returncode == 1, proc.stderr
    assert proc.stderr.strip() == "mechc: cannot write to standard output: it is closed"


def test_a_closed_standard_error_sends_nothing_to_standard_output():
    ok = _mechc_sh("2>&-", "check", str(FOURBAR))
    assert ok.returncode == 0 and ok.stdout.startswith(str(FOURBAR)), ok.stdout
    bad = _mechc_sh("2>&-", "check", str(ROOT / "no-such-file.mech"))
    assert bad.returncode == 2 and bad.stdout == ""


def test_a_closed_standard_output_leaves_the_descriptor_to_no_file(tmp_path):
    """With descriptor 1 closed, the result file must not be opened as descriptor 1 (where a
    stray write to standard output would land in it): it is the same file as without."""
    out = tmp_path / "x.csv"
    proc = _mechc_sh(">&-", "run", str(FOURBAR), "-q", "-o", str(out))
    assert "Traceback" not in proc.stderr, proc.stderr
    ref = tmp_path / "y.csv"
    subprocess.run([sys.executable, "-m", "mechc", "run", str(FOURBAR), "-q", "-o", str(ref)],
                   check=True, env=_env(), timeout=120)
    assert out.read_bytes() == ref.read_bytes()


# ---- a result file whose arrays do not fit together -----------------------------------------


def _tampered(tmp_path: Path, batch: bool) -> list[tuple[str, str, Path]]:
    import mechc

    if batch:
        m = mechc.load(ROOT / "examples" / "belt_drive.mech")
        r = m.simulate(steps=5, params={"r1": [15, 16]})
    else:
        r = mechc.load(FOURBAR).simulate(steps=5)
    good = tmp_path / "good.npz"
    r.save(good)
    import numpy as np

    with np.load(good, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    out = []
    for key in arrays:
        if key == "metadata":
            continue
        for how, value in [("a scalar", np.array(1.0)), ("text", np.array("x")),
                           ("a wrong shape", np.zeros((2, 3, 4, 5))),
                           ("one sample less", arrays[key][..., :-1])]:
            path = tmp_path / f"{key}-{len(out)}.npz"
            np.savez(path, **{**arrays, key: value})
            out.append((key, how, path))
    return out


@pytest.mark.parametrize("batch", [False, True], ids=["result", "batch"])
def test_a_result_file_whose_arrays_do_not_fit_is_a_result_file_error(tmp_path, batch):
    import mechc

    for key, how, path in _tampered(tmp_path, batch):
        try:
            r = mechc.load_result(path)
        except mechc.ResultFileError:
            continue
        except Exception as exc:
            pytest.fail(f"`{key}` as {how}: {type(exc).__name__}: {exc}")
        try:  # what was read must work as a result read back does
            repr(r), r._repr_html_(), r.to_xarray(), getattr(r, "times", None)
        except Exception as exc:
            pytest.fail(f"`{key}` as {how} was read, then: {type(exc).__name__}: {exc}")


# ---- animations at the edges of their options ------------------------------------------------


def test_a_gif_slower_than_its_format_holds_is_written_at_its_longest_delay(tmp_path):
    """A GIF frame's delay is 16 bits of hundredths of a second (655.35 s at most): --fps
    0.001 was an OverflowError from Pillow, exit 70."""
    from PIL import Image

    import mechc

    r = mechc.load(FOURBAR).simulate(steps=4)
    out = tmp_path / "slow.gif"
    r.animate(out, fps=0.001, frames=2)
    with Image.open(out) as im:
        delays = []
        for k in range(im.n_frames):
            im.seek(k)
            delays.append(im.info["duration"])
    assert delays == [655350, 655350]
    proc = subprocess.run([sys.executable, "-m", "mechc", "animate", str(FOURBAR), "--fps",
                           "0.001", "--frames", "2", "-o", str(tmp_path / "cli.gif")],
                          capture_output=True, text=True, env=_env(), timeout=120)
    assert proc.returncode == 0, proc.stderr


# ---- the output must never be the input ------------------------------------------------------


@pytest.mark.parametrize("command, name, extra", [
    ("run", "m.npz", []), ("run", "m.csv", ["--format", "csv"]),
    ("graph", "m.png", ["-o", "m.png"]), ("animate", "m.gif", ["--frames", "2"]),
    ("run", "m.npz", ["-o", "m.npz"]), ("run", "link.npz", ["-o", "m.npz"])])
def test_the_output_is_never_the_input_file(tmp_path, command, name, extra):
    """A `.mech` file named with an output's suffix (`m.npz`): the default output name, or
    -o, is the source itself, which was replaced by the result (exit 0)."""
    source = FOURBAR.read_bytes()
    (tmp_path / "m.npz" if name == "link.npz" else tmp_path / name).write_bytes(source)
    if name == "link.npz":
        (tmp_path / name).symlink_to("m.npz")
    for real in tmp_path.iterdir():
        if not real.is_symlink():
            break
    proc = subprocess.run([sys.executable, "-m", "mechc", command, name, *extra],
                          capture_output=True, text=True, env=_env(), cwd=tmp_path,
                          timeout=120)
    assert real.read_bytes() == source, "the mechanism's file was overwritten"
    assert proc.returncode == 2, proc.stderr
    assert "is the input file" in proc.stderr and "Traceback" not in proc.stderr


# ---- an interrupt while the command ends -----------------------------------------------------


def test_an_interrupt_while_the_exit_handlers_run_is_no_traceback():
    """The caches write themselves in exit handlers, after the command's work: a Ctrl-C
    there was 'Exception ignored in atexit callback' and a KeyboardInterrupt traceback."""
    code = ("import atexit, os, signal, time\n"
            "from mechc import _entry\n"
            "def late():\n"
            "    os.kill(os.getpid(), signal.SIGINT)\n"
            "    time.sleep(0.2)\n"
            "atexit.register(late)\n"
            "print('done')\n"
            "_entry._leave(0)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=_env(), timeout=60)
    assert proc.stdout == "done\n"
    assert "Traceback" not in proc.stderr and "Exception ignored" not in proc.stderr, proc.stderr
    assert proc.returncode == 0


def test_plan_json_and_format_text_disagree():
    """`plan --json --format text` printed JSON, silently taking one of the two."""
    proc = subprocess.run([sys.executable, "-m", "mechc", "plan", "--json", "--format",
                           "text", str(FOURBAR)], capture_output=True, text=True, env=_env(),
                          timeout=60)
    assert proc.returncode == 2 and proc.stdout == ""
    assert "--json" in proc.stderr and "--format text" in proc.stderr
    both = subprocess.run([sys.executable, "-m", "mechc", "plan", "--json", "--format", "json",
                           str(FOURBAR)], capture_output=True, text=True, env=_env(), timeout=60)
    assert both.returncode == 0 and both.stdout.startswith("{")


@pytest.mark.parametrize("fps", ["1e-320", "1e-300", "0.0009"])
def test_an_fps_too_small_to_play_is_a_usage_error(tmp_path, fps):
    """--fps 1e-320 (positive, finite) was an OverflowError from the GIF's delays (exit 70),
    and an HTML page said it played for `inf s`."""
    import mechc

    for suffix in ("gif", "html"):
        proc = subprocess.run([sys.executable, "-m", "mechc", "animate", str(FOURBAR), "--fps",
                               fps, "--frames", "2", "-o", str(tmp_path / f"a.{suffix}")],
                              capture_output=True, text=True, env=_env(), timeout=120)
        assert proc.returncode == 2, proc.stderr
        assert "--fps must be at least 0.001" in proc.stderr
    r = mechc.load(FOURBAR).simulate(steps=4)
    with pytest.raises(ValueError, match="fps"):
        r.animate(tmp_path / "api.gif", fps=float(fps), frames=2)


# ---- issue 13's leftovers ---------------------------------------------------------------------


def test_a_folder_as_standard_input_stops_python_before_mechc(tmp_path):
    """`mechc check - < somedir` dies in Python's own start-up (CPython refuses a folder as
    stdin in `init_sys_streams`: "<stdin> is a directory, cannot continue"), before any code of
    mechc runs: every Python program does the same, so there is nothing for mechc to answer.
    When mechc does get to read a standard input that is a folder, it is M0004."""
    fd = os.open(tmp_path, os.O_RDONLY)
    try:
        plain = subprocess.run([sys.executable, "-c", "pass"], stdin=fd, capture_output=True,
                               text=True, timeout=60)
        ours = subprocess.run([sys.executable, "-m", "mechc", "check", "-"], stdin=fd,
                              capture_output=True, text=True, timeout=60, env=_env())
    finally:
        os.close(fd)
    assert plain.returncode != 0 and "<stdin> is a directory" in plain.stderr
    assert ours.returncode == plain.returncode and "<stdin> is a directory" in ours.stderr


def test_standard_input_that_reads_as_a_folder_is_m0004(monkeypatch, capsys):
    import errno
    import io

    from mechc.cli import main

    class Folder(io.RawIOBase):
        def readable(self) -> bool:
            return True

        def readinto(self, b):
            raise IsADirectoryError(errno.EISDIR, "Is a directory")

    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BufferedReader(Folder())))
    assert main(["check", "-"]) == 1
    err = capsys.readouterr().err
    assert "M0004" in err and "Is a directory" in err and "Traceback" not in err


def test_a_tab_in_a_param_value_shows_as_a_space(capsys):
    """`--param 'r=30<TAB>mm'` printed the raw tab in check's summary line."""
    from mechc.cli import main

    slider = ROOT / "examples" / "slider_crank.mech"
    assert main(["check", str(slider), "--param", "r=30\tmm"]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("  --param r"))
    assert line == "  --param r = 30 mm" and "\t" not in out
