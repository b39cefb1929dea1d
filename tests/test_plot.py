"""`mechc plot` and runtime/draw/plots.py: the files written, the panels by unit, the units
shown (radians as degrees), the x axis, and the errors (M0703-M0706 are golden-tested in
tests/diagnostics/animation/)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import mechc
from mechc.cli import main
from mechc.runtime.draw.plots import UnknownQuantity, curve, plot_figure, x_axis

ROOT = Path(__file__).resolve().parent.parent
FOURBAR = ROOT / "examples" / "fourbar.mech"


@pytest.fixture(scope="module")
def fourbar():
    return mechc.load(str(FOURBAR)).simulate(steps=36)


def test_curves_and_units(fourbar):
    mu = curve(fourbar, "mu")
    assert mu.unit == "deg"
    np.testing.assert_allclose(mu.values, np.degrees(fourbar.measures["mu"]))
    ax = curve(fourbar, "A.x")
    assert ax.unit == "mm"
    np.testing.assert_array_equal(ax.values, fourbar.point("A")[:, 0])
    motor = curve(fourbar, "motor", {"motor": "rad"})
    assert motor.unit == "deg"
    np.testing.assert_allclose(motor.values, np.degrees(fourbar.Phi[1]))
    assert x_axis(fourbar, "t").unit == "s"
    with pytest.raises(UnknownQuantity) as exc:
        curve(fourbar, "mu2")
    assert "mu" in exc.value.known and "A.x" in exc.value.known
    if getattr(fourbar, "V", None) is None:
        with pytest.raises(UnknownQuantity, match=r"A\.vx") as exc:
            curve(fourbar, "A.vx")
        assert "velocities" in exc.value.why


def test_one_panel_per_unit(fourbar):
    fig = plot_figure(fourbar, ["mu", "A.x", "B.y", "motor"], "motor")
    axes = fig.get_axes()
    assert len(axes) == 2
    assert axes[0].get_ylabel() == "deg" and axes[1].get_ylabel() == "mm"
    assert [ln.get_label() for ln in axes[1].get_lines()] == ["A.x", "B.y"]
    assert axes[1].get_xlabel() == "motor (deg)"
    x = axes[0].get_lines()[0].get_xdata()
    np.testing.assert_allclose(x, np.degrees(fourbar.Phi[1]))


def test_rad_powers_shown_in_degrees():
    from mechc.runtime.draw.plots import _shown

    v, unit = _shown(np.array([1.0]), "rad/s^2")
    assert unit == "deg/s^2" and v[0] == pytest.approx(math.degrees(1))
    v, unit = _shown(np.array([1.0]), "mm·rad")
    assert unit == "mm·deg"
    v, unit = _shown(np.array([2.0]), "mm/s")
    assert unit == "mm/s" and v[0] == 2.0


@pytest.mark.parametrize("suffix", [".png", ".svg"])
def test_cli_writes_the_picture(tmp_path, suffix, capsys):
    out = tmp_path / f"mu{suffix}"
    assert main(["plot", str(FOURBAR), "--y", "mu,B.y", "--steps", "24", "-o", str(out)]) == 0
    data = out.read_bytes()
    if suffix == ".png":
        assert data.startswith(b"\x89PNG")
    else:
        assert b"<svg" in data
    assert "wrote" in capsys.readouterr().out
    assert not list(tmp_path.glob(".*"))  # no temporary left


def test_cli_default_is_the_measures(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["plot", "-q", str(FOURBAR), "--steps", "12"]) == 0
    assert (tmp_path / "fourbar.png").is_file()


def test_cli_errors_write_nothing(tmp_path, capsys):
    out = tmp_path / "x.png"
    assert main(["plot", "--color", "never", str(FOURBAR), "--y", "nope", "-o", str(out)]) == 1
    assert "M0703" in capsys.readouterr().err and not out.exists()
    assert main(["plot", str(FOURBAR), "--y", "mu,", "-o", str(out)]) == 2
    assert main(["plot", "--color", "never", str(FOURBAR), "--x", "mu", "-o", str(out)]) == 1
    assert "M0704" in capsys.readouterr().err and not out.exists()


def test_cli_plots_velocities_by_computing_them(tmp_path):
    """`--y A.vx,A.v` makes the run compute the derivatives: the crank pin's speed is ω·r
    (60 rpm, |O2 A| = 20 mm in examples/fourbar.mech) at every sample."""
    out = tmp_path / "v.svg"
    assert main(["plot", "-q", str(FOURBAR), "--y", "A.vx,A.v", "--steps", "24",
                 "-o", str(out)]) == 0
    assert out.stat().st_size > 0
    r = mechc.load(str(FOURBAR)).simulate(steps=24, derivatives=True)
    speed = curve(r, "A.v")
    r_oa = float(np.hypot(*(r.point("A")[0] - r.point("O2")[0])))
    np.testing.assert_allclose(speed.values, 2 * math.pi * r_oa, rtol=1e-12)
