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
    return cost, replace(opts[i], alternatives=ties), x
