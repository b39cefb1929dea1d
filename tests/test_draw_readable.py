"""Animations a designer can read (runtime/draw/): labels that name points or links and keep
clear of the links and of each other, one hue per part use, traces in their body's colour, the
drive marker clear of the ground pivot, rollers that show their turning, balanced framing, and
velocity or acceleration arrows on one scale.

Each test checks the picture's geometry against an independent reading: the pixels drawn, the
artists' own extents in pixels as matplotlib lays them out, or closed forms (the crank tip's
|v| = ω·r); the arrays of the arrows are computed here (central differences of the positions),
so that the drawing is tested apart from the simulation's derivatives.
"""

from __future__ import annotations

import colorsys
import contextlib
import math
from pathlib import Path

import numpy as np
import pytest

import mechc
from mechc.cli import animate as animatecmd
from mechc.cli import main
from mechc.runtime import draw as anim
from mechc.runtime.draw import framing, placement
from mechc.runtime.draw.layout import label_mode, nice_value
from mechc.runtime.draw.style import DRIVE_COLOR, GROUND_GREY, INK, body_colors
from mechc.runtime.result import Result

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def load(name: str, **kw):
    return mechc.load(EXAMPLES / f"{name}.mech").simulate(**kw)


def hue(colour: str) -> float:
    r, g, b = (int(colour[k:k + 2], 16) / 255 for k in (1, 3, 5))
    return colorsys.rgb_to_hsv(r, g, b)[0] * 360


def hue_gap(a: float, b: float) -> float:
    d = abs(a - b) % 360
    return min(d, 360 - d)


def central_differences(res) -> np.ndarray:
    """V by central differences of the positions over one periodic turn (the samples are
    evenly spaced and a crank's run is one whole turn)."""
    t = res.Phi[0]
    h = t[1] - t[0]
    return (np.roll(res.P, -1, axis=0) - np.roll(res.P, 1, axis=0)) / (2 * h)


def drawn_mask(scene, indices) -> np.ndarray:
    """The pixels any of the frames draws on (not white)."""
    union = np.zeros(scene.size[::-1], bool)
    with contextlib.closing(scene.frames(indices)) as frames:
        for f in frames:
            union |= (f[:, :, :3] < 250).any(axis=-1)
    return union


# ---- framing -----------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["fourbar", "walker", "wheel_linkage_1", "planetary",
                                  "slider_crank", "quick_return", "crossed_belt"])
def test_the_margins_are_equal_on_opposite_sides(name):
    """The free space around everything drawn over the whole run (every frame's links, wheels,
    pivots, drive arrows and the traces) is the same left and right, and above and below,
    within two pixels; the row of the time readout is left out (it is in the top margin)."""
    res = load(name)
    scene = anim.Scene(res, size=(320, 240))
    mask = drawn_mask(scene, np.arange(0, res.P.shape[0], 2))
    band = math.ceil(10 * 2.0 * scene.text_scale * scene.dpi / 72.0)
    assert not mask[band:band + 8].any(), "the drawing reaches into the readout's row"
    mask[:band] = False
    ys, xs = np.nonzero(mask)
    W, H = scene.size
    left, right = xs.min(), W - 1 - xs.max()
    top, bottom = ys.min(), H - 1 - ys.max()
    assert abs(left - right) <= 2 and abs(top - bottom) <= 2, (left, right, top, bottom)
    assert min(left, right) >= 10 and min(top, bottom) >= band  # and there is a margin
    # the axes limits hold the data at equal scale
    (x0, x1), (y0, y1) = scene.ax.get_xlim(), scene.ax.get_ylim()
    assert (x1 - x0) / W == pytest.approx((y1 - y0) / H)


def test_labels_and_arrows_are_inside_the_balanced_frame():
    res = load("fourbar")
    scene = anim.Scene(res, size=(320, 240), labels="all", vectors="v",
                       vector_values=central_differences(res),
                       label_samples=np.arange(0, 360, 4))
    mask = drawn_mask(scene, np.arange(0, 360, 4))
    band = math.ceil(10 * 2.0 * scene.text_scale * scene.dpi / 72.0)
    mask[:band] = False
    mask[-band:] = False  # (the arrows' caption)
    ys, xs = np.nonzero(mask)
    W, H = scene.size
    assert abs(xs.min() - (W - 1 - xs.max())) <= 2
    assert abs(ys.min() - (H - 1 - ys.max())) <= 2


def test_fit_and_view_centre_marks_of_fixed_pixel_size():
    """Two points 100 units apart, one with 30 pixels of mark to its left: at the scale found,
    everything fits the 200 - 2·10 pixels exactly, with 10 pixels free each side."""
    a = framing.extent(np.array([[0.0, 0.0]]), (30, 0, 0, 0))
    b = framing.extent(np.array([[100.0, 0.0]]), 0.0)
    upp = framing.fit([a, b], (200, 100), (10, 10))
    assert 100 / upp + 30 == pytest.approx(180, abs=1e-6)
    (x0, x1), _ = framing.view([a, b], upp, (200, 100))
    assert (0 - x0) / upp - 30 == pytest.approx(10, abs=1e-6)
    assert (x1 - 100) / upp == pytest.approx(10, abs=1e-6)


# ---- colours -----------------------------------------------------------------------------------

def test_each_use_has_its_own_hue_and_its_bodies_share_it():
    res = load("walker", steps=8)
    scene = anim.Scene(res, size=(160, 120))
    names = [b[0] for b in scene.top.bodies]
    by_use: dict[str, set[float]] = {}
    for b, colour in scene.colors.items():
        use = names[b].split(".")[0] if "." in names[b] else None
        if use:
            by_use.setdefault(use, set()).add(round(hue(colour)))
    assert sorted(by_use) == ["back", "front", "middle"]
    # shades of one hue (to the rounding of their 8-bit channels)
    assert all(max(h) - min(h) <= 2 for h in by_use.values()), by_use
    hues = [min(h) for h in by_use.values()]
    assert min(hue_gap(a, b) for k, a in enumerate(hues) for b in hues[k + 1:]) > 20
    # the legs' links are not all one colour: shades tell neighbours apart
    front = [c for b, c in scene.colors.items() if names[b].startswith("front.")]
    assert len(set(front)) == 3
    crank = scene.colors[names.index("crank")]
    assert min(hue_gap(hue(crank), h) for h in hues) > 20  # the walker's own crank too


def test_without_parts_the_bodies_cycle_as_before():
    assert body_colors(["crank", "coupler", "rocker"]) == list(anim.BODY_COLORS[:3])
    assert body_colors([f"b{k}" for k in range(5)])[4] == anim.BODY_COLORS[0]


def test_traces_are_in_their_bodys_colour_not_black():
    """The walker's three feet: each trace has its leg's hue, darker, and none is black."""
    res = load("walker", steps=8)
    scene = anim.Scene(res, size=(160, 120))
    bodies = scene.top.bodies
    assert len(scene.traced) == 3
    for k, i in enumerate(scene.traced):
        colour = scene.trace_colors[k]
        body = next(b for b, (_, _, pts) in enumerate(bodies) if b and i in pts)
        assert colour.lower() not in ("#000000", INK.lower())
        assert hue_gap(hue(colour), hue(scene.colors[body])) < 3
        assert scene.trace_lines[scene.names[i]].get_color().lower() == colour.lower()
    assert len(set(scene.trace_colors)) == 3


# ---- the drive marker --------------------------------------------------------------------------

def _distance_to_polygon(p: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Signed distance of points ``p`` (k, 2) to a closed polygon: negative inside."""
    from matplotlib.path import Path as MPath

    poly = poly[np.hypot(*(poly - np.roll(poly, -1, axis=0)).T) > 0]  # (no repeated corner)
    a, b = poly, np.roll(poly, -1, axis=0)
    ab = b - a
    t = np.clip(((p[:, None, :] - a) * ab).sum(-1) / (ab * ab).sum(-1), 0, 1)
    d = np.hypot(*(p[:, None, :] - (a + t[..., None] * ab)).transpose(2, 0, 1)).min(axis=1)
    inside = MPath(poly).contains_points(p)
    return np.where(inside, -d, d)


@pytest.mark.parametrize("name", ["fourbar", "jansen_leg", "walker", "slider_crank",
                                  "five_bar", "gear_pair"])
def test_the_drive_arc_never_covers_the_ground_pivot(name):
    """At every frame, every point of a rotary drive's arc on a ground pivot is clear of the
    pivot's triangle and hatched base, by more than half the two lines' widths (pixels)."""
    res = load(name)
    scene = anim.Scene(res, size=(320, 240))
    ground = [a for a in scene.static if type(a).__name__ == "Polygon"
              and a.get_edgecolor()[:3] == pytest.approx(
                  tuple(int(GROUND_GREY[k:k + 2], 16) / 255 for k in (1, 3, 5)))]
    assert ground
    drives = [(d, line) for d, line in enumerate(scene.drive_lines)
              if d in scene.pivot_drives]
    assert drives
    to_px = scene.ax.transData.transform
    clear = (1.7 * scene.scale + 1.1 * scene.scale) / 2 * scene.dpi / 72
    for s in range(0, res.P.shape[0], 5):
        scene.update(s)
        for _, line in drives:
            xy = np.column_stack(line.get_data())
            xy = to_px(xy[np.isfinite(xy).all(axis=1)])
            for poly in ground:
                edge = to_px(poly.get_xy())
                assert _distance_to_polygon(xy, edge).min() > clear, (s, name)


def test_the_drive_arc_still_shows_the_direction():
    res = load("fourbar")
    scene = anim.Scene(res, size=(320, 240))
    (d, line), = [(d, ln) for d, ln in enumerate(scene.drive_lines)]
    assert d in scene.pivot_drives
    scene.update(0)
    xy = np.column_stack(line.get_data())
    O2 = res.point("O2")[0]
    arc = xy[:29]
    radius = np.hypot(*(arc - O2).T)
    assert np.allclose(radius, radius[0])  # an arc about the pivot ...
    angles = np.degrees(np.unwrap(np.arctan2(arc[:, 1] - O2[1], arc[:, 0] - O2[0])))
    assert angles[0] == pytest.approx(-35) and angles[-1] == pytest.approx(215)  # over the top
    # ... and the head at its counter-clockwise end (the motor turns at +60 rpm)
    head = xy[30:][np.isfinite(xy[30:]).all(axis=1)]
    assert np.hypot(*(head - arc[-1]).T).min() < 1e-9
    assert line.get_color().lower() == DRIVE_COLOR.lower()


# ---- wheels ------------------------------------------------------------------------------------

def test_a_wheel_with_a_radius_only_is_a_roller_whose_spokes_turn():
    res = load("wheel_linkage_1")
    scene = anim.Scene(res, size=(320, 240))
    for k, w in enumerate(scene.top.wheels):
        art = scene.wheel_artists[k]
        assert w.teeth is None and art["outline"] is None
        assert art["disc"].get_linewidth() > 2.0 * scene.scale  # the tyre
        for s in (0, 50, 200):
            scene.update(s)
            xy = np.column_stack(art["spokes"].get_data()).reshape(-1, 3, 2)
            assert len(xy) == 4  # four spokes
            c = res.P[s, w.center]
            first = xy[0, 1] - c
            theta = res.wheel_angles[s, w.column] if w.body else 0.0
            assert math.atan2(first[1], first[0]) == pytest.approx(
                math.remainder(theta, 2 * math.pi), abs=1e-9)


def test_gears_keep_their_teeth():
    res = load("gear_pair", steps=20)
    scene = anim.Scene(res, size=(320, 240))
    assert all(a["outline"] is not None for a in scene.wheel_artists)
    scene.update(3)
    xy = np.column_stack(scene.wheel_artists[0]["spokes"].get_data()).reshape(-1, 3, 2)
    assert len(xy) == 3


# ---- labels ------------------------------------------------------------------------------------

def test_label_modes():
    assert label_mode(False) == frozenset() and label_mode(None) == frozenset()
    assert label_mode(True) == {"points"} == label_mode("points")
    assert label_mode("links") == {"links"} and label_mode("ALL") == {"points", "links"}
    with pytest.raises(ValueError, match="labels must be"):
        label_mode("bodies")
    res = load("fourbar", steps=8)
    assert anim.Scene(res, size=(160, 120), labels=True).label_names == list(res.point_names)
    links = anim.Scene(res, size=(160, 120), labels="links").label_names
    assert links == ["crank", "coupler", "rocker"]
    assert anim.Scene(res, size=(160, 120), labels="all").label_names == \
        list(res.point_names) + links


def _text_boxes(scene, s):
    """The labels' boxes in pixels as matplotlib lays them out at sample ``s``."""
    fig = scene.still(s)
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    out = []
    for t in scene.label_texts:
        if t.get_visible():
            e = t.get_window_extent(r)
            out.append((e.x0, e.y0, e.x1, e.y1))
    return np.array(out)


def _crowded() -> Result:
    """A synthetic crowded pose: a hub with eight spokes and a ring of links, all labelled,
    drawn small; names long enough to collide if they were all above right."""
    n = 8
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = np.column_stack([np.cos(ang), np.sin(ang)]) * 30.0
    pts = np.vstack([[0.0, 0.0], ring, ring * 0.55])
    S = 3
    P = np.stack([pts + [k * 2.0, 0.0] for k in range(S)])
    names = ("hub",) + tuple(f"rim{k}" for k in range(n)) + tuple(f"mid{k}" for k in range(n))
    bodies = [{"name": "ground", "kind": "ground", "points": [0]}]
    for k in range(n):
        bodies.append({"name": f"spoke{k}", "kind": "link", "points": [0, 1 + n + k, 1 + k]})
        bodies.append({"name": f"arc{k}", "kind": "link",
                       "points": [1 + k, 1 + (k + 1) % n]})
    meta = {"point_kinds": ["ground"] + ["joint"] * (2 * n), "traced": [], "bodies": bodies,
            "wheels": [], "pairs": [], "mechanism": "crowded"}
    Phi = np.vstack([np.arange(S) / S, np.arange(S, dtype=float)])
    return Result(P, Phi, np.ones(S, bool), names, ("d",), np.zeros((S, 0)), (),
                  {"I": np.zeros((0, 4))}, meta)


@pytest.mark.parametrize("labels", ["points", "all"])
def test_labels_in_a_crowded_pose_do_not_overlap(labels):
    res = _crowded()
    scene = anim.Scene(res, size=(300, 240), labels=labels)
    for s in range(3):
        boxes = _text_boxes(scene, s)
        assert len(boxes) == len(scene.label_names)
        over = placement.boxes_overlap(boxes[:, None, :], boxes[None, :, :])
        np.fill_diagonal(over, False)
        assert not over.any(), [(scene.label_names[a], scene.label_names[b])
                                for a, b in zip(*np.nonzero(over), strict=True)]


def test_point_labels_do_not_cover_the_links():
    """Every point's name in the four-bar and in Jansen's leg, at several samples, is clear of
    every link's bar and polygon edge (as drawn, in pixels)."""
    for res in (load("fourbar"), load("jansen_leg")):
        samples = [0, 60, 120, 240]
        scene = anim.Scene(res, size=(320, 240), labels="points", label_samples=samples)
        to_px = scene.ax.transData.transform
        for s in samples:
            boxes = _text_boxes(scene, s)
            segs, thick = [], []
            for _, pts, polygon, _ in scene.links:
                ends = list(zip(pts, pts[1:] + pts[:1], strict=True)) if polygon else \
                    [(pts[0], pts[-1])]
                for a, b in ends:
                    segs.append(np.concatenate([to_px(res.P[s, a]), to_px(res.P[s, b])]))
                    thick.append(1.0)
            hits = placement.box_hits_segments(boxes[None], np.array(segs)[None],
                                               np.array(thick))
            assert not hits.any(), (s, [scene.label_names[k]
                                        for k in np.flatnonzero(hits[0])])


def test_a_label_keeps_its_first_free_place_and_moves_only_when_it_must():
    """A lone point: above right (where it always was); a link through that place pushes it."""
    anchors = np.zeros((1, 1, 2))
    sizes = np.array([[20.0, 10.0]])
    none = np.zeros((1, 0, 4))
    got = placement.place(anchors, sizes, np.array([6.0]), np.array([False]), none,
                          np.zeros(0), np.zeros((1, 0, 2)), np.zeros(0))
    assert got[0, 0] == pytest.approx(placement.candidates(20, 10, 6.0)[0])
    link = np.array([[[0.0, 0.0, 40.0, 40.0]]])
    moved = placement.place(anchors, sizes, np.array([6.0]), np.array([False]), link,
                            np.array([2.0]), np.zeros((1, 0, 2)), np.zeros(0))
    box = np.concatenate([moved[0, 0], moved[0, 0] + sizes[0]])
    assert placement.box_hits_segments(box[None, None], link, np.array([2.0]))[0, 0] == 0


# ---- velocity and acceleration arrows ----------------------------------------------------------

def _arrows(scene, s):
    """The shafts drawn at sample ``s``: (tail, end) pairs in data units."""
    scene.update(s)
    xy = np.column_stack(scene.vector_artists["shafts"].get_data()).reshape(-1, 3, 2)
    return xy[:, 0], xy[:, 1]


def test_velocity_arrows_have_one_scale_and_the_crank_tip_is_omega_r():
    """The crank tip A of the four-bar turns at 60 rpm on a 20 mm crank: |v| = ω·r = 40π
    mm/s at every sample. Its arrow is that long times the run's one gain, along the
    tangent; the longest arrow of the run is VECTOR_FRACTION of the mechanism's extent."""
    res = load("fourbar")
    V = central_differences(res)
    A = res.point_names.index("A")
    omega, r = 2 * math.pi, 20.0
    assert np.hypot(*V[:, A].T) == pytest.approx(omega * r, rel=1e-4)  # (the test's own V)
    scene = anim.Scene(res, size=(320, 240), vectors="v", at=["A", "P"], vector_values=V)
    plan = scene.vectors
    assert plan.points == (A, res.point_names.index("P")) and plan.unit == "mm/s"
    span = np.ptp(res.P.reshape(-1, 2), axis=0).max()
    peak = np.hypot(*V[:, list(plan.points)].reshape(-1, 2).T).max()
    assert plan.gain * peak == pytest.approx(anim.layout.VECTOR_FRACTION * span)
    head = scene.px(anim.style.VECTOR_HEAD_PT)
    for s in (0, 90, 200):
        tails, ends = _arrows(scene, s)
        assert tails[0] == pytest.approx(res.P[s, A])
        drawn = np.hypot(*(ends[0] - tails[0])) + 0.8 * min(head, plan.gain * omega * r)
        assert drawn == pytest.approx(plan.gain * omega * r, rel=1e-3)
        tangent = res.P[s, A] - res.P[s, res.point_names.index("O2")]
        assert np.dot(ends[0] - tails[0], tangent) == pytest.approx(0, abs=1e-6 * span ** 2)
    # the caption: a round value, its arrow that long in pixels
    assert plan.reference == nice_value(peak) and plan.reference <= peak
    texts = [a.get_text() for a in scene.vector_artists["caption"] if hasattr(a, "get_text")]
    assert texts[0] == "velocity" and texts[-1] == f"= {plan.reference:g} mm/s"
    ref = scene.vector_artists["caption"][1].get_xy()
    assert np.ptp(ref[:, 0]) == pytest.approx(plan.gain * plan.reference, rel=1e-9)


def test_acceleration_arrows_and_their_defaults():
    res = load("fourbar")
    V = central_differences(res)
    h = res.Phi[0, 1] - res.Phi[0, 0]
    Acc = (np.roll(V, -1, axis=0) - np.roll(V, 1, axis=0)) / (2 * h)
    a = res.point_names.index("A")
    assert np.hypot(*Acc[:, a].T) == pytest.approx((2 * math.pi) ** 2 * 20, rel=1e-3)
    scene = anim.Scene(res, size=(320, 240), vectors="a", vector_values=Acc)
    assert scene.vectors.unit == "mm/s²"
    assert scene.vectors.points == scene.traced == (res.point_names.index("P"),)
    none = anim.Scene(res, size=(320, 240), trace=(), vectors="v", vector_values=V)
    assert none.vectors.points == tuple(i for i, k in enumerate(none.top.kinds)
                                        if k != "ground")


def test_vectors_need_the_arrays():
    res = load("fourbar", steps=8)
    if getattr(res, "V", None) is None:  # (a Result without derivatives)
        with pytest.raises(ValueError, match="no velocities"):
            anim.Scene(res, size=(160, 120), vectors="v")
    with pytest.raises(ValueError, match="'v'"):
        anim.Scene(res, size=(160, 120), vectors="speed", vector_values=np.zeros_like(res.P))
    with pytest.raises(ValueError, match="one 2-vector per sample"):
        anim.Scene(res, size=(160, 120), vectors="v", vector_values=np.zeros((3, 2)))
    with pytest.raises(KeyError, match="no point `Q`"):
        anim.Scene(res, size=(160, 120), vectors="v", at="Q",
                   vector_values=np.zeros_like(res.P))
    still = anim.Scene(res, size=(160, 120), vectors="v", vector_values=np.zeros_like(res.P))
    assert still.vectors.gain == 0
    assert "everywhere" in still.vector_artists["caption"][-1].get_text()
    still.update(3)
    assert not still.vector_artists["shafts"].get_visible()


def test_nan_velocities_draw_no_arrow_there(tmp_path):
    res = load("fourbar")
    V = central_differences(res)
    V[10:20] = np.nan  # (a singular pose: unbounded there)
    V[30] = np.inf
    scene = anim.Scene(res, size=(160, 120), vectors="v", vector_values=V)
    assert math.isfinite(scene.vectors.gain) and scene.vectors.gain > 0
    tails, _ = _arrows(scene, 15)
    assert len(tails) == 0
    assert len(_arrows(scene, 40)[0]) == 1
    res.animate(tmp_path / "v.gif", frames=12, size=(160, 120), vectors="v", vector_values=V)


# ---- the command line --------------------------------------------------------------------------

def _with_derivatives(monkeypatch):
    """`mechc run`'s simulation as it will be once it takes `derivatives`: here the test puts
    central differences on the Result."""
    real = animatecmd.simulate_or_report

    def simulate(args, result, model, plan, steps, duration, partial, derivatives=False):
        res = real(args, result, model, plan, steps, duration, partial)
        if res is not None and derivatives:
            V = central_differences(res)
            h = res.Phi[0, 1] - res.Phi[0, 0]
            object.__setattr__(res, "V", V)
            object.__setattr__(res, "A", (np.roll(V, -1, 0) - np.roll(V, 1, 0)) / (2 * h))
        return res
    monkeypatch.setattr(animatecmd, "simulate_or_report", simulate)


def test_cli_vectors_and_labels(tmp_path, monkeypatch, capsys):
    _with_derivatives(monkeypatch)
    src = str(EXAMPLES / "fourbar.mech")
    out = tmp_path / "v.gif"
    assert main(["animate", src, "--vectors", "v", "--at", "A,B", "--labels", "links", "-o",
                 str(out), "--frames", "6", "--size", "160x120", "-q"]) == 0, \
        capsys.readouterr().err
    assert out.stat().st_size > 0
    png = tmp_path / "a.png"
    assert main(["animate", src, "--vectors", "a", "--frame", "0.2", "-o", str(png),
                 "--size", "160x120", "-q"]) == 0
    assert png.stat().st_size > 0

def test_a_bare_labels_before_the_file_still_names_the_points(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["animate", "--labels", str(EXAMPLES / "fourbar.mech"), "--frames", "3",
                 "--size", "80x60", "-q"]) == 0
    assert (tmp_path / "fourbar.gif").exists()


@pytest.mark.parametrize("args, message", [
    (["--labels", "bodies"], "--labels `bodies`: write `points`, `links` or `all`"),
    (["--vectors", "x"], "--vectors `x`: write `v`"),
    (["--at", "A"], "--at names the points of the --vectors arrows"),
    (["--vectors", "v", "--at", "A,Q"], "--at: no point `Q` in `fourbar`"),
    (["--vectors", "v", "--at", ","], "--at: no point named"),
])
def test_bad_drawing_options_are_usage_errors(args, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    rc = main(["animate", str(EXAMPLES / "fourbar.mech"), *args])
    err = capsys.readouterr().err
    assert rc == 2 and message in err, err
    assert list(tmp_path.iterdir()) == []


def test_no_file_is_a_usage_error(capsys):
    assert main(["animate", "--labels"]) == 2
    assert "FILE is required" in capsys.readouterr().err


def test_on_a_tiny_canvas_names_give_way_rather_than_overlap():
    """At 120 × 90 pixels the crowded pose has no room for every name: the later names are
    left out where they would cover an earlier one, so the names drawn never overlap (before,
    every name was drawn, on top of each other)."""
    res = _crowded()
    scene = anim.Scene(res, size=(120, 90), labels="all")
    for s in range(3):
        boxes = _text_boxes(scene, s)
        assert 0 < len(boxes) < len(scene.label_names)
        over = placement.boxes_overlap(boxes[:, None, :], boxes[None, :, :])
        np.fill_diagonal(over, False)
        assert not over.any()
