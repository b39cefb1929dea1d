"""Names and scopes: :class:`Def` (a named declaration), :class:`Scope` (a table of names with
its parent) and :class:`Names`, which defines names in a scope and reports what goes wrong with
them: a name defined twice, a reserved word (one that begins a statement) or a predefined
value (`t`, `pi`, `initial`) used as a name, an unknown name (with "did you
mean" and the hint that a failed import may have defined it) and a name of the wrong kind. It
owns the words each kind of declaration is called by in messages. It does not evaluate anything
(``definitions.py``) nor load files (``imports.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from . import ast
from .diagnostics import Diagnostics, Label
from .functions import ARITY, BUILTIN_NAMES, SIGNATURES
from .lexer import RESERVED, UNIT_NAMES
from .source import Span
from .suggest import closest
from .values import EvalFail, Value

__all__ = ["DECL_KINDS", "KIND_WORDS", "NAMED_STMTS", "POINT_KINDS", "PREDEFINED", "VALUE_KINDS",
           "Def", "Given", "Names", "Scope", "with_article"]

#: the predefined values, which cannot be declared (function names can: `param max = 5`, then
#: `max(max, 2)` calls the function with the param)
#: (every built-in name that is not a function: what each one is)
PREDEFINED = {name: {"pi": "the number pi", "t": "the time of a drive schedule",
                     "initial": "a drive's value in the sketch"}.get(name, "built in")
              for name in sorted(BUILTIN_NAMES - set(ARITY))}

#: a value a `use` gives a part's param or point: (the value, where it is written, the unit of
#: the mechanism that gives it)
Given = tuple[Value, Span, str]

#: the kinds of point (`ground`, `joint`, `point`), which are also the kinds of their names
POINT_KINDS = ("ground", "joint", "point")
#: the kind of name each declaration defines (a point's is its own `kind`)
DECL_KINDS = {ast.Param: "param", ast.LinkDecl: "link", ast.WheelDecl: "wheel",
              ast.SlotDecl: "slot", ast.PrismaticDecl: "prismatic", ast.DriveDecl: "drive",
              ast.UseDecl: "use", ast.MeasureDecl: "measure"}
#: the statements that declare a name
NAMED_STMTS = (ast.Param, ast.PointDecl, ast.LinkDecl, ast.WheelDecl, ast.SlotDecl,
               ast.PrismaticDecl, ast.DriveDecl, ast.UseDecl, ast.MeasureDecl)
#: the kinds of name that have a value in expressions
VALUE_KINDS = ("param",) + POINT_KINDS
#: each kind of name as messages call it
KIND_WORDS = {"param": "param", "ground": "ground point", "joint": "joint",
              "point": "tracer point", "link": "link", "wheel": "wheel", "slot": "slot",
              "prismatic": "prismatic joint", "drive": "drive", "mechanism": "mechanism",
              "use": "part", "measure": "measure"}

_WRONG_KIND_HELP = {
    "point": "bodies are made of points: name a `ground`, `joint` or `point` here",
    "body": "name a `link`, a `wheel` or `ground` here",
    "wheel": "`mesh` and `belt` join two wheels declared with `wheel`",
    "slot": "`drive ... linear on` names a `slot` or a `prismatic`",
}


def with_article(word: str) -> str:
    """``word`` with its indefinite article: `a joint`, `an angle`."""
    return ("an " if word[0] in "aeiou" else "a ") + word


@dataclass(eq=False)
class Def:
    """A named declaration and the scope its expression is evaluated in."""

    kind: str
    ident: ast.Ident
    node: Any
    scope: Scope


class Scope:
    """A table of names; ``mechanism`` is set for a mechanism's scope (its parent is the
    file's)."""

    def __init__(self, label: str, parent: Scope | None = None, mechanism: str | None = None):
        self.label = label
        self.parent = parent
        self.mechanism = mechanism
        self.names: dict[str, Def] = {}
        #: values given from outside (a `use` of this mechanism): name -> (value, span, unit)
        self.overrides: dict[str, Given] = {}
        #: uses whose part failed: names under them are not reported again
        self.failed_uses: set[str] = set()
        #: the scope of a mechanism resolved as a part of another (designs do not reach in)
        self.part = False
        #: a part's names in the mechanism being resolved (`front.`, `leg.knee.`): a design's
        #: value for `front.a` is meant for the param `a` of the scope whose prefix is `front.`
        self.prefix = ""

    def failed(self, name: str) -> bool:
        head = name.split(".", 1)[0]
        s: Scope | None = self
        while s is not None:
            if head in s.failed_uses:
                return True
            s = s.parent
        return False

    def find(self, name: str) -> Def | None:
        s: Scope | None = self
        while s is not None:
            if name in s.names:
                return s.names[name]
            s = s.parent
        return None

    def visible(self, kinds: tuple[str, ...] | None = None) -> list[str]:
        out: list[str] = []
        s: Scope | None = self
        while s is not None:
            out += [n for n, d in s.names.items() if kinds is None or d.kind in kinds]
            s = s.parent
        return out


class Names:
    """Defines names in scopes and reports the problems with names, into ``diags`` (which the
    resolver swaps for a list of its own while it resolves a part or a design)."""

    def __init__(self, diags: Diagnostics):
        self.diags = diags
        # id of a file scope -> the paths it failed to import
        self.failed_imports: dict[int, list[str]] = {}

    def define(self, into: Scope, kind: str, ident: ast.Ident, node: Any, *,
                scope: Scope | None = None, via: ast.Import | None = None) -> Def:
        """Add a name to ``into``; ``scope`` is where its value is evaluated (default: into)."""
        name = ident.name
        if via is None:
            self._check_reserved(ident, kind)
        d = Def(kind, ident, node, scope or into)
        old = into.names.get(name)
        if old is not None and old.node is node:
            return old  # the same definition reached twice (a file imported by two routes)
        if old is not None:
            here = via.span if via is not None else ident.span
            first = old.ident.span
            if via is not None:
                msg = f"`{via.path}` brings in `{name}`, which is already defined"
            else:
                msg = f"`{name}` is defined twice"
            self.diags.error("M0202", msg, here,
                             f"{with_article(KIND_WORDS[kind])} named `{name}` again",
                             secondary=[Label(first, "first defined here")],
                             help="give one of them another name")
            return old
        into.names[name] = d
        return d

    def _check_reserved(self, ident: ast.Ident, kind: str) -> None:
        name = ident.name
        what = with_article(KIND_WORDS[kind])
        if name in RESERVED:
            self.diags.error("M0203", f"`{name}` begins a statement, so it is reserved and "
                                      f"cannot name {what}",
                             ident.span, "a reserved word",
                             notes=["only the words that begin a statement are reserved; every "
                                    "other word of the language (`left`, `open`, `length` ...) "
                                    "may be a name"],
                             help=f"rename it, e.g. `{name}_1` or a more specific name")
        elif name in PREDEFINED:
            self.diags.error("M0203", f"`{name}` is a predefined value ({PREDEFINED[name]}) "
                                      f"and cannot name {what}",
                             ident.span, "a predefined value",
                             help=f"rename it, e.g. `{name}_1`; `t`, `pi` and `initial` are "
                                  "predefined")

    def unknown(self, scope: Scope, ident: ast.Ident | ast.Name, what: str,
                 kinds: tuple[str, ...] | None, mech: str | None) -> EvalFail:
        name = ident.name
        if "." in name and scope.failed(name):
            return EvalFail()  # the part it belongs to failed, and that was reported
        pool = scope.visible(kinds)
        if kinds is None or "param" in kinds:
            pool.append("pi")
        guess = closest(name, pool)
        helptext = f"did you mean `{guess}`?" if guess else None
        notes: list[str] = []
        if name in UNIT_NAMES:
            helptext = helptext or ("a unit goes right after its number, as in `20 mm`; "
                                    "compound units have no spaces: `360 deg/s`")
        where = f"mechanism `{mech}`" if mech else scope.label
        failed = self._failed_imports(scope)
        if failed and not guess:
            self.diags.error("M0201", f"unknown {what} `{name}`", ident.span,
                             f"not defined in {where}",
                             notes=[f"`{failed[0]}` could not be imported, and `{name}` may come "
                                    "from it"], help="fix the import first (see above)")
            return EvalFail()
        if name in RESERVED and not guess:
            thing = "a name" if what == "name" else f"the name of {with_article(what)}"
            self.diags.error("M0203", f"`{name}` begins a statement, so it is reserved and is "
                                      f"not {thing}",
                             ident.span, "a reserved word",
                             help="the words that begin a statement cannot be names; name "
                                  "things like `A`, `O2` or `crank`")
            return EvalFail()
        if name in ARITY and name not in ("circle", "line") and not guess and what == "name":
            helptext = f"`{name}` is a function: call it, as in {SIGNATURES.get(name, name)}"
        elif name in ("intersect", "circle", "line") and not guess and what == "name":
            helptext = (f"`{name}` is a word of the construction "
                        "`intersect(circle(A, 30), circle(B, 40), left)`; as a name it must be "
                        "declared")
        if helptext is None and "." in name:
            head = name.rsplit(".", 1)[0]
            inside = sorted(n for n in pool if n.startswith(head + ".")
                            and "." not in n[len(head) + 1:])
            helptext = (f"`{head}` brings in " + ", ".join(f"`{n}`" for n in inside[:8]) +
                        (", ..." if len(inside) > 8 else "")) if inside else \
                f"`{head}` is not a part used here: write `use {head} = PART(...)` first"
        if helptext is None:
            if kinds is not None and set(kinds) <= set(POINT_KINDS):
                helptext = f"declare it, e.g. `joint {name} = (0, 0)`"
            elif what == "name":
                helptext = f"declare it, e.g. `param {name} = 10`"
            else:
                helptext = f"declare {with_article(what)} named `{name}`, or check the spelling"
        self.diags.error("M0201", f"unknown {what} `{name}`", ident.span,
                         f"not defined in {where}", notes=notes, help=helptext)
        return EvalFail()

    def _failed_imports(self, scope: Scope) -> list[str]:
        while scope.parent is not None:
            scope = scope.parent
        return self.failed_imports.get(id(scope), [])

    def wrong_kind(self, d: Def, ident: ast.Ident | ast.Name, what: str) -> EvalFail:
        self.diags.error("M0204", f"`{ident.name}` is {with_article(KIND_WORDS[d.kind])}, not "
                                  f"{with_article(what)}", ident.span,
                         f"expected {with_article(what)}",
                         secondary=[Label(d.ident.span, f"`{d.ident.name}` is defined here")],
                         help=_WRONG_KIND_HELP.get(what, f"name {with_article(what)} here"))
        return EvalFail()
