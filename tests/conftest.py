"""Suite-wide settings, so that the suite stays quick (docs/development.md, "The test suite").

- The compiled backend's kernels go to one temporary cache folder per session
  (``MECHC_CACHE_DIR``, unless it is set already), so each topology is compiled once per run of
  the suite and nothing is left in the user's own cache; subprocesses and pytest-xdist's
  workers inherit it (the workers share it: the cache's writes are atomic).
- The interpreters the tests start (``python -m mechc ...``, ``mechc lsp``) keep their bytecode
  in one temporary folder per session (``PYTHONPYCACHEPREFIX``), even where the environment
  says ``PYTHONDONTWRITEBYTECODE``: without it every subprocess compiles mechc's sources again
  (the generated parser alone is 3 500 lines), about 0.9 s of each cold start. The test
  processes themselves are left as they were started; nothing is written into the tree.
  A ``PYTHONPYCACHEPREFIX`` set already is left alone.
- Hypothesis: one profile for the suite, ``deadline=None`` (a loaded machine is no failure)
  and at most 100 examples unless a test says otherwise; under ``CI`` the examples are
  derandomised and no example database is kept, so that a red CI run is the same run again
  (``CI=true python3 -m pytest``). ``HYPOTHESIS_PROFILE`` picks another registered profile.
- pytest-xdist: ``-n auto`` (``pyproject.toml``) runs the whole suite on every core; a run of
  a few files (``pytest tests/test_x.py``) stays in one process, where starting the workers
  would cost more than they save. ``-n N`` on the command line decides.
"""

import os
import shutil
import tempfile
from pathlib import Path

import pytest
from hypothesis import settings

_made: list[str] = []

#: Below this many test files named on the command line, ``-n auto`` means no workers.
_FEW_FILES = 4

settings.register_profile("mechc", deadline=None, max_examples=100, print_blob=True)
settings.register_profile("mechc-ci", parent=settings.get_profile("mechc"), derandomize=True,
                          database=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE")
                      or ("mechc-ci" if os.environ.get("CI") else "mechc"))


def _folder(prefix: str) -> str:
    folder = tempfile.mkdtemp(prefix=prefix)
    _made.append(folder)
    return folder


def pytest_configure(config):
    if hasattr(config, "workerinput"):  # an xdist worker: the controller made the folders
        return
    if not os.environ.get("MECHC_CACHE_DIR"):
        os.environ["MECHC_CACHE_DIR"] = _folder("mechc-kernels-")
    if not os.environ.get("PYTHONPYCACHEPREFIX") and not os.environ.get("_MECHC_TEST_PYCACHE"):
        os.environ["_MECHC_TEST_PYCACHE"] = _folder("mechc-pyc-")


def pytest_unconfigure(config):
    if hasattr(config, "workerinput"):
        return
    for folder in _made:
        shutil.rmtree(folder, ignore_errors=True)
    if _made:
        os.environ.pop("MECHC_CACHE_DIR", None)
        os.environ.pop("_MECHC_TEST_PYCACHE", None)
    _made.clear()


@pytest.fixture(scope="session", autouse=True)
def _subprocesses_keep_their_bytecode():
    """Set in the processes that run tests (not in xdist's controller before it starts the
    workers: they would then compile every library again into the empty folder)."""
    folder = os.environ.get("_MECHC_TEST_PYCACHE")
    if not folder:
        yield
        return
    saved = {k: os.environ.get(k) for k in ("PYTHONPYCACHEPREFIX", "PYTHONDONTWRITEBYTECODE")}
    os.environ["PYTHONPYCACHEPREFIX"] = folder
    os.environ.pop("PYTHONDONTWRITEBYTECODE", None)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_auto_num_workers(config):
    """``-n auto``: every core for the suite, none for a run of a few files or tests."""
    named = [a for a in config.args if not a.startswith("-")]
    whole = not named or any(Path(a.split("::")[0]).is_dir() for a in named)
    if not whole and len({a.split("::")[0] for a in named}) < _FEW_FILES:
        return 0
    return None  # xdist's own count (the cores this process may use)
