r"""Solving :math:`Z_k X_k = R_k` at many frequencies, with :math:`Z_k = \sum_j c_{jk} M_j`.

* ``"dense"`` — batched LAPACK over all frequencies (chunked to bound memory).
* ``"banded"`` — the pattern of all ``M_j`` is ordered by reverse Cuthill–McKee,
  which makes ``Z`` banded with bandwidth ``b`` when the system is a chain or a
  tree of small blocks (as isolation stacks are); ``Z`` is then built directly
  in LAPACK band storage and solved by ``zgbsv`` (partial pivoting) at
  ``O(n b^2)`` per frequency.

``method="auto"`` takes ``"banded"`` when ``3 b <= n`` and ``n`` is not tiny.

Each solve is followed by ``refine`` steps of iterative refinement (residual in
working precision, correction with the same factors). One step makes the small
entries of a response accurate too: a cross-coupling transfer function at low
frequency can be 1e-12 of the largest state, and without refinement its
relative error is ``eps * 1e12``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import zgbtrf, zgbtrs
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import reverse_cuthill_mckee

CHUNK_BYTES = 64 * 2**20


@dataclass(frozen=True)
class BandOrdering:
    """A symmetric permutation ``perm`` and the bandwidth ``bandwidth`` it gives."""

    perm: np.ndarray
    bandwidth: int


def band_ordering(mats) -> BandOrdering:
    """Reverse Cuthill–McKee ordering of the union of the matrices' patterns."""
    pattern = np.zeros(mats[0].shape, dtype=bool)
    for A in mats:
        pattern |= np.asarray(A) != 0
    pattern |= pattern.T
    perm = reverse_cuthill_mckee(csr_matrix(pattern), symmetric_mode=True)
    i, j = np.nonzero(pattern[np.ix_(perm, perm)])
    bw = int(np.max(np.abs(i - j))) if len(i) else 0
    return BandOrdering(np.asarray(perm), bw)


def to_band(A: np.ndarray, bw: int, extra: int = 0) -> np.ndarray:
    """LAPACK general band storage ``ab[extra + bw + i - j, j] = A[i, j]``
    (``extra = bw`` leaves the rows ``zgbsv`` needs for pivoting fill-in)."""
    n = A.shape[0]
    ab = np.zeros((extra + 2 * bw + 1, n), dtype=complex)
    for d in range(-bw, bw + 1):
        diag = np.diagonal(A, offset=d)
        if d >= 0:
            ab[extra + bw - d, d:] = diag
        else:
            ab[extra + bw - d, :n + d] = diag
    return ab


def choose(mats, small: int = 12) -> str:
    """``"dense"`` or ``"banded"``, whichever is faster for these matrices."""
    n = mats[0].shape[0]
    if n <= small:
        return "dense"
    return "banded" if 3 * band_ordering(mats).bandwidth <= n else "dense"


def solve_sum(mats, coeffs, rhs, method: str = "auto", *, labels=None, refine: int = 1) -> np.ndarray:
    """Solve ``(sum_j coeffs[j, k] mats[j]) X[k] = R[k]`` for every ``k``.

    Parameters
    ----------
    mats : sequence of (n, n) arrays
    coeffs : (n_terms, nf) complex array
    rhs : (n, m) array (the same at every k) or callable ``rhs(k0, k1) -> (k1 - k0, n, m)``
    method : {"auto", "dense", "banded"}
    labels : (nf,) array, optional
        Used in the error message of a singular ``Z`` (e.g. frequencies in Hz).
    refine : int
        Steps of iterative refinement.

    Returns
    -------
    (nf, n, m) complex array
    """
    mats = [np.asarray(A) for A in mats]
    coeffs = np.asarray(coeffs, dtype=complex)
    n = mats[0].shape[0]
    nf = coeffs.shape[1]
    get = rhs if callable(rhs) else (lambda a, b: np.broadcast_to(np.asarray(rhs, dtype=complex),
                                                                   (b - a,) + np.shape(rhs)))
    m = get(0, 1).shape[2]
    X = np.empty((nf, n, m), dtype=complex)
    if nf == 0 or m == 0:
        return X
    if method == "auto":
        method = choose(mats)
    if method == "dense":
        chunk = max(1, CHUNK_BYTES // (16 * n * (n + m)))
        for a in range(0, nf, chunk):
            b = min(nf, a + chunk)
            Z = np.zeros((b - a, n, n), dtype=complex)
            for A, c in zip(mats, coeffs):
                if np.any(A):
                    Z += c[a:b, None, None] * A
            R = np.asarray(get(a, b))
            try:
                Xc = np.linalg.solve(Z, R)
                for _ in range(refine):
                    Xc += np.linalg.solve(Z, R - Z @ Xc)
            except np.linalg.LinAlgError:
                raise np.linalg.LinAlgError(_singular(Z, labels, a)) from None
            X[a:b] = Xc
        return X
    if method != "banded":
        raise ValueError(f"unknown method '{method}' (auto, dense or banded)")
    order = band_ordering(mats)
    perm, bw = order.perm, order.bandwidth
    ix = np.ix_(perm, perm)
    used = [(A[ix], c) for A, c in zip(mats, coeffs) if np.any(A)]
    bands = [(to_band(A, bw, extra=bw), c) for A, c in used]
    sparse = [(csr_matrix(A), c) for A, c in used]
    chunk = max(1, CHUNK_BYTES // (16 * n * (m + 3 * bw + 1)))
    for a in range(0, nf, chunk):
        b = min(nf, a + chunk)
        R = np.asarray(get(a, b))[:, perm, :]
        factors = []
        Xc = np.empty((b - a, n, m), dtype=complex)
        for t in range(b - a):
            k = a + t
            Zb = bands[0][0] * bands[0][1][k]
            for ab, c in bands[1:]:
                Zb += c[k] * ab
            lu, piv, info = zgbtrf(Zb, bw, bw, overwrite_ab=1)
            if info > 0:
                where = f" at {labels[k]:g}" if labels is not None else f" at point {k}"
                raise np.linalg.LinAlgError(f"the system matrix is singular{where}")
            Xc[t], _ = zgbtrs(lu, bw, bw, R[t], piv)
            factors.append((lu, piv))
        for _ in range(refine):
            # residual of the whole chunk at once: one sparse product per matrix
            flat = Xc.transpose(1, 0, 2).reshape(n, -1)
            res = R.copy()
            for S, c in sparse:
                res -= c[a:b, None, None] * (S @ flat).reshape(n, b - a, m).transpose(1, 0, 2)
            for t, (lu, piv) in enumerate(factors):
                d, _ = zgbtrs(lu, bw, bw, res[t], piv)
                Xc[t] += d
        X[a:b][:, perm, :] = Xc
    return X


def _singular(Z, labels, offset):
    for t in range(Z.shape[0]):
        if not np.all(np.isfinite(Z[t])) or np.linalg.matrix_rank(Z[t]) < Z.shape[1]:
            where = f" at {labels[offset + t]:g}" if labels is not None else f" at point {offset + t}"
            return f"the system matrix is singular{where}"
    return "the system matrix is singular"
