"""`mechc sample` (issue 15): the dataset's arrays against designs re-simulated alone with the
API, determinism (seed, workers, a real dask LocalCluster), filtering against an independent
draw of the candidates, refusing another run's OUT, the xarray view, labels against closed
forms, several topologies. The kill -9 / resume and memory tests are in test_sample_process.py.
"""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

import mechc
from mechc.cli import main

FAMILY = textwrap.dedent("""\
    # A four-bar family: crank r2 and coupler r3 vary; some cannot turn fully.
    mechanism family {
        param r2 = 20 mm in 10 mm .. 45 mm
        param r3 = 70 mm in 40 mm .. 90 mm
        ground O2 = (0, 0)
        ground O4 = (60, 0)
        joint  A  = polar(r2, 90 deg)
        joint  B  = intersect(circle(A, r3), circle(O4, 50), left)
        point  P  = intersect(circle(A, 30), circle(B, 45), left)
        link crank   = [O2, A]
        link coupler = [A, B, P]
        link rocker  = [O4, B]
        drive motor rotary at O2 from ground to A { speed 60 rpm }
        simulate { duration 1 s  steps 24 }
    }
    """)


@pytest.fixture
def family(tmp_path):
    f = tmp_path / "family.mech"
    f.write_text(FAMILY)
    return f


def arrays(path) -> dict[str, np.ndarray]:
    import zarr

    g = zarr.open_group(str(path), mode="r")
    return {k: np.asarray(g[k][...]) for k in g.array_keys()}


def same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].dtype == b[k].dtype, k
        assert a[k].tobytes() == b[k].tobytes(), k  # (byte for byte, NaN included)


def sample(*args, rc: int = 0) -> None:
    assert main(["sample", "--color", "never", "-q", *map(str, args)]) == rc


def test_every_row_is_its_design_simulated_alone(family, tmp_path):
    out = tmp_path / "f.zarr"
    sample(family, "-n", 40, "--chunk", 16, "--workers", 1, "-o", out)
    ds = mechc.open_dataset(out)
    m = mechc.load(family)
    names = list(ds.param.values)
    assert names == ["r2", "r3"]
    P, valid, params = ds.P.values, ds.valid.values, ds.params.values
    assert P.shape == (40, 24, 5, 2)
    lo, hi = np.array([10, 40]), np.array([45, 90])
    assert ((params >= lo) & (params <= hi)).all()
    assert 0 < valid.all(axis=1).sum() < 40  # (some designs cannot turn fully)
    for d in range(40):
        alone = m.simulate(params={n: [params[d, i]] for i, n in enumerate(names)},
                           allow_partial=True)
        assert (alone.valid[0] == valid[d]).all(), d
        np.testing.assert_allclose(P[d], alone.P[0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(ds.Phi.values[d], alone.Phi[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(ds.D.values[d], alone.structure["D"][0], atol=1e-12)


def test_the_sobol_draw_is_scipys_scrambled_sequence(family, tmp_path):
    """An independent draw with scipy (the seed scheme of docs/datasets.md)."""
    from scipy.stats import qmc

    out = tmp_path / "f.zarr"
    sample(family, "-n", 20, "--chunk", 8, "--seed", 11, "--workers", 1, "-o", out)
    engine = qmc.Sobol(2, scramble=True, rng=np.random.default_rng(
        np.random.SeedSequence([11, 0])))
    with pytest.warns(UserWarning):
        u = engine.random(20)
    want = np.array([10, 40]) + u * np.array([35, 50])
    np.testing.assert_array_equal(mechc.open_dataset(out).params.values, want)


def test_the_xarray_view_has_the_documented_dims(family, tmp_path):
    out = tmp_path / "f.zarr"
    sample(family, "-n", 10, "--workers", 1, "-o", out)
    ds = mechc.open_dataset(out)
    assert ds.P.dims == ("design", "sample", "point", "xy")
    assert ds.valid.dims == ("design", "sample")
    assert ds.Phi.dims == ("design", "phi", "sample")
    assert ds.params.dims == ("design", "param")
    assert ds.D.dims == ("design", "point", "point_to")
    assert ds.B.dims == ("topology", "body", "point")
    assert ds.graph_edges.dims == ("topology", "edge", "uv")
    for label in ("assembly", "lockup", "valid_runs", "branch_defect", "grashof", "design_topology",
                  "candidate"):
        assert ds[label].dims == ("design",)
    assert list(ds.point.values) == ["O2", "O4", "A", "B", "P"]
    assert list(ds.phi.values) == ["time", "motor"]
    assert ds.P.attrs["units"] == "mm" and ds.params.attrs["units"] == ["mm", "mm"]
    assert ds.attrs["seed"] == 0 and ds.attrs["mechc_version"] == mechc.__version__
    assert "param r2" in __import__("json").loads(ds.attrs["spec"])["topologies"][0]["source"]
    assert ds.attrs["command"].startswith("mechc sample ")
    assert "_done" not in ds


def test_same_seed_same_arrays_and_another_seed_others(family, tmp_path):
    a, b, c = tmp_path / "a.zarr", tmp_path / "b.zarr", tmp_path / "c.zarr"
    sample(family, "-n", 30, "--chunk", 8, "--method", "lhs", "--workers", 1, "-o", a)
    sample(family, "-n", 30, "--chunk", 8, "--method", "lhs", "--workers", 1, "-o", b)
    sample(family, "-n", 30, "--chunk", 8, "--method", "lhs", "--seed", 1, "--workers", 1,
           "-o", c)
    same(arrays(a), arrays(b))
    assert not np.array_equal(arrays(a)["params"], arrays(c)["params"])


@pytest.fixture(scope="module")
def cluster():
    """A real dask cluster on this machine: a scheduler on TCP, 127.0.0.1 only, and two
    workers (threads of this process, so that it starts in a second)."""
    distributed = pytest.importorskip("distributed")
    c = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                 protocol="tcp", host="127.0.0.1", dashboard_address=None)
    yield c
    c.close()


def test_a_local_cluster_gives_the_local_runs_arrays(family, tmp_path, cluster):
    local, remote = tmp_path / "l.zarr", tmp_path / "r.zarr"
    args = ["-n", 48, "--chunk", 8, "--keep", "valid"]
    sample(family, *args, "--workers", 1, "-o", local)
    sample(family, *args, "--scheduler", cluster.scheduler_address, "-o", remote)
    same(arrays(local), arrays(remote))
    local2, remote2 = tmp_path / "l2.zarr", tmp_path / "r2.zarr"
    sample(family, "-n", 40, "--chunk", 8, "--workers", 1, "-o", local2)
    sample(family, "-n", 40, "--chunk", 8, "--scheduler", cluster.scheduler_address,
           "-o", remote2)
    same(arrays(local2), arrays(remote2))


def test_two_local_worker_processes_give_one_workers_arrays(family, tmp_path):
    one, two = tmp_path / "1.zarr", tmp_path / "2.zarr"
    sample(family, "-n", 24, "--chunk", 6, "--method", "uniform", "--workers", 1, "-o", one)
    sample(family, "-n", 24, "--chunk", 6, "--method", "uniform", "--workers", 2, "-o", two)
    same(arrays(one), arrays(two))


def test_keep_valid_is_the_first_n_valid_candidates(family, tmp_path):
    """Against an independent draw of the candidates, simulated with the API."""
    from scipy.stats import qmc

    out = tmp_path / "v.zarr"
    sample(family, "-n", 25, "--chunk", 8, "--keep", "valid", "--workers", 1, "-o", out)
    ds = mechc.open_dataset(out)
    assert ds.sizes["design"] == 25 and bool(ds.valid.all())
    assert (ds.assembly.values == 2).all()
    engine = qmc.Sobol(2, scramble=True, rng=np.random.default_rng(
        np.random.SeedSequence([0, 0])))
    with pytest.warns(UserWarning):
        cand = np.array([10, 40]) + engine.random(200) * np.array([35, 50])
    m = mechc.load(out.parent / "family.mech")
    r = m.simulate(params={"r2": cand[:, 0], "r3": cand[:, 1]}, allow_partial=True)
    keep = np.flatnonzero(r.valid.all(axis=1))[:25]
    np.testing.assert_array_equal(ds.candidate.values, keep)
    np.testing.assert_array_equal(ds.params.values, cand[keep])
    np.testing.assert_allclose(ds.P.values, r.P[keep], atol=1e-9, rtol=0)


def test_keep_partly_and_the_invalid_fraction(family, tmp_path):
    out = tmp_path / "p.zarr"
    sample(family, "-n", 20, "--chunk", 8, "--keep", "partly", "--max-invalid-fraction", 0.5,
           "--workers", 1, "-o", out)
    ds = mechc.open_dataset(out)
    frac = 1 - ds.valid.values.mean(axis=1)
    assert ds.sizes["design"] == 20 and (frac <= 0.5).all() and (frac < 1).all()


def test_a_hopeless_filter_stops_with_m0681(tmp_path, capsys):
    f = tmp_path / "never.mech"
    # (a crank longer than 40 with this coupler, rocker and frame cannot turn all the way round)
    f.write_text(FAMILY.replace("r2 = 20 mm in 10 mm .. 45 mm", "r2 = 42 mm in 41 mm .. 45 mm")
                 .replace("r3 = 70 mm in 40 mm .. 90 mm", "r3 = 70 mm in 69 mm .. 70 mm"))
    out = tmp_path / "n.zarr"
    rc = main(["sample", "--color", "never", "-q", str(f), "-n", "10", "--chunk", "8",
               "--keep", "valid", "--max-candidates", "64", "--workers", "1", "-o", str(out)])
    err = capsys.readouterr().err
    assert rc == 1 and "error[M0681]" in err and "--max-candidates" in err, err
    assert "0 of 64 candidates" in err


def test_another_command_on_the_same_out_is_refused_unless_force(family, tmp_path, capsys):
    out = tmp_path / "f.zarr"
    sample(family, "-n", 8, "--workers", 1, "-o", out)
    before = arrays(out)
    capsys.readouterr()
    sample(family, "-n", 9, "--workers", 1, "-o", out, rc=1)
    err = capsys.readouterr().err
    assert "error[M0680]" in err and "--force" in err and "n: 8 there, 9 now" in err, err
    same(arrays(out), before)
    sample(family, "-n", 8, "--workers", 1, "-o", out)  # the same command: nothing to do
    same(arrays(out), before)
    sample(family, "-n", 9, "--workers", 1, "--force", "-o", out)
    assert arrays(out)["P"].shape[0] == 9


def test_an_out_that_is_not_a_dataset_is_never_replaced(family, tmp_path, capsys):
    out = tmp_path / "mine.zarr"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    sample(family, "-n", 8, "--workers", 1, "--force", "-o", out, rc=1)
    assert "error[M0680]" in capsys.readouterr().err
    assert (out / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize("args, words", [
    (["-n", "0"], "-n must be"),
    (["-n", "8", "--max-invalid-fraction", "2"], "--max-invalid-fraction must be"),
    (["-n", "10", "--method", "grid"], "m^2"),
    (["-n", "9", "--method", "grid", "--keep", "valid"], "grid has exactly N"),
    (["-n", "9", "--max-candidates", "100"], "limits a filtered run"),
    (["-n", "9", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "--workers"),
])
def test_usage_errors_exit_2(family, tmp_path, capsys, args, words):
    assert main(["sample", str(family), *args, "-o", str(tmp_path / "x.zarr")]) == 2
    assert words in capsys.readouterr().err
    assert main(["sample", str(family), "-n", "4", "-o", str(tmp_path / "x.npz")]) == 2


def test_grid_is_every_combination(family, tmp_path):
    out = tmp_path / "g.zarr"
    sample(family, "-n", 9, "--method", "grid", "--workers", 1, "-o", out)
    p = mechc.open_dataset(out).params.values
    want = [(a, b) for a in (10, 27.5, 45) for b in (40, 65, 90)]
    np.testing.assert_allclose(p, want)


def test_float32_halves_the_positions(family, tmp_path):
    a, b = tmp_path / "a.zarr", tmp_path / "b.zarr"
    sample(family, "-n", 16, "--workers", 1, "-o", a)
    sample(family, "-n", 16, "--workers", 1, "--dtype", "float32", "-o", b)
    pa, pb = arrays(a)["P"], arrays(b)["P"]
    assert pb.dtype == np.float32 and pa.dtype == np.float64
    np.testing.assert_allclose(pb, pa, rtol=1e-6, atol=1e-5)
    np.testing.assert_array_equal(arrays(a)["params"], arrays(b)["params"])


def _grashof(s: float, l: float, pq: float, shortest: int) -> str:
    if math.isclose(s + l, pq, rel_tol=1e-12):
        return "change-point"
    if s + l > pq:
        return "triple-rocker"
    return ["crank-rocker", "double-crank", "double-rocker", "rocker-crank"][shortest]


def test_labels_against_closed_forms(family, tmp_path):
    out = tmp_path / "f.zarr"
    sample(family, "-n", 40, "--workers", 1, "-o", out)
    ds = mechc.open_dataset(out)
    codes = ds.grashof.attrs["codes"]
    for d in range(40):
        r2, r3 = ds.params.values[d]
        lengths = [r2, 60.0, r3, 50.0]  # input, frame, coupler, output
        s, l = min(lengths), max(lengths)
        pq = sum(lengths) - s - l
        want = _grashof(s, l, pq, lengths.index(s))
        assert codes[ds.grashof.values[d]] == want, (d, lengths)
        v = ds.valid.values[d]
        assert ds.assembly.values[d] == (2 if v.all() else 1 if v.any() else 0)
        runs = int(v[0]) + int((~v[:-1] & v[1:]).sum())
        assert ds.valid_runs.values[d] == runs
        assert bool(ds.branch_defect.values[d]) == (runs > 1)
        falls = np.flatnonzero(v[:-1] & ~v[1:])
        assert ds.lockup.values[d] == (falls[0] + 1 if len(falls) else -1)


def test_several_topologies_renamed_copies_counted_once(family, tmp_path):
    renamed = (FAMILY.replace("O2", "G1").replace("O4", "G2").replace(" A ", " K ")
               .replace("(A,", "(K,").replace("[A,", "[K,").replace(", A]", ", K]")
               .replace("to A", "to K").replace("family", "copy"))
    folder = tmp_path / "shapes"
    folder.mkdir()
    (folder / "a_family.mech").write_text(FAMILY)
    (folder / "b_copy.mech").write_text(renamed)
    (folder / "c_slider.mech").write_text(SLIDER)
    out = tmp_path / "t.zarr"
    sample(folder, "-n", 6, "--chunk", 4, "--workers", 1, "-o", out)
    ds = mechc.open_dataset(out)
    assert ds.sizes["design"] == 18 and ds.sizes["topology"] == 3
    assert ds.design_topology.values.tolist() == [0] * 6 + [1] * 6 + [2] * 6
    assert ds.topology_class.values.tolist() == [0, 0, 2]
    assert ds.attrs["distinct_topologies"] == 2
    assert list(ds.param.values) == ["r2", "r3", "r"]
    assert np.isnan(ds.params.values[:12, 2]).all() and np.isnan(ds.params.values[12:, :2]).all()
    for d in (0, 7, 13):  # each topology's rows are its own designs, simulated alone
        t = int(ds.design_topology.values[d])
        top = __import__("json").loads(ds.attrs["topologies"])[t]
        m = mechc.load(folder / sorted(p.name for p in folder.iterdir())[t])
        row = ds.params.values[d]
        params = {n: [row[list(ds.param.values).index(n)]] for n in top["params"]}
        alone = m.simulate(params=params, allow_partial=True)
        n = len(top["points"])
        np.testing.assert_allclose(ds.P.values[d, :, :n], alone.P[0], atol=1e-9, rtol=0)
        assert np.isnan(ds.P.values[d, :, n:]).all()


SLIDER = textwrap.dedent("""\
    mechanism slider {
        param r = 25 mm in 20 mm .. 30 mm
        ground O  = (0, 0)
        ground R1 = (40, 0)
        ground R2 = (140, 0)
        joint  A  = polar(r, 60 deg)
        joint  C  = intersect(circle(A, 90), line(R1, R2), near (100, 0))
        link crank = [O, A]
        link rod   = [A, C]
        slot rail on ground from R1 to R2 carries C
        drive motor rotary at O from ground to A { speed 60 rpm }
        simulate { duration 1 s  steps 24 }
    }
    """)


def test_to_networkx_and_renamed_topologies(family):
    from mechc.compiler.graph_export import same_topology, topology_hash

    m = mechc.load(family)
    a = next(a for a in m.result.analyses if a.model is m.model)
    g = a.to_networkx()
    assert g.number_of_nodes() == 5 and g.number_of_edges() == len(a.graph.edges)
    kinds = sorted(k for _, _, k in g.edges(data="kind"))
    assert kinds.count("dynamic") == 1 and kinds.count("static") == len(kinds) - 1
    assert {g.nodes[v]["name"] for v in g if g.nodes[v]["kind"] == "ground"} == {"O2", "O4"}
    other = mechc.loads(FAMILY.replace("O4", "Q").replace("family", "other"))
    b = next(x for x in other.result.analyses if x.model is other.model)
    assert topology_hash(a.graph) == topology_hash(b.graph)
    assert same_topology(a.graph, b.graph)
    slider = mechc.load("examples/slider_crank.mech")
    c = next(x for x in slider.result.analyses if x.model is slider.model)
    assert not same_topology(a.graph, c.graph)


def test_the_codec_changes_the_bytes_on_disk_not_the_arrays(family, tmp_path):
    import zarr

    runs = {}
    for codec in ("lz4", "zstd", "none"):
        out = tmp_path / f"{codec}.zarr"
        sample(family, "-n", 12, "--codec", codec, "--workers", 1, "-o", out)
        runs[codec] = arrays(out)
        cfg = zarr.open_group(str(out), mode="r")["P"].metadata.to_dict()["codecs"]
        names = [c["name"] for c in cfg]
        assert names[:2] == ["transpose", "bytes"], cfg  # (encoded in the runtime's order)
        assert (codec == "none") == (len(cfg) == 2), cfg
        if codec != "none":
            assert cfg[2]["configuration"]["cname"] == codec, cfg
    same(runs["lz4"], runs["zstd"])
    same(runs["lz4"], runs["none"])


def test_the_progress_on_a_terminal_and_in_a_log(monkeypatch, capsys):
    import io
    import types

    from mechc.cli import sample as command

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    events = [{"event": "start", "chunks": 2, "todo": 2, "designs": 20, "filtered": True},
              {"event": "stage", "kept_total": 5, "wanted": 20, "chunk": 0, "topology": 0,
               "kept": 5, "candidates": 10},
              {"event": "chunk", "done": 1, "designs": 10, "always": 10, "partly": 0,
               "never": 0, "chunk": 0}]
    monkeypatch.setattr("sys.stderr", Terminal())
    bar = command._Progress(types.SimpleNamespace(quiet=False), "x.zarr")
    for e in events:
        bar(e)
    assert bar.bar is not None
    bar.close()
    monkeypatch.undo()
    log = command._Progress(types.SimpleNamespace(quiet=False), "x.zarr")
    for e in events:
        log(e)
    err = capsys.readouterr().err.splitlines()
    assert err == ["mechc: candidates 0 of topology 0: 5 of 10 kept (5 of 20)",
                   "mechc: chunk 1/2 written (10 designs: 10 assemble always, 0 partly, "
                   "0 never)"]


def test_open_dataset_refuses_what_is_not_a_finished_dataset(family, tmp_path):
    from mechc.dataset.reading import DatasetError
    from mechc.dataset.store import set_state

    with pytest.raises(DatasetError, match="no such dataset"):
        mechc.open_dataset(tmp_path / "nothing.zarr")
    (tmp_path / "file.zarr").write_text("x")
    with pytest.raises(DatasetError, match="is a file"):
        mechc.open_dataset(tmp_path / "file.zarr")
    out = tmp_path / "f.zarr"
    sample(family, "-n", 8, "--chunk", 4, "--workers", 1, "-o", out)
    set_state(str(out), "ready")  # (as a run that was stopped looks)
    with pytest.raises(DatasetError, match="did not finish"):
        mechc.open_dataset(out)
    assert mechc.open_dataset(out, incomplete=True).sizes["design"] == 8
    sample(family, "-n", 8, "--chunk", 4, "--workers", 1, "-o", out)  # completes it
    assert mechc.open_dataset(out).attrs["state"] == "complete"


def test_a_larger_candidate_limit_goes_on_from_the_candidates_tried(tmp_path, capsys):
    f = tmp_path / "rare.mech"  # (cranks up to 40 mm turn fully here: about 1 in 6 passes)
    f.write_text(FAMILY.replace("r2 = 20 mm in 10 mm .. 45 mm", "r2 = 39 mm in 39 mm .. 45 mm"))
    out, fresh = tmp_path / "o.zarr", tmp_path / "fresh.zarr"
    args = [f, "-n", 12, "--chunk", 8, "--keep", "valid", "--workers", 1]
    sample(*args, "--max-candidates", 16, "-o", out, rc=1)
    assert "error[M0681]" in capsys.readouterr().err
    sample(*args, "--max-candidates", 4000, "-o", out)
    sample(*args, "--max-candidates", 4000, "-o", fresh)
    same(arrays(out), arrays(fresh))
    assert bool(mechc.open_dataset(out).valid.all())


def test_the_backend_is_chosen_once_for_the_whole_run(family, tmp_path, monkeypatch):
    """A run whose whole work pays for the compiled kernels runs every chunk compiled (each
    chunk alone is too small: its own "auto" ran numpy), records it, and gives the numpy
    run's bytes (closed forms: the same bits on both backends); $MECHC_BACKEND is obeyed."""
    import zarr

    from mechc.runtime import compiled

    if not compiled.available():
        pytest.skip("numba is not installed")
    monkeypatch.setattr(compiled, "AUTO_COMPILE", 1)  # (this small run "pays" for them)
    monkeypatch.setattr(compiled, "AUTO_DISK", 1)
    runs = []
    setup = compiled.setup
    monkeypatch.setattr(compiled, "setup", lambda *a, **k: runs.append(a[2]) or setup(*a, **k))
    a, b = tmp_path / "a.zarr", tmp_path / "b.zarr"
    sample(family, "-n", 40, "--chunk", 16, "--workers", 1, "-o", a)
    assert zarr.open_group(str(a), mode="r").attrs["mechc"]["backends"] == ["compiled"]
    assert runs == [1, 16, 16, 8]  # (the kernels loaded once, then each chunk compiled)
    monkeypatch.setenv("MECHC_BACKEND", "numpy")
    sample(family, "-n", 40, "--chunk", 16, "--workers", 1, "-o", b)
    assert zarr.open_group(str(b), mode="r").attrs["mechc"]["backends"] == ["numpy"]
    same(arrays(a), arrays(b))
