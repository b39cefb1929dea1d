"""The `mechc` command line: exit codes, output streams, JSON, colour, help and version."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import mechc
from mechc.cli import main

REPO = Path(__file__).resolve().parents[1]

GOOD = """\
mechanism crank {
    ground O = (0, 0)
    joint  A = (0, 20)
    link arm = [O, A]
    drive d rotary at O from ground to A { speed 60 rpm }
}
"""

FOURBAR = """\
mechanism fourbar {
    ground O2 = (0, 0)
    ground O4 = (60, 0)
    joint  A  = (0, 20)
    joint  B  = intersect(circle(A, 70), circle(O4, 50), left)
    point  P  = intersect(circle(A, 30), circle(B, 45), left)
    link crank = [O2, A];  link coupler = [A, B, P];  link rocker = [O4, B]
    drive motor rotary at O2 from ground to A { speed 60 rpm }
}
"""

UNDEFINED = """\
mechanism oops {
    ground O = (0, 0)
    joint  A = (0, 20)
    link crank = [O, AA]
    drive m rotary at O from ground to A { speed 60 rpm }
}
"""

SYNTAX = "mechanism oops {\n    ground O = (0, 0\n    joint  A = (0, 20)\n}\n"


def run(argv, capsys) -> tuple[int, str, str]:
    """Run `main`, treating argparse's SystemExit (for --help, --version) as a return."""
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def files(tmp_path):
    paths = {}
    for name, text in (("good.mech", GOOD), ("fourbar.mech", FOURBAR),
                       ("undefined.mech", UNDEFINED), ("syntax.mech", SYNTAX)):
        p = tmp_path / name
        p.write_text(text)
        paths[name.split(".")[0]] = p
    return paths


# ---- exit codes --------------------------------------------------------------------------------

def test_good_file_exits_0(files, capsys):
    code, out, err = run(["check", files["good"]], capsys)
    assert code == 0
    assert err == ""
    assert "`crank`" in out


def test_bad_file_exits_1(files, capsys):
    code, _out, err = run(["check", files["undefined"]], capsys)
    assert code == 1
    assert "error[M0201]" in err


def test_good_and_bad_together_exit_1(files, capsys):
    code, out, _err = run(["check", files["good"], files["undefined"]], capsys)
    assert code == 1
    assert "`crank`" in out


def test_missing_file_exits_2(tmp_path, capsys):
    code, _out, err = run(["check", tmp_path / "nope.mech"], capsys)
    assert code == 2
    assert "nope.mech" in err
    assert "Traceback" not in err


def test_no_command_exits_2(capsys):
    code, _out, _err = run([], capsys)
    assert code == 2


def test_unknown_option_exits_2(files, capsys):
    code, _out, err = run(["check", "--bogus", files["good"]], capsys)
    assert code == 2
    assert "--bogus" in err


def test_bad_format_choice_exits_2(files, capsys):
    code, _out, _err = run(["check", "--format", "xml", files["good"]], capsys)
    assert code == 2


def test_folder_checks_every_mech_file_below_it(tmp_path, capsys):
    (tmp_path / "sub" / "deeper").mkdir(parents=True)
    (tmp_path / "a.mech").write_text(GOOD)
    (tmp_path / "sub" / "b.mech").write_text(FOURBAR)
    (tmp_path / "sub" / "deeper" / "c.mech").write_text(GOOD.replace("crank", "crank2"))
    (tmp_path / "sub" / "notes.txt").write_text("not a mechanism {")
    code, out, err = run(["check", tmp_path], capsys)
    assert code == 0, err
    for name in ("`crank`", "`fourbar`", "`crank2`"):
        assert name in out
    assert "checked 3 files" in out


def test_folder_with_a_bad_file_exits_1(tmp_path, capsys):
    (tmp_path / "a.mech").write_text(GOOD)
    (tmp_path / "b.mech").write_text(UNDEFINED)
    code, _out, err = run(["check", tmp_path], capsys)
    assert code == 1
    assert "b.mech" in err


def test_folder_without_mech_files_exits_2(tmp_path, capsys):
    (tmp_path / "readme.txt").write_text("nothing here")
    code, _out, err = run(["check", tmp_path], capsys)
    assert code == 2
    assert ".mech" in err


# ---- output streams ----------------------------------------------------------------------------

def test_diagnostics_go_to_stderr_and_summaries_to_stdout(files, capsys):
    code, out, err = run(["check", "--color", "never", files["fourbar"], files["undefined"]],
                         capsys)
    assert code == 1
    assert "error[M0201]: unknown point `AA`" in err
    assert "did you mean `A`?" in err
    assert "error[" not in out
    assert "`fourbar`" in out and "`fourbar`" not in err
    assert "checked 2 files" in out


def test_text_diagnostic_has_place_line_and_caret(files, capsys):
    _code, _out, err = run(["check", "--color", "never", files["undefined"]], capsys)
    lines = err.splitlines()
    assert any(line.strip().startswith("-->") and line.rstrip().endswith("undefined.mech:4:22")
               for line in lines)
    caret = next(line for line in lines if "^^" in line)
    source = next(line for line in lines if "link crank = [O, AA]" in line)
    assert caret.index("^^") == source.index("AA")
    assert all(line == line.rstrip() for line in lines)


def test_quiet_prints_no_summary(files, capsys):
    code, out, _err = run(["check", "-q", files["good"]], capsys)
    assert code == 0
    assert out == ""


# ---- JSON --------------------------------------------------------------------------------------

JSON_FIELDS = ("file", "line", "column", "code", "severity", "message", "notes")


def test_json_output_parses_and_has_every_field(files, capsys):
    code, out, _err = run(["check", "--format", "json", files["syntax"], files["undefined"],
                          files["good"]], capsys)
    assert code == 1
    payload = json.loads(out)
    diags = payload["diagnostics"]
    assert {d["code"] for d in diags} >= {"M0101", "M0201"}
    for d in diags:
        for key in JSON_FIELDS:
            assert key in d, (key, d)
        assert isinstance(d["notes"], list)
        assert d["severity"] in ("error", "warning", "note")
    syntax = next(d for d in diags if d["code"] == "M0101")
    assert (syntax["line"], syntax["column"]) == (2, 21)
    assert syntax["file"].endswith("syntax.mech")
    undefined = next(d for d in diags if d["code"] == "M0201")
    assert (undefined["line"], undefined["column"]) == (4, 22)
    assert undefined["message"] == "unknown point `AA`"


def test_json_output_of_a_good_file(files, capsys):
    code, out, _err = run(["check", "--format", "json", files["fourbar"]], capsys)
    assert code == 0
    payload = json.loads(out)
    assert payload["diagnostics"] == []


def test_json_is_the_only_thing_on_stdout(files, capsys):
    _code, out, _err = run(["check", "--format", "json", files["good"], files["undefined"]],
                         capsys)
    json.loads(out)  # no summary lines mixed in


# ---- colour, help, version ---------------------------------------------------------------------

def test_colour_only_with_color_always(files, capsys, monkeypatch):
    monkeypatch.delenv("NO_COLOR", raising=False)
    _, _, always = run(["check", "--color", "always", files["undefined"]], capsys)
    _, _, never = run(["check", "--color", "never", files["undefined"]], capsys)
    _, _, auto = run(["check", files["undefined"]], capsys)  # captured: not a terminal
    assert "\x1b[" in always
    assert "\x1b[" not in never
    assert "\x1b[" not in auto
    assert "error[M0201]" in never and "error[M0201]" in auto


def test_no_color_environment_turns_auto_off(files, capsys, monkeypatch):
    monkeypatch.setenv("NO_COLOR", "1")
    _, _, err = run(["check", "--color", "auto", files["undefined"]], capsys)
    assert "\x1b[" not in err


def test_version(capsys):
    code, out, err = run(["--version"], capsys)
    assert code == 0
    assert mechc.__version__ in out + err
    assert "mechc" in out + err


def test_help_mentions_examples(capsys):
    code, out, _err = run(["--help"], capsys)
    assert code == 0
    assert "examples" in out.lower()
    assert "mechc check" in out


def test_check_help_mentions_examples_and_options(capsys):
    code, out, _err = run(["check", "--help"], capsys)
    assert code == 0
    assert "examples" in out.lower()
    for option in ("--format", "--color"):
        assert option in out


# ---- input that once crashed mechc -------------------------------------------------------------

def test_huge_steps_is_a_diagnostic_not_an_internal_error(tmp_path, capsys):
    p = tmp_path / "steps.mech"
    p.write_text(GOOD[:-2] + "    simulate { steps 1e400 }\n}\n")
    code, _out, err = run(["check", p], capsys)
    assert "internal error" not in err
    assert code == 1


# ---- the installed command ---------------------------------------------------------------------

def installed_mechc() -> list[str]:
    exe = shutil.which("mechc")
    if exe is None:
        pytest.skip("the `mechc` command is not on PATH")
    return [exe]


def test_installed_command_checks_the_fourbar(tmp_path):
    example = REPO / "examples" / "fourbar.mech"
    if not example.is_file():
        example = tmp_path / "fourbar.mech"
        example.write_text(FOURBAR)
    proc = subprocess.run(installed_mechc() + ["check", str(example)], capture_output=True,
                          text=True, timeout=120, env={**os.environ, "NO_COLOR": "1"})
    assert proc.returncode == 0, proc.stderr
    assert "fourbar" in proc.stdout
    assert "Traceback" not in proc.stderr


def test_installed_command_on_a_bad_file_has_no_traceback(tmp_path):
    bad = tmp_path / "bad.mech"
    bad.write_text(SYNTAX + UNDEFINED + "\x7f junk ]]] ((( \n")
    garbage = tmp_path / "garbage.mech"
    garbage.write_bytes(bytes(range(256)))
    proc = subprocess.run(installed_mechc() + ["check", str(bad), str(garbage)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1
    assert "Traceback" not in proc.stderr
    assert "internal error" not in proc.stderr
    assert "error[M0001]" in proc.stderr


def test_python_dash_m_mechc(tmp_path):
    p = tmp_path / "good.mech"
    p.write_text(GOOD)
    proc = subprocess.run([sys.executable, "-m", "mechc", "check", str(p)], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
