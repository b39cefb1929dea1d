"""The mechc compiler: `.mech` text to Models (and, in later stages, graphs and plans).

Nothing here imports matplotlib; numpy is imported only where a drive law is evaluated.
"""

from .diagnostics import CODES, Diagnostic, Diagnostics, InternalError, Label, Severity
from .driver import CompileResult, Session, compile_file, compile_text
from .law import DriveLaw
from .model import (Body, BodyKind, Drive, DriveKind, Model, Pair, PairKind, ParamValue, Point,
                    PointKind, Slot, Wheel)
from .source import SourceMap, Span

__all__ = [
    # driver
    "CompileResult", "Session", "compile_file", "compile_text",
    # diagnostics
    "CODES", "Diagnostic", "Diagnostics", "InternalError", "Label", "Severity",
    # model
    "Body", "BodyKind", "Drive", "DriveKind", "DriveLaw", "Model", "Pair", "PairKind",
    "ParamValue", "Point", "PointKind", "Slot", "Wheel",
    # sources
    "SourceMap", "Span",
]
