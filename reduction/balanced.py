r"""Balanced truncation (square root) with its error bound; DC-matching and frequency-limited variants.

For a stable system with invertible ``E`` the Gramians ``P, Q`` solve
``A P + P A^T + B B^T = 0`` and ``A^T Q + Q A + C^T C = 0`` (with ``A, B`` of
``E^{-1} A, E^{-1} B``, applied by solving, never by forming ``E^{-1}``). One real
eigendecomposition of ``A`` is made; when its eigenvectors are well conditioned the Gramians
come from it in closed form and their factors by pivoted Cholesky (:mod:`reduction.gramians`),
else one real Schur factorization serves both and the Cholesky factors come directly from
Hammarling's method (slycot SB03OD with the factorization supplied), so they stay correct when
the Gramians are numerically semidefinite. The error check reuses the eigendecomposition (the
modal form of ``G``). The Hankel singular values are the singular values of ``L_Q^T L_P``; the
reduced model keeps the largest, and

.. math:: \| G - G_r \|_\infty \le 2 \sum_{i > r} \sigma_i .

``method="matchdc"`` residualizes instead of truncating (singular perturbation): the
same bound holds and the DC gain is kept exactly.

Singular ``E``: algebraic states of index 1 (massless nodes) are eliminated exactly
(:meth:`DescriptorSystem.eliminate_algebraic`). Otherwise the pencil is split by an ordered
QZ decomposition and a coupled generalized Sylvester equation into a proper part (reduced)
and a polynomial part (the infinite eigenvalues; kept exactly, so ``G - G_r`` is the
error of the proper part alone).

``band=(fmin, fmax)`` is frequency-limited balanced truncation (Gawronski and Juang):
the Gramians are the integrals of ``X X^H``, ``X = (i w - A)^{-1} B``, over the band only,
computed exactly in modal coordinates. When that truncation is unstable (it can be) the
stability-preserving variant of Gugercin and Antoulas is taken instead (the indefinite
right-hand sides of the band Lyapunov equations replaced by their absolute values); the
result says which. The a-priori bound then is not guaranteed (it is reported with
``bound_guaranteed = False``), and the achieved error is given both over the band and over
all frequencies; a reduced model that is not stable is an error, never a result.

In floating point the bound is only as good as the rounding of the reduced model, which
near lightly damped poles is large (a relative ``eps`` in ``A`` moves a peak of damping
``zeta`` by about ``eps / zeta`` of itself): ``bound_guaranteed`` is computed — the achieved
error must not exceed the bound, the bound must lie above the round-off floor, and the
margin between them must exceed that floor plus the bound's own uncertainty (the discarded
Hankel singular values recomputed in rotated coordinates); ``reason`` says which failed.
The state coordinates are scaled (LAPACK balancing) before the Gramians.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache, partial
from typing import NamedTuple

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg
from scipy.linalg.lapack import dgebal, dgesdd, dgesdd_lwork, dgesv, zgesv

from .descriptor import DescriptorSystem
from .gramians import RealModal, modal_factors, modal_route, real_modal
from .modal_peaks import engine_kernel
from .norms import ModalForm, hinf_norm
from .rounding import (bound_reason, bound_uncertainty, hammarling, hsv_perturbed, projection_rounding,
                       roundoff_floor, schur_form)

_hammarling = hammarling      # the name the tests know


class ReductionError(ValueError):
    """Balanced truncation could not give a valid reduced model (unstable system or result).
    For an unstable result: ``order``, the Hankel singular values ``hsv`` and ``stable_order``,
    the largest lower order whose truncation is stable (None if none was found)."""

    def __init__(self, message: str, *, order=None, hsv=None, stable_order=None):
        super().__init__(message)
        self.order, self.hsv, self.stable_order = order, hsv, stable_order


@dataclass(frozen=True, eq=False)
class ReductionResult:
    """A reduced model and what it costs.

    Attributes
    ----------
    reduced : DescriptorSystem
        The reduced proper part, plus the polynomial part of the full model when it has one.
    hsv : ndarray
        Hankel singular values of the full model (of its proper part), descending;
        frequency-limited ones when a band was given.
    order, full_order : int
        Orders of the reduced proper part and of the full model.
    bound : float
        ``2 * sum`` of the discarded Hankel singular values.
    achieved_error : float
        ``||G - G_r||_inf`` over all frequencies, computed: the largest exact ``sigma_max`` of
        ``G - G_r`` at the peaks located on its modal grid and refined (:func:`hinf_norm`), a
        lower bound of the true error (to within ``roundoff_floor``: below that floor the
        value is rounding noise), which the bound brackets from above when guaranteed.
    method : str
    eliminated : tuple of str
        Algebraic states eliminated before reduction.
    band : (float, float) or None
        The band (Hz) of a frequency-limited reduction.
    band_error : float
        ``sup sigma_max(G - G_r)`` over the band (equal to ``achieved_error`` without a band).
    bound_guaranteed : bool
        Whether ``achieved_error <= bound`` is claimed: computed, never assumed — False for a
        band, and whenever the checks named in ``reason`` fail.
    polynomial_order : int
        Size of the exactly kept polynomial part (0 for proper systems).
    reason : str
        Why ``bound_guaranteed`` is False ("" when it is True): the achieved error exceeds
        the bound, the bound is below the round-off floor, or the margin between bound and
        achieved error is below the round-off floor plus the bound's uncertainty.
    roundoff_floor : float
        First-order estimate of the error rounding alone puts into ``G_r`` (the reduced
        matrices' elementwise rounding bounds through ``|C_r R| dA |R B_r|``, ``R`` the
        resolvent at the error's peak and the reduced poles); never below ``n eps ||G||``.
    bound_uncertainty : float
        ``2 sum |sigma_i - sigma_i'|`` over the discarded values, ``sigma'`` computed again in
        coordinates turned by a Householder reflection: the rounding in the bound (NaN, JSON
        null, for a band).
    variant : str
        ``"square-root"``; for a band ``"gawronski-juang"`` (exact band Gramians) or, when
        that truncation came out unstable, ``"gugercin-antoulas"`` (stability-preserving).
    """

    reduced: DescriptorSystem
    hsv: np.ndarray
    order: int
    full_order: int
    bound: float
    achieved_error: float
    method: str
    eliminated: tuple = ()
    band: tuple | None = None
    band_error: float = float("nan")
    bound_guaranteed: bool = False
    polynomial_order: int = 0
    variant: str = "square-root"
    reason: str = ""
    roundoff_floor: float = 0.0
    bound_uncertainty: float = float("nan")

    def to_json(self) -> dict:
        out = {"order": self.order, "full_order": self.full_order, "hsv": [float(x) for x in self.hsv],
               "bound": self.bound, "achieved_error": self.achieved_error, "method": self.method,
               "bound_guaranteed": self.bound_guaranteed, "roundoff_floor": self.roundoff_floor,
               "bound_uncertainty": self.bound_uncertainty if np.isfinite(self.bound_uncertainty) else None}
        if not self.bound_guaranteed:
            out["reason"] = self.reason
        if self.band is not None:
            out["band_hz"] = [float(x) for x in self.band]
            out["band_error"] = self.band_error
            out["variant"] = self.variant
        if self.polynomial_order:
            out["polynomial_order"] = self.polynomial_order
        return out


def _band_gramian(lam, V, W, B, band_w):
    """The band-limited Gramian ``(1/pi) Re int_band X X^H dw``, ``X = V diag(1/(i w - lam)) W B``,
    integrated exactly in modal coordinates (Gawronski and Juang)."""
    w1, w2 = band_w
    a = lam[:, None]
    bb = np.conj(lam)[None, :]

    def prim(w):   # primitive of 1/((i w - a)(-i w - conj b)) in w
        return -(-1j * np.log(1j * w - a) + 1j * np.log(-1j * w - bb)) / (a + bb)

    M = W @ B
    P = (V @ ((prim(w2) - prim(w1)) * (M @ M.conj().T)) @ V.conj().T).real / np.pi
    return 0.5 * (P + P.T)


def _band_factor(lam, V, W, B, band_w):
    """Factor L (``P = L L^T``) of the band-limited Gramian, by a clipped eigendecomposition."""
    lamP, U = np.linalg.eigh(_band_gramian(lam, V, W, B, band_w))
    keep = lamP > lamP.max() * 1e-15 if lamP.max() > 0 else np.zeros(len(lamP), bool)
    return U[:, keep] * np.sqrt(lamP[keep])


def _abs_factor(X):
    """``F`` with ``F F^T = |X|`` (the eigenvalues of the symmetric X made positive)."""
    lam, U = np.linalg.eigh(0.5 * (X + X.T))
    keep = np.abs(lam) > np.abs(lam).max() * 1e-14
    return U[:, keep] * np.sqrt(np.abs(lam[keep]))


def _band_factors_stable(A, T, Z, lam, V, W, B, C, band_w):
    """Stability-preserving frequency-limited Gramian factors (Gugercin and Antoulas): the
    band Gramians satisfy ``A P_w + P_w A^T + B_w = 0`` with an indefinite ``B_w``; replacing
    ``B_w`` by ``|B_w|`` gives Lyapunov equations with positive semidefinite right-hand
    sides, so the truncated model is stable, and Hammarling's method gives the factors."""
    Pw = _band_gramian(lam, V, W, B, band_w)
    Qw = _band_gramian(lam, W.T, V.T, C.T, band_w)
    Bh = _abs_factor(-(A @ Pw + Pw @ A.T))
    Ch = _abs_factor(-(A.T @ Qw + Qw @ A)).T
    return hammarling(T, Z, Bh, "T"), hammarling(T, Z, Ch, "N")


def _deflate_infinite(E, A):
    """Orthogonal ``Q, Z`` and the size ``n1`` of the finite part such that
    ``Q^T (sE - A) Z = [[s E11 - A11, s E12 - A12], [0, s E22 - A22]]`` with ``E11``
    invertible, ``E22`` strictly upper triangular (nilpotent) and ``A22`` upper triangular
    and invertible: the staircase of rank decisions on ``E`` (Van Dooren), one Jordan
    level of the infinite eigenvalues per step."""
    n = E.shape[0]
    Q, Z = np.eye(n), np.eye(n)
    E, A = E.copy(), A.copy()
    k = n                                    # size of the leading block still to deflate
    # rank decisions: the rounding of a deflation step carries eps * |A| into E, so zero
    # singular values of the next level come out near 1e-11 |E| for stiff stacks
    tol = max(n, 1) * 1e-10 * max(np.linalg.norm(E, 2), 1e-300)
    while k:
        U, sv, _ = np.linalg.svd(E[:k, :k])
        r = int(np.sum(sv > tol))
        if r == k:
            break
        # rows: the last k - r rows of U^T E[:k, :k] vanish
        E[:k], A[:k], Q[:, :k] = U.T @ E[:k], U.T @ A[:k], Q[:, :k] @ U
        E[r:k, :k] = 0.0
        # columns: compress those rows of A to [0, R] (RQ), R upper triangular and invertible
        R, Zk = scipy.linalg.rq(A[r:k, :k])          # A[r:k, :k] = R Zk, R is (k-r, k)
        Zt = Zk.T
        E[:, :k], A[:, :k], Z[:, :k] = E[:, :k] @ Zt, A[:, :k] @ Zt, Z[:, :k] @ Zt
        A[r:k, :r] = 0.0
        E[r:k, :k] = 0.0
        if np.min(np.abs(np.diag(A[r:k, r:k]))) <= tol * max(np.abs(A).max(), 1.0) / max(np.linalg.norm(E, 2), 1e-300):
            raise ReductionError("the pencil (A, E) is singular (det(sE - A) = 0 for all s): no transfer function")
        k = r
    return Q, Z, k, E, A


def proper_polynomial_split(sys_: DescriptorSystem):
    """Split a descriptor system with singular ``E`` into proper and polynomial parts.

    A staircase of rank decisions on ``E`` (:func:`_deflate_infinite`) separates the
    infinite eigenvalues at any index; a coupled generalized Sylvester equation (solved
    column by column on the triangular infinite block) decouples them.

    Returns
    -------
    proper : DescriptorSystem
        Invertible ``E``; carries the constant part in ``D``.
    polynomial : DescriptorSystem or None
        Nilpotent ``E``, zero ``D``: ``G = proper + polynomial`` exactly. None when the
        infinite part is only a constant (index 1), which is then folded into ``D``.
    """
    Q, Z, n1, BB, AA = _deflate_infinite(np.array(sys_.E), np.array(sys_.A))
    n2 = sys_.order - n1
    A11, A12, A22 = AA[:n1, :n1], AA[:n1, n1:], np.triu(AA[n1:, n1:])
    E11, E12, E22 = BB[:n1, :n1], BB[:n1, n1:], np.triu(BB[n1:, n1:], 1)
    Y = np.zeros((n1, n2))
    Zs = np.zeros((n1, n2))
    lu = scipy.linalg.lu_factor(E11) if n1 else None
    for j in range(n2):    # E11 Y + Zs E22 + E12 = 0 and A11 Y + Zs A22 + A12 = 0, column j
        Y[:, j] = -scipy.linalg.lu_solve(lu, E12[:, j] + Zs[:, :j] @ E22[:j, j]) if n1 else 0.0
        Zs[:, j] = -(A12[:, j] + A11 @ Y[:, j] + Zs[:, :j] @ A22[:j, j]) / A22[j, j]
    Bq = Q.T @ np.array(sys_.B)
    Cz = np.array(sys_.C) @ Z
    B1 = Bq[:n1] + Zs @ Bq[n1:]
    B2 = Bq[n1:]
    C1 = Cz[:, :n1]
    C2 = Cz[:, :n1] @ Y + Cz[:, n1:]
    D = np.array(sys_.D)
    poly = None
    if n2:
        if not np.any(E22):                     # index 1: a constant
            D = D - C2 @ np.linalg.solve(A22, B2)
        else:
            poly = DescriptorSystem(E22, A22, B2, C2, np.zeros_like(D), [f"p{i}" for i in range(n2)],
                                    sys_.inputs, sys_.outputs)
    proper = DescriptorSystem(E11, A11, B1, C1, D, [f"f{i}" for i in range(n1)], sys_.inputs, sys_.outputs)
    return proper, poly


def _proper(sys_: DescriptorSystem):
    """(proper part with invertible E, polynomial part or None, eliminated state names)."""
    if sys_.e_invertible:
        return sys_, None, ()
    try:
        std, gone = sys_.eliminate_algebraic()
        return std, None, gone
    except ValueError:
        proper, poly = proper_polynomial_split(sys_)
        return proper, poly, ()


def _check_stable(ev):
    if len(ev) and not ev.real.max() < 0:       # (NaN: not stable either)
        worst = ev[np.argmax(ev.real)]
        raise ReductionError(f"balanced truncation needs a stable system (pole at {worst:.4g} rad/s)")


def error_system(full: DescriptorSystem, reduced: DescriptorSystem) -> DescriptorSystem:
    """``G - G_r`` as one system (same inputs and outputs)."""
    E = scipy.linalg.block_diag(full.E, reduced.E)
    A = scipy.linalg.block_diag(full.A, reduced.A)
    return DescriptorSystem(E, A, np.vstack([full.B, reduced.B]), np.hstack([full.C, -reduced.C]),
                            full.D - reduced.D, None, full.inputs, full.outputs)


class _Prepared(NamedTuple):
    """The proper part in scaled standard form and its eigendecomposition (real and complex)."""

    std: DescriptorSystem
    poly: DescriptorSystem | None
    gone: tuple
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    rm: RealModal


class _Modal(NamedTuple):
    """The eigenvalues of ``A`` and, when its eigenvectors are well conditioned (1-norm condition
    below 1e8), the modal form of the full proper part (the complex eigenvectors themselves are
    formed only where needed: a band's Gramians, :meth:`RealModal.complex`)."""

    lam: np.ndarray
    cond: float
    form: ModalForm | None


def _prepare(sys_: DescriptorSystem) -> _Prepared:
    std, poly, gone = _proper(sys_)
    EA, EB = _solve_e(np.asarray(std.E), np.asarray(std.A), np.asarray(std.B))
    A, B, C = _scaled(EA, EB, np.array(std.C))
    rm = real_modal(A)
    _check_stable(rm.lam)
    return _Prepared(std, poly, gone, A, B, C, np.array(std.D), rm)


def _solve_e(E, A, B):
    """``(E^-1 A, E^-1 B)`` by solving: row scaling for a diagonal ``E``, a sparse LU for a sparse
    one (a stack's ``E = diag(I, M, c)`` has 6 x 6 mass blocks), else dense LU."""
    n = E.shape[0]
    d = np.diag(E)
    if np.count_nonzero(E) == np.count_nonzero(d):          # diagonal
        return A / d[:, None], B / d[:, None]
    if n > 200 and np.count_nonzero(E) < n * n / 10:
        lu = scipy.sparse.linalg.splu(scipy.sparse.csc_matrix(E))
        return lu.solve(np.asfortranarray(A)), lu.solve(np.asfortranarray(B, dtype=float))
    return np.linalg.solve(E, A), np.linalg.solve(E, B)


def _modal(p: _Prepared) -> _Modal:
    """The modal form of the full proper part, from the eigendecomposition :func:`_prepare` made
    (the one the modal route of the Gramians uses: never computed twice)."""
    rm = p.rm
    if rm.Wr is None or not rm.cond < 1e8:
        return _Modal(rm.lam, rm.cond, None)
    return _Modal(rm.lam, rm.cond, ModalForm(parts=(rm.lam, rm.right(p.C @ rm.Vr), rm.left(rm.Wr @ p.B), p.D)))


def _reduce(p: _Prepared, order, tol, norm, method: str, band, m: _Modal | None):
    """The reduced model by the Gramians of the variant that applies: ``(red, hsv, r, proj, variant,
    ||L_P||_F ||L_Q||_F)`` (the last for the bound's uncertainty; NaN for a band)."""
    A, B, C, D = p.A, p.B, p.C, p.D
    if band is None:
        basis = None
        if modal_route(p.rm):           # closed-form modal Gramians (well-conditioned eigenvectors)
            known = {} if m is None or m.form is None else {"WB": m.form.WB, "CV": m.form.CV}
            LP, LQ = modal_factors(p.rm, B, C, **known)
            basis = (p.rm.Vr, p.rm.Wr.T)
        else:                           # real Schur form and Hammarling's method
            T, Zs, _ = schur_form(A)
            LP, LQ = hammarling(T, Zs, B, "T"), hammarling(T, Zs, C, "N")
        return (*_project(A, B, C, D, LP, LQ, order, tol, norm, method, p.std, basis=basis), "square-root",
                float(np.linalg.norm(LP) * np.linalg.norm(LQ)))
    if m.form is None:
        raise ReductionError(f"frequency-limited truncation needs diagonalizable A (eigenvector condition {m.cond:.2g})")
    bw = (2 * np.pi * band[0], 2 * np.pi * band[1])
    V, W = p.rm.complex()
    # observability: the same integral for the dual system (A^T, C^T), eigenvectors W^T
    LP, LQ = _band_factor(m.lam, V, W, B, bw), _band_factor(m.lam, W.T, V.T, C.T, bw)
    red, hsv, r, proj = _project(A, B, C, D, LP, LQ, order, tol, norm, method, p.std)
    if np.all(np.linalg.eigvals(red.A).real < 0):
        return red, hsv, r, proj, "gawronski-juang", float("nan")
    T, Zs, _ = schur_form(A)
    LP, LQ = _band_factors_stable(A, T, Zs, m.lam, V, W, B, C, bw)
    return (*_project(A, B, C, D, LP, LQ, order, tol, norm, method, p.std), "gugercin-antoulas", float("nan"))


def _unstable(p: _Prepared, proj, hsv, r: int, lam) -> ReductionError:
    """Why a reduction of a stable model came out unstable (its poles ``lam``), and the largest
    order whose plain truncation is stable (the leading blocks of the kept states' ``W^T A T``)."""
    Ab, pole = proj[0].T @ p.A @ proj[1], lam[np.argmax(lam.real)]
    nxt = f", then {hsv[r]:.4g}" if r < len(hsv) else ""
    tried = range(r - 1, max(r // 2, r - 64, 0), -1)         # the first stable one, within a bounded search
    stable = next((k for k in tried if np.linalg.eigvals(Ab[:k, :k]).real.max() < 0), None)
    lower = f"; truncation to order {stable} is stable" if stable else "; choose a lower order"
    return ReductionError(
        f"the reduced model of order {r} is unstable (pole at {pole:.4g} rad/s): it keeps Hankel singular "
        f"values down to {hsv[r - 1]:.4g} ({hsv[r - 1] / hsv[0]:.2g} of the largest){nxt}; truncation is "
        f"stable only when the last kept value exceeds the first discarded one by more than their "
        f"rounding{lower}", order=r, hsv=hsv, stable_order=stable)


class _Errors(NamedTuple):
    achieved: float
    band_error: float
    floor: float


def _achieved(p: _Prepared, m: _Modal, red: DescriptorSystem, hsv, r: int, proj, norm, band) -> _Errors:
    """The achieved error ``||G - G_r||_inf`` (and over the band), and its round-off floor: the
    peaks located on the modal form of ``G`` computed once (:func:`_modal`) joined with the reduced
    model's, their values by exact solves."""
    rr = real_modal(red.A)                  # one dgeev (optimal workspace), the real V^-1
    lam_r = rr.lam
    if len(lam_r) and not lam_r.real.max() < 0:
        raise _unstable(p, proj, hsv, r, lam_r)
    exact = partial(_error_response, p.std, red)
    modal = red_modal = None
    if m.form is not None and rr.Wr is not None:
        V_r, Wr = rr.complex()
        if np.abs(V_r).sum(axis=0).max() * np.abs(Wr).sum(axis=0).max() < 1e8:
            red_modal = (V_r, Wr, red.C @ V_r, Wr @ red.B)
            modal = m.form.combined(ModalForm(parts=(lam_r, *red_modal[2:], red.D)))
    err_sys = error_system(p.std, red) if modal is None else None     # the modal form and exact solves suffice
    poles = np.concatenate([m.lam, lam_r])
    achieved, f_peak = hinf_norm(err_sys, modal=modal, exact=exact, poles=poles)
    n, D = p.A.shape[0], p.D
    g_low = norm if norm is not None else max(hsv[0] if len(hsv) else 0.0, np.linalg.norm(D, 2) if np.any(D) else 0.0)
    floor = roundoff_floor(red, f_peak, *projection_rounding(p.A, p.B, p.C, proj), n * _EPS * g_low, lam_r,
                           red_modal)
    band_err = (hinf_norm(err_sys, modal=modal, exact=exact, band=band, poles=poles)[0] if band is not None
                else achieved)
    return _Errors(float(achieved), float(band_err), floor)


def _error_response(full: DescriptorSystem, reduced: DescriptorSystem, f_hz):
    """``G(f) - G_r(f)``, each by its own exact solve (small systems by one dense LAPACK solve per
    frequency without refinement: it has no setup cost, and ``sigma_max`` needs only normwise
    accuracy; at ``f = 0`` a real one, ``-A x = B``)."""
    if full.order > _DENSE_ORDER:
        return full.freqresp(f_hz) - reduced.freqresp(f_hz, "dense")
    f = np.atleast_1d(np.asarray(f_hz, float))
    out = np.empty((len(f),) + full.D.shape, complex)
    D = full.D - reduced.D
    for i, fi in enumerate(f):            # a few frequencies: LAPACK directly, no wrapper overhead
        out[i] = D + _solved(full, fi) - _solved(reduced, fi)
    return out


def _solved(sys_: DescriptorSystem, f: float):
    """``C (i w E - A)^-1 B`` at one frequency by one LAPACK solve (a real one at ``f = 0``)."""
    if f == 0:
        lu, piv, X, info = dgesv(-sys_.A, sys_.B)
    else:                                 # i w E - A formed in Fortran order: LAPACK takes it in place
        M = np.empty(sys_.A.shape, complex, order="F")
        np.negative(sys_.A, out=M.real)
        np.multiply(sys_.E, 2 * np.pi * f, out=M.imag)
        lu, piv, X, info = zgesv(M, sys_.B, overwrite_a=1)
    if info != 0:
        raise np.linalg.LinAlgError(f"singular pencil at {f:.6g} Hz (LAPACK gesv info {info})")
    return sys_.C @ X


_DENSE_ORDER = 200


def _with_polynomial(red: DescriptorSystem, poly: DescriptorSystem | None) -> DescriptorSystem:
    """The reduced proper part and the polynomial part, kept exactly, as one system."""
    if poly is None:
        return red
    return DescriptorSystem(scipy.linalg.block_diag(red.E, poly.E), scipy.linalg.block_diag(red.A, poly.A),
                            np.vstack([red.B, poly.B]), np.hstack([red.C, poly.C]), red.D,
                            list(red.states) + list(poly.states), red.inputs, red.outputs)


def balanced_truncation(sys_: DescriptorSystem, order: int | None = None, tol: float | None = None,
                        method: str = "truncate", band=None, check: bool = True) -> ReductionResult:
    """Reduce ``sys_`` by square-root balanced truncation.

    Parameters
    ----------
    order : int, optional
        Order of the reduced (proper) model.
    tol : float, optional
        Else the smallest order whose bound is below ``tol * ||G||`` (H-infinity norm of
        the proper part, over the band when one is given).
    method : {"truncate", "matchdc"}
    band : (fmin, fmax), optional
        Frequency-limited balanced truncation for this band (Hz).
    check : bool
        Compute the achieved error, its round-off floor and the bound's uncertainty (default).
        ``False`` gives the reduced model, the Hankel singular values and the bound only (what
        SLICOT's AB09AD gives): ``achieved_error`` and the floors are NaN and ``bound_guaranteed``
        is False with that reason. The reduced model's stability is checked either way.

    Raises
    ------
    ReductionError
        When the system is unstable, or a frequency-limited reduction came out unstable.
    """
    if method not in ("truncate", "matchdc"):
        raise ValueError("method must be truncate or matchdc")
    if band is not None:
        band = (float(band[0]), float(band[1]))
        if not 0 < band[0] < band[1] < np.inf:
            raise ValueError(f"band must be 0 < fmin < fmax, got {band}")
    if order is None and tol is None:
        raise ValueError("give an order or a tolerance")
    p = _prepare(sys_)
    m = _modal(p) if (band is not None or check or order is None) else None
    norm = hinf_norm(p.std, modal=m.form, band=band, poles=m.lam)[0] if order is None else None
    red, hsv, r, proj, variant, factors = _reduce(p, order, tol, norm, method, band, m)
    bound = float(2 * hsv[r:].sum())
    red_full = _with_polynomial(red, p.poly)
    poly_order = 0 if p.poly is None else p.poly.order
    if not check:
        lam = np.linalg.eigvals(red.A) if red.A.size else np.zeros(0)
        if len(lam) and not lam.real.max() < 0:         # never an unstable result, checked or not
            raise _unstable(p, proj, hsv, r, lam)
        return ReductionResult(red_full, hsv, r, sys_.order, bound, float("nan"), method, p.gone, band,
                               float("nan"), False, poly_order, variant, "the error was not checked (check=False)",
                               float("nan"), float("nan"))
    err = _achieved(p, m, red, hsv, r, proj, norm, band)
    unc = float("nan")                  # not computed for a band: no claim to qualify
    if band is None:
        unc = (bound_uncertainty(m.form, *p.rm.vector_norms(), p.A, p.B, p.C, r, factors) if m.form is not None
               else float(2 * np.abs(hsv_perturbed(p.A, p.B, p.C)[r:] - hsv[r:]).sum()))
        reason = bound_reason(bound, err.achieved, err.floor, unc)
    else:
        reason = ("frequency-limited truncation: 2 x the discarded band Hankel singular values "
                  "is not a bound on the error")
    return ReductionResult(red_full, hsv, r, sys_.order, bound, err.achieved, method, p.gone,
                           band, err.band_error, not reason, poly_order, variant, reason, err.floor, unc)


_EPS = np.finfo(float).eps


def _scaled(A, B, C):
    """The state coordinates scaled, ``x = S x_s`` with ``S`` diagonal (powers of 2, so exact),
    by LAPACK's balancing of ``A`` (rows and columns of equal norm; with numba its scaling step by step
    in one compiled pass, :func:`reduction.modal_kernel.balance`): a 1e6 kg body on soft
    pads has velocity and position rows of ``E^-1 A`` 1e6 apart. The transfer function and
    the Hankel singular values are unchanged; the Schur form, the Gramian factors and the
    balancing projection are computed on better scaled numbers."""
    if not A.size:
        return A, B, C
    run = engine_kernel("auto")
    As, s = run.balance(np.ascontiguousarray(A, float)) if run is not None else (None, ())
    if not len(s):                  # no numba, or norms near over- or underflow: LAPACK's own
        As, _, _, s, _ = dgebal(A, scale=1, permute=0)      # As = S^-1 A S, exactly
    return As, B / s[:, None], C * s[None, :]


@lru_cache(maxsize=64)
def _gesdd_lwork(rows: int, cols: int) -> int:
    """``dgesdd``'s optimal workspace for the thin SVD of a ``rows x cols`` matrix, queried once per shape."""
    return int(dgesdd_lwork(rows, cols, compute_uv=1, full_matrices=0)[0])


def _svd(M):
    """``U, s, Vt`` of ``M`` (thin) by LAPACK ``dgesdd`` directly, the optimal workspace queried (numpy's
    SVD in between costs as much again on a 72-state model)."""
    if not M.size:
        return np.linalg.svd(M, full_matrices=False)
    lwork = _gesdd_lwork(*M.shape)
    U, s, Vt, info = dgesdd(M, compute_uv=1, full_matrices=0, lwork=lwork, overwrite_a=1)
    if info != 0:
        raise np.linalg.LinAlgError(f"the SVD did not converge (dgesdd info {info})")
    return U, s, Vt


def _project(A, B, C, D, LP, LQ, order, tol, norm, method, std, basis=None):
    """Square-root projection on the Gramian factors: (reduced system, HSVs, order, and
    the projection ``(W, T)`` of the kept states). With ``basis = (X, Y)`` the factors are in other
    coordinates, ``P = X L_P L_P^T X^T`` and ``Q = Y L_Q L_Q^T Y^T`` with ``Y^T X = I`` (the modal
    ones): the singular values come from ``L_Q^T L_P`` there, the projection is mapped back."""
    U, hsv, Vt = _svd((LP.T @ LQ).T)        # L_Q^T L_P in Fortran order: LAPACK takes it in place
    n = A.shape[0]
    hsv = np.concatenate([hsv, np.zeros(max(n - len(hsv), 0))])[:n]
    if order is None:
        tails = 2 * np.concatenate([np.cumsum(hsv[::-1])[::-1][1:], [0.0]])   # bound if keeping r = 1..n
        ok = np.nonzero(tails <= tol * norm)[0]
        order = int(ok[0]) + 1 if len(ok) else n
    nz = int(np.sum(hsv > hsv[0] * 1e-14)) if len(hsv) and hsv[0] > 0 else 0
    order = int(min(max(order, 1), max(nz, 1)))
    k = nz if method == "matchdc" else order
    s = hsv[:k] ** -0.5
    Tp = LP @ Vt[:k].T * s
    Wp = LQ @ U[:, :k] * s
    if basis is not None:
        Tp, Wp = basis[0] @ Tp, basis[1] @ Wp
    Ab, Bb, Cb = Wp.T @ A @ Tp, Wp.T @ B, C @ Tp
    if method == "matchdc" and order < k:
        r = order
        A11, A12, A21, A22 = Ab[:r, :r], Ab[:r, r:], Ab[r:, :r], Ab[r:, r:]
        X = np.linalg.solve(A22, np.hstack([A21, Bb[r:]]))
        Ar = A11 - A12 @ X[:, :r]
        Br = Bb[:r] - A12 @ X[:, r:]
        Cr = Cb[:, :r] - Cb[:, r:] @ X[:, :r]
        Dr = D - Cb[:, r:] @ X[:, r:]
    else:
        Ar, Br, Cr, Dr = Ab[:order, :order], Bb[:order], Cb[:, :order], D
    red = DescriptorSystem(np.eye(order), Ar, Br, Cr, Dr, [f"z{i}" for i in range(order)], std.inputs, std.outputs)
    return red, hsv, order, (Wp[:, :order], Tp[:, :order])
