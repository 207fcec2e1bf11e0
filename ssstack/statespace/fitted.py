r"""Stacks whose table, complex and loss-factor springs are replaced by passive rational fits.

A frequency table, a complex constant or a constant loss factor has no exact
finite-dimensional realization (a constant loss factor, and a complex constant,
are not even causal). To realize such a stack, each distinct stiffness is fitted
once — passive and stable, proved (:mod:`elastomers.vectfit`,
:mod:`elastomers.maxwell`, :mod:`elastomers.passivity`) — over **the stack's band**
(:func:`stack_band`: a decade below its lowest mode to a decade above its
highest), with its modal frequencies weighted, and the stack is rebuilt with the
fits. Each fit is judged where it matters: the storage and the loss at the modal
frequencies (target 2 % each, the order raised until met), and its DC stiffness
against the storage at the bottom of the band.

The causality floor
-------------------
A loss tangent ``eta`` held over ``[f1, f2]`` forces, by Kramers–Kronig, a
storage that rises by about ``(2 eta / pi) ln(f2 / f1)`` across it, so no causal
model matches a flat storage *and* a flat loss to better than about
``(eta / pi) ln(f2 / f1)`` (the half range). :func:`causality_floor` gives that
number for the modal frequencies; a fit that cannot reach the 2 % target says so
(:attr:`SpringFit.met`, :attr:`SpringFit.notes`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from elastomers.fitting import FitResult, fit_errors, fit_stiffness
from elastomers.maxwell import maxwell_fit
from elastomers.models import Constant, FourPole, FrequencyTable
from elastomers.passivity import check, enforce
from elastomers.rational import RationalStiffness
from elastomers.vectfit import vector_fit

from ..model.errors import StackError
from ..model.stack import Axis, Stack

#: default target of the storage and the loss at the modal frequencies (relative to each)
MODAL_TARGET = 0.02
#: total weight of the modal frequencies against that of the band grid (shared among the modes,
#: so that a stack with many modes still has its band fitted)
MODAL_WEIGHT = 3.0
#: target of the max relative error over the whole band (data; a flat loss gets 1.5 x its floor)
BAND_TARGET = 0.05
#: points per decade of the fit grid
PER_DECADE = 12
#: enforcing passivity (an optimisation) is tried only up to this order; above it a
#: non-passive candidate is dropped (a higher order that is passive as fitted is cheaper)
ENFORCE_MAX_ORDER = 6
#: stop raising the order when this many orders in a row brought no improvement
PATIENCE = 3


@dataclass(frozen=True)
class StackBand:
    """The frequencies a stack's fits and checks are made over.

    Attributes
    ----------
    fmin_hz, fmax_hz : float
        A decade below the lowest mode to a decade above the highest (or the user's band).
    modal_hz, damping : tuple of float
        The modes' frequencies and damping ratios (springs at DC, and at resonance when
        some stiffness depends on frequency), those inside the band.
    source : str
        ``"modes"``, ``"user"`` or ``"default"`` (no modes could be computed).
    """

    fmin_hz: float
    fmax_hz: float
    modal_hz: tuple
    damping: tuple
    source: str


def _frequency_dependent(stack: Stack) -> bool:
    return any(not isinstance(a.stiffness, Constant) for s in stack.springs for a in s.axes)


def stack_band(stack: Stack, band=None) -> StackBand:
    """The band of ``stack``: a decade below its lowest mode to a decade above its highest.

    Parameters
    ----------
    stack : Stack
    band : (fmin, fmax), optional
        The user's band (Hz), used instead; the modes inside it are still listed.

    Raises
    ------
    StackError
        If ``band`` is not ``0 < fmin < fmax``.
    """
    from ..frequency.modes import modes

    if band is not None:
        lo, hi = (float(x) for x in band)
        if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi):
            raise StackError(f"band needs 0 < fmin < fmax (Hz), got {lo:g} {hi:g}")
    try:
        m = modes(stack, stiffness_at="dc")
        freqs, zetas = m.frequency_hz, m.damping_ratio
        if _frequency_dependent(stack):
            freqs, zetas = _at_resonance(stack, m)
    except (StackError, ValueError, np.linalg.LinAlgError):
        freqs, zetas = [], []
    fz = [(f, z) for f, z in zip(freqs, zetas) if np.isfinite(f) and f > 0]
    if band is None and fz:
        fs = [f for f, _ in fz]
        lo, hi, source = min(fs) / 10, max(fs) * 10, "modes"
    elif band is None:
        lo, hi, source = 0.01, 1000.0, "default"
    else:
        source = "user"
    fz = sorted((f, z) for f, z in fz if lo <= f <= hi)
    return StackBand(float(lo), float(hi), tuple(float(f) for f, _ in fz), tuple(float(max(z, 0.0)) for _, z in fz), source)


def _at_resonance(stack: Stack, m, n_iter: int = 8):
    """The modes' frequencies and damping with each mode's stiffness at its own frequency,
    from the Rayleigh quotient of its DC shape (``phi^T K(f) phi``, the shapes
    mass-normalised): a few fixed-point steps, no eigensolution per step."""
    from ..frequency.assembly import assemble

    asm = assemble(stack)
    phi = m.shapes
    f = np.asarray(m.frequency_hz, float).copy()
    lam = np.zeros(len(f), complex)
    for _ in range(n_iter):
        K = asm.stiffness(np.maximum(f, 1e-9))
        lam = np.einsum("ik,kij,jk->k", phi, K, phi)
        f_new = np.sqrt(np.maximum(lam.real, 0.0)) / (2 * np.pi)
        done = np.allclose(f_new, f, rtol=1e-6, atol=0)
        f = f_new
        if done:
            break
    zeta = np.where(lam.real > 0, lam.imag / np.maximum(2 * lam.real, 1e-300), 0.0)
    return f, np.maximum(zeta, 0.0)


@dataclass(frozen=True, eq=False)
class SpringFit:
    """One fitted stiffness, where it is used and how good it is where it matters.

    Attributes
    ----------
    used_by : tuple of str
        ``"spring.axis"``.
    source : str
        What was fitted, e.g. ``"table (11 rows) x (1 + 0.1i)"``.
    result : FitResult
        The fit, its errors over the fit grid.
    modal_storage_error, modal_loss_error : float
        Max over the modal frequencies of the storage error relative to the storage and
        of the loss error relative to the loss (nan when the stack has no modes in the band).
    target : float
        What they had to reach.
    met : bool
        Both within ``target``, the DC stiffness sane, passive and stable.
    dc_stiffness, dc_reference, dc_error, dc_tolerance : float
        ``Re K_fit(0)``; the storage at the band's bottom; their relative difference; and
        what is allowed (a causal model with loss tangent ``eta`` relaxes by about
        ``(2 eta / pi) ln 10`` per decade below the band).
    floor : float
        :func:`causality_floor` of the target at the modal frequencies.
    band : (float, float)
    notes : tuple of str
    """

    used_by: tuple
    source: str
    result: FitResult
    modal_storage_error: float = float("nan")
    modal_loss_error: float = float("nan")
    target: float = MODAL_TARGET
    met: bool = True
    dc_stiffness: float = float("nan")
    dc_reference: float = float("nan")
    dc_error: float = float("nan")
    dc_tolerance: float = float("nan")
    floor: float = 0.0
    band: tuple = ()
    notes: tuple = ()

    def to_json(self) -> dict:
        return {"stiffness": self.source, "used_by": len(self.used_by), "order": self.result.order,
                "max_rel_error": self.result.max_rel_error, "passive": self.result.passive,
                "stable": self.result.stable, "modal_storage_error": _num(self.modal_storage_error),
                "modal_loss_error": _num(self.modal_loss_error), "target": self.target, "met": self.met,
                "dc_stiffness": self.dc_stiffness, "dc_reference": self.dc_reference,
                "dc_error": self.dc_error, "causality_floor": self.floor, "band_hz": list(self.band),
                "notes": list(self.notes)}


def _num(x):
    return None if not np.isfinite(x) else float(x)


def causality_floor(f_hz, K) -> float:
    """The smallest max storage error a causal model can have at ``f_hz`` when its loss
    tangent is held at that of ``K`` there: ``(tan d / pi) ln(f_max / f_min)``, the half
    range of the Kramers–Kronig storage rise ``(2 tan d / pi) ln(f2 / f1)``."""
    f = np.asarray(f_hz, float)
    K = np.asarray(K, complex)
    if len(f) < 2 or f.min() <= 0:
        return 0.0
    tan_d = float(np.median(np.abs(K.imag) / np.maximum(np.abs(K.real), 1e-300)))
    return tan_d / np.pi * float(np.log(f.max() / f.min()))


def _target(axis: Axis, band: StackBand):
    """Fit points (band grid, table rows in the band, modal frequencies), stiffness there,
    per-point weights and a description."""
    m = axis.stiffness
    lo, hi = band.fmin_hz, band.fmax_hz
    if isinstance(m, FrequencyTable) and max(m.freq_hz) > lo:
        # a table is fitted up to its last row, whatever the stack's band: its data are
        # there to be followed (an analysis above the stack's modes sees them); above the last
        # row it is held constant, a flat complex stiffness no causal model follows (the
        # realization check reports what that costs)
        hi = float(max(m.freq_hz))
    n = max(int(np.ceil(PER_DECADE * np.log10(hi / lo))) + 1, 8)
    parts = [np.geomspace(lo, hi, n), np.asarray([x for x in band.modal_hz if x <= hi], float)]
    if isinstance(m, FrequencyTable):
        # the rows and a dense grid of the interpolated table: the stiffness the direct
        # solve uses between rows too
        rows = np.asarray(m.freq_hz, float)
        parts.append(rows[(rows >= lo) & (rows <= hi)])
        what = f"table ({len(m.freq_hz)} rows)"
    else:
        what = f"{m.kind} {complex(m.dc()):.4g}"
    f = np.unique(np.concatenate(parts))
    K = m.at(f) * (1 + 1j * axis.loss_factor)
    if axis.loss_factor:
        what += f" x (1 + {axis.loss_factor:g} i)"
    modal = np.isin(f, np.asarray(band.modal_hz, float))
    w = np.where(modal, max(1.0, MODAL_WEIGHT * (~modal).sum() / max(modal.sum(), 1)), 1.0)
    return f, K, w, what


def _loss_scale(K):
    """What a loss error is relative to: the loss, floored at 1e-3 |K| (a table row with
    no loss is judged against that)."""
    return np.maximum(np.abs(K.imag), 1e-3 * np.abs(K))


def _candidates(f, K, weights, n, method):
    if method == "maxwell":
        return [maxwell_fit(f, K, n, weights=weights)]
    out = []
    for kind in ("complex", "real"):
        try:
            out.append(vector_fit(f, K, n, weights=weights, pole_kind=kind))
        except (np.linalg.LinAlgError, ValueError):
            continue
    return out


@dataclass(frozen=True)
class _Judged:
    model: RationalStiffness
    report: object
    cost: float
    storage: float
    loss: float
    dc: float
    dc_error: float
    ok_dc: bool
    band_error: float
    ok_band: bool

    def score(self):
        """What the target is judged on: the larger modal error."""
        return max(self.storage, self.loss) if np.isfinite(self.storage) else 0.0

    def rank(self):
        """What a fit that misses the target is chosen by: both errors together."""
        return self.storage + self.loss if np.isfinite(self.storage) else 0.0


def _judge(model, rep, cost, fm, Km, dc_ref, dc_tol, f, K, band_tol):
    if len(fm):
        H = model.at(fm)
        storage = float(np.max(np.abs(H.real - Km.real) / np.maximum(np.abs(Km.real), 1e-300)))
        loss = float(np.max(np.abs(H.imag - Km.imag) / _loss_scale(Km)))
    else:
        storage = loss = float("nan")
    dc = float(np.real(model.dc()))
    dc_err = abs(dc - dc_ref) / max(abs(dc_ref), 1e-300)
    band_err = float(np.max(np.abs(model.at(f) - K) / np.abs(K)))
    return _Judged(model, rep, cost, storage, loss, dc, dc_err, dc > 0 and dc_err <= dc_tol, band_err,
                   band_err <= band_tol)


def _key(j, target, band_tol, flat=True):
    """Order of preference: a sane DC, then the smaller of the worst error in units of its
    target (storage and loss at the modes, the band)."""
    return (j.ok_dc, -_badness(j, target, band_tol, flat))


def _badness(j, target, band_tol, flat=True):
    """The worst error in units of its target (storage and loss at the modes, the band)."""
    return max(j.score() / target, j.band_error / band_tol)


def _fit_one(f, K, w, band: StackBand, *, order, tol, method, max_order, flat):
    """Lowest order whose storage and loss at the modal frequencies are within the target
    (and DC sane, passive, stable); else the best such fit, marked not met."""
    target = MODAL_TARGET if tol is None else float(tol)
    fm = np.asarray(band.modal_hz, float)
    fm = fm[fm <= f[-1]]                    # a table's fit band may end at its last row
    Km = K[np.searchsorted(f, fm)]          # the modal frequencies are fit points
    # a flat loss: storage and loss each relative to itself; data (tables): both relative to |K|
    weights = (np.array([w / np.maximum(np.abs(K.real), 1e-300), w / _loss_scale(K)]) if flat
               else np.array([w / np.abs(K), w / np.abs(K)]))
    i0 = int(np.argmin(f))
    dc_ref = float(K[i0].real)
    tan_d = float(abs(K[i0].imag) / max(abs(K[i0].real), 1e-300))
    dc_tol = 0.1 + 2 / np.pi * tan_d * np.log(100.0)   # two decades of relaxation below the band
    # over the whole band: what a causal model can do there (the floor of a flat loss over
    # the band, 5 % for data such as tables)
    band_tol = max(BAND_TARGET, 1.5 * causality_floor(f, K)) if flat else BAND_TARGET
    orders = [order] if order else range(1, max_order + 1)
    best = None
    stale = 0
    for n in orders:
        before = best
        for cand in _candidates(f, K, weights, n, method):
            if not cand.stable:
                continue
            rep = check(cand)
            cost = 0.0
            if not rep.passive:
                if n > ENFORCE_MAX_ORDER:
                    continue
                try:
                    cand, rep, cost = enforce(cand, f, K)
                except (ValueError, np.linalg.LinAlgError):
                    continue
                if not rep.passive:
                    continue
            j = _judge(cand, rep, cost, fm, Km, dc_ref, dc_tol, f, K, band_tol)
            if best is None or _key(j, target, band_tol, flat) > _key(best, target, band_tol, flat):
                best = j
        if best is not None and best.ok_dc and _badness(best, target, band_tol, flat) <= 1 and not order:
            break
        if n == orders[-1] and not order and not flat:
            # data (tables): also the unweighted band fit of elastomers.fitting (passivity
            # enforced at every order), judged alike
            plain = fit_stiffness(f, K, tol=BAND_TARGET, method=method, max_order=max_order)
            if plain.passive and plain.stable:
                j = _judge(plain.model, plain.passivity, plain.passivity_cost, fm, Km, dc_ref, dc_tol, f, K,
                           band_tol)
                if _key(j, target, band_tol, flat) > _key(best, target, band_tol, flat):
                    best = j
        stale = stale + 1 if best is before else 0
        if stale >= PATIENCE and (order or flat):
            break
    if best is None:
        raise StackError(f"no passive stable fit of order {'<= ' + str(max_order) if not order else order} "
                         f"over {band.fmin_hz:.3g}-{band.fmax_hz:.3g} Hz")
    return best, target, dc_tol, Km


def fit_springs(stack: Stack, *, order: int | None = None, tol: float | None = None, method: str = "vf",
                fmin: float | None = None, fmax: float | None = None, band=None,
                max_order: int = 12) -> tuple[Stack, tuple[SpringFit, ...]]:
    """The stack with every non-realizable spring axis replaced by a passive rational fit.

    Each distinct stiffness (with its loss factor) is fitted once over the stack's band
    (:func:`stack_band`, or ``band`` / ``fmin, fmax``): at ``PER_DECADE`` log-spaced points,
    the table rows there, and the modal frequencies weighted ``MODAL_WEIGHT`` times. The
    order is raised from 1 until the storage and the loss at the modal frequencies are
    within ``tol`` (default 2 %) of the stiffness, the DC stiffness is within
    ``dc_tolerance`` of the storage at the band's bottom, and the fit is passive and
    stable; if no order up to ``max_order`` gets there, the best one is kept and its
    :class:`SpringFit` says ``met = False`` and why (see :func:`causality_floor`).

    Parameters
    ----------
    stack : Stack
    order : int, optional
        Fix the order instead.
    tol : float, optional
        Target of the modal storage and loss errors (default ``MODAL_TARGET``).
    method : {"vf", "maxwell"}
    fmin, fmax : float, optional
        Old form of ``band``.
    band : (fmin, fmax), optional

    Returns
    -------
    (Stack, tuple of SpringFit)
    """
    if method not in ("vf", "maxwell"):
        raise StackError(f"fit method must be 'vf' or 'maxwell', got {method!r}")
    if order is not None and not 1 <= int(order) <= 40:
        raise StackError(f"fit order must be an integer from 1 to 40, got {order}")
    if tol is not None and not (np.isfinite(tol) and tol > 0):
        raise StackError(f"fit tolerance must be > 0, got {tol}")
    if band is None and (fmin is not None or fmax is not None):
        band = (0.01 if fmin is None else fmin, 1000.0 if fmax is None else fmax)
    sb = stack_band(stack, band)
    cache: dict = {}
    used: dict = {}
    springs = []
    for s in stack.springs:
        axes = []
        for j, a in enumerate(s.axes):
            if not _needs_fit(a):
                axes.append(a)
                continue
            key = (a.stiffness, a.loss_factor)
            if key not in cache:
                cache[key] = _spring_fit(a, sb, order=order, tol=tol, method=method, max_order=max_order)
                used[key] = []
            used[key].append(f"{s.name}.{'xyz'[j]}")
            axes.append(Axis(cache[key].result.model, a.damping, 0.0))
        springs.append(replace(s, axes=tuple(axes)))
    fits = tuple(replace(cache[k], used_by=tuple(used[k])) for k in cache)
    return replace(stack, springs=tuple(springs)), fits


def _table_fit(axis: Axis, sb: StackBand, *, tol, method, max_order) -> SpringFit:
    """A table (data, not a law) fitted as measured data are: the lowest order reaching
    ``tol`` (5 % by default) relative to ``|K|`` over the table's own range — from its last row
    down to two decades below its first non-zero row (where it interpolates to the 0 Hz row),
    or the stack's band where that reaches lower — at the rows and 80 log-spaced points; its
    errors at the stack's modal frequencies are reported beside."""
    m = axis.stiffness
    rows = np.asarray(m.freq_hz, float)
    lo = min(sb.fmin_hz, float(rows[rows > 0][0]) / 100)
    hi = float(rows[-1]) if rows[-1] > lo else sb.fmax_hz
    f = np.concatenate([rows[(rows >= lo) & (rows <= hi)], np.geomspace(lo, hi, 80), [0.0] if rows[0] == 0 else []])
    f = np.unique(f)
    K = m.at(f) * (1 + 1j * axis.loss_factor)
    res = fit_stiffness(f, K, tol=BAND_TARGET if tol is None else float(tol), method=method, max_order=max_order)
    fm = np.asarray([x for x in sb.modal_hz if lo <= x <= hi], float)
    Km, Kf = m.at(fm) * (1 + 1j * axis.loss_factor), res.model.at(fm)
    storage = float(np.max(np.abs(Kf.real - Km.real) / np.abs(Km.real), initial=0.0))
    loss = float(np.max(np.abs(Kf.imag - Km.imag) / np.maximum(np.abs(Km.imag), 1e-300), initial=0.0))
    dc, ref = float(np.real(res.model.at(np.zeros(1))[0])), float(K[0].real)
    target = BAND_TARGET if tol is None else float(tol)
    met = res.max_rel_error <= target and res.passive and res.stable
    notes = () if met else (f"max error {res.max_rel_error:.1%} over the table's range {lo:.3g}-{hi:.3g} Hz "
                            f"(target {target:.0%})",)
    what = f"table ({len(m.freq_hz)} rows)" + (f" x (1 + {axis.loss_factor:g} i)" if axis.loss_factor else "")
    return SpringFit((), what, res, storage, loss, target, bool(met), dc, ref, abs(dc - ref) / abs(ref),
                     float("nan"), 0.0, (lo, hi), notes)


def _spring_fit(axis: Axis, sb: StackBand, *, order, tol, method, max_order) -> SpringFit:
    if isinstance(axis.stiffness, FrequencyTable) and not order:
        return _table_fit(axis, sb, tol=tol, method=method, max_order=max_order)
    f, K, w, what = _target(axis, sb)
    flat = isinstance(axis.stiffness, Constant)
    j, target, dc_tol, Km = _fit_one(f, K, w, sb, order=order, tol=tol, method=method, max_order=max_order,
                                     flat=flat)
    errs = fit_errors(j.model, f, K)
    res = FitResult(j.model, j.model.order, "vector-fitting" if method == "vf" else "maxwell", "both", f, K,
                    *errs, j.model.stable, j.report.passive, j.report, j.cost)
    fm = np.asarray(sb.modal_hz, float)
    fm = fm[fm <= f[-1]]
    floor = causality_floor(fm, Km) if len(fm) and flat else 0.0
    notes = []
    score = j.score()
    met = j.ok_dc and j.ok_band and score <= target
    if not j.ok_band:
        notes.append(f"max error {j.band_error:.1%} over the band {f[0]:.3g}-{f[-1]:.3g} Hz")
    if not j.ok_dc:
        notes.append(f"DC stiffness {j.dc:.4g} is {j.dc_error:.1%} from the storage {K[0].real:.4g} at "
                     f"{f[0]:.3g} Hz (allowed {dc_tol:.1%})")
    if len(fm) and score > target:
        why = (f"the causality floor of a flat loss at the modal frequencies is {floor:.2%}" if floor > 0.5 * target
               else f"no order up to {max_order} reached it" if not order else f"order {order} is too low")
        notes.append(f"storage {j.storage:.2%} and loss {j.loss:.2%} at the modal frequencies "
                     f"({fm.min():.3g}-{fm.max():.3g} Hz), target {target:.0%}: cannot be met ({why})")
    return SpringFit((), what, res, j.storage, j.loss, target, bool(met), j.dc, float(K[0].real), j.dc_error,
                     dc_tol, floor, (sb.fmin_hz, sb.fmax_hz), tuple(notes))


def _needs_fit(axis: Axis) -> bool:
    m = axis.stiffness
    if axis.loss_factor:
        return True
    if isinstance(m, Constant):
        return m.value.imag != 0
    return not isinstance(m, (FourPole, RationalStiffness))
