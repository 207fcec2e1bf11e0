"""The compiled kernel of :mod:`reduction.lowrank` (numba): ``Z = B + L^T diag(k) L`` solved at tiles of
``W`` points in lockstep (the innermost loops over the points), the diagonal part of ``B`` eliminated
onto the low-rank axes, the reduced system factored block by block, one step of refinement against
the residual of the true ``Z`` (a structured product), and the normwise backward error of the result.

Arrays of a tile hold real and imaginary parts separately, the point index last. Importing this module
needs numba; :func:`reduction.lowrank.kernel` imports it when it can.
"""

from __future__ import annotations

import numba
import numpy as np

_JIT = {"nogil": True, "cache": True, "boundscheck": False, "error_model": "numpy", "fastmath": {"contract"}}


@numba.njit(**_JIT)
def _lower(Ar, Ai, r, c, vr, vi):
    """Add ``vr + i vi`` (arrays over the points) at ``(r, c)`` of the symmetric tile's lower triangle."""
    if c > r:
        r, c = c, r
    for b in range(Ar.shape[2]):
        Ar[r, c, b] += vr[b]
        Ai[r, c, b] += vi[b]


@numba.njit(**_JIT)
def build(Ar, Ai, f0, P, cbr, cbi, Hr, Hi, ikr, iki, acr, aci):
    """The lower triangle of the reduced (complex symmetric) matrix of the tile:
    ``[[B_kk, L_k^T], [L_k, -(diag(1/k) + H)]]``, ``H = L_e diag(1/d) L_e^T`` given by its pairs of axes
    (``Hr, Hi`` (pairs, W): the tile's, by :func:`run`), zero elsewhere in the
    span the factorization reads (from the previous group's start to the diagonal)."""
    w = Ar.shape[2]
    kpos, apos = P.kpos, P.apos
    for r in range(Ar.shape[0]):
        for c in range(P.zlo[r], r + 1):
            for b in range(w):
                Ar[r, c, b] = 0.0
                Ai[r, c, b] = 0.0
    for s in range(len(P.bv)):
        r, c, t, v = kpos[P.bi[s]], kpos[P.bj[s]], P.bt[s], P.bv[s]
        if c <= r:
            for b in range(w):
                Ar[r, c, b] += cbr[t, f0 + b] * v
                Ai[r, c, b] += cbi[t, f0 + b] * v
    for s in range(len(P.lkv)):
        r, c, v = max(apos[P.lka[s]], kpos[P.lki[s]]), min(apos[P.lka[s]], kpos[P.lki[s]]), P.lkv[s]
        for b in range(w):
            Ar[r, c, b] += v
    for h in range(len(P.ha)):
        for b in range(w):
            acr[b] = -Hr[h, b]
            aci[b] = -Hi[h, b]
        _lower(Ar, Ai, apos[P.ha[h]], apos[P.hb[h]], acr, aci)
    for a in range(len(apos)):
        r = apos[a]
        for b in range(w):
            Ar[r, r, b] -= ikr[a, b]
            Ai[r, r, b] -= iki[a, b]


@numba.njit(**_JIT)
def h_tile(P, idr, idi, Hr, Hi, g, o):
    """``H`` on the pairs of axes at the tile's points from its ``1/d`` (``idr, idi`` (ne, W)): the plan's
    groups of eliminated unknowns, each one dense real product of its block with its rows of ``1/d``
    (real and imaginary parts side by side; ``g``, ``o`` flat scratch)."""
    w = idr.shape[1]
    Hr[:] = 0.0
    Hi[:] = 0.0
    for k in range(len(P.hrp) - 1):
        r0, nr, c0, nc = P.hrp[k], P.hrp[k + 1] - P.hrp[k], P.hcp[k], P.hcp[k + 1] - P.hcp[k]
        G, O = g[:nc * 2 * w].reshape(nc, 2 * w), o[:nr * 2 * w].reshape(nr, 2 * w)
        for c in range(nc):
            e = P.hcols[c0 + c]
            for b in range(w):
                G[c, b] = idr[e, b]
                G[c, w + b] = idi[e, b]
        if nr == 0 or nc == 0:
            continue
        np.dot(P.hblk[P.hbp[k]:P.hbp[k + 1]].reshape(nr, nc), G, O)
        for r in range(nr):
            h = P.hrows[r0 + r]
            for b in range(w):
                Hr[h, b] += O[r, b]
                Hi[h, b] += O[r, w + b]


@numba.njit(**_JIT)
def factor(Ar, Ai, tr, ti, nz, cend, flags):
    """``L D L^T`` of the symmetric tile in place (its lower triangle), block by block, without pivoting:
    at column ``k`` the rows below through the next group (``cend[k]``) are eliminated; ``D`` on the
    diagonal, the multipliers below it; ``nz[i, k]``: some point has a non-zero multiplier (``t`` (N, W)
    scratch: column ``k`` before scaling). A zero or non-finite pivot sets ``flags[b]`` and a unit pivot."""
    N, w = Ar.shape[0], Ar.shape[2]
    for k in range(N):
        e = cend[k]
        for b in range(w):
            vm = abs(Ar[k, k, b]) + abs(Ai[k, k, b])
            if not vm > 0.0 or not np.isfinite(vm):
                flags[b] = 1
                Ar[k, k, b] = 1.0
                Ai[k, k, b] = 0.0
        for i in range(k + 1, e):
            any_ = False
            for b in range(w):
                if Ar[i, k, b] != 0.0 or Ai[i, k, b] != 0.0:
                    any_ = True
                    break
            nz[i, k] = any_
            for b in range(w):
                yr, yi = Ar[i, k, b], Ai[i, k, b]
                tr[i, b] = yr
                ti[i, b] = yi
            if not any_:
                continue
            for b in range(w):
                dr, di = Ar[k, k, b], Ai[k, k, b]
                den = 1.0 / (dr * dr + di * di)
                yr, yi = tr[i, b], ti[i, b]
                Ar[i, k, b] = (yr * dr + yi * di) * den
                Ai[i, k, b] = (yi * dr - yr * di) * den
            for j in range(k + 1, i + 1):
                if not nz[j, k]:
                    continue
                for b in range(w):
                    lr, li = Ar[i, k, b], Ai[i, k, b]
                    ur, ui = tr[j, b], ti[j, b]
                    Ar[i, j, b] -= lr * ur - li * ui
                    Ai[i, j, b] -= lr * ui + li * ur


@numba.njit(**_JIT)
def _sub_times(y, d, s, Ar, Ai, i, k):
    """``y[d] -= A[i, k] y[s]`` (rows of (N, 2, q, W), the multiplier per point)."""
    q, w = y.shape[2], y.shape[3]
    for j in range(q):
        for b in range(w):
            lr, li = Ar[i, k, b], Ai[i, k, b]
            y[d, 0, j, b] -= lr * y[s, 0, j, b] - li * y[s, 1, j, b]
            y[d, 1, j, b] -= lr * y[s, 1, j, b] + li * y[s, 0, j, b]


@numba.njit(**_JIT)
def solve(Ar, Ai, nz, y, cend):
    """``y = A^-1 y`` with the factors of :func:`factor` (``y`` (N, 2, q, W): real and imaginary parts)."""
    N, q, w = y.shape[0], y.shape[2], y.shape[3]
    for k in range(N):
        for i in range(k + 1, cend[k]):
            if nz[i, k]:
                _sub_times(y, i, k, Ar, Ai, i, k)
    for k in range(N):
        for j in range(q):
            for b in range(w):
                dr, di = Ar[k, k, b], Ai[k, k, b]
                den = 1.0 / (dr * dr + di * di)
                xr, xi = y[k, 0, j, b], y[k, 1, j, b]
                y[k, 0, j, b] = (xr * dr + xi * di) * den
                y[k, 1, j, b] = (xi * dr - xr * di) * den
    for k in range(N - 1, -1, -1):
        for i in range(k + 1, cend[k]):
            if nz[i, k]:
                _sub_times(y, k, i, Ar, Ai, i, k)


@numba.njit(**_JIT)
def _times(dst, src, cr, ci, sign):
    """``dst (+)= sign * c * src`` on one row (2, q, W) with ``c = cr + i ci`` per point (``sign`` 0: set)."""
    q, w = src.shape[1], src.shape[2]
    for j in range(q):
        for b in range(w):
            xr, xi = src[0, j, b], src[1, j, b]
            vr, vi = cr[b] * xr - ci[b] * xi, cr[b] * xi + ci[b] * xr
            if sign == 0:
                dst[0, j, b] = vr
                dst[1, j, b] = vi
            else:
                dst[0, j, b] += sign * vr
                dst[1, j, b] += sign * vi


@numba.njit(**_JIT)
def reduce_rhs(s, y, u, t, P, idr, idi):
    """The reduced right-hand side of ``s`` (n, 2, q, W): ``s_k`` on the kept rows, ``-(L_e d^-1 s_e)_a``
    on the axis rows (``u`` (ne, 2, q, W), ``t`` (m, 2, q, W) scratch; ``L_e`` times whole rows by one
    dense real product)."""
    y2, s2, u2, t2 = y.reshape(y.shape[0], -1), s.reshape(s.shape[0], -1), u.reshape(u.shape[0], -1), \
        t.reshape(t.shape[0], -1)
    L = y2.shape[1]
    for i in range(len(P.kpos)):
        y2[P.kpos[i]] = s2[P.korig[i]]
    for e in range(len(P.eorig)):
        _times(u[e], s[P.eorig[e]], idr[e], idi[e], 0)
    np.dot(P.Le, u2, t2)
    for a in range(len(P.apos)):
        r = P.apos[a]
        for c in range(L):
            y2[r, c] = -t2[a, c]


@numba.njit(**_JIT)
def recover(y, s, x, u, t, P, idr, idi):
    """The full solution from the reduced one: kept DOFs as solved, eliminated ones
    ``x_e = (s_e - (L_e^T p)_e) / d_e`` (``u`` (ne, 2, q, W), ``t`` (m, 2, q, W) scratch)."""
    y2, s2, x2, u2, t2 = y.reshape(y.shape[0], -1), s.reshape(s.shape[0], -1), x.reshape(x.shape[0], -1), \
        u.reshape(u.shape[0], -1), t.reshape(t.shape[0], -1)
    L = y2.shape[1]
    for i in range(len(P.kpos)):
        x2[P.korig[i]] = y2[P.kpos[i]]
    for a in range(len(P.apos)):
        t2[a] = y2[P.apos[a]]
    np.dot(P.LeT, t2, u2)
    for e in range(len(P.eorig)):
        o = P.eorig[e]
        for c in range(L):
            u2[e, c] = s2[o, c] - u2[e, c]
    for e in range(len(P.eorig)):
        _times(x[P.eorig[e]], u[e], idr[e], idi[e], 0)


@numba.njit(**_JIT)
def residual(x, R, s, t, g, cw, f0, P, cbr, cbi, dr, di, kr, ki):
    """``s = R - Z x`` with ``Z = B + L^T diag(k) L`` as a structured product (``L`` and ``L^T`` by dense
    real products; ``t`` (m, 2, q, W), ``g`` (n, 2, q, W), ``cw`` (2, W) scratch)."""
    x2, s2, t2, g2 = x.reshape(x.shape[0], -1), s.reshape(s.shape[0], -1), t.reshape(t.shape[0], -1), \
        g.reshape(g.shape[0], -1)
    w, R2 = x.shape[3], R.reshape(R.shape[0], -1)
    np.dot(P.L, x2, t2)
    for a in range(t.shape[0]):
        _times(t[a], t[a], kr[a, f0:f0 + w], ki[a, f0:f0 + w], 0)
    np.dot(P.LT, t2, g2)
    for i in range(s2.shape[0]):
        for c in range(s2.shape[1]):
            s2[i, c] = R2[i, c] - g2[i, c]
    for z in range(len(P.bv)):
        r, c, tt, v = P.korig[P.bi[z]], P.korig[P.bj[z]], P.bt[z], P.bv[z]
        for b in range(w):
            cw[0, b] = cbr[tt, f0 + b] * v
            cw[1, b] = cbi[tt, f0 + b] * v
        _times(s[r], x[c], cw[0], cw[1], -1.0)
    for e in range(len(P.eorig)):
        o = P.eorig[e]
        _times(s[o], x[o], dr[e, f0:f0 + w], di[e, f0:f0 + w], -1.0)


@numba.njit(**_JIT)
def z_norm_bound(f0, P, cbr, cbi, dr, di, kr, ki, rows, kabs, out):
    """``out[b]``: an upper bound of ``||Z||_inf`` at point ``f0 + b``, each row's sum of ``|term|``
    (``rows`` (n, W), ``kabs`` (m, W) scratch)."""
    w = rows.shape[1]
    rows[:] = 0.0
    for z in range(len(P.bv)):
        t, r, v = P.bt[z], P.korig[P.bi[z]], abs(P.bv[z])
        for b in range(w):
            rows[r, b] += v * np.sqrt(cbr[t, f0 + b] ** 2 + cbi[t, f0 + b] ** 2)
    for e in range(len(P.eorig)):
        r = P.eorig[e]
        for b in range(w):
            rows[r, b] += np.sqrt(dr[e, f0 + b] ** 2 + di[e, f0 + b] ** 2)
    for a in range(kabs.shape[0]):
        for b in range(w):
            kabs[a, b] = P.lrow[a] * np.sqrt(kr[a, f0 + b] ** 2 + ki[a, f0 + b] ** 2)
    for z in range(len(P.lv)):
        a, r, v = P.la[z], P.lj[z], abs(P.lv[z])
        for b in range(w):
            rows[r, b] += v * kabs[a, b]
    for b in range(w):
        out[b] = 0.0
    for r in range(rows.shape[0]):
        for b in range(w):
            out[b] = max(out[b], rows[r, b])


@numba.njit(**_JIT)
def backward_errors(x, R, s, f0, P, cbr, cbi, dr, di, kr, ki, omega, rows, kabs, zn, norms):
    """``omega[f0 + b]``: the largest over right-hand sides of ``||s||_inf / (|Z| ||x||_inf + ||R||_inf)``
    (``s = R - Z x``; 0 where a right-hand side and its residual are zero; ``norms`` (3, q, W) scratch:
    the three norms, row by row with the points innermost)."""
    n, q, w = x.shape[0], x.shape[2], x.shape[3]
    z_norm_bound(f0, P, cbr, cbi, dr, di, kr, ki, rows, kabs, zn)
    norms[:] = 0.0
    for i in range(n):
        for j in range(q):
            for b in range(w):
                norms[0, j, b] = max(norms[0, j, b], abs(s[i, 0, j, b]) + abs(s[i, 1, j, b]))
                norms[1, j, b] = max(norms[1, j, b], abs(x[i, 0, j, b]) + abs(x[i, 1, j, b]))
                norms[2, j, b] = max(norms[2, j, b], abs(R[i, 0, j, b]) + abs(R[i, 1, j, b]))
    for b in range(w):
        worst = 0.0
        for j in range(q):
            rs, xs, bs = norms[0, j, b], norms[1, j, b], norms[2, j, b]
            den = zn[b] * xs + bs
            if rs > 0.0:
                worst = max(worst, rs / den if den > 0.0 else np.inf)
            elif not np.isfinite(rs + den):
                worst = np.inf
        omega[f0 + b] = worst


@numba.njit(**_JIT)
def _load(R, Rt, dr, di, idr, idi, kr, ki, ikr, iki, f0):
    """The tile's right-hand sides (split), ``1/d`` and ``1/k``."""
    w = Rt.shape[3]
    nf, n, q = R.shape
    for i in range(n):
        for j in range(q):
            for b in range(w):
                z = R[min(f0 + b, nf - 1), i, j]         # a last tile past the points: the last point again
                Rt[i, 0, j, b] = z.real
                Rt[i, 1, j, b] = z.imag
    _reciprocal(dr, di, idr, idi, f0)
    _reciprocal(kr, ki, ikr, iki, f0)


@numba.njit(inline="always", **_JIT)
def _reciprocal(xr, xi, outr, outi, f0):
    """``1 / x`` of a tile's points (columns ``f0 ...``), split into real and imaginary parts."""
    for e in range(xr.shape[0]):
        for b in range(outr.shape[1]):
            a, c = xr[e, f0 + b], xi[e, f0 + b]
            den = 1.0 / (a * a + c * c)
            outr[e, b] = a * den
            outi[e, b] = -c * den


@numba.njit(**_JIT)
def run(P, cbr, cbi, dr, di, kr, ki, R, W, refine, t0, t1, X, omega):
    """``X[k] = Z_k^-1 R[k]`` at the points of tiles ``t0 .. t1 - 1`` (``W`` points each), with ``refine``
    steps of refinement; ``omega[k]`` the backward error (:func:`backward_errors`; inf where a pivot was
    zero or ``d`` vanished).

    Parameters
    ----------
    P : :class:`reduction.lowrank.Plan` arrays
    cbr, cbi : (T, nf) the kept block's coefficients; dr, di : (ne, nf) the diagonal; kr, ki : (m, nf) the axes'
    R : (nf, n, q) complex128; X : (nf, n, q) complex128 (out); omega : (tiles * W,) (out)
    (the coefficient arrays padded to ``tiles * W`` points)
    W : int, points per tile. The inner loops read it from the arrays' shapes: a run-time trip count,
    which LLVM's loop vectorizer makes SIMD (with its alias checks); a compile-time constant is unrolled
    into scalar code instead.
    """
    nf, n, q = R.shape
    N, ne, m = len(P.zlo), dr.shape[0], kr.shape[0]
    Ar, Ai = np.empty((N, N, W)), np.empty((N, N, W))
    tcr, tci = np.empty((N, W)), np.empty((N, W))
    acr, aci, cw = np.empty(W), np.empty(W), np.empty((2, W))
    ikr, iki, idr, idi = np.empty((m, W)), np.empty((m, W)), np.empty((ne, W)), np.empty((ne, W))
    nz = np.zeros((N, N), dtype=np.bool_)
    y = np.empty((N, 2, q, W))
    Rt, x, s, dx = np.empty((n, 2, q, W)), np.empty((n, 2, q, W)), np.empty((n, 2, q, W)), np.empty((n, 2, q, W))
    t, u = np.empty((m, 2, q, W)), np.empty((ne, 2, q, W))
    flags = np.zeros(W, dtype=np.int64)
    rows, zn, norms = np.empty((n, W)), np.empty(W), np.empty((3, q, W))
    npairs, big_r, big_c = len(P.hrows), np.max(np.diff(P.hrp)), np.max(np.diff(P.hcp))
    Hr, Hi, hg, ho = np.empty((npairs, W)), np.empty((npairs, W)), np.empty(big_c * 2 * W), np.empty(big_r * 2 * W)
    for tile in range(t0, t1):
        f0 = tile * W
        _load(R, Rt, dr, di, idr, idi, kr, ki, ikr, iki, f0)
        h_tile(P, idr, idi, Hr, Hi, hg, ho)
        build(Ar, Ai, f0, P, cbr, cbi, Hr, Hi, ikr, iki, acr, aci)
        flags[:] = 0
        factor(Ar, Ai, tcr, tci, nz, P.cend, flags)
        reduce_rhs(Rt, y, u, t, P, idr, idi)
        solve(Ar, Ai, nz, y, P.cend)
        recover(y, Rt, x, u, t, P, idr, idi)
        for _ in range(refine):
            residual(x, Rt, s, t, dx, cw, f0, P, cbr, cbi, dr, di, kr, ki)
            reduce_rhs(s, y, u, t, P, idr, idi)
            solve(Ar, Ai, nz, y, P.cend)
            recover(y, s, dx, u, t, P, idr, idi)
            x += dx
        residual(x, Rt, s, t, dx, cw, f0, P, cbr, cbi, dr, di, kr, ki)
        backward_errors(x, Rt, s, f0, P, cbr, cbi, dr, di, kr, ki, omega, rows, t[:, 0, 0], zn, norms)
        for b in range(min(W, nf - f0)):
            if flags[b] or not (np.isfinite(idr[:, b]).all() and np.isfinite(idi[:, b]).all()
                                and np.isfinite(ikr[:, b]).all() and np.isfinite(iki[:, b]).all()):
                omega[f0 + b] = np.inf
            for i in range(n):
                for j in range(q):
                    X[f0 + b, i, j] = complex(x[i, 0, j, b], x[i, 1, j, b])
