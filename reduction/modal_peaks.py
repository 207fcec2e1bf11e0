r"""Peaks of ``sigma_max(G(i w))`` on a modal form by safeguarded Newton steps, all candidates at once.

On the modal form ``G(i w) = sum_k K_k / (i w - lambda_k) + D`` the derivatives in ``w`` are
closed form, ``G' = -i sum_k K_k / (i w - lambda_k)^2`` and ``G'' = -2 sum_k K_k / (i w - lambda_k)^3``,
so the largest eigenvalue ``mu = sigma_max^2`` of ``G^H G`` has (for a simple ``mu``, eigenvectors
``x_j`` of ``G^H G``)

.. math:: \mu' = x_1^H (G^H G)' x_1, \qquad
          \mu'' = x_1^H (G^H G)'' x_1 + 2 \sum_{j > 1} \frac{|x_j^H (G^H G)' x_1|^2}{\mu - \mu_j}.

:func:`newton_peaks` takes one batched evaluation of ``(mu, mu', mu'')`` at every candidate per
step (instead of one call per bracket sample) and steps to ``-mu' / mu''`` inside the candidate's
bracket (which it shrinks by the sign of ``mu'``; a step that leaves it, or a point where ``mu`` is
not concave, bisects instead). A candidate is done when the quadratic model says the maximum
exceeds the value at the evaluated point by at most ``vtol`` of it, or by so little that one more
Newton step, taken without evaluating, lands within that (:data:`PREDICT`); candidates not done after a
few steps (a peak where two singular values cross is not smooth) are returned as such, for the
caller to refine by sampling.

With numba (``pip install ssstack[fast]``) the steps run in one compiled call for all candidates
(:mod:`reduction.modal_kernel`, the same arithmetic point by point); without it, in numpy, batched
over the candidates.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np


@lru_cache(maxsize=1)
def kernel():
    """The compiled kernels (the module :mod:`reduction.modal_kernel`), or None without numba."""
    try:
        from . import modal_kernel
    except ImportError:
        return None
    return modal_kernel


ENGINES = ("auto", "kernel", "numpy")


def engine_kernel(engine: str):
    """The kernel module for ``engine`` (None for ``"numpy"``, or ``"auto"`` without numba)."""
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
    run = kernel() if engine != "numpy" else None
    if engine == "kernel" and run is None:
        raise ImportError("the modal kernels need numba (pip install ssstack[fast])")
    return run


def _h(X):
    """The conjugate transpose of each matrix of a stack."""
    return np.conj(np.swapaxes(X, -1, -2))


def modal_mu(lam, K, D, w):
    """``(mu, mu', mu'')`` of ``mu = sigma_max(G(i w))^2`` at the angular frequencies ``w``, for
    ``G(s) = (1 / (s - lam)) @ K`` (``K`` (n, p m), row ``k`` the residue ``K_k`` flattened) ``+ D``;
    ``mu''`` is NaN where the largest singular value is (numerically) multiple."""
    w = np.asarray(w, float)
    nf, (p, m) = len(w), D.shape
    R = 1.0 / (1j * w[:, None] - lam[None, :])
    R2 = R * R
    # G - D, G' = -i sum_k K_k R^2 and G'' = -2 sum_k K_k R^3 as one product
    S = (np.concatenate([R, -1j * R2, -2.0 * (R2 * R)]) @ K).reshape(3, nf, p, m)
    S[0] += D
    if p < m:                                  # the smaller Gram matrix: work on G^T
        S = np.swapaxes(S, 2, 3)
    H = S[0]
    mu, X = np.linalg.eigh(_h(H) @ H)
    Y = S @ X[:, :, -1:]                      # (3, nf, p, 1): G x_1 and its derivatives
    y, y1 = Y[0], Y[1]
    yc = np.conj(y)
    d1 = 2.0 * (yc * y1).sum(axis=(1, 2)).real
    d2 = 2.0 * ((yc * Y[2]).sum(axis=(1, 2)).real + (y1.real ** 2 + y1.imag ** 2).sum(axis=(1, 2)))
    if X.shape[1] > 1:
        HX = S[:2] @ X[:, :, :-1]             # x_j^H (G^H G)' x_1, j > 1
        cross = (_h(HX[0]) @ y1 + _h(HX[1]) @ y)[:, :, 0]
        gap = mu[:, -1:] - mu[:, :-1]
        simple = (gap > 1e-12 * np.abs(mu[:, -1:])).all(axis=1)
        gap = np.where(simple[:, None], gap, 1.0)
        d2 = np.where(simple, d2 + 2.0 * (np.abs(cross) ** 2 / gap).sum(axis=1), np.nan)
    return mu[:, -1], d1, d2


PREDICT = 1e-6
"""When the quadratic model's gain at an evaluated point is at most this fraction of ``mu``, its
Newton step is taken without evaluating there: Newton's error squares, so the value at that
point is the model's to about ``PREDICT^2`` (the caller's exact solve there checks it)."""


NEWTON_STEPS = 8
"""Newton steps per candidate before it is left to sampling (a peak where singular values cross)."""


def newton_peaks(lam, K, D, lo, hi, x0, v0, vtol: float, steps: int = NEWTON_STEPS, engine: str = "auto"):
    """Maxima of ``sigma_max`` on the modal form in the brackets ``[lo, hi]`` (rad/s) around
    ``x0`` (values ``v0``, never fallen below); ``engine``: ``"auto"`` (the compiled kernel when numba
    imports), ``"kernel"`` or ``"numpy"``.

    Returns
    -------
    x, value : ndarrays
        The best point of each candidate and ``sigma_max`` there (evaluated, or the quadratic
        model's at a last Newton step, see :data:`PREDICT`).
    lo, hi : ndarrays
        The brackets as shrunk.
    done : ndarray of bool
        Whether the quadratic model bounds the maximum to ``vtol`` of ``value``.
    """
    a, b = np.array(lo, float), np.array(hi, float)
    x, bx, bv = np.array(x0, float), np.array(x0, float), np.array(v0, float)
    done = np.zeros(len(x), bool)
    run = engine_kernel(engine)
    if run is not None:
        run.newton(np.ascontiguousarray(lam, complex), np.ascontiguousarray(K, complex),
                   np.ascontiguousarray(D, complex), a, b, x, bx, bv, done, float(vtol), PREDICT, int(steps))
        return bx, bv, a, b, done
    act = np.arange(len(x))
    for _ in range(steps):
        if not len(act):
            break
        xa, aa, ba, bxa, bva = x[act], a[act], b[act], bx[act], bv[act]
        mu, d1, d2 = modal_mu(lam, K, D, xa)
        s = np.sqrt(np.maximum(mu, 0.0))
        better = s >= bva
        bxa, bva = np.where(better, xa, bxa), np.where(better, s, bva)
        rising = d1 > 0
        aa, ba = np.where(rising, np.maximum(aa, xa), aa), np.where(rising, ba, np.minimum(ba, xa))
        concave = d2 < 0                        # False for NaN
        safe = np.where(concave, d2, -1.0)
        step = np.where(concave, -d1 / safe, 0.0)
        gain = np.where(concave, d1 * d1 / (-2.0 * safe), np.inf)
        xn = xa + step
        bisect = ~concave | (xn <= aa) | (xn >= ba)
        settled = concave & better
        done_here = settled & (gain <= vtol * mu)
        # close enough for the next step to land within vtol (quadratic convergence): take it,
        # with the quadratic model's value, unevaluated
        jump = settled & ~done_here & ~bisect & (gain <= PREDICT * mu)
        bx[act], bv[act] = np.where(jump, xn, bxa), np.where(jump, np.sqrt(mu + gain), bva)
        a[act], b[act] = aa, ba
        x[act] = np.where(bisect, np.sqrt(aa * ba), xn)
        finished = done_here | jump
        done[act] = finished
        act = act[~finished]
    return bx, bv, a, b, done
