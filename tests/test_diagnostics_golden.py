"""Golden tests of every diagnostic mechc reports.

Each case is a small mechanism with one mistake, ``tests/diagnostics/<stage>/<case>.mech``,
next to ``<case>.err``: exactly what ``mechc check --color never -q <case>.mech`` prints on
stderr. Inputs that cannot be committed (too large, unreadable, absurdly deep) are written at
test time by ``tests/diagnostics/generated_cases.py``; their ``.err`` is committed all the same.
Folders whose name starts with ``_`` (``names/_imports/``) hold companion files, not cases.

Format of a ``.err`` file::

    # exit: 1
    error[M0201]: unknown point `BB`
      --> $FILE:10:25
    ...

- the first line is the exit status of ``mechc check`` (1 with errors, 0 with only warnings
  or notes);
- the rest is stderr, verbatim, except for paths: the checked file is ``$FILE`` and every other
  file or folder below the case's folder is written relative to it (``_imports/bad_dims.mech``,
  ``.``).

Cases are named after the code they show: ``m0201_unknown_point`` must report M0201 (it may
report more), and live in the folder of the code's stage (M00xx ``files``, M01xx ``syntax``,
M02xx ``names``, M03xx ``rigidity``, M04xx ``units``, M05xx ``model``, M06xx
``simulation``, M07xx ``animation``). Every code in ``CODES``
has at least one case. A code that ``mechc check`` cannot report yet is listed in ``PENDING``:
its cases exist and their golden output is recorded as it is today (usually nothing); once the
compiler reports the code, regenerate the goldens and remove it from ``PENDING``.

To accept the current output as the new golden (after a deliberate change to a message, or to
add a case: write the ``.mech`` and run this), set ``MECHC_UPDATE_GOLDEN=1``; the ``.err`` files
are then rewritten instead of compared (the other checks still run)::

    MECHC_UPDATE_GOLDEN=1 python3 -m pytest -q \
        tests/test_diagnostics_golden.py tests/test_docs_diagnostics.py

The second file regenerates ``docs/diagnostics.md`` from the new goldens (the same as
``python3 docs/gen_diagnostics.py``). Review ``git diff tests/diagnostics docs`` before
committing.
"""

from __future__ import annotations

import ctypes
import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from mechc.cli import main
from mechc.compiler.diagnostics import CODES

ROOT = Path(__file__).resolve().parent / "diagnostics"
UPDATE = os.environ.get("MECHC_UPDATE_GOLDEN", "") not in ("", "0")
EXIT_LINE = re.compile(r"# exit: (\d+)\n")
HEAD = re.compile(r"^(error|warning|note)\[(M\d{4})\]", re.MULTILINE)

#: Codes in CODES that `mechc check` does not report yet, and why.
PENDING: dict[str, str] = {}
#: codes that only the language server reports (never `mechc check`): tested over stdio in
#: tests/test_lsp_robust.py
SERVER_ONLY = {"M0670"}
STAGES = {"00": "files", "01": "syntax", "02": "names", "03": "rigidity", "04": "units",
          "05": "model", "06": "simulation", "07": "animation"}


def _load_generated():
    spec = importlib.util.spec_from_file_location("mechc_generated_cases",
                                                  ROOT / "generated_cases.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


GENERATED = {g.name: g for g in _load_generated().GENERATED}


def _is_case(path: Path) -> bool:
    return not any(part.startswith(("_", ".")) for part in path.relative_to(ROOT).parts)


def committed_cases() -> list[str]:
    return sorted(p.relative_to(ROOT).with_suffix("").as_posix()
                  for p in ROOT.rglob("*.mech") if _is_case(p))


def all_cases() -> list[str]:
    return sorted(set(committed_cases()) | set(GENERATED))


def golden_files() -> list[Path]:
    return sorted(p for p in ROOT.rglob("*.err") if _is_case(p))


# ---- running the CLI ---------------------------------------------------------------------------

def normalise(text: str, path: Path) -> str:
    """Replace the checked file's path by `$FILE` and make its folder's paths relative."""
    folder = str(path.parent)
    text = text.replace(str(path), "$FILE")
    text = text.replace(folder + os.sep, "")
    return text.replace(folder, ".")


def check_in_process(path: Path, capsys) -> tuple[int, str]:
    """`mechc check` on the case; a case whose first line is `# mechc: run [OPTIONS]` is run
    instead (its output file goes to a temporary folder), one whose first line is `# mechc: check
    OPTIONS` is checked with those options (shell-quoted), and one whose first line is
    `# mechc: animate -o NAME.EXT ...` (or `# mechc: plot ...`) is animated (plotted) with those
    arguments (the output in a
    temporary folder, written `$OUT` in the golden output, and with ffmpeg hidden, so that the
    output is the same on every machine). A run sees a machine with 8 GiB available, for the
    same reason (M0610). A case whose first line is `# mechc: sample ARGS; ARGS …` runs
    `mechc sample` on it once per `;`-separated part, into one dataset in a temporary folder
    (`$DIR` in ARGS is the case's folder; the case's file comes after ARGS), and shows the
    last run's output."""
    capsys.readouterr()
    # (a case may be a named pipe, M0008: reading it here would wait for ever)
    first = path.read_bytes().split(b"\n", 1)[0] if path.is_file() else b""
    if first.strip() == b"# mechc: run" or first.startswith(b"# mechc: run --"):
        import shlex  # (`# mechc: run OPTIONS`: with those options, shell-quoted)
        import tempfile
        from unittest import mock
        args = shlex.split(first.decode("utf-8").split("run", 1)[1])
        with tempfile.TemporaryDirectory() as tmp, mock.patch(
                "mechc.simulate.available_memory", lambda: 8 << 30):
            rc = main(["run", "--color", "never", "-q", *args, str(path), "-o",
                       str(Path(tmp) / "out.npz")])
    elif first.startswith((b"# mechc: animate", b"# mechc: plot")):
        import shutil
        import tempfile
        from unittest import mock

        command = "plot" if first.startswith(b"# mechc: plot") else "animate"
        args = first.decode("utf-8").split(command, 1)[1].split()
        real_which = shutil.which
        with tempfile.TemporaryDirectory() as tmp, mock.patch(
                "shutil.which", lambda name, *a, **k: None if name == "ffmpeg"
                else real_which(name, *a, **k)):
            args = [str(Path(tmp) / a) if before in ("-o", "--output") else a
                    for before, a in zip([""] + args, args)]
            rc = main([command, "--color", "never", "-q", str(path), *args])
            # the output's folder is written `$OUT` (M07xx name it)
            return rc, capsys.readouterr().err.replace(tmp, "$OUT")
    elif first.startswith(b"# mechc: sample "):  # `mechc sample` runs, `;`-separated
        import shlex
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            for words in first.decode("utf-8").split("sample", 1)[1].split(";"):
                capsys.readouterr()
                args = [w.replace("$DIR", str(path.parent)) for w in shlex.split(words)]
                rc = main(["sample", "--color", "never", "-q", *args, str(path), "-o",
                           str(Path(tmp) / "out.zarr")])
            return rc, capsys.readouterr().err.replace(tmp, "$OUT")
    elif first.startswith(b"# mechc: check "):  # options of check (`--param ...`), shell-quoted
        import shlex

        args = shlex.split(first.decode("utf-8").split("check", 1)[1])
        rc = main(["check", "--color", "never", "-q", *args, str(path)])
    else:
        rc = main(["check", "--color", "never", "-q", str(path)])
    return rc, capsys.readouterr().err


_PR_CAPBSET_DROP = 24
_CAP_DAC_OVERRIDE, _CAP_DAC_READ_SEARCH = 1, 2


def _drop_read_anything() -> None:
    """In a child process: give up root's right to read any file (Linux capabilities)."""
    libc = ctypes.CDLL(None, use_errno=True)
    for cap in (_CAP_DAC_OVERRIDE, _CAP_DAC_READ_SEARCH):
        if libc.prctl(_PR_CAPBSET_DROP, cap, 0, 0, 0) != 0:
            raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP) failed")


def check_unprivileged(path: Path) -> tuple[int, str]:
    """Run the CLI in a child that cannot read files it has no permission for, even as root."""
    if not hasattr(os, "geteuid") or os.geteuid() != 0:
        pytest.skip("needs root (as another user, the in-process run already cannot read it)")
    if not sys.platform.startswith("linux"):
        pytest.skip("dropping root's read permission needs Linux capabilities")
    probe = [sys.executable, "-c", f"open({str(path)!r}).close()"]
    try:
        r = subprocess.run(probe, preexec_fn=_drop_read_anything, capture_output=True)
    except (OSError, subprocess.SubprocessError) as exc:
        pytest.skip(f"cannot drop CAP_DAC_OVERRIDE here: {exc}")
    if r.returncode == 0:
        pytest.skip("the file stays readable even without CAP_DAC_OVERRIDE")
    env = {k: v for k, v in os.environ.items() if k != "MECHC_BACKTRACE"}
    r = subprocess.run([sys.executable, "-m", "mechc", "check", "--color", "never", "-q",
                        str(path)], preexec_fn=_drop_read_anything, capture_output=True,
                       text=True, env=env, timeout=120)
    return r.returncode, r.stderr


def run_case(case: str, tmp_path: Path, capsys) -> tuple[int, str]:
    gen = GENERATED.get(case)
    if gen is None:
        path = ROOT / f"{case}.mech"
        rc, err = check_in_process(path, capsys)
    else:
        path = gen.make(tmp_path)
        try:
            if gen.unreadable and hasattr(os, "geteuid") and os.geteuid() == 0:
                rc, err = check_unprivileged(path)
            else:
                rc, err = check_in_process(path, capsys)
        finally:
            path.chmod(0o644)
    return rc, normalise(err, path)


def case_code(case: str) -> str:
    """The code a case is named after: `names/m0201_unknown_point` -> `M0201`."""
    m = re.match(r"m(\d{4})_", case.split("/")[-1])
    assert m, f"{case}: a case is named after its code, `m0201_what_went_wrong`"
    return f"M{m.group(1)}"


def render_golden(rc: int, err: str) -> str:
    return f"# exit: {rc}\n{err}"


def parse_golden(text: str) -> tuple[int, str]:
    m = EXIT_LINE.match(text)
    assert m, "a .err file starts with `# exit: N`"
    return int(m.group(1)), text[m.end():]


# ---- the tests ---------------------------------------------------------------------------------

@pytest.mark.parametrize("case", all_cases())
def test_golden(case: str, tmp_path: Path, capsys) -> None:
    rc, err = run_case(case, tmp_path, capsys)
    golden = ROOT / f"{case}.err"
    actual = render_golden(rc, err)
    if UPDATE:
        if not golden.exists() or golden.read_text(encoding="utf-8") != actual:
            golden.write_text(actual, encoding="utf-8", newline="\n")
    else:
        assert golden.exists(), (f"no golden output {golden.relative_to(ROOT.parent)}; "
                                 "run with MECHC_UPDATE_GOLDEN=1 to create it")
        assert actual == golden.read_text(encoding="utf-8")
    # The exit status follows the severity: 1 with any error, 0 with only warnings.
    heads = [m.group(1) for m in HEAD.finditer(err)]
    if not heads and case_code(case) in PENDING:
        assert (rc, err) == (0, ""), "a pending case reports nothing yet, or a diagnostic"
        return
    assert heads, "every case reports at least one diagnostic"
    assert rc == (1 if "error" in heads else 0), f"exit status {rc} for {heads}"


def test_every_code_has_a_case() -> None:
    shown = set()
    for f in golden_files():
        shown |= {m.group(2) for m in HEAD.finditer(f.read_text(encoding="utf-8"))}
    missing = sorted(set(CODES) - shown - set(PENDING) - SERVER_ONLY)
    assert not missing, f"codes without a golden case: {missing}"
    named = {case_code(c) for c in all_cases()}
    assert set(PENDING) <= named, f"pending codes without a case: {sorted(set(PENDING) - named)}"
    done = sorted(shown & set(PENDING))
    assert not done, f"mechc check reports {done} now: remove them from PENDING"
    assert set(PENDING) <= set(CODES), f"PENDING lists codes not in CODES: " \
                                       f"{sorted(set(PENDING) - set(CODES))}"


def test_case_names_match_codes() -> None:
    """A case named `mXXXX_...` reports MXXXX; only codes of the CODES table appear."""
    for f in golden_files():
        case = f.relative_to(ROOT).with_suffix("").as_posix()
        codes = {m.group(2) for m in HEAD.finditer(f.read_text(encoding="utf-8"))}
        assert codes <= set(CODES), f"{case}: unknown codes {sorted(codes - set(CODES))}"
        code = case_code(case)
        if code in PENDING and not codes:
            continue
        assert code in codes, f"{case} does not report {code}, only {sorted(codes)}"


def test_stage_folders_match_codes() -> None:
    for case in all_cases():
        stage = case.split("/")[0]
        want = STAGES.get(case_code(case)[1:3])
        assert stage == want, f"{case}: {case_code(case)[:3]}xx cases go in {want}/"


def test_golden_files_are_clean() -> None:
    """Every `.err` starts with its exit line, has no trailing spaces and ends in a newline."""
    for f in golden_files():
        text = f.read_text(encoding="utf-8")
        parse_golden(text)
        assert text.endswith("\n"), f"{f.name} does not end with a newline"
        for n, line in enumerate(text.split("\n"), 1):
            assert line == line.rstrip(), f"{f.name}:{n} has trailing whitespace"
            assert "\t" not in line and "\r" not in line, f"{f.name}:{n} has a tab or CR"


def test_no_orphan_golden_files() -> None:
    cases = set(all_cases())
    orphans = [f.relative_to(ROOT).as_posix() for f in golden_files()
               if f.relative_to(ROOT).with_suffix("").as_posix() not in cases]
    assert not orphans, f".err files without a case: {orphans}"

