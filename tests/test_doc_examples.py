"""Every `>>>` example in docs/*.md runs and prints what the page shows.

Each page is one doctest session (its examples in order, sharing names), run in a temporary
folder that looks like the repository's root (a link to each of its top-level entries), so that
relative paths such as ``examples/fourbar.mech`` work and files the examples write
(``r.save("fourbar.npz")``) land in the temporary folder, not in the repository. A page may
define files its examples read: a fenced ```mech block whose first line is ``# file: NAME``
is written to NAME in that folder before the page runs (docs/api.md's ``family.mech``).

Only lines inside fenced blocks count (the text around them is blanked, keeping the line
numbers, so a failure points at the page's own line); a `>>>` outside a fence fails the test,
since it would be an example that nothing runs.
"""

from __future__ import annotations

import doctest
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = sorted((ROOT / "docs").glob("*.md"))
FENCE = re.compile(r"^\s*(```+|~~~+)")


def _fenced(text: str) -> tuple[str, list[int], dict[str, str]]:
    """The page with every line outside a fence blanked; the lines of `>>>` outside fences;
    the files its `# file: NAME` blocks define."""
    out, stray, files = [], [], {}
    inside, block, name = None, [], None
    for n, line in enumerate(text.splitlines(), 1):
        m = FENCE.match(line)
        if inside is None and m:
            inside, block, name = m.group(1), [], None
            out.append("")
            continue
        if inside is not None and m and line.strip().startswith(inside):
            if name is not None:
                files[name] = "\n".join(block) + "\n"
            inside = None
            out.append("")
            continue
        if inside is None:
            if line.lstrip().startswith(">>>"):
                stray.append(n)
            out.append("")
            continue
        if not block and name is None:
            head = re.match(r"#\s*file:\s*(\S+)\s*$", line.strip())
            if head:
                name = head.group(1)
        block.append(line)
        out.append(line)
    return "\n".join(out) + "\n", stray, files


def _stage(tmp_path: Path, files: dict[str, str]) -> None:
    for entry in ROOT.iterdir():
        if entry.name.startswith(".") and entry.name not in (".ci",):
            continue
        (tmp_path / entry.name).symlink_to(entry, target_is_directory=entry.is_dir())
    for name, text in files.items():
        target = tmp_path / name
        assert target.resolve().is_relative_to(tmp_path), f"# file: {name} leaves the folder"
        if target.is_symlink():
            target.unlink()
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(text, encoding="utf-8")


@pytest.mark.parametrize("page", PAGES, ids=[p.name for p in PAGES])
def test_every_example_on_the_page_runs_as_shown(page, tmp_path, monkeypatch):
    text, stray, files = _fenced(page.read_text(encoding="utf-8"))
    rel = page.relative_to(ROOT).as_posix()
    assert not stray, f"{rel}: `>>>` outside a fenced block at lines {stray}"
    test = doctest.DocTestParser().get_doctest(text, {"__name__": "__doc__"}, page.name, rel, 0)
    if not test.examples:
        pytest.skip(f"{rel} has no >>> examples")
    if any("to_xarray(" in e.source for e in test.examples):
        pytest.importorskip("xarray", reason=f"{rel} shows to_xarray (the `xarray` extra)")
    _stage(tmp_path, files)
    monkeypatch.chdir(tmp_path)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    out: list[str] = []
    runner.run(test, out=out.append)
    got = runner.summarize(verbose=False)
    assert got.failed == 0, "".join(out)


def test_the_api_page_is_run():
    text, _, files = _fenced((ROOT / "docs" / "api.md").read_text(encoding="utf-8"))
    assert "family.mech" in files
    assert len(doctest.DocTestParser().get_examples(text)) > 30
