"""Places in the editor's terms: the compiler's spans (character offsets into a file's text)
turned into LSP ranges (a line and a column counted in the client's position encoding, UTF-16
by default) and back.

Lines are split at ``\\n`` as the compiler does (a ``\\r`` before it belongs to the line's end);
a column past the end of its line is clamped to it, and a line past the end of the text to the
text's end, so that no position a client sends can raise.
"""

from __future__ import annotations

import bisect

from lsprotocol import types

__all__ = ["Lines"]


def _units(text: str, encoding: str) -> int:
    """How many code units of ``encoding`` ``text`` takes."""
    if encoding == "utf-8":
        return len(text.encode("utf-8", errors="surrogatepass"))
    if encoding == "utf-32":
        return len(text)
    return len(text) + sum(1 for c in text if ord(c) > 0xFFFF)


class Lines:
    """A text's line table, converting character offsets to LSP positions and back."""

    def __init__(self, text: str, encoding: str = "utf-16"):
        self.text = text
        self.encoding = encoding
        starts = [0]
        i = text.find("\n")
        while i >= 0:
            starts.append(i + 1)
            i = text.find("\n", i + 1)
        self.starts = starts

    def _line_end(self, line: int) -> int:
        end = self.starts[line + 1] - 1 if line + 1 < len(self.starts) else len(self.text)
        if end > self.starts[line] and self.text[end - 1] == "\r":
            end -= 1
        return end

    def position(self, offset: int) -> types.Position:
        offset = max(0, min(offset, len(self.text)))
        line = bisect.bisect_right(self.starts, offset) - 1
        start = self.starts[line]
        if self.encoding == "utf-32":
            return types.Position(line, offset - start)
        return types.Position(line, _units(self.text[start:offset], self.encoding))

    def range(self, start: int, end: int) -> types.Range:
        return types.Range(self.position(start), self.position(max(start, end)))

    def offset(self, pos: types.Position) -> int:
        """The character offset of an LSP position (clamped into the text)."""
        if pos.line < 0:
            return 0
        if pos.line >= len(self.starts):
            return len(self.text)
        start, end = self.starts[pos.line], self._line_end(pos.line)
        if self.encoding == "utf-32":
            return min(start + max(pos.character, 0), end)
        want, units, i = max(pos.character, 0), 0, start
        while i < end and units < want:
            units += _units(self.text[i], self.encoding)
            i += 1
        return i

    def end(self) -> types.Position:
        return self.position(len(self.text))
