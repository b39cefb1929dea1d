"""Completion: what may be written at the cursor, read from the text before it (which may not
parse: the user is typing) and from the last analysis of the document that parsed.

- in `import "std/` and `import "`: the standard library's files and the `.mech` files beside
  the document;
- right after a number: the unit suffixes (``UNIT_NAMES``);
- after ``use.``: the part's points (and params);
- at the start of a statement: the statement words that may stand there (top level, in a
  mechanism, in a drive's or `simulate`'s block);
- inside a statement: the soft keywords that the statement's form allows next (only the 17
  statement words are reserved, docs/language.md), and the names in scope: the mechanism's
  own (from the buffer as typed and the last good analysis), its parts' points as ``use.P``,
  the file's params and imported names, and the built-in functions; in a link's or a trace's
  list, the points only.

It reads words with regular expressions over the current statement; it never parses.
"""

from __future__ import annotations

import contextlib
import re
from pathlib import Path
from typing import Any

from lsprotocol import types

from ..compiler import ast
from ..compiler.functions import ARITY, SIGNATURES
from ..compiler.imports import stdlib_folder
from ..compiler.lexer import STATEMENT_KEYWORDS, UNIT_NAMES
from ..compiler.names import NAMED_STMTS
from .analysis import FileAnalysis, Workspace
from .features import usable

__all__ = ["complete"]

_POINTS = ("ground", "joint", "point")
_POINT_WORDS = {"ground": "ground point", "joint": "joint", "point": "tracer point"}
_DECL = re.compile(r"(?:^|[;{])[ \t]*(ground|joint|point|link|wheel|slot|prismatic|drive|use|"
                   r"measure|param)[ \t]+([A-Za-z_]\w*)", re.MULTILINE)
_TOKEN = re.compile(r"[A-Za-z_][\w.]*|\d[\w./]*|\S")
#: after a keyword and its operand: the keywords that may follow, per statement
_AFTER: dict[str, dict[str, tuple[str, ...]]] = {
    "drive": {"drive": ("rotary", "linear"), "at": ("from",), "from": ("to",),
              "between": ("and",)},
    "slot": {"slot": ("on",), "on": ("from",), "from": ("to",), "to": ("carries",)},
    "prismatic": {"prismatic": ("on",), "on": ("from",), "from": ("to",), "to": ("carries",),
                  "carries": ("at",)},
    "wheel": {"wheel": ("center",), "center": ("radius", "teeth"), "radius": ("on", "carries"),
              "teeth": ("module",), "module": ("on", "carries"), "on": ("carries",)},
    "mesh": {"mesh": ("with",), "with": ("external", "internal")},
    "belt": {"belt": ("with",), "with": ("open", "crossed")},
    "use": {"at": ("rotate", "mirror"), "rotate": ("at", "mirror")},
    "param": {"=": ("in",)},
}
#: right after a keyword: the keywords that must follow it
_IMMEDIATE: dict[str, dict[str, tuple[str, ...]]] = {
    "drive": {"rotary": ("at",), "linear": ("on", "between")},
    "use": {")": ("at", "rotate", "mirror"), "mirror": ("at", "rotate")},
}
_BLOCK_WORDS = {"drive": ("speed", "angle", "offset", "length"),
                "simulate": ("duration", "steps")}
_LENGTH_UNITS = ("mm", "cm", "m", "inch")
#: the statement words followed by the name they declare
_DECLARING = frozenset({"param", "ground", "joint", "point", "link", "wheel", "slot",
                        "prismatic", "drive", "use", "measure"})


def _item(label: str, kind: types.CompletionItemKind, detail: str = "", order: str = "5",
          edit: types.TextEdit | None = None) -> types.CompletionItem:
    return types.CompletionItem(label=label, kind=kind, detail=detail or None,
                                sort_text=f"{order}{label}", text_edit=edit)


class _Scan:
    """The text before the cursor read once: the open blocks (and the words that opened
    them), the open brackets, and where the current statement starts."""

    def __init__(self, text: str):
        self.blocks: list[str] = []  # the statement text that opened each open `{`
        self.block_starts: list[int] = []
        self.brackets: list[tuple[str, int]] = []
        self.stmt = 0  # where the current statement starts
        self.in_string = self.in_comment = False
        i, n = 0, len(text)
        last = ""  # the last character that is not a space
        while i < n:
            c = text[i]
            if self.in_comment:
                if c == "\n":
                    self.in_comment = False
                    i -= 1  # the line break is read again, as a break
                i += 1
                continue
            if self.in_string:
                if c == '"' or c == "\n":
                    self.in_string = False
                i += 1
                continue
            if c == "#":
                self.in_comment = True
            elif c == '"':
                self.in_string = True
            elif c in "([":
                self.brackets.append((c, i))
            elif c in ")]":
                if self.brackets:
                    self.brackets.pop()
            elif c == "{":
                self.blocks.append(text[self.stmt:i])
                self.block_starts.append(i)
                self.stmt = i + 1
                self.brackets.clear()
            elif c == "}":
                if self.blocks:
                    self.blocks.pop()
                    self.block_starts.pop()
                self.stmt = i + 1
                self.brackets.clear()
            elif c == ";" or (c == "\n" and not self.brackets and last not in "+-*/^,=.~"):
                self.stmt = i + 1
            if not c.isspace():
                last = c
            i += 1


    def shift(self, by: int) -> None:
        """Make the offsets count from the start of the whole text (the scan began at
        ``by``)."""
        self.stmt += by
        self.block_starts = [b + by for b in self.block_starts]
        self.brackets = [(c, i + by) for c, i in self.brackets]


def _word_before(text: str) -> str:
    m = re.search(r"[A-Za-z_]\w*$", text)
    return m.group(0) if m else ""


def complete(ws: Workspace, key: str, offset: int) -> list[types.CompletionItem]:
    text = ws.texts.get(key, "")
    offset = max(0, min(offset, len(text)))
    before = text[:offset]
    line = before[before.rfind("\n") + 1:]
    # the scan starts at the last `mechanism` at the start of a line (a top-level statement),
    # so that completing near the end of a long file does not read all of it
    top = max(before.rfind("\nmechanism "), before.rfind("\nimport "), before.rfind("\nparam "))
    scan = _Scan(before[top + 1:] if top >= 0 else before)
    if top >= 0:
        scan.shift(top + 1)
    if scan.in_comment:
        return []
    if scan.in_string:
        m = re.search(r'\bimport\s+"([^"\n]*)$', line)
        return _imports(ws, key, m.group(1), offset) if m else []
    m = re.search(r"(?<![\w.])(\d+(?:\.\d*)?(?:[eE][+-]?\d+)?) ?([a-z/]*)$", line)
    if m:  # a number: its unit
        return [_item(u, types.CompletionItemKind.Unit, "unit", "1") for u in UNIT_NAMES
                if u.startswith(m.group(2))]
    fa = usable(ws, key)
    mech_name = _block_mechanism(scan)
    decls = _mechanism_decls(fa, mech_name, text, scan)
    m = re.search(r"([A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*)\.(\w*)$", before)
    if m:  # `use.`: the part's names; in a measure, `B.`: the point's attributes
        chain = m.group(1).split(".")
        if _TOKEN.findall(before[scan.stmt:])[:1] == ["measure"] and _is_point(fa, decls, chain):
            return [_item(a, types.CompletionItemKind.Property, what, "1")
                    for a, what in _MEASURE_ATTRS]
        return _members(fa, decls, chain)
    prefix = _word_before(before)
    stmt = before[scan.stmt:len(before) - len(prefix)]
    words = _TOKEN.findall(stmt)
    inner = scan.blocks[-1] if scan.blocks else None
    if not words:
        if inner is None:
            return [_item(w, types.CompletionItemKind.Keyword, "statement", "1")
                    for w in ("import", "param", "mechanism")]
        head = _TOKEN.findall(inner)
        block = head[0] if head else ""
        if block in _BLOCK_WORDS:
            return [_item(w, types.CompletionItemKind.Keyword, "schedule" if block == "drive"
                          else "simulate", "1") for w in _BLOCK_WORDS[block]]
        return [_item(w, types.CompletionItemKind.Keyword, "statement", "1")
                for w in STATEMENT_KEYWORDS]
    first = words[0]
    if first == "units":
        return [_item(u, types.CompletionItemKind.Unit, "length unit", "1")
                for u in _LENGTH_UNITS]
    if first == "import" or first == "mechanism":
        return []
    if len(words) == 1 and first in _DECLARING:
        return []  # the name being declared: a new one, nothing to offer
    keywords = _next_keywords(first, words)
    items = [_item(k, types.CompletionItemKind.Keyword, "keyword", "1") for k in keywords]
    if first in _IMMEDIATE and words[-1] in _IMMEDIATE[first]:
        return items  # only a keyword may stand here
    if first == "use" and "(" not in words and "=" in words:
        return items + _parts(fa)
    open_list = scan.brackets and scan.brackets[-1][0] == "["
    points_only = first in ("link", "trace") and (open_list or first == "trace")
    items += _names(fa, decls, points_only)
    if first == "measure":  # the functions only a measure has
        items += [_item(f, types.CompletionItemKind.Function, sig, "6")
                  for f, sig in (("rate", "rate(m)"), ("angle", "angle(L1, L2) or angle(A, B, C)"))]
    if any(w == "intersect" for w in words) and scan.brackets:
        items += [_item(k, types.CompletionItemKind.Keyword, "pick", "2")
                  for k in ("left", "right", "near")]
    return items


def _next_keywords(first: str, words: list[str]) -> tuple[str, ...]:
    table = _AFTER.get(first, {})
    immediate = _IMMEDIATE.get(first, {})
    last = words[-1]
    if last in immediate:
        return immediate[last]
    for i in range(len(words) - 1, -1, -1):
        w = words[i] if i else first
        if w in table and i < len(words) - 1:
            return table[w]
        if w in table or w in immediate:
            return ()
    return ()


def _block_mechanism(scan: _Scan) -> str | None:
    """The mechanism the cursor is in, from the words that opened its block."""
    if not scan.blocks:
        return None
    words = _TOKEN.findall(scan.blocks[0])
    if len(words) >= 2 and words[0] == "mechanism":
        return words[1]
    return None


def _mechanism_decls(fa: FileAnalysis | None, mech: str | None, text: str,
                     scan: _Scan) -> dict[str, tuple[str, Any]]:
    """name -> (kind, declaring statement or None) of the mechanism at the cursor: the last
    good analysis's, then what the buffer declares now."""
    out: dict[str, tuple[str, Any]] = {}
    if mech is None:
        return out
    node = _mechanism_node(fa, mech)
    if node is not None:
        for st in node.body:
            if isinstance(st, NAMED_STMTS):
                kind = st.kind if isinstance(st, ast.PointDecl) else type(st).__name__
                out.setdefault(st.name.name, (_KINDS.get(kind, kind), st))
    start = scan.block_starts[0] if scan.block_starts else 0
    end = _block_end(text, start)
    for m in _DECL.finditer(text, start, end):
        out.setdefault(m.group(2), (m.group(1), None))
    return out


_KINDS = {"Param": "param", "LinkDecl": "link", "WheelDecl": "wheel", "SlotDecl": "slot",
          "PrismaticDecl": "prismatic", "DriveDecl": "drive", "UseDecl": "use",
          "MeasureDecl": "measure"}


def _block_end(text: str, start: int) -> int:
    depth, i = 0, start
    while i < len(text):
        c = text[i]
        if c == "{":
            depth += 1
        elif c == "}":
            depth -= 1
            if depth == 0:
                return i
        i += 1
    return len(text)


def _mechanism_node(fa: FileAnalysis | None, name: str) -> ast.Mechanism | None:
    if fa is None or fa.unit is None or fa.unit.module is None:
        return None
    d = fa.unit.scope.names.get(name)
    if d is not None and isinstance(d.node, ast.Mechanism):
        return d.node
    return next((m for m in fa.unit.module.mechanisms if m.name.name == name), None)


def _part_decls(fa: FileAnalysis | None, use: Any) -> dict[str, tuple[str, Any]]:
    if not isinstance(use, ast.UseDecl) or fa is None:
        return {}
    part = _mechanism_node(fa, use.part.name)
    if part is None:
        return {}
    out: dict[str, tuple[str, Any]] = {}
    for st in part.body:
        if isinstance(st, NAMED_STMTS):
            kind = st.kind if isinstance(st, ast.PointDecl) else type(st).__name__
            out.setdefault(st.name.name, (_KINDS.get(kind, kind), st))
    return out


#: a point's attributes in a measure (compiler/measures.py's MEASURE_ATTRS)
_MEASURE_ATTRS = (("x", "x coordinate"), ("y", "y coordinate"), ("vx", "velocity, x"),
                  ("vy", "velocity, y"), ("v", "speed"), ("ax", "acceleration, x"),
                  ("ay", "acceleration, y"), ("a", "acceleration's magnitude"))


def _is_point(fa: FileAnalysis | None, decls: dict[str, tuple[str, Any]],
              chain: list[str]) -> bool:
    """Whether ``chain`` (`B`, `leg.B`) names a point: parts down to the last name."""
    current = decls
    for name in chain[:-1]:
        entry = current.get(name)
        if entry is None or entry[0] != "use":
            return False
        current = _part_decls(fa, entry[1])
    entry = current.get(chain[-1])
    return entry is not None and entry[0] in _POINTS


def _members(fa: FileAnalysis | None, decls: dict[str, tuple[str, Any]],
             chain: list[str]) -> list[types.CompletionItem]:
    current = decls
    for name in chain:
        entry = current.get(name)
        if entry is None or entry[0] != "use":
            return []
        current = _part_decls(fa, entry[1])
    return [_item(n, _KIND_ICON.get(k, types.CompletionItemKind.Variable), k,
                  "1" if k in _POINTS else "3")
            for n, (k, _) in current.items() if k in _POINTS or k in ("param", "link")]


_KIND_ICON = {"param": types.CompletionItemKind.Constant, "link": types.CompletionItemKind.Struct,
              "wheel": types.CompletionItemKind.Struct, "drive": types.CompletionItemKind.Event,
              "use": types.CompletionItemKind.Module, "slot": types.CompletionItemKind.Field,
              "prismatic": types.CompletionItemKind.Field,
              "mechanism": types.CompletionItemKind.Class,
              "measure": types.CompletionItemKind.Variable}


def _names(fa: FileAnalysis | None, decls: dict[str, tuple[str, Any]],
           points_only: bool) -> list[types.CompletionItem]:
    out = []
    for name, (kind, node) in decls.items():
        if kind in _POINTS:
            out.append(_item(name, types.CompletionItemKind.Variable, _POINT_WORDS[kind], "2"))
        elif kind == "use":
            for n, (k, _) in _part_decls(fa, node).items():
                if k in _POINTS:
                    out.append(_item(f"{name}.{n}", types.CompletionItemKind.Variable,
                                     f"point of the part `{name}`", "3"))
            if not points_only:
                out.append(_item(name, types.CompletionItemKind.Module, "part", "4"))
        elif not points_only:
            out.append(_item(name, _KIND_ICON.get(kind, types.CompletionItemKind.Variable),
                             kind, "4"))
    if points_only:
        return out
    if fa is not None and fa.unit is not None:
        for name, d in fa.unit.scope.names.items():
            if d.kind == "param" and name not in decls:
                out.append(_item(name, types.CompletionItemKind.Constant, "param", "4"))
    out += [_item(f, types.CompletionItemKind.Function, SIGNATURES.get(f, "").strip("`"), "6")
            for f in ARITY]
    out += [_item(n, types.CompletionItemKind.Constant, "built in", "6")
            for n in ("pi", "t", "initial", "intersect")]
    return out


def _parts(fa: FileAnalysis | None) -> list[types.CompletionItem]:
    if fa is None or fa.unit is None:
        return []
    return [_item(n, types.CompletionItemKind.Class, "part", "2")
            for n, d in fa.unit.scope.names.items() if d.kind == "mechanism"]


def _imports(ws: Workspace, key: str, typed: str, offset: int) -> list[types.CompletionItem]:
    lines = ws.lines(key)
    if lines is None:
        return []
    edit_range = lines.range(offset - len(typed), offset)
    names: list[tuple[str, str]] = []
    if "std/".startswith(typed[:4]) or typed.startswith("std/"):
        with contextlib.suppress(OSError):
            names += [(f"std/{p.name}", _headline(p))
                      for p in sorted(stdlib_folder().glob("*.mech"))]
    if not typed.startswith("std/"):
        here = Path(key).parent
        with contextlib.suppress(OSError):
            names += [(p.name, "beside this file") for p in sorted(here.glob("*.mech"))
                      if str(p.resolve()) != key][:200]
    return [_item(n, types.CompletionItemKind.File, detail, "1",
                  types.TextEdit(edit_range, n)) for n, detail in names if n.startswith(typed)]


def _headline(path: Path) -> str:
    """The first line of a library file's opening comment (what it holds)."""
    try:
        with path.open(encoding="utf-8") as f:
            first = f.readline(200).strip()
    except (OSError, UnicodeDecodeError):
        return "standard library"
    return first.lstrip("# ").strip() or "standard library"
