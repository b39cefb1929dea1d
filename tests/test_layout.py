"""Package layout rules (STYLE.md §1, DESIGN.md): one import root, imports that go one way."""

from __future__ import annotations

import ast
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
COMPILER = REPO / "compiler"


def fresh_modules(code: str, cwd: Path) -> set[str]:
    """Run `code` in a clean interpreter and return the names in its sys.modules."""
    script = code + "\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))\n"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return set(json.loads(proc.stdout.splitlines()[-1]))


def roots(modules: set[str]) -> set[str]:
    return {m.split(".")[0] for m in modules}


@pytest.fixture(scope="module")
def compiler_modules(tmp_path_factory) -> set[str]:
    return fresh_modules("import mechc.compiler", tmp_path_factory.mktemp("clean"))


def test_importing_the_compiler_does_not_import_matplotlib(compiler_modules):
    assert "matplotlib" not in roots(compiler_modules)


def test_importing_the_compiler_does_not_import_scipy(compiler_modules):
    assert "scipy" not in roots(compiler_modules)


def test_importing_the_compiler_does_not_import_runtime_or_cli(compiler_modules):
    assert "mechc.runtime" not in compiler_modules
    assert "mechc.cli" not in compiler_modules


def test_compiling_a_file_does_not_import_matplotlib(tmp_path):
    modules = fresh_modules(
        "from mechc.compiler import compile_text\n"
        "r = compile_text('mechanism m { ground O = (0, 0); joint A = (0, 20)\\n"
        "link l = [O, A]\\ndrive d rotary at O from ground to A { speed 60 rpm } }')\n"
        "assert r.ok\n"
        "r.models[0].drives[0].law([0.0, 0.5])\n", tmp_path)
    assert not roots(modules) & {"matplotlib", "scipy"}
    assert "mechc.runtime" not in modules and "mechc.cli" not in modules


def test_the_cli_imports_matplotlib_lazily(tmp_path):
    modules = fresh_modules("import mechc.cli\nmechc.cli.build_parser()", tmp_path)
    assert "matplotlib" not in roots(modules)


def _imports(path: Path) -> list[tuple[str, int]]:
    """(module, level) of every import statement in a file, including ones inside functions."""
    tree = ast.parse(path.read_text("utf-8"), str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(alias.name, 0) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            out.append((base, node.level))
            if not base:  # `from .. import runtime`
                out += [(alias.name, node.level) for alias in node.names]
    return out


COMPILER_SOURCES = sorted(COMPILER.glob("*.py"))


MATPLOTLIB_TEXT = re.compile(r"^\s*(import|from)\s+matplotlib\b|import_module\(\s*['\"]matplotlib"
                             r"|__import__\(\s*['\"]matplotlib", re.M)


@pytest.mark.parametrize("path", COMPILER_SOURCES, ids=lambda p: p.name)
def test_no_compiler_module_imports_matplotlib(path):
    for name, level in _imports(path):
        assert not (level == 0 and name.split(".")[0] == "matplotlib"), f"{path.name}: {name}"
    match = MATPLOTLIB_TEXT.search(path.read_text("utf-8"))
    assert match is None, f"{path.name}: {match.group(0)!r}"


@pytest.mark.parametrize("path", COMPILER_SOURCES, ids=lambda p: p.name)
def test_no_compiler_module_imports_runtime_or_cli(path):
    for name, level in _imports(path):
        parts = name.split(".")
        if level == 0:
            inside = parts[0] == "mechc" and len(parts) > 1 and parts[1] in ("runtime", "cli")
            assert not inside, f"{path.name}: import {name}"
            assert parts[0] not in ("runtime", "cli"), f"{path.name}: import {name}"
        elif level >= 2:  # `from ..runtime import x` or `from .. import cli`
            assert parts[0] not in ("runtime", "cli"), f"{path.name}: from {'.' * level}{name}"


def test_the_compiler_sources_were_found():
    assert COMPILER_SOURCES, COMPILER


# ---- the installed distribution ----------------------------------------------------------------

FORBIDDEN = ("compiler", "runtime", "grammar", "stdlib")


def test_installed_distribution_has_one_top_level_package(tmp_path):
    # Run outside the repository, so that its `mechc.egg-info` folder is not what is found.
    code = ("import importlib.metadata as md, json\n"
            "d = md.distribution('mechc')\n"
            "print(json.dumps({'top': d.read_text('top_level.txt'),\n"
            "                  'files': [str(f) for f in (d.files or ())],\n"
            "                  'at': str(getattr(d, '_path', ''))}))\n")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=tmp_path, env=env, timeout=60)
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)
    if info["top"] is not None:
        assert set(info["top"].split()) == {"mechc"}, info["top"]
    for f in info["files"]:
        first = Path(f).parts[0]
        assert first not in FORBIDDEN, f"installed top-level {first!r}: {f} ({info['at']})"


@pytest.mark.parametrize("name", FORBIDDEN)
def test_no_top_level_package_outside_the_repo(name, tmp_path):
    # from a folder that is not the repository, the card's folder names are not importable
    code = ("import importlib.util, sys\n"
            f"spec = importlib.util.find_spec({name!r})\n"
            "origin = getattr(spec, 'origin', None) or str(getattr(spec, "
            "'submodule_search_locations', ''))\n"
            "print('ABSENT' if spec is None else 'FOUND ' + origin)\n")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=tmp_path, env=env, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "ABSENT", proc.stdout


def test_mechc_subpackages_map_the_card_folders(tmp_path):
    code = ("import json, mechc.compiler, mechc.grammar, mechc.runtime, mechc.stdlib\n"
            "from pathlib import Path\n"
            "print(json.dumps({m.__name__: str(Path(m.__file__).parent) for m in "
            "(mechc.compiler, mechc.grammar, mechc.runtime, mechc.stdlib)}))\n")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=tmp_path, env=env, timeout=60)
    assert proc.returncode == 0, proc.stderr
    where = json.loads(proc.stdout)
    assert Path(where["mechc.compiler"]).name == "compiler"
    assert Path(where["mechc.grammar"]).name == "grammar"
    assert Path(where["mechc.runtime"]).name == "runtime"
    assert Path(where["mechc.stdlib"]).name == "stdlib"


def test_grammar_and_stdlib_are_package_data():
    from importlib import resources

    assert resources.files("mechc.grammar").joinpath("mech.lark").is_file()
    assert resources.files("mechc.stdlib").joinpath("fourbar.mech").is_file()


def test_the_runtime_runs_a_plan_from_json_without_the_parser(tmp_path):
    """The runtime sees only plain data: a plan read from JSON runs without Lark (or the AST)."""
    import subprocess
    import sys as _sys

    from mechc.compiler import compile_file
    from mechc.compiler.plan import compile_plan

    root = Path(__file__).resolve().parents[1]
    plan = compile_plan(compile_file(root / "examples" / "jansen_leg.mech").models[0])
    path = tmp_path / "plan.json"
    path.write_text(plan.to_json())
    code = f"""
import sys
import numpy as np
from mechc.compiler.steps import Plan
from mechc.runtime.execute import run_plan
out = run_plan(Plan.from_json(open({str(path)!r}).read()), np.linspace(0, 1, 50))
assert out.valid.all()
bad = [m for m in sys.modules if m == "lark" or m.startswith("lark.")
       or m in ("mechc.compiler.parse", "mechc.compiler.ast", "mechc.compiler.resolve")]
assert not bad, bad
print("ok")
"""
    r = subprocess.run([_sys.executable, "-c", code], capture_output=True, text=True,
                       cwd=tmp_path)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr


# ---- cold start: the caches of generated code (mechc/_dataclass_cache.py) -------------------

_DIGEST = """
import dataclasses, hashlib, inspect, json
import mechc
from mechc import _dataclass_cache
_dataclass_cache.install()  # (what mechc.cli does first)
import mechc.compiler.ast, mechc.compiler.model, mechc.compiler.steps, mechc.runtime.result
h, n = hashlib.sha256(), 0
for mod in (mechc.compiler.ast, mechc.compiler.model, mechc.compiler.steps,
            mechc.runtime.result):
    for name, cls in sorted(vars(mod).items()):
        if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)
                and cls.__module__ == mod.__name__):
            continue
        for m in ("__init__", "__repr__", "__eq__", "__hash__", "__setattr__", "__delattr__"):
            f = cls.__dict__.get(m)
            c = getattr(f, "__code__", None)
            h.update(repr((name, m, c and (c.co_code, c.co_consts, c.co_names, c.co_varnames,
                           c.co_freevars, c.co_filename, c.co_flags), f and (
                           getattr(f, "__qualname__", None), getattr(f, "__annotations__", None),
                           str(inspect.signature(f)) if c else None))).encode())
            n += c is not None
        h.update(repr((name, cls.__doc__, getattr(cls, "__match_args__", None))).encode())

@dataclasses.dataclass(frozen=True)
class Mine:  # a class of the user's: the builtin exec, untouched
    x: int
mine = Mine.__init__.__annotations__
print(json.dumps({"n": n, "digest": h.hexdigest(), "table": len(_dataclass_cache._table or {}),
                  "mine": repr(mine), "exec": dataclasses.exec is _dataclass_cache._exec}))
"""


def _digest(tmp_path: Path, **env_extra: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "MECHC_NO_CACHE")}
    env["XDG_CACHE_HOME"] = str(tmp_path / "cache")
    env.update(env_extra)
    proc = subprocess.run([sys.executable, "-c", _DIGEST], capture_output=True, text=True,
                          cwd=tmp_path, env=env, timeout=120)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    return json.loads(proc.stdout)


def test_cached_dataclass_code_makes_the_same_classes(tmp_path):
    filled = _digest(tmp_path)
    tables = list((tmp_path / "cache" / "mechc").glob("dataclasses-*.marshal"))
    assert len(tables) == 1
    used = _digest(tmp_path)
    off = _digest(tmp_path, MECHC_NO_CACHE="1")
    assert filled["n"] > 100 and filled["exec"]
    assert filled["digest"] == used["digest"] == off["digest"]
    assert used["mine"] == off["mine"] == "{'x': <class 'int'>, 'return': None}"
    assert list((tmp_path / "cache" / "mechc").glob("dataclasses-*.marshal")) == tables


def test_a_library_import_leaves_the_dataclasses_module_alone(tmp_path):
    code = ("import dataclasses, mechc, mechc.api, mechc.compiler.ast; "
            "print('exec' in vars(dataclasses))")
    env = {k: v for k, v in os.environ.items() if k != "MECHC_NO_CACHE"}
    env["XDG_CACHE_HOME"] = str(tmp_path / "cache")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=tmp_path, env=env, timeout=120)
    assert proc.stdout.strip() == "False", proc.stderr


@pytest.mark.parametrize("content", [b"", b"garbage", None])
def test_a_damaged_dataclass_table_is_rebuilt(tmp_path, content):
    good = _digest(tmp_path)
    (table,) = (tmp_path / "cache" / "mechc").glob("dataclasses-*.marshal")
    if content is None:  # a well-formed table whose entries are not code
        import marshal
        import zlib

        data = marshal.loads(table.read_bytes()[4:])  # (after the CRC-32 of the rest)
        payload = marshal.dumps(dict.fromkeys(data, 5))
        content = zlib.crc32(payload).to_bytes(4, "big") + payload
    table.write_bytes(content)
    again = _digest(tmp_path)
    assert again["digest"] == good["digest"]
    assert table.stat().st_size > 1000  # written back whole


def test_an_unwritable_cache_folder_costs_nothing_but_time(tmp_path):
    (tmp_path / "cache").write_text("a file where the cache folder would go")
    good = _digest(tmp_path)
    assert good["n"] > 100
    assert (tmp_path / "cache").read_text().startswith("a file")


def test_the_lexer_names_its_temporaries_without_secrets(tmp_path):
    modules = fresh_modules("import mechc.compiler.lexer", tmp_path)
    assert "secrets" not in modules  # (files.py names temporaries without it)


def test_the_cli_imports_difflib_only_for_a_diff(tmp_path):
    modules = fresh_modules("import mechc.cli", tmp_path)
    assert "difflib" not in modules  # (`fmt --diff` imports it; with heapq, 2-4 ms)


def test_the_command_imports_neither_lark_nor_regex():
    """The parser is the generated stand-alone module (compiler/generated_parser.py): `mechc
    check` imports no Lark, and so no `regex` either (Lark imported it whenever installed)."""
    code = ("import runpy, sys\n"
            "sys.argv = ['mechc', 'check', sys.argv[1]]\n"
            "try:\n"
            "    runpy.run_module('mechc', run_name='__main__')\n"
            "except SystemExit as exc:\n"
            "    assert not exc.code, exc.code\n"
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('lark', 'regex'))\n"
            "print(bad)\n")
    env = {**os.environ, "MECHC_FULL_EXIT": "1"}
    proc = subprocess.run([sys.executable, "-c", code, str(REPO / "examples" / "fourbar.mech")],
                          capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[-1] == "[]"
