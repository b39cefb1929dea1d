"""Plans whose samples are independent are solved in tiles of designs × samples
(runtime/execute.py, ``TILE``): the same numbers to the bit, the same validity and the same first
failure of each step as one pass over everything, and positions that match the closed forms.

Tiling is forced on small runs by making ``TILE`` small; the untiled pass is the same function
with ``TILE`` larger than the run.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mechc.compiler import compile_file, compile_text
from mechc.compiler.plan import compile_plan
from mechc.runtime import execute
from mechc.runtime.execute import run_plan
from mechc.simulate import sample_times

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture(autouse=True)
def _numpy_backend(monkeypatch):
    """Tiles are the numpy backend's (the compiled one runs whole): pinned, whatever
    MECHC_BACKEND says."""
    monkeypatch.setenv("MECHC_BACKEND", "numpy")


def _plan(path: Path):
    result = compile_file(path)
    assert result.ok, result.diagnostics
    return compile_plan(result.models[-1])


def _both(monkeypatch, plan, times, constants=None, tile=7):
    monkeypatch.setattr(execute, "TILE", 10 ** 9)
    whole = run_plan(plan, times, constants)
    monkeypatch.setattr(execute, "TILE", tile)
    calls = []
    real = execute._solve_tiled
    monkeypatch.setattr(execute, "_solve_tiled",
                        lambda *a, **k: calls.append(1) or real(*a, **k))
    tiled = run_plan(plan, times, constants)
    return whole, tiled, bool(calls)


def _same(a, b) -> None:
    assert np.array_equal(a.P, b.P, equal_nan=True)
    assert np.array_equal(a.P_raw, b.P_raw, equal_nan=True)
    assert np.array_equal(a.valid, b.valid)
    assert a.failures == b.failures


@pytest.mark.parametrize("name", ["fourbar", "jansen_leg", "slider_crank", "quick_return",
                                  "watt_six_bar", "scotch_yoke", "offset_slider_crank"])
def test_tiles_give_the_same_run_to_the_bit(name, monkeypatch):
    plan = _plan(EXAMPLES / f"{name}.mech")
    whole, tiled, used = _both(monkeypatch, plan, np.linspace(0, 1, 101))
    assert used, "a closed-form plan over many samples is solved in tiles"
    _same(whole, tiled)


def test_numeric_blocks_and_rolling_pairs_are_not_tiled(monkeypatch):
    for name in ("class3_triad", "hydraulic_boom", "planetary"):
        _, _, used = _both(monkeypatch, _plan(EXAMPLES / f"{name}.mech"),
                           np.linspace(0, 1, 101))
        assert not used, name


LOCKS = """
mechanism lock {
    ground O2 = (0, 0)
    ground O4 = (60, 0)
    joint  A  = (0, 40)
    joint  B  = intersect(circle(A, 50), circle(O4, 35), left)
    link crank   = [O2, A]
    link coupler = [A, B]
    link rocker  = [O4, B]
    drive motor rotary at O2 from ground to A { speed 60 rpm }
}
"""


def test_failures_are_the_first_of_each_step_across_tiles(monkeypatch):
    result = compile_text(LOCKS)
    plan = compile_plan(result.models[0])
    whole, tiled, used = _both(monkeypatch, plan, np.linspace(0, 1, 360, endpoint=False))
    assert used and whole.failures  # it locks up partway round
    _same(whole, tiled)


def test_batches_of_designs_tile_over_designs_too(monkeypatch):
    result = compile_text(LOCKS)
    model = result.models[0]
    plan = compile_plan(model)
    rng = np.random.default_rng(5)
    C = np.repeat(np.asarray(plan.constants, float)[None, :], 40, axis=0)
    C *= rng.uniform(0.9, 1.1, C.shape)  # some designs lock, some turn
    whole, tiled, used = _both(monkeypatch, plan, np.linspace(0, 1, 50), C, tile=33)
    assert used
    _same(whole, tiled)


def test_tiled_positions_match_the_closed_form(monkeypatch):
    """The four-bar's crank pin and rocker pin at every sample, from the closed form."""
    result = compile_file(EXAMPLES / "fourbar.mech")
    model = result.models[0]
    plan = compile_plan(model)
    monkeypatch.setattr(execute, "TILE", 16)
    times = sample_times(500, 1.0)
    out = run_plan(plan, times)
    names = [p.name for p in model.points]
    A, B = out.P[0, :, names.index("A")], out.P[0, :, names.index("B")]
    theta = np.pi / 2 + 2 * np.pi * times  # 60 rpm from the sketch's 90 deg
    assert np.allclose(A, np.c_[20 * np.cos(theta), 20 * np.sin(theta)], atol=1e-9)
    # B: on the circle of 70 about A and of 50 about O4 = (60, 0), left of A -> O4
    d = np.hypot(60 - A[:, 0], -A[:, 1])
    a = (d ** 2 + 70 ** 2 - 50 ** 2) / (2 * d)
    h = np.sqrt(70 ** 2 - a ** 2)
    ux, uy = (60 - A[:, 0]) / d, -A[:, 1] / d
    expect = np.c_[A[:, 0] + a * ux - h * uy, A[:, 1] + a * uy + h * ux]
    assert np.allclose(B, expect, atol=1e-9)
