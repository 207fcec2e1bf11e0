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
def build(Ar, Ai, f0, P, cbr, cbi, idr, idi, ikr, iki, acr, aci):
    """The lower triangle of the reduced (complex symmetric) matrix of the tile:
    ``[[B_kk, L_k^T], [L_k, -(diag(1/k) + H)]]`` with ``H = L_e diag(1/d) L_e^T``, zero elsewhere in the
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
            acr[b] = 0.0
            aci[b] = 0.0
        for s in range(P.hp[h], P.hp[h + 1]):
            e, v = P.he[s], P.hv[s]
            for b in range(w):
                acr[b] -= v * idr[e, b]
                aci[b] -= v * idi[e, b]
        _lower(Ar, Ai, apos[P.ha[h]], apos[P.hb[h]], acr, aci)
    for a in range(len(apos)):
        r = apos[a]
        for b in range(w):
            Ar[r, r, b] -= ikr[a, b]
            Ai[r, r, b] -= iki[a, b]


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
def solve(Ar, Ai, nz, yr, yi, cend):
    """``y = A^-1 y`` with the factors of :func:`factor` (``y`` (N, q, W))."""
    N, q, w = yr.shape[0], yr.shape[1], yr.shape[2]
    for k in range(N):
        for i in range(k + 1, cend[k]):
            if not nz[i, k]:
                continue
            for j in range(q):
                for b in range(w):
                    lr, li = Ar[i, k, b], Ai[i, k, b]
                    yr[i, j, b] -= lr * yr[k, j, b] - li * yi[k, j, b]
                    yi[i, j, b] -= lr * yi[k, j, b] + li * yr[k, j, b]
    for k in range(N):
        for j in range(q):
            for b in range(w):
                dr, di = Ar[k, k, b], Ai[k, k, b]
                den = 1.0 / (dr * dr + di * di)
                xr, xi = yr[k, j, b], yi[k, j, b]
                yr[k, j, b] = (xr * dr + xi * di) * den
                yi[k, j, b] = (xi * dr - xr * di) * den
    for k in range(N - 1, -1, -1):
        for i in range(k + 1, cend[k]):
            if not nz[i, k]:
                continue
            for j in range(q):
                for b in range(w):
                    lr, li = Ar[i, k, b], Ai[i, k, b]
                    yr[k, j, b] -= lr * yr[i, j, b] - li * yi[i, j, b]
                    yi[k, j, b] -= lr * yi[i, j, b] + li * yr[i, j, b]


@numba.njit(**_JIT)
def reduce_rhs(sr, si, yr, yi, tr, ti, P, idr, idi):
    """The reduced right-hand side of ``s`` (n, q, W): ``s_k`` on the kept rows,
    ``-(L_e d^-1 s_e)_a`` on the axis rows (``t`` (m, q, W) scratch)."""
    w = sr.shape[2]
    q = sr.shape[1]
    for i in range(len(P.kpos)):
        for j in range(q):
            for b in range(w):
                yr[P.kpos[i], j, b] = sr[P.korig[i], j, b]
                yi[P.kpos[i], j, b] = si[P.korig[i], j, b]
    tr[:] = 0.0
    ti[:] = 0.0
    for s in range(len(P.lev)):
        a, e, v = P.lea[s], P.lee[s], P.lev[s]
        o = P.eorig[e]
        for j in range(q):
            for b in range(w):
                xr, xi = sr[o, j, b], si[o, j, b]
                tr[a, j, b] += v * (xr * idr[e, b] - xi * idi[e, b])
                ti[a, j, b] += v * (xr * idi[e, b] + xi * idr[e, b])
    for a in range(len(P.apos)):
        r = P.apos[a]
        for j in range(q):
            for b in range(w):
                yr[r, j, b] = -tr[a, j, b]
                yi[r, j, b] = -ti[a, j, b]


@numba.njit(**_JIT)
def recover(yr, yi, sr, si, xr, xi, ur, ui, P, idr, idi):
    """The full solution from the reduced one: kept DOFs as solved, eliminated ones
    ``x_e = (s_e - (L_e^T p)_e) / d_e`` (``u`` (ne, q, W) scratch)."""
    w = sr.shape[2]
    q = sr.shape[1]
    for i in range(len(P.kpos)):
        for j in range(q):
            for b in range(w):
                xr[P.korig[i], j, b] = yr[P.kpos[i], j, b]
                xi[P.korig[i], j, b] = yi[P.kpos[i], j, b]
    ur[:] = 0.0
    ui[:] = 0.0
    for s in range(len(P.lev)):
        r, e, v = P.apos[P.lea[s]], P.lee[s], P.lev[s]
        for j in range(q):
            for b in range(w):
                ur[e, j, b] += v * yr[r, j, b]
                ui[e, j, b] += v * yi[r, j, b]
    for e in range(len(P.eorig)):
        o = P.eorig[e]
        for j in range(q):
            for b in range(w):
                pr, pi = sr[o, j, b] - ur[e, j, b], si[o, j, b] - ui[e, j, b]
                xr[o, j, b] = pr * idr[e, b] - pi * idi[e, b]
                xi[o, j, b] = pr * idi[e, b] + pi * idr[e, b]


@numba.njit(**_JIT)
def residual(xr, xi, Rr, Ri, sr, si, tr, ti, f0, P, cbr, cbi, dr, di, kr, ki):
    """``s = R - Z x`` with ``Z = B + L^T diag(k) L`` as a structured product (``t`` (m, q, W) scratch)."""
    w = xr.shape[2]
    q = xr.shape[1]
    sr[:] = Rr
    si[:] = Ri
    for s in range(len(P.bv)):
        r, c, t, v = P.korig[P.bi[s]], P.korig[P.bj[s]], P.bt[s], P.bv[s]
        for j in range(q):
            for b in range(w):
                cr, ci = cbr[t, f0 + b] * v, cbi[t, f0 + b] * v
                sr[r, j, b] -= cr * xr[c, j, b] - ci * xi[c, j, b]
                si[r, j, b] -= cr * xi[c, j, b] + ci * xr[c, j, b]
    for e in range(len(P.eorig)):
        o = P.eorig[e]
        for j in range(q):
            for b in range(w):
                er, ei = dr[e, f0 + b], di[e, f0 + b]
                sr[o, j, b] -= er * xr[o, j, b] - ei * xi[o, j, b]
                si[o, j, b] -= er * xi[o, j, b] + ei * xr[o, j, b]
    tr[:] = 0.0
    ti[:] = 0.0
    for s in range(len(P.lv)):
        a, o, v = P.la[s], P.lj[s], P.lv[s]
        for j in range(q):
            for b in range(w):
                tr[a, j, b] += v * xr[o, j, b]
                ti[a, j, b] += v * xi[o, j, b]
    for a in range(tr.shape[0]):
        for j in range(q):
            for b in range(w):
                yr, yi = tr[a, j, b], ti[a, j, b]
                tr[a, j, b] = yr * kr[a, f0 + b] - yi * ki[a, f0 + b]
                ti[a, j, b] = yr * ki[a, f0 + b] + yi * kr[a, f0 + b]
    for s in range(len(P.lv)):
        a, o, v = P.la[s], P.lj[s], P.lv[s]
        for j in range(q):
            for b in range(w):
                sr[o, j, b] -= v * tr[a, j, b]
                si[o, j, b] -= v * ti[a, j, b]


@numba.njit(**_JIT)
def z_norm_bound(f0, P, cbr, cbi, dr, di, kr, ki, rows, out):
    """``out[b]``: an upper bound of ``||Z||_inf`` at point ``f0 + b``, each row's sum of ``|term|``
    (``rows`` (n, W) scratch)."""
    w = rows.shape[1]
    rows[:] = 0.0
    for s in range(len(P.bv)):
        t, r, v = P.bt[s], P.korig[P.bi[s]], abs(P.bv[s])
        for b in range(w):
            rows[r, b] += v * np.sqrt(cbr[t, f0 + b] ** 2 + cbi[t, f0 + b] ** 2)
    for e in range(len(P.eorig)):
        r = P.eorig[e]
        for b in range(w):
            rows[r, b] += np.sqrt(dr[e, f0 + b] ** 2 + di[e, f0 + b] ** 2)
    for s in range(len(P.lv)):
        a, r, v = P.la[s], P.lj[s], abs(P.lv[s]) * P.lrow[P.la[s]]
        for b in range(w):
            rows[r, b] += v * np.sqrt(kr[a, f0 + b] ** 2 + ki[a, f0 + b] ** 2)
    for b in range(w):
        out[b] = 0.0
    for r in range(rows.shape[0]):
        for b in range(w):
            out[b] = max(out[b], rows[r, b])


@numba.njit(**_JIT)
def backward_errors(xr, xi, Rr, Ri, sr, si, f0, P, cbr, cbi, dr, di, kr, ki, omega, rows, zn):
    """``omega[f0 + b]``: the largest over right-hand sides of ``||s||_inf / (|Z| ||x||_inf + ||R||_inf)``
    (``s = R - Z x``; 0 where a right-hand side and its residual are zero)."""
    w = xr.shape[2]
    n, q = xr.shape[0], xr.shape[1]
    z_norm_bound(f0, P, cbr, cbi, dr, di, kr, ki, rows, zn)
    for b in range(w):
        worst = 0.0
        for j in range(q):
            rs, xs, bs = 0.0, 0.0, 0.0
            for i in range(n):
                rs = max(rs, abs(sr[i, j, b]) + abs(si[i, j, b]))
                xs = max(xs, abs(xr[i, j, b]) + abs(xi[i, j, b]))
                bs = max(bs, abs(Rr[i, j, b]) + abs(Ri[i, j, b]))
            den = zn[b] * xs + bs
            if rs > 0.0:
                worst = max(worst, rs / den if den > 0.0 else np.inf)
            elif not np.isfinite(rs + den):
                worst = np.inf
        omega[f0 + b] = worst


@numba.njit(**_JIT)
def _load(R, Rr, Ri, dr, di, idr, idi, kr, ki, ikr, iki, f0):
    """The tile's right-hand sides (split), ``1/d`` and ``1/k``."""
    w = Rr.shape[2]
    n, q = R.shape[1], R.shape[2]
    for i in range(n):
        for j in range(q):
            for b in range(w):
                z = R[f0 + b, i, j]
                Rr[i, j, b] = z.real
                Ri[i, j, b] = z.imag
    for e in range(dr.shape[0]):
        for b in range(w):
            a, c = dr[e, f0 + b], di[e, f0 + b]
            den = 1.0 / (a * a + c * c)
            idr[e, b] = a * den
            idi[e, b] = -c * den
    for e in range(kr.shape[0]):
        for b in range(w):
            a, c = kr[e, f0 + b], ki[e, f0 + b]
            den = 1.0 / (a * a + c * c)
            ikr[e, b] = a * den
            iki[e, b] = -c * den


@numba.njit(**_JIT)
def run(P, cbr, cbi, dr, di, kr, ki, R, W, refine, t0, t1, X, omega):
    """``X[k] = Z_k^-1 R[k]`` at the points of tiles ``t0 .. t1 - 1`` (``W`` points each), with ``refine``
    steps of refinement; ``omega[k]`` the backward error (:func:`backward_errors`; inf where a pivot was
    zero or ``d`` vanished).

    Parameters
    ----------
    P : :class:`reduction.lowrank.Plan` arrays
    cbr, cbi : (T, nf) the kept block's coefficients; dr, di : (ne, nf) the diagonal; kr, ki : (m, nf) the axes'
    R : (nf, n, q) complex128 (nf a multiple of ``W``); X : (nf, n, q) complex128 (out); omega : (nf,) (out)
    W : int, points per tile. The inner loops read it from the arrays' shapes: a run-time trip count,
    which LLVM's loop vectorizer makes SIMD (with its alias checks); a compile-time constant is unrolled
    into scalar code instead.
    """
    nf, n, q = R.shape
    N, ne, m = len(P.zlo), dr.shape[0], kr.shape[0]
    Ar, Ai = np.empty((N, N, W)), np.empty((N, N, W))
    tcr, tci = np.empty((N, W)), np.empty((N, W))
    acr, aci = np.empty(W), np.empty(W)
    ikr, iki = np.empty((m, W)), np.empty((m, W))
    nz = np.zeros((N, N), dtype=np.bool_)
    yr, yi = np.empty((N, q, W)), np.empty((N, q, W))
    Rr, Ri, xr, xi = np.empty((n, q, W)), np.empty((n, q, W)), np.empty((n, q, W)), np.empty((n, q, W))
    sr, si, dxr, dxi = np.empty((n, q, W)), np.empty((n, q, W)), np.empty((n, q, W)), np.empty((n, q, W))
    tr, ti, ur, ui = np.empty((m, q, W)), np.empty((m, q, W)), np.empty((ne, q, W)), np.empty((ne, q, W))
    idr, idi = np.empty((ne, W)), np.empty((ne, W))
    flags = np.zeros(W, dtype=np.int64)
    rows, zn = np.empty((n, W)), np.empty(W)
    for tile in range(t0, t1):
        f0 = tile * W
        _load(R, Rr, Ri, dr, di, idr, idi, kr, ki, ikr, iki, f0)
        build(Ar, Ai, f0, P, cbr, cbi, idr, idi, ikr, iki, acr, aci)
        flags[:] = 0
        factor(Ar, Ai, tcr, tci, nz, P.cend, flags)
        reduce_rhs(Rr, Ri, yr, yi, tr, ti, P, idr, idi)
        solve(Ar, Ai, nz, yr, yi, P.cend)
        recover(yr, yi, Rr, Ri, xr, xi, ur, ui, P, idr, idi)
        for _ in range(refine):
            residual(xr, xi, Rr, Ri, sr, si, tr, ti, f0, P, cbr, cbi, dr, di, kr, ki)
            reduce_rhs(sr, si, yr, yi, tr, ti, P, idr, idi)
            solve(Ar, Ai, nz, yr, yi, P.cend)
            recover(yr, yi, sr, si, dxr, dxi, ur, ui, P, idr, idi)
            xr += dxr
            xi += dxi
        residual(xr, xi, Rr, Ri, sr, si, tr, ti, f0, P, cbr, cbi, dr, di, kr, ki)
        backward_errors(xr, xi, Rr, Ri, sr, si, f0, P, cbr, cbi, dr, di, kr, ki, omega, rows, zn)
        for b in range(W):
            if flags[b] or not (np.isfinite(idr[:, b]).all() and np.isfinite(idi[:, b]).all()
                                and np.isfinite(ikr[:, b]).all() and np.isfinite(iki[:, b]).all()):
                omega[f0 + b] = np.inf
            for i in range(n):
                for j in range(q):
                    X[f0 + b, i, j] = complex(xr[i, j, b], xi[i, j, b])
