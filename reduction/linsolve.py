r"""Solving :math:`Z_k X_k = R_k` at many frequencies, with :math:`Z_k = \sum_j c_{jk} M_j`.

* ``"dense"`` — batched LAPACK over all frequencies (chunked to bound memory); from
  :data:`FACTOR_ONCE_N` unknowns, one LU per frequency reused by the refinement. ``Z`` is
  summed by the terms' kind, worked out once per system: diagonal terms (a modal mass,
  damping or stiffness) on the diagonal only, the others on the union of their patterns.
* ``"banded"`` — the pattern of all ``M_j`` is ordered by reverse Cuthill–McKee,
  which makes ``Z`` banded with bandwidth ``b`` when the system is a chain or a
  tree of small blocks (as isolation stacks are); ``Z`` is then built directly
  in LAPACK band storage and solved by ``zgbsv`` (partial pivoting) at
  ``O(n b^2)`` per frequency.

``method="auto"`` takes ``"banded"`` when ``3 b <= n`` and ``n`` is not tiny.
:func:`solve_sums` solves several such systems at once (a sweep's variants): the dense ones
of one size share batched LAPACK calls; :func:`solve_sum` is the batch of one.

Each solve is followed by ``refine`` steps of iterative refinement (residual in
working precision, correction with the same factors). One step makes the small
entries of a response accurate too: a cross-coupling transfer function at low
frequency can be 1e-12 of the largest state, and without refinement its
relative error is ``eps * 1e12``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.linalg.lapack import zgbtrf, zgbtrs, zgesv, zgetrs
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import reverse_cuthill_mckee

from .threads import one_blas_thread

CHUNK_BYTES = 2 * 2**20
#: From this size on a dense system is factored once per point and the factors reused by the refinement
#: (a Python loop over points; below it the batched solves, factoring twice, are faster: measured crossover
#: about 20 unknowns).
FACTOR_ONCE_N = 24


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


class SumSystem(NamedTuple):
    """One system ``(sum_j coeffs[j, k] mats[j]) X[k] = R[k]`` for :func:`solve_sums`.

    ``rhs`` is an (n, m) array (the same at every k) or a callable
    ``rhs(k0, k1) -> (k1 - k0, n, m)``; ``labels`` (nf,) name the points in the error
    message of a singular ``Z`` (e.g. frequencies in Hz).
    """

    mats: list
    coeffs: np.ndarray
    rhs: object
    labels: object = None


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
    return solve_sums([SumSystem(mats, coeffs, rhs, labels)], method, refine=refine)[0]


class _Terms(NamedTuple):
    """How ``Z = sum_j c_j M_j`` is built, worked out once per system: the diagonal terms by their diagonals
    (``dcoef`` (Jd, nf), ``dvals`` (Jd, n)), the others (``coef`` (Jo, nf)) on the union ``idx`` of their
    patterns (``vals`` (Jo, len(idx)); ``idx`` None for every entry), all-zero terms dropped."""

    dcoef: np.ndarray
    dvals: np.ndarray
    coef: np.ndarray
    idx: object
    vals: np.ndarray


def _term_plan(mats, coeffs) -> _Terms:
    n = mats[0].shape[0] if mats else 0
    diag, other = [], []
    for A, c in zip(mats, coeffs):
        nz = A != 0
        if not nz.any():
            continue
        if n and not (nz.sum() - np.count_nonzero(np.diagonal(A))):
            diag.append((np.diagonal(A), c))
        else:
            other.append((A.ravel(), c))
    dtype = np.result_type(complex, *[np.asarray(A).dtype for A in mats]) if mats else complex
    nf = np.shape(coeffs)[1]
    dvals = np.array([d for d, _ in diag], dtype=dtype).reshape(len(diag), n)
    dcoef = np.array([c for _, c in diag], dtype=complex).reshape(len(diag), nf)
    coef = np.array([c for _, c in other], dtype=complex).reshape(len(other), nf)
    flat = np.array([f for f, _ in other], dtype=dtype).reshape(len(other), n * n)
    idx = np.flatnonzero(np.any(flat != 0, axis=0))
    if len(idx) > n * n // 2:
        return _Terms(dcoef, dvals, coef, None, flat)
    return _Terms(dcoef, dvals, coef, idx, np.ascontiguousarray(flat[:, idx]))


class _System(NamedTuple):
    mats: list
    coeffs: np.ndarray
    get: object               # rhs(k0, k1)
    labels: object
    n: int
    m: int
    nf: int
    terms: _Terms | None = None     # set for the dense systems (:func:`_term_plan`)


def _prepared(sys_: SumSystem) -> _System:
    mats = [np.asarray(A) for A in sys_.mats]
    coeffs = np.asarray(sys_.coeffs, dtype=complex)
    rhs = sys_.rhs
    get = rhs if callable(rhs) else (lambda a, b: np.broadcast_to(np.asarray(rhs, dtype=complex),
                                                                   (b - a,) + np.shape(rhs)))
    return _System(mats, coeffs, get, sys_.labels, mats[0].shape[0], get(0, 1).shape[2], coeffs.shape[1])


@one_blas_thread
def solve_sums(systems, method: str = "auto", *, refine: int = 1) -> list[np.ndarray]:
    """:func:`solve_sum` for several systems (:class:`SumSystem`) at once.

    The dense ones of one size are stacked into batched LAPACK calls (each system's
    result is the same, bit for bit, as when it is solved alone); the banded ones are
    solved one by one.

    Parameters
    ----------
    systems : sequence of SumSystem
    method : {"auto", "dense", "banded"}
        ``"auto"`` chooses for each system (:func:`choose`).
    refine : int
        Steps of iterative refinement.

    Returns
    -------
    list of (nf, n, m) complex arrays, one per system
    """
    prepared = [_prepared(s) for s in systems]
    out = [np.empty((p.nf, p.n, p.m), dtype=complex) for p in prepared]
    todo = [i for i, p in enumerate(prepared) if p.nf and p.m]
    methods = {i: choose(prepared[i].mats) if method == "auto" else method for i in todo}
    bad = {m for m in methods.values() if m not in ("dense", "banded")}
    if bad:
        raise ValueError(f"unknown method '{bad.pop()}' (auto, dense or banded)")
    for i in todo:
        if methods[i] == "banded":
            out[i] = _solve_banded(prepared[i], refine)
    dense = [i for i in todo if methods[i] == "dense"]
    for i in dense:
        prepared[i] = prepared[i]._replace(terms=_term_plan(prepared[i].mats, prepared[i].coeffs))
    scratch: dict = {}          # the batches' system matrices reuse one buffer (no fresh pages per batch)
    for batch in _dense_batches(prepared, dense):
        _solve_dense_batch(prepared, batch, out, refine, scratch)
    return out


class _Piece(NamedTuple):
    system: int
    a: int
    b: int


def _dense_batches(prepared, dense) -> list[list[_Piece]]:
    """Frequency pieces of the dense systems packed into batches of one size that stay
    within :data:`CHUNK_BYTES` (one system's pieces as :func:`solve_sum` always chunked)."""
    batches, current, room, shape = [], [], 0, None
    for i in dense:
        p = prepared[i]
        chunk = max(1, CHUNK_BYTES // (16 * p.n * (p.n + p.m)))
        for a in range(0, p.nf, chunk):
            b = min(p.nf, a + chunk)
            if current and ((p.n, p.m) != shape or b - a > room):
                batches.append(current)
                current = []
            if not current:
                shape, room = (p.n, p.m), chunk
            current.append(_Piece(i, a, b))
            room -= b - a
    if current:
        batches.append(current)
    return batches


def _add_sum(p: _System, a: int, b: int, Z: np.ndarray, tmp: np.ndarray) -> None:
    """``Z = sum_j coeffs[j, a:b] mats[j]`` (``Z`` zero on entry), by the system's :class:`_Terms`: the
    non-diagonal terms on the union of their patterns only, as one product ``coeffs^T @ values`` (a dense
    pattern of large matrices term by term through ``tmp``, a scratch array of Z's shape), then the
    diagonal terms on the diagonal (a modal mass, damping or stiffness costs ``n``, not ``n^2``, per point)."""
    t, n = p.terms, p.n
    flat = Z.reshape(b - a, -1)
    if len(t.coef) and t.idx is None:
        if len(t.coef) * n * n * 16 <= CHUNK_BYTES:
            np.matmul(t.coef[:, a:b].T, t.vals, out=flat)
        else:
            for v, c in zip(t.vals, t.coef):
                np.multiply(c[a:b, None], v, out=tmp.reshape(b - a, -1))
                Z += tmp
    elif len(t.coef):
        flat[:, t.idx] = t.coef[:, a:b].T @ t.vals     # Z is zero on entry (a contiguous block: a view)
    if len(t.dcoef):
        flat[:, ::n + 1] += t.dcoef[:, a:b].T @ t.dvals


def _dense_sum(p: _System, a: int, b: int) -> np.ndarray:
    Z = np.zeros((b - a, p.n, p.n), dtype=complex)
    _add_sum(p, a, b, Z, np.empty_like(Z))
    return Z


def _buffer(scratch: dict, name: str, shape: tuple) -> np.ndarray:
    """A complex array of ``shape`` from ``scratch`` (reused while its trailing shape fits; not zeroed)."""
    buf = scratch.get(name)
    if buf is None or buf.shape[0] < shape[0] or buf.shape[1:] != shape[1:]:
        buf = scratch[name] = np.empty(shape, dtype=complex)
    return buf[:shape[0]]


def _solve_dense_batch(prepared, batch, out, refine: int, scratch: dict) -> None:
    """Solve a batch of pieces in one batched LAPACK call (built in place: no copies)."""
    first = prepared[batch[0].system]
    total = sum(q.b - q.a for q in batch)
    Z = _buffer(scratch, "Z", (total, first.n, first.n))
    Z[:] = 0.0
    tmp = _buffer(scratch, "tmp", (total, first.n, first.n))
    R = np.empty((total, first.n, first.m), dtype=complex)
    k = 0
    for q in batch:
        Zq = Z[k:k + q.b - q.a]
        _add_sum(prepared[q.system], q.a, q.b, Zq, tmp[:q.b - q.a])
        R[k:k + q.b - q.a] = prepared[q.system].get(q.a, q.b)
        k += q.b - q.a
    try:
        X = _factored_solves(Z, R, refine) if first.n >= FACTOR_ONCE_N else _batched_solves(Z, R, refine)
    except np.linalg.LinAlgError:
        raise np.linalg.LinAlgError(_singular_batch(prepared, batch)) from None
    k = 0
    for q in batch:
        out[q.system][q.a:q.b] = X[k:k + q.b - q.a]
        k += q.b - q.a


def _batched_solves(Z: np.ndarray, R: np.ndarray, refine: int) -> np.ndarray:
    """Batched LAPACK solves (one factorization per solve: the refinement factors again)."""
    X = np.linalg.solve(Z, R)
    for _ in range(refine):
        X += np.linalg.solve(Z, R - Z @ X)
    return X


def _factored_solves(Z: np.ndarray, R: np.ndarray, refine: int) -> np.ndarray:
    """One LU per point (``zgesv``: ``zgetrf`` and the first ``zgetrs`` in one call), reused by the refinement
    (``zgetrs``): the same LAPACK factors as :func:`_batched_solves`, a factorization fewer per refinement
    step; the residuals of all points in one batched product."""
    X = np.empty(R.shape, dtype=complex)
    factors = []
    for k in range(Z.shape[0]):
        lu, piv, X[k], info = zgesv(Z[k], R[k])          # zgetrf + zgetrs in one call
        if info != 0:
            raise np.linalg.LinAlgError("singular")
        factors.append((lu, piv))
    for _ in range(refine):
        res = R - Z @ X
        for k, (lu, piv) in enumerate(factors):
            d, _ = zgetrs(lu, piv, res[k])
            X[k] += d
    return X


def _singular_batch(prepared, batch) -> str:
    for q in batch:
        Z = _dense_sum(prepared[q.system], q.a, q.b)
        try:
            np.linalg.solve(Z, np.asarray(prepared[q.system].get(q.a, q.b)))
        except np.linalg.LinAlgError:
            return _singular(Z, prepared[q.system].labels, q.a)
    return "the system matrix is singular"


def _solve_banded(p: _System, refine: int) -> np.ndarray:
    n, m, nf = p.n, p.m, p.nf
    X = np.empty((nf, n, m), dtype=complex)
    order = band_ordering(p.mats)
    perm, bw = order.perm, order.bandwidth
    ix = np.ix_(perm, perm)
    used = [(A[ix], c) for A, c in zip(p.mats, p.coeffs) if np.any(A)]
    bands = [(to_band(A, bw, extra=bw), c) for A, c in used]
    sparse = [(csr_matrix(A), c) for A, c in used]
    chunk = max(1, CHUNK_BYTES // (16 * n * (m + 3 * bw + 1)))
    for a in range(0, nf, chunk):
        b = min(nf, a + chunk)
        R = np.asarray(p.get(a, b))[:, perm, :]
        Xc, factors = _banded_chunk(bands, bw, R, a, p.labels)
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


def _banded_chunk(bands, bw: int, R: np.ndarray, a: int, labels):
    """Band LU solves of one chunk of points; the solutions and the factors."""
    factors = []
    Xc = np.empty(R.shape, dtype=complex)
    for t in range(R.shape[0]):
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
    return Xc, factors


def _singular(Z, labels, offset):
    for t in range(Z.shape[0]):
        if not np.all(np.isfinite(Z[t])) or np.linalg.matrix_rank(Z[t]) < Z.shape[1]:
            where = f" at {labels[offset + t]:g}" if labels is not None else f" at point {offset + t}"
            return f"the system matrix is singular{where}"
    return "the system matrix is singular"
