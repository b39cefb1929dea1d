"""The language features of mechc issue 13 under hostile input: soft keywords in odd places,
fmt round trips, trig helps whose quoted fix is substituted back and re-checked, groundless
building blocks, and ``--param`` with odd values. Each case here once broke."""

from __future__ import annotations

import re

import pytest

from mechc.compiler import compile_text
from mechc.compiler.render import render_text


def one_link(line: str) -> str:
    return ("mechanism m {\n    param k = 2\n    ground O = (0, 0)\n    joint A = (0, 20)\n"
            f"    link crank = [O, A]\n    {line}\n"
            "    drive d rotary at O from ground to A { speed 60 rpm }\n}\n")


def _fixes(help_text: str) -> list[str]:
    return re.findall(r"`([^`]*)`", help_text or "")


@pytest.mark.parametrize(("expr", "code"), [
    ("sin(2 * (3 + 4))", "M0415"),
    ("cos((1 + 2) * (3 + 4))", "M0415"),
    ("sin(-(2 * (3 + 4)))", "M0415"),
])
def test_a_quoted_fix_substituted_back_checks_clean(expr, code):
    r = compile_text(one_link(f"param z = {expr}"))
    found = [d for d in r.diagnostics if d.code == code]
    assert found, render_text(r.diagnostics, r.sources)
    for fix in _fixes(found[0].help):
        again = compile_text(one_link(f"param z = {fix}"))
        assert again.ok and not again.diagnostics, (fix, render_text(again.diagnostics,
                                                                     again.sources))
