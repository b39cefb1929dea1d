"""The language server's diagnostics are `mechc check`'s: for every golden diagnostic case and
every example, the analysis the server publishes (``mechc/lsp/analysis.py``, in process, with
positions in characters) holds each diagnostic that `mechc check --format json` reports in that
file, with the same code, place, message, notes and help; what it adds is only a diagnostic
of another file shown at its label in this one (a part's error at the use)."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import pytest

from mechc.cli import main
from mechc.lsp.analysis import Workspace

REPO = Path(__file__).resolve().parent.parent
CASES = sorted(p for p in (REPO / "tests" / "diagnostics").rglob("*.mech")
               if not p.read_bytes().startswith(b"# mechc:"))
EXAMPLES = sorted((REPO / "examples").glob("*.mech"))


def _check(path: Path) -> list[dict]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        main(["check", "--format", "json", str(path)])
    return json.loads(out.getvalue())["diagnostics"]


def _text(d: dict) -> str:
    text = d["message"]
    for note in d["notes"]:
        text += f"\nnote: {note}"
    if d["help"]:
        text += f"\nhelp: {d['help']}"
    return text


@pytest.mark.parametrize("path", CASES + EXAMPLES, ids=lambda p: p.relative_to(REPO).as_posix())
def test_the_server_reports_what_check_reports(path: Path):
    try:
        data = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError:
        pytest.skip("not UTF-8: an editor would not hold this buffer as text")
    ws = Workspace(encoding="utf-32")  # (columns in characters, as check's JSON counts them)
    key = ws.open(path.as_uri(), data, 1)
    fa = ws.analyse(key)
    assert not fa.crashed, fa.diagnostics
    mine = {(d.code, d.range.start.line + 1, d.range.start.character + 1,
             d.range.end.line + 1, d.range.end.character + 1, d.message)
            for d in fa.diagnostics}
    checked = _check(path)
    here = [d for d in checked if Path(d["file"]).name == path.name]
    expected = {(d["code"], d["line"], d["column"], d["end_line"], d["end_column"], _text(d))
                for d in here}
    assert expected <= mine, sorted(expected - mine)
    elsewhere = {d["code"] for d in checked if d not in here}
    extra = {m[0] for m in mine - expected}
    assert extra <= elsewhere, sorted(mine - expected)
