"""Model against measurement: errors per TF and per band, in dB and degrees.

The residual of a TF is ``20 log10 |H_data / H_model|`` (dB) and the phase of
``H_data / H_model`` (degrees); errors are their coherence-weighted RMS (weights
``coh / (1 - coh)``, the inverse variance of an H1 estimate).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .predict import predict
from ..io.measured import MeasuredData
from ..model.stack import Stack

#: Default bands (Hz) of the per-band table: decades.
DEFAULT_BANDS = ((0.1, 1.0), (1.0, 10.0), (10.0, 100.0), (100.0, 1000.0), (1000.0, 10000.0))


def residual_db(model, data) -> np.ndarray:
    """``20 log10 |data / model|``; points where either is 0 give +-300 dB rather than inf."""
    m, d = np.abs(model), np.abs(data)
    return 20 * np.log10(np.maximum(d, 1e-300) / np.maximum(m, 1e-300))


def phase_deg(model, data) -> np.ndarray:
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.degrees(np.angle(data / np.where(model == 0, 1e-300, model)))


def weighted_mean(x, w) -> float:
    """``sum(w x) / sum(w)`` over the points given: the one weighted mean behind every error
    measure of the comparison and the diagnosis (applied to squared residuals); NaN when the
    points carry no weight.

    Parameters
    ----------
    x, w : array_like
        Values and their weights (>= 0), same shape.
    """
    x, w = np.asarray(x, float), np.asarray(w, float)
    den = float(np.sum(w))
    if x.size == 0 or not den > 0:
        return float("nan")
    return float(np.sum(w * x)) / den


def _wrms(x, w) -> float:
    x = np.asarray(x, float)
    return float(np.sqrt(weighted_mean(x * x, w)))


@dataclass(frozen=True, eq=False)
class TFComparison:
    """One TF: model and data at the measured frequencies, the residual and its RMS."""

    name: str
    freq_hz: np.ndarray
    model: np.ndarray
    data: np.ndarray
    weights: np.ndarray
    residual_db: np.ndarray
    phase_deg: np.ndarray
    rms_db: float
    phase_rms_deg: float
    bands: tuple          # ((fmin, fmax, rms_db, phase_rms_deg, n), ...)

    def to_json(self) -> dict:
        return {"tf": self.name, "rms_db": self.rms_db, "phase_rms_deg": self.phase_rms_deg,
                "bands": [{"fmin_hz": a, "fmax_hz": b, "rms_db": e, "phase_rms_deg": p, "n": n}
                          for a, b, e, p, n in self.bands]}


@dataclass(frozen=True, eq=False)
class Comparison:
    """Every measured TF against the model; ``rms_db`` over all points of all TFs."""

    stack: str
    tfs: tuple
    rms_db: float
    phase_rms_deg: float

    def tf(self, name) -> TFComparison:
        return next(t for t in self.tfs if t.name == name)

    def to_json(self) -> dict:
        return {"stack": self.stack, "rms_db": self.rms_db, "phase_rms_deg": self.phase_rms_deg,
                "tfs": [t.to_json() for t in self.tfs]}


def compare(stack: Stack, data: MeasuredData, bands=DEFAULT_BANDS, *, predictions=None) -> Comparison:
    """Compare ``stack`` (its physics and its measurement effects) with ``data``."""
    f = data.all_frequencies()
    pred = predictions if predictions is not None else predict(stack, f, data.names)
    out = []
    allr, allp, allw = [], [], []
    for t in data.tfs:
        idx = np.searchsorted(f, t.freq_hz)
        Hm = pred[t.name][idx]
        # magnitudes below 1e-10 of the largest measured TF of the same excitation count as zero
        # (a TF the model keeps zero by symmetry must not give +-3000 dB)
        fl = 1e-10 * max(float(np.max(np.abs(u.values))) for u in data.tfs if u.excitation == t.excitation)
        r, p = residual_db(np.abs(Hm) + fl, np.abs(t.values) + fl), phase_deg(Hm, t.values)
        w = t.weights()
        rows = []
        for a, b in bands:
            sel = (t.freq_hz >= a) & (t.freq_hz < b)
            if np.any(sel):
                rows.append((a, b, _wrms(r[sel], w[sel]), _wrms(p[sel], w[sel]), int(sel.sum())))
        out.append(TFComparison(t.name, t.freq_hz, Hm, t.values, w, r, p, _wrms(r, w), _wrms(p, w), tuple(rows)))
        allr.append(r)
        allp.append(p)
        allw.append(w)
    r, p, w = np.concatenate(allr), np.concatenate(allp), np.concatenate(allw)
    return Comparison(stack.name, tuple(out), _wrms(r, w), _wrms(p, w))
