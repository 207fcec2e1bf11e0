r"""Kramers–Kronig check of a complex stiffness table.

A causal spring's storage and loss stiffness are not independent: with the loss
``K''`` known at all frequencies, the storage stiffness is

.. math::

    K'(\omega) = K'(0) - \frac{2\omega^2}{\pi}\,
        \mathrm{P}\!\!\int_0^\infty \frac{K''(x)}{x\,(x^2 - \omega^2)}\,dx

(the sign for ``s = i w`` and ``Im K >= 0``). The table's loss is interpolated
linearly between rows (as everywhere in ssstack) and held at its last value
beyond the last row (the seed's reading of Table 1); on each linear piece the
integral is done in closed form (partial fractions), so the principal value is
exact. Rows whose tabulated storage differs
from the implied one cannot be matched by any causal model with that loss.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class KKReport:
    """Per row: tabulated and implied storage stiffness, and the mismatch relative to ``|K|``."""

    freq_hz: np.ndarray
    storage: np.ndarray
    implied_storage: np.ndarray
    mismatch: np.ndarray

    def worst(self):
        i = int(np.argmax(np.abs(self.mismatch)))
        return float(self.freq_hz[i]), float(self.mismatch[i])

    def flagged(self, tol: float = 0.02):
        """Rows whose storage no causal model with this loss can match to ``tol``."""
        return tuple(float(f) for f, m in zip(self.freq_hz, self.mismatch) if abs(m) > tol)


def _antiderivative(alpha, beta, x, w):
    """F(x) with F' = (alpha + beta x) / (x (x^2 - w^2)), vectorised over pieces; the
    log|x - w| term is left out at x == w (it cancels between the two pieces that meet
    there: the principal value), and F(inf) = 0 for the constant tail (A + B + C = 0)."""
    A = -alpha / w ** 2
    B = (alpha + beta * w) / (2 * w ** 2)
    C = (alpha - beta * w) / (2 * w ** 2)
    x = np.asarray(x, float)
    finite = np.isfinite(x)
    xf = np.where(finite, x, 1.0)
    out = C * np.log(xf + w)
    pos = xf > 0
    if np.any(~pos & finite & (A != 0)):
        raise ValueError("the loss does not vanish at 0 Hz: no causal model has it "
                         "(the integral diverges, like a constant loss factor's)")
    out = out + np.where(pos, A * np.log(np.where(pos, xf, 1.0)), 0.0)
    away = np.abs(xf - w) > 1e-12 * w
    out = out + np.where(away, B * np.log(np.where(away, np.abs(xf - w), 1.0)), 0.0)
    return np.where(finite, out, 0.0)


def implied_storage(f_hz, loss, at_hz, storage_dc: float) -> np.ndarray:
    """``K'`` implied by the loss table ``(f_hz, loss)`` at frequencies ``at_hz``
    (loss linear between rows, zero at 0 Hz, held beyond the last row)."""
    f = np.asarray(f_hz, float)
    kpp = np.asarray(loss, float)
    if f[0] > 0:
        f = np.concatenate([[0.0], f])
        kpp = np.concatenate([[0.0], kpp])
    a, b = f[:-1], f[1:]
    beta = (kpp[1:] - kpp[:-1]) / (b - a)
    alpha = kpp[:-1] - beta * a
    # the constant tail beyond the last row
    a = np.append(a, f[-1])
    b = np.append(b, np.inf)
    alpha = np.append(alpha, kpp[-1])
    beta = np.append(beta, 0.0)
    out = []
    for w in np.atleast_1d(np.asarray(at_hz, float)):
        if w == 0:
            out.append(storage_dc)
            continue
        total = np.sum(_antiderivative(alpha, beta, b, w) - _antiderivative(alpha, beta, a, w))
        # with s = i w and Im K >= 0 for a passive spring, K is analytic in the
        # lower half w-plane: the sign is opposite to the textbook susceptibility's
        out.append(storage_dc - 2 * w * w / np.pi * total)
    return np.array(out)


def kk_check(f_hz, K) -> KKReport:
    """Compare a table's storage with what its loss implies (see module doc)."""
    f = np.asarray(f_hz, float)
    K = np.asarray(K, complex)
    dc = float(K[0].real) if f[0] == 0 else float(K[0].real)
    implied = implied_storage(f, K.imag, f, dc)
    return KKReport(f, K.real.copy(), implied, (K.real - implied) / np.abs(K))
