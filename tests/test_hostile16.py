"""Issue 16 as a hostile user meets it: measures, derivatives, `mechc plot` and `mechc animate
--vectors` given odd input. Each test failed before the fix it comes with."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mechc.cli import main

FOURBAR = """
mechanism m {
    ground O2 = (0, 0)
    ground O4 = (60, 0)
    joint  A  = (0, 20)
    joint  B  = intersect(circle(A, 70), circle(O4, 50), left)
    link crank   = [O2, A]
    link coupler = [A, B]
    link rocker  = [O4, B]
    drive motor rotary at O2 from ground to A { speed 60 rpm }
    simulate { duration 1 s  steps 8 }
%s
}
"""


def _write(tmp_path, measures: str):
    path = tmp_path / "m.mech"
    path.write_text(FOURBAR % measures, encoding="utf-8")
    return path


@pytest.mark.parametrize("expr", ["rate(rate(rate(t)))", "rate(rate(rate(sin(t * 1 rad/s))))"])
def test_a_third_rate_of_the_time_is_m0614(tmp_path, capsys, expr):
    # the jets stop at the second derivative: this was an IndexError inside `mechc run`
    path = _write(tmp_path, f"    measure m = {expr}")
    out = tmp_path / "r.npz"
    assert main(["run", str(path), "-o", str(out)]) != 0
    err = capsys.readouterr().err
    assert "error[M0614]" in err and "Traceback" not in err and "internal error" not in err
    assert not out.exists()


def test_a_third_rate_through_another_measure_is_m0614(tmp_path, capsys):
    path = _write(tmp_path, "    measure a = rate(rate(t))\n    measure b = rate(a)")
    assert main(["check", str(path)]) != 0
    err = capsys.readouterr().err
    assert "error[M0614]" in err and "`b`" in err


def test_rates_of_the_time_up_to_the_second_are_exact(tmp_path):
    import mechc

    path = _write(tmp_path, "    measure one = rate(t)\n    measure zero = rate(rate(t))\n"
                            "    measure c = rate(rate(rate(3 mm)))")
    res = mechc.load(str(path)).simulate()
    np.testing.assert_array_equal(res.measures["one"], 1.0)
    np.testing.assert_array_equal(res.measures["zero"], 0.0)
    np.testing.assert_array_equal(res.measures["c"], 0.0)


@pytest.mark.parametrize("literal,power", [("5 mm/s^2", "2"), ("2 rad/s^3", "3"),
                                           ("1 deg/s^0.5", "0.5")])
def test_a_power_of_a_compound_unit_is_m0616(tmp_path, capsys, literal, power):
    # `5 mm/s^2` was silently `(5 mm/s)^2`, a length²/time², never an acceleration
    path = _write(tmp_path, f"    measure m = ({literal}) * 1")
    assert main(["check", str(path)]) != 0
    err = capsys.readouterr().err
    assert "error[M0616]" in err and f"to the power {power}" in err and "help:" in err


@pytest.mark.parametrize("text", ["(5 mm/s)^2", "5 mm/s / 1 s", "5 mm^2", "(2 rad/s) ^ 2"])
def test_bracketed_or_simple_units_keep_working(tmp_path, capsys, text):
    path = _write(tmp_path, f"    measure m = {text}")
    assert main(["check", str(path)]) == 0, capsys.readouterr().err


def test_the_acceleration_the_help_suggests_is_one(tmp_path):
    import mechc

    path = _write(tmp_path, "    measure m = B.a - 5 mm/s / 1 s")
    res = mechc.load(str(path)).simulate(derivatives=True)
    assert res.metadata["measure_units"]["m"] == "mm/s^2"
    np.testing.assert_allclose(res.measures["m"] + 5, np.hypot(*np.moveaxis(
        res.A[:, res.point_names.index("B")], -1, 0)))
    assert math.isfinite(float(res.measures["m"][0]))


# ---- mechc plot ------------------------------------------------------------------------------

EXAMPLES = __import__("pathlib").Path(__file__).resolve().parent.parent / "examples"


@pytest.mark.parametrize("command", [["plot", "--steps", "8"],
                                     ["animate", "--frame", "t=0.25", "--steps", "8"]])
def test_an_svg_is_the_same_bytes_every_time(tmp_path, command):
    # matplotlib salts an SVG's ids at random once a process: two runs of one command differed
    import subprocess
    import sys

    outs = []
    for k in range(2):
        out = tmp_path / f"p{k}.svg"
        subprocess.run([sys.executable, "-m", "mechc", command[0], str(EXAMPLES / "fourbar.mech"),
                        *command[1:], "-o", str(out), "-q"], check=True, timeout=120)
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]
    assert b"<dc:date>" not in outs[0]


def test_plot_to_standard_output_is_a_usage_error(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["plot", str(EXAMPLES / "fourbar.mech"), "--steps", "8", "-o", "-"]) == 2
    err = capsys.readouterr().err
    assert "standard output" in err and "-.png" not in err
    assert not list(tmp_path.iterdir())


def test_plot_draws_a_repeated_name_once(tmp_path, capsys):
    out = tmp_path / "p.png"
    assert main(["plot", str(EXAMPLES / "fourbar.mech"), "--steps", "8", "--y", "mu, mu,A.x",
                 "-o", str(out)]) == 0
    assert ": mu, A.x against t" in capsys.readouterr().out
    import mechc
    from mechc.runtime.draw import plots

    res = mechc.load(str(EXAMPLES / "fourbar.mech")).simulate(steps=8)
    fig = plots.plot_figure(res, ["mu", "A.x"], "t")
    assert sum(len(ax.get_lines()) for ax in fig.get_axes()) == 2


# ---- the language server in a measure -------------------------------------------------------

def test_completion_in_a_measure_offers_rate_angle_and_a_points_attributes(tmp_path):
    # `rate` and `angle` were missing from a measure's completions, and `B.` offered nothing
    from lsp_client import Server, position

    text = FOURBAR % "    measure mu = angle(coupler, rocker)\n    measure w = B."
    path = tmp_path / "m.mech"
    path.write_text(text, encoding="utf-8")
    s = Server(tmp_path)
    try:
        uri = path.resolve().as_uri()
        s.open(uri, text)
        s.wait_for(uri)
        line, col = position(text, "w = B.", 1, len("w = B."))
        assert {i.label for i in s.completion(uri, line, col)} == {
            "x", "y", "vx", "vy", "v", "ax", "ay", "a"}
        line, col = position(text, "mu = ", 1, len("mu = "))
        labels = {i.label for i in s.completion(uri, line, col)}
        assert {"rate", "angle", "dist", "B"} <= labels
        line, col = position(text, "= [O2, A]", 1, len("= [O2, "))
        assert "rate" not in {i.label for i in s.completion(uri, line, col)}
    finally:
        s.stop()


PARTS = """
mechanism dy {
    joint A = (0, 20)
    joint C = (60, 0)
    joint B = intersect(circle(A, 70), circle(C, 50), left)
    link coupler = [A, B]
    link rocker = [C, B]
    measure inner = dist(A, B)
}
mechanism top {
    ground O2 = (0, 0)
    ground O4 = (60, 0)
    joint  A  = (0, 20)
    link crank = [O2, A]
    use d1 = dy(A = A, C = O4)
    drive motor rotary at O2 from ground to A { speed 60 rpm }
    measure w = d1.%s
}
"""


@pytest.mark.parametrize("member", ["inner", "coupler"])
def test_a_parts_measure_or_link_is_not_a_value_and_says_so(tmp_path, capsys, member):
    # it was "unknown attribute `.inner`: not an attribute of a point", of a part
    path = tmp_path / "p.mech"
    path.write_text(PARTS % member, encoding="utf-8")
    assert main(["check", str(path)]) != 0
    err = capsys.readouterr().err
    assert f"error[M0213]: `d1.{member}` is not a value in a measure" in err
    assert "a part brings no measures" in err and "`d1.B.vx`" in err
    path.write_text(PARTS % "B.vx", encoding="utf-8")  # what the help suggests compiles
    assert main(["check", str(path)]) == 0


@pytest.mark.parametrize("expr", ["angle(A, A, B)", "angle(A, B, B)", "angle(A, A, A)"])
def test_an_angle_with_a_side_of_no_length_is_m0403(tmp_path, capsys, expr):
    # it was atan2(0, 0): 0 at every sample, without a word
    path = _write(tmp_path, f"    measure m = {expr}")
    assert main(["check", "--color", "never", str(path)]) != 0
    err = capsys.readouterr().err
    assert "error[M0403]" in err and "three points must differ" in err and "help:" in err
