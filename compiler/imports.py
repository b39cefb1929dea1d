"""Files and imports: :class:`FileUnit` (one loaded file: its text, AST and file scope) and
:class:`Loader`, which reads and parses files, follows their imports (paths relative to the
importing file, and ``std/...`` from the bundled standard library), refuses imports that lead
outside the roots or the library or to a file that is not `.mech` (``M0007``, decided on the
path with its links resolved, before anything of the file is read) and imports of a folder, a
pipe or a device (``M0008``), reports missing files, imports given twice and import cycles,
brings the imported params and mechanisms into the file scope and evaluates every file-level
param once. Resolving a mechanism is ``mechanism.py``'s job.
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
from .reading import file_kind, read_source, source_from_bytes
from .source import SourceFile, SourceMap
from .suggest import closest
from .values import EvalFail

__all__ = ["FileUnit", "Loader", "stdlib_folder"]


def stdlib_folder() -> Path:
    """The bundled standard library's folder (what `std/` names), links resolved."""
    return Path(str(resources.files("mechc.stdlib"))).resolve()


def _inside(path: Path, folders: list[Path]) -> bool:
    return any(path == f or f in path.parents for f in folders)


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
        #: the folders (links resolved) whose `.mech` files imports may read, besides `std/`
        self.roots: list[Path] = []

    def add_root(self, folder: str | os.PathLike[str]) -> None:
        """Let imports read the `.mech` files below ``folder`` (its links resolved)."""
        real = Path(folder).resolve()
        if real not in self.roots:
            self.roots.append(real)

    def load(self, path: str | Path, display: str | None = None,
             root: Path | None = None) -> FileUnit:
        """Read, parse and scope one file (and, recursively, what it imports); an import
        (``root``: the folder its check found it in) is opened from that folder following no
        link, so that what was checked is what is read."""
        path = Path(path)
        key = str(path.resolve())
        if key in self.files:
            return self.files[key]
        sf = read_source(path, self.sources, self.diags, display or str(path), root)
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
        root = max((f for f in self._allowed(imp) if _inside(target, [f])),
                   key=lambda f: len(f.parts), default=None)
        other = self.load(target, shown, root)
        if other.failed:
            self.diags.error("M0207", f"`{imp.path}` has errors", imp.path_span,
                             "imported here", help="fix the errors reported in that file")
            return
        assert other.sf is not None  # a file that loaded without errors was read
        for d in other.scope.names.values():
            if d.kind in ("param", "mechanism") and d.ident.span.file == other.sf.id:
                self.define(unit.scope, d.kind, d.ident, d.node, scope=d.scope,
                             via=imp)

    def _allowed(self, imp: ast.Import) -> list[Path]:
        """The folders (links resolved) an import may read from."""
        return [stdlib_folder()] if imp.path.startswith("std/") else self.roots

    def _import_path(self, unit: FileUnit, imp: ast.Import) -> tuple[Path | None, str]:
        """The file an import names, links resolved, or None after its diagnostic. Whether it
        may be read is decided on its path alone: nothing outside the roots is opened, probed
        or listed."""
        raw = imp.path
        std = raw.startswith("std/")
        assert unit.sf is not None  # only a file that was read has imports
        if std:
            base = stdlib_folder()
            allowed = [base]
            target = base / raw[4:]
            shown = raw
        else:
            here = unit.path.parent if unit.path is not None else Path(".")
            allowed = self.roots
            target = here / raw
            shown = os.path.normpath(os.path.join(os.path.dirname(unit.sf.path), raw))
        try:
            real = target.resolve()
        except (OSError, RuntimeError):  # a loop of links
            real = None
        if real is None or not _inside(real, allowed):
            lexical = Path(os.path.normpath(os.path.abspath(target)))
            if std:
                why = "it leaves the standard library"
            elif _inside(lexical, allowed):
                why = "it goes through a symbolic link to a place outside the folders " \
                      "imports may read"
            else:
                why = "it is outside the folders imports may read"
            self._refuse(imp, why, std)
            return None, shown
        try:
            mode = real.stat().st_mode
        except FileNotFoundError:
            self._not_found(imp, target, std)
            return None, shown
        except OSError as exc:
            self.diags.error("M0004", f"cannot read `{raw}`: {exc.strerror or exc}",
                             imp.path_span, "cannot be read",
                             help="check the path and the permissions of its folders")
            return None, shown
        kind = file_kind(mode)
        if kind is not None:
            self.diags.error("M0008", f"cannot import `{raw}`: it is {kind}, not a file",
                             imp.path_span, f"{kind}",
                             help="an import names one `.mech` file"
                                  + (": import the files in the folder one by one"
                                     if kind == "a folder" else ""))
            return None, shown
        if not (raw.endswith(".mech") and real.suffix == ".mech"):
            self._refuse(imp, "it is not a `.mech` file" if not raw.endswith(".mech")
                         else "it is a link to a file that is not a `.mech` file", std)
            return None, shown
        return real, shown

    def _refuse(self, imp: ast.Import, why: str, std: bool) -> None:
        """M0007: the import is not followed, and nothing of its file is read or shown."""
        if std:
            note = "`std/...` names a file of the bundled standard library, and only that"
            helptext = "write the path of a library file, such as `std/fourbar.mech` " \
                       "(see docs/stdlib.md)"
        else:
            where = ", ".join(f"`{r}`" for r in self.roots)
            note = f"imports may read `.mech` files below {where}, and `std/...`" if where \
                else "imports may read only `std/...` here (no folder was given as a root)"
            helptext = "import a `.mech` file inside the project; to allow another folder, " \
                       "pass `--root DIR` or add it to MECHC_PATH (from Python: `root=`)"
        self.diags.error("M0007", f"import `{imp.path}` is refused: {why}", imp.path_span,
                         "refused: not read", notes=(note,), help=helptext)

    def _not_found(self, imp: ast.Import, target: Path, std: bool) -> None:
        raw = imp.path
        folder = target.parent
        guess = None
        try:  # (the folder, links resolved, is inside a root: `_import_path` checked)
            listed = target.resolve().parent
            if listed.is_dir():
                names = [p.name for p in listed.iterdir() if p.suffix == ".mech"]
                guess = closest(target.name, names)
        except OSError:
            pass
        where = "the standard library" if std else f"`{folder}`"
        if guess:
            helptext = f"did you mean `{Path(raw).parent / guess}`?"
        elif std:
            helptext = "`std/...` names the bundled standard library; see docs/stdlib.md"
        else:
            helptext = "paths are relative to the importing file"
        self.diags.error("M0205", f"cannot find `{raw}`", imp.path_span,
                         f"no such file in {where}", help=helptext)

    def check_file_params(self, unit: FileUnit) -> None:
        """Evaluate every file-level param once (in mm), so errors in unused ones are seen."""
        if unit.module is None:
            return
        for p in unit.module.params:
            d = unit.scope.names.get(p.name.name)
            if d is not None and d.node is p:
                with contextlib.suppress(EvalFail):
                    self.value_of(d, "mm", None)

