r"""Passivity of a spring: it must dissipate.

For a stiffness ``K(s)`` (force per displacement), passivity means
``Im K(i w) >= 0`` for all ``w > 0`` and ``Re K(0) > 0``. For a rational model the
frequencies where ``Im K(i w)`` changes sign are the positive real roots of a
polynomial — the eigenvalues of its companion matrix — so the test is exact, not
sampled; a dense grid far beyond the data (1e-4 to 1e7 Hz) confirms it. A model
that violates it is corrected by the smallest weighted change of its residues
that makes it passive (:func:`enforce`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import polynomial as P
from scipy.optimize import minimize

from .rational import RationalStiffness

GRID_HZ = np.logspace(-4, 7, 4001)


@dataclass(frozen=True)
class PassivityReport:
    """Result of :func:`check`.

    Attributes
    ----------
    passive : bool
    dc_stiffness : float
        ``Re K(0)``.
    crossings_hz : tuple of float
        Frequencies where ``Im K`` changes sign (from the polynomial roots).
    violations_hz : tuple of (float, float)
        Bands where ``Im K < 0``.
    min_loss_on_grid : float
        Smallest ``Im K / |K|`` on the dense grid 1e-4 to 1e7 Hz.
    """

    passive: bool
    dc_stiffness: float
    crossings_hz: tuple
    violations_hz: tuple
    min_loss_on_grid: float


def _numerator_im(model: RationalStiffness, w0: float):
    """Coefficients (in x = w / w0) of a real polynomial with the sign of Im K(i w) for w > 0."""
    p = np.asarray(model.poles) / w0
    r = np.asarray(model.residues) / w0
    # K(s) = N(s) / Q(s) in t = s / w0
    Q = np.array([1.0 + 0j])
    for pk in p:
        Q = P.polymul(Q, [-pk, 1.0])
    N = P.polymul([model.d, model.e * w0], Q)
    for k, rk in enumerate(r):
        term = np.array([rk + 0j])
        for j, pj in enumerate(p):
            if j != k:
                term = P.polymul(term, [-pj, 1.0])
        N = P.polyadd(N, term)
    Qm = Q * np.array([(-1.0) ** k for k in range(len(Q))])      # Q(-t)
    R = P.polymul(N, Qm)                                          # N(t) Q(-t) = K |Q|^2 at t = i x
    # R(i x) = sum c_k i^k x^k; its imaginary part as a real polynomial in x
    ik = np.array([1j ** k for k in range(len(R))])
    return np.real(np.imag(R * ik)) if np.iscomplexobj(R) else np.imag(R * ik)


def crossings(model: RationalStiffness) -> np.ndarray:
    """Frequencies (Hz) where ``Im K(i w)`` has a real positive root."""
    poles = np.abs(np.asarray(model.poles)) if model.poles else np.array([1.0])
    w0 = float(np.exp(np.mean(np.log(np.maximum(poles, 1e-300)))))
    c = _numerator_im(model, w0)
    c = np.real_if_close(c)
    c = np.trim_zeros(np.asarray(c, float), "b")
    if len(c) <= 1:
        return np.zeros(0)
    roots = np.roots(c[::-1])
    x = roots[(np.abs(roots.imag) <= 1e-7 * np.maximum(np.abs(roots), 1)) & (roots.real > 1e-12)].real
    return np.sort(x * w0 / (2 * np.pi))


def check(model: RationalStiffness, grid_hz=GRID_HZ) -> PassivityReport:
    """Passivity of ``model``: exact sign changes of ``Im K``, and a dense grid."""
    dc = float(np.real(model.dc()))
    xs = crossings(model)
    # sign of Im K between and beyond the crossings
    edges = np.concatenate([[0.0], xs, [np.inf]])
    bad = []
    for a, b in zip(edges[:-1], edges[1:]):
        mid = np.sqrt(a * b) if a > 0 and np.isfinite(b) else (b / 2 if a == 0 and np.isfinite(b) else
                                                                (a * 2 if np.isfinite(a) and a > 0 else 1.0))
        if np.isinf(b) and a == 0:
            mid = 1.0
        if np.imag(model.at(mid)) < 0:
            bad.append((float(a), float(b)))
    Kg = model.at(grid_hz)
    min_loss = float(np.min(np.imag(Kg) / np.maximum(np.abs(Kg), 1e-300)))
    passive = dc > 0 and not bad and min_loss >= -1e-12
    return PassivityReport(passive, dc, tuple(float(x) for x in xs), tuple(bad), min_loss)


def _params(model):
    """Real parameter vector of the residues and d (one entry per real pole, two per pair)."""
    vals, layout = [], []
    done = set()
    for i, (p, r) in enumerate(zip(model.poles, model.residues)):
        if i in done:
            continue
        if p.imag == 0:
            vals.append(r.real)
            layout.append(("real", i, None))
            done.add(i)
        else:
            j = next(j for j in range(len(model.poles)) if j not in done and j != i
                     and np.isclose(model.poles[j], np.conj(p), rtol=1e-9, atol=0))
            done.update((i, j))
            vals += [r.real, r.imag]
            layout.append(("pair", i, j))
    vals.append(model.d)
    return np.array(vals), layout


def _rebuild(model, x, layout):
    res = list(model.residues)
    k = 0
    for kind, i, j in layout:
        if kind == "real":
            res[i] = complex(x[k])
            k += 1
        else:
            rr = complex(x[k], x[k + 1])
            k += 2
            res[i], res[j] = rr, np.conj(rr)
    return RationalStiffness(x[k], model.e, model.poles, tuple(res))


def enforce(model: RationalStiffness, f_hz, K, weights=None, *, margin: float = 1e-6, max_iter: int = 30):
    """Perturb residues (and d) as little as possible, in the weighted fit error at
    the data points ``(f_hz, K)``, until the model is passive.

    Returns
    -------
    (RationalStiffness, PassivityReport, float)
        The passive model, its report, and the rms change of the fit at the data,
        relative to ``|K|`` (what passivity cost in accuracy).
    """
    rep = check(model)
    if rep.passive:
        return model, rep, 0.0
    f = np.asarray(f_hz, float)
    K = np.asarray(K, complex)
    w = 1.0 / np.maximum(np.abs(K), 1e-300) if weights is None else np.asarray(weights, float)
    x0, layout = _params(model)
    base = model.at(f)
    # linear map from parameters to K at data points and to Im K at constraint points
    def jac_at(freqs):
        cols = []
        for k in range(len(x0)):
            dx = np.zeros_like(x0)
            dx[k] = 1.0
            cols.append(_rebuild(model, x0 + dx, layout).at(freqs) - _rebuild(model, x0, layout).at(freqs))
        return np.array(cols).T
    J = jac_at(f)
    Jw = np.vstack([(w[:, None] * J).real, (w[:, None] * J).imag])
    scale = np.maximum(np.abs(x0), 1e-12 * max(np.abs(x0).max(), 1e-300))
    cpts = np.array(sorted(set(np.geomspace(1e-4, 1e7, 221))))
    current = model
    for _ in range(max_iter):
        rep = check(current)
        if rep.passive:
            break
        for a, b in rep.violations_hz:
            lo, hi = max(a, 1e-4), min(b, 1e7) if np.isfinite(b) else 1e7
            cpts = np.union1d(cpts, np.geomspace(lo * 1.0001, hi / 1.0001, 25))
        Jc = jac_at(cpts).imag
        Kc0 = model.at(cpts)
        absK = np.maximum(np.abs(Kc0), 1e-300)
        cons = [{"type": "ineq", "fun": lambda y, Jc=Jc, Kc0=Kc0, absK=absK:
                 (Kc0.imag + Jc @ (y * scale)) / absK - margin, "jac": lambda y, Jc=Jc, absK=absK: (Jc * scale) / absK[:, None]},
                {"type": "ineq", "fun": lambda y: np.real(model.dc() + (jac_at([0.0])[0] @ (y * scale))) / max(abs(model.dc()), 1e-300) - margin}]
        obj = lambda y: 0.5 * np.sum((Jw @ (y * scale)) ** 2)  # noqa: E731
        grad = lambda y: (Jw * scale).T @ (Jw @ (y * scale))   # noqa: E731
        sol = minimize(obj, np.zeros_like(x0), jac=grad, constraints=cons, method="SLSQP",
                       options={"maxiter": 500, "ftol": 1e-14})
        current = _rebuild(model, x0 + sol.x * scale, layout)
        margin *= 2
    rep = check(current)
    change = float(np.sqrt(np.mean(np.abs((current.at(f) - base) * w) ** 2)))
    return current, rep, change
