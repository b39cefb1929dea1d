"""`mechc sample`'s speed-ups kept honest (issue 15): the Sobol and Latin-hypercube plans,
computed in numpy so that a run never imports ``scipy.stats``, are scipy's own points
(hypothesis over dimensions, seeds and ranges of points); a run does not import scipy.stats;
the default engine (forked worker processes) gives the arrays of one in-process worker and a
worker that dies mid-chunk is reported in one line, the same command completing the dataset.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mechc.cli import main
from mechc.dataset.sampling import SOBOL_MAX, _seed, latin_hypercube, sobol

FAMILY = textwrap.dedent("""\
    mechanism family {
        param r2 = 20 mm in 10 mm .. 45 mm
        param r3 = 70 mm in 40 mm .. 90 mm
        ground O2 = (0, 0)
        ground O4 = (60, 0)
        joint  A  = polar(r2, 90 deg)
        joint  B  = intersect(circle(A, r3), circle(O4, 50), left)
        link crank   = [O2, A]
        link coupler = [A, B]
        link rocker  = [O4, B]
        drive motor rotary at O2 from ground to A { speed 60 rpm }
        simulate { duration 1 s  steps 12 }
    }
    """)


@settings(max_examples=60, deadline=None)
@given(d=st.integers(1, 12), seed=st.integers(0, 2**63 - 1), t=st.integers(0, 5),
       start=st.one_of(st.integers(0, 3000), st.integers(0, SOBOL_MAX - 70)),
       count=st.integers(0, 64))
def test_sobol_is_scipys_scrambled_sequence(d, seed, t, start, count):
    from scipy.stats import qmc

    engine = qmc.Sobol(d, scramble=True, rng=_seed(seed, t))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if start:
            engine.fast_forward(start)
        want = engine.random(count)
    got = sobol(d, (seed, t), start, start + count)
    assert got.shape == want.shape
    assert got.tobytes() == want.tobytes()


@settings(max_examples=40, deadline=None)
@given(d=st.integers(1, 12), seed=st.integers(0, 2**63 - 1), chunk=st.integers(0, 9),
       n=st.integers(1, 300))
def test_latin_hypercube_is_scipys(d, seed, chunk, n):
    from scipy.stats import qmc

    from mechc.dataset.sampling import _spawned

    want = qmc.LatinHypercube(d, scramble=True, rng=_seed(seed, 0, chunk)).random(n)
    assert latin_hypercube(d, _spawned(seed, 0, chunk), n).tobytes() == want.tobytes()


def test_sobol_refuses_points_past_its_bits():
    with pytest.raises(ValueError):
        sobol(2, (0, 0), SOBOL_MAX - 1, SOBOL_MAX + 1)


def test_a_run_does_not_import_scipy_stats(tmp_path):
    f = tmp_path / "family.mech"
    f.write_text(FAMILY)
    for method in ("sobol", "lhs"):
        out = tmp_path / f"{method}.zarr"
        code = ("import sys\nfrom mechc.cli import main\n"
                f"rc = main(['sample', '-q', {str(f)!r}, '-n', '20', '--chunk', '8', "
                f"'--method', {method!r}, '--workers', '1', '-o', {str(out)!r}])\n"
                "print(rc, 'scipy.stats' in sys.modules)\n")
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           timeout=120)
        assert r.stdout.split() == ["0", "False"], r.stderr


def _arrays(path):
    import zarr

    g = zarr.open_group(str(path), mode="r")
    return {k: np.asarray(g[k][...]) for k in g.array_keys()}


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="forked workers: Linux")
def test_the_default_engine_forks_workers_that_give_one_workers_arrays(tmp_path):
    f = tmp_path / "family.mech"
    f.write_text(FAMILY)
    args = ["sample", "-q", str(f), "-n", "40", "--chunk", "6"]
    assert main([*args, "--workers", "1", "-o", str(tmp_path / "one.zarr")]) == 0
    assert main([*args, "-o", str(tmp_path / "default.zarr")]) == 0  # (every core)
    assert main([*args, "--keep", "valid", "--workers", "1",
                 "-o", str(tmp_path / "kv1.zarr")]) == 0
    assert main([*args, "--keep", "valid", "--workers", "2",
                 "-o", str(tmp_path / "kv2.zarr")]) == 0
    for x, y in (("one", "default"), ("kv1", "kv2")):
        a, b = _arrays(tmp_path / f"{x}.zarr"), _arrays(tmp_path / f"{y}.zarr")
        assert a.keys() == b.keys()
        for k in a:
            assert a[k].tobytes() == b[k].tobytes(), (x, k)


def _dies_at_chunk_5(ctx_json: str, j: int) -> dict:
    from mechc.dataset import work

    if j == 5:
        os._exit(9)  # (as a worker killed by the OOM killer)
    return work.run_chunk(ctx_json, j)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="forked workers: Linux")
def test_a_worker_that_dies_is_one_line_and_the_same_command_completes(tmp_path, capsys,
                                                                        monkeypatch):
    f = tmp_path / "family.mech"
    f.write_text(FAMILY)
    out = tmp_path / "d.zarr"
    args = ["sample", "-q", "--color", "never", str(f), "-n", "40", "--chunk", "4",
            "--workers", "2", "-o", str(out)]
    import mechc.dataset.build as build

    monkeypatch.setattr(build, "run_chunk", _dies_at_chunk_5)
    assert main(args) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "worker process ended" in err, err
    monkeypatch.undo()
    assert main(args) == 0
    assert main(["sample", "-q", str(f), "-n", "40", "--chunk", "4", "--workers", "1",
                 "-o", str(tmp_path / "ref.zarr")]) == 0
    a, b = _arrays(out), _arrays(tmp_path / "ref.zarr")
    for k in a:
        assert a[k].tobytes() == b[k].tobytes(), k
