r"""Solving :math:`Z_k X_k = R_k` when :math:`Z = B + L^T \operatorname{diag}(k) L`: a block-diagonal part
with a diagonal block, plus a sum of rank-one terms along few axes.

At each point ``k``

.. math:: Z = \begin{bmatrix} B_{kk} & 0 \\ 0 & \operatorname{diag}(d) \end{bmatrix} + L^T \operatorname{diag}(\kappa) L,
          \qquad B_{kk} = \sum_t c_t A_t,

with ``L`` (m, n) real (the axes), ``kappa`` (m,) and ``d`` (ne,) complex: the *kept* unknowns carry a
dense ``B_kk``, the *eliminated* ones a diagonal ``d`` that stays away from zero (a modal stiffness).
With ``p = kappa (L x)`` and ``x_e = d^{-1} (R_e - L_e^T p)`` the system is, exactly (the axis rows
divided by ``kappa``: complex symmetric),

.. math:: \begin{bmatrix} B_{kk} & L_k^T \\ L_k & -(\operatorname{diag}(1/\kappa) + H) \end{bmatrix}
          \begin{bmatrix} x_k \\ p \end{bmatrix} =
          \begin{bmatrix} R_k \\ -L_e d^{-1} R_e \end{bmatrix}, \qquad H = L_e d^{-1} L_e^T,

``n_k + m`` unknowns instead of ``n``, and sparse: unknowns that share no term do not touch.
:func:`plan` orders them by minimum degree, releasing each *unit* of kept unknowns (e.g. one body's
DOFs) only once the eliminated axes restrain it together with the units released before it (a kept
block may be a bare mass, singular at zero frequency), and finds the fill by a symbolic factorization.
``H`` on its pairs of axes is two real matrix products per tile of points (from the tile's ``1/d``),
and the kernel (:mod:`reduction.lowrank_kernel`) factors the reduced matrix ``L D L^T``, without pivoting, in tiles of
points in lockstep. Each solution gets one step of refinement against the residual of the true ``Z`` (a
structured product) and its normwise backward error ``||R - Z x|| / (|Z| ||x|| + ||R||)`` (``|Z|``
bounded by the sum of the terms' moduli), so that the caller re-solves, by a pivoting solver, every
point where the elimination order was not good enough.

Needs numba (:func:`kernel` is None without it).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import lru_cache
from itertools import pairwise
from typing import NamedTuple

import numpy as np

from .bordered import compiled, l2_cache_bytes

#: The kernel's time per complex multiply-add over LAPACK's (zgesv of ~70 unknowns), measured: the
#: structured path is taken when its estimated work times this is below the dense LU's.
KERNEL_SLOWDOWN = 2.0
#: Work (complex multiply-adds over all points) from which the tiles are shared among the cores. Measured on
#: 2 cores with 40m-cubes-flexible (45 783 a point): two threads take 1.09x one thread's time at 500 points
#: (2.3e7), 0.88x at 1000 (4.6e7), 0.78x at 2000 and 0.83x at 5000: the crossover is near 3e7.
THREAD_WORK = 3e7


class Arrays(NamedTuple):
    """The plan's index and value arrays, as the kernel reads them (see :func:`plan`)."""

    kpos: np.ndarray
    korig: np.ndarray
    apos: np.ndarray
    eorig: np.ndarray
    zlo: np.ndarray
    cend: np.ndarray
    bt: np.ndarray
    bi: np.ndarray
    bj: np.ndarray
    bv: np.ndarray
    lka: np.ndarray
    lki: np.ndarray
    lkv: np.ndarray
    Le: np.ndarray
    LeT: np.ndarray
    ha: np.ndarray
    hb: np.ndarray
    la: np.ndarray
    lj: np.ndarray
    lv: np.ndarray
    lrow: np.ndarray
    L: np.ndarray
    LT: np.ndarray
    hrp: np.ndarray
    hrows: np.ndarray
    hcp: np.ndarray
    hcols: np.ndarray
    hbp: np.ndarray
    hblk: np.ndarray


@dataclass(frozen=True, eq=False)
class Plan:
    """How one structure is solved: ``arrays`` for the kernel, the elimination order's ``groups`` (its runs
    of axes and of kept unknowns, alternately),
    ``pairs`` (pairs, ne) the products ``L[a,e] L[b,e]`` of each pair of axes (``H = pairs @ (1/d)``),
    and the estimated work per point (complex multiply-adds) of this path (``work``) and of the dense
    LU (``dense_work``)."""

    n: int
    q: int
    kept: np.ndarray
    elim: np.ndarray
    arrays: Arrays
    pairs: np.ndarray
    groups: tuple
    work: float
    dense_work: float

    @property
    def worth_it(self) -> bool:
        """The structured path is estimated faster than the dense LU."""
        return KERNEL_SLOWDOWN * self.work < self.dense_work


def _i(x):
    return np.ascontiguousarray(x, dtype=np.int64)


def _f(x):
    return np.ascontiguousarray(x, dtype=float)


def _h_pairs(Le: np.ndarray):
    """The pairs of axes ``a <= b`` that share eliminated unknowns, and their products ``L[a,e] L[b,e]``
    (pairs, ne): ``H_ab = sum_e L[a,e] L[b,e] / d_e``."""
    nz = (Le != 0).astype(float)
    a, b = np.nonzero(np.triu(nz @ nz.T > 0))
    return a, b, Le[a] * Le[b]


#: At most this many groups of eliminated unknowns for ``H``; more: one group (a dense product).
H_GROUPS = 16


def _h_groups(pairs: np.ndarray) -> tuple:
    """``H = pairs @ (1/d)`` by groups of eliminated unknowns (columns) with the same pairs of axes (e.g. one
    body's modes), each a dense product on its rows alone: row and column offsets and indices of each
    group, and its block (offsets into one flat array)."""
    pat = pairs != 0
    _, label = np.unique(pat.T, axis=0, return_inverse=True)
    label = np.ravel(label)
    if label.max(initial=0) >= H_GROUPS:
        label = np.zeros_like(label)
    rows, cols, blocks = [], [], []
    for g in range(int(label.max(initial=-1)) + 1):
        c = np.flatnonzero(label == g)
        r = np.flatnonzero(pat[:, c].any(axis=1))
        rows.append(r)
        cols.append(c)
        blocks.append(pairs[np.ix_(r, c)].ravel())
    if not rows:                                   # no pairs: one empty group
        rows, cols, blocks = [np.zeros(0, int)], [np.zeros(0, int)], [np.zeros(0)]
    ptr = lambda parts: _i(np.r_[0, np.cumsum([len(x) for x in parts])])    # noqa: E731
    cat = lambda parts, cast: cast(np.concatenate(parts) if parts else np.zeros(0))  # noqa: E731
    return ptr(rows), cat(rows, _i), ptr(cols), cat(cols, _i), ptr(blocks), cat(blocks, _f)


def _reduced_pattern(kept_mats, Lk, Le) -> np.ndarray:
    nk, m = Lk.shape[1], Lk.shape[0]
    pat = np.zeros((nk + m, nk + m), dtype=bool)
    for A in kept_mats:
        pat[:nk, :nk] |= A != 0
    pat[:nk, nk:] = (Lk != 0).T
    pat[nk:, :nk] = Lk != 0
    nzE = (Le != 0).astype(float)
    pat[nk:, nk:] = (nzE @ nzE.T) > 0
    pat |= np.eye(nk + m, dtype=bool)
    return pat


def _order(pattern: np.ndarray, units: np.ndarray, nk: int, Lk: np.ndarray) -> np.ndarray:
    """A minimum-degree order of the reduced unknowns in which a kept unit's unknowns come only once the
    eliminated axes restrain it together with the kept units released before it (``L`` on those axes and
    those units' unknowns of full column rank): eliminated in that order, no leading block is a bare mass
    (singular at zero frequency) or a group of bodies floating on their own springs. The axes are always
    eligible; so every kept unit is once all axes are gone, if the whole system is restrained."""
    N = len(pattern)
    M = pattern.copy()
    alive = np.ones(N, dtype=bool)
    units_kept = {u: np.flatnonzero(units[:nk] == u) for u in dict.fromkeys(units[:nk])}
    released: list = []
    order = []
    for _ in range(N):
        eligible = alive.copy()
        for u, cols in units_kept.items():
            if u not in released:
                eligible[cols] = False
        if not eligible.any():                     # nothing restrains what is left: take it as it comes
            eligible = alive.copy()
        degree = np.where(eligible, (M & alive[None, :]).sum(axis=1), N + 1)
        k = int(np.argmin(degree))
        nb = np.flatnonzero(M[k] & alive)
        M[np.ix_(nb, nb)] = True
        alive[k] = False
        order.append(k)
        if k >= nk:
            _release(units_kept, released, Lk[~alive[nk:]])
    return np.array(order)


def _release(units_kept: dict, released: list, Lgone: np.ndarray) -> None:
    """Release, one after another, the kept units that the eliminated axes' rows ``Lgone`` restrain
    together with those released before."""
    for u, cols in units_kept.items():
        if u in released:
            continue
        every = np.concatenate([units_kept[v] for v in released] + [cols])
        sub = Lgone[:, every]
        if sub.shape[0] >= len(every) and np.linalg.matrix_rank(sub) == len(every):
            released.append(u)


def _symbolic(P: np.ndarray, q: int):
    """The fill of ``L D L^T`` on the ordered pattern ``P``: each column's last row + 1 (``cend``), the first
    column that reaches each row (``zlo``), the work per point (complex multiply-adds: the factorization and four
    triangular solves) and the runs of the order by kind (for the record)."""
    F = np.tril(P).copy()
    N = len(F)
    work = 0.0
    cend = np.arange(1, N + 1)
    for k in range(N):
        rows = k + 1 + np.flatnonzero(F[k + 1:, k])
        if len(rows):
            F[np.ix_(rows, rows)] |= True
            cend[k] = rows[-1] + 1
        work += len(rows) * (len(rows) + 1) / 2 + 4 * q * len(rows)
    # the kernel reads column k from row k + 1 to cend[k]: each row is zeroed from the first such column
    reach = cend[None, :] > np.arange(N)[:, None]
    zlo = np.minimum(np.argmax(reach, axis=1), np.arange(N))
    return _i(cend), _i(zlo), work


def plan(kept, kept_mats, L, units, q: int) -> Plan:
    """Plan the solve of ``Z = B + L^T diag(kappa) L`` (see the module docstring).

    Parameters
    ----------
    kept : (nk,) int array
        The unknowns with a dense block ``B_kk = sum_t c_t kept_mats[t]``; the others are eliminated.
    kept_mats : sequence of (nk, nk) real arrays
    L : (m, n) real array
        The axes.
    units : (nk + m,) array of labels
        The unit of each kept unknown (e.g. its body), then of each axis (not used by the order).
    q : int
        Right-hand sides.

    Returns
    -------
    Plan
    """
    L = _f(L)
    m, n = L.shape
    if any(not np.array_equal(A, np.transpose(A)) for A in kept_mats):
        raise ValueError("the kept block's terms must be symmetric")
    kept = _i(kept)
    elim = _i(np.setdiff1d(np.arange(n), kept))
    nk, Lk, Le = len(kept), L[:, kept], L[:, elim]
    pattern = _reduced_pattern(kept_mats, Lk, Le)
    order = _order(pattern, np.asarray(units), nk, Lk)
    pos = np.empty(nk + m, dtype=np.int64)
    pos[order] = np.arange(nk + m)
    cend, zlo, work = _symbolic(pattern[np.ix_(order, order)], q)
    kind = order < nk
    sizes = np.diff(np.r_[0, np.flatnonzero(kind[1:] != kind[:-1]) + 1, len(order)])
    bt, bi, bj = np.nonzero(np.array([np.asarray(A, float) for A in kept_mats]).reshape(-1, nk, nk))
    bv = np.array([kept_mats[t][i, j] for t, i, j in zip(bt, bi, bj)], dtype=float)
    lka, lki = np.nonzero(Lk)
    ha, hb, pairs = _h_pairs(Le)
    la, lj = np.nonzero(L)
    arrays = Arrays(pos[:nk], kept, pos[nk:], elim, zlo, cend, _i(bt), _i(bi), _i(bj), _f(bv),
                    _i(lka), _i(lki), _f(Lk[lka, lki]), _f(Le), _f(Le.T), _i(ha), _i(hb),
                    _i(la), _i(lj), _f(L[la, lj]), _f(np.abs(L).sum(axis=1)),
                    L, _f(L.T), *_h_groups(pairs))
    extra = np.count_nonzero(pairs) / 2 + float(np.sum(cend - zlo)) / 4 + 3 * q * len(la) + 2 * q * np.count_nonzero(Le)
    dense = float(sum((n - k - 1) * (n - k - 1 + 2 * q) for k in range(n)))
    return Plan(n, q, kept, elim, arrays, pairs, tuple(int(s) for s in sizes), work + extra, dense)


@lru_cache(maxsize=1)
def kernel():
    """The compiled kernel (:func:`reduction.lowrank_kernel.run`), or None without numba."""
    return compiled("lowrank_kernel")


def cores() -> int:
    """The cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


def solve(pl: Plan, kept_coeffs, d, kappa, R, *, refine: int = 1, threads: int | None = None):
    """Solve at every point with the plan's structure.

    Parameters
    ----------
    pl : Plan
    kept_coeffs : (T, nf) complex array
        The coefficients of the kept block's terms.
    d : (nf, ne) complex array
        The eliminated unknowns' diagonal.
    kappa : (nf, m) complex array
        The axes' coefficients.
    R : (nf, n, q) complex array
    refine : int
        Steps of iterative refinement (residual of the true ``Z``).
    threads : int, optional
        Threads over tiles of points (default: the cores when the work is large, else one).

    Returns
    -------
    X : (nf, n, q) complex array
    omega : (nf,) float array
        Normwise backward error of each point's solution; inf where the elimination broke down.
    """
    run = kernel()
    if run is None:
        raise ImportError("the structured solve needs numba (pip install ssstack[fast])")
    nf = np.shape(R)[0]
    W = tile_points(pl)
    pad = -nf % W                # the tiles are full: the last point repeated
    R = np.ascontiguousarray(R, dtype=complex)
    parts = [p for x in (np.reshape(kept_coeffs, (-1, nf)), np.transpose(d), np.transpose(kappa))
             for p in _parts(np.asarray(x, dtype=complex), pad)]
    tiles = (nf + pad) // W
    if threads is None:
        threads = cores() if pl.work * nf > THREAD_WORK else 1
    X = np.empty(R.shape, dtype=complex)
    omega = np.empty(nf + pad)
    threads = max(1, min(threads, tiles))

    def task(ab):
        run(pl.arrays, *parts, R, W, refine, ab[0], ab[1], X, omega)

    if threads == 1:
        task((0, tiles))
    else:                 # a few tiles per task, taken by whichever thread is free (a busy core does less)
        cuts = np.linspace(0, tiles, min(tiles, 3 * threads) + 1).astype(int)
        from concurrent.futures import ThreadPoolExecutor
        with ThreadPoolExecutor(threads) as ex:
            list(ex.map(task, pairwise(cuts)))
    return X, omega[:nf]


def tile_points(pl: Plan, cache: int | None = None) -> int:
    """Points per tile: a power of two, 8 to 64, the largest whose tile rows within the factorization's reach
    (``N`` by the widest span, 16 bytes a point) fit in twice the L2 cache (one column's rows are active at a
    time). Measured on the 54 unknowns of 40m-cubes-flexible, one thread: 16 points 20.5 ms, 32 17.3, 48 17.0,
    64 16.1, 80 17.3, 96 17.7, 128 15.9 (but fewer tiles to share among threads)."""
    a = pl.arrays
    cache = l2_cache_bytes() if cache is None else cache
    span = max(1, int(np.max(a.cend - a.zlo))) if len(a.zlo) else 1
    fit = 2 * cache // (16 * max(1, len(a.zlo)) * span)
    return int(np.clip(2 ** int(np.log2(max(fit, 1))), 8, 64))


def _parts(x: np.ndarray, pad: int) -> tuple:
    """The real and imaginary parts of ``x`` (rows, nf), contiguous, each row's last point repeated ``pad``
    times."""
    out = []
    for part in (x.real, x.imag):
        y = np.empty((x.shape[0], x.shape[1] + pad))
        y[:, :x.shape[1]] = part
        y[:, x.shape[1]:] = part[:, -1:]
        out.append(y)
    return tuple(out)
