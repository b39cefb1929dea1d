"""A Pygments lexer for `.mech` files, so that documentation and notebooks highlight them.

Registered as the ``pygments.lexers`` entry point ``mech`` (see pyproject.toml), so once mechc is
installed ``pygments.lexers.get_lexer_by_name("mech")`` finds it, and with it Sphinx
(```` ```mech ```` / ``.. code-block:: mech``), MkDocs (pymdownx.highlight), Jupyter and
``pygmentize -l mech``. This is the only module of mechc that imports Pygments.

The keyword list follows ``grammar/mech.lark`` (and ``compiler/lexer.py``), and the built-in
names follow ``compiler/functions.py``; a test checks both, so a new keyword cannot be
forgotten here.

Only the words that begin a statement are reserved; every other word of the language is a
keyword only where the grammar expects it (`link left = [A, P]` names a link `left`). The
regular expressions below cannot see that, so :meth:`MechLexer.get_tokens_unprocessed` asks
mechc's own parser how it read each soft word (``compiler.parse.read_tokens``) and shows one it
read as a name as a name. Past a syntax error (a file being edited) a soft word is a name right
after a statement's keyword (the declared name) and a keyword elsewhere.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from typing import Any, ClassVar

from pygments.lexer import RegexLexer, bygroups, words
from pygments.token import Comment, Keyword, Name, Number, Operator, Punctuation, String, Whitespace

__all__ = ["BUILTIN_CONSTANTS", "BUILTIN_FUNCTIONS", "KEYWORDS", "UNITS", "MechLexer"]

#: Statement keywords that declare something.
DECLARATIONS = ("mechanism", "param", "use", "ground", "joint", "point", "link", "wheel", "slot",
                "prismatic", "mesh", "belt", "drive", "trace", "measure", "simulate", "units")
#: Every other keyword of the grammar.
OTHER_KEYWORDS = ("in", "center", "radius", "teeth", "module", "on", "carries", "from", "to",
                  "at", "with", "external", "internal", "open", "crossed", "rotary", "linear",
                  "between", "and", "speed", "angle", "offset", "length", "duration", "steps",
                  "intersect", "left", "right", "near", "rotate", "mirror")
KEYWORDS = frozenset(("import",) + DECLARATIONS + OTHER_KEYWORDS)
#: The words that may stand as names: the soft keywords and the function names.
_SOFT = frozenset(OTHER_KEYWORDS)

#: Functions built into expressions (``intersect`` and ``rotate`` are keywords as well).
BUILTIN_FUNCTIONS = ("sin", "cos", "tan", "asin", "acos", "atan2", "atan", "sqrt", "abs", "min",
                     "max", "exp", "log", "clamp", "interp", "smoothstep", "polar", "rotate",
                     "dist", "circle", "line", "intersect", "rate")
BUILTIN_CONSTANTS = ("pi", "t", "initial")

#: Unit suffixes, compound ones first (as in the grammar's NUMBER).
UNITS = ("mm/s", "cm/s", "m/s", "inch/s", "deg/s", "rad/s", "rev/s", "mm", "cm", "m", "inch",
         "deg", "rad", "rev", "rpm", "ms", "s")

_FLOAT = r"[0-9]+\.[0-9]+(?:[eE][+-]?[0-9]+)?|[0-9]+[eE][+-]?[0-9]+"
_UNIT = "(" + "|".join(u.replace("/", r"\/") for u in UNITS) + r")(?![A-Za-z0-9_])"
_IDENT = r"[A-Za-z_][A-Za-z0-9_]*"


class MechLexer(RegexLexer):
    """Lexer for the `.mech` language of planar mechanisms (mechc)."""

    name = "mech"
    aliases: ClassVar[list[str]] = ["mech", "mechc"]
    filenames: ClassVar[list[str]] = ["*.mech"]
    mimetypes: ClassVar[list[str]] = ["text/x-mech"]

    tokens: ClassVar[dict[str, list[Any]]] = {
        "root": [
            (r"[ \t\f\r\n]+", Whitespace),
            (r"#.*?$", Comment.Single),
            (r'"[^"\n]*"', String.Double),
            # a number with its unit: `20 mm`, `360 deg/s`; the unit reads as a type
            (r"(" + _FLOAT + r")([ \t]*)" + _UNIT,
             bygroups(Number.Float, Whitespace, Keyword.Type)),
            (r"([0-9]+)([ \t]*)" + _UNIT, bygroups(Number.Integer, Whitespace, Keyword.Type)),
            (_FLOAT, Number.Float),
            (r"[0-9]+", Number.Integer),
            # `mechanism NAME`, `import "..."`
            (r"(mechanism)(\s+)(" + _IDENT + ")", bygroups(Keyword.Declaration, Whitespace,
                                                           Name.Class)),
            (r"import\b", Keyword.Namespace),
            # `use NAME = PART(...)`: the part is a mechanism
            (r"(use)(\s+)(" + _IDENT + r")(\s*)(=)(\s*)(" + _IDENT + ")",
             bygroups(Keyword.Declaration, Whitespace, Name, Whitespace, Operator, Whitespace,
                      Name.Class)),
            # a call of a built-in function (`rotate(` is the function, `rotate 30 deg` the
            # keyword of a `use`)
            (words(BUILTIN_FUNCTIONS, prefix=r"\b", suffix=r"(?=\s*\()"), Name.Builtin),
            (words(DECLARATIONS, prefix=r"\b", suffix=r"\b"), Keyword.Declaration),
            (words(OTHER_KEYWORDS, prefix=r"\b", suffix=r"\b"), Keyword),
            (words(BUILTIN_CONSTANTS, prefix=r"\b", suffix=r"\b"), Name.Builtin.Pseudo),
            # `leg.B`, `P.x`: the part after a dot is an attribute
            (r"(\.)(" + _IDENT + ")", bygroups(Punctuation, Name.Attribute)),
            (_IDENT, Name),
            (r"\.\.", Operator),
            (r"[-+*/^=]", Operator),
            (r"[()\[\]{},;.]", Punctuation),
        ],
    }

    def get_tokens_unprocessed(self, text: str, stack: Any = ("root",)) -> Iterator[Any]:
        """The regular expressions' tokens, with each soft keyword that the parser read as a
        name (past a syntax error: that stands where a name is likely) made a name."""
        from .compiler.parse import read_tokens

        try:
            toks, whole = read_tokens(text)
        except Exception:  # highlighting never fails for want of a parse
            toks, whole = [], False
        names = {t.start_pos for t in toks if t.type in ("NAME", "DOTTED_NAME")}
        read_to = toks[-1].end_pos if toks and not whole else (len(text) + 1 if whole else 0)
        prev: tuple[Any, str] = (Punctuation, "{")
        for index, token, value in super().get_tokens_unprocessed(text, stack):
            if value in _SOFT and token in Keyword:
                if index < read_to:
                    named = index in names
                else:
                    named = _likely_name(prev, text[index + len(value):].lstrip(" \t"), value)
                if named:
                    token = Name
            if token is not Whitespace and token not in Comment:
                prev = (token, value)
            yield index, token, value


#: The keywords followed by a name or a value (not by another keyword, as `rotary at` is).
_TAKES_VALUE = frozenset({"at", "from", "to", "on", "with", "and", "center", "radius", "teeth",
                          "module", "carries", "speed", "duration", "steps", "in", "near",
                          "rotate", "between"})
_STARTS_VALUE = re.compile(r"[A-Za-z0-9_(\[+-]")


def _likely_name(prev: tuple[Any, str], rest: str, word: str) -> bool:
    """Past a syntax error: whether a soft word is more likely a name, from the token before it
    and the text after it (the parser's reading is exact up to the error)."""
    kind, before = prev
    if kind is Keyword.Declaration and (before != "ground" or rest.startswith("=")):
        return True  # the declared name: `link left = ...` (not `from ground to`)
    if word in ("left", "right") and rest.startswith(")"):  # the pick of an `intersect`
        return False
    if word == "near" and _STARTS_VALUE.match(rest):
        return False
    if kind in Keyword and before in _TAKES_VALUE:  # `at to`, `speed steps`, `near near`
        return True
    # after an opening bracket, a comma, `=` or an operator a name (or a value) is expected
    return before in ("(", "[", ",", "=", "+", "-", "*", "/", "^")
