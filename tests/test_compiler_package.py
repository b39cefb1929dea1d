"""`mechc.compiler`'s public names: the written-out ``__all__`` lists exactly the lazily loaded
names, and each of them loads from the module it is said to come from."""

from __future__ import annotations

import importlib
import subprocess
import sys


def test_all_lists_exactly_the_lazy_names():
    import mechc.compiler as compiler

    assert sorted(compiler.__all__) == sorted(compiler._EXPORTS)
    assert len(set(compiler.__all__)) == len(compiler.__all__)


def test_every_public_name_loads_from_its_module():
    import mechc.compiler as compiler

    for name, module in compiler._EXPORTS.items():
        value = getattr(compiler, name)
        assert value is getattr(importlib.import_module(f"mechc.compiler.{module}"), name)


def test_lower_stays_the_function_after_the_driver_loaded_its_module():
    # regression: `compiler.lower` is also a submodule, and importing it (as the driver does)
    # used to turn `from mechc.compiler import lower` into the module
    code = ("import mechc.compiler.driver\n"
            "from mechc.compiler import lower\n"
            "assert callable(lower) and not isinstance(lower, type(mechc)), lower\n"
            "print('ok')\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr
