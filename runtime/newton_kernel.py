"""The numba kernels of the compiled numeric block solver (``runtime/newton.py``'s).

Imported only by ``newton.solve_block_compiled``, never at the import of anything the compiler
or the CLI loads (numba costs ~0.2 s to import). The solver (``run_block``: the sample loop,
Newton, the branch check, the sub-steps, the writes) is generic over the block's equation
table (encoded once per step by ``newton.encode``; its rows and unknowns are described in
``newton_table``'s docstring), so numba compiles it once per machine (``cache=True``), not
once per topology. It calls the block's residual, LU, solve and sample step through C
function pointers (first-class functions of RESIDUAL_SIG, LU_SIG, SOLVE_SIG and
``newton_sample.SAMPLE_SIG``): the table-driven ones (``newton_table.table_functions``) or
the straight-line ones ``newton_codegen`` generates per topology. A sample's Newton and branch
check are one call of the block's ``sample`` (``newton_sample``); ``newton`` and ``check``
here serve the sub-steps and the sketch. No fastmath: the results must agree with the numpy
reference (``blocks.py``) to rounding.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from numba.core.extending import intrinsic

#: IEEE division everywhere (no Python ZeroDivisionError checks). One entry point,
#: ``run_block``, cached on disk (its cache file holds the code of every kernel it calls, so
#: one file is loaded); the kernels it calls are neither cached on their own nor given a
#: CPython wrapper (numba would compile and write both for each, for nothing). No
#: ``forceinline``: LLVM inlines at the linked module anyway, and forcing it made the first
#: compile twice as long for the same speed. ``substeps``, called once, is inlined at numba's
#: IR level (``_ir``, a little quicker to compile), as are ``_inputs`` and ``_write``, which
#: take arrays (a call that passes arrays costs atomic reference counts); for a helper with
#: many call sites that is much slower to compile (numba types each inlined copy).
#: docs/performance.md, "Numeric blocks (compiled)", has the measurements.
_jit = njit(cache=True, error_model="numpy")
#: (numba's type stubs do not list ``no_cpython_wrapper``, a flag numba's own overloads use)
_inline = njit(error_model="numpy", no_cpython_wrapper=True)  # type: ignore[call-overload]
_ir = njit(error_model="numpy", no_cpython_wrapper=True,  # type: ignore[call-overload]
           inline="always")

#: a block's residual, as a C function: (x, u, phi, eq, asrc, K, dims, size, F, J, want J).
#: dims = (unknowns, 2 × input points, drives, eq rows, angle sources, constants). The
#: solver (``run_block``) takes it as an argument, a first-class function of this one type:
#: numba compiles the solver once per machine whichever residual it calls, the table-driven
#: one (``newton_table.residual``) or one generated for a topology (``newton_codegen``).
_F8P, _I8P = types.CPointer(types.float64), types.CPointer(types.int64)
RESIDUAL_SIG = types.void(_F8P, _F8P, _F8P, _I8P, _I8P, _F8P, _I8P, types.float64, _F8P, _F8P,
                          types.boolean)
#: the LU of an n × n row-major J in place, pivots into piv, (sign, log|det|) into out; and
#: out = −LU⁻¹ b. The solver takes (residual, LU, solve) as one tuple ``R``: a generated module
#: has all three, its LU and solve ``lu`` and ``lu_solve`` for its n (unrolled by LLVM)
LU_SIG = types.void(_F8P, _I8P, _F8P, types.int64)
SOLVE_SIG = types.void(_F8P, _I8P, _F8P, _F8P, types.int64)

MAXIT = 40
PREDICT_RATIO = 0.25
MAX_LOGDET_CHANGE = math.log(4.0)
MAX_SUBSTEPS = 1024
MAX_ANGLE_STEP = math.radians(5.0)
MAX_MOVE_STEP = 0.05
TWO_PI = 2.0 * math.pi


@_inline
def _pt(r, x, u):
    if r >= 0:
        return x[2 * r], x[2 * r + 1]
    k = -r - 1
    return u[2 * k], u[2 * k + 1]


@_inline
def _theta(i, asrc, K, x, u):
    t = asrc[i, 0]
    if t == 0:
        return 0.0
    if t == 2:
        return x[asrc[i, 1]]
    ax, ay = _pt(asrc[i, 1], x, u)
    bx, by = _pt(asrc[i, 2], x, u)
    return math.atan2(by - ay, bx - ax) - K[asrc[i, 3]]


@intrinsic
def _ptr(typingctx, arr):
    """The data pointer of a contiguous array. The array must stay alive (be used as an array
    later, or returned) while the pointer is: numba frees it after its last use."""
    def codegen(context, builder, signature, args):
        return context.make_array(signature.args[0])(context, builder, args[0]).data

    return types.CPointer(arr.dtype)(arr), codegen


@_inline
def lu(J, piv, n):
    """LU with partial pivoting in place of J (n × n, row-major); returns (sign of det,
    log|det|). log|det| is the log of the pivots' product, kept within 1e±100 (one log for a
    block, not one a pivot). The hot kernels take data pointers (``_ptr``), not arrays: an
    array passed to a function that is not inlined costs two atomic reference counts, which
    took a fifth of the triad's time."""
    sign = 1.0
    ld = 0.0
    prod = 1.0
    for k in range(n):
        p = k
        best = abs(J[k * n + k])
        for i in range(k + 1, n):
            if abs(J[i * n + k]) > best:
                best = abs(J[i * n + k])
                p = i
        piv[k] = p
        if not np.isfinite(best):
            return 0.0, np.nan
        if p != k:
            for j in range(n):
                J[k * n + j], J[p * n + j] = J[p * n + j], J[k * n + j]
            sign = -sign
        a = J[k * n + k]
        if a == 0.0:
            sign = 0.0
            ld = -np.inf
            continue
        if a < 0:
            sign = -sign
        if 1e-100 < best < 1e100:
            prod *= best
            if not 1e-100 < prod < 1e100:
                ld += math.log(prod)
                prod = 1.0
        else:
            ld += math.log(best)
        for i in range(k + 1, n):
            f = J[i * n + k] / a
            J[i * n + k] = f
            if f != 0.0:
                for j in range(k + 1, n):
                    J[i * n + j] -= f * J[k * n + j]
    return sign, ld + math.log(prod)


@_inline
def lu_solve(LU, piv, b, out, n):
    """out = −LU⁻¹ b (pointers; LU n × n row-major, from ``lu``)."""
    for i in range(n):
        out[i] = -b[i]
    for k in range(n):
        p = piv[k]
        if p != k:
            out[k], out[p] = out[p], out[k]
    for i in range(n):
        s = out[i]
        for j in range(i):
            s -= LU[i * n + j] * out[j]
        out[i] = s
    for i in range(n - 1, -1, -1):
        s = out[i]
        for j in range(i + 1, n):
            s -= LU[i * n + j] * out[j]
        out[i] = s / LU[i * n + i]


@_inline
def _maxabs(F, n):
    m = 0.0
    for i in range(n):
        a = abs(F[i])
        if a > m or a != a:
            m = a
            if a != a:
                return a
    return m


@_inline
def newton(R, dims, x, u, phi, eq, asrc, K, size, tol, W, n):
    """Damped Newton from x, in place (every array argument a data pointer; ``W`` the
    workspace's: F, Ft, J, piv, dx, trial). Returns (converged, sign, log|det|) of the
    Jacobian at the last iterate before the solution (or at it, when x already solves the
    system); W[2], W[3] keep that Jacobian's LU for the branch check."""
    F, Ft, J, piv, dx, trial, det = W
    R[0](x, u, phi, eq, asrc, K, dims, size, F, J, True)
    norm = _maxabs(F, n)
    done = norm < tol
    R[1](J, piv, det, n)
    sign, ld = det[0], det[1]
    for it in range(MAXIT):
        if done:
            break
        if it > 0:
            R[0](x, u, phi, eq, asrc, K, dims, size, F, J, True)
            R[1](J, piv, det, n)
            sign, ld = det[0], det[1]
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
        # converged, or at the floor of rounding: no step lowers a residual that is tiny
        done = norm < tol or (not better and norm < 1e3 * tol)
        if not better and not done:
            break  # the same step again would fail again
    if done:  # one chord step with the last Jacobian (as blocks.newton): to rounding
        R[2](J, piv, F, dx, n)
        finite = True
        for i in range(n):
            finite = finite and np.isfinite(dx[i])
        if finite:  # taken only if it does not raise the residual: near a singular pose the
            for i in range(n):  # last Jacobian's step can be large and wrong
                trial[i] = x[i] + dx[i]
            R[0](trial, u, phi, eq, asrc, K, dims, size, Ft, J, False)
            if _maxabs(Ft, n) <= norm:
                for i in range(n):
                    x[i] = trial[i]
    return done and np.isfinite(norm), sign, ld


@_inline
def _measure(v, isth, size, n):
    m = 0.0
    for i in range(n):
        a = abs(v[i]) if isth[i] else abs(v[i]) / size
        if a > m or a != a:
            m = a
    return m


@_inline
def check(R, dims, prev, xs, u, phi, eq, asrc, K, size, isth, sign, ld, sign_prev, ld_prev, W,
          n):
    """The branch check of xs reached from prev (pointers; W[2], W[3]: the LU at xs):
    (passed, same side, det J steady)."""
    F, J, piv, e, dev = W[1], W[2], W[3], W[4], W[5]
    R[0](prev, u, phi, eq, asrc, K, dims, size, F, J, False)
    R[2](J, piv, F, e, n)
    return verdict(prev, xs, e, dev, isth, size, sign, ld, sign_prev, ld_prev, n)


@_inline
def verdict(prev, xs, e, dev, isth, size, sign, ld, sign_prev, ld_prev, n):
    """``check``'s decision, e the tangent step from prev (−J⁻¹ F(prev))."""
    for i in range(n):
        dev[i] = xs[i] - prev[i] - e[i]
    smooth = _measure(dev, isth, size, n) <= PREDICT_RATIO * _measure(e, isth, size, n) + 1e-9
    same = (sign == sign_prev or sign_prev == 0.0) and sign != 0.0
    steady = not (abs(ld - ld_prev) > MAX_LOGDET_CHANGE)
    return same and smooth and steady, same, steady


@_inline
def input_steps(ua, pa, ub, pb, isang, size, ni, nd):
    """How many of the largest input steps the inputs take from (ua, pa) to (ub, pb)
    (pointers: ni coordinates of points, nd drives)."""
    out = 0.0
    for k in range(nd):
        lim = MAX_ANGLE_STEP if isang[k] else MAX_MOVE_STEP * size
        v = abs(pb[k] - pa[k]) / lim
        if v > out:
            out = v
    lim = MAX_MOVE_STEP * size
    for k in range(ni // 2):
        dx, dy = ub[2 * k] - ua[2 * k], ub[2 * k + 1] - ua[2 * k + 1]
        q = dx * dx + dy * dy
        # sqrt where the squares neither overflow nor underflow (a libm hypot call costs
        # more than the rest of the limits); the moves only compare with 1, so a last-bit
        # difference from blocks.py's hypot matters at a sample exactly at the limit only
        # (a ground point's move: 0, exactly)
        ok = q < 1e290 and (q > 1e-290 or (dx == 0.0 and dy == 0.0))
        m = math.sqrt(q) if ok else math.hypot(dx, dy)
        v = m / lim
        if v > out:
            out = v
    return out


@_inline
def unwrap_angles(xs, ref, isang_var, n):
    for i in range(n):
        if isang_var[i]:
            xs[i] -= TWO_PI * np.rint((xs[i] - ref[i]) / TWO_PI)


@_inline
def weights(g, mode):
    """The weights of the inputs at samples s − 2, s − 1, s, s + 1 at the fraction g of the
    way from s − 1 to s (as blocks.path_weights): mode 0 linear, 1 quadratic over s − 2 …
    s, 2 quadratic over s − 1 … s + 1, 3 cubic over all four."""
    a, b, c, e = g + 1.0, g, g - 1.0, g - 2.0
    if mode == 3:
        return -(b * c * e) / 6.0, (a * c * e) / 2.0, -(a * b * e) / 2.0, (a * b * c) / 6.0
    if mode == 1:
        return (b * c) / 2.0, -(a * c), (a * b) / 2.0, 0.0
    if mode == 2:
        return 0.0, (c * e) / 2.0, -(b * e), (b * c) / 2.0
    return 0.0, 1.0 - g, g, 0.0


@_inline
def interpolate(Q, g, mode, out):
    """out = the path through the nodes Q (4, k) at g (``weights``); linear as a + g(b − a)."""
    if mode == 0:
        for i in range(out.shape[0]):
            out[i] = Q[1, i] + g * (Q[2, i] - Q[1, i])
        return
    w0, w1, w2, w3 = weights(g, mode)
    for i in range(out.shape[0]):
        v = w1 * Q[1, i] + w2 * Q[2, i]
        if w0 != 0.0:
            v += w0 * Q[0, i]
        if w3 != 0.0:
            v += w3 * Q[3, i]
        out[i] = v


@_ir
def substeps(R, dims, x, sg, ld, UQ, PQ, mode, eq, asrc, K, size, tol, isth, isang, W, u, phi,
             xs, n):
    """Reach the inputs (UQ[2], PQ[2]) from x, a solution at (UQ[1], PQ[1]), in checked
    sub-steps (as blocks._substeps, for one design), the inputs on the path through the
    samples around (``interpolate``); x, updated in place, ends where the last accepted
    sub-step did. Returns (stuck, sign, log|det|). x, xs, eq, asrc, K, isth, isang, dims
    are data pointers; u, phi, UQ, PQ arrays (a rare path)."""
    f = 0.0
    hmin = 1.0 / MAX_SUBSTEPS
    ni, nd = UQ.shape[1], PQ.shape[1]
    steps = input_steps(_ptr(UQ[1]), _ptr(PQ[1]), _ptr(UQ[2]), _ptr(PQ[2]), isang, size, ni, nd)
    hmax = min(max(1.0 / max(steps, 1e-300), hmin), 0.25)
    h = hmax
    up, phip = _ptr(u), _ptr(phi)
    while f < 1.0:
        g = min(f + h, 1.0)
        interpolate(UQ, g, mode, u)
        interpolate(PQ, g, mode, phi)
        for i in range(n):
            xs[i] = x[i]
        okj, sgj, ldj = newton(R, dims, xs, up, phip, eq, asrc, K, size, tol, W, n)
        unwrap_angles(xs, x, isth, n)
        passed, same, steady = check(R, dims, x, xs, up, phip, eq, asrc, K, size, isth, sgj,
                                     ldj, sg, ld, W, n)
        finest = h <= hmin
        if okj and ((passed and same) or (finest and same and steady)):
            for i in range(n):
                x[i] = xs[i]
            sg, ld, f = sgj, ldj, g
            h = min(h * 2.0, hmax)
        else:
            if finest:
                return True, sg, ld
            h /= 2.0
    return False, sg, ld


@_ir
def _inputs(P, Phi, inp, drv, d, s, cx, cy, u, phi):
    """The block's inputs at sample s into u, phi (pointers or arrays)."""
    for k in range(inp.shape[0]):
        u[2 * k] = P[inp[k], 0, d, s] - cx
        u[2 * k + 1] = P[inp[k], 1, d, s] - cy
    for k in range(drv.shape[0]):
        phi[k] = Phi[d, drv[k], s]


@_ir
def _write(P, TH, has_th, place, thb, asrc, K, x, u, d, s, cx, cy, thu, ok, raw):
    """The block's points at sample s (NaN unless ok or raw) and its bodies' angles (x, u, K
    data pointers; thu the (D, bodies) unwrapped angles)."""
    for i in range(place.shape[0]):
        p, t, ra, rb = place[i, 0], place[i, 1], place[i, 2], place[i, 3]
        if not (ok or raw):
            P[p, 0, d, s] = np.nan
            P[p, 1, d, s] = np.nan
            continue
        ax, ay = _pt(ra, x, u)
        if t == 1:
            bx, by = _pt(rb, x, u)
            lam, mu = K[place[i, 4]], K[place[i, 5]]
            vx, vy = bx - ax, by - ay
            ax, ay = ax + lam * vx - mu * vy, ay + lam * vy + mu * vx
        P[p, 0, d, s] = ax + cx
        P[p, 1, d, s] = ay + cy
    if has_th:
        for i in range(thb.shape[0]):
            if ok:
                th = _theta(thb[i, 1], asrc, K, x, u)
                th -= TWO_PI * np.rint((th - thu[d, i]) / TWO_PI)
                thu[d, i] = th
                TH[thb[i, 0], d, s] = th
            else:
                TH[thb[i, 0], d, s] = np.nan


@_inline
def sketch_signs(R, dims, eq, asrc, Kall, sku, skphi, sizes, X1, sign1, ld1, F, J, piv, det,
                 n):
    """det J's sign and log|det| at the sketch, per design (eq, asrc, dims, F, J, piv
    pointers)."""
    D = X1.shape[0]
    for d in range(D):
        R[0](_ptr(X1[d]), _ptr(sku[d]), _ptr(skphi[d]), eq, asrc, _ptr(Kall[d]), dims, sizes[d],
          F, J, True)
        R[1](J, piv, det, n)
        sign1[d], ld1[d] = det[0], det[1]


@_inline
def _nodes(P, Phi, inp, drv, d, s, cx, cy, UQ, PQ):
    """The inputs at s − 2 and s + 1 into UQ[0], PQ[0] and UQ[3], PQ[3] where they are
    samples with finite inputs; the interpolation's mode (``weights``)."""
    S = P.shape[3]
    lo = s >= 2
    if lo:
        _inputs(P, Phi, inp, drv, d, s - 2, cx, cy, UQ[0], PQ[0])
        lo = np.isfinite(UQ[0]).all() and np.isfinite(PQ[0]).all()
    hi = s + 1 < S
    if hi:
        _inputs(P, Phi, inp, drv, d, s + 1, cx, cy, UQ[3], PQ[3])
        hi = np.isfinite(UQ[3]).all() and np.isfinite(PQ[3]).all()
    return (1 if lo else 0) + (2 if hi else 0)


@_jit
def run_block(res, lu_c, solve_c, sample_c, dims, P, Phi, TH, has_th, eq, asrc, Kall, inp, drv,
              isang, sku, skphi, has_sketch, cxs, cys, sizes, tols, place, thb, isth, X1, X0,
              hasx0, sign1, ld1, had, lost, thu, ok_all, cause_s, cause_k, s0, s1, stop,
              lead_in, nrows, signs):
    """Follow every design over the samples [s0, s1); the state (X1, X0, …) carries over
    between calls. cause_k: 1 branch, 2 precision. With ``signs`` (the first call, when the
    block has a sketch), first det J's sign and log|det| at the sketch into sign1, ld1: one
    entry point, so numba compiles and loads one function. Returns nothing of use."""
    R = (res, lu_c, solve_c)  # (separate arguments: numba types a tuple of them slowly)
    D = P.shape[2]
    n = X1.shape[1]
    F, Ft, J = np.empty(nrows), np.empty(nrows), np.empty((nrows, n))
    piv, dx, trial = np.empty(n, dtype=np.int64), np.empty(n), np.empty(n)
    det = np.empty(2)  # the LU's (sign, log|det|)
    Fp, ev = np.empty(nrows), np.empty(n)  # the check's residual and tangent step
    W = (_ptr(F), _ptr(Ft), _ptr(J), _ptr(piv), _ptr(dx), _ptr(trial), _ptr(det))
    flags = np.empty(isth.shape[0] + isang.shape[0], dtype=np.int64)  # no bool pointers
    flags[:isth.shape[0]] = isth
    flags[isth.shape[0]:] = isang
    eqp, asrcp, dimsp = _ptr(eq), _ptr(asrc), _ptr(dims)
    isthp, isangp = _ptr(flags), _ptr(flags[isth.shape[0]:])
    if signs:
        sketch_signs(R, dimsp, eqp, asrcp, Kall, sku, skphi, sizes, X1, sign1, ld1, W[0], W[2],
                     W[3], W[6], n)
    ni, nd = 2 * inp.shape[0], drv.shape[0]
    u, phi = np.empty(ni), np.empty(nd)
    UQ, PQ = np.empty((4, ni)), np.empty((4, nd))  # the inputs at s - 2, s - 1, s, s + 1
    ua, pa = UQ[1], PQ[1]
    us, ps = np.empty(ni), np.empty(nd)
    xs, guess, xr, xt = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    up, phip, uap, pap = _ptr(u), _ptr(phi), _ptr(ua), _ptr(pa)
    xsp, guessp, xrp, xtp = _ptr(xs), _ptr(guess), _ptr(xr), _ptr(xt)
    Fpp, evp = _ptr(Fp), _ptr(ev)
    for d in range(D):
        size, tol, cx, cy = sizes[d], tols[d], cxs[d], cys[d]
        x1, x0 = X1[d], X0[d]
        K, x1p, x0p = _ptr(Kall[d]), _ptr(x1), _ptr(x0)
        for s in range(s0, s1):
            if lost[d]:
                no = not lost[d]  # False, not a literal (which would compile _write twice)
                _write(P, TH, has_th, place, thb, asrc, K, x1p, up, d, s, cx, cy, thu, no, no)
                continue
            _inputs(P, Phi, inp, drv, d, s, cx, cy, u, phi)
            code = sample_c(x1p, x0p, hasx0[d], xsp, guessp, up, phip, eqp, asrcp, K, dimsp, size,
                            tol, isthp, W[0], W[1], W[2], W[3], W[4], W[5], W[6], Fpp, evp,
                            sign1[d], ld1[d], n)
            ok, sign, ld = (code & 1) != 0, det[0], det[1]
            singular = False
            if s > 0 or has_sketch:
                passed, same = (code & 2) != 0, (code & 4) != 0
                if not had[d]:
                    passed = same
                passed = passed and ok
                if s == 0:
                    for i in range(ni):
                        ua[i] = sku[d, i]
                    for i in range(nd):
                        pa[i] = skphi[d, i]
                else:
                    _inputs(P, Phi, inp, drv, d, s - 1, cx, cy, ua, pa)
                far = input_steps(uap, pap, up, phip, isangp, size, ni, nd) > 1.0
                if (not passed or far) and had[d]:
                    # near a solution at s without converging: a singular pose at the
                    # sample itself, not the end of the reach
                    R[0](xsp, up, phip, eqp, asrcp, K, dimsp, size, W[0], W[2], False)
                    plain = ok or _maxabs(W[0], n) < 1e-6 * size
                    for i in range(n):
                        xr[i] = x1[i]
                    mode = _nodes(P, Phi, inp, drv, d, s, cx, cy, UQ, PQ) if s > 0 else 0
                    UQ[2, :] = u
                    PQ[2, :] = phi
                    stuck, sr, lr = substeps(R, dimsp, xrp, sign1[d], ld1[d], UQ, PQ, mode, eqp,
                                             asrcp, K, size, tol, isthp, isangp, W, us, ps, xtp,
                                             n)
                    if not stuck:
                        for i in range(n):
                            xs[i] = xr[i]
                        sign, ld = sr, lr
                    ok = not stuck
                    if stuck and plain:
                        if cause_k[d] == 0:
                            cause_s[d], cause_k[d] = s, 1
                        lost[d] = True
                        singular = True
                if not had[d] and ok and not same:  # back after a gap, on the other side
                    if cause_k[d] == 0:
                        cause_s[d], cause_k[d] = s, 1
                    lost[d] = True
            ok = ok and not lost[d]
            ok_all[d, s] = ok
            _write(P, TH, has_th, place, thb, asrc, K, xrp if singular else xsp, up, d, s, cx,
                   cy, thu, ok, singular)
            if ok:
                sign1[d], ld1[d] = sign, ld
                hasx0[d] = had[d]
                for i in range(n):
                    x0[i] = x1[i]
                    x1[i] = xs[i]
            else:
                hasx0[d] = False
            had[d] = ok
            if stop and not ok and s >= lead_in:
                lost[d] = True
    # the work arrays used only through their pointers: alive to here (numba frees an array
    # after its last use as an array)
    return (F.size + Ft.size + J.size + piv.size + dx.size + trial.size + det.size
            + flags.size + xt.size + Fp.size + ev.size)
