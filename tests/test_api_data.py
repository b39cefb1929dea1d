"""The API a data user reaches for (issue 13, API part): ``Mechanism.params``, a part's params
set by a batch (``front.a``) on the vectorised path, ``mechc.load_result`` / ``Result.load``,
readable reprs, ``_repr_html_`` and ``to_xarray``.

Batch positions are checked against mechanisms rebuilt with each value (the compiler's own
single runs, a path that shares no code with compiler/designs.py) and against the brute-force
tests/reference_solver.py."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

import mechc

ROOT = Path(__file__).resolve().parent.parent
EX = ROOT / "examples"
WALKER = (EX / "walker.mech").read_text(encoding="utf-8")
FRONT = "use front  = jansen_leg(O = O, X = X1)"


@pytest.fixture(scope="module")
def walker():
    return mechc.load(EX / "walker.mech")


def _walker_with(a: float) -> mechc.Mechanism:
    """walker.mech rebuilt with `front.a` = a mm written in the file."""
    assert FRONT in WALKER
    text = WALKER.replace(FRONT, f"use front  = jansen_leg(O = O, X = X1, a = {float(a)!r} mm)")
    return mechc.loads(text, name=str(EX / "walker.mech"), root=EX)


# ---- Mechanism.params --------------------------------------------------------------------------

def test_params_lists_the_mechanisms_and_its_parts_in_order(walker):
    ps = walker.params
    names = list(ps)
    assert names[0] == "crank_radius"
    assert names[1:14] == [f"front.{c}" for c in "abcdefghijklm"]
    assert names[14:27] == [f"middle.{c}" for c in "abcdefghijklm"]
    assert len(names) == 1 + 3 * 13
    a = ps["front.a"]
    assert (a.name, a.value, a.unit, a.range, a.doc) == ("front.a", 38.0, "mm", (37.8, 38.2),
                                                          "a length")
    assert ps["crank_radius"].range is None
    with pytest.raises(TypeError):
        ps["x"] = 1  # type: ignore[index]  # read-only


def test_params_units_and_a_part_in_another_unit():
    m = mechc.loads(TWO_UNITS)
    ps = m.params
    assert ps["k"].unit == ""
    assert ps["a.L"].unit == "m" and ps["a.L"].value == pytest.approx(0.02)
    assert ps["a.L"].range == pytest.approx((0.02, 0.04))
    assert ps["a.ang"].unit == "rad" and ps["a.ang"].value == pytest.approx(np.radians(30))
    fam = mechc.loads("mechanism s { param w = 60 rpm\n param v = 2 mm/s\n ground O = (0, 0)\n"
                      " joint A = (1, 0)\n link l = [O, A]\n"
                      " drive d rotary at O from ground to A { speed w } }")
    assert fam.params["w"].unit == "rad/s" and fam.params["v"].unit == "mm/s"


TWO_UNITS = """
mechanism arm {
    units cm
    param L = 3 cm in 2 cm .. 4 cm
    param ang = 30 deg
    ground P = (0, 0)
    joint  Q = polar(L, ang)
    joint  R = Q + (1, 0.5)
    link l = [P, Q, R]
}
mechanism main {
    units m
    param k = 0.02
    ground O = (0.1, 0.2)
    use a = arm(P = O, L = k * 1 m) at (0.1, 0.2) rotate 20 deg mirror
    use b = arm(ang = 10 deg) at (0.3, 0.1)
    drive d rotary at O from ground to a.Q { speed 60 rpm }
    drive e rotary at b.P from ground to b.Q { speed 30 rpm }
}
"""


# ---- batches over parts ------------------------------------------------------------------------

def test_1000_walker_designs_run_vectorised_and_equal_single_runs(walker):
    values = np.linspace(37.8, 38.2, 1000)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no SlowBatchWarning: the fast path
        batch = walker.simulate(steps=24, params={"front.a": values})
    assert batch.path == "vectorised" and batch.valid.all()
    for d in (0, 1, 333, 500, 998, 999):
        one = _walker_with(values[d]).simulate(steps=24)
        np.testing.assert_allclose(batch.P[d], one.P, rtol=0, atol=1e-12)
        np.testing.assert_allclose(batch.Phi[d], one.Phi, rtol=0, atol=1e-12)
    # front.a moves the front leg only
    assert np.ptp(batch.point("front.F")[:, 5], axis=0).max() > 1e-3
    assert np.ptp(batch.point("middle.F")[:, 5], axis=0).max() == 0


def test_walker_designs_against_the_reference_solver(walker):
    from reference_solver import solve_reference

    values = [37.8, 38.2]
    batch = walker.simulate(steps=24, params={"front.a": values, "back.m": [15.08, 14.92]})
    for d, (a, m) in enumerate(zip(values, [15.08, 14.92])):
        model = _walker_with(a).model
        text = WALKER.replace(FRONT, f"use front  = jansen_leg(O = O, X = X1, a = {a} mm)") \
            .replace("use back   = jansen_leg(O = O, X = X3)",
                     f"use back   = jansen_leg(O = O, X = X3, m = {m} mm)")
        model = mechc.loads(text, name=str(EX / "walker.mech"), root=EX).model
        ref = solve_reference(model, batch.Phi[d, 0])
        assert ref["valid"].all()
        assert np.abs(ref["P"] - batch.P[d]).max() < 1e-7


def test_a_part_in_another_unit_rotated_mirrored_and_given_a_param():
    m = mechc.loads(TWO_UNITS)
    params = {"k": [0.021, 0.03], "b.L": [0.025, 0.035], "b.ang": [0.1, 0.2]}
    batch = m.simulate(steps=6, params=params)
    assert batch.path == "vectorised"
    for d, (k, L, ang) in enumerate([(0.021, 2.5, 0.1), (0.03, 3.5, 0.2)]):
        text = TWO_UNITS.replace("param k = 0.02", f"param k = {k}").replace(
            "use b = arm(ang = 10 deg)", f"use b = arm(ang = {ang} rad, L = {L} cm)")
        np.testing.assert_allclose(batch.P[d], mechc.loads(text).simulate(steps=6).P,
                                   rtol=0, atol=1e-12)


def test_a_designs_value_replaces_the_uses_argument():
    """`a.L` is set by `use a = arm(L = k * 1 m)`: a design's `a.L` wins over the argument."""
    m = mechc.loads(TWO_UNITS)
    batch = m.simulate(steps=5, params={"a.L": [0.025, 0.035]})
    assert batch.path == "vectorised"
    for d, L in enumerate((2.5, 3.5)):
        text = TWO_UNITS.replace("L = k * 1 m", f"L = {L} cm")
        np.testing.assert_allclose(batch.P[d], mechc.loads(text).simulate(steps=5).P,
                                   rtol=0, atol=1e-12)


NESTED = """
mechanism inner {
    param L = 10 mm in 5 mm .. 20 mm
    param off = (1 mm, 2 mm)
    ground P = (0, 0)
    joint  Q = polar(L, 30 deg) + off
    joint  R = Q + (5 mm, 0 mm)
    link l = [P, Q, R]
}
mechanism middle {
    param s = 12 mm
    ground G = (0, 0)
    ground G2 = (25, 0)
    use k = inner(P = G, L = s, off = (2 mm, 1 mm)) rotate 15 deg
    joint  T = k.R + (3, 4)
    link tt = [k.R, T]
    link uu = [T, G2]
}
mechanism top {
    param span = 40
    ground O = (0, 0)
    ground O2 = (span, 0)
    ground H1 = O + (25, 0)
    ground H2 = O2 + (-25, 0)
    use m1 = middle(G = O, G2 = H1)
    use m2 = middle(G = O2, G2 = H2, s = span / 4) mirror at (span, 0)
    drive a rotary at O from ground to m1.k.Q { angle = initial + 5 deg * sin(360 deg/s * t) }
    drive b rotary at O2 from ground to m2.k.Q { angle = initial + 5 deg * sin(360 deg/s * t) }
}
"""


def test_a_part_inside_a_part():
    m = mechc.loads(NESTED)
    assert {"m1.s", "m1.k.L", "m2.s", "m2.k.L"} <= set(m.params)
    assert m.params["m2.k.L"].value == 10.0  # span / 4, through m2's `s`
    batch = m.simulate(steps=6, params={"m2.k.L": [9.0, 10.0], "m1.s": [12.0, 14.0]})
    assert batch.path == "vectorised"
    one = mechc.loads(NESTED.replace("use m1 = middle(G = O, G2 = H1)",
                                     "use m1 = middle(G = O, G2 = H1, s = 14 mm)"))
    np.testing.assert_allclose(batch.P[1], one.simulate(steps=6).P, rtol=0, atol=1e-12)
    m1 = [i for i, n in enumerate(batch.point_names) if n.startswith("m1.")]
    m2 = [i for i, n in enumerate(batch.point_names) if n.startswith("m2.")]
    base = m.simulate(steps=6)
    assert np.abs(batch.P[0][:, m1] - base.P[:, m1]).max() == 0  # m1.s = 12 as in the file
    assert np.abs(batch.P[0][:, m2] - base.P[:, m2]).max() > 0.1  # m2.k.L = 9, not 10
    with pytest.raises(mechc.SimulationError, match=r"`m2.k.L`, set by `use m2.k`, lies "
                                                    r"outside its range 5 .. 20"):
        m.simulate(steps=4, params={"span": [40, 400]})


def test_a_use_argument_outside_the_parts_range_rejects_the_design():
    m = mechc.loads(TWO_UNITS)
    with pytest.raises(mechc.SimulationError, match=r"design 1 \(`k` = 0.05\).*`a.L`"):
        m.simulate(steps=4, params={"k": [0.021, 0.05]})
    b = m.simulate(steps=4, params={"k": [0.021, 0.05]}, allow_partial=True)
    assert [r["code"] for r in b.metadata["invalid_designs"]] == ["M0406"]
    assert b.valid[0].all() and not b.valid[1].any()


def test_part_params_are_checked_like_the_mechanisms(walker):
    with pytest.raises(ValueError, match=r"no param `front.aa`; did you mean `front.a`\?"):
        walker.simulate(steps=4, params={"front.aa": [38]})
    with pytest.raises(ValueError, match=r"`front.a` = 40 is outside its range 37.8 .. 38.2"):
        walker.simulate(steps=4, params={"front.a": [38, 40]})
    b = walker.simulate(steps=4, params={"front.a": [38.5]}, check_ranges=False)
    assert b.valid.all()


def test_the_one_by_one_path_says_so():
    """hydraulic_boom reads `initial` outside a drive: the batch evaluator refuses it, so the
    designs go one by one, with a warning that says why, and DesignResults.path says so."""
    m = mechc.load(EX / "hydraulic_boom.mech")
    name = next(iter(m.params))
    with pytest.warns(mechc.SlowBatchWarning, match="one by one.*`initial`"):
        b = m.simulate(steps=4, params={name: [m.params[name].value] * 2})
    assert b.path == "one-by-one" and "initial" in b.metadata["path_reason"]


def test_a_parts_param_on_the_one_by_one_path():
    """An `interp` table that differs between designs sends the batch one by one (with a
    warning); a part's param is set there too, by the compiler, with the same values."""
    slow = TWO_UNITS.replace("    param k = 0.02\n", "    param k = 0.02\n    param q = "
                             "interp(k, [0, 1], [0, k])\n    ground Y = (q, 0)\n")
    params = {"k": [0.021, 0.03], "a.L": [0.025, 0.035], "b.ang": [0.1, 0.2]}
    with pytest.warns(mechc.SlowBatchWarning, match="interp"):
        batch = mechc.loads(slow).simulate(steps=5, params=params)
    assert batch.path == "one-by-one"
    for d, (k, L, ang) in enumerate([(0.021, 2.5, 0.1), (0.03, 3.5, 0.2)]):
        text = slow.replace("param k = 0.02", f"param k = {k}").replace(
            "L = k * 1 m", f"L = {L} cm").replace("use b = arm(ang = 10 deg)",
                                                  f"use b = arm(ang = {ang} rad)")
        np.testing.assert_allclose(batch.P[d], mechc.loads(text).simulate(steps=5).P,
                                   rtol=0, atol=1e-12)


@pytest.mark.parametrize("source, params", [
    ("walker", {"front.a": [37.8, 38.2], "back.m": [15.0, 14.95]}),
    ("nested", {"m2.k.L": [9.0, 11.0], "m1.s": [12.0, 13.0], "span": [40, 41]}),
])
def test_both_paths_agree_on_parts_params(source, params, monkeypatch):
    import mechc.compiler.designs as designs

    m = mechc.load(EX / "walker.mech") if source == "walker" else mechc.loads(NESTED)
    fast = m.simulate(steps=8, params=params)

    def refuse(*args, **kwargs):
        raise designs.NotVectorizable("(refused by the test)")

    monkeypatch.setattr(designs, "evaluate_designs", refuse)
    with pytest.warns(mechc.SlowBatchWarning):
        slow = m.simulate(steps=8, params=params)
    assert (fast.path, slow.path) == ("vectorised", "one-by-one")
    np.testing.assert_allclose(fast.P, slow.P, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(fast.valid, slow.valid)


# ---- load_result -------------------------------------------------------------------------------

def _same(a, b):
    assert type(a) is type(b)
    for k in ("P", "Phi", "valid", "wheel_angles"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
    assert a.point_names == b.point_names and a.drive_names == b.drive_names
    assert a.wheel_names == b.wheel_names
    assert set(a.structure) == set(b.structure)
    for k in a.structure:
        np.testing.assert_array_equal(a.structure[k], b.structure[k])
    assert json.loads(json.dumps(a.metadata)) == b.metadata
    np.testing.assert_array_equal(a.times if hasattr(a, "times") else a.Phi[:, 0],
                                  b.times if hasattr(b, "times") else b.Phi[:, 0])


@pytest.mark.parametrize("example", ["fourbar.mech", "gear_pair.mech", "walker.mech"])
def test_a_saved_result_reads_back_equal(example, tmp_path):
    r = mechc.load(EX / example).simulate(steps=12)
    r.save(tmp_path / "r.npz")
    _same(r, mechc.load_result(tmp_path / "r.npz"))
    _same(r, mechc.Result.load(str(tmp_path / "r.npz")))


def test_the_cli_result_file_reads_back(tmp_path):
    from mechc.cli import main

    assert main(["run", str(EX / "fourbar.mech"), "-o", str(tmp_path / "f.npz")]) == 0
    r = mechc.load_result(tmp_path / "f.npz")
    _same(mechc.load(EX / "fourbar.mech").simulate(), r)


def test_a_saved_batch_reads_back_equal(walker, tmp_path):
    b = walker.simulate(steps=6, params={"front.a": [37.9, 38.1], "crank_radius": [15, 15.1]})
    b.save(tmp_path / "b.npz")
    back = mechc.load_result(tmp_path / "b.npz")
    _same(b, back)
    assert back.params.keys() == b.params.keys()
    for k in b.params:
        np.testing.assert_array_equal(back.params[k], b.params[k])
    assert back.path == "vectorised" and mechc.DesignResults.load(tmp_path / "b.npz").P.shape \
        == b.P.shape
    with pytest.raises(mechc.ResultFileError, match="a batch of designs"):
        mechc.Result.load(tmp_path / "b.npz")


def test_files_that_are_not_results_are_refused_with_the_path_and_the_reason(tmp_path):
    cases = {}
    cases["missing.npz"] = "no such file"
    (tmp_path / "text.npz").write_text("hello")
    cases["text.npz"] = "not an .npz file"
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    cases["other.npz"] = "mechc did not write it"
    r = mechc.load(EX / "fourbar.mech").simulate(steps=4)
    arrays = r.arrays()
    arrays["metadata"] = np.array(json.dumps({**r.metadata, "format_version": 99}))
    np.savez(tmp_path / "newer.npz", **arrays)
    cases["newer.npz"] = "result format 99.*upgrade mechc"
    arrays["metadata"] = np.array("[1, 2]")
    np.savez(tmp_path / "badmeta.npz", **arrays)
    cases["badmeta.npz"] = "its `metadata` is not mechc's"
    np.savez(tmp_path / "objects.npz", P=np.array([{"a": 1}], dtype=object))
    cases["objects.npz"] = "an array in it cannot be read"
    np.save(tmp_path / "single.npy", np.zeros(3))
    cases["single.npy"] = r"a single array \(.npy\)"
    (tmp_path / "folder.npz").mkdir()
    cases["folder.npz"] = "it is a folder"
    for name, why in cases.items():
        with pytest.raises(mechc.ResultFileError, match=why) as exc:
            mechc.load_result(tmp_path / name)
        assert str(tmp_path / name) in str(exc.value) and isinstance(exc.value, ValueError)
    with pytest.raises(TypeError):
        mechc.load_result(b"f.npz")


# ---- reprs -------------------------------------------------------------------------------------

def test_reprs_are_a_few_readable_lines(walker):
    r = walker.simulate(steps=10)
    text = repr(r)
    assert len(text) < 600 and len(text.splitlines()) <= 8
    for word in ("walker", "10", "22 in mm", "100 %"):
        assert word in text
    b = walker.simulate(steps=10, params={"front.a": [37.9, 38.1]})
    text = repr(b)
    assert len(text) < 800 and "2 (vectorised)" in text and "front.a 37.9 .. 38.1" in text
    text = repr(walker)
    assert "walker" in text and "22 points" in text and len(text) < 300


def test_html_reprs_are_escaped_tables():
    text = (EX / "drag_link.mech").read_text(encoding="utf-8")
    m = mechc.loads(text, name="<b>&x.mech")
    for obj in (m.simulate(steps=4), m.simulate(steps=4, params={"input_len": [3.9, 4.0]})):
        page = obj._repr_html_()
        assert page.startswith("<table>") and page.endswith("</table>")
        assert "&lt;b&gt;&amp;x.mech" in page and "<b>&x" not in page


# ---- xarray ------------------------------------------------------------------------------------

def test_to_xarray_names_dimensions_and_units(walker):
    xr = pytest.importorskip("xarray")
    r = walker.simulate(steps=10)
    ds = r.to_xarray()
    assert isinstance(ds, xr.Dataset)
    assert ds["P"].dims == ("time", "point", "xy") and ds["valid"].dims == ("time",)
    assert ds["Phi"].dims == ("drive", "time")
    np.testing.assert_array_equal(ds["P"].sel(point="front.F").values, r.point("front.F"))
    np.testing.assert_array_equal(ds["time"].values, r.times)
    assert ds["P"].attrs["units"] == "mm" and ds.attrs["mechc_version"] == mechc.__version__
    b = walker.simulate(steps=10, params={"front.a": [37.9, 38.1]})
    dsb = b.to_xarray()
    assert dsb["P"].dims == ("design", "time", "point", "xy")
    np.testing.assert_array_equal(dsb["front.a"].values, [37.9, 38.1])
    np.testing.assert_array_equal(dsb["P"].isel(design=1).values, b.P[1])


def test_to_xarray_without_xarray_says_how_to_get_it(walker, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "xarray", None)
    with pytest.raises(ImportError, match=r"pip install 'mechc\[xarray\]'"):
        walker.simulate(steps=2).to_xarray()
