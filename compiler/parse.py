"""Parse `.mech` text into an AST, turning every syntax problem into a :class:`Diagnostic`.

The grammar lives in ``grammar/mech.lark``. This module owns ``parse_source``: the loop that
parses one file through the parser and post-lexer of :mod:`.lexer`, reports each Lark exception
through :mod:`.syntax_errors` and recovers (the line of an error is blanked, up to
``MAX_SYNTAX_ERRORS``) to find further errors, guards how deep and long an expression may be
(``M0005``), and hands a tree that parsed to :mod:`.tree_to_ast`; ``read_tokens`` gives the
tokens as the parser typed them (for highlighting). Reading files is
:mod:`.reading`'s, and the word lists (``KEYWORDS``, ``UNIT_NAMES``) are :mod:`.lexer`'s.
"""

from __future__ import annotations

from . import ast
from .diagnostics import Diagnostic, Diagnostics
from .lexer import (
    MAX_NESTING,
    NestingTooDeep,
    Token,
    Tree,
    UnexpectedInput,
    UnexpectedToken,
    parser,
    token_span,
)
from .source import SourceFile, Span
from .syntax_errors import report_syntax_error
from .tree_to_ast import ToAst, meta_span

__all__ = ["MAX_CHAIN", "MAX_SYNTAX_ERRORS", "parse_source", "read_tokens"]

#: The most operands one sum or product may chain (M0005); evaluation recurses along chains.
MAX_CHAIN = 2000
#: How many syntax errors one file reports before giving up.
MAX_SYNTAX_ERRORS = 20


def parse_source(sf: SourceFile, diags: Diagnostics,
                 tokens: list[Token] | None = None) -> ast.Module | None:
    """Parse one file. Returns None when the file has syntax errors (all are reported).

    When the file parses and ``tokens`` is given, the tokens the parser read are appended to it,
    typed as the parser took them (a soft keyword standing as a name is a ``NAME``)."""
    lark, post = parser()
    text = sf.text
    if not _has_content(text):
        what = "file is empty" if not text.strip() else "file holds only comments"
        diags.add(Diagnostic("M0002", what, Span(sf.id, 0, 0),
                             help="a `.mech` file holds at least one `mechanism NAME { ... }`",
                             snippet=False))
        return None
    errors = 0
    seen_positions: set[int] = set()
    while True:
        try:
            post.text = text
            tree = lark.parse(text)
        except NestingTooDeep as exc:
            tok = exc.token
            diags.error("M0005", f"brackets are nested more than {MAX_NESTING} deep",
                        token_span(sf.id, tok), "too deep here",
                        help="split the expression into several `param`s")
            return None
        except UnexpectedInput as exc:
            errors += 1
            pos = report_syntax_error(exc, sf, text, post, diags)
            if pos is None or pos in seen_positions or errors >= MAX_SYNTAX_ERRORS:
                return None
            seen_positions.add(pos)
            blanked = _blank_line(text, pos)
            if blanked is None:
                return None
            text = blanked
            continue
        if errors:
            return None
        deep = _too_deep(tree)
        if deep is not None:
            if deep.data == "chain" and len(deep.children) > 2 * MAX_CHAIN:
                what = f"chains more than {MAX_CHAIN} terms"
            else:
                what = f"is nested more than {MAX_NESTING} levels deep"
            diags.error("M0005", f"expression {what}", meta_span(sf.id, deep.meta), "too deep here",
                        help="split the expression into several `param`s")
            return None
        if tokens is not None:
            tokens.extend(post.tokens)
        return ToAst(sf.id, post.tokens).transform(tree)


def read_tokens(text: str) -> tuple[list[Token], bool]:
    """The tokens of ``text`` as the parser reads them, each soft keyword typed by its place (a
    ``NAME`` where it stands as a name), and whether the whole text parsed; when it did not, the
    tokens end at the error. Reports nothing (a highlighter's view of a file)."""
    lark, post = parser()
    post.text = text
    try:
        lark.parse(text)
    except UnexpectedToken:  # the last token is the one the parser refused
        return list(post.tokens[:-1]), False
    except (UnexpectedInput, NestingTooDeep):
        return list(post.tokens), False
    return list(post.tokens), True


def _has_content(text: str) -> bool:
    for line in text.splitlines():
        stripped = line.strip()
        if stripped and not stripped.startswith("#"):
            return True
    return False


def _blank_line(text: str, pos: int) -> str | None:
    """Replace the line holding ``pos`` by spaces (to look for further errors), if that is safe."""
    start = text.rfind("\n", 0, pos) + 1
    end = text.find("\n", pos)
    if end < 0:
        end = len(text)
    line = text[start:end]
    if "{" in line or "}" in line or not line.strip():
        return None
    return text[:start] + " " * len(line) + text[end:]


def _too_deep(tree: Tree) -> Tree | None:
    """The first subtree nested deeper than MAX_NESTING, or a chain longer than MAX_CHAIN,
    found without recursion; None when the tree is fine."""
    stack = [(tree, 0)]
    limit = MAX_NESTING + 8  # statements and blocks add a few levels of their own
    while stack:
        node, depth = stack.pop()
        if depth > limit or (node.data == "chain" and len(node.children) > 2 * MAX_CHAIN):
            return node
        for child in node.children:
            if isinstance(child, Tree):
                stack.append((child, depth + 1))
    return None


