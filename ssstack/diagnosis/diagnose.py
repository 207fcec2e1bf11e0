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
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import least_squares

from ..io.measured import MeasuredData
from ..model import extensions as fx
from ..model.errors import SsstackError
from ..model.stack import GroundMotion, Stack
from .compare import residual_db, weighted_mean
from .predict import predict, responses

GROUND6 = ("x_g", "y_g", "z_g", "rx_g", "ry_g", "rz_g")


# -- the problem: data, split, evaluation -----------------------------------------------------

@dataclass(eq=False)
class _Problem:
    stack: Stack
    data: MeasuredData
    f: np.ndarray                      # union of measured frequencies
    sensors: list
    idx: dict = field(default_factory=dict)
    train: dict = field(default_factory=dict)
    held: dict = field(default_factory=dict)
    w: dict = field(default_factory=dict)
    floor: dict = field(default_factory=dict)
    noise_db: float = 0.1
    solves: int = 0

    @classmethod
    def build(cls, stack, data, holdout_every=4):
        for t in data.tfs:      # one held-out point and training points to estimate the noise from
            if len(t.freq_hz) < holdout_every:
                n = len(t.freq_hz)
                raise SsstackError(f"{data.source}: TF '{t.name}' has {n} frequenc{'y' if n == 1 else 'ies'}; "
                                   f"the diagnosis needs at least {holdout_every} per TF (it holds out every "
                                   f"{holdout_every}th to judge by)")
        f = data.all_frequencies()
        p = cls(stack, data, f, sorted({t.sensor for t in data.tfs}))
        for t in data.tfs:
            p.idx[t.name] = np.searchsorted(f, t.freq_hz)
            k = np.arange(len(t.freq_hz))
            p.held[t.name] = (k % holdout_every) == holdout_every // 2
            p.train[t.name] = ~p.held[t.name]
            p.w[t.name] = t.weights()
        # magnitudes below 1e-10 of the largest measured TF of the same excitation are zero
        # (a TF the model keeps zero by symmetry must not give +-300 dB)
        for t in data.tfs:
            big = max(float(np.max(np.abs(u.values))) for u in data.tfs if u.excitation == t.excitation)
            p.floor[t.name] = 1e-10 * big
        return p

    def columns(self, stack, fmask=None):
        """Responses of the sensors to every excitation and ground DOF (one solve)."""
        f = self.f if fmask is None else self.f[fmask]
        self.solves += 1
        return responses(stack, f, self.sensors, GROUND6)

    def predict(self, stack, cols, fmask=None):
        f = self.f if fmask is None else self.f[fmask]
        out = predict(stack, f, self.data.names, columns=cols)
        out["_floors"] = floor_levels(stack.measurement, self.data.names)
        return out

    def residuals(self, pred, which="train", fmask=None, names=None):
        """Per TF: ``(residual dB, fit weights, phase in dB-equivalents, data weights)`` at the
        chosen points (train/held/all). The data weights are the measurement's own (coherence);
        the fit weights also down-weight points near the model's noise floor."""
        out = {}
        pos = None if fmask is None else np.cumsum(fmask) - 1
        for t in self.data.tfs:
            if names is not None and t.name not in names:
                continue
            sel = {"train": self.train, "held": self.held}.get(which)
            m = np.ones(len(t.freq_hz), bool) if sel is None else sel[t.name].copy()
            ii = self.idx[t.name]
            if fmask is not None:
                m &= fmask[ii]
                H = pred[t.name][pos[ii[m]]]
            else:
                H = pred[t.name][ii[m]]
            fl = self.floor[t.name]
            w = wd = self.w[t.name][m]
            L = pred.get("_floors", {}).get(t.name, 0.0)
            if L > 0:   # incoherent pickup of level L: a random relative error L/|H| (rms L/(sqrt2 |H|))
                s0 = self.noise_db ** 2
                w = w * s0 / (s0 + 0.5 * (20 / np.log(10) * L / np.maximum(np.abs(H), 1e-300)) ** 2)
            D = t.values[m]
            rdb = residual_db(np.abs(H) + fl, np.abs(D) + fl)
            # phase in dB-equivalents (20/ln 10 per radian: the imaginary part of the complex log
            # residual on the same scale), where both magnitudes are resolved
            with np.errstate(invalid="ignore", divide="ignore"):
                ph = np.angle(D / np.where(H == 0, 1e-300, H))
            ph = np.where((np.abs(H) > 10 * fl) & (np.abs(D) > 10 * fl), ph * 20 / np.log(10), 0.0)
            out[t.name] = (rdb, w, ph, wd)
        return out


def floor_levels(effects, names) -> dict:
    """The noise-floor level of each TF in ``names`` under the measurement effects ``effects``:
    the largest level of the :class:`~ssstack.model.extensions.NoiseFloor` effects that cover it.

    One function for the three uses (the points' weights when predicting, the candidate
    evaluator's fixed weights, and the points left out of peak detection): they all mean the
    floor that the predicted measurement shows. ``NoiseFloor.measure`` applied in turn gives
    ``max(|H|, L1, L2, ...)``, so several floors on one TF combine as their maximum (an
    incoherent sum of powers, ``hypot``, is not what the prediction uses).
    """
    floors = {}
    for e in effects:
        if isinstance(e, fx.NoiseFloor):
            for n in names:
                if not e.tfs or n in e.tfs:
                    floors[n] = max(floors.get(n, 0.0), float(e.level))
    return floors


def _stack_for(base: Stack, effects) -> Stack:
    s = base
    for e in effects:
        s = fx.extend(s, e)
    return s


def _mse(res, phase=True, weights="fit") -> float:
    """Weighted mean square (dB^2; phase in dB-equivalents when ``phase``) over the points of
    ``res``, by :func:`ssstack.diagnosis.compare.weighted_mean`: normalised by the sum of the same weights
    over the same points. ``weights="fit"`` (the choice between candidates, all judged on one
    model's weights) or ``"data"`` (the reported errors: the data's own weights, the same
    whatever the model, as in :func:`ssstack.diagnosis.compare.compare`)."""
    if not res:
        return float("nan")
    k = 1 if weights == "fit" else 3
    x = np.concatenate([v[0] * v[0] + (v[2] * v[2] if phase else 0.0) for v in res.values()])
    return weighted_mean(x, np.concatenate([v[k] for v in res.values()]))


def _weight_sum(res) -> float:
    """Twice the sum of the fit weights of the points of ``res``: the weighted count of their
    residuals (magnitude and phase), by which the weighted mean square is multiplied to give a
    chi-square in noise units (with uniform weights, twice the number of points, as before)."""
    return 2.0 * float(sum(np.sum(v[1]) for v in res.values()))


def _error_db(res) -> float:
    """The reported error: RMS dB of the magnitude residual with the data's weights."""
    return float(np.sqrt(_mse(res, phase=False, weights="data")))


def _vec(res) -> np.ndarray:
    if not res:
        return np.zeros(0)
    return np.concatenate([np.concatenate([np.sqrt(w) * r, np.sqrt(w) * p]) for r, w, p, _ in res.values()])


# -- candidates ----------------------------------------------------------------------------

@dataclass
class Candidate:
    """A cause to try: ``make(x) -> effect`` over parameters ``x`` (transformed), from ``x0``."""

    cause: str
    make: object
    x0: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    names: tuple                       # parameter names (after untransforming)
    untransform: object                # x -> dict of physical parameter values
    band: tuple = (0.0, np.inf)
    tfs: tuple = ()
    physics: bool = True
    label: str = ""
    logs: tuple = ()                   # which parameters are fitted as logs (relative errors)
    probes: tuple = ()                 # starting points tried when screening (default: x0)


def _log_param(lo, hi, x0):
    x0 = float(np.clip(x0, lo * 1.0001, hi / 1.0001))
    return np.log(x0), np.log(lo), np.log(hi)


def _internal(stack, body, direction, f0, band):
    b = stack.body(body)
    x0, l0, u0 = _log_param(f0 * 0.7, f0 * 1.3, f0 * 0.97)
    x1, l1, u1 = _log_param(1e-3, 0.1, 0.01)
    x2, l2, u2 = _log_param(1e-3 * b.mass, 0.45 * b.mass, 0.03 * b.mass)

    def make(x):
        return fx.InternalResonance(body, float(np.exp(x[0])), float(np.exp(x[1])), float(np.exp(x[2])), direction)
    probes = tuple(np.array([np.log(f0 * a), x1, np.log(mr * b.mass)]) for a in (0.93, 1.0) for mr in (0.01, 0.05))
    return Candidate("internal_resonance", make, np.array([x0, x1, x2]), np.array([l0, l1, l2]),
                     np.array([u0, u1, u2]), ("frequency_hz", "damping_ratio", "modal_mass_kg"),
                     lambda x: dict(zip(("frequency_hz", "damping_ratio", "modal_mass_kg"), np.exp(x))), band,
                     label=f"{body} {direction} {f0:.4g} Hz", logs=(True, True, True), probes=probes)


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
    if log:
        a, l, u = _log_param(lo, hi, x0)
        pr = tuple(np.array([np.log(v)]) for v in probes)
        return Candidate(cause, lambda x: make1(float(np.exp(x[0]))), np.array([a]), np.array([l]), np.array([u]),
                         (name,), lambda x: {name: float(np.exp(x[0]))}, band, tfs, physics, label, (True,), pr)
    return Candidate(cause, lambda x: make1(float(x[0])), np.array([float(x0)]), np.array([lo]), np.array([hi]),
                     (name,), lambda x: {name: float(x[0])}, band, tfs, physics, label, (False,))


def _offset(cause, make3, scale, band=(0.0, np.inf), label=""):
    probes = tuple(sg * 0.01 * np.eye(3)[i] for i in range(3) for sg in (1, -1))
    return Candidate(cause, lambda x: make3(tuple(float(v) for v in x)), np.zeros(3), -np.full(3, scale),
                     np.full(3, scale), ("offset_m",), lambda x: {"offset_m": [float(v) for v in x]}, band,
                     label=label, logs=(False, False, False), probes=probes)


# -- features ------------------------------------------------------------------------------

def _smooth(r, n=5):
    if len(r) < n:
        return r
    k = np.ones(n) / n
    return np.convolve(np.pad(r, (n // 2, n // 2), mode="edge"), k, mode="valid")


def _features(prob: _Problem, pred, noise_db, stack=None):
    """Features of the residual on all non-held-out points, per TF. Points within 10 dB of a
    noise floor already in the model (20 dB) are left out of peak detection: the measurement
    cannot resolve features there."""
    feats = []
    thr = max(3.0, 6 * noise_db)
    floors = floor_levels(stack.measurement if stack is not None else (), prob.data.names)
    for t in prob.data.tfs:
        m = prob.train[t.name]
        f = t.freq_hz[m]
        H = pred[t.name][prob.idx[t.name][m]]
        D = t.values[m]
        r = residual_db(np.abs(H) + prob.floor[t.name], np.abs(D) + prob.floor[t.name])
        rs = _smooth(r, 5)
        # plateau: the data levels off at the top while the model keeps falling
        top = f >= f[int(0.75 * len(f))]
        if np.sum(top) > 5 and np.median(rs[top]) > thr:
            lvl = np.median(np.abs(D[top]))
            start = f[np.argmax(rs > thr)] if np.any(rs > thr) else f[top][0]
            feats.append(("plateau", t.name, float(start), float(f[-1]), float(lvl), float(np.median(rs[top]))))
        # narrow peaks and dips of the residual (local extrema standing out of their surroundings)
        base = _running_median(rs, max(9, len(rs) // 20))
        dev = rs - base
        ok = np.abs(H) > 10 * floors.get(t.name, 0.0)
        for k in range(2, len(rs) - 2):
            if ok[k] and abs(dev[k]) > thr and abs(dev[k]) >= np.max(np.abs(dev[max(0, k - 3):k + 4])):
                feats.append(("peak" if dev[k] > 0 else "dip", t.name, float(f[k]), float(f[k]), float(dev[k]), 0.0))
        # shifted resonances: peaks of |H| in model and data
        pm, pd = _peaks(f, np.abs(H)), _peaks(f, np.abs(D))
        for fm in pm:
            near = [x for x in pd if 0.6 < x / fm < 1.6]
            if near:
                fd = min(near, key=lambda x: abs(np.log(x / fm)))
                hm, hd = np.interp(fm, f, np.abs(H)), np.interp(fd, f, np.abs(D))
                feats.append(("resonance", t.name, fm, fd, float(hd / hm), 0.0))
    return feats


def _running_median(x, n):
    h = n // 2
    xp = np.pad(x, (h, h), mode="edge")
    from numpy.lib.stride_tricks import sliding_window_view
    return np.median(sliding_window_view(xp, 2 * h + 1), axis=1)[:len(x)]


def _peaks(f, mag):
    lm = np.log(np.maximum(mag, 1e-300))
    out = []
    for k in range(2, len(f) - 2):
        if lm[k] == max(lm[k - 2:k + 3]) and lm[k] - min(lm[max(0, k - 10):k + 11]) > np.log(2.0):
            out.append(float(f[k]))
    return out


def _candidates(prob: _Problem, stack: Stack, feats, tried):
    """Candidates from the features (and the global ones, always)."""
    cands = []
    grounds = [e.name for e in stack.excitations if isinstance(e, GroundMotion)]
    trans = [e.name for e in stack.excitations if isinstance(e, GroundMotion) and e.dof in ("x", "y", "z")]
    # plateau -> noise floor on the TFs that show it
    plats = [x for x in feats if x[0] == "plateau"]
    if plats:
        tfs = tuple(sorted({x[1] for x in plats}))
        lvl = float(np.median([x[4] for x in plats]))
        cands.append(_scalar("noise_floor", lambda L, tfs=tfs: fx.NoiseFloor(L, tfs), lvl, lvl / 30, lvl * 30,
                             (min(x[2] for x in plats), np.inf), tfs, physics=False, name="level",
                             label=",".join(tfs)))
    # peaks and dips -> internal resonances and support resonances
    pk = [x for x in feats if x[0] in ("peak", "dip")]
    # rank by how many TFs show a feature within 3% (a real resonance shows in several), then size
    def support_of(x):
        return len({y[1] for y in pk if abs(np.log(y[2] / x[2])) < 0.03})
    freqs = []
    for x in sorted(pk, key=lambda x: (-support_of(x), -abs(x[4]))):
        if all(abs(np.log(x[2] / g)) > 0.05 for g in freqs):
            freqs.append(x[2])
    for f0 in freqs[:2]:
        band = (f0 / 1.15, f0 * 1.15)
        shows = {x[1] for x in pk if abs(np.log(x[2] / f0)) < 0.05}
        for b in stack.bodies:
            if "~mode" in b.name:
                continue
            for d in ("x", "y", "z"):
                cands.append(_internal(stack, b.name, d, f0, band))
        excs = sorted({n.split("/")[1] for n in shows} & set(grounds))
        for e in excs + [""]:
            cands.append(_support(e, f0, band))
    # resonances shifted or of the wrong height -> stiffness and damping scales
    res = [x for x in feats if x[0] == "resonance"]
    if res:
        ratio = float(np.median([x[3] / x[2] for x in res]))
        height = float(np.median([x[4] for x in res]))
    else:
        ratio, height = 1.0, 1.0
    for axes in ("xyz", "xy", "z"):
        cands.append(_scalar("stiffness_scale", lambda k, a=axes: fx.StiffnessScale(k, (), a),
                             np.clip(ratio ** 2, 0.3, 3.0), 0.2, 5.0, label=axes,
                             probes=(np.clip(ratio ** 2, 0.3, 3.0), 0.6, 0.8, 1.25, 1.6)))
    cands.append(_scalar("damping_scale", lambda k: fx.DampingScale(k), np.clip(1 / height, 0.2, 5.0), 0.1, 10.0,
                         probes=(np.clip(1 / height, 0.2, 5.0), 0.5, 0.7, 1.5, 2.5)))
    # asymmetries and drive errors: always tried (cheap; features seldom show them alone)
    for e in trans:
        for into in ("x_g", "y_g", "z_g"):
            if into[:-2] != next(g.dof for g in stack.excitations if g.name == e):
                cands.append(_scalar("drive_cross_coupling", lambda k, e=e, i=into: fx.DriveCrossCoupling(e, i, k),
                                     0.0, -0.5, 0.5, physics=False, log=False, label=f"{e}->{into}",
                                     probes=(0.0, 0.03, -0.03, 0.15, -0.15)))
        cands.append(_scalar("base_rocking", lambda k, e=e: fx.BaseRocking(e, k), 0.0, -5.0, 5.0,
                             physics=False, log=False, label=e, probes=(0.0, 0.2, -0.2, 1.0, -1.0)))
    for s in stack.springs:
        if "~mode" in s.name:
            continue
        cands.append(_scalar("spring_nonuniformity", lambda k, n=s.name: fx.SpringNonuniformity(n, k),
                             1.0, 0.2, 5.0, label=s.name, probes=(0.6, 1.6)))
    for b in stack.bodies:
        if "~mode" in b.name:
            continue
        cands.append(_offset("cm_offset", lambda o, n=b.name: fx.CmOffset(n, o), 0.05, label=b.name))
    for s in stack.sensors:
        if s.kind == "point" and s.name in prob.sensors:
            cands.append(_offset("sensor_offset", lambda o, n=s.name: fx.SensorOffset(n, o), 0.05, label=s.name))
    return [c for c in cands if (c.cause, c.label) not in tried]


# -- fitting -------------------------------------------------------------------------------

class _Evaluator:
    """Residual vectors of the current model extended by one candidate effect."""

    def __init__(self, prob, base_stack, applied, fmask=None, names=None):
        self.prob, self.base, self.applied, self.fmask, self.names = prob, base_stack, applied, fmask, names
        self.cols0 = None
        self.base_floors = floor_levels(applied, prob.data.names)

    def stack_with(self, eff):
        return _stack_for(self.base, list(self.applied) + [eff])

    def residual(self, eff, which="train"):
        st = self.stack_with(eff)
        if fx.is_measurement(eff):
            if self.cols0 is None:
                self.cols0 = self.prob.columns(_stack_for(self.base, self.applied), self.fmask)
            cols = self.cols0
        else:
            cols = self.prob.columns(st, self.fmask)
        pred = self.prob.predict(st, cols, self.fmask)
        # the points' weights come from the model being extended, not from the candidate (a
        # candidate floor must not down-weight the points it is fitted to)
        pred["_floors"] = self.base_floors
        return self.prob.residuals(pred, which, self.fmask, self.names)


def _fit(prob, base, applied, cand: Candidate, fmask=None, names=None, max_nfev=40):
    ev = _Evaluator(prob, base, applied, fmask, names)
    n0 = len(_vec(ev.residual(cand.make(cand.x0))))

    def fun(x):
        try:
            return _vec(ev.residual(cand.make(x)))
        except (SsstackError, ValueError, np.linalg.LinAlgError):
            return np.full(n0, 1e3)
    sol = least_squares(fun, cand.x0, bounds=(cand.lower, cand.upper), x_scale="jac", max_nfev=max_nfev,
                        diff_step=1e-3, method="trf")
    return sol


def _stderr(sol, cand, n_pts):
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


# -- result --------------------------------------------------------------------------------

@dataclass(frozen=True)
class Finding:
    """A named cause with fitted parameters, uncertainties, evidence and gain."""

    cause: str
    effect: object
    parameters: dict
    uncertainties: dict
    tfs: tuple
    band_hz: tuple
    gain_db: float
    gain_per_tf_db: dict
    error_before_db: float
    error_after_db: float

    def to_json(self) -> dict:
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
        return {"error_before_db": self.error_before_db, "error_after_db": self.error_after_db,
                "findings": [f.to_json() for f in self.findings], "extended_stack": extended_path,
                "per_tf_before_db": self.per_tf_before_db, "per_tf_after_db": self.per_tf_after_db,
                "noise_db": self.noise_db, "time_s": self.time_s}


def _per_tf(res):
    """RMS of the log-magnitude residual (dB) per TF, with the data's weights (:func:`_error_db`)."""
    return {k: _error_db({k: v}) for k, v in res.items()}


def _noise_db(res):
    """Point-to-point scatter of the residual (robust), an estimate of the measurement noise."""
    d = np.concatenate([np.diff(v[0]) for v in res.values() if len(v[0]) > 2])
    return float(1.4826 * np.median(np.abs(d - np.median(d))) / np.sqrt(2)) if len(d) else 0.0


def diagnose(stack: Stack, data: MeasuredData, *, max_findings: int = 6, min_gain: float = 0.02,
             screen_points: int = 250, verbose: bool = False) -> Diagnosis:
    """Find what ``stack`` gets wrong about ``data``, name causes, fit and choose them.

    Parameters
    ----------
    max_findings : int
    min_gain : float
        Least relative reduction of the held-out mean-square error (dB^2) for a finding; it
        must also be significant against the noise (a held-out chi-square drop above
        ``25 + 5 p`` for ``p`` parameters) and lower the BIC by 10.
    screen_points : int
        Frequencies used when screening candidates (a log-even subset of the union).
    """
    t0 = time.perf_counter()
    prob = _Problem.build(stack, data)
    applied = []
    cur = stack
    cols = prob.columns(cur)
    pred = prob.predict(cur, cols)
    held0 = prob.residuals(pred, "held")
    train0 = prob.residuals(pred, "train")
    noise = _noise_db(train0)
    prob.noise_db = max(noise, 0.01)
    before = _error_db(held0)
    per_before = _per_tf(held0)
    findings = []
    cand_of = {}
    tried = set()
    n_train = 2 * sum(len(v[0]) for v in train0.values())
    nf = len(prob.f)
    k = max(1, nf // screen_points)
    fmask = np.zeros(nf, bool)
    fmask[::k] = True
    fmask[-1] = True
    fit_mask = np.zeros(nf, bool)           # full fits on at most ~600 frequencies
    fit_mask[::max(1, nf // 600)] = True
    fit_mask[-1] = True
    for _ in range(max_findings):
        feats = _features(prob, pred, noise, cur)
        cands = _candidates(prob, cur, feats, tried)
        if not cands:
            break
        mse_train = _mse(prob.residuals(pred, "train"))
        mse_held = _mse(prob.residuals(pred, "held"))
        # screening on the subset of frequencies: a short fit per candidate
        scored = []
        base_cost = {}
        for c in cands:
            m = fmask
            if np.isfinite(c.band[1]) or c.band[0] > 0:      # screen on the feature's band
                m = fmask & (prob.f >= c.band[0]) & (prob.f <= c.band[1])
                if m.sum() < 8:
                    m = (prob.f >= c.band[0]) & (prob.f <= c.band[1])
            key = m.tobytes()
            try:
                if key not in base_cost:
                    base_cost[key] = float(np.sum(_vec(_Evaluator(prob, stack, applied, m).residual(
                        fx.NoiseFloor(0.0), "train")) ** 2))
                if c.physics and c.probes:
                    ev = _Evaluator(prob, stack, applied, m)
                    costs = []
                    for x in c.probes:
                        try:
                            costs.append((float(np.sum(_vec(ev.residual(c.make(x))) ** 2)), x))
                        except (SsstackError, ValueError, np.linalg.LinAlgError):
                            pass
                    if not costs:
                        continue
                    cost, x = min(costs, key=lambda t: t[0])
                else:       # measurement effects: no solves, so a short fit from each probe
                    best_fit = None
                    for x in (c.probes or (c.x0,)):
                        sol = _fit(prob, stack, applied, replace(c, x0=np.clip(x, c.lower, c.upper)), m, max_nfev=20)
                        if best_fit is None or sol.cost < best_fit.cost:
                            best_fit = sol
                    cost, x = float(2 * best_fit.cost), best_fit.x
            except Exception:
                continue
            # the misfit it removes (sums over the same density of points: comparable between bands)
            scored.append((cost - base_cost[key], c, x))
        if not scored:
            break
        # band-screened candidates are judged again on every screening frequency (their effect
        # reaches beyond their band: a support resonance shapes all higher frequencies)
        full_key = fmask.tobytes()
        if full_key not in base_cost:
            base_cost[full_key] = float(np.sum(_vec(_Evaluator(prob, stack, applied, fmask).residual(
                fx.NoiseFloor(0.0), "train")) ** 2))
        ev_full = _Evaluator(prob, stack, applied, fmask)
        rescored = []
        for cost, c, x in scored:
            if np.isfinite(c.band[1]) or c.band[0] > 0:
                try:
                    cost = float(np.sum(_vec(ev_full.residual(c.make(x))) ** 2)) - base_cost[full_key]
                except (SsstackError, ValueError, np.linalg.LinAlgError):
                    continue
            rescored.append((cost, c, x))
        scored = rescored
        scored.sort(key=lambda s: s[0])
        seen, uniq = set(), []
        for sc in scored:
            if (sc[1].cause, sc[1].label) not in seen:
                seen.add((sc[1].cause, sc[1].label))
                uniq.append(sc)
        scored = uniq
        if verbose:
            for sc in scored[:8]:
                print(f"    screen {sc[0]:12.4g} {sc[1].cause} {sc[1].label} {cand_str(sc[1], sc[2])}")
        # full fits of the best few, judged on held-out frequencies
        best = None
        for cost, c, x in scored[:3]:
            c2 = replace(c, x0=np.clip(x, c.lower, c.upper))
            m = fit_mask
            if c.cause in ("internal_resonance", "support_resonance"):   # a mode: first where it dominates
                m = (prob.f >= c.band[0]) & (prob.f <= c.band[1])
            sol = _fit(prob, stack, applied, c2, m, max_nfev=15)
            if c.cause == "support_resonance":    # then everywhere (it shapes all higher frequencies)
                sol = _fit(prob, stack, applied, replace(c2, x0=np.clip(sol.x, c.lower, c.upper)), fit_mask,
                           max_nfev=15)
            eff = c.make(sol.x)
            try:
                ev = _Evaluator(prob, stack, applied)
                held = ev.residual(eff, "held")
                train = ev.residual(eff, "train")
            except (SsstackError, ValueError):
                continue
            mh, mt = _mse(held), _mse(train)
            bic_old = n_train * np.log(max(mse_train, 1e-300))
            bic_new = n_train * np.log(max(mt, 1e-300)) + len(sol.x) * np.log(n_train)
            gain = 1 - mh / mse_held if mse_held > 0 else 0.0
            chi2 = (mse_held - mh) * _weight_sum(held) / prob.noise_db ** 2   # held-out improvement in noise units
            if verbose:
                print(f"  {c.cause:22s} {c.label:24s} held {np.sqrt(mse_held):.3f} -> {np.sqrt(mh):.3f} dB, "
                      f"chi2 {chi2:.0f}, BIC {bic_new - bic_old:+.1f}, {cand_str(c, sol.x)}")
            if (gain >= min_gain and chi2 > 25 + 5 * len(sol.x) and bic_new < bic_old - 10
                    and _material(eff) and (best is None or mh < best[0])):
                best = (mh, c, sol, eff, held, train)
        if best is None:
            break
        mh, c, sol, eff, held, train = best
        eff = _tidy(prob, stack, applied, eff)
        prev_held = prob.residuals(pred, "held")
        per_prev = _per_tf(prev_held)
        merged = None
        for i, old in enumerate(applied):
            m2 = _merge(old, eff)
            if m2 is not None:
                merged = (i, m2)
                break
        if merged is not None:          # the same cause on the same target: one finding
            i, m2 = merged
            del applied[i]
            old_f = findings.pop(i)
            if _material(m2):
                applied.insert(i, m2)
                findings.insert(i, replace(old_f, effect=m2, parameters=dict(m2.parameters())))
            if verbose:
                print(f"  merged {eff.cause} into finding {i}: {m2.parameters()}")
            cur = _stack_for(stack, applied)
            cols = prob.columns(cur)
            pred = prob.predict(cur, cols)
            applied, findings, cur, pred = _prune(prob, stack, applied, findings, verbose)
            tried = {(c.cause, c.label)}
            continue
        applied.append(eff)
        cand_of[id(eff)] = (c, sol.x)
        cur = _stack_for(stack, applied)
        cols = prob.columns(cur)
        pred = prob.predict(cur, cols)
        new_held = prob.residuals(pred, "held")
        per_new = _per_tf(new_held)
        e_prev, e_new = _error_db(prev_held), _error_db(new_held)
        gains = {n: per_prev[n] - per_new[n] for n in per_new}
        tfs = tuple(n for n, g in sorted(gains.items(), key=lambda kv: -kv[1]) if g > max(0.1, 0.1 * per_prev[n]))
        params = dict(eff.parameters())
        findings.append(Finding(c.cause, eff, params, _stderr(sol, c, n_train), tfs or tuple(gains),
                                c.band, e_prev - e_new, {n: float(g) for n, g in gains.items()}, e_prev, e_new))
        tried = {(c.cause, c.label)}
        applied, findings, cur, pred = _prune(prob, stack, applied, findings, verbose)
    if len(applied) > 1:     # all parameters together: effects found one by one interact
        applied, findings = _joint_refit(prob, stack, applied, findings, cand_of, fit_mask, n_train, verbose)
        cur = _stack_for(stack, applied)
        pred = prob.predict(cur, prob.columns(cur))
        applied, findings, cur, pred = _prune(prob, stack, applied, findings, verbose, include_last=True)
        findings = [f for f in findings if _material(f.effect)]
        applied = [f.effect for f in findings]
        cur = _stack_for(stack, applied)
        pred = prob.predict(cur, prob.columns(cur))
    held1 = prob.residuals(pred, "held")
    ext = cur
    return Diagnosis(stack, ext, tuple(findings), before, _error_db(held1),
                     per_before, _per_tf(held1), noise, time.perf_counter() - t0, prob.solves)


def _joint_refit(prob, stack, applied, findings, cand_of, fmask, n_train, verbose=False):
    """Refit the parameters of every finding together (a few least-squares iterations from
    the sequential values); their standard errors then come from the joint Jacobian."""
    # a noise floor keeps its own fit: its level was fitted before the floor down-weighted the
    # points it dominates, and refitting it on those weights would let it drift
    free = [(i, *cand_of[id(e)]) for i, e in enumerate(applied) if id(e) in cand_of
            and not isinstance(e, fx.NoiseFloor)]
    if len(free) < 2:
        return applied, findings
    sl, k = [], 0
    for _, c, x in free:
        sl.append(slice(k, k + len(x)))
        k += len(x)
    x0 = np.concatenate([np.clip(x, c.lower, c.upper) for _, c, x in free])
    lo = np.concatenate([c.lower for _, c, x in free])
    hi = np.concatenate([c.upper for _, c, x in free])
    floors = _Evaluator(prob, stack, applied).base_floors

    def effects_at(x):
        out = list(applied)
        for (i, c, _), s_ in zip(free, sl):
            out[i] = c.make(x[s_])
        return out

    def fun(x):
        try:
            st = _stack_for(stack, effects_at(x))
            pred = prob.predict(st, prob.columns(st, fmask), fmask)
            pred["_floors"] = floors
            return _vec(prob.residuals(pred, "train", fmask))
        except (SsstackError, ValueError, np.linalg.LinAlgError):
            return np.full(n0, 1e3)

    n0 = len(fun(x0))
    sol = least_squares(fun, x0, bounds=(lo, hi), x_scale="jac", max_nfev=10, diff_step=1e-3, method="trf")
    if sol.cost >= 0.5 * float(np.sum(fun(x0) ** 2)):
        return applied, findings
    new = effects_at(sol.x)
    out_f = list(findings)
    for (i, c, _), s_ in zip(free, sl):
        from types import SimpleNamespace
        sub = SimpleNamespace(x=sol.x[s_], jac=sol.jac[:, s_], cost=sol.cost)
        out_f[i] = replace(out_f[i], effect=new[i], parameters=dict(new[i].parameters()),
                           uncertainties=_stderr(sub, c, n_train))
        cand_of[id(new[i])] = (c, sol.x[s_])
    if verbose:
        print("  joint refit:", [e.parameters() for e in new])
    return new, out_f


def _tidy(prob, stack, applied, eff):
    """Offset components the data cannot see (moving them leaves the fit unchanged, e.g. a
    sensor offset along its own axis of symmetry) are set to zero rather than reported."""
    if not isinstance(eff, (fx.CmOffset, fx.SensorOffset)):
        return eff
    ev = _Evaluator(prob, stack, applied)
    c0 = float(np.sum(_vec(ev.residual(eff)) ** 2))
    off = list(eff.offset_m)
    for i in range(3):
        if off[i] == 0.0:
            continue
        trial = off.copy()
        trial[i] = 0.0
        e2 = replace(eff, offset_m=tuple(trial))
        if float(np.sum(_vec(ev.residual(e2)) ** 2)) <= c0 * (1 + 1e-6) + 1e-9:
            off = trial
    return replace(eff, offset_m=tuple(off))


def _merge(old, new):
    """One effect equal to ``old`` then ``new`` when both are the same cause on the same target."""
    if type(old) is not type(new):
        return None
    if isinstance(new, (fx.StiffnessScale, fx.DampingScale)) and (old.axes, old.springs) == (new.axes, new.springs):
        return replace(new, factor=old.factor * new.factor)
    if isinstance(new, fx.SpringNonuniformity) and old.spring == new.spring:
        return replace(new, factor=old.factor * new.factor)
    if isinstance(new, fx.CmOffset) and old.body == new.body:
        return replace(new, offset_m=tuple(np.add(old.offset_m, new.offset_m)))
    if isinstance(new, fx.SensorOffset) and old.sensor == new.sensor:
        return replace(new, offset_m=tuple(np.add(old.offset_m, new.offset_m)))
    if isinstance(new, fx.BaseRocking) and (old.excitation, old.rot_axis()) == (new.excitation, new.rot_axis()):
        return replace(new, factor=old.factor + new.factor)
    if isinstance(new, fx.DriveCrossCoupling) and (old.excitation, old.into) == (new.excitation, new.into):
        return replace(new, factor=old.factor + new.factor)
    return None


def _prune(prob, stack, applied, findings, verbose=False, include_last=False):
    """Backward elimination: drop an earlier finding that the later ones made unnecessary
    (removing it does not raise the held-out error by a significant amount)."""
    changed = True
    while changed and len(applied) > 1:
        changed = False
        full = _stack_for(stack, applied)
        held = prob.residuals(prob.predict(full, prob.columns(full)), "held")
        base, n_held = _mse(held), _weight_sum(held)
        for i in range(len(applied) - (0 if include_last else 1)):
            rest = applied[:i] + applied[i + 1:]
            st = _stack_for(stack, rest)
            m = _mse(prob.residuals(prob.predict(st, prob.columns(st)), "held"))
            if (m - base) * n_held / prob.noise_db ** 2 < 25 + 5 * 3:
                if verbose:
                    print(f"  dropped {applied[i].cause} {applied[i].parameters()}: not needed any more")
                applied = rest
                findings = findings[:i] + findings[i + 1:]
                changed = True
                break
    cur = _stack_for(stack, applied)
    return applied, findings, cur, prob.predict(cur, prob.columns(cur))


def _material(eff) -> bool:
    """Whether an effect is physically material, not only statistically significant: a 3%
    stiffness or damping change, 1 mm of offset, 0.5% of cross-coupling are within what a
    lumped model can claim (a real but different effect may otherwise be mimicked by them)."""
    if isinstance(eff, (fx.StiffnessScale, fx.DampingScale, fx.SpringNonuniformity)):
        return abs(np.log(eff.factor)) > 0.03
    if isinstance(eff, (fx.CmOffset, fx.SensorOffset)):
        return float(np.linalg.norm(eff.offset_m)) > 1e-3
    if isinstance(eff, fx.DriveCrossCoupling):
        return abs(eff.factor) > 0.005
    if isinstance(eff, fx.BaseRocking):
        return abs(eff.factor) > 0.01
    return True


def cand_str(c, x):
    v = c.untransform(x)
    return ", ".join(f"{k}={np.round(v[k], 5) if not isinstance(v[k], list) else [round(a, 5) for a in v[k]]}"
                     for k in v)


def write_diagnosis(stack: Stack, data: MeasuredData, out, **kwargs):
    """Diagnose and write into directory ``out`` (created if missing): the extended stack file
    ``<name>-extended.toml``, ``diagnosis.json`` and a comparison plot per TF (model, extended
    model, data and residuals). Each file is written whole; nothing else in ``out`` is touched.
    Returns ``(Diagnosis, JSON dict)``."""
    import json

    from .compare import compare
    from ..io.atomic import check_directory, ensure_directory, save_figure, write_text
    from ..io.measured import tf_unit
    from ..io.stackfile import dumps

    out = check_directory(out)
    res = diagnose(stack, data, **kwargs)
    ext_name = f"{stack.name}-extended.toml"
    info = res.to_json(str(out / ext_name))
    before, after = compare(stack, data), compare(res.extended, data)
    info["comparison_before"] = before.to_json()
    info["comparison_after"] = after.to_json()
    ensure_directory(out)
    write_text(out / ext_name, dumps(res.extended))
    write_text(out / "diagnosis.json", json.dumps(info, indent=1))
    import matplotlib.pyplot as plt

    from ..app.plots import comparison_plot
    for k, t in enumerate(data.tfs):
        fig = comparison_plot(before.tf(t.name), after.tf(t.name), title=f"{stack.name}: {t.name}",
                              unit=tf_unit(stack, t.sensor, t.excitation))
        try:
            save_figure(fig, out / f"compare-{k + 1:02d}-{t.name.replace('/', '_')}.png", dpi=100)
        finally:
            plt.close(fig)
    return res, info
