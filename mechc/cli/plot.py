"""`mechc plot`: simulate a mechanism's schedule and draw quantities against time or a drive's
value, as a PNG or an SVG. It owns the command's options and its diagnostics: a quantity that
is not one (``M0703``), an x axis that is neither `t` nor a drive (``M0704``), an output that is
not `.png` or `.svg` (``M0705``), nothing to plot (``M0706``). The simulation goes the way of
``mechc run`` (``common.run_setup``, ``common.simulate_or_report``); the figure is the
runtime's (``runtime/draw/plots.py``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .common import (
    EXIT_ERRORS,
    EXIT_OK,
    add_color_option,
    add_mechanism_option,
    add_param_option,
    add_root_option,
    add_sampling_options,
    output_name_usage,
    report_output_error,
    run_setup,
    sampling_usage,
    simulate_or_report,
    usage,
    use_color,
)

if TYPE_CHECKING:
    from ..compiler import CompileResult, Diagnostic, Model

__all__ = ["add_parser", "run"]

FORMATS = (".png", ".svg")

_EPILOG = """\
examples:
  mechc plot examples/fourbar.mech                        the file's measures, fourbar.png
  mechc plot examples/fourbar.mech --y mu --x motor -o mu.svg   against the crank's angle
  mechc plot examples/slider_crank.mech --y C.x,M.y        two coordinates, one panel (mm)

--y takes measures (`measure NAME = ...` in the file), points' quantities (B.x, B.y; B.vx, B.vy,
B.v, B.ax, B.ay, B.a when the run computes derivatives) and drives (their values); the curves
of one unit share a panel. Angles are shown in degrees. See docs/animation.md, "Plots".
"""


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "plot", help="draw measures and point quantities against time or a drive (PNG, SVG)",
        description="Simulate the mechanism's schedule, as `mechc run` does, and draw the "
                    "quantities named by --y against time or a drive's value.",
        epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("file", metavar="FILE",
                   help="a `.mech` file (`-`: standard input, called `<stdin>`; then -o is "
                        "needed)")
    p.add_argument("--y", metavar="Q,R",
                   help="the quantities to draw, comma-separated (default: the file's "
                        "measures)")
    p.add_argument("--x", metavar="t|DRIVE", default="t",
                   help="the x axis: `t` (the time, default) or a drive's name (its value)")
    p.add_argument("-o", "--output", metavar="OUT",
                   help="the picture, .png or .svg (default: the file's name with .png, here)")
    add_sampling_options(p)
    p.add_argument("--allow-partial", action="store_true",
                   help="leave samples that cannot be assembled out of the curves, instead of "
                        "stopping")
    add_mechanism_option(p)
    add_param_option(p)
    add_color_option(p)
    add_root_option(p)
    p.add_argument("-q", "--quiet", action="store_true", help="print only diagnostics")
    return p


def run(args: argparse.Namespace) -> int:
    bad = sampling_usage(args)
    if bad is not None:
        return bad
    bad = output_name_usage(args.output)
    if bad is not None:
        return bad
    if args.output == "-":  # `-.png` is no answer: a picture is not written to a terminal
        return usage("a plot is a picture file, not standard output: name it, e.g. "
                     "`-o plot.png` or `-o plot.svg`")
    if args.output is None and args.file == "-":
        return usage("reading standard input, -o is needed (.png or .svg) to name the picture")
    out = Path(args.output) if args.output is not None else Path(Path(args.file).stem + ".png")
    wanted = [w.strip() for w in args.y.split(",")] if args.y is not None else None
    if wanted is not None and not all(wanted):
        return usage("--y takes names separated by commas (`--y B.vx,mu`), with no empty one")
    if wanted is not None:  # `--y mu,mu`: one curve (a second would hide the first)
        wanted = list(dict.fromkeys(wanted))
    color = use_color(args.color, sys.stderr)
    got = run_setup(args, out)
    if isinstance(got, int):
        return got
    result, model, plan, steps, duration = got
    if out.suffix.lower() not in FORMATS:  # (after the compile: it names the mechanism)
        return _fail(result, color, _diag(
            model, "M0705", f"cannot write `{out.name}`: a plot is a PNG or an SVG picture",
            "not plotted", help=f"name the output `{out.stem or model.name}.png` or "
                                f"`{out.stem or model.name}.svg`"))
    if wanted is None:
        wanted = [m.name for m in model.measures]
        if not wanted:
            return _fail(result, color, _diag(
                model, "M0706", f"`{model.name}` has no measure to plot", "no `measure` here",
                help="name what to draw (`--y B.x,B.y`), or add a line such as "
                     "`measure mu = angle(coupler, rocker)` to the mechanism"))
    drive_units = {d.name: ("rad" if d.law.quantity == "angle" else model.unit)
                   for d in model.drives}
    if args.x != "t" and args.x not in drive_units:
        return _fail(result, color, _diag(
            model, "M0704", f"`--x {args.x}` is neither `t` nor a drive of `{model.name}`",
            "not an axis", help="the x axis is `t` (the time)" + (
                " or a drive: " + ", ".join(f"`{d}`" for d in drive_units)
                if drive_units else "")))
    # a point's velocity or acceleration asked for: the run computes the derivatives
    args.derivatives = any("." in n and n.rsplit(".", 1)[1] in _RATE_ATTRS for n in wanted)
    res = simulate_or_report(args, result, model, plan, steps, duration,
                             "--allow-partial leaves those samples out of the curves")
    if res is None:
        return EXIT_ERRORS
    from ..runtime.draw.plots import UnknownQuantity, curve, write_plot

    for name in wanted:
        try:
            curve(res, name, drive_units)
        except UnknownQuantity as exc:
            return _fail(result, color, _unknown(model, exc))
    from ..runtime.files import OutputError

    try:
        write_plot(res, out, wanted, args.x, drive_units=drive_units)
    except OutputError as exc:
        return report_output_error(exc, color)
    if not args.quiet:
        print(f"wrote `{out}`: {', '.join(wanted)} against "
              f"{'t' if args.x == 't' else args.x} over {res.P.shape[0]} samples")
    return EXIT_OK


#: the point quantities of the derivatives (runtime/draw/plots.py's)
_RATE_ATTRS = frozenset({"vx", "vy", "v", "ax", "ay", "a"})


def _diag(model: Model, code: str, message: str, label: str, **kw: Any) -> Diagnostic:
    from ..compiler.diagnostics import Diagnostic

    return Diagnostic(code, message, model.origin, label, **kw)


def _unknown(model: Model, exc: Any) -> Diagnostic:
    from ..compiler.suggest import closest

    if exc.why:
        return _diag(model, "M0703", f"cannot plot `{exc.name}`: {exc.why}", "not plotted",
                     help="plot positions (`.x`, `.y`) and measures that need no derivatives, "
                          "or simulate with derivatives")
    guess = closest(exc.name, exc.known)
    shown = ", ".join(f"`{k}`" for k in exc.known[:12]) + (", …" if len(exc.known) > 12 else "")
    return _diag(model, "M0703", f"`{exc.name}` is no measure, point quantity or drive of "
                                 f"`{model.name}`", "not plotted",
                 help=f"did you mean `{guess}`?" if guess else f"the quantities are {shown}")


def _fail(result: CompileResult, color: bool, diag: Diagnostic) -> int:
    from ..compiler.render import print_diagnostics

    print_diagnostics([diag], result.sources, sys.stderr, color=color)
    return EXIT_ERRORS
