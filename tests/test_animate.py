"""`mechc animate`, `Result.animate` and `Result.plot` (runtime/draw/), under Agg.

The files are checked with Pillow: frame counts, sizes, that the frames change, and that the
traced path is drawn where the simulation put it (the bounding box of its pixels against the
simulated path mapped to pixels by the scene's own transform).
"""

from __future__ import annotations

import base64
import contextlib
import io
import itertools
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image, ImageSequence

import mechc
from mechc.cli import animate as animatecmd
from mechc.cli import main
from mechc.runtime import draw as anim
from mechc.runtime.draw import gif as gif_writer

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
ALL_EXAMPLES = sorted(p.stem for p in EXAMPLES.glob("*.mech"))
LOCKUP = ROOT / "tests" / "diagnostics" / "simulation" / "m0601_crank_cannot_turn.mech"


def gif_frames(path: Path) -> list[np.ndarray]:
    with Image.open(path) as im:
        return [np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(im)]


def html_frames(text: str) -> list[bytes]:
    m = re.search(r"frames=(\[.*?\]), times=", text, re.S)
    assert m, "the page holds its frames as a JSON list"
    return [base64.b64decode(f) for f in json.loads(m.group(1))]


def colour_box(rgb: np.ndarray, colour: str, tol: float = 40.0, blend: float = 1.0):
    """The bounding box (x0, y0, x1, y1) of the pixels within ``tol`` of ``colour``, or of
    ``colour`` drawn over white with an opacity from ``blend`` to 1 (a thin line's pixels)."""
    want = np.array([int(colour[i:i + 2], 16) for i in (1, 3, 5)], float)
    px = rgb.astype(float)
    near = np.zeros(rgb.shape[:2], bool)
    for a in np.linspace(blend, 1.0, 11 if blend < 1 else 1):
        mix = a * want + (1 - a) * 255.0
        near |= np.sqrt(((px - mix) ** 2).sum(axis=-1)) < tol
    ys, xs = np.nonzero(near)
    assert xs.size, f"no pixel of colour {colour}"
    return np.array([xs.min(), ys.min(), xs.max(), ys.max()], float)


def path_box(scene: anim.Scene, xy: np.ndarray):
    px = scene.to_pixels(xy[np.isfinite(xy).all(axis=1)])
    return np.array([px[:, 0].min(), px[:, 1].min(), px[:, 0].max(), px[:, 1].max()])


@pytest.fixture(scope="module")
def fourbar():
    return mechc.load(EXAMPLES / "fourbar.mech").simulate()


# ---- every example, as a GIF and as a page -----------------------------------------------------

@pytest.mark.parametrize("name", ALL_EXAMPLES)
def test_every_example_animates_to_gif_and_html(name, tmp_path, capsys):
    src = EXAMPLES / f"{name}.mech"
    gif, page = tmp_path / f"{name}.gif", tmp_path / f"{name}.html"
    for out in (gif, page):
        assert main(["animate", str(src), "-o", str(out), "--frames", "12", "--size",
                     "160x120", "-q"]) == 0, capsys.readouterr().err
    frames = gif_frames(gif)
    assert len(frames) == 12
    assert all(f.shape == (120, 160, 3) for f in frames)
    for a, b in itertools.pairwise(frames):
        assert (a != b).any(), "two consecutive frames are the same picture"
    text = page.read_text(encoding="utf-8")
    pngs = html_frames(text)
    assert len(pngs) == 12
    assert Image.open(io.BytesIO(pngs[5])).size == (160, 120)
    assert len(set(pngs)) == 12
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([gif.name, page.name])


# ---- what is drawn -----------------------------------------------------------------------------

@pytest.mark.parametrize("name, point", [("fourbar", "P"), ("jansen_leg", "F"),
                                         ("planetary", "M")])
def test_the_traced_path_is_drawn_where_the_point_went(name, point, tmp_path):
    """The traced path is drawn in its body's colour, darker: what the trace adds to the
    pictures (their difference from the same frames drawn without it) lies in the simulated
    path's box, mapped to pixels, within the line's width and the dot's."""
    res = mechc.load(EXAMPLES / f"{name}.mech").simulate()
    size = (320, 240)
    scene = anim.Scene(res, size=size, trace=[point])
    assert scene.trace_colors[0] not in scene.colors.values()
    idx = anim.frame_indices(res.P.shape[0], 24)
    frames = gif_frames_of(scene, idx)
    without = gif_frames_of(anim.Scene(res, size=size, trace=()), idx)
    path = res.point(point)
    for k in (len(idx) // 2, len(idx) - 1):  # half-way (the path so far) and at the end
        ys, xs = np.nonzero((np.abs(frames[k].astype(int) - without[k]) > 24).any(axis=-1))
        got = np.array([xs.min(), ys.min(), xs.max(), ys.max()], float)
        want = path_box(scene, path[:idx[k] + 1])
        assert np.abs(got - want).max() <= 3.0, (k, got, want)  # (the dot: 2.7 px)
        # and it is the trace's colour that was added there
        colour_box(frames[k], scene.trace_colors[0], tol=12.0)


def test_no_trace_draws_no_path(fourbar, tmp_path):
    out = tmp_path / "n.png"
    colour = anim.Scene(fourbar, size=(320, 240)).trace_colors[0]
    fourbar.plot(t=0.5, size=(320, 240), path=out)
    colour_box(np.asarray(Image.open(out).convert("RGB")), colour, tol=10)  # (it is there)
    fourbar.plot(t=0.5, size=(320, 240), trace=(), path=out)
    rgb = np.asarray(Image.open(out).convert("RGB"))
    with pytest.raises(AssertionError, match="no pixel"):
        colour_box(rgb, colour, tol=10)


def test_the_axes_keep_equal_scale_and_hold_every_sample(fourbar):
    scene = anim.Scene(fourbar, size=(400, 200))
    (x0, x1), (y0, y1) = scene.ax.get_xlim(), scene.ax.get_ylim()
    assert (x1 - x0) / 400 == pytest.approx((y1 - y0) / 200)
    px = scene.to_pixels(fourbar.P.reshape(-1, 2))
    assert px.min() > 0 and px[:, 0].max() < 400 and px[:, 1].max() < 200
    # the transform the tests use is matplotlib's
    xy = fourbar.P[17, 3]
    disp = scene.ax.transData.transform(xy)
    assert scene.to_pixels(xy) == pytest.approx([disp[0], 200 - disp[1]], abs=0.01)


def test_wheels_are_inside_the_picture_and_turn():
    res = mechc.load(EXAMPLES / "planetary.mech").simulate()
    scene = anim.Scene(res, size=(300, 300))
    ring = res.wheel_names.index("ring")
    radius = res.metadata["wheels"][ring]["radius"]
    c = scene.to_pixels(res.point("O")[0])
    r_px = radius / scene.upp
    assert c[0] - r_px > 0 and c[0] + r_px < 300 and c[1] - r_px > 0
    a = gif_frames_of(scene, [0, 40])
    assert (a[0] != a[1]).any()


def gif_frames_of(scene, indices):
    return [f[:, :, :3].copy() for f in scene.frames(indices)]


def test_samples_that_do_not_assemble_are_drawn_as_gaps(tmp_path, capsys):
    out = tmp_path / "partial.gif"
    assert main(["animate", str(LOCKUP), "-o", str(out), "--allow-partial", "--frames", "36",
                 "--size", "160x120", "-q"]) == 0, capsys.readouterr().err
    frames = gif_frames(out)
    assert len(frames) == 36 and frames[0].shape == (120, 160, 3)


# ---- formats -----------------------------------------------------------------------------------

def test_the_four_bar_at_360_frames(tmp_path, capsys):
    out = tmp_path / "fourbar.gif"
    assert main(["animate", str(EXAMPLES / "fourbar.mech"), "--frames", "360", "-o",
                 str(out)]) == 0
    said = capsys.readouterr().out
    assert "360 frames" in said and "640x480" in said
    with Image.open(out) as im:
        assert im.n_frames == 360 and im.size == (640, 480)
        assert im.info["loop"] == 0
        delays = []
        for k in range(im.n_frames):
            im.seek(k)
            delays.append(im.info["duration"])
    assert sum(delays) == 12_000  # 360 frames at 30 fps: 12 s, in 10 ms steps


def test_default_frames_play_the_simulated_time_at_the_fps():
    one_s = np.arange(360) / 360.0  # 1 s in 360 samples: at least 2 s of play
    assert anim.default_frames(one_s, 30.0) == 60
    assert anim.default_frames(np.arange(720) / 360.0, 30.0) == 60  # 2 s: real time
    assert anim.default_frames(np.arange(720) / 360.0, 50.0) == 100
    assert anim.default_frames(np.arange(3000) / 100.0, 30.0) == 300  # 30 s: 10 s of play
    assert anim.default_frames(np.arange(100_000) / 1000.0, 1000.0) == anim.MAX_DEFAULT_FRAMES
    assert anim.default_frames(np.arange(20) / 20.0, 30.0) == 20  # never more than the samples
    assert anim.default_frames(np.zeros(1), 30.0) == 1
    assert anim.default_frames(np.array([0.0, np.nan]), 30.0) == 2


def test_the_default_gif_is_small_smooth_and_says_how_to_get_more(tmp_path, capsys):
    """The planetary example (720 samples over 2 s) was 720 frames and 21 MB by default."""
    out = tmp_path / "planetary.gif"
    assert main(["animate", str(EXAMPLES / "planetary.mech"), "-o", str(out)]) == 0
    said = capsys.readouterr().out
    assert "60 frames" in said and "2 s at 30 fps" in said
    assert "--frames N for more, up to 720" in said
    assert out.stat().st_size < 1_000_000
    frames = gif_frames(out)
    assert len(frames) == 60 and frames[0].shape == (480, 640, 3)
    moved = [not np.array_equal(a, b) for a, b in itertools.pairwise(frames)]
    assert all(moved)  # every frame moves the gears on
    assert not np.array_equal(frames[0], frames[30])


def test_chosen_frames_print_no_hint(tmp_path, capsys):
    out = tmp_path / "f.gif"
    assert main(["animate", str(EXAMPLES / "fourbar.mech"), "--frames", "12", "--size",
                 "80x60", "-o", str(out)]) == 0
    assert "--frames N" not in capsys.readouterr().out


def test_transparent_unchanged_pixels_decode_to_the_quantized_frames(tmp_path):
    """Each frame is drawn over the one before with its unchanged pixels transparent: what a
    decoder shows is exactly each frame through the palette, drawn again here directly."""
    res = mechc.load(EXAMPLES / "planetary.mech").simulate()
    out = tmp_path / "p.gif"
    res.animate(out, frames=24, size=(160, 120))
    scene = anim.Scene(res, size=(160, 120))
    idx = anim.frame_indices(res.P.shape[0], 24)
    scene.time_decimals(scene.times[idx[1]] - scene.times[idx[0]])
    with contextlib.closing(scene.frames(idx)) as fr:
        rgba = [f.copy() for f in fr]
    probe = sorted({0, len(idx) // 2, len(idx) - 1})
    quantize = gif_writer.Quantizer([rgba[k] for k in probe])
    want = [quantize.colors[np.asarray(quantize(f))].astype(np.uint8) for f in rgba]
    got = gif_frames(out)
    assert len(got) == 24
    for k, (g, w) in enumerate(zip(got, want, strict=True)):
        assert np.array_equal(g, w), k
    # the graphic control extensions: frames after the first mark index 255 transparent
    controls = re.findall(rb"\x21\xf9\x04(.)..(.)\x00", out.read_bytes(), re.S)
    assert len(controls) == 24
    transparent = [c for c in controls[1:] if c[0][0] & 1 and c[1][0] == 255]
    assert len(transparent) >= 20


def test_gif_loop_and_fps(fourbar, tmp_path):
    once, twice = tmp_path / "once.gif", tmp_path / "twice.gif"
    fourbar.animate(once, frames=10, size=(64, 48), loop=1, fps=10)
    fourbar.animate(twice, frames=10, size=(64, 48), loop=2, fps=10)
    with Image.open(once) as im:
        assert "loop" not in im.info and im.info["duration"] == 100
    with Image.open(twice) as im:
        assert im.info["loop"] == 1  # one repeat after the first play


def test_gif_delays_average_to_the_fps():
    assert gif_writer._gif_delays(6, 30) == [3, 4, 3, 3, 4, 3]
    assert sum(gif_writer._gif_delays(300, 30)) == 1000
    assert min(gif_writer._gif_delays(10, 100)) == 2


def test_html_page_is_self_contained_with_controls(fourbar, tmp_path):
    out = tmp_path / "fb.html"
    fourbar.animate(out, frames=20, size=(200, 150))
    text = out.read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>")
    assert 'class="mechc-play"' in text and 'type="range"' in text
    assert 'class="mechc-prev"' in text and 'class="mechc-next"' in text
    assert "http://" not in text and "https://" not in text and "src=\"data:image/png" in text
    assert len(html_frames(text)) == 20
    times = json.loads(re.search(r"times=(\[.*?\]), fps=", text, re.S).group(1))
    assert len(times) == 20 and times[0] == "0.00 s"


@pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="ffmpeg is not installed")
def test_mp4_with_ffmpeg(fourbar, tmp_path):
    out = tmp_path / "fb.mp4"
    fourbar.animate(out, frames=30, size=(161, 121))
    data = out.read_bytes()
    assert data[4:8] == b"ftyp" and len(data) > 1000
    assert [p.name for p in tmp_path.iterdir()] == ["fb.mp4"]


def _fake_ffmpeg(tmp_path: Path, body: str) -> str:
    script = tmp_path / "bin" / "ffmpeg"
    script.parent.mkdir()
    script.write_text(f"#!{sys.executable}\nimport sys\n{body}\n")
    script.chmod(0o755)
    return str(script)


def test_mp4_frames_are_piped_to_ffmpeg(fourbar, tmp_path, monkeypatch):
    """ffmpeg gets every frame's RGBA bytes on stdin and the temporary file's name last."""
    fake = _fake_ffmpeg(tmp_path, "data = sys.stdin.buffer.read()\n"
                                  "open(sys.argv[-1], 'wb').write(b'....ftyp' + str(len(data))"
                                  ".encode() + ' '.join(sys.argv[1:]).encode())")
    monkeypatch.setattr(shutil, "which", lambda name, *a, **k: fake if name == "ffmpeg"
                        else None)
    out = tmp_path / "out" / "fb.mp4"
    out.parent.mkdir()
    fourbar.animate(out, frames=7, size=(50, 40), fps=12)
    written = out.read_bytes()
    assert written.startswith(b"....ftyp" + str(7 * 50 * 40 * 4).encode())
    assert b"-s 50x40" in written and b"-r 12" in written and b"libx264" in written
    assert [p.name for p in out.parent.iterdir()] == ["fb.mp4"]


def test_a_failing_ffmpeg_is_a_diagnostic_and_writes_nothing(tmp_path, monkeypatch, capsys):
    fake = _fake_ffmpeg(tmp_path, "sys.stdin.buffer.read()\n"
                                  "print('Unknown encoder libx264', file=sys.stderr)\n"
                                  "sys.exit(1)")
    monkeypatch.setattr(shutil, "which", lambda name, *a, **k: fake if name == "ffmpeg"
                        else None)
    out = tmp_path / "out" / "fb.mp4"
    out.parent.mkdir()
    rc = main(["animate", str(EXAMPLES / "fourbar.mech"), "-o", str(out), "--frames", "5",
               "--size", "40x30", "--color", "never"])
    err = capsys.readouterr().err
    assert rc == 1
    assert "error[M0701]: cannot write `fb.mp4`: ffmpeg could not encode the video" in err
    assert "note: ffmpeg said: Unknown encoder libx264" in err and "help:" in err
    assert list(out.parent.iterdir()) == []


def test_mp4_without_ffmpeg_is_a_clean_diagnostic(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(shutil, "which", lambda *a, **k: None)
    out = tmp_path / "fb.mp4"
    rc = main(["animate", str(EXAMPLES / "fourbar.mech"), "-o", str(out), "--color", "never"])
    err = capsys.readouterr().err
    assert rc == 1
    assert err.startswith("error[M0701]: cannot write `fb.mp4`: an MP4 needs ffmpeg")
    assert "fourbar.mech:12:1" in err and "install ffmpeg" in err and "-o fb.gif" in err
    assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(anim.EncoderMissing):
        mechc.load(EXAMPLES / "fourbar.mech").simulate(steps=4).animate(out)


def test_frame_writes_one_still_of_the_right_size(tmp_path, capsys):
    png, svg = tmp_path / "pose.png", tmp_path / "pose.svg"
    assert main(["animate", str(EXAMPLES / "fourbar.mech"), "--frame", "t=0.25", "-o",
                 str(png), "--size", "300x200"]) == 0
    assert "at t = 0.25 s, sample 90" in capsys.readouterr().out
    with Image.open(png) as im:
        assert im.size == (300, 200)
    assert main(["animate", str(EXAMPLES / "fourbar.mech"), "--frame", "0.5s", "-o",
                 str(svg), "-q"]) == 0
    assert "<svg" in svg.read_text(encoding="utf-8")[:400]


def test_default_output_is_the_file_name_here(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["animate", str(EXAMPLES / "fourbar.mech"), "--frames", "3", "--size",
                 "40x30", "-q"]) == 0
    assert main(["animate", str(EXAMPLES / "fourbar.mech"), "--frame", "0", "--size",
                 "40x30", "-q"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fourbar.gif", "fourbar.png"]


# ---- failures write nothing --------------------------------------------------------------------

def test_a_lockup_gives_the_run_diagnostic_and_no_file(tmp_path, capsys):
    npz, gif = tmp_path / "out.npz", tmp_path / "out.gif"
    assert main(["run", str(LOCKUP), "-o", str(npz), "--color", "never"]) == 1
    ran = capsys.readouterr().err
    assert main(["animate", str(LOCKUP), "-o", str(gif), "--color", "never"]) == 1
    animated = capsys.readouterr().err
    diag = ran.split("mechc: nothing written")[0]
    assert "error[M0601]" in diag and animated.split("mechc: nothing written")[0] == diag
    assert "mechc: nothing written" in animated
    assert list(tmp_path.iterdir()) == []


def test_a_render_that_fails_half_way_leaves_no_file(fourbar, tmp_path, monkeypatch):
    real = anim.Scene.frames

    def broken(self, indices, progress=None):
        for k, f in enumerate(real(self, indices, progress)):
            if k == 5:
                raise RuntimeError("disk on fire")
            yield f
    monkeypatch.setattr(anim.Scene, "frames", broken)
    for name in ("a.gif", "a.html"):
        with pytest.raises(RuntimeError, match="disk on fire"):
            fourbar.animate(tmp_path / name, frames=20, size=(64, 48))
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args, message", [
    (["-o", "x.avi"], "must end in .gif, .mp4 or .html"),
    (["-o", "x.png"], "is a still: pass --frame"),
    (["--frame", "t=0.2", "-o", "x.gif"], "--frame writes one still"),
    (["--frame", "soon"], "is not a time"),
    (["--frame", "t=2"], "outside the simulated time, 0 to 1 s"),
    (["--size", "big"], "is not WIDTHxHEIGHT"),
    (["--size", "8x8"], "16 to 8192 pixels"),
    (["--fps", "0"], "--fps must be at least 0.001"),
    (["--frames", "0"], "--frames must be at least 1"),
    (["--frames", "400"], "more than the 360 samples simulated: pass --steps 400"),
    (["--trace", "Q"], "--trace: no point `Q` in `fourbar`"),
    (["--loop", "-1"], "--loop must be 0"),
    (["--dpi", "0"], "--dpi must be more than 0"),
])
def test_bad_usage_is_exit_2_with_a_message(args, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    rc = main(["animate", str(EXAMPLES / "fourbar.mech"), *args])
    err = capsys.readouterr().err
    assert rc == 2 and message in err, err
    assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_trace_and_no_trace_exclude_each_other(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["animate", str(EXAMPLES / "fourbar.mech"), "--trace", "P", "--no-trace"])
    assert exc.value.code == 2


# ---- the library API ---------------------------------------------------------------------------

def test_result_animate_returns_a_matplotlib_animation(fourbar, tmp_path):
    from matplotlib.animation import FuncAnimation

    a = fourbar.animate(frames=8, size=(120, 90))
    assert isinstance(a, FuncAnimation)
    html = a._repr_html_()  # what a notebook shows
    assert 'class="mechc-play"' in html and len(html_frames(html)) == 8
    assert "<html" not in html  # a fragment, to sit in a notebook cell
    out = tmp_path / "w.gif"
    info = a.write(out)
    assert info["frames"] == 8 and gif_frames(out)[0].shape == (90, 120, 3)
    saved = tmp_path / "mpl.gif"  # matplotlib's own writer works on it too
    a.save(saved, writer="pillow", fps=10)
    assert len(gif_frames(saved)) == 8


def test_result_plot_returns_a_figure_at_the_nearest_sample(fourbar):
    from matplotlib.figure import Figure

    fig = fourbar.plot(t=0.2501, size=(200, 100))
    assert isinstance(fig, Figure)
    assert fig.scene.readout.get_text() == "t = 0.250 s"
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    assert Image.open(buf).size == (200, 100)


def test_design_results_draw_one_design(tmp_path):
    link = mechc.load(EXAMPLES / "belt_drive.mech")
    batch = link.simulate(steps=40, params={"r2": [30.0, 45.0]})
    with pytest.raises(ValueError, match="pass design=d"):
        batch.animate()
    small = batch.plot(t=0, design=0, size=(300, 200)).scene
    large = batch.plot(t=0, design=1, size=(300, 200)).scene
    assert [w.radius for w in small.top.wheels] == [15.0, 30.0]
    assert [w.radius for w in large.top.wheels] == [15.0, 45.0]
    batch.animate(tmp_path / "d.gif", design=1, frames=5, size=(64, 48))
    assert len(gif_frames(tmp_path / "d.gif")) == 5


def test_a_result_without_drawing_metadata_still_draws(fourbar):
    bare = type(fourbar)(fourbar.P, fourbar.Phi, fourbar.valid, fourbar.point_names,
                         fourbar.drive_names, fourbar.wheel_angles, fourbar.wheel_names,
                         fourbar.structure, {})
    fig = bare.plot(t=0.3, size=(100, 80))
    fig.savefig(io.BytesIO(), format="png")


def test_the_cli_defaults_are_the_runtimes():
    assert animatecmd.DEFAULT_FPS == anim.DEFAULT_FPS
    assert animatecmd.DEFAULT_SIZE == anim.DEFAULT_SIZE
    assert animatecmd.DEFAULT_DPI == anim.DEFAULT_DPI
    assert animatecmd.MAX_DEFAULT_FRAMES == anim.MAX_DEFAULT_FRAMES
    assert animatecmd.MIN_PLAY_SECONDS == anim.MIN_PLAY_SECONDS
    assert animatecmd.MIN_FPS == anim.MIN_FPS
    assert animatecmd.MAX_PLAY_SECONDS == anim.MAX_PLAY_SECONDS
    assert animatecmd.ANIMATIONS == anim.ANIMATION_FORMATS
    assert animatecmd.STILLS == anim.STILL_FORMATS


def test_frame_indices():
    assert anim.frame_indices(360, 4).tolist() == [0, 90, 180, 270]
    assert anim.frame_indices(5).tolist() == [0, 1, 2, 3, 4]
    assert len(anim.frame_indices(5000)) == anim.MAX_DEFAULT_FRAMES
    with pytest.raises(ValueError):
        anim.frame_indices(10, 11)


def test_drawing_needs_no_display_and_no_pyplot(tmp_path):
    """In a fresh interpreter with no DISPLAY: a still and a GIF, and pyplot never loaded."""
    code = f"""
import sys, mechc
r = mechc.load({str(EXAMPLES / 'fourbar.mech')!r}).simulate(steps=12)
r.plot(t=0.5, path={str(tmp_path / 's.png')!r}, size=(80, 60))
r.animate({str(tmp_path / 'a.gif')!r}, size=(80, 60))
assert 'matplotlib.pyplot' not in sys.modules, 'pyplot was imported'
print('ok')
"""
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "MPLBACKEND",
                                                            "WAYLAND_DISPLAY")}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       cwd=tmp_path, env=env, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr
