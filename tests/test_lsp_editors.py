"""The editor support in editors/: the VS Code extension's manifest names files that exist, its
TextMate grammar is what editors/vscode/gen_grammar.py writes from the compiler's word lists
(so no keyword is forgotten), and the grammar's patterns highlight what they should."""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

from mechc.compiler.lexer import RESERVED, SOFT_KEYWORDS, UNIT_NAMES

REPO = Path(__file__).resolve().parent.parent
VSCODE = REPO / "editors" / "vscode"


def _generator():
    spec = importlib.util.spec_from_file_location("mechc_gen_grammar",
                                                  VSCODE / "gen_grammar.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_grammar_is_generated_from_the_word_lists():
    committed = (VSCODE / "syntaxes" / "mech.tmLanguage.json").read_text("utf-8")
    assert committed == _generator().text(), \
        "run `python3 editors/vscode/gen_grammar.py` and commit the grammar"


def test_the_manifest_names_files_that_exist():
    manifest = json.loads((VSCODE / "package.json").read_text("utf-8"))
    assert (VSCODE / manifest["main"]).is_file()
    [lang] = manifest["contributes"]["languages"]
    assert lang["id"] == "mech" and lang["extensions"] == [".mech"]
    json.loads((VSCODE / lang["configuration"]).read_text("utf-8"))
    [grammar] = manifest["contributes"]["grammars"]
    assert (VSCODE / grammar["path"]).is_file() and grammar["scopeName"] == "source.mech"
    assert "vscode-languageclient" in manifest["dependencies"]
    assert manifest["contributes"]["configuration"]["properties"]["mechc.command"][
        "default"] == ["mechc", "lsp"]
    assert "mechc" in (VSCODE / "extension.js").read_text("utf-8")


def _pattern(name: str) -> re.Pattern:
    grammar = json.loads((VSCODE / "syntaxes" / "mech.tmLanguage.json").read_text("utf-8"))
    return re.compile(grammar["repository"][name]["match"])


def test_every_word_is_highlighted():
    reserved, soft, number = _pattern("reserved"), _pattern("soft"), _pattern("number")
    for w in RESERVED:
        assert reserved.fullmatch(w), w
    for w in SOFT_KEYWORDS:
        assert soft.fullmatch(w), w
    for u in UNIT_NAMES:
        m = number.fullmatch(f"12.5 {u}")
        assert m and m.group(1) == u, u
    assert not reserved.search("joints") and not soft.search("leftover")
    m = _pattern("declaration").match("link left = [A, P]")
    assert m and m.group(2) == "left"  # a soft keyword declared as a name is a name
