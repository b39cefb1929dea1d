"""The numba kernels of the compiled numeric block solver (``runtime/newton.py``'s).

Imported only by ``newton.solve_block_compiled``, never at the import of anything the compiler
or the CLI loads (numba costs ~0.2 s to import). The kernels are generic over the block's
equation table (encoded once per step by ``newton.encode``), so numba compiles them once per
machine (``cache=True``), not once per topology. No fastmath: the results must agree with the
numpy reference (``blocks.py``) to rounding.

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
from numba import njit

#: IEEE division everywhere (no Python ZeroDivisionError checks). One entry point,
#: ``run_block``, cached on disk (its cache file holds the code of every kernel it calls, so
#: one file is loaded); the kernels it calls are neither cached on their own nor given a
#: CPython wrapper (numba would compile and write both for each, for nothing). No
#: ``forceinline``: LLVM inlines at the linked module anyway, and forcing it made the first
#: compile twice as long for the same speed. ``substeps``, called once, is inlined at numba's
#: IR level (``_ir``, a little quicker to compile); for a helper with many call sites that is
#: much slower (numba types each inlined copy). docs/performance.md, "Numeric blocks
#: (compiled)", has the measurements.
_jit = njit(cache=True, error_model="numpy")
#: (numba's type stubs do not list ``no_cpython_wrapper``, a flag numba's own overloads use)
_inline = njit(error_model="numpy", no_cpython_wrapper=True)  # type: ignore[call-overload]
_ir = njit(error_model="numpy", no_cpython_wrapper=True,  # type: ignore[call-overload]
           inline="always")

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
def _add(J, row, r, gx, gy):
    if r >= 0:
        J[row, 2 * r] += gx
        J[row, 2 * r + 1] += gy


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


@_inline
def lu(J, piv):
    """LU with partial pivoting in place; returns (sign of det, log|det|)."""
    n = J.shape[0]
    sign = 1.0
    ld = 0.0
    for k in range(n):
        p = k
        best = abs(J[k, k])
        for i in range(k + 1, n):
            if abs(J[i, k]) > best:
                best = abs(J[i, k])
                p = i
        piv[k] = p
        if not np.isfinite(best):
            return 0.0, np.nan
        if p != k:
            for j in range(n):
                J[k, j], J[p, j] = J[p, j], J[k, j]
            sign = -sign
        a = J[k, k]
        if a == 0.0:
            sign = 0.0
            ld = -np.inf
            continue
        if a < 0:
            sign = -sign
        ld += math.log(abs(a))
        for i in range(k + 1, n):
            f = J[i, k] / a
            J[i, k] = f
            if f != 0.0:
                for j in range(k + 1, n):
                    J[i, j] -= f * J[k, j]
    return sign, ld


@_inline
def lu_solve(LU, piv, b, out):
    """out = −LU⁻¹ b."""
    n = LU.shape[0]
    for i in range(n):
        out[i] = -b[i]
    for k in range(n):
        p = piv[k]
        if p != k:
            out[k], out[p] = out[p], out[k]
    for i in range(n):
        s = out[i]
        for j in range(i):
            s -= LU[i, j] * out[j]
        out[i] = s
    for i in range(n - 1, -1, -1):
        s = out[i]
        for j in range(i + 1, n):
            s -= LU[i, j] * out[j]
        out[i] = s / LU[i, i]


@_inline
def _maxabs(F):
    m = 0.0
    for v in F:
        a = abs(v)
        if a > m or a != a:
            m = a
            if a != a:
                return a
    return m


@_inline
def newton(x, u, phi, eq, asrc, K, size, tol, W):
    """Damped Newton from x, in place. ``W`` is the workspace tuple. Returns (converged,
    sign, log|det|) of the Jacobian at the last iterate before the solution (or at it, when
    x already solves the system); W[2], W[3] keep that Jacobian's LU for the branch check."""
    F, Ft, J, piv, dx, trial = W[0], W[1], W[2], W[3], W[4], W[5]
    n = x.shape[0]
    residual(x, u, phi, eq, asrc, K, size, F, J)
    norm = _maxabs(F)
    done = norm < tol
    sign, ld = lu(J, piv)
    for it in range(MAXIT):
        if done:
            break
        if it > 0:
            residual(x, u, phi, eq, asrc, K, size, F, J)
            sign, ld = lu(J, piv)
        lu_solve(J, piv, F, dx)
        for i in range(n):
            if not np.isfinite(dx[i]):
                dx[i] = 0.0
        step = 1.0
        better = False
        nt = norm
        for _h in range(8):  # damping: a step is taken only if it lowers the residual
            for i in range(n):
                trial[i] = x[i] + step * dx[i]
            residual(trial, u, phi, eq, asrc, K, size, Ft, W[6])
            nt = _maxabs(Ft)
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
        lu_solve(J, piv, F, dx)
        finite = True
        for i in range(n):
            finite = finite and np.isfinite(dx[i])
        if finite:  # taken only if it does not raise the residual: near a singular pose the
            for i in range(n):  # last Jacobian's step can be large and wrong
                trial[i] = x[i] + dx[i]
            residual(trial, u, phi, eq, asrc, K, size, Ft, W[6])
            if _maxabs(Ft) <= norm:
                for i in range(n):
                    x[i] = trial[i]
    return done and np.isfinite(norm), sign, ld


@_inline
def _measure(v, isth, size):
    m = 0.0
    for i in range(v.shape[0]):
        a = abs(v[i]) if isth[i] else abs(v[i]) / size
        if a > m or a != a:
            m = a
    return m


@_inline
def check(prev, xs, u, phi, eq, asrc, K, size, isth, sign, ld, sign_prev, ld_prev, W):
    """The branch check of xs reached from prev (W[2], W[3]: the LU at xs):
    (passed, same side, det J steady)."""
    F, J, piv, e, dev = W[1], W[2], W[3], W[4], W[5]
    residual(prev, u, phi, eq, asrc, K, size, F, W[6])
    lu_solve(J, piv, F, e)
    for i in range(xs.shape[0]):
        dev[i] = xs[i] - prev[i] - e[i]
    smooth = _measure(dev, isth, size) <= PREDICT_RATIO * _measure(e, isth, size) + 1e-9
    same = (sign == sign_prev or sign_prev == 0.0) and sign != 0.0
    steady = not (abs(ld - ld_prev) > MAX_LOGDET_CHANGE)
    return same and smooth and steady, same, steady


@_inline
def input_steps(ua, pa, ub, pb, isang, size):
    out = 0.0
    for k in range(pa.shape[0]):
        lim = MAX_ANGLE_STEP if isang[k] else MAX_MOVE_STEP * size
        v = abs(pb[k] - pa[k]) / lim
        if v > out:
            out = v
    for k in range(ua.shape[0] // 2):
        v = math.hypot(ub[2 * k] - ua[2 * k], ub[2 * k + 1] - ua[2 * k + 1]) / (MAX_MOVE_STEP
                                                                              * size)
        if v > out:
            out = v
    return out


@_inline
def unwrap_angles(xs, ref, isang_var):
    for i in range(xs.shape[0]):
        if isang_var[i]:
            xs[i] -= TWO_PI * np.rint((xs[i] - ref[i]) / TWO_PI)


@_ir
def substeps(x, sg, ld, ua, pa, ub, pb, eq, asrc, K, size, tol, isth, isang, W, u, phi, xs):
    """Reach the inputs (ub, pb) from x, a solution at (ua, pa), in checked sub-steps (as
    blocks._substeps, for one design); x, updated in place, ends where the last accepted
    sub-step did. Returns (stuck, sign, log|det|)."""
    n = x.shape[0]
    f = 0.0
    hmin = 1.0 / MAX_SUBSTEPS
    hmax = min(max(1.0 / max(input_steps(ua, pa, ub, pb, isang, size), 1e-300), hmin), 0.25)
    h = hmax
    while f < 1.0:
        g = min(f + h, 1.0)
        for i in range(u.shape[0]):
            u[i] = ua[i] + g * (ub[i] - ua[i])
        for i in range(phi.shape[0]):
            phi[i] = pa[i] + g * (pb[i] - pa[i])
        for i in range(n):
            xs[i] = x[i]
        okj, sgj, ldj = newton(xs, u, phi, eq, asrc, K, size, tol, W)
        unwrap_angles(xs, x, isth)
        passed, same, steady = check(x, xs, u, phi, eq, asrc, K, size, isth, sgj, ldj, sg, ld,
                                     W)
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


@_inline
def _inputs(P, Phi, inp, drv, d, s, cx, cy, u, phi):
    for k in range(inp.shape[0]):
        u[2 * k] = P[inp[k], 0, d, s] - cx
        u[2 * k + 1] = P[inp[k], 1, d, s] - cy
    for k in range(drv.shape[0]):
        phi[k] = Phi[d, drv[k], s]


@_inline
def _write(P, TH, has_th, place, thb, asrc, K, x, u, d, s, cx, cy, thu, ok, raw):
    """The block's points at sample s (NaN unless ok or raw) and its bodies' angles."""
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
                th -= TWO_PI * np.rint((th - thu[i]) / TWO_PI)
                thu[i] = th
                TH[thb[i, 0], d, s] = th
            else:
                TH[thb[i, 0], d, s] = np.nan


@_inline
def sketch_signs(eq, asrc, Kall, sku, skphi, sizes, X1, sign1, ld1, F, J, piv):
    """det J's sign and log|det| at the sketch, per design."""
    D = X1.shape[0]
    for d in range(D):
        residual(X1[d], sku[d], skphi[d], eq, asrc, Kall[d], sizes[d], F, J)
        sign1[d], ld1[d] = lu(J, piv)


@_jit
def run_block(P, Phi, TH, has_th, eq, asrc, Kall, inp, drv, isang, sku, skphi, has_sketch,
              cxs, cys, sizes, tols, place, thb, isth, X1, X0, hasx0, sign1, ld1, had, lost,
              thu, ok_all, cause_s, cause_k, s0, s1, stop, lead_in, nrows, signs):
    """Follow every design over the samples [s0, s1); the state (X1, X0, …) carries over
    between calls. cause_k: 1 branch, 2 precision. With ``signs`` (the first call, when the
    block has a sketch), first det J's sign and log|det| at the sketch into sign1, ld1: one
    entry point, so numba compiles and loads one function."""
    D = P.shape[2]
    n = X1.shape[1]
    F = np.empty(nrows)
    W = (F, np.empty(nrows), np.empty((nrows, n)), np.empty(n, dtype=np.int64), np.empty(n),
         np.empty(n), np.empty((0, n)))  # W[6]: "no Jacobian" for residual
    if signs:
        sketch_signs(eq, asrc, Kall, sku, skphi, sizes, X1, sign1, ld1, F, W[2], W[3])
    ni, nd = 2 * inp.shape[0], drv.shape[0]
    u, phi = np.empty(ni), np.empty(nd)
    ua, pa = np.empty(ni), np.empty(nd)
    us, ps = np.empty(ni), np.empty(nd)
    xs, guess, xr, xt = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    for d in range(D):
        K, size, tol, cx, cy = Kall[d], sizes[d], tols[d], cxs[d], cys[d]
        x1, x0 = X1[d], X0[d]
        for s in range(s0, s1):
            if lost[d]:
                no = not lost[d]  # False, not a literal (which would compile _write twice)
                _write(P, TH, has_th, place, thb, asrc, K, x1, u, d, s, cx, cy, thu[d], no, no)
                continue
            _inputs(P, Phi, inp, drv, d, s, cx, cy, u, phi)
            for i in range(n):
                guess[i] = 2.0 * x1[i] - x0[i] if hasx0[d] else x1[i]
                xs[i] = guess[i]
            ok, sign, ld = newton(xs, u, phi, eq, asrc, K, size, tol, W)
            unwrap_angles(xs, guess, isth)
            if not ok and hasx0[d]:  # the extrapolation may overshoot near a turning point
                for i in range(n):
                    xs[i] = x1[i]
                ok, sign, ld = newton(xs, u, phi, eq, asrc, K, size, tol, W)
                unwrap_angles(xs, x1, isth)
            singular = False
            if s > 0 or has_sketch:
                passed, same, _ = check(x1, xs, u, phi, eq, asrc, K, size, isth, sign, ld,
                                        sign1[d], ld1[d], W)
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
                far = input_steps(ua, pa, u, phi, isang, size) > 1.0
                if (not passed or far) and had[d]:
                    # near a solution at s without converging: a singular pose at the
                    # sample itself, not the end of the reach
                    residual(xs, u, phi, eq, asrc, K, size, F, W[6])
                    plain = ok or _maxabs(F) < 1e-6 * size
                    for i in range(n):
                        xr[i] = x1[i]
                    stuck, sr, lr = substeps(xr, sign1[d], ld1[d], ua, pa, u, phi, eq, asrc,
                                             K, size, tol, isth, isang, W, us, ps, xt)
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
            _write(P, TH, has_th, place, thb, asrc, K, xr if singular else xs, u, d, s, cx,
                   cy, thu[d], ok, singular)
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
