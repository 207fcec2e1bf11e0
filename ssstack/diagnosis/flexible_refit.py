r"""The flexible body model as the alternative to a fitted internal resonance (``diagnose --flexible``).

An ``internal_resonance`` finding in a stack with flexible bodies (a shape and a material: a
``flexible`` table) says that the bodies' finite-element modes do not sit where the data's do.
Instead of a lumped modal mass on a spring, the alternative refits a body's own model: its Young's
modulus (a scale ``s`` on ``E``: every free-free frequency times ``sqrt(s)``, the shapes unchanged,
so one finite-element solve serves every trial) and its modal damping, with the finding's effect
taken out and the diagnosis's other findings kept. Both models are judged on the same held-out
frequencies as the diagnosis itself; the gain is the internal-resonance extension's held-out error
minus the refitted flexible model's (positive: the flexible model explains the data better, with
its two parameters against the resonance's three or more).

Every flexible body of the stack is refitted in turn (the finding's own first), each from its best
start, and the best on the held-out frequencies kept: a diagnosis may hang a mislocated body mode on
a neighbouring body, whose pads see it too (a start's cost alone does not tell which body: its basin
may be elsewhere).
In a stack with no flexible body the finding gets a note instead (give the body a ``flexible``
table to try it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import least_squares

from ..model.stack import Stack
from .problem import Problem, residuals, solve_predict, stack_for, vec
from .selection import error_db

#: The E scale is searched within this factor either way of the stack's (free-free frequencies within
#: its square root, 2.4x: beyond, the finding is not a mislocated body mode).
E_RANGE = 6.0
#: Frequencies the fit solves at (a subset of the data's, spread evenly over their union); the errors
#: reported are on every held-out frequency.
FIT_POINTS = 300


@dataclass(frozen=True, eq=False)
class FlexibleRefit:
    """One internal-resonance finding against its body's refitted flexible model.

    Attributes
    ----------
    finding : index of the finding in the diagnosis
    finding_body : the finding's body
    body : the flexible body refitted (of those tried, the finding's first, the best on held-out data)
    finding_hz : the finding's frequency
    E_pa, E_scale : the refitted Young's modulus and its ratio to the stack's
    damping : the refitted modal damping, ``("damping_ratio" | "eta", value)``
    error_resonance_db : held-out RMS error (dB) of the diagnosis's extended model (with the resonance)
    error_flexible_db : the same of the refitted flexible model (the resonance taken out)
    gain_db : ``error_resonance_db - error_flexible_db``
    nearest_mode_hz : the refitted body's free-free mode nearest the finding
    stack : the extended stack with the refitted body in place of the resonance
    note : what was done or why not
    """

    finding: int
    finding_body: str
    body: str
    finding_hz: float
    E_pa: float | None
    E_scale: float | None
    damping: tuple | None
    error_resonance_db: float
    error_flexible_db: float | None
    gain_db: float | None
    nearest_mode_hz: float | None
    stack: Stack | None
    note: str

    def to_json(self, stack_path=None) -> dict:
        out = {"finding": self.finding, "finding_body": self.finding_body, "body": self.body,
               "finding_hz": self.finding_hz, "note": self.note,
               "error_resonance_db": self.error_resonance_db}
        if self.stack is not None:
            out.update({"E_pa": self.E_pa, "E_scale": self.E_scale, self.damping[0]: self.damping[1],
                        "error_flexible_db": self.error_flexible_db, "gain_db": self.gain_db,
                        "nearest_free_mode_hz": self.nearest_mode_hz, "extended_stack": stack_path})
        return out


def with_material(stack: Stack, body: str, scale: float, damping: float) -> Stack:
    """``stack`` with ``body``'s E times ``scale`` (its cut-off times ``sqrt(scale)``: the same modes kept,
    the finite elements not solved again) and its modal damping (the kind it has) set to ``damping``."""
    b = stack.body(body)
    fl = b.flexible
    kind = "eta" if fl.eta else "damping_ratio"
    nb = replace(b, flexible=replace(fl, E=fl.E * scale, fmax=fl.fmax * math.sqrt(scale), **{kind: damping}))
    return replace(stack, bodies=tuple(nb if x.name == body else x for x in stack.bodies))


def _fit_mask(prob: Problem) -> np.ndarray:
    n = len(prob.f)
    m = np.zeros(n, bool)
    m[np.unique(np.round(np.linspace(0, n - 1, min(n, FIT_POINTS))).astype(int))] = True
    return m


def _starts(stack: Stack, body: str, fhz: float) -> list[float]:
    """Log E scales that put one of the body's free modes near the finding (the four nearest), and 0."""
    f = stack.body(body).free_modes().frequency_hz
    near = f[np.argsort(np.abs(np.log(f / fhz)))[:4]]
    s = [2 * math.log(fhz / x) for x in near if abs(2 * math.log(fhz / x)) < math.log(E_RANGE)]
    return [0.0] + s


class _Objective:
    """The weighted training residual of ``stack`` with ``body``'s log E scale and log modal damping ``x``,
    extended by ``others``, at :data:`FIT_POINTS` frequencies."""

    def __init__(self, prob: Problem, stack: Stack, body: str, others: list):
        self.prob, self.stack, self.body, self.others = prob, stack, body, others
        fl = stack.body(body).flexible
        self.d0 = (fl.eta or fl.damping_ratio) or 0.01
        self.mask = _fit_mask(prob)

    def build(self, x) -> Stack:
        return stack_for(with_material(self.stack, self.body, math.exp(x[0]), math.exp(x[1])), self.others)

    def __call__(self, x) -> np.ndarray:
        return vec(residuals(self.prob, solve_predict(self.prob, self.build(x), self.mask), "train", self.mask))

    def best_start(self, fhz: float) -> tuple[float, np.ndarray]:
        """The lowest training cost over :func:`_starts`, and its start."""
        starts = [np.array([s, math.log(self.d0)]) for s in _starts(self.stack, self.body, fhz)]
        costs = [float(np.sum(self(x) ** 2)) for x in starts]
        k = int(np.argmin(costs))
        return costs[k], starts[k]


def refit_body(obj: _Objective, x0: np.ndarray):
    """Least squares of the body's log E scale and log modal damping from ``x0``.

    Returns
    -------
    (scale, damping, Stack)
        The refitted values and the extended stack.
    """
    d0 = obj.d0
    lo = np.array([-math.log(E_RANGE), math.log(d0) - math.log(100.0)])
    hi = np.array([math.log(E_RANGE), math.log(max(min(0.5, 100.0 * d0), 2.0 * d0))])
    sol = least_squares(obj, np.clip(x0, lo + 1e-9, hi - 1e-9), bounds=(lo, hi), x_scale=1.0, diff_step=1e-4,
                        xtol=1e-6, max_nfev=30)
    return math.exp(sol.x[0]), math.exp(sol.x[1]), obj.build(sol.x)


def flexible_refits(prob: Problem, stack: Stack, findings, error_resonance_db: float) -> list[FlexibleRefit]:
    """:class:`FlexibleRefit` of every ``internal_resonance`` finding of a diagnosis of ``stack`` on ``prob``.

    Parameters
    ----------
    prob : Problem
        The diagnosis's problem (its data, split and noise).
    stack : Stack
        The model the diagnosis started from.
    findings : sequence of Finding
        The diagnosis's findings, in order.
    error_resonance_db : float
        The diagnosis's held-out error after its findings.
    """
    out = []
    effects = [f.effect for f in findings]
    flexible = [b.name for b in stack.bodies if b.flexible is not None]
    for k, f in enumerate(findings):
        name = f.parameters.get("body") if f.cause == "internal_resonance" else None
        if name is None or name not in {b.name for b in stack.bodies}:
            continue
        fhz = float(f.parameters["frequency_hz"])
        if not flexible:
            out.append(FlexibleRefit(k, name, name, fhz, None, None, None, error_resonance_db, None, None, None,
                                     None, "every body is rigid in the model: give the body a flexible table "
                                     "(E, nu) to refit its own modes instead"))
            continue
        tries = []
        for body in sorted(flexible, key=lambda b: b != name):        # the finding's own body first
            obj = _Objective(prob, stack, body, effects[:k] + effects[k + 1:])
            scale, damping, alt = refit_body(obj, obj.best_start(fhz)[1])
            tries.append((error_db(residuals(prob, solve_predict(prob, alt), "held")), body, scale, damping, alt))
        err, body, scale, damping, alt = min(tries, key=lambda t: t[0])
        fl = alt.body(body).flexible
        fm = alt.body(body).free_modes().frequency_hz
        gain = error_resonance_db - err
        note = (f"the refitted flexible {body} explains the data {'better' if gain > 0 else 'worse'} than the "
                f"internal resonance on {name} ({gain:+.3f} dB held-out; flexible bodies refitted: "
                f"{', '.join(t[1] for t in tries)})")
        out.append(FlexibleRefit(k, name, body, fhz, fl.E, scale, ("eta" if fl.eta else "damping_ratio", damping),
                                 error_resonance_db, err, gain, float(fm[np.argmin(np.abs(fm - fhz))]), alt, note))
    return out
