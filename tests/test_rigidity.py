"""Degrees of freedom and rigidity diagnostics on whole mechanisms.

Expected figures come from Grübler–Kutzbach counted by hand in each test and from what the
mechanism obviously does; the pebble game itself is checked against brute force in
test_pebble.py.
"""

from pathlib import Path

import numpy as np
import pytest

from mechc.compiler import compile_file, compile_text
from mechc.compiler.structure import structure_matrices

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT.parent / "shared" / "spec" / "examples"
needs_spec = pytest.mark.skipif(not SPEC.is_dir(), reason="../shared/spec is not here")


def analysis(text: str):
    r = compile_text(text)
    assert r.analyses, [d.message for d in r.diagnostics]
    return r, r.analyses[-1]


def codes(r) -> list[str]:
    return [d.code for d in r.diagnostics]


@needs_spec
@pytest.mark.parametrize("name", ["fourbar", "slider_crank", "scotch_yoke", "planetary",
                                  "belt_drive"])
def test_spec_examples_have_one_degree_of_freedom(name):
    r = compile_file(SPEC / f"{name}.mech")
    assert r.ok
    (a,) = r.analyses
    assert (a.mobility.dof_free, a.mobility.dof) == (1, 0)
    assert a.mobility.verdict == "well constrained"


@needs_spec
def test_under_actuated_five_bar_names_what_moves_and_its_fix_works():
    path = SPEC / "bad" / "under_actuated.mech"
    r = compile_file(path)
    (d,) = [d for d in r.diagnostics if d.code == "M0301"]
    assert "1 free motion remains" in d.message
    assert "`B`" in d.notes[0] and "`C`" in d.notes[0] and "`l3`" in d.notes[0]
    suggestion = d.help.split("`")[1]
    assert suggestion.startswith("drive ")
    fixed = path.read_text().rstrip().rstrip("}") + f"    {suggestion}\n}}\n"
    r2 = compile_text(fixed)
    assert r2.ok, [x.message for x in r2.diagnostics]
    assert r2.analyses[0].mobility.dof == 0


@needs_spec
def test_over_constrained_truss_names_the_brace():
    path = SPEC / "bad" / "over_constrained.mech"
    r = compile_file(path)
    (d,) = [d for d in r.diagnostics if d.code == "M0303"]
    assert "drive `m`" in d.message
    assert any("`brace`" in n for n in d.notes)
    assert "`brace`" in d.help
    without = "\n".join(line for line in path.read_text().splitlines() if "brace" not in line)
    assert compile_text(without).ok


FOURBAR = """
mechanism m {
    ground O2 = (0, 0)
    ground O4 = (60, 0)
    joint  A  = (0, 20)
    joint  B  = intersect(circle(A, 70), circle(O4, 50), left)
    link crank = [O2, A]
    link coupler = [A, B]
    link rocker = [O4, B]
    EXTRA
}
"""


def fourbar(extra: str) -> str:
    return FOURBAR.replace("EXTRA", extra)


def test_no_drive_is_reported_with_a_suggestion():
    r, a = analysis(fourbar(""))
    assert codes(r) == ["M0301"]
    assert a.mobility.dof_free == 1 and a.mobility.verdict == "no drive"
    assert "drive m1 rotary at O2 from ground to A" in r.diagnostics.items[0].help


def test_two_drives_on_one_degree_of_freedom():
    r, _ = analysis(fourbar("drive a rotary at O2 from ground to A { speed 60 rpm }\n"
                            "drive b rotary at O4 from ground to B { speed 60 rpm }"))
    assert codes(r) == ["M0304"]
    assert "`b`" in r.diagnostics.items[0].message


def test_doubled_link_is_redundant_and_grubler_disagrees():
    r, a = analysis(fourbar("link twin = [A, B]\n"
                            "drive a rotary at O2 from ground to A { speed 60 rpm }"))
    assert "M0302" in codes(r)
    d = next(d for d in r.diagnostics if d.code == "M0302")
    assert "`twin`" in d.message and "`coupler`" in d.message
    # Grübler: 5 bodies, 6 revolutes: 3·4 − 12 = 0; the pebble game still sees 1
    assert (a.mobility.grubler, a.mobility.dof_free) == (0, 1)
    assert "`twin`" in a.mobility.grubler_note


def test_floating_part():
    r, _ = analysis(fourbar("drive a rotary at O2 from ground to A { speed 60 rpm }\n"
                            "joint F1 = (200, 0); joint F2 = (210, 0)\n"
                            "link loose = [F1, F2]"))
    assert "M0305" in codes(r)
    d = next(d for d in r.diagnostics if d.code == "M0305")
    assert "`F1`" in d.message and "`F2`" in d.message


def test_drive_on_a_rigid_pair_while_the_rest_moves():
    r, _ = analysis(fourbar("drive a rotary at O2 from ground to A { speed 60 rpm }\n"
                            "ground W1 = (100, 0); ground W2 = (100, 40); joint T = (140, 20)\n"
                            "link lower = [W1, T]; link upper = [W2, T]\n"
                            "drive tilt rotary at W1 from ground to T { speed 10 rpm }"))
    assert "M0307" in codes(r) and "M0306" in codes(r)


def test_rigid_structure_without_drive_is_a_warning():
    r, a = analysis("""
mechanism bracket {
    ground A = (0, 0); ground B = (40, 0); joint C = (20, 30)
    link l1 = [A, C]; link l2 = [B, C]
}""")
    assert r.ok and codes(r) == ["M0306"] and a.mobility.dof_free == 0


def test_prismatic_removes_two_and_slot_one():
    # a block on a rail (prismatic): ground + block, one P-joint: 3 - 2 = 1
    r, a = analysis("""
mechanism p {
    ground R1 = (0, 0); ground R2 = (100, 0)
    joint S = (20, 0); joint T = (20, 10)
    link block = [S, T]
    prismatic rail on ground from R1 to R2 carries block at S
    drive push linear on rail { speed 5 mm/s }
}""")
    assert r.ok and (a.mobility.grubler, a.mobility.dof_free, a.mobility.dof) == (1, 1, 0)
    # the same block on a slot may also turn: 3 - 1 = 2
    r, a = analysis("""
mechanism s {
    ground R1 = (0, 0); ground R2 = (100, 0)
    joint S = (20, 0); joint T = (20, 10)
    link block = [S, T]
    slot rail on ground from R1 to R2 carries S
    drive push linear on rail { speed 5 mm/s }
}""")
    assert (a.mobility.grubler, a.mobility.dof_free, a.mobility.dof) == (2, 2, 1)
    assert "M0301" in codes(r)


def test_gear_pair_on_fixed_axles_and_an_unheld_center_distance():
    # two gears on ground pivots: 3·2 − 2·2 − 1 = 1
    r, a = analysis("""
mechanism g {
    ground O1 = (0, 0); ground O2 = (30, 0); joint M = (0, 5)
    wheel a center O1 radius 20 carries [M]
    wheel b center O2 radius 10
    mesh a with b
    drive d rotary at O1 from ground to M { speed 60 rpm }
}""")
    assert r.ok and (a.mobility.dof_free, a.mobility.dof) == (1, 0)
    # the second gear on a free pin of a link: the mesh keeps the center distance itself
    r, a = analysis("""
mechanism h {
    ground O1 = (0, 0); ground O3 = (30, 40); joint M = (0, 5); joint C = (30, 0)
    wheel a center O1 radius 20 carries [M]
    link swing = [O3, C]
    wheel b center C radius 10
    mesh a with b
    drive d rotary at O1 from ground to M { speed 60 rpm }
}""")
    # bodies: ground, a, swing, b (4); revolutes O1, O3, C (3); mesh 1 + its center distance 1
    assert a.mobility.grubler == 3 * 3 - 2 * 3 - 2 == 1
    assert (a.mobility.dof_free, a.mobility.dof) == (1, 0), [d.message for d in r.diagnostics]


@needs_spec
def test_structure_matrices_of_the_spec_examples():
    m = compile_file(SPEC / "scotch_yoke.mech").models[0]
    s = structure_matrices(m)
    names = [p.name for p in m.points]
    ix = names.index
    # bodies: ground, crank, yoke
    assert s["B"].tolist() == [[int(n in ("O", "G1", "G2")) for n in names],
                              [int(n in ("O", "A")) for n in names],
                              [int(n in ("Y", "S1", "S2")) for n in names]]
    assert s["S"].tolist() == [[ix("G1"), ix("Y"), ix("G2"), 2],
                              [ix("S1"), ix("A"), ix("S2"), -1]]
    assert s["I"].tolist() == [[0, -1, ix("O"), ix("A")]]
    assert s["D"][ix("G1"), ix("G2")] == pytest.approx(200.0)
    assert np.allclose(s["D"], s["D"].T) and np.all(np.diag(s["D"]) == 0)
    p = compile_file(SPEC / "planetary.mech").models[0]
    w = structure_matrices(p)["W"]
    # [c1, c2, r1, r2, body1, body2, carrier, kind]: sun on ground, planet its own body,
    # the arm (body 1) holds both centers, external mesh
    assert w.tolist() == [[0, 1, 20.0, 10.0, 0, 2, 1, 0]]
