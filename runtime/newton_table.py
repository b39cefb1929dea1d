"""The table-driven residual of the compiled block solver, and its C functions.

``newton_kernel.run_block`` calls a block's residual, LU, solve and sample step through C
function pointers. For a block without a generated module (``newton_codegen``: more than
``MAX_GENERATED_ROWS`` rows, or ``newton.GENERATE`` off) they are the ones here
(:func:`table_functions`): :func:`residual` reads the block's equation table (encoded once per
step by ``newton.encode``) row by row, and the LU and solve take n at run time. They are
compiled once per machine (``cache=True``). Imported, as numba, only by the compiled solver.

Unknowns are point coordinates (``x[2r], x[2r+1]`` for variable point r) and, for a body of one
point whose orientation enters, its angle; inputs are the block's known points (``u``, relative
to the block's sketched center) and its drives' values (``phi``). A point reference r is a
variable point when r ≥ 0 and the input point −r−1 otherwise. Equation rows (``eq``):

====== ======================================= ==========================================
kind   operands                                residual
====== ======================================= ==========================================
0 DIST a, b, K[k0]                             |b − a| − d
1 FRAME a, b, p, K[k0] = λ, K[k1] = μ (2 rows) a + λ(b − a) + μ·perp(b − a) − p
2 LINE c, s, e                                 (c − s) × (e − s) / |e − s|
3 ANGLE angle sources i, j                     size · 2 sin(wrap(θi − θj) / 2)
4 ROT  i, j, drive, K[k0] = initial            size · 2 sin(wrap(θi − θj − φ + initial) / 2)
5 ALONG s, c, e, drive                         (c − s)·(e − s) / |e − s| − φ
6 LEN  p, q, drive                             |q − p| − φ
====== ======================================= ==========================================

An angle source (``asrc``) is 0: ground (0), 1: the direction from point r1 to r2 less K[k]
(a body's sketched direction), 2: the unknown x[r1].
"""

from __future__ import annotations

import math

import numpy as np
from numba import carray, cfunc

from .newton_kernel import (
    LU_SIG,
    RESIDUAL_SIG,
    SOLVE_SIG,
    TWO_PI,
    _inline,
    _pt,
    _theta,
    lu,
    lu_solve,
)
from .newton_sample import lu_solve2

__all__ = ["residual", "table_functions"]


@_inline
def _add(J, row, r, gx, gy):
    if r >= 0:
        J[row, 2 * r] += gx
        J[row, 2 * r + 1] += gy


@_inline
def _dtheta(J, row, g, i, asrc, x, u):
    t = asrc[i, 0]
    if t == 0:
        return
    if t == 2:
        J[row, asrc[i, 1]] += g
        return
    ax, ay = _pt(asrc[i, 1], x, u)
    bx, by = _pt(asrc[i, 2], x, u)
    vx, vy = bx - ax, by - ay
    q = vx * vx + vy * vy
    _add(J, row, asrc[i, 2], -g * vy / q, g * vx / q)
    _add(J, row, asrc[i, 1], g * vy / q, -g * vx / q)


@_inline
def _wrap(a):
    return a - TWO_PI * np.rint(a / TWO_PI)


@_inline
def residual(x, u, phi, eq, asrc, K, size, F, J):
    """The residual F at x, and its Jacobian J unless J has no rows (``W[6]``: a flag argument
    would be typed as a literal, and numba would compile the function once per value)."""
    want_j = J.shape[0] > 0
    if want_j:
        J[:, :] = 0.0
    for n in range(eq.shape[0]):
        kind, r0, r1, r2, k0, k1, drv, row = (eq[n, 0], eq[n, 1], eq[n, 2], eq[n, 3],
                                              eq[n, 4], eq[n, 5], eq[n, 6], eq[n, 7])
        if kind == 0 or kind == 6:
            ax, ay = _pt(r0, x, u)
            bx, by = _pt(r1, x, u)
            vx, vy = bx - ax, by - ay
            L = math.sqrt(vx * vx + vy * vy)
            F[row] = L - (K[k0] if kind == 0 else phi[drv])
            if want_j:
                _add(J, row, r1, vx / L, vy / L)
                _add(J, row, r0, -vx / L, -vy / L)
        elif kind == 1:
            ax, ay = _pt(r0, x, u)
            bx, by = _pt(r1, x, u)
            px, py = _pt(r2, x, u)
            lam, mu = K[k0], K[k1]
            vx, vy = bx - ax, by - ay
            F[row] = ax + lam * vx - mu * vy - px
            F[row + 1] = ay + lam * vy + mu * vx - py
            if want_j:
                _add(J, row, r0, 1.0 - lam, mu)
                _add(J, row + 1, r0, -mu, 1.0 - lam)
                _add(J, row, r1, lam, -mu)
                _add(J, row + 1, r1, mu, lam)
                _add(J, row, r2, -1.0, 0.0)
                _add(J, row + 1, r2, 0.0, -1.0)
        elif kind == 2 or kind == 5:
            if kind == 2:
                cx, cy = _pt(r0, x, u)
                sx, sy = _pt(r1, x, u)
            else:
                sx, sy = _pt(r0, x, u)
                cx, cy = _pt(r1, x, u)
            ex, ey = _pt(r2, x, u)
            wx, wy = ex - sx, ey - sy
            dx, dy = cx - sx, cy - sy
            L = math.sqrt(wx * wx + wy * wy)
            if kind == 2:
                c = dx * wy - dy * wx
                F[row] = c / L
                if want_j:  # d/dc, d/de, d/ds of (d × w)/|w|
                    rc = r0
                    gcx, gcy = wy / L, -wx / L
                    gex = -dy / L - c * wx / L ** 3
                    gey = dx / L - c * wy / L ** 3
            else:
                c = dx * wx + dy * wy
                F[row] = c / L - phi[drv]
                if want_j:
                    rc = r1
                    gcx, gcy = wx / L, wy / L
                    gex = dx / L - c * wx / L ** 3
                    gey = dy / L - c * wy / L ** 3
            if want_j:
                _add(J, row, rc, gcx, gcy)
                _add(J, row, r2, gex, gey)
                rs = r1 if kind == 2 else r0
                _add(J, row, rs, -gcx - gex, -gcy - gey)
        elif kind == 3 or kind == 4:
            d = _theta(r0, asrc, K, x, u) - _theta(r1, asrc, K, x, u)
            if kind == 4:
                d -= phi[drv] - K[k0]
            d = _wrap(d)
            F[row] = size * 2.0 * math.sin(d / 2.0)
            if want_j:
                g = size * math.cos(d / 2.0)
                _dtheta(J, row, g, r0, asrc, x, u)
                _dtheta(J, row, -g, r1, asrc, x, u)


def _table_residual(xp, up, phip, eqp, asrcp, Kp, dims, size, Fp, Jp, want_j):
    n, ni, nd, neq, nsrc, nk = dims[0], dims[1], dims[2], dims[3], dims[4], dims[5]
    residual(carray(xp, (n,)), carray(up, (ni,)), carray(phip, (nd,)),
             carray(eqp, (neq, 8)), carray(asrcp, (nsrc, 4)), carray(Kp, (nk,)), size,
             carray(Fp, (n,)), carray(Jp, (n if want_j else 0, n)))


_table_residual_j = _inline(_table_residual)


def _table_lu(J, piv, out, n):
    out[0], out[1] = lu(J, piv, n)


def _table_solve(LU, piv, b, out, n):
    lu_solve(LU, piv, b, out, n)


_table_lu_j = _inline(_table_lu)
_table_solve_j = _inline(_table_solve)


def _table_solve2(LU, piv, b, c, out, oc, n):
    lu_solve2(LU, piv, b, c, out, oc, n)


_table_solve2_j = _inline(_table_solve2)


_table: list = []


def table_functions():
    """(residual over the equation table, LU, solve for any n, sample step), C functions of
    RESIDUAL_SIG, LU_SIG, SOLVE_SIG and SAMPLE_SIG (compiled on the first call, cached on
    disk): ``run_block``'s functions for a block without a generated module. The sample step
    is ``newton_sample``'s path written for these functions, in a module of the cache folder
    as a topology's (``compiled.load_generated``)."""
    if not _table:
        import hashlib

        from .compiled import _versions, load_generated
        from .newton_sample import sample_module

        def c(sig, fn):
            return cfunc(sig, cache=True, error_model="numpy")(fn)

        source = "\n".join([
            '"""mechc numeric block sample step, table-driven (generated by '
            'runtime/newton_table.py: do not edit)."""', "import numpy as np",
            f"from {__package__}.newton_table import _table_residual_j as residual_j",
            f"from {__package__}.newton_table import _table_lu_j as lu_j",
            f"from {__package__}.newton_table import _table_solve_j as solve_j",
            f"from {__package__}.newton_table import _table_solve2_j as solve2_j",
            "_CACHE = globals().get('_MECHC_CACHE', True)", "", "", sample_module("n")])
        key = f"{_versions()}; table sample\n{source}"
        mod, _ = load_generated("mechc_table_" + hashlib.sha256(key.encode()).hexdigest()[:32],
                                source)
        _table.append((c(RESIDUAL_SIG, _table_residual), c(LU_SIG, _table_lu),
                       c(SOLVE_SIG, _table_solve), mod.sample_n))
    return _table[0]
