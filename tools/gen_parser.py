"""Write ``compiler/generated_parser.py``: the parser of ``grammar/mech.lark``, standing alone.

    python3 tools/gen_parser.py            # write compiler/generated_parser.py
    python3 tools/gen_parser.py --check    # exit 1 when it is stale (the test suite does this)

The module is Lark's stand-alone parser (``lark.tools.standalone``: Lark's runtime — the
lexers, the LALR parser, ``Token``, ``Tree``, ``Transformer`` and the exceptions — with the
grammar's tables as data), so that ``mechc check`` parses without importing Lark: importing
Lark and loading even a cached parser took a fifth of a cold start (docs/performance.md). Lark
is needed only here and by the tests (the ``test`` extra).

A few edits are made to Lark's output, each checked to apply exactly once (a new Lark that
changes the text they look for fails here, loudly, not at a user's):

* the optional ``import regex`` is dropped: mechc's grammar needs only ``re``, and the module
  took 10 ms to import wherever it happens to be installed;
* ``logging`` is replaced by a logger that says nothing (the generated runtime logs only from
  the grammar-building code that the stand-alone module never runs, and Lark's own logger is
  set to CRITICAL anyway): 4 ms of a cold start;
* two imports relative to Lark's package (``from .lexer import Token`` in ``UnexpectedEOF``,
  ``from . import __version__``) are dropped: inside mechc's package they would import mechc's
  modules, and the names are the module's own; so are ``zlib`` and ``base64``, which only a
  compressed module reads;
* the compiled form of every regular expression the contextual lexer can build (one scanner
  per set of terminals a parser state accepts) is appended, as CPython's ``re`` compiler
  writes it (the ``_sre`` code), with the interpreter it was made for. ``lexer.py`` hands them
  to ``_sre.compile`` instead of compiling each scanner's pattern again (some 10 ms for a
  small file); another Python, or a pattern not in the table, compiles as usual.

The module's first lines record the SHA-256 of the grammar and of this script and Lark's
version; ``--check`` (and ``tests/test_parse.py``) compares them with the files and the Lark
installed. Lark's tables are not the same from one run to the next (its LALR analysis iterates
over sets), so the module is judged by those digests and by a test that parses every example
with both parsers, not by comparing its bytes with a fresh one.
"""

from __future__ import annotations

import argparse
import hashlib
import io
import sys
import types
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GRAMMAR = ROOT / "grammar" / "mech.lark"
TARGET = ROOT / "compiler" / "generated_parser.py"
#: The options the parser is built with (lexer.py passes the post-lexer when it loads it).
OPTIONS = {"propagate_positions": True, "maybe_placeholders": True}

#: (text in Lark's output, its replacement): each must occur exactly once.
EDITS = [
    ("try:\n    import regex\n    _has_regex = True\nexcept ImportError:\n    _has_regex = False\n",
     "_has_regex = False  # (mechc: the grammar needs only `re`)\n"),
    ("import logging\n", ""),
    ('logger: logging.Logger = logging.getLogger("lark")\n'
     "logger.addHandler(logging.StreamHandler())\n",
     "class _QuietLogger:  # (mechc: the grammar-building code that logs is never run here)\n"
     "    def _say(self, *args, **kwargs):\n"
     "        pass\n"
     "    debug = info = warning = error = exception = critical = setLevel = _say\n"
     "logger = _QuietLogger()\n"),
    ("logger.setLevel(logging.CRITICAL)\n", ""),
    # Lark's own package-relative imports, left in the stand-alone text: inside mechc's package
    # they would import mechc's modules (`Token` and `__version__` are this module's own)
    ("        from .lexer import Token\n", ""),
    ("                from . import __version__\n", ""),
    # for a compressed DATA only (the module is written uncompressed): 1 ms of imports
    ("import pickle, zlib, base64\n", "import pickle\n"),
]


def digests() -> dict[str, str]:
    """What the module is made from: the grammar, this script and Lark's version."""
    import lark

    return {
        "grammar-sha256": hashlib.sha256(GRAMMAR.read_bytes()).hexdigest(),
        "generator-sha256": hashlib.sha256(Path(__file__).read_bytes()).hexdigest(),
        "lark": lark.__version__,
    }


def recorded(text: str) -> dict[str, str]:
    """The digests written in a generated module's header."""
    out = {}
    for line in text.splitlines()[:12]:
        if line.startswith("# @") and ":" in line:
            key, _, value = line[3:].partition(":")
            out[key.strip()] = value.strip()
    return out


def _standalone() -> str:
    from lark import Lark
    from lark.tools.standalone import gen_standalone

    parser = Lark(GRAMMAR.read_text("utf-8"), parser="lalr", lexer="contextual", **OPTIONS)
    out = io.StringIO()
    gen_standalone(parser, out=out)
    text = out.getvalue()
    for old, new in EDITS:
        count = text.count(old)
        if count != 1:
            raise SystemExit(f"gen_parser: Lark's stand-alone output holds {count} copies of "
                             f"{old.splitlines()[0]!r} (expected 1): update EDITS for this Lark")
        text = text.replace(old, new)
    return text


def _scanner_patterns(text: str) -> list[tuple[str, int]]:
    """Every (pattern, flags) the generated module's lexers compile or match with, found by
    building every scanner of the parser once with a recording ``re``."""
    import re

    module = types.ModuleType("mechc_generated_parser_probe")
    sys.modules[module.__name__] = module  # (its dataclass looks itself up there)
    try:
        exec(compile(text, str(TARGET), "exec"), module.__dict__)
    finally:
        del sys.modules[module.__name__]
    seen: dict[tuple[str, int], None] = {}

    class Recording:
        error = re.error

        @staticmethod
        def compile(pattern: str, flags: int = 0) -> re.Pattern[str]:
            seen[(pattern, int(flags))] = None
            return re.compile(pattern, flags)

        @staticmethod
        def match(pattern: str, string: str, flags: int = 0) -> re.Match[str] | None:
            return Recording.compile(pattern, flags).match(string)

    class PostLex:  # (what the lexers see of lexer.py's PostLexer: the terminals always lexed)
        always_accept = _always_accept()

        def process(self, stream):  # type: ignore[no-untyped-def]
            return stream

    parser = module.Lark_StandAlone(postlex=PostLex())
    lexer = parser.parser.lexer.lexer  # (inside the post-lexer's connector)
    for basic in {id(x): x for x in [*lexer.lexers.values(), lexer.root_lexer]}.values():
        basic.re = Recording
        assert basic.scanner is not None
    return sorted(seen)


def _always_accept() -> tuple[str, ...]:
    """``PostLexer.always_accept`` in compiler/lexer.py (read from its source: importing it
    would import the module being generated), which every lexer state's scanner includes."""
    import ast

    tree = ast.parse((ROOT / "compiler" / "lexer.py").read_text("utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.ClassDef) and node.name == "PostLexer":
            for item in node.body:
                if (isinstance(item, ast.Assign) and len(item.targets) == 1
                        and isinstance(item.targets[0], ast.Name)
                        and item.targets[0].id == "always_accept"):
                    return tuple(ast.literal_eval(item.value))
    raise SystemExit("gen_parser: no `PostLexer.always_accept = (...)` in compiler/lexer.py")


def _sre_table(patterns: list[tuple[str, int]]) -> str:
    """The compiled form of each pattern, as ``re._compiler.compile`` hands it to
    ``_sre.compile``, written as Python data."""
    from re import _compiler, _parser  # type: ignore[attr-defined]

    sre = _compiler._sre  # (CPython's regular-expression engine, as `re` uses it)
    made_for = (sys.implementation.cache_tag, sre.MAGIC, sre.CODESIZE, sre.MAXREPEAT,
                sre.MAXGROUPS)

    lines = [
        "",
        "",
        "# ---- mechc: the lexers' regular expressions, compiled (tools/gen_parser.py) ----",
        "# (pattern, flags) -> (flags, code, groups, groupindex, indexgroup), the arguments of",
        "# _sre.compile for the interpreter named in SRE_FOR; lexer.py uses them only there.",
        f"SRE_FOR = {made_for!r}",
        "SRE_PATTERNS = {",
    ]
    for pattern, flags in patterns:
        parsed = _parser.parse(pattern, flags)
        code = [int(c) for c in _compiler._code(parsed, flags)]
        groupindex = dict(parsed.state.groupdict)
        indexgroup = [None] * parsed.state.groups
        for k, i in groupindex.items():
            indexgroup[i] = k
        value = (int(flags | parsed.state.flags), code, parsed.state.groups - 1, groupindex,
                 tuple(indexgroup))
        lines.append(f"    {(pattern, flags)!r}: {value!r},")
    lines.append("}")
    return "\n".join(lines) + "\n"


def generate() -> str:
    """The text of ``compiler/generated_parser.py`` for the grammar and Lark installed."""
    text = _standalone()
    header = [
        "# Generated by tools/gen_parser.py from grammar/mech.lark: do not edit.",
        "# Regenerate with `python3 tools/gen_parser.py` after changing the grammar.",
    ] + [f"# @{k}: {v}" for k, v in digests().items()]
    return "\n".join(header) + "\n" + text + _sre_table(_scanner_patterns(text))


def stale(text: str) -> list[str]:
    """What differs between a generated module's header and the sources (empty: current)."""
    have, want = recorded(text), digests()
    return [f"{k}: {have.get(k, 'missing')} recorded, {v} now" for k, v in want.items()
            if have.get(k) != v]


def main(argv: list[str]) -> int:
    cli = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    cli.add_argument("--check", action="store_true", help="exit 1 when the module is stale")
    args = cli.parse_args(argv)
    if args.check:
        problems = stale(TARGET.read_text("utf-8")) if TARGET.is_file() else ["missing"]
        for p in problems:
            print(f"{TARGET.relative_to(ROOT)} is stale: {p}", file=sys.stderr)
        if problems:
            print("regenerate it with `python3 tools/gen_parser.py`", file=sys.stderr)
        return 1 if problems else 0
    text = generate()
    tmp = TARGET.with_name(TARGET.name + ".tmp")
    tmp.write_text(text, "utf-8")
    tmp.replace(TARGET)
    print(f"wrote {TARGET.relative_to(ROOT)} ({len(text.splitlines())} lines)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
