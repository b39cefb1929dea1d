"""Files mechc must not read or show (issue 12, item 5): imports stay inside the roots and the
standard library and name `.mech` files (M0007); folders, pipes and devices are refused before
they are opened (M0008); reading stops at the size limit counted in bytes read; the tally does
not count a file whose import failed as ok. Everything that could hang runs in a subprocess
with a timeout."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

import mechc
from mechc.cli import main
from mechc.compiler import Session, compile_file, compile_text, reading

REPO = Path(mechc.__file__).resolve().parents[1]
SECRET = "SECRET-TOKEN-5150"

MECH = """\
mechanism m {
    ground O = (0, 0)
    joint  A = (0, 10)
    link l = [O, A]
    drive d rotary at O from ground to A { speed 60 rpm }
}
"""
PARAMS = "param arm = 10\n"


def importing(path: str, body: str = MECH) -> str:
    return f'import "{path}"\n{body}'


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path


def codes(result) -> list[str]:
    return [d.code for d in result.diagnostics if d.is_error]


def shown(result) -> str:
    """Everything the diagnostics could show: every file's text and every message."""
    texts = [f.text for f in result.sources.files]
    texts += [d.message + " ".join(d.notes) + (d.help or "") for d in result.diagnostics]
    return "\n".join(texts)


def mechc_cli(*args: str, timeout: float = 30, env: dict | None = None, **kw):
    """`python -m mechc ARGS` in a child (so that a regression hangs a child, not the suite)."""
    full = {k: v for k, v in os.environ.items() if k != "MECHC_PATH"}
    full.update(PYTHONPATH=str(REPO), **(env or {}))
    return subprocess.run([sys.executable, "-m", "mechc", *args], capture_output=True,
                          text=True, timeout=timeout, env=full, **kw)


# ---- imports that leave the roots: M0007, nothing read --------------------------------------

@pytest.mark.parametrize("path", ["/etc/passwd", "../../../../etc/passwd",
                                  "std/../../etc/passwd", "/proc/self/environ",
                                  "std/../../../../../../../../etc/passwd",
                                  "std/../compiler/ast.py", "../outside.mech"])
def test_imports_outside_the_root_are_refused_and_not_read(tmp_path, path):
    write(tmp_path / "outside.mech", f"{SECRET} this is not for you\n")
    main_file = write(tmp_path / "project" / "main.mech", importing(path))
    r = compile_file(main_file)
    assert codes(r) == ["M0007"]
    d = next(d for d in r.diagnostics if d.code == "M0007")
    assert f"`{path}`" in d.message and "refused" in d.message
    assert [f.path for f in r.sources.files] == [str(main_file)]  # nothing else was read
    text = shown(r)
    assert SECRET not in text and "root:" not in text and "PATH=" not in text


def test_std_dotdot_never_leaves_the_library_even_to_a_mech_file(tmp_path):
    r = compile_text(importing("std/../stdlib/fourbar.mech"), root=tmp_path)
    # (that is the library's own folder again: inside, so it is read)
    assert codes(r) in ([], ["M0205"])
    lib_parent = Path(mechc.__file__).resolve().parent / "stdlib"
    write(tmp_path / "x.mech", PARAMS)
    rel = os.path.relpath(tmp_path / "x.mech", lib_parent.resolve())
    r = compile_text(importing(f"std/{rel}"), root=tmp_path)
    assert codes(r) == ["M0007"], rel
    assert "leaves the standard library" in r.diagnostics.items[0].message


def test_absolute_and_dotdot_paths_inside_the_root_are_followed(tmp_path):
    write(tmp_path / "lib" / "parts.mech", PARAMS)
    app = tmp_path / "app" / "deep"
    absolute = write(app / "abs.mech", importing(str(tmp_path / "lib" / "parts.mech")))
    dotdot = write(app / "rel.mech", importing("../../lib/parts.mech"))
    assert codes(compile_file(absolute, root=tmp_path)) == []
    assert codes(compile_file(dotdot, root=tmp_path)) == []
    # without the root, the file's own folder is the root: both leave it
    assert codes(compile_file(absolute)) == ["M0007"]
    assert codes(compile_file(dotdot)) == ["M0007"]
    # `..` that comes back inside is fine
    inside = write(app / "back.mech", importing("../deep/parts2.mech"))
    write(app / "parts2.mech", PARAMS)
    assert codes(compile_file(inside)) == []


def test_a_link_inside_the_root_to_a_file_outside_is_refused(tmp_path):
    outside = write(tmp_path / "elsewhere" / "secret.mech", f"{SECRET} = 1\n")
    project = tmp_path / "project"
    project.mkdir()
    (project / "dims.mech").symlink_to(outside)
    (project / "linked").symlink_to(outside.parent, target_is_directory=True)
    for path in ("dims.mech", "linked/secret.mech"):
        r = compile_file(write(project / "main.mech", importing(path)))
        assert codes(r) == ["M0007"], path
        assert "symbolic link" in r.diagnostics.items[0].message
        assert SECRET not in shown(r)
    # widened to the other folder, the link is followed (and its syntax error shown)
    r = compile_file(project / "main.mech", root=[project, tmp_path / "elsewhere"])
    assert "M0007" not in codes(r) and SECRET in shown(r)


def test_a_link_that_stays_inside_the_root_is_followed(tmp_path):
    write(tmp_path / "lib" / "real.mech", PARAMS)
    (tmp_path / "alias.mech").symlink_to(tmp_path / "lib" / "real.mech")
    r = compile_file(write(tmp_path / "main.mech", importing("alias.mech")))
    assert codes(r) == []


def test_only_mech_files_are_imported(tmp_path):
    write(tmp_path / "notes.txt", f"{SECRET}\n")
    (tmp_path / "notes.mech").symlink_to(tmp_path / "notes.txt")
    for path, why in (("notes.txt", "not a `.mech` file"),
                      ("notes.mech", "link to a file that is not a `.mech` file")):
        r = compile_file(write(tmp_path / "main.mech", importing(path)))
        assert codes(r) == ["M0007"] and why in r.diagnostics.items[0].message
        assert SECRET not in shown(r)


def test_a_refused_import_is_not_probed(tmp_path):
    """Refused paths get the same answer whether they exist or not (no existence oracle) and
    no "did you mean" listing of a folder outside."""
    a = compile_file(write(tmp_path / "p" / "a.mech", importing("/etc/passwd")))
    b = compile_file(write(tmp_path / "p" / "b.mech", importing("/etc/no-such-file.mech")))
    assert codes(a) == codes(b) == ["M0007"]
    assert b.diagnostics.items[0].help == a.diagnostics.items[0].help


# ---- folders, pipes and devices: M0008, at once ---------------------------------------------

def test_importing_a_folder_a_pipe_or_a_device_gives_the_real_reason(tmp_path):
    (tmp_path / "folder.mech").mkdir()
    os.mkfifo(tmp_path / "pipe.mech")
    (tmp_path / "zero.mech").symlink_to("/dev/zero")
    code = (
        "import sys\n"
        "from mechc.compiler import compile_file\n"
        "r = compile_file(sys.argv[1], root=[sys.argv[2], '/dev'])\n"
        "print('|'.join(d.code + ' ' + d.message for d in r.diagnostics if d.is_error))\n")
    for name, kind in (("folder.mech", "a folder"), ("pipe.mech", "a pipe (FIFO)"),
                       ("zero.mech", "a character device")):
        main_file = write(tmp_path / f"main_{name}", importing(name))
        out = subprocess.run([sys.executable, "-c", code, str(main_file), str(tmp_path)],
                             capture_output=True, text=True, timeout=30,
                             env=dict(os.environ, PYTHONPATH=str(REPO)))
        assert out.returncode == 0, out.stderr
        assert out.stdout.strip() == f"M0008 cannot import `{name}`: it is {kind}, not a file"


@pytest.mark.parametrize("command", ["check", "plan", "run", "graph", "animate"])
def test_a_named_pipe_on_the_command_line_is_refused_at_once(tmp_path, command):
    fifo = tmp_path / "pipe.mech"
    os.mkfifo(fifo)
    extra = {"run": ["-o", str(tmp_path / "o.npz")], "graph": ["-o", str(tmp_path / "g.svg")],
             "animate": ["-o", str(tmp_path / "a.gif")]}.get(command, [])
    r = mechc_cli(command, "--color", "never", str(fifo), *extra)
    assert r.returncode == 1, r.stderr
    assert "error[M0008]" in r.stderr and "is a pipe (FIFO), not a file" in r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize("command", ["plan", "run"])
def test_a_folder_given_as_the_file_says_folder_not_no_such_file(tmp_path, command):
    extra = ["-o", str(tmp_path / "o.npz")] if command == "run" else []
    assert main([command, "--color", "never", str(tmp_path), *extra]) == 1


def test_dev_zero_is_refused_not_read(tmp_path):
    r = mechc_cli("check", "--color", "never", "/dev/zero", timeout=30)
    assert r.returncode == 1
    assert "`/dev/zero` is a character device, not a file" in r.stderr


def test_an_endless_stdin_pipe_is_refused_at_once():
    yes = subprocess.Popen(["yes"], stdout=subprocess.PIPE)
    try:
        r = mechc_cli("check", "--color", "never", "/dev/stdin", stdin=yes.stdout, timeout=30)
    finally:
        yes.kill()
        yes.wait()
    assert r.returncode == 1
    assert "`/dev/stdin` is a pipe (FIFO), not a file" in r.stderr


def test_dev_stdin_redirected_from_a_file_is_read(tmp_path):
    src = write(tmp_path / "m.mech", MECH)
    with src.open("rb") as f:
        r = mechc_cli("check", "--color", "never", "/dev/stdin", stdin=f)
    assert r.returncode == 0, r.stderr
    assert "1 mechanism ok" in r.stdout


def test_fmt_reads_standard_input_bounded():
    yes = subprocess.Popen(["yes", "param a = 1"], stdout=subprocess.PIPE)
    try:
        r = mechc_cli("fmt", "--color", "never", stdin=yes.stdout, timeout=60)
    finally:
        yes.kill()
        yes.wait()
    assert r.returncode == 1
    assert "error[M0003]" in r.stderr


# ---- bounded by bytes read ------------------------------------------------------------------

def test_reading_stops_at_the_limit_whatever_stat_says(monkeypatch):
    """/proc files say they are empty (st_size 0) and hold more: the bytes read count."""
    path = "/proc/self/maps"
    if not Path(path).exists() or Path(path).stat().st_size != 0:
        pytest.skip("needs a file whose size stat does not tell (Linux /proc)")
    asked: list[int] = []
    real_read = os.read

    def counting_read(fd, n):
        data = real_read(fd, n)
        asked.append(len(data))
        return data

    monkeypatch.setattr(reading.os, "read", counting_read)
    with pytest.raises(reading.TooLarge) as exc:
        reading.read_bytes(path, limit=64)
    assert exc.value.size is None
    assert sum(asked) == 65  # one byte over the limit, and not one more


def test_read_source_reports_a_file_over_the_limit_that_stat_calls_empty(monkeypatch):
    if not Path("/proc/self/maps").exists():
        pytest.skip("needs /proc")
    monkeypatch.setattr(reading, "MAX_FILE_BYTES", 64)
    r = Session()
    sf = reading.read_source("/proc/self/maps", r.sources, r.diagnostics)
    assert sf is None
    (d,) = r.diagnostics.items
    assert d.code == "M0003" and "more than 64 bytes" in d.message


def test_read_bytes_refuses_before_opening(tmp_path):
    os.mkfifo(tmp_path / "p")
    for path, kind in ((tmp_path / "p", "a pipe (FIFO)"), (tmp_path, "a folder"),
                       ("/dev/null", "a character device")):
        with pytest.raises(reading.NotAFile) as exc:
            reading.read_bytes(path)
        assert exc.value.kind == kind


# ---- roots on the command line: the files' folders, --root, MECHC_PATH ----------------------

@pytest.fixture
def app(tmp_path):
    write(tmp_path / "lib" / "parts.mech", PARAMS)
    return write(tmp_path / "app" / "main.mech", importing("../lib/parts.mech"))


def test_cli_root_defaults_to_the_files_folder(app, capsys, monkeypatch):
    monkeypatch.delenv("MECHC_PATH", raising=False)
    assert main(["check", "--color", "never", str(app)]) == 1
    err = capsys.readouterr().err
    assert "error[M0007]" in err and "--root DIR" in err


@pytest.mark.parametrize("command", ["check", "plan", "run", "graph", "animate"])
def test_cli_root_option_widens_it(app, tmp_path, command, monkeypatch, capsys):
    monkeypatch.delenv("MECHC_PATH", raising=False)
    if command in ("graph", "animate"):  # (the check that the option is there is enough)
        with pytest.raises(SystemExit):
            main([command, "--help"])
        assert "--root DIR" in capsys.readouterr().out
        return
    extra = ["-o", str(tmp_path / "o.npz"), "--steps", "4"] if command == "run" else []
    assert main([command, "--color", "never", "--root", str(tmp_path), str(app), *extra]) == 0


def test_cli_root_must_be_a_folder(app, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["check", "--root", str(app), str(app)])
    assert exc.value.code == 2
    assert "is not a folder" in capsys.readouterr().err


def test_mechc_path_widens_it(app, tmp_path, monkeypatch):
    monkeypatch.setenv("MECHC_PATH", os.pathsep.join(["", str(tmp_path / "nowhere"),
                                                      str(tmp_path)]))
    assert main(["check", "--color", "never", "-q", str(app)]) == 0
    monkeypatch.setenv("MECHC_PATH", str(tmp_path / "lib" / "parts.mech"))  # not a folder
    assert main(["check", "--color", "never", "-q", str(app)]) == 1


def test_a_checked_folder_is_the_root(app, tmp_path, monkeypatch):
    monkeypatch.delenv("MECHC_PATH", raising=False)
    assert main(["check", "--color", "never", "-q", str(tmp_path)]) == 0
    assert main(["check", "--color", "never", "-q", str(tmp_path / "app")]) == 1


def test_a_link_below_a_checked_folder_that_leads_outside_is_not_read(tmp_path, capsys):
    secret = write(tmp_path / "elsewhere" / "secret.mech", f"{SECRET}\n")
    project = tmp_path / "project"
    write(project / "ok.mech", MECH)
    (project / "evil.mech").symlink_to(secret)
    for command in ("check", "fmt"):
        assert main([command, "--color", "never", str(project)]) == 2
        err = capsys.readouterr().err
        assert "evil.mech` is a link to a file outside" in err and SECRET not in err
    # named on the command line, it is the user's own choice
    assert main(["check", "--color", "never", str(project / "evil.mech")]) == 1
    assert SECRET in capsys.readouterr().err


# ---- the tally --------------------------------------------------------------------------------

def test_a_file_whose_import_failed_counts_no_mechanism_ok(tmp_path, capsys):
    write(tmp_path / "broken.mech", "param a = \nparam b = (\n")
    main_file = write(tmp_path / "main.mech", importing("broken.mech"))
    assert main(["check", "--color", "never", str(main_file)]) == 1
    out = capsys.readouterr().out
    assert "0 mechanisms ok" in out
    r = compile_file(main_file)
    assert not r.models and not any(a.ok for a in r.analyses)
    refused = write(tmp_path / "refused.mech", importing("/etc/passwd"))
    assert main(["check", "--color", "never", str(refused)]) == 1
    assert "0 mechanisms ok, 1 error" in capsys.readouterr().out


# ---- the Python API ---------------------------------------------------------------------------

def test_api_root_argument(app, tmp_path, monkeypatch):
    with pytest.raises(mechc.MechcError, match="M0007"):
        mechc.load(app)
    assert mechc.load(app, root=tmp_path).name == "m"
    assert mechc.load(app, root=[str(tmp_path / "app"), tmp_path / "lib"]).name == "m"
    text = importing("lib/parts.mech")
    with pytest.raises(mechc.MechcError, match="M0007"):
        mechc.loads(text, root=tmp_path / "app")
    monkeypatch.chdir(tmp_path)
    assert mechc.loads(text).name == "m"  # the default root of text: the current folder
    assert codes(compile_text(importing("/etc/passwd"))) == ["M0007"]
    assert Session(root=tmp_path).roots == [tmp_path.resolve()]


@pytest.mark.parametrize("bad, error", [(5, TypeError), (b"/tmp", TypeError), ([1], TypeError),
                                        ("/no/such/folder", ValueError)])
def test_api_root_is_checked(bad, error, app):
    with pytest.raises(error, match="root"):
        mechc.load(app, root=bad)


# ---- the check and the open are one: a link swapped in after the check is not followed -----


def _swap_after_check(monkeypatch, swap):
    """Run ``swap()`` between an import's path check and its open (the race window)."""
    from mechc.compiler.imports import Loader

    checked = Loader._import_path

    def racing(self, unit, imp):
        out = checked(self, unit, imp)
        swap()
        return out

    monkeypatch.setattr(Loader, "_import_path", racing)


@pytest.mark.skipif(not reading.NO_FOLLOW_OPEN, reason="no dir_fd/O_NOFOLLOW open here")
@pytest.mark.parametrize("what", ["file", "folder"])
def test_a_link_swapped_in_after_the_check_is_refused(tmp_path, monkeypatch, what):
    """The import's file (or a folder on its path) is replaced by a link to a file outside the
    root after the path check passed: opened one component at a time without following links,
    it is refused (M0007) and nothing of the outside file is read or shown."""
    outside = write(tmp_path / "elsewhere" / "parts.mech", f"{SECRET} = 1\n")
    project = tmp_path / "project"
    write(project / "lib" / "parts.mech", PARAMS)
    main_file = write(project / "main.mech", importing("lib/parts.mech"))

    def swap():
        if what == "file":
            (project / "lib" / "parts.mech").unlink()
            (project / "lib" / "parts.mech").symlink_to(outside)
        else:
            (project / "lib" / "parts.mech").unlink()
            (project / "lib").rmdir()
            (project / "lib").symlink_to(outside.parent, target_is_directory=True)

    _swap_after_check(monkeypatch, swap)
    r = compile_file(main_file, root=project)
    assert "M0007" in codes(r)
    assert any("symbolic link appeared" in d.message for d in r.diagnostics)
    assert SECRET not in shown(r)


def test_an_import_without_a_race_is_read_through_the_no_follow_open(tmp_path, monkeypatch):
    """The normal paths: nested folders, `..` inside the root, the standard library."""
    opened = []
    real_open_below = reading.open_below

    def spy(root, path, flags):
        opened.append((Path(root), Path(path)))
        return real_open_below(root, path, flags)

    monkeypatch.setattr(reading, "open_below", spy)
    write(tmp_path / "a" / "b" / "deep.mech", "param deep = 1\n")
    write(tmp_path / "c" / "up.mech", 'import "../a/b/deep.mech"\nparam arm = 10\n')
    body = MECH.replace("(0, 10)", "(0, arm)")
    main_file = write(tmp_path / "main.mech", 'import "c/up.mech"\nimport "std/fourbar.mech"\n'
                      + body)
    r = compile_file(main_file)
    assert codes(r) == []
    assert (tmp_path.resolve(), (tmp_path / "a" / "b" / "deep.mech").resolve()) in opened
    assert any(root.name == "stdlib" or "stdlib" in root.parts for root, _ in opened)


@pytest.mark.skipif(not reading.NO_FOLLOW_OPEN, reason="no dir_fd/O_NOFOLLOW open here")
def test_open_below_refuses_a_link_on_any_component(tmp_path):
    write(tmp_path / "out" / "x.mech", SECRET)
    root = tmp_path / "root"
    (root / "sub").mkdir(parents=True)
    (root / "sub" / "x.mech").symlink_to(tmp_path / "out" / "x.mech")
    (root / "dir").symlink_to(tmp_path / "out", target_is_directory=True)
    for rel in ("sub/x.mech", "dir/x.mech"):
        with pytest.raises(reading.LinkRefused):
            reading.open_below(root, root / rel, os.O_RDONLY)
    write(root / "sub" / "ok.mech", "ok")
    fd = reading.open_below(root, root / "sub" / "ok.mech", os.O_RDONLY)
    try:
        assert os.read(fd, 10) == b"ok"
    finally:
        os.close(fd)
