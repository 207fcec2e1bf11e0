r"""Diagnosis: what the model gets wrong, which cause explains it, and what the fix gains.

The loop, as an instrument builder would do it by hand but systematically:

1. **Residual.** Each measured TF against the current model (physics and measurement
   effects), ``r = 20 log10 |H_data / H_model|`` on *training* frequencies; every fourth
   frequency of each TF is *held out* and used only to judge.
2. **Features** of the residual: a high-frequency plateau (the data stops falling), narrow
   peaks and dips (unmodelled resonances), shifted model resonances and peaks of the wrong
   height (damping). Asymmetries and drive errors (cross-axis response) are always tried:
   they seldom show as a feature of their own.
3. **Candidates** from the catalogue (:mod:`ssstack.model.extensions`) that could make each feature,
   started from it (a peak's frequency, a plateau's level, a shift's ratio; the
   asymmetries from zero); cheap screening on the feature's band, then a least-squares fit
   of the best few (``scipy.optimize.least_squares`` on the training residual in dB; log
   parameters for positive quantities).
4. **Choice** by the error on held-out frequencies and the Bayesian information criterion on
   training frequencies. A candidate is accepted only if it lowers the held-out mean-square
   error by ``min_gain`` (default 20%) *and* lowers the BIC; then the loop repeats on the
   extended model, so several effects in one data set are found. Data that the model
   already explains gives no finding.

Each finding carries its fitted parameters with standard errors (from the Jacobian), the
evidence (the TFs it improves and the band of its feature) and its gain (held-out RMS error
before and after, per TF and overall).

Modules, one job each: :mod:`~ssstack.diagnosis.problem` (data, split, predictions, residuals),
:mod:`~ssstack.diagnosis.features`, :mod:`~ssstack.diagnosis.candidates`,
:mod:`~ssstack.diagnosis.fitting` (screening, least squares, the joint refit) and
:mod:`~ssstack.diagnosis.selection` (held-out error, BIC, acceptance, merging, backward
elimination); this module runs them in turn. Files and figures are written by
:func:`ssstack.app.diagnosis_output.write_diagnosis`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from reduction.threads import one_blas_thread

from ..io.measured import MeasuredData
from ..model import extensions as fx
from ..model.stack import Stack
from .candidates import candidates
from .compare import Comparison, compare
from .features import features, noise_db
from .parallel import pmap
from .fitting import FAILED, Fitted, finding_parameters, fit_candidate, joint_refit, screen, stderr
from .problem import Problem, build_problem, residuals, solve_predict
from .problem import floor_levels
from .selection import (Baseline, Judged, Model, error_db, judge, material, merge, model_of, mse, per_tf,
                        prune, tidy, tidy_all)


__all__ = ["Compared", "Diagnosis", "Finding", "diagnose", "diagnose_and_compare",
           "floor_levels", "problem_for"]   # floor_levels: re-exported from its home before the split


# -- result --------------------------------------------------------------------------------

@dataclass(frozen=True)
class Finding:
    """A named cause with fitted parameters, uncertainties, evidence and gain."""

    cause: str
    effect: fx.Effect
    parameters: dict
    uncertainties: dict
    tfs: tuple
    band_hz: tuple
    gain_db: float
    gain_per_tf_db: dict
    error_before_db: float
    error_after_db: float

    def to_json(self) -> dict:
        """The finding as JSON numbers (an open band's upper end as ``None``)."""
        return {"cause": self.cause, "parameters": _jsonable(self.parameters),
                "uncertainties": _jsonable(self.uncertainties), "gain_db": self.gain_db,
                "tfs": list(self.tfs), "band_hz": [float(self.band_hz[0]), _f(self.band_hz[1])],
                "gain_per_tf_db": self.gain_per_tf_db, "error_before_db": self.error_before_db,
                "error_after_db": self.error_after_db}


def _f(x):
    return float(x) if np.isfinite(x) else None


def _jsonable(d):
    out = {}
    for k, v in d.items():
        if isinstance(v, (np.floating, np.integer)):
            v = v.item()
        if isinstance(v, tuple):
            v = list(v)
        out[k] = v
    return out


@dataclass(frozen=True, eq=False)
class Diagnosis:
    """What the diagnosis found: the findings in order, the extended stack, errors before and after
    (held-out RMS dB over all TFs and per TF)."""

    stack: Stack
    extended: Stack
    findings: tuple
    error_before_db: float
    error_after_db: float
    per_tf_before_db: dict
    per_tf_after_db: dict
    noise_db: float
    time_s: float
    solves: int

    def to_json(self, extended_path=None) -> dict:
        """The diagnosis as JSON, naming the extended stack file ``extended_path``."""
        return {"error_before_db": self.error_before_db, "error_after_db": self.error_after_db,
                "findings": [f.to_json() for f in self.findings], "extended_stack": extended_path,
                "per_tf_before_db": self.per_tf_before_db, "per_tf_after_db": self.per_tf_after_db,
                "noise_db": self.noise_db, "time_s": self.time_s}


# -- the steps -----------------------------------------------------------------------------

class Start(NamedTuple):
    """The model as given, judged: the problem (with the noise estimated from the training
    residual), the noise, the held-out errors, the weighted count of training residuals and
    the model's prediction."""

    prob: Problem
    noise: float
    error_db: float
    per_tf_db: dict
    n_train: int
    model: Model


class Masks(NamedTuple):
    """Frequencies (masks on the union) for screening and for the full fits."""

    screen: np.ndarray
    fit: np.ndarray


class Round(NamedTuple):
    """What one round of the loop leaves: the model and the candidate keys not to try again."""

    model: Model
    tried: set


def _start(stack: Stack, data: MeasuredData) -> Start:
    """The problem, and the model as given judged on it."""
    prob = build_problem(stack, data)
    pred = solve_predict(prob, stack)
    held0 = residuals(prob, pred, "held")
    train0 = residuals(prob, pred, "train")
    noise = noise_db(train0)
    prob = replace(prob, noise_db=max(noise, 0.01))
    n_train = 2 * sum(len(v.db) for v in train0.values())
    return Start(prob, noise, error_db(held0), per_tf(held0), n_train, Model([], [], stack, pred))


def problem_for(stack: Stack, data: MeasuredData) -> Problem:
    """The problem a diagnosis of ``data`` against ``stack`` works on: its split of the data into training
    and held-out frequencies and its noise (deterministic: the same as :func:`diagnose`'s own)."""
    return _start(stack, data).prob


def _masks(nf: int, screen_points: int) -> Masks:
    """A log-even subset of ``screen_points`` frequencies for screening; a reduced set of about
    ``1.2 screen_points`` for fits (the choice is judged on every held-out frequency)."""
    def every(n):
        m = np.zeros(nf, bool)
        m[::max(1, nf // n)] = True
        m[-1] = True
        return m
    return Masks(every(screen_points), every(int(1.2 * screen_points)))


RIVAL = 1 / 3
"""A screened candidate is fitted only if it removes at least this fraction of what the best removes."""


def could_be_accepted(prob: Problem, s, screen_mask) -> bool:
    """Whether the misfit a screened candidate removes could make a significant held-out drop:
    the drop on the screening points, scaled to the held-out points (a quarter of all, the
    screening points a fraction of the other three quarters), must reach half the acceptance
    threshold ``25 + 5 p`` in noise units (a margin for the screening's approximations)."""
    frac = float(np.mean(screen_mask))
    expected = -s.cost / prob.noise_db ** 2 / (3 * frac)
    return expected > 0.5 * (25 + 5 * len(s.x))


def _best(prob: Problem, stack: Stack, applied: list, scored, masks: Masks, base: Baseline, min_gain, verbose):
    """Full fits of the best few screened candidates that could be accepted (side by side,
    :func:`ssstack.diagnosis.parallel.pmap`); the accepted one with the lowest held-out error
    (``None`` if none is accepted)."""
    # a candidate removing under a third of what the best removes on screening will not
    # have the lowest held-out error: it is not fitted
    chosen = [s for s in scored[:3] if could_be_accepted(prob, s, masks.screen) and s.cost <= RIVAL * scored[0].cost]
    best = None
    for s, got in zip(chosen, pmap(lambda s: _fit_and_judge(prob, stack, applied, s, masks, base, min_gain, verbose),
                                   chosen, prob.counter)):
        if got is None:
            continue
        k, x0, lower, upper, sol, mh, held, train = got
        c = replace(s.cand.options[k], x0=x0, lower=lower, upper=upper)
        j = Judged(mh, c, sol, c.make(sol.x), held, train)
        if best is None or j.mse_held < best.mse_held:
            best = j
    return best


def _fit_and_judge(prob, stack, applied, s, masks: Masks, base: Baseline, min_gain, verbose):
    """One candidate fitted and judged, as numbers (what crosses between processes): the index of
    the alternative fitted (0: the candidate itself), its start and range, the solution, the held-out
    mean square and the residuals; ``None`` if it fails or is not accepted."""
    s2, sol = fit_candidate(prob, stack, applied, s, masks.fit)
    try:
        if s2.cand.cause in ("cm_offset", "sensor_offset"):     # judged as it would be reported (tidied)
            sol.x = np.asarray(tidy(prob, stack, applied, s2.cand.make(sol.x)).offset_m, float)
        j = judge(prob, stack, applied, s2.cand, sol, base, min_gain, verbose)
    except FAILED:
        return None
    if j is None:
        return None
    k = next(i for i, a in enumerate(s.cand.options) if a.make is s2.cand.make)
    return k, s2.cand.x0, s2.cand.lower, s2.cand.upper, sol, j.mse_held, j.held, j.train


def _merged(prob, stack, model: Model, eff: fx.Effect, verbose) -> Model | None:
    """The model with ``eff`` merged into the first earlier finding of the same cause and target
    (dropped if the merged effect is not material), pruned; ``None`` if there is none."""
    for i, old in enumerate(model.applied):
        m2 = merge(old, eff)
        if m2 is None:
            continue
        applied = model.applied[:i] + model.applied[i + 1:]
        findings = model.findings[:i] + model.findings[i + 1:]
        if material(m2, stack):
            applied.insert(i, m2)
            findings.insert(i, replace(model.findings[i], effect=m2, parameters=finding_parameters(prob, m2)))
        if verbose:
            print(f"  merged {eff.cause} into finding {i}: {m2.parameters()}")
        model_of(prob, stack, applied, findings)      # (the solve the loop has always made here)
        return prune(prob, stack, applied, findings, verbose)
    return None


def _added(prob, stack, model: Model, best: Judged, eff: fx.Effect, fits: dict, n_train, verbose) -> Model:
    """The model with the finding ``eff`` (fitted as ``best``) added, with its gains, pruned."""
    c, sol = best.cand, best.sol
    prev_held = residuals(prob, model.pred, "held")
    per_prev = per_tf(prev_held)
    applied = model.applied + [eff]
    tidied = isinstance(eff, (fx.CmOffset, fx.SensorOffset))        # (its components: what tidy kept)
    fits[eff] = Fitted(c, np.asarray(eff.offset_m, float) if tidied else sol.x)
    new = model_of(prob, stack, applied, model.findings)
    new_held = residuals(prob, new.pred, "held")
    per_new = per_tf(new_held)
    e_prev, e_new = error_db(prev_held), error_db(new_held)
    gains = {n: per_prev[n] - per_new[n] for n in per_new}
    tfs = tuple(n for n, g in sorted(gains.items(), key=lambda kv: -kv[1]) if g > max(0.1, 0.1 * per_prev[n]))
    finding = Finding(c.cause, eff, finding_parameters(prob, eff), stderr(sol, c, n_train), tfs or tuple(gains),
                      c.band, e_prev - e_new, {n: float(g) for n, g in gains.items()}, e_prev, e_new)
    return prune(prob, stack, applied, model.findings + [finding], verbose)


def _round(prob: Problem, stack: Stack, model: Model, tried: set, fits: dict, masks: Masks, noise: float,
           n_train: int, min_gain: float, verbose: bool) -> Round | None:
    """One round: features, candidates, screening, fits, the choice, and the model extended by
    it (merged into an earlier finding, or added); ``None`` when nothing more is found."""
    cands = candidates(prob, model.stack, features(prob, model.pred, noise, model.stack), tried, model.pred)
    if not cands:
        return None
    base = Baseline(mse(residuals(prob, model.pred, "train")), mse(residuals(prob, model.pred, "held")), n_train)
    scored = screen(prob, stack, model.applied, cands, masks.screen, verbose)
    best = _best(prob, stack, model.applied, scored, masks, base, min_gain, verbose)
    if best is None:
        return None
    eff = tidy(prob, stack, model.applied, best.effect)
    new = _merged(prob, stack, model, eff, verbose)
    if new is None:
        new = _added(prob, stack, model, best, eff, fits, n_train, verbose)
    return Round(new, {best.cand.key})


def _refit(prob: Problem, stack: Stack, model: Model, fits: dict, fit_mask, n_train: int, verbose) -> Model:
    """The accepted findings refitted jointly on every fit frequency (a mode was fitted in its
    band, effects found one by one interact) before a new candidate is judged against them: a
    main finding slightly off must not leave a residual that small extra findings explain."""
    applied, findings = joint_refit(prob, stack, model.applied, model.findings, fits, fit_mask, n_train, verbose,
                                    least=1)
    if applied is model.applied:
        return model
    return model_of(prob, stack, *tidy_all(prob, stack, applied, findings, fits))


def _finish(prob: Problem, stack: Stack, model: Model, fits: dict, fit_mask, n_train: int, verbose) -> Model:
    """All parameters refitted together (effects found one by one interact), then pruned again
    (the last finding too) and the findings no longer material dropped."""
    if len(model.applied) < 2:
        return model
    applied, findings = joint_refit(prob, stack, model.applied, model.findings, fits, fit_mask, n_train, verbose)
    applied, findings = tidy_all(prob, stack, applied, findings, fits)
    model_of(prob, stack, applied, findings)          # (the solve the loop has always made here)
    model = prune(prob, stack, applied, findings, verbose, include_last=True)
    findings = [f for f in model.findings if material(f.effect, stack)]
    return model_of(prob, stack, [f.effect for f in findings], findings)


@one_blas_thread
def diagnose(stack: Stack, data: MeasuredData, *, max_findings: int = 6, min_gain: float = 0.02,
             screen_points: int = 250, verbose: bool = False) -> Diagnosis:
    """Find what ``stack`` gets wrong about ``data``, name causes, fit and choose them.

    Parameters
    ----------
    stack : Stack
        The model.
    data : MeasuredData
        The measured TFs (at least four frequencies each).
    max_findings : int
        Rounds of the loop (each adds or merges at most one finding).
    min_gain : float
        Least relative reduction of the held-out mean-square error (dB^2) for a finding; it
        must also be significant against the noise (a held-out chi-square drop above
        ``25 + 5 p`` for ``p`` parameters) and lower the BIC by 10.
    screen_points : int
        Frequencies used when screening candidates (a log-even subset of the union).
    verbose : bool
        Print the screening and the fits.

    Returns
    -------
    Diagnosis
        The findings, the extended stack and the held-out errors before and after.
    """
    t0 = time.perf_counter()
    start = _start(stack, data)
    prob, model = start.prob, start.model
    masks = _masks(len(prob.f), screen_points)
    fits: dict = {}        # effect -> the candidate it was fitted as (for the joint refit)
    tried: set = set()
    for _ in range(max_findings):
        step = _round(prob, stack, model, tried, fits, masks, start.noise, start.n_train, min_gain, verbose)
        if step is None:
            break
        model, tried = step
        model = _refit(prob, stack, model, fits, masks.fit, start.n_train, verbose)
    model = _finish(prob, stack, model, fits, masks.fit, start.n_train, verbose)
    held1 = residuals(prob, model.pred, "held")
    return Diagnosis(stack, model.stack, tuple(model.findings), start.error_db, error_db(held1),
                     start.per_tf_db, per_tf(held1), start.noise, time.perf_counter() - t0, prob.solves)


class Compared(NamedTuple):
    """A diagnosis with the comparisons of the model and of the extended model with the data."""

    diagnosis: Diagnosis
    before: Comparison
    after: Comparison


def diagnose_and_compare(stack: Stack, data: MeasuredData, **kwargs) -> Compared:
    """:func:`diagnose` (``kwargs`` passed on), and the comparisons before and after it.

    Returns
    -------
    Compared
        The diagnosis, ``compare(stack, data)`` and ``compare(diagnosis.extended, data)``.
    """
    d = diagnose(stack, data, **kwargs)
    return Compared(d, compare(stack, data), compare(d.extended, data))
