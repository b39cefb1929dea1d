"""The two numeric block solvers as a pytest fixture: tests of solve_block's behaviour import
``block_solver`` (autouse, parametrised) and run once with the numpy reference
(``runtime/blocks.py``) and once with the compiled solver (``runtime/newton.py``)."""

from __future__ import annotations

import pytest

from mechc.runtime import blocks, execute, newton

SOLVERS = {"numpy": blocks.solve_block, "compiled": newton.solve_block_compiled}


@pytest.fixture(autouse=True, params=sorted(SOLVERS))
def block_solver(request, monkeypatch):
    """Every numeric block of the test solved by one solver (execute's dispatch patched)."""
    monkeypatch.setattr(execute, "solve_block", SOLVERS[request.param])
    return request.param
