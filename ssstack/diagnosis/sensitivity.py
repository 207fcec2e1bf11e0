r"""First-order screening of physics candidates: the sensitivities ``dH/dp`` of every measured TF
to a candidate's parameters from one factorization of the current model per frequency (the
direct method), instead of a full solve per probe.

With ``Z(w) X = R(w)`` solved once (``Z^-1`` per frequency), a change of the stack by a small
``dp`` along a parameter changes the matrices to ``Z1, R1, S1``; to first order

.. math:: dX = Z^{-1} (R_1 - Z_1 X), \qquad dY = S_1 (X + dX) - S X ,

so each parameter costs one assembly and a few batched products, not a solve. The response
is then linear in ``p`` (``H(p) = H0 + sum_i dH_i p_i / dp``); the step that minimises the
(nonlinear, dB) residual of that linear response is the candidate's screened value, and its
misfit the candidate's score. Candidates that screening keeps are checked by a full solve.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..frequency.assembly import assemble
from ..model.stack import GroundMotion, Stack
from .problem import GROUND6, Problem, predict_on, residuals, stack_for, vec


def _with_ground(stack: Stack) -> Stack:
    """``stack`` with every ground DOF as an excitation (as :func:`ssstack.diagnosis.predict.responses`)."""
    have = {e.dof + "_g" for e in stack.excitations if isinstance(e, GroundMotion)}
    names = {e.name for e in stack.excitations}
    extra = [GroundMotion(d, d[:-2]) for d in GROUND6 if d not in have and d not in names]
    return replace(stack, excitations=tuple(stack.excitations) + tuple(extra), tfs=())


class Linearization:
    """The current model (``base`` extended by ``applied``) factorized at the frequencies of
    ``fmask``: its responses and the first-order change of them under a changed stack."""

    def __init__(self, prob: Problem, base: Stack, applied, fmask):
        self.prob, self.fmask = prob, fmask
        self.cur = stack_for(base, applied)
        self.base, self.applied = base, list(applied)
        self.f = prob.f[fmask]
        st = _with_ground(self.cur)
        asm = assemble(st)
        self.R = asm.excitation_force(self.f)
        self.asm = asm
        self.Zinv = np.linalg.inv(asm.dynamic_stiffness(self.f))       # one factorization per frequency
        self.X = self.Zinv @ self.R
        self.iw = (2j * np.pi * self.f)[:, None, None]
        self.Y0 = self._outputs(asm, self.X)
        self.exc = asm.exc_names
        self.sensors = asm.sensor_names
        self.st = st
        prob.counter.n += 1

    def _outputs(self, asm, X):
        return (asm.S @ X) * self.iw ** asm.sensor_power[None, :, None]

    def change(self, changed: Stack):
        """The change of the matrices from the current model to ``changed`` (same DOFs): the
        changed assembly, the DOFs ``P`` whose rows or columns of ``Z`` change (a pad touches
        the two bodies it joins), ``dZ`` on them ``(nf, |P|, |P|)`` and the change of ``R``."""
        asm = assemble(_with_ground(changed))
        mid = self.f[len(self.f) // 2: len(self.f) // 2 + 1]
        d1 = np.abs(asm.dynamic_stiffness(mid)[0] - block_z(self.asm, mid, np.arange(self.asm.n))[0])
        dR = asm.excitation_force(self.f) - self.R
        touched = np.any(d1 > 0, axis=0) | np.any(d1 > 0, axis=1) | np.any(np.abs(dR) > 0, axis=(0, 2))
        P = np.nonzero(touched)[0]
        dZ = block_z(asm, self.f, P) - block_z(self.asm, self.f, P)
        return asm, P, dZ, dR

    def delta(self, changed: Stack) -> np.ndarray:
        """The first-order change of the sensors' responses, ``(nf, n_sensors, n_exc)``, when
        the current model becomes ``changed`` (same bodies, sensors and excitations)."""
        asm, P, dZ, dR = self.change(changed)
        rhs = dR.copy()
        if len(P):
            rhs[:, P] -= dZ @ self.X[:, P]
        dX = self.Zinv @ rhs
        return self._outputs(asm, self.X + dX) - self.Y0

    def columns(self, Y) -> dict:
        """``(sensor, excitation) -> response`` of the outputs ``Y``, as the prediction takes them."""
        out = {"_ground": tuple(e.name for e in self.st.excitations if isinstance(e, GroundMotion))}
        for i, s in enumerate(self.sensors):
            if s not in self.prob.sensors:
                continue
            for j, e in enumerate(self.exc):
                out[(s, e)] = Y[:, i, j]
        have = {e.dof + "_g": e.name for e in self.cur.excitations if isinstance(e, GroundMotion)}
        for d, name in have.items():
            for s in self.prob.sensors:
                out.setdefault((s, d), out[(s, name)])
        return out

    def residual_vec(self, Y, floors) -> np.ndarray:
        """The weighted training residual vector of the outputs ``Y`` (measurement effects of the
        current model applied, the points weighted by the current model's ``floors``)."""
        pred = predict_on(self.prob, self.cur, self.columns(Y), self.fmask)._replace(floors=floors)
        return vec(residuals(self.prob, pred, "train", self.fmask))


def block_z(asm, f, P) -> np.ndarray:
    """``Z(f)`` of an assembly on the DOFs ``P`` only, ``(nf, |P|, |P|)``."""
    ix = np.ix_(P, P)
    w = 2 * np.pi * np.asarray(f, float)
    Z = np.empty((len(w), len(P), len(P)), complex)
    Z[:] = asm.K0[ix]
    Z += (1j * w)[:, None, None] * asm.C[ix] - (w * w)[:, None, None] * asm.M[ix]
    for model, Km in zip(asm.models, asm.Km):
        Z += np.asarray(model.at(f))[:, None, None] * Km[ix]
    return Z


def scaled_responses(lin: Linearization, changed: Stack, alphas):
    """Exact responses of ``Z + a dZ, R + a dR`` for each ``a`` in ``alphas``, where ``dZ, dR`` is
    the change to ``changed`` (a change linear in its parameter, e.g. one pad's stiffness factor
    ``k``: ``a = (k - 1) / (k1 - 1)``), by the Woodbury identity on the DOFs it touches: with
    ``G = Z^-1``, ``X(a) = G R(a) - a G_P (I + a dZ_PP G_PP)^-1 dZ_PP (G R(a))_P`` — a small solve
    per frequency, no factorization.

    Returns
    -------
    list of ndarray
        The sensors' responses ``(nf, n_sensors, n_exc)`` for each ``a``.
    """
    asm, P, dZ, dR = lin.change(changed)
    scale = lin.iw ** asm.sensor_power[None, :, None]
    GdR = lin.Zinv @ dR
    SX, SGdR = asm.S @ lin.X, asm.S @ GdR                # only the sensors' rows are needed
    G_PP = lin.Zinv[:, P][:, :, P]
    SG_P = asm.S @ lin.Zinv[:, :, P]
    eye = np.eye(len(P))
    out = []
    for a in alphas:
        Y = SX + a * SGdR
        if len(P):
            XP = lin.X[:, P] + a * GdR[:, P]
            Y = Y - a * SG_P @ np.linalg.solve(eye + a * dZ @ G_PP, dZ @ XP)
        out.append(Y * scale)
    return out


def screen_factor(lin: Linearization, cand, floors, factors, at: float = 2.0):
    """``(cost, x)`` of a factor candidate (one parameter, its log; linear in the factor, as
    one pad's stiffness) at each of ``factors``: exact responses by :func:`scaled_responses`
    from one assembly at the factor ``at``; the best of them."""
    changed = stack_for(lin.base, lin.applied + [cand.make(np.array([np.log(at)]))])
    alphas = [(k - 1.0) / (at - 1.0) for k in factors]
    best = None
    for k, Y in zip(factors, scaled_responses(lin, changed, alphas)):
        cost = float(np.sum(lin.residual_vec(Y, floors) ** 2))
        if best is None or cost < best[0]:
            best = (cost, np.array([np.log(k)]))
    return best


def screen_linear(lin: Linearization, cand, floors, step: float = 1e-3, iterations: int = 8):
    """The step and misfit of ``cand`` (a physics candidate whose parameters keep the stack's
    DOFs) on the linear response around ``cand.x0``: ``(cost, x)``.

    The sensitivities come from :meth:`Linearization.delta` at ``x0 + step`` along each
    parameter (in the candidate's own parameters, logs for factors). The response is then
    linear, ``H0 + sum dH_i (x_i - x0_i) / step``, but its dB residual is not (a TF the model
    keeps zero by symmetry grows as the log of the offset): from the best of ``x0`` and the
    candidate's probes, Gauss-Newton steps of that residual (halved while they do not lower
    it), kept within the candidate's range, give the screened value; the misfit is that of
    the linear response there (no solves).
    """
    x0 = np.asarray(cand.x0, float)
    dY = []
    for i in range(len(x0)):
        x = x0.copy()
        x[i] += step
        changed = stack_for(lin.base, lin.applied + [cand.make(x)])
        dY.append(lin.delta(changed) / step)

    def res(x):
        return lin.residual_vec(lin.Y0 + sum(d * v for d, v in zip(dY, x - x0)), floors)
    starts = [x0] + [np.clip(np.asarray(p, float), cand.lower, cand.upper) for p in cand.probes]
    x, r = min(((p, res(p)) for p in starts), key=lambda t: float(np.sum(t[1] ** 2)))
    h = step * max(1.0, float(np.max(np.abs(cand.upper - cand.lower))) * 1e-2)
    for _ in range(iterations):
        J = np.column_stack([(res(x + h * e) - r) / h for e in np.eye(len(x0))])
        dx = np.linalg.lstsq(J, -r, rcond=None)[0]
        for _ in range(4):
            x1 = np.clip(x + dx, cand.lower, cand.upper)
            r1 = res(x1)
            if np.sum(r1 ** 2) < np.sum(r ** 2):
                break
            dx = dx / 2
        else:
            break
        done = np.sum(r1 ** 2) > 0.999 * np.sum(r ** 2)
        x, r = x1, r1
        if done:
            break
    return float(np.sum(r ** 2)), x
