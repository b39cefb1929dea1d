"""The Python API's contract on bad arguments, batches of designs and runs too big for memory
(issue 12: the Python API, items 2 and 8).

- Every public function and method of docs/api.md checks its arguments as the CLI checks its
  flags and raises TypeError / ValueError (or mechc's own errors) with a message in the docs'
  words, never a raw error from deep inside (AttributeError, numpy's shape errors, MemoryError).
- A batch design gets the model checks of a single run; NaN appears only where ``valid`` is
  false, always with a reason (``metadata["invalid_designs"]``), and without allow_partial a
  rejected design raises a SimulationError that names it and its params.
- A run whose arrays would not fit in memory is refused before anything is allocated (M0610),
  and the API and the CLI share the file's cap on steps.

Numbers are checked against closed forms, not against mechc's earlier output.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

import mechc
import mechc.simulate as sim
from mechc.cli import main
from mechc.compiler.drives import MAX_STEPS

ROOT = Path(__file__).resolve().parent.parent
EX = ROOT / "examples"

FAMILY = """
param r2 = 20 mm
mechanism family {
    param r3    = 70 mm
    param start = 90 deg
    ground O2 = (0, 0)
    ground O4 = (60, 0)
    joint  A  = polar(r2, start)
    joint  B  = intersect(circle(A, r3), circle(O4, 50), left)
    link crank   = [O2, A]
    link coupler = [A, B]
    link rocker  = [O4, B]
    drive motor rotary at O2 from ground to A { speed 60 rpm }
}
"""

#: a slider-crank whose pin C is lifted `off` above the rail: a file with off = 5 is an error
#: (M0509, the pin is off its slot's line); the same value as a design must be one too
RAIL = """
mechanism rail {
    param off = 0 mm
    ground O  = (0, 0)
    ground R1 = (40, 0)
    ground R2 = (140, 0)
    joint  A  = polar(25, 60 deg)
    joint  C  = intersect(circle(A, 90), line(R1 + (0, off), R2 + (0, off)), near (100, 0))
    link crank = [O, A]
    link rod   = [A, C]
    slot guide on ground from R1 to R2 carries C
    drive motor rotary at O from ground to A { speed 600 rpm }
}
"""


@pytest.fixture(scope="module")
def fourbar():
    return mechc.load(EX / "fourbar.mech")


@pytest.fixture(scope="module")
def family():
    return mechc.loads(FAMILY, name="family.mech")


@pytest.fixture(scope="module")
def one(fourbar):
    return fourbar.simulate(steps=4)


@pytest.fixture(scope="module")
def batch(family):
    return family.simulate(steps=4, params={"r2": [15.0, 20.0]})


# ---- arguments --------------------------------------------------------------------------------

BAD_SIMULATE = [
    ({"steps": 2.5}, TypeError, "steps must be a whole number"),
    ({"steps": 10.0}, TypeError, "steps must be a whole number"),
    ({"steps": True}, TypeError, "steps must be a whole number"),
    ({"steps": "10"}, TypeError, "steps must be a whole number"),
    ({"steps": np.float64(4)}, TypeError, "steps must be a whole number"),
    ({"steps": 0}, ValueError, "steps must be at least 1"),
    ({"steps": -3}, ValueError, "steps must be at least 1"),
    ({"steps": 10**12}, ValueError, "more than mechc runs at once (50,000,000)"),
    ({"steps": MAX_STEPS + 1}, ValueError, "more than mechc runs at once"),
    ({"duration": "1"}, TypeError, "duration must be a number of seconds"),
    ({"duration": True}, TypeError, "duration must be a number of seconds"),
    ({"duration": None, "steps": [4]}, TypeError, "steps must be a whole number"),
    ({"duration": 0}, ValueError, "duration must be positive"),
    ({"duration": -1.0}, ValueError, "duration must be positive"),
    ({"duration": math.nan}, ValueError, "duration must be positive and finite"),
    ({"duration": math.inf}, ValueError, "duration must be positive and finite"),
    ({"allow_partial": "no"}, TypeError, "allow_partial must be True or False"),
    ({"allow_partial": 0}, TypeError, "allow_partial must be True or False"),
    ({"check_ranges": None}, TypeError, "check_ranges must be True or False"),
]


@pytest.mark.parametrize("kwargs, error, words", BAD_SIMULATE,
                         ids=[repr(k) for k, _, _ in BAD_SIMULATE])
def test_simulate_arguments_are_checked(fourbar, kwargs, error, words):
    kwargs = {"steps": 4, **kwargs}
    with pytest.raises(error, match=re.escape(words)):
        fourbar.simulate(**kwargs)


def test_numpy_numbers_are_accepted(fourbar):
    r = fourbar.simulate(steps=np.int64(8), duration=np.float64(2.0),
                         allow_partial=np.bool_(False))
    assert r.P.shape == (8, 5, 2)
    assert r.times.tolist() == [k * 0.25 for k in range(8)]  # t_k = k duration / steps


BAD_PARAMS = [
    ([1, 2], TypeError, "params must be a dict of param name → values"),
    ({"r2": [[15.0, 20.0]]}, ValueError, "not an array of shape (1, 2)"),
    ({"r2": np.ones((2, 2))}, ValueError, "a flat sequence, one number per design"),
    ({"r2": []}, ValueError, "params give no designs"),
    ({}, ValueError, "params is empty"),
    ({"r2": [15.0, math.nan]}, ValueError, "design 1: `r2` = nan is not a finite number"),
    ({"r2": [math.inf]}, ValueError, "design 0: `r2` = inf is not a finite number"),
    ({"r2": ["20"]}, TypeError, "the values must be numbers"),
    ({"r2": "20"}, TypeError, "the values must be numbers"),
    ({"r2": [True, False]}, TypeError, "the values must be numbers"),
    ({"r2": [15, None]}, TypeError, "the values must be numbers"),
    ({3: [15.0]}, TypeError, "params are named by strings"),
    ({"rocker": [50.0]}, ValueError, "`family` has no param `rocker`"),
    ({"r2": [15, 20], "r3": [70]}, ValueError, "every param needs the same number of designs"),
]


@pytest.mark.parametrize("params, error, words", BAD_PARAMS,
                         ids=[repr(p) for p, _, _ in BAD_PARAMS])
def test_params_are_checked(family, params, error, words):
    with pytest.raises(error, match=re.escape(words)):
        family.simulate(steps=4, params=params)


def test_load_and_loads_arguments(tmp_path):
    with pytest.raises(TypeError, match="decode it first"):
        mechc.loads(b"mechanism m {}")
    with pytest.raises(TypeError, match="load takes a file's path"):
        mechc.load(None)
    with pytest.raises(TypeError, match="use loads"):
        mechc.load(b"examples/fourbar.mech")
    with pytest.raises(TypeError, match="name must be a str"):
        mechc.loads(FAMILY, name=3)
    with pytest.raises(TypeError, match="mechanism must be a mechanism's name"):
        mechc.load(EX / "fourbar.mech", mechanism=0)
    with pytest.raises(TypeError, match="mechanism must be a mechanism's name"):
        mechc.loads(FAMILY, mechanism=["family"])
    with pytest.raises(KeyError, match="no mechanism `nope`; the file has `fourbar`"):
        mechc.load(EX / "fourbar.mech", mechanism="nope")
    with pytest.raises(mechc.MechcError, match="M0008"):
        mechc.load(tmp_path)  # a folder


def test_result_methods_check_their_arguments(one, batch, tmp_path):
    with pytest.raises(IsADirectoryError, match="is a folder: give the file's name"):
        one.save(tmp_path)
    with pytest.raises(IsADirectoryError, match="is a folder"):
        one.save_csv(tmp_path)
    with pytest.raises(IsADirectoryError, match="is a folder"):
        batch.save(tmp_path)
    with pytest.raises(FileNotFoundError, match=r"no folder .* to write `r\.npz` in"):
        one.save(tmp_path / "missing" / "r.npz")
    with pytest.raises(ValueError, match=r"must end in \.npz"):
        one.save(tmp_path / "r.csv")
    with pytest.raises(ValueError, match=r"must end in \.csv"):
        one.save_csv(tmp_path / "r.npz")
    with pytest.raises(TypeError, match="save takes a file's path"):
        one.save(None)
    assert list(tmp_path.iterdir()) == []  # nothing written, no temporary left
    assert one.save(tmp_path / "r.npz").is_file()
    with pytest.raises(TypeError, match="a point is named by a str"):
        one.point(3)
    with pytest.raises(KeyError, match="no point `Q`"):
        one.point("Q")
    with pytest.raises(TypeError, match="t must be a time in s"):
        one.plot(t="a")
    with pytest.raises(ValueError, match="t must be a finite time"):
        one.plot(t=math.nan)
    with pytest.raises(ValueError, match="fps must be at least"):
        one.animate(fps=-1)
    with pytest.raises(ValueError, match="loop must be 0"):
        one.animate(loop=-2)
    with pytest.raises(IndexError, match=re.escape("no design 5: there are 2 (0 .. 1)")):
        batch[5]
    with pytest.raises(IndexError, match="no design -3"):
        batch.design(-3)
    with pytest.raises(TypeError, match="a design is chosen by its index"):
        batch["a"]
    with pytest.raises(TypeError, match="a design is chosen by its index"):
        batch.design(1.0)
    with pytest.raises(IndexError, match="no design 3"):
        batch.plot(design=3)
    assert batch[-1].metadata["design"] == 1
    assert batch[np.int64(0)].metadata["params"]["r2"] == 15.0


# ---- param ranges --------------------------------------------------------------------------------

def test_ranges_are_enforced_unless_widened():
    link = mechc.load(EX / "drag_link.mech")  # input_len in 3.8 .. 4.2 cm
    with pytest.raises(ValueError, match=r"design 1: `input_len` = 4\.5 is outside its range "
                                         r"3\.8 \.\. 4\.2 \(pass check_ranges=False"):
        link.simulate(steps=8, params={"input_len": [4.0, 4.5]})
    wide = link.simulate(steps=8, params={"input_len": [4.0, 4.5]}, check_ranges=False)
    # the input crank's length is the design's value at every sample (a closed form)
    sketch = link.model
    drive = sketch.drives[0]
    pivot, tip = drive.points[1], drive.points[2]
    length = np.linalg.norm(wide.P[:, :, tip] - wide.P[:, :, pivot], axis=-1)
    assert wide.valid.all()
    np.testing.assert_allclose(length, [[4.0] * 8, [4.5] * 8], rtol=1e-12)  # in cm


# ---- batches: the model checks of a single run, per design ---------------------------------------

def test_a_design_that_a_single_run_rejects_is_rejected():
    with pytest.raises(mechc.MechcError) as single:
        mechc.loads(RAIL.replace("param off = 0 mm", "param off = 5 mm"))
    assert [d.code for d in single.value.diagnostics] == ["M0509"]
    rail = mechc.loads(RAIL)
    with pytest.raises(mechc.SimulationError) as exc:
        rail.simulate(steps=8, params={"off": [0.0, 5.0]})
    (diag,) = exc.value.diagnostics
    assert diag.code == "M0509"
    assert diag.message.startswith("design 1 (`off` = 5): ")
    assert "allow_partial=True" in diag.help
    kept = rail.simulate(steps=8, params={"off": [0.0, 5.0]}, allow_partial=True)
    assert kept.valid[0].all() and not kept.valid[1].any()
    assert np.isnan(kept.P[1]).all() and np.isfinite(kept.P[0]).all()
    (why,) = kept.metadata["invalid_designs"]
    assert why["design"] == 1 and why["params"] == {"off": 5.0} and why["code"] == "M0509"
    # design 0 is the file's: C on the rail at distance sqrt(90² - Ay²) + Ax from O
    a = kept.point("A")[0]
    c = kept.point("C")[0]
    np.testing.assert_allclose(c[:, 0], a[:, 0] + np.sqrt(90.0**2 - a[:, 1]**2), atol=1e-9)
    np.testing.assert_allclose(c[:, 1], 0.0, atol=1e-12)


def test_a_degenerate_design_is_rejected_not_nan():
    """span = 0 puts O4 on O2 and B on A: the file's plan places the platform from A and B,
    which then say nothing about its turn (before: NaN positions in samples marked valid)."""
    par = mechc.load(EX / "parallelogram.mech")
    with pytest.raises(mechc.SimulationError) as exc:
        par.simulate(steps=16, params={"span": [80.0, 0.0]})
    (diag,) = exc.value.diagnostics
    assert diag.message.startswith("design 1 (`span` = 0): `P` cannot be placed")
    assert "from A, B" in diag.notes[0]
    b = par.simulate(steps=16, params={"span": [80.0, 0.0]}, allow_partial=True)
    assert b.valid[0].all() and not b.valid[1].any() and np.isnan(b.P[1]).all()
    assert [r["design"] for r in b.metadata["invalid_designs"]] == [1]
    # design 0 against the closed form: A = 30 (cos θ, sin θ), θ = 90° + 60° sin(180°/s · t),
    # B = A + (80, 0), P = (A + B) / 2 + (0, 20)
    t = b.Phi[0, 0]
    th = np.radians(90 + 60 * np.sin(np.radians(180) * t))
    a = 30 * np.stack([np.cos(th), np.sin(th)], axis=-1)
    np.testing.assert_allclose(b.point("A")[0], a, atol=1e-9)
    np.testing.assert_allclose(b.point("B")[0], a + [80, 0], atol=1e-9)
    np.testing.assert_allclose(b.point("P")[0], a + [40, 20], atol=1e-6)


def test_a_design_that_needs_another_plan_is_rejected():
    """walker.mech with crank_radius = 0: the file's plan does not fit (a raw PlanError
    before)."""
    walker = mechc.load(EX / "walker.mech")
    with pytest.raises(mechc.SimulationError, match=r"design 1 \(`crank_radius` = 0\)"):
        walker.simulate(steps=8, params={"crank_radius": [15.0, 0.0]})
    b = walker.simulate(steps=8, params={"crank_radius": [15.0, 0.0]}, allow_partial=True)
    assert b.valid[0].all() and not b.valid[1].any()
    assert np.isfinite(b.P[0]).all() and np.isnan(b.P[1]).all()
    assert [r["design"] for r in b.metadata["invalid_designs"]] == [1]


@pytest.mark.parametrize("path, param", [("belt_drive.mech", "r1"), ("gear_pair.mech", "z1"),
                                         ("hydraulic_boom.mech", "barrel_len"),
                                         ("uses_std.mech", "extension"),
                                         ("slider_crank.mech", "l")])
def test_no_nan_in_a_valid_sample(path, param):
    m = mechc.load(EX / path)
    value = next(p.value for p in m.model.params if p.name == param)
    b = m.simulate(steps=8, params={param: [value, 0.0]}, allow_partial=True,
                   check_ranges=False)
    assert np.isfinite(b.P[b.valid]).all()
    assert np.isnan(b.P[~b.valid]).all()
    rejected = {r["design"]: r for r in b.metadata["invalid_designs"]}
    assert set(rejected) == {d for d in range(2) if not b.valid[d].any()} == {1}
    assert rejected[1]["message"]
    with pytest.raises(mechc.SimulationError, match="design 1"):
        m.simulate(steps=8, params={param: [value, 0.0]}, check_ranges=False)


# ---- runs too big for memory (M0610) and the shared cap on steps -------------------------------

def test_estimate_counts_every_array(fourbar):
    need = sim.estimate_bytes(fourbar.model, fourbar.plan, 1000, designs=3)
    n, a = 5, 1
    assert need["positions"] == 3 * 1000 * 2 * n * 2 * 8  # the runtime's and the NaN copy
    assert need["drive values"] == 3 * 1000 * (2 * a + 1) * 8
    assert need["total"] == sum(v for k, v in need.items() if k != "total")


def test_a_run_too_big_is_refused_before_it_starts(fourbar, monkeypatch):
    monkeypatch.setattr(sim, "available_memory", lambda: 1 << 20)  # a 1 MiB machine
    with pytest.raises(mechc.RunTooLarge) as exc:
        fourbar.simulate(steps=100_000)
    assert isinstance(exc.value, MemoryError) and isinstance(exc.value, mechc.MechcError)
    assert not isinstance(exc.value, mechc.SimulationError)
    (diag,) = exc.value.diagnostics
    assert diag.code == "M0610"
    assert "needs about" in diag.message and "more than the 1 MiB available" in diag.message
    assert any("does not help" in note for note in diag.notes)
    assert "fewer steps" in diag.help and "mechc sample" in diag.help
    with pytest.raises(mechc.RunTooLarge, match="designs"):
        mechc.loads(FAMILY).simulate(steps=1000, params={"r2": [20.0] * 50})
    assert fourbar.simulate(steps=10).valid.all()  # small runs still run


def test_a_run_too_big_for_any_machine(family):
    # 50 M samples × 2 000 designs: petabytes; refused at once, nothing allocated
    with pytest.raises(mechc.RunTooLarge, match="M0610"):
        family.simulate(steps=MAX_STEPS, params={"r2": np.full(2000, 20.0)})


def test_the_cli_refuses_the_same(tmp_path, capsys, monkeypatch):
    out = tmp_path / "f.npz"
    monkeypatch.setattr(sim, "available_memory", lambda: 1 << 20)
    rc = main(["run", "--color", "never", str(EX / "fourbar.mech"), "--steps", "100000",
               "-o", str(out)])
    err = capsys.readouterr().err
    assert rc == 1 and "error[M0610]" in err and "Traceback" not in err
    assert not out.exists() and list(tmp_path.iterdir()) == []
    rc = main(["run", str(EX / "fourbar.mech"), "--steps", str(MAX_STEPS + 1), "-o", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and "more than mechc runs at once (50,000,000)" in err


@pytest.mark.parametrize("value", ["inf", "nan", "0", "-1"])
def test_the_cli_duration_is_finite_and_positive(tmp_path, capsys, value):
    """The sibling of duration=inf in the API (before: M0606 "no value at t = nan s")."""
    rc = main(["run", str(EX / "fourbar.mech"), f"--duration={value}", "-o",
               str(tmp_path / "f.npz")])
    err = capsys.readouterr().err
    assert rc == 2 and "--duration must be positive and finite" in err
    assert list(tmp_path.iterdir()) == []


def test_available_memory_is_a_positive_number():
    avail = sim.available_memory()
    assert avail is None or avail > 0


def test_a_part_is_named_as_the_cli_names_it():
    """A part (no drive, used by another mechanism) cannot be loaded to run alone: the words of
    `mechc run --mechanism`, not "the file has no mechanism `arm`"."""
    src = """
mechanism main {
    use a = arm()
    drive d rotary at a.P from ground to a.Q { speed 60 rpm }
}
mechanism arm {
    ground P = (0, 0)
    joint  Q = (10, 0)
    link l = [P, Q]
}
"""
    assert mechc.loads(src).name == "main"
    with pytest.raises(KeyError, match="`arm` is a part used by `main` and has no drive of its "
                                       "own, so it cannot run alone"):
        mechc.loads(src, mechanism="arm")


def test_check_skips_a_schedule_that_does_not_fit(capsys, monkeypatch):
    monkeypatch.setattr(sim, "available_memory", lambda: 1 << 10)
    rc = main(["check", "--color", "never", str(EX / "fourbar.mech")])
    out = capsys.readouterr()
    assert rc == 0 and "Traceback" not in out.err
    assert "its schedule was not run" in out.out + out.err


def test_the_batch_runs_every_check_that_reads_a_dimension():
    """A batch skips the per-design check_model for a Model without slots, wheels and pairs,
    because today only those checks read dimensions. Hold that to compiler/checks.py: every
    method of its checker that reads a coordinate, a radius, a distance or the tolerance must
    be one of the checks of those parts (or a helper they call). A new dimension check
    elsewhere (on links, say) fails here: add its part to SKETCH_CHECKED_PARTS."""
    import ast

    tree = ast.parse((ROOT / "compiler" / "checks.py").read_text(encoding="utf-8"))
    checker = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "_Checker")
    reads = {"x", "y", "radius", "dist", "_off_line", "tol", "module", "teeth"}
    readers = {f.name for f in checker.body if isinstance(f, ast.FunctionDef)
               and any(isinstance(n, ast.Attribute) and n.attr in reads for n in ast.walk(f))}
    # finite and resolvable read every sketch: compiler/designs.py applies them to each design
    # itself (non-finite positions and sizes, SKETCH_RANGE); _modules_match is the pairs' helper
    helpers = {"__init__", "dist", "_off_line", "_mesh_help", "_modules_match", "finite",
               "resolvable"}
    checks = {"slots", "wheels", "pairs"}
    assert set(sim.SKETCH_CHECKED_PARTS) == checks
    assert readers - helpers <= checks, (
        f"check_model reads dimensions in {sorted(readers - helpers - checks)}: make batches "
        "run it per design for those parts too (mechc/simulate.py SKETCH_CHECKED_PARTS)")
