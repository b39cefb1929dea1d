"""Every example in docs/language.md is checked as the page says: a complete file that
`mechc check` accepts, or, where a comment in it says `error[MNNNN]` / `warning[MNNNN]`, one that
reports that code. Examples whose first line is `# file: PATH` are written to PATH (relative to
one folder for the whole page) so that the examples importing them find them."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from mechc.cli import main

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "language.md"
BLOCK = re.compile(r"```mech\n(.*?)```", re.S)
FILE = re.compile(r"#\s*file:\s*(\S+)")
CODE = re.compile(r"(error|warning)\[(M\d{4})\]")


def _blocks() -> list[tuple[int, str]]:
    text = PAGE.read_text(encoding="utf-8")
    return [(text[:m.start()].count("\n") + 1, m.group(1)) for m in BLOCK.finditer(text)]


BLOCKS = _blocks()


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("language_doc")
    for _line, body in BLOCKS:
        m = FILE.match(body)
        if m:
            path = d / m.group(1)
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(body, encoding="utf-8")
    return d


def test_the_page_has_examples():
    assert len(BLOCKS) > 30


@pytest.mark.parametrize("line,body", BLOCKS, ids=[f"line{n}" for n, _ in BLOCKS])
def test_example(line, body, folder, capsys):
    m = FILE.match(body)
    path = folder / (m.group(1) if m else f"example_{line}.mech")
    if not m:
        path.write_text(body, encoding="utf-8")
    rc = main(["check", "--format", "json", str(path)])  # what `mechc check` reports
    report = json.loads(capsys.readouterr().out)
    got = {(d["severity"], d["code"]) for d in report["diagnostics"]}
    expected = {(kind, code) for kind, code in CODE.findall(body)}
    missing = expected - got
    assert not missing, f"docs/language.md:{line}: expected {sorted(missing)}, got {got}"
    if not any(kind == "error" for kind, _ in expected):
        errs = [d for d in report["diagnostics"] if d["severity"] == "error"]
        assert rc == 0 and not errs, f"docs/language.md:{line}: {errs}"
