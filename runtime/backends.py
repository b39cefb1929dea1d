"""Which backend runs a plan: the names (``BACKENDS``), the one asked for (``backend_name``:
the argument, else ``$MECHC_BACKEND``, else "auto"), and what "auto" takes for a run
(``choose_backend``: ``runtime/compiled.py`` says whether compiling or loading its kernels
pays). It imports numba only through ``compiled.pays``, and only for "auto"."""

from __future__ import annotations

import os

from ..compiler.steps import Plan

__all__ = ["BACKENDS", "backend_name", "choose_backend"]

BACKENDS = ("auto", "numpy", "compiled")


def backend_name(backend: str | None) -> str:
    """The backend asked for: ``backend``, else ``$MECHC_BACKEND``, else "auto" (ValueError
    for another name)."""
    name = backend if backend is not None else (os.environ.get("MECHC_BACKEND") or "auto")
    if name not in BACKENDS:
        where = "backend" if backend is not None else "MECHC_BACKEND"
        raise ValueError(f"{where} is {name!r}, not one of " + ", ".join(BACKENDS))
    return name


def choose_backend(plan: Plan, D: int, S: int, backend: str = "auto") -> str:
    """"numpy" or "compiled" for a run of D designs × S samples of ``plan`` (``"auto"``:
    ``compiled.pays``)."""
    if backend != "auto":
        return backend
    from . import compiled

    return "compiled" if compiled.pays(plan, D, S) else "numpy"
