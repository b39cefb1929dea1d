"""Diagnostics: one data type for every problem the compiler reports.

Diagnostics are data first and rendered second (see ``render.py``). Passes collect them in a
:class:`Diagnostics` list instead of raising one at a time, and the driver stops before the next
stage when any error was collected. Every diagnostic has a stable code listed in :data:`CODES`
and in ``docs/diagnostics.md``.
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field

from .source import Span

__all__ = [
    "CODES",
    "Diagnostic",
    "Diagnostics",
    "InternalError",
    "Label",
    "Severity",
]


class Severity(enum.Enum):
    ERROR = "error"
    WARNING = "warning"
    NOTE = "note"


@dataclass(frozen=True, slots=True)
class Label:
    """A secondary span with a short message, drawn with ``-`` under the code."""

    span: Span
    message: str = ""


@dataclass(frozen=True, slots=True)
class Diagnostic:
    """One problem, at one primary place in the source.

    ``message`` states the problem (lowercase, no final period, identifiers in backticks);
    ``label`` is the short text under the caret; ``help`` says how to fix it.
    """

    code: str
    message: str
    span: Span
    label: str = ""
    severity: Severity = Severity.ERROR
    notes: tuple[str, ...] = ()
    help: str | None = None
    secondary: tuple[Label, ...] = ()
    #: False for problems with a whole file (too large, unreadable): no source line is shown
    snippet: bool = True

    def __post_init__(self) -> None:
        if self.code not in CODES:
            raise InternalError(f"diagnostic code {self.code!r} is not in the CODES table")

    @property
    def is_error(self) -> bool:
        return self.severity is Severity.ERROR


class InternalError(Exception):
    """A bug in mechc itself. Never used for problems in the user's input."""


@dataclass
class Diagnostics:
    """An ordered collection of diagnostics; identical reports are kept once."""

    items: list[Diagnostic] = field(default_factory=list)
    _seen: set = field(default_factory=set, repr=False)
    #: every error ever added, repeats included: a pass that compares it before and after
    #: knows whether it found an error even when the report was already there
    errors_seen: int = 0

    def add(self, diag: Diagnostic) -> Diagnostic:
        labels = tuple(dict.fromkeys(diag.secondary))
        if len(labels) < len(diag.secondary):  # the same label twice (two uses of one part)
            diag = dataclasses.replace(diag, secondary=labels)
        key = (diag.code, diag.span, diag.message)
        if diag.is_error:
            self.errors_seen += 1
        if key not in self._seen:
            self._seen.add(key)
            self.items.append(diag)
        return diag

    def add_or_enrich(self, diag: Diagnostic) -> None:
        """Add ``diag``; when the same report is already there, give it the notes and labels
        of ``diag`` that it lacks (a part's error met again through another use of it)."""
        key = (diag.code, diag.span, diag.message)
        if key in self._seen:
            if diag.is_error:
                self.errors_seen += 1
            for i, old in enumerate(self.items):
                if (old.code, old.span, old.message) == key:
                    notes = old.notes + tuple(n for n in diag.notes if n not in old.notes)
                    labels = old.secondary + tuple(lab for lab in diag.secondary
                                                   if lab not in old.secondary)
                    self.items[i] = dataclasses.replace(old, notes=notes, secondary=labels)
                    break
            return
        self.add(diag)

    def error(self, code: str, message: str, span: Span, label: str = "", *,
              notes: Iterable[str] = (), help: str | None = None,
              secondary: Iterable[Label] = ()) -> Diagnostic:
        return self.add(Diagnostic(code, message, span, label, Severity.ERROR,
                                   tuple(notes), help, tuple(secondary)))

    def warning(self, code: str, message: str, span: Span, label: str = "", *,
                notes: Iterable[str] = (), help: str | None = None,
                secondary: Iterable[Label] = ()) -> Diagnostic:
        return self.add(Diagnostic(code, message, span, label, Severity.WARNING,
                                   tuple(notes), help, tuple(secondary)))

    def extend(self, diags: Iterable[Diagnostic]) -> None:
        for d in diags:
            self.add(d)

    @property
    def has_errors(self) -> bool:
        return any(d.is_error for d in self.items)

    @property
    def error_count(self) -> int:
        return sum(1 for d in self.items if d.is_error)

    @property
    def warning_count(self) -> int:
        return sum(1 for d in self.items if d.severity is Severity.WARNING)

    def sorted(self) -> list[Diagnostic]:
        """Diagnostics in source order (file, then offset), keeping report order for ties."""
        return sorted(self.items, key=lambda d: (d.span.file, d.span.start))

    def __iter__(self) -> Iterator[Diagnostic]:
        return iter(self.items)

    def __len__(self) -> int:
        return len(self.items)


@dataclass(frozen=True, slots=True)
class CodeInfo:
    name: str
    summary: str


def _codes(*rows: tuple[str, str, str]) -> dict[str, CodeInfo]:
    return {code: CodeInfo(name, summary) for code, name, summary in rows}


#: Every diagnostic code: (code, name after the user's mistake, one-line summary).
#: M00xx files, M01xx syntax, M02xx names and scopes, M03xx rigidity (later),
#: M04xx expressions and units, M05xx the mechanism model, M06xx simulation, M07xx output
#: (animation).
CODES: dict[str, CodeInfo] = _codes(
    ("M0001", "NotUtf8", "the file is not UTF-8 text"),
    ("M0002", "EmptyFile", "the file holds nothing but blanks and comments"),
    ("M0003", "FileTooLarge", "the file is larger than mechc reads"),
    ("M0004", "UnreadableFile", "the file could not be read"),
    ("M0005", "NestingTooDeep", "an expression is nested too deeply"),
    ("M0006", "NoMechanism", "the file defines no mechanism"),
    ("M0007", "ImportRefused",
     "an import leads outside the folders mechc may read, or to a file that is not `.mech`"),
    ("M0008", "NotAFile", "a folder, a pipe or a device where a file is expected"),
    ("M0101", "UnexpectedToken", "a token that cannot stand here"),
    ("M0102", "UnexpectedCharacter", "a character that starts no token"),
    ("M0103", "UnexpectedEndOfFile", "the file ends in the middle of a statement"),
    ("M0104", "UnknownUnit", "a number is followed by a word that is not a unit"),
    ("M0201", "UnknownName", "a name that is not defined"),
    ("M0202", "DuplicateName", "a name defined twice in one scope"),
    ("M0203", "ReservedName", "a reserved word or predefined value used as a name"),
    ("M0204", "WrongKindOfName", "a name of the wrong kind (a link where a point is expected)"),
    ("M0205", "ImportNotFound", "an imported file does not exist"),
    ("M0206", "ImportCycle", "files import each other in a cycle"),
    ("M0207", "ImportFailed", "an imported file has errors"),
    ("M0208", "MisplacedVariable", "`t` or `initial` outside a drive schedule"),
    ("M0209", "CircularDefinition", "a value defined in terms of itself"),
    ("M0210", "RepeatedSetting", "a setting given twice"),
    ("M0211", "UnknownFunction", "a call to a function that does not exist"),
    ("M0212", "WrongArgumentCount", "a function called with the wrong number of arguments"),
    ("M0213", "UnknownAttribute", "an attribute other than `.x` or `.y`"),
    ("M0214", "NotALengthUnit", "`units` names something that is not a length unit"),
    ("M0215", "PartUsesItself", "a mechanism used as a part inside itself"),
    ("M0216", "BadPartArgument", "a `use` argument the part cannot take"),
    ("M0217", "PortChangesPart", "a bound point stretches a link of the part (a warning)"),
    ("M0220", "UnknownParamSetting", "`--param` names no param of the mechanism"),
    ("M0221", "BadParamSetting", "a `--param` value that is not one value"),
    ("M0222", "ParamSetTwice", "the same param set twice with `--param` (a warning)"),
    ("M0301", "UnderActuated", "the mechanism can still move after its drives"),
    ("M0302", "RedundantLink", "a link that adds no constraint"),
    ("M0303", "DriveOnRigidStructure", "a drive on a structure that cannot move"),
    ("M0304", "TooManyDrives", "more drives than degrees of freedom"),
    ("M0305", "FloatingPart", "a part not connected to ground"),
    ("M0306", "ImmobilePart", "a part (or the whole) that cannot move at all"),
    ("M0307", "DriveOnRigidPair", "a drive between two bodies already held rigid together"),
    ("M0308", "BuildingBlock", "a mechanism with no ground point: a building block, judged "
                               "where it is used (a note)"),
    ("M0309", "BlockCannotRun", "a building block (no ground point) run, planned or animated "
                                "alone"),
    ("M0401", "DimensionMismatch", "quantities of different kinds combined"),
    ("M0402", "MissingUnit", "a bare number where an angle, time or speed is expected"),
    ("M0403", "WrongQuantity", "a value of the wrong kind (an angle where a length is expected)"),
    ("M0404", "MathError", "an operation with no real result (division by zero, sqrt of -1)"),
    ("M0405", "NoIntersection", "an intersection with no real solution"),
    ("M0406", "ParamOutOfRange", "a parameter outside its declared range"),
    ("M0407", "NotAnInteger", "a whole number is expected"),
    ("M0408", "VectorScalarMismatch", "a vector where a number is expected, or the reverse"),
    ("M0409", "TimeDependence", "a value that must be constant depends on `t`"),
    ("M0410", "ScheduleMismatch", "a schedule that does not fit its drive"),
    ("M0411", "BadPick", "an intersection without a usable pick"),
    ("M0412", "DegenerateIntersection", "an intersection with infinitely many solutions"),
    ("M0413", "LawTooDeep", "a drive schedule nested deeper than the runtime evaluates"),
    ("M0414", "IllConditionedIntersection",
     "an intersection double precision cannot place (centers too close for the radii)"),
    ("M0415", "RadiansFromBareNumber",
     "a bare number given to `sin`, `cos` or `tan` is read as radians (a warning)"),
    ("M0501", "PointOnNoBody", "a point that belongs to no body"),
    ("M0502", "TracerOnSeveralBodies", "a tracer `point` on more than one body"),
    ("M0503", "LinkTooFewPoints", "a link with fewer than two points"),
    ("M0504", "LinkOnGround", "a link whose points are all ground points"),
    ("M0505", "PointListedTwice", "a point listed twice in one body"),
    ("M0506", "SlotEndsCoincide", "a slot whose two ends are at the same place"),
    ("M0507", "PointNotOnBody", "a slot or prismatic end that is not a point of its body"),
    ("M0508", "SlotCarriesOwnPoint", "a slot that carries a point of its own body"),
    ("M0509", "PointOffSlotLine", "a carried point that is not on its slot line in the sketch"),
    ("M0510", "BlockLacksPoint", "a prismatic block that does not hold its point"),
    ("M0511", "BlockIsGuide", "a prismatic whose block is the guide's own body"),
    ("M0512", "DriveJointNotShared", "a drive whose points are not held by the bodies it needs"),
    ("M0513", "DriveOnOneBody", "a drive between a body and itself"),
    ("M0514", "WheelMeshesItself", "a wheel paired with itself"),
    ("M0515", "WheelsNotTouching", "meshing wheels whose centers are not the right distance apart"),
    ("M0516", "WheelCenterFree", "a wheel whose center is on no other body"),
    ("M0517", "WheelCenterNotOnBody", "a wheel `on` a body that does not hold its center"),
    ("M0518", "BadWheelSize", "a wheel radius, tooth count or module that is not positive"),
    ("M0519", "InternalMeshEqualRadii", "an internal mesh of two wheels of the same size"),
    ("M0520", "BeltTooShort", "belt pulleys too close for the belt"),
    ("M0521", "BadSteps", "`steps` less than 1"),
    ("M0522", "BadDuration", "a `duration` that is not positive"),
    ("M0523", "WheelsOnOneBody", "two wheels fixed to the same body cannot roll on each other"),
    ("M0524", "PairListedTwice", "the same two wheels paired twice"),
    ("M0525", "DriveDuplicate", "two drives on the same joint or slot"),
    ("M0526", "GearModuleMismatch", "two meshing gears with different modules"),
    ("M0527", "DrivePointTwice", "a drive that names the same point twice"),
    ("M0528", "SketchUnresolvable", "a sketch too small or too large for double precision"),
    ("M0601", "CannotAssemble", "at some sample a joint cannot be placed (a link too short)"),
    ("M0602", "NoSolution", "at some sample a group of bodies cannot be assembled"),
    ("M0603", "SlotOverrun", "a point runs past the end of its slot (a warning)"),
    ("M0605", "SamplesTooCoarse", "a wheel turns too far between two samples"),
    ("M0606", "ScheduleUndefined", "a drive's schedule has no value at some sample"),
    ("M0607", "SingularPosition", "a numeric block cannot follow its assembly past a singular "
                                  "position"),
    ("M0608", "BeyondPrecision", "a numeric block too small (or too far out) for double "
                                 "precision"),
    ("M0609", "DriveAngleUnresolvable", "a rotary drive's angle too large for double precision "
                                        "to place it"),
    ("M0610", "RunTooLarge", "a run whose arrays would not fit in the memory available"),
    ("M0611", "StartTooFar", "a drive whose first sample is too many turns from its sketch"),
    ("M0620", "RatesUnbounded", "velocities or accelerations that are not finite at a sample "
                                "that assembled (a warning: a singular pose, or a schedule "
                                "without a derivative there)"),
    ("M0612", "NearSingularDyad", "a dyad's transmission angle comes near 0° or 180° at some "
                                  "sample (a warning)"),
    ("M0613", "NearSingularBlock", "a numeric block's Jacobian nearly loses rank at some sample "
                                   "(a warning)"),
    ("M0614", "MeasureTooDeep", "a measure needs a time derivative beyond the acceleration"),
    ("M0616", "PerUnitPower", "a power of a number with a compound unit (`3 mm/s^2` is "
                              "`(3 mm/s)^2`)"),
    ("M0670", "AnalysisCrashed", "the language server's analysis of a file failed (a bug in "
                                 "mechc, shown in the editor)"),
    ("M0680", "DatasetMismatch", "`mechc sample`'s OUT holds another run's dataset, or is "
     "not a dataset"),
    ("M0681", "FilterExhausted", "a filtered `mechc sample` cannot find N designs that pass "
     "within its candidate limit"),
    ("M0682", "NothingToSample", "`mechc sample` on a mechanism with no param to vary"),
    ("M0683", "TopologiesDisagree", "the files of one dataset sample their motion "
     "differently"),
    ("M0684", "SchedulerUnreachable", "`mechc sample --scheduler` cannot reach the cluster"),
    ("M0701", "NoVideoEncoder", "an MP4 needs ffmpeg, which is missing or failed"),
    ("M0702", "CannotWriteOutput", "the output file cannot be written where it was asked for"),
    ("M0703", "UnknownPlotQuantity", "`mechc plot --y` names no measure, point quantity or "
                                     "drive"),
    ("M0704", "UnknownPlotAxis", "`mechc plot --x` is neither `t` nor a drive of the mechanism"),
    ("M0705", "UnknownPlotFormat", "`mechc plot -o` names a file that is not `.png` or `.svg`"),
    ("M0706", "NothingToPlot", "`mechc plot` without `--y` on a mechanism that has no "
                               "measure"),
)
