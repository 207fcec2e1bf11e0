r"""Gramian factors of balanced truncation from one real eigendecomposition (the modal route).

``A = V_r \Lambda_r V_r^{-1}`` with ``V_r`` real (LAPACK ``dgeev``: a complex pair
``v, \bar v`` is stored as ``Re v, Im v``) and ``\Lambda_r`` block diagonal. In complex modal
coordinates ``x = V \tilde x`` the Lyapunov equations are diagonal, so the Gramians are
Cauchy-like matrices in closed form, ``O(n^2 m)``:

.. math:: \tilde P_{ij} = -\frac{(\tilde B \tilde B^H)_{ij}}{\lambda_i + \bar\lambda_j}, \qquad
          \tilde Q_{ij} = -\frac{(\tilde C^H \tilde C)_{ij}}{\bar\lambda_i + \lambda_j},

``\tilde B = V^{-1} B``, ``\tilde C = C V``; turned into the real coordinates ``x_r = V_r^{-1} x``
(2 x 2 blocks, ``O(n^2)``) they are factored by pivoted Cholesky (LAPACK ``dpstrf``, which
stops at the numerical rank). The Hankel singular values are those of ``L_Q^T L_P`` in these
coordinates, and the balancing projection is mapped back by ``V_r`` and ``V_r^{-T}``.

Each Gramian entry is computed to a relative ``eps`` of the modal data, so the route is as
accurate as the eigendecomposition: it is taken only when the eigenvectors are well
conditioned (:func:`modal_route`), else balanced truncation falls back to the real Schur form
and Hammarling's method. The same decomposition gives the modal form of ``G`` that the error
check locates its peaks on, so the check does not decompose ``A`` again.
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np
from scipy.linalg.lapack import (
    dgeev,
    dgeev_lwork,
    dgetrf,
    dgetri,
    dgetri_lwork,
    dpstrf,
    zgetrf,
    zgetri,
    zgetri_lwork,
)

from .modal_peaks import engine_kernel

_EPS = np.finfo(float).eps

MODAL_ACCURACY = 1e-8
"""The modal route is taken when ``n eps cond_1(V_r)`` (the relative accuracy of the modal
data, hence of the Gramians) is at most this: half the digits."""


class RealModal(NamedTuple):
    """``A = Vr diag-blocks(lam) Wr`` (``Wr = Vr^-1``); :meth:`complex` gives ``A = V diag(lam) W``.

    Attributes
    ----------
    lam : (n,) complex eigenvalues, a pair as ``(a + ib, a - ib)``, adjacent
    Vr, Wr : real eigenvector basis and its inverse (``Wr`` None when ``Vr`` is singular)
    pairs : indices ``k`` of the pairs ``(k, k + 1)``
    cond : float
        ``||Vr||_1 ||Wr||_1`` (inf when ``Vr`` is singular).
    """

    lam: np.ndarray
    Vr: np.ndarray
    Wr: np.ndarray | None
    pairs: np.ndarray
    cond: float

    def complex(self):
        """``(V, W)``: the complex eigenvectors (columns) and their inverse (rows)."""
        return self.right(self.Vr), self.left(self.Wr)

    def right(self, X):
        """``X M`` (columns of ``X @ Vr`` turned into ``X @ V``): ``v = Re v + i Im v`` on the pairs (with
        numba in one compiled pass, :func:`reduction.modal_kernel.modal_complex`)."""
        run = engine_kernel("auto") if np.isrealobj(X) else None
        if run is not None:
            return run.modal_complex(np.ascontiguousarray(X, float), self.pairs, 1.0, 1.0, False)
        a, b = self.pairs, self.pairs + 1
        Y = X.astype(complex)
        Y[:, a], Y[:, b] = X[:, a] + 1j * X[:, b], X[:, a] - 1j * X[:, b]
        return Y

    def left(self, X):
        """``M^-1 X`` (rows of ``Wr @ X`` turned into ``W @ X``)."""
        run = engine_kernel("auto") if np.isrealobj(X) else None
        if run is not None:
            return run.modal_complex(np.ascontiguousarray(X, float), self.pairs, 0.5, -1.0, True)
        a, b = self.pairs, self.pairs + 1
        Y = X.astype(complex)
        Y[a], Y[b] = 0.5 * (X[a] - 1j * X[b]), 0.5 * (X[a] + 1j * X[b])
        return Y

    def vector_norms(self):
        """``(||v_k||, ||w_k||)``: the 2-norms of the complex eigenvectors (columns of ``V``) and of
        the rows of ``W = V^-1``, from the real ones (``v = Re v + i Im v``: ``||v||^2`` is the sum of
        the pair's squared norms; ``w = (Re w - i Im w) / 2``: a quarter of it), without forming
        ``V`` or ``W``."""
        run = engine_kernel("auto")
        if run is not None:
            return run.vector_norms(self.Vr, self.Wr, self.pairs)
        a, b = self.pairs, self.pairs + 1
        v2, w2 = np.sum(self.Vr * self.Vr, axis=0), np.sum(self.Wr * self.Wr, axis=1)
        v2[a] = v2[b] = v2[a] + v2[b]
        w2[a] = w2[b] = 0.25 * (w2[a] + w2[b])
        return np.sqrt(v2), np.sqrt(w2)


@lru_cache(maxsize=64)
def _geev_lwork(n: int) -> int:
    """``dgeev``'s optimal workspace for order ``n`` (right eigenvectors only), queried once per order."""
    return int(dgeev_lwork(n, compute_vl=0, compute_vr=1)[0])


def real_modal(A) -> RealModal:
    """The eigendecomposition of ``A`` in real and complex form (one ``dgeev``, optimal workspace)."""
    n = A.shape[0]
    if n == 0:
        return RealModal(np.zeros(0, complex), np.zeros((0, 0)), np.zeros((0, 0)), np.zeros(0, int), 1.0)
    lwork = _geev_lwork(n)
    wr, wi, _, Vr, info = dgeev(A, compute_vl=0, compute_vr=1, lwork=max(lwork, 4 * n))
    if info != 0:
        raise np.linalg.LinAlgError(f"the eigendecomposition did not converge (dgeev info {info})")
    lam = wr + 1j * wi
    pairs = np.flatnonzero(wi > 0)
    Wr = inverse(Vr)
    if Wr is None:
        return RealModal(lam, Vr, None, pairs, np.inf)
    cond = float(np.abs(Vr).sum(axis=0).max() * np.abs(Wr).sum(axis=0).max())
    return RealModal(lam, Vr, Wr, pairs, cond if np.isfinite(cond) else np.inf)


def inverse(V):
    """``V^-1`` by LAPACK's LU and ``getri`` (a third fewer operations than solving against the
    identity; its optimal, blocked workspace queried once per order), None when ``V`` is singular."""
    cplx = bool(np.iscomplexobj(V))
    getrf, getri = (zgetrf, zgetri) if cplx else (dgetrf, dgetri)
    lu, piv, info = getrf(V)
    if info != 0:
        return None
    inv, info = getri(lu, piv, lwork=_getri_lwork(V.shape[0], cplx), overwrite_lu=1)
    return inv if info == 0 else None


@lru_cache(maxsize=64)
def _getri_lwork(n: int, cplx: bool) -> int:
    """``getri``'s optimal workspace for order ``n``, queried once per order."""
    return max(int((zgetri_lwork if cplx else dgetri_lwork)(n)[0].real), 1)


def modal_route(rm: RealModal) -> bool:
    """Whether the Gramians may be taken from the modal form: ``n eps cond_1(V_r)`` at most
    :data:`MODAL_ACCURACY`."""
    n = len(rm.lam)
    return rm.Wr is not None and n * _EPS * rm.cond <= MODAL_ACCURACY


def _to_real(X, pairs, h: float = 1.0):
    """``M X M^H`` for ``M`` the 2 x 2 blocks ``h [[1, 1], [i, -i]]`` on the pairs (identity
    elsewhere): a Hermitian matrix in complex modal coordinates turned into the real ones (real
    part; symmetric up to rounding, of which the factorization reads the upper triangle only).
    ``h = 1`` for a Gramian of the states, ``h = 1/2`` for one of the adjoint (``M^-H``)."""
    a, b = pairs, pairs + 1
    Y = X.copy()
    Y[a], Y[b] = h * (X[a] + X[b]), (1j * h) * (X[a] - X[b])
    Z = Y.real.copy()
    Z[:, a], Z[:, b] = h * (Y[:, a].real + Y[:, b].real), h * (Y[:, a].imag - Y[:, b].imag)
    return Z


_TINY = np.finfo(float).tiny


def _pivoted_factor(P):
    """``L`` (n, rank) with ``P = L L^T``, by pivoted Cholesky run until the largest pivot left is
    not positive (no rank tolerance: a Gramian's eigenvalue ``eps ||P||`` is a Hankel singular
    value ``sqrt(eps)`` of the largest, which a residualization (``matchdc``) must keep)."""
    n = P.shape[0]
    if not n or not P.diagonal().any():        # a semidefinite P with a zero diagonal is zero
        return np.zeros((n, 0))
    U, piv, rank, info = dpstrf(P, lower=0, tol=_TINY)
    if info < 0:
        raise np.linalg.LinAlgError(f"pivoted Cholesky failed (dpstrf info {info})")
    run = engine_kernel("auto")
    if run is not None:
        return run.pivoted_rows(U, piv, rank)
    L = np.empty((n, rank))                 # piv is a permutation: every row is set
    L[piv - 1] = np.triu(U[:rank]).T
    return L


def modal_factors(rm: RealModal, B, C, WB=None, CV=None, engine: str = "auto"):
    """Factors ``(L_P, L_Q)`` of the Gramians in the real modal coordinates ``x_r = Wr x``:
    ``P = Vr L_P L_P^T Vr^T`` and ``Q = Wr^T L_Q L_Q^T Wr``; ``WB = W B`` and ``CV = C V`` (the
    modal form's) when already computed. With numba both Gramians are formed in one compiled pass
    (:func:`reduction.modal_kernel.modal_gramians`, the same numbers);
    ``engine``: ``"auto"``, ``"kernel"`` or ``"numpy"``."""
    lam = rm.lam
    WB = rm.left(rm.Wr @ B) if WB is None else WB
    CV = rm.right(C @ rm.Vr) if CV is None else CV
    run = engine_kernel(engine)
    if run is not None:
        role = np.zeros(len(lam), np.int64)
        role[rm.pairs], role[rm.pairs + 1] = 1, 2
        P, Q = run.modal_gramians(np.ascontiguousarray(lam, complex), role, WB @ WB.conj().T, CV.conj().T @ CV)
        return _pivoted_factor(P), _pivoted_factor(Q)
    inv = np.add.outer(-lam, -np.conj(lam))
    np.reciprocal(inv, out=inv)              # -1 / (lam_i + conj lam_j), once for both
    Pt = (WB @ WB.conj().T) * inv
    Qt = (CV.conj().T @ CV) * np.conj(inv)
    return _pivoted_factor(_to_real(Pt, rm.pairs)), _pivoted_factor(_to_real(Qt, rm.pairs, 0.5))
