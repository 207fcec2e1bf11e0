"""Candidates: causes from the catalogue (:mod:`ssstack.model.extensions`) that could make the
features of a residual, each with its parameters (transformed: logs for positive quantities),
bounds, starting point and the probes tried when screening."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..model import extensions as fx
from ..model.stack import GroundMotion, Stack
from .compare import weighted_mean
from .features import Features
from .geometry import body_size, candidate_points
from .problem import Prediction, Problem, residuals


@dataclass(frozen=True, eq=False)
class Candidate:
    """A cause to try: ``make(x) -> effect`` over parameters ``x`` (transformed), from ``x0``."""

    cause: str
    make: Callable[[np.ndarray], fx.Effect]
    x0: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    names: tuple                       # parameter names (after untransforming)
    untransform: Callable[[np.ndarray], dict]   # x -> dict of physical parameter values
    band: tuple = (0.0, np.inf)
    tfs: tuple = ()
    physics: bool = True
    label: str = ""
    logs: tuple = ()                   # which parameters are fitted as logs (relative errors)
    probes: tuple = ()                 # starting points tried when screening (default: x0)
    hard_lower: np.ndarray | None = None   # how far the range may be widened (default: without limit)
    hard_upper: np.ndarray | None = None
    alternatives: tuple = ()           # the same cause elsewhere (an internal mode at other points of its body)
    prior: np.ndarray | None = None    # standard deviations of a zero-mean prior per parameter (inf: none)
    elsewhere: tuple = ()              # the same cause at points screening ruled out (searched again if the fit moves far)

    @property
    def key(self) -> tuple:
        """``(cause, label)``: what is tried once per round."""
        return (self.cause, self.label)

    @property
    def options(self) -> tuple:
        """The candidate, its alternatives and the same cause at its other points."""
        return (self,) + tuple(self.alternatives) + tuple(self.elsewhere)

    @property
    def banded(self) -> bool:
        """Whether the candidate belongs to a band of frequencies (screened there first)."""
        return bool(np.isfinite(self.band[1]) or self.band[0] > 0)


OFFSET_RANGE = 0.3
"""Offsets are sought up to this fraction of the body's largest dimension (then widened)."""
FACTOR_RANGE = (0.2, 5.0)
"""Scale factors are sought over this range, probed evenly in log (then widened)."""


def log_probes(lo: float, hi: float, n: int) -> tuple:
    """``n`` probes spread evenly in log over ``[lo, hi]``, ends included."""
    return tuple(float(v) for v in np.geomspace(lo, hi, n))


def _log_param(lo, hi, x0):
    x0 = float(np.clip(x0, lo * 1.0001, hi / 1.0001))
    return np.log(x0), np.log(lo), np.log(hi)


def _internal(stack, body, direction, f0, band, point=None, others=True):
    """An internal mode of ``body`` along ``direction`` near ``f0``, at ``point`` (its CM by
    default); with ``others``, the same mode at the body's other candidate points
    (:func:`ssstack.diagnosis.geometry.candidate_points`) as alternatives."""
    b = stack.body(body)
    at = tuple(float(v) for v in (b.cm if point is None else point))
    x0, l0, u0 = _log_param(f0 * 0.7, f0 * 1.3, f0 * 0.97)
    x1, l1, u1 = _log_param(1e-3, 0.1, 0.01)
    x2, l2, u2 = _log_param(1e-3 * b.mass, 0.45 * b.mass, 0.03 * b.mass)

    def make(x):
        return fx.InternalResonance(body, float(np.exp(x[0])), float(np.exp(x[1])), float(np.exp(x[2])), direction,
                                    at)
    alts = tuple(_internal(stack, body, direction, f0, band, p, others=False)
                 for p in candidate_points(stack, body)[1:]) if others else ()
    # probes (cheap: rank-one changes, :mod:`.modescreen`) over the frequency range, whose peak
    # a heavy mode moves far from its own frequency, and over modal masses in log; the first
    # (every point is tried at it) the middle one
    probes = tuple(np.array([np.log(f0 * a), x1, np.log(mr * b.mass)])
                   for a in (1.0, 0.93, 0.86, 0.79, 0.72, 1.08, 1.17, 1.26) for mr in (0.03, 0.01, 0.08))
    return Candidate("internal_resonance", make, np.array([x0, x1, x2]), np.array([l0, l1, l2]),
                     np.array([u0, u1, u2]), ("frequency_hz", "damping_ratio", "modal_mass_kg"),
                     lambda x: dict(zip(("frequency_hz", "damping_ratio", "modal_mass_kg"), np.exp(x))), band,
                     label=f"{body} {direction} {f0:.4g} Hz", logs=(True, True, True), probes=probes,
                     hard_lower=np.array([-np.inf, np.log(1e-4), np.log(1e-5 * b.mass)]),
                     hard_upper=np.array([np.inf, np.log(0.5), np.log(0.45 * b.mass)]), alternatives=alts)


def _support(exc, f0, band):
    x0, l0, u0 = _log_param(f0 * 0.7, f0 * 1.3, f0)
    x1, l1, u1 = _log_param(2e-3, 0.5, 0.05)

    def make(x):
        return fx.SupportResonance(float(np.exp(x[0])), float(np.exp(x[1])), exc)
    return Candidate("support_resonance", make, np.array([x0, x1]), np.array([l0, l1]), np.array([u0, u1]),
                     ("frequency_hz", "damping_ratio"),
                     lambda x: dict(zip(("frequency_hz", "damping_ratio"), np.exp(x))), band, physics=False,
                     label=exc or "ground", logs=(True, True))


def _scalar(cause, make1, x0, lo, hi, band=(0.0, np.inf), tfs=(), physics=True, label="", log=True, name="factor",
            probes=()):
    if not log:
        pr = tuple(np.array([v]) for v in probes)
        return Candidate(cause, lambda x: make1(float(x[0])), np.array([float(x0)]), np.array([lo]), np.array([hi]),
                         (name,), lambda x: {name: float(x[0])}, band, tfs, physics, label, (False,), pr)
    a, l, u = _log_param(lo, hi, x0)
    pr = tuple(np.array([np.log(v)]) for v in probes)
    return Candidate(cause, lambda x: make1(float(np.exp(x[0]))), np.array([a]), np.array([l]), np.array([u]),
                     (name,), lambda x: {name: float(np.exp(x[0]))}, band, tfs, physics, label, (True,), pr)


OFFSET_LIMIT = {"cm_offset": 1.0, "sensor_offset": 2.0}
"""How far (in body sizes) an offset's range may be widened: a CM lies within its body; a
sensor is mounted on its body (or on a bracket no longer than it)."""


def _offset(cause, make3, size, band=(0.0, np.inf), label=""):
    """An offset of up to :data:`OFFSET_RANGE` of the body's largest dimension ``size`` in each
    axis (widened up to :data:`OFFSET_LIMIT` body sizes), probed at a sixth of that along each
    axis, with a zero-mean prior of one body size: a direction the data cannot see (a yaw lever
    no drive excites) stays at zero instead of running away along it (the minimum-norm
    offset), and costs an offset the data see a bias of (its standard error / body size)^2."""
    scale = OFFSET_RANGE * size
    hard = OFFSET_LIMIT[cause] * size
    probes = tuple(sg * scale / 6 * np.eye(3)[i] for i in range(3) for sg in (1, -1))
    return Candidate(cause, lambda x: make3(tuple(float(v) for v in x)), np.zeros(3), -np.full(3, scale),
                     np.full(3, scale), ("offset_m",), lambda x: {"offset_m": [float(v) for v in x]}, band,
                     label=label, logs=(False, False, False), probes=probes, hard_lower=-np.full(3, hard),
                     hard_upper=np.full(3, hard), prior=np.full(3, size))


def prior_residual(c: Candidate, x, noise_db: float) -> np.ndarray:
    """The residuals of ``c``'s prior at ``x``, in the units of the weighted dB residual
    (``noise_db x / sigma``: a chi-square of ``(x / sigma)^2`` in noise units); empty without one."""
    if c.prior is None:
        return np.zeros(0)
    return noise_db * np.asarray(x, float) / np.asarray(c.prior, float)


def _top_of_data(prob: Problem):
    """A plateau of every TF started where no feature shows one: the data's median magnitude
    over the top tenth of the band (a floor reaching only the top of the band)."""
    from .features import Plateau
    out = []
    for t in prob.data.tfs:
        top = t.freq_hz >= t.freq_hz[int(0.9 * len(t.freq_hz))]
        out.append(Plateau(t.name, float(t.freq_hz[top][0]), float(t.freq_hz[-1]),
                           float(np.median(np.abs(t.values[top]))), 0.0))
    return tuple(out)


def _noise_floor(feats: Features, prob: Problem | None = None):
    """A plateau -> a noise floor on the TFs that show it (without one: on every TF, from the
    top of the data), flat and rising in."""
    plats = feats.plateaus
    if not plats and prob is not None:
        plats = _top_of_data(prob)
    if not plats:
        return []
    tfs = tuple(sorted({x.tf for x in plats}))
    lvl = float(np.median([x.level for x in plats]))
    start = min(x.start_hz for x in plats)
    flat = _scalar("noise_floor", lambda L, tfs=tfs: fx.NoiseFloor(L, tfs), lvl, lvl / 30, lvl * 30,
                   (start, np.inf), tfs, physics=False, name="level", label=",".join(tfs))
    return [flat, _rising_floor(tfs, lvl, start, feats.band_hz)]


def _rising_floor(tfs, lvl, start, band_hz):
    """A floor that rises in: plateau ``level`` (from the plateau's, which the rise lowers),
    ``onset_hz`` (from where the plateau starts, anywhere in the data's band) and ``slope``."""
    names = ("level", "onset_hz", "slope")
    lo_f = band_hz[0] if band_hz[0] > 0 else start / 100           # (a band not given: two decades either side)
    hi_f = band_hz[1] if np.isfinite(band_hz[1]) else start * 100
    x0 = np.array([np.log(lvl), np.log(np.clip(start, lo_f, hi_f)), np.log(2.0)])
    lower = np.array([np.log(lvl / 30), np.log(lo_f / 2), np.log(0.5)])
    upper = np.array([np.log(lvl * 30), np.log(hi_f), np.log(8.0)])
    probes = tuple(np.array([np.log(lvl * g), np.log(np.clip(start * a, lo_f, hi_f)), np.log(sl)])
                   for a in (0.5, 1.0) for sl in (1.0, 3.0) for g in (1.2,))

    def make(x):
        return fx.NoiseFloor(float(np.exp(x[0])), tfs, float(np.exp(x[1])), float(np.exp(x[2])))
    return Candidate("noise_floor", make, x0, lower, upper, names, lambda x: dict(zip(names, np.exp(x))),
                     (start / 4, np.inf), tfs, physics=False, label="rising " + ",".join(tfs), logs=(True,) * 3,
                     probes=probes, hard_lower=np.array([-np.inf, np.log(lo_f / 10), np.log(0.25)]),
                     hard_upper=np.array([np.inf, np.log(hi_f * 2), np.log(16.0)]))


def _resonances(stack: Stack, feats: Features):
    """Peaks and dips -> internal resonances of each body and support resonances, at the two
    frequencies shown most widely (by how many TFs show a feature within 3%, then size)."""
    pk = feats.peaks
    grounds = [e.name for e in stack.excitations if isinstance(e, GroundMotion)]

    def support_of(x):
        return len({y.tf for y in pk if abs(np.log(y.f_hz / x.f_hz)) < 0.03})
    freqs = []
    for x in sorted(pk, key=lambda x: (-support_of(x), -abs(x.dev_db))):
        if all(abs(np.log(x.f_hz / g)) > 0.05 for g in freqs):
            freqs.append(x.f_hz)
    out = []
    for f0 in freqs[:2]:
        band = (f0 / 1.15, f0 * 1.15)
        shows = {x.tf for x in pk if abs(np.log(x.f_hz / f0)) < 0.05}
        for b in stack.bodies:
            if "~mode" in b.name:
                continue
            for d in ("x", "y", "z"):
                out.append(_internal(stack, b.name, d, f0, band))
        excs = sorted({n.split("/")[1] for n in shows} & set(grounds))
        for e in excs + [""]:
            out.append(_support(e, f0, band))
    return out


def _scales(feats: Features):
    """Resonances shifted or of the wrong height -> stiffness and damping scales."""
    res = feats.resonances
    if res:
        ratio = float(np.median([x.data_hz / x.model_hz for x in res]))
        height = float(np.median([x.height_ratio for x in res]))
    else:
        ratio, height = 1.0, 1.0
    out = []
    lo, hi = FACTOR_RANGE
    for axes in ("xyz", "xy", "z"):
        k0 = float(np.clip(ratio ** 2, lo, hi))
        out.append(_scalar("stiffness_scale", lambda k, a=axes: fx.StiffnessScale(k, (), a), k0, lo, hi, label=axes,
                           probes=(k0,) + log_probes(lo, hi, 6)[1:-1]))
    d0 = float(np.clip(1 / height, lo, hi))
    out.append(_scalar("damping_scale", lambda k: fx.DampingScale(k), d0, lo, hi,
                       probes=(d0,) + log_probes(lo, hi, 6)[1:-1]))
    return out


def _drive_errors(stack: Stack):
    """Drive cross-coupling and base rocking of each translational ground excitation."""
    out = []
    trans = [e.name for e in stack.excitations if isinstance(e, GroundMotion) and e.dof in ("x", "y", "z")]
    for e in trans:
        for into in ("x_g", "y_g", "z_g"):
            if into[:-2] != next(g.dof for g in stack.excitations if g.name == e):
                out.append(_scalar("drive_cross_coupling", lambda k, e=e, i=into: fx.DriveCrossCoupling(e, i, k),
                                   0.0, -0.5, 0.5, physics=False, log=False, label=f"{e}->{into}",
                                   probes=(0.0, 0.03, -0.03, 0.15, -0.15)))
        out.append(_scalar("base_rocking", lambda k, e=e: fx.BaseRocking(e, k), 0.0, -5.0, 5.0,
                           physics=False, log=False, label=e, probes=(0.0, 0.2, -0.2, 1.0, -1.0)))
    return out


def _asymmetries(prob: Problem, stack: Stack):
    """Pad non-uniformity, centre-of-mass offsets, sensor offsets."""
    out = []
    for s in stack.springs:
        if "~mode" in s.name:
            continue
        out.append(_scalar("spring_nonuniformity", lambda k, n=s.name: fx.SpringNonuniformity(n, k),
                           1.0, *FACTOR_RANGE, label=s.name, probes=(0.5, 2.0)))
    for b in stack.bodies:
        if "~mode" in b.name or b.flexible is not None:     # a flexible body's CM is its shape's
            continue
        out.append(_offset("cm_offset", lambda o, n=b.name: fx.CmOffset(n, o), body_size(stack, b.name),
                           label=b.name))
    on_body: dict = {}
    for s in stack.sensors:
        if s.kind == "point" and s.name in prob.sensors:
            size = body_size(stack, s.body)
            out.append(_offset("sensor_offset", lambda o, n=s.name: fx.SensorOffset(n, o), size, label=s.name))
            on_body.setdefault(s.body, []).append(s.name)
    for body, names in on_body.items():     # a mis-mounted block: every point sensor of the body moved together
        if len(names) > 1:
            size = body_size(stack, body)
            out.append(_offset("sensor_offset", lambda o, b=body: fx.SensorOffset("", o, body=b), size,
                               label=f"body {body}"))
    return out


CALIBRATION_RANGE = 1e3
"""A calibration factor is fitted within this factor either side of its closed-form start (a
unit label's power of ten included), then widened if it reaches an edge."""


def _calibrations(prob: Problem, pred: Prediction):
    """A gain error of every TF, of each sensor and of each excitation (one candidate per
    distinct set of TFs), started from its closed form: the weighted mean of the log-magnitude
    residual over those TFs (the least-squares gain of a pure scale)."""
    res = residuals(prob, pred, "train")
    # a gain is seen only on TFs the model resolves: one the model keeps at zero by symmetry
    # (its magnitude at the zero floor) has nothing to scale, and a gain fitted there only
    # lifts the model's rounding error to where data of another cause show the TF
    shown = {n for n in res if np.max(np.abs(pred.values[n])) > 10 * prob.floor[n]}
    res = {n: v for n, v in res.items() if n in shown}
    sets = [("", "", tuple(res))]
    for s in sorted({t.sensor for t in prob.data.tfs}):
        sets.append((s, "", tuple(t.name for t in prob.data.tfs if t.sensor == s and t.name in shown)))
    for e in sorted({t.excitation for t in prob.data.tfs}):
        sets.append(("", e, tuple(t.name for t in prob.data.tfs if t.excitation == e and t.name in shown)))
    out, seen = [], set()
    for sensor, exc, names in sets:
        if not names or frozenset(names) in seen:
            continue
        seen.add(frozenset(names))
        r = np.concatenate([res[n].db for n in names])
        w = np.concatenate([res[n].weight for n in names])
        mean_db = weighted_mean(r, w)
        g0 = 10 ** (mean_db / 20) if np.isfinite(mean_db) else 1.0
        label = f"sensor {sensor}" if sensor else (f"excitation {exc}" if exc else "all")
        out.append(_scalar("calibration", lambda k, s_=sensor, e_=exc: fx.Calibration(k, s_, e_), g0,
                           g0 / CALIBRATION_RANGE, g0 * CALIBRATION_RANGE, tfs=names, physics=False, label=label,
                           probes=(g0,)))
    return out


def candidates(prob: Problem, stack: Stack, feats: Features, tried, pred: Prediction | None = None) -> list:
    """Candidates from the features, and the global ones (calibrations, asymmetries and drive
    errors: always tried, cheap, and features seldom show them alone), except those whose key
    is in ``tried``. Calibrations (from the current prediction ``pred``) come first among the
    measurement causes."""
    cals = _calibrations(prob, pred) if pred is not None else []
    cands = (cals + _noise_floor(feats, prob) + _resonances(stack, feats) + _scales(feats) + _drive_errors(stack)
             + _asymmetries(prob, stack))
    return [c for c in cands if c.key not in tried]


def cand_str(c: Candidate, x) -> str:
    """The candidate's physical parameters at ``x``, for the log."""
    v = c.untransform(x)
    return ", ".join(f"{k}={np.round(v[k], 5) if not isinstance(v[k], list) else [round(a, 5) for a in v[k]]}"
                     for k in v)
