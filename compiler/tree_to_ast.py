"""The Lark tree of a file that parsed, turned into the frozen nodes of :mod:`.ast`.

This module owns :class:`ToAst`, the Lark ``Transformer`` with one method per grammar rule, and
``meta_span`` (a rule's place in the file). It does no semantic check, since anything raised
inside a transformer loses its span: names are resolved and values checked later, by
:mod:`.resolve` and :mod:`.evaluate`.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from typing import Any

from . import ast
from .lexer import Meta, Token, Transformer, end_of, start_of, token_span, v_args
from .source import Span

__all__ = ["ToAst", "meta_span"]

_NUMBER_RE = re.compile(r"([0-9]+(?:\.[0-9]+)?(?:[eE][+-]?[0-9]+)?)[ \t]*(.*)")
_OPENING = frozenset({"_LPAR", "_LSQB"})
_CLOSING = frozenset({"_RPAR", "_RSQB"})


def _unmatched(tokens: Iterable[Token], counted: frozenset[str], nested: frozenset[str]) -> int:
    """How many of the ``counted`` brackets among ``tokens`` (read in the order given) have no
    partner among them: ``nested`` brackets open a pair that one of them closes."""
    depth = unmatched = 0
    for t in tokens:
        if t.type in nested:
            depth += 1
        elif t.type in counted:
            if depth:
                depth -= 1
            else:
                unmatched += 1
    return unmatched


def meta_span(file_id: int, meta: Meta) -> Span:
    """Where a rule's match stands in the file (offset 0 for an empty one)."""
    if getattr(meta, "empty", True):
        return Span(file_id, 0, 0)
    # propagate_positions sets the container offsets, which Lark's stubs do not declare
    return Span(file_id, meta.container_start_pos, meta.container_end_pos)  # type: ignore[attr-defined]


@v_args(meta=True)
class ToAst(Transformer):
    """Build AST nodes. No semantic checks happen here (they would lose their spans)."""

    def __init__(self, file_id: int, tokens: Sequence[Token] = ()):
        super().__init__(visit_tokens=False)
        self.fid = file_id
        #: every token of the file in order, brackets included (the post-lexer's list): the
        #: brackets around a chain's operands are in no node's meta
        self.tokens = tokens
        self._starts: dict[int, int] | None = None
        self._ends: dict[int, int] = {}

    def _span(self, meta: Meta) -> Span:
        return meta_span(self.fid, meta)

    def _tok(self, tok: Token) -> Span:
        return token_span(self.fid, tok)

    def _ident(self, tok: Token | ast.Ident) -> ast.Ident:
        if isinstance(tok, ast.Ident):  # a `ref`, already built
            return tok
        return ast.Ident(str(tok), self._tok(tok))

    # file level
    def start(self, meta, items):
        imports = tuple(i for i in items if isinstance(i, ast.Import))
        params = tuple(i for i in items if isinstance(i, ast.Param))
        mechs = tuple(i for i in items if isinstance(i, ast.Mechanism))
        return ast.Module(imports, params, mechs, self._span(meta))

    def import_stmt(self, meta, ch):
        (tok,) = ch
        return ast.Import(str(tok)[1:-1], self._tok(tok), self._span(meta))

    def param_stmt(self, meta, ch):
        name, value, rng = ch
        low, high = rng if rng is not None else (None, None)
        return ast.Param(self._ident(name), value, low, high, self._span(meta))

    def param_range(self, meta, ch):
        return tuple(ch)

    def mechanism(self, meta, ch):
        name, *body = ch
        return ast.Mechanism(self._ident(name), tuple(body), self._span(meta))

    # statements
    def units_stmt(self, meta, ch):
        return ast.Units(self._ident(ch[0]), self._span(meta))

    def point_kind(self, meta, ch):
        return str(ch[0])

    def point_stmt(self, meta, ch):
        kind, name, value = ch
        return ast.PointDecl(kind, self._ident(name), value, self._span(meta))

    def name_list(self, meta, ch):
        return (tuple(self._ident(t) for t in ch if t is not None), self._span(meta))

    def link_stmt(self, meta, ch):
        name, (points, list_span) = ch
        return ast.LinkDecl(self._ident(name), points, list_span, self._span(meta))

    def body_ref(self, meta, ch):
        return self._ident(ch[0])

    def use_arg(self, meta, ch):
        name, value = ch
        return ast.UseArg(self._ident(name), value, self._span(meta))

    def use_at(self, meta, ch):
        return ("at", ch[0], self._span(meta))

    def use_rotate(self, meta, ch):
        return ("rotate", ch[0], self._span(meta))

    def use_mirror(self, meta, ch):
        return ("mirror", True, self._span(meta))

    def use_stmt(self, meta: Meta, ch: list[Any]) -> ast.UseDecl:
        name, part, *rest = ch
        args = tuple(a for a in rest if isinstance(a, ast.UseArg))
        # each placement option once: word -> (its value, where it was written)
        opts: dict[str, tuple[Any, Span]] = {}
        repeated: list[tuple[str, Span, Span]] = []
        for o in rest:
            if isinstance(o, tuple):
                if o[0] in opts:
                    repeated.append((o[0], o[2], opts[o[0]][1]))
                else:
                    opts[o[0]] = (o[1], o[2])
        return ast.UseDecl(self._ident(name), self._ident(part), args,
                           opts.get("at", (None,))[0], opts.get("rotate", (None,))[0],
                           "mirror" in opts, self._span(meta), tuple(repeated))

    def wheel_radius(self, meta, ch):
        return ("radius", ch[0], None, None)

    def wheel_teeth(self, meta, ch):
        return ("teeth", None, ch[0], ch[1])

    def wheel_on(self, meta, ch):
        return ("on", ch[0])

    def wheel_carries(self, meta, ch):
        return ("carries", ch[0][0])

    def wheel_stmt(self, meta, ch):
        name, center, size, *options = ch
        _, radius, teeth, module = size
        on = tuple(o[1] for o in options if o[0] == "on")
        carries = tuple(o[1] for o in options if o[0] == "carries")
        return ast.WheelDecl(self._ident(name), self._ident(center), radius, teeth, module, on,
                             carries, self._span(meta))

    def slot_stmt(self, meta, ch):
        name, body, start, end, carried = ch
        return ast.SlotDecl(self._ident(name), body, self._ident(start), self._ident(end),
                            self._ident(carried), self._span(meta))

    def prismatic_stmt(self, meta, ch):
        name, guide, start, end, block, at = ch
        return ast.PrismaticDecl(self._ident(name), guide, self._ident(start), self._ident(end),
                                 block, self._ident(at), self._span(meta))

    def mesh_kind(self, meta, ch):
        return self._ident(ch[0])

    belt_kind = mesh_kind

    def mesh_stmt(self, meta, ch):
        a, b, kind = ch
        return ast.PairDecl("mesh", self._ident(a), self._ident(b), kind, self._span(meta))

    def belt_stmt(self, meta, ch):
        a, b, kind = ch
        return ast.PairDecl("belt", self._ident(a), self._ident(b), kind, self._span(meta))

    def rotary(self, meta, ch):
        at, ref, to = ch
        return ast.RotaryForm(self._ident(at), ref, self._ident(to), self._span(meta))

    def linear_on(self, meta, ch):
        return ast.LinearOnForm(self._ident(ch[0]), self._span(meta))

    def linear_between(self, meta, ch):
        return ast.LinearBetweenForm(self._ident(ch[0]), self._ident(ch[1]), self._span(meta))

    def schedule_block(self, meta, ch):
        return ch[0]

    def speed(self, meta, ch):
        return ast.Schedule("speed", ch[0], self._span(meta))

    def angle_law(self, meta, ch):
        return ast.Schedule("angle", ch[0], self._span(meta))

    def offset_law(self, meta, ch):
        return ast.Schedule("offset", ch[0], self._span(meta))

    def length_law(self, meta, ch):
        return ast.Schedule("length", ch[0], self._span(meta))

    def drive_stmt(self, meta, ch):
        name, form, schedule = ch
        return ast.DriveDecl(self._ident(name), form, schedule, self._span(meta))

    def trace_stmt(self, meta, ch):
        return ast.TraceDecl(tuple(self._ident(t) for t in ch), self._span(meta))

    def measure_stmt(self, meta, ch):
        name, value = ch
        return ast.MeasureDecl(self._ident(name), value, self._span(meta))

    def sim_duration(self, meta, ch):
        return ast.SimItem("duration", ch[0], self._span(meta))

    def sim_steps(self, meta, ch):
        return ast.SimItem("steps", ch[0], self._span(meta))

    def simulate_stmt(self, meta, ch):
        return ast.SimulateDecl(tuple(ch), self._span(meta))

    # expressions
    def number(self, meta, ch):
        (tok,) = ch
        m = _NUMBER_RE.fullmatch(str(tok))
        assert m is not None, tok
        return ast.Number(float(m.group(1)), m.group(2) or None, str(tok), self._tok(tok))

    def name(self, meta, ch):
        (tok,) = ch
        return ast.Name(str(tok), self._tok(tok))

    def attr(self, meta, ch):
        base, name = ch
        return ast.Attr(base, self._ident(name), self._span(meta))

    def unary(self, meta, ch):
        op, operand = ch
        return ast.Unary(str(op), operand, self._span(meta))

    def binary(self, meta, ch):
        left, op, right = ch
        return ast.Binary(str(op), left, right, self._tok(op), self._span(meta))

    def chain(self, meta, ch):
        # a b c ... with operators between: left-associative, built without recursion; each
        # partial sum or product spans its operands as written, brackets included
        extents = self._operand_extents(ch)
        start = extents[0][0]
        out = ch[0]
        for k, (op, right) in enumerate(zip(ch[1::2], ch[2::2]), start=1):
            span = Span(self.fid, start, extents[k][1])
            out = ast.Binary(str(op), out, right, self._tok(op), span)
        return out

    def _operand_extents(self, ch: list[Any]) -> list[tuple[int, int]]:
        """Where each operand of a chain stands as written, with the brackets around it (an
        operand's node leaves out the brackets around a name or a number, and an inner
        chain's its own): the tokens between its operators. Without the tokens, the nodes'
        own spans."""
        operands, ops = ch[0::2], ch[1::2]
        spans = [(o.span.start, o.span.end) for o in operands]
        if not self.tokens or not ops:
            return spans
        if self._starts is None:
            self._starts = {start_of(t): i for i, t in enumerate(self.tokens)}
            self._ends = {end_of(t): i for i, t in enumerate(self.tokens)}
        tokens = self.tokens
        try:
            at = [self._starts[start_of(op)] for op in ops]
            first = self._starts[spans[0][0]]
            last = self._ends[spans[-1][1]]
        except KeyError:  # (every span starts and ends at a token: not expected)
            return spans
        # the first operand's opening brackets are those its own tokens leave unclosed, and the
        # last one's closing brackets those its tokens leave open
        first -= _unmatched(tokens[first:at[0]], _CLOSING, _OPENING)
        last += _unmatched(reversed(tokens[at[-1] + 1:last + 1]), _OPENING, _CLOSING)
        bounds = [first, *(i + 1 for i in at)], [*(i - 1 for i in at), last]
        return [(start_of(tokens[a]), end_of(tokens[b])) for a, b in zip(*bounds)]

    def vector(self, meta, ch):
        return ast.Vector(ch[0], ch[1], self._span(meta))

    def args(self, meta, ch):
        return tuple(ch)

    def list(self, meta, ch):
        (items,) = ch
        return ast.ListExpr(items or (), self._span(meta))

    def call(self, meta, ch):
        func, args = ch
        return ast.Call(self._ident(func), args or (), self._span(meta))

    def pick_left(self, meta, ch):
        return ast.Pick("left", None, self._span(meta))

    def pick_right(self, meta, ch):
        return ast.Pick("right", None, self._span(meta))

    def pick_near(self, meta, ch):
        return ast.Pick("near", ch[0], self._span(meta))

    def intersect(self, meta, ch):
        first, second, pick = ch
        return ast.Intersect(first, second, pick, self._span(meta))
