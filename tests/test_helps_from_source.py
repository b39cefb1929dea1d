"""The helps of M0407 (a count that is not whole) and M0410 (a schedule of the wrong kind) are
written from what the user wrote, as the unit errors' are: the whole numbers either side, the
user's expression named, the user's schedule under the keyword the drive takes."""

from __future__ import annotations

import pytest

from mechc.compiler import compile_text

_DRIVEN = """mechanism m {{
    units {unit}
    param a = 10 deg
    ground O = (0, 0)
    ground E = (100, 0)
    joint  A = (10, 0)
    joint  B = (40, 5)
    link c = [O, A]
    link e = [A, B]
    {drive}
    {extra}
}}
"""


def _helps(text: str, code: str) -> list[str]:
    result = compile_text(text)
    found = [d for d in result.diagnostics if d.code == code]
    assert found, [d.code for d in result.diagnostics]
    return [d.help for d in found]


@pytest.mark.parametrize("written, help_", [
    ("steps 100.5", "write `steps 100` or `steps 101`"),
    ("steps 100.7", "write `steps 101` or `steps 100`"),
    ("steps 0.5", "write `steps 1`"),
    ("steps 201 / 2", "`201 / 2` is 100.5: write `steps 100` or `steps 101`, or change it to "
                      "come out whole"),
])
def test_fractional_steps(written, help_):
    text = _DRIVEN.format(unit="mm", drive="drive d rotary at O from ground to A "
                                           "{ speed 60 rpm }",
                          extra=f"simulate {{ duration 1 s  {written} }}")
    assert _helps(text, "M0407") == [help_]


def test_fractional_teeth_names_the_expression():
    text = """mechanism m {
    param z = 81
    ground O = (0, 0)
    ground Q = (100, 0)
    wheel a center O teeth z / 2 module 2
    wheel b center Q teeth 40.5 module 2
}
"""
    assert _helps(text, "M0407") == [
        "`z / 2` is 40.5: write `teeth 40` or `teeth 41`, or change it to come out whole",
        "write `teeth 40` or `teeth 41`"]


@pytest.mark.parametrize("unit, drive, help_", [
    ("mm", "drive d rotary at O from ground to A { length = 20 mm + 5 mm/s * t }",
     "write `angle = 20 deg + 5 deg/s * t` (a rotary drive sets its angle, an angle)"),
    # a function's argument keeps its units; the mechanism's length unit is used
    ("cm", "drive d linear between O and B { angle = initial + 30 deg * sin(360 deg/s * t) }",
     "write `length = initial + 30 cm * sin(360 deg/s * t)` (a linear drive between two "
     "points sets its length, a length)"),
    # the same quantity: only the keyword changes, the user's units stay
    ("cm", "drive d linear between O and B { offset = initial + 5 mm/s * t }",
     "write `length = initial + 5 mm/s * t`"),
    # nothing to give a unit to: the form, with the drive's own quantity
    ("mm", "drive d linear between O and B { angle = a * t / 1 s }",
     "a linear drive between two points sets its length, a length: write "
     "`length = initial + 10 mm/s * t`, or `speed ...`"),
])
def test_a_schedule_of_the_wrong_kind_is_rewritten(unit, drive, help_):
    text = _DRIVEN.format(unit=unit, drive=drive, extra="")
    assert _helps(text, "M0410") == [help_]
