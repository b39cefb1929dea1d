"""What a hostile user found in the command line and its caches (issue 13's follow-ups): a
damaged cache file that still loads, a standard output that is full or closed. Each test
failed before its fix."""

from __future__ import annotations

import os
import subprocess
import sys
from importlib import resources
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FOURBAR = ROOT / "examples" / "fourbar.mech"


# ---- a damaged cache never changes behaviour ------------------------------------------------


def _parser(monkeypatch, cache: Path):
    from mechc.compiler.lexer import PostLexer
    from mechc.compiler.parser_cache import cached_lark

    monkeypatch.setenv("XDG_CACHE_HOME", str(cache))
    monkeypatch.delenv("MECHC_NO_CACHE", raising=False)
    grammar = resources.files("mechc.grammar").joinpath("mech.lark").read_text("utf-8")
    return cached_lark(grammar, propagate_positions=True, postlex=PostLexer(),
                       maybe_placeholders=True)


def test_a_parser_cache_with_flipped_bits_is_not_used(tmp_path, monkeypatch):
    text = FOURBAR.read_text("utf-8")
    want = _parser(monkeypatch, tmp_path).parse(text)  # (builds and writes the cache)
    (path,) = (tmp_path / "mechc").glob("parser-*")
    good = path.read_bytes()
    step = max(1, len(good) // 300)
    for i in range(16, len(good), step):  # one bit flipped at a time, all through the file
        damaged = bytearray(good)
        damaged[i] ^= 1 << (i % 8)
        path.write_bytes(damaged)
        try:
            got = _parser(monkeypatch, tmp_path).parse(text)
        except Exception as exc:  # pragma: no cover - the failure this test is about
            pytest.fail(f"a bit flipped at byte {i} of the parser cache: {exc!r}")
        assert got == want, f"a bit flipped at byte {i} changed the parse"


def test_a_dataclass_table_with_flipped_bits_is_not_used(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "MECHC_NO_CACHE")}
    env["XDG_CACHE_HOME"] = str(tmp_path)
    fill = [sys.executable, "-c", "import mechc._dataclass_cache as d; d.install(); "
            "import mechc.compiler.ast"]
    subprocess.run(fill, env=env, check=True, timeout=120)
    (path,) = (tmp_path / "mechc").glob("dataclasses-*")
    good = path.read_bytes()
    stored = _load_with(path, good)
    assert len(stored) > 100, "the table just written is read back"
    changed = 0
    for i in range(0, len(good), max(1, len(good) // 400)):  # one byte damaged at a time
        damaged = bytearray(good)
        damaged[i] ^= 0x01
        got = _load_with(path, bytes(damaged))
        changed += sum(key not in stored or code != stored[key] for key, code in got.items())
    assert changed == 0, f"{changed} damaged entries were taken from the table"


def _load_with(path: Path, content: bytes) -> dict:
    from mechc import _dataclass_cache

    path.write_bytes(content)
    old = os.environ.get("XDG_CACHE_HOME")
    os.environ["XDG_CACHE_HOME"] = str(path.parent.parent)
    try:
        return _dataclass_cache._load()
    finally:
        if old is None:
            del os.environ["XDG_CACHE_HOME"]
        else:
            os.environ["XDG_CACHE_HOME"] = old
