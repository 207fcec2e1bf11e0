r"""System norms and worst-case gains of descriptor systems.

* :func:`hinf_norm` — the H-infinity norm ``sup_w sigma_max(G(i w))`` with its peak
  frequency: a grid built from the poles (each lightly damped pole's frequency, plus a
  log grid), several candidate peaks refined by bounded scalar optimisation (nearly
  equal x/y pairs defeat single-peak refinement), and the limits at 0 and infinity.
* :func:`refine_peak` — a grid maximum of ``sigma_max`` (or any function of frequency)
  refined between its neighbours, on any evaluator (e.g. a direct frequency solve).
* :func:`hinf_norm_ab13dd` — slycot's AB13DD, the certified check.
* :func:`h2_norm` — from the controllability Gramian.
* :func:`sigma` — ``sigma_max`` and ``sigma_min`` over frequency of a block of G: the SVD
  worst (and best) case of an isotropic excitation, as in the 40 m report's Fig. 9.
"""

from __future__ import annotations

import math
from functools import partial
from typing import NamedTuple

import numpy as np
import scipy.linalg
from scipy.optimize import minimize_scalar

from .descriptor import DescriptorSystem
from .modal_peaks import NEWTON_STEPS, PREDICT, engine_kernel, newton_peaks


class ModalForm:
    """``G(i w)`` from one eigendecomposition of ``E^-1 A``: cheap at many frequencies.
    Used to locate peaks; values are then taken from the exact solve.

    Parameters
    ----------
    sys_ : DescriptorSystem, optional
        A system with invertible ``E``, decomposed here.
    parts : (lam, CV, WB, D), optional
        Or the form given: ``G(s) = CV diag(1 / (s - lam)) WB + D``.

    Attributes
    ----------
    lam, CV, WB, D : the modal parts (``CV``, ``WB``, ``D`` only when ``ok``)
    ok : bool
        Whether the eigenvectors are well conditioned (condition below 1e8), so the form can be used.
    """

    def __init__(self, sys_=None, *, parts=None):
        if parts is not None:                       # (lam, CV, WB, D) given
            self.lam, self.CV, self.WB, self.D = parts
            self.ok = True
            return
        A = np.linalg.solve(sys_.E, sys_.A)
        lam, V = np.linalg.eig(A)
        self.ok = np.linalg.cond(V) < 1e8
        self.lam = lam
        if self.ok:
            self.CV = sys_.C @ V
            self.WB = np.linalg.solve(V, np.linalg.solve(sys_.E, sys_.B))
            self.D = sys_.D

    def combined(self, other: "ModalForm", sign: float = -1.0) -> "ModalForm":
        """The modal form of ``self + sign * other`` (e.g. an error system ``G - G_r``)."""
        return ModalForm(parts=(np.concatenate([self.lam, other.lam]), np.hstack([self.CV, sign * other.CV]),
                                np.vstack([self.WB, other.WB]), self.D + sign * other.D))

    @property
    def K(self):
        """The residues ``K[k] = CV[:, k] WB[k, :]`` flattened, (n, p m); computed once."""
        K = getattr(self, "_K", None)
        if K is None:
            p, m = self.D.shape
            K = (self.CV.T[:, :, None] * self.WB[:, None, :]).reshape(len(self.lam), p * m)
            self._K = K
        return K

    def smax(self, w, engine: str = "auto"):
        """``sigma_max(G(i w))`` at angular frequencies ``w`` (rad/s): with numba and at most 3 inputs or
        outputs, by the compiled kernel (:func:`reduction.modal_kernel.grid_smax`) for a form of at most
        :data:`KERNEL_ORDER` modes; else ``G`` for all frequencies as one product ``R @ K``
        (``R = 1 / (i w - lam)``, :attr:`K`), in blocks. ``engine``: ``"auto"``, ``"kernel"``, ``"numpy"``."""
        w = np.atleast_1d(np.asarray(w, float))
        p, m = self.D.shape
        K = self.K
        run = engine_kernel(engine) if min(p, m) <= 3 else None
        if run is not None and (engine == "kernel" or len(self.lam) <= KERNEL_ORDER):
            out = np.empty(len(w))
            run.grid_smax(np.ascontiguousarray(self.lam, complex), np.ascontiguousarray(K, complex),
                          np.ascontiguousarray(self.D, complex), w, PAIR_TOL, out)
            return out
        out = np.empty(len(w))
        step = max(1, 2**21 // max(len(self.lam), 1))
        for a in range(0, len(w), step):
            out[a:a + step] = sigma_max((_resolvent(w[a:a + step], self.lam) @ K).reshape(-1, p, m) + self.D)
        return out


PAIR_TOL = 1e-10
"""Residues of conjugate eigenvalues this close (relative to the largest entry) to conjugates are
taken as a real system's pair by the grid kernel, and a real eigenvalue's residue this close to real
as real (:func:`reduction.modal_kernel.grid_smax`): the rounding of a real system's decomposition."""

KERNEL_ORDER = 300
"""Up to this many modes the grid's ``sigma_max`` is the compiled kernel's (when numba imports): its
loops beat numpy's calls on small forms; on larger ones the product by BLAS is as fast."""


def _resolvent(w, lam):
    """``1 / (i w - lam)`` (nf, n), one complex reciprocal in place."""
    R = np.subtract.outer(1j * w, lam)
    return np.reciprocal(R, out=R)


def sigma_max(H) -> np.ndarray:
    """The largest singular value of each matrix of ``H`` (nf, p, m): in closed form from the
    eigenvalues of the smaller Gram matrix when it is at most 3 x 3 (a stack's few inputs or
    outputs), else by SVD."""
    H = np.asarray(H)
    nf, p, m = H.shape
    k = min(p, m)
    if k == 0:
        return np.zeros(nf)
    if k > 3:
        return np.linalg.svd(H, compute_uv=False)[:, 0]
    G = np.conj(np.swapaxes(H, 1, 2)) @ H if m <= p else H @ np.conj(np.swapaxes(H, 1, 2))
    if k == 1:
        lam = G[:, 0, 0].real
    elif k == 2:
        a, d, b = G[:, 0, 0].real, G[:, 1, 1].real, np.abs(G[:, 0, 1])
        lam = 0.5 * (a + d) + np.sqrt(0.25 * (a - d) ** 2 + b * b)
    else:                                    # Hermitian 3 x 3: trigonometric form (Smith)
        lam = _largest_eig3(G)
    return np.sqrt(np.maximum(lam, 0.0))


def _largest_eig3(G):
    """The largest eigenvalue of each Hermitian 3 x 3 ``G`` (nf, 3, 3), elementwise (Smith's
    trigonometric form; the determinant of ``G - q I`` written out)."""
    q = (G[:, 0, 0].real + G[:, 1, 1].real + G[:, 2, 2].real) / 3
    a, b, c = G[:, 0, 0].real - q, G[:, 1, 1].real - q, G[:, 2, 2].real - q
    d, e, f = G[:, 0, 1], G[:, 0, 2], G[:, 1, 2]
    dd, ee, ff = d.real ** 2 + d.imag ** 2, e.real ** 2 + e.imag ** 2, f.real ** 2 + f.imag ** 2
    pp = np.sqrt(np.maximum((a * a + b * b + c * c + 2 * (dd + ee + ff)) / 6, 0.0))
    det = a * b * c + 2 * (d * f * np.conj(e)).real - a * ff - b * ee - c * dd
    safe = np.where(pp > 0, pp, 1.0)
    r = det / (2 * safe ** 3)
    return q + 2 * pp * np.cos(np.arccos(np.clip(r, -1.0, 1.0)) / 3)


def hinf_norm(sys_: DescriptorSystem | None, *, candidates: int = 6, rtol: float = 1e-10, band=None,
              modal=None, exact=None, grid=None, poles=None, unstable: str = "raise"):
    """H-infinity norm and peak frequency (Hz) of a stable system.

    Peaks are located on a modal evaluation when the eigenvectors are well conditioned
    (one eigendecomposition, then cheap at any frequency), and the norm is the exact
    ``sigma_max`` at the located peaks.

    Parameters
    ----------
    sys_ : DescriptorSystem or None
        None when ``modal`` (usable) and ``exact`` are given: they are then all that is used.
    band : (fmin, fmax), optional
        Take the supremum over this band (Hz) only.
    modal, exact : optional
        A precomputed modal form (:class:`ModalForm`) and an exact evaluator ``f_hz -> G`` (used by
        balanced truncation for its error system, whose parts are already known).
    grid : array_like, optional
        Frequencies (Hz) to locate the peaks on, instead of a grid built from the poles.
    poles : array_like, optional
        The system's poles when the caller knows them better than the pencil's eigenvalues
        (a weighted closed loop: those of the loop and of the weights, whose eigenvalues near
        zero are ill conditioned); they decide stability and seed the grid.
    unstable : {"raise", "inf"}
        An unstable system raises, or has the norm ``inf`` (at frequency ``nan``).

    Raises
    ------
    ValueError
        If the system is not stable (the norm is then infinite) and ``unstable="raise"``.
    """
    ev = _evaluators(sys_, modal, exact)
    p = np.asarray(poles) if poles is not None else (ev.modal.lam if ev.use_modal else sys_.poles())
    if len(p) and not p.real.max() < 0:        # (NaN: not stable either)
        if unstable == "inf":
            return float("inf"), float("nan")
        raise ValueError("the H-infinity norm of an unstable system is infinite")
    w = _peak_grid(p, band, grid)
    order = sys_.order if sys_ is not None else len(ev.modal.lam)
    dc = band is None and (order == 0 or np.count_nonzero(p) == len(p))   # G(0) is finite: a candidate
    if dc and ev.use_modal:               # located with the grid (one evaluation), exact only if near
        vals = ev.locate(np.concatenate([[0.0], w]))
        dc_modal, vals = vals[0], vals[1:]
    else:
        vals = ev.locate(w)
    peaks = _located(ev, w, vals, candidates, rtol)
    if ev.use_modal and len(peaks.x):      # only those near the largest get exact values (DC too)
        top = max(peaks.value.max(), dc_modal) if dc else peaks.value.max()
        near = peaks.value >= (1 - MODAL_MARGIN) * top
        peaks = Peaks(peaks.x[near], peaks.value[near])
        dc = dc and dc_modal >= (1 - MODAL_MARGIN) * top
    ends = [w[0], w[-1]] if band is not None else ([0.0] if dc else [])
    at = np.concatenate([peaks.x, ends])
    exact_vals = ev.smax_exact(at) if len(at) else np.zeros(0)
    k = int(np.argmax(exact_vals[:len(peaks.x)])) if len(peaks.x) else 0
    best = (float(exact_vals[k]), float(at[k])) if len(peaks.x) else (0.0, 0.0)
    if ev.use_modal and np.isfinite(best[1]) and best[1] > 0 and abs(peaks.value[k] - best[0]) > rtol * best[0]:
        best = _polish(ev, best, w, band, rtol)
    best = max(best, _limits(sys_, ev, band, at[len(peaks.x):], exact_vals[len(peaks.x):]), key=lambda b: b[0])
    return best[0], best[1] / (2 * np.pi)


MODAL_MARGIN = 1e-2
"""Peaks located on a modal form get an exact value when their modal value is within this
fraction of the largest modal one (the modal form is used only with well-conditioned
eigenvectors: it ranks the peaks far better than that)."""


def _located(ev, w, vals, candidates, rtol) -> "Peaks":
    """The peaks of the grid values ``vals`` at ``w``: the largest local maxima (at most ``candidates``)
    refined between their neighbours (:func:`_refine`); on a modal form with numba, the maxima, the
    brackets and the Newton steps in one compiled call
    (:func:`reduction.modal_kernel.grid_newton`, the same steps)."""
    run = engine_kernel("auto") if ev.use_modal and rtol < COARSE else None
    if run is None:
        idx = local_maxima(vals, candidates)
        lo = np.log(w[np.maximum(np.array(idx) - 1, 0)])
        hi = np.log(w[np.minimum(np.array(idx) + 1, len(w) - 1)])
        return _refine(ev, lo, hi, w[idx], vals[idx], rtol)
    f = ev.modal
    vtol = 1e-2 * rtol
    x, v, a, b, done = run.grid_newton(np.ascontiguousarray(f.lam, complex), np.ascontiguousarray(f.K, complex),
                                       np.ascontiguousarray(f.D, complex), np.ascontiguousarray(w, float),
                                       np.ascontiguousarray(vals, float), int(candidates), GRID_MARGIN, vtol,
                                       PREDICT, NEWTON_STEPS)
    if not np.all(done):           # a kink where singular values cross: sampled in Newton's bracket
        rest = ~done
        pk = zoom_peaks(ev.locate, np.log(a[rest]), np.log(b[rest]), x[rest], v[rest], rtol, vtol=vtol)
        x[rest], v[rest] = pk.x, pk.value
    return Peaks(x, v)


def _refine(ev, lo, hi, x0, v0, rtol) -> "Peaks":
    """The candidate peaks zoomed to ``rtol``. On a modal form: those within :data:`GRID_MARGIN` of
    the largest grid value by safeguarded Newton steps on the form's closed-form derivatives
    (:func:`reduction.modal_peaks.newton_peaks`, all candidates per step in one evaluation), the
    value to ``1e-2 rtol``; any not converged (a kink where singular values cross) by sampling
    (:func:`zoom_peaks`) in the bracket Newton left."""
    if not ev.use_modal or not len(x0) or rtol >= COARSE:
        return zoom_peaks(ev.locate, lo, hi, x0, v0, rtol)
    vtol = 1e-2 * rtol             # the value to well within rtol
    # the grid holds every pole's frequency, where a sharp peak is: one below half the largest
    # grid value is not the norm
    keep = v0 >= GRID_MARGIN * v0.max()
    f = ev.modal
    x, v, a, b, done = newton_peaks(f.lam, f.K, f.D, np.exp(lo[keep]), np.exp(hi[keep]), x0[keep], v0[keep], vtol)
    if not np.all(done):
        rest = ~done
        pk = zoom_peaks(ev.locate, np.log(a[rest]), np.log(b[rest]), x[rest], v[rest], rtol, vtol=vtol)
        x[rest], v[rest] = pk.x, pk.value
    return Peaks(x, v)


GRID_MARGIN = 0.5
"""Grid maxima below this fraction of the largest are not refined (on a modal form)."""

COARSE = 1e-6
"""A tolerance (in log frequency) at least this coarse is met by sampling alone, without Newton steps."""


class _Evaluators(NamedTuple):
    modal: object
    use_modal: bool
    exact: object          # f_hz -> G
    locate: object         # w -> sigma_max, where the peaks are looked for

    def smax_exact(self, w):
        return np.linalg.svd(self.exact(np.asarray(w) / (2 * np.pi)), compute_uv=False)[:, 0]

    # the located values are only where to look: the reported ones are exact SVDs


def _evaluators(sys_, modal, exact) -> _Evaluators:
    if sys_ is None and (modal is None or not modal.ok or exact is None):
        raise ValueError("hinf_norm without a system needs a usable modal form and an exact evaluator")
    if modal is None:
        modal = ModalForm(sys_) if sys_.e_invertible and sys_.order else None
    if exact is None:
        exact = partial(sys_.freqresp, method="dense") if sys_.order <= DENSE_ORDER else sys_.freqresp
    use_modal = modal is not None and modal.ok
    ev = _Evaluators(modal, use_modal, exact, None)
    return ev._replace(locate=modal.smax if use_modal else ev.smax_exact)


DENSE_ORDER = 200
"""Up to this order the exact evaluations are dense batched solves (no setup, unlike a
structured or banded solve)."""


PER_DECADE = 48
"""Log-spaced grid points per decade (100 to 400 in all) between a tenth of the slowest pole's
magnitude and ten times the fastest's. Every complex pole's frequency ``Im lambda`` is on the grid
as well, so a peak narrower than the spacing (4.9 %), which needs a pole damped below about 2.5 %,
has a grid point at its pole; a broader one has one within its width. (A pole's magnitude is not
added: for a pole damped below 30 % it lies within one spacing of its frequency, and a real or
more damped pole makes no feature narrower than the spacing.)"""


def _peak_grid(p, band, grid_hz):
    """The frequencies (rad/s) to locate peaks on: from the poles, or ``grid_hz``; in ``band``."""
    run = engine_kernel("auto") if grid_hz is None and band is None else None
    if run is not None:                    # one compiled pass
        return run.pole_grid(np.ascontiguousarray(p, complex), float(PER_DECADE), 100, 400)
    if grid_hz is not None:
        grid = 2 * np.pi * np.asarray(grid_hz, float)
        grid = grid[grid > 0]
    else:
        mag = np.abs(p)
        mags = mag[mag > 0] if len(p) else np.array([1.0])
        lo, hi = math.log(mags.min() / 10), math.log(mags.max() * 10)
        count = min(max(math.ceil(PER_DECADE * (hi - lo) / math.log(10)), 100), 400)
        logs = np.arange(count) * ((hi - lo) / (count - 1)) + lo      # np.linspace(lo, hi, count), its steps
        logs[-1] = hi
        grid = np.concatenate([np.exp(logs), p.imag[p.imag > 0]])      # all positive
    if band is not None:
        wlo, whi = 2 * np.pi * float(band[0]), 2 * np.pi * float(band[1])
        grid = np.concatenate([grid[(grid > wlo) & (grid < whi)], np.geomspace(wlo, whi, 200)])
    return np.unique(grid)


def _limits(sys_, ev, band, at, vals):
    """``(sigma_max, w)`` at the ends: 0 and infinity (``vals`` at ``at = [0]``, when finite), or
    the band's edges (``at``, ``vals``)."""
    if band is not None:
        return max((float(vals[0]), float(at[0])), (float(vals[1]), float(at[1])))
    best = (float(vals[0]), 0.0) if len(vals) and np.isfinite(vals[0]) else (0.0, 0.0)
    D = ev.modal.D if ev.use_modal else sys_.D
    dinf = float(np.linalg.svd(D, compute_uv=False)[0]) if np.any(D) else 0.0
    return (dinf, np.inf) if dinf > best[0] else best


def _polish(ev, best, grid, band, rtol):
    """The winning peak on exact evaluations, when the modal value there differs from the exact
    one by more than ``rtol`` (the modal peak may then sit a hair off)."""
    lw = np.log(best[1])
    lo_b, hi_b = lw - 1e-3, lw + 1e-3
    if band is not None:
        lo_b, hi_b = max(lo_b, np.log(grid[0])), min(hi_b, np.log(grid[-1]))
    if hi_b > lo_b:
        pk = zoom_peaks(ev.smax_exact, np.array([lo_b]), np.array([hi_b]), np.array([best[1]]),
                        np.array([best[0]]), rtol)
        if pk.value[0] > best[0]:
            return float(pk.value[0]), float(pk.x[0])
    return best


class Peaks(NamedTuple):
    """Maxima of a function: where (``x``) and how large (``value``), arrays."""

    x: np.ndarray
    value: np.ndarray


def zoom_peaks(fun, log_lo, log_hi, x0, v0, rtol: float, points: int = 17, vtol: float = 0.0) -> Peaks:
    """The maxima of ``fun`` (vectorized, x > 0) in the brackets ``[log_lo, log_hi]`` of ``log x``,
    all at once: ``points`` samples per bracket in one call of ``fun``, the bracket shrunk to the
    best sample's neighbours, until it is narrower than ``rtol`` — or, with ``vtol > 0``, until the
    best sample exceeds both its neighbours by at most ``vtol`` of itself (for a concave peak the
    maximum then exceeds the best sample by less than that: the value is known to ``vtol``).
    ``x0, v0`` are known points (the grid maxima) the result never falls below."""
    lo, hi = np.array(log_lo, float), np.array(log_hi, float)
    bx, bv = np.array(x0, float), np.array(v0, float)
    t = np.linspace(0.0, 1.0, points)
    active = np.flatnonzero(hi - lo > rtol)
    while len(active):
        a, b = lo[active], hi[active]
        lx = a[:, None] + (b - a)[:, None] * t[None, :]
        v = np.asarray(fun(np.exp(lx).ravel())).reshape(lx.shape)
        rows = np.arange(len(active))
        j = np.argmax(v, axis=1)
        better = v[rows, j] > bv[active]
        bx[active] = np.where(better, np.exp(lx[rows, j]), bx[active])
        bv[active] = np.where(better, v[rows, j], bv[active])
        step = (b - a) / (points - 1)
        c = lx[rows, j]
        lo[active], hi[active] = np.maximum(c - step, a), np.minimum(c + step, b)
        drop = v[rows, j] - np.minimum(v[rows, np.maximum(j - 1, 0)], v[rows, np.minimum(j + 1, points - 1)])
        done = (hi[active] - lo[active] <= rtol) | (drop <= vtol * np.abs(v[rows, j]))
        active = active[~done]
    return Peaks(bx, bv)


class Peak(NamedTuple):
    """A maximum of a function: where (``x``) and how large (``value``)."""

    x: float
    value: float


def local_maxima(vals, count: int) -> list[int]:
    """Indices of the local maxima of ``vals`` (ends included), largest first, at most ``count``."""
    vals = np.asarray(vals)
    if not len(vals):
        return []
    run = engine_kernel("auto") if vals.dtype == np.float64 and vals.ndim == 1 else None
    if run is not None:                    # one compiled pass (the same indices, the same order)
        return run.local_maxima(vals, count).tolist()
    left = np.concatenate([[True], vals[1:] >= vals[:-1]])
    right = np.concatenate([vals[:-1] >= vals[1:], [True]])
    idx = np.flatnonzero(left & right)
    return [int(i) for i in idx[np.argsort(-vals[idx], kind="stable")][:count]]


def maximize_log(fun, log_lo: float, log_hi: float, rtol: float) -> Peak:
    """The maximum of ``fun`` (a vectorized function of x > 0, e.g. ``sigma_max`` of a
    frequency response) on ``log x`` in [log_lo, log_hi], by bounded Brent search to
    ``rtol`` in ``log x``."""
    res = minimize_scalar(lambda lx: -fun([np.exp(lx)])[0], bounds=(log_lo, log_hi), method="bounded",
                          options={"xatol": rtol})
    return Peak(float(np.exp(res.x)), float(-res.fun))


def refine_peak(fun, grid, vals, i: int, rtol: float) -> Peak:
    """Refine the grid maximum ``vals[i] = fun(grid[i])`` between its neighbours
    (:func:`maximize_log`); the grid point when the search finds less.

    Parameters
    ----------
    fun : callable
        ``fun(x) -> values`` at an array of abscissae x > 0 (frequencies).
    grid, vals : (n,) arrays
        The grid, increasing, and ``fun`` on it.
    i : int
        Index of a local maximum of ``vals``.
    rtol : float
        Tolerance of the search in ``log x``.
    """
    a = np.log(grid[max(i - 1, 0)])
    b = np.log(grid[min(i + 1, len(grid) - 1)])
    if b <= a:
        b = a + 1e-6
    pk = maximize_log(fun, a, b, rtol)
    return pk if pk.value >= vals[i] else Peak(float(grid[i]), float(vals[i]))


def hinf_norm_ab13dd(sys_: DescriptorSystem, tol: float = 1e-10):
    """H-infinity norm and peak frequency (Hz) by slycot's AB13DD (descriptor form)."""
    import slycot

    n, (p, m) = sys_.order, sys_.shape
    g, fpeak = slycot.ab13dd("C", "G", "N", "D", n, m, p, np.array(sys_.A), np.array(sys_.E),
                             np.array(sys_.B), np.array(sys_.C), np.array(sys_.D), tol)
    return float(g), float(fpeak) / (2 * np.pi)


def h2_norm(sys_: DescriptorSystem) -> float:
    """H2 norm of a stable, strictly proper system (invertible E)."""
    if np.any(sys_.D):
        raise ValueError("the H2 norm of a system with feedthrough D is infinite")
    A = np.linalg.solve(sys_.E, sys_.A)
    B = np.linalg.solve(sys_.E, sys_.B)
    P = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
    return float(np.sqrt(max(np.trace(sys_.C @ P @ sys_.C.T), 0.0)))


def sigma(sys_: DescriptorSystem, f_hz, inputs=None, outputs=None):
    """``(sigma_max, sigma_min)`` over frequency of the block from ``inputs`` to ``outputs``."""
    sub = sys_.select(inputs=inputs, outputs=outputs)
    H = sub.freqresp(f_hz)
    s = np.linalg.svd(H, compute_uv=False)
    return s[:, 0], s[:, -1]


def quadrature_sum(tfs) -> np.ndarray:
    """The measured counterpart of the worst case: ``sqrt(sum |T_i|^2)`` of measured TFs
    (the 40 m report's dashed lines in Fig. 9)."""
    return np.sqrt(np.sum(np.abs(np.asarray(tfs)) ** 2, axis=0))
