"""Syntax errors in words: each Lark exception of a parse turned into one diagnostic.

This module owns ``report_syntax_error`` (``M0101`` expected … found …, ``M0102`` a character no
token starts with or an unclosed file name, ``M0104`` an unknown unit after a number) and
``report_eof`` (``M0103``), with what they need to say it well: the names of the tokens, the
statement that was being read and its form (``STATEMENT_FORMS``), the bracket left open and a
keyword that was misspelt or stands in the wrong place. It reads the post-lexer's memory of the
last tokens, never the parser's internals beyond the exception.
"""

from __future__ import annotations

import contextlib

from .diagnostics import Diagnostics, Label
from .functions import ARITY, SIGNATURES
from .lexer import (
    KEYWORDS,
    OPENERS,
    RESERVED,
    STATEMENT_KEYWORDS,
    UNIT_NAMES,
    PostLexer,
    Token,
    UnexpectedCharacters,
    UnexpectedEOF,
    UnexpectedInput,
    UnexpectedToken,
    end_of,
    token_span,
)
from .source import SourceFile, Span
from .suggest import closest

__all__ = ["STATEMENT_FORMS", "report_eof", "report_syntax_error"]

# Operators, left out of an "expected" list that has other things in it.
_OPERATORS = frozenset({"PLUS", "MINUS", "STAR", "SLASH", "CARET", "_DOT"})

# How each terminal is named in a message.
_WORDS = {
    "_RPAR": "`)`", "_LPAR": "`(`", "_RSQB": "`]`", "_LSQB": "`[`", "_RBRACE": "`}`",
    "_LBRACE": "`{`", "_COMMA": "`,`", "_EQ": "`=`", "_RANGE": "`..`", "_DOT": "`.`",
    "PLUS": "`+`", "MINUS": "`-`", "STAR": "`*`", "SLASH": "`/`", "CARET": "`^`",
    "NAME": "a name", "NUMBER": "a number", "STRING": "a quoted file name",
    "_SEP": "the end of the statement", "$END": "the end of the file", "GROUND": "`ground`",
}



#: The words that are called with `(`: the functions and the construction `intersect`.
_CALLED = frozenset(ARITY) | {"intersect"}


def _describe(expected: set[str]) -> str:
    names = set(expected)
    if len(names - _OPERATORS) > 0 and names & _OPERATORS:
        names -= _OPERATORS
    stmt = [k for k in STATEMENT_KEYWORDS if k.upper() in names]
    if len(stmt) >= 5:
        text = "a statement (" + ", ".join(f"`{k}`" for k in stmt[:6]) + ", ...)"
        return text + " or `}`" if "_RBRACE" in names else text
    words = []
    for n in sorted(names, key=_word_order):
        w = _WORDS.get(n)
        if w is None:
            w = f"`{n.lower()}`" if n.lower() in KEYWORDS else None
        if w is None:
            continue
        if w not in words:
            words.append(w)
    if "a number" in words and "a name" in words:
        words = [w for w in words if w not in ("a number", "a name", "`(`", "`[`", "`-`", "`+`",
                                              "`intersect`")]
        words.insert(0, "a value")
    if not words:
        return "something else"
    if len(words) == 1:
        return words[0]
    return ", ".join(words[:-1]) + " or " + words[-1]


def _word_order(name: str) -> tuple[int, str]:
    first = ("_RPAR", "_RSQB", "_RBRACE", "_COMMA", "_EQ", "NAME", "NUMBER")
    return (first.index(name) if name in first else len(first), name)


def _token_text(tok: Token, read: bool = False) -> str:
    """How a token is named in a message; ``read``: the parser has read it (a soft keyword it
    read as a ``NAME`` is a name; one it could not read is most likely the keyword)."""
    if tok.type == "_SEP":
        return "`;`" if tok.value.startswith(";") else "the end of the line"
    if tok.type == "$END":
        return "the end of the file"
    value = str(tok.value)
    if tok.type == "NAME" and value in (RESERVED if read else KEYWORDS):
        return f"the keyword `{value}`"
    if tok.type in ("NAME", "DOTTED_NAME"):
        return f"the name `{value}`"
    if tok.type == "NUMBER":
        return f"the number `{value}`"
    return f"`{value}`"


def report_syntax_error(exc: UnexpectedInput, sf: SourceFile, text: str, post: PostLexer,
                         diags: Diagnostics) -> int | None:
    """Report one syntax error; return the offset it was found at (None: stop looking)."""
    fid = sf.id
    if isinstance(exc, UnexpectedCharacters):
        pos = exc.pos_in_stream
        assert pos is not None  # the lexer says where it stopped
        ch = text[pos]
        if ch == '"':
            diags.error("M0102", "this file name is never closed", Span(fid, pos, pos + 1),
                        "opening `\"`", help="close the quoted file name with `\"` on the same "
                                              "line")
            return pos
        shown = ch if ch.isprintable() and not ch.isspace() else f"U+{ord(ch):04X}"
        helptext: str | None = "remove it"
        if ch in "\u2212\u2013":
            helptext = "write the minus sign as `-`"
        elif ch in "\u00b0":
            helptext = "write angles with a unit: `90 deg`"
        elif ch in "\u201c\u201d":
            helptext = 'use plain double quotes: `"`'
        diags.error("M0102", f"unexpected character `{shown}`", Span(fid, pos, pos + 1),
                    "not part of any token", help=helptext)
        return pos
    if isinstance(exc, UnexpectedEOF):
        report_eof(fid, text, exc.expected, post, diags)
        return None
    if not isinstance(exc, UnexpectedToken):
        pos = getattr(exc, "pos_in_stream", 0) or 0
        diags.error("M0101", "syntax error", Span(fid, pos, pos),
                    help="see docs/language.md for the form of each statement")
        return pos

    tok = exc.token
    expected = set(exc.expected)
    # what the parser really accepts here (the lexer's own list also has `_SEP`); a better list
    # is a nicety, and the error is reported anyway
    with contextlib.suppress(Exception):
        expected = set(exc.interactive_parser.accepts()) or expected
    expected.discard("$END") if tok.type != "$END" and len(expected) > 1 else None
    if tok.type == "$END":
        report_eof(fid, text, expected, post, diags)
        return None
    # The post-lexer has already let `tok` through; the token before it is the one to name.
    prev = post.prev
    if prev is not None and prev.start_pos >= tok.start_pos:
        prev = post.before_prev
    if prev is not None and prev.start_pos >= tok.start_pos:
        prev = None
    start, end = tok.start_pos, tok.end_pos
    if tok.type == "_SEP":
        end = start + 1
    name_list = False
    if post.open:
        closer = OPENERS[post.open[-1].type]
        if closer in expected:
            name_list = closer == "_RSQB" and not ((expected - {"_DOT"}) & _OPERATORS)
            expected = {closer} | (expected & {"_COMMA"})
    # `intersect circle(...)`, `sin 30 deg`: a word that is called, and its `(` is missing (a
    # soft word not followed by `(` is a name, so the parser would list all that may follow one)
    called = None
    if (prev is not None and prev.type == "NAME" and str(prev.value) in _CALLED
            and "_LPAR" in expected and tok.type in ("NAME", "NUMBER", "_LSQB")):
        expected = {"_LPAR"}
        called = str(prev.value)
    what = _describe(expected)
    secondary: list[Label] = []
    if post.open:
        opener = post.open[-1]
        if opener.start_pos < tok.start_pos:
            secondary.append(Label(token_span(fid, opener),
                                   f"this `{opener.value}` is not closed"))

    # A number followed by a word: an unknown unit.
    if (tok.type == "NAME" and prev is not None and prev.type == "NUMBER"
            and "\n" not in text[prev.end_pos:tok.start_pos]):
        if str(tok.value) in UNIT_NAMES:  # a known unit: the number has one already
            diags.error("M0104", f"a second unit `{tok.value}` after `{prev.value}`",
                        Span(fid, start, end), "a number takes one unit",
                        help=f"write `{prev.value}`, or `{prev.value} * {tok.value}` to "
                             f"multiply by a param `{tok.value}`")
            return start
        guess = closest(str(tok.value), UNIT_NAMES, cutoff=0.5)
        diags.error("M0104", f"unknown unit `{tok.value}`", Span(fid, start, end),
                    "not a unit", notes=["units: " + " ".join(f"`{u}`" for u in UNIT_NAMES)],
                    help=f"did you mean `{guess}`?" if guess else
                    "write the number with one of the units listed above")
        return start

    # A line break inside brackets was dropped: point where the line ended, not at the next one.
    # (A token the contextual lexer refused never reached the post-lexer: then the break is
    # still pending.)
    if prev is not None and (tok.start_pos in post.dropped_newline_before or
                             (post.pending_break and prev is post.prev)):
        at = end_of(prev)
        diags.error("M0101", f"expected {what} after {_token_text(prev, True)}",
                    Span(fid, at, at + 1), f"expected {what} here", secondary=secondary,
                    help=_closing_help(post) or "finish the expression on this line")
        return at

    after = ""
    if prev is not None and prev.type != "_SEP":
        after = f" after {_token_text(prev, True)}"
        if name_list and prev.type in ("NAME", "DOTTED_NAME"):
            after = f" after the point name `{prev.value}`"
        if called is not None:
            after = f" after `{called}`"
    helptext = _keyword_help(tok, expected)
    if helptext is not None and helptext.endswith("cannot stand here") and \
            post.stmt_start is not None and str(post.stmt_start.value) in STATEMENT_FORMS:
        helptext += "; " + _statement_help(post)  # the form says what stands there instead
    if called is not None:
        helptext = "write " + SIGNATURES.get(
            called, "`intersect(circle(A, 30), circle(B, 40), left)`")
    if (helptext is None and tok.type == "NUMBER" and prev is not None and
            prev.type == "_COMMA" and post.open and post.open[-1].type == "_LPAR"
            and expected == {"_RPAR"}):
        whole = post.before_prev if prev is post.prev else None
        example = (f"`{whole.value}.{tok.value}`" if whole is not None and whole.type == "NUMBER"
                   else "`22.5`")
        helptext = f"a vector has two parts `(x, y)`; write decimals with a point, e.g. {example}"
    if helptext is None and tok.type in ("NAME", "NUMBER") and "_COMMA" in expected:
        helptext = "separate the items with `,`"
    if helptext is None and post.open and post.open[-1].start_pos < start:
        helptext = _closing_help(post)
    if helptext is None:
        helptext = _statement_help(post)
    diags.error("M0101", f"expected {what}{after}, found {_token_text(tok)}",
                Span(fid, start, end), f"expected {what}", secondary=secondary,
                help=helptext)
    return start


def _keyword_help(tok: Token, expected: set[str]) -> str | None:
    if tok.type != "NAME":
        return None
    value = str(tok.value)
    if value == "import" and "IMPORT" not in expected:
        return "imports go at the top level of the file, outside every mechanism"
    if value == "mechanism" and "MECHANISM" not in expected:
        return "a mechanism cannot be declared inside another; close this one with `}` first"
    candidates = [n.lower() for n in expected if n.lower() in KEYWORDS]
    guess = closest(value, candidates)
    if guess:
        return f"did you mean `{guess}`?"
    if value in KEYWORDS:
        return f"`{value}` is a keyword and cannot stand here"
    return None


#: The form of each statement, shown when a statement does not parse.
STATEMENT_FORMS = {
    "import": 'import "path/file.mech"',
    "param": "param NAME = EXPR [in LOW .. HIGH]",
    "mechanism": "mechanism NAME { ... }",
    "units": "units mm   (or cm, m, inch)",
    "ground": "ground NAME = (x, y)",
    "joint": "joint NAME = (x, y)",
    "point": "point NAME = (x, y)",
    "link": "link NAME = [P1, P2, ...]",
    "wheel": "wheel NAME center C radius R [on BODY] [carries [P, ...]]` or "
             "`wheel NAME center C teeth Z module M [on BODY] [carries [P, ...]]",
    "slot": "slot NAME on BODY from P to Q carries S",
    "prismatic": "prismatic NAME on BODY from P to Q carries BLOCK at S",
    "mesh": "mesh G1 with G2 [external | internal]",
    "belt": "belt G1 with G2 [open | crossed]",
    "drive": "drive NAME rotary at J from I to K { SCHEDULE }` (or `linear on SLOT`, "
             "`linear between P and Q`), where SCHEDULE is `speed 60 rpm`, `angle = ...`, "
             "`offset = ...` or `length = ...",
    "trace": "trace P, Q, ...",
    "measure": "measure NAME = EXPR` (e.g. `measure mu = angle(coupler, rocker)`",
    "simulate": "simulate { duration 1 s  steps 360 }",
    "speed": "speed 60 rpm` for a rotary drive, `speed 10 mm/s` for a linear one, or "
             "`angle = ...`, `offset = ...`, `length = ...",
    "angle": "angle = initial + 360 deg/s * t",
    "offset": "offset = initial + 10 mm/s * t",
    "length": "length = initial + 10 mm/s * t",
}


def _statement_help(post: PostLexer) -> str:
    tok = post.stmt_start
    if tok is not None and str(tok.value) in STATEMENT_FORMS:
        kw = str(tok.value)
        article = "an" if kw[0] in "aeiou" else "a"
        return f"{article} `{kw}` statement reads `{STATEMENT_FORMS[kw]}`"
    return "see docs/language.md for the form of each statement"


def _closing_help(post: PostLexer) -> str | None:
    if not post.open:
        return None
    closer = ")" if post.open[-1].type == "_LPAR" else "]"
    return f"add the missing `{closer}`"


def report_eof(fid: int, text: str, expected, post: PostLexer, diags: Diagnostics) -> None:
    end = len(text.rstrip())
    what = _describe(set(expected or ()))
    secondary = []
    if post.open:
        o = post.open[-1]
        secondary.append(Label(token_span(fid, o), f"this `{o.value}` is not closed"))
    helptext = _closing_help(post)
    if not post.open and post.braces:
        b = post.braces[-1]
        secondary.append(Label(token_span(fid, b), "this `{` is not closed"))
    if helptext is None and "_RBRACE" in set(expected or ()):
        helptext = "add the missing `}`"
    diags.error("M0103", f"unexpected end of file: expected {what}",
                Span(fid, end, end), "the file ends here", secondary=secondary,
                help=helptext or _statement_help(post))

