r"""Transfer matrices ``S Z^{-1} R`` of many sum-of-terms systems, by bordered elimination.

For each variant ``v`` and point ``k`` (a frequency)

.. math:: Z_{vk} = \sum_t a_{tk} A_{tv}, \qquad R_{vk} = \sum_t g_{tk} G_{tv}, \qquad
          Y_{vk} = S Z_{vk}^{-1} R_{vk},

with real term matrices and complex coefficients. ``Y`` is minus the Schur complement of
``Z`` in the bordered matrix ``[[Z, R], [S, 0]]``: Gaussian elimination of the first ``n``
columns, with partial pivoting among the rows of ``Z`` (LAPACK ``getrf``'s choice: the largest
``|re| + |im|``), leaves ``-S Z^{-1} R`` in the corner, without back substitution and without
the ``n - p`` solution rows nobody reads. The row permutations leave the Schur complement
unchanged, so this is the LU solve followed by ``S X``, in another order: the same to round-off.

With numba (``pip install ssstack[fast]``), :func:`transfer` runs a compiled kernel that takes
``W`` points of one variant in lockstep (the innermost loops run over the points: SIMD), builds
their ``Z`` and ``R`` in a tile sized to the L2 cache, and skips the rows whose multipliers are
zero at every point (the fill-in pattern of a chain of bodies). Without numba, ``Z`` and ``R``
are built in blocks (:class:`TermSum`) and solved by numpy's batched LAPACK solve.
"""

from __future__ import annotations

from functools import lru_cache
from importlib import import_module
from pathlib import Path

import numpy as np

#: The L2 cache assumed when the machine does not say (bytes).
DEFAULT_L2 = 2**20


@lru_cache(maxsize=1)
def l2_cache_bytes() -> int:
    """The size of one core's L2 cache (Linux sysfs), or :data:`DEFAULT_L2`."""
    for d in sorted(Path("/sys/devices/system/cpu/cpu0/cache").glob("index*")):
        try:
            if (d / "level").read_text().strip() != "2" or (d / "type").read_text().strip() == "Instruction":
                continue
            text = (d / "size").read_text().strip().upper()
            scale = {"K": 2**10, "M": 2**20}.get(text[-1:], 1)
            return int(text.rstrip("KM")) * scale
        except (OSError, ValueError):
            continue
    return DEFAULT_L2


def split_terms(mats, coeffs):
    """Complex term matrices as real ones: ``c X = c Re X + (i c) Im X``; all-zero parts dropped.

    Parameters
    ----------
    mats : sequence of (nv, ...) arrays
    coeffs : sequence of (nf,) complex arrays

    Returns
    -------
    (list of real arrays, (T, nf) complex array)
    """
    out, cs = [], []
    for X, c in zip(mats, coeffs):
        X = np.asarray(X)
        for part, k in ((X.real, 1.0), (X.imag if np.iscomplexobj(X) else None, 1j)):
            if part is not None and np.any(part):
                out.append(part)
                cs.append(k * np.asarray(c, dtype=complex))
    return out, np.array(cs, dtype=complex).reshape(len(cs), -1)


class TermSum:
    """``sum_t c[t, k] A[t]`` for blocks of variants, shape (nf, nv_block) + the matrices' shape:
    two real matrix products (real and imaginary parts of the coefficients) on a stacked view
    (the complex product without zgemm's threads, which stall on a busy machine).

    Parameters
    ----------
    mats : sequence of (nv, ...) real arrays (broadcast views allowed)
    coeffs : (T, nf) complex array
    """

    def __init__(self, mats, coeffs):
        self.shape = mats[0].shape[1:] if len(mats) else ()
        nv = mats[0].shape[0] if len(mats) else 0
        self.A = np.stack([np.asarray(m, dtype=float).reshape(nv, -1) for m in mats]) if len(mats) else None
        self.cr = np.ascontiguousarray(np.asarray(coeffs).real.T)
        self.ci = np.ascontiguousarray(np.asarray(coeffs).imag.T)

    def block(self, a: int, b: int) -> np.ndarray:
        A = self.A[:, a:b].reshape(self.A.shape[0], -1)
        out = np.empty((self.cr.shape[0], A.shape[1]), dtype=complex)
        out.real = self.cr @ A
        out.imag = self.ci @ A
        return out.reshape((self.cr.shape[0], b - a) + self.shape)


def tile_width(n_points: int, n_rows: int, n_cols: int, cache: int | None = None) -> int:
    """Points per tile of the kernel: its ``(rows, cols, W)`` real and imaginary parts within a
    half of the L2 cache, 8 to 128 (a multiple of 4), the points cut into tiles of equal width
    (wider tiles are faster while they stay in L2: longer vector loops over the points)."""
    cache = l2_cache_bytes() if cache is None else cache
    wmax = int(np.clip(cache // (2 * 16 * n_rows * n_cols), 8, 128))
    tiles = -(-n_points // wmax)
    w = -(-n_points // max(1, tiles))
    return int(max(4, 4 * -(-w // 4)))


def compiled(module: str, name: str = "run"):
    """Function ``name`` of the numba module ``reduction.<module>``, or None without numba."""
    try:
        return getattr(import_module(f"{__package__}.{module}"), name)
    except ImportError:
        return None


@lru_cache(maxsize=1)
def kernel():
    """The compiled kernel (:func:`reduction.bordered_kernel.run`), or None without numba."""
    return compiled("bordered_kernel")


def _real_stack(mats, nv: int, shape) -> np.ndarray:
    if not len(mats):
        return np.zeros((0, nv) + tuple(shape))
    return np.ascontiguousarray(np.stack([np.broadcast_to(np.asarray(m, dtype=float), (nv,) + tuple(shape))
                                          for m in mats]))


def _parts(c) -> tuple:
    c = np.asarray(c, dtype=complex)
    return np.ascontiguousarray(c.real), np.ascontiguousarray(c.imag)


def _by_kernel(run, mats, coeffs, rhs, rhs_coeffs, S, threads: int) -> np.ndarray:
    nv, n = mats[0].shape[0], mats[0].shape[-1]
    q, p, nf = rhs[0].shape[-1], S.shape[0], coeffs.shape[1]
    A = _real_stack(mats, nv, (n, n))
    G = _real_stack(rhs, nv, (n, q))
    out = np.empty((nv, nf, p, q), dtype=complex)
    info = np.zeros((nv, nf), dtype=np.int64)
    W = tile_width(nf, n + p, n + q)
    args = (A, *_parts(coeffs), G, *_parts(rhs_coeffs), np.ascontiguousarray(S, dtype=float), W)
    cuts = np.linspace(0, nv, max(1, min(threads, nv)) + 1).astype(int)
    if len(cuts) == 2:
        run(*args, 0, nv, out, info)
    else:
        from concurrent.futures import ThreadPoolExecutor
        with ThreadPoolExecutor(len(cuts) - 1) as ex:
            list(ex.map(lambda ab: run(*args, ab[0], ab[1], out, info), zip(cuts[:-1], cuts[1:])))
    if np.any(info):
        v, k = np.argwhere(info)[0]
        raise np.linalg.LinAlgError(f"the system matrix of variant {v} is singular at point {k}")
    return out


def _by_lapack(mats, coeffs, rhs, rhs_coeffs, S, symmetric: bool, refine: int, block_bytes: int) -> np.ndarray:
    nv, n = mats[0].shape[0], mats[0].shape[-1]
    q, p, nf = rhs[0].shape[-1], S.shape[0], coeffs.shape[1]
    Zs, Rs = TermSum(mats, coeffs), TermSum(rhs, rhs_coeffs)
    Y = np.empty((nv, nf, p, q), dtype=complex)
    step = max(1, block_bytes // (16 * n * (n + q) * max(1, nf)))
    adjoint = symmetric and p < q and refine == 0
    St = np.ascontiguousarray(np.asarray(S).T, dtype=complex)
    for a in range(0, nv, step):
        b = min(nv, a + step)
        Z, R = Zs.block(a, b), Rs.block(a, b)
        if adjoint:       # Z symmetric: S Z^-1 R = (Z^-1 S^T)^T R, one right-hand side per row of S
            X = np.linalg.solve(Z, np.broadcast_to(St, Z.shape[:2] + St.shape))
            Y[a:b] = np.einsum("fvns,fvne->vfse", X, R)
            continue
        X = np.linalg.solve(Z, R)
        for _ in range(refine):
            X += np.linalg.solve(Z, R - Z @ X)
        Y[a:b] = np.einsum("sn,fvne->vfse", S, X)
    return Y


def transfer(mats, coeffs, rhs, rhs_coeffs, S, *, symmetric: bool = False, refine: int = 0,
             engine: str = "auto", threads: int = 1, block_bytes: int | None = None) -> np.ndarray:
    """``Y[v, k] = S Z_vk^-1 R_vk`` for every variant and point.

    Parameters
    ----------
    mats : sequence of (nv, n, n) real arrays (broadcast views allowed)
        The terms of ``Z``, with ``coeffs`` (T, nf) complex.
    rhs : sequence of (nv, n, q) real arrays
        The terms of ``R``, with ``rhs_coeffs`` (Tg, nf) complex.
    S : (p, n) real array
    symmetric : bool
        Every ``Z`` is symmetric (the LAPACK path then solves for the rows of ``S`` when
        ``p < q``).
    refine : int
        Steps of iterative refinement (the LAPACK path; the kernel does not refine).
    engine : {"auto", "kernel", "lapack"}
        ``"auto"``: the compiled kernel when numba imports and ``refine == 0``.
    threads : int
        Threads over the variants (the kernel releases the GIL).
    block_bytes : int, optional
        The LAPACK path's blocks of ``Z`` (default: the L2 cache).

    Returns
    -------
    (nv, nf, p, q) complex array

    Raises
    ------
    numpy.linalg.LinAlgError
        If some ``Z`` is singular.
    """
    mats, rhs = list(mats), list(rhs)
    coeffs = np.asarray(coeffs, dtype=complex).reshape(len(mats), -1)
    rhs_coeffs = np.asarray(rhs_coeffs, dtype=complex).reshape(len(rhs), coeffs.shape[1])
    S = np.asarray(S, dtype=float)
    if engine not in ("auto", "kernel", "lapack"):
        raise ValueError(f"engine must be 'auto', 'kernel' or 'lapack', got {engine!r}")
    run = kernel() if engine != "lapack" and refine == 0 else None
    if engine == "kernel" and run is None:
        raise ImportError("the bordered-elimination kernel needs numba (pip install ssstack[fast]) and refine=0")
    if not rhs:
        nv, n = mats[0].shape[0], mats[0].shape[-1]
        rhs, rhs_coeffs = [np.zeros((nv, n, 0))], np.zeros((1, coeffs.shape[1]), complex)
    if run is not None:
        return _by_kernel(run, mats, coeffs, rhs, rhs_coeffs, S, threads)
    return _by_lapack(mats, coeffs, rhs, rhs_coeffs, S, symmetric, refine, block_bytes or l2_cache_bytes())
