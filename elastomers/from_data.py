r"""Elastomer models from measured single-stage transmissibility (the 40 m report's Fig. 7).

A mass ``m`` on pads, driven at the base: ``T(s) = k(s) / (m s^2 + k(s))``. The
four-pole fit minimises the complex log error ``log(T_model / T_data)`` (log
magnitude and phase alike) over a band, with parameters' standard errors from the
Jacobian, and warns when a parameter is not identifiable from the band: a
Maxwell corner ``k2 / (2 pi c)`` far outside it (the report's cars shear fit has it
at 0.12 Hz for a 5–300 Hz band), or standard errors as large as the values.
A generalized Maxwell fit inverts the data to ``k(s) = m s^2 T / (1 - T)`` first.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from .fitting import in_band
from .maxwell import maxwell_fit
from .models import FourPole


@dataclass(frozen=True, eq=False)
class FourPoleFit:
    """A four-pole fit to transmissibility data."""

    model: FourPole
    stderr: dict
    rms_log_error: float
    identifiable: bool
    warnings: tuple


def _band(f, T, fmin, fmax):
    f, T = in_band(f, T, fmin, fmax)
    if len(f) < 4:
        raise ValueError("need at least 4 points in the fit band")
    return f, T


def fit_four_pole(f_hz, T, mass: float, *, fmin=None, fmax=None, guess=None) -> FourPoleFit:
    """Four-pole ``k1, k2, c`` from a single-stage transmissibility ``T(f)`` of ``mass``."""
    f, T = _band(f_hz, T, fmin, fmax)
    s = 2j * np.pi * f
    if guess is None:
        # k(s) estimated from the data at the band's ends
        kd = mass * s * s * T / (1 - T)
        k1 = max(np.abs(kd[0].real), 1e-9)
        k2 = max(np.abs(kd[-1]) - k1, 0.3 * k1)
        c = k2 / (2 * np.pi * np.sqrt(f[0] * f[-1]))
        guess = (k1, k2, c)

    def model(x):
        return FourPole(*np.exp(x))

    def resid(x):
        fp = model(x)
        k = fp.k(s)
        r = np.log(k / (mass * s * s + k)) - np.log(T)
        r = np.where(np.abs(r.imag) > np.pi, r - 2j * np.pi * np.round(r.imag / (2 * np.pi)), r)
        return np.concatenate([r.real, r.imag])

    best = None
    for scale in (1.0, 0.1, 10.0):
        x0 = np.log(np.array(guess, float) * np.array([1.0, 1.0, scale]))
        sol = least_squares(resid, x0, method="lm", max_nfev=4000)
        if best is None or sol.cost < best.cost:
            best = sol
    x = best.x
    fp = model(x)
    r = best.fun
    dof = max(len(r) - 3, 1)
    s2 = float(r @ r) / dof
    try:
        cov_log = s2 * np.linalg.inv(best.jac.T @ best.jac)
        rel = np.sqrt(np.maximum(np.diag(cov_log), 0.0))       # relative standard errors
    except np.linalg.LinAlgError:
        rel = np.full(3, np.inf)
    stderr = {"k1": fp.k1 * rel[0], "k2": fp.k2 * rel[1], "c": fp.c * rel[2]}
    warnings = []
    fc = fp.corner_hz
    if fc < f.min() / 10 or fc > f.max() * 10:
        side = "below" if fc < f.min() else "above"
        only = "k1 + k2" if side == "below" else "k1 and c"
        warnings.append(f"the Maxwell corner k2/(2 pi c) = {fc:.3g} Hz is far {side} the fit band "
                        f"{f.min():g}-{f.max():g} Hz: k2 and c are not separately identifiable (only {only} is)")
    for name, rr in zip(("k1", "k2", "c"), rel):
        if not rr < 0.5:
            warnings.append(f"{name} is poorly determined by the data (relative standard error {rr:.2g})")
    return FourPoleFit(fp, stderr, float(np.sqrt(np.mean(r ** 2))), not warnings, tuple(warnings))


def fit_maxwell_from_transmissibility(f_hz, T, mass: float, order: int, *, fmin=None, fmax=None):
    """Generalized Maxwell ``k(s)`` from single-stage data via ``k = m s^2 T / (1 - T)``."""
    f, T = _band(f_hz, T, fmin, fmax)
    s = 2j * np.pi * f
    k = mass * s * s * T / (1 - T)
    return maxwell_fit(f, k, order)
