"""The mechc compiler: `.mech` text to Models, constraint graphs, mobility and solving plans.

Nothing here imports matplotlib. The names below are loaded on first use, so that the
runtime can import the plain data modules (``compiler.steps``, ``compiler.law``) and run a plan
read from JSON without loading the parser (Lark) at all.
"""

import importlib

# `lower` is also the name of a submodule: importing `compiler.lower` (the driver does) sets the
# package's attribute `lower` to that module, and the lazy `__getattr__` below is then never
# asked. Binding the function here, once the submodule is loaded, keeps `compiler.lower` the
# function whatever is imported later (lower.py needs only the model, neither Lark nor numpy).
from .lower import lower

#: public name -> the module that defines it
_EXPORTS = {
    # driver
    "Analysis": "driver", "CompileResult": "driver", "Session": "driver",
    "compile_file": "driver", "compile_text": "driver",
    # later stages
    "ConstraintGraph": "lower", "lower": "lower", "Mobility": "rigidity",
    "analyze_rigidity": "rigidity", "Plan": "steps", "compile_plan": "plan",
    # diagnostics
    "CODES": "diagnostics", "Diagnostic": "diagnostics", "Diagnostics": "diagnostics",
    "InternalError": "diagnostics", "Label": "diagnostics", "Severity": "diagnostics",
    # model
    "Body": "model", "BodyKind": "model", "Drive": "model", "DriveKind": "model",
    "DriveLaw": "law", "Model": "model", "Pair": "model", "PairKind": "model",
    "ParamValue": "model", "Point": "model", "PointKind": "model", "Slot": "model",
    "Wheel": "model",
    # sources
    "SourceMap": "source", "Span": "source",
}

#: the same names, written out for the tools that read ``__all__`` without running the module
#: (tests/test_compiler_package.py keeps the two in step)
__all__ = [
    "CODES", "Analysis", "Body", "BodyKind", "CompileResult", "ConstraintGraph", "Diagnostic",
    "Diagnostics", "Drive", "DriveKind", "DriveLaw", "InternalError", "Label", "Mobility", "Model",
    "Pair", "PairKind", "ParamValue", "Plan", "Point", "PointKind", "Session", "Severity", "Slot",
    "SourceMap", "Span", "Wheel", "analyze_rigidity", "compile_file", "compile_plan",
    "compile_text", "lower",
]


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
