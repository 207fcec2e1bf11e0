"""Sweep and optimization specs: reading the TOML, and the variants it describes.

See :mod:`ssstack.studies.sweep` for the format. A parameter changes one or several key
paths (:mod:`ssstack.studies.keypaths`) by a fixed value, a grid, a Monte Carlo
distribution or (for an optimization) within bounds.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from ..model import units
from ..io.atomic import parse_toml, read_text
from ..model.errors import SsstackError
from .metrics import METRICS

_RANDOM = ("normal", "uniform")


@dataclass(frozen=True)
class Parameter:
    key: str
    how: str            # scale | offset | set
    fixed: object = None
    grid: tuple = ()
    distribution: str = ""
    a: float = 0.0      # sd, or low
    b: float = 0.0      # high
    name: str = ""


@dataclass(frozen=True)
class Spec:
    """A sweep or optimization spec (see :mod:`ssstack.studies.sweep`)."""

    parameters: tuple
    metrics: tuple
    freq_hz: np.ndarray
    samples: int = 0
    seed: int = 0
    chunk: int = 0          # variants per chunk; 0: chosen by the sweep (sweep.chunk_size)
    objective: dict | None = None
    source: str = ""


def _si(v, where):
    return units.quantity(v, None, where, _error)


def _error(where: str, message: str) -> SsstackError:
    return SsstackError(f"{where}: {message}")


def _spec_text(path_or_name) -> tuple[str, str]:
    """(TOML text, source label) of a spec file or a bundled spec."""
    p = Path(str(path_or_name))
    if p.exists():
        return read_text(p), str(p)
    bundled = resources.files("ssstack").joinpath(f"data/specs/{path_or_name}.toml")
    if not bundled.is_file():
        names = sorted(x.name[:-5] for x in resources.files("ssstack").joinpath("data/specs").iterdir()
                       if x.name.endswith(".toml") and not x.name.startswith("active"))   # not design specs
        raise SsstackError(f"{path_or_name}: no such spec file (bundled specs: {', '.join(names)})")
    return bundled.read_text(encoding="utf-8"), f"specs/{path_or_name}.toml"


def _frequencies(head: dict, src: str) -> np.ndarray:
    fr = head.get("freq_hz", {"fmin": 1.0, "fmax": 100.0, "n": 200})
    try:
        return np.geomspace(float(fr["fmin"]), float(fr["fmax"]), int(fr["n"]))
    except (KeyError, TypeError, ValueError):
        raise SsstackError(f"{src}: sweep.freq_hz must be {{fmin, fmax, n}}") from None


def _varied(key, how: str, v: dict, name: str, where: str) -> Parameter:
    """A parameter given as a table: a grid, a distribution or bounds."""
    if "grid" in v:
        return Parameter(key, how, grid=tuple(v["grid"]), name=name)
    if v.get("distribution") == "normal":
        return Parameter(key, how, distribution="normal", a=_si(v.get("sd", 0.0), where), name=name)
    if v.get("distribution") == "uniform":
        return Parameter(key, how, distribution="uniform", a=_si(v["low"], where), b=_si(v["high"], where),
                         name=name)
    if "bounds" in v:
        lo, hi = (_si(x, where) for x in v["bounds"])
        return Parameter(key, how, fixed=_si(v.get("start", 0.5 * (lo + hi)), where), distribution="bounds",
                         a=lo, b=hi, name=name)
    raise SsstackError(f"{where}: expected grid, a normal or uniform distribution, or bounds")


def _parameter(pd: dict, where: str) -> Parameter:
    if "key" not in pd:
        raise SsstackError(f"{where}: missing key")
    hows = [h for h in ("scale", "offset", "set") if h in pd]
    if len(hows) != 1:
        raise SsstackError(f"{where}: give one of scale, offset or set")
    how = hows[0]
    key = tuple(pd["key"]) if isinstance(pd["key"], list) else pd["key"]
    name = pd.get("name", f"{key}:{how}" if isinstance(key, str) else f"{key[0]}+:{how}")
    if isinstance(pd[how], dict):
        return _varied(key, how, pd[how], name, where)
    return Parameter(key, how, fixed=pd[how], name=name)


def read_spec(path_or_name) -> Spec:
    """A spec file, or the name of a bundled spec (``pad-tolerance``, ``pad-layout``).

    Parameters
    ----------
    path_or_name : str or Path

    Returns
    -------
    Spec

    Raises
    ------
    SsstackError
        If the spec cannot be found or is not valid.
    """
    text, src = _spec_text(path_or_name)
    d = parse_toml(text, src)
    head = d.get("sweep", {})
    f = _frequencies(head, src)
    params = [_parameter(pd, f"{src}: parameter[{i}]") for i, pd in enumerate(d.get("parameter", []))]
    metrics = tuple(d.get("metric", []))
    for i, m in enumerate(metrics):
        if "name" not in m or m.get("kind") not in METRICS:
            raise SsstackError(f"{src}: metric[{i}] needs a name and a kind in {', '.join(METRICS)}")
    return Spec(tuple(params), metrics, f, int(head.get("samples", 0)), int(head.get("seed", 0)),
                int(head.get("chunk", 0)), d.get("objective"), src)


def _draws(rand: list, n: int, rng) -> dict:
    draws = {}
    for p in rand:
        if p.distribution == "normal":
            base = 0.0 if p.how != "scale" else 1.0
            draws[p.name] = base + p.a * rng.standard_normal(n)
        else:
            draws[p.name] = rng.uniform(p.a, p.b, n)
    return draws


def variant_columns(spec: Spec) -> dict:
    """Every variant's parameter values as columns: {parameter name: values, one per variant}
    (grids crossed, then ``samples`` draws per grid point), the values of :func:`variants`
    without a dict per variant: a float array for a drawn parameter, a list for a grid or a
    fixed value (any type)."""
    grids = [p for p in spec.parameters if p.grid]
    rand = [p for p in spec.parameters if p.distribution in _RANDOM]
    fixed = {p.name: p.fixed for p in spec.parameters if not p.grid and p.distribution not in _RANDOM}
    rng = np.random.default_rng(spec.seed)
    names = [p.name for p in grids] + [p.name for p in rand] + list(fixed)
    parts = [[] for _ in names]          # by position (a repeated name: the last one, as in a dict)
    for combo in itertools.product(*[p.grid for p in grids]) if grids else [()]:
        n = spec.samples if rand else 1
        draws = _draws(rand, n, rng)
        values = [[g] * n for g in combo] + [[draws[p.name]] for p in rand] + [[x] * n for x in fixed.values()]
        for col, vals in zip(parts, values):
            col += vals
    drawn = range(len(grids), len(grids) + len(rand))
    return dict(zip(names, [(np.concatenate(c) if c else np.zeros(0)) if i in drawn else c
                            for i, c in enumerate(parts)]))


def n_variants(columns: dict) -> int:
    """The number of variants of :func:`variant_columns` (1 for a spec without parameters)."""
    return len(next(iter(columns.values()))) if columns else 1


def column_rows(columns: dict, start: int = 0, stop: int | None = None) -> list:
    """The variants ``start:stop`` of :func:`variant_columns` as parameter dicts (drawn values
    as Python floats)."""
    stop = n_variants(columns) if stop is None else stop
    if not columns:
        return [{} for _ in range(start, stop)]
    names = list(columns)
    cols = [c[start:stop].tolist() if isinstance(c, np.ndarray) else c[start:stop] for c in columns.values()]
    return [dict(zip(names, row)) for row in zip(*cols)]


def variants(spec: Spec) -> list:
    """Every variant's parameter values (grids crossed, then ``samples`` draws per grid point)."""
    return column_rows(variant_columns(spec))
