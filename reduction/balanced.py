r"""Balanced truncation (square root) with its error bound, and the DC-matching variant.

For a stable system (E invertible, or made so by eliminating algebraic states) the
Gramians ``P, Q`` solve ``A P + P A^T + B B^T = 0`` and ``A^T Q + Q A + C^T C = 0``
(with ``A, B`` of ``E^{-1} A, E^{-1} B``, applied by solving). Their Cholesky factors come directly
from Hammarling's method (slycot SB03OD), so they stay correct when the Gramians are
numerically semidefinite (a plain Cholesky of the Gramian fails there). The Hankel singular values are the singular values of
``L_Q^T L_P``; the reduced model keeps the largest, and

.. math:: \| G - G_r \|_\infty \le 2 \sum_{i > r} \sigma_i .

``method="matchdc"`` residualizes instead of truncating (singular perturbation): the
same bound holds and the DC gain is kept exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .descriptor import DescriptorSystem
from .norms import hinf_norm


@dataclass(frozen=True, eq=False)
class ReductionResult:
    """A reduced model and what it costs.

    Attributes
    ----------
    reduced : DescriptorSystem
    hsv : ndarray
        Hankel singular values of the full model, descending.
    order, full_order : int
    bound : float
        ``2 * sum`` of the discarded Hankel singular values.
    achieved_error : float
        ``||G - G_r||_inf``, computed.
    method : str
    eliminated : tuple of str
        Algebraic states eliminated before reduction.
    """

    reduced: DescriptorSystem
    hsv: np.ndarray
    order: int
    full_order: int
    bound: float
    achieved_error: float
    method: str
    eliminated: tuple = ()

    def to_json(self) -> dict:
        return {"order": self.order, "full_order": self.full_order, "hsv": [float(x) for x in self.hsv],
                "bound": self.bound, "achieved_error": self.achieved_error, "method": self.method}


def _factor(G):
    lam, V = np.linalg.eigh(0.5 * (G + G.T))
    lam = np.clip(lam, 0.0, None)
    return V * np.sqrt(lam)


def _hammarling(A, B):
    """Cholesky factor L (P = L L^T) of ``A P + P A^T + B B^T = 0``, computed directly by
    Hammarling's method (slycot SB03OD), never forming P: correct also when P is
    numerically semidefinite."""
    import slycot

    n, m = B.shape
    Bt = np.zeros((max(m, n), n))
    Bt[:m] = B.T
    U, scale, _ = slycot.sb03od(n, m, np.array(A.T, order="F"), np.zeros((n, n)), Bt, "C", fact="N", trans="N")
    return U.T / scale


def gramian_factors(sys_: DescriptorSystem):
    """``(A, B, C, D, L_P, L_Q)`` of the standard form with ``P = L_P L_P^T``, ``Q = L_Q L_Q^T``."""
    A = np.linalg.solve(sys_.E, sys_.A)
    B = np.linalg.solve(sys_.E, sys_.B)
    ev = np.linalg.eigvals(A)
    if not np.all(ev.real < 0):
        raise ValueError("balanced truncation needs a stable system")
    try:
        LP, LQ = _hammarling(A, B), _hammarling(A.T, np.array(sys_.C).T)
    except ImportError:      # without slycot: Bartels-Stewart, factored by clipped eigh
        P = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
        Q = scipy.linalg.solve_continuous_lyapunov(A.T, -sys_.C.T @ sys_.C)
        LP, LQ = _factor(P), _factor(Q)
    return A, B, np.array(sys_.C), np.array(sys_.D), LP, LQ


def error_system(full: DescriptorSystem, reduced: DescriptorSystem) -> DescriptorSystem:
    """``G - G_r`` as one system (same inputs and outputs)."""
    E = scipy.linalg.block_diag(full.E, reduced.E)
    A = scipy.linalg.block_diag(full.A, reduced.A)
    return DescriptorSystem(E, A, np.vstack([full.B, reduced.B]), np.hstack([full.C, -reduced.C]),
                            full.D - reduced.D, None, full.inputs, full.outputs)


def balanced_truncation(sys_: DescriptorSystem, order: int | None = None, tol: float | None = None,
                        method: str = "truncate") -> ReductionResult:
    """Reduce ``sys_`` by square-root balanced truncation.

    Parameters
    ----------
    order : int, optional
        Order of the reduced model.
    tol : float, optional
        Else the smallest order whose bound is below ``tol * ||G||_inf``.
    method : {"truncate", "matchdc"}
    """
    if method not in ("truncate", "matchdc"):
        raise ValueError("method must be truncate or matchdc")
    std, gone = sys_.eliminate_algebraic()
    A, B, C, D, LP, LQ = gramian_factors(std)
    U, hsv, Vt = np.linalg.svd(LQ.T @ LP)
    n = len(hsv)
    tails = 2 * np.concatenate([np.cumsum(hsv[::-1])[::-1][1:], [0.0]])   # bound if keeping r = 1..n
    if order is None:
        if tol is None:
            raise ValueError("give an order or a tolerance")
        norm = hinf_norm(std)[0]
        ok = np.nonzero(tails <= tol * norm)[0]
        order = int(ok[0]) + 1 if len(ok) else n
    order = int(min(max(order, 1), n))
    keep = hsv > hsv[0] * 1e-14 if method == "matchdc" else np.arange(n) < order
    k = int(np.sum(keep)) if method == "matchdc" else order
    s = hsv[:k] ** -0.5
    T = LP @ Vt[:k].T * s
    W = LQ @ U[:, :k] * s
    Ab, Bb, Cb = W.T @ A @ T, W.T @ B, C @ T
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
    bound = float(2 * hsv[order:].sum())
    achieved = hinf_norm(error_system(std, red))[0]
    return ReductionResult(red, hsv, order, sys_.order, bound, float(achieved), method, gone)
