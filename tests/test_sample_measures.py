"""`mechc sample` stores the files' measures (``measure NAME = EXPR``) as ``M`` (design,
measure, sample): each row against the design simulated alone and against closed forms (a
distance from the stored positions, a slider-crank's piston speed), several topologies with
different measures (NaN where a topology lacks one), determinism and resume with measures,
float32, derivatives computed only when a measure needs them, an older store without ``M``
refused, and ``to_xarray`` carrying the measures.
"""

from __future__ import annotations

import json
import math
import textwrap

import numpy as np
import pytest
from test_sample import FAMILY, arrays, same, sample

import mechc

SLIDERS = textwrap.dedent("""\
    # A slider-crank family: crank r and rod l vary; the piston's travel and speed measured.
    mechanism sliders {
        param r = 25 mm in 20 mm .. 30 mm
        param l = 90 mm in 80 mm .. 100 mm
        ground O  = (0, 0)
        ground R1 = (40, 0)
        ground R2 = (140, 0)
        joint  A  = polar(r, 60 deg)
        joint  C  = intersect(circle(A, l), line(R1, R2), near (100, 0))
        link crank = [O, A]
        link rod   = [A, C]
        slot rail on ground from R1 to R2 carries C
        drive motor rotary at O from ground to A { speed 60 rpm }
        measure travel       = dist(O, C)
        measure piston_speed = C.vx
        simulate { duration 1 s  steps 24 }
    }
    """)

#: the four-bar family of test_sample with two position measures, one named as the sliders'
FOURBARS = FAMILY.replace("    simulate {", "    measure travel = dist(O2, B)\n"
                                             "    measure mu = angle(coupler, rocker)\n"
                                             "    simulate {")


@pytest.fixture
def sliders(tmp_path):
    f = tmp_path / "sliders.mech"
    f.write_text(SLIDERS)
    return f


def test_each_row_of_m_is_its_design_simulated_alone_and_the_closed_forms(sliders, tmp_path):
    out = tmp_path / "s.zarr"
    sample(sliders, "-n", 20, "--chunk", 8, "--workers", 1, "-o", out)
    ds = mechc.open_dataset(out)
    assert ds.M.dims == ("design", "measure", "sample") and ds.M.shape == (20, 2, 24)
    assert list(ds.measure.values) == ["travel", "piston_speed"]
    assert list(ds.measure_unit.values) == ["mm", "mm/s"]
    assert ds.M.attrs["units"] == ["mm", "mm/s"]
    assert ds.attrs["measure_names"] == ["travel", "piston_speed"]
    m = mechc.load(sliders)
    M, P, params = ds.M.values, ds.P.values, ds.params.values
    for d in range(20):
        alone = m.simulate(params={"r": [params[d, 0]], "l": [params[d, 1]]})
        np.testing.assert_allclose(M[d, 0], alone.measures["travel"][0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(M[d, 1], alone.measures["piston_speed"][0], rtol=0,
                                   atol=1e-7)
    # independent: the travel is |OC| from the stored positions; the piston's speed is the
    # derivative of x_C = r cos θ + √(l² − r² sin² θ), θ = 60° + ωt
    names = list(ds.point.values)
    C = P[:, :, names.index("C")]
    np.testing.assert_allclose(M[:, 0], np.hypot(C[..., 0], C[..., 1]), rtol=1e-12)
    r, l = params[:, :1], params[:, 1:]
    w = 2 * math.pi
    th = math.radians(60) + w * ds.Phi.values[0, 0][None, :]
    root = np.sqrt(l ** 2 - (r * np.sin(th)) ** 2)
    np.testing.assert_allclose(C[..., 0], r * np.cos(th) + root, rtol=1e-10)
    speed = -r * w * np.sin(th) - r ** 2 * w * np.sin(th) * np.cos(th) / root
    np.testing.assert_allclose(M[:, 1], speed, rtol=1e-9, atol=1e-9)


def test_several_topologies_a_missing_measure_is_nan(sliders, tmp_path):
    folder = tmp_path / "shapes"
    folder.mkdir()
    (folder / "a_fourbars.mech").write_text(FOURBARS)
    (folder / "b_sliders.mech").write_text(SLIDERS)
    (folder / "c_plain.mech").write_text(FAMILY.replace("family", "plain"))
    out = tmp_path / "t.zarr"
    sample(folder, "-n", 5, "--chunk", 4, "--workers", 1, "-o", out)
    ds = mechc.open_dataset(out)
    assert list(ds.measure.values) == ["travel", "mu", "piston_speed"]
    assert list(ds.measure_unit.values) == ["mm", "rad", "mm/s"]
    tops = json.loads(ds.attrs["topologies"])
    assert [t["measures"] for t in tops] == [["travel", "mu"], ["travel", "piston_speed"], []]
    M, valid = ds.M.values, ds.valid.values[:, None, :]
    assert (np.isfinite(M[:5, :2]) == valid[:5]).all() and np.isnan(M[:5, 2]).all()
    assert (np.isfinite(M[5:10, [0, 2]]) == valid[5:10]).all() and np.isnan(M[5:10, 1]).all()
    assert np.isnan(M[10:]).all()
    B = ds.P.values[:5, :, tops[0]["points"].index("B")]
    np.testing.assert_allclose(M[:5, 0], np.hypot(B[..., 0], B[..., 1]), rtol=1e-12,
                               equal_nan=True)
    m = mechc.load(folder / "a_fourbars.mech")
    row = ds.params.values[3]
    alone = m.simulate(params={"r2": [row[0]], "r3": [row[1]]}, allow_partial=True)
    np.testing.assert_allclose(M[3, 1], alone.measures["mu"][0], rtol=0, atol=1e-12,
                               equal_nan=True)


def test_measures_in_a_filtered_run_are_the_kept_designs(tmp_path):
    f = tmp_path / "fourbars.mech"
    f.write_text(FOURBARS)
    out = tmp_path / "v.zarr"
    sample(f, "-n", 10, "--chunk", 4, "--keep", "valid", "--workers", 1, "-o", out)
    ds = mechc.open_dataset(out)
    m = mechc.load(f)
    alone = m.simulate(params={"r2": ds.params.values[:, 0], "r3": ds.params.values[:, 1]})
    np.testing.assert_allclose(ds.M.sel(measure="mu").values, alone.measures["mu"], rtol=0,
                               atol=1e-12)


def test_same_seed_same_measures_whatever_the_workers_and_after_a_resume(sliders, tmp_path):
    import zarr

    one, two = tmp_path / "1.zarr", tmp_path / "2.zarr"
    args = [sliders, "-n", 24, "--chunk", 6, "--method", "lhs"]
    sample(*args, "--workers", 1, "-o", one)
    sample(*args, "--workers", 2, "-o", two)
    ref = arrays(one)
    same(ref, arrays(two))
    # an interrupted run: chunk 2 half written (garbage in M, its marker not set), chunk 3
    # never written; the same command writes them, and the arrays are the uninterrupted run's
    g = zarr.open_group(str(two), mode="r+")
    g["M"][12:18] = -1.0
    g["M"][18:24] = np.nan
    g["_done"][2:4] = 0
    sample(*args, "--workers", 1, "-o", two)
    same(ref, arrays(two))


def test_float32_applies_to_the_measures(sliders, tmp_path):
    a, b = tmp_path / "a.zarr", tmp_path / "b.zarr"
    sample(sliders, "-n", 8, "--workers", 1, "-o", a)
    sample(sliders, "-n", 8, "--workers", 1, "--dtype", "float32", "-o", b)
    ma, mb = arrays(a)["M"], arrays(b)["M"]
    assert ma.dtype == np.float64 and mb.dtype == np.float32
    np.testing.assert_allclose(mb, ma, rtol=1e-6, atol=1e-4)


def test_derivatives_only_when_a_measure_needs_them(sliders, tmp_path, monkeypatch):
    import mechc.simulate as sim

    calls = []
    real = sim.rates_of

    def counted(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(sim, "rates_of", counted)
    positions = tmp_path / "fourbars.mech"
    positions.write_text(FOURBARS)
    sample(positions, "-n", 8, "--chunk", 4, "--workers", 1, "-o", tmp_path / "p.zarr")
    assert not calls  # (dist and angle: positions only)
    sample(sliders, "-n", 8, "--chunk", 4, "--workers", 1, "-o", tmp_path / "v.zarr")
    assert len(calls) == 2  # (C.vx: once a chunk)


def test_a_store_without_m_from_an_older_mechc_is_refused(sliders, tmp_path, capsys):
    import zarr

    out = tmp_path / "s.zarr"
    args = [sliders, "-n", 8, "--chunk", 4, "--workers", 1]
    sample(*args, "-o", out)
    g = zarr.open_group(str(out), mode="r+")
    del g["M"]  # (as a store of the same command written before measures were stored)
    g["_done"][1] = 0
    capsys.readouterr()
    sample(*args, "-o", out, rc=1)
    err = capsys.readouterr().err
    assert "error[M0680]" in err and "no `M` array" in err, err
    sample(*args, "--force", "-o", out)
    assert arrays(out)["M"].shape == (8, 2, 24)


def test_to_xarray_carries_the_measures(sliders):
    m = mechc.load(sliders)
    one = m.simulate().to_xarray()
    assert one.M.dims == ("measure", "time")
    assert list(one.measure.values) == ["travel", "piston_speed"]
    assert list(one.measure_unit.values) == ["mm", "mm/s"]
    batch = m.simulate(params={"r": [20.0, 30.0], "l": [90.0, 90.0]})
    x = batch.to_xarray()
    assert x.M.dims == ("design", "measure", "time") and x.M.shape == (2, 2, 24)
    np.testing.assert_array_equal(x.M.sel(measure="piston_speed").values,
                                  batch.measures["piston_speed"])
    plain = mechc.loads(FAMILY).simulate(allow_partial=True).to_xarray()
    assert "M" not in plain and "measure" not in plain.dims
