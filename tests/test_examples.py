"""The project's example library (`examples/*.mech`).

Every example must compile with no errors and no warnings, state its degrees of freedom in its
header comment (`# DOF: N`), and that figure must agree with two counts made here without the
compiler's own analysis: Grübler–Kutzbach over the model's bodies and joints, and the rank of
the constraint Jacobian at the sketched pose (the instantaneous mobility).

A few examples are also checked against hand computation of their sketch: the Jansen leg's bar
lengths are the holy numbers, meshing wheels sit r1 + r2 (or |r1 - r2|) apart, slider pins lie
on their rails, and so on. These are independent of how the compiler evaluates constructions.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from mechc.compiler import compile_file
from mechc.compiler.diagnostics import Severity
from mechc.compiler.model import GROUND, DriveKind, PairKind

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES_DIR = ROOT / "examples"
EXAMPLES = sorted(EXAMPLES_DIR.glob("*.mech"))
IDS = [p.stem for p in EXAMPLES]

#: The examples the library promises (more may be added).
REQUIRED = ["fourbar", "double_rocker", "parallelogram", "slider_crank", "offset_slider_crank",
            "tilted_slider", "inverted_slider_crank", "quick_return", "scotch_yoke", "five_bar",
            "stephenson_six_bar", "watt_six_bar", "jansen_leg", "hydraulic_boom", "class3_triad",
            "planetary", "belt_drive", "crossed_belt", "gear_pair", "geared_five_bar",
            "cam_follower_like", "drag_link", "uses_std", "wheel_linkage_1", "wheel_linkage_2",
            "differential", "hypocycloid"]

_CACHE: dict[str, object] = {}


def compiled(name: str):
    """The CompileResult of `examples/NAME.mech` (compiled once per test session)."""
    if name not in _CACHE:
        _CACHE[name] = compile_file(EXAMPLES_DIR / f"{name}.mech")
    return _CACHE[name]


def model(name: str):
    """The example's mechanism (the last in the file, as `mechc run` would pick)."""
    return compiled(name).models[-1]


def cross(u, v) -> float:
    """The z component of the cross product of two plane vectors."""
    return float(u[0] * v[1] - u[1] * v[0])


def pt(m, name: str) -> np.ndarray:
    p = m.points[m.point_index(name)]
    return np.array([p.x, p.y])


def dist(m, a: str, b: str) -> float:
    return float(np.hypot(*(pt(m, b) - pt(m, a))))


def off_line(m, c: str, a: str, b: str) -> float:
    """Distance of point c from the line through a and b."""
    pa, pb, pc = pt(m, a), pt(m, b), pt(m, c)
    d = pb - pa
    return abs(cross(d, pc - pa)) / float(np.hypot(*d))


def wheel(m, name: str):
    return next(w for w in m.wheels if w.name == name)


def header_dof(path: Path) -> int | None:
    """The N of a `# DOF: N` line in the file's leading comment block."""
    for line in path.read_text(encoding="utf-8").splitlines():
        s = line.strip()
        if not s:
            continue
        if not s.startswith("#"):
            break
        match = re.fullmatch(r"#\s*DOF:\s*(\d+)\b.*", s)
        if match:
            return int(match.group(1))
    return None


# ---- every example -----------------------------------------------------------------------------


def test_the_library_is_complete():
    missing = [n for n in REQUIRED if not (EXAMPLES_DIR / f"{n}.mech").is_file()]
    assert not missing, f"missing examples: {missing}"


@pytest.mark.parametrize("path", EXAMPLES, ids=IDS)
def test_example_compiles_cleanly(path: Path):
    result = compiled(path.stem)
    problems = [f"{d.severity.value}[{d.code}]: {d.message}" for d in result.diagnostics
                if d.severity in (Severity.ERROR, Severity.WARNING)]
    assert problems == []
    assert result.ok
    assert len(result.models) >= 1


@pytest.mark.parametrize("path", EXAMPLES, ids=IDS)
def test_example_header_states_dof(path: Path):
    text = path.read_text(encoding="utf-8")
    assert text.startswith("#"), "an example opens with a header comment saying what it is"
    assert header_dof(path) is not None, "the header comment has no `# DOF: N` line"


def grubler(m) -> int:
    """Grübler–Kutzbach: 3 (n - 1) - 2 j1 - j2.

    j1: revolutes (a point on k bodies is k - 1 of them) and prismatic joints; j2: pins in
    slots and rolling pairs (gears, belts), whose centre distance is already held by a body.
    """
    n = len(m.bodies)
    revolutes = sum(max(0, len(m.bodies_of(i)) - 1) for i in range(len(m.points)))
    prismatic = sum(1 for s in m.slots if s.block is not None)
    pins = len(m.slots) - prismatic
    return 3 * (n - 1) - 2 * (revolutes + prismatic) - pins - len(m.pairs)


def mobility(m) -> int:
    """3 (n - 1) minus the rank of the velocity constraints at the sketched pose.

    Each moving body has a velocity (vx, vy, w); a point p of it moves at
    (vx - w p.y, vy + w p.x). The constraints are linear in these, so the Jacobian's column k
    is the constraint rates for the k-th unit velocity.
    """
    nb = len(m.bodies)
    holders = [m.bodies_of(i) for i in range(len(m.points))]
    xy = np.array([[p.x, p.y] for p in m.points])

    def rates(q: np.ndarray) -> list[float]:
        def vel(b: int, i: int) -> np.ndarray:
            if b == GROUND:
                return np.zeros(2)
            vx, vy, w = q[3 * (b - 1):3 * b]
            return np.array([vx - w * xy[i, 1], vy + w * xy[i, 0]])

        def omega(b: int) -> float:
            return 0.0 if b == GROUND else float(q[3 * b - 1])

        out: list[float] = []
        for i, bodies in enumerate(holders):
            for b in bodies[1:]:
                out.extend(vel(b, i) - vel(bodies[0], i))
        for s in m.slots:
            a, e, c = xy[s.start], xy[s.end], xy[s.carried]
            carrier = s.block if s.block is not None else holders[s.carried][0]
            va, ve, vc = vel(s.body, s.start), vel(s.body, s.end), vel(carrier, s.carried)
            out.append(cross(vc - va, e - a) + cross(c - a, ve - va))
            if s.block is not None:
                out.append(omega(s.block) - omega(s.body))
        for pair in m.pairs:
            w1, w2 = m.wheels[pair.first], m.wheels[pair.second]
            d = xy[w2.center] - xy[w1.center]
            vd = vel(w2.body, w2.center) - vel(w1.body, w1.center)
            out.append(float(d @ vd))  # the centre distance is kept
            phi = cross(d, vd) / float(d @ d)
            sign = 1.0 if pair.kind in (PairKind.EXTERNAL, PairKind.CROSSED) else -1.0
            out.append(w1.radius * (omega(w1.body) - phi)
                       + sign * w2.radius * (omega(w2.body) - phi))
        return out

    unknowns = 3 * (nb - 1)
    columns = [rates(np.eye(unknowns)[k]) for k in range(unknowns)]
    jac = np.array(columns).T
    if jac.size == 0:
        return unknowns
    sv = np.linalg.svd(jac, compute_uv=False)
    rank = int((sv > 1e-9 * max(1.0, float(sv.max()))).sum())
    return unknowns - rank


@pytest.mark.parametrize("path", EXAMPLES, ids=IDS)
def test_stated_dof_matches_hand_counts(path: Path):
    stated = header_dof(path)
    m = model(path.stem)
    assert grubler(m) == stated, "Grübler–Kutzbach disagrees with the header's DOF"
    assert mobility(m) == stated, "the sketch's instantaneous mobility disagrees with the header"
    assert len(m.drives) == stated, "every example is driven in all of its degrees of freedom"
    (analysis,) = [a for a in compiled(path.stem).analyses if a.model.name == m.name]
    assert analysis.mobility.dof_free == stated, "the pebble game disagrees with the header"
    assert analysis.mobility.dof == 0, "motion is left after the drives"


# ---- sketches against hand computation ---------------------------------------------------------

HOLY = {"a": 38, "b": 41.5, "c": 39.3, "d": 40.1, "e": 55.8, "f": 39.4, "g": 36.7, "h": 65.7,
        "i": 49, "j": 50, "k": 61.9, "l": 7.8, "m": 15}


def test_jansen_leg_has_the_holy_numbers():
    m = model("jansen_leg")
    assert np.allclose(pt(m, "O"), (0, 0)) and np.allclose(pt(m, "Z"), (-HOLY["a"], -HOLY["l"]))
    bars = {"m": ("O", "X"), "j": ("X", "T"), "b": ("Z", "T"), "e": ("T", "W"),
            "d": ("Z", "W"), "k": ("X", "M"), "c": ("Z", "M"), "f": ("W", "N"),
            "g": ("N", "M"), "h": ("N", "F"), "i": ("M", "F")}
    for letter, (p, q) in bars.items():
        assert dist(m, p, q) == pytest.approx(HOLY[letter], abs=1e-9), letter
    # the bars are the bodies the example declares
    bodies = {frozenset(m.points[i].name for i in b.points) for b in m.bodies[1:]}
    assert bodies == {frozenset(s) for s in (("O", "X"), ("X", "T"), ("X", "M"), ("Z", "M"),
                                             ("Z", "T", "W"), ("W", "N"), ("N", "M", "F"))}
    # the standard assembly: the leg hangs left of the axle and the foot is lowest
    assert pt(m, "F")[1] < min(pt(m, n)[1] for n in "ZXTWMN")
    assert pt(m, "W")[0] < pt(m, "Z")[0] < 0


def test_planetary_center_distances():
    m = model("planetary")
    sun, planet, ring = (wheel(m, n) for n in ("sun", "planet", "ring"))
    for w, z in ((sun, 40), (planet, 20), (ring, 80)):
        assert w.teeth == z and w.radius == pytest.approx(w.module * z / 2, abs=1e-12)
    oa = dist(m, "O", "A")
    assert oa == pytest.approx(sun.radius + planet.radius, abs=1e-9)
    assert oa == pytest.approx(ring.radius - planet.radius, abs=1e-9)
    kinds = {(m.wheels[p.first].name, m.wheels[p.second].name): p.kind for p in m.pairs}
    assert kinds == {("sun", "planet"): PairKind.EXTERNAL, ("ring", "planet"): PairKind.INTERNAL}
    assert sun.body == GROUND


@pytest.mark.parametrize("name, first, second, z1, z2", [
    ("gear_pair", "pinion", "gear", 20, 40),
    ("geared_five_bar", "small", "large", 20, 40),
])
def test_gear_centres_are_r1_plus_r2_apart(name, first, second, z1, z2):
    m = model(name)
    w1, w2 = wheel(m, first), wheel(m, second)
    assert (w1.teeth, w2.teeth) == (z1, z2)
    assert w1.radius == pytest.approx(2 * z1 / 2) and w2.radius == pytest.approx(2 * z2 / 2)
    d = math.dist(*(pt(m, m.points[w.center].name) for w in (w1, w2)))
    assert d == pytest.approx(w1.radius + w2.radius, abs=1e-9)


def test_belt_pulleys_are_apart():
    for name, kind in (("belt_drive", PairKind.OPEN), ("crossed_belt", PairKind.CROSSED)):
        m = model(name)
        (pair,) = m.pairs
        assert pair.kind is kind
        w1, w2 = m.wheels[pair.first], m.wheels[pair.second]
        d = dist(m, m.points[w1.center].name, m.points[w2.center].name)
        assert d > w1.radius + w2.radius


@pytest.mark.parametrize("name, crank, rod, rail_y", [
    ("slider_crank", 25, 90, 0), ("offset_slider_crank", 25, 90, 20)])
def test_slider_pin_on_its_rail(name, crank, rod, rail_y):
    m = model(name)
    assert dist(m, "O", "A") == pytest.approx(crank, abs=1e-9)
    assert dist(m, "A", "C") == pytest.approx(rod, abs=1e-9)
    assert pt(m, "C")[1] == pytest.approx(rail_y, abs=1e-9)
    assert off_line(m, "C", "R1", "R2") < 1e-9


def test_offset_slider_stroke_by_hand():
    # stroke of an offset slider-crank: sqrt((l + r)^2 - e^2) - sqrt((l - r)^2 - e^2)
    r, l, e = 25, 90, 20
    stroke = math.sqrt((l + r) ** 2 - e ** 2) - math.sqrt((l - r) ** 2 - e ** 2)
    assert stroke == pytest.approx(51.4009, abs=1e-4)
    m = model("offset_slider_crank")
    rail = dist(m, "R1", "R2")
    # both dead centres lie inside the rail segment
    x_far, x_near = math.sqrt((l + r) ** 2 - e ** 2), math.sqrt((l - r) ** 2 - e ** 2)
    assert pt(m, "R1")[0] < x_near and x_far < pt(m, "R1")[0] + rail


def test_tilted_slider_on_its_30_degree_rail():
    m = model("tilted_slider")
    axis = np.array([math.cos(math.radians(30)), math.sin(math.radians(30))])
    for name in ("R1", "R2", "C", "K"):
        assert abs(cross(axis, pt(m, name))) < 1e-9, name
    assert dist(m, "A", "C") == pytest.approx(80, abs=1e-9)
    (s,) = m.slots
    assert s.block is not None and m.bodies[s.block].name == "piston"


@pytest.mark.parametrize("name, pin, a, b", [
    ("inverted_slider_crank", "A", "O4", "S"),
    ("quick_return", "A", "O4", "B"),
    ("quick_return", "C", "G1", "G2"),
    ("scotch_yoke", "A", "S1", "S2"),
    ("scotch_yoke", "Y", "G1", "G2"),
    ("uses_std", "S", "G1", "G2"),
    ("hydraulic_boom", "K", "Q", "P"),
    ("hydraulic_boom", "Pc", "Q", "P"),
    ("cam_follower_like", "F", "G1", "G2"),
])
def test_carried_points_lie_on_their_lines(name, pin, a, b):
    assert off_line(model(name), pin, a, b) < 1e-9


def test_quick_return_by_hand():
    m = model("quick_return")
    r, d = dist(m, "O2", "A"), dist(m, "O2", "O4")
    assert (r, d) == pytest.approx((25, 60))
    assert dist(m, "O4", "B") == pytest.approx(150, abs=1e-9)
    assert dist(m, "B", "C") == pytest.approx(60, abs=1e-9)
    beta = math.degrees(math.asin(r / d))
    assert (180 + 2 * beta) / (180 - 2 * beta) == pytest.approx(1.7533, abs=1e-4)


def test_parallelogram_is_exact():
    m = model("parallelogram")
    assert np.allclose(pt(m, "B") - pt(m, "A"), pt(m, "O4") - pt(m, "O2"), atol=1e-12)


def test_double_rocker_swing_stays_inside_its_limits():
    m = model("double_rocker")
    frame, inp = dist(m, "O2", "O4"), dist(m, "O2", "A")
    cpl, out = dist(m, "A", "B"), dist(m, "O4", "B")
    assert min(frame, inp, cpl, out) == cpl  # the coupler is the shortest: double rocker
    assert cpl + frame <= inp + out  # Grashof
    # input limits: A is |out - cpl| or out + cpl from O4 (cosine law)
    lo = math.acos((inp ** 2 + frame ** 2 - (out - cpl) ** 2) / (2 * inp * frame))
    hi = math.acos((inp ** 2 + frame ** 2 - (out + cpl) ** 2) / (2 * inp * frame))
    (drive,) = m.drives
    angles = drive.law(np.linspace(0, m.duration, 1001))
    assert lo < angles.min() and angles.max() < hi


def test_five_bar_and_six_bars():
    m = model("five_bar")
    assert dist(m, "A", "C") == pytest.approx(70, abs=1e-9)
    assert dist(m, "B", "C") == pytest.approx(70, abs=1e-9)
    assert pt(m, "C")[1] > pt(m, "A")[1]
    assert all(d.kind is DriveKind.ROTARY for d in m.drives) and len(m.drives) == 2

    def ternaries(m):
        return [b for b in m.bodies[1:] if len(b.points) == 3]

    # Stephenson: the ternary coupler shares no joint with the (ternary) ground
    st = model("stephenson_six_bar")
    (plate,) = ternaries(st)
    assert not set(plate.points) & set(st.bodies[GROUND].points)
    # Watt: the ternary rocker is pinned to ground directly
    wt = model("watt_six_bar")
    (rocker,) = [b for b in ternaries(wt) if b.name == "rocker"]
    assert set(rocker.points) & set(wt.bodies[GROUND].points)


def test_class3_triad_structure():
    m = model("class3_triad")
    plate = next(b for b in m.bodies if b.name == "plate")
    joints = [i for i in plate.points if len(m.bodies_of(i)) > 1]
    assert len(joints) == 3
    ground = set(m.bodies[GROUND].points)
    outer = []
    for j in joints:
        (link,) = [b for b in m.bodies_of(j) if m.bodies[b].name != "plate"]
        assert len(m.bodies[link].points) == 2  # a binary link
        (other,) = [i for i in m.bodies[link].points if i != j]
        outer.append(other in ground)
    assert sorted(outer) == [False, True, True]  # two links to ground, one to the crank


def test_hydraulic_boom_schedule():
    m = model("hydraulic_boom")
    (drive,) = m.drives
    assert drive.kind is DriveKind.LINEAR_BETWEEN
    assert drive.law.initial == pytest.approx(dist(m, "P", "Q"), abs=1e-12)
    values = drive.law(np.array([0.0, 2.0, 2.5, 3.0, 5.0]))
    assert values - drive.law.initial == pytest.approx([0, 20, 20, 20, 0], abs=1e-12)


def test_cam_follower_lift_profile():
    m = model("cam_follower_like")
    (drive,) = m.drives
    assert drive.kind is DriveKind.LINEAR_SLOT
    t = np.array([0.0, 0.1, 0.25, 0.4, 0.5, 0.6, 0.75, 0.9, 0.95])
    lift = drive.law(t) - drive.law.initial
    assert lift == pytest.approx([0, 0, 4, 8, 8, 8, 4, 0, 0], abs=1e-12)


def test_drag_link_in_centimetres():
    m = model("drag_link")
    assert m.unit == "cm"
    assert pt(m, "O4") == pytest.approx((2, 0))
    assert dist(m, "O2", "A") == pytest.approx(4, abs=1e-12)
    links = sorted([dist(m, "O2", "O4"), dist(m, "O2", "A"), dist(m, "A", "B"),
                    dist(m, "O4", "B")])
    assert links[0] == pytest.approx(dist(m, "O2", "O4"))  # the frame is shortest
    assert links[0] + links[3] <= links[1] + links[2]  # Grashof: a double crank
    text = (EXAMPLES_DIR / "drag_link.mech").read_text(encoding="utf-8")
    assert re.search(r"^param \w+ += [\d.]+ cm +in [\d.]+ cm \.\. [\d.]+ cm", text, re.M)


def test_uses_std_takes_the_library_dimensions():
    text = (EXAMPLES_DIR / "uses_std.mech").read_text(encoding="utf-8")
    assert 'import "std/fourbar.mech"' in text and "use four = crank_rocker()" in text
    m = model("uses_std")
    # the standard crank-rocker's params: crank 20, coupler 70, rocker 50, frame 60
    assert dist(m, "four.O2", "four.A") == pytest.approx(20, abs=1e-9)
    assert dist(m, "four.A", "four.B") == pytest.approx(70, abs=1e-9)
    assert dist(m, "four.O4", "four.B") == pytest.approx(50, abs=1e-9)
    assert dist(m, "four.O2", "four.O4") == pytest.approx(60, abs=1e-9)
    assert dist(m, "four.O4", "E") == pytest.approx(80, abs=1e-9)
    # the part's rocker folded into the extended rocker: one body through O4, B and E
    assert "four.rocker" not in [b.name for b in m.bodies]


# ---- all examples in one session ---------------------------------------------------------------


def test_one_session_gives_the_same_sketch_as_separate_files():
    import gc

    from mechc.compiler import Session

    session = Session()
    # Each collection frees the last mechanism's scopes, as a long session eventually does.
    # What the suite made before this test is frozen out of them (gc.freeze): a collection
    # then walks only what the session made (0.1 s, not 1 s+ through the whole suite's heap
    # each), and still frees all of that, so freed objects' ids are reused as before.
    gc.freeze()
    try:
        for path in EXAMPLES:
            session.add_file(path)
            gc.collect()
    finally:
        gc.unfreeze()
    together = {m.name: m for m in session.result().models}
    for path in EXAMPLES:
        for alone in compiled(path.stem).models:
            other = together[alone.name]
            assert [(p.name, p.x, p.y) for p in other.points] == \
                   [(p.name, p.x, p.y) for p in alone.points], alone.name
