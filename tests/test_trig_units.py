"""Trigonometry of plain numbers (radians), the dimensions of every function, and unit-error
helps that rewrite the user's own expression (mechc issue 13, language part 1).

Every number is checked against a closed form computed here with :mod:`math` (or against
``tests/reference_solver.py``), never against mechc's own earlier output.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from reference_solver import solve_reference

from mechc.compiler import compile_text
from mechc.compiler.diagnostics import Diagnostics
from mechc.compiler.evaluate import Evaluator
from mechc.compiler.functions import ARITY, DIMENSIONS
from mechc.compiler.law import evaluate_law
from mechc.compiler.parse import parse_source
from mechc.compiler.plan import compile_plan
from mechc.compiler.render import render_text
from mechc.compiler.source import SourceMap
from mechc.compiler.units import ANGLE, LENGTH, NONE, TIME, Dim
from mechc.compiler.values import EvalFail, Scalar
from mechc.runtime.execute import run_plan
from mechc.simulate import sample_times

ROOT = Path(__file__).resolve().parents[1]
SPEC_EXAMPLE = ROOT.parent / "shared" / "spec" / "examples" / "oscillating_five_bar.mech"


# ---- helpers -----------------------------------------------------------------------------------

def one_link(line: str, *, extra: str = "") -> str:
    """A crank on ground O; ``line`` is a drive (or a param) of it."""
    return ("mechanism m {\n    param x = 0.3\n    param k = 2\n" + extra +
            "    ground O = (0, 0)\n    joint A = (0, 20)\n    link crank = [O, A]\n"
            f"    {line}\n" + ("" if line.startswith("drive") else
                               "    drive d rotary at O from ground to A { speed 60 rpm }\n")
            + "}\n")


def diags_of(src: str, code: str | None = None):
    r = compile_text(src)
    return r, [d for d in r.diagnostics if code is None or d.code == code]


def the_error(src: str):
    r = compile_text(src)
    errs = [d for d in r.diagnostics if d.is_error]
    assert len(errs) == 1, render_text(r.diagnostics, r.sources)
    return errs[0]


# ---- the spec's oscillating five-bar -----------------------------------------------------------

def _oscillating_source() -> str:
    if SPEC_EXAMPLE.exists():
        text = SPEC_EXAMPLE.read_text("utf-8")
    else:  # the example as the spec gives it (for a checkout without ../shared)
        text = """mechanism open {
    ground OL = (0, 0)
    ground OR = (40, 0)
    joint  A  = polar(20, 100 deg)
    joint  C  = OR + polar(20, 80 deg)
    joint  P  = intersect(circle(A, 45), circle(C, 45), left)
    link crank_l = [OL, A]
    link crank_r = [OR, C]
    link left    = [A, P]
    link right   = [C, P]
    drive swing_l rotary at OL from ground to A { angle = initial + 30 deg * sin(2 * pi * t / 2 s) }
    drive swing_r rotary at OR from ground to C { angle = initial - 20 deg * sin(2 * pi * t / 1 s) }
    simulate { duration 2 s  steps 240 }
}
"""
    # the names `open`, `left` and `right` are another change's (soft keywords): rename them
    text = text.replace("mechanism open", "mechanism osc")
    text = re.sub(r"\blink(\s+)left\b", r"link\1lft", text)
    return re.sub(r"\blink(\s+)right\b", r"link\1rgt", text)


def test_oscillating_five_bar_checks_and_runs_its_closed_form():
    src = _oscillating_source()
    assert "30 deg * sin(2 * pi * t / 2 s)" in src
    r = compile_text(src)
    assert r.ok and not r.diagnostics, render_text(r.diagnostics, r.sources)
    m = r.models[0]
    assert (m.steps, m.duration) == (240, 2.0)
    t = sample_times(m.steps, m.duration)
    out = run_plan(compile_plan(m), t)
    assert out.valid.all()
    # the sketched drive angles, independently: A = polar(20, 100 deg) from OL, and C is
    # OR + polar(20, 80 deg)
    left = math.radians(100) + math.radians(30) * np.sin(2 * math.pi * t / 2)
    right = math.radians(80) - math.radians(20) * np.sin(2 * math.pi * t / 1)
    names = [d.name for d in m.drives]
    phi = out.Phi[0]
    assert np.abs(phi[names.index("swing_l")] - left).max() < 1e-12
    assert np.abs(phi[names.index("swing_r")] - right).max() < 1e-12
    # the swing is ±30 deg, not ±30 rad read as degrees (or the reverse)
    assert np.ptp(phi[names.index("swing_l")]) == pytest.approx(math.radians(60), rel=1e-3)
    ref = solve_reference(m, t)
    assert ref["valid"].all()
    assert np.abs(ref["P"] - out.P[0]).max() < 1e-8


def test_law_and_constant_folding_agree():
    """`sin` of a plain expression of `t`: the law the runtime evaluates equals the constant
    the compiler folds when `t` is replaced by a time, and both equal math's radians."""
    law = "initial + 30 deg * sin(2 * pi * t / 2 s) + 5 deg * cos(t / 0.25 s)"
    r = compile_text(one_link(f"drive d rotary at O from ground to A {{ angle = {law} }}"))
    assert r.ok, render_text(r.diagnostics, r.sources)
    expr = r.models[0].drives[0].law.expr
    for tk in (0.0, 0.3, 0.5, 1.7):
        folded = compile_text(one_link(
            f"param z = 90 deg + 30 deg * sin(2 * pi * {tk} s / 2 s) + "
            f"5 deg * cos({tk} s / 0.25 s)"))
        z = next(p for p in folded.models[0].params if p.name == "z").value
        closed = math.radians(90) + math.radians(30) * math.sin(math.pi * tk) + \
            math.radians(5) * math.cos(tk / 0.25)
        ran = float(evaluate_law(expr, np.array([tk]))[0])
        assert ran == pytest.approx(closed, abs=1e-13)
        assert z == pytest.approx(closed, abs=1e-13)


@pytest.mark.parametrize(("expr", "value"), [
    ("sin(30 deg)", 0.5), ("sin(pi / 6)", 0.5), ("cos(pi)", -1.0), ("sin(x)", math.sin(0.3)),
    ("tan(45 deg)", 1.0), ("sin(1 rad)", math.sin(1.0)), ("cos(2 s / 1 s)", math.cos(2.0)),
    ("sin(pi/2 * 1 rad)", 1.0),
])
def test_trig_of_angles_and_of_plain_numbers(expr, value):
    r, _ = diags_of(one_link(f"param z = {expr}"))
    assert r.ok and not r.diagnostics, render_text(r.diagnostics, r.sources)
    z = next(p for p in r.models[0].params if p.name == "z")
    assert z.value == pytest.approx(value, abs=1e-12)


# ---- M0415: a bare literal read as radians ----------------------------------------------------

@pytest.mark.parametrize(("expr", "deg", "rad"), [
    ("sin(30)", "sin(30 deg)", "sin(30 rad)"),
    ("sin(-30)", "sin(-30 deg)", "sin(-30 rad)"),
    ("cos(0.5)", "cos(0.5 deg)", "cos(0.5 rad)"),
    ("tan(1)", "tan(1 deg)", "tan(1 rad)"),
])
def test_a_bare_literal_is_read_as_radians_with_a_warning(expr, deg, rad):
    r, warns = diags_of(one_link(f"param z = {expr}"), "M0415")
    assert r.ok and len(warns) == 1
    w = warns[0]
    assert not w.is_error and deg in w.help and rad in w.help
    z = next(p for p in r.models[0].params if p.name == "z").value
    fn, arg = expr.split("(")
    assert z == pytest.approx(getattr(math, fn)(float(arg.rstrip(")"))), abs=1e-12)


@pytest.mark.parametrize("line", [
    "param z = sin(30 deg)", "param z = sin(x)", "param z = cos(0)", "param z = sin(pi/6)",
    "drive d rotary at O from ground to A { angle = initial + 30 deg * sin(2*pi*t/2 s) }",
    "drive d rotary at O from ground to A { angle = initial + 30 deg * sin(2*pi*t/2 s) * k }",
])
def test_no_warning_for_angles_names_and_expressions_of_t(line):
    r, _ = diags_of(one_link(line))
    assert r.ok and not r.diagnostics, render_text(r.diagnostics, r.sources)


# ---- the helps rewrite what the user wrote ------------------------------------------------------

def test_amplitude_without_unit():
    d = the_error(one_link(
        "drive d rotary at O from ground to A { angle = initial + 40 * sin(2*pi*t / 2 s) }"))
    assert d.code == "M0402" and "`40 deg * sin(2*pi*t / 2 s)`" in d.help


def test_bare_speed_gives_the_same_speed_twice():
    d = the_error(one_link("drive d rotary at O from ground to A { speed 60 }"))
    assert d.code == "M0402" and "`60 rpm`" in d.help and "`360 deg/s`" in d.help
    # 60 rpm is one turn a second: 360 deg/s
    assert 60 * 360 / 60 == 360


def test_length_plus_angle_names_both_operands():
    d = the_error(one_link("param z = 20 mm + 90 deg"))
    assert d.code == "M0401"
    assert {lab.message for lab in d.secondary} == {"a length", "an angle"}
    assert "`20 mm` is a length" in d.help and "`90 deg` is an angle" in d.help
    assert "`20 mm + 90 mm`" in d.help and "`20 deg + 90 deg`" in d.help


def test_sin_of_a_time_divides_by_a_time():
    d = the_error(one_link(
        "drive d rotary at O from ground to A { angle = initial + 30 deg * sin(2 * t) }"))
    assert d.code == "M0403" and "`sin(2 * t / 1 s)`" in d.help


@pytest.mark.parametrize(("line", "code", "fix"), [
    ("param z = sqrt(20 mm)", "M0403", "`sqrt(20 mm * 1 mm)`"),
    ("param z = sqrt(20 mm)", "M0403", "`sqrt(20 mm / 1 mm)`"),
    ("param z = sqrt(30 deg)", "M0403", "`sqrt(30 deg / 1 rad)`"),
    ("param z = exp(2 s)", "M0403", "`exp(2)`"),
    ("param z = log(x * 1 s)", "M0403", "`log(x * 1 s / 1 s)`"),
    ("param z = sin(20 mm)", "M0403", "`sin(20 deg)`"),
    ("param z = polar(20, pi/2)", "M0402", "`pi/2 * 1 rad`"),
    ("param z = polar(20, 90)", "M0402", "`90 deg`"),
    ("param z = polar(20, 2 s)", "M0403", "`2 deg`"),
    ("param z = min(3 mm, 2 deg)", "M0401", "`min(3 mm, 2 mm)`"),
    ("param z = atan2(3 mm, 2 s)", "M0401", "`atan2(3 mm, 2 mm)`"),
    ("param z = abs(3 mm) + 1 s", "M0401", "`abs(3 mm) + 1 mm`"),
    ("param z = (1 + 2) * 3 deg + 4 mm", "M0401", "`(1 + 2) * 3 deg + 4 deg`"),
    ("joint B = (10, 90 deg)", "M0403", "`polar(10, 90 deg)`"),
    ("param z = (2 mm)^(2 mm)", "M0403", "`(2 mm)^(2)`"),
    ("param z = 2 mm ^ 0.3", "M0403", "`(2 mm / 1 mm)^0.3`"),
    ("param z = A + 3", "M0408", "`A + (3, 0)`"),
    ("param z = sin(A)", "M0408", "`A.x`"),
    ("drive d rotary at O from ground to A { angle = initial + t }", "M0401",
     "`initial + 360 deg/s * t`"),
    ("drive d rotary at O from ground to A { angle = initial + 60 rpm }", "M0401",
     "`initial + 60 rpm * t`"),
    ("drive d rotary at O from ground to A { angle = initial + 90 deg * (1 - exp(-t)) }",
     "M0403", "`exp(-t / 1 s)`"),
    ("drive d rotary at O from ground to A { angle = initial * t }", "M0403",
     "`initial * t / 1 s`"),
    ("drive d rotary at O from ground to A { speed 2 * k }", "M0402", "`2 rpm * k`"),
    ("drive d rotary at O from ground to A { speed 60 rpm * t }", "M0403",
     "`angle = initial + 60 rpm * t`"),
    ("param z = exp(1 mm * 1 mm)", "M0403", "`exp(1 mm * 1 mm / (1 mm)^2)`"),
    ("param z = cos(2 s * 3 mm)", "M0403", "divide by a length and a time"),
    ("param z = 1 / (k - 2)", "M0404", "`k - 2` is zero"),
    ("param z = 30 deg + (2) * (3)", "M0402", "`(2 deg) * (3)`"),
    ("param z = 30 deg + (k + 1) * (3)", "M0402", "`(k + 1) * (3 deg)`"),
    ("joint B = intersect(circle(A, 70), circle(O, 50))", "M0411",
     "`intersect(circle(A, 70), circle(O, 50), left)`"),
    ("drive d rotary at O from ground to A { angle = (initial + 1 deg) * 2 + 5 }", "M0402",
     "`5 deg`"),
])
def test_each_help_shows_a_fix_of_the_users_expression(line, code, fix):
    d = the_error(one_link(line))
    assert d.code == code and fix in (d.help or ""), (d.code, d.help)


# ---- the function table -----------------------------------------------------------------------

def test_every_function_has_its_dimensions_in_the_table_and_the_docs():
    assert set(DIMENSIONS) == set(ARITY)
    page = (ROOT / "docs" / "language.md").read_text("utf-8")
    section = page[page.index("### 4.4 Functions"):page.index("## 5. ")]
    rows = [line for line in section.splitlines() if line.startswith("| `")]
    for name, rule in DIMENSIONS.items():
        row = next((r for r in rows if f"`{name}(" in r.split("|")[1]), None)
        assert row is not None, f"docs/language.md §4.4 has no row for `{name}`"
        assert rule.takes in row and rule.gives in row, (name, row)


# ---- properties: random expressions from the function table ------------------------------------

_LEAVES = {
    LENGTH: ["3 mm", "L", "2 cm", "(L - 1 mm)"],
    ANGLE: ["30 deg", "0.5 rad", "G", "-G"],
    TIME: ["2 s", "T", "t", "250 ms"],
    NONE: ["2", "0.5", "N", "pi", "-N"],
}
_ONE = {LENGTH: "1 mm", ANGLE: "1 deg", TIME: "1 s", NONE: "1"}
_NAMES = {"L": Scalar(7.0, LENGTH), "G": Scalar(math.radians(20), ANGLE),
          "T": Scalar(1.5, TIME), "N": Scalar(0.3, NONE)}
_DIMS = list(_LEAVES)


@st.composite
def typed(draw, dim: Dim, depth: int = 3) -> str:
    """An expression of ``dim`` built from the function table's rules."""
    if depth == 0 or draw(st.integers(0, 3)) == 0:
        return draw(st.sampled_from(_LEAVES[dim]))
    sub = lambda d: typed(d, depth - 1)  # noqa: E731 (a short local helper)
    options = ["same2", "abs", "minmax", "clamp", "scale", "sqrt"]
    if dim == NONE:
        options += ["trig", "ratio", "exp", "log", "smooth"]
    if dim == ANGLE:
        options += ["atan", "atan2", "asin"]
    kind = draw(st.sampled_from(options))
    if kind == "same2":
        return f"{draw(sub(dim))} {draw(st.sampled_from('+-'))} {draw(sub(dim))}"
    if kind == "abs":
        return f"abs({draw(sub(dim))})"
    if kind == "minmax":
        return f"{draw(st.sampled_from(['min', 'max']))}({draw(sub(dim))}, {draw(sub(dim))})"
    if kind == "clamp":
        return f"clamp({draw(sub(dim))}, {draw(sub(dim))}, {draw(sub(dim))})"
    if kind == "scale":
        return f"({draw(sub(NONE))}) * ({draw(sub(dim))})"
    if kind == "sqrt":
        x = draw(sub(dim))
        return f"sqrt(({x}) * ({x}))"
    if kind == "trig":
        arg = draw(sub(draw(st.sampled_from([ANGLE, NONE]))))
        return f"{draw(st.sampled_from(['sin', 'cos']))}({arg})"
    if kind == "ratio":
        d = draw(st.sampled_from(_DIMS))
        return f"({draw(sub(d))}) / (2 {_ONE[d][2:]} + abs({draw(sub(d))}))".replace(
            "(2  + ", "(2 + ")
    if kind == "exp":
        return f"exp(sin({draw(sub(NONE))}))"
    if kind == "log":
        return f"log(1 + abs({draw(sub(NONE))}))"
    if kind == "smooth":
        d = draw(st.sampled_from(_DIMS))
        x = draw(sub(d))
        return f"smoothstep({x}, {x} + {_ONE[d]}, {draw(sub(d))})"
    if kind == "atan":
        return f"atan({draw(sub(NONE))})"
    if kind == "asin":
        return f"asin(sin({draw(sub(NONE))}))"
    d = draw(st.sampled_from(_DIMS))
    return f"atan2({draw(sub(d))}, {draw(sub(d))})"


def _evaluate(expr: str):
    """Evaluate one expression in a drive's scope (``t`` known): (value, diagnostics, text)."""
    sources = SourceMap()
    text = f"mechanism m {{\n    param z = {expr}\n}}\n"
    sf = sources.add("prop.mech", text)
    diags = Diagnostics()
    module = parse_source(sf, diags)
    assert module is not None, [d.message for d in diags.items]
    node = module.mechanisms[0].body[0].value

    ev = Evaluator("mm", lambda n, s: _NAMES[n], diags, sources, time=True,
                   initial=Scalar(0.0, ANGLE))
    try:
        value = ev.eval(node)
    except EvalFail:
        value = None
    return value, diags.items, text


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(_DIMS).flatmap(lambda d: st.tuples(st.just(d), typed(d))))
def test_well_typed_expressions_have_the_predicted_dimension(case):
    dim, expr = case
    value, diags, _ = _evaluate(expr)
    errors = [d for d in diags if d.is_error]
    assert not errors, (expr, [(d.code, d.message) for d in errors])
    assert value is not None and value.dim == dim, (expr, value)
    if value.const:
        return
    # a law: the runtime's evaluation agrees with folding `t` replaced by a time
    tk = 0.7
    folded, _, _ = _evaluate(re.sub(r"\bt\b", f"({tk} s)", expr))
    assert folded is not None and folded.const
    ran = float(np.asarray(evaluate_law(value.law, np.array([tk])), float).reshape(-1)[0])
    assert ran == pytest.approx(folded.number, rel=1e-9, abs=1e-12)


def _wrong(draw) -> tuple[str, list[str]]:
    """An ill-typed expression (a rule of the table given the wrong kinds) and its operands."""
    pick = draw(st.sampled_from(["sum", "trig", "sqrt", "exp", "atan2", "min"]))
    if pick in ("trig", "sqrt", "exp"):
        fns = {"trig": ["sin", "cos", "tan"], "sqrt": ["sqrt"],
               "exp": ["exp", "log", "asin", "atan"]}[pick]
        dims = [LENGTH, TIME] if pick == "trig" else [LENGTH, ANGLE, TIME]
        x = draw(typed(draw(st.sampled_from(dims)), 2))
        return f"{draw(st.sampled_from(fns))}({x})", [x]
    # two different kinds, never a plain number beside a length (that one is a length)
    a, b = draw(st.sampled_from([(LENGTH, ANGLE), (ANGLE, TIME), (TIME, LENGTH),
                                 (ANGLE, NONE), (TIME, NONE), (ANGLE, LENGTH)]))
    x, y = draw(typed(a, 2)), draw(typed(b, 2))
    if pick == "sum":
        return f"({x}) + ({y})", [x, y]
    return f"{'atan2' if pick == 'atan2' else 'min'}({x}, {y})", [x, y]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_ill_typed_expressions_get_a_unit_error_whose_help_quotes_the_source(data):
    expr, operands = _wrong(data.draw)
    value, diags, _ = _evaluate(expr)
    errors = [d for d in diags if d.is_error]
    assert value is None and errors, expr
    d = errors[0]
    assert re.fullmatch(r"M04\d\d", d.code), (expr, d.code, d.message)
    assert d.help, (expr, d.code)
    # the help shows what the user wrote: a piece of one of the operands' own text (a long
    # one is shown with its middle left out)
    def pieces(text: str) -> set[str]:
        k = min(5, len(text))
        return {text[i:i + k] for i in range(len(text) - k + 1)
                if any(c.isalnum() for c in text[i:i + k])}
    shown = [" ".join(o.split()) for o in operands]
    assert any(p in d.help for o in shown for p in pieces(o)), (expr, d.help)
    # and the whole compiler says so too, inside a drive's law (no traceback, an M04xx error)
    r = compile_text(one_link("drive d rotary at O from ground to A { angle = initial + "
                              f"0 deg * ({expr}) }}", extra="    param L = 7 mm\n"
                              "    param G = 20 deg\n    param T = 1.5 s\n    param N = 0.3\n"))
    assert any(e.is_error and e.code.startswith("M04") for e in r.diagnostics), expr


def test_designs_evaluate_sin_of_a_plain_param_in_radians():
    """Many designs at once (the vectorised evaluator of compiler/designs.py): the drive of
    each design follows its own closed form, with the swept plain number read as radians."""
    import mechc

    src = one_link("drive d rotary at O from ground to A { angle = initial + 30 deg * "
                   "sin(w * t / 1 s) }", extra="    param w = 2 in 1 .. 7\n")
    mech = mechc.loads(src)
    res = mech.simulate(steps=50, duration=1.0, params={"w": [1.0, math.pi, 6.5]})
    t = sample_times(50, 1.0)
    for d, w in enumerate((1.0, math.pi, 6.5)):
        closed = math.radians(90) + math.radians(30) * np.sin(w * t)
        assert np.abs(res.Phi[d, 1] - closed).max() < 1e-12


def test_a_fix_of_an_expression_over_several_lines_drops_its_comments():
    _, warns = diags_of(one_link("param y = sin(30   # the swing\n        )"), "M0415")
    assert len(warns) == 1 and "`sin(30 deg)`" in warns[0].help and "#" not in warns[0].help
    d = the_error(one_link("param z = (20 mm +   # the crank\n        90 deg)"))
    assert "`20 mm + 90 mm`" in d.help and "#" not in d.help
