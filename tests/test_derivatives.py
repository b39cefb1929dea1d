"""Velocities and accelerations (runtime/derivatives.py): V, A, Omega, Alpha against independent
computations — central differences of the reference solver's positions for every example,
textbook closed forms for the four-bar and the slider-crank, Willis' equation for every rolling
pair, finite differences and closed forms for the drive laws — and their plumbing: the API,
batches, the result file, the CLI flag, both backends."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import mechc
from mechc.cli import main
from mechc.compiler.law import evaluate_law, law_rates
from mechc.compiler.model import PairKind
from mechc.runtime.derivative_steps import KERNELS, Frame
from mechc.runtime.jets import Jet
from tests.reference_solver import solve_reference

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
SPEC = ROOT.parent / "shared" / "spec" / "examples"
FILES = sorted(EXAMPLES.glob("*.mech")) + sorted(SPEC.glob("*.mech"))

# 5-point central differences: f′ ≈ (f₋₂ − 8f₋₁ + 8f₁ − f₂)/12h, f″ ≈ (−f₋₂ + 16f₋₁ − 30f₀ +
# 16f₁ − f₂)/12h². Their truncation errors are O(h⁴) (h⁴ f⁽⁵⁾/30, h⁴ f⁽⁶⁾/90), their rounding
# errors O(δ/h) and O(δ/h²) for positions accurate to δ (the reference's are good to ~10⁻¹⁶ of
# the size). h is H_TURN rad of the fastest drive (or H_TURN of the size for a linear one):
# the double rocker, whose pose changes fast near its extreme positions, is off by 1.4·10⁻⁵ at
# 0.02 rad and 5·10⁻⁸ at 0.005 (the h⁴ truncation); at 0.002 truncation is ~10⁻⁹ and rounding
# ~10⁻¹⁰ for the accelerations (δ/(h²ω²·size) ≈ 10⁻¹⁶/4·10⁻⁶).
H_TURN = 0.002
WEIGHTS_V = np.array([1.0, -8.0, 0.0, 8.0, -1.0]) / 12.0
WEIGHTS_A = np.array([-1.0, 16.0, -30.0, 16.0, -1.0]) / 12.0


def _stencil(model, r, picks):
    """The stencil step h (s) and the times t ± h, ± 2h around the picked samples."""
    times = r.times
    rate = 1.0 / max(float(times[-1]), 1e-9)
    size = float(np.nanmax(np.abs(r.P))) or 1.0
    for k, dr in enumerate(model.drives):
        _, d1, _ = law_rates(dr.law.expr, times)
        w = float(np.nanmax(np.abs(np.broadcast_to(d1, times.shape))))
        rate = max(rate, w if dr.law.quantity == "angle" else w / size)
    h = H_TURN / rate
    at = np.concatenate([times[k] + h * np.arange(-2, 3) for k in picks])
    return h, at


def _smooth_laws(model, t, h) -> bool:
    """Whether every drive law is smooth across t ± 2h (its 5-point differences agree with
    its exact rates): no stencil across a knot of an `interp` or an end of a `smoothstep`."""
    at = t + h * np.arange(-2, 3)
    for dr in model.drives:
        f = np.broadcast_to(np.asarray(evaluate_law(dr.law.expr, at), float), at.shape)
        _, d1, d2 = (float(np.broadcast_to(x, (1,))[0]) for x in law_rates(dr.law.expr,
                                                                            np.array([t])))
        fd1 = WEIGHTS_V @ f / h
        fd2 = WEIGHTS_A @ f / h ** 2
        if abs(fd1 - d1) > 1e-7 * (1 + abs(d1)) or abs(fd2 - d2) > 1e-5 * (1 + abs(d2)):
            return False
    return True


@pytest.mark.parametrize("path", FILES, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_every_example_against_central_differences_of_the_reference(path):
    mech = mechc.load(path)
    model = mech.model
    r = mech.simulate(steps=48, derivatives=True)
    picks = list(range(3, 48, 7))
    h, at = _stencil(model, r, picks)
    ref = solve_reference(model, at)
    P = ref["P"].reshape(len(picks), 5, *ref["P"].shape[1:])
    th = ref["theta"].reshape(len(picks), 5, -1)
    names = [b.name for b in model.bodies]
    assert r.body_names == tuple(names[1:])
    # the scales errors are relative to (an acceleration's at least a velocity's times the
    # fastest drive's rate: a body turning steadily has no angular acceleration to scale by)
    rate = H_TURN / h
    vscale = np.nanmax(np.abs(r.V))
    ascale = max(np.nanmax(np.abs(r.A)), vscale * rate)
    wscale = max(np.nanmax(np.abs(r.Omega), initial=0.0), rate)
    bscale = max(np.nanmax(np.abs(r.Alpha), initial=0.0), wscale * rate)
    checked = 0
    for n, k in enumerate(picks):
        if not (r.valid[k] and ref["valid"][5 * n:5 * n + 5].all()
                and _smooth_laws(model, r.times[k], h)):
            continue
        checked += 1
        V = np.tensordot(WEIGHTS_V, P[n], axes=1) / h
        A = np.tensordot(WEIGHTS_A, P[n], axes=1) / h ** 2
        assert np.abs(r.V[k] - V).max() <= 1e-6 * vscale, (k, r.V[k], V)
        assert np.abs(r.A[k] - A).max() <= 1e-6 * ascale, (k, r.A[k], A)
        W = np.tensordot(WEIGHTS_V, th[n], axes=1)[1:] / h
        B = np.tensordot(WEIGHTS_A, th[n], axes=1)[1:] / h ** 2
        assert np.abs(r.Omega[k] - W).max() <= 1e-6 * wscale, (k, r.Omega[k], W)
        assert np.abs(r.Alpha[k] - B).max() <= 1e-6 * bscale, (k, r.Alpha[k], B)
    assert checked >= len(picks) // 2
