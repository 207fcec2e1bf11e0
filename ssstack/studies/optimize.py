"""Optimization of a stack's parameters: minimise one metric by SLSQP, keeping others at
or below their values for the original stack."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.errors import SsstackError
from .keypaths import stack_data
from .metrics import check_metrics, evaluate_chunk
from .spec import Spec


@dataclass(frozen=True)
class Optimum:
    """The optimized parameters, the objective and constraint metrics before and after."""

    parameters: dict
    objective: str
    before: dict
    after: dict
    evaluations: int
    success: bool

    def to_json(self):
        return {"parameters": self.parameters, "objective": self.objective, "before": self.before,
                "after": self.after, "evaluations": self.evaluations, "success": self.success}


@dataclass(frozen=True)
class _Problem:
    """What an optimization spec asks: the free parameters (with bounds), the fixed ones,
    the metric to minimise and those that may not rise."""

    free: tuple
    fixed: dict
    minimize: str
    no_higher_than: tuple
    maxiter: int


def _problem(spec: Spec) -> _Problem:
    obj = spec.objective or {}
    if "minimize" not in obj:
        raise SsstackError(f"{spec.source}: an optimization spec needs [objective] minimize = METRIC")
    free = tuple(p for p in spec.parameters if p.distribution == "bounds")
    if not free:
        raise SsstackError(f"{spec.source}: no parameter has bounds")
    names = {m["name"] for m in spec.metrics}
    for n in [obj["minimize"], *obj.get("no_higher_than", [])]:
        if n not in names:
            raise SsstackError(f"{spec.source}: objective names an unknown metric '{n}'")
    fixed = {p.name: p.fixed for p in spec.parameters if p.distribution != "bounds"}
    return _Problem(free, fixed, obj["minimize"], tuple(obj.get("no_higher_than", [])), int(obj.get("maxiter", 30)))


class _Evaluator:
    """The metrics at a point ``x`` of the free parameters, each point evaluated once."""

    def __init__(self, base: dict, spec: Spec, problem: _Problem):
        self.base, self.spec, self.problem = base, spec, problem
        self.memo: dict = {}
        self.count = 0

    def __call__(self, x) -> dict:
        key = tuple(np.round(x, 12))
        if key not in self.memo:
            v = dict(self.problem.fixed)
            v.update({p.name: float(xi) for p, xi in zip(self.problem.free, x)})
            self.count += 1
            self.memo[key] = evaluate_chunk(self.base, self.spec.parameters, self.spec.metrics, self.spec.freq_hz,
                                            [v])[0]
        return self.memo[key]


class _Scaled:
    """The free parameters as ``x0 + z * scale`` (z of order one for SLSQP), and the
    objective and constraint functions of ``z``."""

    def __init__(self, metrics: _Evaluator, x0: np.ndarray, scale: np.ndarray, ref: dict):
        self.metrics, self.x0, self.scale, self.ref = metrics, x0, scale, ref

    def x(self, z) -> np.ndarray:
        return self.x0 + z * self.scale

    def objective(self, z) -> float:
        return math.log(max(self.metrics(self.x(z))[self.metrics.problem.minimize], 1e-300))

    def margin(self, z, name: str) -> float:
        """>= 0 while metric ``name`` is no higher than for the original stack."""
        return 1.0 - self.metrics(self.x(z))[name] / self.ref[name]


def optimize(stack_name: str, spec: Spec) -> Optimum:
    """Minimise ``[objective].minimize`` (a metric) over the parameters with ``bounds``,
    keeping each ``[objective].no_higher_than`` metric at or below its value for the
    original stack (e.g. the vertical resonances), by SLSQP on the log of the objective.

    Parameters
    ----------
    stack_name : str
        A stack file or a bundled example.
    spec : Spec
        An optimization spec (:func:`ssstack.studies.spec.read_spec`).

    Returns
    -------
    Optimum

    Raises
    ------
    SsstackError
        If the spec is not an optimization spec, or the constraints are not met.
    """
    from scipy.optimize import minimize

    problem = _problem(spec)
    base = stack_data(stack_name)
    check_metrics(base, spec, stack_name)
    metrics = _Evaluator(base, spec, problem)
    free = problem.free
    x0 = np.array([p.fixed for p in free], float)
    ref = evaluate_chunk(base, tuple(p for p in spec.parameters if p.distribution != "bounds"),
                         spec.metrics, spec.freq_hz, [problem.fixed])[0]
    before = metrics(x0)
    scale = np.array([max(abs(p.b - p.a), 1e-12) for p in free])
    scaled = _Scaled(metrics, x0, scale, ref)
    cons = [{"type": "ineq", "fun": scaled.margin, "args": (n,)} for n in problem.no_higher_than]
    bounds = [((p.a - x) / s, (p.b - x) / s) for p, x, s in zip(free, x0, scale)]
    res = minimize(scaled.objective, np.zeros(len(free)), method="SLSQP", bounds=bounds, constraints=cons,
                   options={"maxiter": problem.maxiter, "eps": 1e-3, "ftol": 1e-6})
    xbest = scaled.x(res.x)
    after = metrics(xbest)
    ok = all(after[n] <= ref[n] * (1 + 1e-6) for n in problem.no_higher_than)
    if not ok:
        raise SsstackError("the optimizer did not satisfy the constraints (a metric rose above the original's)")
    return Optimum({p.name: float(x) for p, x in zip(free, xbest)}, problem.minimize, before, after, metrics.count,
                   bool(res.success) and ok)
