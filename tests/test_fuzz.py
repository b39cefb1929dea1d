"""Robustness: whatever the input, `compile_text` returns a CompileResult, never an exception.

Property tests feed random text, random bytes and mutated spec examples through the whole front
end and check that every diagnostic is well formed (a known code, a span inside its file) and
renders. Explicit tests cover the file-level guards (M0001-M0005) and a large valid file.
"""

from __future__ import annotations

import io
import json
import re
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mechc.compiler import CODES, CompileResult, compile_file, compile_text
from mechc.compiler.reading import MAX_FILE_BYTES
from mechc.compiler.render import print_diagnostics, render_json, render_text

REPO = Path(__file__).resolve().parents[1]
SPEC_EXAMPLES = REPO.parent / "shared" / "spec" / "examples"

FUZZ = settings(max_examples=300, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])

# Seeds for mutation: the spec examples when they are there, and a few inline ones always.
INLINE_SEEDS = [
    """# Crank-rocker four-bar with a tracer point on the coupler.
mechanism fourbar {
    units mm
    ground O2 = (0, 0)
    ground O4 = (60, 0)
    joint  A  = (0, 20)
    joint  B  = intersect(circle(A, 70), circle(O4, 50), left)
    point  P  = intersect(circle(A, 30), circle(B, 45), left)
    link crank   = [O2, A]
    link coupler = [A, B, P]
    link rocker  = [O4, B]
    drive motor rotary at O2 from ground to A { speed 60 rpm }
    simulate { duration 1 s  steps 360 }
}
""",
    """param r = 20 mm in 5 mm .. 30 mm
mechanism slider {
    param l = 70 mm
    ground O = (0, 0); ground R1 = (-200, 0); ground R2 = (200, 0)
    joint A = polar(r, 90 deg)
    joint C = intersect(circle(A, l), line(R1, R2), near (100, 0))
    link crank = [O, A]; link rod = [A, C]
    slot rail on ground from R1 to R2 carries C
    drive motor rotary at O from ground to A {
        angle = initial + interp(t, [0 s, 1 s], [0 deg, 90 deg]) * smoothstep(0 s, 1 s, t)
    }
    trace C
}
""",
    """import "std/fourbar.mech"
mechanism gears {
    ground O1 = (0, 0)
    ground O2 = (30, 0)
    joint  A  = rotate((0, 15), -30 deg)
    wheel g1 center O1 radius 20 carries [A]
    wheel g2 center O2 teeth 10 module 2
    mesh g1 with g2 external
    belt g1 with g2 crossed
    prismatic p on ground from O1 to O2 carries g2 at O2
    drive m rotary at O1 from ground to A { speed -2 rev/s }
    drive n linear between A and O2 { length = clamp(initial + 5 mm/s * t, 1 cm, 0.1 m) }
}
""",
    """mechanism leg {
    param r = 12 in 5 .. 20
    ground O = (0, 0); ground Q = (-40, -10)
    joint X = polar(r, 90 deg)
    joint K = intersect(circle(X, 45), circle(Q, 30), left)
    point F = K + (K - X) * 0.8
    link crank = [O, X]; link coupler = [X, K, F]; link rocker = [Q, K]
}
mechanism walker {
    ground O = (0, 0)
    joint X1 = polar(12, 90 deg); joint X2 = polar(12, 270 deg)
    link crank = [O, X1, X2]
    use a = leg(O = O, X = X1, r = 12 mm)
    use b = leg(O = O, X = X2) at (0, 0) rotate 0 deg mirror
    joint E = a.F + (b.F - a.F) * 0.5
    link bar = [a.K, E]; link bar2 = [E, b.K]
    drive motor rotary at O from ground to X1 { speed 60 rpm }
    trace a.F, b.F
}
""",
]


def seed_texts() -> list[str]:
    texts = list(INLINE_SEEDS)
    for folder in (SPEC_EXAMPLES, SPEC_EXAMPLES / "bad", REPO / "stdlib"):
        if folder.is_dir():
            texts += [p.read_text("utf-8") for p in sorted(folder.glob("*.mech"))]
    return texts


SEEDS = seed_texts()

TOKENS = ["mechanism", "m", "{", "}", "(", ")", "[", "]", ",", ";", "\n", "=", "+", "-", "*",
          "/", "^", ".", "..", "#", '"', "ground", "joint", "point", "link", "wheel", "slot",
          "prismatic", "mesh", "belt", "drive", "trace", "simulate", "param", "import", "units",
          "in", "center", "radius", "teeth", "module", "on", "carries", "from", "to", "at",
          "with", "rotary", "linear", "between", "and", "speed", "angle", "offset", "length",
          "duration", "steps", "intersect", "circle", "line", "left", "right", "near", "polar",
          "rotate", "dist", "interp", "smoothstep", "clamp", "min", "max", "sin", "sqrt", "t",
          "initial", "pi", "x", "y", "A", "B", "O", "0", "1", "20", "-3.5", "1e9", "1e400",
          "90 deg", "60 rpm", "5 mm/s", "2 s", "10 mm", "mm", "deg", "rad/s", " ", "  ", "\t",
          "\r\n", "é", "\u2212", "°", "\x00", "\ufeff", "0.0", "1/0", "ground", "std/", "use",
          "mirror", "a.F", "leg("]
TOKEN_RE = re.compile(r"\w+|\s+|.", re.S)


# ---- the invariant -----------------------------------------------------------------------------

def check_result(result) -> None:
    """The only outcomes: models or diagnostics; every diagnostic is well formed and renders."""
    assert isinstance(result, CompileResult)
    diags = list(result.diagnostics)
    assert result.models or diags, "no model and no diagnostic"
    if not result.ok:
        assert any(d.is_error for d in diags)
    for d in diags:
        assert d.code in CODES, d
        assert d.message and isinstance(d.message, str)
        for span in [d.span] + [lab.span for lab in d.secondary]:
            sf = result.sources.get(span.file)
            assert sf is not None, f"{d.code}: span in no file: {span}"
            assert 0 <= span.start <= span.end <= len(sf.text), (d, len(sf.text))
    ordered = result.diagnostics.sorted()
    text = render_text(ordered, result.sources)
    assert isinstance(text, str)
    assert all(line == line.rstrip() for line in text.splitlines())
    payload = json.loads(render_json(ordered, result.sources))
    assert len(payload["diagnostics"]) == len(diags)
    for entry in payload["diagnostics"]:
        for key in ("file", "line", "column", "code", "severity", "message", "notes"):
            assert key in entry


def check_text(text: str) -> None:
    check_result(compile_text(text))


# ---- strategies --------------------------------------------------------------------------------

OPS = ("delete_char", "insert_char", "swap_chars", "duplicate", "swap_tokens", "delete_token",
       "insert_token", "splice_line", "delete_line", "truncate")

mutation = st.tuples(st.sampled_from(OPS), st.integers(0, 1 << 20), st.integers(0, 1 << 20),
                     st.one_of(st.sampled_from(TOKENS), st.text(max_size=3)))


def mutate(text: str, ops, other: str) -> str:
    for op, a, b, piece in ops:
        n = len(text)
        if op == "delete_char" and n:
            k = a % n
            text = text[:k] + text[k + 1:]
        elif op == "insert_char":
            k = a % (n + 1)
            text = text[:k] + piece + text[k:]
        elif op == "swap_chars" and n:
            i, j = sorted((a % n, b % n))
            if i != j:
                text = text[:i] + text[j] + text[i + 1:j] + text[i] + text[j + 1:]
        elif op == "duplicate" and n:
            k = a % n
            j = min(n, k + 1 + b % 40)
            text = text[:j] + text[k:j] + text[j:]
        elif op in ("swap_tokens", "delete_token", "insert_token"):
            toks = TOKEN_RE.findall(text)
            if toks:
                i, j = a % len(toks), b % len(toks)
                if op == "swap_tokens":
                    toks[i], toks[j] = toks[j], toks[i]
                elif op == "delete_token":
                    del toks[i]
                else:
                    toks.insert(i, piece if piece else toks[j])
            text = "".join(toks)
        elif op == "splice_line":
            mine, theirs = text.split("\n"), other.split("\n")
            mine.insert(a % (len(mine) + 1), theirs[b % len(theirs)])
            text = "\n".join(mine)
        elif op == "delete_line":
            lines = text.split("\n")
            del lines[a % len(lines)]
            text = "\n".join(lines)
        elif op == "truncate" and n:
            text = text[:a % n]
    return text


# ---- property tests ----------------------------------------------------------------------------

@FUZZ
@given(st.text(max_size=400))
def test_random_text(text):
    check_text(text)


@FUZZ
@given(st.lists(st.sampled_from(TOKENS), max_size=80).map(" ".join))
def test_random_token_soup(text):
    check_text(text)


@FUZZ
@given(st.lists(st.sampled_from(TOKENS), max_size=80).map("".join))
def test_random_token_soup_without_spaces(text):
    check_text(text)


@FUZZ
@given(st.binary(max_size=400), st.sampled_from(["replace", "ignore", "surrogateescape",
                                                 "backslashreplace"]))
def test_random_bytes_decoded_leniently(data, errors):
    check_text(data.decode("utf-8", errors=errors))


@FUZZ
@given(st.binary(max_size=300))
def test_random_bytes_as_a_file(data):
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "fuzz.mech"
        path.write_bytes(data)
        check_result(compile_file(path))


@FUZZ
@given(st.sampled_from(SEEDS), st.lists(mutation, min_size=1, max_size=6), st.sampled_from(SEEDS))
def test_mutated_examples(seed, ops, other):
    check_text(mutate(seed, ops, other))


@settings(max_examples=150, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(SEEDS), st.lists(mutation, min_size=1, max_size=3), st.sampled_from(SEEDS))
def test_mutated_examples_render_in_colour(seed, ops, other):
    result = compile_text(mutate(seed, ops, other))
    check_result(result)
    out = io.StringIO()
    print_diagnostics(result.diagnostics.sorted(), result.sources, out, color=True)
    print_diagnostics(result.diagnostics.sorted(), result.sources, out, color=False)


@FUZZ
@given(st.lists(st.sampled_from(SEEDS), min_size=2, max_size=4), st.randoms(use_true_random=False))
def test_lines_spliced_between_examples(texts, rnd):
    lines = [line for t in texts for line in t.split("\n")]
    rnd.shuffle(lines)
    check_text("\n".join(lines[:rnd.randint(1, len(lines))]))


@pytest.mark.parametrize("index", range(len(SEEDS)))
def test_every_seed_is_well_formed(index):
    check_text(SEEDS[index])


# ---- file-level guards -------------------------------------------------------------------------

#: A small valid mechanism (one driven crank) that uses a file-level param `p`.
USE_P = """mechanism m {
    ground O = (0, 0)
    joint  A = (p, 10)
    link crank = [O, A]
    drive d rotary at O from ground to A { speed 60 rpm }
}
"""
CRANK = "param p = 20\n" + USE_P

def codes(result) -> list[str]:
    return [d.code for d in result.diagnostics]


def test_binary_garbage_bytes(tmp_path):
    path = tmp_path / "garbage.mech"
    path.write_bytes(bytes(range(255, -1, -1)) * 16)
    r = compile_file(path)
    check_result(r)
    assert codes(r) == ["M0001"]
    assert "UTF-8" in r.diagnostics.items[0].message


def test_invalid_utf8_in_the_middle_points_at_the_bad_byte(tmp_path):
    path = tmp_path / "latin1.mech"
    text = "mechanism m { ground O = (0, 0) } # caf\xe9"
    path.write_bytes(text.encode("latin-1"))
    r = compile_file(path)
    check_result(r)
    (d,) = r.diagnostics
    assert d.code == "M0001"
    assert d.span.start == text.index("\xe9")


def test_lone_surrogates_in_text_are_not_utf8():
    r = compile_text("mechanism m { ground O = (0, \udcff) }")
    check_result(r)
    assert codes(r) == ["M0001"]


def test_nul_bytes(tmp_path):
    text = "mechanism m {\n    ground O = (0, 0)\x00\n}\n"
    path = tmp_path / "nul.mech"
    path.write_bytes(text.encode())
    for r in (compile_file(path), compile_text(text)):
        check_result(r)
        (d,) = r.diagnostics
        assert d.code == "M0001"
        assert "NUL" in d.message
        assert d.span.start == text.index("\x00")


@pytest.mark.parametrize("text", ["", "   \n\n\t\n", "# only a comment",
                                  "# one\n   # two\n\n#three\n"])
def test_empty_and_comment_only_files(text, tmp_path):
    r = compile_text(text)
    check_result(r)
    assert codes(r) == ["M0002"]
    path = tmp_path / "empty.mech"
    path.write_text(text)
    assert codes(compile_file(path)) == ["M0002"]


def test_a_leading_byte_order_mark_is_allowed(tmp_path):
    path = tmp_path / "bom.mech"
    path.write_bytes(b"\xef\xbb\xbf" + CRANK.encode())
    r = compile_file(path)
    assert r.ok, codes(r)


def test_5000_nested_parentheses():
    n = 5000
    r = compile_text("mechanism m {\n    ground O = " + "(" * n + "(0, 0)" + ")" * n + "\n}\n")
    check_result(r)
    assert "M0005" in codes(r)


def test_5000_deep_negations():
    n = 5000
    r = compile_text("param p = " + "-(" * n + "1" + ")" * n + "\n" + USE_P)
    check_result(r)
    assert "M0005" in codes(r)


def test_5000_unary_minus_without_brackets():
    r = compile_text("param p = " + "- " * 5000 + "1\n" + USE_P)
    check_result(r)
    assert "M0005" in codes(r)


def test_5000_unclosed_brackets():
    r = compile_text("param p = " + "[" * 5000)
    check_result(r)
    assert "M0005" in codes(r)


def test_nesting_just_below_the_limit_is_fine():
    r = compile_text("param p = " + "(" * 50 + "1" + ")" * 50 +
                     "\n" + USE_P)
    check_result(r)
    assert r.ok, codes(r)


def test_a_long_flat_sum_is_not_too_deep():
    # nothing is nested in a flat sum, however long; its value is its number of terms
    r = compile_text("param p = " + " + ".join(["1"] * 200) + " - 2 * 3" +
                     "\n" + USE_P)
    assert r.ok, codes(r)
    a = r.models[0].points[r.models[0].point_index("A")]
    assert (a.x, a.y) == (194.0, 10.0)


def test_an_enormous_flat_sum_is_refused_not_a_crash():
    r = compile_text("param p = " + " + ".join(["1"] * 50_000) +
                     "\n" + USE_P)
    check_result(r)
    assert "M0005" in codes(r) or r.ok


def test_huge_file_is_refused(tmp_path):
    path = tmp_path / "huge.mech"
    line = b"# " + b"x" * 1021 + b"\n"
    with path.open("wb") as f:
        for _ in range(MAX_FILE_BYTES // len(line) + 2):
            f.write(line)
    assert path.stat().st_size > MAX_FILE_BYTES
    r = compile_file(path)
    check_result(r)
    assert codes(r) == ["M0003"]


def test_huge_text_is_refused():
    r = compile_text("#" * (MAX_FILE_BYTES + 1))
    check_result(r)
    assert codes(r) == ["M0003"]


def chain(n: int, *, backwards: bool = False) -> str:
    """n points, each placed from its neighbour, all on one driven link pivoting at P0.

    Forwards, P{i} is placed from P{i-1}; backwards, from P{i+1}, which is declared after it.
    Either way P{i} = (i, 0).
    """
    lines = ["mechanism chain {", "    ground P0 = (0, 0)"]
    if backwards:
        lines += [f"    joint P{i} = P{i + 1} - (1, 0)" for i in range(1, n - 1)]
        lines.append(f"    joint P{n - 1} = ({n - 1}, 0)")
    else:
        lines += [f"    joint P{i} = P{i - 1} + (1, 0)" for i in range(1, n)]
    lines.append("    link body = [")
    lines += [f"        {', '.join(f'P{j}' for j in range(i, min(n, i + 20)))},"
              for i in range(0, n, 20)]
    lines.append("    ]")
    lines.append("    drive d rotary at P0 from ground to P1 { speed 60 rpm }")
    lines.append("}")
    return "\n".join(lines) + "\n"


def test_large_allowed_file_compiles(tmp_path):
    n = 20_000
    path = tmp_path / "chain.mech"
    path.write_text(chain(n))
    assert path.stat().st_size < MAX_FILE_BYTES
    r = compile_file(path)
    assert r.ok, render_text(list(r.diagnostics)[:5], r.sources)
    (model,) = r.models
    assert len(model.points) == n
    last = model.points[model.point_index(f"P{n - 1}")]
    assert (last.x, last.y) == (n - 1, 0)


def test_long_chain_of_forward_references():
    n = 2000
    r = compile_text(chain(n, backwards=True))
    assert r.ok
    first = r.models[0].points[r.models[0].point_index("P1")]
    assert (first.x, first.y) == (1, 0)


# ---- numbers too large for a float -------------------------------------------------------------

@pytest.mark.parametrize("text", [
    "mechanism m { ground O = (0, 0); joint A = (0, 20); link l = [O, A]\n"
    "    simulate { steps 1e400 } }",
    "mechanism m { ground O = (0, 0); wheel g center O teeth 1e400 module 1 }",
], ids=["steps", "teeth"])
def test_overflowing_whole_numbers_are_diagnostics(text):
    r = compile_text(text)
    check_result(r)
    assert not r.ok
