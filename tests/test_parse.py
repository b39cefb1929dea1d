"""The parser: AST shape, spans, lexical rules, the spec examples, and syntax errors in words."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mechc.compiler import ast, compile_text
from mechc.compiler.diagnostics import Diagnostics
from mechc.compiler.parse import parse_source
from mechc.compiler.source import SourceMap, Span

REPO = Path(__file__).resolve().parents[1]
SPEC_EXAMPLES = REPO.parent / "shared" / "spec" / "examples"


def spec_examples(sub: str = "") -> list[Path]:
    folder = SPEC_EXAMPLES / sub if sub else SPEC_EXAMPLES
    return sorted(folder.glob("*.mech")) if folder.is_dir() else []


def parse(text: str):
    sources = SourceMap()
    diags = Diagnostics()
    sf = sources.add("test.mech", text)
    return parse_source(sf, diags), list(diags), sf


def parse_ok(text: str) -> ast.Module:
    module, diags, _ = parse(text)
    assert not diags, diags
    assert module is not None
    return module


def syntax_errors(text: str):
    module, diags, sf = parse(text)
    assert module is None
    assert diags
    return diags, sf


def children(node):
    """Direct child nodes (dataclasses with a span) of an AST node."""
    for f in dataclasses.fields(node):
        value = getattr(node, f.name)
        stack = [value]
        while stack:
            v = stack.pop()
            if isinstance(v, tuple):
                stack.extend(v)
            elif dataclasses.is_dataclass(v) and not isinstance(v, Span):
                yield v


def walk(node, parent=None):
    yield node, parent
    for c in children(node):
        yield from walk(c, node)


STATEMENT_KEYWORD = {
    ast.Param: "param", ast.Units: "units", ast.LinkDecl: "link", ast.WheelDecl: "wheel",
    ast.SlotDecl: "slot", ast.PrismaticDecl: "prismatic", ast.DriveDecl: "drive",
    ast.TraceDecl: "trace", ast.SimulateDecl: "simulate", ast.Mechanism: "mechanism",
    ast.Import: "import",
}


def check_spans(text: str, module: ast.Module) -> None:
    """Every span slices the source back to what was written."""
    for node, parent in walk(module):
        s = node.span
        assert 0 <= s.start <= s.end <= len(text), node
        piece = text[s.start:s.end]
        if isinstance(node, ast.Module):
            continue
        assert piece == piece.strip(), (type(node).__name__, piece)
        assert piece, node
        if parent is not None and not isinstance(parent, ast.Module):
            assert parent.span.start <= s.start <= s.end <= parent.span.end, (node, parent)
        if isinstance(node, (ast.Ident, ast.Name)):
            assert piece == node.name
        elif isinstance(node, ast.Number):
            assert piece == node.text
        elif isinstance(node, ast.PointDecl):
            assert piece.startswith(node.kind + " ")
        elif type(node) in STATEMENT_KEYWORD:
            assert piece.startswith(STATEMENT_KEYWORD[type(node)])
        elif isinstance(node, ast.Call):
            assert piece.startswith(node.func.name) and piece.endswith(")")
        elif isinstance(node, ast.Intersect):
            assert piece.startswith("intersect") and piece.endswith(")")
        elif isinstance(node, ast.Vector):
            assert piece.startswith("(") and piece.endswith(")")
        elif isinstance(node, ast.ListExpr):
            assert piece.startswith("[") and piece.endswith("]")
        elif isinstance(node, ast.Binary):
            op = text[node.op_span.start:node.op_span.end]
            assert op == node.op


# ---- AST shape ---------------------------------------------------------------------------------

FOURBAR = """\
# a comment before everything
import "std/fourbar.mech"
param k = 2 * (3 + 4) in 1 .. 20   # a range
mechanism fourbar {
    units mm
    ground O2 = (0, 0)
    ground O4 = (60, 0)
    joint  A  = polar(20 mm, 90 deg)
    joint  B  = intersect(circle(A, 70), circle(O4, 50), left)
    point  P  = intersect(circle(A, 30), line(B, O4), near (40, 40))
    link crank = [O2, A]; link coupler = [A, B, P]
    link rocker = [O4, B]
    drive motor rotary at O2 from ground to A { speed 60 rpm }
    trace P, B
    simulate { duration 2 s  steps 720 }
}
"""


def test_module_shape():
    m = parse_ok(FOURBAR)
    assert [i.path for i in m.imports] == ["std/fourbar.mech"]
    assert [p.name.name for p in m.params] == ["k"]
    (mech,) = m.mechanisms
    assert mech.name.name == "fourbar"
    kinds = [type(s).__name__ for s in mech.body]
    assert kinds == ["Units", "PointDecl", "PointDecl", "PointDecl", "PointDecl", "PointDecl",
                     "LinkDecl", "LinkDecl", "LinkDecl", "DriveDecl", "TraceDecl",
                     "SimulateDecl"]
    assert [s.kind for s in mech.body if isinstance(s, ast.PointDecl)] == [
        "ground", "ground", "joint", "joint", "point"]


def test_param_with_range():
    (p,) = parse_ok(FOURBAR).params
    assert isinstance(p.value, ast.Binary) and p.value.op == "*"
    assert isinstance(p.value.right, ast.Binary) and p.value.right.op == "+"
    assert isinstance(p.low, ast.Number) and p.low.value == 1
    assert isinstance(p.high, ast.Number) and p.high.value == 20


def test_numbers_keep_value_unit_and_text():
    mech = parse_ok(FOURBAR).mechanisms[0]
    a = mech.body[3]
    assert isinstance(a.value, ast.Call) and a.value.func.name == "polar"
    r, th = a.value.args
    assert (r.value, r.unit, r.text) == (20.0, "mm", "20 mm")
    assert (th.value, th.unit, th.text) == (90.0, "deg", "90 deg")


def test_intersect_and_picks():
    mech = parse_ok(FOURBAR).mechanisms[0]
    b, p = mech.body[4].value, mech.body[5].value
    assert isinstance(b, ast.Intersect) and b.pick.kind == "left" and b.pick.near is None
    assert [s.func.name for s in (b.first, b.second)] == ["circle", "circle"]
    assert isinstance(p, ast.Intersect) and p.pick.kind == "near"
    assert isinstance(p.pick.near, ast.Vector)
    assert p.second.func.name == "line"


def test_links_drive_trace_simulate():
    mech = parse_ok(FOURBAR).mechanisms[0]
    coupler = mech.body[7]
    assert coupler.name.name == "coupler"
    assert [i.name for i in coupler.points] == ["A", "B", "P"]
    drive = mech.body[9]
    assert isinstance(drive.form, ast.RotaryForm)
    assert (drive.form.at.name, drive.form.reference.name, drive.form.to.name) == (
        "O2", "ground", "A")
    assert drive.schedule.kind == "speed"
    assert (drive.schedule.value.value, drive.schedule.value.unit) == (60.0, "rpm")
    assert [i.name for i in mech.body[10].points] == ["P", "B"]
    sim = mech.body[11]
    assert [(i.key, i.value.value) for i in sim.items] == [("duration", 2.0), ("steps", 720.0)]


def test_precedence_and_associativity():
    (p, q, r, s) = parse_ok("param p = 1 + 2 * 3\nparam q = -x ^ 2\nparam r = 2 ^ 3 ^ 2\n"
                            "param s = (1 - 2) - 3\n").params
    assert p.value.op == "+" and p.value.right.op == "*"
    # unary minus binds looser than ^: -(x^2)
    assert isinstance(q.value, ast.Unary) and q.value.operand.op == "^"
    # ^ is right-associative: 2^(3^2)
    assert r.value.op == "^" and isinstance(r.value.right, ast.Binary)
    assert s.value.op == "-" and isinstance(s.value.left, ast.Binary)


def test_attributes_and_vectors():
    (p,) = parse_ok("param p = (A + (1, 2,)).x").params
    assert isinstance(p.value, ast.Attr) and p.value.attr.name == "x"
    assert isinstance(p.value.base, ast.Binary)
    assert isinstance(p.value.base.right, ast.Vector)


def test_other_statement_forms():
    m = parse_ok("""mechanism m {
    wheel g1 center O1 radius 20 carries [A]
    wheel g2 center O2 teeth 30 module 2 on arm
    mesh g1 with g2 internal
    belt g1 with g2 crossed
    slot s on ground from P to Q carries S
    prismatic pr on ground from P to Q carries yoke at Y
    drive a linear on s { offset = 3 mm }
    drive b linear between P and Q { length = initial }
}""").mechanisms[0]
    w1, w2, mesh, belt, slot, pr, a, b = m.body
    assert w1.radius.value == 20 and w1.teeth is None and [i.name for i in w1.carries[0]] == ["A"]
    assert w2.teeth.value == 30 and w2.module.value == 2 and [i.name for i in w2.on] == ["arm"]
    assert (mesh.what, mesh.kind.name) == ("mesh", "internal")
    assert (belt.what, belt.kind.name) == ("belt", "crossed")
    assert (slot.body.name, slot.start.name, slot.end.name, slot.carried.name) == (
        "ground", "P", "Q", "S")
    assert (pr.block.name, pr.at.name) == ("yoke", "Y")
    assert isinstance(a.form, ast.LinearOnForm) and a.schedule.kind == "offset"
    assert isinstance(b.form, ast.LinearBetweenForm) and b.schedule.kind == "length"


# ---- spans -------------------------------------------------------------------------------------

def test_spans_slice_back_to_the_source():
    check_spans(FOURBAR, parse_ok(FOURBAR))


def test_statement_spans_are_exact():
    text = FOURBAR
    mech = parse_ok(text).mechanisms[0]
    piece = lambda node: text[node.span.start:node.span.end]  # noqa: E731
    assert piece(mech.body[1]) == "ground O2 = (0, 0)"
    assert piece(mech.body[6]) == "link crank = [O2, A]"
    assert piece(mech.body[9]) == "drive motor rotary at O2 from ground to A { speed 60 rpm }"
    assert piece(mech.body[1].value) == "(0, 0)"
    assert piece(mech.body[3].value) == "polar(20 mm, 90 deg)"
    assert piece(mech).startswith("mechanism fourbar {") and piece(mech).endswith("}")
    assert piece(mech.name) == "fourbar"


def test_spans_are_half_open_offsets():
    text = "param k = 12"
    (p,) = parse_ok(text).params
    assert (p.value.span.start, p.value.span.end) == (10, 12)
    assert (p.name.span.start, p.name.span.end) == (6, 7)
    assert (p.span.start, p.span.end) == (0, 12)


@pytest.mark.parametrize("path", spec_examples(), ids=lambda p: p.name)
def test_spans_of_spec_examples(path):
    text = path.read_text("utf-8")
    check_spans(text, parse_ok(text))


# ---- lexical rules -----------------------------------------------------------------------------

def test_comments_everywhere():
    m = parse_ok("""# leading
mechanism m {   # after the brace
    # a whole line
    ground O = (0, 0)  # after a statement
    joint A = (1,  # inside brackets
               2)
}  # after the block
# trailing""")
    assert len(m.mechanisms[0].body) == 2


def test_semicolons_separate_statements():
    m = parse_ok("mechanism m { ground O = (0, 0); joint A = (1, 2);; link l = [O, A] }")
    assert [type(s).__name__ for s in m.mechanisms[0].body] == ["PointDecl", "PointDecl",
                                                                "LinkDecl"]


def test_line_breaks_inside_brackets_and_after_a_trailing_operator():
    m = parse_ok("""mechanism m {
    joint A = (1, 2) +
        (3,
         4)
    link l = [O,
              A,
    ]
    trace A,
          O
    param k = 2 *
        3
}""")
    a, link, trace, k = m.mechanisms[0].body
    assert isinstance(a.value, ast.Binary) and isinstance(a.value.right, ast.Vector)
    assert [i.name for i in link.points] == ["O", "A"]
    assert [i.name for i in trace.points] == ["A", "O"]
    assert k.value.op == "*"


def test_a_line_break_ends_a_statement():
    # `- (3, 4)` on its own line is not a continuation: it is a syntax error
    diags, _ = syntax_errors("mechanism m {\n  joint A = (1, 2)\n  - (3, 4)\n}")
    assert diags[0].code == "M0101"


def test_unit_names_are_only_units_after_a_number():
    m = parse_ok("param m = 15\nparam s = m * 2 s\nparam deg = 3")
    assert [p.name.name for p in m.params] == ["m", "s", "deg"]
    assert m.params[1].value.right.unit == "s"
    assert m.params[1].value.left.name == "m"


def test_compound_unit_is_one_token():
    (p,) = parse_ok("param w = 360 deg/s").params
    assert (p.value.value, p.value.unit) == (360.0, "deg/s")


def test_soft_keywords_are_names_and_reserved_words_are_reported():
    # `length` is a keyword only inside a drive's schedule (tests/test_soft_keywords.py has the
    # whole list); `link` begins a statement, so it is reserved
    r = compile_text("mechanism m {\n  param length = 3\n}")
    assert not [d for d in r.diagnostics if d.is_error]
    r = compile_text("mechanism m {\n  param link = 3\n}")
    (d,) = [d for d in r.diagnostics if d.is_error]
    assert d.code == "M0203"
    assert "begins a statement" in d.message and "`link`" in d.message


# ---- the spec examples -------------------------------------------------------------------------

def test_spec_examples_are_present_or_skipped():
    if not SPEC_EXAMPLES.is_dir():
        pytest.skip(f"no spec examples at {SPEC_EXAMPLES}")
    assert spec_examples(), SPEC_EXAMPLES


@pytest.mark.parametrize("path", spec_examples(), ids=lambda p: p.name)
def test_every_spec_example_parses(path):
    module = parse_ok(path.read_text("utf-8"))
    assert module.mechanisms


@pytest.mark.parametrize("path", [p for p in spec_examples("bad") if p.name != "syntax.mech"],
                         ids=lambda p: p.name)
def test_bad_spec_examples_parse(path):
    # their mistakes are in meaning, not in syntax
    parse_ok(path.read_text("utf-8"))


def test_bad_spec_syntax_example():
    path = SPEC_EXAMPLES / "bad" / "syntax.mech"
    if not path.is_file():
        pytest.skip(f"no {path}")
    diags, sf = syntax_errors(path.read_text("utf-8"))
    assert diags[0].code == "M0101"
    assert sf.line_col(diags[0].span.start) == (2, 21)


# ---- syntax errors -----------------------------------------------------------------------------

def test_unclosed_paren_at_end_of_line():
    text = "mechanism oops {\n    ground O = (0, 0\n    joint  A = (0, 20)\n}\n"
    diags, sf = syntax_errors(text)
    d = diags[0]
    assert d.code == "M0101"
    assert "expected `)` or `,`" in d.message
    end_of_line_2 = text.index("\n", text.index("ground"))
    assert d.span.start == end_of_line_2
    assert sf.line_col(d.span.start) == (2, len("    ground O = (0, 0") + 1)
    # the opening bracket is pointed at too
    assert any(text[lab.span.start:lab.span.end] == "(" for lab in d.secondary)
    assert "`)`" in (d.help or "")


def test_unexpected_end_of_file_points_at_the_end():
    text = "mechanism oops {\n    ground O = (0, 0)\n    joint  A = (0, 20)"
    diags, _sf = syntax_errors(text)
    d = diags[-1]
    assert d.code == "M0103"
    assert d.span.start == d.span.end == len(text)
    assert "`}`" in (d.help or "")


def test_unexpected_end_of_file_with_trailing_blank_lines():
    text = "mechanism oops {\n    ground O = (0, 0)\n\n# the end\n\n\n"
    diags, sf = syntax_errors(text)
    d = diags[-1]
    assert d.code == "M0103"
    assert d.span.start == len(text.rstrip())
    assert sf.line_col(d.span.start)[0] == 4  # the last line with anything on it


def test_unexpected_end_of_file_in_an_expression():
    text = "param k = (1 +"
    diags, _sf = syntax_errors(text)
    assert diags[-1].code == "M0103"
    assert diags[-1].span.start == len(text)


def test_unknown_unit():
    text = "mechanism m {\n    joint A = (0, 20 mmm)\n}"
    diags, _sf = syntax_errors(text)
    d = diags[0]
    assert d.code == "M0104"
    assert text[d.span.start:d.span.end] == "mmm"
    assert "did you mean `mm`" in (d.help or "")


@pytest.mark.parametrize("written, meant", [
    ("rpms", "rpm"), ("sec", "s"), ("degree", "deg"), ("mmm", "mm"),
    # plurals and spelt-out names mean the unit itself, not a speed (`deg/s`) or `ms`
    ("degs", "deg"), ("degrees", "deg"), ("cms", "cm"), ("meters", "m"),
    # a keyword at the front of a longer word (`in` of `inches`) is not split off
    ("inches", "inch"),
])
@pytest.mark.parametrize("context", ["param k = 20 {}", "mechanism m {{ joint A = (20 {}, 0) }}"],
                         ids=["param", "vector"])
def test_unknown_unit_suggestions(written, meant, context):
    text = context.format(written)
    diags, _ = syntax_errors(text)
    d = diags[0]
    assert d.code == "M0104"
    assert text[d.span.start:d.span.end] == written
    assert f"did you mean `{meant}`" in (d.help or "")


@pytest.mark.parametrize("text, word, keyword", [
    ("mechanism m { links l = [A, B] }", "links", "link"),
    ("mechanism m { joints A = (0, 0) }", "joints", "joint"),
    ("parameter k = 3", "parameter", "param"),
], ids=["links", "joints", "parameter"])
def test_a_longer_word_starting_with_a_keyword_is_one_word(text, word, keyword):
    # `links` is one word, not the keyword `link` followed by a name `s`
    diags, _ = syntax_errors(text)
    d = diags[0]
    assert d.code == "M0101"
    assert text[d.span.start:d.span.end] == word
    assert f"did you mean `{keyword}`" in (d.help or "")


def test_misspelt_statement_keyword():
    diags, _ = syntax_errors("mechanism m { ground O = (0, 0); jiont A = (0, 1) }")
    assert diags[0].code == "M0101"
    assert "did you mean `joint`" in (diags[0].help or "")


def test_missing_separator_between_statements():
    text = "mechanism m { ground O = (0, 0) joint A = (0, 1) }"
    diags, _ = syntax_errors(text)
    d = diags[0]
    assert d.code == "M0101"
    assert text[d.span.start:d.span.end] == "joint"


def test_unexpected_character():
    text = "mechanism m { ground O = (0, 0)° }"
    diags, _ = syntax_errors(text)
    d = diags[0]
    assert d.code == "M0102"
    assert text[d.span.start:d.span.end] == "°"
    assert "deg" in (d.help or "")


def test_unicode_minus_gets_a_hint():
    text = "param k = \u2212 3"
    diags, _ = syntax_errors(text)
    assert diags[0].code == "M0102"
    assert "`-`" in (diags[0].help or "")


def test_unclosed_string():
    diags, _ = syntax_errors('import "unclosed\nmechanism m {}')
    assert diags[0].code == "M0102"


def test_several_syntax_errors_are_reported():
    text = "param a = (1 +\nparam b = 2 *\nmechanism m {\n  joint A = (1, ]\n  joint B = (2, 3))\n}"
    module, diags, _ = parse(text)
    assert module is None
    assert len(diags) >= 2
    assert len({d.span.start for d in diags}) == len(diags)


def test_syntax_error_messages_are_lowercase_without_final_period():
    for text in ["mechanism m { ground O = (0, 0", "param = 3", "mechanism { }",
                 "mechanism m { link l = [A B] }", "param k = 20 mmm"]:
        _, diags, _ = parse(text)
        assert diags, text
        for d in diags:
            assert d.message[0].islower() and not d.message.endswith("."), d.message


# ---- the spans of sums and products with bracketed operands ---------------------------------

def _param_value(text: str):
    module = parse_ok(f"param a = {text}\nmechanism m {{ ground A = (0, 0) }}\n")
    return module.params[0].value


def _balanced(s: str) -> bool:
    depth = 0
    for c in s:
        depth += c in "(["
        depth -= c in ")]"
        if depth < 0:
            return False
    return depth == 0


@pytest.mark.parametrize("text, whole, left", [
    ("(1 + 2) * 3", "(1 + 2) * 3", "1 + 2"),
    ("3 * (1 + 2)", "3 * (1 + 2)", "3"),
    ("((1)) * 3 + 4", "((1)) * 3 + 4", "((1)) * 3"),
    ("(x) * (y) * ((z))", "(x) * (y) * ((z))", "(x) * (y)"),
    ("1 + [2, 3] * (4)", "1 + [2, 3] * (4)", "1"),
    ("((x + 1) * 2)", "(x + 1) * 2", "x + 1"),
])
def test_a_sum_or_product_spans_its_bracketed_operands(text, whole, left):
    """A chain's node and each partial sum or product in it cover their operands as written,
    brackets included (they used to start inside a leading bracket and end inside a closing
    one: `1 + 2) * 3`)."""
    value = _param_value(text)
    src = f"param a = {text}"
    assert src[value.span.start:value.span.end] == whole
    assert src[value.left.span.start:value.left.span.end] == left


_ATOMS = st.sampled_from(["x", "2", "3 mm", "sin(x)", "[1, 2]", "p.x", "(4, 5)"])


def _wrap(e: str) -> str:
    return f"({e})"


_EXPRS = st.recursive(
    _ATOMS,
    lambda inner: st.one_of(
        inner.map(_wrap),
        st.tuples(inner, st.sampled_from([" + ", " - ", " * ", " / ", "*", "+"]), inner)
        .map("".join),
        st.tuples(st.sampled_from(["-", "+"]), inner.map(_wrap)).map("".join),
    ),
    max_leaves=8,
)


@given(_EXPRS)
@settings(max_examples=150, deadline=None)
def test_every_sub_expression_span_is_balanced(text):
    """Every node of any expression spans balanced brackets, and the whole expression is the
    text as written (less brackets around all of it)."""
    value = _param_value(text)
    src = f"param a = {text}"
    for node in ast.iter_exprs(value):
        piece = src[node.span.start:node.span.end]
        assert piece and piece == piece.strip(), (text, piece)
        assert _balanced(piece), (text, piece)
    assert _ungrouped(src[value.span.start:value.span.end]) == _ungrouped(text)


def _ungrouped(s: str) -> str:
    """``s`` without the brackets that group all of it (a vector's are its own)."""
    while s.startswith("("):
        depth, commas, closed_at = 0, False, -1
        for i, c in enumerate(s):
            depth += c in "(["
            depth -= c in ")]"
            commas |= c == "," and depth == 1
            if depth == 0:
                closed_at = i
                break
        if closed_at != len(s) - 1 or commas:
            return s
        s = s[1:-1]
    return s
