"""Render diagnostics rustc-style (plain text, or coloured with rich on a terminal) or as JSON.

Layout::

    error[M0201]: unknown point `AA`
     --> bad/undefined_point.mech:4:22
      |
    4 |     link crank = [O, AA]
      |                      ^^ not defined in mechanism `oops`
      |
      = help: did you mean `A`?
"""

from __future__ import annotations

import json
import unicodedata
from collections.abc import Iterable
from typing import Final

from .diagnostics import Diagnostic, Label, Severity
from .source import SourceMap, Span

__all__ = ["diagnostic_to_dict", "print_diagnostics", "render_json", "render_text"]

TAB_WIDTH: Final[int] = 4
#: Longest source line shown in full; longer lines are cut around the span.
MAX_SHOWN_LINE: Final[int] = 160

_STYLE = {Severity.ERROR: "bold red", Severity.WARNING: "bold yellow", Severity.NOTE: "bold cyan"}


def _expand(text: str, col: int) -> tuple[str, int]:
    """Expand tabs; return the shown text and the display column of 0-based character
    ``col`` (wide East Asian characters take two columns)."""
    shown = []
    out_col = None
    w = 0
    for i, ch in enumerate(text):
        if i == col:
            out_col = w
        if ch == "\t":
            n = TAB_WIDTH - (w % TAB_WIDTH)
            shown.append(" " * n)
            w += n
        elif not ch.isprintable():
            shown.append("\ufffd")
            w += 1
        else:
            shown.append(ch)
            w += 2 if unicodedata.east_asian_width(ch) in "WF" else 1
    if out_col is None:
        out_col = w + (col - len(text))
    return "".join(shown), out_col


def _snippet_lines(sources: SourceMap, primary: Span, plabel: str,
                   labels: Iterable[Label]) -> list[tuple[str, str, str]]:
    """Lines of (gutter, text, style) for one file's snippet."""
    sf = sources.get(primary.file)
    if sf is None:
        return []
    marks: dict[int, list[tuple[int, int, str, str]]] = {}

    def add(span: Span, message: str, char: str) -> None:
        line, col = sf.line_col(span.start)
        end_line, end_col = sf.line_col(max(span.start, span.end))
        text = sf.line_text(line)
        if end_line != line:
            end_col = len(text) + 1
        start_c = col - 1
        end_c = max(end_col - 1, start_c + 1)
        marks.setdefault(line, []).append((start_c, end_c, message, char))

    add(primary, plabel, "^")
    for lab in labels:
        if lab.span.file == primary.file:
            add(lab.span, lab.message, "-")
    lines = sorted(marks)
    width = len(str(lines[-1]))
    out: list[tuple[str, str, str]] = [(" " * width + " |", "", "")]
    prev = None
    for line in lines:
        if prev is not None and line > prev + 1:
            out.append(("...", "", ""))
        prev = line
        raw = sf.line_text(line)
        offset = 0
        items = sorted(marks[line])
        if len(raw) > MAX_SHOWN_LINE:
            first = items[0][0]
            offset = max(0, first - MAX_SHOWN_LINE // 3)
            raw = raw[offset:offset + MAX_SHOWN_LINE]
        text, _ = _expand(raw, 0)
        out.append((str(line).rjust(width) + " |", " " + text if text else "", ""))
        # one underline row per mark, primary first, so that every label has room
        items.sort(key=lambda it: it[3] != "^")
        for start_c, end_c, message, char in items:
            start_c = min(max(0, start_c - offset), len(raw))
            end_c = min(max(0, end_c - offset), len(raw) + 1)
            _, s = _expand(raw, start_c)
            _, e = _expand(raw, end_c)
            under = " " * s + char * max(1, e - s)
            if message:
                under += " " + message
            style = "primary" if char == "^" else "secondary"
            out.append((" " * width + " |", " " + under, style))
    return out


def _location(sources: SourceMap, span: Span) -> str | None:
    sf = sources.get(span.file)
    if sf is None:
        return None
    line, col = sf.line_col(span.start)
    return f"{sf.path}:{line}:{col}"


def _render_one(d: Diagnostic, sources: SourceMap) -> list[tuple[str, str]]:
    """A diagnostic as (text, style) lines."""
    sev = d.severity.value
    rows: list[tuple[str, str]] = [(f"{sev}[{d.code}]: {d.message}", f"head:{sev}")]
    loc = _location(sources, d.span)
    if not d.snippet and loc:
        loc = loc.rsplit(":", 2)[0]
    snippet = _snippet_lines(sources, d.span, d.label, d.secondary) if d.snippet else []
    width = len(snippet[0][0]) - 2 if snippet else 1
    pad = " " * width
    if loc:
        rows.append((f"{pad}--> {loc}", "gutter"))
    for gutter, text, style in snippet:
        rows.append((f"{gutter}{text}".rstrip(), f"snippet:{style}:{len(gutter)}"))
    # secondary labels in other files
    for lab in d.secondary:
        if lab.span.file != d.span.file and sources.get(lab.span.file) is not None:
            other = _snippet_lines(sources, lab.span, lab.message, ())
            rows.append((f"{pad}::: {_location(sources, lab.span)}", "gutter"))
            for gutter, text, _style in other:
                rows.append((f"{gutter}{text}".rstrip().replace("^", "-"),
                             f"snippet:secondary:{len(gutter)}"))
    if d.notes or d.help:
        if snippet:
            rows.append((f"{pad} |", "gutter"))
        for note in d.notes:
            rows.append((f"{pad} = note: {note}", "note"))
        if d.help:
            rows.append((f"{pad} = help: {d.help}", "help"))
    return rows


def render_text(diags: Iterable[Diagnostic], sources: SourceMap) -> str:
    """All diagnostics as plain text, each followed by a blank line."""
    out: list[str] = []
    for d in diags:
        out.extend(text for text, _ in _render_one(d, sources))
        out.append("")
    return "\n".join(out) + ("\n" if out else "")


def print_diagnostics(diags: Iterable[Diagnostic], sources: SourceMap, file, *,
                      color: bool) -> None:
    """Write diagnostics to ``file``, coloured with rich when ``color`` is true."""
    diags = list(diags)
    if not color:
        file.write(render_text(diags, sources))
        return
    from rich.console import Console
    from rich.text import Text

    console = Console(file=file, force_terminal=True, highlight=False, soft_wrap=True)
    for d in diags:
        for text, style in _render_one(d, sources):
            t = Text(text)
            if style.startswith("head:"):
                colon = text.index("]:") + 2
                t.stylize(_STYLE[d.severity], 0, colon)
                t.stylize("bold", colon)
            elif style.startswith("snippet:"):
                _, kind, g = style.split(":")
                t.stylize("bold blue", 0, int(g))
                if kind in ("primary", "secondary"):
                    t.stylize(_STYLE[d.severity] if kind == "primary" else "bold blue", int(g))
            elif style == "gutter":
                t.stylize("bold blue", 0, text.find("-->") + 3 if "-->" in text else len(text))
            elif style in ("note", "help"):
                eq = text.index("=")
                t.stylize("bold blue", eq, eq + 1)
                t.stylize("bold", eq + 2, text.index(":", eq) + 1)
            console.print(t)
        console.print()


def diagnostic_to_dict(d: Diagnostic, sources: SourceMap) -> dict:
    """The JSON form of one diagnostic (1-based line and column, half-open end)."""
    def place(span: Span) -> dict:
        sf = sources.get(span.file)
        if sf is None:
            return {"file": None, "line": None, "column": None, "end_line": None,
                    "end_column": None}
        line, col = sf.line_col(span.start)
        end_line, end_col = sf.line_col(span.end)
        return {"file": sf.path, "line": line, "column": col, "end_line": end_line,
                "end_column": end_col}

    out = {"code": d.code, "severity": d.severity.value, "message": d.message, **place(d.span),
           "label": d.label, "notes": list(d.notes), "help": d.help,
           "labels": [{"message": lab.message, **place(lab.span)} for lab in d.secondary]}
    return out


def render_json(diags: Iterable[Diagnostic], sources: SourceMap, **extra) -> str:
    payload = {"diagnostics": [diagnostic_to_dict(d, sources) for d in diags], **extra}
    return json.dumps(payload, indent=2, ensure_ascii=False)
