"""The shape of the package, read from its sources: no import circle, one-way layers, rooms of
a size one can hold in one's head, a docstring naming what each module owns, and every
declared dependency used.

Imports are read with `ast` from every module of the installed package (the folders that
pyproject.toml's `package-dir` maps into `mechc`), counting every import: at the top of a
module, inside a function (a lazy import is still a dependency) and under `TYPE_CHECKING`.
"""

from __future__ import annotations

import ast
import itertools
import re
import tomllib
from functools import cache
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
MAX_LINES = 700


@cache
def _config() -> dict:
    return tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))


@cache
def modules() -> dict[str, Path]:
    """Every module of the package: dotted name → source file."""
    package_dir: dict[str, str] = _config()["tool"]["setuptools"]["package-dir"]
    found: dict[str, Path] = {}
    for package, folder in package_dir.items():
        root = REPO / folder
        for f in sorted(root.rglob("*.py")):
            rel = f.relative_to(root).with_suffix("")
            if any(part.startswith(".") or part == "__pycache__" for part in rel.parts):
                continue
            parts = [package, *rel.parts]
            if parts[-1] == "__init__":
                parts.pop()
            name = ".".join(parts)
            # a sub-folder mapped as a package of its own is found from its own entry
            found.setdefault(name, f)
    return found


def _imported_names(name: str, path: Path) -> set[str]:
    """Every `mechc…` module or name that module `name` imports, resolved to absolute names."""
    is_package = path.name == "__init__.py"
    base = name.split(".") if is_package else name.split(".")[:-1]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                prefix = base[: len(base) - node.level + 1]
                target = ".".join(prefix + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for alias in node.names:
                out.add(f"{target}.{alias.name}")
            out.add(target)
        elif isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
    return out


@cache
def import_graph() -> dict[str, set[str]]:
    """module → the package's modules it imports (a `from pkg import name` counts as an
    import of `pkg.name` when that is a module, and of `pkg` otherwise)."""
    mods = modules()
    graph: dict[str, set[str]] = {}
    for name, path in mods.items():
        deps: set[str] = set()
        for imported in _imported_names(name, path):
            if imported in mods:
                deps.add(imported)
            elif imported.rpartition(".")[0] in mods:
                deps.add(imported.rpartition(".")[0])
        deps.discard(name)
        graph[name] = deps
    return graph


def strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's algorithm without recursion: the components with more than one module."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    counter = itertools.count()
    cycles = []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = next(counter)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            for w in children:
                if w not in index:
                    index[w] = low[w] = next(counter)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        cycles.append(sorted(comp))
    return cycles


def test_the_walker_sees_the_whole_package():
    mods = modules()
    for expected in ("mechc", "mechc.compiler.parse", "mechc.compiler.plan",
                     "mechc.runtime.execute", "mechc.runtime.result", "mechc.cli"):
        assert expected in mods
    assert "mechc.compiler.parse" in import_graph()["mechc.compiler.driver"] or any(
        "mechc.compiler.parse" in import_graph()[m] for m in mods)


def test_the_cycle_finder_finds_a_cycle():
    assert strongly_connected({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [
        ["a", "b", "c"]]
    assert strongly_connected({"a": {"b"}, "b": set()}) == []


def test_no_import_circle():
    assert strongly_connected(import_graph()) == []


def _layer(module: str) -> str:
    for layer in ("grammar", "compiler", "runtime", "stdlib"):
        if module == f"mechc.{layer}" or module.startswith(f"mechc.{layer}."):
            return layer
    if (module == "mechc.cli" or module.startswith("mechc.cli.")
            or module in ("mechc.__main__", "mechc._entry")):  # (the entry points: above the CLI)
        return "cli"
    return "api"  # mechc's own modules between the runtime and the CLI


# what each layer may import from the package
_ALLOWED = {
    "grammar": {"grammar"},
    "stdlib": {"stdlib"},
    "compiler": {"grammar", "compiler", "stdlib"},
    "runtime": {"runtime", "compiler"},
    "api": {"grammar", "compiler", "runtime", "stdlib", "api"},
    "cli": {"grammar", "compiler", "runtime", "stdlib", "api", "cli"},
}

# the compiler's plain-data modules, the only ones the runtime may import: it never sees the
# AST, the resolver or the parser
RUNTIME_MAY_IMPORT = {"mechc.compiler.steps", "mechc.compiler.law"}


@pytest.mark.parametrize("module", sorted(modules()))
def test_imports_flow_one_way(module):
    layer = _layer(module)
    for dep in sorted(import_graph()[module]):
        if dep == "mechc":  # the package itself (its lazy public names) is not a layer
            continue
        assert _layer(dep) in _ALLOWED[layer], f"{module} ({layer}) imports {dep}"
        if layer == "runtime" and _layer(dep) == "compiler":
            assert dep in RUNTIME_MAY_IMPORT, f"the runtime imports {dep}"


def test_nothing_imports_the_cli_and_no_command_imports_another():
    graph = import_graph()
    commands = {m for m in graph if m.startswith("mechc.cli.") and m != "mechc.cli.common"}
    for module, deps in graph.items():
        if _layer(module) != "cli":
            assert not any(_layer(d) == "cli" for d in deps), f"{module} imports the CLI"
        if module in commands:
            assert not deps & commands, f"{module} imports {sorted(deps & commands)}"


@pytest.mark.parametrize("module", sorted(modules()))
def test_each_module_is_small_and_says_what_it_owns(module):
    path = modules()[module]
    text = path.read_text(encoding="utf-8")
    lines = text.count("\n")
    assert lines <= MAX_LINES, f"{path.relative_to(REPO)} has {lines} lines"
    doc = ast.get_docstring(ast.parse(text))
    if path.name == "__main__.py":
        return
    assert doc and len(doc.split()) >= 5, f"{path.relative_to(REPO)} has no docstring"


def _top_level_imports() -> set[str]:
    names: set[str] = set()
    for path in modules().values():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and not node.level and node.module:
                names.add(node.module.split(".")[0])
            elif isinstance(node, ast.Import):
                names.update(alias.name.split(".")[0] for alias in node.names)
    return names


#: distribution name → the import name, where they differ
_IMPORT_NAME = {"pillow": "PIL", "pyyaml": "yaml"}


def _declared() -> dict[str, str]:
    """import name → the distribution declared in [project] dependencies"""
    out = {}
    for requirement in _config()["project"]["dependencies"]:
        distribution = re.split(r"[<>=!~\[; ]", requirement, maxsplit=1)[0].lower()
        out[_IMPORT_NAME.get(distribution, distribution.replace("-", "_"))] = distribution
    return out


def test_every_runtime_dependency_is_imported_by_the_package():
    imported = _top_level_imports()
    for module, distribution in _declared().items():
        assert module in imported, f"{distribution} is declared but never imported"


def test_every_third_party_import_of_the_package_is_declared():
    """A dependency is declared where the installed package imports it, even when another
    dependency happens to bring it along."""
    import sys

    third_party = {m for m in _top_level_imports()
                   if m not in sys.stdlib_module_names and m != "mechc" and m != "__future__"}
    # an optional feature's import (Result.to_xarray) is declared by an extra of its own (not
    # `test` or `bench`, which only the tests and benchmarks use) and fails with a message
    # saying how to install it
    extras = {re.split(r"[<>=!~\[; ]", r, maxsplit=1)[0].lower()
              for name, reqs in _config()["project"]["optional-dependencies"].items()
              if name not in ("test", "bench") for r in reqs}
    undeclared = third_party - set(_declared()) - extras
    assert not undeclared, f"imported but not declared in pyproject.toml: {sorted(undeclared)}"


def test_the_source_tree_has_the_package_shape_for_static_tools():
    """mechc/<folder> links to each top-level folder that package-dir maps into mechc, so
    editors and type checkers resolve `mechc.compiler…` without knowing setuptools' mapping."""
    package_dir: dict[str, str] = _config()["tool"]["setuptools"]["package-dir"]
    for package, folder in package_dir.items():
        if package == "mechc":
            continue
        link = REPO / "mechc" / package.removeprefix("mechc.")
        assert link.is_symlink(), f"{link.relative_to(REPO)} is not a link"
        assert link.resolve() == (REPO / folder).resolve()


def test_no_source_file_outside_the_tests_is_over_the_limit():
    """The same limit for the scripts beside the package (bench/, docs/, .ci/)."""
    for folder in ("bench", "docs", ".ci"):
        for path in sorted((REPO / folder).rglob("*.py")):
            lines = path.read_text(encoding="utf-8").count("\n")
            assert lines <= MAX_LINES, f"{path.relative_to(REPO)} has {lines} lines"
