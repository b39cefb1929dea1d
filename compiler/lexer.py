"""The Lark parser of ``grammar/mech.lark``, its post-lexer, and the language's word lists.

This module owns the language's words: ``RESERVED`` (the words that begin a statement, which
cannot be names), ``SOFT_KEYWORDS`` (every other word of the grammar: a keyword only where the
grammar expects it, a name everywhere else), ``KEYWORDS`` (both), ``STATEMENT_KEYWORDS`` (the
words that open a statement inside a mechanism) and ``UNIT_NAMES`` (the unit suffixes a number
may carry). It also owns :class:`PostLexer` (line breaks inside brackets and after a trailing
operator do not end a statement; bracket depth is guarded, ``M0005``; `intersect` not followed
by `(` is a name; it remembers the tokens and open brackets that syntax errors name) and
``parser()``, the LALR parser built once from the grammar. It reports nothing itself: the words
of a syntax error are :mod:`.syntax_errors`', the loop that parses is :mod:`.parse`'s.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from functools import lru_cache
from importlib import resources

from lark import Lark, Token

from .source import Span

__all__ = ["KEYWORDS", "MAX_NESTING", "OPENERS", "RESERVED", "SOFT_KEYWORDS",
           "STATEMENT_KEYWORDS", "UNIT_NAMES", "NestingTooDeep", "PostLexer", "end_of", "parser",
           "start_of", "token_span"]

#: The deepest nesting of brackets or of operators in one expression (M0005).
MAX_NESTING = 100

#: The reserved words: the words that begin a statement. A name cannot be one of them.
RESERVED = frozenset({
    "import", "mechanism", "units", "param", "ground", "joint", "point", "link", "wheel", "slot",
    "prismatic", "mesh", "belt", "drive", "trace", "simulate", "use",
})

#: The soft keywords: every other word of the grammar. Each is a keyword only where the grammar
#: expects it (the contextual lexer offers it only there) and a free name everywhere else.
SOFT_KEYWORDS = frozenset({
    "in", "center", "radius", "teeth", "module", "on", "carries", "from", "to", "at", "with",
    "external", "internal", "open", "crossed", "rotary", "linear", "between", "and", "speed",
    "angle", "offset", "length", "duration", "steps", "intersect", "left", "right", "near",
    "rotate", "mirror",
})

#: Every word of the grammar, reserved or soft.
KEYWORDS = RESERVED | SOFT_KEYWORDS

#: The unit suffixes a number may carry (their sizes are :mod:`.units`').
UNIT_NAMES = ("mm", "cm", "m", "inch", "deg", "rad", "rev", "s", "ms", "rpm", "deg/s", "rad/s",
              "rev/s", "mm/s", "cm/s", "m/s", "inch/s")

#: The keywords that open a statement inside a mechanism.
STATEMENT_KEYWORDS = ("units", "param", "ground", "joint", "point", "link", "wheel", "slot",
                      "prismatic", "mesh", "belt", "drive", "trace", "simulate", "use")

# Tokens after which a line break does not end the statement.
_CONTINUES = frozenset({"PLUS", "MINUS", "STAR", "SLASH", "CARET", "_COMMA", "_EQ", "_RANGE",
                        "_DOT"})
#: Each opening bracket's closer (the brackets inside which line breaks are dropped).
OPENERS = {"_LPAR": "_RPAR", "_LSQB": "_RSQB"}
_CLOSERS = {"_RPAR": "_LPAR", "_RSQB": "_LSQB"}
# What may stand between `intersect` and its `(`: spaces, and inside brackets (where line
# breaks are dropped) line breaks and comments too.
_GAP = re.compile(r"[ \t\f\r]*")
_GAP_IN_BRACKETS = re.compile(r"(?:[ \t\f\r\n]+|#[^\n]*)*")


class NestingTooDeep(Exception):
    """Brackets nested deeper than ``MAX_NESTING``: ``token`` is the one too deep."""

    def __init__(self, token: Token):
        self.token = token


class PostLexer:
    """Drop line breaks inside brackets and after a trailing operator; guard bracket depth;
    make `intersect` a name unless a `(` follows it.

    Remembers, for error reporting, the last token it let through and the open brackets, and
    every token it let through (``tokens``: the formatter and the highlighter read which words
    the parser took for keywords).

    `intersect` is the one soft keyword that the contextual lexer offers in a state where a
    name is acceptable too (where an expression starts): the lexer makes it the keyword there,
    and this post-lexer looks one character past it (in ``text``, set by the caller before
    each parse) to tell the construction `intersect(...)` from a name `intersect`.
    """

    # NAME is always lexable so that a word is one token: `joints` is not `joint` + `s`
    always_accept = ("_SEP", "NAME")

    def __init__(self) -> None:
        #: the text being parsed (None: `intersect` is always the keyword)
        self.text: str | None = None
        self.reset()

    def reset(self) -> None:
        self.prev: Token | None = None
        self.before_prev: Token | None = None
        self.open: list[Token] = []
        self.dropped_newline_before: set[int] = set()
        # a line break was just dropped and no token has come after it yet
        self.pending_break = False
        self._held: Token | None = None  # the line break dropped outside brackets
        # the first token of the statement being read, and of the enclosing block
        self.stmt_start: Token | None = None
        self.block_starts: list[Token | None] = []
        self.braces: list[Token] = []
        self._at_start = True
        self.tokens: list[Token] = []

    def _call_follows(self, tok: Token) -> bool:
        if self.text is None:
            return True
        gap = _GAP_IN_BRACKETS if self.open else _GAP
        m = gap.match(self.text, end_of(tok))
        return m is not None and self.text.startswith("(", m.end())

    def process(self, stream: Iterator[Token]) -> Iterator[Token]:
        self.reset()
        for tok in stream:
            kind = tok.type
            if kind == "INTERSECT" and not self._call_follows(tok):
                tok = Token.new_borrow_pos("NAME", tok.value, tok)
                kind = "NAME"
            if kind == "_SEP" and ";" not in tok.value and (
                    self.open or (self.prev is not None and self.prev.type in _CONTINUES)):
                self.pending_break = True
                self._held = None if self.open else tok
                continue
            if self.pending_break and self._held is not None and kind != "_SEP" and \
                    str(tok.value) in RESERVED:
                # `param a = 3 +` and a statement on the next line: the break ends the
                # statement above (an error there), not the statement word's (an operand)
                sep, self._held, self.pending_break = self._held, None, False
                self._at_start = True
                self.before_prev, self.prev = self.prev, sep
                self.tokens.append(sep)
                yield sep
            if self.pending_break:
                self.dropped_newline_before.add(start_of(tok))
                self.pending_break = False
            if kind == "_SEP":
                self._at_start = True
            elif kind == "_LBRACE":
                self.block_starts.append(self.stmt_start)
                self.braces.append(tok)
                self._at_start = True
            elif kind == "_RBRACE":
                self.stmt_start = self.block_starts.pop() if self.block_starts else None
                if self.braces:
                    self.braces.pop()
                self._at_start = False
            elif self._at_start:
                self.stmt_start = tok
                self._at_start = False
            if kind in OPENERS:
                self.open.append(tok)
                if len(self.open) > MAX_NESTING:
                    raise NestingTooDeep(tok)
            elif kind in _CLOSERS and self.open and self.open[-1].type == _CLOSERS[kind]:
                self.open.pop()
            self.before_prev, self.prev = self.prev, tok
            self.tokens.append(tok)
            yield tok


def start_of(tok: Token) -> int:
    """A lexed token's start offset (Lark types it as optional; its lexers always set it)."""
    assert tok.start_pos is not None, tok
    return tok.start_pos


def end_of(tok: Token) -> int:
    """A lexed token's end offset (Lark types it as optional; its lexers always set it)."""
    assert tok.end_pos is not None, tok
    return tok.end_pos


def token_span(file_id: int, tok: Token) -> Span:
    """Where a lexed token stands in its file."""
    return Span(file_id, start_of(tok), end_of(tok))


@lru_cache(maxsize=1)
def parser() -> tuple[Lark, PostLexer]:
    """The LALR parser of the grammar and its post-lexer, built once (cached on disk)."""
    grammar = resources.files("mechc.grammar").joinpath("mech.lark").read_text("utf-8")
    post = PostLexer()
    from .parser_cache import cached_lark  # (on disk, keyed by the grammar and Lark's version)
    lark = cached_lark(grammar, propagate_positions=True, postlex=post, maybe_placeholders=True)
    return lark, post

