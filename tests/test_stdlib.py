"""The standard library of parts (`stdlib/*.mech`, imported as `std/...`).

Every mechanism of every stdlib file is a part. Each must compile with no errors and no
warnings, say in the comment block above it what it is (its `# DOF: N`, its ports, its known
property and a `use` example), run its own schedule over a full cycle standalone, and keep
assembling over the whole box of its params' ranges (sampled here: the corners, and random
designs drawn by hypothesis).

Each known property is checked against an independent computation: closed forms written out
here from the params (four-bar, slider-crank, Scotch yoke, Peaucellier's inversion, the
pantograph's similar triangles, Willis' equation, belt ratios, quick-return time ratios), and
for the linkages without a practical closed form (Jansen's and Klann's legs, the six-bars) the
brute-force solver of ``tests/reference_solver.py``. Tolerances for approximate properties
(straight-line linkages, walking gaits) are read from the part's own header, so the header
cannot drift from the part.
"""

from __future__ import annotations

import itertools
import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from reference_solver import solve_reference
from test_examples import grubler, mobility

import mechc
from mechc.cli import main
from mechc.compiler import compile_file
from mechc.compiler.diagnostics import Severity
from mechc.compiler.model import GROUND, DriveKind
from mechc.simulate import sample_times

ROOT = Path(__file__).resolve().parents[1]
STDLIB = ROOT / "stdlib"
DOCS = ROOT / "docs" / "stdlib.md"
FILES = sorted(STDLIB.glob("*.mech"))

#: The parts the library promises (file stem -> mechanism names); more may be added.
REQUIRED = {
    "fourbar": ["crank_rocker", "double_rocker", "parallelogram"],
    "slider_crank": ["inline", "eccentric"],
    "quick_return": ["whitworth", "shaper"],
    "scotch_yoke": ["scotch_yoke"],
    "sixbar": ["watt1", "watt2", "stephenson1", "stephenson2", "stephenson3"],
    "chebyshev": ["lambda_linkage", "straight_line"],
    "hoeken": ["hoeken"],
    "peaucellier": ["peaucellier"],
    "jansen": ["jansen_leg"],
    "klann": ["klann_leg"],
    "pantograph": ["pantograph"],
    "planetary": ["fixed_ring", "fixed_sun"],
    "belt": ["open_belt", "crossed_belt"],
}

_COMPILED: dict[Path, object] = {}


def compiled(path: Path):
    if path not in _COMPILED:
        _COMPILED[path] = compile_file(path)
    return _COMPILED[path]


def all_parts() -> list[tuple[str, str]]:
    out = []
    for path in FILES:
        for m in compiled(path).models:
            out.append((path.stem, m.name))
    return out


PARTS = all_parts()
PART_IDS = [f"{f}:{m}" for f, m in PARTS]

_LOADED: dict[tuple[str, str], mechc.Mechanism] = {}


def part(file: str, name: str) -> mechc.Mechanism:
    key = (file, name)
    if key not in _LOADED:
        _LOADED[key] = mechc.load(STDLIB / f"{file}.mech", name)
    return _LOADED[key]


def header(file: str, name: str) -> str:
    """The comment block right above `mechanism NAME {`, with the `#` marks."""
    lines = (STDLIB / f"{file}.mech").read_text(encoding="utf-8").splitlines()
    (i,) = [k for k, s in enumerate(lines) if re.match(rf"mechanism\s+{name}\s*\{{", s)]
    block = []
    j = i - 1
    while j >= 0 and lines[j].startswith("#"):
        block.insert(0, lines[j])
        j -= 1
    return "\n".join(block)


def flat(text: str) -> str:
    """A comment block as one line of prose (the `#` marks and line breaks removed)."""
    return " ".join(s.lstrip("#").strip() for s in text.splitlines())


def header_number(file: str, name: str, pattern: str) -> tuple[float, ...]:
    match = re.search(pattern, flat(header(file, name)))
    assert match, f"the header of `{name}` does not state /{pattern}/"
    return tuple(float(g) for g in match.groups())


def params(mech: mechc.Mechanism) -> dict[str, float]:
    return {p.name: p.value for p in mech.model.params}


def ranged(mech: mechc.Mechanism):
    return [p for p in mech.model.params if p.low is not None]


def whole(name: str) -> bool:
    """Tooth counts are whole numbers."""
    return name.startswith("z_")


def crank_angles(A: np.ndarray, O: np.ndarray) -> np.ndarray:
    """The direction of O -> A, unwrapped (rad)."""
    v = A - O
    return np.unwrap(np.arctan2(v[..., 1], v[..., 0]), axis=-1)


def fourbar_B(A, O4, coupler, rocker, sign=1.0):
    """The coupler-rocker joint of a four-bar, from the crank pin A (closed form): on the
    left (sign +1) or right of A -> O4."""
    d = np.linalg.norm(O4 - A, axis=-1)
    a = (coupler ** 2 - rocker ** 2 + d ** 2) / (2 * d)
    h = np.sqrt(coupler ** 2 - a ** 2)
    e = (O4 - A) / d[..., None]
    n = np.stack([-e[..., 1], e[..., 0]], axis=-1)
    return A + a[..., None] * e + sign * h[..., None] * n


def best_line_deviation(P: np.ndarray) -> float:
    """How far the points stray from the best straight line in the minimax sense: half the
    width of the narrowest strip holding them (over the edges of their convex hull, the
    narrowest strip has one side along an edge)."""
    from scipy.spatial import ConvexHull

    V = P[ConvexHull(P).vertices]
    best = math.inf
    for k in range(len(V)):
        d = V[(k + 1) % len(V)] - V[k]
        n = np.array([-d[1], d[0]]) / np.linalg.norm(d)
        best = min(best, float(np.abs((V - V[k]) @ n).max()))
    return best / 2


def extremum_times(t: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """The times of the max and the min of a sampled periodic signal, each refined by a
    parabola through the three samples around it."""
    out = []
    for k in (int(np.argmax(y)), int(np.argmin(y))):
        y0, y1, y2 = y[k - 1], y[k], y[(k + 1) % len(y)]
        delta = 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)
        out.append(t[k] + delta * (t[1] - t[0]))
    return out[0], out[1]


def time_ratio(t: np.ndarray, x: np.ndarray, period: float) -> tuple[float, float]:
    """(slow stroke / quick stroke, the time from x's max to its min) of a sampled periodic
    motion."""
    t_max, t_min = extremum_times(t, x)
    down = (t_min - t_max) % period
    up = period - down
    return max(down, up) / min(down, up), down


# ---- the library is complete, and every part is well formed -------------------------------------


def test_the_library_is_complete():
    have = {}
    for f, m in PARTS:
        have.setdefault(f, []).append(m)
    for file, names in REQUIRED.items():
        assert file in have, f"missing stdlib/{file}.mech"
        missing = sorted(set(names) - set(have[file]))
        assert not missing, f"stdlib/{file}.mech lacks {missing}"


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_file_compiles_without_warnings(path: Path):
    result = compiled(path)
    problems = [f"{d.severity.value}[{d.code}]: {d.message}" for d in result.diagnostics
                if d.severity in (Severity.ERROR, Severity.WARNING)]
    assert problems == []
    assert result.ok and result.models
    text = path.read_text(encoding="utf-8")
    assert text.startswith("#"), "a stdlib file opens with a comment saying what it holds"
    # params live inside the mechanisms (a use sets them by name), never at file level
    assert not re.search(r"^param\b", text, re.M)


def test_mechc_check_over_the_library_is_clean(capsys):
    """`mechc check stdlib/` (which also runs every part's schedule): exit 0, no diagnostics."""
    code = main(["check", str(STDLIB)])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert err.strip() == ""
    assert f"{len(PARTS)} mechanisms ok" in out
    assert "warning" not in out


@pytest.mark.parametrize("file, name", PARTS, ids=PART_IDS)
def test_header_states_dof_ports_property_and_usage(file: str, name: str):
    text = header(file, name)
    mech = part(file, name)
    m = mech.model
    dof = re.findall(r"^#\s*DOF:\s*(\d+)\s*$", text, re.M)
    assert len(dof) == 1, "the header has one `# DOF: N` line"
    stated = int(dof[0])
    # the stated DOF against two counts made here, and against the compiler's pebble game
    assert grubler(m) == stated, "Grübler–Kutzbach disagrees with the header's DOF"
    assert mobility(m) == stated, "the sketch's instantaneous mobility disagrees"
    assert len(m.drives) == stated, "a part runs standalone: one drive per freedom"
    (analysis,) = [a for a in compiled(STDLIB / f"{file}.mech").analyses
                   if a.model.name == name]
    assert analysis.mobility.dof_free == stated and analysis.mobility.dof == 0
    # ports: named points; every ground pivot is one, and so is a single drive's input joint
    ports_line = re.search(r"\bPorts: (.*?)\.(?:\s|$)", flat(text))
    assert ports_line, "the header names the part's ports"
    ports_text = re.sub(r"\([^)]*\)", "", ports_line.group(1))
    ports = [s.strip() for s in ports_text.split(",") if s.strip()]
    names = [p.name for p in m.points]
    assert ports and set(ports) <= set(names), ports
    pivots = [m.points[i].name for i in m.bodies[GROUND].points if len(m.bodies_of(i)) > 1]
    assert set(pivots) <= set(ports), f"ground pivots {pivots} are ports"
    if len(m.drives) == 1:
        (d,) = m.drives
        if d.kind is DriveKind.ROTARY:
            assert m.points[d.points[2]].name in ports, "the input joint is a port"
    assert "Known property:" in text and "Parameters" in text
    usage = re.search(r"^#\s+use (\w+) = (\w+)\(([^)]*)\)", text, re.M)
    assert usage and usage.group(2) == name, "the header shows a `use` of this part"
    # the use's param values lie in their ranges, and its ports are points of the part
    limits = {p.name: p for p in ranged(mech)}
    for arg in usage.group(3).split(","):
        key, _, value = (s.strip() for s in arg.partition("="))
        if key in limits:
            number, _, unit = value.partition(" ")
            v = math.radians(float(number)) if unit == "deg" else float(number)
            assert limits[key].low <= v <= limits[key].high, f"`{arg.strip()}` is out of range"
        else:
            assert key in names, f"`{key}` is neither a ranged param nor a point of `{name}`"
    # every ranged param is named in the header
    flat_text = flat(text)
    for p in ranged(mech):
        assert re.search(rf"\b{p.name}\b", flat_text), f"param `{p.name}` is not described"


@pytest.mark.parametrize("file, name", PARTS, ids=PART_IDS)
def test_runs_a_full_cycle_standalone(file: str, name: str, tmp_path):
    mech = part(file, name)
    m = mech.model
    # `mechc run` writes a result in which every sample assembled
    out = tmp_path / "run.npz"
    assert main(["run", str(STDLIB / f"{file}.mech"), "--mechanism", name, "-o", str(out),
                 "-q"]) == 0
    with np.load(out) as data:
        assert data["valid"].all()
        assert data["P"].shape[0] == m.steps
    r = mech.simulate()
    assert r.valid.all() and not getattr(r, "warnings", [])
    # the schedule is one full cycle: the drives and every point are back where they started
    # one duration later (sampled at the same spacing, one sample further)
    n = m.steps
    full = mech.simulate(steps=n + 1, duration=m.duration * (n + 1) / n)
    assert full.valid.all()
    for d, drive in enumerate(m.drives):
        v0, v1 = full.Phi[d + 1, 0], full.Phi[d + 1, -1]
        turn = 2 * math.pi if drive.kind is DriveKind.ROTARY else math.inf
        gap = (v1 - v0) if math.isinf(turn) else (v1 - v0) - turn * round((v1 - v0) / turn)
        assert abs(gap) < 1e-9, f"drive `{drive.name}` does not come back"
    size = max(1.0, float(np.ptp(full.P[0])))
    assert np.abs(full.P[-1] - full.P[0]).max() < 1e-7 * size


def design_values(mech, n_random: int, seed: int, corners: bool = True):
    """The corners of the box of ranges (when there are at most 10 ranged params) and
    n_random uniform designs, as the `params=` dict of `simulate`."""
    ps = ranged(mech)
    designs = []
    if corners and len(ps) <= 10:
        designs += list(itertools.product(*[(p.low, p.high) for p in ps]))
    rng = np.random.default_rng(seed)
    for _ in range(n_random):
        designs.append(tuple(rng.uniform(p.low, p.high) for p in ps))
    values = {p.name: [d[i] for d in designs] for i, p in enumerate(ps)}
    for p in ps:
        if whole(p.name):
            values[p.name] = [float(round(v)) for v in values[p.name]]
    return values


def steps_for(m) -> int:
    """Fewer samples than the part's own schedule (but enough for its wheels)."""
    return min(m.steps, 180 if m.wheels else 120)


@pytest.mark.parametrize("file, name", PARTS, ids=PART_IDS)
def test_every_design_in_the_ranges_runs_its_schedule(file: str, name: str):
    """The corners of the box of ranges, and a few random designs inside it."""
    mech = part(file, name)
    values = design_values(mech, n_random=20, seed=7)
    if not values:
        pytest.skip("no ranged params")
    res = mech.simulate(steps=steps_for(mech.model), params=values, allow_partial=True)
    bad = [d for d in range(len(res)) if not res.valid[d].all()]
    assert not bad, "designs that do not run: " + "; ".join(
        ", ".join(f"{k} = {v[d]:g}" for k, v in values.items()) for d in bad[:3])


@st.composite
def designs_in_range(draw, mech, n: int = 4):
    out = {}
    for p in ranged(mech):
        if whole(p.name):
            vals = draw(st.lists(st.integers(math.ceil(p.low), math.floor(p.high)),
                                 min_size=n, max_size=n))
            out[p.name] = [float(v) for v in vals]
        else:
            out[p.name] = draw(st.lists(st.floats(p.low, p.high), min_size=n, max_size=n))
    return out


@pytest.mark.parametrize("file, name", PARTS, ids=PART_IDS)
def test_random_designs_run_their_schedule(file: str, name: str):
    mech = part(file, name)
    if not ranged(mech):
        pytest.skip("no ranged params")

    @settings(max_examples=10, deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow])
    @given(designs_in_range(mech))
    def check(values):
        res = mech.simulate(steps=min(steps_for(mech.model), 90), params=values,
                            allow_partial=True)
        assert res.valid.all(), values

    check()


# ---- four-bars -----------------------------------------------------------------------------------


@settings(max_examples=25, deadline=None, database=None)
@given(st.data())
def test_crank_rocker_is_grashof_and_matches_the_closed_form(data):
    mech = part("fourbar", "crank_rocker")
    values = data.draw(designs_in_range(mech, n=3))
    res = mech.simulate(steps=180, params=values)
    assert res.valid.all()
    for d in range(len(res)):
        cr, cp, rk, fr = (values[k][d] for k in ("crank_length", "coupler_length",
                                                 "rocker_length", "frame_length"))
        s, *mid, l = sorted([cr, cp, rk, fr])
        assert s == cr and s + l <= sum(mid), "Grashof, with the crank the shortest link"
        A, B = res.point("A")[d], res.point("B")[d]
        th = crank_angles(A, np.zeros(2))
        assert th[-1] - th[0] == pytest.approx(2 * math.pi * (179 / 180))  # a full turn
        O4 = np.array([fr, 0.0])
        assert np.abs(B - fourbar_B(A, O4, cp, rk)).max() < 1e-9
        # the rocker's extremes are where crank and coupler line up (cosine law)
        # (psi from +x at O4; the angle O2-O4-B is pi - psi, larger when O2-B is longer)
        psi = np.arctan2(B[:, 1], B[:, 0] - fr)
        stretched = math.acos((fr ** 2 + rk ** 2 - (cp + cr) ** 2) / (2 * fr * rk))
        folded = math.acos((fr ** 2 + rk ** 2 - (cp - cr) ** 2) / (2 * fr * rk))
        assert math.pi - stretched - 1e-9 <= psi.min() and psi.max() <= math.pi - folded + 1e-9
        assert psi.min() == pytest.approx(math.pi - stretched, abs=2e-3)
        assert psi.max() == pytest.approx(math.pi - folded, abs=2e-3)


def test_double_rocker_is_grashof_and_rocks_inside_its_limits():
    mech = part("fourbar", "double_rocker")
    values = design_values(mech, n_random=30, seed=3)
    res = mech.simulate(steps=180, params=values)
    assert res.valid.all()
    for d in range(len(res)):
        fr, inp, cp, out = (values[k][d] for k in ("frame_length", "input_length",
                                                   "coupler_length", "output_length"))
        s, *mid, l = sorted([fr, inp, cp, out])
        assert s == cp and s + l <= sum(mid), "Grashof, with the coupler the shortest link"
        lo = math.acos((inp ** 2 + fr ** 2 - (out - cp) ** 2) / (2 * inp * fr))
        hi = math.acos((inp ** 2 + fr ** 2 - (out + cp) ** 2) / (2 * inp * fr))
        th = res.Phi[d, 1]
        assert lo < th.min() and th.max() < hi
        A, B = res.point("A")[d], res.point("B")[d]
        assert np.abs(B - fourbar_B(A, np.array([fr, 0.0]), cp, out)).max() < 1e-9
    # the input cannot turn fully: driven round, the double-rocker locks up
    text = (STDLIB / "fourbar.mech").read_text(encoding="utf-8")
    body = text[text.index("mechanism double_rocker"):]
    body = body[:body.index("\n}\n") + 3]
    turned = re.sub(r"angle = initial \+ swing \* sin\(360 deg/s \* t\)", "speed 60 rpm", body)
    assert turned != body
    r = mechc.loads(turned).simulate(allow_partial=True)
    assert not r.valid.all() and r.valid.any()


@settings(max_examples=25, deadline=None, database=None)
@given(st.data())
def test_parallelogram_coupler_translates(data):
    mech = part("fourbar", "parallelogram")
    values = data.draw(designs_in_range(mech, n=3))
    res = mech.simulate(steps=180, params=values)
    assert res.valid.all()
    for d in range(len(res)):
        r_, span = values["crank_length"][d], values["span"][d]
        A, B, P = (res.point(n)[d] for n in ("A", "B", "P"))
        v = B - A
        ang = np.arctan2(v[:, 1], v[:, 0])
        assert np.abs(ang - ang[0]).max() < 1e-9  # the platform does not turn
        assert np.abs(np.linalg.norm(v, axis=1) - span).max() < 1e-9
        # each platform point moves on a circle of the crank's radius about O2 + (P - A)
        for Q in (A, B, P):
            centre = Q[0] - A[0]
            assert np.abs(np.linalg.norm(Q - centre, axis=1) - r_).max() < 1e-9
        # both cranks stay parallel
        O4 = np.array([span, 0.0])
        assert np.abs((B - O4) - A).max() < 1e-9


# ---- slider-cranks, quick returns, Scotch yoke ---------------------------------------------------


@pytest.mark.parametrize("name", ["inline", "eccentric"])
def test_slider_crank_closed_form(name):
    mech = part("slider_crank", name)
    values = design_values(mech, n_random=30, seed=5)
    res = mech.simulate(steps=180, params=values)
    assert res.valid.all()
    for d in range(len(res)):
        r_, l = values["crank_length"][d], values["rod_length"][d]
        e = values.get("eccentricity", [0.0] * len(res))[d]
        A, C = res.point("A")[d], res.point("C")[d]
        th = np.arctan2(A[:, 1], A[:, 0])
        assert np.abs(np.linalg.norm(A, axis=1) - r_).max() < 1e-9
        x = r_ * np.cos(th) + np.sqrt(l ** 2 - (r_ * np.sin(th) - e) ** 2)
        assert np.abs(C[:, 0] - x).max() < 1e-9
        assert np.abs(C[:, 1] - e).max() < 1e-9


def test_eccentric_slider_crank_quick_return():
    mech = part("slider_crank", "eccentric")
    p = params(mech)
    r_, l, e = p["crank_length"], p["rod_length"], p["eccentricity"]
    steps = 3600
    res = mech.simulate(steps=steps)
    t = res.times
    x = res.point("C")[:, 0]
    ratio, down = time_ratio(t, x, mech.model.duration)
    a = math.asin(e / (l - r_)) - math.asin(e / (l + r_))
    assert ratio == pytest.approx((math.pi + a) / (math.pi - a), rel=1e-5)
    assert ratio == pytest.approx(1.0919, abs=1e-4)  # as the header says
    assert down / mech.model.duration == pytest.approx((math.pi + a) / (2 * math.pi), rel=1e-5)
    stroke = math.sqrt((l + r_) ** 2 - e ** 2) - math.sqrt((l - r_) ** 2 - e ** 2)
    assert np.ptp(x) == pytest.approx(stroke, rel=1e-6)


@pytest.mark.parametrize("name, ratio_at_defaults", [("whitworth", 2.0), ("shaper", 1.7533)])
def test_quick_return_time_ratio(name, ratio_at_defaults):
    mech = part("quick_return", name)
    values = design_values(mech, n_random=6, seed=11, corners=False)
    for k in values:
        values[k].insert(0, params(mech)[k])  # design 0: the defaults
    steps = 3600
    res = mech.simulate(steps=steps, params=values)
    assert res.valid.all()
    period = mech.model.duration
    for d in range(len(res)):
        r_, dd = values["crank_length"][d], values["frame_length"][d]
        # whitworth: the ram stops where A is level with O4; shaper: where the lever stops
        b = math.asin(dd / r_) if name == "whitworth" else math.asin(r_ / dd)
        expected = (math.pi + 2 * b) / (math.pi - 2 * b)
        ratio, _ = time_ratio(res.Phi[d, 0], res.point("C")[d][:, 0], period)
        assert ratio == pytest.approx(expected, rel=1e-5)
        if d == 0:
            assert ratio == pytest.approx(ratio_at_defaults, abs=1e-4)
        if name == "shaper":  # the ram's stroke is the lever tip's sweep
            lever = values["lever_length"][d]
            assert np.ptp(res.point("C")[d][:, 0]) == pytest.approx(2 * lever * r_ / dd,
                                                                    rel=1e-5)
        # the crank pin stays inside its slot (no overrun), r - d .. r + d from O4 (Whitworth)
        A = res.point("A")[d]
        O4 = res.point("O4")[d]
        far = np.linalg.norm(A - O4, axis=1)
        if name == "whitworth":
            assert far.min() == pytest.approx(r_ - dd, abs=1e-3)
            assert far.max() == pytest.approx(r_ + dd, abs=1e-3)
            assert far.max() < values["slot_length"][d]


@settings(max_examples=25, deadline=None, database=None)
@given(st.data())
def test_scotch_yoke_is_simple_harmonic(data):
    mech = part("scotch_yoke", "scotch_yoke")
    values = data.draw(designs_in_range(mech, n=3))
    res = mech.simulate(steps=180, params=values)
    assert res.valid.all()
    for d in range(len(res)):
        r_, h, off = (values[k][d] for k in ("crank_length", "guide_height", "yoke_offset"))
        A, Y = res.point("A")[d], res.point("Y")[d]
        th = np.arctan2(A[:, 1], A[:, 0])
        assert np.abs(Y[:, 0] - (off + r_ * np.cos(th))).max() < 1e-9
        assert np.abs(Y[:, 1] - h).max() < 1e-9
        S1, S2 = res.point("S1")[d], res.point("S2")[d]
        assert np.abs((S2 - S1) - (S2[0] - S1[0])).max() < 1e-9  # the yoke does not turn


# ---- straight-line linkages ---------------------------------------------------------------------

STRAIGHT = [("chebyshev", "lambda_linkage", "A", "O2"), ("hoeken", "hoeken", "A", "O2"),
            ("chebyshev", "straight_line", None, None)]
STRAIGHT_RE = (r"Straight line: within ([\d.]+) \* (\w+) of a line over (?:crank|input) "
               r"angles (-?[\d.]+) deg \.\. (-?[\d.]+) deg")


@pytest.mark.parametrize("file, name, pin, pivot", STRAIGHT,
                         ids=[f"{f}:{n}" for f, n, *_ in STRAIGHT])
def test_straight_line_within_the_documented_tolerance(file, name, pin, pivot):
    mech = part(file, name)
    text = flat(header(file, name))
    match = re.search(STRAIGHT_RE, text)
    assert match, "the header states the straight line's tolerance and range"
    tol, unit_name, lo, hi = float(match[1]), match[2], float(match[3]), float(match[4])
    (exact,) = header_number(file, name, r"the exact figure is ([\d.]+)")
    assert exact <= tol
    # the proportions are fixed, so the figure scales with the unit: the defaults, and the
    # unit at both ends of its range
    low, high = next((p.low, p.high) for p in ranged(mech) if p.name == unit_name)
    values = {unit_name: [params(mech)[unit_name], low, high]}
    res = mech.simulate(steps=3600, params=values)
    assert res.valid.all()
    for d in range(len(res)):
        unit = values[unit_name][d]
        P = res.point("P")[d]
        if pin is not None:  # the crank's absolute angle
            ang = np.degrees(crank_angles(res.point(pin)[d], res.point(pivot)[d]))
            sel = ((ang - lo) % 360) <= (hi - lo)
        else:  # the input's angle from its sketched (symmetric) pose
            ang = np.degrees(res.Phi[d, 1] - res.Phi[d, 1, 0])
            sel = (ang >= lo - 1e-9) & (ang <= hi + 1e-9)
        assert sel.sum() > 100
        dev = best_line_deviation(P[sel]) / unit
        assert dev <= tol
        assert dev == pytest.approx(exact, rel=5e-3), "the exact figure is as documented"
        # and the linkage is the four-bar the closed form gives
        if pin is not None:
            cr = values["crank_length"][d]
            A, B = res.point("A")[d], res.point("B")[d]
            O4 = res.point("O4")[d][0]
            sign = 1.0 if name == "lambda_linkage" else -1.0
            assert np.abs(B - fourbar_B(A, O4, 2.5 * cr, 2.5 * cr, sign)).max() < 1e-9 * cr
            assert np.abs(P - (2 * B - A)).max() < 1e-9 * cr
            assert np.ptp(P[sel][:, 0]) == pytest.approx(4 * cr, rel=2e-3)
            assert P[sel][:, 1].mean() == pytest.approx(4 * cr, rel=2e-3)


def test_hoeken_moves_at_nearly_constant_speed():
    mech = part("hoeken", "hoeken")
    (lo, hi, ratio) = header_number("hoeken", "hoeken",
                                    r"over crank angles (-?[\d.]+) deg \.\. (-?[\d.]+) deg P's "
                                    r"speed varies by less than 5 % \(max / min = ([\d.]+)\)")
    res = mech.simulate(steps=3600)
    ang = np.degrees(crank_angles(res.point("A"), res.point("O2")))
    P = res.point("P")
    speed = np.linalg.norm(np.diff(P, axis=0), axis=1)
    mid = (ang[:-1] + ang[1:]) / 2
    sel = ((mid - lo) % 360) <= (hi - lo)
    measured = speed[sel].max() / speed[sel].min()
    assert measured < 1.05
    assert measured == pytest.approx(ratio, abs=2e-3)


@settings(max_examples=30, deadline=None, database=None)
@given(st.data())
def test_peaucellier_draws_an_exact_straight_line(data):
    mech = part("peaucellier", "peaucellier")
    values = data.draw(designs_in_range(mech, n=3))
    res = mech.simulate(steps=120, params=values)
    assert res.valid.all()
    for d in range(len(res)):
        L, s, r_ = (values[k][d] for k in ("arm_length", "side_length", "crank_length"))
        Q, P = res.point("Q")[d], res.point("P")[d]
        k = L ** 2 - s ** 2
        line = k / (2 * r_)
        assert np.abs(Q[:, 0] - line).max() <= 1e-9 * line
        # Q is P inverted in the circle of radius sqrt(L^2 - s^2) about O
        assert np.abs(np.linalg.norm(P, axis=1) * np.linalg.norm(Q, axis=1) - k).max() <= 1e-9 * k
        assert np.abs(P[:, 0] * Q[:, 1] - P[:, 1] * Q[:, 0]).max() <= 1e-9 * k
        if values["swing"][d] > 0.1:
            assert np.ptp(Q[:, 1]) > 0.05 * line  # it does move along the line


@settings(max_examples=30, deadline=None, database=None)
@given(st.data())
def test_pantograph_scales_exactly(data):
    mech = part("pantograph", "pantograph")
    values = data.draw(designs_in_range(mech, n=3))
    res = mech.simulate(steps=120, params=values)
    assert res.valid.all()
    for d in range(len(res)):
        k = values["scale"][d]
        P, Q, O = res.point("P")[d], res.point("Q")[d], res.point("O")[d]
        size = np.abs(Q - O).max()
        assert np.abs((Q - O) - k * (P - O)).max() <= 1e-9 * size
        # the stylus really moves in two dimensions (both drives work)
        if values["shoulder_swing"][d] > 0.1 and values["elbow_swing"][d] > 0.1:
            assert np.ptp(P[:, 0]) > 1e-3 and np.ptp(P[:, 1]) > 1e-3


# ---- gear trains and belts -----------------------------------------------------------------------


@settings(max_examples=12, deadline=None, database=None)
@given(st.data())
def test_planetary_trains_obey_willis(data):
    for name in ("fixed_ring", "fixed_sun"):
        mech = part("planetary", name)
        values = data.draw(designs_in_range(mech, n=2))
        res = mech.simulate(steps=180, params=values)  # 6 deg of the fastest wheel a step
        assert res.valid.all()
        names = list(res.wheel_names)
        for d in range(len(res)):
            zs, zp = values["z_sun"][d], values["z_planet"][d]
            zr = zs + 2 * zp
            w = res.wheel_angles[d]
            sun, planet, ring = (w[:, names.index(n)] for n in ("sun", "planet", "ring"))
            carrier = crank_angles(res.point("A")[d], res.point("O")[d])
            carrier = carrier - carrier[0]
            # Willis: (ring - carrier) / (sun - carrier) = -zs / zr, and the same for the planet
            assert np.abs((ring - carrier) * zr + (sun - carrier) * zs).max() < 1e-9 * zr
            assert np.abs((planet - carrier) * zp + (sun - carrier) * zs).max() < 1e-9 * zr
            if name == "fixed_ring":
                assert np.abs(ring).max() < 1e-12
                assert carrier[-1] / sun[-1] == pytest.approx(zs / (zs + zr), rel=1e-9)
            else:
                assert np.abs(sun).max() < 1e-12
                assert ring[-1] / carrier[-1] == pytest.approx(1 + zs / zr, rel=1e-9)
                assert planet[-1] / carrier[-1] == pytest.approx(1 + zs / zp, rel=1e-9)


def test_planetary_centre_distances_follow_the_teeth():
    for name in ("fixed_ring", "fixed_sun"):
        m = part("planetary", name).model
        wheels = {w.name: w for w in m.wheels}
        zs, zp, zr = (wheels[n].teeth for n in ("sun", "planet", "ring"))
        assert zr == zs + 2 * zp
        O, A = (np.array([m.points[m.point_index(n)].x, m.points[m.point_index(n)].y])
                for n in ("O", "A"))
        mod = wheels["sun"].module
        assert np.linalg.norm(A - O) == pytest.approx(mod * (zs + zp) / 2, abs=1e-9)


@pytest.mark.parametrize("name, sign", [("open_belt", 1.0), ("crossed_belt", -1.0)])
def test_belt_ratio(name, sign):
    mech = part("belt", name)
    values = design_values(mech, n_random=20, seed=2)
    res = mech.simulate(params=values)
    assert res.valid.all()
    names = list(res.wheel_names)
    for d in range(len(res)):
        r1, r2 = values["r1"][d], values["r2"][d]
        w = res.wheel_angles[d]
        driver, driven = w[:, names.index("driver")], w[:, names.index("driven")]
        assert np.abs(driven - sign * r1 / r2 * driver).max() < 1e-9 * max(1, abs(driver[-1]))
        assert abs(driver[-1]) > 2 * math.pi  # it really turns


# ---- walking legs and six-bars, against the brute-force reference --------------------------------


GAIT_RE = {
    "y_min": r"lowest point y_min = (-?[\d.]+) \(to ([\d.]+)\)",
    "step": r"step height \([^)]*\) ([\d.]+) \(to ([\d.]+)\)",
    "stroke": (r"within ([\d.]+) of y_min, one unbroken run\) ([\d.]+) \(to ([\d.]+)\), "
               r"covered in ([\d.]+) deg of crank \(to ([\d.]+)\)"),
}


@pytest.mark.parametrize("file, name, foot", [("jansen", "jansen_leg", "F"),
                                              ("klann", "klann_leg", "G")])
def test_walking_leg_gait(file, name, foot):
    mech = part(file, name)
    m = mech.model
    y_min, y_tol = header_number(file, name, GAIT_RE["y_min"])
    step, step_tol = header_number(file, name, GAIT_RE["step"])
    band, stroke, stroke_tol, deg, deg_tol = header_number(file, name, GAIT_RE["stroke"])
    steps = 360
    t = sample_times(steps, m.duration)
    ref = solve_reference(m, np.append(t, m.duration))
    assert ref["valid"].all()
    r = mech.simulate(steps=steps)
    assert np.abs(ref["P"][:-1] - r.P).max() < 1e-8 * np.abs(r.P).max()
    F = ref["P"][:, m.point_index(foot)]
    assert np.abs(F[-1] - F[0]).max() < 1e-8  # a closed loop
    F = F[:-1]
    lowest = F[:, 1].min()
    assert lowest == pytest.approx(y_min, abs=y_tol)
    assert F[:, 1].max() - lowest == pytest.approx(step, abs=step_tol)
    low = F[:, 1] <= lowest + band
    runs = np.count_nonzero(low != np.roll(low, 1)) // 2
    assert runs == 1, "the flat bottom is one unbroken stretch of the loop"
    assert np.ptp(F[low, 0]) == pytest.approx(stroke, abs=stroke_tol)
    assert low.sum() * 360 / steps == pytest.approx(deg, abs=deg_tol)


def test_jansen_leg_has_the_holy_numbers():
    m = part("jansen", "jansen_leg").model
    holy = {"a": 38, "b": 41.5, "c": 39.3, "d": 40.1, "e": 55.8, "f": 39.4, "g": 36.7,
            "h": 65.7, "i": 49, "j": 50, "k": 61.9, "l": 7.8, "m": 15}
    assert {p.name: p.value for p in m.params} == pytest.approx(holy)

    def xy(n):
        p = m.points[m.point_index(n)]
        return np.array([p.x, p.y])

    bars = {"m": ("O", "X"), "j": ("X", "T"), "b": ("Z", "T"), "e": ("T", "W"),
            "d": ("Z", "W"), "k": ("X", "M"), "c": ("Z", "M"), "f": ("W", "N"),
            "g": ("N", "M"), "h": ("N", "F"), "i": ("M", "F")}
    for letter, (p, q) in bars.items():
        assert np.linalg.norm(xy(p) - xy(q)) == pytest.approx(holy[letter], abs=1e-9)
    assert xy("Z") == pytest.approx((-38, -7.8))


def joints_of(m, body: int) -> set[int]:
    """The points of a body that it shares with another body (its revolute joints)."""
    return {i for i in m.bodies[body].points if len(m.bodies_of(i)) > 1}


#: name -> (Watt chain?, ground's joints, how many ternaries the ground is joined to)
SIXBARS = {
    "watt1": (True, 2, 1), "watt2": (True, 3, None), "stephenson1": (False, 2, 2),
    "stephenson2": (False, 2, 1), "stephenson3": (False, 3, None),
}


@pytest.mark.parametrize("file, name", [("sixbar", n) for n in SIXBARS] + [("klann", "klann_leg")])
def test_six_bar_topology(file, name):
    """Six links, seven revolutes, two ternary links; Watt when the ternaries share a joint,
    Stephenson when not; the inversion by what the frame is."""
    m = part(file, name).model
    kind = SIXBARS.get(name, (False, 3, None))  # Klann's leg is a Stephenson III
    watt, ground_joints, ternaries_on_ground = kind
    assert len(m.bodies) == 6 and m.revolute_joints() == 7 and not m.slots and not m.pairs
    degree = {b: len(joints_of(m, b)) for b in range(len(m.bodies))}
    assert sorted(degree.values()) == [2, 2, 2, 2, 3, 3]
    t1, t2 = [b for b, k in degree.items() if k == 3]
    assert bool(joints_of(m, t1) & joints_of(m, t2)) == watt
    assert degree[GROUND] == ground_joints
    if ternaries_on_ground is not None:  # a binary frame: which links it holds
        held = {b for i in joints_of(m, GROUND) for b in m.bodies_of(i) if b != GROUND}
        assert sum(degree[b] == 3 for b in held) == ternaries_on_ground


@pytest.mark.parametrize("name", list(SIXBARS))
def test_six_bars_against_the_reference(name):
    mech = part("sixbar", name)
    m = mech.model
    t = sample_times(90, m.duration)
    r = mech.simulate(steps=90)
    ref = solve_reference(m, t)
    assert r.valid.all() and ref["valid"].all()
    assert np.abs(ref["P"] - r.P).max() < 1e-8 * max(1.0, np.abs(r.P).max())


# ---- documentation ------------------------------------------------------------------------------


def doc_sections() -> dict[str, str]:
    """docs/stdlib.md split at its `## ` headings: heading -> text."""
    text = DOCS.read_text(encoding="utf-8")
    parts = re.split(r"^## ", text, flags=re.M)[1:]
    return {p.splitlines()[0]: p for p in parts}


@pytest.mark.parametrize("file, name", PARTS, ids=PART_IDS)
def test_every_part_has_a_section_in_the_docs(file: str, name: str):
    sections = doc_sections()
    mine = [s for h, s in sections.items() if re.search(rf"`{name}`", h)]
    assert len(mine) == 1, f"docs/stdlib.md needs one `## ... `{name}`` section"
    text = mine[0]
    assert f"std/{file}.mech" in text
    assert f"![{name}](img/stdlib/{file}_{name}.png)" in text
    for p in ranged(part(file, name)):
        assert f"`{p.name}`" in text, f"param `{p.name}` is missing from the docs table"
    for word in ("Ports", "DOF", "Known property"):
        assert word in text
    assert re.search(rf"use \w+ = {name}\(", text), "the section shows a `use` of the part"


def doc_use_examples() -> list[tuple[str, str]]:
    """The complete ```mech examples of docs/stdlib.md that use a part."""
    if not DOCS.is_file():
        return []
    text = DOCS.read_text(encoding="utf-8")
    blocks = re.findall(r"```mech\n(.*?)```", text, flags=re.S)
    out = []
    for b in blocks:
        used = re.findall(r"use \w+ = (\w+)\(", b)
        if used and "mechanism " in b:
            out.append((used[0], b))
    return out


@pytest.mark.parametrize("used, source", doc_use_examples(),
                         ids=[u for u, _ in doc_use_examples()])
def test_docs_use_examples_compile_and_run(used, source, tmp_path):
    path = tmp_path / f"use_{used}.mech"
    path.write_text(source, encoding="utf-8")
    result = compile_file(path)
    problems = [f"{d.severity.value}[{d.code}]: {d.message}" for d in result.diagnostics
                if d.severity in (Severity.ERROR, Severity.WARNING)]
    assert problems == []
    mech = mechc.load(path)
    assert mech.simulate(steps=60).valid.all()


def test_every_part_of_the_docs_exists():
    sections = doc_sections()
    names = {n for _, n in PARTS}
    for heading in sections:
        for n in re.findall(r"`(\w+)`", heading):
            assert n in names, f"docs/stdlib.md describes `{n}`, which no stdlib file has"


# ---- animation -----------------------------------------------------------------------------------


def _animate_available() -> bool:
    try:
        import mechc.cli.animate  # noqa: F401
    except Exception:
        return False
    return True


@pytest.mark.skipif(not _animate_available(), reason="`mechc animate` is not built yet")
@pytest.mark.parametrize("file, name", PARTS, ids=PART_IDS)
def test_every_part_animates(file: str, name: str, tmp_path):
    out = tmp_path / f"{file}_{name}.png"
    code = main(["animate", str(STDLIB / f"{file}.mech"), "--mechanism", name,
                 "--frame", "t=0.25", "-o", str(out), "--size", "160x120"])
    assert code == 0
    assert out.is_file() and out.stat().st_size > 0
