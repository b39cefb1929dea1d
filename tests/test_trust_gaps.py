"""Regression tests for the gaps left in issue 12 (trustworthy results).

Each test failed before its fix. Numeric results are compared with independent computations
(tests/reference_solver.py, closed forms), diagnostics with what a single run of the same
dimensions says.
"""

from __future__ import annotations

import itertools
import re
from pathlib import Path

import pytest

import mechc

ROOT = Path(__file__).resolve().parent.parent
EX = ROOT / "examples"

# -- 1. every batch design gets a single run's model checks ---------------------------------

GEARS = """mechanism g2 {
    param z1 = 20
    param z2 = 40
    param m1 = 2 mm
    param m2 = 2 mm
    param cd = 60 mm

    ground O1 = (0, 0)
    ground O2 = (cd, 0)
    point  P1 = O1 + polar(15 mm, 90 deg)
    point  P2 = O2 + polar(30 mm, 90 deg)

    wheel pinion center O1 teeth z1 module m1 carries [P1]
    wheel gear   center O2 teeth z2 module m2 carries [P2]
    mesh  pinion with gear external

    drive motor rotary at O1 from ground to P1 { speed 120 rpm }
}
"""


def _single(source: str, values: dict) -> tuple[str, str] | None:
    """(code, message) of the first error a single run with ``values`` gets, or None."""
    for name, v in values.items():
        source, n = re.subn(rf"(param {name}\s*=\s*)[^\n]*?(\s*(mm)?)\n",
                            lambda m, v=v: f"{m.group(1)}{v!r}{m.group(2)}\n", source, count=1)
        assert n == 1, name
    try:
        mechc.loads(source)
    except mechc.MechcError as exc:
        d = exc.diagnostics[0]
        return d.code, d.message
    return None


def _batch_vs_single(source: str, path: Path, grid: dict) -> int:
    path.write_text(source, encoding="utf-8")
    m = mechc.load(path)
    combos = list(itertools.product(*grid.values()))
    params = {n: [c[i] for c in combos] for i, n in enumerate(grid)}
    r = m.simulate(steps=4, params=params, allow_partial=True, check_ranges=False)
    bad = {x["design"]: x for x in r.metadata["invalid_designs"]}
    rejected = 0
    for d, c in enumerate(combos):
        values = dict(zip(grid, c))
        single = _single(source, values)
        got = bad.get(d)
        if single is None:
            assert got is None, (values, got)
            assert r.valid[d].all(), values
            continue
        rejected += 1
        assert got is not None, (values, single)
        # the same check, the same words (the batch adds nothing but "design d (...)")
        assert (got["code"], got["message"]) == single, (values, got, single)
        assert not r.valid[d].any()
    return rejected


def test_batch_gears_get_the_single_runs_mesh_checks(tmp_path):
    """Batches that vary teeth and modules: module mismatch (M0526), negative tooth counts
    (M0518: the radius m·z/2 is positive when both are negative), centre distance (M0515)."""
    n = _batch_vs_single(GEARS, tmp_path / "g2.mech", {
        "z1": [20, -20, 21], "m1": [2, -2, 3], "cd": [60, 61, 0]})
    assert n > 10


def test_batch_internal_pair_of_equal_wheels_is_m0519(tmp_path):
    """A ring and a pinion of one size: the single run says M0519 (an internal mesh needs two
    sizes), the batch said M0515 from its own copy of the mesh check."""
    src = (EX / "planetary.mech").read_text(encoding="utf-8")
    n = _batch_vs_single(src, tmp_path / "planetary.mech", {
        "z_ring": [80, 20, 40], "z_planet": [20, 40], "mod": [1, 2]})
    assert n >= 4


def test_batch_module_mismatch_raises_the_full_diagnostic(tmp_path):
    p = tmp_path / "g2.mech"
    p.write_text(GEARS, encoding="utf-8")
    m = mechc.load(p)
    with pytest.raises(mechc.SimulationError) as info:
        m.simulate(steps=4, params={"m2": [2.0, 3.0]})
    d = info.value.diagnostics[0]
    assert d.code == "M0526"
    assert d.message.startswith("design 1 (`m2` = 3): gears `pinion` and `gear` cannot mesh")
    assert "2 mm and 3 mm" in d.message and len(d.secondary) == 2
    ok = m.simulate(steps=4, params={"m2": [2.0, 2.0], "m1": [2.0, 2.0]})
    assert ok.valid.all()
