r"""Round-off of balanced truncation: the Schur form and Hammarling factors it starts from, the
error rounding puts into the reduced model, and the uncertainty of the error bound.

* :func:`schur_form` — the real Schur form and its eigenvalues (one LAPACK ``dgees``).
* :func:`hammarling` — Cholesky factors of the Gramians on that form (slycot SB03OD).
* :func:`roundoff_floor` — first-order size of the error the rounding of ``W^T A T`` etc.
  puts into ``G_r``.
* :func:`bound_uncertainty` — how much rounding can move the discarded Hankel singular values,
  from the modal form the error check computes anyway: the Hankel singular values move by at
  most the Hankel norm, hence by at most the H-infinity norm, of the change of ``G`` (Weyl), and
  the change the Schur form's backward error ``dA`` (``n eps ||A||_F``) and the rounding of
  ``B, C`` can make is bounded to first order on the modal form, eigenvalue condition numbers
  included. (The older check, :func:`hsv_perturbed`, computes them again in rotated
  coordinates: a second Schur form and two more Hammarling solves; it is kept for systems
  without a usable modal form.)
* :func:`bound_reason` — why ``achieved <= bound`` cannot be claimed.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from scipy.linalg.lapack import dgees

from .modal_peaks import engine_kernel
from .norms import sigma_max

_EPS = np.finfo(float).eps


def schur_form(A):
    """``(T, Z, lam)``: ``A = Z T Z^T`` in real Schur form and the eigenvalues, by one LAPACK
    ``dgees`` (no eigenvectors: the Schur vectors are all balanced truncation needs)."""
    n = A.shape[0]
    if n == 0:
        return np.zeros((0, 0)), np.zeros((0, 0)), np.zeros(0, complex)
    # the optimal workspace (a query): with LAPACK's minimum the Hessenberg QR runs without its
    # aggressive early deflation, 4x slower on the ISS model
    lwork = int(dgees(lambda a, b: None, A, compute_v=1, sort_t=0, lwork=-1)[-2][0])
    T, _, wr, wi, Z, _, info = dgees(lambda a, b: None, A, compute_v=1, sort_t=0, lwork=max(lwork, 8 * n))
    if info != 0:
        raise np.linalg.LinAlgError(f"the Schur form did not converge (dgees info {info})")
    return T, Z, wr + 1j * wi


def hammarling(T, Z, B, trans):
    """Cholesky factor L of a Lyapunov solution by Hammarling's method (slycot SB03OD) on the
    real Schur form ``A = Z T Z^T``; never forms the Gramian, so it is correct also when the
    Gramian is numerically semidefinite.

    ``trans="T"``: ``A P + P A^T + B B^T = 0`` with ``B`` (n, m), returns L with P = L L^T.
    ``trans="N"``: ``A^T Q + Q A + B^T B = 0`` with ``B`` (p, n), returns L with Q = L L^T.
    """
    import slycot

    n = T.shape[0]
    if trans == "T":
        m = B.shape[1]
        Bt = np.zeros((n, max(m, n)))
        Bt[:, :m] = B
    else:
        m = B.shape[0]
        Bt = np.zeros((max(m, n), n))
        Bt[:m] = B
    U, scale, _ = slycot.sb03od(n, m, np.array(T, order="F"), np.array(Z, order="F"), np.array(Bt, order="F"),
                                "C", fact="F", trans=trans)
    U = np.triu(U[:n, :n])
    # trans T: P = U U^T; trans N: Q = U^T U
    return (U if trans == "T" else U.T) / scale



def roundoff_floor(red, f_peak, dA, dB, dC, g_floor, poles=None, modal=None, engine: str = "auto"):
    """The error that rounding alone puts into the reduced model, to first order: its
    matrices ``W^T A T``, ``W^T B``, ``C T`` are wrong elementwise by up to ``dA, dB, dC``
    (``n eps |W|^T |A| |T|`` etc.), which moves ``G_r(i w)`` by
    ``|C_r R| dA |R B_r| + |C_r R| dB + dC |R B_r|`` (``R = (i w - A_r)^-1``, large at lightly
    damped poles); taken at the error's peak and at every pole of ``G_r``, never below
    ``g_floor`` (``n eps ||G||_inf``, or ``n eps max(sigma_1, ||D||)`` when the norm was not
    computed: ``sigma_1 <= ||G||_inf``); ``poles``: those of ``G_r`` when known; ``modal``:
    ``(V, W, C_r V, W B_r)`` of the eigendecomposition ``A_r = V diag(poles) W`` when known (well
    conditioned), then ``R = V diag(1 / (i w - poles)) W`` instead of two solves (with numba and at
    most 3 inputs or outputs in one compiled call, :func:`reduction.modal_kernel.floor_worst`);
    ``engine``: ``"auto"``, ``"kernel"`` or ``"numpy"``."""
    run = engine_kernel(engine) if min(red.D.shape) <= 3 else None
    if modal is not None and poles is not None and run is not None and red.order:      # one compiled call
        V, W, CV, WB, lam = (np.ascontiguousarray(x, complex) for x in (*modal, poles))
        worst = run.floor_worst(float(2 * np.pi * f_peak), lam, V, W, CV, WB,
                                *(np.ascontiguousarray(x, float) for x in (dA, dB, dC)))
        return float(max(worst, g_floor))
    if poles is None:
        poles = np.linalg.eigvals(red.A) if red.order else np.zeros(0)
    w = np.abs(np.asarray(poles).imag)
    if np.isfinite(f_peak):
        w = np.append(w, 2 * np.pi * f_peak)
    w = np.unique(w)
    if not len(w) or not red.order:
        return float(g_floor)
    if modal is not None and poles is not None:
        V, W, CV, WB = modal
        d = 1.0 / (1j * w[:, None] - np.asarray(poles)[None, :])
        RB, CR = np.abs(V @ (d[:, :, None] * WB)), np.abs((CV * d[:, None, :]) @ W)
    else:
        M = 1j * w[:, None, None] * np.eye(red.order) - red.A          # all frequencies at once
        try:
            RB = np.abs(np.linalg.solve(M, np.broadcast_to(red.B, (len(w),) + red.B.shape)))
            CR = np.abs(np.swapaxes(np.linalg.solve(np.swapaxes(M, 1, 2),
                                                    np.broadcast_to(red.C.T, (len(w),) + red.C.T.shape)), 1, 2))
        except np.linalg.LinAlgError:
            return np.inf
    worst = sigma_max(CR @ (dA @ RB + dB) + dC @ RB).max()     # a first-order size: closed form suffices
    return float(max(worst, g_floor))


def projection_rounding(A, B, C, proj):
    """Elementwise rounding bounds ``(dA, dB, dC)`` of ``W^T A T``, ``W^T B``, ``C T``:
    ``n eps |W|^T |A| |T|`` etc. (for ``matchdc`` those of the balanced matrices before the
    residualization, which is taken as exact)."""
    W, T = np.abs(proj[0]), np.abs(proj[1])
    c = A.shape[0] * _EPS
    return c * (W.T @ np.abs(A) @ T), c * (W.T @ np.abs(B)), c * (np.abs(C) @ T)


def hsv_perturbed(A, B, C):
    """The Hankel singular values computed again in coordinates turned by one Householder
    reflection ``H = I - 2 v v^T`` (``v`` the normalised ones vector): the same numbers in
    exact arithmetic, so their difference from the first computation measures the
    rounding the Schur form and Hammarling's method carry into them (large when
    ``sep(A, -A^T)`` is tiny: lightly damped poles, nearly uncontrollable modes)."""
    n = A.shape[0]
    v = np.full(n, 1 / np.sqrt(n))

    def h(X):                                   # H @ X
        return X - 2 * np.outer(v, v @ X)

    Ah = h(h(A).T).T
    T, Z = scipy.linalg.schur(Ah, output="real")
    LP, LQ = hammarling(T, Z, h(B), "T"), hammarling(T, Z, h(C.T).T, "N")
    hsv = np.linalg.svd(LQ.T @ LP, compute_uv=False)
    return np.concatenate([hsv, np.zeros(max(n - len(hsv), 0))])[:n]


def bound_reason(bound, achieved, floor, unc):
    """Why ``achieved_error <= bound`` cannot be claimed ("" when it can): the computed error
    exceeds it, it lies below the round-off floor, or the margin between them is smaller
    than the numerical uncertainty of both (round-off floor plus the bound's uncertainty)."""
    if not achieved <= bound:
        return f"the achieved error {achieved:.6g} exceeds the bound {bound:.6g} (by {achieved - bound:.3g})"
    if bound < floor:
        return (f"the bound {bound:.4g} is below the round-off floor {floor:.4g} "
                "(eps * n * ||G||_inf * ||W|| ||T|| of the balancing projection)")
    if bound - achieved < floor + unc:
        return (f"the margin bound - achieved error = {bound - achieved:.4g} is below the numerical "
                f"uncertainty {floor + unc:.4g} (round-off floor {floor:.4g}; the bound's uncertainty "
                f"{unc:.4g}: 2 x the change of the discarded Hankel singular values in rotated coordinates)")
    return ""


def bound_uncertainty(form, vnorm, wnorm, A, B, C, r: int, factors: float) -> float:
    """How much rounding makes ``2 sum_{i > r} sigma_i`` uncertain as a bound on ``||G - G_r||_inf``:
    ``u + 2 (n - r) n eps ||L_P||_F ||L_Q||_F``.

    The reduced model is the balanced truncation of the system ``G~`` the Schur form is exact for
    (``A + dA``, ``dA`` its backward error ``n eps ||A||_F``, and ``B + dB``, ``C + dC`` rounded
    alike), so ``||G - G_r|| <= ||G - G~|| + 2 sum_{i > r} sigma_i(G~)``. The first term is at most
    ``u``, a first-order bound of ``||C R dA R B + C R dB + dC R B||`` (``R = (i w - A)^-1``) on the
    modal form, ``||C R(i w)|| <= sum_k ||C v_k|| ||w_k|| / |i w - lam_k|`` (``w_k`` the rows of
    ``V^-1``: eigenvalue condition numbers included) and ``||R(i w) B||`` alike, bounded for all
    ``w`` at once by ``|i w - lam_k| >= |Re lam_k|`` (a sum of every mode's peak: no grid, so no
    frequency between grid points escapes it; on the SLICOT models and the stacks 4-20x the largest
    value on a pole-anchored grid, which the margin exceeds by orders of magnitude). The second
    differs from the computed bound by the
    rounding of the Hammarling factors and of their SVD, at most ``n eps ||L_P|| ||L_Q||`` per value.

    Parameters
    ----------
    form : ModalForm
        Of ``(A, B, C)``: ``lam``, ``CV = C V``, ``WB = V^-1 B``.
    vnorm, wnorm : ndarrays
        The 2-norms of the eigenvectors ``v_k`` (columns of ``V``) and of the rows ``w_k`` of ``V^-1``.
    factors : float
        ``||L_P||_F ||L_Q||_F`` of the Gramian factors.
    """
    n = A.shape[0]
    if n == 0 or r >= n:
        return 0.0
    c = n * _EPS
    dA, dB, dC = c * np.linalg.norm(A), c * np.linalg.norm(B), c * np.linalg.norm(C)
    # sup over all w at once: |i w - lam_k| >= |Re lam_k| (> 0, the system is stable)
    run = engine_kernel("auto")
    if run is not None:
        a, b = run.mode_peak_sums(np.ascontiguousarray(form.lam, complex), np.ascontiguousarray(form.CV, complex),
                                  np.ascontiguousarray(form.WB, complex), vnorm, wnorm)
    else:
        cv = np.sqrt(np.sum(form.CV.real ** 2 + form.CV.imag ** 2, axis=0)) * wnorm
        wb = np.sqrt(np.sum(form.WB.real ** 2 + form.WB.imag ** 2, axis=1)) * vnorm
        re = np.abs(form.lam.real)
        a, b = float(np.sum(cv / re)), float(np.sum(wb / re))
    worst = a * (b * dA + dB) + b * dC
    return float(worst + 2 * (n - r) * c * factors)
