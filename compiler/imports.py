"""Files and imports: :class:`FileUnit` (one loaded file: its text, AST and file scope) and
:class:`Loader`, which reads and parses files, follows their imports (paths relative to the
importing file, and ``std/...`` from the bundled standard library), reports missing files,
imports given twice and import cycles, brings the imported params and mechanisms into the file
scope and evaluates every file-level param once. Resolving a mechanism is ``mechanism.py``'s job.
"""

from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from . import ast
from .definitions import Definitions
from .diagnostics import Diagnostics, Label
from .names import Scope
from .parse import parse_source
from .reading import read_source, source_from_bytes
from .source import SourceFile, SourceMap
from .suggest import closest
from .values import EvalFail

__all__ = ["FileUnit", "Loader"]


@dataclass(eq=False)
class FileUnit:
    """One loaded file: its text, its AST (None after syntax errors) and its file scope."""

    sf: SourceFile | None
    module: ast.Module | None
    scope: Scope
    path: Path | None
    failed: bool = False
    mechanisms: dict[str, ast.Mechanism] = field(default_factory=dict)
    imported: dict[str, ast.Import] = field(default_factory=dict)


class Loader(Definitions):
    """Loads files with their imports; each file once, however often it is imported."""

    def __init__(self, sources: SourceMap, diags: Diagnostics):
        super().__init__(sources, diags)
        self.files: dict[str, FileUnit] = {}
        self.loading: list[str] = []

    def load(self, path: str | Path, display: str | None = None) -> FileUnit:
        """Read, parse and scope one file (and, recursively, what it imports)."""
        path = Path(path)
        key = str(path.resolve())
        if key in self.files:
            return self.files[key]
        sf = read_source(path, self.sources, self.diags, display or str(path))
        return self._load_source(key, sf, path)

    def load_text(self, text: str, name: str = "<input>") -> FileUnit:
        """Resolve text that is not on disk (tests, the Python API); imports are relative to
        the current directory."""
        sf = source_from_bytes(name, text.encode("utf-8", errors="surrogatepass"),
                               self.sources, self.diags)
        return self._load_source(f"<text:{name}:{id(text)}>", sf, Path(name))

    def _load_source(self, key: str, sf: SourceFile | None, path: Path) -> FileUnit:
        label = f"file `{sf.path}`" if sf is not None else "this file"
        unit = FileUnit(sf, None, Scope(label), path)
        self.files[key] = unit
        if sf is None:
            unit.failed = True
            return unit
        before = self.diags.error_count
        module = parse_source(sf, self.diags)
        unit.module = module
        if module is None:
            unit.failed = True
            return unit
        self.loading.append(key)
        try:
            for imp in module.imports:
                mark = self.diags.error_count
                self._import(unit, imp)
                if self.diags.error_count > mark:
                    self.failed_imports.setdefault(id(unit.scope), []).append(imp.path)
        finally:
            self.loading.pop()
        for p in module.params:
            self.define(unit.scope, "param", p.name, p)
        for m in module.mechanisms:
            self.define(unit.scope, "mechanism", m.name, m)
            unit.mechanisms.setdefault(m.name.name, m)
        self.check_file_params(unit)
        unit.failed = self.diags.error_count > before
        return unit

    def _import(self, unit: FileUnit, imp: ast.Import) -> None:
        target, shown = self._import_path(unit, imp)
        if target is None:
            return
        key = str(target.resolve())
        first = unit.imported.get(key)
        if first is not None:
            self.diags.warning("M0210", f"`{imp.path}` is imported twice", imp.span,
                               "again here", secondary=[Label(first.span, "first imported here")],
                               help="remove one of the two imports")
            return
        unit.imported[key] = imp
        if key in self.loading:
            chain = [Path(k).name for k in self.loading[self.loading.index(key):]] + [target.name]
            self.diags.error("M0206", "import cycle: " + " → ".join(f"`{c}`" for c in chain),
                             imp.span, "this import closes the cycle",
                             help="move what both files need into a third file that each of "
                                  "them imports")
            return
        other = self.load(target, shown)
        if other.failed:
            self.diags.error("M0207", f"`{imp.path}` has errors", imp.path_span,
                             "imported here", help="fix the errors reported in that file")
            return
        assert other.sf is not None  # a file that loaded without errors was read
        for d in other.scope.names.values():
            if d.kind in ("param", "mechanism") and d.ident.span.file == other.sf.id:
                self.define(unit.scope, d.kind, d.ident, d.node, scope=d.scope,
                             via=imp)

    def _import_path(self, unit: FileUnit, imp: ast.Import) -> tuple[Path | None, str]:
        raw = imp.path
        if raw.startswith("std/"):
            base = Path(str(resources.files("mechc.stdlib")))
            target = base / raw[4:]
            shown = raw
        else:
            here = unit.path.parent if unit.path is not None else Path(".")
            target = here / raw
            assert unit.sf is not None  # only a file that was read has imports
            shown = os.path.normpath(os.path.join(os.path.dirname(unit.sf.path), raw))
        try:
            if target.is_file():
                return target, shown
        except OSError as exc:
            self.diags.error("M0004", f"cannot read `{raw}`: {exc.strerror or exc}",
                             imp.path_span, "cannot be read",
                             help="check the path and the permissions of its folders")
            return None, shown
        folder = target.parent
        guess = None
        try:
            if folder.is_dir():
                names = [p.name for p in folder.iterdir() if p.suffix == ".mech"]
                guess = closest(target.name, names)
        except OSError:
            pass
        where = "the standard library" if raw.startswith("std/") else f"`{folder}`"
        if guess:
            helptext = f"did you mean `{Path(raw).parent / guess}`?"
        elif raw.startswith("std/"):
            helptext = "`std/...` names the bundled standard library; see docs/stdlib.md"
        else:
            helptext = "paths are relative to the importing file"
        self.diags.error("M0205", f"cannot find `{raw}`", imp.path_span,
                         f"no such file in {where}", help=helptext)
        return None, shown

    def check_file_params(self, unit: FileUnit) -> None:
        """Evaluate every file-level param once (in mm), so errors in unused ones are seen."""
        if unit.module is None:
            return
        for p in unit.module.params:
            d = unit.scope.names.get(p.name.name)
            if d is not None and d.node is p:
                with contextlib.suppress(EvalFail):
                    self.value_of(d, "mm", None)

