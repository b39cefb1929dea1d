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


_LONG = " + ".join(str(i) for i in range(1, 30))
_LONG_ANGLES = " + ".join(f"k * {i} deg" for i in range(1, 12))


@pytest.mark.parametrize(("expr", "code", "part"), [
    ("sin(2 * (3 + 4))", "M0415", None),
    ("cos((1 + 2) * (3 + 4))", "M0415", None),
    ("sin(-(2 * (3 + 4)))", "M0415", None),
    # a long expression: the fix is whole (it was cut in the middle with `…`)
    (f"sin({_LONG})", "M0415", None),
    (f"40 * sin({_LONG_ANGLES}) + 3 deg", "M0402", f"40 * sin({_LONG_ANGLES})"),
    (f"sqrt(20 mm * ({_LONG}))", "M0403", None),
])
def test_a_quoted_fix_substituted_back_checks_clean(expr, code, part):
    r = compile_text(one_link(f"param z = {expr}"))
    found = [d for d in r.diagnostics if d.code == code]
    assert found, render_text(r.diagnostics, r.sources)
    for fix in _fixes(found[0].help):
        if fix.endswith(" ..."):  # (a form, not a fix)
            continue
        assert "…" not in fix, fix
        again = compile_text(one_link(f"param z = {expr.replace(part or expr, fix)}"))
        assert again.ok and not again.diagnostics, (fix, render_text(again.diagnostics,
                                                                     again.sources))


# ---- building blocks without ground ----------------------------------------------------------

NESTED_BLOCKS = """mechanism dyad {
    joint A = (0, 20)
    joint C = (60, 0)
    joint B = intersect(circle(A, 70), circle(C, 50), left)
    link first  = [A, B]
    link second = [C, B]
}

mechanism pair {
    joint P = (0, 20)
    joint Q = (60, 0)
    use d = dyad(A = P, C = Q)
}

mechanism top {
    ground O2 = (0, 0)
    ground O4 = (60, 0)
    joint  A  = polar(20, 90 deg)
    link crank = [O2, A]
    use p = pair(P = A, Q = O4)
    drive motor rotary at O2 from ground to A { speed 60 rpm }
}
"""


def test_a_block_used_by_a_block_says_to_run_the_mechanism_at_the_top(tmp_path, capsys):
    """M0309's help names a mechanism that can run: `pair` is itself a block (M0309 again)."""
    import mechc
    from mechc.cli import main

    path = tmp_path / "nested.mech"
    path.write_text(NESTED_BLOCKS, "utf-8")
    for name in ("dyad", "pair"):
        rc = main(["run", str(path), "--mechanism", name, "-o", str(tmp_path / "x.npz")])
        err = capsys.readouterr().err
        assert rc == 1 and "M0309" in err and "run `top`" in err, err
        with pytest.raises(mechc.MechcError) as info:
            mechc.loads(NESTED_BLOCKS, mechanism=name).simulate(steps=4)
        assert "run `top`" in str(info.value.diagnostics[0].help)


DRIVEN_BLOCK = """mechanism drv {
    joint A = (0, 0)
    joint B = (20, 0)
    joint C = (20, 20)
    link a = [A, B]
    link b = [B, C]
    drive d rotary at B from A to C { speed 60 rpm }
}

mechanism top {
    ground O = (0, 0)
    ground Q = (20, 0)
    use d = drv(A = O, B = Q)
    drive motor rotary at Q from ground to d.C { speed 30 rpm }
}
"""


def test_a_block_with_a_drive_of_its_own_is_judged_where_it_is_used(tmp_path, capsys):
    """The block's drive stays behind in a use (section 9.9), so like a block without one it
    is summarised as used by `top`, with no M0308 note telling the user to go and use it."""
    from mechc.cli import main

    path = tmp_path / "driven_block.mech"
    path.write_text(DRIVEN_BLOCK, "utf-8")
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr()
    assert "M0308" not in out.out + out.err
    assert "`drv`: building block (no ground point)" in out.out and "used by `top`" in out.out
    rc = main(["run", str(path), "--mechanism", "drv", "-o", str(tmp_path / "x.npz")])
    err = capsys.readouterr().err
    assert rc == 1 and "M0309" in err and "run `top`" in err, err
    assert not (tmp_path / "x.npz").exists()


# ---- --param ---------------------------------------------------------------------------------

RANGED = """mechanism m {
    param r = 20 in 5 .. 30
    param q = 20 in 5 .. 30 mm
    ground O2 = (0, 0)
    ground O4 = (60, 0)
    joint  A  = polar(r, 90 deg)
    joint  B  = intersect(circle(A, 70), circle(O4, q + 30), left)
    link crank = [O2, A]
    link coupler = [A, B]
    link rocker = [O4, B]
    drive motor rotary at O2 from ground to A { speed 60 rpm }
}
"""


@pytest.mark.parametrize(("setting", "kind"), [("r=25 deg", "a plain number"),
                                               ("q=25 deg", "a length"),
                                               ("q=2 s", "a length")])
def test_a_setting_of_the_wrong_kind_for_a_ranged_param_is_the_command_lines_error(
        tmp_path, capsys, setting, kind):
    """Not M0402 on the file's range with a help to give the range's `5` a unit: the value
    typed is wrong, as for a param without a range."""
    from mechc.cli import main

    path = tmp_path / "ranged.mech"
    path.write_text(RANGED, "utf-8")
    assert main(["check", str(path), "--param", setting]) == 1
    err = capsys.readouterr().err
    assert "error[M0403]" in err and f"is {kind}" in err and "<command line>:1:11" in err, err
    assert "M0402" not in err


def test_a_value_just_outside_its_range_is_shown_with_the_digits_that_tell_it_apart(
        tmp_path, capsys):
    """`r` = 30 lies outside its range 5 .. 30 said nothing; the value gets more digits."""
    from mechc.cli import main

    path = tmp_path / "ranged.mech"
    path.write_text(RANGED, "utf-8")
    assert main(["check", str(path), "--param", "r=30.0000001"]) == 1
    assert "`r` = 30.0000001 lies outside its range 5 .. 30" in capsys.readouterr().err
    part = RANGED.replace("mechanism m {", "mechanism crank {\n    param s = 20 in 5 .. 30",
                          1).replace("polar(r, 90 deg)", "polar(s, 90 deg)")
    part = part.replace("drive motor", "#").rstrip() + "\n\nmechanism top {\n" \
        "    use c = crank(s = 30.0000001)\n" \
        "    drive motor rotary at c.O2 from ground to c.A { speed 60 rpm }\n}\n"
    r = compile_text(part)
    found = [d for d in r.diagnostics if d.code == "M0406"]
    assert found and "= 30.0000001 lies outside its range 5 .. 30" in found[0].message, \
        render_text(r.diagnostics, r.sources)


USE_KINDS = """mechanism crank {
    param a = 30 deg
    param l = 20 mm
    ground O = (0, 0)
    joint A = polar(l, a)
    link c = [O, A]
}
mechanism top {
    use q = crank(USE)
    drive motor rotary at q.O from ground to q.A { speed 60 rpm }
}
"""


@pytest.mark.parametrize("args", ["a = sin(30 deg)", "l = 2 s", "a = 2 mm + 3 mm",
                                  "l = 2 mm * 3 mm"])
def test_a_use_argument_of_the_wrong_kind_gets_its_own_expression_fixed(args):
    """M0401 on a use's argument said only "give it the param's kind of quantity"; its help
    now scales what the use wrote, and that fix, substituted back, checks clean."""
    r = compile_text(USE_KINDS.replace("USE", args))
    found = [d for d in r.diagnostics if d.code == "M0401"]
    assert len(found) == 1, render_text(r.diagnostics, r.sources)
    fix = _fixes(found[0].help)[-1]
    assert fix.startswith(args.split("=")[0]), found[0].help
    again = compile_text(USE_KINDS.replace("USE", fix))
    assert again.ok and not again.diagnostics, (fix, render_text(again.diagnostics,
                                                                 again.sources))


# ---- syntax errors (here, not as golden files: docs/diagnostics.md lists those) ---------------

def _syntax(body: str) -> list:
    src = ("mechanism m {\n    ground O = (0, 0)\n    joint  A = (20, 0)\n"
           f"    point  D = (100, 0)\n    link crank = [O, A]\n{body}}}\n")
    r = compile_text(src)
    return [d for d in r.diagnostics if d.is_error]


def test_a_keyword_where_another_stands_gets_the_statements_form():
    errs = _syntax("    slot s on ground between O and D carries A\n")
    assert len(errs) == 1 and errs[0].code == "M0101"
    assert "`between` is a keyword and cannot stand here; a `slot` statement reads " \
           "`slot NAME on BODY from P to Q carries S`" in errs[0].help


def test_an_operator_at_a_lines_end_is_one_error_not_one_per_later_line():
    """`param a = 3 +` took the next line's `param` as its operand (a reserved word is lexed as
    a name in an expression), so that every later statement was an error of its own."""
    errs = _syntax("    param a = 3 +\n    param b = 4\n    joint B = (1, 2)\n"
                   "    link l = [O, B]\n")
    assert len(errs) == 1, [e.message for e in errs]
    assert errs[0].message == "expected a value after `+`, found the end of the line"
    # a line that goes on after an operator still reads as one expression
    assert not [e for e in _syntax("    param a = 3 +\n        4\n    param b = a *  # c\n"
                                   "        2\n") if e.code.startswith("M01")]


@pytest.mark.parametrize(("expr", "shown"), [("30 deg rad", "30 deg"), ("25mm mm", "25mm"),
                                             ("2 s s", "2 s")])
def test_a_second_unit_after_a_number_says_so(expr, shown):
    errs = _syntax(f"    param z = {expr}\n")
    assert len(errs) == 1 and errs[0].code == "M0104", [e.message for e in errs]
    assert errs[0].message.startswith("a second unit") and f"write `{shown}`" in errs[0].help
    assert "did you mean" not in errs[0].help


def test_m0305_on_a_use_inside_a_block_says_whose_points_to_bind():
    """`use d = dyad()` stands in `pair`: its help said to bind it to points of `top`."""
    r = compile_text(NESTED_BLOCKS.replace("dyad(A = P, C = Q)", "dyad()"))
    found = [d for d in r.diagnostics if d.code == "M0305"]
    assert found and "to points of `pair` that are held: `use d = dyad(" in found[0].help, \
        render_text(r.diagnostics, r.sources)
    r = compile_text(NESTED_BLOCKS.replace("pair(P = A, Q = O4)", "pair()"))
    found = [d for d in r.diagnostics if d.code == "M0305"]
    assert found and "to points of `top` that are held: `use p = pair(" in found[0].help
