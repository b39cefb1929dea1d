"""Source files and spans.

A span is ``(file, start, end)``: a file id and 0-based, half-open character offsets into that
file's text. Lines and columns are 1-based and computed only when a diagnostic is rendered.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["NO_SPAN", "SourceFile", "SourceMap", "Span"]


@dataclass(frozen=True, slots=True)
class Span:
    """A half-open range ``[start, end)`` of characters in one source file."""

    file: int
    start: int
    end: int

    def __post_init__(self) -> None:
        if not (0 <= self.start <= self.end):
            raise ValueError(f"span must have 0 <= start <= end, not {self.start}..{self.end}")

    def join(self, other: Span) -> Span:
        """Return the smallest span covering both (they must be in the same file)."""
        if other.file != self.file:
            return self
        return Span(self.file, min(self.start, other.start), max(self.end, other.end))

    def to_dict(self) -> dict:
        return {"file": self.file, "start": self.start, "end": self.end}


#: A span for things that have no place in any file (command-line options, defaults).
NO_SPAN = Span(-1, 0, 0)


@dataclass(eq=False)
class SourceFile:
    """The text of one file, with a lazily built table of line starts."""

    id: int
    path: str
    text: str
    _line_starts: list[int] | None = field(default=None, repr=False)

    @property
    def line_starts(self) -> list[int]:
        if self._line_starts is None:
            starts = [0]
            find = self.text.find
            i = find("\n")
            while i >= 0:
                starts.append(i + 1)
                i = find("\n", i + 1)
            self._line_starts = starts
        return self._line_starts

    def line_col(self, offset: int) -> tuple[int, int]:
        """1-based (line, column) of a character offset; the column counts characters."""
        offset = max(0, min(offset, len(self.text)))
        line = bisect.bisect_right(self.line_starts, offset) - 1
        return line + 1, offset - self.line_starts[line] + 1

    def line_text(self, line: int) -> str:
        """The text of 1-based line ``line`` without its line break."""
        starts = self.line_starts
        start = starts[line - 1]
        end = starts[line] - 1 if line < len(starts) else len(self.text)
        return self.text[start:end].rstrip("\r")

    @property
    def line_count(self) -> int:
        return len(self.line_starts)


class SourceMap:
    """Every file read during one compilation, by id."""

    def __init__(self) -> None:
        self.files: list[SourceFile] = []
        self._by_path: dict[str, SourceFile] = {}

    def add(self, path: str | Path, text: str) -> SourceFile:
        key = str(path)
        if key in self._by_path:
            return self._by_path[key]
        sf = SourceFile(len(self.files), key, text)
        self.files.append(sf)
        self._by_path[key] = sf
        return sf

    def get(self, file_id: int) -> SourceFile | None:
        if 0 <= file_id < len(self.files):
            return self.files[file_id]
        return None

    def by_path(self, path: str | Path) -> SourceFile | None:
        return self._by_path.get(str(path))

    def __getitem__(self, file_id: int) -> SourceFile:
        return self.files[file_id]
