"""Choosing between candidates: the held-out error, the Bayesian information criterion, the
acceptance of a fitted candidate, merging a finding into an earlier one of the same cause and
target, and backward elimination of findings the later ones made unnecessary."""

from __future__ import annotations

from dataclasses import replace
from typing import NamedTuple, Sequence

import numpy as np

from ..model import extensions as fx
from ..model.errors import SsstackError
from ..model.stack import Stack
from .candidates import Candidate, cand_str
from .compare import weighted_mean
from .geometry import body_size
from .fitting import Evaluator, finding_parameters, sum_sq
from .problem import Prediction, Problem, Residuals, residuals, solve_predict, stack_for


def mse(res: Residuals, phase: bool = True, weights: str = "fit") -> float:
    """Weighted mean square (dB^2; phase in dB-equivalents when ``phase``) over the points of
    ``res``, by :func:`ssstack.diagnosis.compare.weighted_mean`: normalised by the sum of the same weights
    over the same points. ``weights="fit"`` (the choice between candidates, all judged on one
    model's weights) or ``"data"`` (the reported errors: the data's own weights, the same
    whatever the model, as in :func:`ssstack.diagnosis.compare.compare`)."""
    if not res:
        return float("nan")
    x = np.concatenate([v.db * v.db + (v.phase * v.phase if phase else 0.0) for v in res.values()])
    w = np.concatenate([v.weight if weights == "fit" else v.data_weight for v in res.values()])
    return weighted_mean(x, w)


def weight_sum(res: Residuals) -> float:
    """Twice the sum of the fit weights of the points of ``res``: the weighted count of their
    residuals (magnitude and phase), by which the weighted mean square is multiplied to give a
    chi-square in noise units (with uniform weights, twice the number of points, as before)."""
    return 2.0 * float(sum(np.sum(v.weight) for v in res.values()))


def error_db(res: Residuals) -> float:
    """The reported error: RMS dB of the magnitude residual with the data's weights."""
    return float(np.sqrt(mse(res, phase=False, weights="data")))


def per_tf(res: Residuals) -> dict:
    """RMS of the log-magnitude residual (dB) per TF, with the data's weights (:func:`error_db`)."""
    return {k: error_db({k: v}) for k, v in res.items()}


MATERIAL_OFFSET = 0.0025
"""The least offset a lumped model can claim, as a fraction of the body's size
(:func:`ssstack.diagnosis.geometry.body_size`): an offset, or one component of it, below this is
not material (:func:`material`, :func:`tidy`). 1 mm on the 40 m stack's 0.35-0.39 m bodies, 0.4 mm
on the MIT stack's 0.16 m masses, 3.5 mm on a 1.4 m table: a fixed length would claim 0.07% of
the table's size and 0.6% of an MIT mass's."""


def material_offset_m(stack: Stack, eff) -> float:
    """The least material offset (m) of ``eff`` (a CM or sensor offset): :data:`MATERIAL_OFFSET`
    of the size of the body it moves, or that its sensor sits on."""
    body = eff.body or next((s.body for s in stack.sensors if s.name == eff.sensor), None)
    if body is None:
        raise SsstackError(f"sensor_offset: no sensor '{eff.sensor}' in stack '{stack.name}'")
    return MATERIAL_OFFSET * body_size(stack, body)


def material(eff: fx.Effect, stack: Stack) -> bool:
    """Whether an effect is physically material, not only statistically significant: a 3%
    stiffness or damping change, an offset of a quarter of a percent of its body's size
    (:func:`material_offset_m`), 0.5% of cross-coupling are within what a lumped model can claim
    (a real but different effect may otherwise be mimicked by them)."""
    if isinstance(eff, (fx.StiffnessScale, fx.DampingScale, fx.SpringNonuniformity, fx.Calibration)):
        return abs(np.log(eff.factor)) > 0.03
    if isinstance(eff, (fx.CmOffset, fx.SensorOffset)):
        return float(np.linalg.norm(eff.offset_m)) > material_offset_m(stack, eff)
    if isinstance(eff, fx.DriveCrossCoupling):
        return abs(eff.factor) > 0.005
    if isinstance(eff, fx.BaseRocking):
        return abs(eff.factor) > 0.01
    return True


class Baseline(NamedTuple):
    """The current model's fit: mean squares on training and held-out points, and the weighted
    count ``n_train`` of training residuals (for the BIC)."""

    mse_train: float
    mse_held: float
    n_train: int


class Judged(NamedTuple):
    """A fitted candidate judged on held-out points: its held-out mean square ``mse_held``, the
    candidate, the least-squares solution, the effect and its held-out and training residuals."""

    mse_held: float
    cand: Candidate
    sol: object
    effect: fx.Effect
    held: dict
    train: dict


def judge(prob: Problem, stack: Stack, applied: Sequence[fx.Effect], cand: Candidate, sol, base: Baseline,
          min_gain: float, verbose: bool = False):
    """The :class:`Judged` candidate if it is accepted, else ``None``: it must lower the held-out
    mean square by ``min_gain`` (relative), significantly against the noise (a held-out
    chi-square drop above ``25 + 5 p`` for ``p`` parameters), lower the BIC by 10 and be
    :func:`material`. Raises what a failed evaluation raises."""
    eff = cand.make(sol.x)
    ev = Evaluator(prob, stack, applied)
    held = ev.residual(eff, "held")
    train = ev.residual(eff, "train")
    mh, mt = mse(held), mse(train)
    n = base.n_train
    bic_old = n * np.log(max(base.mse_train, 1e-300))
    bic_new = n * np.log(max(mt, 1e-300)) + len(sol.x) * np.log(n)
    gain = 1 - mh / base.mse_held if base.mse_held > 0 else 0.0
    chi2 = (base.mse_held - mh) * weight_sum(held) / prob.noise_db ** 2   # held-out improvement in noise units
    own = own_gain_db(ev, held)
    if verbose:
        print(f"  {cand.cause:22s} {cand.label:24s} held {np.sqrt(base.mse_held):.3f} -> {np.sqrt(mh):.3f} dB, "
              f"chi2 {chi2:.0f}, BIC {bic_new - bic_old:+.1f}, own gain {own:.3f} dB, {cand_str(cand, sol.x)}")
    if not (np.isfinite(mh) and np.isfinite(mt)):     # never judged on a silent NaN
        raise ValueError(f"{cand.cause} {cand.label}: its held-out or training error is not finite")
    if (gain >= min_gain and chi2 > 25 + 5 * len(sol.x) and bic_new < bic_old - 10 and material(eff, stack)
            and own > gain_floor_db(prob, held)):
        return Judged(mh, cand, sol, eff, held, train)
    return None


def own_gain_db(ev: Evaluator, held: Residuals) -> float:
    """The finding's own gain as reported: the drop of the held-out RMS error (dB, the data's
    weights) from the current model to the one extended, whose held-out residuals are ``held``."""
    return error_db(ev.residual(fx.NoiseFloor(0.0), "held")) - error_db(held)


def gain_floor_db(prob: Problem, held: Residuals) -> float:
    """The least reported gain a finding may have: three standard errors of the held-out RMS
    error that the noise alone makes (``noise / sqrt(2 n)`` for ``n`` held-out points)."""
    n = sum(len(v.db) for v in held.values())
    return 3.0 * prob.noise_db / np.sqrt(2.0 * max(n, 1))


def tidy(prob: Problem, stack: Stack, applied: Sequence[fx.Effect], eff: fx.Effect) -> fx.Effect:
    """Offset components the data cannot see are set to zero rather than reported: those whose
    removal raises the training chi-square by less than one (in noise units: the data cannot
    tell them from zero, e.g. a sensor offset along its own axis of symmetry, or along a lever
    no drive excites, where only the noise and the fit's prior set a value). Components below
    :func:`material_offset_m` are set to zero whatever the data: they are not material, and
    their only effect is to break a symmetry of the model by a hair (nanometres of a CM offset
    of a three-fold symmetric stack make the TFs the model keeps at zero by symmetry 1e-9 of
    the largest, the level at which data of another cause show them: fitted there, they had
    been accepted as findings)."""
    if not isinstance(eff, (fx.CmOffset, fx.SensorOffset)):
        return eff
    least = material_offset_m(stack, eff)
    off = [0.0 if abs(v) < least else float(v) for v in eff.offset_m]
    eff = replace(eff, offset_m=tuple(off))
    unseen = list(prob.counter.unseen.get(eff, ()))     # (an offset tidied before keeps what it had)
    ev = Evaluator(prob, stack, applied)
    c0 = sum_sq(ev.residual(eff))
    for i in range(3):
        if off[i] == 0.0:
            continue
        trial = off.copy()
        trial[i] = 0.0
        e2 = replace(eff, offset_m=tuple(trial))
        c1 = sum_sq(ev.residual(e2))
        if c1 - c0 < prob.noise_db ** 2:
            off, c0 = trial, min(c0, c1)
            unseen.append("xyz"[i])
    out = replace(eff, offset_m=tuple(off))
    prob.counter.unseen[out] = tuple(unseen)
    return out


def tidy_all(prob: Problem, stack: Stack, applied: list, findings: list, fits: dict) -> tuple:
    """:func:`tidy` of every offset among ``applied`` (each against the others: a joint refit
    may have moved a component the data cannot see): the new ``(applied, findings)``; ``fits``
    (effect -> :class:`~ssstack.diagnosis.fitting.Fitted`) gets the tidied effects."""
    applied, findings = list(applied), list(findings)
    for i, eff in enumerate(applied):
        new = tidy(prob, stack, applied[:i] + applied[i + 1:], eff)
        if new != eff:
            applied[i] = new
            findings[i] = replace(findings[i], effect=new, parameters=finding_parameters(prob, new))
            if eff in fits:         # (an offset's parameters are its components)
                fits[new] = fits[eff]._replace(x=np.asarray(new.offset_m, float))
    return applied, findings


def merge(old: fx.Effect, new: fx.Effect):
    """One effect equal to ``old`` then ``new`` when both are the same cause on the same target
    (else ``None``)."""
    if type(old) is not type(new):
        return None
    if isinstance(new, (fx.StiffnessScale, fx.DampingScale)) and (old.axes, old.springs) == (new.axes, new.springs):
        return replace(new, factor=old.factor * new.factor)
    if isinstance(new, fx.SpringNonuniformity) and old.spring == new.spring:
        return replace(new, factor=old.factor * new.factor)
    if isinstance(new, fx.CmOffset) and old.body == new.body:
        return replace(new, offset_m=tuple(np.add(old.offset_m, new.offset_m)))
    if isinstance(new, fx.Calibration) and (old.sensor, old.excitation) == (new.sensor, new.excitation):
        return replace(new, factor=old.factor * new.factor)
    if isinstance(new, fx.SensorOffset) and (old.sensor, old.body) == (new.sensor, new.body):
        return replace(new, offset_m=tuple(np.add(old.offset_m, new.offset_m)))
    if isinstance(new, fx.BaseRocking) and (old.excitation, old.rot_axis()) == (new.excitation, new.rot_axis()):
        return replace(new, factor=old.factor + new.factor)
    if isinstance(new, fx.DriveCrossCoupling) and (old.excitation, old.into) == (new.excitation, new.into):
        return replace(new, factor=old.factor + new.factor)
    return None


class Model(NamedTuple):
    """The current model: the effects applied (in order), their findings, the extended stack and
    its prediction."""

    applied: list
    findings: list
    stack: Stack
    pred: Prediction


def model_of(prob: Problem, stack: Stack, applied: list, findings: list) -> Model:
    """The :class:`Model` of ``stack`` extended by ``applied`` (one solve)."""
    cur = stack_for(stack, applied)
    return Model(applied, findings, cur, solve_predict(prob, cur))


def prune(prob: Problem, stack: Stack, applied: list, findings: list, verbose: bool = False,
          include_last: bool = False) -> Model:
    """Backward elimination: drop an earlier finding that the later ones made unnecessary
    (removing it does not raise the held-out error by a significant amount)."""
    changed = True
    while changed and len(applied) > 1:
        changed = False
        held = residuals(prob, solve_predict(prob, stack_for(stack, applied)), "held")
        base, n_held = mse(held), weight_sum(held)
        for i in range(len(applied) - (0 if include_last else 1)):
            rest = applied[:i] + applied[i + 1:]
            m = mse(residuals(prob, solve_predict(prob, stack_for(stack, rest)), "held"))
            if (m - base) * n_held / prob.noise_db ** 2 < 25 + 5 * 3:
                if verbose:
                    print(f"  dropped {applied[i].cause} {applied[i].parameters()}: not needed any more")
                applied = rest
                findings = findings[:i] + findings[i + 1:]
                changed = True
                break
    return model_of(prob, stack, applied, findings)
