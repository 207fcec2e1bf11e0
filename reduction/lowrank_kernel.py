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
#: Points per tile; the caller pads the points to a multiple of it. The inner loops read it from the
#: arrays' shape (a run-time trip count: LLVM's loop vectorizer, with its alias checks, then makes them
#: SIMD; a compile-time 16 is unrolled into scalar code instead).
WIDTH = 16


@numba.njit(**_JIT)
def build(Ar, Ai, f0, P, cbr, cbi, idr, idi, kr, ki):
    """The reduced matrix of the tile: kept rows ``[B_kk, L_k^T]``, axis rows
    ``k_a [L_k, -H] - I`` with ``H = L_e diag(1/d) L_e^T``; zero elsewhere in the span the
    factorization reads (from the previous group to the end of the next)."""
    w = Ar.shape[2]
    kpos, apos, lo, hi = P.kpos, P.apos, P.rlo, P.rhi
    for r in range(Ar.shape[0]):
        for c in range(P.zlo[r], P.cend[r]):
            for b in range(w):
                Ar[r, c, b] = 0.0
                Ai[r, c, b] = 0.0
    for s in range(len(P.bv)):
        r, c, t, v = kpos[P.bi[s]], kpos[P.bj[s]], P.bt[s], P.bv[s]
        for b in range(w):
            Ar[r, c, b] += cbr[t, f0 + b] * v
            Ai[r, c, b] += cbi[t, f0 + b] * v
    for s in range(len(P.lkv)):
        ra, ci, v = apos[P.lka[s]], kpos[P.lki[s]], P.lkv[s]
        for b in range(w):
            Ar[ci, ra, b] += v
            Ar[ra, ci, b] += v
    acr, aci = np.empty(WIDTH), np.empty(WIDTH)
    for h in range(len(P.ha)):
        acr[:] = 0.0
        aci[:] = 0.0
        for s in range(P.hp[h], P.hp[h + 1]):
            e, v = P.he[s], P.hv[s]
            for b in range(w):
                acr[b] += v * idr[e, b]
                aci[b] += v * idi[e, b]
        ra, rb = apos[P.ha[h]], apos[P.hb[h]]
        for b in range(w):
            Ar[ra, rb, b] -= acr[b]
            Ai[ra, rb, b] -= aci[b]
        if ra != rb:
            for b in range(w):
                Ar[rb, ra, b] -= acr[b]
                Ai[rb, ra, b] -= aci[b]
    for a in range(len(apos)):
        r = apos[a]
        for c in range(lo[r], hi[r]):
            for b in range(w):
                xr, xi = Ar[r, c, b], Ai[r, c, b]
                Ar[r, c, b] = xr * kr[a, f0 + b] - xi * ki[a, f0 + b]
                Ai[r, c, b] = xr * ki[a, f0 + b] + xi * kr[a, f0 + b]
        for b in range(w):
            Ar[r, r, b] -= 1.0


@numba.njit(**_JIT)
def factor(Ar, Ai, piv, nz, rend, cend, flags):
    """LU of the tile in place, block by block: at column ``k`` partial pivoting among the rows of
    ``k``'s group (``k .. rend[k]``, the largest ``|re| + |im|``), elimination of the rows below through
    the next group (``cend[k]``); multipliers kept below the diagonal, rows swapped right of ``k`` only
    (LINPACK order: :func:`solve` applies swaps and eliminations in turn). ``nz[i, k]``: some point has
    a non-zero multiplier. A zero or non-finite pivot sets ``flags[b]`` and a unit pivot."""
    w = Ar.shape[2]
    N = Ar.shape[0]
    for k in range(N):
        e = cend[k]
        for b in range(w):
            pm = k
            vm = abs(Ar[k, k, b]) + abs(Ai[k, k, b])
            for i in range(k + 1, rend[k]):
                a = abs(Ar[i, k, b]) + abs(Ai[i, k, b])
                if a > vm:
                    vm = a
                    pm = i
            piv[k, b] = pm
            if not vm > 0.0 or not np.isfinite(vm):
                flags[b] = 1
                Ar[k, k, b] = 1.0
                Ai[k, k, b] = 0.0
            elif pm != k:
                for j in range(k, e):
                    t = Ar[k, j, b]
                    Ar[k, j, b] = Ar[pm, j, b]
                    Ar[pm, j, b] = t
                    t = Ai[k, j, b]
                    Ai[k, j, b] = Ai[pm, j, b]
                    Ai[pm, j, b] = t
        for i in range(k + 1, e):
            any_ = False
            for b in range(w):
                if Ar[i, k, b] != 0.0 or Ai[i, k, b] != 0.0:
                    any_ = True
                    break
            nz[i, k] = any_
            if not any_:
                continue
            for b in range(w):
                dr, di = Ar[k, k, b], Ai[k, k, b]
                den = 1.0 / (dr * dr + di * di)
                yr, yi = Ar[i, k, b], Ai[i, k, b]
                Ar[i, k, b] = (yr * dr + yi * di) * den
                Ai[i, k, b] = (yi * dr - yr * di) * den
            for j in range(k + 1, e):
                for b in range(w):
                    lr, li = Ar[i, k, b], Ai[i, k, b]
                    ur, ui = Ar[k, j, b], Ai[k, j, b]
                    Ar[i, j, b] -= lr * ur - li * ui
                    Ai[i, j, b] -= lr * ui + li * ur


@numba.njit(**_JIT)
def solve(Ar, Ai, piv, nz, yr, yi, cend):
    """``y = A^-1 y`` with the factors of :func:`factor` (``y`` (N, q, W))."""
    w = yr.shape[2]
    N, q = yr.shape[0], yr.shape[1]
    for k in range(N):
        for b in range(w):
            p = piv[k, b]
            if p != k:
                for j in range(q):
                    t = yr[k, j, b]
                    yr[k, j, b] = yr[p, j, b]
                    yr[p, j, b] = t
                    t = yi[k, j, b]
                    yi[k, j, b] = yi[p, j, b]
                    yi[p, j, b] = t
        for i in range(k + 1, cend[k]):
            if not nz[i, k]:
                continue
            for j in range(q):
                for b in range(w):
                    lr, li = Ar[i, k, b], Ai[i, k, b]
                    yr[i, j, b] -= lr * yr[k, j, b] - li * yi[k, j, b]
                    yi[i, j, b] -= lr * yi[k, j, b] + li * yr[k, j, b]
    for k in range(N - 1, -1, -1):
        for c in range(k + 1, cend[k]):
            for j in range(q):
                for b in range(w):
                    ur, ui = Ar[k, c, b], Ai[k, c, b]
                    yr[k, j, b] -= ur * yr[c, j, b] - ui * yi[c, j, b]
                    yi[k, j, b] -= ur * yi[c, j, b] + ui * yr[c, j, b]
        for j in range(q):
            for b in range(w):
                dr, di = Ar[k, k, b], Ai[k, k, b]
                den = 1.0 / (dr * dr + di * di)
                xr, xi = yr[k, j, b], yi[k, j, b]
                yr[k, j, b] = (xr * dr + xi * di) * den
                yi[k, j, b] = (xi * dr - xr * di) * den


@numba.njit(**_JIT)
def reduce_rhs(sr, si, yr, yi, tr, ti, f0, P, idr, idi, kr, ki):
    """The reduced right-hand side of ``s`` (n, q, W): ``s_k`` on the kept rows,
    ``-k_a (L_e d^-1 s_e)_a`` on the axis rows (``t`` (m, q, W) scratch)."""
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
                xr, xi = tr[a, j, b], ti[a, j, b]
                yr[r, j, b] = -(xr * kr[a, f0 + b] - xi * ki[a, f0 + b])
                yi[r, j, b] = -(xr * ki[a, f0 + b] + xi * kr[a, f0 + b])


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
def _load(R, Rr, Ri, dr, di, idr, idi, f0):
    """The tile's right-hand sides (split) and ``1/d``."""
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


@numba.njit(**_JIT)
def run(P, cbr, cbi, dr, di, kr, ki, R, refine, t0, t1, X, omega):
    """``X[k] = Z_k^-1 R[k]`` at the points of tiles ``t0 .. t1 - 1`` (``W`` points each), with ``refine``
    steps of refinement; ``omega[k]`` the backward error (:func:`backward_errors`; inf where a pivot was
    zero or ``d`` vanished).

    Parameters
    ----------
    P : :class:`reduction.lowrank.Plan` arrays
    cbr, cbi : (T, nf) the kept block's coefficients; dr, di : (ne, nf) the diagonal; kr, ki : (m, nf) the axes'
    R : (nf, n, q) complex128; X : (nf, n, q) complex128 (out); omega : (nf,) float64 (out)
    """
    nf, n, q = R.shape
    W = WIDTH
    N, ne, m = len(P.rlo), dr.shape[0], kr.shape[0]
    Ar, Ai = np.empty((N, N, W)), np.empty((N, N, W))
    piv = np.empty((N, W), dtype=np.int64)
    nz = np.zeros((N, N), dtype=np.bool_)
    yr, yi = np.empty((N, q, W)), np.empty((N, q, W))
    Rr, Ri, xr, xi = np.empty((n, q, W)), np.empty((n, q, W)), np.empty((n, q, W)), np.empty((n, q, W))
    sr, si, dxr, dxi = np.empty((n, q, W)), np.empty((n, q, W)), np.empty((n, q, W)), np.empty((n, q, W))
    tr, ti, ur, ui = np.empty((m, q, W)), np.empty((m, q, W)), np.empty((ne, q, W)), np.empty((ne, q, W))
    idr, idi = np.empty((ne, W)), np.empty((ne, W))
    flags = np.zeros(W, dtype=np.int64)
    rows, zn = np.empty((n, WIDTH)), np.empty(WIDTH)
    for tile in range(t0, t1):
        f0 = tile * W
        _load(R, Rr, Ri, dr, di, idr, idi, f0)
        build(Ar, Ai, f0, P, cbr, cbi, idr, idi, kr, ki)
        flags[:] = 0
        factor(Ar, Ai, piv, nz, P.rend, P.cend, flags)
        reduce_rhs(Rr, Ri, yr, yi, tr, ti, f0, P, idr, idi, kr, ki)
        solve(Ar, Ai, piv, nz, yr, yi, P.cend)
        recover(yr, yi, Rr, Ri, xr, xi, ur, ui, P, idr, idi)
        for _ in range(refine):
            residual(xr, xi, Rr, Ri, sr, si, tr, ti, f0, P, cbr, cbi, dr, di, kr, ki)
            reduce_rhs(sr, si, yr, yi, tr, ti, f0, P, idr, idi, kr, ki)
            solve(Ar, Ai, piv, nz, yr, yi, P.cend)
            recover(yr, yi, sr, si, dxr, dxi, ur, ui, P, idr, idi)
            xr += dxr
            xi += dxi
        residual(xr, xi, Rr, Ri, sr, si, tr, ti, f0, P, cbr, cbi, dr, di, kr, ki)
        backward_errors(xr, xi, Rr, Ri, sr, si, f0, P, cbr, cbi, dr, di, kr, ki, omega, rows, zn)
        for b in range(W):
            if flags[b] or not np.isfinite(idr[:, b]).all() or not np.isfinite(idi[:, b]).all():
                omega[f0 + b] = np.inf
            for i in range(n):
                for j in range(q):
                    X[f0 + b, i, j] = complex(xr[i, j, b], xi[i, j, b])
