"""`mechc fmt` (compiler/fmt.py, mechc/cli/fmt.py), the pre-commit hooks and the Pygments lexer.

The formatter's guarantees, over every `.mech` file in the repository and the specification's
examples, and over random re-layouts of them (hypothesis):

* idempotent: fmt(fmt(x)) == fmt(x);
* canonical: changing only the spaces, tabs and indentation of a file, or its line ends, does
  not change what fmt makes of it;
* meaning-preserving: the formatted file compiles to the same Models (every point's name and
  sketch position, bodies, wheels, slots, pairs, drives and their laws, params, simulation
  settings) with the same diagnostics;
* comments survive, in order (comments are found with the Pygments lexer, which shares no code
  with the formatter).

Golden files in tests/fmt/ pin the layout itself: NAME.in.mech formats to NAME.out.mech.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import io
import itertools
import math
import os
import re
import stat
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mechc.cli import build_parser, main
from mechc.compiler.diagnostics import Diagnostics
from mechc.compiler.fmt import FormatError, format_source, format_sourcefile
from mechc.compiler.reading import read_source
from mechc.compiler.source import SourceMap, Span

REPO = Path(__file__).resolve().parents[1]
SPEC_EXAMPLES = REPO.parent / "shared" / "spec" / "examples"
GOLDEN = REPO / "tests" / "fmt"


# ---- the corpus --------------------------------------------------------------------------------

def _corpus() -> list[Path]:
    files: list[Path] = []
    for folder in (REPO / "examples", REPO / "stdlib", REPO / "tests"):
        files += sorted(folder.rglob("*.mech"))
    if SPEC_EXAMPLES.is_dir():
        files += sorted(SPEC_EXAMPLES.rglob("*.mech"))
    return files


def _id(path: Path) -> str:
    for base in (REPO, SPEC_EXAMPLES.parent):
        try:
            return str(path.relative_to(base))
        except ValueError:
            pass
    return str(path)


CORPUS = _corpus()


def load(path: Path) -> tuple[str, str] | None:
    """(the file's text, its formatted text), or None when it does not parse."""
    st_ = path.stat()
    return _load(path, st_.st_mtime_ns, st_.st_size)


@functools.cache
def _load(path: Path, mtime: int, size: int) -> tuple[str, str] | None:
    sources, diags = SourceMap(), Diagnostics()
    sf = read_source(path, sources, diags, str(path))
    if sf is None:
        return None
    out = format_sourcefile(sf, diags)
    return None if out is None else (sf.text, out)


def loaded(path: Path) -> tuple[str, str]:
    got = load(path)
    if got is None:
        pytest.skip("does not parse (a syntax-error case)")
    return got


def test_the_corpus_is_there():
    names = {p.name for p in CORPUS}
    assert {"fourbar.mech", "jansen_leg.mech", "walker.mech"} <= names
    assert len(CORPUS) > 50


# ---- what the formatter must keep --------------------------------------------------------------

def signature(obj):
    """A Model (or any dataclass tree) as plain comparable data, without source positions
    (spans, and the line numbers in the notes about parts)."""
    if isinstance(obj, Span):
        return None
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return (type(obj).__name__,) + tuple(
            (f.name, signature(getattr(obj, f.name))) for f in dataclasses.fields(obj)
            if f.name not in ("origin", "spans", "span"))
    if isinstance(obj, (list, tuple)):
        return tuple(signature(x) for x in obj)
    if isinstance(obj, dict):
        return tuple(sorted((k, signature(v)) for k, v in obj.items()))
    if isinstance(obj, float) and math.isnan(obj):
        return "nan"
    if isinstance(obj, enum.Enum):
        return (type(obj).__name__, obj.value)
    if isinstance(obj, str):  # a place written into a note: `used at walker.mech:30:5`
        return _PLACE.sub(".mech:N", obj)
    return obj


_PLACE = re.compile(r"\.mech:\d+(:\d+)?")


def compiled(text: str, name: str):
    """What `mechc check` makes of ``text`` as the file ``name`` (imports relative to it)."""
    from mechc.compiler import Session

    session = Session()
    session.add_text(text, name)
    result = session.result()
    return {
        "models": [signature(m) for m in result.models],
        "analyses": [(signature(a.model), a.ok, a.mobility.summary())
                     for a in result.analyses],
        "mechanisms": [list(f.mechanisms) for f in result.files],
        "codes": sorted((d.code, d.severity.value) for d in result.diagnostics),
    }


def comments(text: str) -> list[str]:
    from pygments.token import Comment

    from mechc.pygments_lexer import MechLexer

    return [v.rstrip() for tt, v in MechLexer().get_tokens(text) if tt in Comment]


# ---- over the corpus ---------------------------------------------------------------------------

@pytest.mark.parametrize("path", CORPUS, ids=[_id(p) for p in CORPUS])
def test_fmt_is_idempotent(path: Path):
    _, once = loaded(path)
    assert format_source(once, str(path)) == once


@pytest.mark.parametrize("path", CORPUS, ids=[_id(p) for p in CORPUS])
def test_fmt_keeps_the_model(path: Path):
    text, out = loaded(path)
    assert compiled(out, str(path)) == compiled(text, str(path))


@pytest.mark.parametrize("path", CORPUS, ids=[_id(p) for p in CORPUS])
def test_fmt_keeps_every_comment_in_order(path: Path):
    text, out = loaded(path)
    assert comments(out) == comments(text)


@pytest.mark.parametrize("path", CORPUS, ids=[_id(p) for p in CORPUS])
def test_fmt_output_is_tidy(path: Path):
    _, out = loaded(path)
    assert out.endswith("\n") and not out.endswith("\n\n")
    lines = out.split("\n")[:-1]
    assert "\r" not in out
    assert not [line for line in lines if "\t" in line.split("#")[0]]
    assert all(line == line.rstrip() for line in lines)
    assert "" not in (lines[0], lines[-1])
    for a, b in itertools.pairwise(lines):
        assert not (a == "" and b == ""), "two blank lines in a row"
        assert not (a.endswith("{") and b == ""), "a blank line after `{`"
        assert not (a == "" and b.strip() == "}"), "a blank line before `}`"
    for line in lines:
        if not line.lstrip().startswith("#"):
            assert (len(line) - len(line.lstrip())) % 4 == 0 or _continuation(line, lines)


def _continuation(line: str, lines: list[str]) -> bool:
    """Continuation lines may line up with a bracket instead of a multiple of 4."""
    i = lines.index(line)
    return i > 0 and (lines[i - 1].rstrip().endswith((",", "(", "[", "+", "-", "*", "/", "=",
                                                      "..")) or "#" in lines[i - 1])


def test_files_that_do_not_parse_are_reported_not_formatted():
    bad = [p for p in CORPUS if p.name == "syntax.mech" or (
        "syntax" in p.parts and p.name != "m0104_spaced_compound_unit.mech")]  # found later
    assert bad
    for path in bad:
        text = path.read_bytes().decode("utf-8", errors="replace")
        with pytest.raises(FormatError) as info:
            format_source(text, str(path))
        assert info.value.diagnostics.has_errors


def test_the_repository_examples_are_formatted(capsys):
    code = main(["fmt", "--check", str(REPO / "examples")])
    out, _err = capsys.readouterr()
    assert code == 0, f"run `mechc fmt examples/`; not formatted:\n{out}"


# ---- golden files ------------------------------------------------------------------------------

GOLDEN_CASES = sorted(GOLDEN.glob("*.in.mech"))


@pytest.mark.parametrize("source", GOLDEN_CASES, ids=[p.name.split(".")[0] for p in GOLDEN_CASES])
def test_golden_layout(source: Path):
    expected = source.with_name(source.name.replace(".in.mech", ".out.mech")).read_text("utf-8")
    text = source.read_text("utf-8")
    assert format_source(text, str(source)) == expected
    assert format_source(expected, str(source)) == expected
    assert comments(expected) == comments(text)


def test_there_are_golden_cases():
    assert len(GOLDEN_CASES) >= 4


# ---- single rules ------------------------------------------------------------------------------

def fmt(text: str) -> str:
    return format_source(text)


def body(text: str) -> str:
    """Format the statements ``text`` inside a mechanism and return the body lines."""
    out = fmt("mechanism m {\n" + text + "\n}\n")
    return "\n".join(line[4:] for line in out.splitlines()[1:-1])


def test_crlf_tabs_and_a_byte_order_mark_are_normalised():
    text = "\ufeffmechanism m {\r\n\tground O = (0, 0)\t# pivot\r\n}\r\n"
    assert fmt(text) == "mechanism m {\n    ground O = (0, 0)  # pivot\n}\n"


def test_the_file_ends_with_one_newline():
    assert fmt("mechanism m { ground O = (0, 0) }") == "mechanism m {\n    ground O = (0, 0)\n}\n"
    assert fmt("mechanism m {\n}\n\n\n\n") == "mechanism m {\n}\n"


@pytest.mark.parametrize("src, expected", [
    ("param a=1+2*3-4/5", "param a = 1 + 2 * 3 - 4 / 5"),
    ("param a = b ^ 2 + c^-1", "param a = b^2 + c^-1"),
    ("param a = - b + ( - 2 )", "param a = -b + (-2)"),
    ("param a = 3 - -2", "param a = 3 - -2"),
    ("param a = 20mm + 20   mm", "param a = 20 mm + 20 mm"),
    ("param w = 360deg/s * 2", "param w = 360 deg/s * 2"),
    ("param a = 2 in 1..3", "param a = 2 in 1 .. 3"),
    ("param a = polar (3, 30 deg).x", "param a = polar(3, 30 deg).x"),
    ("param a = [ 1 , 2 , ]", "param a = [1, 2,]"),
    ("param a = min( 1,2 )", "param a = min(1, 2)"),
])
def test_spacing(src: str, expected: str):
    assert body(src) == expected


def test_a_keyword_before_a_bracket_is_spaced_a_call_is_not():
    out = body("ground O = (0, 0)\njoint A = intersect(circle(O, 5), line(O, (1, 0)), near(5, 0))"
               "\nlink l = [O, A]\nwheel w center O radius 5 carries[A]")
    assert "intersect(circle(O, 5), line(O, (1, 0)), near (5, 0))" in out
    assert "carries [A]" in out


def test_rotate_is_a_call_in_an_expression_and_a_keyword_after_a_part():
    out = body("joint A = rotate((1, 0), 30 deg)\nuse p = part(a = 1) at(0, 0) rotate(30 deg)")
    assert "joint A = rotate((1, 0), 30 deg)" in out
    assert "use p = part(a = 1) at (0, 0) rotate (30 deg)" in out


def test_dotted_references_are_tight():
    # a reference to a part's point is one token, written without spaces, where a name is
    # expected; inside an expression it is `leg` `.` `B`, and the spaces go
    out = body("link l = [ leg.B , C ]\ntrace leg1.F,leg2.F\nparam x = leg . B.x - 1")
    assert out == "link l = [leg.B, C]\ntrace leg1.F, leg2.F\nparam x = leg.B.x - 1"


def test_semicolons_become_line_breaks():
    assert body("ground O = (0, 0); ground Q = (1, 0);;") == (
        "ground O = (0, 0)\nground Q = (1, 0)")


def test_blank_lines_are_kept_once():
    out = body("\n\nground O = (0, 0)\n\n\n\nground Q = (1, 0)\n\n")
    assert out == "ground O = (0, 0)\n\nground Q = (1, 0)"


def test_one_line_blocks_stay_on_one_line_others_open_up():
    out = body("drive d rotary at O from ground to A {speed 60rpm}\n"
               "drive e rotary at O from ground to A { speed 60 rpm\n}\n"
               "simulate {duration 1s steps 10}\nsimulate { duration 1 s; steps 10 }")
    assert out.splitlines() == [
        "drive d rotary at O from ground to A { speed 60 rpm }",
        "drive e rotary at O from ground to A {",
        "    speed 60 rpm",
        "}",
        "simulate { duration 1 s  steps 10 }",
        "simulate {",
        "    duration 1 s",
        "    steps 10",
        "}",
    ]


def test_declarations_align_within_a_paragraph():
    out = body("ground O2 = (0, 0)\njoint A = (0, 20)\npoint P = (1, 1)\n"
               "link crank = [O2, A]\nlink coupler = [A, P]\n\njoint Z = (3, 3)")
    assert out.splitlines() == [
        "ground O2 = (0, 0)",
        "joint  A  = (0, 20)",
        "point  P  = (1, 1)",
        "link crank   = [O2, A]",
        "link coupler = [A, P]",
        "",
        "joint Z = (3, 3)",
    ]


def test_a_comment_line_does_not_end_a_paragraph_a_blank_line_does():
    out = body("ground O2 = (0, 0)\n# the pin\njoint A = (0, 20)\n\njoint BBB = (1, 1)")
    assert out.splitlines() == ["ground O2 = (0, 0)", "# the pin", "joint  A  = (0, 20)", "",
                                "joint BBB = (1, 1)"]


def test_wheels_and_their_pairs_align():
    out = body("wheel sun center O radius 20\nlink arm = [O, A]\nwheel planet center A radius 10"
               "\nmesh sun with planet")
    assert out.splitlines() == [
        "wheel sun    center O radius 20",
        "link  arm = [O, A]",
        "wheel planet center A radius 10",
        "mesh  sun with planet",
    ]


def test_trailing_comments_of_consecutive_lines_line_up():
    out = body("ground O = (0, 0) # a\njoint A = polar(10, 90 deg) # b\n"
               "joint B = (1, 1)\njoint C = (2, 2)   # c")
    assert out.splitlines() == [
        "ground O = (0, 0)             # a",
        "joint  A = polar(10, 90 deg)  # b",
        "joint  B = (1, 1)",
        "joint  C = (2, 2)  # c",
    ]


def test_line_breaks_in_brackets_are_kept_and_lined_up():
    out = body("joint C = intersect(circle(A, 70),\ncircle(B, 50), left)\n"
               "link l = [\nA,\n  B,\n  ]")
    assert out.splitlines() == [
        "joint C = intersect(circle(A, 70),",
        "                    circle(B, 50), left)",
        "link l = [",
        "    A,",
        "    B,",
        "]",
    ]


def test_comments_inside_brackets_are_kept():
    src = "joint C = (0,  # x\n  # between\n  20)  # y"
    out = body(src)
    assert out.splitlines() == ["joint C = (0,  # x", "           # between",
                                "           20)  # y"]


def test_comments_keep_their_text():
    src = "#!shebang   \n#no space\n#    indented  inside\nmechanism m {  ##double\n}\n"
    assert fmt(src) == "#!shebang\n#no space\n#    indented  inside\nmechanism m {  ##double\n}\n"


def test_unknown_statements_still_format():
    """The formatter does not know the statements one by one: a statement of a kind it has no
    rule for (here `use`, as any newer one) is laid out by the general rules."""
    out = body("use  a=leg( O=O ,X=X1 ) at(0,0) mirror")
    assert out == "use a = leg(O = O, X = X1) at (0, 0) mirror"


def test_a_syntax_error_is_reported_with_the_parsers_diagnostic():
    with pytest.raises(FormatError) as info:
        fmt("mechanism oops {\n    ground O = (0, 0\n}\n")
    (d,) = [d for d in info.value.diagnostics if d.is_error]
    assert d.code == "M0101"


# ---- random re-layouts (hypothesis) ------------------------------------------------------------

def _seeds() -> list[Path]:
    folders = [REPO / "examples", REPO / "stdlib", GOLDEN]
    if SPEC_EXAMPLES.is_dir():
        folders.append(SPEC_EXAMPLES)
    out = []
    for folder in folders:
        for p in sorted(folder.glob("*.mech")):
            if not p.name.endswith(".out.mech") and load(p) is not None:
                out.append(p)
    return out


SEEDS = _seeds()
PROPERTY = settings(max_examples=40, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

_CONT = {"+", "-", "*", "/", "^", ",", "=", "..", "."}
_SOLID = re.compile(r"[A-Za-z0-9_\"]")


def _needs_space(a, b) -> bool:
    """Whether two tokens written with nothing between them would lex differently."""
    if a.text in (".", "..") or b.text in (".", ".."):
        return True
    return bool(_SOLID.search(a.text[-1]) and _SOLID.search(b.text[0]))


@functools.cache
def _seed_items(text: str) -> tuple:
    """The formatter's items of a seed's text, made once per seed (only read here)."""
    from mechc.compiler.fmt import _items

    return tuple(_items(text))


@functools.cache
def _compiled_seed(text: str, name: str):
    """``compiled`` of a seed's own text, made once per seed, not once per example."""
    return compiled(text, name)


def relayout(text: str, data, *, structure: bool, crlf: bool = False) -> tuple[str, list[str]]:
    """``text`` with random spaces, tabs and indentation; with ``structure`` also random blank
    lines, comments, `;` between statements and line breaks inside brackets. Returns the new
    text and the comments it holds, in order."""
    from mechc.compiler.fmt import _NL, _SEMI, _Tok

    items = _seed_items(text)
    nl = "\r\n" if crlf else "\n"
    ws = lambda: data.draw(st.sampled_from([" ", "  ", "\t", " \t "]))  # noqa: E731
    indent = lambda: data.draw(st.sampled_from(["", " ", "    ", "\t", "      "]))  # noqa: E731
    draw_bool = lambda p=0.15: structure and data.draw(st.floats(0, 1)) < p  # noqa: E731
    out: list[str] = [indent()]
    kept: list[str] = []
    depth, prev, n = 0, None, 0
    for i, it in enumerate(items):
        nxt = items[i + 1] if i + 1 < len(items) else None
        before = items[i - 1] if i else None
        if isinstance(it, _Tok):
            if isinstance(before, _Tok):
                gap = ws()
                if not _needs_space(before, it) and data.draw(st.booleans()):
                    gap = ""
                out.append(gap)
            word = it.text
            if it.type == "NUMBER" and " " in word:
                word = word.replace(" ", data.draw(st.sampled_from(["", " ", "  ", "\t"])))
            out.append(word)
            if it.text in ("(", "["):
                depth += 1
            elif it.text in (")", "]"):
                depth -= 1
            prev = it
            if isinstance(nxt, _Tok) and (depth > 0 or it.text in _CONT) and draw_bool(0.1):
                if draw_bool(0.5):
                    n += 1
                    kept.append(f"# inside {n}")
                    out.append(ws() + kept[-1])
                out.append(nl + indent())
        elif it is _NL:
            statement_end = depth == 0 and not (prev is not None and prev.text in _CONT)
            if (statement_end and isinstance(before, _Tok) and isinstance(nxt, _Tok)
                    and draw_bool(0.2)):
                out.append(data.draw(st.sampled_from([";", "; ", " ; "])))
                continue
            if isinstance(before, _Tok) and draw_bool(0.1):
                n += 1
                kept.append(f"# trailing {n}")
                out.append(ws() + kept[-1])
            out.append(data.draw(st.sampled_from(["", " ", "\t"])) + nl)
            if statement_end and draw_bool(0.15):
                out.append(nl * data.draw(st.integers(1, 3)))
            if statement_end and draw_bool(0.1):
                n += 1
                kept.append(f"#own line {n}")
                out.append(indent() + kept[-1] + nl)
            out.append(indent())
        elif it is _SEMI:
            out.append(data.draw(st.sampled_from([";", " ;", "; "])))
        else:
            kept.append(it)
            out.append(data.draw(st.sampled_from(["", " ", "   "])) + it)
    return "".join(out), kept


@PROPERTY
@given(seed=st.sampled_from(SEEDS), data=st.data())
def test_fmt_ignores_spaces_tabs_indentation_and_line_ends(seed: Path, data):
    text, canonical = load(seed)
    messy, _ = relayout(text, data, structure=False, crlf=data.draw(st.booleans()))
    assert format_source(messy, str(seed)) == canonical


@PROPERTY
@given(seed=st.sampled_from(SEEDS), data=st.data())
def test_fmt_of_a_random_relayout_is_stable_keeps_the_model_and_the_comments(seed: Path, data):
    text, _ = load(seed)
    messy, expected_comments = relayout(text, data, structure=True)
    out = format_source(messy, str(seed))
    assert format_source(out, str(seed)) == out
    assert comments(out) == expected_comments
    assert compiled(out, str(seed)) == _compiled_seed(text, str(seed))


# ---- the command -------------------------------------------------------------------------------

UGLY = "mechanism m {\nground O=(0,0)\njoint A = (0, 20)\nlink l=[O,A]\n" \
       "drive d rotary at O from ground to A {speed 60rpm}\n}\n"
PRETTY = format_source(UGLY)
BROKEN = "mechanism oops {\n    ground O = (0, 0\n    joint  A = (0, 20)\n}\n"


def run(argv, capsys, stdin: bytes | None = None, monkeypatch=None) -> tuple[int, str, str]:
    if stdin is not None:
        monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(stdin), encoding="utf-8"))
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def tree(tmp_path):
    (tmp_path / "lib" / "deeper").mkdir(parents=True)
    (tmp_path / "lib" / "ugly.mech").write_text(UGLY)
    (tmp_path / "lib" / "deeper" / "pretty.mech").write_text(PRETTY)
    (tmp_path / "lib" / "notes.txt").write_text("not a mechanism")
    return tmp_path


def test_check_exits_1_and_lists_what_would_change(tree, capsys):
    code, out, _err = run(["fmt", "--check", tree / "lib"], capsys)
    assert code == 1
    assert "ugly.mech" in out and "pretty.mech" not in out
    assert (tree / "lib" / "ugly.mech").read_text() == UGLY  # nothing written


def test_check_exits_0_when_everything_is_formatted(tree, capsys):
    code, out, _err = run(["fmt", "--check", tree / "lib" / "deeper"], capsys)
    assert code == 0 and out == ""


def test_fmt_rewrites_in_place_and_says_which(tree, capsys):
    before = (tree / "lib" / "deeper" / "pretty.mech").stat().st_mtime_ns
    code, out, _err = run(["fmt", tree / "lib"], capsys)
    assert code == 0
    assert "reformatted" in out and "ugly.mech" in out and "pretty.mech" not in out
    assert (tree / "lib" / "ugly.mech").read_text() == PRETTY
    assert (tree / "lib" / "deeper" / "pretty.mech").stat().st_mtime_ns == before
    assert not [p for p in (tree / "lib").iterdir() if p.name.startswith(".")]  # no temp files
    code, out, _err = run(["fmt", "--check", tree / "lib"], capsys)
    assert code == 0


def test_fmt_keeps_the_file_mode(tree, capsys):
    path = tree / "lib" / "ugly.mech"
    path.chmod(0o640)
    assert run(["fmt", path], capsys)[0] == 0
    assert stat.S_IMODE(path.stat().st_mode) == 0o640


def test_fmt_refuses_a_read_only_file_even_as_root(tree, capsys):
    path = tree / "lib" / "ugly.mech"
    path.chmod(0o444)
    try:
        code, _out, err = run(["fmt", path], capsys)
        assert code == 1 and "cannot write" in err
        assert path.read_text() == UGLY
    finally:
        path.chmod(0o644)


def test_diff_shows_the_change_and_writes_nothing(tree, capsys):
    code, out, _err = run(["fmt", "--diff", tree / "lib" / "ugly.mech"], capsys)
    assert code == 0
    assert "-ground O=(0,0)" in out and "+    ground O = (0, 0)" in out
    assert (tree / "lib" / "ugly.mech").read_text() == UGLY
    code, out, _err = run(["fmt", "--diff", "--check", tree / "lib" / "ugly.mech"], capsys)
    assert code == 1 and "+    ground O = (0, 0)" in out


def test_a_syntax_error_is_reported_as_check_reports_it_and_the_file_is_left_alone(tmp_path,
                                                                                  capsys):
    path = tmp_path / "broken.mech"
    path.write_text(BROKEN)
    code, _, check_err = run(["check", path], capsys)
    assert code == 1 and "error[M0101]" in check_err
    for argv in (["fmt", path], ["fmt", "--check", path]):
        code, _out, err = run(argv, capsys)
        assert code == 1
        assert check_err.strip() in err
        assert path.read_text() == BROKEN


def test_an_error_in_one_file_does_not_stop_the_others(tree, capsys):
    (tree / "lib" / "broken.mech").write_text(BROKEN)
    code, _out, _err = run(["fmt", tree / "lib"], capsys)
    assert code == 1
    assert (tree / "lib" / "ugly.mech").read_text() == PRETTY
    assert (tree / "lib" / "broken.mech").read_text() == BROKEN


def test_stdin_to_stdout(capsys, monkeypatch):
    code, out, _err = run(["fmt"], capsys, UGLY.encode(), monkeypatch)
    assert code == 0 and out == PRETTY
    code, out, _err = run(["fmt", "-"], capsys, UGLY.encode(), monkeypatch)
    assert code == 0 and out == PRETTY


def test_stdin_check(capsys, monkeypatch):
    assert run(["fmt", "--check", "-"], capsys, UGLY.encode(), monkeypatch)[:2] == (1, "")
    assert run(["fmt", "--check"], capsys, PRETTY.encode(), monkeypatch)[:2] == (0, "")


def test_stdin_with_a_syntax_error(capsys, monkeypatch):
    code, out, err = run(["fmt"], capsys, BROKEN.encode(), monkeypatch)
    assert code == 1 and out == "" and "error[M0101]" in err and "<stdin>" in err


def test_usage_errors_exit_2(tree, capsys):
    assert run(["fmt", tree / "nope.mech"], capsys)[0] == 2
    assert run(["fmt", "-", tree / "lib" / "ugly.mech"], capsys)[0] == 2
    assert run(["fmt", "--bogus", tree / "lib"], capsys)[0] == 2
    empty = tree / "empty"
    empty.mkdir()
    assert run(["fmt", empty], capsys)[0] == 2


def test_a_file_in_crlf_counts_as_changed(tmp_path, capsys):
    path = tmp_path / "crlf.mech"
    path.write_bytes(PRETTY.replace("\n", "\r\n").encode())
    assert run(["fmt", "--check", path], capsys)[0] == 1
    assert run(["fmt", path], capsys)[0] == 0
    assert path.read_bytes() == PRETTY.encode()


# ---- the pre-commit hooks ----------------------------------------------------------------------

def read_hooks() -> list[dict[str, str]]:
    """.pre-commit-hooks.yaml read with a tiny parser for its flat form (a list of mappings
    of plain scalars), so that the test needs no YAML library; PyYAML, when present, must
    agree."""
    text = (REPO / ".pre-commit-hooks.yaml").read_text("utf-8")
    hooks: list[dict[str, str]] = []
    for line in text.splitlines():
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        m = re.fullmatch(r"(- |  )([a-z_]+): (.*)", line)
        assert m, f"unexpected line in .pre-commit-hooks.yaml: {line!r}"
        if m.group(1) == "- ":
            hooks.append({})
        hooks[-1][m.group(2)] = m.group(3).strip()
    try:
        import yaml
    except ImportError:
        return hooks
    assert yaml.safe_load(text) == hooks
    return hooks


def test_pre_commit_hooks_are_defined():
    hooks = {h["id"]: h for h in read_hooks()}
    assert set(hooks) == {"mechc-fmt", "mechc-fmt-check", "mechc-check"}
    assert hooks["mechc-fmt"]["entry"] == "mechc fmt"
    assert hooks["mechc-fmt-check"]["entry"] == "mechc fmt --check"
    # pre-commit runs hooks at the repository's top: imports may read the whole checkout
    assert hooks["mechc-check"]["entry"] == "mechc check --root ."
    for hook in hooks.values():
        assert hook["language"] == "python"
        assert re.search(hook["files"], "lib/walker.mech")
        assert not re.search(hook["files"], "README.md")
        assert hook["name"]


def test_pre_commit_hook_entries_are_real_commands():
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    for hook in read_hooks():
        program, command, *flags = hook["entry"].split()
        assert program == "mechc"
        assert command in sub.choices
        # pre-commit appends the staged files' names
        args = build_parser().parse_args([command, *flags, "a.mech", "b.mech"])
        assert args.command == command


def test_the_workflow_page_examples_are_canonical_and_check_clean():
    from mechc.compiler import compile_text

    text = (REPO / "docs" / "workflow.md").read_text("utf-8")
    blocks = re.findall(r"```mech\n(.*?)```", text, re.S)
    assert len(blocks) >= 2
    for block in blocks:
        assert format_source(block) == block
        result = compile_text(block)
        assert [d.code for d in result.diagnostics] == [] and result.ok


def test_the_hooks_are_documented():
    text = (REPO / "docs" / "workflow.md").read_text("utf-8")
    for hook in read_hooks():
        assert hook["id"] in text


# ---- the Pygments lexer ------------------------------------------------------------------------

def test_pygments_finds_the_lexer():
    from pygments.lexers import get_lexer_by_name, get_lexer_for_filename

    from mechc.pygments_lexer import MechLexer

    assert isinstance(get_lexer_by_name("mech"), MechLexer)
    assert isinstance(get_lexer_by_name("mechc"), MechLexer)
    assert isinstance(get_lexer_for_filename("walker.mech"), MechLexer)


@pytest.mark.parametrize("path", CORPUS, ids=[_id(p) for p in CORPUS])
def test_the_lexer_reads_every_file_that_parses(path: Path):
    from pygments.token import Error

    from mechc.pygments_lexer import MechLexer

    text, _ = loaded(path)
    tokens = list(MechLexer(stripnl=False).get_tokens(text))
    assert [v for tt, v in tokens if tt in Error] == []
    assert "".join(v for _, v in tokens).rstrip("\n") == text.replace("\r\n", "\n").rstrip("\n")


def test_the_lexer_token_types():
    from pygments.token import Comment, Keyword, Name, Number, Operator, String

    from mechc.pygments_lexer import MechLexer

    src = ('import "std/fourbar.mech"\nmechanism walker {\n    param r = 2.5 mm  # radius\n'
           "    joint X = rotate(polar(r, 90 deg), 30 deg)\n"
           "    use leg = jansen_leg(O = O, X = X) at (0, 0) rotate 30 deg mirror\n"
           "    trace leg.F\n    drive d rotary at O from ground to X { speed 60 rpm }\n}\n")
    toks = [(tt, v) for tt, v in MechLexer().get_tokens(src) if v.strip()]
    kinds = {v: tt for tt, v in reversed(toks)}  # the first occurrence of each text
    assert kinds["import"] in Keyword and kinds['"std/fourbar.mech"'] in String
    assert kinds["mechanism"] in Keyword and kinds["walker"] in Name.Class
    assert kinds["param"] in Keyword and kinds["use"] in Keyword and kinds["mirror"] in Keyword
    assert kinds["2.5"] in Number.Float and kinds["mm"] in Keyword.Type
    assert kinds["90"] in Number.Integer and kinds["deg"] in Keyword.Type
    assert kinds["# radius"] in Comment
    assert kinds["polar"] in Name.Builtin and kinds["rotate"] in Name.Builtin
    assert ("Token.Keyword", "rotate") in [(str(tt), v) for tt, v in toks]  # `rotate 30 deg`
    assert kinds["jansen_leg"] in Name.Class
    assert kinds["F"] in Name.Attribute and kinds["="] in Operator
    assert kinds["rpm"] in Keyword.Type and kinds["speed"] in Keyword


def test_the_lexer_knows_every_keyword_and_builtin():
    from mechc.compiler.functions import BUILTIN_NAMES
    from mechc.compiler.lexer import KEYWORDS, UNIT_NAMES
    from mechc.pygments_lexer import BUILTIN_CONSTANTS, BUILTIN_FUNCTIONS, UNITS
    from mechc.pygments_lexer import KEYWORDS as LEXER_KEYWORDS

    grammar = (REPO / "grammar" / "mech.lark").read_text("utf-8")
    rules = "\n".join(line for line in grammar.splitlines() if not line.lstrip().startswith("//"))
    literals = set(re.findall(r'"([a-z]+)"', rules))
    assert KEYWORDS <= LEXER_KEYWORDS
    assert literals <= LEXER_KEYWORDS
    # the reserved words are the declarations (and `import`); the rest are soft, and the lexer
    # shows those as keywords only where the parser read them as keywords
    from mechc.compiler.lexer import RESERVED, SOFT_KEYWORDS
    from mechc.pygments_lexer import DECLARATIONS, OTHER_KEYWORDS
    assert set(DECLARATIONS) | {"import"} == RESERVED
    assert set(OTHER_KEYWORDS) == SOFT_KEYWORDS
    assert set(BUILTIN_NAMES) <= set(BUILTIN_FUNCTIONS) | set(BUILTIN_CONSTANTS)
    assert set(UNIT_NAMES) == set(UNITS)


def test_rich_still_highlights():
    from rich.console import Console
    from rich.syntax import Syntax

    console = Console(file=io.StringIO(), force_terminal=True, width=80)
    console.print(Syntax("ground O = (0, 0)  # pivot", "mech"))
    console.print(Syntax("x = 1", "python"))
    assert "pivot" in console.file.getvalue()


def test_the_formatter_does_not_import_pygments_or_the_runtime(tmp_path):
    import json
    import subprocess

    code = ("import sys, json\nfrom mechc.compiler.fmt import format_source\n"
            "format_source('mechanism m { ground O = (0, 0) }')\n"
            "print(json.dumps(sorted(sys.modules)))\n")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=tmp_path, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    modules = set(json.loads(proc.stdout.splitlines()[-1]))
    assert not {m for m in modules if m.split(".")[0] in ("pygments", "numpy", "rich")}
    assert "mechc.runtime" not in modules and "mechc.cli" not in modules


def test_the_safety_check_refuses_a_layout_that_changes_the_program(monkeypatch, tmp_path,
                                                                     capsys):
    """Should a formatter bug ever change a token, nothing is returned or written."""
    import mechc.compiler.fmt as fmt_module
    from mechc.compiler.diagnostics import InternalError

    layout = fmt_module._layout
    monkeypatch.setattr(fmt_module, "_layout",
                        lambda items: layout(items).replace("(0, 0)", "(0, 1)"))
    with pytest.raises(InternalError):
        format_source(UGLY)
    path = tmp_path / "a.mech"
    path.write_text(UGLY)
    code, _out, err = run(["fmt", path], capsys)
    assert code == 1 and "internal error" in err
    assert path.read_text() == UGLY
