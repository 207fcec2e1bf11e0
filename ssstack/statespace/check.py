"""The check of a realization against the direct solve: its frequency grid and tolerance.

:func:`ssstack.statespace.realization.realize` checks every realization it builds with
:func:`verify`, on :func:`check_grid`, at :func:`default_tolerance`.
"""

from __future__ import annotations

import numpy as np

from reduction.descriptor import DescriptorSystem

from ..model.stack import Stack

#: tolerance of the check of an exact realization (constants, four-pole, rational springs)
EXACT_TOLERANCE = 1e-6


def default_tolerance(fits, band) -> float:
    """The check's tolerance: ``EXACT_TOLERANCE`` for an exact realization; with fits, what
    their stiffness errors at the modal frequencies allow.

    A relative stiffness error ``e`` at a mode of damping ratio ``zeta`` changes the
    response near its peak by about ``e / (2 zeta)`` of the peak; the tolerance is twice
    that for the fits' largest modal error (storage or loss, in units of ``|K|``),
    the lightest-damped mode of the band, and never above 1 (an error as large as the
    peak is never a fit's level).
    """
    if not fits:
        return EXACT_TOLERANCE
    errs = []
    for ft in fits:
        f, K = ft.result.freq_hz, ft.result.data
        fm = np.asarray(band.modal_hz, float)
        pts = fm if len(fm) else f
        H = ft.result.model.at(pts)
        Kp = K[np.searchsorted(f, pts).clip(0, len(f) - 1)]
        errs.append(float(np.max(np.abs(H - Kp) / np.abs(Kp))))
    z = [x for x in band.damping if x > 0]
    zeta = min(z) if z else 0.5 * max(errs)
    return float(min(1.0, max(EXACT_TOLERANCE, 2 * max(errs) / (2 * max(zeta, 1e-6)))))


#: bounds of the check grid
GRID_LOG_POINTS = 200
GRID_MAX_MODES = 25
GRID_PER_MODE = 8


#: realizations up to this order add their poles' frequencies to the check grid (one
#: eigenvalue problem; the realization's own peaks are where a fit's error shows most)
GRID_POLES_MAX_ORDER = 800


def check_grid(band, extra=()) -> np.ndarray:
    """Frequencies to check a realization at: ``GRID_LOG_POINTS`` log-spaced over the band
    and, around each of up to ``GRID_MAX_MODES`` modes (the lightest damped first),
    ``GRID_PER_MODE`` points within 3 half-power bandwidths ``2 zeta f`` (0.1 % of f for an
    undamped mode; the modal frequency itself is left out, where an undamped direct solve
    is singular), and the frequencies ``extra`` (e.g. the realization's poles) in the band."""
    lo, hi = band.fmin_hz, band.fmax_hz
    f = [np.geomspace(lo, hi, GRID_LOG_POINTS)]
    modes = sorted(zip(band.damping, band.modal_hz))[:GRID_MAX_MODES]
    t = np.concatenate([-np.geomspace(3, 0.1, GRID_PER_MODE // 2), np.geomspace(0.1, 3, GRID_PER_MODE // 2)])
    for z, fm in modes:
        bw = fm * max(2 * z, 1e-3)
        f.append(fm + bw * t)
    f.append(np.asarray(extra, float))
    f = np.concatenate(f)
    return np.unique(f[(f >= lo) & (f <= hi)])


def verify(sys_: DescriptorSystem, stack: Stack, band, tolerance: float):
    """Check ``sys_`` against the direct solve of ``stack`` on :func:`check_grid`.

    Each TF's error is ``max_f |H - H_ref| / max_f |H_ref|``; a TF that vanishes (by
    symmetry) is judged against ``1e-8`` of the geometric mean of the largest TF of its
    sensor and of its excitation.

    Returns
    -------
    reduction.descriptor.Verification
    """
    from reduction.descriptor import Verification

    from ..frequency.solve import frequency_response

    extra = ()
    if sys_.order <= GRID_POLES_MAX_ORDER:
        p = sys_.poles()
        # damped poles only: at an undamped pole's frequency the direct solve is singular
        p = p[np.isfinite(p) & (np.abs(p.imag) > 0) & (-p.real > 1e-6 * np.abs(p))]
        extra = np.abs(p.imag) / (2 * np.pi)
    f = check_grid(band, extra)
    ref = frequency_response(stack, f).values
    try:
        H = sys_.freqresp(f)
    except np.linalg.LinAlgError:
        H = sys_.freqresp(f, "dense")
    peak = np.abs(ref).max(axis=0)                                  # (p, m)
    row, col = peak.max(axis=1, initial=0.0), peak.max(axis=0, initial=0.0)
    floor = 1e-8 * np.sqrt(np.outer(row, col))
    scale = np.maximum(peak, np.maximum(floor, 1e-300))
    err = np.abs(H - ref) / scale[None]
    if not np.all(np.isfinite(err)):
        err = np.where(np.isfinite(err), err, np.inf)
    k, i, j = np.unravel_index(int(np.argmax(err)), err.shape) if err.size else (0, 0, 0)
    e = float(err[k, i, j]) if err.size else 0.0
    at = f"{sys_.outputs[i]}/{sys_.inputs[j]}" if err.size else ""
    return Verification(f"direct solve of '{stack.name}'", e, float(f[k]) if err.size else float("nan"), at,
                        float(tolerance), float(band.fmin_hz), float(band.fmax_hz), int(len(f)),
                        bool(e <= tolerance))
