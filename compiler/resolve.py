"""Resolve parsed files into semantic :class:`~.model.Model` s: :class:`Resolver` is the entry
point. It loads files with their imports (``imports.py``), keeps the names (``names.py``) and
values (``definitions.py``) of every scope, and resolves a mechanism of a loaded file into a Model
(``mechanism.py``). The checks that need the finished model, but no rigidity analysis, are in
``checks.py``.
"""

from __future__ import annotations

from . import ast
from .imports import FileUnit, Loader
from .mechanism import MechanismResolver
from .model import Model

__all__ = ["Resolver"]


class Resolver(Loader):
    """Loads files (with their imports) and resolves their mechanisms into Models."""

    def mechanism(self, unit: FileUnit, mech: ast.Mechanism) -> Model | None:
        """Resolve one mechanism of a loaded file; None if it has errors (all reported)."""
        return MechanismResolver(self, unit, mech).run()
