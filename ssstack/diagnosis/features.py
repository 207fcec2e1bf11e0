"""Features of the residual between a model's prediction and the data: high-frequency plateaus
(the data stops falling), narrow peaks and dips (unmodelled resonances), shifted model
resonances and peaks of the wrong height (damping); and the measurement noise the residual shows.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from ..model.stack import Stack
from .compare import residual_db
from .problem import Prediction, Problem, Residuals, floor_levels


class Plateau(NamedTuple):
    """The data levels off at the top of TF ``tf`` (from ``start_hz`` to ``end_hz``, at the
    data's median magnitude ``level``) while the model keeps falling, by ``excess_db``."""

    tf: str
    start_hz: float
    end_hz: float
    level: float
    excess_db: float


class Peak(NamedTuple):
    """A narrow peak (``dev_db > 0``) or dip (``< 0``) of the residual of ``tf`` at ``f_hz``."""

    tf: str
    f_hz: float
    dev_db: float


class Resonance(NamedTuple):
    """A resonance of the model at ``model_hz`` seen in the data at ``data_hz``, with the
    ratio of the data's peak height to the model's ``height_ratio``."""

    tf: str
    model_hz: float
    data_hz: float
    height_ratio: float


class Features(NamedTuple):
    """The features of a residual over all TFs, each kind in the order found."""

    plateaus: tuple
    peaks: tuple
    resonances: tuple
    band_hz: tuple = (0.0, np.inf)     # the data's frequencies, lowest and highest


def smooth(r, n=5):
    """Running mean of ``r`` over ``n`` points (edges padded)."""
    if len(r) < n:
        return r
    k = np.ones(n) / n
    return np.convolve(np.pad(r, (n // 2, n // 2), mode="edge"), k, mode="valid")


def running_median(x, n):
    """Running median of ``x`` over ``2 (n // 2) + 1`` points (edges padded)."""
    h = n // 2
    xp = np.pad(x, (h, h), mode="edge")
    return np.median(sliding_window_view(xp, 2 * h + 1), axis=1)[:len(x)]


def peaks_of(f, mag):
    """Frequencies of the peaks of ``mag`` (local maxima at least twice their surroundings)."""
    lm = np.log(np.maximum(mag, 1e-300))
    out = []
    for k in range(2, len(f) - 2):
        if lm[k] == max(lm[k - 2:k + 3]) and lm[k] - min(lm[max(0, k - 10):k + 11]) > np.log(2.0):
            out.append(float(f[k]))
    return out


def _plateau(name, f, D, rs, thr):
    top = f >= f[int(0.75 * len(f))]
    if np.sum(top) > 5 and np.median(rs[top]) > thr:
        lvl = np.median(np.abs(D[top]))
        start = f[np.argmax(rs > thr)] if np.any(rs > thr) else f[top][0]
        return Plateau(name, float(start), float(f[-1]), float(lvl), float(np.median(rs[top])))
    return None


def _peaks_and_dips(name, f, H, rs, thr, floor):
    base = running_median(rs, max(9, len(rs) // 20))
    dev = rs - base
    ok = np.abs(H) > 10 * floor       # (floor: the larger of a noise floor and the zero floor)
    out = []
    for k in range(2, len(rs) - 2):
        if ok[k] and abs(dev[k]) > thr and abs(dev[k]) >= np.max(np.abs(dev[max(0, k - 3):k + 4])):
            out.append(Peak(name, float(f[k]), float(dev[k])))
    return out


def _resonances(name, f, H, D):
    pm, pd = peaks_of(f, np.abs(H)), peaks_of(f, np.abs(D))
    out = []
    for fm in pm:
        near = [x for x in pd if 0.6 < x / fm < 1.6]
        if near:
            fd = min(near, key=lambda x: abs(np.log(x / fm)))
            hm, hd = np.interp(fm, f, np.abs(H)), np.interp(fd, f, np.abs(D))
            out.append(Resonance(name, fm, fd, float(hd / hm)))
    return out


SMOOTH = 5
"""Points of the running mean the residual is smoothed by before features are sought."""
PEAK_SIGMAS = 6.0
"""How many standard deviations of the smoothed residual's noise a peak or dip must stand out."""


def features(prob: Problem, pred: Prediction, noise_db: float, stack: Stack | None = None) -> Features:
    """Features of the residual on all non-held-out points, per TF. Points within 10 dB of a
    noise floor already in the model (20 dB), or of the zero floor (where the model keeps a TF
    at zero by symmetry: its residual there is the level of whatever breaks the symmetry, not a
    resonance of the model), are left out of peak detection: the measurement cannot resolve
    features there. A peak or dip must stand :data:`PEAK_SIGMAS` standard deviations of the
    smoothed residual's noise (``noise_db / sqrt(SMOOTH)``) above its running median: a mode that
    changes a TF by 1 dB at 0.18 dB of noise seeds a candidate (a fixed 3 dB had hidden it)."""
    plateaus, peaks, resonances = [], [], []
    thr = max(3.0, 6 * noise_db)
    thr_peak = PEAK_SIGMAS * max(noise_db, prob.noise_db) / np.sqrt(SMOOTH)   # (exact data: the problem's least noise)
    floors = floor_levels(stack.measurement if stack is not None else (), prob.data.names)
    for t in prob.data.tfs:
        m = prob.train[t.name]
        f = t.freq_hz[m]
        H = pred.values[t.name][prob.idx[t.name][m]]
        D = t.values[m]
        r = residual_db(np.abs(H) + prob.floor[t.name], np.abs(D) + prob.floor[t.name])
        rs = smooth(r, SMOOTH)
        p = _plateau(t.name, f, D, rs, thr)
        if p is not None:
            plateaus.append(p)
        peaks += _peaks_and_dips(t.name, f, H, rs, thr_peak, max(floors.get(t.name, 0.0), prob.floor[t.name]))
        resonances += _resonances(t.name, f, H, D)
    return Features(tuple(plateaus), tuple(peaks), tuple(resonances), (float(prob.f[0]), float(prob.f[-1])))


def noise_db(res: Residuals) -> float:
    """Point-to-point scatter of the residual (robust), an estimate of the measurement noise,
    over the points both the data and the model resolve (where the residual has a phase): a TF
    both keep at zero by symmetry has no scatter, and its points must not pull the estimate
    to zero (which would make every small misfit look significant)."""
    d = [np.diff(v.db[v.phase != 0]) for v in res.values()]
    d = [x for x in d if len(x) > 1] or [np.diff(v.db) for v in res.values() if len(v.db) > 2]
    d = np.concatenate(d) if d else np.zeros(0)
    return float(1.4826 * np.median(np.abs(d - np.median(d))) / np.sqrt(2)) if len(d) else 0.0
