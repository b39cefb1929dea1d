"""The language features over an analysis: hover, go to definition, find references, rename,
document symbols and formatting. Each is a plain function of the :class:`Workspace` and
character offsets, returning LSP types; completion is ``completion.py``'s.

Hover shows a declaration as written and what the compiler made of it: a point's sketched
position, a link's lengths, a param's value and range, a mechanism's degrees of freedom, a
part's documentation (the comment block above its `mechanism` line). References and rename
cover the open files and every `.mech` file below the workspace's folders; the standard
library is read-only (rename refuses its names).
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

from lsprotocol import types

from ..compiler import ast
from ..compiler.imports import stdlib_folder
from ..compiler.lexer import RESERVED
from ..compiler.model import Model
from ..compiler.values import fmt
from .analysis import FileAnalysis, Workspace
from .index import FileIndex, Key, Symbol
from .positions import Lines

__all__ = ["definition", "document_symbols", "formatting", "hover", "prepare_rename",
           "references", "rename", "usable"]

_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_WORD = re.compile(r"[A-Za-z0-9_.]")
#: what rename may not call a name (besides the reserved words)
_PREDEFINED = {"t", "pi", "initial", "ground"}


def usable(ws: Workspace, key: str) -> FileAnalysis | None:
    """The analysis to answer from: the latest if its text parsed, else the last good one."""
    fa = ws.latest.get(key)
    if fa is not None and fa.parsed:
        return fa
    return ws.good.get(key) or fa


def _same_word(a: str, b: str, offset: int) -> bool:
    """Whether the word around ``offset`` is the same in both texts (a good analysis of an
    older text still answers for that place)."""
    def word(t: str) -> str:
        s = e = min(offset, len(t))
        while s > 0 and _WORD.match(t[s - 1]):
            s -= 1
        while e < len(t) and _WORD.match(t[e]):
            e += 1
        return t[s:e]
    return word(a) == word(b)


def _lookup(ws: Workspace, key: str, offset: int) -> tuple[FileAnalysis, Key, int, int] | None:
    fa = usable(ws, key)
    if fa is None or not fa.parsed:
        return None
    current = ws.texts.get(key, fa.text)
    if fa.text != current and not _same_word(fa.text, current, offset):
        return None
    hit = fa.index.at(offset)
    if hit is None:
        return None
    return fa, *hit


def _symbol(fa: FileAnalysis, target: Key, ws: Workspace | None = None) -> Symbol | None:
    ix = fa.indexes.get(target[0])
    if ix is not None and target in ix.symbols:
        return ix.symbols[target]
    if ws is not None:
        for other in ws.latest.values():
            ix = other.indexes.get(target[0])
            if ix is not None and target in ix.symbols:
                return ix.symbols[target]
    return None


def _location(ws: Workspace, path: str, start: int, end: int) -> types.Location | None:
    text = ws.text_of(path)
    if text is None:
        return None
    return types.Location(ws.uri(path), Lines(text, ws.encoding).range(start, end))


# ---- definition and references ----

def definition(ws: Workspace, key: str, offset: int) -> list[types.Location]:
    fa = usable(ws, key)
    if fa is None:
        return []
    for s, e, dest in fa.index.imports:
        if s <= offset <= e:
            return [types.Location(ws.uri(dest), types.Range(types.Position(0, 0),
                                                               types.Position(0, 0)))]
    hit = _lookup(ws, key, offset)
    if hit is None:
        return []
    _, target, _, _ = hit
    loc = _location(ws, target[0], target[1], target[2])
    return [loc] if loc is not None else []


def _all_uses(ws: Workspace, target: Key) -> dict[str, list[tuple[int, int]]]:
    """path -> the spans naming ``target``: its declaration and every use, over the library."""
    out: dict[str, list[tuple[int, int]]] = {target[0]: [(target[1], target[2])]}
    name = (ws.text_of(target[0]) or "")[target[1]:target[2]] or None
    for path, ix in ws.library_indexes(name).items():
        for r in ix.refs:
            if r.target == target:
                spans = out.setdefault(path, [])
                if (r.start, r.end) not in spans:
                    spans.append((r.start, r.end))
    return out


def references(ws: Workspace, key: str, offset: int, declaration: bool) -> list[types.Location]:
    hit = _lookup(ws, key, offset)
    if hit is None:
        return []
    _, target, _, _ = hit
    out = []
    for path, spans in _all_uses(ws, target).items():
        for s, e in spans:
            if not declaration and (path, s, e) == target:
                continue
            loc = _location(ws, path, s, e)
            if loc is not None:
                out.append(loc)
    return out


# ---- rename ----

def _in_stdlib(path: str) -> bool:
    try:
        Path(path).resolve().relative_to(stdlib_folder())
        return True
    except ValueError:
        return False


def prepare_rename(ws: Workspace, key: str, offset: int) -> types.Range | None:
    hit = _lookup(ws, key, offset)
    if hit is None:
        return None
    fa, target, s, e = hit
    if _in_stdlib(target[0]):
        raise ValueError("this name is declared in the standard library, which is read-only")
    lines = ws.lines(key, fa)
    return lines.range(s, e) if lines is not None else None


def rename(ws: Workspace, key: str, offset: int, new: str) -> types.WorkspaceEdit | None:
    hit = _lookup(ws, key, offset)
    if hit is None:
        return None
    fa, target, _, _ = hit
    if _in_stdlib(target[0]):
        raise ValueError("this name is declared in the standard library, which is read-only")
    if not _NAME.match(new):
        raise ValueError(f"`{new}` is not a name: a letter or `_`, then letters, digits, `_`")
    if new in RESERVED or new in _PREDEFINED:
        raise ValueError(f"`{new}` is reserved and cannot be a name")
    sym = _symbol(fa, target, ws)
    if sym is not None and sym.name != new:
        _refuse_clash(ws, fa, sym, new)
    changes: dict[str, list[types.TextEdit]] = {}
    for path, spans in _all_uses(ws, target).items():
        text = ws.text_of(path)
        if text is None:
            continue
        lines = Lines(text, ws.encoding)
        changes[ws.uri(path)] = [types.TextEdit(lines.range(s, e), new)
                                 for s, e in sorted(spans)]
    return types.WorkspaceEdit(changes=changes)


def _refuse_clash(ws: Workspace, fa: FileAnalysis, sym: Symbol, new: str) -> None:
    ix = fa.indexes.get(sym.key[0])
    if ix is None:
        return
    for other in ix.symbols.values():
        if other.name == new and other.mechanism == sym.mechanism:
            where = f"mechanism `{sym.mechanism}`" if sym.mechanism else "this file"
            raise ValueError(f"{where} already has a name `{new}`")


# ---- hover ----

def _doc_comment(text: str, start: int) -> str:
    """The comment block right above the line holding ``start``, without its `#`s (a banner
    line `# ---- name ----` ends it)."""
    line_start = text.rfind("\n", 0, start) + 1
    lines: list[str] = []
    end = line_start - 1
    while end > 0:
        begin = text.rfind("\n", 0, end) + 1
        line = text[begin:end].strip()
        if not line.startswith("#") or re.match(r"#\s*-{3,}", line):
            break
        lines.append(line[1:][1:] if line[1:2] == " " else line[1:])
        end = begin - 1
    # (Markdown joins lines: two spaces at the end of each keep the comment's line breaks)
    return "  \n".join(reversed(lines)).strip()


def _qualified(text: str, s: int, e: int) -> str:
    """The whole dotted name that the segment ``s``..``e`` ends (``four.O2`` for ``O2``)."""
    b = s
    while b > 0 and _WORD.match(text[b - 1]):
        b -= 1
    return text[b:e].strip(".")


def _mechanism_at(fa: FileAnalysis, offset: int) -> str | None:
    if fa.unit is None or fa.unit.module is None:
        return None
    for m in fa.unit.module.mechanisms:
        if m.span.start <= offset <= m.span.end:
            return m.name.name
    return None


def _length(model: Model, v: float) -> str:
    return f"{fmt(v)} {model.unit}"


def _point_info(model: Model, name: str) -> str | None:
    p = next((p for p in model.points if p.name == name), None)
    if p is None:
        return None
    return f"sketched at ({_length(model, p.x)}, {_length(model, p.y)})"


def _link_info(model: Model, name: str) -> str | None:
    body = next((b for b in model.bodies if b.name == name), None)
    if body is None:
        return None
    pts = [model.points[i] for i in body.points]
    rows: list[str] = []
    for i in range(len(pts)):
        for j in range(i + 1, len(pts)):
            if len(rows) >= 15:
                break
            a, b = pts[i], pts[j]
            d = math.hypot(b.x - a.x, b.y - a.y)
            rows.append(f"- `{a.name}`–`{b.name}`: {_length(model, d)}")
    return "lengths:\n" + "\n".join(rows) if rows else None


def _param_info(model: Model | None, name: str) -> str | None:
    if model is None:
        return None
    p = next((p for p in (*model.params, *model.part_params) if p.name == name), None)
    if p is None:
        return None
    def shown(v: float) -> str:
        if p.dim == "a length":
            return _length(model, v)
        if p.dim == "an angle":
            return f"{fmt(math.degrees(v))} deg"
        return fmt(v)
    out = f"value {shown(p.value)} ({p.dim})"
    if p.low is not None and p.high is not None:
        out += f", range {shown(p.low)} .. {shown(p.high)}"
    return out


def _mechanism_info(fa: FileAnalysis, name: str) -> str | None:
    a = fa.analysis_of(name)
    if a is None:
        return None
    mob = a.mobility
    head = mob.summary()
    if a.is_part:
        head = f"part used by {a.users_text()}: DOF {mob.dof_free}, driven by its user"
    return f"{head} — {a.model.summary()}"


def _file_param(fa: FileAnalysis, sym: Symbol) -> str | None:
    if fa.session is None or fa.unit is None:
        return None
    d = fa.unit.scope.names.get(sym.name)
    if d is None or d.kind != "param":
        return None
    try:
        v = fa.session.resolver.value_of(d, "mm", None)
    except Exception:  # (a param in error: its diagnostic says why)
        return None
    number, dim = getattr(v, "value", None), getattr(v, "dim", None)
    if not isinstance(number, float) or dim is None:
        return None
    from ..compiler.units import ANGLE, LENGTH

    if dim == LENGTH:
        return f"value {fmt(number)} mm (a length)"
    if dim == ANGLE:
        return f"value {fmt(math.degrees(number))} deg (an angle)"
    return f"value {fmt(number)} ({dim.describe()})"


def hover(ws: Workspace, key: str, offset: int) -> types.Hover | None:
    hit = _lookup(ws, key, offset)
    if hit is None:
        return None
    fa, target, s, e = hit
    sym = _symbol(fa, target, ws)
    if sym is None:
        return None
    decl_text = ws.text_of(target[0]) or ""
    node: Any = sym.node
    here_text = fa.text
    written = decl_text[node.span.start:node.span.end] if isinstance(
        node, ast.Mechanism | ast.UseDecl | ast.Param | ast.PointDecl | ast.LinkDecl |
        ast.WheelDecl | ast.SlotDecl | ast.PrismaticDecl | ast.DriveDecl | ast.MeasureDecl) \
        else sym.name
    if isinstance(node, ast.Mechanism):
        written = f"mechanism {sym.name}"
    written = written if len(written) <= 300 else written[:300] + " …"
    parts = [f"```mech\n{written}\n```"]
    qualified = _qualified(here_text, s, e)
    mech = _mechanism_at(fa, offset)
    analysis = fa.analysis_of(mech)
    model = analysis.model if analysis is not None else None
    if model is None and target[0] == fa.key and sym.mechanism is not None:
        own = fa.analysis_of(sym.mechanism)
        model = own.model if own is not None else None
        qualified = sym.name
    info = None
    if sym.kind in ("ground", "joint", "point") and model is not None:
        info = _point_info(model, qualified)
    elif sym.kind == "link" and model is not None:
        info = _link_info(model, qualified)
    elif sym.kind == "param":
        info = _param_info(model, qualified) if sym.mechanism else _file_param(fa, sym)
    elif sym.kind == "wheel" and model is not None:
        w = next((w for w in model.wheels if w.name == qualified), None)
        if w is not None:
            info = f"radius {_length(model, w.radius)}" + (
                f", {w.teeth} teeth" if w.teeth else "")
    elif sym.kind == "measure" and model is not None:
        m = next((m for m in model.measures if m.name == qualified), None)
        if m is not None:
            info = f"a measure, in {m.unit} at every sample" + (
                " (needs velocities)" if m.order == 1 else
                " (needs accelerations)" if m.order == 2 else "")
    elif sym.kind == "mechanism":
        doc = _doc_comment(decl_text, node.span.start)
        info = "\n\n".join(x for x in (_mechanism_info(fa, sym.name) if target[0] == fa.key
                                       else None, doc) if x) or None
    elif sym.kind == "use":
        part = fa.unit.scope.names.get(node.part.name) if fa.unit is not None else None
        if part is not None and isinstance(part.node, ast.Mechanism):
            ptext = ws.text_of(_path_of_span(fa, part.ident)) or ""
            doc = _doc_comment(ptext, part.node.span.start)
            info = f"a copy of the part `{node.part.name}`" + (f"\n\n{doc}" if doc else "")
    if info:
        parts.append(info)
    where = "" if target[0] == fa.key else f"declared in `{ws.display(Path(target[0]))}`"
    if where:
        parts.append(where)
    lines = ws.lines(key, fa)
    rng = lines.range(s, e) if lines is not None else None
    return types.Hover(types.MarkupContent(types.MarkupKind.Markdown, "\n\n".join(parts)), rng)


def _path_of_span(fa: FileAnalysis, ident: ast.Ident) -> str:
    if fa.session is not None:
        for k, u in fa.session.resolver.files.items():
            if u.sf is not None and u.sf.id == ident.span.file:
                return k
    return fa.key


# ---- document symbols ----

_SYMBOL_KINDS = {"mechanism": types.SymbolKind.Class, "param": types.SymbolKind.Constant,
                 "ground": types.SymbolKind.Variable, "joint": types.SymbolKind.Variable,
                 "point": types.SymbolKind.Variable, "link": types.SymbolKind.Struct,
                 "wheel": types.SymbolKind.Struct, "slot": types.SymbolKind.Field,
                 "prismatic": types.SymbolKind.Field, "drive": types.SymbolKind.Event,
                 "use": types.SymbolKind.Module, "measure": types.SymbolKind.Variable}


def document_symbols(ws: Workspace, key: str) -> list[types.DocumentSymbol]:
    fa = usable(ws, key)
    if fa is None or fa.unit is None or fa.unit.module is None:
        return []
    lines = Lines(fa.text, ws.encoding)
    ix: FileIndex = fa.index
    by_mech: dict[str | None, list[Symbol]] = {}
    for sym in ix.symbols.values():
        if sym.kind != "mechanism":
            by_mech.setdefault(sym.mechanism, []).append(sym)

    def make(sym: Symbol, children: list[types.DocumentSymbol] | None = None
             ) -> types.DocumentSymbol:
        node = sym.node
        return types.DocumentSymbol(
            name=sym.name, kind=_SYMBOL_KINDS.get(sym.kind, types.SymbolKind.Variable),
            range=lines.range(node.span.start, node.span.end),
            selection_range=lines.range(sym.key[1], sym.key[2]), detail=sym.kind,
            children=children)

    out = []
    for imp in fa.unit.module.imports:
        out.append(types.DocumentSymbol(
            name=imp.path, kind=types.SymbolKind.File, detail="import",
            range=lines.range(imp.span.start, imp.span.end),
            selection_range=lines.range(imp.path_span.start, imp.path_span.end)))
    out.extend(make(s) for s in by_mech.get(None, []))
    for sym in ix.symbols.values():
        if sym.kind == "mechanism":
            out.append(make(sym, [make(c) for c in by_mech.get(sym.name, [])]))
    out.sort(key=lambda d: (d.range.start.line, d.range.start.character))
    return out


# ---- formatting ----

def formatting(ws: Workspace, key: str) -> list[types.TextEdit] | None:
    """The whole document in the canonical layout (``mechc fmt``); None when it does not
    parse (its diagnostics say why)."""
    from ..compiler.fmt import FormatError, format_source

    text = ws.texts.get(key)
    if text is None:
        return None
    try:
        out = format_source(text)
    except FormatError:
        return None
    if out == text:
        return []
    lines = Lines(text, ws.encoding)
    return [types.TextEdit(types.Range(types.Position(0, 0), lines.end()), out)]
