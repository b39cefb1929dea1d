"""The README tells the truth: every ``$ mechc ...`` session in it is run and its output compared.

Each fenced block whose first line starts with ``$ `` is a shell session: the command after the
``$`` runs (as ``python -m mechc``) in a scratch folder that sees the repository's
`examples/`, `stdlib/` and `tests/`, and what it prints must be the rest of the block, up to
the parts that change from run to run (times and rates, normalised on both sides). A
``python`` block whose ``print(...)`` line ends in a comment is run in the same folder after
the sessions before it, and must print that comment.
The paths the README names are inside the repository, so a fresh clone can follow it.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"

_FENCE = re.compile(r"^```([a-z]*)\n(.*?)^```", re.S | re.M)
# what differs between two runs of the same command: durations and rates
_VOLATILE = [
    (re.compile(r"\d[\d,.]*\s?(?:k |M )?samples/s"), "<RATE>"),
    (re.compile(r"\d[\d,.]*\s?(?:ms|µs|s)\b"), "<TIME>"),
]


def _blocks() -> list[tuple[str, str]]:
    return [(m.group(1), m.group(2)) for m in _FENCE.finditer(README.read_text(encoding="utf-8"))]


def _sessions() -> list[tuple[int, str, str]]:
    """(index in the README, command, expected output) for each shell session."""
    out = []
    for i, (lang, body) in enumerate(_blocks()):
        if lang in ("", "console", "sh") and body.startswith("$ "):
            command, _, expected = body.partition("\n")
            assert "\n$ " not in "\n" + expected, f"one command per block: {command}"
            out.append((i, command[2:], expected))
    return out


def _normalise(text: str) -> str:
    for pattern, repl in _VOLATILE:
        text = pattern.sub(repl, text)
    return "\n".join(line.rstrip() for line in text.strip().splitlines())


@pytest.fixture(scope="module")
def scratch(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("readme")
    for name in ("examples", "stdlib", "tests"):
        (folder / name).symlink_to(REPO / name)
    (folder / "docs" / "img").mkdir(parents=True)
    return folder


def _env() -> dict[str, str]:
    env = dict(os.environ, COLUMNS="100", NO_COLOR="1", PYTHONPATH=str(REPO),
               PYTHONUNBUFFERED="1")
    env.pop("FORCE_COLOR", None)
    return env


def test_the_readme_has_sessions() -> None:
    assert len(_sessions()) >= 4


def test_paths_are_inside_the_repository() -> None:
    text = README.read_text(encoding="utf-8")
    assert "../shared" not in text, "the README must not need files outside the repository"
    for _, command, _ in _sessions():
        for word in shlex.split(command)[1:]:
            if word.endswith(".mech"):
                assert (REPO / word).is_file(), f"README names {word}, which is not in the repo"


@pytest.mark.parametrize(("index", "command", "expected"), _sessions(),
                         ids=[c for _, c, _ in _sessions()])
def test_session_prints_what_the_readme_says(scratch: Path, index: int, command: str,
                                             expected: str) -> None:
    words = shlex.split(command)
    assert words[0] == "mechc"
    # one stream, unbuffered: the order a terminal shows (diagnostics, then the summary)
    done = subprocess.run([sys.executable, "-m", "mechc", *words[1:]], cwd=scratch, env=_env(),
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          timeout=300)
    printed = done.stdout
    assert _normalise(printed) == _normalise(expected), printed


def test_python_blocks_print_their_comments(scratch: Path) -> None:
    ran = 0
    for lang, body in _blocks():
        if lang != "python":
            continue
        wanted = [m.group(1) for m in re.finditer(r"^print\(.*\)\s+#\s*(.+)$", body, re.M)]
        if not wanted:
            continue
        if "fourbar.npz" in body and not (scratch / "fourbar.npz").exists():
            subprocess.run([sys.executable, "-m", "mechc", "run", "examples/fourbar.mech",
                            "-o", "fourbar.npz", "-q"], cwd=scratch, env=_env(), check=True)
        code = re.sub(r"\s+#[^\n]*$", "", body, flags=re.M)
        done = subprocess.run([sys.executable, "-c", code], cwd=scratch, env=_env(),
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        assert done.stdout.strip().splitlines() == wanted
        ran += 1
    assert ran >= 1
