"""The diagnosis problem: measured data, its split into training and held-out points, and the
model's predictions and residuals on them.

:func:`build_problem` makes the masks, weights and floors once; a :class:`Problem` is not changed
afterwards (only its tally of direct solves counts up). A prediction is a :class:`Prediction`:
the predicted TFs and the noise-floor levels that weight their points.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable, Mapping, NamedTuple

import numpy as np

from ..io.measured import MeasuredData
from ..model import extensions as fx
from ..model.errors import SsstackError
from ..model.stack import Stack
from .compare import residual_db
from .predict import predict, responses

GROUND6 = ("x_g", "y_g", "z_g", "rx_g", "ry_g", "rz_g")


class SolveCount:
    """The number of direct solves made for a problem (reported with the diagnosis), and the
    responses of the models already solved (keyed by their effects and frequency mask)."""

    def __init__(self) -> None:
        self.n = 0
        self.solved: dict = {}
        self.linear: dict = {}      # (effects, mask) -> Linearization, or how often it was asked for
        self.updates = 0            # responses found by low-rank updates of a factorization, not solved
        self.points: dict = {}      # (train/held/all, mask) -> the points of each TF (see points)
        self.unseen: dict = {}      # a tidied offset -> the axes its data cannot see (set to zero)


class Prediction(NamedTuple):
    """What a measurement of a model shows: ``values`` (TF name -> predicted TF at the problem's
    frequencies, or at those of a frequency mask) and ``floors`` (TF name -> the noise-floor
    level that weights its points, see :func:`floor_levels`)."""

    values: Mapping[str, np.ndarray]
    floors: Mapping[str, float]


class Residual(NamedTuple):
    """The residual of one TF at the chosen points: log-magnitude ``db``, the fit weights
    ``weight``, the phase in dB-equivalents ``phase`` and the data's own weights ``data_weight``."""

    db: np.ndarray
    weight: np.ndarray
    phase: np.ndarray
    data_weight: np.ndarray


Residuals = Mapping[str, Residual]


@dataclass(frozen=True, eq=False)
class Problem:
    """The data, the union of its frequencies and, per TF, the indices into that union, the
    training and held-out masks, the data's weights and the level below which a magnitude is zero.
    ``noise_db`` is the measurement noise (dB) that weights points near a noise floor."""

    stack: Stack
    data: MeasuredData
    f: np.ndarray
    sensors: tuple
    idx: Mapping[str, np.ndarray]
    train: Mapping[str, np.ndarray]
    held: Mapping[str, np.ndarray]
    w: Mapping[str, np.ndarray]
    floor: Mapping[str, float]
    noise_db: float = 0.1
    counter: SolveCount = field(default_factory=SolveCount)

    @property
    def solves(self) -> int:
        """Direct solves made so far."""
        return self.counter.n


def build_problem(stack: Stack, data: MeasuredData, holdout_every: int = 4) -> Problem:
    """The problem of ``data`` against ``stack``: every ``holdout_every``-th frequency of each TF
    held out (judging only), the others for training.

    Raises
    ------
    SsstackError
        If a TF has fewer than ``holdout_every`` frequencies.
    """
    for t in data.tfs:      # one held-out point and training points to estimate the noise from
        if len(t.freq_hz) < holdout_every:
            n = len(t.freq_hz)
            raise SsstackError(f"{data.source}: TF '{t.name}' has {n} frequenc{'y' if n == 1 else 'ies'}; "
                               f"the diagnosis needs at least {holdout_every} per TF (it holds out every "
                               f"{holdout_every}th to judge by)")
    f = data.all_frequencies()
    idx, train, held, w, floor = {}, {}, {}, {}, {}
    for t in data.tfs:
        idx[t.name] = np.searchsorted(f, t.freq_hz)
        k = np.arange(len(t.freq_hz))
        held[t.name] = (k % holdout_every) == holdout_every // 2
        train[t.name] = ~held[t.name]
        w[t.name] = t.weights()
    # magnitudes below 1e-10 of the largest measured TF of the same units are zero (a TF the
    # model keeps zero by symmetry must not give +-300 dB, nor one whose drive the data show
    # only through such TFs: the largest of its own excitation is then rounding error)
    for t in data.tfs:
        big = max(float(np.max(np.abs(u.values))) for u in data.tfs if _units(stack, u) == _units(stack, t))
        floor[t.name] = 1e-10 * big
    return Problem(stack, data, f, tuple(sorted({t.sensor for t in data.tfs})), idx, train, held, w, floor)


def _units(stack: Stack, t) -> tuple:
    """What sets a TF's units: its excitation's kind (a ground translation or rotation, a force
    or moment) and its sensor's kind and quantity (an excitation or sensor the stack does not
    have: its own name)."""
    e = next((x for x in stack.excitations if x.name == t.excitation), None)
    s = next((x for x in stack.sensors if x.name == t.sensor), None)
    ek = t.excitation if e is None else (type(e).__name__, getattr(e, "kind", None),
                                         str(getattr(e, "dof", "")).startswith("r"))
    sk = t.sensor if s is None else (s.kind, s.quantity)
    return ek, sk


def floor_levels(effects: Iterable[fx.Effect], names) -> dict:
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


_BUILT: dict = {}
"""The stacks :func:`stack_for` built last (least recently used dropped first), by ``(id(base),
effects)``, with their base (so an ``id`` reused after a base is gone never matches)."""
BUILT_MAX = 64


def stack_for(base: Stack, effects: Iterable[fx.Effect]) -> Stack:
    """``base`` extended by ``effects`` in turn. The same effects on the same base give the same
    stack object (the latest few are kept): the bodies and springs an effect does not change stay
    the same objects, which is how :func:`ssstack.diagnosis.local.local_change` sees what changed."""
    effects = tuple(effects)
    if not effects:
        return base
    key = (id(base), effects)
    try:
        got = _BUILT.pop(key, None)
    except TypeError:                  # an effect that cannot be hashed: built every time
        return fx.extend(stack_for(base, effects[:-1]), effects[-1])
    if got is None or got[0] is not base:
        got = (base, fx.extend(stack_for(base, effects[:-1]), effects[-1]))
    _BUILT[key] = got                  # (now the most recently used)
    while len(_BUILT) > BUILT_MAX:
        del _BUILT[next(iter(_BUILT))]
    return got[1]


class Solved(NamedTuple):
    """Where a prediction on a frequency mask is solved: ``mask`` (on the union of frequencies),
    the positions ``at`` of those frequencies among the mask's, and the mask's size ``n``."""

    mask: np.ndarray
    at: np.ndarray
    n: int


def solved_at(prob: Problem, fmask) -> Solved:
    """The frequencies of ``fmask`` where some TF has a training point: a prediction on a mask is
    only ever judged on training points (held-out points are judged on every frequency,
    unmasked), so it is solved there only; the others are NaN (:func:`spread`)."""
    fmask = np.asarray(fmask, bool)
    key = ("solved", fmask.tobytes())
    got = prob.counter.points.get(key)
    if got is None:
        trained = np.zeros(len(prob.f), bool)
        for name, ii in prob.idx.items():
            trained[ii[prob.train[name]]] = True
        sub = fmask & trained
        if not sub.any():
            sub = fmask
        got = prob.counter.points[key] = Solved(sub, np.nonzero(sub[fmask])[0], int(fmask.sum()))
    return got


def spread(solved: Solved, cols: dict) -> dict:
    """Responses solved at ``solved.mask`` put at their places on the whole mask (NaN elsewhere)."""
    out = {}
    for k, v in cols.items():
        if isinstance(k, tuple):
            full = np.full(solved.n, np.nan, complex)
            full[solved.at] = v
            v = full
        out[k] = v
    return out


def columns(prob: Problem, stack: Stack, fmask=None) -> dict:
    """Responses of the sensors to every excitation and ground DOF (one solve), at the problem's
    frequencies or those of ``fmask`` (solved at its training points, :func:`solved_at`)."""
    prob.counter.n += 1
    if fmask is None:
        return responses(stack, prob.f, list(prob.sensors), GROUND6)
    sv = solved_at(prob, fmask)
    return spread(sv, responses(stack, prob.f[sv.mask], list(prob.sensors), GROUND6))


def base_columns(prob: Problem, base: Stack, applied, fmask=None) -> dict:
    """:func:`columns` of ``base`` extended by ``applied``, solved once per model and mask (the
    responses a measurement candidate mixes: it changes the measurement, not the solve)."""
    key = (tuple(applied), None if fmask is None else np.asarray(fmask).tobytes())
    got = prob.counter.solved.get(key)
    if got is None:
        if len(prob.counter.solved) > 32:
            prob.counter.solved.clear()
        got = prob.counter.solved[key] = columns(prob, stack_for(base, applied), fmask)
    return got


def predict_on(prob: Problem, stack: Stack, cols: dict, fmask=None) -> Prediction:
    """What a measurement of ``stack`` shows for the problem's TFs, from the responses ``cols``."""
    f = prob.f if fmask is None else prob.f[fmask]
    return Prediction(predict(stack, f, prob.data.names, columns=cols),
                      floor_levels(stack.measurement, prob.data.names))


def solve_predict(prob: Problem, stack: Stack, fmask=None) -> Prediction:
    """:func:`predict_on` after a new solve of ``stack``."""
    return predict_on(prob, stack, columns(prob, stack, fmask), fmask)


class Points(NamedTuple):
    """The points of one TF a residual is taken at: their indices ``at`` into the predicted
    values, the data's weights ``w``, values ``D``, ``|D| + floor`` and where ``|D|`` is resolved."""

    at: np.ndarray
    w: np.ndarray
    D: np.ndarray
    absD: np.ndarray
    resolved: np.ndarray


def points(prob: Problem, which: str = "train", fmask=None) -> dict:
    """TF name -> its :class:`Points` for ``which`` (train/held/all) at ``fmask`` (made once per
    problem, mask and choice: the residual of every candidate evaluation takes them)."""
    key = (which, None if fmask is None else np.asarray(fmask, bool).tobytes())
    got = prob.counter.points.get(key)
    if got is not None:
        return got
    pos = None if fmask is None else np.cumsum(fmask) - 1
    sel = {"train": prob.train, "held": prob.held}.get(which)
    got = {}
    for t in prob.data.tfs:
        m = np.ones(len(t.freq_hz), bool) if sel is None else sel[t.name].copy()
        ii = prob.idx[t.name]
        if fmask is not None:
            m &= fmask[ii]
        at = pos[ii[m]] if fmask is not None else ii[m]
        D = t.values[m]
        fl = prob.floor[t.name]
        got[t.name] = Points(at, prob.w[t.name][m], D, np.abs(D) + fl, np.abs(D) > 10 * fl)
    if len(prob.counter.points) > 64:
        prob.counter.points.clear()
    prob.counter.points[key] = got
    return got


class Group(NamedTuple):
    """The :class:`Points` of several TFs (``names``) laid end to end: each TF's indices ``at``,
    its ``part`` (slice) of the joined arrays, and the joined weights, values, ``|D| + floor``,
    resolution and floors (one residual is then a few array operations, not a few per TF)."""

    names: tuple
    at: tuple
    part: tuple
    counts: np.ndarray
    w: np.ndarray
    D: np.ndarray
    absD: np.ndarray
    resolved: np.ndarray
    floor: np.ndarray


def group(prob: Problem, which: str = "train", fmask=None, names=None) -> Group:
    """The :class:`Group` of the TFs ``names`` (all by default) for ``which`` at ``fmask`` (kept)."""
    pts = points(prob, which, fmask)
    sel = tuple(n for n in pts if names is None or n in names)
    key = ("group", which, None if fmask is None else np.asarray(fmask, bool).tobytes(), sel)
    got = prob.counter.points.get(key)
    if got is None:
        counts = np.array([len(pts[n].at) for n in sel], int)
        ends = np.cumsum(counts)
        part = tuple(slice(int(e - c), int(e)) for c, e in zip(counts, ends))

        def join(f):
            return np.concatenate([f(n) for n in sel]) if sel else np.zeros(0)
        got = Group(sel, tuple(pts[n].at for n in sel), part, counts, join(lambda n: pts[n].w),
                    join(lambda n: pts[n].D), join(lambda n: pts[n].absD), join(lambda n: pts[n].resolved),
                    join(lambda n: np.full(len(pts[n].at), prob.floor[n])))
        prob.counter.points[key] = got
    return got


def residuals(prob: Problem, pred: Prediction, which: str = "train", fmask=None, names=None,
              weight_values=None) -> dict:
    """Per TF: the :class:`Residual` at the chosen points (``which``: train/held/all). The data
    weights are the measurement's own (coherence); the fit weights also down-weight points near
    the model's noise floor, by how far the predicted TF (or ``weight_values``, the TFs of the
    model being extended) lies above it."""
    g = group(prob, which, fmask, names)
    if not g.names:
        return {}
    H = np.concatenate([pred.values[n][at] for n, at in zip(g.names, g.at)])
    w = g.w
    levels = [pred.floors.get(n, 0.0) for n in g.names]
    if any(L > 0 for L in levels):   # incoherent pickup of level L: a random relative error L/|H| (rms L/(sqrt2 |H|))
        s0 = prob.noise_db ** 2
        Hw = H if weight_values is None else np.concatenate([weight_values[n][at] for n, at in zip(g.names, g.at)])
        L = np.repeat(np.asarray(levels, float), g.counts)
        w = np.where(L > 0, w * s0 / (s0 + 0.5 * (20 / np.log(10) * L / np.maximum(np.abs(Hw), 1e-300)) ** 2), w)
    absH = np.abs(H)
    rdb = residual_db(absH + g.floor, g.absD)
    # phase in dB-equivalents (20/ln 10 per radian: the imaginary part of the complex log
    # residual on the same scale), where both magnitudes are resolved
    with np.errstate(invalid="ignore", divide="ignore"):
        ph = np.angle(g.D / np.where(H == 0, 1e-300, H))
    ph = np.where((absH > 10 * g.floor) & g.resolved, ph * 20 / np.log(10), 0.0)
    return {n: Residual(rdb[p], w[p], ph[p], g.w[p]) for n, p in zip(g.names, g.part)}


def vec(res: Residuals) -> np.ndarray:
    """The weighted residual vector (magnitude then phase of each TF) for least squares."""
    if not res:
        return np.zeros(0)
    return np.concatenate([np.concatenate([np.sqrt(w) * r, np.sqrt(w) * p]) for r, w, p, _ in res.values()])


def sum_sq(res: Residuals) -> float:
    """The sum of squares of :func:`vec`."""
    return float(np.sum(vec(res) ** 2))
