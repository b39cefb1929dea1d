"""What names a file declares and where it uses them, read from the compiler's AST and file
scopes: the index behind hover, go to definition, find references and rename.

A :class:`Symbol` is one declaration (a point, link, wheel, slot, prismatic joint, drive, part
use, param or mechanism), keyed by ``(file, start, end)`` of its name, the file being the
resolved path the compiler loaded it from (a `std/` file's too), so that keys agree between
the sessions of different files. A :class:`Ref` is one written use of a name, with the key of
the declaration it names, resolved as the compiler resolves it: a mechanism's own names, then
its file's (params, mechanisms, imported names); ``use.P`` (and ``a.b.P``) through the part's
mechanism; a use's ``NAME = ...`` argument in the part it sets.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

from ..compiler import ast
from ..compiler.imports import FileUnit
from ..compiler.names import DECL_KINDS, NAMED_STMTS

__all__ = ["FileIndex", "Key", "Ref", "Symbol", "index_unit"]

#: (resolved path of the file, start, end) of a declared name
Key = tuple[str, int, int]


@dataclass(frozen=True)
class Symbol:
    key: Key
    name: str
    kind: str  # "ground", "joint", "point", "link", ..., "param", "mechanism"
    node: Any  # the declaring statement (ast.Param, ast.Mechanism, ...)
    mechanism: str | None  # the mechanism it is declared in, None at file level


@dataclass(frozen=True)
class Ref:
    start: int
    end: int
    name: str
    target: Key


@dataclass
class FileIndex:
    """One file's declarations and uses (spans in that file)."""

    path: str
    symbols: dict[Key, Symbol] = field(default_factory=dict)
    refs: list[Ref] = field(default_factory=list)
    imports: list[tuple[int, int, str]] = field(default_factory=list)  # (start, end, target)

    def at(self, offset: int) -> tuple[Key, int, int] | None:
        """The declaration named at ``offset`` (on its declaration or on a use): its key and
        the span of the name under the offset."""
        for k in self.symbols:
            if k[1] <= offset <= k[2]:
                return k, k[1], k[2]
        best = None
        for r in self.refs:
            if r.start <= offset <= r.end and (best is None or r.end - r.start
                                                < best.end - best.start):
                best = r
        return (best.target, best.start, best.end) if best is not None else None


def _kind(stmt: Any) -> str:
    return stmt.kind if isinstance(stmt, ast.PointDecl) else DECL_KINDS[type(stmt)]


class _Indexer:
    def __init__(self, unit: FileUnit, path_of: dict[int, str]):
        self.unit = unit
        self.path_of = path_of  # file id -> resolved path
        assert unit.sf is not None
        self.index = FileIndex(path_of.get(unit.sf.id, unit.sf.path))

    def key(self, ident: ast.Ident) -> Key:
        return (self.path_of.get(ident.span.file, f"<file {ident.span.file}>"), ident.span.start,
                ident.span.end)

    # ---- names declared ----

    def mech_decls(self, mech: ast.Mechanism) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for st in mech.body:
            if isinstance(st, NAMED_STMTS):
                out.setdefault(st.name.name, st)
        return out

    def file_def(self, name: str) -> Any:
        d = self.unit.scope.names.get(name)
        return d

    def part_of(self, use: ast.UseDecl, scope_unit_names: dict[str, Any]) -> ast.Mechanism | None:
        d = scope_unit_names.get(use.part.name)
        if d is not None and d.kind == "mechanism" and isinstance(d.node, ast.Mechanism):
            return d.node
        return None

    def run(self) -> FileIndex:
        module = self.unit.module
        if module is None:
            return self.index
        sf_id = self.unit.sf.id if self.unit.sf is not None else -1
        for imp in module.imports:
            target = self._import_target(imp)
            if target is not None:
                self.index.imports.append((imp.path_span.start, imp.path_span.end, target))
        for p in module.params:
            self._add(p.name, "param", p, None)
            for e in (p.value, p.low, p.high):
                self._expr(e, None)
        for mech in module.mechanisms:
            if mech.name.span.file != sf_id:
                continue
            self._add(mech.name, "mechanism", mech, None)
            decls = self.mech_decls(mech)
            for st in mech.body:
                if isinstance(st, NAMED_STMTS):
                    self._add(st.name, _kind(st), st, mech.name.name)
            for st in mech.body:
                self._stmt(st, mech, decls)
        return self.index

    def _import_target(self, imp: ast.Import) -> str | None:
        for key, imported in self.unit.imported.items():
            if imported is imp:
                return key
        return None

    def _add(self, ident: ast.Ident, kind: str, node: Any, mech: str | None) -> None:
        k = self.key(ident)
        self.index.symbols.setdefault(k, Symbol(k, ident.name, kind, node, mech))

    # ---- uses ----

    def _ref(self, start: int, end: int, name: str, target: Any) -> None:
        if target is None:
            return
        self.index.refs.append(Ref(start, end, name, self.key(target)))

    def _lookup(self, name: str, decls: dict[str, Any] | None) -> ast.Ident | None:
        """The declaring name of ``name`` seen from a mechanism (``decls``) or the file."""
        if decls is not None and name in decls:
            return decls[name].name
        d = self.file_def(name)
        return d.ident if d is not None else None

    def _chain(self, parts: list[tuple[str, int, int]], decls: dict[str, Any] | None) -> None:
        """A name written ``a.b.P``: each segment (name, start, end) resolved in turn."""
        head, s, e = parts[0]
        target = self._lookup(head, decls)
        self._ref(s, e, head, target)
        here_decls, names = decls, self.unit.scope.names
        node = here_decls.get(head) if here_decls is not None else None
        for name, s, e in parts[1:]:
            if not isinstance(node, ast.UseDecl):
                return
            part = self.part_of(node, names)
            if part is None:
                return
            part_decls = self.mech_decls(part)
            names = self._scope_names_of(part, names)
            node = part_decls.get(name)
            if node is None:
                return
            self._ref(s, e, name, node.name)

    def _scope_names_of(self, part: ast.Mechanism, names: dict[str, Any]) -> dict[str, Any]:
        """The file scope names the part ``part`` resolves its own uses in."""
        d = names.get(part.name.name)
        if d is not None and d.scope is not None:
            return d.scope.names
        return names

    def _ident(self, ident: ast.Ident | None, decls: dict[str, Any] | None) -> None:
        if ident is None or ident.name == "ground":
            return
        parts, pos = [], ident.span.start
        for seg in ident.name.split("."):
            parts.append((seg, pos, pos + len(seg)))
            pos += len(seg) + 1
        self._chain(parts, decls)

    def _expr(self, expr: ast.Expr | None, decls: dict[str, Any] | None) -> None:
        if expr is None:
            return
        attrs: set[int] = set()
        for e in ast.iter_exprs(expr):
            if isinstance(e, ast.Attr):
                chain = _attr_chain(e)
                if chain is not None:
                    attrs.update(id(x) for x in ast.iter_exprs(e))
                    self._chain(chain, decls)
            elif isinstance(e, ast.Name) and id(e) not in attrs:
                self._ref(e.span.start, e.span.end, e.name, self._lookup(e.name, decls))

    def _stmt(self, st: Any, mech: ast.Mechanism, decls: dict[str, Any]) -> None:
        ident = self._ident
        match st:
            case ast.Param(value=v, low=lo, high=hi):
                for e in (v, lo, hi):
                    self._expr(e, decls)
            case ast.PointDecl(value=v) | ast.MeasureDecl(value=v):
                self._expr(v, decls)
            case ast.LinkDecl(points=pts) | ast.TraceDecl(points=pts):
                for p in pts:
                    ident(p, decls)
            case ast.WheelDecl():
                ident(st.center, decls)
                for e in (st.radius, st.teeth, st.module):
                    self._expr(e, decls)
                for b in st.on:
                    ident(b, decls)
                for group in st.carries:
                    for p in group:
                        ident(p, decls)
            case ast.SlotDecl():
                for p in (st.body, st.start, st.end, st.carried):
                    ident(p, decls)
            case ast.PrismaticDecl():
                for p in (st.guide, st.start, st.end, st.block, st.at):
                    ident(p, decls)
            case ast.PairDecl():
                ident(st.first, decls)
                ident(st.second, decls)
            case ast.DriveDecl(form=form, schedule=sched):
                if isinstance(form, ast.RotaryForm):
                    for p in (form.at, form.reference, form.to):
                        ident(p, decls)
                elif isinstance(form, ast.LinearOnForm):
                    ident(form.slot, decls)
                else:
                    ident(form.first, decls)
                    ident(form.second, decls)
                self._expr(sched.value, decls)
            case ast.SimulateDecl(items=items):
                for item in items:
                    self._expr(item.value, decls)
            case ast.UseDecl():
                target = self._lookup(st.part.name, None)
                self._ref(st.part.span.start, st.part.span.end, st.part.name, target)
                part = self.part_of(st, self.unit.scope.names)
                part_decls = self.mech_decls(part) if part is not None else {}
                for arg in st.args:
                    node = part_decls.get(arg.name.name)
                    if node is not None:
                        self._ref(arg.name.span.start, arg.name.span.end, arg.name.name,
                                  node.name)
                    self._expr(arg.value, decls)
                self._expr(st.at, decls)
                self._expr(st.rotate, decls)


def _attr_chain(e: ast.Attr) -> list[tuple[str, int, int]] | None:
    """``a.b.c`` as its segments, when its base is a plain name."""
    out: list[tuple[str, int, int]] = []
    node: Any = e
    while isinstance(node, ast.Attr):
        out.append((node.attr.name, node.attr.span.start, node.attr.span.end))
        node = node.base
    if not isinstance(node, ast.Name):
        return None
    out.append((node.name, node.span.start, node.span.end))
    return out[::-1]


def index_unit(unit: FileUnit, path_of: dict[int, str]) -> FileIndex:
    """The declarations and uses of one loaded file (an empty index if it did not parse)."""
    return _Indexer(unit, path_of).run()


def iter_symbols(indexes: list[FileIndex]) -> Iterator[Symbol]:
    for ix in indexes:
        yield from ix.symbols.values()
