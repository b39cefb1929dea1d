"""Writing results fast (issue 13): the `.npz` writer, compression as an option, the CSV's fast
path, `mechc run`'s write time and progress.

Every file is checked by reading it back with numpy's own ``np.load`` (or, for the CSV, against
the csv module's rows written here); no timing is asserted (bench/write.py and
bench/coldstart.py measure).
"""

from __future__ import annotations

import csv
import io
import os
import zipfile
from pathlib import Path

import numpy as np
import pytest

import mechc
from mechc.cli import main
from mechc.runtime import npz
from mechc.runtime import result as result_module

ROOT = Path(__file__).resolve().parents[1]
FOURBAR = ROOT / "examples" / "fourbar.mech"


@pytest.fixture(scope="module")
def fourbar():
    return mechc.load(FOURBAR).simulate(steps=997)


def _loaded(path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(
        a, b, equal_nan=a.dtype.kind in "fc")


# ---- the .npz writer --------------------------------------------------------------------------

def _arrays(big: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(1)
    base = rng.standard_normal((5, 2, big))
    return {
        "c_order": rng.standard_normal((big, 3)),
        "f_order": np.asfortranarray(rng.standard_normal((big, 3))),
        "transposed": base.transpose(2, 0, 1),  # how a Result's P is laid out
        "strided": rng.standard_normal(2 * big)[::2],
        "big_endian": rng.standard_normal(big).astype(">f8"),
        "flags": rng.random(big) < 0.5,
        "scalar": np.array(3.5),
        "empty": np.zeros((big, 0)),
        "names": np.array(["O", "A", "B"], dtype=str),
        "text": np.array('{"a": 1}'),
        "ints": np.arange(big, dtype=np.int8).reshape(-1, 1),
    }


@pytest.mark.parametrize("compress", [False, True])
def test_write_npz_reads_back_with_numpy(tmp_path, monkeypatch, compress):
    monkeypatch.setattr(npz, "CHUNK", 1000)  # so that every array but the small is chunked
    arrays = _arrays(4099)
    path = tmp_path / "a.npz"
    with open(path, "wb") as f:
        npz.write_npz(f, arrays, compress=compress)
    back = _loaded(path)
    assert list(back) == list(arrays)
    for name, a in arrays.items():
        assert _same(back[name], a), name
    assert back["f_order"].flags.f_contiguous and not back["f_order"].flags.c_contiguous
    with zipfile.ZipFile(path) as z:
        kinds = {i.compress_type for i in z.infolist()}
    assert kinds == {zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED}


def test_the_uncompressed_file_holds_what_numpy_savez_holds(tmp_path, fourbar):
    mine, ref = tmp_path / "mine.npz", tmp_path / "ref.npz"
    fourbar.save(mine)
    np.savez(ref, **fourbar.arrays())
    a, b = _loaded(mine), _loaded(ref)
    assert list(a) == list(b)
    for name in a:
        assert _same(a[name], b[name]), name
    # the same size as numpy's: the same entries, headers and data, none compressed
    assert abs(mine.stat().st_size - ref.stat().st_size) < 64 * len(a)


@pytest.mark.parametrize("points", [1, 5])
def test_a_transposed_view_is_written_in_fortran_order_without_a_copy(tmp_path, points):
    """The result's P is a view of the runtime's (points, 2, designs, samples) positions: its
    runs along the samples go to the file as they are (fortran_order), read back the same."""
    X = np.random.default_rng(1).random((points, 2, 3, 4001))
    P = X.transpose(2, 3, 0, 1)[1]  # (samples, points, 2), as simulate.py's Result has it
    assert not P.flags.c_contiguous and not P.flags.f_contiguous
    runs = npz._fortran_runs(P)
    assert runs is not None and len(runs) == 2 * points
    assert all(r.base is not None and r.flags.c_contiguous for r in runs)  # views: no copy
    path = tmp_path / "p.npz"
    with open(path, "wb") as f:
        npz.write_npz(f, {"P": P, "D": X.transpose(2, 3, 0, 1)})  # (D: not such a view)
    back = _loaded(path)
    assert back["P"].flags.f_contiguous and np.array_equal(back["P"], P)
    assert np.array_equal(back["D"], X.transpose(2, 3, 0, 1))
    assert npz._fortran_runs(np.ascontiguousarray(P)) is None
    # runs too short or too many to write one by one: gathered in C order, read back the same
    odd = np.arange(200_000.0)[::2].reshape(1, -1)  # (1, 100 000), strides (8, 16)
    assert npz._fortran_runs(odd) is None and npz._fortran_runs(P[:10]) is None
    with open(path, "wb") as f:
        npz.write_npz(f, {"odd": odd})
    assert np.array_equal(_loaded(path)["odd"], odd)


def test_a_result_file_reads_back_the_same_with_p_in_fortran_order(tmp_path):
    res = mechc.load(FOURBAR).simulate(steps=40_000)
    path = res.save(tmp_path / "r.npz")
    with np.load(path) as z:
        assert z["P"].flags.f_contiguous and np.array_equal(z["P"], res.P)
    back = mechc.load_result(path)
    assert np.array_equal(back.P, res.P) and np.array_equal(back.point("B"), res.point("B"))


def test_progress_counts_every_byte_once(monkeypatch):
    monkeypatch.setattr(npz, "CHUNK", 512)
    arrays = _arrays(1000)
    seen: list[tuple[int, int]] = []
    npz.write_npz(io.BytesIO(), arrays, progress=lambda done, total: seen.append((done, total)))
    total = npz.data_bytes(arrays)
    assert seen and all(t == total for _, t in seen)
    done = [d for d, _ in seen]
    assert done == sorted(done) and done[-1] == total
    assert len(seen) > 20  # reported as the big arrays are written, not only at the end


def test_objects_are_refused(tmp_path):
    with pytest.raises(ValueError, match="Python objects"):
        npz.write_npz(io.BytesIO(), {"x": np.array([{}, 1], dtype=object)})


def test_save_compressed_is_smaller_and_the_same(tmp_path, fourbar):
    plain, packed = tmp_path / "plain.npz", tmp_path / "packed.npz"
    assert fourbar.save(plain) == plain
    assert fourbar.save(packed, compress=True) == packed
    assert packed.stat().st_size < plain.stat().st_size
    a, b = _loaded(plain), _loaded(packed)
    assert all(_same(a[k], b[k]) for k in a)
    with zipfile.ZipFile(plain) as z:
        assert {i.compress_type for i in z.infolist()} == {zipfile.ZIP_STORED}


@pytest.mark.parametrize("bad", ["yes", 1, None])
def test_compress_is_a_bool(tmp_path, fourbar, bad):
    with pytest.raises(TypeError, match="compress"):
        fourbar.save(tmp_path / "x.npz", bad)
    assert not (tmp_path / "x.npz").exists()


def test_design_results_save_both_ways(tmp_path):
    belt = mechc.load(ROOT / "examples" / "belt_drive.mech")
    batch = belt.simulate(steps=40, params={"r1": [14.0, 15.0, 16.0]})
    plain, packed = tmp_path / "d.npz", tmp_path / "dc.npz"
    batch.save(plain)
    batch.save(packed, compress=True)
    a, b = _loaded(plain), _loaded(packed)
    assert a["P"].shape[:2] == (3, 40) and all(_same(a[k], b[k]) for k in a)
    assert list(a["param_names"]) == ["r1"] and a["params"][:, 0].tolist() == [14, 15, 16]


def test_an_interrupted_save_leaves_the_old_file_and_no_temporary(tmp_path, fourbar,
                                                                  monkeypatch):
    path = tmp_path / "r.npz"
    path.write_bytes(b"old")
    monkeypatch.setattr(npz, "CHUNK", 256)
    calls = []

    def interrupt(done, total):
        calls.append(done)
        if len(calls) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        fourbar.save(path, progress=interrupt)
    assert path.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.npz"]


# ---- the CSV ------------------------------------------------------------------------------------

def _csv_module_rows(res) -> bytes:
    """The tidy CSV as the csv module writes it, one writerow per (time, point)."""
    text = io.StringIO(newline="")
    w = csv.writer(text)
    w.writerow(["time", "point", "x", "y"])
    for s, t in enumerate(res.times):
        for i, name in enumerate(res.point_names):
            x, y = res.P[s, i]
            w.writerow([f"{t:.9g}", name, f"{x:.12g}", f"{y:.12g}"])
    return text.getvalue().encode("utf-8")


@pytest.mark.parametrize("block", [7, 12, 250_000])
def test_the_csv_is_the_csv_modules_bytes(tmp_path, fourbar, monkeypatch, block):
    monkeypatch.setattr(result_module, "_CSV_BLOCK", block)
    odd = type(fourbar)(fourbar.P.copy(), fourbar.Phi, fourbar.valid, fourbar.point_names,
                        fourbar.drive_names, fourbar.wheel_angles, fourbar.wheel_names,
                        fourbar.structure, fourbar.metadata)
    odd.P[3, 1] = np.nan, np.inf  # a sample that did not assemble, and worse
    odd.P[4, 2] = -0.0, 1e-300
    path = tmp_path / "r.csv"
    seen = []
    odd.save_csv(path, progress=lambda done, total: seen.append((done, total)))
    assert path.read_bytes() == _csv_module_rows(odd)
    assert seen[-1] == (997, 997)


def test_the_csv_of_no_samples_and_no_points(tmp_path):
    names: tuple[str, ...] = ()
    f = io.BytesIO()
    result_module._write_csv(f, np.zeros(3), np.zeros((3, 0, 2)), names, None)
    assert f.getvalue() == b"time,point,x,y\r\n"


def test_a_name_that_needs_quoting_goes_through_the_csv_module():
    f = io.BytesIO()
    result_module._write_csv(f, np.array([0.0]), np.zeros((1, 1, 2)), ('a,"b"',), None)
    assert f.getvalue() == b'time,point,x,y\r\n0,"a,""b""",0,0\r\n'


# ---- mechc run --------------------------------------------------------------------------------

def test_run_writes_uncompressed_and_reports_the_write(tmp_path, capsys):
    out = tmp_path / "r.npz"
    assert main(["run", str(FOURBAR), "-o", str(out)]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""  # no progress bar: stderr is not a terminal
    row = [line for line in captured.out.splitlines() if line.strip().startswith("write ")]
    assert len(row) == 1 and " ms (" in row[0] and "kB" in row[0]
    with zipfile.ZipFile(out) as z:
        assert {i.compress_type for i in z.infolist()} == {zipfile.ZIP_STORED}


def test_run_csv_reports_the_write_of_the_csv_alone(tmp_path, capsys):
    out = tmp_path / "r.csv"
    assert main(["run", str(FOURBAR), "-o", str(out)]) == 0
    row = [line for line in capsys.readouterr().out.splitlines()
           if line.strip().startswith("write ")]
    assert len(row) == 1 and " ms (" in row[0] and "+" not in row[0]
    assert out.exists() and not (tmp_path / "r.npz").exists()


def test_compress_of_a_csv_is_a_usage_error(tmp_path, capsys):
    assert main(["run", str(FOURBAR), "-o", str(tmp_path / "r.csv"), "--compress"]) == 2
    assert "--compress" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_run_compress(tmp_path, capsys):
    out = tmp_path / "r.npz"
    assert main(["run", str(FOURBAR), "-o", str(out), "--compress", "-q"]) == 0
    assert capsys.readouterr() == ("", "")
    with zipfile.ZipFile(out) as z:
        assert {i.compress_type for i in z.infolist()} == {zipfile.ZIP_DEFLATED}
    assert _loaded(out)["P"].shape == (360, 5, 2)


# ---- durability: results are atomic, fsynced when asked -------------------------------------

@pytest.fixture
def fsyncs(monkeypatch):
    calls: list[int] = []
    real = os.fsync

    def spy(fd):
        calls.append(fd)
        return real(fd)

    monkeypatch.setattr(os, "fsync", spy)
    return calls


def test_a_result_is_not_fsynced_unless_asked(tmp_path, fourbar, fsyncs):
    fourbar.save(tmp_path / "a.npz")
    fourbar.save_csv(tmp_path / "a.csv")
    assert fsyncs == []
    fourbar.save(tmp_path / "b.npz", sync=True)
    assert len(fsyncs) == 2  # the file, then its folder (the rename)
    fourbar.save_csv(tmp_path / "b.csv", sync=True)
    assert len(fsyncs) == 4
    assert _same(_loaded(tmp_path / "a.npz")["P"], _loaded(tmp_path / "b.npz")["P"])


def test_sources_are_always_fsynced(tmp_path, fsyncs):
    from mechc.runtime.files import replace_contents

    path = tmp_path / "m.mech"
    path.write_text("old")
    replace_contents(path, b"new")
    assert path.read_bytes() == b"new" and len(fsyncs) == 2


def test_sync_is_a_bool(tmp_path, fourbar):
    with pytest.raises(TypeError, match="sync is True or False"):
        fourbar.save(tmp_path / "a.npz", sync="yes")
    with pytest.raises(TypeError, match="sync is True or False"):
        fourbar.save_csv(tmp_path / "a.csv", sync=1)
    assert list(tmp_path.iterdir()) == []


def test_an_unsynced_save_that_fails_leaves_no_file(tmp_path, fourbar, monkeypatch):
    """Without the fsync the rename still comes after the last byte: a save that fails
    half-way leaves neither the file nor a temporary."""
    def boom(done, total):
        if done > total // 2:
            raise OSError(28, "No space left on device")

    with pytest.raises(OSError, match="No space left"):
        fourbar.save(tmp_path / "r.npz", progress=boom)
    assert list(tmp_path.iterdir()) == []
