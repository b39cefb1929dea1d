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

from ._version import __version__

#: public name -> the module that defines it (loaded on first use, so that importing
#: ``mechc.runtime`` does not load the parser)
_EXPORTS = {"Mechanism": "api", "MechcError": "errors", "SimulationError": "errors",
            "RunTooLarge": "errors", "OutputError": "errors",
            "load": "api", "loads": "api", "PlanError": "api", "CompileResult": "compiler",
            "Model": "compiler", "compile_file": "compiler", "compile_text": "compiler",
            "Param": "api", "load_result": "api", "Result": "runtime.result",
            "DesignResults": "runtime.result", "ResultFileError": "runtime.result",
            "SlowBatchWarning": "simulate", "open_dataset": "dataset"}

#: ``__version__`` and the names of ``_EXPORTS`` (written out: linters cannot read a computed one)
__all__ = ["CompileResult", "DesignResults", "Mechanism", "MechcError", "Model", "OutputError",
           "Param", "PlanError", "Result", "ResultFileError", "RunTooLarge", "SimulationError",
           "SlowBatchWarning", "__version__", "compile_file", "compile_text", "load",
           "load_result", "loads", "open_dataset"]


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
