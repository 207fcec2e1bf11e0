"""Stacks whose table, complex and loss-factor springs are replaced by passive rational fits.

A frequency table, a complex constant or a constant loss factor has no exact
finite-dimensional realization (a constant loss factor is not even causal). To
realize such a stack, each distinct stiffness is fitted once by
:func:`elastomers.fitting.fit_stiffness` — passive and stable, proved — and the
stack is rebuilt with the fits; the fits' errors are reported with the result.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from elastomers.fitting import FitResult, fit_stiffness
from elastomers.models import Constant, FourPole, FrequencyTable
from elastomers.rational import RationalStiffness

from ..model.stack import Axis, Stack


@dataclass(frozen=True)
class SpringFit:
    """One fitted stiffness and where it is used."""

    used_by: tuple          # ("spring.axis", ...)
    source: str             # what was fitted, e.g. "table (11 rows) x (1 + 0.1i)"
    result: FitResult


def _needs_fit(axis: Axis) -> bool:
    m = axis.stiffness
    if axis.loss_factor:
        return True
    if isinstance(m, Constant):
        return m.value.imag != 0
    return not isinstance(m, (FourPole, RationalStiffness))


def _target(axis: Axis, fmin: float, fmax: float):
    m = axis.stiffness
    if isinstance(m, FrequencyTable):
        # the rows and a dense grid of the interpolated table: the stiffness the direct
        # solve uses between rows too
        rows = np.asarray(m.freq_hz)
        f = np.concatenate([rows[(rows >= fmin) & (rows <= fmax)], np.logspace(np.log10(fmin), np.log10(fmax), 80)])
        if rows[0] == 0:
            f = np.concatenate([[0.0], f])
        f = np.unique(f)
        what = f"table ({len(m.freq_hz)} rows)"
    else:
        f = np.logspace(np.log10(fmin), np.log10(fmax), 60)
        what = f"{m.kind} {complex(m.dc()):.4g}"
    K = m.at(f) * (1 + 1j * axis.loss_factor)
    if axis.loss_factor:
        what += f" x (1 + {axis.loss_factor:g} i)"
    return f, K, what


def fit_springs(stack: Stack, *, order: int | None = None, tol: float | None = None, method: str = "vf",
                fmin: float = 0.01, fmax: float = 1000.0) -> tuple[Stack, tuple[SpringFit, ...]]:
    """The stack with every non-realizable spring axis replaced by a passive rational fit.

    Tables are fitted at their rows and 80 log-spaced points of ``[fmin, fmax]`` (and
    0 Hz), i.e. the linearly interpolated stiffness the direct solve uses; complex
    constants and loss factors at 60 log-spaced points of the band. Identical stiffnesses share one fit.

    Returns
    -------
    (Stack, tuple of SpringFit)
    """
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
                f, K, what = _target(a, fmin, fmax)
                if order is None and tol is None:
                    res = fit_stiffness(f, K, tol=0.05, method=method)
                else:
                    res = fit_stiffness(f, K, order=order, tol=tol, method=method)
                cache[key] = (res, what)
                used[key] = []
            used[key].append(f"{s.name}.{'xyz'[j]}")
            axes.append(Axis(cache[key][0].model, a.damping, 0.0))
        springs.append(replace(s, axes=tuple(axes)))
    fits = tuple(SpringFit(tuple(used[k]), cache[k][1], cache[k][0]) for k in cache)
    return replace(stack, springs=tuple(springs)), fits
