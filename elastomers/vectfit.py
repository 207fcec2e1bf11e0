r"""Vector fitting of a complex stiffness (Gustavsen & Semlyen 1999; relaxed, Gustavsen 2006).

Given ``K(f_k)`` at frequency points, find a rational model
``K(s) = d [+ e s] + sum r_i / (s - p_i)`` with stable poles and a real-valued
realization (complex poles in conjugate pairs). Each iteration solves the linear
least-squares problem for ``sigma(s) K(s)`` and ``sigma(s)`` on the current poles,
with the relaxed normalisation of Gustavsen (2006), and moves the poles to the
zeros of ``sigma``; unstable poles are reflected into the left half plane.
"""

from __future__ import annotations

import numpy as np

from .rational import RationalStiffness


def _split(poles, tol=1e-9):
    """Sort poles into real ones and one representative (Im > 0) of each pair."""
    real = [p.real for p in poles if abs(p.imag) <= tol * max(abs(p), 1e-300)]
    pairs = [p for p in poles if p.imag > tol * max(abs(p), 1e-300)]
    return np.array(real, float), np.array(pairs, complex)


def _basis(s, real, pairs):
    """Real-coefficient basis: 1/(s-a) for real a; 1/(s-p)+1/(s-p*), i/(s-p)-i/(s-p*) for pairs."""
    cols = [1.0 / (s - a) for a in real]
    for p in pairs:
        g1 = 1.0 / (s - p)
        g2 = 1.0 / (s - np.conj(p))
        cols += [g1 + g2, 1j * g1 - 1j * g2]
    return np.array(cols).T.reshape(len(s), -1)


def _poles_from(coeffs, real, pairs):
    """Pole-residue pairs from real coefficients of :func:`_basis`."""
    poles, res = [], []
    k = 0
    for a in real:
        poles.append(complex(a))
        res.append(complex(coeffs[k]))
        k += 1
    for p in pairs:
        c1, c2 = coeffs[k], coeffs[k + 1]
        k += 2
        r = c1 + 1j * c2
        poles += [p, np.conj(p)]
        res += [r, np.conj(r)]
    return poles, res


def _ss_of_sigma(real, pairs):
    """A, b of the real realization that matches :func:`_basis` (c = coefficients)."""
    n = len(real) + 2 * len(pairs)
    A = np.zeros((n, n))
    b = np.zeros(n)
    k = 0
    for a in real:
        A[k, k] = a
        b[k] = 1.0
        k += 1
    for p in pairs:
        A[k:k + 2, k:k + 2] = [[p.real, p.imag], [-p.imag, p.real]]
        b[k:k + 2] = [2.0, 0.0]
        k += 2
    return A, b


def initial_poles(order: int, fmin: float, fmax: float, kind: str = "complex") -> np.ndarray:
    """Starting poles over the band (rad/s): complex pairs with imaginary parts
    log-spaced and real parts 1/100 of them (Gustavsen), or real poles log-spaced."""
    wmin, wmax = 2 * np.pi * max(fmin, 1e-6), 2 * np.pi * fmax
    if kind == "real" or order == 1:
        return -np.logspace(np.log10(wmin), np.log10(wmax), order).astype(complex)
    npair = order // 2
    beta = np.logspace(np.log10(wmin), np.log10(wmax), npair)
    poles = []
    for b in beta:
        poles += [-b / 100 + 1j * b, -b / 100 - 1j * b]
    if order % 2:
        poles.append(complex(-np.sqrt(wmin * wmax)))
    return np.array(poles)


def relative_weights(K, weights=None):
    """Weights of the real and imaginary parts: ``1/|K|`` (relative error) by default,
    one array for both, or a (2, n) array for each."""
    if weights is None:
        w = 1.0 / np.maximum(np.abs(K), 1e-300)
        return w, w
    wt = np.asarray(weights, float)
    return (wt, wt) if wt.ndim == 1 else (wt[0], wt[1])


def _design(s, real, pairs, asymptote):
    Phi = _basis(s, real, pairs)
    extra = [np.ones_like(s)]
    if asymptote == "de":
        extra.append(s)
    return Phi, np.array(extra).T


def vector_fit(f_hz, K, order: int, *, weights=None, asymptote: str = "d", n_iter: int = 30,
               poles=None, tol: float = 1e-10, pole_kind: str = "complex"):
    """Fit ``K(f)`` by a rational model of ``order`` poles.

    Parameters
    ----------
    f_hz : (n,) array
        Frequencies (Hz), > 0 (a 0 Hz point is used as s = 0).
    K : (n,) complex array
    order : int
        Number of poles (a conjugate pair counts 2).
    weights : (n,) array or (2, n) array, optional
        Weights of each point (default ``1/|K|``: relative error); a (2, n) array
        weights the real and imaginary parts separately.
    asymptote : {"d", "de"}
        Constant high-frequency stiffness (``"d"``, elastomers) or with a viscous
        ``e s`` term too.
    n_iter : int
        Pole relocation iterations (stops early when the poles settle).
    poles : array, optional
        Starting poles (rad/s).

    Returns
    -------
    RationalStiffness
    """
    f = np.asarray(f_hz, float)
    K = np.asarray(K, complex)
    s = 2j * np.pi * f
    wr, wi = relative_weights(K, weights)
    fpos = f[f > 0]
    p0 = poles if poles is not None else initial_poles(order, fpos.min(), fpos.max(), pole_kind)
    real, pairs = _split(np.asarray(p0, complex))
    for _ in range(n_iter):
        Phi, X = _design(s, real, pairs, asymptote)
        N = Phi.shape[1]
        # unknowns: [c (N), x (len X), c_sigma (N), d_sigma]
        Asys = np.hstack([Phi, X, -K[:, None] * Phi, -K[:, None]])
        rows = [wr[:, None] * Asys.real, wi[:, None] * Asys.imag]
        rhs = [np.zeros(len(s)), np.zeros(len(s))]
        # relaxation: Re sum(sigma) = n (scaled like the data rows)
        scale = np.linalg.norm(np.vstack(rows)) / len(s)
        relax = np.concatenate([np.zeros(N + X.shape[1]), Phi.real.sum(axis=0), [len(s)]]) * scale
        M = np.vstack(rows + [relax[None, :]])
        b = np.concatenate(rhs + [[len(s) * scale]])
        colscale = 1.0 / np.maximum(np.linalg.norm(M, axis=0), 1e-300)
        sol = np.linalg.lstsq(M * colscale, b, rcond=None)[0] * colscale
        c_sig = sol[N + X.shape[1]:N + X.shape[1] + N]
        d_sig = sol[-1]
        if abs(d_sig) < 1e-8:
            d_sig = 1e-8 * np.sign(d_sig or 1.0)
        A, bv = _ss_of_sigma(real, pairs)
        zeros = np.linalg.eigvals(A - np.outer(bv, c_sig) / d_sig)
        zeros = np.where(zeros.real > 0, -zeros.real + 1j * zeros.imag, zeros)   # reflect unstable
        zeros = np.where(zeros.real == 0, zeros - 1e-6 * np.abs(zeros), zeros)
        new_real, new_pairs = _split(zeros)
        old = np.sort_complex(np.concatenate([real, pairs]))
        real, pairs = new_real, new_pairs
        new = np.sort_complex(np.concatenate([real, pairs]))
        if len(old) == len(new) and np.all(np.abs(old - new) <= tol * np.maximum(np.abs(new), 1e-300)):
            break
    return residues_for(f, K, np.concatenate([real, pairs, np.conj(pairs)]), asymptote=asymptote,
                        weights=(wr, wi))


def residues_for(f_hz, K, poles, *, asymptote: str = "d", weights=None) -> RationalStiffness:
    """Least-squares residues (and d, e) of ``K`` on fixed ``poles``."""
    f = np.asarray(f_hz, float)
    K = np.asarray(K, complex)
    s = 2j * np.pi * f
    wr, wi = relative_weights(K, None if weights is None else np.asarray(weights, float))
    real, pairs = _split(np.asarray(poles, complex))
    Phi, X = _design(s, real, pairs, asymptote)
    Asys = np.hstack([Phi, X])
    M = np.vstack([wr[:, None] * Asys.real, wi[:, None] * Asys.imag])
    b = np.concatenate([wr * K.real, wi * K.imag])
    colscale = 1.0 / np.maximum(np.linalg.norm(M, axis=0), 1e-300)
    sol = np.linalg.lstsq(M * colscale, b, rcond=None)[0] * colscale
    N = Phi.shape[1]
    p, r = _poles_from(sol[:N], real, pairs)
    d = sol[N]
    e = sol[N + 1] if asymptote == "de" else 0.0
    return RationalStiffness(d, e, tuple(p), tuple(r))
