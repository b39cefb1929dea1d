"""The CLI's output on every example, byte for byte, against golden files.

For each example (the project's `examples/`, the spec's examples and its `bad/` ones when
`../shared` is there) this runs `check` (plain, `--format json`, `--emit graph`),
`fmt --check`, `plan`, `plan --format json` and `run` in-process from the example's own folder, so
that paths print as the bare file name. It compares what they print (and, for `run`, a
digest of every array written) with `tests/golden/cli/<set>/<name>.txt`. The lines that
differ from run to run, `run`'s elapsed and write times, are masked.

These files pin the CLI's behaviour across refactors: a change in output is either a bug or
a deliberate change, whose golden files are regenerated with

    python3 tests/test_cli_golden.py --update

and reviewed in the diff.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import os
import re
import sys
import tempfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
GOLDEN = REPO / "tests" / "golden" / "cli"
SPEC = REPO.parent / "shared" / "spec" / "examples"

SETS = {
    "examples": REPO / "examples",
    "spec": SPEC,
    "spec-bad": SPEC / "bad",
}

COMMANDS = (
    ("check", ["check", "{file}"]),
    ("check --format json", ["check", "--format", "json", "{file}"]),
    ("check --emit graph", ["check", "--emit", "graph", "{file}"]),
    ("fmt --check", ["fmt", "--check", "{file}"]),
    ("plan", ["plan", "{file}"]),
    ("plan --format json", ["plan", "--format", "json", "{file}"]),
    ("run", ["run", "{file}", "-o", "{out}"]),
)

_TIME = re.compile(r"^(\s*(?:time|write)\s+).*$", re.MULTILINE)


def _digest(path: Path) -> str:
    """Every array of a result file, as name, dtype, shape and a hash of its bytes."""
    import numpy as np

    lines = []
    with np.load(path, allow_pickle=False) as data:
        for name in sorted(data.files):
            a = data[name]
            h = hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()[:16]
            lines.append(f"  {name} {a.dtype} {a.shape} {h}")
    return "\n".join(lines)


def _invoke(argv: list[str]) -> tuple[int, str, str]:
    from mechc.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse
            code = exc.code if isinstance(exc.code, int) else 2
    return code, out.getvalue(), err.getvalue()


def render(file: Path) -> str:
    """The golden text of one example: every command's exit code, stdout and stderr."""
    parts = []
    old = os.getcwd()
    with tempfile.TemporaryDirectory() as tmp:
        os.chdir(file.parent)
        try:
            for title, template in COMMANDS:
                out_file = Path(tmp) / "out.npz"
                argv = [a.format(file=file.name, out=out_file) for a in template]
                code, out, err = _invoke(argv)
                out = out.replace(str(out_file), "OUT.npz")
                err = err.replace(str(out_file), "OUT.npz")
                out = _TIME.sub(r"\1<elapsed>", out)
                # the table pads to the temporary path's length; trailing spaces carry nothing
                out = re.sub(r"[ \t]+$", "", out, flags=re.MULTILINE)
                parts.append(f"=== mechc {title} (exit {code})\n--- stdout\n{out}--- stderr\n{err}")
                if title == "run" and out_file.exists():
                    parts.append(f"--- arrays\n{_digest(out_file)}\n")
        finally:
            os.chdir(old)
    return "".join(parts)


def _cases():
    for set_name, folder in SETS.items():
        if folder.is_dir():
            for f in sorted(folder.glob("*.mech")):
                yield pytest.param(set_name, f, id=f"{set_name}/{f.stem}")


@pytest.fixture(autouse=True)
def _plain_terminal(monkeypatch):
    monkeypatch.setenv("COLUMNS", "100")
    monkeypatch.setenv("NO_COLOR", "1")
    monkeypatch.delenv("FORCE_COLOR", raising=False)


@pytest.mark.parametrize(("set_name", "file"), list(_cases()))
def test_cli_output_unchanged(set_name: str, file: Path) -> None:
    golden = GOLDEN / set_name / f"{file.stem}.txt"
    if not golden.exists():
        pytest.fail(f"no golden file {golden.relative_to(REPO)}; run "
                    "`python3 tests/test_cli_golden.py --update` and review it")
    assert render(file) == golden.read_text(encoding="utf-8")


def _update() -> None:
    os.environ["COLUMNS"] = "100"
    os.environ["NO_COLOR"] = "1"
    os.environ.pop("FORCE_COLOR", None)
    for set_name, folder in SETS.items():
        if not folder.is_dir():
            print(f"skipping {set_name}: {folder} is not there", file=sys.stderr)
            continue
        target = GOLDEN / set_name
        target.mkdir(parents=True, exist_ok=True)
        for f in sorted(folder.glob("*.mech")):
            (target / f"{f.stem}.txt").write_text(render(f), encoding="utf-8")
            print(f"wrote {(target / f'{f.stem}.txt').relative_to(REPO)}")


if __name__ == "__main__":
    if sys.argv[1:] != ["--update"]:
        sys.exit("usage: python3 tests/test_cli_golden.py --update")
    _update()
