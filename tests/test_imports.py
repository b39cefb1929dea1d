"""`import`: relative files, the bundled standard library, and the errors imports can raise."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from mechc.compiler import compile_file
from mechc.compiler.render import render_text

PARTS = """\
# shared dimensions and a small part
param arm = 25
param tilt = 30 deg
mechanism lever {
    ground O = (0, 0)
    joint  A = polar(arm, tilt)
    link l = [O, A]
    drive d rotary at O from ground to A { speed 60 rpm }
}
"""


def write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def using(imports: str, point: str, unit: str = "mm", extra: str = "") -> str:
    return f"""{imports}
{extra}
mechanism m {{
    units {unit}
    ground O = (0, 0)
    joint  A = {point}
    link l = [O, A]
    drive d rotary at O from ground to A {{ speed 60 rpm }}
}}
"""


def errors(result):
    return [d for d in result.diagnostics if d.is_error]


def ok(result):
    errs = errors(result)
    assert not errs, render_text(errs, result.sources)
    return result


def xy(result, mechanism: str, point: str) -> tuple[float, float]:
    model = next(m for m in result.models if m.name == mechanism)
    p = model.points[model.point_index(point)]
    return p.x, p.y


def span_text(result, span) -> str:
    return result.sources[span.file].text[span.start:span.end]


# ---- what an import brings in ------------------------------------------------------------------

def test_relative_import_brings_in_file_level_params(tmp_path):
    write(tmp_path, "parts.mech", PARTS)
    main = write(tmp_path, "main.mech", using('import "parts.mech"', "polar(arm, tilt)"))
    r = ok(compile_file(main))
    assert xy(r, "m", "A") == pytest.approx((25 * math.cos(math.pi / 6), 12.5))


def test_imported_bare_param_takes_the_unit_of_the_importing_mechanism(tmp_path):
    write(tmp_path, "parts.mech", PARTS)
    main = write(tmp_path, "main.mech", using('import "parts.mech"', "polar(arm, tilt)", "cm"))
    r = ok(compile_file(main))
    # arm = 25 is a bare number: 25 cm in a `units cm` mechanism
    assert xy(r, "m", "A") == pytest.approx((25 * math.sqrt(3) / 2, 12.5))


def test_import_paths_are_relative_to_the_importing_file(tmp_path):
    write(tmp_path, "lib/parts.mech", PARTS)
    write(tmp_path, "lib/more.mech", 'import "parts.mech"\nparam twice = 2 * arm\n')
    main = write(tmp_path, "app/deep/main.mech",
                 using('import "../../lib/more.mech"', "(twice, 0)"))
    # `..` may leave the file's folder when the root (here the project) allows it
    r = ok(compile_file(main, root=tmp_path))
    assert xy(r, "m", "A") == pytest.approx((50.0, 0.0))


def test_import_brings_in_mechanisms(tmp_path):
    write(tmp_path, "parts.mech", PARTS)
    # the imported mechanism's name is in scope: declaring it again clashes
    main = write(tmp_path, "main.mech", 'import "parts.mech"\n'
                 "mechanism lever { ground O = (0, 0) }\n")
    r = compile_file(main)
    d = next(d for d in errors(r) if d.code == "M0202")
    assert "`lever`" in d.message
    assert any(span_text(r, lab.span) == "lever" and
               r.sources[lab.span.file].path.endswith("parts.mech") for lab in d.secondary)


def test_imported_mechanisms_are_not_compiled_as_the_importers(tmp_path):
    write(tmp_path, "parts.mech", PARTS)
    main = write(tmp_path, "main.mech", using('import "parts.mech"', "(arm, 0)"))
    r = ok(compile_file(main))
    assert [m.name for m in r.models] == ["m"]


def test_a_file_imported_twice_is_read_once(tmp_path):
    write(tmp_path, "parts.mech", PARTS)
    write(tmp_path, "a.mech", 'import "parts.mech"\nparam pa = arm + 1\n')
    write(tmp_path, "b.mech", 'import "parts.mech"\nparam pb = arm + 2\n')
    main = write(tmp_path, "main.mech", using('import "a.mech"\nimport "b.mech"', "(pa, pb)"))
    r = ok(compile_file(main))
    assert xy(r, "m", "A") == pytest.approx((26.0, 27.0))
    assert sum(1 for f in r.sources.files if f.path.endswith("parts.mech")) == 1


def test_std_fourbar_imports():
    main = Path(__file__).resolve().parents[1] / "stdlib" / "fourbar.mech"
    if not main.is_file():
        pytest.skip("no stdlib/fourbar.mech")
    r = ok(compile_file(main))
    assert r.models


def test_std_import_from_a_user_file(tmp_path):
    main = write(tmp_path, "main.mech", """import "std/fourbar.mech"
mechanism m {
    ground O = (0, 0)
    joint  A = (0, 18)
    use arm = crank_rocker(crank_length = 18 mm, O2 = O, A = A) at (0, 0)
    drive d rotary at O from ground to A { speed 60 rpm }
}
""")
    r = ok(compile_file(main))
    m = r.models[0]
    # the bundled crank-rocker's ground pivot O4 is `frame_length` (60 mm by default) along +x
    assert xy(r, "m", "arm.O4") == pytest.approx((60.0, 0.0))
    assert m.name == "m" and "arm.B" in [p.name for p in m.points]
    assert any(f.path == "std/fourbar.mech" for f in r.sources.files)


# ---- import errors -----------------------------------------------------------------------------

def test_import_not_found(tmp_path):
    main = write(tmp_path, "main.mech", using('import "nowhere.mech"', "(1, 0)"))
    r = compile_file(main)
    d = next(d for d in errors(r) if d.code == "M0205")
    assert span_text(r, d.span) == '"nowhere.mech"'
    assert "`nowhere.mech`" in d.message


def test_import_not_found_suggests_a_near_file_name(tmp_path):
    write(tmp_path, "parts.mech", PARTS)
    main = write(tmp_path, "main.mech", using('import "prats.mech"', "(1, 0)"))
    r = compile_file(main)
    d = next(d for d in errors(r) if d.code == "M0205")
    assert "did you mean `parts.mech`?" in (d.help or "")


def test_std_import_not_found_suggests_a_near_name(tmp_path):
    main = write(tmp_path, "main.mech", using('import "std/forbar.mech"', "(1, 0)"))
    r = compile_file(main)
    d = next(d for d in errors(r) if d.code == "M0205")
    assert "std/fourbar.mech" in (d.help or "")


def test_import_cycle(tmp_path):
    a = write(tmp_path, "a.mech", 'import "b.mech"\nparam pa = 1\n'
                                  "mechanism ma { ground O = (0, 0) }\n")
    write(tmp_path, "b.mech", 'import "a.mech"\nparam pb = 2\n')
    r = compile_file(a)
    d = next(d for d in errors(r) if d.code == "M0206")
    assert "`a.mech`" in d.message and "`b.mech`" in d.message
    assert r.sources[d.span.file].path.endswith("b.mech")


def test_self_import_is_a_cycle(tmp_path):
    a = write(tmp_path, "a.mech", 'import "a.mech"\nmechanism ma { ground O = (0, 0) }\n')
    r = compile_file(a)
    assert any(d.code == "M0206" for d in errors(r))


def test_imported_file_with_errors(tmp_path):
    write(tmp_path, "bad.mech", "param q = 10 deg + 3 mm\n")
    main = write(tmp_path, "main.mech", using('import "bad.mech"', "(1, 0)"))
    r = compile_file(main)
    errs = errors(r)
    own = [d for d in errs if r.sources[d.span.file].path.endswith("bad.mech")]
    assert [d.code for d in own] == ["M0401"]
    at_import = next(d for d in errs if d.code == "M0207")
    assert r.sources[at_import.span.file].path.endswith("main.mech")
    assert span_text(r, at_import.span) == '"bad.mech"'


def test_imported_file_with_a_syntax_error(tmp_path):
    write(tmp_path, "broken.mech", "param q = (1 +\n")
    main = write(tmp_path, "main.mech", using('import "broken.mech"', "(1, 0)"))
    r = compile_file(main)
    codes = {d.code for d in errors(r)}
    assert "M0207" in codes
    assert codes & {"M0101", "M0103"}


def test_name_clash_between_an_import_and_a_local_param(tmp_path):
    write(tmp_path, "parts.mech", PARTS)
    main = write(tmp_path, "main.mech",
                 using('import "parts.mech"', "(arm, 0)", extra="param arm = 3"))
    r = compile_file(main)
    d = next(d for d in errors(r) if d.code == "M0202")
    assert "`arm`" in d.message
    assert r.sources[d.span.file].path.endswith("main.mech")
    assert any(r.sources[lab.span.file].path.endswith("parts.mech") for lab in d.secondary)


def test_two_imports_bringing_the_same_name_clash(tmp_path):
    write(tmp_path, "one.mech", "param k = 1\n")
    write(tmp_path, "two.mech", "param k = 2\n")
    main = write(tmp_path, "main.mech", using('import "one.mech"\nimport "two.mech"', "(k, 0)"))
    r = compile_file(main)
    assert any(d.code == "M0202" for d in errors(r))


def test_a_params_only_file_warns_that_it_has_no_mechanism(tmp_path):
    lib = write(tmp_path, "lib.mech", "param k = 1\n")
    r = compile_file(lib)
    assert r.ok
    assert [d.code for d in r.diagnostics] == ["M0006"]
