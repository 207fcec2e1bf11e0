"""Hidden-effect cases for any stack: one effect of the catalogue hidden in synthetic data
(by :mod:`ssstack.diagnosis.synthetic`, independent of the diagnosis's extension code), with
parameters drawn from ranges proportional to the stack, and the check a diagnosis must pass.

The ranges come from the stack, not from any bundled example: the band from its rigid-body
modes (a fifth of the lowest to twelve times the highest), internal modes between 1.5 times
its highest mode and half the band's top at random candidate points of a random body (3-8% of
its mass, any axis), offsets 5-30% of the body's largest dimension (a sensor's across its own
direction), floors between a tenth and three times the data's median magnitude in the top quarter of the band (with an onset in the
band for half of them), calibrations 0.3-3x, scale factors 0.3-0.8 or 1.25-3, one pad 0.4-0.7
or 1.4-2.8. Cases the data cannot see (a floor far below the data, a mode far above the band)
expect no finding. Tolerances: frequencies 2%, factors and levels 10%, offsets 25% of the part
the finding reports (components it sets to zero are the ones the data do not see).
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import numpy as np

from ..frequency.modes import modes
from ..model.stack import GroundMotion, Stack
from . import synthetic as syn
from .geometry import attachment_points, body_size, corners

CAUSES = ("calibration", "internal_resonance", "noise_floor", "stiffness_scale", "damping_scale",
          "spring_nonuniformity", "cm_offset", "sensor_offset", "support_resonance", "drive_cross_coupling",
          "base_rocking")


class Case(NamedTuple):
    """Data hiding ``cause`` (``None``: nothing the data can see) and ``check(parameters)``."""

    data: object
    cause: str | None
    check: Callable[[dict], bool]
    truth: dict


def band(stack: Stack) -> tuple:
    """The measured band of a stack's hidden-effect data: a fifth of its lowest rigid-body mode
    to twelve times its highest."""
    f = np.asarray(modes(stack).frequency_hz, float)
    return float(f.min() / 5), float(f.max() * 12)


def default_tfs(stack: Stack, most: int = 8) -> list:
    """``sensor/excitation`` names: point sensors by every excitation, at most ``most``."""
    out = [f"{s.name}/{e.name}" for e in stack.excitations for s in stack.sensors if s.kind == "point"]
    return out[:most]


def _sign(rng):
    return 1.0 if rng.random() < 0.5 else -1.0


def _near(a, b, rel):
    return abs(a / b - 1) <= rel


def _offset_ok(found, truth, rel=0.25):
    """The found offset within ``rel`` of the truth on the components the finding reports."""
    found, truth = np.asarray(found, float), np.asarray(truth, float)
    seen = found != 0.0
    t = np.where(seen, truth, 0.0)
    return bool(np.any(seen)) and np.linalg.norm(found - t) <= rel * max(np.linalg.norm(t), 1e-12)


def _point_offset(rng, size, across=None):
    """5-30% of ``size`` along a random axis (one not along ``across``: a sensor moved along
    its own direction measures the same)."""
    axes = [i for i in range(3) if across is None or abs(across[i]) < 0.9]
    off = np.zeros(3)
    off[axes[int(rng.integers(len(axes)))]] = _sign(rng) * rng.uniform(0.05, 0.3) * size
    return off


def visible_db(stack: Stack, truth: Stack, tfs, f) -> float:
    """RMS change (dB) of the noise-free TFs from ``stack`` to ``truth``: what the data can see."""
    a = syn.measure(stack, tfs, f, noise=0.0, rng=0)
    b = syn.measure(truth, tfs, f, noise=0.0, rng=0)
    big = max(float(np.max(np.abs(t.values))) for t in a.tfs)
    r = [20 * np.log10((np.abs(v.values) + 1e-10 * big) / (np.abs(u.values) + 1e-10 * big)) for u, v in zip(a.tfs, b.tfs)]
    return float(np.sqrt(np.mean(np.concatenate(r) ** 2)))


def visibility(stack: Stack, truth: Stack, tfs, f, noise: float, measure_kw=None, holdout_every: int = 4) -> float:
    """What the data can see of a hidden effect: the chi-square (in noise units) of the change
    of the noise-free TFs from ``stack`` to ``truth`` (measured with ``measure_kw``: pickup,
    gains, drive errors) on the held-out quarter of the frequencies, magnitude and phase
    (relative noise ``noise`` is ``8.69 noise / sqrt 2`` dB on each). A magnitude below 1e-10
    of the largest TF of its kind of excitation reads as zero (a TF zero by symmetry in both sees
    nothing; one the model has zero and the truth does not sees up to 200 dB); phase counts
    where both are resolved."""
    a = syn.measure(stack, tfs, f, noise=0.0, rng=0)
    b = syn.measure(truth, tfs, f, noise=0.0, rng=0, **(measure_kw or {}))
    sigma = 20 / np.log(10) * noise / np.sqrt(2)
    kinds = {e.name: (type(e).__name__, str(getattr(e, "dof", "")).startswith("r")) for e in stack.excitations}
    held = np.arange(len(f)) % holdout_every == holdout_every // 2
    chi2 = 0.0
    for u, v in zip(a.tfs, b.tfs):
        same = [t for t in a.tfs if kinds[t.excitation] == kinds[u.excitation]]
        eps = 1e-10 * max(float(np.max(np.abs(t.values))) for t in same)
        uh, vh = u.values[held], v.values[held]
        mag = 20 * np.log10((np.abs(vh) + eps) / (np.abs(uh) + eps))
        ph = np.where((np.abs(uh) > 10 * eps) & (np.abs(vh) > 10 * eps),
                      np.angle(vh / np.where(uh == 0, 1, uh)) * 20 / np.log(10), 0.0)
        chi2 += float(np.sum(mag ** 2 + ph ** 2)) / sigma ** 2
    return chi2


SEEN = 25 + 5 * 3
"""A hidden effect is visible when its held-out chi-square (:func:`visibility`) exceeds this:
what the diagnosis requires of a finding of three parameters (a drop above ``25 + 5 p``)."""


def _shown(stack: Stack, tfs, f) -> set:
    """The TFs the data show: not zero by symmetry (above 1e-6 of the largest)."""
    clean = syn.measure(stack, tfs, f, noise=0.0, rng=0)
    big = max(float(np.max(np.abs(t.values))) for t in clean.tfs)
    return {t.name for t in clean.tfs if np.max(np.abs(t.values)) > 1e-6 * big}


def _top_level(stack, tfs, f):
    data = syn.measure(stack, tfs, f, noise=0.0, rng=0)
    top = f >= f[int(0.75 * len(f))]
    return float(np.median(np.concatenate([np.abs(t.values[top]) for t in data.tfs])))


def _truth(stack: Stack, cause: str, rng, tfs, f):
    """``(truth stack, measure keywords, check, truth parameters)`` for one hidden ``cause``."""
    if cause in ("internal_resonance", "stiffness_scale", "damping_scale", "spring_nonuniformity", "cm_offset",
                 "sensor_offset", "support_resonance"):
        return _physics_truth(stack, cause, rng, tfs, f)
    return _measurement_truth(stack, cause, rng, tfs, f)


def _physics_truth(stack: Stack, cause: str, rng, tfs, f):
    if cause == "internal_resonance":
        f_hi = float(max(modes(stack).frequency_hz))
        b = stack.bodies[int(rng.integers(len(stack.bodies)))]
        pts = corners(stack, b.name) + attachment_points(stack, b.name)
        p = pts[int(rng.integers(len(pts)))]
        f0 = float(rng.uniform(1.5 * f_hi, f[-1] / 2))
        d = "xyz"[int(rng.integers(3))]
        zeta, mass = float(rng.uniform(0.005, 0.02)), float(rng.uniform(0.03, 0.08)) * b.mass
        t = syn.rattler(stack, b.name, f0, zeta, mass, d, point=p)
        return t, {}, (lambda q: q["body"] == b.name and _near(q["frequency_hz"], f0, 0.02)), {"body": b.name, "f": f0, "direction": d, "at": [float(v) for v in p],
                                                                       "zeta": zeta, "mass": mass}
    if cause in ("stiffness_scale", "damping_scale", "spring_nonuniformity"):
        lo_hi = ((0.4, 0.7), (1.4, 2.8)) if cause == "spring_nonuniformity" else ((0.3, 0.8), (1.25, 3.0))
        k = float(rng.uniform(*lo_hi[int(rng.random() < 0.5)]))
        if cause == "spring_nonuniformity":
            pad = stack.springs[int(rng.integers(len(stack.springs)))].name
            t = syn.scaled_elastomers(stack, k, springs={pad})
            return t, {}, (lambda q: q["spring"] == pad and _near(q["factor"], k, 0.1)), {"spring": pad, "k": k}
        t = syn.scaled_elastomers(stack, k) if cause == "stiffness_scale" else syn.scaled_elastomers(stack, 1.0, k)
        return t, {}, (lambda q: _near(q["factor"], k, 0.1)), {"k": k}
    if cause == "cm_offset":
        b = stack.bodies[int(rng.integers(len(stack.bodies)))]
        off = _point_offset(rng, body_size(stack, b.name))
        return (syn.moved_cm(stack, b.name, off), {}, (lambda q: q["body"] == b.name and _offset_ok(q["offset_m"], off)),
                {"body": b.name, "offset": off.tolist()})
    if cause == "sensor_offset":
        names = sorted({n.split("/")[0] for n in tfs})
        s = stack.sensors[[x.name for x in stack.sensors].index(names[int(rng.integers(len(names)))])]
        off = _point_offset(rng, body_size(stack, s.body), np.asarray(s.direction, float))
        if visible_db(stack, syn.moved_sensor(stack, s.name, off), tfs, f) < 0.5:     # e.g. a yaw lever no drive excites
            off = np.roll(off, 1) if abs(np.roll(off, 1) @ np.asarray(s.direction, float)) < 1e-12 else np.roll(off, 2)
        return (syn.moved_sensor(stack, s.name, off), {},
                (lambda q: q.get("sensor") == s.name and _offset_ok(q["offset_m"], off)),
                {"sensor": s.name, "offset": off.tolist()})
    if cause == "support_resonance":
        f0 = float(np.exp(rng.uniform(np.log(f[0] * 10), np.log(f[-1] / 10))))
        return syn.support(stack, f0, float(rng.uniform(0.02, 0.08))), {}, (lambda q: _near(q["frequency_hz"], f0, 0.02)), {"f": f0}
    raise ValueError(f"unknown cause {cause!r}")


def _measurement_truth(stack: Stack, cause: str, rng, tfs, f):
    grounds = [e.name for e in stack.excitations if isinstance(e, GroundMotion)]
    if cause == "noise_floor":
        L = _top_level(stack, tfs, f) * 10 ** rng.uniform(-1, 0.5)
        onset = float(np.exp(rng.uniform(np.log(f[0] * 3), np.log(f[-1] / 5)))) if rng.random() < 0.5 else 0.0
        acoustic = (L, None, onset, float(rng.uniform(1, 3))) if onset else (L, None)
        return stack, {"acoustic": acoustic}, (lambda q: _near(q["level"], L, 0.1)), {"level": L, "onset": onset}
    if cause == "calibration":
        g = float(np.exp(rng.uniform(np.log(0.3), np.log(3.0))))
        if abs(np.log(g)) < 0.1:
            g = 1.5
        names = sorted({n.split("/")[0] for n in tfs})
        sensor = names[int(rng.integers(len(names)))]
        seen = _shown(stack, tfs, f)
        scaled = {n for n in seen if n.split("/")[0] == sensor}

        def check(q):      # the TFs the found gain scales, of those the data show, are the sensor's
            hit = {n for n in seen if n.split("/")[0] == q.get("sensor") or n.split("/")[1] == q.get("excitation")
                   or not (q.get("sensor") or q.get("excitation"))}
            return hit == scaled and _near(q["factor"], g, 0.1)
        return stack, {"gain": {sensor: g}}, check, {"sensor": sensor, "factor": g}
    driven = {n.split("/")[1] for n in tfs}
    trans = [e for e in grounds if e in ("x_g", "y_g", "z_g") and e in driven]     # a drive the data measure
    e = trans[int(rng.integers(len(trans)))]
    if cause == "drive_cross_coupling":
        into = [x for x in ("x_g", "y_g", "z_g") if x != e][int(rng.integers(2))]
        k = _sign(rng) * float(rng.uniform(0.02, 0.1))
        return (stack, {"cross": [(e, into, k)]}, (lambda q: (q["excitation"], q["into"]) == (e, into)
                                                    and _near(q["factor"], k, 0.1)), {"e": e, "into": into, "k": k})
    if cause == "base_rocking":
        rot = {"x_g": "ry_g", "y_g": "rx_g", "z_g": "ry_g"}[e]
        h = max(body_size(stack, b.name) for b in stack.bodies)
        a = _sign(rng) * float(rng.uniform(0.1, 0.5)) / h        # rad/m: 10-50% of the drive at one body size
        return stack, {"cross": [(e, rot, a)]}, (lambda q: q["excitation"] == e and _near(q["factor"], a, 0.1)), \
            {"e": e, "factor": a}
    raise ValueError(f"unknown cause {cause!r}")


def case(stack: Stack, cause: str, seed: int, tfs=None, n_freq: int = 600) -> Case:
    """One seeded case hiding ``cause`` in data of ``stack`` (its :func:`default_tfs`,
    ``n_freq`` log-spaced frequencies over its :func:`band`), noise 1-3%."""
    rng = np.random.default_rng(seed)
    tfs = list(tfs or default_tfs(stack))
    if cause in ("support_resonance", "drive_cross_coupling", "base_rocking"):     # seen by ground drives only
        grounds = [e.name for e in stack.excitations if isinstance(e, GroundMotion)]
        tfs = [f"{s.name}/{e}" for e in grounds for s in stack.sensors if s.kind == "point"][:8]
    f = np.geomspace(*band(stack), n_freq)
    truth, kw, check, params = _truth(stack, cause, rng, tfs, f)
    noise = float(rng.uniform(0.01, 0.03))
    seen = visibility(stack, truth, tfs, f, noise, kw)
    data = syn.measure(truth, tfs, f, noise=noise, rng=rng, **kw)
    if seen < SEEN:             # the data cannot see it (not measured, by symmetry, under the noise)
        return Case(data, None, lambda q: True, dict(params, visibility=seen))
    return Case(data, cause, check, dict(params, visibility=seen))


def invisible_case(stack: Stack, kind: str, seed: int, n_freq: int = 600) -> Case:
    """An effect the data cannot see: ``"deep floor"`` (pickup 60 dB below the data's smallest
    magnitude) or ``"mode above"`` (a 1% internal mode at four times the band's top); the
    right answer is no finding."""
    rng = np.random.default_rng(seed)
    tfs = default_tfs(stack)
    f = np.geomspace(*band(stack), n_freq)
    if kind == "deep floor":
        clean = syn.measure(stack, tfs, f, noise=0.0, rng=0)
        big = max(float(np.max(np.abs(t.values))) for t in clean.tfs)
        shown = [t for t in clean.tfs if np.max(np.abs(t.values)) > 1e-6 * big]   # not zero by symmetry
        L = 1e-3 * min(float(np.min(np.abs(t.values))) for t in shown)
        truth, kw = stack, {"acoustic": (L, [t.name for t in shown])}
    elif kind == "mode above":
        b = stack.bodies[int(rng.integers(len(stack.bodies)))]
        truth, kw = syn.rattler(stack, b.name, 4 * f[-1], 0.01, 0.01 * b.mass, "z"), {}
    else:
        raise ValueError(kind)
    noise = float(rng.uniform(0.01, 0.03))
    seen = visibility(stack, truth, tfs, f, noise, kw)      # reported: what the data can see of it after all
    data = syn.measure(truth, tfs, f, noise=noise, rng=rng, **kw)
    return Case(data, None, lambda q: True, {"kind": kind, "visibility": seen})
