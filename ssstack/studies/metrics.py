"""The metrics of a sweep, and the evaluation of a chunk of variants.

Each metric is a function ``(stack, metric table, frequencies, cache) -> float``; the
cache holds what several metrics of one variant share (its modes, its FRF on the
sweep's grid, its assembly).
"""

from __future__ import annotations

import copy
from typing import NamedTuple

import numpy as np

from ..diagnosis.predict import predict
from ..frequency.assembly import assemble
from ..frequency.modes import modes
from ..frequency.noise import noise_budget
from ..frequency.peaks import peak_gain, sigma_max
from ..frequency.solve import frequency_response, frequency_responses
from ..io.stackfile import stack_from_dict
from ..model.errors import SsstackError
from .batch import Plan, evaluate_compiled
from .compile import Refused, compile_sweep
from .flexible_metrics import body_mode, rigid_ratio
from .keypaths import apply_change


def _m_mode(stack, m, f, cache):
    if "modes" not in cache:
        cache["modes"] = modes(stack).table()
    t = cache["modes"]
    if "index" in m:
        return float(t[int(m["index"])]["frequency_hz"])
    if "starts_with" in m:      # e.g. "z": every mode whose largest motion is vertical
        hits = [r for r in t if r["label"].startswith(m["starts_with"])]
    else:
        hits = [r for r in t if m["label"] in r["label"]]
    nth = int(m.get("nth", 0))
    if len(hits) <= nth:
        raise SsstackError(f"metric '{m['name']}': no mode labelled '{m.get('label', m.get('starts_with'))}' "
                           f"(number {nth})")
    return float(hits[nth]["frequency_hz"])


def _frf(stack, f, cache):
    if "frf" not in cache:
        cache["frf"] = frequency_response(stack, f, assembly=_assembly(stack, cache))
    return cache["frf"]


def _assembly(stack, cache):
    if "assembly" not in cache:
        cache["assembly"] = assemble(stack)
    return cache["assembly"]


def _m_tf(stack, m, f, cache):
    at = [float(m["at_hz"])]
    if m.get("measured", False):        # as a measurement shows it: the [[measurement]] effects applied
        t = stack.resolve_tf(m["tf"])
        name = f"{t.sensor}/{t.excitation}"
        return float(np.abs(predict(stack, np.array(at), [name])[name][0]))
    frf = frequency_response(stack, at, assembly=_assembly(stack, cache))
    return float(np.abs(frf.tf(m["tf"])[0]))


def _m_worst(stack, m, f, cache):
    band = m.get("band", [f[0], f[-1]])
    sel = (f >= band[0]) & (f <= band[1])
    return float(sigma_max(_frf(stack, f, cache), m["inputs"], m["outputs"])[sel].max())


def _m_hinf(stack, m, f, cache):
    return peak_gain(stack, f, m["inputs"], m["outputs"], frf=_frf(stack, f, cache),
                     assembly=_assembly(stack, cache)).value


def _m_noise(stack, m, f, cache):
    top = 10.0 if m.get("ground", "nlnm") in ("nlnm", "nhnm") else f[-1]
    fn = f[(f >= float(m.get("fmin", f[0]))) & (f <= min(f[-1], top))]
    nb = noise_budget(stack, fn, m.get("ground", "nlnm"))
    return nb.rms(m["sensor"])


METRICS = {"mode_frequency": _m_mode, "tf_magnitude": _m_tf, "worst_case": _m_worst, "hinf": _m_hinf,
           "noise_rms": _m_noise, "body_mode": body_mode, "rigid_ratio": rigid_ratio}


def variant_stack(base_data: dict, params: tuple, v: dict):
    """The stack of one variant: ``base_data`` with the parameter values ``v`` applied."""
    data = copy.deepcopy(base_data)
    for p in params:
        val = v[p.name]
        if val is not None:
            for key in (p.key if isinstance(p.key, (list, tuple)) else [p.key]):
                apply_change(data, key, p.how, val)
    try:
        return stack_from_dict(data, "variant")
    except SsstackError as exc:
        raise SsstackError(f"variant {v}: {exc}") from None


def rebuild_chunk(base_data: dict, params: tuple, metrics: tuple, f: np.ndarray, chunk: list) -> list:
    """Metrics of each variant in ``chunk``, every variant rebuilt from its file data: its
    stack read, assembled and solved (the FRFs of a chunk together, by
    :func:`ssstack.frequency.solve.frequency_responses`)."""
    stacks = [variant_stack(base_data, params, v) for v in chunk]
    caches = [{} for _ in stacks]
    if any(m["kind"] in ("worst_case", "hinf") for m in metrics):
        asms = [_assembly(st, c) for st, c in zip(stacks, caches)]
        for c, frf in zip(caches, frequency_responses(stacks, f, assemblies=asms)):
            c["frf"] = frf
    return [{m["name"]: METRICS[m["kind"]](st, m, f, c) for m in metrics} for st, c in zip(stacks, caches)]


#: Largest relative difference of a metric between the compiled path and the rebuild (checked
#: on the first variant of every chunk) before the chunk is rebuilt instead.
CHECK_RTOL = 1e-8

_COMPILED: dict = {}


def compiled_sweep(base_data: dict, params: tuple, metrics: tuple, f: np.ndarray):
    """``(CompiledSweep, Plan)`` of a sweep, made once per process (cached), or the reason
    (a str) why the compiled path cannot express it."""
    key = repr((base_data, params, metrics, np.asarray(f).tobytes()))
    if key not in _COMPILED:
        try:
            c = compile_sweep(base_data, params, metrics)
            _COMPILED[key] = (c, Plan(c.stack, metrics, np.asarray(f, float)))
        except Refused as exc:
            _COMPILED[key] = str(exc)
        while len(_COMPILED) > 4:
            _COMPILED.pop(next(iter(_COMPILED)))
    return _COMPILED[key]


class ChunkResult(NamedTuple):
    """A chunk's metrics (``columns``: {name: (n_variants,) float array}), how they were
    computed (``"compiled"`` or ``"rebuilt"``) and, for the compiled path, the largest relative
    difference of a metric from the rebuild on the chunk's first variant."""

    columns: dict
    path: str
    check: float

    @property
    def rows(self) -> list:
        """The metrics as a list of dicts, one per variant."""
        return [dict(zip(self.columns, map(float, vals))) for vals in zip(*self.columns.values())]

    @property
    def n_variants(self) -> int:
        return len(next(iter(self.columns.values()))) if self.columns else 0


def _columns(rows: list, metrics: tuple) -> dict:
    return {m["name"]: np.array([r[m["name"]] for r in rows], dtype=float) for m in metrics}


def _relative(a: dict, b: dict) -> float:
    return max((abs(a[k] - b[k]) / max(abs(b[k]), 1e-300) for k in b), default=0.0)


def evaluate_chunk_checked(base_data: dict, params: tuple, metrics: tuple, f: np.ndarray, chunk: list,
                           path: str = "auto", *, engine: str = "auto", threads: int = 1) -> ChunkResult:
    """:func:`evaluate_chunk` with how it was done (:class:`ChunkResult`). ``path="auto"``
    compiles the sweep into updates of the assembled matrices
    (:mod:`ssstack.studies.compile`) where it can, and checks each chunk's first variant
    against its rebuild (a chunk of one variant is rebuilt: its check would be the rebuild);
    ``"rebuild"`` rebuilds every variant from its file data. ``engine`` and ``threads``: the
    compiled path's responses (:func:`ssstack.studies.batch.evaluate_compiled`)."""
    comp = compiled_sweep(base_data, params, metrics, f) if path == "auto" and len(chunk) > 1 else "not asked"
    def rebuilt(check=float("nan")):
        return ChunkResult(_columns(rebuild_chunk(base_data, params, metrics, f, chunk), metrics), "rebuilt", check)

    if isinstance(comp, str):
        return rebuilt()
    cols = evaluate_compiled(comp[0], comp[1], params, chunk, engine=engine, threads=threads)
    if cols is None:
        return rebuilt()
    ref = rebuild_chunk(base_data, params, metrics, f, chunk[:1])[0]
    check = _relative({k: float(v[0]) for k, v in cols.items()}, ref)
    if not check <= CHECK_RTOL:
        return rebuilt(check)
    return ChunkResult(cols, "compiled", check)


def evaluate_chunk(base_data: dict, params: tuple, metrics: tuple, f: np.ndarray, chunk: list,
                   path: str = "auto") -> list:
    """Metrics of each variant in ``chunk`` (a list of parameter dicts): a plain function of
    its arguments, so it runs the same in process, in a pool or on a Dask worker.

    By default the sweep is compiled into updates of the nominal stack's assembled matrices
    and each chunk evaluated in batches (:func:`ssstack.studies.batch.evaluate_compiled`);
    a sweep the compiled path cannot express, and ``path="rebuild"``, rebuild every variant
    from its file data (:func:`rebuild_chunk`).
    """
    return evaluate_chunk_checked(base_data, params, metrics, f, chunk, path).rows


def check_metrics(base_data: dict, spec, stack_name: str) -> None:
    """Refuse a spec whose metrics name excitations, sensors or TFs the stack does not have
    (a spec written for another stack), naming the spec file, the metric and what exists."""
    stack = stack_from_dict(base_data, stack_name)
    have = {"excitation": [e.name for e in stack.excitations], "sensor": [x.name for x in stack.sensors]}
    for m in spec.metrics:
        need = [("excitation", x) for x in m.get("inputs", ())] + [("sensor", x) for x in m.get("outputs", ())]
        if "sensor" in m:
            need.append(("sensor", m["sensor"]))
        for what, name in need:
            if name not in have[what]:
                where = f" ({stack_name})" if stack_name != stack.name else ""
                raise SsstackError(f"{spec.source}: metric '{m['name']}': no {what} '{name}' in stack "
                                   f"'{stack.name}'{where} ({what}s: {', '.join(have[what])}); is the spec "
                                   "written for another stack?")
        if "tf" in m:
            try:
                stack.resolve_tf(m["tf"])
            except SsstackError as exc:
                raise SsstackError(f"{spec.source}: metric '{m['name']}': {exc}") from None
