"""The generated parser (compiler/generated_parser.py, written by tools/gen_parser.py): current
with the grammar, the same parser as Lark's own built from the grammar, its precompiled regular
expressions the very patterns `re` compiles, and no Lark in `mechc check`'s process.

Lark is a test-only dependency: it is what the module is checked against.
"""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mechc.compiler import generated_parser, lexer

ROOT = Path(__file__).resolve().parents[1]
GRAMMAR = ROOT / "grammar" / "mech.lark"
MECH_FILES = sorted({*ROOT.glob("examples/**/*.mech"), *ROOT.glob("stdlib/**/*.mech"),
                     *ROOT.glob("tests/diagnostics/**/*.mech"), *ROOT.glob("tests/fmt/**/*.mech")})


def _tool():
    spec = importlib.util.spec_from_file_location("gen_parser", ROOT / "tools" / "gen_parser.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_generated_module_is_current():
    """Regenerate with `python3 tools/gen_parser.py` when this fails (the grammar, the
    generator or Lark changed since the module was written)."""
    pytest.importorskip("lark")
    tool = _tool()
    text = (ROOT / "compiler" / "generated_parser.py").read_text("utf-8")
    assert tool.stale(text) == []
    assert tool.recorded(text)["grammar-sha256"] == tool.digests()["grammar-sha256"]


def test_a_changed_grammar_makes_it_stale():
    pytest.importorskip("lark")
    tool = _tool()
    text = (ROOT / "compiler" / "generated_parser.py").read_text("utf-8")
    changed = text.replace(tool.recorded(text)["grammar-sha256"], "0" * 64, 1)
    assert [p for p in tool.stale(changed) if p.startswith("grammar-sha256")]
    assert tool.stale("no header") != []


def _dump(node, file_text):
    """A tree as plain data (rule names, token types, values and spans), whichever Lark made it."""
    out = []
    stack = [(node, out)]
    while stack:
        n, into = stack.pop()
        if hasattr(n, "data"):
            meta = n.meta
            span = (None if getattr(meta, "empty", True) else
                    (meta.container_start_pos, meta.container_end_pos))
            kids: list = []
            into.append((str(n.data), span, kids))
            stack.extend((c, kids) for c in reversed(n.children))
        elif n is None:
            into.append(None)
        else:
            into.append((n.type, str(n), n.start_pos, n.end_pos))
    return out


def _outcome(lark_parser, post, text):
    post.text = text
    try:
        return ("tree", _dump(lark_parser.parse(text), text))
    except lexer.NestingTooDeep as exc:
        return ("deep", exc.token.start_pos)
    except Exception as exc:  # (each Lark's own exception classes)
        token = getattr(exc, "token", None)
        return (type(exc).__name__, getattr(exc, "pos_in_stream", None),
                None if token is None else (token.type, str(token)),
                sorted(getattr(exc, "expected", None) or ()))


@pytest.fixture(scope="module")
def lark_own():
    lark = pytest.importorskip("lark")
    post = lexer.PostLexer()
    built = lark.Lark(GRAMMAR.read_text("utf-8"), parser="lalr", lexer="contextual",
                      propagate_positions=True, maybe_placeholders=True, postlex=post)
    return built, post


@pytest.mark.parametrize("path", MECH_FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_the_same_parse_as_lark_built_from_the_grammar(path, lark_own):
    """Every file of the repository (good ones and the syntax-error cases): the same tree, or
    the same error at the same place, as Lark's own parser of grammar/mech.lark."""
    text = path.read_text("utf-8", errors="replace")
    mine, post = lexer.parser()
    assert _outcome(mine, post, text) == _outcome(*lark_own, text)


def test_each_precompiled_pattern_is_the_pattern_re_compiles():
    """Pattern objects compare equal when their flags and compiled code are the same."""
    table = generated_parser.SRE_PATTERNS
    assert len(table) > 20
    if (lexer._interpreter() or ())[:-1] != generated_parser.SRE_FOR:
        pytest.skip("the table was compiled for another interpreter (it is not used here)")
    sre = lexer.Precompiled(table, generated_parser.SRE_FOR)
    for pattern, flags in table:
        assert sre.compile(pattern, flags) == re.compile(pattern, flags), pattern
    assert sre.hits == len(table)


def test_every_scanner_of_the_parser_comes_from_the_table():
    """Each set of terminals a parser state accepts has its scanner in the table (a grammar or
    `PostLexer.always_accept` changed without regenerating would miss some: slower, not
    wrong, and this test says so)."""
    if (lexer._interpreter() or ())[:-1] != generated_parser.SRE_FOR:
        pytest.skip("the table was compiled for another interpreter")
    sre = lexer.Precompiled(generated_parser.SRE_PATTERNS, generated_parser.SRE_FOR)
    post = lexer.PostLexer()

    class Recording(lexer._ContextualLexer):
        def __init__(self, conf, states, always_accept=()):
            super().__init__(conf, states, always_accept)
            for basic in [*self.lexers.values(), self.root_lexer]:
                basic.re = sre

    built = generated_parser.Lark_StandAlone(postlex=post, propagate_positions=True,
                                             _plugins={"ContextualLexer": Recording})
    inner = built.parser.lexer.lexer
    for basic in [*inner.lexers.values(), inner.root_lexer]:
        assert basic.scanner is not None
    assert set(sre._made) <= set(generated_parser.SRE_PATTERNS)


def test_an_re_that_is_not_cpythons_compiles_with_re(monkeypatch):
    monkeypatch.setattr(lexer, "_interpreter", lambda: None)
    sre = lexer.Precompiled(generated_parser.SRE_PATTERNS, generated_parser.SRE_FOR)
    pattern, flags = next(iter(generated_parser.SRE_PATTERNS))
    assert sre.compile(pattern, flags) == re.compile(pattern, flags) and sre.hits == 0


def test_another_interpreter_compiles_with_re():
    sre = lexer.Precompiled(generated_parser.SRE_PATTERNS, ("another-python", 0))
    pattern, flags = next(iter(generated_parser.SRE_PATTERNS))
    assert sre.compile(pattern, flags) == re.compile(pattern, flags)
    assert sre.hits == 0


def test_a_damaged_entry_is_compiled_by_re():
    key = ("[a-z]+", 0)
    here = lexer._interpreter()
    assert here is not None
    sre = lexer.Precompiled({key: (0, [999_999, 1, 2], 0, {}, (None,))}, here[:-1])
    assert sre.compile(*key) == re.compile(*key)
    assert sre.match("[a-z]+", "abc1").group(0) == "abc"
    assert sre.hits == 0


def test_mechc_check_does_not_import_lark():
    code = ("import sys\nfrom mechc.cli import main\n"
            "code = main(['check', sys.argv[1]])\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('lark', 'regex')))\n"
            "sys.exit(code)\n")
    proc = subprocess.run([sys.executable, "-c", code, str(ROOT / "examples" / "fourbar.mech")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[-1] == "[]"


def test_the_parser_types_are_the_generated_modules():
    from mechc.compiler import parse, syntax_errors, tree_to_ast

    assert parse.Token is generated_parser.Token
    assert tree_to_ast.Transformer is generated_parser.Transformer
    assert syntax_errors.UnexpectedToken is generated_parser.UnexpectedToken
    tokens: list = []
    from mechc.compiler.diagnostics import Diagnostics
    from mechc.compiler.source import SourceMap

    sf = SourceMap().add("<t>", "mechanism m {\n  ground A = (0, 0)\n}\n")
    assert parse.parse_source(sf, Diagnostics(), tokens) is not None
    assert tokens and all(type(t) is generated_parser.Token for t in tokens)


_SAMPLE = (ROOT / "examples" / "fourbar.mech").read_text("utf-8")
_PIECES = ["(", ")", "[", "]", "{", "}", ",", "=", "..", ".", "+", "*", "^", "\n", ";", " ",
           "intersect", "left", "near", "mm", "30 deg", "link", "ground", "#", '"', "\u2212",
           "speed", "x", "2", "mechanism m {"]


@given(st.lists(st.tuples(st.integers(0, len(_SAMPLE)), st.integers(0, 6),
                          st.sampled_from(_PIECES)), min_size=1, max_size=4))
@settings(max_examples=120, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
def test_a_damaged_file_parses_or_fails_the_same_as_with_lark(lark_own, edits):
    """Random cuts and insertions in a real file: the same tree or the same error (its kind,
    place, token and expected set) as Lark's own parser."""
    text = _SAMPLE
    for at, cut, piece in edits:
        at = min(at, len(text))
        text = text[:at] + piece + text[at + cut:]
    mine, post = lexer.parser()
    assert _outcome(mine, post, text) == _outcome(*lark_own, text)
