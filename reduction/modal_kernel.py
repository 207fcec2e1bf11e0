"""The compiled kernels of :mod:`reduction.norms` and :mod:`reduction.modal_peaks` (numba): on a modal
form ``G(i w) = sum_k K_k / (i w - lambda_k) + D``, ``sigma_max`` on a whole grid in one call, and the
safeguarded Newton steps of :func:`reduction.modal_peaks.newton_peaks` for every candidate in one call.

The same arithmetic as the numpy code they replace (which stays the fallback without numba): the
grid's ``sigma_max`` from the largest eigenvalue of the smaller Gram matrix in closed form (at most
3 x 3), the Newton steps' ``(mu, mu', mu'')`` from the closed-form derivatives and one Hermitian
eigendecomposition per point. What they save is the interpreter: tens of numpy calls on tiny arrays
per step. Importing this module needs numba; :func:`reduction.modal_peaks.kernel` imports it when
it can.
"""

from __future__ import annotations

import numba
import numpy as np

_JIT = {"nogil": True, "cache": True, "boundscheck": False}


@numba.njit(**_JIT)
def _largest_eig(a00, a11, a22, a01, a02, a12, k):
    """The largest eigenvalue of the Hermitian ``k x k`` (``k <= 3``) matrix with these entries, in
    closed form (``k = 3``: Smith's trigonometric form), as :func:`reduction.norms.sigma_max`."""
    if k == 1:
        return a00
    if k == 2:
        return 0.5 * (a00 + a11) + np.sqrt(0.25 * (a00 - a11) ** 2 + (a01.real ** 2 + a01.imag ** 2))
    q = (a00 + a11 + a22) / 3
    a, b, c = a00 - q, a11 - q, a22 - q
    dd = a01.real ** 2 + a01.imag ** 2
    ee = a02.real ** 2 + a02.imag ** 2
    ff = a12.real ** 2 + a12.imag ** 2
    pp = np.sqrt(max((a * a + b * b + c * c + 2 * (dd + ee + ff)) / 6, 0.0))
    det = a * b * c + 2 * (a01 * a12 * np.conj(a02)).real - a * ff - b * ee - c * dd
    safe = pp if pp > 0 else 1.0
    r = min(max(det / (2 * safe ** 3), -1.0), 1.0)
    return q + 2 * pp * np.cos(np.arccos(r) / 3)


@numba.njit(**_JIT)
def _kind(lam, K, k, tol):
    """How mode ``k`` enters :func:`grid_smax`: 1 when mode ``k + 1`` is its conjugate (the eigenvalue
    exactly, the residue to ``tol`` of the largest entry: a real system's pair, rounded), 3 when it is
    real with a real residue (to ``tol``), 0 else."""
    n, pm = K.shape
    big2 = 0.0                           # squared magnitudes: no square root per entry
    for j in range(pm):
        big2 = max(big2, K[k, j].real ** 2 + K[k, j].imag ** 2)
    lim2 = tol * tol * big2
    if lam[k].imag > 0 and k + 1 < n and lam[k + 1] == np.conj(lam[k]):
        for j in range(pm):
            e = K[k + 1, j] - np.conj(K[k, j])
            if e.real ** 2 + e.imag ** 2 > lim2:
                return 0
        return 1
    if lam[k].imag == 0:
        for j in range(pm):
            if K[k, j].imag ** 2 > lim2:
                return 0
        return 3
    return 0


@numba.njit(**_JIT)
def grid_smax(lam, K, D, w, tol, out):
    """``out[f] = sigma_max(G(i w[f]))`` for ``min(p, m) <= 3``: ``G`` (entry ``(i, j)`` at column
    ``i m + j`` of ``K``) accumulated mode by mode with the innermost loop over the frequencies (real
    and imaginary parts apart), then the closed form point by point.

    A real system's modes (:func:`_kind`) take half the work: a conjugate pair adds
    ``(r_1 + r_2) Re K + i (r_1 - r_2) Im K`` (``r_1, r_2`` the two resolvents, ``K`` the residues
    averaged to exact conjugates), a real mode ``r Re K``; other modes ``r K``."""
    n, pm = K.shape
    p, m = D.shape
    nf = w.shape[0]
    Gr = np.empty((pm, nf))
    Gi = np.empty((pm, nf))
    rr = np.empty(nf)
    ri = np.empty(nf)
    qr = np.empty(nf)
    qi = np.empty(nf)
    for j in range(pm):
        for f in range(nf):
            Gr[j, f] = D[j // m, j % m].real
            Gi[j, f] = D[j // m, j % m].imag
    k = 0
    while k < n:
        kind = _kind(lam, K, k, tol)
        a = -lam[k].real
        li = lam[k].imag
        if kind == 1:
            for f in range(nf):              # r_1 + r_2 = (rr, ri), i (r_1 - r_2) = (qr, qi)
                b1 = w[f] - li
                b2 = w[f] + li
                d1 = 1.0 / (a * a + b1 * b1)
                d2 = 1.0 / (a * a + b2 * b2)
                rr[f] = a * (d1 + d2)
                ri[f] = -(b1 * d1 + b2 * d2)
                qr[f] = b1 * d1 - b2 * d2
                qi[f] = a * (d1 - d2)
            for j in range(pm):
                c = 0.5 * (K[k, j] + np.conj(K[k + 1, j]))
                kr = c.real
                ki = c.imag
                for f in range(nf):
                    Gr[j, f] += rr[f] * kr + qr[f] * ki
                    Gi[j, f] += ri[f] * kr + qi[f] * ki
            k += 2
            continue
        for f in range(nf):              # 1 / (i w - lam) = (a - i b) / (a^2 + b^2)
            b = w[f] - li
            den = 1.0 / (a * a + b * b)
            rr[f] = a * den
            ri[f] = -b * den
        for j in range(pm):
            kr = K[k, j].real
            ki = K[k, j].imag
            if kind == 3:
                for f in range(nf):
                    Gr[j, f] += rr[f] * kr
                    Gi[j, f] += ri[f] * kr
            else:
                for f in range(nf):
                    Gr[j, f] += rr[f] * kr - ri[f] * ki
                    Gi[j, f] += rr[f] * ki + ri[f] * kr
        k += 1
    _gram_smax(Gr, Gi, p, m, out)


@numba.njit(**_JIT)
def _gram_smax(Gr, Gi, p, m, out):
    """``out[f] = sigma_max`` of ``G`` (``Gr + i Gi``, entry ``(i, j)`` in row ``i m + j``, column ``f``)
    from the smaller Gram matrix's largest eigenvalue in closed form (:func:`_largest_eig`)."""
    nf = Gr.shape[1]
    cols = m <= p                        # the smaller Gram matrix: G^H G, else G G^H
    k = m if cols else p
    other = p if cols else m
    gr = np.zeros((9, nf))               # its entries (u, v), u <= v, at every frequency
    gi = np.zeros((9, nf))
    for u in range(k):
        for v in range(u, k):
            e = 3 * u + v
            for t in range(other):
                iu = t * m + u if cols else u * m + t
                iv = t * m + v if cols else v * m + t
                for f in range(nf):      # conj(x) y (G^H G) or x conj(y) (G G^H)
                    xr, xi, yr, yi = Gr[iu, f], Gi[iu, f], Gr[iv, f], Gi[iv, f]
                    gr[e, f] += xr * yr + xi * yi
                    gi[e, f] += (xr * yi - xi * yr) if cols else (xi * yr - xr * yi)
    for f in range(nf):
        lam = _largest_eig(gr[0, f], gr[4, f], gr[8, f], complex(gr[1, f], gi[1, f]),
                           complex(gr[2, f], gi[2, f]), complex(gr[5, f], gi[5, f]), k)
        out[f] = np.sqrt(max(lam, 0.0))


@numba.njit(**_JIT)
def _mu_point(lam, K, D, w):
    """``(mu, mu', mu'')`` of ``mu = sigma_max(G(i w))^2`` at one ``w``, as
    :func:`reduction.modal_peaks.modal_mu` (``mu''`` NaN where the largest value is multiple)."""
    n = lam.shape[0]
    p, m = D.shape
    swap = p < m                         # work on G^T: the smaller Gram matrix
    P, M = (m, p) if swap else (p, m)
    pm = p * m
    T0 = np.zeros(pm, np.complex128)       # G - D, G', G'' entry by entry, in the order of K's columns
    T1 = np.zeros(pm, np.complex128)
    T2 = np.zeros(pm, np.complex128)
    for k in range(n):
        zr, zi = -lam[k].real, w - lam[k].imag       # i w - lam_k
        g = 1.0 / (zr * zr + zi * zi)
        r = complex(zr * g, -zi * g)
        r2 = r * r
        c1 = -1j * r2
        c2 = -2.0 * r2 * r
        for t in range(pm):
            x = K[k, t]
            T0[t] += r * x
            T1[t] += c1 * x
            T2[t] += c2 * x
    S0 = np.empty((P, M), np.complex128)
    S1 = np.empty((P, M), np.complex128)
    S2 = np.empty((P, M), np.complex128)
    for i in range(p):
        for j in range(m):
            a, b = (j, i) if swap else (i, j)
            t = i * m + j
            S0[a, b], S1[a, b], S2[a, b] = D[i, j] + T0[t], T1[t], T2[t]
    gram = np.conj(S0.T) @ S0
    mu, X = np.linalg.eigh(gram)
    x1 = np.ascontiguousarray(X[:, M - 1])
    y, y1, y2 = S0 @ x1, S1 @ x1, S2 @ x1
    d1 = 2.0 * np.sum(np.conj(y) * y1).real
    d2 = 2.0 * (np.sum(np.conj(y) * y2).real + np.sum(y1.real ** 2 + y1.imag ** 2))
    top = mu[M - 1]
    extra = 0.0
    for j in range(M - 1):
        gap = top - mu[j]
        if not gap > 1e-12 * abs(top):
            return top, d1, np.nan
        xj = np.ascontiguousarray(X[:, j])
        cross = np.sum(np.conj(S0 @ xj) * y1) + np.sum(np.conj(S1 @ xj) * y)
        extra += (cross.real ** 2 + cross.imag ** 2) / gap
    return top, d1, d2 + 2.0 * extra


@numba.njit(**_JIT)
def newton(lam, K, D, a, b, x, bx, bv, done, vtol, predict, steps):
    """The safeguarded Newton steps of :func:`reduction.modal_peaks.newton_peaks`, candidate by
    candidate (each is independent of the others), in place on the brackets ``a, b``, the points
    ``x``, the best points and values ``bx, bv`` and ``done``."""
    for c in range(x.shape[0]):
        for _ in range(steps):
            mu, d1, d2 = _mu_point(lam, K, D, x[c])
            s = np.sqrt(max(mu, 0.0))
            better = s >= bv[c]
            if better:
                bx[c], bv[c] = x[c], s
            if d1 > 0:
                a[c] = max(a[c], x[c])
            else:
                b[c] = min(b[c], x[c])
            concave = d2 < 0                   # False for NaN
            step = -d1 / d2 if concave else 0.0
            gain = d1 * d1 / (-2.0 * d2) if concave else np.inf
            xn = x[c] + step
            bisect = (not concave) or xn <= a[c] or xn >= b[c]
            settled = concave and better
            done_here = settled and gain <= vtol * mu
            jump = settled and not done_here and not bisect and gain <= predict * mu
            if jump:
                bx[c], bv[c] = xn, np.sqrt(mu + gain)
            x[c] = np.sqrt(a[c] * b[c]) if bisect else xn
            if done_here or jump:
                done[c] = True
                break


@numba.njit(**_JIT)
def floor_worst(w_peak, poles, V, W, CV, WB, dA, dB, dC):
    """``max_w sigma_max(|C_r R| (dA |R B_r| + dB) + dC |R B_r|)``, ``R = V diag(1 / (i w - poles)) W``, over
    ``w`` the poles' ``|Im|`` and ``w_peak`` (when finite), for at most 3 inputs or outputs:
    :func:`reduction.rounding.roundoff_floor`'s modal case. The resolvent's products for all
    frequencies at once (two complex BLAS products), then frequency by frequency."""
    k, m = WB.shape
    p = CV.shape[0]
    w = np.empty(k + 1)
    for l in range(k):
        w[l] = abs(poles[l].imag)
    w[k] = w_peak if np.isfinite(w_peak) else w[0]
    w = np.unique(w)
    nf = w.shape[0]
    dWB = np.empty((k, nf * m), np.complex128)     # diag(d_f) W B for every f, side by side
    dCV = np.empty((nf * p, k), np.complex128)     # C V diag(d_f), stacked
    for f in range(nf):
        for l in range(k):
            d = 1.0 / (1j * w[f] - poles[l])
            for j in range(m):
                dWB[l, f * m + j] = d * WB[l, j]
            for i in range(p):
                dCV[f * p + i, l] = CV[i, l] * d
    RB = np.abs(np.dot(V, dWB))                    # |R B_r| for every f: (k, nf m)
    CR = np.abs(np.dot(dCV, W))                    # |C_r R|: (nf p, k)
    Y = np.dot(dA, RB)
    Z = np.dot(dC, RB)
    X = np.empty((p, m))
    g = np.empty(9)
    cols = m <= p
    q = m if cols else p
    other = p if cols else m
    worst = 0.0
    for f in range(nf):
        for i in range(p):                          # X = CR (dA RB + dB) + dC RB at this f
            for j in range(m):
                s = Z[i, f * m + j]
                for l in range(k):
                    s += CR[f * p + i, l] * (Y[l, f * m + j] + dB[l, j])
                X[i, j] = s
        g[:] = 0.0
        for u in range(q):
            for v in range(u, q):
                s = 0.0
                for t in range(other):
                    s += X[t, u] * X[t, v] if cols else X[u, t] * X[v, t]
                g[3 * u + v] = s
        lam = _largest_eig(g[0], g[4], g[8], complex(g[1]), complex(g[2]), complex(g[5]), q)
        worst = max(worst, np.sqrt(max(lam, 0.0)))
    return worst


@numba.njit(**_JIT)
def modal_gramians(lam, role, S, U):
    """Both Gramians in the real modal coordinates, as :func:`reduction.gramians.modal_factors` forms
    them with numpy, from ``S = W B (W B)^H`` and ``U = (C V)^H C V`` (overwritten):
    ``P~_ij = -S_ij / (lam_i + conj lam_j)`` and ``Q~_ij = -U_ij / (conj lam_i + lam_j)`` (one reciprocal for
    both), turned into the real coordinates by ``M X M^H`` (the 2 x 2 blocks ``h [[1, 1], [i, -i]]`` on
    the pairs, ``h = 1`` for ``P``, ``1/2`` for ``Q``; ``role`` 1 and 2 the pair's first and second index,
    0 a real mode), real part. Only the upper triangle, which is all the pivoted Cholesky reads (the
    lower stays zero)."""
    n = lam.shape[0]
    for i in range(n):
        a, b = lam[i].real, lam[i].imag
        for j in range(i, n):                # d = 1 / (-lam_i - conj lam_j) = conj(z) / |z|^2
            zr = -a - lam[j].real
            zi = -b + lam[j].imag
            g = 1.0 / (zr * zr + zi * zi)
            dr, di = zr * g, -zi * g
            s, u = S[i, j], U[i, j]
            S[i, j] = complex(s.real * dr - s.imag * di, s.real * di + s.imag * dr)
            U[i, j] = complex(u.real * dr + u.imag * di, u.imag * dr - u.real * di)
    return _to_real_upper(S, role, 1.0), _to_real_upper(U, role, 0.5)


@numba.njit(**_JIT, inline="always")   # not inlined, it ran 3x slower from numba's cache
def _to_real_upper(X, role, h):
    """The upper triangle of ``Re(M X M^H)`` from that of the Hermitian ``X``, ``M`` the pairs' blocks
    ``h [[1, 1], [i, -i]]`` (1 on a real mode): :func:`modal_gramians`' last stage, block by block."""
    n = X.shape[0]
    Z = np.zeros((n, n))
    yr = np.empty(2)
    yi = np.empty(2)
    i = 0
    while i < n:
        ni = 2 if role[i] == 1 else 1
        j = i
        while j < n:
            nj = 2 if role[j] == 1 else 1
            for a in range(ni):
                for b in range(nj):          # rows: h (x_a + x_b), i h (x_a - x_b)
                    c = j + b
                    r0, i0 = X[i, c].real, X[i, c].imag
                    if ni == 1:
                        yr[b], yi[b] = r0, i0
                        continue
                    if i + 1 <= c:
                        r1, i1 = X[i + 1, c].real, X[i + 1, c].imag
                    else:                    # the diagonal block's lower entry: the upper one's conjugate
                        r1, i1 = X[c, i + 1].real, -X[c, i + 1].imag
                    if a == 0:
                        yr[b], yi[b] = h * (r0 + r1), h * (i0 + i1)
                    else:
                        yr[b], yi[b] = -h * (i0 - i1), h * (r0 - r1)
                row = i + a                  # columns: h (Re y_a + Re y_b), h (Im y_a - Im y_b)
                if nj == 2:
                    if row <= j:
                        Z[row, j] = h * (yr[0] + yr[1])
                    if row <= j + 1:
                        Z[row, j + 1] = h * (yi[0] - yi[1])
                elif row <= j:
                    Z[row, j] = yr[0]
            j += nj
        i += ni
    return Z




@numba.njit(**_JIT)
def modal_complex(X, pairs, h, sign, by_rows):
    """The real modal coordinates' columns (or rows, ``by_rows``) of ``X`` turned complex, as
    :meth:`reduction.gramians.RealModal.right` and ``left``: on a pair ``(a, a + 1)``
    ``h (x_a + sign i x_b)`` and ``h (x_a - sign i x_b)``, the others as they are."""
    Y = X.astype(np.complex128)
    q = X.shape[1] if by_rows else X.shape[0]
    for a in pairs:
        for t in range(q):
            xa, xb = (X[a, t], X[a + 1, t]) if by_rows else (X[t, a], X[t, a + 1])
            ya, yb = complex(h * xa, sign * h * xb), complex(h * xa, -sign * h * xb)
            if by_rows:
                Y[a, t], Y[a + 1, t] = ya, yb
            else:
                Y[t, a], Y[t, a + 1] = ya, yb
    return Y


@numba.njit(**_JIT)
def pivoted_rows(U, piv, rank):
    """``L`` with ``L[piv - 1] = triu(U[:rank]).T``: the factor of ``P = L L^T`` from LAPACK ``dpstrf``'s
    (upper, 1-based pivots), as :func:`reduction.gramians._pivoted_factor`."""
    n = U.shape[0]
    L = np.zeros((n, rank))
    for i in range(n):
        row = piv[i] - 1
        for j in range(min(i + 1, rank)):
            L[row, j] = U[j, i]
    return L


@numba.njit(**_JIT)
def vector_norms(Vr, Wr, pairs):
    """``(||v_k||, ||w_k||)`` of the complex eigenvectors and of the rows of their inverse from the real
    ones, as :meth:`reduction.gramians.RealModal.vector_norms` (a pair: the sum of the squared norms,
    for ``w`` a quarter of it)."""
    n = Vr.shape[0]
    v2, w2 = np.zeros(n), np.zeros(n)
    for i in range(n):
        for k in range(n):
            v2[k] += Vr[i, k] * Vr[i, k]
            w2[i] += Wr[i, k] * Wr[i, k]
    for a in pairs:
        v2[a] = v2[a + 1] = v2[a] + v2[a + 1]
        w2[a] = w2[a + 1] = 0.25 * (w2[a] + w2[a + 1])
    return np.sqrt(v2), np.sqrt(w2)


@numba.njit(**_JIT)
def mode_peak_sums(lam, CV, WB, vnorm, wnorm):
    """``(sum_k ||C v_k|| ||w_k|| / |Re lam_k|, sum_k ||w_k B|| ||v_k|| / |Re lam_k|)``: the bounds of
    ``||C R(i w)||`` and ``||R(i w) B||`` over all ``w`` of :func:`reduction.rounding.bound_uncertainty`."""
    p, n = CV.shape
    m = WB.shape[1]
    a = b = 0.0
    for k in range(n):
        c2 = 0.0
        for i in range(p):
            c2 += CV[i, k].real ** 2 + CV[i, k].imag ** 2
        b2 = 0.0
        for j in range(m):
            b2 += WB[k, j].real ** 2 + WB[k, j].imag ** 2
        re = abs(lam[k].real)
        a += np.sqrt(c2) * wnorm[k] / re
        b += np.sqrt(b2) * vnorm[k] / re
    return a, b


@numba.njit(**_JIT, inline="always")
def local_maxima(vals, count):
    """The indices of the local maxima of ``vals`` (ends included, ties kept), largest first (a stable
    order), at most ``count``: :func:`reduction.norms.local_maxima`."""
    n = vals.shape[0]
    idx = np.empty(n, np.int64)
    c = 0
    for i in range(n):
        if (i == 0 or vals[i] >= vals[i - 1]) and (i == n - 1 or vals[i] >= vals[i + 1]):
            idx[c] = i
            c += 1
    idx = idx[:c]
    order = np.argsort(-vals[idx], kind="mergesort")
    return idx[order[:count]]


@numba.njit(**_JIT)
def pole_grid(poles, per_decade, least, most):
    """The pole-anchored grid of :func:`reduction.norms._peak_grid` (no band, no given grid): ``count``
    log-spaced points (``per_decade`` a decade, between ``least`` and ``most``) from a tenth of the
    smallest nonzero pole magnitude to ten times the largest (numpy's ``linspace`` steps; the points
    equal numpy's to 1e-14, the rounding of ``exp`` and of a fused multiply-add), and every pole's
    positive imaginary part; sorted, repeats dropped."""
    n = poles.shape[0]
    small, large = np.inf, 0.0
    for k in range(n):
        a = np.hypot(poles[k].real, poles[k].imag)      # numpy's |z|
        if a > 0:
            small, large = min(small, a), max(large, a)
    if large == 0.0:                           # no nonzero pole
        small = large = 1.0
    lo, hi = np.log(small / 10), np.log(large * 10)
    count = min(max(int(np.ceil(per_decade * (hi - lo) / np.log(10.0))), least), most)
    step = (hi - lo) / (count - 1)
    g = np.empty(count + n)
    for i in range(count):
        g[i] = np.exp(i * step + lo)
    g[count - 1] = np.exp(hi)
    c = count
    for k in range(n):
        if poles[k].imag > 0:
            g[c] = poles[k].imag
            c += 1
    g = np.sort(g[:c])
    out = np.empty(c)
    u = 0
    for i in range(c):
        if i == 0 or g[i] != g[i - 1]:
            out[u] = g[i]
            u += 1
    return out[:u]


@numba.njit(**_JIT)
def grid_newton(lam, K, D, w, vals, count, margin, vtol, predict, steps):
    """From the grid values ``vals`` at ``w`` to the refined peaks, as :func:`reduction.norms.hinf_norm`
    does it on a modal form in numpy: the grid's local maxima (:func:`local_maxima`, at most ``count``,
    largest first), those at least ``margin`` of the largest kept, each bracketed by its neighbours on
    the grid and refined by :func:`newton`. Returns ``(x, value, lo, hi, done)`` as
    :func:`reduction.modal_peaks.newton_peaks`."""
    idx = local_maxima(vals, count)
    n = w.shape[0]
    top = 0.0
    for i in idx:
        top = max(top, vals[i])
    kept = 0
    for i in idx:
        kept += vals[i] >= margin * top
    a, b, x, bx, bv = np.empty(kept), np.empty(kept), np.empty(kept), np.empty(kept), np.empty(kept)
    done = np.zeros(kept, np.bool_)
    c = 0
    for i in idx:
        if vals[i] >= margin * top:
            a[c], b[c] = w[max(i - 1, 0)], w[min(i + 1, n - 1)]
            x[c], bx[c], bv[c] = w[i], w[i], vals[i]
            c += 1
    newton(lam, K, D, a, b, x, bx, bv, done, vtol, predict, steps)
    return bx, bv, a, b, done

_SFMIN1 = np.finfo(float).tiny / np.finfo(float).eps     # LAPACK's DLAMCH('S') / DLAMCH('P')
_SFMAX1 = 1.0 / _SFMIN1
_SAFE = 1e-140      # norms in (_SAFE, 1 / _SAFE): their squares are normal numbers, dgebal's guards idle


@numba.njit(**_JIT, fastmath={"reassoc", "contract"})     # the norms' sums vectorized
def balance(A):
    """``(S^-1 A S, s)``, ``S = diag(s)`` powers of 2: LAPACK ``dgebal``'s scaling (``job = 'S'``, LAPACK
    3.12: row and column 2-norms, radix 2, a step kept when it lowers their sum below 0.95 of it), sweep
    by sweep the same decisions (up to the rounding of the norms, summed here in vectorized order: the
    same powers of 2 on every matrix tried), on a C-ordered copy and its transpose (each norm one
    contiguous pass; ``dgebal`` makes four BLAS calls per state and sweep). ``s`` is empty when a row's or column's norm
    leaves ``(_SAFE, 1 / _SAFE)``, where ``dgebal``'s guards against overflow and underflow could act
    (they cannot inside: a norm bounds its largest entry from above, and from below within ``sqrt(n)``):
    the caller then takes ``dgebal`` itself."""
    n = A.shape[0]
    X = A.copy()
    XT = A.T.copy()
    s = np.ones(n)
    noconv = True
    while noconv:
        noconv = False
        for i in range(n):
            c2 = 0.0
            r2 = 0.0
            for k in range(n):                  # column i (row i of the transpose) and row i
                c2 += XT[i, k] * XT[i, k]
                r2 += X[i, k] * X[i, k]
            c, r = np.sqrt(c2), np.sqrt(r2)
            if not (_SAFE < c < 1.0 / _SAFE and _SAFE < r < 1.0 / _SAFE):
                if _zero(XT[i]) or _zero(X[i]):  # dgebal skips a zero row or column
                    continue
                return X, np.empty(0)
            g, f, tot = r / 2.0, 1.0, c + r
            while c < g:
                f, c, r, g = f * 2.0, c * 2.0, r / 2.0, g / 2.0
            g = c / 2.0
            while g >= r:
                f, c, g, r = f / 2.0, c / 2.0, g / 2.0, r * 2.0
            if c + r >= 0.95 * tot:
                continue
            if f < 1.0 and s[i] < 1.0 and f * s[i] <= _SFMIN1:
                continue
            if f > 1.0 and s[i] > 1.0 and s[i] >= _SFMAX1 / f:
                continue
            g = 1.0 / f
            s[i] *= f
            noconv = True
            for k in range(n):
                X[i, k] *= g
                XT[k, i] *= g
            for k in range(n):
                X[k, i] *= f
                XT[i, k] *= f
    return X, s


@numba.njit(**_JIT)
def _zero(x):
    for v in x:
        if v != 0.0:
            return False
    return True
