"""Screening and least-squares fits of candidates on the training residual (dB).

A candidate whose effect cannot be built or solved (parameters out of the model's range, a
singular solve, a residual that is not finite) raises one of :data:`FAILED`; those are the only
errors a failed candidate is allowed to raise, and it is then skipped (or, inside a fit, its
residual is made large).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Mapping, NamedTuple, Sequence

import numpy as np
from scipy.optimize import least_squares

from ..model import extensions as fx
from ..model.errors import SsstackError
from ..model.stack import Stack
from .candidates import Candidate, cand_str, prior_residual
from .problem import Problem, base_columns, floor_levels, predict_on, residuals, stack_for, sum_sq, vec
from .candidates import FACTOR_RANGE, log_probes
from .modescreen import ModeProbe, place, probed, searched
from .parallel import pmap
from .sensitivity import Linearization, screen_factor, screen_linear, updated_columns

FAILED = (SsstackError, ValueError, np.linalg.LinAlgError)
"""What a candidate that fails raises: a stack or effect that is not valid (``SsstackError``,
``StackError``), a singular solve (``LinAlgError``), a residual that is not finite or parameters
out of bounds (``ValueError`` from NumPy or ``least_squares``)."""


class FitResult(NamedTuple):
    """Fitted parameters ``x`` (transformed), the Jacobian of the residual vector at ``x`` and
    half its sum of squares ``cost`` (as ``scipy.optimize.least_squares`` gives them)."""

    x: np.ndarray
    jac: np.ndarray
    cost: float


class Fitted(NamedTuple):
    """The candidate an effect was fitted as, and its parameters ``x`` (transformed)."""

    cand: Candidate
    x: np.ndarray


class Scored(NamedTuple):
    """A screened candidate: the change of the misfit it gives, ``cost``, at parameters ``x``."""

    cost: float
    cand: Candidate
    x: np.ndarray


class Evaluator:
    """Residuals of the current model (``base_stack`` extended by ``applied``) extended by one
    candidate effect. The responses of the current model are solved once, when first needed by
    a measurement effect (which changes the measurement, not the solve)."""

    def __init__(self, prob: Problem, base_stack: Stack, applied: Sequence[fx.Effect], fmask=None, names=None):
        self.prob, self.base, self.applied, self.fmask, self.names = prob, base_stack, applied, fmask, names
        self.cols0 = None
        self.base_floors = floor_levels(applied, prob.data.names)
        self._weight_values = None
        self._last = None
        self._cur = None

    def weight_values(self):
        """The current model's predicted TFs, by which points near its floors are weighted
        (``None`` without a floor: the weights do not depend on the prediction)."""
        if not self.base_floors:
            return None
        if self._weight_values is None:
            cur = stack_for(self.base, self.applied)
            cols = base_columns(self.prob, self.base, self.applied, self.fmask)
            self._weight_values = predict_on(self.prob, cur, cols, self.fmask).values
        return self._weight_values

    def stack_with(self, eff: fx.Effect) -> Stack:
        """The current model extended by ``eff`` (the current model built once)."""
        if self._cur is None:
            self._cur = stack_for(self.base, self.applied)
        return fx.extend(self._cur, eff)

    def residual(self, eff: fx.Effect, which: str = "train") -> dict:
        """Residuals of the current model extended by ``eff`` at the ``which`` points."""
        if self._last is not None and self._last[0] == eff:
            return residuals(self.prob, self._last[1], which, self.fmask, self.names, self.weight_values())
        st = self.stack_with(eff)
        if fx.is_measurement(eff):
            if self.cols0 is None:
                self.cols0 = base_columns(self.prob, self.base, self.applied, self.fmask)
            cols = self.cols0
        else:
            cols = updated_columns(self.prob, self.base, self.applied, st, self.fmask)
        pred = predict_on(self.prob, st, cols, self.fmask)
        # the points' weights come from the model being extended, not from the candidate (a
        # candidate floor, or a gain that shrinks the response under a floor, must not
        # down-weight the points it is fitted to)
        pred = pred._replace(floors=self.base_floors)
        self._last = (eff, pred)
        return residuals(self.prob, pred, which, self.fmask, self.names, self.weight_values())


def fit(prob: Problem, base: Stack, applied: Sequence[fx.Effect], cand: Candidate, fmask=None, names=None,
        max_nfev: int = 40):
    """Least-squares fit of ``cand`` (from ``cand.x0``) on the training residual at ``fmask``
    (and its prior's, :func:`~ssstack.diagnosis.candidates.prior_residual`)."""
    ev = Evaluator(prob, base, applied, fmask, names)
    n0 = len(vec(ev.residual(cand.make(cand.x0))))

    def fun(x):
        try:
            r = vec(ev.residual(cand.make(x)))
        except FAILED:
            r = np.full(n0, 1e3)
        return np.concatenate([r, prior_residual(cand, x, prob.noise_db)])
    return least_squares(fun, cand.x0, bounds=(cand.lower, cand.upper), x_scale="jac", max_nfev=max_nfev,
                         diff_step=diff_steps(cand, cand.x0), method="trf")


def diff_steps(cand: Candidate, x) -> np.ndarray:
    """Relative finite-difference steps (``least_squares`` steps by ``diff_step max(1, |x|)``):
    1e-4 of a log parameter whatever its size (a relative change of 0.01%: a resonance of 0.5%
    damping is resolved, where 1e-3 of log f, 0.6% at 300 Hz, is wider than its peak), 1e-3 of
    the others (offsets in metres, signed factors)."""
    x = np.abs(np.asarray(x, float))
    logs = np.asarray(cand.logs, bool) if len(cand.logs) == len(x) else np.zeros(len(x), bool)
    return np.where(logs, 1e-4 / np.maximum(1.0, x), 1e-3)


def stderr(sol, cand: Candidate, n_pts: int) -> dict:
    """Standard errors of the physical parameters of ``cand`` from the Jacobian of ``sol``."""
    J = sol.jac
    dof = max(n_pts - len(sol.x), 1)
    s2 = 2 * sol.cost / dof
    try:
        cov = np.linalg.pinv(J.T @ J) * s2
    except np.linalg.LinAlgError:
        return {}
    sd = np.sqrt(np.maximum(np.diag(cov), 0))
    vals = cand.untransform(sol.x)
    out = {}
    if cand.names == ("offset_m",):
        return {"offset_m": [float(v) for v in sd]}
    for k, name in enumerate(cand.names):
        v = vals[name]
        out[name] = float(abs(v) * sd[k]) if cand.logs[k] else float(sd[k])   # d(exp x) = exp(x) dx
    return out


def finding_parameters(prob: Problem, eff: fx.Effect) -> dict:
    """A finding's parameters: the effect's, and for an offset ``unobserved_axes``, the axes of the
    components :func:`~ssstack.diagnosis.selection.tidy` set to zero because the data cannot
    see them (reported 0, not measured 0)."""
    out = dict(eff.parameters())
    if isinstance(eff, (fx.CmOffset, fx.SensorOffset)):
        out["unobserved_axes"] = [a for a in prob.counter.unseen.get(eff, ()) if eff.offset_m["xyz".index(a)] == 0.0]
    return out


# -- screening -------------------------------------------------------------------------------

def _screen_mask(prob: Problem, cand: Candidate, fmask):
    """The screening frequencies of ``cand``: its feature's band, all of it if few are screened."""
    if not cand.banded:
        return fmask
    band = (prob.f >= cand.band[0]) & (prob.f <= cand.band[1])
    m = fmask & band
    return band if m.sum() < 8 else m


def _base_cost(prob, stack, applied, m, cache: dict) -> float:
    """The misfit of the current model at the mask ``m`` (a zero floor changes nothing)."""
    key = m.tobytes()
    if key not in cache:
        cache[key] = sum_sq(Evaluator(prob, stack, applied, m).residual(fx.NoiseFloor(0.0), "train"))
    return cache[key]


def _probe_cost(prob, stack, applied, cand: Candidate, m):
    """Physics candidates: the best of their probes (each costs a solve). ``None`` if all fail."""
    ev = Evaluator(prob, stack, applied, m)
    costs = []
    for x in cand.probes:
        try:
            costs.append((sum_sq(ev.residual(cand.make(x))), x))
        except FAILED:
            pass
    if not costs:
        return None
    return min(costs, key=lambda t: t[0])


def _short_fit_cost(prob, stack, applied, cand: Candidate, m):
    """Measurement effects (no solves): the best short fit from each probe."""
    best_fit = None
    for x in (cand.probes or (cand.x0,)):
        sol = fit(prob, stack, applied, replace(cand, x0=np.clip(x, cand.lower, cand.upper)), m, max_nfev=20)
        if best_fit is None or sol.cost < best_fit.cost:
            best_fit = sol
    return float(2 * best_fit.cost), best_fit.x


def _screen_one(prob, stack, applied, cand: Candidate, fmask, cache):
    """The misfit ``cand`` removes on its screening frequencies (sums over the same density of
    points: comparable between bands), or ``None`` when it fails."""
    m = _screen_mask(prob, cand, fmask)
    try:
        base = _base_cost(prob, stack, applied, m, cache)
        if cand.physics and cand.probes:
            got = _probe_cost(prob, stack, applied, cand, m)
        else:
            got = _short_fit_cost(prob, stack, applied, cand, m)
    except FAILED:
        return None
    if got is None:
        return None
    return Scored(got[0] - base, cand, got[1])


def _rescore(prob, stack, applied, scored, fmask, cache):
    """Band-screened candidates judged again on every screening frequency (their effect
    reaches beyond their band: a support resonance shapes all higher frequencies)."""
    base = _base_cost(prob, stack, applied, fmask, cache)
    ev_full = Evaluator(prob, stack, applied, fmask)
    banded = sorted((s for s in scored if s.cand.banded), key=lambda s: s.cost)
    keep = {id(s) for s in banded[:2 * KEEP]}      # only the best banded ones are solved on every frequency
    out = []
    for s in scored:
        if s.cand.banded and id(s) not in keep:
            continue
        if s.cand.banded:
            try:
                s = s._replace(cost=sum_sq(ev_full.residual(s.cand.make(s.x))) - base)
            except FAILED:
                continue
        out.append(s)
    return out


def _screen_modes(prob, stack, applied, modes, fmask, cache, keep: int = 6):
    """Internal modes at every candidate point of their body and every probe, by rank-one
    changes of the current model factorized on each mode's band (:mod:`.modescreen`); the best
    ``keep`` fitted at their best points on those responses, moved to the best, and judged by
    a full solve."""
    floors = floor_levels(applied, prob.data.names)
    got, probes = [], {}
    for c in modes:
        m = _screen_mask(prob, c, fmask)
        key = m.tobytes()
        try:
            if key not in probes:
                probes[key] = ModeProbe(Linearization(prob, stack, applied, m), floors)
            pts = probed(probes[key], c)
        except FAILED:
            continue
        got.append((pts[0][0] - _base_cost(prob, stack, applied, m, cache), c, pts, m))
    out = []
    for _, c, pts, m in sorted(got, key=lambda t: t[0])[:keep]:
        try:
            _, at, x = place(probes[m.tobytes()], c, pts)
            full = sum_sq(Evaluator(prob, stack, applied, m).residual(at.make(x))) - _base_cost(prob, stack, applied,
                                                                                              m, cache)
        except FAILED:
            continue
        out.append(Scored(full, at, x))
    return out


def _screened(prob, stack, applied, cands, fmask, cache, lin=None) -> list:
    """:func:`_screen_one` of each of ``cands`` (first-order for :data:`LINEAR_CAUSES` when
    ``lin`` is given, see :func:`_first_order`), side by side (:func:`ssstack.diagnosis.parallel.pmap`):
    the :class:`Scored` or ``None`` of each, in order."""
    floors = floor_levels(applied, prob.data.names)

    def one(c):
        if lin is not None and c.cause in LINEAR_CAUSES:
            s = _first_order(prob, stack, applied, lin, c, fmask, cache, floors)
        else:
            s = _screen_one(prob, stack, applied, c, fmask, cache)
        return None if s is None else (s.cost, s.x)
    got = pmap(one, cands, prob.counter)
    return [None if g is None else Scored(g[0], c, g[1]) for c, g in zip(cands, got)]


def _placed(prob, stack, applied, scored, fmask, cache, n: int = 6):
    """The best ``n`` screened candidates with alternatives elsewhere (an internal mode at
    points its band cannot tell apart: mirror images, one line of action) moved to the point
    where their screened value fits best on every screening frequency (a mirror image differs
    in the sign of TFs that are small in the band)."""
    withalt = sorted((s for s in scored if s.cand.alternatives), key=lambda s: s.cost)[:n]
    moved = {}
    for s in withalt:
        m = _screen_mask(prob, s.cand, fmask)
        c = where_best(prob, stack, applied, s.cand, s.x, fmask)
        if c is not s.cand:
            try:
                base = _base_cost(prob, stack, applied, m, cache)
                moved[id(s)] = Scored(sum_sq(Evaluator(prob, stack, applied, m).residual(c.make(s.x))) - base,
                                      c, s.x)
            except FAILED:
                continue
    return [moved.get(id(s), s) for s in scored]


def _unique(scored):
    """The best-scored candidate of each key, best first."""
    seen, uniq = set(), []
    for s in sorted(scored, key=lambda s: s.cost):
        if s.cand.key not in seen:
            seen.add(s.cand.key)
            uniq.append(s)
    return uniq


LINEAR_CAUSES = ("spring_nonuniformity", "cm_offset", "sensor_offset")
"""Physics causes that keep the stack's DOFs: screened by first-order sensitivities."""
KEEP = 4
"""How many of the sensitivity-screened candidates are solved in full (the best ones)."""
FACTOR_PROBES = tuple(k for k in log_probes(*FACTOR_RANGE, 11) if abs(np.log(k)) > 1e-9)
"""One pad's factors tried (exactly, from the current model's factorization): log-spread over the range."""


def _first_order(prob, stack, applied, lin, c, fmask, cache, floors):
    """The :class:`Scored` of a candidate of :data:`LINEAR_CAUSES` by its first-order (or, for
    one pad's factor, exact low-rank) misfit from ``lin``; ``None`` if it fails."""
    base = _base_cost(prob, stack, applied, fmask, cache)
    try:
        if c.cause == "spring_nonuniformity":
            cost, x = screen_factor(lin, c, floors, FACTOR_PROBES)
        else:
            cost, x = screen_linear(lin, c, floors)
    except FAILED:
        return None
    return Scored(cost - base, c, x)


def fine_factors(prob: Problem, k: float, probes=FACTOR_PROBES, most: int = 128) -> tuple:
    """Factors about the probe ``k`` out to its neighbours among ``probes`` (and 1), log-spaced at
    the data's frequency resolution (the median log step of its frequencies; at most ``most``):
    one pad's factor moves a mode by half its log, so no valley the data can resolve falls
    between two of them (a 40m-cars pad at 2.36 had stopped in a side valley at 2.04, from the
    probe 1.90: its valley, 3% wide, lay between the probes 1.90 and 2.63)."""
    grid = np.sort(np.append(np.asarray(probes, float), 1.0))
    i = int(np.argmin(np.abs(np.log(grid / k))))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    step = float(np.median(np.diff(np.log(prob.f)))) if len(prob.f) > 1 else np.log(hi / lo)
    n = int(min(most, max(3, np.ceil(np.log(hi / lo) / max(step, 1e-12)) + 1)))
    return tuple(float(v) for v in np.geomspace(lo, hi, n) if abs(np.log(v)) > 1e-9)


def _screen_linear(prob, stack, applied, got, fmask, cache, lin=None):
    """The sensitivity-screened candidates ``got`` (:func:`_first_order`'s): the best :data:`KEEP`
    of them by their first-order misfit, each then judged by a full solve at its screened value
    (a pad's factor first scanned exactly about its best probe, :func:`fine_factors`)."""
    base = _base_cost(prob, stack, applied, fmask, cache)
    ev = Evaluator(prob, stack, applied, fmask)
    floors = floor_levels(applied, prob.data.names)
    out = []
    for s in sorted(got, key=lambda s: s.cost)[:KEEP]:
        try:
            if s.cand.cause == "spring_nonuniformity":      # exact at its screened factor (Woodbury)
                if lin is not None:
                    _, x = screen_factor(lin, s.cand, floors, fine_factors(prob, float(np.exp(s.x[0]))))
                    s = s._replace(x=x)
                out.append(s._replace(cost=sum_sq(ev.residual(s.cand.make(s.x))) - base))
                continue
            # an offset's effect is not linear over the body's size (its inertia moves with it): a
            # short fit by full solves from the screened value
            sol = fit(prob, stack, applied, replace(s.cand, x0=np.clip(s.x, s.cand.lower, s.cand.upper)), fmask,
                      max_nfev=4)
            out.append(Scored(2 * float(sol.cost) - base, s.cand, sol.x))
        except FAILED:
            continue
    return out


def screen(prob: Problem, stack: Stack, applied: Sequence[fx.Effect], cands, fmask,
           verbose: bool = False) -> list:
    """Screen ``cands`` on the subset ``fmask`` of frequencies (a short fit or the best probe
    each; for :data:`LINEAR_CAUSES` first-order sensitivities from one factorization, the best
    kept and solved): the :class:`Scored` candidates, the misfit they remove, best first, one per key."""
    cache: dict = {}
    linear = [c for c in cands if c.cause in LINEAR_CAUSES]
    modes = [c for c in cands if c.cause == "internal_resonance"]
    rest = [c for c in cands if c.cause not in LINEAR_CAUSES and c.cause != "internal_resonance"]
    lin = Linearization(prob, stack, applied, fmask) if linear else None
    _base_cost(prob, stack, applied, fmask, cache)           # (once, before the candidates run side by side)
    got = _screened(prob, stack, applied, rest + linear, fmask, cache, lin)
    a = len(rest)
    scored = [s for s in got[:a] if s is not None]
    scored += _screen_modes(prob, stack, applied, modes, fmask, cache)
    if linear:
        scored += _screen_linear(prob, stack, applied, [s for s in got[a:] if s is not None], fmask, cache, lin)
    if not scored:
        return []
    scored = _placed(prob, stack, applied, scored, fmask, cache)
    scored = _unique(_rescore(prob, stack, applied, scored, fmask, cache))
    if verbose:
        for s in scored[:8]:
            print(f"    screen {s.cost:12.4g} {s.cand.cause} {s.cand.label} {cand_str(s.cand, s.x)}")
    return scored


def at_edge(c: Candidate, x, rel: float = 1e-3) -> np.ndarray:
    """Which parameters of ``x`` lie at an edge of ``c``'s range (within ``rel`` of its width)."""
    w = c.upper - c.lower
    return (x - c.lower <= rel * w) | (c.upper - x <= rel * w)


def widened(c: Candidate, x) -> Candidate | None:
    """``c`` with the range of every parameter that ``x`` puts at an edge doubled outwards (up to
    its hard limit); ``None`` if no edge can move (nothing at an edge, or only hard limits)."""
    edge = at_edge(c, x)
    if not np.any(edge):
        return None
    hl = np.full(len(x), -np.inf) if c.hard_lower is None else c.hard_lower
    hu = np.full(len(x), np.inf) if c.hard_upper is None else c.hard_upper
    w = c.upper - c.lower
    lo = np.where(edge & (x - c.lower <= 1e-3 * w), np.maximum(c.lower - w, hl), c.lower)
    hi = np.where(edge & (c.upper - x <= 1e-3 * w), np.minimum(c.upper + w, hu), c.upper)
    if np.array_equal(lo, c.lower) and np.array_equal(hi, c.upper):
        return None
    return replace(c, lower=lo, upper=hi, x0=np.clip(x, lo, hi))


def where_best(prob: Problem, stack: Stack, applied, c: Candidate, x, m) -> Candidate:
    """Of ``c`` and its alternatives (the same cause at other points), the one with the least
    misfit at ``x`` on the frequencies ``m``."""
    ev = Evaluator(prob, stack, applied, m)
    best, cost = c, None
    for alt in (c,) + tuple(c.alternatives):
        try:
            k = sum_sq(ev.residual(alt.make(x)))
        except FAILED:
            continue
        if cost is None or k < cost:
            best, cost = alt, k
    return best


def fit_candidate(prob: Problem, stack: Stack, applied: Sequence[fx.Effect], s: Scored, fit_mask):
    """The full fit of a screened candidate: a mode first where it dominates (its band), a
    support resonance then everywhere (it shapes all higher frequencies). A value fitted at an
    edge of its range is fitted again on a range widened there (never reported clipped).

    Returns
    -------
    (Scored, solution)
        The candidate as finally fitted (its ranges perhaps widened) and the least-squares solution.
    """
    c = s.cand
    m = fit_mask
    if c.cause in ("internal_resonance", "support_resonance"):
        m = (prob.f >= c.band[0]) & (prob.f <= c.band[1])
    if c.alternatives:          # on every fit frequency: the band may not tell them apart
        c = where_best(prob, stack, applied, c, s.x, fit_mask)
    c2 = replace(c, x0=np.clip(s.x, c.lower, c.upper))
    sol = fit(prob, stack, applied, c2, m, max_nfev=15)
    if c.cause == "support_resonance":
        m = fit_mask
        sol = fit(prob, stack, applied, replace(c2, x0=np.clip(sol.x, c.lower, c.upper)), m, max_nfev=15)
    c2, sol = _widening(prob, stack, applied, c2, sol, m)
    if c.cause == "internal_resonance" and not c.band[0] <= np.exp(sol.x[0]) <= c.band[1]:
        # the mode left its feature's band: that band held only its effect from afar (a heavy
        # mode moves a rigid-body resonance far from its own frequency), so it is searched at
        # every point on that side of the band on every fit frequency, and fitted there
        # (a search that finds a mode the body cannot hold: the fit from the band's value)
        for c3 in (_searched(prob, stack, applied, s.cand, c2, np.exp(sol.x[0]), fit_mask),
                   replace(c2, x0=sol.x)):
            try:
                sol3 = fit(prob, stack, applied, c3, fit_mask, max_nfev=15)
            except FAILED:
                continue
            c2, sol = _widening(prob, stack, applied, c3, sol3, fit_mask)
            break
    return Scored(s.cost, c2, sol.x), sol


def _searched(prob, stack, applied, screened: Candidate, c: Candidate, f_fit: float, fit_mask):
    """The mode ``screened`` (and its other points) as :func:`~ssstack.diagnosis.modescreen.searched`
    finds it on the side of its band where the fit ``c`` went (to ``f_fit``), up to twice as far
    (the band's fit moves towards the mode, and may stop short of it), started there, with ``c``'s range widened to hold it; ``c`` if the search fails."""
    side = (screened.band[1], 2 * f_fit) if f_fit > screened.band[1] else (f_fit / 2, screened.band[0])
    try:
        probe = ModeProbe(Linearization(prob, stack, applied, fit_mask), floor_levels(applied, prob.data.names))
        _, i, x = searched(probe, screened.options, side, stack.body(screened.make(screened.x0).body).mass)
    except FAILED:
        return replace(c, x0=np.clip(c.x0, c.lower, c.upper))
    at = screened.options[i]
    return replace(at, x0=x, lower=np.minimum(c.lower, x), upper=np.maximum(c.upper, x))


def _widening(prob, stack, applied, c: Candidate, sol, m, times: int = 4):
    """``(candidate, solution)``: ``c`` fitted again on ``m`` on ranges widened where ``sol``
    reached an edge (:func:`widened`), up to ``times`` times."""
    for _ in range(times):
        wider = widened(c, sol.x)
        if wider is None:
            break
        c = wider
        sol = fit(prob, stack, applied, c, m, max_nfev=15)
    return c, sol


# -- joint refit -----------------------------------------------------------------------------

class _Joint:
    """The effects of the joint refit at the stacked parameters ``x``, and their residual."""

    def __init__(self, prob, stack, applied, free, fmask):
        self.prob, self.stack, self.applied, self.free, self.fmask = prob, stack, applied, free, fmask
        self.slices, k = [], 0
        for _, fitted in free:
            self.slices.append(slice(k, k + len(fitted.x)))
            k += len(fitted.x)
        self.floors = Evaluator(prob, stack, applied).base_floors
        self.n0 = len(self.residual(self.x0()))

    def x0(self):
        return np.concatenate([np.clip(f.x, f.cand.lower, f.cand.upper) for _, f in self.free])

    def effects_at(self, x):
        out = list(self.applied)
        for (i, f), s_ in zip(self.free, self.slices):
            out[i] = f.cand.make(x[s_])
        return out

    def residual(self, x):
        st = stack_for(self.stack, self.effects_at(x))
        cols = updated_columns(self.prob, self.stack, [], st, self.fmask)   # (from the stack's factorization)
        pred = predict_on(self.prob, st, cols, self.fmask)._replace(floors=self.floors)
        prior = [prior_residual(f.cand, x[s_], self.prob.noise_db) for (_, f), s_ in zip(self.free, self.slices)]
        return np.concatenate([vec(residuals(self.prob, pred, "train", self.fmask))] + prior)

    def __call__(self, x):
        try:
            return self.residual(x)
        except FAILED:
            return np.full(self.n0, 1e3)


def joint_refit(prob: Problem, stack: Stack, applied: list, findings: list, fits: Mapping, fmask, n_train: int,
                verbose: bool = False, least: int = 2):
    """Refit the parameters of every finding together (a few least-squares iterations from
    the sequential values) when there are at least ``least`` to refit; their standard errors
    then come from the joint Jacobian.

    ``fits`` maps each fitted effect to its :class:`Fitted`; the refitted effects are added to it.
    Returns the new ``(applied, findings)``.
    """
    # a noise floor keeps its own fit: its level was fitted before the floor down-weighted the
    # points it dominates, and refitting it on those weights would let it drift
    free = [(i, fits[e]) for i, e in enumerate(applied) if e in fits and not isinstance(e, fx.NoiseFloor)]
    if len(free) < least:
        return applied, findings
    joint = _Joint(prob, stack, applied, free, fmask)
    x0 = joint.x0()
    lo = np.concatenate([f.cand.lower for _, f in free])
    hi = np.concatenate([f.cand.upper for _, f in free])
    steps = np.concatenate([diff_steps(f.cand, f.x) for _, f in free])
    sol = least_squares(joint, x0, bounds=(lo, hi), x_scale="jac", max_nfev=10, diff_step=steps, method="trf")
    for _ in range(3):        # a value at an edge of its range: refitted on the range widened there
        wider = [widened(f.cand, sol.x[s_]) for (_, f), s_ in zip(free, joint.slices)]
        if all(w is None for w in wider):
            break
        free = [(i, f if w is None else Fitted(w, sol.x[s_])) for (i, f), w, s_ in zip(free, wider, joint.slices)]
        joint.free = free
        lo = np.concatenate([f.cand.lower for _, f in free])
        hi = np.concatenate([f.cand.upper for _, f in free])
        sol = least_squares(joint, np.clip(sol.x, lo, hi), bounds=(lo, hi), x_scale="jac", max_nfev=10,
                            diff_step=steps, method="trf")
    if sol.cost >= 0.5 * float(np.sum(joint(x0) ** 2)):
        return applied, findings
    new = joint.effects_at(sol.x)
    out_f = list(findings)
    for (i, f), s_ in zip(free, joint.slices):
        sub = FitResult(sol.x[s_], sol.jac[:, s_], sol.cost)
        out_f[i] = replace(out_f[i], effect=new[i], parameters=finding_parameters(prob, new[i]),
                           uncertainties=stderr(sub, f.cand, n_train))
        fits[new[i]] = Fitted(f.cand, sol.x[s_])
    if verbose:
        print("  joint refit:", [e.parameters() for e in new])
    return new, out_f
