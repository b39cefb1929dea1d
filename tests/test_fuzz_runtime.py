"""A fuzz test over the runtime (issue 12): random dimensions of the examples, random sampling.

Hypothesis scales an example's sketch (10⁻⁶ … 10⁶ of the unit), perturbs each of its dimensions
by up to 3 % (the mechanism may then not assemble everywhere, or at all) and picks a number of
samples; the run, with ``allow_partial``, must then

* raise nothing but mechc's own coded diagnostics;
* hold no NaN in a valid sample, and keep every body rigid there (each pair of its points as
  far apart as in the sketch: an independent check of every valid pose);
* not switch branch: every sample valid in both agrees with a run four times finer (sampled at
  the same times, each following its own continuation).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mechc

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
NAMES = ["class3_triad", "fourbar", "watt_six_bar", "stephenson_six_bar", "jansen_leg",
         "double_rocker", "five_bar", "slider_crank", "quick_return", "offset_slider_crank",
         "inverted_slider_crank", "drag_link", "tilted_slider", "parallelogram"]
NUMBER = r"(-?\d+(?:\.\d+)?)"
#: the dimensions of a sketch: coordinates, polar and circle radii, length params
PATTERNS = [re.compile(p, re.M) for p in (
    rf"\({NUMBER}, {NUMBER}\)", rf"polar\({NUMBER}(?= mm,|,)", rf"circle\(\w+, {NUMBER}\)",
    rf"^\s*param \w+\s*= {NUMBER}(?= mm|\s*$)")]


def _source(name: str) -> str:
    return "\n".join(line.split("#", 1)[0] for line in
                     (EXAMPLES / f"{name}.mech").read_text().splitlines())


def resized(text: str, scale: float, rng: np.random.Generator, crank: float = 1.0) -> str:
    """Every dimension times ``scale`` and its own factor within 3 %, polar radii (the cranks)
    also times ``crank``."""
    def one(m: re.Match) -> str:
        out, last = [], m.start()
        extra = crank if m.re is PATTERNS[1] else 1.0
        for g in range(1, (m.lastindex or 0) + 1):
            value = float(m.group(g)) * scale * extra * (1 + rng.uniform(-0.03, 0.03))
            out += [m.string[last:m.start(g)], repr(value)]
            last = m.end(g)
        return "".join(out) + m.string[last:m.end()]

    for pattern in PATTERNS:
        text = pattern.sub(one, text)
    return text


def _rigid_error(model, result) -> float:
    """The largest change of a distance between two points of one body, over valid samples."""
    sketch = np.array([(p.x, p.y) for p in model.points])
    P = result.P[result.valid]
    worst = 0.0
    for body in model.bodies:
        pts = list(body.points)
        for i, a in enumerate(pts):
            for b in pts[i + 1:]:
                d0 = np.hypot(*(sketch[b] - sketch[a]))
                d = np.hypot(*(P[:, b] - P[:, a]).T) if len(P) else np.zeros(0)
                worst = max(worst, float(np.abs(d - d0).max(initial=0.0)))
    return worst


def _run(mech, steps: int, duration: float):
    try:
        return mech.simulate(steps=steps, duration=duration, allow_partial=True)
    except mechc.MechcError as err:  # a coded diagnostic, never anything else
        assert re.search(r"\[M\d{4}\]", str(err)), str(err)
        return None


@settings(max_examples=30, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(NAMES), exponent=st.floats(-6, 6), seed=st.integers(0, 2 ** 32 - 1),
       crank=st.floats(0.8, 1.5), steps=st.integers(8, 500))
def test_the_runtime_on_random_dimensions_and_sampling(name, exponent, seed, crank, steps):
    scale = 10.0 ** exponent
    text = resized(_source(name), scale, np.random.default_rng(seed), crank)
    try:
        mech = mechc.loads(text)
        mech.plan  # noqa: B018 (planning may report a coded error too)
    except mechc.MechcError as err:
        assert re.search(r"\[M\d{4}\]", str(err)), str(err)
        return
    duration = mech.model.duration
    coarse = _run(mech, steps, duration)
    if coarse is None:
        return
    size = max(float(np.abs([(p.x, p.y) for p in mech.model.points]).max()), 1e-300)
    assert np.isfinite(coarse.P[coarse.valid]).all()
    assert _rigid_error(mech.model, coarse) <= 1e-7 * size
    fine = _run(mech, 4 * steps, duration)
    if fine is None:
        return
    both = coarse.valid & fine.valid[::4]
    assert np.abs(coarse.P[both] - fine.P[::4][both]).max(initial=0.0) <= 1e-6 * size


@settings(max_examples=5, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(exponent=st.floats(-6, 6), seed=st.integers(0, 2 ** 32 - 1), crank=st.floats(1.2, 1.5),
       steps=st.integers(8, 200))
def test_the_triad_on_random_dimensions_and_sampling(exponent, seed, crank, steps):
    """The same, for the class-III triad (one numeric block) with cranks of 12 to 15, where
    its two assemblies come close: the case where a coarse continuation used to switch."""
    test_the_runtime_on_random_dimensions_and_sampling.hypothesis.inner_test(
        name="class3_triad", exponent=exponent, seed=seed, crank=crank, steps=steps)
