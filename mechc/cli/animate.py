"""`mechc animate`: render the motion as a GIF, an MP4 or an HTML page, or one still. It owns
the command's options and their checks (size, time, frames, traced points, labels, the points
of the velocity or acceleration arrows) and the diagnostics of a missing or failing ffmpeg
(M0701). The simulation goes the way
of ``mechc run`` (``common.run_setup``, then ``common.simulate_or_report``, with the same
progress bar and the same diagnostics when a sample cannot be assembled; with ``derivatives``
for --vectors), and the drawing is the runtime's, imported in one place (``_drawing``).
Nothing is written unless the whole run and the whole rendering succeed.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .common import (
    EXIT_ERRORS,
    EXIT_OK,
    LazyProgress,
    Number,
    add_color_option,
    add_mechanism_option,
    add_param_option,
    add_root_option,
    add_sampling_options,
    numbers_usage,
    output_path,
    report_output_error,
    run_setup,
    sampling_usage,
    simulate_or_report,
    usage,
    use_color,
)

if TYPE_CHECKING:
    from types import ModuleType

    from ..compiler import CompileResult, Diagnostic, Model

__all__ = ["add_parser", "run"]

# The defaults of runtime/draw/ (scene.py and the writers), repeated here so that building the
# parser loads neither numpy nor matplotlib (tests/test_animate.py checks that they agree).
DEFAULT_FPS = 30.0
MIN_FPS = 0.001
DEFAULT_SIZE = (640, 480)
DEFAULT_DPI = 100.0
MIN_PLAY_SECONDS = 2.0
MAX_PLAY_SECONDS = 10.0
MAX_DEFAULT_FRAMES = 600
ANIMATIONS = (".gif", ".mp4", ".html")
STILLS = (".png", ".svg")

_EPILOG = """\
examples:
  mechc animate examples/fourbar.mech                     fourbar.gif, here
  mechc animate examples/jansen_leg.mech -o leg.html      a page with play/pause and a scrubber
  mechc animate examples/planetary.mech -o p.mp4 --fps 60  an MP4 (needs ffmpeg)
  mechc animate examples/fourbar.mech --frames 90 --size 480x360 --labels -o small.gif
  mechc animate examples/fourbar.mech --frame t=0.25 -o pose.png   one still
  mechc animate examples/walker.mech --labels links -o legs.gif    the links' names
  mechc animate examples/fourbar.mech --vectors v --at A,P -o v.gif  velocity arrows
  mechc animate - -o out.gif --frames 60 < examples/fourbar.mech   from standard input

defaults: 30 frames per second, and as many frames (evenly spaced over the samples) as play
the simulated time at that rate, but for at least 2 s and at most 10 s (so a 1 s turn gets 60
frames, a 2 s run 60 in real time); 640x480 pixels at 100 dpi, looping for ever; the traced
points are the file's `point`s and its `trace` list. More frames: --frames N (up to the
samples, --steps); smoother and longer: --fps 50 or --frames 240. See docs/animation.md.
"""


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "animate", help="render the motion as a GIF, MP4 or HTML page (or one still)",
        description="Simulate the mechanism's schedule, as `mechc run` does, and draw it: a GIF "
                    "(.gif), a video (.mp4, needs ffmpeg) or a self-contained HTML page with "
                    "play/pause and a scrubber (.html); with --frame, one still (.png, .svg).",
        epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    # (FILE is optional to argparse only so that the bare `--labels` may come before it,
    # as it could when it took no value: `--labels FILE` is read as `--labels` then FILE)
    p.add_argument("file", metavar="FILE", nargs="?",
                   help="a `.mech` file (`-`: standard input, called `<stdin>`; then -o is "
                        "needed)")
    p.add_argument("-o", "--output", metavar="OUT",
                   help="the file to write: .gif, .mp4 or .html; with --frame, .png or .svg "
                        "(default: the file's name with .gif, or .png with --frame, here)")
    p.add_argument("--fps", default=DEFAULT_FPS, metavar="N",
                   help="frames per second when played (default: %(default)g)")
    p.add_argument("--frames", metavar="N",
                   help="draw N frames, evenly spaced over the samples (default: enough to "
                        f"play the simulated time at --fps, for {MIN_PLAY_SECONDS:g} to "
                        f"{MAX_PLAY_SECONDS:g} s; at most {MAX_DEFAULT_FRAMES} and one per "
                        "sample)")
    p.add_argument("--size", default=f"{DEFAULT_SIZE[0]}x{DEFAULT_SIZE[1]}", metavar="WxH",
                   help="the picture's size in pixels (default: %(default)s)")
    p.add_argument("--dpi", default=DEFAULT_DPI, metavar="N",
                   help="dots per inch: how large lines and text are against the pixels "
                        "(default: %(default)g)")
    p.add_argument("--loop", default=0, metavar="N",
                   help="play N times, 0 for ever (default: 0; a GIF and the HTML page; an "
                        "MP4 plays once)")
    which = p.add_mutually_exclusive_group()
    which.add_argument("--trace", metavar="P,Q",
                       help="draw the paths of these points (default: the file's `point`s "
                            "and its `trace` list)")
    which.add_argument("--no-trace", action="store_true", help="draw no paths")
    p.add_argument("--labels", nargs="?", const="points", metavar="WHAT",
                   help="write names beside what they name: `points` (the default of a bare "
                        "--labels), `links` (links and wheels) or `all`")
    p.add_argument("--vectors", metavar="v|a",
                   help="draw velocity (`v`) or acceleration (`a`) arrows, one scale for the "
                        "whole run (the caption says it)")
    p.add_argument("--at", metavar="P,Q",
                   help="the points of the --vectors arrows (default: the traced points, or "
                        "every moving point)")
    p.add_argument("--frame", metavar="t=T",
                   help="write one still at the sample nearest to time T, in s (`t=0.25`, "
                        "`0.25` or `0.25s`); -o must then be .png or .svg")
    add_sampling_options(p)
    p.add_argument("--allow-partial", action="store_true",
                   help="draw samples that cannot be assembled as gaps (the time readout says "
                        "so), instead of stopping")
    add_mechanism_option(p)
    add_param_option(p)
    add_color_option(p)
    add_root_option(p)
    p.add_argument("-q", "--quiet", action="store_true", help="print only diagnostics")
    return p


#: the numeric options and their bounds (--steps and --duration are `common.sampling_usage`'s)
NUMBERS = (
    Number("--fps", False, MIN_FPS, 1000),
    Number("--frames", True, 1, 50_000_000),
    Number("--dpi", False, 0, 2400, above=True),
    # (a GIF stores its loop count in 16 bits)
    Number("--loop", True, 0, 65535, rule="0 (for ever) or a number of plays, at most 65,535"),
)


def _drawing() -> ModuleType:
    """The runtime's drawing package (numpy comes with it, matplotlib when it draws): the one
    place this command names it."""
    from ..runtime import draw

    return draw


_SIZE = re.compile(r"^\s*(\d+)\s*[x×X*]\s*(\d+)\s*$")
_TIME = re.compile(r"^\s*(?:t\s*=\s*)?([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(?:s)?\s*$")


#: each side of --size, in pixels
SIDE = Number("--size", True, 16, 8192, rule="16 to 8192 pixels")


def parse_size(text: str) -> tuple[int, int] | str | None:
    """(width, height) of `WxH`; None when it is not of that form, the usage error's message
    when a side is out of bounds (checked by the validator every number goes through)."""
    m = _SIZE.match(text)
    if m is None:
        return None
    w, h = SIDE.check(m.group(1)), SIDE.check(m.group(2))
    if isinstance(w, (str, float)) or isinstance(h, (str, float)):
        shown = text.strip() if len(text.strip()) <= 40 else text.strip()[:20] + "…"
        return f"--size {shown}: each side must be {SIDE.bounds()}"
    return w, h


def parse_time(text: str) -> float | None:
    m = _TIME.match(text)
    return float(m.group(1)) if m else None


LABELS = ("points", "links", "all")


def _names(text: str) -> list[str]:
    return [t for t in text.replace(" ", "").split(",") if t]


def _drawing_options(args: argparse.Namespace) -> int | None:
    """--labels, --vectors and --at checked (a usage error's exit code, or None); a bare
    `--labels` before FILE took FILE as its value: it is given back."""
    if args.labels is not None and args.labels.strip().lower() not in LABELS:
        if args.file is None:
            args.file, args.labels = args.labels, "points"
        else:
            return usage(f"--labels `{args.labels}`: write `points`, `links` or `all` (a bare "
                         "--labels names the points)")
    if args.file is None:
        return usage("FILE is required: a `.mech` file, or `-` for standard input")
    if args.labels is not None:
        args.labels = args.labels.strip().lower()
    if args.vectors is not None:
        v = args.vectors.strip().lower()
        v = {"velocity": "v", "acceleration": "a"}.get(v, v)
        if v not in ("v", "a"):
            return usage(f"--vectors `{args.vectors}`: write `v` (velocities) or `a` "
                         "(accelerations)")
        args.vectors = v
    if args.at is not None:
        if args.vectors is None:
            return usage("--at names the points of the --vectors arrows: pass --vectors v "
                         "or --vectors a too")
        if not _names(args.at):
            return usage("--at: no point named")
    return None


def run(args: argparse.Namespace) -> int:
    # ---- the options, before anything is compiled
    bad = _drawing_options(args)
    if bad is None:
        bad = sampling_usage(args)
    if bad is None:
        bad = numbers_usage(args, *NUMBERS)
    if bad is not None:
        return bad
    size = parse_size(args.size)
    if size is None:
        return usage(f"--size `{args.size}` is not WIDTHxHEIGHT in pixels, e.g. 640x480")
    if isinstance(size, str):
        return usage(size)
    t_still = None
    if args.frame is not None:
        t_still = parse_time(args.frame)
        if t_still is None:
            return usage(f"--frame `{args.frame}` is not a time: write e.g. `t=0.25` (s)")
    out = output_path(args, ".png" if t_still is not None else ".gif",
                      "to name the animation (.gif, .mp4 or .html; with --frame, .png or .svg)")
    if isinstance(out, int):
        return out
    suffix = out.suffix.lower()
    if t_still is not None:
        if suffix not in STILLS:
            return usage(f"`{out}`: --frame writes one still, as .png or .svg")
    elif suffix in STILLS:
        return usage(f"`{out}` is a still: pass --frame t=T to draw one, or write an "
                     "animation (.gif, .mp4 or .html)")
    elif suffix not in ANIMATIONS:
        return usage(f"`{out}` must end in .gif, .mp4 or .html (or, with --frame, .png or "
                     ".svg)")

    # ---- compile and plan, as `mechc run` does
    got = run_setup(args, out)
    if isinstance(got, int):
        return got
    result, model, plan, steps, duration = got
    names = [p.name for p in model.points]
    trace: Sequence[str] | None = None
    if args.no_trace:
        trace = ()
    elif args.trace is not None:
        trace = [t for t in args.trace.replace(" ", "").split(",") if t]
        unknown = [t for t in trace if t not in names]
        if unknown or not trace:
            what = f"no point `{unknown[0]}`" if unknown else "no point named"
            return usage(f"--trace: {what} in `{model.name}` (its points are "
                         + ", ".join(f"`{n}`" for n in names) + ")")
    at = None if args.at is None else _names(args.at)
    unknown = [t for t in at or () if t not in names]
    if unknown:
        return usage(f"--at: no point `{unknown[0]}` in `{model.name}` (its points are "
                     + ", ".join(f"`{n}`" for n in names) + ")")
    if args.frames is not None and args.frames > steps:
        return usage(f"--frames {args.frames} is more than the {steps} samples simulated: "
                     f"pass --steps {args.frames} or more")
    if t_still is not None and not 0 <= t_still <= duration:
        return usage(f"--frame t={t_still:g} is outside the simulated time, 0 to "
                     f"{duration:g} s")

    anim = _drawing()
    color = use_color(args.color, sys.stderr)
    if suffix == ".mp4" and anim.find_ffmpeg() is None:
        _report(result, color, _no_ffmpeg(model, out))
        return EXIT_ERRORS

    # ---- simulate, exactly as `mechc run` does (with the derivatives for --vectors)
    args.derivatives = derivatives = args.vectors is not None
    res = simulate_or_report(args, result, model, plan, steps, duration,
                             "--allow-partial draws it with gaps there")
    if res is None:
        return EXIT_ERRORS
    drawing = {"vectors": args.vectors, "at": at} if derivatives else {}

    # ---- draw
    bar = LazyProgress(f"rendering `{model.name}`", enabled=sys.stderr.isatty())
    try:
        if t_still is not None:
            info = anim.write_still(res, out, t_still, size=size, dpi=args.dpi, trace=trace,
                                    labels=args.labels or False, **drawing)
        else:
            info = anim.write_animation(res, out, fps=args.fps, frames=args.frames, size=size,
                                        dpi=args.dpi, loop=args.loop, trace=trace,
                                        labels=args.labels or False, progress=bar.update,
                                        **drawing)
    except anim.EncoderMissing:
        bar.close()
        _report(result, color, _no_ffmpeg(model, out))
        return EXIT_ERRORS
    except anim.EncoderFailed as exc:
        bar.close()
        _report(result, color, _ffmpeg_failed(model, out, exc))
        return EXIT_ERRORS
    except OSError as exc:  # the runtime's OutputError: where the file goes, not a bug
        bar.close()
        return report_output_error(exc, color, out)
    finally:  # an interrupt too takes the bar away (and gives the cursor back)
        bar.close()
    if not args.quiet:
        W, H = info["size"]
        if t_still is not None:
            print(f"wrote {out} (`{model.name}` at t = {info['time']:g} s, sample "
                  f"{info['sample']}; {W}x{H} pixels)")
        else:
            n = info["frames"]
            more = (f"; --frames N for more, up to {steps}" if args.frames is None
                    and n < steps else "")
            print(f"wrote {out} (`{model.name}`: {n} frame{'' if n == 1 else 's'}, {W}x{H} pixels, "
                  f"{info['seconds']:.3g} s at {args.fps:g} fps{more})")
    return EXIT_OK


def _report(result: CompileResult, color: bool, diag: Diagnostic) -> None:
    from ..compiler.render import print_diagnostics

    print_diagnostics([diag], result.sources, sys.stderr, color=color)


def _no_ffmpeg(model: Model, out: Path) -> Diagnostic:
    from ..compiler.diagnostics import Diagnostic

    stem = out.stem or model.name
    return Diagnostic(
        "M0701", f"cannot write `{out.name}`: an MP4 needs ffmpeg, which is not installed",
        model.origin, f"`{model.name}` is not animated",
        notes=("mechc looks for the `ffmpeg` program on PATH to encode MP4 videos; GIFs and "
               "HTML pages need nothing else",),
        help=f"install ffmpeg (e.g. `apt install ffmpeg`, `brew install ffmpeg`, or from "
             f"ffmpeg.org), or write a GIF or an HTML page instead: `-o {stem}.gif` or "
             f"`-o {stem}.html`")


def _ffmpeg_failed(model: Model, out: Path, exc: Any) -> Diagnostic:
    """``exc``: the drawing module's ``EncoderFailed`` (``detail``: what ffmpeg said)."""
    from ..compiler.diagnostics import Diagnostic

    stem = out.stem or model.name
    notes = (f"ffmpeg said: {exc.detail}",) if exc.detail else ()
    return Diagnostic(
        "M0701", f"cannot write `{out.name}`: {exc}", model.origin,
        f"`{model.name}` is not animated", notes=notes,
        help=f"check that ffmpeg can encode H.264 (`ffmpeg -encoders | grep libx264`), or "
             f"write a GIF or an HTML page instead: `-o {stem}.gif` or `-o {stem}.html`")
