"""Soft keywords (spec §1): only the words that begin a statement are reserved; every other word
of the language, and every function name, is a keyword only where the grammar expects one and a
free name everywhere else, declared and when used. `t`, `pi` and `initial` are predefined values.

The main check is a property: a file in which a word names something (of each kind of
declaration, used in each place a reference can stand) compiles and runs exactly as the same file
with the word renamed to `zz_name` (the same DOF, the same positions at every sample), and `mechc
fmt` lays it out canonically and without changing what it means.
"""

from __future__ import annotations

import re
from dataclasses import fields, is_dataclass

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mechc
from mechc.compiler import compile_text
from mechc.compiler.diagnostics import Diagnostics
from mechc.compiler.fmt import format_source
from mechc.compiler.functions import ARITY
from mechc.compiler.lexer import KEYWORDS, RESERVED, SOFT_KEYWORDS, STATEMENT_KEYWORDS
from mechc.compiler.parse import parse_source
from mechc.compiler.source import SourceMap

#: every word that may be a name: the soft keywords and the function and construction names
FREE_WORDS = sorted(SOFT_KEYWORDS | set(ARITY))
PREDEFINED_WORDS = ("t", "pi", "initial")

_FOURBAR_BODY = """
    ground O2 = (0, 0)
    ground O4 = (60, 0)
    joint  A  = polar(20, 90 deg)
    joint  B  = intersect(circle(A, 70), circle(O4, 50), left)
    point  P  = (30, 40)
    link crank   = [O2, A]
    link coupler = [A, B, P]
    link rocker  = [O4, B]
"""
_DRIVE = "    drive motor rotary at O2 from ground to A { speed 60 rpm }\n"
_SIM = "    simulate { duration 1 s  steps 12 }\n"


def _fourbar(**swap: str) -> str:
    """The four-bar with some of its declarations replaced (each key names a line's name)."""
    body = _FOURBAR_BODY + _DRIVE + _SIM
    for name, line in swap.items():
        body = re.sub(rf"^ *\S+ +{name} .*$", line, body, count=1, flags=re.M)
    return "mechanism m {" + body + "}\n"


#: (what is named, the mechanism to run, a file in which WORD names it and is used)
TEMPLATES: list[tuple[str, str, str]] = [
    ("file param, in expressions, a schedule and `simulate`", "m", """
param WORD = 20
mechanism m {
    ground O2 = (0, 0)
    ground O4 = (WORD * 3, 0)
    joint  A  = polar(WORD, 90 deg)
    joint  B  = intersect(circle(A, WORD * 3.5), circle(O4, WORD + 30), left)
    link crank   = [O2, A]
    link coupler = [A, B]
    link rocker  = [O4, B]
    drive motor rotary at O2 from ground to A { speed WORD * 3 rpm }
    simulate { duration WORD * 0.05 s  steps WORD - 8 }
}
"""),
    ("mechanism param with a range, called functions beside it", "m", """
mechanism m {
    param WORD = 20 mm in 10 mm .. 30 mm
    ground O2 = (0, 0)
    ground O4 = (max(WORD, 1) * 3, 0)
    joint  A  = polar(WORD, 90 deg)
    joint  B  = intersect(circle(A, 3.5 * WORD), circle(O4, -(-WORD) + 30), left)
    link crank   = [O2, A]
    link coupler = [A, B]
    link rocker  = [O4, B]
    drive motor rotary at O2 from ground to A { angle = initial + WORD / (20 mm) * 360 deg/s * t }
    simulate { duration 1 s  steps 12 }
}
"""),
    ("mechanism, used as a part", "top", """
mechanism WORD {
    ground O2 = (0, 0)
    ground O4 = (60, 0)
    joint  A  = (0, 20)
    joint  B  = intersect(circle(A, 70), circle(O4, 50), left)
    link crank   = [O2, A]
    link coupler = [A, B]
    link rocker  = [O4, B]
}
mechanism top {
    use leg = WORD()
    drive motor rotary at leg.O2 from ground to leg.A { speed 60 rpm }
    simulate { duration 1 s  steps 12 }
}
"""),
    ("ground point: circle centre, link list, attribute", "m",
     _fourbar(O4="    ground WORD = (60, 0)",
              B="    joint B = intersect(circle(A, 70), circle(WORD, 50), left)",
              P="    point P = (WORD.x / 2, 40)",
              rocker="    link rocker = [WORD, B]")),
    ("ground point: drive axis", "m",
     _fourbar(O2="    ground WORD = (0, 0)", crank="    link crank = [WORD, A]",
              motor="    drive motor rotary at WORD from ground to A { speed 60 rpm }")),
    ("joint: intersection, link lists, expression, trace", "m",
     _fourbar(B="    joint WORD = intersect(circle(A, 70), circle(O4, 50), left)",
              P="    point P = WORD + (-10, 15)", coupler="    link coupler = [A, WORD, P]",
              rocker="    link rocker = [O4, WORD]\n    trace WORD, P")),
    ("joint: driven joint and circle centre", "m",
     _fourbar(A="    joint WORD = polar(20, 90 deg)",
              B="    joint B = intersect(circle(WORD, 70), circle(O4, 50), left)",
              crank="    link crank = [O2, WORD]", coupler="    link coupler = [WORD, B, P]",
              motor="    drive motor rotary at O2 from ground to WORD { speed 60 rpm }")),
    ("ground point after `near`", "m",
     _fourbar(O2="    ground O2 = (0, 0)\n    ground WORD = (40, 70)",
              B="    joint B = intersect(circle(A, 70), circle(O4, 50), near WORD)")),
    ("tracer point", "m",
     _fourbar(P="    point WORD = (30, 40)", coupler="    link coupler = [A, B, WORD]",
              rocker="    link rocker = [O4, B]\n    trace WORD")),
    ("link", "m", _fourbar(coupler="    link WORD = [A, B, P]")),
    ("drive", "m", _fourbar(motor="    drive WORD rotary at O2 from ground to A { speed 60 rpm }")),
    ("the `from` point of a relative drive, and the joint it turns at", "m", """
mechanism m {
    ground WORD = (0, 0)
    joint  A = (0, 30)
    joint  B = (30, 30)
    link upper_arm = [WORD, A]
    link forearm   = [A, B]
    drive shoulder rotary at WORD from ground to A { speed 10 rpm }
    drive elbow rotary at A from WORD to B { angle = initial + 45 deg/s * t }
    simulate { duration 1 s  steps 12 }
}
"""),
    ("link a slot runs on", "m", """
mechanism m {
    ground O2 = (0, 0)
    ground O4 = (0, -20)
    joint  A  = polar(40, 90 deg)
    joint  S  = O4 + (A - O4) * (100 / dist(O4, A))
    link crank = [O2, A]
    link WORD  = [O4, S]
    slot groove on WORD from O4 to S carries A
    drive motor rotary at O2 from ground to A { speed 60 rpm }
    trace S
    simulate { duration 1 s  steps 12 }
}
"""),
    ("slot, driven `linear on` it", "m", """
mechanism m {
    ground O  = (0, 0)
    ground R1 = (40, 20)
    ground R2 = (140, 20)
    joint  A  = polar(25, 45 deg)
    joint  C  = intersect(circle(A, 90), line(R1, R2), near (100, 20))
    link crank = [O, A]
    link rod   = [A, C]
    slot WORD on ground from R1 to R2 carries C
    drive push linear on WORD { offset = initial - 10 mm/s * t }
    simulate { duration 1 s  steps 12 }
}
"""),
    ("prismatic, its rod and `linear between`", "m", """
mechanism m {
    ground O  = (0, 0)
    ground Q  = (30, -50)
    joint  P  = polar(90 mm, 20 deg)
    joint  K  = Q + (P - Q) * (75 / dist(Q, P))
    joint  Pc = P + (Q - P) * (60 / dist(Q, P))
    link boom   = [O, P]
    link barrel = [Q, K]
    link rod    = [P, Pc]
    prismatic WORD on barrel from Q to K carries rod at Pc
    drive lift linear between P and Q { length = initial + 10 mm/s * t }
    simulate { duration 1 s  steps 12 }
}
"""),
    ("the body a prismatic carries", "m", """
mechanism m {
    ground O  = (0, 0)
    ground Q  = (30, -50)
    joint  WORD = polar(90 mm, 20 deg)
    joint  K  = Q + (WORD - Q) * (75 / dist(Q, WORD))
    joint  Pc = WORD + (Q - WORD) * (60 / dist(Q, WORD))
    link boom   = [O, WORD]
    link barrel = [Q, K]
    link rod    = [WORD, Pc]
    prismatic bore on barrel from Q to K carries rod at Pc
    drive lift linear between WORD and Q { length = initial + 10 mm/s * t }
    simulate { duration 1 s  steps 12 }
}
"""),
    ("wheel in a mesh", "m", """
mechanism m {
    param z1 = 20
    ground O1 = (0, 0)
    ground O2 = (60, 0)
    point  P1 = O1 + polar(15 mm, 90 deg)
    point  P2 = O2 + polar(30 mm, 90 deg)
    wheel WORD center O1 teeth z1 module 2 mm carries [P1]
    wheel gear center O2 teeth 40 module 2 mm carries [P2]
    mesh WORD with gear external
    drive motor rotary at O1 from ground to P1 { speed 120 rpm }
    simulate { duration 1 s  steps 12 }
}
"""),
    ("part instance, its points in lists, drives and expressions", "top", """
mechanism part {
    ground O2 = (0, 0)
    ground O4 = (60, 0)
    joint  A  = (0, 20)
    joint  B  = intersect(circle(A, 70), circle(O4, 50), left)
    link crank   = [O2, A]
    link coupler = [A, B]
    link rocker  = [O4, B]
}
mechanism top {
    use WORD = part() at (5, 5)
    joint E = WORD.B + (WORD.B.x - WORD.O4.x, 10)
    link ext = [WORD.O4, WORD.B, E]
    drive motor rotary at WORD.O2 from ground to WORD.A { speed 60 rpm }
    trace E, WORD.B
    simulate { duration 1 s  steps 12 }
}
"""),
    ("a part's param and point, given by `use`", "top", """
mechanism part {
    param WORD = 20 mm
    ground WORD_pivot = (0, 0)
    ground O4 = (60, 0)
    joint  A  = polar(WORD, 90 deg)
    joint  B  = intersect(circle(A, 70), circle(O4, 50), left)
    link crank   = [WORD_pivot, A]
    link coupler = [A, B]
    link rocker  = [O4, B]
}
mechanism top {
    ground O = (0, 0)
    use leg = part(WORD = 22 mm, WORD_pivot = O) rotate 10 deg
    drive motor rotary at O from ground to leg.A { speed 60 rpm }
    simulate { duration 1 s  steps 12 }
}
"""),
    ("a part's point, bound to an outer point", "top", """
mechanism part {
    ground WORD = (0, 0)
    ground O4 = (60, 0)
    joint  A  = (0, 20)
    joint  B  = intersect(circle(A, 70), circle(O4, 50), left)
    link crank   = [WORD, A]
    link coupler = [A, B]
    link rocker  = [O4, B]
}
mechanism top {
    ground WORD = (0, 0)
    use leg = part(WORD = WORD) mirror
    drive motor rotary at WORD from ground to leg.A { speed 60 rpm }
    simulate { duration 1 s  steps 12 }
}
"""),
]


def _text(template: str, word: str) -> str:
    return re.sub(r"\bWORD", word, template)


def _run(text: str, mech: str):
    m = mechc.loads(text, mechanism=mech)
    (analysis,) = [a for a in m.result.analyses if a.model.name == mech]
    return analysis.mobility.dof_free, m.simulate()


def _shape(node):
    """An AST node without its spans (to compare two parses of one text)."""
    if isinstance(node, (tuple, list)):
        return tuple(_shape(n) for n in node)
    if is_dataclass(node) and not isinstance(node, type):
        return (type(node).__name__,) + tuple(
            _shape(getattr(node, f.name)) for f in fields(node)
            if "span" not in f.name)
    return node


def _parse(text: str):
    diags = Diagnostics()
    sm = SourceMap()
    sf = sm.add("<t>", text)
    tree = parse_source(sf, diags)
    assert tree is not None, [d.message for d in diags]
    return _shape(tree)


_REFERENCE = {name: _run(_text(t, "zz_name"), mech) for name, mech, t in TEMPLATES}


def _same_as_reference(name: str, mech: str, template: str, word: str) -> None:
    text = _text(template, word)
    dof, result = _run(text, mech)
    ref_dof, ref = _REFERENCE[name]
    assert dof == ref_dof
    assert result.P.shape == ref.P.shape
    np.testing.assert_allclose(result.P, ref.P, rtol=0, atol=1e-9)
    assert result.point_names == tuple(n.replace("zz_name", word) for n in ref.point_names)
    formatted = format_source(text)
    assert format_source(formatted) == formatted
    assert _parse(formatted) == _parse(text)


@settings(max_examples=150, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(word=st.sampled_from(FREE_WORDS), case=st.sampled_from(TEMPLATES))
def test_a_free_word_names_anything_like_any_other_name(word, case):
    name, mech, template = case
    _same_as_reference(name, mech, template, word)


@pytest.mark.parametrize("word", sorted(SOFT_KEYWORDS))
def test_each_soft_keyword_as_a_point_and_a_param(word):
    # every soft keyword at least once in the two kinds that reach most places
    for name, mech, template in (TEMPLATES[0], TEMPLATES[5]):
        _same_as_reference(name, mech, template, word)


@pytest.mark.parametrize("k", range(len(TEMPLATES)), ids=[name for name, _, _ in TEMPLATES])
def test_each_kind_of_name_with_three_soft_keywords(k):
    # every template at least three times, with words spread over the whole list
    name, mech, template = TEMPLATES[k]
    soft = sorted(SOFT_KEYWORDS)
    for j in range(3):
        _same_as_reference(name, mech, template, soft[(7 * k + 11 * j) % len(soft)])


def test_the_word_lists_cover_the_grammar():
    from importlib import resources

    grammar = resources.files("mechc.grammar").joinpath("mech.lark").read_text("utf-8")
    code = "\n".join(line.split("//")[0] for line in grammar.splitlines())
    words = set(re.findall(r"\"([a-z]+)\"", code))
    assert words == KEYWORDS
    assert not RESERVED & SOFT_KEYWORDS
    assert set(STATEMENT_KEYWORDS) <= RESERVED
    assert RESERVED - set(STATEMENT_KEYWORDS) == {"import", "mechanism"}


def test_only_intersect_meets_a_name_in_one_parser_state():
    # the states where the contextual lexer offers both a name and a keyword: there the
    # keyword would win, so each one needs the post-lexer's look-ahead (only `intersect`) or
    # must be reserved (`ground`, a body in `from ground`)
    from mechc.compiler.lexer import parser

    lark, _ = parser()
    table = lark.parser.parser.parser.parse_table
    words = {t.name: t.pattern.value for t in lark.terminals
             if t.pattern.type == "str" and t.pattern.value.isalpha()}
    both = set()
    for actions in table.states.values():
        if "NAME" in actions:
            both |= {words[a] for a in actions if a in words}
    assert both == {"intersect", "ground"}


# ---- the examples of the brief and the spec --------------------------------------------------

def test_spec_example_names_parse_and_resolve(tmp_path):
    # the spec's oscillating five-bar: mechanism `open`, links `left` and `right` (its sine of a
    # dimensionless ratio is another change's: the copy writes the angle in degrees)
    text = """
mechanism open {
    ground OL = (0, 0)
    ground OR = (40, 0)
    joint  A  = polar(20, 100 deg)
    joint  C  = OR + polar(20, 80 deg)
    joint  P  = intersect(circle(A, 45), circle(C, 45), left)
    link crank_l = [OL, A]
    link crank_r = [OR, C]
    link left    = [A, P]
    link right   = [C, P]
    drive swing_l rotary at OL from ground to A { angle = initial + 30 deg * sin(180 deg*t / 1 s) }
    drive swing_r rotary at OR from ground to C { angle = initial - 20 deg * sin(360 deg*t / 1 s) }
    simulate { duration 2 s  steps 24 }
}
"""
    m = mechc.loads(text)
    assert m.name == "open"
    assert m.simulate().valid.all()


def test_near_near_is_the_pick_then_the_point():
    text = _fourbar(O2="    ground O2 = (0, 0)\n    ground near = (40, 70)",
                    B="    joint B = intersect(circle(A, 70), circle(near, 50), near near)")
    # `circle(near, 50)`: the point near (40, 70) is not O4, so the shape differs; it still runs
    assert "near near" in format_source(text)
    _, r = _run(text, "m")
    assert r.valid.all()


def test_a_param_named_like_a_function_is_the_param_bare_and_the_function_called():
    m = mechc.loads("param max = 5\nparam length = 3\nparam x = max(max, 2) * length\n"
                    + _fourbar(O4="    ground O4 = (60 + x - 15, 0)"))
    assert m.simulate().valid.all()
    r = mechc.loads("param max = 5\n" + _fourbar(O4="    ground O4 = (max * 12, 0)"))
    assert r.simulate().valid.all()


def test_intersect_as_a_name_and_as_the_construction_in_one_file():
    m = mechc.loads("param intersect = 70\n" + _fourbar(
        B="    joint B = intersect(circle(A, intersect), circle(O4, 50), left)"))
    ref = mechc.loads(_fourbar())
    np.testing.assert_allclose(m.simulate().P, ref.simulate().P, atol=1e-9)
    # a line break inside brackets between `intersect` and its `(` is still the construction
    m2 = mechc.loads(_fourbar(
        B="    joint B = (intersect\n        (circle(A, 70), circle(O4, 50), left))"))
    np.testing.assert_allclose(m2.simulate().P, ref.simulate().P, atol=1e-9)


# ---- what stays an error ----------------------------------------------------------------------

def _errors(text: str) -> list:
    return [d for d in compile_text(text).diagnostics if d.is_error]


@pytest.mark.parametrize("word", sorted(RESERVED))
@pytest.mark.parametrize("kind", ["param", "joint", "link", "mechanism", "use"])
def test_a_reserved_word_as_a_name_says_it_begins_a_statement(word, kind):
    if kind == "mechanism":
        text = f"mechanism {word} {{\n    ground O = (0, 0)\n}}\n"
    elif kind == "use":
        text = ("mechanism p {\n    ground O = (0, 0)\n}\nmechanism m {\n"
                f"    use {word} = p()\n}}\n")
    else:
        value = {"param": "3", "joint": "(0, 0)", "link": "[O]"}[kind]
        text = f"mechanism m {{\n    ground O = (0, 0)\n    {kind} {word} = {value}\n}}\n"
    errors = _errors(text)
    assert [d.code for d in errors] == ["M0203"], [d.message for d in errors]
    assert "begins a statement" in errors[0].message and f"`{word}`" in errors[0].message


@pytest.mark.parametrize("word", PREDEFINED_WORDS)
@pytest.mark.parametrize("kind", ["param", "joint", "link", "mechanism"])
def test_a_predefined_value_as_a_name_says_so(word, kind):
    if kind == "mechanism":
        text = f"mechanism {word} {{\n    ground O = (0, 0)\n}}\n"
    else:
        value = {"param": "3", "joint": "(0, 0)", "link": "[O]"}[kind]
        text = f"mechanism m {{\n    ground O = (0, 0)\n    {kind} {word} = {value}\n}}\n"
    errors = _errors(text)
    assert [d.code for d in errors] == ["M0203"], [d.message for d in errors]
    assert "a predefined value" in errors[0].message


def test_a_bare_function_name_that_is_not_declared_says_to_call_it():
    (d,) = _errors(_fourbar(O4="    ground O4 = (sqrt, 0)"))
    assert d.code == "M0201" and "call it" in (d.help or "")


@pytest.mark.parametrize("line, found", [
    ("    joint B = intersect circle(A, 70), circle(O4, 50), left)", "expected `(` after"),
    ("    drive motor rotary at O2 from ground to A speed 60 rpm", "found the keyword `speed`"),
])
def test_syntax_errors_around_soft_words_stay_helpful(line, found):
    text = _fourbar(B=line) if "joint" in line else _fourbar(motor=line)
    diags = [d for d in compile_text(text).diagnostics if d.is_error]
    assert diags[0].code == "M0101" and found in diags[0].message, diags[0].message


# ---- highlighting -----------------------------------------------------------------------------

def test_pygments_highlights_a_soft_word_as_a_keyword_only_in_keyword_position():
    pytest.importorskip("pygments")
    from pygments.token import Keyword, Name

    from mechc.pygments_lexer import MechLexer

    text = _text(TEMPLATES[5][2], "left").replace("trace left, P", "trace left, P\n")
    toks = [(t, v) for t, v in MechLexer().get_tokens(text) if v.strip()]
    lefts = [t for t, v in toks if v == "left"]
    # the joint's name and its uses are names; the pick after the circles is the keyword
    assert lefts.count(Keyword) == 1 and all(t in Name for t in lefts if t is not Keyword)
    kinds = {v: t for t, v in MechLexer().get_tokens("mechanism open {\n    link right = "
                                                              "[A, B]\n}\n")}
    assert kinds["open"] in Name and kinds["right"] in Name and kinds["link"] in Keyword
    # a file that does not parse is still highlighted, by the words' places
    broken = "mechanism m {\n    link left = [A, B\n    wheel w center C radius 5 on left\n}\n"
    by_word = [(v, t) for t, v in MechLexer().get_tokens(broken) if v.strip()]
    assert ("left", Name) in by_word[:8] or any(v == "left" and t in Name for v, t in by_word[:8])
    assert ("on", Keyword) in by_word


@pytest.mark.parametrize("word", ["left", "near", "on", "speed", "steps", "intersect", "rotate",
                                  "open", "max", "circle", "at", "in"])
@pytest.mark.parametrize("case", TEMPLATES, ids=[name for name, _, _ in TEMPLATES])
def test_pygments_shows_a_soft_word_used_as_a_name_as_zz_name_is_shown(word, case):
    pytest.importorskip("pygments")
    from mechc.pygments_lexer import MechLexer

    _, _, template = case
    got = [(t, v) for t, v in MechLexer().get_tokens(_text(template, word)) if v.strip()]
    ref = [(t, v) for t, v in MechLexer().get_tokens(_text(template, "zz_name")) if v.strip()]
    assert len(got) == len(ref)
    for (t, v), (rt, rv) in zip(got, ref):
        if rv == "zz_name":
            assert (t, v) == (rt, word)
        elif rv.startswith("zz_name"):  # `zz_name_pivot`
            assert v == word + rv[len("zz_name"):]
        else:
            assert (t, v) == (rt, rv)


def test_fmt_lays_out_a_soft_word_used_as_a_name_as_a_name():
    text = ("param steps = 12\nmechanism open {\n    ground O = (0, 0)\n}\n"
            "mechanism m {\n  use rotate = open ( ) rotate 10 deg\n"
            "  simulate { duration steps*0.1 s steps steps }\n}\n")
    out = format_source(text)
    assert "    use rotate = open() rotate 10 deg\n" in out  # a call is tight
    assert "    simulate { duration steps * 0.1 s  steps steps }\n" in out  # items 2 apart
    assert format_source(out) == out


def test_the_predefined_values_are_the_built_in_names_that_are_not_functions():
    from mechc.compiler.functions import BUILTIN_NAMES
    from mechc.compiler.names import PREDEFINED

    assert set(PREDEFINED) == set(PREDEFINED_WORDS) == BUILTIN_NAMES - set(ARITY)
