"""`mechc run` and `mechc plan`: the result file, failures, partial runs, CSV."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

import mechc
from mechc.cli import main

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
LOCKUP = """# crank 40, coupler 45, rocker 30: not Grashof
mechanism lockup {
    ground O2 = (0, 0)
    ground O4 = (60, 0)
    joint  A  = (0, 40)
    joint  B  = intersect(circle(A, 45), circle(O4, 30), left)
    link crank   = [O2, A]
    link coupler = [A, B]
    link rocker  = [O4, B]
    drive m rotary at O2 from ground to A { speed 60 rpm }
}
"""


def test_run_writes_the_result_file(tmp_path, capsys):
    out = tmp_path / "fourbar.npz"
    assert main(["run", str(EXAMPLES / "fourbar.mech"), "-o", str(out), "--steps", "90"]) == 0
    with np.load(out) as f:
        names = list(f["point_names"])
        assert f["P"].shape == (90, len(names), 2)
        assert names == ["O2", "O4", "A", "B", "P"]
        assert f["Phi"].shape == (2, 90)
        assert np.allclose(f["Phi"][0], np.arange(90) / 90)
        assert list(f["drive_names"]) == ["motor"]
        assert f["valid"].all()
        assert f["B"].shape == (4, 5) and f["D"].shape == (5, 5)
        assert f["S"].shape == (0, 4) and f["I"].tolist() == [[0, -1, 0, 2]]
        assert f["W"].shape == (0, 8) and f["wheel_angles"].shape == (90, 0)
        meta = json.loads(str(f["metadata"]))
        assert meta["length_unit"] == "mm" and meta["mechanism"] == "fourbar"
        assert meta["mechc_version"] == mechc.__version__
    assert "fourbar" in capsys.readouterr().out


def test_duration_and_steps_override_the_file(tmp_path):
    out = tmp_path / "r.npz"
    assert main(["run", str(EXAMPLES / "fourbar.mech"), "-o", str(out), "--steps", "10",
                 "--duration", "2", "-q"]) == 0
    with np.load(out) as f:
        assert np.allclose(f["Phi"][0], np.arange(10) * 0.2)
        # 60 rpm from the sketched 90 degrees
        assert np.allclose(f["Phi"][1], np.pi / 2 + 2 * np.pi * np.arange(10) * 0.2)


def test_a_lockup_stops_with_a_diagnostic_and_writes_nothing(tmp_path, capsys):
    src = tmp_path / "lockup.mech"
    src.write_text(LOCKUP)
    out = tmp_path / "out.npz"
    assert main(["run", str(src), "-o", str(out), "--color", "never"]) == 1
    err = capsys.readouterr().err
    assert "error[M0601]: at t = 0.0166667 s (sample 6) the coupler (45 mm) and rocker (30 mm)"\
           " cannot reach from A to O4, 75.5098 mm apart" in err
    assert f"{src}:6:5" in err and "help:" in err
    assert not out.exists() and list(tmp_path.iterdir()) == [src]


def test_allow_partial_writes_nan_and_valid_false(tmp_path):
    src = tmp_path / "lockup.mech"
    src.write_text(LOCKUP)
    out = tmp_path / "out.npz"
    assert main(["run", str(src), "-o", str(out), "--allow-partial", "-q"]) == 0
    with np.load(out) as f:
        valid = f["valid"]
        assert valid[:6].all() and not valid[6]
        assert np.isnan(f["P"][~valid]).all() and np.isfinite(f["P"][valid]).all()
        # a crank angle th assembles while |A O4| <= 75: cos(th) >= (40² + 60² - 75²) / 4800
        th = f["Phi"][1]
        assert np.array_equal(valid, np.cos(th) >= (40 ** 2 + 60 ** 2 - 75 ** 2) / 4800)


def test_check_also_runs_the_schedule(tmp_path, capsys):
    src = tmp_path / "lockup.mech"
    src.write_text(LOCKUP)
    assert main(["check", str(src), "--color", "never"]) == 1
    assert "M0601" in capsys.readouterr().err


def test_csv_is_tidy(tmp_path):
    out = tmp_path / "r.csv"
    assert main(["run", str(EXAMPLES / "fourbar.mech"), "-o", str(out), "--steps", "4",
                 "--format", "csv", "-q"]) == 0
    assert [p.name for p in tmp_path.iterdir()] == ["r.csv"]  # instead of the .npz
    rows = list(csv.reader(out.open()))
    assert rows[0] == ["time", "point", "x", "y"]
    assert len(rows) == 1 + 4 * 5
    assert rows[1][:2] == ["0", "O2"]


def test_usage_errors(tmp_path):
    assert main(["run", "nope.mech"]) == 2
    assert main(["run", str(EXAMPLES / "fourbar.mech"), "-o", str(tmp_path / "x.txt")]) == 2
    assert main(["run", str(EXAMPLES / "fourbar.mech"), "--steps", "0"]) == 2


def test_rolling_inside_a_numeric_block_runs(tmp_path):
    for name in ("wheel_linkage_1", "wheel_linkage_2"):
        out = tmp_path / f"{name}.npz"
        assert main(["run", str(EXAMPLES / f"{name}.mech"), "-o", str(out), "-q"]) == 0
        with np.load(out) as f:
            assert f["valid"].all() and np.isfinite(f["wheel_angles"]).all()


def test_gears_run_and_write_wheel_angles(tmp_path):
    out = tmp_path / "p.npz"
    assert main(["run", str(EXAMPLES / "planetary.mech"), "-o", str(out), "-q"]) == 0
    with np.load(out) as f:
        assert list(f["wheel_names"]) == ["sun", "planet", "ring"]
        assert f["wheel_angles"].shape == (f["P"].shape[0], 3)
        assert np.all(f["wheel_angles"][0] == 0) or np.allclose(f["wheel_angles"][0], 0)
        assert f["W"].shape == (2, 8)


def test_plan_prints_the_solving_path(capsys):
    assert main(["plan", str(EXAMPLES / "jansen_leg.mech")]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0] == "solving path of `jansen_leg`: 6 steps"
    assert "turned by drive `motor` about O" in out and "circle–circle" in out
    assert main(["plan", str(EXAMPLES / "class3_triad.mech"), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["schema"] == 5 and any(s["kind"] == "numeric" for s in data["steps"])


def test_api_example():
    m = mechc.load(EXAMPLES / "fourbar.mech")
    r = m.simulate(steps=8, duration=1.0)
    assert r.P.shape == (8, 5, 2) and r.point("B").shape == (8, 2)
    assert r.Phi.shape == (2, 8)
    with pytest.raises(KeyError):
        r.point("nope")
    with pytest.raises(mechc.SimulationError) as exc:
        mechc.loads(LOCKUP).simulate()
    assert "M0601" in str(exc.value)
    with pytest.raises(mechc.MechcError):
        mechc.loads("mechanism m { ground O = (0, 0) link l = [O, X] }")


def test_run_into_a_missing_folder_is_m0702_not_a_usage_error(tmp_path, capsys):
    # (the user's environment: exit 1 with a coded error; tests/test_faults.py has the rest)
    assert main(["run", str(EXAMPLES / "fourbar.mech"), "-o",
                 str(tmp_path / "nope" / "x.npz")]) == 1
    assert "error[M0702]" in capsys.readouterr().err


def test_result_files_get_ordinary_permissions(tmp_path):
    import os
    out = tmp_path / "r.npz"
    assert main(["run", str(EXAMPLES / "fourbar.mech"), "-o", str(out), "-q"]) == 0
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask


def test_api_rejects_bad_steps_and_out_of_range_designs():
    m = mechc.load(EXAMPLES / "drag_link.mech")
    with pytest.raises(ValueError):
        m.simulate(steps=0)
    with pytest.raises(ValueError):
        m.simulate(duration=-1.0)
    with pytest.raises(ValueError, match="outside its range"):
        m.simulate(steps=8, params={"input_len": [4.0, 9.0]})
    with pytest.raises(mechc.MechcError) as exc:
        mechc.loads("param a = 1 mm\n")
    assert "M0006" in str(exc.value)


def test_sigterm_while_writing_leaves_no_temporary_and_exits_143(tmp_path):
    """SIGTERM (timeout, CI runners, docker stop) unwinds like Ctrl-C: the file being written
    is removed with its temporary, and the exit status says so (128 + 15)."""
    import signal
    import subprocess
    import sys
    import time

    src = tmp_path / "fourbar.mech"
    src.write_text((Path(__file__).resolve().parents[1] / "examples" / "fourbar.mech").read_text())
    argv = [sys.executable, "-m", "mechc", "animate", str(src), "-o", str(tmp_path / "out.gif"),
            "--steps", "1440", "--frames", "1440", "-q"]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=tmp_path)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        if any(p.name.startswith(".out.gif.") for p in tmp_path.iterdir()):
            break
        time.sleep(0.01)
    assert proc.poll() is None, "the animation finished before it could be interrupted"
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert b"terminated" in err and b"Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fourbar.mech"]
