"""One sample of the compiled block solver in one call: Newton and the branch check, fused.

``newton_kernel.run_block`` (the sample loop, generic over every block) calls, per sample,
the block's ``sample_n`` C function (SAMPLE_SIG). Its code is :func:`sample` and what it
calls, written for one block by :func:`specialised_source` into the block's generated module
(``newton_codegen``; ``newton_table`` for the table-driven blocks): the same functions with
the block's residual, LU and solve called by name instead of through ``R`` (and n a literal
in a generated module), so that LLVM inlines and unrolls them, one indirect call a sample
instead of eight, and numba can cache the result (a function that takes other functions as
values cannot be cached: numba bakes their addresses in). It performs
``newton_kernel.newton`` and ``newton_kernel.check``'s operations in their order (the same
bits), rescheduled: the check's residual at the sample before's pose and its tangent solve are
done beside Newton's first residual and solve (:func:`newton_x`, :func:`lu_solve2`), with the
same LU, which is the check's whenever Newton ends with its first Jacobian (else the check
is done afterwards, as before). The ``forceinline`` copies of the linear algebra (``lu_f``
…) are for this path only: forcing the generic solver's kernels inline made its compile twice
as long (docs/performance.md, "Numeric blocks (compiled)").
"""

from __future__ import annotations

import numpy as np
from numba import njit, types

from . import newton_kernel
from .newton_kernel import (
    _F8P,
    _I8P,
    MAXIT,
    _inline,
    _maxabs,
    check,
    lu,
    lu_solve,
    newton,
    unwrap_angles,
    verdict,
)

__all__ = ["SAMPLE_SIG", "lu_f", "lu_solve2_f", "lu_solve_f", "specialised_source"]

#: one sample's Newton and branch check (``sample``): (x1, x0, hasx0, xs, guess, u, phi, eq,
#: asrc, K, dims, size, tol, isth, F, Ft, J, piv, dx, trial, det, Fp, e, sign_prev, ld_prev,
#: n)
SAMPLE_SIG = types.int64(_F8P, _F8P, types.boolean, _F8P, _F8P, _F8P, _F8P, _I8P, _I8P, _F8P,
                         _I8P, types.float64, types.float64, _I8P, _F8P, _F8P, _F8P, _I8P,
                         _F8P, _F8P, _F8P, _F8P, _F8P, types.float64, types.float64,
                         types.int64)


@_inline
def lu_solve2(LU, piv, b, c, out, oc, n):
    """``lu_solve`` of two right-hand sides at once (out = −LU⁻¹ b, oc = −LU⁻¹ c), each with
    ``lu_solve``'s operations in its order (the same bits); the two chains of dependent
    divisions interleaved."""
    for i in range(n):
        out[i] = -b[i]
        oc[i] = -c[i]
    for k in range(n):
        p = piv[k]
        if p != k:
            out[k], out[p] = out[p], out[k]
            oc[k], oc[p] = oc[p], oc[k]
    for i in range(n):
        s, t = out[i], oc[i]
        for j in range(i):
            s -= LU[i * n + j] * out[j]
            t -= LU[i * n + j] * oc[j]
        out[i], oc[i] = s, t
    for i in range(n - 1, -1, -1):
        s, t = out[i], oc[i]
        for j in range(i + 1, n):
            s -= LU[i * n + j] * out[j]
            t -= LU[i * n + j] * oc[j]
        out[i], oc[i] = s / LU[i * n + i], t / LU[i * n + i]


def newton_x(R, S2, dims, x, u, phi, eq, asrc, K, size, tol, W, n, xp, Fp, e):
    """``newton`` (the same operations, the same result), and the branch check's tangent
    step from xp, e = −J⁻¹ F(xp), solved with the first LU beside the first Newton (or
    chord) step (``S2``: two right-hand sides at once). Returns (converged, sign, log|det|,
    e is the check's: Newton ended with its first LU)."""
    F, Ft, J, piv, dx, trial, det = W
    R[0](x, u, phi, eq, asrc, K, dims, size, F, J, True)
    R[0](xp, u, phi, eq, asrc, K, dims, size, Fp, J, False)
    norm = _maxabs(F, n)
    done = norm < tol
    R[1](J, piv, det, n)
    sign, ld = det[0], det[1]
    first, have_e = True, False
    for it in range(MAXIT):
        if done:
            break
        if it > 0:
            first = False
            R[0](x, u, phi, eq, asrc, K, dims, size, F, J, True)
            R[1](J, piv, det, n)
            sign, ld = det[0], det[1]
        if it == 0:
            S2(J, piv, F, Fp, dx, e, n)
            have_e = True
        else:
            R[2](J, piv, F, dx, n)
        for i in range(n):
            if not np.isfinite(dx[i]):
                dx[i] = 0.0
        step = 1.0
        better = False
        nt = norm
        for _h in range(8):  # damping: a step is taken only if it lowers the residual
            for i in range(n):
                trial[i] = x[i] + step * dx[i]
            R[0](trial, u, phi, eq, asrc, K, dims, size, Ft, J, False)
            nt = _maxabs(Ft, n)
            if nt < norm:
                better = True
                break
            step /= 2.0
        if better:
            for i in range(n):
                x[i] = trial[i]
                F[i] = Ft[i]
            norm = nt
        done = norm < tol or (not better and norm < 1e3 * tol)
        if not better and not done:
            break
    if done:  # the chord step (as ``newton``)
        if not have_e:
            S2(J, piv, F, Fp, dx, e, n)
        else:
            R[2](J, piv, F, dx, n)
        finite = True
        for i in range(n):
            finite = finite and np.isfinite(dx[i])
        if finite:
            for i in range(n):
                trial[i] = x[i] + dx[i]
            R[0](trial, u, phi, eq, asrc, K, dims, size, Ft, J, False)
            if _maxabs(Ft, n) <= norm:
                for i in range(n):
                    x[i] = trial[i]
    return done and np.isfinite(norm), sign, ld, first


_force = njit(error_model="numpy", no_cpython_wrapper=True,  # type: ignore[call-overload]
              forceinline=True)
lu_f, lu_solve_f, lu_solve2_f = (_force(lu.py_func), _force(lu_solve.py_func),
                                 _force(lu_solve2.py_func))


def sample(Rj, S2, x1, x0, hasx0, xs, guess, u, phi, eq, asrc, K, dims, size, tol, isth, F, Ft,
           J, piv, dx, trial, det, Fp, e, sign_prev, ld_prev, n):
    """One sample's solve from the secant prediction (from x1 if that fails) and its branch
    check, ``Rj`` the block's (residual, LU, solve) and S2 its two-sided solve, called
    directly: ok | 2 passed | 4 same; (sign, log|det|) into det. The same operations as
    ``newton`` and ``check`` (the check's residual and solve beside Newton's first)."""
    W = (F, Ft, J, piv, dx, trial, det)
    for i in range(n):
        guess[i] = 2.0 * x1[i] - x0[i] if hasx0 else x1[i]
        xs[i] = guess[i]
    ok, sign, ld, first = newton_x(Rj, S2, dims, xs, u, phi, eq, asrc, K, size, tol, W, n, x1,
                                   Fp, e)
    unwrap_angles(xs, guess, isth, n)
    if not ok and hasx0:  # the extrapolation may overshoot near a turning point
        for i in range(n):
            xs[i] = x1[i]
        ok, sign, ld = newton(Rj, dims, xs, u, phi, eq, asrc, K, size, tol, W, n)
        unwrap_angles(xs, x1, isth, n)
        first = False
    if first:  # e was solved with the LU the check reads
        passed, same, _ = verdict(x1, xs, e, trial, isth, size, sign, ld, sign_prev, ld_prev, n)
    else:
        passed, same, _ = check(Rj, dims, x1, xs, u, phi, eq, asrc, K, size, isth, sign, ld,
                                sign_prev, ld_prev, W, n)
    det[0], det[1] = sign, ld
    return (1 if ok else 0) + (2 if passed else 0) + (4 if same else 0)


#: (function, its name in a block's module): the sample path, rewritten per block
_PARTS = ((newton_x, "newton_x", "_JIT"), (newton_kernel.newton, "newton_r", "_JITR"),
          (newton_kernel.check, "check_r", "_JITR"), (sample, "sample", "_JIT"))
#: the calls through the function arguments, and what they become
_CALLS = (("def newton_x(R, S2, ", "def newton_x("), ("def newton(R, ", "def newton_r("),
          ("def check(R, ", "def check_r("), ("def sample(Rj, S2, ", "def sample("),
          ("newton_x(Rj, S2, ", "newton_x("), ("newton(Rj, ", "newton_r("),
          ("check(Rj, ", "check_r("), ("R[0](", "residual_j("), ("R[1](", "lu_j("),
          ("R[2](", "solve_j("), ("S2(", "solve2_j("))


def specialised_source() -> str:
    """:func:`sample`, :func:`newton_x`, ``newton_kernel.newton`` and ``check`` as source that
    calls ``residual_j``, ``lu_j``, ``solve_j`` and ``solve2_j`` by name (the module that
    includes it defines them, and ``_JIT``: forced inline; ``_JITR``: not, the rare paths)."""
    if _SOURCE:
        return _SOURCE[0]
    import linecache

    out = ["from mechc.runtime.newton_kernel import MAXIT, _maxabs, unwrap_angles, verdict"
           .replace("mechc.runtime", __package__ or "mechc.runtime")]
    for fn, _name, deco in _PARTS:
        # the function's lines: from its first (decorator) line to the next top-level line
        # (inspect.getsource tokenizes: tens of ms, in every process that loads a block)
        code = getattr(fn, "py_func", fn).__code__
        text = linecache.getlines(code.co_filename)
        end = code.co_firstlineno - 1
        while text[end].startswith("@"):  # decorators: their lines, then the def's
            end += 1
        end += 1
        while end < len(text) and (text[end].startswith(" ") or not text[end].strip()):
            end += 1
        lines = "".join(text[code.co_firstlineno - 1:end]).rstrip().split("\n")
        while lines[0].startswith("@"):  # the decorator (one line, or continued)
            lines.pop(0)
            while not lines[0].startswith(("def ", "@")):
                lines.pop(0)
        src = "\n".join(lines)
        for old, new in _CALLS:
            src = src.replace(old, new)
        if any(c in src for c in ("R[", "(Rj", "Rj,", "S2(", "R, ")):  # pragma: no cover
            raise AssertionError(f"{_name}: a call through R left in the specialised source")
        out.append(f"@{deco}\n{src.rstrip()}")
    _SOURCE.append("\n\n\n".join(out) + "\n")
    return _SOURCE[0]


_SOURCE: list[str] = []  # specialised_source's, once per process


def sample_module(n: str) -> str:
    """The tail of a block's module (after its ``residual_j``, ``lu_j``, ``solve_j`` and
    ``solve2_j``): the sample path (:func:`specialised_source`) and the C function
    ``sample_n`` of SAMPLE_SIG, with ``n`` (a literal, or ``"n"``) unknowns."""
    pkg = __package__ or "mechc.runtime"
    jit = "njit(error_model='numpy', no_cpython_wrapper=True{})"
    return "\n".join([
        "from numba import cfunc, njit", f"from {pkg}.newton_sample import SAMPLE_SIG",
        f"_JIT = {jit.format(', inline=' + repr('always'))}", f"_JITR = {jit.format('')}",
        "", "",
        specialised_source(), "",
        "@cfunc(SAMPLE_SIG, cache=_CACHE, error_model='numpy')",
        "def sample_n(x1, x0, hasx0, xs, guess, u, phi, eq, asrc, K, dims, size, tol, isth, F,",
        "             Ft, J, piv, dx, trial, det, Fp, e, sign_prev, ld_prev, n):",
        "    return sample(x1, x0, hasx0, xs, guess, u, phi, eq, asrc, K, dims, size, tol, isth,",
        f"                  F, Ft, J, piv, dx, trial, det, Fp, e, sign_prev, ld_prev, {n})", ""])
