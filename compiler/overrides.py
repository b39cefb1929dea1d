"""Params set for one compilation from outside the file (`mechc ... --param NAME=VALUE`).

This module owns turning the settings into syntax and putting them into a loaded file's AST
before its mechanisms are resolved, so that the compiler evaluates each value exactly as it
evaluates the file's own: ``parse_settings`` parses every ``NAME=VALUE`` as the value of a
`param` (one line per setting of a source file called ``<command line>``, so that a
diagnostic points into what was typed), and ``apply_settings`` replaces the value of the
target mechanism's param NAME (its range, `in LO .. HI`, stays and is checked as ever), of a
file-level param of its file, or, for ``USE.NAME``, sets the argument NAME of the `use` USE
(checked as a use's argument is). A name that matches nothing is ``M0220`` (with the params
there are and a "did you mean"), a value that is not one expression ``M0221``, a param set
twice ``M0222`` (a warning: the last counts). A value may name the mechanism's other params,
never the one it replaces (``M0221``). A constant of another kind than the file's constant
value (an angle for a length) is ``M0403`` (``M0408`` for a vector, ``M0402`` for a plain
number where the file has an angle, a time or a speed) at the command line. It does not know
the command line; the CLI hands it the strings.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from . import ast
from .diagnostics import Diagnostic, Diagnostics, Label, Severity
from .evaluate import Evaluator
from .imports import FileUnit
from .parse import parse_source
from .source import SourceFile, SourceMap, Span
from .suggest import closest
from .units import LENGTH, NONE
from .values import EvalFail, Value, Vec

if TYPE_CHECKING:
    from .resolve import Resolver

__all__ = ["COMMAND_LINE", "NAME", "Setting", "apply_settings", "default_target",
           "parse_settings", "split_setting"]

#: the name of the source that holds the settings, as diagnostics show it
COMMAND_LINE = "<command line>"
#: what NAME may be: a param, or a use's param (`front.a`)
NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)?")
_PREFIX = "--param "


@dataclass(frozen=True)
class Setting:
    """One ``NAME=VALUE``: the name's parts (``("crank",)`` or ``("front", "a")``), the value's
    expression (its spans in the ``<command line>`` source), and the text as typed."""

    path: tuple[str, ...]
    value: ast.Expr
    name_span: Span
    span: Span  # the whole `NAME=VALUE`
    text: str  # the value as typed

    @property
    def name(self) -> str:
        return ".".join(self.path)


def split_setting(raw: str) -> tuple[str, str] | str:
    """``(NAME, VALUE)`` of ``NAME=VALUE``, or what is wrong with it (a usage error)."""
    if "=" not in raw:
        return f"`{raw}` is not NAME=VALUE (e.g. `crank=25mm`)"
    name, value = raw.split("=", 1)
    name = name.strip()
    if not NAME.fullmatch(name):
        return (f"`{name}` in `{raw}` is not a param's name (a name, or USE.NAME for a "
                "param of a part)")
    if not value.strip():
        return f"`{raw}` gives `{name}` no value"
    if "\n" in value or "\r" in value:
        return f"the value of `{name}` must be on one line"
    return name, value


def parse_settings(raws: Sequence[str], sources: SourceMap,
                   diags: Diagnostics) -> list[Setting]:
    """Parse each ``NAME=VALUE`` (already checked by ``split_setting``) as the value of a
    param; the ones that do not parse are reported (with the file's syntax codes) and left
    out."""
    lines = [f"{_PREFIX}{raw}" for raw in raws]
    sf = sources.add(COMMAND_LINE, "\n".join(lines))
    out: list[Setting] = []
    start = 0
    for raw, line in zip(raws, lines):
        got = split_setting(raw)
        assert not isinstance(got, str), got  # the CLI checked the form
        name, value = got
        eq = len(_PREFIX) + raw.index("=")
        # the same line with `--param NAME` turned into `param ppp…`: the value keeps its
        # offset, so every span of it points into what was typed
        shown = line[eq + 1:]
        inner = shown.strip()
        if len(inner) >= 2 and inner[0] == inner[-1] and inner[0] in "\"'":
            # quotes that reached mechc (no shell took them off): `r="25 mm"` is `r=25 mm`,
            # as a string is never a param's value; blanked, so that offsets stay
            at = shown.index(inner[0])
            shown = shown[:at] + " " + inner[1:-1] + " " + shown[at + len(inner):]
            value = inner[1:-1]
        text = " " * start + "param " + "p" * (eq - len("param ")) + "=" + shown
        found = Diagnostics()
        module = parse_source(SourceFile(sf.id, sf.path, text), found)
        name_at = start + len(_PREFIX) + raw.index(name)
        name_span = Span(sf.id, name_at, name_at + len(name))
        whole = Span(sf.id, start + len(_PREFIX), start + len(line))
        start += len(line) + 1
        if module is None:
            diags.extend(found)
            continue
        if module.imports or module.mechanisms or len(module.params) != 1 or \
                module.params[0].low is not None:
            extra = "a range" if len(module.params) == 1 and module.params[0].low is not None \
                else "more than one expression"
            diags.error("M0221", f"the value of `--param {name}` is {extra}", whole,
                        "not one value", help="give one constant value with its unit, e.g. "
                        f"`--param {name}=25mm`; a param's range stays the file's")
            continue
        out.append(Setting(tuple(name.split(".")), module.params[0].value, name_span, whole,
                           value.strip()))
    return out


def default_target(unit: FileUnit) -> str | None:
    """The mechanism `mechc` runs when no --mechanism is given, read off the syntax: the last
    one of the file that is not a part (one without a drive that another of the file uses),
    else the last one. (``mechc.cli.common.choose`` decides on the compiled Analyses; the CLI
    says so, should the two ever differ.)"""
    if unit.module is None or not unit.module.mechanisms:
        return None
    mechs = unit.module.mechanisms
    used = {st.part.name for m in mechs for st in m.body
            if isinstance(st, ast.UseDecl) and st.part.name != m.name.name}
    # (a mechanism with a drive of its own is no part, even when another uses it)
    free = [m for m in mechs if m.name.name not in used
            or any(isinstance(st, ast.DriveDecl) for st in m.body)]
    return (free or list(mechs))[-1].name.name


def apply_settings(unit: FileUnit, settings: Sequence[Setting], target: str | None,
                   resolver: Resolver) -> str | None:
    """Put ``settings`` into the mechanism ``target`` of ``unit`` (default: ``default_target``)
    before it is resolved, reporting into ``resolver.diags``. A file-level param that changes
    is evaluated again (its memoised value, and those of the file's other params, forgotten),
    so that its problems are reported as the file's own are. Returns the name of the
    mechanism the settings went to (None when it is not in the file: the caller says so)."""
    diags = resolver.diags
    name = target if target is not None else default_target(unit)
    if unit.module is None or name is None or name not in unit.mechanisms:
        return None
    mech = unit.mechanisms[name]
    last: dict[tuple[str, ...], Setting] = {}
    for s in settings:
        first = last.get(s.path)
        if first is not None:
            diags.add(Diagnostic("M0222", f"`--param {s.name}` is given twice; the last one "
                                          "counts", s.span, "this one counts",
                                 severity=Severity.WARNING,
                                 secondary=(Label(first.span, "ignored"),),
                                 help="give each param once"))
        last[s.path] = s
    body = list(mech.body)
    own = {st.name.name: i for i, st in enumerate(body) if isinstance(st, ast.Param)}
    uses = {st.name.name: i for i, st in enumerate(body) if isinstance(st, ast.UseDecl)}
    file_params = {p.name.name: i for i, p in enumerate(unit.module.params)}
    new_file_params = list(unit.module.params)
    for path, s in last.items():
        if len(path) == 1 and path[0] in set(own) | set(file_params) and any(
                isinstance(e, ast.Name) and e.name == path[0] for e in ast.iter_exprs(s.value)):
            diags.error("M0221", f"the value of `--param {s.name}` names `{s.name}` itself",
                        s.span, "refers to itself",
                        help=f"write the new value itself (the file's is replaced, not "
                             f"reachable), e.g. `--param {s.name}=25mm`")
            continue
        if len(path) == 1 and path[0] in own:
            param = body[own[path[0]]]
            assert isinstance(param, ast.Param)
            if _same_kind(param, s, resolver):
                body[own[path[0]]] = dataclasses.replace(param, value=s.value)
        elif len(path) == 1 and path[0] in file_params:
            i = file_params[path[0]]
            if _same_kind(new_file_params[i], s, resolver):
                new_file_params[i] = dataclasses.replace(new_file_params[i], value=s.value)
        elif len(path) == 2 and path[0] in uses:
            use = body[uses[path[0]]]
            assert isinstance(use, ast.UseDecl)
            part = _part_params(unit, use)
            if part is not None and path[1] not in part:
                _unknown(diags, s, f"the part `{use.part.name}` (used as `{path[0]}`)", part,
                         path[1])
                continue
            arg = ast.UseArg(ast.Ident(path[1], s.name_span), s.value, s.span)
            args = tuple(a for a in use.args if a.name.name != path[1]) + (arg,)
            body[uses[path[0]]] = dataclasses.replace(use, args=args)
        elif len(path) == 2:
            _unknown(diags, s, f"`{name}`", list(uses), path[0], what="use")
        else:
            _unknown(diags, s, f"`{name}`", list(own) + [n for n in file_params
                                                         if n not in own], path[0])
    new_mech = dataclasses.replace(mech, body=tuple(body))
    old_params = unit.module.params
    unit.module = dataclasses.replace(
        unit.module, params=tuple(new_file_params),
        mechanisms=tuple(new_mech if m is mech else m for m in unit.module.mechanisms))
    unit.mechanisms[name] = new_mech
    d = unit.scope.names.get(name)
    if d is not None and d.node is mech:
        d.node = new_mech
    if any(p is not q for p, q in zip(new_file_params, old_params)):
        for old, p in zip(old_params, new_file_params):
            d = unit.scope.names.get(p.name.name)
            if d is not None and d.node is old:
                d.node = p
        for key in [k for k in resolver.memo if isinstance(k, tuple) and k
                    and k[0] is unit.scope]:
            del resolver.memo[key]
        before = diags.error_count
        resolver.check_file_params(unit)
        if diags.error_count > before:
            unit.failed = True
    return name


def _kind(expr: ast.Expr, resolver: Resolver) -> Value | None:
    """The value of ``expr`` when it names nothing (a number with its unit, arithmetic,
    functions), else None; nothing is reported."""
    def no_names(name: str, span: Span) -> Value:
        raise EvalFail()

    try:
        return Evaluator("mm", no_names, Diagnostics(), resolver.sources).eval(expr)
    except (EvalFail, RecursionError):
        return None


def _same_kind(param: ast.Param, s: Setting, resolver: Resolver) -> bool:
    """Whether the value set is the same kind of quantity as the file's (when both are
    constants that name nothing, and neither is a plain number, which takes the unit of where
    it is used); M0403 when not. A param with a range is checked against the first of its
    value and its ends that has a unit (the error is the command line's, not the range's)."""
    new = _kind(s.value, resolver)
    refs = [param.value] + ([param.low, param.high] if param.low is not None else [])
    kinds = [(k, r) for r in refs if r is not None and (k := _kind(r, resolver)) is not None]
    old, ref = next(((k, r) for k, r in kinds if isinstance(k, Vec) or k.dim != NONE),
                    kinds[0] if kinds else (None, param.value))
    if old is None or new is None:
        return True
    if isinstance(old, Vec) != isinstance(new, Vec):
        was, given = ("a vector", "a number") if isinstance(old, Vec) else ("a number",
                                                                           "a vector")
        code = "M0408"
    elif old.dim == new.dim or (old.dim in (NONE, LENGTH) and new.dim in (NONE, LENGTH)):
        return True  # (a plain number is a length in the mechanism's unit, as in the file)
    elif new.dim == NONE:
        was = old.dim.describe()
        resolver.diags.error("M0402", f"`--param {s.name}` needs a unit: `{s.name}` is {was}",
                             s.value.span, "a plain number",
                             secondary=[Label(ref.span, f"{was} in the file")],
                             help=f"write `{s.name}` with its unit, as the file does")
        return False
    else:
        was, given, code = old.dim.describe(), new.dim.describe(), "M0403"
    resolver.diags.error(code, f"`--param {s.name}` gives {given}, but `{s.name}` is {was}",
                         s.value.span, given,
                         secondary=[Label(ref.span, f"{was} in the file")],
                         help=f"give `{s.name}` {was}, with its unit")
    return False


def _part_params(unit: FileUnit, use: ast.UseDecl) -> list[str] | None:
    """The params a part declares (None when the part is not a mechanism of this file or
    its imports: the use's own diagnostic says so)."""
    d = unit.scope.find(use.part.name)
    if d is None or d.kind != "mechanism" or not isinstance(d.node, ast.Mechanism):
        return None
    return [st.name.name for st in d.node.body if isinstance(st, ast.Param)]


def _unknown(diags: Diagnostics, s: Setting, where: str, known: Sequence[str], name: str,
             what: str = "param") -> None:
    guess = closest(name, known)
    listed = ", ".join(f"`{k}`" for k in known)
    notes = (f"the {what}s of {where}: {listed}",) if known else ()
    if guess is not None:
        help = f"did you mean `{guess}`?"
    elif known:
        help = f"set one of the {what}s listed"
    elif what == "use":
        help = f"{where} uses no part; set one of its own params with `--param NAME=VALUE`"
    else:
        help = f"{where} has no params: declare `param {name} = ...` in it to set it from " \
               "the command line"
    diags.error("M0220", f"{where} has no {what} `{name}`", s.name_span, f"no such {what}",
                notes=notes, help=help)
