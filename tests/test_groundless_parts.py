"""Building blocks: mechanisms with no ground point of their own (docs/language.md §9.10).

A groundless dyad checked alone is a note (M0308), not an error; used validly it simulates, and
its positions agree with the reference solver and with the same six-bar written out by hand
(examples/watt_six_bar.mech); a use that leaves it floating is M0305 on the use; a grounded
mechanism with a floating piece is M0305 as before; run, plan, animate and the API refuse a
block alone (M0309) and write nothing.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from reference_solver import solve_reference

import mechc
from mechc.cli import main
from mechc.compiler import compile_file, compile_text
from mechc.compiler.diagnostics import Severity

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"

DYAD = """
mechanism dyad {
    param l1 = 70
    param l2 = 50
    joint A = (0, 20)
    joint C = (60, 0)
    joint B = intersect(circle(A, l1), circle(C, l2), left)
    link first  = [A, B]
    link second = [C, B]
}
"""

FOURBAR = DYAD + """
mechanism fourbar {
    ground O2 = (0, 0)
    ground O4 = (60, 0)
    joint  A  = polar(20, 90 deg)
    link crank = [O2, A]
    use d = dyad(BIND)
    drive motor rotary at O2 from ground to A { speed 60 rpm }
}
"""


def write(tmp_path: Path, text: str, name: str = "m.mech") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def codes(result) -> list[tuple[str, Severity]]:
    return [(d.code, d.severity) for d in result.diagnostics]


def positions(model, steps=48):
    from mechc.compiler.plan import compile_plan
    from mechc.simulate import simulate_model

    return simulate_model(model, compile_plan(model), None, steps, model.duration)


# ---- alone: a note, exit 0 ---------------------------------------------------------------------

def test_a_block_alone_is_a_note_not_an_error(tmp_path, capsys):
    rc = main(["check", "--color", "never", str(write(tmp_path, DYAD))])
    out, err = capsys.readouterr()
    assert rc == 0
    assert "note[M0308]: `dyad` has no ground point: it is a building block" in err
    assert "as a whole it has 4 degrees of freedom: 3 move it about the plane" in err
    assert "its ports are the points a user binds, e.g. `A` and `C`: held there, it is rigid" \
        in err
    assert "error" not in err and "warning[" not in err
    assert ("`dyad`: building block (no ground point): DOF 4 as a whole, 0 with `A` and `C` "
            "held; judged where it is used — 2 bodies, 1 joint (1 revolute)") in out
    assert out.rstrip().endswith("checked 1 file: 1 mechanism ok")  # no warning counted


def test_the_note_in_json(tmp_path, capsys):
    rc = main(["check", "--format", "json", str(write(tmp_path, DYAD))])
    data = json.loads(capsys.readouterr().out)
    assert rc == 0
    [d] = data["diagnostics"]
    assert (d["code"], d["severity"], d["line"]) == ("M0308", "note", 2)
    assert "building block" in d["message"] and d["help"].startswith("use it from a mechanism")
    [s] = data["mechanisms"]
    assert s["ok"] and s["verdict"].startswith("building block") and s["dof"] == 4
    assert data["errors"] == 0 and data["warnings"] == 0


def test_a_library_of_blocks_checks_clean(tmp_path, capsys):
    lib = tmp_path / "lib"
    lib.mkdir()
    write(lib, DYAD, "dyads.mech")
    write(lib, """
mechanism triad {
    joint A = (0, 0)
    joint B = (40, 0)
    joint C = (20, 50)
    joint D = (20, 20)
    link a = [A, D]
    link b = [B, D]
    link c = [C, D]
}
""", "triads.mech")
    rc = main(["check", "--color", "never", str(lib)])
    out, err = capsys.readouterr()
    assert rc == 0 and "error" not in err and "warning" not in err
    assert err.count("note[M0308]") == 2
    assert "checked 2 files: 2 mechanisms ok" in out
    assert "`triad`: building block (no ground point): DOF 5 as a whole, 0 with `A`, `B` " \
           "and `C` held" in out


def test_a_library_and_its_user_checked_together(tmp_path, capsys):
    """The block's note is not shown when a mechanism checked with it uses it."""
    lib = tmp_path / "lib"
    lib.mkdir()
    write(lib, DYAD, "dyads.mech")
    write(lib, 'import "dyads.mech"\n' + FOURBAR.replace(DYAD, "").replace(
        "BIND", "A = A, C = O4"), "machine.mech")
    rc = main(["check", "--color", "never", str(lib)])
    out, err = capsys.readouterr()
    assert rc == 0 and err == ""
    assert "`dyad`: building block (no ground point): DOF 4 as a whole, 0 with `A` and `C` " \
           "held; used by `fourbar` (" in out
    assert "`fourbar`: DOF 1, 1 drive: well constrained" in out


def test_blocks_of_other_shapes(tmp_path):
    r = compile_text("""
mechanism pieces {
    joint A = (0, 0)
    joint B = (10, 0)
    joint C = (20, 0)
    joint D = (30, 5)
    link one = [A, B]
    link two = [C, D]
}
mechanism braced {
    joint A = (0, 0)
    joint B = (10, 0)
    joint C = (5, 8)
    link tri = [A, B, C]
    link extra = [A, B]
}
""")
    notes = [d for d in r.diagnostics if d.code == "M0308"]
    assert "its 2 separate pieces have 6 degrees of freedom" in notes[0].notes[0]
    # a redundant link inside a block stays redundant in every use: still an error
    assert ("M0302", Severity.ERROR) in codes(r)
    assert all(d.code in ("M0302", "M0308") for d in r.diagnostics)


def test_an_empty_mechanism_is_no_block():
    r = compile_text("mechanism empty {\n}\n")
    assert [d.code for d in r.diagnostics] == ["M0306"]
    assert not r.analyses[0].mobility.block


# ---- used ---------------------------------------------------------------------------------------

def test_a_block_used_validly_simulates_as_its_closed_form(tmp_path):
    r = compile_file(write(tmp_path, FOURBAR.replace("BIND", "A = A, C = O4")))
    assert not r.diagnostics.has_errors and not list(r.diagnostics)
    m = r.models[-1]
    assert m.name == "fourbar"
    res = positions(m)
    assert res.valid.all()
    # the crank-rocker's coupler point by hand: the left intersection of circle(A, 70) and
    # circle(O4, 50), A = 20 (cos, sin) of 90 deg + the crank's angle
    for k, t in enumerate(res.times):
        th = math.pi / 2 + 2 * math.pi * t
        a = np.array([20 * math.cos(th), 20 * math.sin(th)])
        c = np.array([60.0, 0.0])
        d = float(np.hypot(*(c - a)))
        x = (70 ** 2 - 50 ** 2 + d * d) / (2 * d)
        h = math.sqrt(70 ** 2 - x * x)
        u = (c - a) / d
        b = a + x * u + h * np.array([-u[1], u[0]])  # left of A -> C
        assert np.allclose(res.P[k, m.point_index("d.B")], b, atol=1e-9)


def test_the_example_matches_the_reference_solver_and_the_hand_written_six_bar():
    r = compile_file(EXAMPLES / "dyad_part.mech")
    assert not list(r.diagnostics)
    m = r.models[-1]
    assert m.name == "watt_from_dyads"
    res = positions(m)
    ref = solve_reference(m, res.times)
    assert ref["valid"].all()
    assert np.nanmax(np.abs(ref["P"] - res.P)) < 1e-7
    watt = compile_file(EXAMPLES / "watt_six_bar.mech").models[-1]
    hand = positions(watt)
    for mine, theirs in (("A", "A"), ("first.B", "B"), ("E", "E"), ("second.B", "D"),
                         ("T", "T")):
        assert np.allclose(res.P[:, m.point_index(mine)], hand.P[:, watt.point_index(theirs)],
                           atol=1e-9), mine


def test_a_use_binding_nothing_is_m0305_on_the_use(tmp_path, capsys):
    path = write(tmp_path, FOURBAR.replace("BIND", ""))
    rc = main(["check", "--color", "never", "-q", str(path)])
    err = capsys.readouterr().err
    assert rc == 1
    assert ("error[M0305]: `d` (a use of `dyad`) is not connected to ground: nothing holds its "
            "ports `A` and `C`") in err
    assert f"--> {path}:17:9" in err  # the use's name
    assert "help: bind them to points of `fourbar` that are held: " \
           "`use d = dyad(A = ..., C = ...)`" in err


def test_a_use_bound_to_a_floating_point_names_only_the_unbound_ports(tmp_path):
    text = FOURBAR.replace("BIND", "A = X").replace(
        "    link crank = [O2, A]\n",
        "    link crank = [O2, A]\n    joint X = (0, 40)\n    joint Y = (10, 40)\n"
        "    link loose = [X, Y]\n")
    r = compile_text(text)
    [e] = [d for d in r.diagnostics if d.code == "M0305"]
    assert e.message == "`d` (a use of `dyad`) is not connected to ground: nothing holds its " \
                        "port `C`"


def test_a_use_binding_one_end_names_the_other_in_m0301(tmp_path):
    r = compile_text(FOURBAR.replace("BIND", "A = A"))
    [e] = [d for d in r.diagnostics if d.is_error]
    assert e.code == "M0301"
    assert "`d` (a use of `dyad`) binds nothing to its port `C`" in e.notes
    assert e.help.startswith("bind it to a held point: `use d = dyad(..., C = ...)`")


def test_a_grounded_mechanism_with_a_floating_piece_is_m0305_as_before():
    r = compile_text("""
mechanism fourbar {
    ground O2 = (0, 0)
    ground O4 = (60, 0)
    joint  A  = (0, 20)
    joint  A2 = (0, 20)
    joint  B  = intersect(circle(A, 70), circle(O4, 50), left)
    point  P  = B + (0, 10)
    link crank   = [O2, A]
    link coupler = [A2, P]
    link rocker  = [O4, B]
    drive motor rotary at O2 from ground to A { speed 60 rpm }
}
""")
    [e] = [d for d in r.diagnostics if d.code == "M0305"]
    assert e.is_error and e.message == "`A2` and `P` are not connected to ground"
    assert not any(d.code == "M0308" for d in r.diagnostics)
    assert not r.analyses[0].mobility.block


# ---- run alone: M0309 ---------------------------------------------------------------------------

@pytest.mark.parametrize("command", ["run", "plan", "animate"])
def test_moving_a_block_alone_is_m0309_and_writes_nothing(tmp_path, capsys, command):
    path = write(tmp_path, DYAD)
    out = tmp_path / ("out.gif" if command == "animate" else "out.npz")
    args = [command, "--color", "never", str(path)] + (["-o", str(out)]
                                                       if command != "plan" else [])
    rc = main(args)
    err = capsys.readouterr().err
    assert rc == 1
    assert "error[M0309]: `dyad` is a building block with no ground point: it cannot run " \
           "alone" in err
    assert "help: run a mechanism that uses it (`use NAME = dyad(A = ..., C = ...)`), or add " \
           "`ground` points to it" in err
    assert "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.mech"]


def test_the_api_refuses_a_block_alone(tmp_path):
    m = mechc.load(write(tmp_path, DYAD))
    assert m.name == "dyad" and [d.code for d in m.check()] == ["M0308"]
    for attempt in (lambda: m.simulate(), lambda: m.plan):
        with pytest.raises(mechc.MechcError) as info:
            attempt()
        assert [d.code for d in info.value.diagnostics] == ["M0309"]
        assert "cannot run alone" in str(info.value)


def test_the_api_runs_the_user_of_a_block(tmp_path):
    m = mechc.load(write(tmp_path, FOURBAR.replace("BIND", "A = A, C = O4")))
    assert m.name == "fourbar"
    assert m.simulate(steps=8).valid.all()


def test_a_used_block_named_for_a_run_is_m0309_naming_its_user(tmp_path, capsys):
    path = write(tmp_path, FOURBAR.replace("BIND", "A = A, C = O4"))
    rc = main(["run", "--color", "never", str(path), "--mechanism", "dyad", "-o",
               str(tmp_path / "out.npz")])
    err = capsys.readouterr().err
    assert rc == 1 and "error[M0309]" in err
    assert "help: run `fourbar`, which uses it, or add `ground` points to it" in err
    assert "give `dyad` a drive" not in err  # a drive would not give it ground
    assert not (tmp_path / "out.npz").exists()
    m = mechc.load(path, mechanism="dyad")
    with pytest.raises(mechc.MechcError, match="run `fourbar`, which uses it"):
        m.simulate()


def test_a_nested_block_left_floating_names_the_outer_use():
    r = compile_text(DYAD + """
mechanism pair {
    joint P = (0, 20)
    joint Q = (60, 0)
    use d = dyad(A = P, C = Q)
    link ext = [d.B, Q]
}
mechanism user {
    ground O2 = (0, 0)
    ground O4 = (60, 0)
    joint  A  = polar(20, 90 deg)
    link crank = [O2, A]
    use p = pair()
    drive motor rotary at O2 from ground to A { speed 60 rpm }
}
""")
    [e] = [d for d in r.diagnostics if d.is_error]
    assert e.code == "M0305"
    assert e.message == "`p` (a use of `pair`) is not connected to ground: nothing holds its " \
                        "ports `P` and `Q`"
    assert e.help.endswith("`use p = pair(P = ..., Q = ...)`")


def test_a_large_block_names_a_few_ports():
    n = 40
    pts = "\n".join(f"    joint P{i} = ({i * 10}, {(i % 2) * 5})" for i in range(n))
    links = "\n".join(f"    link l{i} = [P{i}, P{i + 1}]" for i in range(n - 1))
    r = compile_text(f"mechanism big {{\n{pts}\n{links}\n}}\n")
    [d] = r.diagnostics
    assert "e.g. `P0`, `P1`, `P2`, `P3`, `P4`, `P5`, `P6` and 32 more: held there" in d.notes[1]
    assert "`use NAME = big(P0 = ..., P1 = ..., P2 = ..., P3 = ..., P4 = ..., P5 = ..., ...)`" \
        in d.help
