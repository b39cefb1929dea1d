"""The compiler as one call: read, parse, resolve, check, lower and analyse files.

A :class:`Session` also decides which folders imports may read (its roots, section "Imports"
of docs/language.md): the ones it is given, or else the folder of each file it compiles (the
current folder for text).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from . import ast
from .checks import check_model
from .definitions import deep_enough as _deep_enough
from .diagnostics import Diagnostic, Diagnostics, Severity
from .imports import FileUnit
from .instance import annotate_parts
from .lower import ConstraintGraph, lower
from .model import Model
from .resolve import Resolver
from .rigidity import Mobility, analyze_rigidity
from .source import SourceMap, Span

if TYPE_CHECKING:  # (the settings' module is read only when a run has --param)
    from .overrides import Setting

__all__ = ["Analysis", "CompileResult", "Roots", "Session", "compile_file", "compile_text",
           "resolve_design"]

#: what ``root=`` takes: one folder, or several
Roots = str | os.PathLike[str] | Sequence[str | os.PathLike[str]]


@dataclass(frozen=True)
class Analysis:
    """A mechanism that got as far as rigidity analysis: its Model, graph and mobility."""

    model: Model
    graph: ConstraintGraph
    mobility: Mobility
    ok: bool  # no errors anywhere in this mechanism
    #: for a mechanism without drives that others `use`: their (name, file) (a part is
    #: driven by the mechanism using it, so "no drive" is not an error for it)
    used_by: tuple[tuple[str, str], ...] = ()
    #: the mechanisms that can run it: its users, or for a user that is itself a part used by
    #: others (a block in a block), the users of that one, and so on up
    runners: tuple[tuple[str, str], ...] = ()

    @property
    def is_part(self) -> bool:
        return bool(self.used_by)

    def to_networkx(self):
        """The constraint graph as a ``networkx.MultiGraph`` (``graph_export.to_networkx``)."""
        from .graph_export import to_networkx

        return to_networkx(self.graph)

    def users_text(self, run: bool = False) -> str:
        """`machine`, or `machine` (other.mech) for a user in another file (``run``: the
        mechanisms that can run it, which a help tells the user to run)."""
        return ", ".join(f"`{n}`" if f == self.model.path else f"`{n}` ({f})"
                         for n, f in (self.runners or self.used_by if run else self.used_by))


@dataclass
class FileResult:
    """What one file gave: the valid Models, every analysis, and the names of all its
    mechanisms."""

    path: str
    models: list[Model] = field(default_factory=list)
    analyses: list[Analysis] = field(default_factory=list)
    mechanisms: list[str] = field(default_factory=list)
    errors: int = 0
    #: the params set from outside the file (``--param``) and the mechanism they went to
    settings: tuple[Setting, ...] = ()
    settings_target: str | None = None


@dataclass
class CompileResult:
    sources: SourceMap
    diagnostics: Diagnostics
    files: list[FileResult]
    session: Session | None = None

    @property
    def models(self) -> list[Model]:
        return [m for f in self.files for m in f.models]

    @property
    def analyses(self) -> list[Analysis]:
        return [a for f in self.files for a in f.analyses]

    @property
    def ok(self) -> bool:
        return not self.diagnostics.has_errors


class Session:
    """One compilation over any number of files, sharing imports and one SourceMap.

    ``root`` is the folder, or the folders, whose `.mech` files imports may read (besides the
    standard library, `std/...`). Without it, each file added brings its own folder, and text
    the current folder.
    """

    def __init__(self, root: Roots | None = None) -> None:
        self.sources = SourceMap()
        self.diagnostics = Diagnostics()
        self.resolver = Resolver(self.sources, self.diagnostics)
        self.files: list[FileResult] = []
        self._users: tuple[int, dict] | None = None  # (files read, _part_users() then)
        self._nodes: dict[tuple[str, str], ast.Mechanism] = {}  # (name, file) -> its AST
        self._fixed_roots = root is not None
        if root is not None:
            for folder in _root_list(root):
                if not Path(folder).is_dir():
                    raise ValueError(f"root `{os.fspath(folder)}` is not a folder")
                self.resolver.add_root(folder)

    @property
    def roots(self) -> list[Path]:
        """The folders (links resolved) whose `.mech` files imports may read."""
        return list(self.resolver.roots)

    def _default_root(self, folder: str | Path) -> None:
        if not self._fixed_roots:
            self.resolver.add_root(folder)

    def add_file(self, path: str | Path, display: str | None = None, *,
                 params: Sequence[Setting] = (), mechanism: str | None = None) -> FileResult:
        """Compile one file. ``params``: values set from outside the file for the mechanism
        ``mechanism`` (default: the last one no other mechanism of the file uses), from
        ``overrides.parse_settings``."""
        self._default_root(Path(path).absolute().parent)
        with _deep_enough():
            unit = self.resolver.load(path, display)
            return self._finish(unit, display or str(path), params, mechanism)

    def add_files(self, paths: Iterable[str | Path]) -> list[FileResult]:
        """Check many files as one library: all are read first, so that a part (a mechanism
        without drive) used by a mechanism in any of them, or in what they import, is known as
        a part when its own file is checked."""
        paths = list(paths)
        for p in paths:  # every file's folder is a root before any file's imports are read
            self._default_root(Path(p).absolute().parent)
        with _deep_enough():
            units = [(self.resolver.load(p, str(p)), str(p)) for p in paths]
            return [self._finish(u, name) for u, name in units]

    def add_text(self, text: str, name: str = "<input>", *, params: Sequence[Setting] = (),
                 mechanism: str | None = None) -> FileResult:
        """Compile source text (``params`` and ``mechanism`` as for ``add_file``)."""
        self._default_root(Path.cwd())
        with _deep_enough():
            return self._finish(self.resolver.load_text(text, name), name, params, mechanism)

    def _finish(self, unit: FileUnit, name: str, params: Sequence[Setting] = (),
                mechanism: str | None = None) -> FileResult:
        before = self.diagnostics.error_count
        result = FileResult(unit.sf.path if unit.sf is not None else name)
        self.files.append(result)
        if params and unit.module is not None:
            result.settings = tuple(params)
            from .overrides import apply_settings

            result.settings_target = apply_settings(unit, params, mechanism, self.resolver)
            if self.diagnostics.error_count > before:  # a setting went nowhere: stop here
                result.errors = self.diagnostics.error_count - before
                return result
        if unit.module is None:
            result.errors = self.diagnostics.error_count - before + (1 if unit.failed else 0)
            return result
        if not unit.module.mechanisms and unit.sf is not None:
            self.diagnostics.add(Diagnostic(
                "M0006", "this file defines no mechanism", Span(unit.sf.id, 0, 0),
                severity=Severity.WARNING, snippet=False,
                help="that is fine for a file of shared params that others import; add "
                     "`mechanism NAME { ... }` to simulate something"))
        users = self._part_users()
        for mech in unit.module.mechanisms:
            if unit.mechanisms.get(mech.name.name) is not mech:
                continue  # a second mechanism of the same name: reported as M0202
            result.mechanisms.append(mech.name.name)
            start = len(self.diagnostics.items)
            try:
                mark = self.diagnostics.errors_seen
                model = self.resolver.mechanism(unit, mech)
                if model is None:
                    continue
                first = len(self.diagnostics.items)
                check_model(model, self.diagnostics)
                if self.diagnostics.errors_seen > mark:
                    self._about_parts(model, first)
                    continue
                graph = lower(model)
                # a block (no ground) is judged where it is used even with a drive of its own,
                # which stays behind in a use as any part's does
                used_by = users.get(id(mech), ()) if not model.drives or not graph.ground \
                    else ()
                if used_by:
                    found = Diagnostics()
                    mobility = analyze_rigidity(model, graph, found)
                    self.diagnostics.extend(d for d in found if d.code not in ("M0301", "M0308"))
                else:
                    mobility = analyze_rigidity(model, graph, self.diagnostics)
                self._about_parts(model, first)
                # a mechanism is ok only if its file is: an import that failed (or a file-level
                # param in error) is an error of every mechanism in the file
                ok = self.diagnostics.errors_seen == mark and not unit.failed
                result.analyses.append(Analysis(model, graph, mobility, ok, used_by,
                                                self._runners(id(mech)) if used_by else ()))
                if ok and not used_by:
                    result.models.append(model)
            finally:  # (a `continue` above passes here too)
                if result.settings and mech.name.name == result.settings_target:
                    self._about_settings(result.settings, start)
        result.errors = self.diagnostics.error_count - before
        return result

    def _part_users(self) -> dict[int, tuple[tuple[str, str], ...]]:
        """id of a mechanism's AST -> the mechanisms (name, file) that `use` it, in every
        file read so far (computed again only when more files have been read)."""
        if self._users is not None and self._users[0] == len(self.resolver.files):
            return self._users[1]
        users: dict[int, list[tuple[str, str]]] = {}
        self._nodes = {}
        for u in self.resolver.files.values():
            if u.module is None or u.sf is None:  # (a parsed file was read)
                continue
            for m in u.module.mechanisms:
                self._nodes.setdefault((m.name.name, u.sf.path), m)
                for st in m.body:
                    if not isinstance(st, ast.UseDecl):
                        continue
                    d = u.scope.names.get(st.part.name)
                    if d is None or d.kind != "mechanism" or d.node is m:
                        continue
                    who = (m.name.name, u.sf.path)
                    lst = users.setdefault(id(d.node), [])
                    if who not in lst:
                        lst.append(who)
        found = {k: tuple(v) for k, v in users.items()}
        self._users = (len(self.resolver.files), found)
        return found

    def _runners(self, key: int) -> tuple[tuple[str, str], ...]:
        """The users of the mechanism whose AST has id ``key`` that are not parts without a
        drive themselves (for those, their users, and so on up)."""
        users, out, seen, todo = self._part_users(), [], {key}, list(self._part_users()[key])
        while todo:
            who = todo.pop(0)
            node = self._nodes.get(who)
            if node is not None and id(node) in users and id(node) not in seen and not any(
                    isinstance(st, ast.DriveDecl) for st in node.body):
                seen.add(id(node))
                todo.extend(users[id(node)])
            elif who not in out and (node is None or id(node) not in seen):
                out.append(who)
        return tuple(out)

    def _about_settings(self, settings: Sequence[Setting], first: int) -> None:
        """Say on the errors from ``first`` on (a mechanism's) which params the command line
        set: an error where the file uses a param may come from the value given there."""
        given = ", ".join(f"`--param {s.name}={s.text}`" for s in settings)
        note = f"compiled with {given} from the command line"
        items = self.diagnostics.items
        for i in range(first, len(items)):
            d = items[i]
            if d.is_error and note not in d.notes and d.span.file != settings[0].span.file:
                items[i] = dataclasses.replace(d, notes=d.notes + (note,))

    def _about_parts(self, model: Model, first: int) -> None:
        """Point the diagnostics from ``first`` on that concern a used part to the use too."""
        items = self.diagnostics.items
        for i in range(first, len(items)):
            items[i] = annotate_parts(model, items[i])

    def result(self) -> CompileResult:
        return CompileResult(self.sources, self.diagnostics, self.files, self)

    def source_of(self, model: Model) -> tuple[FileUnit, ast.Mechanism]:
        """The loaded file and the mechanism's AST that ``model`` came from."""
        unit = next((u for u in self.resolver.files.values()
                     if u.sf is not None and u.sf.path == model.path), None)
        if unit is None or model.name not in unit.mechanisms:
            raise ValueError(f"`{model.name}` is not from this session")
        return unit, unit.mechanisms[model.name]

    def resolve_design(self, model: Model, overrides: dict[str, float]) -> Model:
        """``model`` again with some params set to other values (a design of the same
        topology). Raises ValueError with the diagnostics if that design is invalid."""
        unit = next((u for u in self.resolver.files.values()
                     if u.sf is not None and u.sf.path == model.path), None)
        if unit is None or model.name not in unit.mechanisms:
            raise ValueError(f"`{model.name}` is not from this session")
        known = {p.name for p in (*model.params, *model.part_params)} | {
            n for n, d in unit.scope.names.items() if d.kind == "param"}
        unknown = sorted(set(overrides) - known)
        if unknown:
            raise ValueError(f"`{model.name}` has no param " + ", ".join(f"`{n}`"
                                                                        for n in unknown))
        res = self.resolver
        mech = unit.mechanisms[model.name]
        saved = (res.diags, res.memo, res.ranges, res.overrides, res.override_scope,
                 res.override_unit)
        res.diags, res.memo, res.ranges, res.overrides = Diagnostics(), {}, {}, dict(overrides)
        res.override_unit = model.unit
        res.override_scope = (unit.scope, {s.name.name for s in mech.body
                                           if isinstance(s, ast.Param)})
        try:
            with _deep_enough():
                design = res.mechanism(unit, unit.mechanisms[model.name])
                if design is not None:
                    check_model(design, res.diags)
            if design is None or res.diags.has_errors:
                from .render import render_text
                errors = [d for d in res.diags if d.is_error]
                exc = ValueError(render_text(errors, self.sources))
                exc.diagnostics = errors  # type: ignore[attr-defined]  # for the API's batches
                raise exc
            return design
        finally:
            (res.diags, res.memo, res.ranges, res.overrides, res.override_scope,
             res.override_unit) = saved


def _root_list(root: Roots) -> list[str | os.PathLike[str]]:
    if isinstance(root, (str, os.PathLike)):
        return [root]
    if isinstance(root, bytes) or not isinstance(root, Sequence):
        raise TypeError(f"root must be a folder's path or a list of them, not "
                        f"{type(root).__name__}")
    for r in root:
        if not isinstance(r, (str, os.PathLike)):
            raise TypeError(f"root must be a folder's path or a list of them; "
                            f"{r!r} is a {type(r).__name__}")
    return list(root)


def compile_file(path: str | Path, root: Roots | None = None) -> CompileResult:
    """Compile one `.mech` file: every diagnostic and the Models of its valid mechanisms.
    Its imports may read the `.mech` files below ``root`` (default: the file's folder).

    >>> r = compile_text("mechanism m { ground O = (0, 0); joint A = (0, 10)\\n"
    ...                  "link crank = [O, A]\\n"
    ...                  "drive d rotary at O from ground to A { speed 60 rpm } }")
    >>> r.ok, r.models[0].points[1].y
    (True, 10.0)
    """
    s = Session(root)
    s.add_file(path)
    return s.result()


def compile_text(text: str, name: str = "<input>", root: Roots | None = None) -> CompileResult:
    """Compile `.mech` source given as a string. Imports are relative to the current folder
    and may read the `.mech` files below ``root`` (default: the current folder)."""
    s = Session(root)
    s.add_text(text, name)
    return s.result()


def resolve_design(mech: Any, overrides: dict[str, float]) -> Model:
    """The mechanism ``mech`` (an api.Mechanism: the compiler does not import the API) with
    some params overridden."""
    return mech.result.session.resolve_design(mech.model, overrides)
