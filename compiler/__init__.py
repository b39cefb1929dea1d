"""The mechc compiler: `.mech` text to Models (and, in later stages, graphs and plans).

Nothing here imports matplotlib; numpy is imported only where a drive law is evaluated.
"""

from .diagnostics import CODES, Diagnostic, Diagnostics, InternalError, Label, Severity
from .driver import Analysis, CompileResult, Session, compile_file, compile_text
from .lower import ConstraintGraph, lower
from .rigidity import Mobility, analyze_rigidity
from .law import DriveLaw
from .model import (Body, BodyKind, Drive, DriveKind, Model, Pair, PairKind, ParamValue, Point,
                    PointKind, Slot, Wheel)
from .source import SourceMap, Span

__all__ = [
    # driver
    "Analysis", "CompileResult", "Session", "compile_file", "compile_text",
    # later stages
    "ConstraintGraph", "Mobility", "analyze_rigidity", "lower",
    # diagnostics
    "CODES", "Diagnostic", "Diagnostics", "InternalError", "Label", "Severity",
    # model
    "Body", "BodyKind", "Drive", "DriveKind", "DriveLaw", "Model", "Pair", "PairKind",
    "ParamValue", "Point", "PointKind", "Slot", "Wheel",
    # sources
    "SourceMap", "Span",
]
