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


import numpy as np

from ..frequency.assembly import assemble
from ..model.stack import GroundMotion, Stack
from .candidates import prior_residual
from .local import Change, Current, full_change, local_change, with_ground
from .problem import Problem, Solved, columns, predict_on, residuals, solved_at, spread, stack_for, vec


class Linearization:
    """The current model (``base`` extended by ``applied``) factorized at the frequencies of
    ``fmask``: its responses and the first-order change of them under a changed stack.
    With ``every``, factorized at every frequency of the mask, held-out ones too (a model judged
    on held-out points; by default only at the mask's training frequencies, NaN elsewhere)."""

    def __init__(self, prob: Problem, base: Stack, applied, fmask, every: bool = False):
        self.prob, self.fmask = prob, fmask
        self.cur = stack_for(base, applied)
        self.base, self.applied = base, list(applied)
        fm = np.asarray(fmask, bool)
        # (by default the mask's training frequencies only: a prediction on a mask is judged there)
        self.solved = Solved(fm, np.arange(int(fm.sum())), int(fm.sum())) if every else solved_at(prob, fmask)
        self.f = prob.f[self.solved.mask]
        st = with_ground(self.cur)
        asm = assemble(st)
        self.R = asm.excitation_force(self.f)
        self.asm = asm
        self.Zinv = np.linalg.inv(asm.dynamic_stiffness(self.f))       # one factorization per frequency
        self.X = self.Zinv @ self.R
        self.SG = asm.S @ self.Zinv                                     # the sensors' rows of Z^-1
        self.SX = asm.S @ self.X
        self.iw = (2j * np.pi * self.f)[:, None, None]
        self.scale = self.iw ** asm.sensor_power[None, :, None]
        self.Y0 = self._outputs(asm, self.X)
        self.exc = asm.exc_names
        self.sensors = asm.sensor_names
        self.st = st
        self.current = Current(self.cur, asm, self.R, self.f, {n: i for i, n in enumerate(asm.dof_names)}, {})
        prob.counter.n += 1

    def _outputs(self, asm, X):
        return (asm.S @ X) * self.iw ** asm.sensor_power[None, :, None]

    def change(self, changed: Stack) -> Change:
        """The :class:`~ssstack.diagnosis.local.Change` of the matrices from the current model to
        ``changed``: from the sub-stacks of what differs (:func:`~ssstack.diagnosis.local.local_change`),
        else from the whole changed assembly."""
        got = local_change(self.current, changed)
        return got if got is not None else full_change(self.current, assemble(with_ground(changed)))

    def delta(self, changed: Stack) -> np.ndarray:
        """The first-order change of the sensors' responses, ``(nf, n_sensors, n_exc)``, when
        the current model becomes ``changed`` (same bodies, sensors and excitations)."""
        ch = self.change(changed)
        if ch.ZNN is not None:
            raise ValueError("the change adds DOFs: no first-order sensitivity")
        rhs = ch.dR - ch.dZ @ self.X[:, ch.P]       # (R changes only on P)
        if ch.S is self.asm.S:
            SX1 = self.SX + self.SG[:, :, ch.P] @ rhs
        else:
            SX1 = ch.S @ self.X + ch.S @ (self.Zinv[:, :, ch.P] @ rhs)
        return SX1 * self.scale - self.Y0

    def exact(self, changed: Stack) -> np.ndarray:
        """The sensors' responses ``(nf, n_sensors, n_exc)`` of ``changed`` (the current model
        changed on a few DOFs, perhaps with DOFs added: an internal mode's body), exactly, from
        the current model's factorization: see :func:`low_rank_responses`."""
        return low_rank_responses(self, self.change(changed))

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
        return spread(self.solved, out)

    def residual_vec(self, Y, floors) -> np.ndarray:
        """The weighted training residual vector of the outputs ``Y`` (measurement effects of the
        current model applied, the points weighted by the current model's ``floors``)."""
        pred = predict_on(self.prob, self.cur, self.columns(Y), self.fmask)._replace(floors=floors)
        return vec(residuals(self.prob, pred, "train", self.fmask))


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
    ch = lin.change(changed)
    if ch.ZNN is not None:
        raise ValueError("the change adds DOFs: not a scaled change")
    P, dZ, dR_P = ch.P, ch.dZ, ch.dR                     # (R changes only on P)
    G_PP = lin.Zinv[:, P[:, None], P[None, :]]
    same_s = ch.S is lin.asm.S
    SX = lin.SX if same_s else ch.S @ lin.X              # only the sensors' rows are needed
    SG_P = lin.SG[:, :, P] if same_s else ch.S @ lin.Zinv[:, :, P]
    SGdR, GdR_P = SG_P @ dR_P, G_PP @ dR_P
    eye = np.eye(len(P))
    out = []
    for a in alphas:
        Y = SX + a * SGdR
        if len(P):
            XP = lin.X[:, P] + a * GdR_P
            Y = Y - a * SG_P @ np.linalg.solve(eye + a * dZ @ G_PP, dZ @ XP)
        out.append(Y * lin.scale)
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
    the linear response there (no solves), with the candidate's prior (a direction the data
    cannot see stays at zero).
    """
    x0 = np.asarray(cand.x0, float)
    dY = []
    for i in range(len(x0)):
        x = x0.copy()
        x[i] += step
        changed = stack_for(lin.base, lin.applied + [cand.make(x)])
        dY.append(lin.delta(changed) / step)

    def res(x):
        r = lin.residual_vec(lin.Y0 + sum(d * v for d, v in zip(dY, x - x0)), floors)
        return np.concatenate([r, prior_residual(cand, x, lin.prob.noise_db)])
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


SMALL = 30
"""A change touching up to this many DOFs (or half the stack's) is a low-rank update: its solves of
that size cost less than the direct solve's assembly and factorization."""


ADDED_DOFS = False
"""Whether changes that add DOFs (an internal or support resonance) are condensed onto the current
factorization too. Off, because with it on, a hidden 0.9 %-damped leg mode of ``mit-stack-a``
(187 Hz, leg3_m1) was fitted on the mirror leg at 158 Hz with a damping ratio at the range's
floor, where direct solves find it exactly; the condensed responses of the true mode agree with
the direct solve to 3e-12 of the largest TF, so the difference is in the fit's path through
lightly damped candidates (suspected: the condensed block ``Z_NN`` near an added mode's own
frequency), not yet pinned down."""


def low_rank_responses(lin: Linearization, ch: Change) -> np.ndarray:
    r"""Exact responses of the current model changed by ``ch`` from the factorization of ``lin``.

    The added DOFs ``N`` are condensed onto the touched DOFs ``P`` (a Schur complement per
    frequency, ``dZ_eff = dZ - Z_PN Z_NN^-1 Z_NP``, the same for ``R``); the change then
    enters by the Woodbury identity on the current ``G = Z^-1``: with ``u = X + G_P dR_P``,

    .. math:: X_1 = u - G_{:P} (I + dZ\, G_{PP})^{-1} dZ\, u_P ,

    and ``X1_N = Z_NN^-1 (R_N - Z_NP X1_P)``. A solve of size ``|P|`` (and ``|N|``) per
    frequency, no factorization of the whole. Raises ``ValueError`` when the change touches
    more than half the DOFs and more than :data:`SMALL` (a direct solve is then as cheap).
    """
    P = ch.P
    if len(P) > max(lin.asm.n // 2, SMALL):
        raise ValueError("the change touches most DOFs: no low-rank update")
    if ch.ZNN is not None and not ADDED_DOFS:
        raise ValueError("the change adds DOFs: solved directly (see ADDED_DOFS)")
    same_s = ch.S is lin.asm.S
    SX = lin.SX if same_s else ch.S @ lin.X
    if not len(P):
        return SX * lin.scale
    dZ, dR = ch.dZ, ch.dR
    if ch.ZNN is not None:
        W = np.linalg.solve(ch.ZNN, np.concatenate([ch.ZNP, ch.RN], axis=2))
        p = len(P)
        dZ = dZ - ch.ZPN @ W[:, :, :p]
        dR = dR - ch.ZPN @ W[:, :, p:]
    SG_P = lin.SG[:, :, P] if same_s else ch.S @ lin.Zinv[:, :, P]
    G_PP = lin.Zinv[:, P[:, None], P[None, :]]
    uP = lin.X[:, P] + G_PP @ dR
    v = np.linalg.solve(np.eye(len(P)) + dZ @ G_PP, dZ @ uP)
    Y = SX + SG_P @ (dR - v)
    if ch.ZNN is not None and np.any(ch.SN):
        XN = W[:, :, p:] - W[:, :, :p] @ (uP - G_PP @ v)
        Y = Y + ch.SN @ XN
    return Y * lin.scale


def linearization(prob: Problem, base: Stack, applied, fmask, least: int = 2):
    """The :class:`Linearization` of ``base`` extended by ``applied`` at ``fmask``, kept with the
    problem (a few, the latest), made when it is asked for the ``least``-th time (one candidate
    evaluated once is solved directly: a factorization costs a few solves); ``None`` before."""
    key = (tuple(applied), None if fmask is None else np.asarray(fmask).tobytes())
    store = prob.counter.linear
    got = store.get(key)
    if isinstance(got, Linearization):
        return got
    asks = (got or 0) + 1
    if asks < least:
        store[key] = asks
        return None
    if sum(isinstance(v, Linearization) for v in store.values()) >= 4:
        for k in [k for k, v in store.items() if isinstance(v, Linearization)][:1]:
            del store[k]
    mask = np.ones(len(prob.f), bool) if fmask is None else np.asarray(fmask, bool)
    try:
        # without a mask the responses are judged on held-out points too: solved at every frequency
        # (solved at the training ones only, the held-out errors of the candidates it served were NaN)
        store[key] = lin = Linearization(prob, base, applied, mask, every=fmask is None)
    except np.linalg.LinAlgError:        # singular somewhere: every candidate is solved directly
        store[key] = -np.inf
        return None
    return lin


def updated_columns(prob: Problem, base: Stack, applied, changed: Stack, fmask=None) -> dict:
    """:func:`ssstack.diagnosis.problem.columns` of ``changed`` (the current model, ``base``
    extended by ``applied``, changed by one physics effect): by :func:`low_rank_responses` from
    the current model's factorization when it is kept (:func:`linearization`) and the change
    touches few DOFs, else by a direct solve."""
    lin = linearization(prob, base, applied, fmask)
    if lin is not None:
        try:
            Y = lin.exact(changed)
        except (ValueError, np.linalg.LinAlgError):
            pass
        else:
            prob.counter.updates += 1
            return lin.columns(Y)
    return columns(prob, changed, fmask)
