"""mechc: a declarative language and compiler toolchain for planar mechanisms.

The package maps the repository's folders: ``mechc.grammar`` (grammar/), ``mechc.compiler``
(compiler/), ``mechc.runtime`` (runtime/), ``mechc.stdlib`` (stdlib/); ``mechc.cli`` is the
command line.

>>> import mechc
>>> result = mechc.compile_text('''
... mechanism crank {
...     ground O = (0, 0)
...     joint  A = polar(3 cm, 30 deg)
...     link arm = [O, A]
...     drive d rotary at O from ground to A { speed 60 rpm }
... }''')
>>> [round(c, 6) for c in (result.models[0].points[1].x, result.models[0].points[1].y)]
[25.980762, 15.0]
"""

import importlib
from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("mechc")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

#: public name -> the module that defines it (loaded on first use, so that importing
#: ``mechc.runtime`` does not load the parser)
_EXPORTS = {"Mechanism": "api", "MechcError": "api", "SimulationError": "api", "load": "api",
            "loads": "api", "PlanError": "api", "CompileResult": "compiler", "Model": "compiler",
            "compile_file": "compiler", "compile_text": "compiler"}

__all__ = ["__version__", *sorted(_EXPORTS)]


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
