r"""Screening internal modes at every candidate point of their body, from one factorization.

An internal mode of modal mass ``m`` on a spring tuned to ``f0`` (loss factor ``2 zeta``), hung
at a point ``p`` of a body along ``d`` and taken out of the body's rigid mass there (as
:class:`ssstack.model.extensions.InternalResonance` builds it), leaves the body's mass unchanged
across ``d`` and changes its apparent mass along ``d`` by

.. math:: m_a(\omega) - m = \frac{m\, \omega^2}{\omega_0^2 (1 + 2 i \zeta) - \omega^2},

a rank-one change of the dynamic stiffness, :math:`\Delta Z = \beta\, g g^T` with
:math:`\beta = -\omega^2 (m_a - m)` and ``g`` the map from the stack's DOFs to the motion of
``p`` along ``d``. With the current model factorized (``G = Z^-1``, ``X = G R``), the
Sherman-Morrison formula gives the changed responses,

.. math:: X' = X - G g \, \frac{\beta\, g^T X}{1 + \beta\, g^T G g},

so a mode at every candidate point (corners, pads, sensors) and at every probe costs a few
products, not a solve. The best points are then checked by a full solve
(:mod:`ssstack.diagnosis.fitting`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.optimize import least_squares

from ..frequency.flexible import point_blocks
from .sensitivity import Linearization

_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


def _unit(d) -> np.ndarray:
    v = np.asarray(_AXES[d] if isinstance(d, str) else d, float)
    return v / np.linalg.norm(v)


class ModeProbe:
    """Rank-one responses of internal modes on the current model of a :class:`Linearization`."""

    def __init__(self, lin: Linearization, floors):
        self.lin, self.floors = lin, floors
        self.names = [b.name for b in lin.st.bodies]
        self.w = 2 * np.pi * lin.f
        self.scale = lin.iw ** lin.asm.sensor_power[None, :, None]
        self._g: dict = {}

    def _lever(self, body: str, point, d):
        """``G g`` seen by the sensors ``(nf, n_sensors)`` and ``g^T X``, ``g^T G g`` of a point."""
        key = (body, tuple(np.round(point, 12)), tuple(np.round(d, 12)))
        if key not in self._g:
            lin = self.lin
            g = np.zeros(lin.asm.n)
            for o, B in point_blocks(lin.st, self.names.index(body), point):
                g[o:o + B.shape[1]] += d @ B
            u = lin.Zinv @ g                                   # (nf, n)
            su = (u @ lin.asm.S.T)[:, :, None] * self.scale      # (nf, ns, 1)
            self._g[key] = (su, np.einsum("n,fne->fe", g, lin.X), u @ g)
        return self._g[key]

    def responses(self, eff) -> np.ndarray:
        """The sensors' responses ``(nf, n_sensors, n_exc)`` of the current model with the
        internal mode ``eff`` (an :class:`~ssstack.model.extensions.InternalResonance`)."""
        lin = self.lin
        b = lin.st.body(eff.body)
        p = np.asarray(b.cm if eff.point is None else eff.point, float)
        su, gx, ggu = self._lever(eff.body, p, _unit(eff.direction))
        w0 = 2 * np.pi * eff.frequency_hz
        w2 = self.w ** 2
        beta = -w2 * eff.modal_mass_kg * w2 / (w0 * w0 * (1 + 2j * eff.damping_ratio) - w2)
        coef = beta / (1 + beta * ggu)
        return lin.Y0 - su * (coef[:, None] * gx)[:, None, :]

    def cost(self, eff) -> float:
        """The misfit (sum of squares of the weighted training residual) with the mode ``eff``."""
        return float(np.sum(self.lin.residual_vec(self.responses(eff), self.floors) ** 2))


def refine(probe: ModeProbe, cand, x, max_nfev: int = 20):
    """``(cost, x)``: a least-squares fit of the mode ``cand`` from ``x`` on its rank-one
    responses (no solves): a sharp mode's misfit is too narrow in frequency for probes alone."""
    def fun(v):
        return probe.lin.residual_vec(probe.responses(cand.make(v)), probe.floors)
    x = np.clip(np.asarray(x, float), cand.lower, cand.upper)
    sol = least_squares(fun, x, bounds=(cand.lower, cand.upper), x_scale="jac", max_nfev=max_nfev,
                        diff_step=1e-4 / np.maximum(1.0, np.abs(x)), method="trf")
    return 2 * float(sol.cost), sol.x


def probed(probe: ModeProbe, cand, n_points: int = 4) -> list:
    """``[(cost, point index, x), ...]``, best first: of ``cand`` and its alternatives (the same
    mode at its body's other candidate points), the best ``n_points`` points at their best
    probe. Every point is tried at the first probe, the best ``n_points`` at every probe."""
    opts = (cand,) + tuple(cand.alternatives)
    first = sorted(((probe.cost(c.make(cand.probes[0])), i) for i, c in enumerate(opts)))
    out = []
    for _, i in first[:n_points]:
        out.append(min(((probe.cost(opts[i].make(x)), i, np.asarray(x, float)) for x in cand.probes),
                       key=lambda t: t[0]))
    return sorted(out, key=lambda t: t[0])


def place(probe: ModeProbe, cand, points: list, tie: float = 1e-3):
    """``(cost, candidate, x)``: the mode ``cand`` moved to the one of ``points`` (from
    :func:`probed`) that fits best once each is fitted (:func:`refine`). The candidate keeps as
    alternatives the points that fit as well within ``tie`` (relative): points on one line of
    action along the mode's direction, which the rank-one change cannot tell apart and the
    full model (which moves the modal mass there) may."""
    opts = (cand,) + tuple(cand.alternatives)
    best = None
    for _, i, x in points:
        k, x1 = refine(probe, opts[i], x)
        if best is None or k < best[0]:
            best = (k, i, x1)
    cost, i, x = best
    ties = tuple(c for j, c in enumerate(opts) if j != i and probe.cost(c.make(x)) <= cost + tie * abs(cost))
    rest = tuple(c for j, c in enumerate(opts) if j != i and all(c is not t for t in ties))
    return cost, replace(opts[i], alternatives=ties, elsewhere=rest), x



def searched(probe: ModeProbe, opts, f_range, mass: float, keep: int = 3):
    """``(cost, index, x)``: the best of the modes ``opts`` (one cause at several points;
    parameters log f, log zeta, log m) over frequencies ``f_range`` and modal masses, on the
    rank-one responses of ``probe`` (which should hold every fit frequency, where the mode's
    own resonance shows), for a mode whose fit left the band of the feature it was started
    from: that band held only its effect from afar (a heavy mode moves a rigid-body resonance
    far from its own frequency: an added mass ``m (f / f0)^2`` below it), which fixes neither
    its frequency nor its point.

    Every option on a coarse grid (frequency in 10% steps, 1, 4 and 16% of the body's ``mass``,
    a damping of 3%, which widens the valley a sharp mode leaves in frequency); the best ``keep``
    on a fine grid about their best (2% steps over +-10%, the mass within 2x, damping 0.3-3%),
    each refined (:func:`refine`) within the hard limits."""
    lo, hi = float(min(f_range)), float(max(f_range))
    coarse = np.geomspace(lo, hi, max(2, int(np.ceil(np.log(hi / lo) / np.log(1.1))) + 1))
    masses = mass * np.array([0.01, 0.04, 0.16])
    grid = [np.log([f, 0.03, m]) for f in coarse for m in masses]
    first = sorted((min(((probe.cost(c.make(x)), x) for x in grid), key=lambda t: t[0]) + (i,)
                    for i, c in enumerate(opts)), key=lambda t: t[0])
    best = None
    for _, x, i in first[:keep]:
        fine = [x + np.array([a, np.log(z / 0.03), b]) for a in np.log1p(0.02) * np.arange(-5, 6)
                for z in (0.003, 0.01, 0.03) for b in np.log([0.5, 0.71, 1.0, 1.41, 2.0])]
        c = _opened(opts[i], np.log(lo / 1.1), np.log(hi * 1.1))
        x1 = min(fine, key=lambda v: probe.cost(c.make(np.clip(v, c.lower, c.upper))))
        k, x2 = refine(probe, c, np.clip(x1, c.lower, c.upper))
        if best is None or k < best[0]:
            best = (k, i, x2)
    return best


def _opened(c, lo0: float, hi0: float):
    """``c`` with its range opened to its hard limits, and its first parameter's (log f) to at
    least ``[lo0, hi0]`` where it has no hard limit."""
    n = len(c.lower)
    hl = np.full(n, -np.inf) if c.hard_lower is None else c.hard_lower
    hu = np.full(n, np.inf) if c.hard_upper is None else c.hard_upper
    lo = np.where(np.isfinite(hl), hl, np.minimum(c.lower, lo0))
    hi = np.where(np.isfinite(hu), hu, np.maximum(c.upper, hi0))
    return replace(c, lower=lo, upper=hi)
