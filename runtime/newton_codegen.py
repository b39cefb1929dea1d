"""Per-topology numeric block residuals: straight-line source, compiled to a C function.

``newton.encode`` turns a numeric block into a table of equation rows over point unknowns;
``newton_table.residual`` reads that table row by row, generic over every block. This module
writes the same residual and its analytic Jacobian as **straight-line source** for one table
(:func:`residual_source`: every row's arithmetic in the order ``newton_table.residual`` does
it, so the two agree to the last bit; the values only the Jacobian needs computed only when it
is asked for; its entries written out as sums of their terms, the structural zeros as zeros),
as a numba ``cfunc`` of ``newton_kernel.RESIDUAL_SIG``, beside its LU and solve (n a literal)
and its sample step (``newton_sample.sample_module``: one sample's Newton and branch check,
calling them by name). The solver, ``newton_kernel.run_block`` (the sample loop, the
sub-steps, the writes), takes those C functions as arguments, first-class functions of fixed
types: numba compiles the solver once per machine, and a new topology costs only its
module.

The module is cached as ``runtime/compiled.py`` caches the closed-form kernels
(:func:`kernel`): named by the SHA-256 of its source with numba's and mechc's versions and
``NEWTON_CODEGEN_VERSION``, created in the cache folder by a hard link from a complete
temporary file and imported from there (``compiled.load_generated``, as the closed-form
kernels), with numba's cache (``cache=True``) beside it, so a topology is compiled once per
machine. The source holds row, point and constant indices only, never a dimension: every
sketch of a topology shares one module.

A block of more than ``MAX_GENERATED_ROWS`` rows keeps the table-driven residual
(``newton_table.residual``): the generated one grows with rows × unknowns (its Jacobian
is written out entry by entry), and so does numba's time to compile it.

numba is imported only by :func:`kernel` (through the generated module), never at import.
"""

from __future__ import annotations

import hashlib
import math
import threading
from typing import Any

#: a ``newton.Encoded`` (not imported: newton imports this module)
Encoded = Any

__all__ = ["MAX_GENERATED_ROWS", "NEWTON_CODEGEN_VERSION", "generate", "kernel",
           "residual_source"]

#: bump when the generated residual changes meaning (part of every module's cache key)
NEWTON_CODEGEN_VERSION = 3
#: the largest block (rows = unknowns) whose residual is generated; larger ones run the
#: table-driven kernel (docs/performance.md, "Numeric blocks (compiled)")
MAX_GENERATED_ROWS = 48



class _Writer:
    """The lines of one residual function: locals for the inputs read, the rows, and the
    Jacobian's terms per entry in the order the table-driven residual adds them."""

    def __init__(self, n: int, nrows: int):
        self.n, self.nrows = n, nrows
        self.head: list[str] = []
        self.body: list[str] = []
        self.jbody: list[str] = []
        self.jac: dict[tuple[int, int], list[str]] = {}
        self.seen: set[str] = set()
        self.tmp = 0

    def name(self, base: str) -> str:
        self.tmp += 1
        return f"{base}{self.tmp}"

    def let(self, base: str, expr: str) -> str:
        v = self.name(base)
        self.body.append(f"    {v} = {expr}")
        return v

    def jlet(self, base: str, expr: str) -> str:
        """A value only the Jacobian needs: computed only when J is asked for."""
        v = self.name(base)
        self.jbody.append(f"        {v} = {expr}")
        return v

    def load(self, var: str, array: str, index: int) -> str:
        if var not in self.seen:
            self.seen.add(var)
            self.head.append(f"    {var} = {array}[{index}]")
        return var

    def pt(self, r: int) -> tuple[str, str]:
        if r >= 0:
            return self.load(f"x{2 * r}", "x", 2 * r), self.load(f"x{2 * r + 1}", "x", 2 * r + 1)
        k = -r - 1
        return self.load(f"u{2 * k}", "u", 2 * k), self.load(f"u{2 * k + 1}", "u", 2 * k + 1)

    def add(self, row: int, r: int, gx: str, gy: str) -> None:
        """``newton_table._add``: the derivative of row by point r (nothing for an input)."""
        if r >= 0:
            for col, g in ((2 * r, gx), (2 * r + 1, gy)):
                if g != "0.0":
                    self.jac.setdefault((row, col), []).append(g)

    def theta(self, i: int, asrc, K: str) -> tuple[str, tuple | None]:
        """Source i's angle, and what its derivative needs (``newton_kernel._theta``)."""
        t = int(asrc[i, 0])
        if t == 0:
            return "0.0", None
        if t == 2:
            c = int(asrc[i, 1])
            return self.load(f"x{c}", "x", c), ("x", c)
        (ax, ay), (bx, by) = self.pt(int(asrc[i, 1])), self.pt(int(asrc[i, 2]))
        vx, vy = self.let("vx", f"{bx} - {ax}"), self.let("vy", f"{by} - {ay}")
        th = self.let("th", f"math.atan2({vy}, {vx}) - {K}[{int(asrc[i, 3])}]")
        return th, ("p", int(asrc[i, 1]), int(asrc[i, 2]), vx, vy)

    def dtheta(self, row: int, g: str, how: tuple | None) -> None:
        """``newton_table._dtheta``."""
        if how is None:
            return
        if how[0] == "x":
            self.jac.setdefault((row, how[1]), []).append(g)
            return
        _, r1, r2, vx, vy = how
        q = self.jlet("q", f"{vx} * {vx} + {vy} * {vy}")
        self.add(row, r2, f"-{g} * {vy} / {q}", f"{g} * {vx} / {q}")
        self.add(row, r1, f"{g} * {vy} / {q}", f"-{g} * {vx} / {q}")


def residual_source(enc: Encoded) -> str:
    """``newton_table.residual`` for the table of ``enc``, as straight-line source with the
    same signature (the table arguments ``eq`` and ``asrc`` are not read)."""
    n, nrows = int(enc.isth.size), int(enc.nrows)
    w = _Writer(n, nrows)
    for kind, r0, r1, r2, k0, k1, drv, row in (tuple(int(v) for v in e) for e in enc.eq):
        w.body.append(f"    # row {row}: kind {kind}")
        if kind in (0, 6):
            (ax, ay), (bx, by) = w.pt(r0), w.pt(r1)
            vx, vy = w.let("vx", f"{bx} - {ax}"), w.let("vy", f"{by} - {ay}")
            L = w.let("L", f"math.sqrt({vx} * {vx} + {vy} * {vy})")
            w.body.append(f"    F[{row}] = {L} - " + (f"K[{k0}]" if kind == 0 else f"phi[{drv}]"))
            gx, gy = w.jlet("g", f"{vx} / {L}"), w.jlet("g", f"{vy} / {L}")
            w.add(row, r1, gx, gy)
            w.add(row, r0, w.jlet("g", f"-{vx} / {L}"), w.jlet("g", f"-{vy} / {L}"))
        elif kind == 1:
            (ax, ay), (bx, by), (px, py) = w.pt(r0), w.pt(r1), w.pt(r2)
            lam, mu = w.let("lam", f"K[{k0}]"), w.let("mu", f"K[{k1}]")
            vx, vy = w.let("vx", f"{bx} - {ax}"), w.let("vy", f"{by} - {ay}")
            w.body.append(f"    F[{row}] = {ax} + {lam} * {vx} - {mu} * {vy} - {px}")
            w.body.append(f"    F[{row + 1}] = {ay} + {lam} * {vy} + {mu} * {vx} - {py}")
            one = w.jlet("c", f"1.0 - {lam}")
            nmu = w.jlet("c", f"-{mu}")
            w.add(row, r0, one, mu)
            w.add(row + 1, r0, nmu, one)
            w.add(row, r1, lam, nmu)
            w.add(row + 1, r1, mu, lam)
            w.add(row, r2, "-1.0", "0.0")
            w.add(row + 1, r2, "0.0", "-1.0")
        elif kind in (2, 5):
            if kind == 2:
                (cx, cy), (sx, sy) = w.pt(r0), w.pt(r1)
            else:
                (sx, sy), (cx, cy) = w.pt(r0), w.pt(r1)
            ex, ey = w.pt(r2)
            wx, wy = w.let("wx", f"{ex} - {sx}"), w.let("wy", f"{ey} - {sy}")
            dx, dy = w.let("dx", f"{cx} - {sx}"), w.let("dy", f"{cy} - {sy}")
            L = w.let("L", f"math.sqrt({wx} * {wx} + {wy} * {wy})")
            L3 = w.jlet("L", f"{L} ** 3")
            if kind == 2:
                c = w.let("c", f"{dx} * {wy} - {dy} * {wx}")
                w.body.append(f"    F[{row}] = {c} / {L}")
                rc = r0
                gcx, gcy = w.jlet("g", f"{wy} / {L}"), w.jlet("g", f"-{wx} / {L}")
                gex = w.jlet("g", f"-{dy} / {L} - {c} * {wx} / {L3}")
                gey = w.jlet("g", f"{dx} / {L} - {c} * {wy} / {L3}")
            else:
                c = w.let("c", f"{dx} * {wx} + {dy} * {wy}")
                w.body.append(f"    F[{row}] = {c} / {L} - phi[{drv}]")
                rc = r1
                gcx, gcy = w.jlet("g", f"{wx} / {L}"), w.jlet("g", f"{wy} / {L}")
                gex = w.jlet("g", f"{dx} / {L} - {c} * {wx} / {L3}")
                gey = w.jlet("g", f"{dy} / {L} - {c} * {wy} / {L3}")
            w.add(row, rc, gcx, gcy)
            w.add(row, r2, gex, gey)
            rs = r1 if kind == 2 else r0
            w.add(row, rs, w.jlet("g", f"-{gcx} - {gex}"), w.jlet("g", f"-{gcy} - {gey}"))
        elif kind in (3, 4):
            ta, how_a = w.theta(r0, enc.asrc, "K")
            tb, how_b = w.theta(r1, enc.asrc, "K")
            d = w.let("d", f"{ta} - {tb}")
            if kind == 4:
                d = w.let("d", f"{d} - (phi[{drv}] - K[{k0}])")
            d = w.let("d", f"{d} - TWO_PI * np.rint({d} / TWO_PI)")
            w.body.append(f"    F[{row}] = size * 2.0 * math.sin({d} / 2.0)")
            g = w.jlet("g", f"size * math.cos({d} / 2.0)")
            w.dtheta(row, g, how_a)
            w.dtheta(row, w.jlet("g", f"-{g}"), how_b)
        else:  # pragma: no cover - newton.encode writes no other kind
            raise ValueError(f"no residual for row kind {kind}")
    jac = ["    if want_j:", *w.jbody]
    for row in range(nrows):
        for col in range(n):
            terms = w.jac.get((row, col))
            jac.append(f"        J[{row * n + col}] = " + (" + ".join(terms) if terms else "0.0"))
    head = ["def residual_py(x, u, phi, eq, asrc, K, dims, size, F, J, want_j):",
            f'    """The residual F at x and, with want_j, its Jacobian J ({nrows} × {n}, '
            'row-major), of one block\'s table (newton_table.residual written out)."""']
    return "\n".join([*head, *w.head, *w.body, *jac]) + "\n"


def generate(enc: Encoded) -> str:
    """The module of ``enc``'s block: its residual, LU, solve (``newton_kernel``'s
    RESIDUAL_SIG, LU_SIG, SOLVE_SIG) and sample step (``newton_sample``'s SAMPLE_SIG) as C
    functions; the sample step calls the first three, and a two-sided solve, by name."""
    from .newton_sample import sample_module

    n = int(enc.isth.size)
    pkg = __package__
    head = ['"""mechc numeric block residual (generated by runtime/newton_codegen.py: do not '
            'edit)."""', "import math", "import numpy as np", "from numba import cfunc, njit",
            f"from {pkg}.newton_kernel import LU_SIG, RESIDUAL_SIG, SOLVE_SIG",
            f"from {pkg}.newton_sample import lu_f, lu_solve2_f, lu_solve_f",
            "_CACHE = globals().get('_MECHC_CACHE', True)",
            "_INLINE = njit(error_model='numpy', no_cpython_wrapper=True)",
            f"TWO_PI = {2 * math.pi!r}"]
    c = "cfunc({}, cache=_CACHE, error_model='numpy')({})"
    tail = [f"residual = {c.format('RESIDUAL_SIG', 'residual_py')}",
            "residual_j = _INLINE(residual_py)", "", "",
            "def lu_py(J, piv, out, n):",
            f"    out[0], out[1] = lu_f(J, piv, {n})  # this block's n: LLVM unrolls the loops",
            "", "",
            f"lu_n = {c.format('LU_SIG', 'lu_py')}", "lu_j = _INLINE(lu_py)", "", "",
            "def solve_py(LU, piv, b, out, n):", f"    lu_solve_f(LU, piv, b, out, {n})", "", "",
            f"solve_n = {c.format('SOLVE_SIG', 'solve_py')}", "solve_j = _INLINE(solve_py)",
            "", "", "@_INLINE", "def solve2_j(LU, piv, b, c, out, oc, n):",
            f"    lu_solve2_f(LU, piv, b, c, out, oc, {n})", "", ""]
    return ("\n".join(head) + "\n\n\n" + residual_source(enc) + "\n\n"
            + "\n".join(tail) + "\n" + sample_module(str(n)))


_memo: dict[str, tuple] = {}
_lock = threading.Lock()


def _name(source: str) -> str:
    from .compiled import _versions

    key = f"{_versions()}; newton codegen {NEWTON_CODEGEN_VERSION}\n{source}"
    return "mechc_block_" + hashlib.sha256(key.encode()).hexdigest()[:32]


def kernel(enc: Encoded) -> tuple:
    """(residual, LU, solve) of ``enc``'s generated module, numba ``cfunc``s (loaded from the
    cache folder, or compiled and cached there; compiled in memory when the folder cannot be
    written). ``newton_kernel.run_block`` takes the tuple as its first argument."""
    source = generate(enc)
    name = _name(source)
    with _lock:
        got = _memo.get(name)
        if got is None:
            got = _memo[name] = _load(name, source)
    return got


def _load(name: str, source: str) -> tuple:
    from .compiled import load_generated

    mod, _ = load_generated(name, source)
    return mod.residual, mod.lu_n, mod.solve_n, mod.sample_n
