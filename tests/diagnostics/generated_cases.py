"""Golden diagnostic cases whose input is made at test time instead of being committed.

Some inputs cannot sensibly live in the repository: a file larger than mechc reads (M0003), a
file that cannot be read (M0004), an expression nested thousands of levels deep (M0005), a
symbolic link that leads out of the project (M0007), a named pipe (M0008). Each
entry below writes its input into a temporary folder; its golden output is committed as
``tests/diagnostics/<name>.err`` like every other case, and the runner in
``tests/test_diagnostics_golden.py`` checks it the same way.

This module is plain Python with no test-framework imports: ``docs/gen_diagnostics.py`` loads
it too, to describe these inputs in ``docs/diagnostics.md``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

__all__ = ["GENERATED", "GeneratedCase"]

_FOURBAR = """\
# Crank-rocker four-bar.
mechanism fourbar {
    ground O2 = (0, 0)
    ground O4 = (60, 0)
    joint  A  = (0, 20)
    joint  B  = intersect(circle(A, 70), circle(O4, 50), left)
    link crank   = [O2, A]
    link coupler = [A, B]
    link rocker  = [O4, B]
    drive motor rotary at O2 from ground to A { speed 60 rpm }
}
"""


@dataclass(frozen=True)
class GeneratedCase:
    """One generated input.

    ``name`` is ``<stage>/<case>``: the golden file is ``tests/diagnostics/<name>.err``.
    ``make(folder)`` writes the input below ``folder`` and returns the path to check.
    ``unreadable`` marks a case whose file must not be readable by the checking process (the
    runner drops root's permission to read everything, or skips).
    """

    name: str
    description: str
    make: Callable[[Path], Path]
    unreadable: bool = False


def _max_file_bytes() -> int:
    from mechc.compiler.reading import MAX_FILE_BYTES

    return MAX_FILE_BYTES


def _write_padded(path: Path, size: int) -> Path:
    """A valid mechanism followed by an exported point table, padded to exactly ``size`` bytes."""
    head = (_FOURBAR + "\n# Coupler curve exported from the CAD package (x, y in mm):\n").encode()
    row = b"# 63.2971, 49.8912\n"
    with path.open("wb") as f:
        f.write(head)
        left = size - len(head)
        chunk = row * 4096
        while left >= len(chunk):
            f.write(chunk)
            left -= len(chunk)
        f.write((row * (left // len(row) + 1))[:left])
    assert path.stat().st_size == size
    return path


def _too_large(folder: Path) -> Path:
    return _write_padded(folder / "fourbar_with_export.mech", _max_file_bytes() * 3 // 2)


def _one_byte_over(folder: Path) -> Path:
    return _write_padded(folder / "fourbar_with_export.mech", _max_file_bytes() + 1)


def _unreadable(folder: Path) -> Path:
    path = folder / "fourbar.mech"
    path.write_text(_FOURBAR, encoding="utf-8")
    path.chmod(0)
    return path


def _nested(folder: Path, opener: str, closer: str, depth: int, name: str) -> Path:
    path = folder / name
    expr = opener * depth + "20" + closer * depth
    path.write_text(
        "# Crank-rocker four-bar whose crank length was written by a buggy script.\n"
        "mechanism fourbar {\n"
        f"    param crank_length = {expr}\n"
        + _FOURBAR.split("mechanism fourbar {\n", 1)[1].replace("(0, 20)", "(0, crank_length)"),
        encoding="utf-8")
    return path


def _fifo(folder: Path) -> Path:
    import os

    path = folder / "fourbar.mech"
    os.mkfifo(path)  # nothing ever writes to it: reading it would wait for ever
    return path


def _imports_fifo(folder: Path) -> Path:
    import os

    os.mkfifo(folder / "dims.mech")
    path = folder / "fourbar.mech"
    path.write_text('import "dims.mech"\n' + _FOURBAR, encoding="utf-8")
    return path


def _link_outside(folder: Path) -> Path:
    project, elsewhere = folder / "project", folder / "elsewhere"
    project.mkdir()
    elsewhere.mkdir()
    (elsewhere / "secret.mech").write_text("SECRET-TOKEN = 1234\n", encoding="utf-8")
    (project / "dims.mech").symlink_to(elsewhere / "secret.mech")
    path = project / "fourbar.mech"
    path.write_text('import "dims.mech"\n' + _FOURBAR, encoding="utf-8")
    return path


def _deep_schedule(folder: Path) -> Path:
    """A drive law of three chains of 2 000 terms, each inside the first term of the next:
    every chain is within the parser's limits, but the law is about 6 000 operations deep."""
    terms = ["0.01 deg/s * t"] * 1998
    chain = "\n            + ".join(" + ".join(terms[i:i + 6]) for i in range(0, len(terms), 6))
    law = "0 deg"
    for _ in range(3):
        law = f"({law})\n            + {chain}"
    path = folder / "fourbar.mech"
    path.write_text(
        "# Crank-rocker four-bar whose schedule was generated term by term by a script.\n"
        + _FOURBAR.split("\n", 1)[1].replace(
            "{ speed 60 rpm }", "{\n        angle = initial + (" + law + ")\n    }"),
        encoding="utf-8")
    return path


GENERATED: tuple[GeneratedCase, ...] = (
    GeneratedCase(
        "files/m0003_file_too_large",
        "a four-bar followed by a coupler curve exported from CAD and pasted in as comments, "
        "one and a half times the largest size mechc reads (`MAX_FILE_BYTES`)",
        _too_large),
    GeneratedCase(
        "files/m0003_one_byte_over_limit",
        "the same file, exactly one byte larger than `MAX_FILE_BYTES`",
        _one_byte_over),
    GeneratedCase(
        "files/m0004_permission_denied",
        "a four-bar whose file permissions were set to `000` (no one may read it)",
        _unreadable, unreadable=True),
    GeneratedCase(
        "files/m0005_nested_parentheses",
        "a four-bar whose crank length is `20` inside 5000 pairs of parentheses: "
        "`param crank_length = ((((...20...))))`",
        lambda folder: _nested(folder, "(", ")", 5000, "fourbar.mech")),
    GeneratedCase(
        "files/m0005_nested_negations",
        "a four-bar whose crank length is `20` negated 5000 times, each time in parentheses: "
        "`param crank_length = -(-(-(...20...)))`",
        lambda folder: _nested(folder, "-(", ")", 5000, "fourbar.mech")),
    GeneratedCase(
        "files/m0005_repeated_minus_signs",
        "a four-bar whose crank length is `20` after 150 minus signs: "
        "`param crank_length = - - - ... - 20`",
        lambda folder: _nested(folder, "- ", "", 150, "fourbar.mech")),
    GeneratedCase(
        "files/m0007_import_link_outside",
        "a four-bar whose folder holds `dims.mech`, a symbolic link to a file in another "
        "folder; the four-bar imports `dims.mech`",
        _link_outside),
    GeneratedCase(
        "files/m0008_named_pipe",
        "`fourbar.mech` is a named pipe (made with `mkfifo`) that nothing writes to",
        _fifo),
    GeneratedCase(
        "files/m0008_import_named_pipe",
        "a four-bar that imports `dims.mech`, a named pipe that nothing writes to",
        _imports_fifo),
    GeneratedCase(
        "units/m0413_schedule_too_deep",
        "a four-bar whose `angle =` law, written by a script, is three chains of 2000 terms "
        "`0.01 deg/s * t`, each in brackets as the first term of the next: about 6000 "
        "operations deep",
        _deep_schedule),
)
