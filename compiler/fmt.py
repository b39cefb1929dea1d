"""`mechc fmt`: the one canonical layout of a `.mech` file.

The formatter works on the token stream, not on the AST, so that a statement it has never heard
of (the grammar grows) is still laid out by the same few rules, and so that every comment stays
exactly where its author put it. The rules (documented for users in ``docs/workflow.md``):

* 4 spaces of indentation per open block; one statement per line (`;` becomes a line break);
  a block written on one line inside a mechanism (`{ speed 60 rpm }`, `simulate { ... }`) stays
  on one line, every other block has its `{` ending a line and its `}` on a line of its own.
* one space around `=`, `..` and the binary operators `+ - * /`; none around `^` and `.`;
  none inside brackets; `, ` after commas; a sign is written tight (`-60 rpm`, `x^-1`);
  a function call is tight (`polar(r, 30 deg)`), a keyword before a bracket is not
  (`near (100, 0)`, `carries [K]`); a number's unit follows after one space (`20 mm`,
  `360 deg/s`); the items of a one-line `simulate` block are two spaces apart.
* blank lines are kept where the author put them, a run of them becomes one, and none stays
  at the start or end of the file, right after a `{` or right before a `}`.
* gofmt-style alignment within a *paragraph* (a run of statements of one block with no blank
  line and no multi-line block between them; comment lines do not end it): the statements of
  one family pad their keywords to the family's widest one, and the statements of one kind
  pad their declared names so that the `=` lines up (for `wheel` and `drive`, the word
  after the name). The families are points (`ground joint point`), bodies and joints (`link
  wheel slot prismatic mesh belt`) and drives (`drive trace`); every other statement is its
  own family. `prismatic` is never padded (it would push its neighbours too far).
* comments are kept exactly (trailing white space dropped). A comment on a line of its own is
  indented like the statement it stands with; trailing comments of consecutive lines of one
  block line up, two spaces after the longest code among them.
* the author's line breaks inside `( )` and `[ ]` and after a trailing operator are kept (a
  formatter that joins or splits lines would fight the author's grouping of long tables).
  A continuation line lines up with the first item after the innermost open bracket when that
  item is on the bracket's line, and is indented 4 more than the bracket's line otherwise; a
  continuation outside brackets lines up with the value after the statement's `=` (or is
  indented 4 when the first line has none); a line that
  starts with a closing bracket goes back to the indentation of the bracket's line.
* LF line ends, no byte-order mark, exactly one line break at the end of the file.

Why the parser's own tokens and not a hand-written tokenizer: the grammar in
``grammar/mech.lark`` is the one definition of NUMBER (with its unit suffixes), NAME, STRING
and the keywords, and only the parser knows which words are keywords where: every word but the
reserved ones (those that begin a statement) is a soft keyword, a keyword only where the
grammar expects it and a name elsewhere (`link left = [A, P]`, `use x = open(...)`,
`duration steps  steps 240` with a param named `steps`). So the formatter lays out the tokens
the parser read (:func:`.parse.parse_source` hands them over), typed as the parser took them.
The grammar ignores comments and folds line breaks and `;` into one separator, so the formatter
rescans the text *between* tokens (which can only hold spaces, line breaks, `;` and comments)
itself.

A file that does not parse is never formatted: :func:`format_sourcefile` reports the parser's
own diagnostics. And every result is checked before it is returned: the formatted text must
parse, hold the same tokens with the same statement breaks as the input (so the parser builds
the same tree), and the same comments in the same order; otherwise :class:`InternalError` is
raised instead of returning text that could change a mechanism.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from .diagnostics import Diagnostics, InternalError
from .parse import parse_source
from .reading import source_from_bytes
from .source import SourceFile, SourceMap

__all__ = ["INDENT", "FormatError", "format_source", "format_sourcefile"]

#: Spaces per block level.
INDENT = 4

# A line break after one of these does not end the statement (the parser's post-lexer).
_CONTINUES = frozenset({"+", "-", "*", "/", "^", ",", "=", "..", "."})
_OPENERS = ("(", "[")
_CLOSERS = (")", "]")

#: Statement families for alignment: a family's statements in one paragraph align together.
_FAMILY = {"ground": "point", "joint": "point", "point": "point",
           "link": "body", "wheel": "body", "slot": "body", "prismatic": "body",
           "mesh": "body", "belt": "body", "drive": "drive", "trace": "drive"}
#: Keywords padded to the widest one of their family in the paragraph (`prismatic` is too long
#: to pad to).
_PADDED = frozenset(k for k in _FAMILY if len(k) <= 6)
#: Statements whose declared names align together.
_NAME_CLASS = {"ground": "point", "joint": "point", "point": "point", "measure": "measure"}
#: Statements whose name is aligned although a keyword, not `=`, follows it (`wheel w center`,
#: `drive d rotary`); a `slot`'s or a `mesh`'s names are not.
_KEYWORD_AFTER_NAME = frozenset({"wheel", "drive"})
#: Items of a block that may follow each other on one line (two spaces apart).
_ITEM_KEYWORDS = frozenset({"duration", "steps"})
#: Keywords that are also called like functions (`intersect(...)`, `rotate(v, a)`).
_CALLABLE_KEYWORDS = frozenset({"intersect", "rotate"})

_NUMBER = re.compile(r"([0-9]+(?:\.[0-9]+)?(?:[eE][+-]?[0-9]+)?)[ \t]*(.*)", re.S)
_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_GAP = re.compile(r"(\n)|(;)|(#[^\n]*)|[ \t\f\r]+")


class FormatError(Exception):
    """The text does not parse; ``diagnostics`` says why (rendered with ``sources``)."""

    def __init__(self, diagnostics: Diagnostics, sources: SourceMap):
        self.diagnostics = diagnostics
        self.sources = sources
        first = next(iter(diagnostics.sorted()), None)
        super().__init__(first.message if first is not None else "the text does not parse")


def format_source(text: str, name: str = "<input>") -> str:
    """``text`` in the canonical layout. Raises :class:`FormatError` when it does not parse."""
    sources, diags = SourceMap(), Diagnostics()
    sf = source_from_bytes(name, text.encode("utf-8", errors="surrogatepass"), sources, diags)
    out = format_sourcefile(sf, diags) if sf is not None else None
    if out is None:
        raise FormatError(diags, sources)
    return out


def format_sourcefile(sf: SourceFile, diags: Diagnostics) -> str | None:
    """The canonical layout of a loaded file, or None (with the syntax errors in ``diags``)."""
    tokens: list = []
    if parse_source(sf, diags, tokens) is None:
        return None
    items = _items(sf.text, tokens)
    out = _layout(items)
    _verify(items, out)
    return out


# ---- tokens and the text between them ----------------------------------------------------------

@dataclass(slots=True, eq=False)
class _Tok:
    type: str
    text: str
    word: bool = False  # a name or a keyword
    keyword: bool = False
    unary: bool = False  # `+`/`-` as a sign
    expanded: bool = False  # a `{`/`}` of a block laid out over several lines


_NL, _SEMI = "nl", "semi"


def _items(text: str, tokens: list | None = None) -> list:
    """The significant tokens of ``text`` (``tokens``, as the parser read them; parsed here when
    not given) interleaved with what lies between them: ``"nl"``, ``"semi"`` and comment strings
    (``"#..."``)."""
    if tokens is None:
        tokens = []
        diags = Diagnostics()
        sf = source_from_bytes("<text>", text.encode("utf-8", errors="surrogatepass"),
                               SourceMap(), diags)
        if sf is None or parse_source(sf, diags, tokens) is None:
            raise InternalError("mechc fmt was given a text that does not parse")
        text = sf.text
    items: list = []
    pos = 0
    for t in (t for t in tokens if t.type != "_SEP"):
        _gap(text, pos, t.start_pos, items)
        items.append(_token(t))
        pos = t.end_pos
    _gap(text, pos, len(text), items)
    _mark(items)
    return items


def _token(t) -> _Tok:
    kind, value = t.type, str(t)
    if kind == "DOTTED_NAME":  # `leg.B` in a list of points: a name like any other (in an
        return _Tok("NAME", value, word=True, keyword=False)  # expression it is `leg` `.` `B`)
    if kind == "NUMBER":
        m = _NUMBER.fullmatch(value)
        if m is not None:
            value = m.group(1) + (" " + m.group(2) if m.group(2) else "")
    word = kind not in ("NUMBER", "STRING") and _WORD.fullmatch(value) is not None
    return _Tok(kind, value, word=word, keyword=word and kind != "NAME")


def _gap(text: str, start: int, end: int, items: list) -> None:
    pos = start
    while pos < end:
        m = _GAP.match(text, pos, end)
        if m is None or m.end() == pos:
            raise InternalError(f"mechc fmt found {text[pos]!r} between tokens at offset {pos}")
        if m.group(1):
            items.append(_NL)
        elif m.group(2):
            items.append(_SEMI)
        elif m.group(3):
            items.append(m.group(3).rstrip())
        pos = m.end()


def _ends_operand(tok: _Tok | None) -> bool:
    return tok is not None and (tok.type in ("NAME", "NUMBER", "STRING") or
                                tok.text in _CLOSERS)


def _mark(items: list) -> None:
    """Mark signs, and the braces of blocks that are laid out over several lines: every block
    at the top level, and a block whose author broke a line (or wrote `;` or a comment) in it."""
    prev = None
    stack: list[list] = []  # [the `{`, top level, broken]
    for it in items:
        if isinstance(it, _Tok):
            if it.text in ("+", "-"):
                it.unary = not _ends_operand(prev)
            elif it.text == "{":
                stack.append([it, not stack, False])
            elif it.text == "}" and stack:
                opener, top, broken = stack.pop()
                opener.expanded = it.expanded = top or broken
            prev = it
        else:
            for entry in stack:
                entry[2] = True


# ---- lines -------------------------------------------------------------------------------------

@dataclass(slots=True)
class _Piece:
    """One output line of a statement: its tokens and its trailing comment."""

    toks: list[_Tok]
    comment: str | None = None


@dataclass(slots=True)
class _Line:
    """A statement (its pieces beyond the first are continuation lines), a comment line or a
    blank line."""

    level: int
    kind: str  # "code", "comment", "blank"
    pieces: list[_Piece] = field(default_factory=list)
    pads: dict[int, int] = field(default_factory=dict)  # token index -> extra spaces before


class _Builder:
    """Turns the item stream into lines: decides statement ends, continuations and blanks."""

    def __init__(self) -> None:
        self.out: list[_Line] = []
        self.cur: _Line | None = None
        self.level = 0
        self.depth = 0  # open ( and [
        self.prev: _Tok | None = None
        self.need_break = False  # the current line must end before the next token
        self.soft = False  # a continuation line break is pending
        self.blank = False  # a blank line is pending
        self.line_has_token = False  # the current input line has a token
        self.last_nl = False  # the previous item was a line break

    def run(self, items: list) -> list[_Line]:
        for it in items:
            if isinstance(it, _Tok):
                self.token(it)
            elif it is _NL:
                self.newline()
            elif it is _SEMI:
                self.finish()
                self.last_nl = False
            else:
                self.comment(it)
        self.finish()
        return self.out

    def continuing(self) -> bool:
        return self.cur is not None and not self.need_break and (
            self.depth > 0 or (self.prev is not None and self.prev.text in _CONTINUES))

    def finish(self) -> None:
        if self.cur is not None:
            self.out.append(self.cur)
            self.cur = None
        self.need_break = self.soft = False

    def begin(self) -> None:
        """Before a new line: the pending blank line, unless it would follow a `{`."""
        if self.blank and self.out and not _opens_block(self.out[-1]):
            self.out.append(_Line(self.level, "blank"))
        self.blank = False

    def token(self, t: _Tok) -> None:
        if t.text == "}" and t.expanded:
            self.finish()
            self.level -= 1
            self.blank = False
            self.cur = _Line(self.level, "code", [_Piece([t])])
            self.need_break = True
        else:
            if self.need_break:
                self.finish()
            if self.cur is None:
                self.begin()
                self.cur = _Line(self.level, "code", [_Piece([])])
            elif self.soft:
                self.cur.pieces.append(_Piece([]))
                self.soft = False
            self.cur.pieces[-1].toks.append(t)
            if t.text == "{" and t.expanded:
                self.level += 1
                self.need_break = True
            elif t.text in _OPENERS:
                self.depth += 1
            elif t.text in _CLOSERS:
                self.depth = max(0, self.depth - 1)
        self.prev = t
        self.line_has_token = True
        self.last_nl = False

    def newline(self) -> None:
        if self.continuing():
            self.soft = True
        else:
            self.finish()
            if self.last_nl:
                self.blank = True
        self.line_has_token = False
        self.last_nl = True

    def comment(self, text: str) -> None:
        if self.line_has_token:  # after code on the same line
            target = self.cur if self.cur is not None else self.out[-1]
            target.pieces[-1].comment = text
        elif self.continuing():
            assert self.cur is not None  # continuing() holds only inside a statement
            self.cur.pieces.append(_Piece([], text))
            self.soft = True
        else:
            self.finish()
            self.begin()
            self.out.append(_Line(self.level, "comment", [_Piece([], text)]))
        self.last_nl = False


def _opens_block(line: _Line) -> bool:
    if line.kind != "code":
        return False
    toks = line.pieces[-1].toks
    return bool(toks) and toks[-1].text == "{" and toks[-1].expanded


# ---- alignment ---------------------------------------------------------------------------------

def _align(lines: list[_Line]) -> None:
    """Align each family's statements within each paragraph: a run of lines of one block
    level with no blank line and no block opening or closing in it."""
    paragraph: dict[str, list[_Line]] = {}
    level = None
    for line in lines + [_Line(0, "blank")]:
        if line.kind == "comment":
            continue
        boundary = line.kind == "blank" or line.level != level or _has_block_brace(line)
        if boundary:
            for section in paragraph.values():
                _align_section(section)
            paragraph = {}
            level = line.level
        fam = _family(line)
        if fam is not None:
            paragraph.setdefault(fam, []).append(line)


def _has_block_brace(line: _Line) -> bool:
    return line.kind == "code" and any(t.expanded for p in line.pieces for t in p.toks)


def _family(line: _Line) -> str | None:
    """The alignment family of a statement (None: it aligns with nothing)."""
    if line.kind != "code" or _has_block_brace(line):
        return None
    toks = line.pieces[0].toks
    if not toks or not toks[0].keyword:
        return None
    return _FAMILY.get(toks[0].text, toks[0].text)


def _name_end(toks: list[_Tok]) -> int | None:
    """The index just after the declared name that follows the keyword, when the name is to
    be aligned: it is followed by `=`, or the statement is one of ``_KEYWORD_AFTER_NAME``."""
    if len(toks) < 3 or not toks[1].word:
        return None
    if toks[2].text == "=" or (toks[0].text in _KEYWORD_AFTER_NAME and toks[2].keyword):
        return 2
    return None


def _align_section(section: list[_Line]) -> None:
    heads = [line.pieces[0].toks[0].text for line in section]
    width = max((len(h) for h in heads if h in _PADDED), default=0)
    for line, head in zip(section, heads):
        if head in _PADDED and len(line.pieces[0].toks) > 1:
            line.pads[1] = line.pads.get(1, 0) + width - len(head)
    # declared names, per kind of statement
    classes: dict[str, list[tuple[_Line, int, int]]] = {}
    for line, head in zip(section, heads):
        toks = line.pieces[0].toks
        k = _name_end(toks)
        if k is not None:
            w = len(_render(toks[1:k]))
            classes.setdefault(_NAME_CLASS.get(head, head), []).append((line, k, w))
    for members in classes.values():
        widest = max(w for _, _, w in members)
        for line, k, w in members:
            line.pads[k] = line.pads.get(k, 0) + widest - w


# ---- rendering ---------------------------------------------------------------------------------

def _is_call(before: _Tok | None, name: _Tok) -> bool:
    if not name.keyword:
        return name.type == "NAME"
    # `rotate(v, a)` is a call; `... at (0, 0) rotate (a + b)` is the keyword of a `use`
    return name.text in _CALLABLE_KEYWORDS and not _ends_operand(before)


def _space(before: _Tok | None, prev: _Tok, tok: _Tok) -> str:
    p, t = prev.text, tok.text
    if p in _OPENERS or t in _CLOSERS or t == ",":
        return ""
    if p == ",":
        return " "
    if p == "." or t == ".":
        return ""
    if prev.unary or p == "^" or t == "^":
        return ""
    if t == "(" and prev.word and _is_call(before, prev):
        return ""
    if p == "{" and t == "}":
        return ""
    if tok.keyword and t in _ITEM_KEYWORDS and _ends_operand(prev):
        return "  "
    return " "


def _render(toks: list[_Tok], pads: dict[int, int] | None = None) -> str:
    parts = []
    for i, t in enumerate(toks):
        if i:
            parts.append(_space(toks[i - 2] if i > 1 else None, toks[i - 1], t))
            if pads and pads.get(i):
                parts.append(" " * pads[i])
        parts.append(t.text)
    return "".join(parts)


@dataclass(slots=True)
class _Row:
    code: str
    comment: str | None = None  # a trailing comment, aligned later
    level: int = 0


def _render_code(line: _Line) -> list[_Row]:
    base = INDENT * line.level
    rows: list[_Row] = []
    stack: list[list] = []  # per open bracket: [column of its line, column of its first item]
    anchor = None  # column of the value after the first `=` of the first line
    before: _Tok | None = None
    prev: _Tok | None = None
    for n, piece in enumerate(line.pieces):
        if n == 0:
            col = base
        elif piece.toks and piece.toks[0].text in _CLOSERS and stack:
            col = stack[-1][0]
        elif stack:
            col = stack[-1][1] if stack[-1][1] is not None else stack[-1][0] + INDENT
        else:
            col = anchor if anchor is not None else base + INDENT
        start, text = col, ""
        opened_here: list[list] = []
        for i, t in enumerate(piece.toks):
            if i:
                assert prev is not None  # the token before `t` in this piece
                text += _space(before, prev, t)
                if n == 0 and line.pads.get(i):
                    text += " " * line.pads[i]
            at = start + len(text)
            for entry in opened_here:
                if entry[1] is None:
                    entry[1] = at
            opened_here = []
            if n == 0 and anchor is None and not stack and prev is not None and prev.text == "=":
                anchor = at
            text += t.text
            if t.text in _OPENERS:
                entry = [start, None]
                stack.append(entry)
                opened_here.append(entry)
            elif t.text in _CLOSERS and stack:
                stack.pop()
            before, prev = prev, t
        rows.append(_Row(" " * start + text, piece.comment, line.level) if piece.toks
                     else _Row(" " * start + (piece.comment or "")))
    return rows


def _layout(items: list) -> str:
    lines = _Builder().run(items)
    _align(lines)
    rows: list[_Row] = []
    for line in lines:
        if line.kind == "blank":
            rows.append(_Row(""))
        elif line.kind == "comment":
            rows.append(_Row(" " * (INDENT * line.level) + (line.pieces[0].comment or "")))
        else:
            rows.extend(_render_code(line))
    # trailing comments of consecutive lines of one block line up, two spaces after the
    # longest code among them
    i = 0
    while i < len(rows):
        if rows[i].comment is None:
            i += 1
            continue
        j = i
        while j < len(rows) and rows[j].comment is not None and rows[j].level == rows[i].level:
            j += 1
        col = max(len(r.code) for r in rows[i:j]) + 2
        for r in rows[i:j]:
            assert r.comment is not None  # the run holds only rows with a comment
            r.code = r.code.ljust(col) + r.comment
            r.comment = None
        i = j
    return "\n".join(r.code.rstrip() for r in rows).strip("\n") + "\n"


# ---- the safety check --------------------------------------------------------------------------

def _stream(items: list) -> tuple[list, list[str]]:
    """What the parser sees: the tokens with a `;` wherever a statement ends (runs collapsed,
    none at the ends of the file or inside the edges of a block), and the comments."""
    out: list = []
    comments: list[str] = []
    depth, prev, sep = 0, None, False
    for it in items:
        if isinstance(it, _Tok):
            if sep and prev is not None and prev.text != "{" and it.text != "}":
                out.append(";")
            sep = False
            if it.type == "NAME" and "." in it.text:  # `leg.B` is `leg` `.` `B` wherever the
                parts = it.text.split(".")             # parser reads it as an expression
                for k, part in enumerate(parts):
                    out += [("_DOT", ".")] if k else []
                    out.append(("NAME", part))
            else:
                out.append((it.type, it.text))
            if it.text in _OPENERS:
                depth += 1
            elif it.text in _CLOSERS:
                depth -= 1
            prev = it
        elif it is _NL:
            if depth <= 0 and not (prev is not None and prev.text in _CONTINUES):
                sep = True
        elif it is _SEMI:
            sep = True
        else:
            comments.append(it)
    return out, comments


def _verify(items: list, out: str) -> None:
    diags = Diagnostics()
    sf = source_from_bytes("<formatted>", out.encode("utf-8", errors="surrogatepass"),
                           SourceMap(), diags)
    tokens: list = []
    ok = sf is not None and parse_source(sf, diags, tokens) is not None
    if not ok or _stream(items) != _stream(_items(out, tokens)):
        raise InternalError("mechc fmt would change what the file means; nothing was written "
                            "(this is a bug in mechc, please report it with the file)")
