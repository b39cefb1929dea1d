"""Spans to LSP positions and back (mechc/lsp/positions.py): a round trip for every offset of
any text, in each of the protocol's encodings, against an independent count of code units."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st
from lsprotocol import types

from mechc.lsp.positions import Lines

_TEXT = st.lists(st.sampled_from(["a", "é", "😀", "\n", "\r\n", " ", "#", "\t", "中"]),
                 max_size=40).map("".join)


def _expected(text: str, offset: int, encoding: str) -> tuple[int, int]:
    line = text.count("\n", 0, offset)
    start = text.rfind("\n", 0, offset) + 1
    prefix = text[start:offset]
    if encoding == "utf-8":
        return line, len(prefix.encode("utf-8"))
    if encoding == "utf-16":
        return line, len(prefix.encode("utf-16-le")) // 2
    return line, len(prefix)


@settings(max_examples=100, deadline=None)
@given(text=_TEXT, encoding=st.sampled_from(["utf-8", "utf-16", "utf-32"]))
def test_offsets_and_positions_round_trip(text, encoding):
    lines = Lines(text, encoding)
    for offset in range(len(text) + 1):
        pos = lines.position(offset)
        assert (pos.line, pos.character) == _expected(text, offset, encoding)
        if offset and text[offset - 1] == "\r" and text[offset:offset + 1] == "\n":
            continue  # between \r and \n: the end of the line's text, before the \r
        assert lines.offset(pos) == offset


def test_positions_outside_the_text_are_clamped():
    lines = Lines("ab\ncd\r\nef", "utf-16")
    assert lines.offset(types.Position(line=0, character=99)) == 2
    assert lines.offset(types.Position(line=1, character=99)) == 5  # before the \r
    assert lines.offset(types.Position(line=99, character=0)) == 9
    assert lines.position(-5) == types.Position(line=0, character=0)
    assert lines.position(99) == types.Position(line=2, character=2)
