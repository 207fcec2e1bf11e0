"""Passive rational fits of a complex stiffness, with the numbers that judge them.

:func:`fit_stiffness` runs vector fitting (complex poles) or a generalized Maxwell
fit (real poles, passive by construction), enforces and proves passivity, and
returns a :class:`FitResult`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .maxwell import maxwell_fit
from .passivity import PassivityReport, check, enforce
from .rational import RationalStiffness
from .vectfit import vector_fit

TRUST_WEIGHTS = {"both": (1.0, 1.0), "k1": (1.0, 0.05), "k2": (0.05, 1.0)}


@dataclass(frozen=True, eq=False)
class FitResult:
    """A fitted stiffness and how good it is.

    Attributes
    ----------
    model : RationalStiffness
    order : int
    method : str
        ``"vector-fitting"`` or ``"maxwell"``.
    trust : str
        Which part the fit honoured: ``"k1"`` (storage), ``"k2"`` (loss) or ``"both"``.
    max_rel_error, rms_rel_error : float
        ``|K_fit - K| / |K|`` over the fitted points.
    max_rel_error_storage, max_rel_error_loss : float
        Of the real and imaginary parts separately, relative to ``|K|``.
    bands : tuple of (fmin, fmax, rms, max)
        Errors per decade.
    stable, passive : bool
    passivity : PassivityReport
    passivity_cost : float
        RMS relative change of the fit at the data that enforcing passivity cost (0 if
        the fit was passive already).
    """

    model: RationalStiffness
    order: int
    method: str
    trust: str
    freq_hz: np.ndarray
    data: np.ndarray
    max_rel_error: float
    rms_rel_error: float
    max_rel_error_storage: float
    max_rel_error_loss: float
    bands: tuple
    stable: bool
    passive: bool
    passivity: PassivityReport
    passivity_cost: float = 0.0
    notes: tuple = field(default=())

    def to_json(self) -> dict:
        m = self.model
        return {"model": {"d": m.d, "e": m.e, "poles": [[p.real, p.imag] for p in m.poles],
                          "residues": [[r.real, r.imag] for r in m.residues]},
                "max_rel_error": self.max_rel_error, "rms_rel_error": self.rms_rel_error,
                "stable": self.stable, "passive": self.passive, "order": self.order,
                "method": self.method, "trust": self.trust,
                "max_rel_error_storage": self.max_rel_error_storage,
                "max_rel_error_loss": self.max_rel_error_loss,
                "passivity_cost": self.passivity_cost,
                "crossings_hz": list(self.passivity.crossings_hz)}


def fit_errors(model, f, K):
    """The errors of ``model`` against complex stiffness data ``K`` at frequencies ``f``.

    Parameters
    ----------
    model : StiffnessModel
        The fitted model.
    f, K : numpy.ndarray
        Frequencies (Hz) and the data there.

    Returns
    -------
    tuple
        ``(max, rms, max storage, max loss, bands)``: relative errors ``|H - K| / |K|``
        (storage and loss parts per ``|K|``) and, per decade, ``(lo_hz, hi_hz, rms, max)``.
    """
    H = model.at(f)
    e = np.abs(H - K) / np.abs(K)
    er = np.abs(H.real - K.real) / np.abs(K)
    ei = np.abs(H.imag - K.imag) / np.abs(K)
    bands = []
    fpos = f[f > 0]
    if len(fpos):
        lo = np.floor(np.log10(fpos.min()))
        hi = np.ceil(np.log10(fpos.max()))
        for d in np.arange(lo, hi):
            sel = (f >= 10 ** d) & (f < 10 ** (d + 1))
            if d == hi - 1:
                sel |= f == 10 ** hi
            if sel.any():
                bands.append((float(10 ** d), float(10 ** (d + 1)), float(np.sqrt(np.mean(e[sel] ** 2))),
                              float(e[sel].max())))
    return float(e.max()), float(np.sqrt(np.mean(e ** 2))), float(er.max()), float(ei.max()), tuple(bands)


def max_fit_order(n_freq: int) -> int:
    """The most poles ``n_freq`` complex data can determine: ``2 n_freq`` real data for the
    ``2 n + 2`` real unknowns of a rational model of ``n`` poles (poles, residues, constant and
    ``s`` terms), so ``n <= n_freq - 1``."""
    return max(n_freq - 1, 0)


def in_band(f_hz, values, fmin=None, fmax=None):
    """The frequencies ``f_hz`` (Hz) and complex ``values`` within ``[fmin, fmax]`` (either open)."""
    f = np.asarray(f_hz, float)
    v = np.asarray(values, complex)
    sel = np.ones(len(f), bool)
    if fmin is not None:
        sel &= f >= fmin
    if fmax is not None:
        sel &= f <= fmax
    return f[sel], v[sel]


def fit_stiffness(f_hz, K, *, order: int | None = None, tol: float | None = None, method: str = "vf",
                  trust: str = "both", fmin: float | None = None, fmax: float | None = None,
                  max_order: int = 12) -> FitResult:
    """Fit a passive rational model to ``K(f)``.

    Parameters
    ----------
    f_hz, K : arrays
        Frequencies (Hz, >= 0) and complex stiffness.
    order : int, optional
        Number of poles, 1 to :func:`max_fit_order` of the points in the band (else
        ``ValueError``). Default: the lowest order reaching ``tol`` (or 6, at most that
        limit, when neither is given).
    tol : float, optional
        Target max relative error.
    method : {"vf", "maxwell"}
        Vector fitting (complex poles allowed) or generalized Maxwell (real poles,
        positive springs and dashpots).
    trust : {"both", "k1", "k2"}
        Weight the storage (``k1``) or loss (``k2``) part: where no causal model
        matches both (see :mod:`elastomers.kramers_kronig`), say which to honour.
    fmin, fmax : float, optional
        Fit band.
    """
    f, K = in_band(f_hz, K, fmin, fmax)
    if len(f) < 2:
        raise ValueError("need at least two frequency points in the fit band")
    if trust not in TRUST_WEIGHTS:
        raise ValueError("trust must be k1, k2 or both")
    if method not in ("vf", "maxwell"):
        raise ValueError("method must be vf or maxwell")
    wre, wim = TRUST_WEIGHTS[trust]
    base = 1.0 / np.abs(K)
    weights = np.array([wre * base, wim * base])
    limit = max_fit_order(len(f))
    if order is not None and not 1 <= order <= limit:
        raise ValueError(f"order {order}: {len(f)} frequencies in the fit band support 1 to {limit} poles "
                         f"(2 x {len(f)} real data for the 2 n + 2 real unknowns of n poles, n residues and "
                         "the constant and s terms)")
    orders = [order] if order else (range(1, min(max_order, limit) + 1) if tol else [min(6, limit)])
    best = None
    for n in orders:
        if method == "vf":
            # start from complex and from real poles (relaxation spectra want real
            # ones); keep the better weighted fit
            cands = [vector_fit(f, K, n, weights=weights, pole_kind=kind) for kind in ("complex", "real")]
            werr = [np.sum((weights[0] * (c.at(f) - K).real) ** 2 + (weights[1] * (c.at(f) - K).imag) ** 2)
                    for c in cands]
            model = cands[int(np.argmin(werr))]
            cost = 0.0
            rep = check(model)
            if not rep.passive:
                model, rep, cost = enforce(model, f, K)
        else:
            model = maxwell_fit(f, K, n, weights=weights)
            rep = check(model)
            cost = 0.0
        errs = fit_errors(model, f, K)
        res = FitResult(model, model.order, "vector-fitting" if method == "vf" else "maxwell", trust, f, K,
                        *errs, model.stable, rep.passive, rep, cost)
        if best is None or (res.passive and (not best.passive or res.max_rel_error < best.max_rel_error)):
            best = res
        if tol and res.passive and res.max_rel_error <= tol:
            return res
    return best
