"""Suite-wide settings: the compiled backend's kernels go to one temporary cache folder per
session (``MECHC_CACHE_DIR``, unless it is set already), so each topology is compiled once per
run of the suite and nothing is left in the user's own cache; subprocesses inherit it."""

import os
import shutil
import tempfile

_made: list[str] = []


def pytest_configure(config):
    if not os.environ.get("MECHC_CACHE_DIR"):
        folder = tempfile.mkdtemp(prefix="mechc-kernels-")
        _made.append(folder)
        os.environ["MECHC_CACHE_DIR"] = folder


def pytest_unconfigure(config):
    for folder in _made:
        shutil.rmtree(folder, ignore_errors=True)
        os.environ.pop("MECHC_CACHE_DIR", None)
