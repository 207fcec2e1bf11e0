"""The compiled kernel of :mod:`reduction.bordered` (numba): bordered elimination of tiles of
``W`` points of one variant in lockstep, the innermost loops over the points.

A tile holds the real and imaginary parts of ``[[Z, R], [S, 0]]`` at ``w <= W`` points,
shape ``(n + p, n + q, W)``. Importing this module needs numba; :func:`reduction.bordered.kernel`
imports it when it can.
"""

from __future__ import annotations

import numba
import numpy as np

_JIT = {"nogil": True, "cache": True, "boundscheck": False}


@numba.njit(**_JIT)
def build_tile(xr, xi, v, f0, w, A, ar, ai, G, gr, gi, S):
    """The tile of variant ``v`` at points ``f0 .. f0 + w``: ``Z = sum_t a[t] A[t, v]``,
    ``R = sum_t g[t] G[t, v]`` (zero entries of the terms skipped), the rows of ``S`` below."""
    n, q, p = A.shape[2], G.shape[3], S.shape[0]
    for i in range(n):
        for j in range(n + q):
            for b in range(w):
                xr[i, j, b] = 0.0
                xi[i, j, b] = 0.0
        for t in range(A.shape[0]):
            for j in range(n):
                x = A[t, v, i, j]
                if x != 0.0:
                    for b in range(w):
                        xr[i, j, b] += ar[t, f0 + b] * x
                        xi[i, j, b] += ai[t, f0 + b] * x
        for t in range(G.shape[0]):
            for j in range(q):
                x = G[t, v, i, j]
                if x != 0.0:
                    for b in range(w):
                        xr[i, n + j, b] += gr[t, f0 + b] * x
                        xi[i, n + j, b] += gi[t, f0 + b] * x
    for i in range(p):
        for j in range(n + q):
            x = S[i, j] if j < n else 0.0
            for b in range(w):
                xr[n + i, j, b] = x
                xi[n + i, j, b] = 0.0


@numba.njit(**_JIT)
def pivot_step(xr, xi, k, n, w, flags):
    """Partial pivoting at step ``k``, point by point: the row of ``Z`` (``k .. n - 1``) with the
    largest ``|re| + |im|`` in column ``k`` swapped into row ``k``. A zero or non-finite column
    sets ``flags[b]`` (the point's system is singular) and a unit pivot, so the tile goes on."""
    Q = xr.shape[1]
    for b in range(w):
        pm = k
        vm = abs(xr[k, k, b]) + abs(xi[k, k, b])
        for i in range(k + 1, n):
            a = abs(xr[i, k, b]) + abs(xi[i, k, b])
            if a > vm:
                vm = a
                pm = i
        if not vm > 0.0 or not np.isfinite(vm):
            flags[b] = 1
            xr[k, k, b] = 1.0
            xi[k, k, b] = 0.0
        elif pm != k:
            for j in range(k, Q):
                t = xr[k, j, b]
                xr[k, j, b] = xr[pm, j, b]
                xr[pm, j, b] = t
                t = xi[k, j, b]
                xi[k, j, b] = xi[pm, j, b]
                xi[pm, j, b] = t


@numba.njit(**_JIT)
def eliminate_step(xr, xi, lr, li, k, w):
    """Eliminate column ``k`` below the pivot in every row (``Z``'s and ``S``'s); a row whose
    entry is zero at every point of the tile is left alone."""
    P, Q = xr.shape[0], xr.shape[1]
    for i in range(k + 1, P):
        nz = False
        for b in range(w):
            if xr[i, k, b] != 0.0 or xi[i, k, b] != 0.0:
                nz = True
                break
        if not nz:
            continue
        for b in range(w):
            dr = xr[k, k, b]
            di = xi[k, k, b]
            den = 1.0 / (dr * dr + di * di)
            yr = xr[i, k, b]
            yi = xi[i, k, b]
            lr[b] = (yr * dr + yi * di) * den
            li[b] = (yi * dr - yr * di) * den
        for j in range(k + 1, Q):
            for b in range(w):
                ur = xr[k, j, b]
                ui = xi[k, j, b]
                xr[i, j, b] -= lr[b] * ur - li[b] * ui
                xi[i, j, b] -= lr[b] * ui + li[b] * ur


@numba.njit(**_JIT)
def run(A, ar, ai, G, gr, gi, S, W, v0, v1, out, info):
    """``out[v, k] = S Z^-1 R`` for the variants ``v0 .. v1 - 1`` and every point; ``info[v, k]``
    is 1 where the system is singular (its ``out`` is then meaningless).

    Parameters
    ----------
    A : (T, nv, n, n) float64; ar, ai : (T, nf) float64 (the coefficients' parts)
    G : (Tg, nv, n, q) float64; gr, gi : (Tg, nf) float64
    S : (p, n) float64
    W : int, points per tile
    out : (nv, nf, p, q) complex128; info : (nv, nf) int64
    """
    n, q, p = A.shape[2], G.shape[3], S.shape[0]
    nf = ar.shape[1]
    xr = np.empty((n + p, n + q, W))
    xi = np.empty((n + p, n + q, W))
    lr = np.empty(W)
    li = np.empty(W)
    flags = np.zeros(W, dtype=np.int64)
    for v in range(v0, v1):
        for f0 in range(0, nf, W):
            w = min(W, nf - f0)
            build_tile(xr, xi, v, f0, w, A, ar, ai, G, gr, gi, S)
            flags[:] = 0
            for k in range(n):
                pivot_step(xr, xi, k, n, w, flags)
                eliminate_step(xr, xi, lr, li, k, w)
            for b in range(w):
                info[v, f0 + b] = flags[b]
                for i in range(p):
                    for j in range(q):
                        out[v, f0 + b, i, j] = -complex(xr[n + i, n + j, b], xi[n + i, n + j, b])
