r"""The fractional Zener model and its passive rational approximation.

.. math:: K(s) = \frac{k_0 + k_\infty (\tau s)^a}{1 + (\tau s)^a}, \qquad 0 < a \le 1,\ 0 < k_0 < k_\infty,

the spring-pot generalisation of the standard linear solid that fits the broad,
flat loss of elastomers such as VITON with four parameters. It is causal and
passive, but irrational; :func:`rational_approximation` gives a generalized
Maxwell model (passive by construction) over a band, so that the fractional
material becomes internal states.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from .maxwell import maxwell_fit
from .models import StiffnessModel


@dataclass(frozen=True)
class FractionalZener(StiffnessModel):
    """``K(s) = (k0 + kinf (tau s)^a) / (1 + (tau s)^a)``."""

    k0: float
    kinf: float
    tau: float
    a: float

    kind = "fractional-zener"

    def __post_init__(self):
        for name in ("k0", "kinf", "tau", "a"):
            object.__setattr__(self, name, float(getattr(self, name)))
        if not (self.k0 > 0 and self.kinf > self.k0 and self.tau > 0 and 0 < self.a <= 1):
            raise ValueError("a fractional Zener model needs 0 < k0 < kinf, tau > 0 and 0 < a <= 1")

    def k(self, s):
        x = (self.tau * np.asarray(s, dtype=complex)) ** self.a
        return (self.k0 + self.kinf * x) / (1 + x)

    def at(self, f_hz):
        return self.k(2j * np.pi * np.asarray(f_hz, dtype=float))

    def dc(self):
        return complex(self.k0)

    def scaled(self, factor):
        return FractionalZener(self.k0 * factor, self.kinf * factor, self.tau, self.a)

    def to_dict(self):
        return {"model": "fractional-zener", "k0": self.k0, "kinf": self.kinf, "tau": self.tau, "a": self.a}


@dataclass(frozen=True, eq=False)
class ZenerFit:
    """A least-squares fit: the model, its parameters' standard errors, residuals."""

    model: FractionalZener
    stderr: dict
    max_rel_error: float
    rms_rel_error: float


def fit_fractional_zener(f_hz, K, *, weights=None) -> ZenerFit:
    """Least-squares fit of a fractional Zener model to ``K(f)`` (relative error),
    with standard errors from the Jacobian (``cov = s^2 (J^T J)^-1``)."""
    f = np.asarray(f_hz, float)
    K = np.asarray(K, complex)
    w = 1.0 / np.abs(K) if weights is None else np.asarray(weights, float)
    pos = f > 0
    k0 = float(K[np.argmin(f)].real) if np.any(f == 0) else float(np.abs(K[0]))
    kinf = float(np.abs(K).max()) * 1.5
    tau = 1.0 / (2 * np.pi * np.sqrt(f[pos].min() * f[pos].max()))
    x0 = np.array([np.log(k0), np.log(kinf - k0), np.log(tau), 0.0])

    def unpack(x):
        k0_ = np.exp(x[0])
        return k0_, k0_ + np.exp(x[1]), np.exp(x[2]), 1 / (1 + np.exp(-x[3]))

    def resid(x):
        m = FractionalZener(*unpack(x))
        r = (m.at(f) - K) * w
        return np.concatenate([r.real, r.imag])

    sol = least_squares(resid, x0, method="lm", max_nfev=5000)
    model = FractionalZener(*unpack(sol.x))
    # standard errors of the physical parameters: delta method through unpack
    r = sol.fun
    dof = max(len(r) - 4, 1)
    s2 = float(r @ r) / dof
    J = sol.jac
    try:
        cov_x = s2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        cov_x = np.full((4, 4), np.inf)
    eps = 1e-7
    base = np.array(unpack(sol.x))
    D = np.empty((4, 4))
    for j in range(4):
        dx = np.zeros(4)
        dx[j] = eps
        D[:, j] = (np.array(unpack(sol.x + dx)) - base) / eps
    cov = D @ cov_x @ D.T
    stderr = {k: float(np.sqrt(max(cov[i, i], 0.0))) for i, k in enumerate(("k0", "kinf", "tau", "a"))}
    e = np.abs(model.at(f) - K) / np.abs(K)
    return ZenerFit(model, stderr, float(e.max()), float(np.sqrt(np.mean(e ** 2))))


def rational_approximation(model: StiffnessModel, fmin: float, fmax: float, order: int = 8, n: int = 200):
    """A generalized Maxwell model (passive by construction) matching ``model`` over
    ``[fmin, fmax]``; returns ``(RationalStiffness, max relative error in the band)``."""
    f = np.logspace(np.log10(fmin), np.log10(fmax), n)
    K = model.at(f)
    rat = maxwell_fit(f, K, order)
    return rat, float(np.max(np.abs(rat.at(f) - K) / np.abs(K)))


def loss_factor_approximation(k: float, eta: float, fmin: float, fmax: float, order: int = 8, n: int = 200):
    """Constant loss factor ``k (1 + i eta)`` — not causal — approximated over a band
    by a passive generalized Maxwell model; returns ``(RationalStiffness, max relative
    error in the band)``. Outside the band the approximation relaxes: its loss falls
    to zero at DC and at high frequency, as any causal model's must."""
    f = np.logspace(np.log10(fmin), np.log10(fmax), n)
    K = np.full(n, k * (1 + 1j * eta))
    rat = maxwell_fit(f, K, order)
    return rat, float(np.max(np.abs(rat.at(f) - K) / np.abs(K)))
