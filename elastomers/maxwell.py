r"""Generalized Maxwell fits: passive by construction.

.. math:: K(s) = k_0 + \sum_i k_i \frac{s}{s + a_i}, \qquad k_0, k_i \ge 0,\ a_i > 0,

a spring ``k0`` in parallel with spring–dashpot branches (``k_i``, ``c_i = k_i / a_i``):
real springs and dashpots, every branch dissipating. The weights are found by
non-negative least squares for given relaxation rates ``a_i``, which are then moved
by nonlinear least squares (variable projection).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares, nnls

from .rational import RationalStiffness
from .vectfit import relative_weights


def _columns(s, a):
    return np.column_stack([np.ones_like(s)] + [s / (s + ai) for ai in a])


def _solve(s, K, a, wr, wi):
    Phi = _columns(s, a)
    M = np.vstack([wr[:, None] * Phi.real, wi[:, None] * Phi.imag])
    b = np.concatenate([wr * K.real, wi * K.imag])
    scale = np.maximum(np.linalg.norm(M, axis=0), 1e-300)
    x, _ = nnls(M / scale, b, maxiter=50 * M.shape[1])
    x = x / scale
    return x, M @ x - b


def maxwell_fit(f_hz, K, order: int, *, weights=None, refine: bool = True) -> RationalStiffness:
    """Fit ``K(f)`` by a generalized Maxwell model with ``order`` branches.

    Returns the model as a :class:`~elastomers.rational.RationalStiffness`
    (real poles ``-a_i``, residues ``-k_i a_i``, ``d = k0 + sum k_i``).
    """
    f = np.asarray(f_hz, float)
    K = np.asarray(K, complex)
    s = 2j * np.pi * f
    wr, wi = relative_weights(K, weights)
    fpos = f[f > 0]
    a0 = 2 * np.pi * np.logspace(np.log10(fpos.min() / 3), np.log10(fpos.max() * 3), order)

    def resid(la):
        return _solve(s, K, np.exp(la), wr, wi)[1]

    la = np.log(a0)
    if refine and order > 0:
        lo, hi = np.log(2 * np.pi * fpos.min() / 100), np.log(2 * np.pi * fpos.max() * 100)
        opt = least_squares(resid, la, bounds=(lo, hi), method="trf", max_nfev=200 * order).x
        if np.sum(resid(opt) ** 2) < np.sum(resid(la) ** 2):
            la = opt
    a = np.exp(la)
    x, _ = _solve(s, K, a, wr, wi)
    k0, ks = x[0], x[1:]
    keep = ks > 0
    poles = tuple(complex(-ai) for ai in a[keep])
    res = tuple(complex(-ki * ai) for ki, ai in zip(ks[keep], a[keep]))
    return RationalStiffness(k0 + ks.sum(), 0.0, poles, res)
