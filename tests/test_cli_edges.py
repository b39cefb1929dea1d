"""The command line's rough edges (issue 13): a file from standard input (`-`), one spelling of
machine output (`--format`), params set for one run (`--param NAME=VALUE`), numeric options
checked by one validator (a bad number is a usage error, exit 2, naming the option), and the
examples of every command's `--help`, each run as written (they name files that exist).

Numeric results are checked against closed forms (a crank pin on its circle, a slider's
position from the crank angle), not against mechc's earlier output.
"""

from __future__ import annotations

import contextlib
import io
import itertools
import json
import math
import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mechc.cli import build_parser, main

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "examples"


def invoke(argv: list[str], stdin: bytes | None = None,
           monkeypatch: pytest.MonkeyPatch | None = None) -> tuple[int, str, str]:
    """Run `mechc ARGV` in-process (argparse's exit included), with ``stdin`` as standard
    input: (exit code, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    saved = sys.stdin
    if stdin is not None:
        sys.stdin = io.TextIOWrapper(io.BytesIO(stdin), encoding="utf-8")
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main(argv)
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else 2
    finally:
        sys.stdin = saved
    return code, out.getvalue(), err.getvalue()


FOURBAR = (EXAMPLES / "fourbar.mech").read_bytes()
SLIDER = EXAMPLES / "slider_crank.mech"


# ---- standard input ------------------------------------------------------------------------


def test_check_reads_standard_input():
    code, out, err = invoke(["check", "-"], FOURBAR)
    assert code == 0, err
    assert out.startswith("<stdin>: `fourbar`: DOF 1")
    assert "checked 1 file: 1 mechanism ok" in out


def test_a_diagnostic_in_standard_input_is_located_in_stdin():
    text = b"mechanism m {\n    ground O = (0, 0)\n    joint A = (0, BB)\n}\n"
    code, _, err = invoke(["check", "--color", "never", "-"], text)
    assert code == 1
    assert "<stdin>:3:19" in err and "M0201" in err and "3 |     joint A = (0, BB)" in err


@pytest.mark.parametrize("data, code", [
    (b"", "M0002"),
    (b"# only a comment\n", "M0002"),
    (b"mechanism m {\0}\n", "M0001"),
    (b"\xff\xfem\x00", "M0001"),
    (b"mechanism \xe9 {}\n", "M0001"),
    (b" " * (8 * 1024 * 1024 + 1), "M0003"),
])
def test_standard_input_is_read_as_a_file_is(data, code):
    for argv in (["check", "-"], ["plan", "-"], ["fmt", "-"]):
        rc, out, err = invoke(argv, data)
        assert rc == 1 and f"[{code}]" in err and "<stdin>" in err, (argv, err)
        assert "Traceback" not in err and out.strip() in ("", "checked 1 file: 0 mechanisms "
                                                          "ok, 1 error, 0 warnings"), out


def test_too_much_standard_input_says_more_than_the_limit():
    _, _, err = invoke(["check", "-"], b"#" * (9 * 1024 * 1024))
    assert "more than 8,388,608 bytes" in err


def test_a_closed_standard_input_is_m0004(monkeypatch):
    monkeypatch.setattr(sys, "stdin", None)
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        assert main(["check", "-"]) == 1
    assert "M0004" in err.getvalue() and "standard input is closed" in err.getvalue()


def test_closed_standard_input_in_a_real_process():
    r = subprocess.run([sys.executable, "-m", "mechc", "check", "-"], stdin=subprocess.DEVNULL,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 1 and "M0002" in r.stderr  # /dev/null: an empty file
    r = subprocess.run(f"{shlex.quote(sys.executable)} -m mechc check - <&-", shell=True,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 1 and "M0004" in r.stderr and "Traceback" not in r.stderr


def test_standard_input_imports_from_the_current_folder(tmp_path, monkeypatch):
    (tmp_path / "lib.mech").write_text("param arm = 25 mm\n")
    (tmp_path / "sub").mkdir()
    monkeypatch.chdir(tmp_path)
    text = (b'import "lib.mech"\nmechanism m {\n    ground O = (0, 0)\n'
            b"    joint  A = (0, arm)\n    link crank = [O, A]\n"
            b"    drive d rotary at O from ground to A { speed 60 rpm }\n}\n")
    code, _, err = invoke(["check", "-"], text)
    assert code == 0, err
    # the current folder is the root: an import that leaves it is refused
    monkeypatch.chdir(tmp_path / "sub")
    code, _, err = invoke(["check", "-"], text.replace(b'"lib.mech"', b'"../lib.mech"'))
    assert code == 1 and "M0007" in err


def test_standard_input_with_files_and_only_once():
    code, out, _ = invoke(["check", str(EXAMPLES / "walker.mech"), "-"], FOURBAR)
    assert code == 0 and "checked 2 files: 2 mechanisms ok" in out
    code, _, err = invoke(["check", "-", "-"], FOURBAR)
    assert code == 2 and "once" in err


def test_fmt_standard_input():
    code, out, _ = invoke(["fmt", "-"], FOURBAR)
    assert code == 0 and out == FOURBAR.decode()
    messy = FOURBAR.replace(b"    units mm", b"units   mm")
    code, out, _ = invoke(["fmt", "-"], messy)
    assert code == 0 and out == FOURBAR.decode()
    assert invoke(["fmt", "--check", "-"], messy)[0] == 1
    assert invoke(["fmt", "--check", "-"], FOURBAR)[0] == 0


def test_plan_reads_standard_input():
    code, out, _ = invoke(["plan", "-"], FOURBAR)
    assert code == 0 and out.startswith("solving path of `fourbar`")


@pytest.mark.parametrize("command", ["run", "animate", "graph"])
def test_writing_commands_need_an_output_name_for_standard_input(command, tmp_path,
                                                                 monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = invoke([command, "-"], FOURBAR)
    assert code == 2 and "needs -o" in err, err
    assert list(tmp_path.iterdir()) == []


def test_run_standard_input_with_an_output(tmp_path):
    out = tmp_path / "r.npz"
    code, _, err = invoke(["run", "-", "-o", str(out), "--steps", "8", "-q"], FOURBAR)
    assert code == 0, err
    with np.load(out) as data:
        P = data["P"]
    # the crank pin A (20 from O2, at 90 deg at t = 0, 60 rpm) is on its circle
    assert np.allclose(np.hypot(P[:, 2, 0], P[:, 2, 1]), 20.0)


def test_graph_standard_input(tmp_path):
    out = tmp_path / "g.svg"
    code, _, err = invoke(["graph", "-", "-o", str(out)], FOURBAR)
    assert code == 0 and out.read_text().lstrip().startswith("<?xml"), err


# ---- one spelling of machine output ---------------------------------------------------------


def test_plan_format_json_and_the_old_spelling():
    code, out, err = invoke(["plan", "--format", "json", str(EXAMPLES / "fourbar.mech")])
    assert code == 0 and json.loads(out)["mechanism"] == "fourbar" and err == ""
    code, old, err = invoke(["plan", "--json", str(EXAMPLES / "fourbar.mech")])
    assert code == 0 and old == out
    assert "`plan --json` is now `plan --format json`" in err and err.count("\n") == 1
    assert "--json" not in invoke(["plan", "--help"])[1]


def _csv_rows(path: Path) -> list[list[str]]:
    import csv

    with path.open(newline="") as f:
        return list(csv.reader(f))


def test_run_format_csv_writes_the_csv_instead(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert invoke(["run", str(EXAMPLES / "fourbar.mech"), "--format", "csv", "--steps", "3",
                   "-q"])[0] == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fourbar.csv"]
    assert _csv_rows(tmp_path / "fourbar.csv")[0] == ["time", "point", "x", "y"]
    # -o x.csv: the format from the suffix
    assert invoke(["run", str(EXAMPLES / "fourbar.mech"), "-o", "x.csv", "--steps", "3",
                   "-q"])[0] == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fourbar.csv", "x.csv"]
    assert invoke(["run", str(EXAMPLES / "fourbar.mech"), "--steps", "3", "-q"])[0] == 0
    assert (tmp_path / "fourbar.npz").exists()


@pytest.mark.parametrize("args, message", [
    (["--format", "npz", "-o", "x.csv"], "--format npz does not write `x.csv`"),
    (["--format", "csv", "-o", "x.npz"], "--format csv does not write `x.npz`"),
    (["-o", "x.txt"], "must end in .npz or .csv"),
    (["--format", "json"], "invalid choice"),
])
def test_run_format_and_output_must_agree(args, message, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = invoke(["run", str(EXAMPLES / "fourbar.mech"), *args])
    assert code == 2 and message in err, err
    assert list(tmp_path.iterdir()) == []


def test_graph_default_output_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = invoke(["graph", str(EXAMPLES / "fourbar.mech")])
    assert code == 0, err
    assert out.startswith("wrote fourbar-graph.png")
    assert (tmp_path / "fourbar-graph.png").read_bytes().startswith(b"\x89PNG")


# ---- --param ---------------------------------------------------------------------------------


def _run_positions(tmp_path: Path, file: Path, *args: str) -> tuple[np.ndarray, list[str],
                                                                    np.ndarray]:
    out = tmp_path / "r.npz"
    code, _, err = invoke(["run", str(file), "-o", str(out), "-q", *args])
    assert code == 0, err
    with np.load(out) as data:
        return data["P"], [str(n) for n in data["point_names"]], data["Phi"]


@pytest.mark.parametrize("value, r", [("30mm", 30.0), ("30 mm", 30.0), ("3 cm", 30.0),
                                      ('"30 mm"', 30.0), ("'3 cm'", 30.0),
                                      ("2*3", 6.0), ("(10 + 5) * 2 mm", 30.0)])
def test_a_param_set_on_the_command_line_moves_the_mechanism(value, r, tmp_path):
    P, names, Phi = _run_positions(tmp_path, SLIDER, "--steps", "12", "--param", f"r={value}")
    A, C = names.index("A"), names.index("C")
    theta = Phi[1]  # the crank's angle at each sample (row 0 is the time)
    # the crank pin on its circle of radius r, at the crank's angle
    assert np.allclose(P[:, A, 0], r * np.cos(theta)) and np.allclose(P[:, A, 1],
                                                                      r * np.sin(theta))
    # the slider on the rail y = 0, l = 90 from A: x = r cos θ + sqrt(l² - (r sin θ)²)
    expected = r * np.cos(theta) + np.sqrt(90.0 ** 2 - (r * np.sin(theta)) ** 2)
    assert np.allclose(P[:, C, 0], expected) and np.allclose(P[:, C, 1], 0.0)


def test_an_angle_param(tmp_path):
    P, names, _ = _run_positions(tmp_path, EXAMPLES / "hydraulic_boom.mech", "--steps", "2",
                                 "--param", "boom_angle=30deg")
    H = names.index("H")
    assert np.allclose(P[0, H], [220 * math.cos(math.radians(30)),
                                 220 * math.sin(math.radians(30))])


def test_a_file_level_param_and_a_part_param(tmp_path):
    file = EXAMPLES / "uses_std.mech"
    P, names, _ = _run_positions(tmp_path, file, "--steps", "6", "--param", "extension=2",
                                 "--param", "four.crank_length=21mm")
    O4, B, E = (names.index(n) for n in ("four.O4", "four.B", "E"))
    assert np.allclose(P[:, E] - P[:, O4], 2 * (P[:, B] - P[:, O4]))
    O2, A = names.index("four.O2"), names.index("four.A")
    assert np.allclose(np.hypot(*(P[:, A] - P[:, O2]).T), 21.0)


def test_check_shows_the_value_set():
    code, out, _ = invoke(["check", str(SLIDER), "--param", "r=3 cm"])
    assert code == 0 and "  --param r = 3 cm (30 mm)" in out
    code, out, _ = invoke(["check", "--format", "json", str(SLIDER), "--param", "r=3 cm"])
    [s] = json.loads(out)["mechanisms"]
    assert s["params_set"] == [{"name": "r", "value": "3 cm", "shown": "30 mm", "number": 30.0,
                                "quantity": "a length"}]
    # without --param, the summary has no such key (the golden JSON stays as it was)
    assert "params_set" not in json.loads(invoke(["check", "--format", "json",
                                                  str(SLIDER)])[1])["mechanisms"][0]


@pytest.mark.parametrize("args, code, needle", [
    (["--param", "rr=30mm"], "M0220", "did you mean `r`?"),
    (["--param", "four.a=3"], "M0220", "has no use `four`"),
    (["--param", "r=30mm in 0mm..40mm"], "M0221", "is a range"),
    (["--param", "r=3 +"], "M0103", "<command line>:1:14"),
    (["--param", "r=3 mmm"], "M0104", "<command line>:1:13"),
    (["--param", "r=t"], "M0208", "<command line>"),
    (["--param", "r=30deg"], "M0403", "`--param r` gives an angle, but `r` is a length"),
    (["--param", "r=(1, 2)"], "M0408", "gives a vector"),
    (["--param", "r=r*2"], "M0221", "names `r` itself"),
    (["--param", "r=l/100 * 1 deg"], "M0403", "compiled with `--param r=l/100 * 1 deg`"),
])
def test_bad_settings_are_diagnostics(args, code, needle):
    rc, _, err = invoke(["check", "--color", "never", str(SLIDER), *args])
    assert rc == 1 and f"[{code}]" in err and needle in err, err
    assert "Traceback" not in err


def test_a_bare_number_for_an_angle_needs_a_unit():
    rc, _, err = invoke(["check", "--color", "never", str(EXAMPLES / "hydraulic_boom.mech"),
                         "--param", "boom_angle=0.5"])
    assert rc == 1 and "[M0402]" in err and "<command line>:1:20" in err


def test_a_setting_outside_the_range_has_the_files_code(tmp_path):
    rc, _, err = invoke(["check", "--color", "never", str(EXAMPLES / "uses_std.mech"),
                         "--param", "four.crank_length=30mm"])
    assert rc == 1 and "[M0406]" in err and "<command line>:1:27" in err


def test_a_param_set_twice_warns_and_the_last_counts():
    rc, out, err = invoke(["check", "--color", "never", str(SLIDER), "--param", "r=1",
                           "--param", "r=30mm"])
    assert rc == 0 and "[M0222]" in err and "--param r = 30mm (30 mm)" in out


@pytest.mark.parametrize("value", ["r", "=3", "1r=3", "r=", "a.b.c=1", "r=1\n2"])
def test_a_setting_that_is_not_name_equals_value_is_a_usage_error(value):
    rc, _, err = invoke(["check", str(SLIDER), "--param", value])
    assert rc == 2 and "--param" in err


def test_param_with_several_files_or_a_folder_is_a_usage_error():
    assert invoke(["check", str(SLIDER), str(EXAMPLES / "fourbar.mech"), "--param",
                   "r=1"])[0] == 2
    assert invoke(["check", str(EXAMPLES), "--param", "r=1"])[0] == 2


def test_param_goes_to_the_mechanism_named(tmp_path):
    f = tmp_path / "two.mech"
    body = SLIDER.read_text()
    f.write_text(body + body.replace("mechanism slider_crank", "mechanism other")
                 .replace("param r = 25 mm", "param q = 25 mm").replace("polar(r,", "polar(q,"))
    assert invoke(["check", str(f), "--param", "q=30mm"])[0] == 0
    rc, _, err = invoke(["check", str(f), "--param", "q=30mm", "--mechanism", "slider_crank"])
    assert rc == 1 and "the params of `slider_crank`: `r`, `l`" in err
    rc, _, err = invoke(["plan", str(f), "--param", "q=30mm", "--mechanism", "nope"])
    assert rc == 2 and "no mechanism `nope`" in err


def test_param_from_standard_input(tmp_path):
    out = tmp_path / "r.npz"
    code, _, err = invoke(["run", "-", "-o", str(out), "-q", "--steps", "4", "--param",
                           "r=30mm"], SLIDER.read_bytes())
    assert code == 0, err


def test_a_partial_run_made_by_a_param(tmp_path):
    # l = 23 mm < r = 25 mm: the rod cannot reach the rail when the crank points up
    P, names, Phi = _run_positions(tmp_path, SLIDER, "--param", "l=23mm", "--allow-partial")
    theta = Phi[1]
    reachable = np.abs(25 * np.sin(theta)) <= 23
    assert np.isnan(P[~reachable, names.index("C"), 0]).all()
    assert not np.isnan(P[reachable, names.index("C"), 0]).any()


# ---- numbers ---------------------------------------------------------------------------------

BAD_NUMBERS = [
    ("run", "--duration", "inf"), ("run", "--duration", "nan"), ("run", "--duration", "-1"),
    ("run", "--duration", "0"), ("run", "--duration", "1e-400"), ("run", "--duration", "abc"),
    ("run", "--steps", "1e30"), ("run", "--steps", "2.5"), ("run", "--steps", "0"),
    ("run", "--steps", "-3"), ("run", "--steps", "nan"), ("run", "--steps", "50000001"),
    ("run", "--steps", "1" + "0" * 400), ("run", "--steps", "9" * 5000),
    ("run", "--duration", "1" + "0" * 400),
    ("animate", "--steps", "inf"), ("animate", "--duration", "-inf"),
    ("animate", "--fps", "0"), ("animate", "--fps", "inf"), ("animate", "--fps", "nan"),
    ("animate", "--fps", "1001"), ("animate", "--frames", "0"), ("animate", "--frames", "2.5"),
    ("animate", "--frames", "1e30"), ("animate", "--dpi", "0"), ("animate", "--dpi", "nan"),
    ("animate", "--dpi", "-5"), ("animate", "--loop", "-1"), ("animate", "--loop", "1.5"),
    ("animate", "--loop", "70000"), ("animate", "--size", "0x0"),
    ("animate", "--size", "99999999999999999999x480"), ("animate", "--size", "nanxnan"),
    ("animate", "--size", "9" * 5000 + "x480"), ("animate", "--size", "640x" + "9" * 5000),
    ("animate", "--frame", "t=" + "9" * 5000), ("animate", "--steps", "9" * 5000),
    ("animate", "--frame", "t=nan"), ("animate", "--frame", "t=1e400"),
]


@pytest.mark.parametrize("command, option, value", BAD_NUMBERS)
def test_a_bad_number_is_a_usage_error_naming_the_option(command, option, value, tmp_path,
                                                         monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = invoke([command, str(EXAMPLES / "fourbar.mech"), option, value])
    assert code == 2, (code, err)
    assert option in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("option, value", [("--steps", "1_000"), ("--steps", "1e3"),
                                           ("--steps", " 1000 "), ("--duration", "2.5")])
def test_good_numbers_in_other_spellings(option, value, tmp_path):
    out = tmp_path / "r.npz"
    assert invoke(["run", str(EXAMPLES / "fourbar.mech"), "-o", str(out), "-q", option,
                   value])[0] == 0
    with np.load(out) as data:
        if option == "--steps":
            assert data["P"].shape[0] == 1000


# ---- the --help examples ----------------------------------------------------------------------


def _help_examples() -> list[tuple[str, str]]:
    """(command, example line) for each line of an `examples:` block of every command's
    --help and of `mechc --help`."""
    parser = build_parser()
    texts = {"mechc": parser.format_help()}
    sub = next(a for a in parser._actions if a.dest == "command")
    for name, p in sub.choices.items():  # type: ignore[union-attr]
        texts[name] = p.format_help()
    found = []
    for name, text in texts.items():
        block = text.split("examples:\n", 1)[1].split("\n\n", 1)[0]
        for line in block.splitlines():
            if line.strip().startswith("mechc "):
                found.append((name, re.split(r"\s{2,}", line.strip())[0]))
    return found


EXAMPLES_IN_HELP = _help_examples()


def test_every_command_has_examples():
    assert {c for c, _ in EXAMPLES_IN_HELP} == {"mechc", "check", "graph", "run", "plan", "fmt",
                                                "animate", "plot", "sample"}


@pytest.fixture(scope="module")
def example_folder(tmp_path_factory):
    """A folder holding a copy of the repository's examples/ and stdlib/ (examples that
    rewrite files rewrite the copies)."""
    where = tmp_path_factory.mktemp("help")
    shutil.copytree(EXAMPLES, where / "examples")
    shutil.copytree(REPO / "stdlib", where / "stdlib")
    return where


def _redirected(words: list[str]) -> tuple[list[str], str | None, str | None]:
    """The arguments of a shell line without its ``< IN`` and ``> OUT``, and IN and OUT."""
    argv, files = [], {"<": None, ">": None}
    it = iter(words)
    for w in it:
        if w in files:
            files[w] = next(it)
        else:
            argv.append(w)
    return argv, files["<"], files[">"]


@pytest.mark.parametrize("command, line", EXAMPLES_IN_HELP,
                         ids=[f"{c}: {e}" for c, e in EXAMPLES_IN_HELP])
def test_each_help_example_runs(command, line, example_folder, tmp_path, monkeypatch):
    """Each example as written, in-process (what it runs is mechc's `main`, with the shell's
    `<` and `>` done here): a process per example cost a cold start each, a third of this file's
    time. The installed command and `python -m mechc` are run as processes in test_cli.py."""
    words = shlex.split(line)
    named = [w for before, w in itertools.pairwise(words)
             if re.search(r"\.mech$|/$", w) and before not in (">", "-o", "--output")]
    for w in named:  # every file or folder an example reads is in the repository
        assert (REPO / w).exists(), f"`{line}` names `{w}`, which is not in the repository"
    run = example_folder
    if words[1] == "fmt" and not {"--check", "--diff"} & set(words):  # it rewrites files
        run = tmp_path / "run"
        shutil.copytree(example_folder, run)
    assert words[0] == "mechc" and "|" not in words and "&&" not in words, line
    argv, source, target = _redirected(words[1:])
    monkeypatch.chdir(run)
    monkeypatch.setenv("NO_COLOR", "1")
    code, out, err = invoke(argv, (run / source).read_bytes() if source else None)
    if target:
        (run / target).write_text(out, encoding="utf-8")
    expected = 0
    if ".mp4" in line and shutil.which("ffmpeg") is None:
        expected = 1  # documented: an MP4 needs ffmpeg (M0701)
        assert "M0701" in err
    assert code == expected, f"`{line}`: exit {code}\n{err}"
    assert "Traceback" not in err and "internal error" not in err, err


PART_LAST = """\
mechanism machine {
    param arm = 20 mm
    ground O = (0, 0)
    use c = crank(O = O, len = arm)
    drive m rotary at O from ground to c.A { speed 60 rpm }
}

mechanism crank {
    param len = 10 mm
    ground O = (0, 0)
    joint  A = (0, len)
    link bar = [O, A]
}
"""


def test_param_goes_to_the_mechanism_that_runs_not_to_a_part_after_it(tmp_path):
    f = tmp_path / "m.mech"
    f.write_text(PART_LAST)
    code, out, err = invoke(["check", str(f), "--param", "arm=25mm"])
    assert code == 0 and "--param arm = 25mm (25 mm)" in out, err
    rc, _, err = invoke(["check", str(f), "--param", "len=25mm"])
    assert rc == 1 and "`machine` has no param `len`" in err
    P, names, _ = _run_positions(tmp_path, f, "--steps", "4", "--param", "arm=25mm")
    assert np.allclose(np.hypot(*P[:, names.index("c.A")].T), 25.0)


def test_a_part_param_replaces_what_the_use_gives(tmp_path):
    f = tmp_path / "m.mech"
    f.write_text(PART_LAST)
    P, names, _ = _run_positions(tmp_path, f, "--steps", "4", "--param", "c.len=30mm")
    assert np.allclose(np.hypot(*P[:, names.index("c.A")].T), 30.0)


# ---- golden output of the edges ----------------------------------------------------------------
# What these print is pinned in tests/golden/cli/edges/NAME.txt; accept a deliberate change with
# `MECHC_UPDATE_GOLDEN=1 python3 -m pytest tests/test_cli_edges.py -k golden` and review the diff.

GOLDEN = REPO / "tests" / "golden" / "cli" / "edges"
UPDATE = os.environ.get("MECHC_UPDATE_GOLDEN", "") not in ("", "0")
BROKEN = b"mechanism m {\n    ground O = (0, 0)\n    joint  A = (0, 1O)\n}\n"

GOLDEN_CASES = {
    "check_stdin": (["check", "-"], FOURBAR),
    "check_stdin_error": (["check", "-"], BROKEN),
    "check_stdin_json_error": (["check", "--format", "json", "-"], BROKEN),
    "check_stdin_empty": (["check", "-"], b""),
    "check_stdin_binary": (["check", "-"], b"mechanism m {\x00}\n"),
    "fmt_check_stdin": (["fmt", "--check", "-"], FOURBAR.replace(b"    units mm", b"units mm")),
    "plan_json_alias": (["plan", "--json", "examples/fourbar.mech"], None),
    "run_stdin_without_o": (["run", "-"], FOURBAR),
    "run_format_mismatch": (["run", "examples/fourbar.mech", "--format", "npz", "-o", "x.csv"],
                            None),
    "param_summary": (["check", "examples/uses_std.mech", "--param", "extension=2",
                       "--param", "four.crank_length=21mm"], None),
    "param_summary_json": (["check", "--format", "json", "examples/slider_crank.mech",
                            "--param", "r=3 cm"], None),
    "param_unknown": (["check", "examples/slider_crank.mech", "--param", "rr=30mm"], None),
    "param_unknown_part_param": (["check", "examples/uses_std.mech", "--param",
                                  "four.crank_lengt=21mm"], None),
    "param_wrong_kind": (["check", "examples/slider_crank.mech", "--param", "r=30deg"], None),
    "param_out_of_range": (["check", "examples/uses_std.mech", "--param",
                            "four.crank_length=30mm"], None),
    "param_syntax": (["check", "examples/slider_crank.mech", "--param", "r=(10 + 5) mm"], None),
    "param_not_name_value": (["check", "examples/slider_crank.mech", "--param", "r"], None),
    "steps_fraction": (["run", "examples/fourbar.mech", "--steps", "2.5"], None),
    "steps_huge": (["run", "examples/fourbar.mech", "--steps", "1e30"], None),
    "duration_nan": (["run", "examples/fourbar.mech", "--duration", "nan"], None),
    "fps_inf": (["animate", "examples/fourbar.mech", "--fps", "inf"], None),
}


@pytest.mark.parametrize("name", sorted(GOLDEN_CASES))
def test_golden_output(name, monkeypatch):
    argv, stdin = GOLDEN_CASES[name]
    monkeypatch.chdir(REPO)
    monkeypatch.setenv("COLUMNS", "100")
    monkeypatch.setenv("NO_COLOR", "1")
    code, out, err = invoke(argv, stdin)
    text = f"$ mechc {shlex.join(argv)}{' < (stdin)' if stdin is not None else ''}\n" \
           f"# exit: {code}\n--- stdout\n{out}--- stderr\n{err}"
    golden = GOLDEN / f"{name}.txt"
    if UPDATE:
        golden.parent.mkdir(parents=True, exist_ok=True)
        golden.write_text(text, encoding="utf-8")
    assert golden.exists(), f"no {golden.relative_to(REPO)}: run with MECHC_UPDATE_GOLDEN=1"
    assert text == golden.read_text(encoding="utf-8")


def test_no_stray_golden_files():
    assert sorted(p.stem for p in GOLDEN.glob("*.txt")) == sorted(GOLDEN_CASES)


# ---- -o that cannot name a file ------------------------------------------------------------

@pytest.mark.parametrize("command, name", [
    ("run", "x.npz/"), ("run", ".npz"), ("run", ""), ("run", "   "),
    ("graph", "g.png/"), ("graph", ".svg"),
    ("animate", "a.gif/"), ("animate", ".gif"),
])
def test_an_output_that_names_no_file_is_a_usage_error(command, name, tmp_path, monkeypatch,
                                                       capsys):
    """`Path` would drop the `/` of `x.npz/` (writing a file `x.npz`) and read `.npz` as a name
    without a suffix; -o is judged as the user wrote it."""
    monkeypatch.chdir(tmp_path)
    assert main([command, str(EXAMPLES / "fourbar.mech"), "-o", name]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mechc: error: -o") and len(err.splitlines()) == 1, err
    assert list(tmp_path.iterdir()) == []
