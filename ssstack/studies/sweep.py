"""Design studies: parameter sweeps, Monte Carlo tolerance studies and optimization.

A **spec** (TOML) names parameters by their key path in the stack file and how to vary
them, and the metrics to compute for every variant::

    [sweep]
    samples = 200            # Monte Carlo variants (parameters with a distribution)
    seed = 1
    freq_hz = { fmin = 1.0, fmax = 100.0, n = 200 }

    [[parameter]]
    key = "stiffness.compression.k1"      # a number or quantity in the stack file
    scale = { distribution = "normal", sd = 0.1 }       # value * (1 + N(0, 0.1))

    [[parameter]]
    key = "spring[pad11].at[0]"           # a component of a vector; springs by name
    offset = { distribution = "uniform", low = "-1 mm", high = "1 mm" }

    [[metric]]
    name = "f_bounce"
    kind = "mode_frequency"               # the first mode whose label contains `label`
    label = "z bounce"

Parameter changes: ``scale`` (multiplies), ``offset`` (adds, with units) or ``set`` (the
value, with units), each either a fixed number, a ``grid = [...]`` (the variants are the
Cartesian product of all grids) or a distribution (``normal`` with ``sd``, relative for a
scale or absolute for an offset; ``uniform`` with ``low`` and ``high``).

Metrics: ``mode_frequency`` (``label`` contained in the mode's label, or ``starts_with`` its
dominant motion, e.g. ``"z"``; ``nth`` of those, default 0; or ``index``), ``tf_magnitude`` (``tf``, ``at_hz``),
``worst_case`` (sigma_max of ``inputs`` -> ``outputs`` over ``band``), ``hinf`` (the
H-infinity norm of that block by the direct solve on the sweep's grid, refined at its peak),
``noise_rms`` (``sensor``, ``ground``, ``fmin``).

Execution: variants are evaluated in chunks by :func:`evaluate_chunk` — in process by
default, on a local process pool (``workers``), or on a Dask cluster (``scheduler``
address, ``dask.distributed.Client``). Each chunk is evaluated by the same code wherever it
runs, so every backend gives the same table, bit for bit.
"""

from __future__ import annotations

import copy
import itertools
import math
import re
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from ..model import units
from ..model.errors import SsstackError

_NUM = re.compile(r"^\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*(.*?)\s*$")
_VEC = re.compile(r"^\s*\[([^\[\]]*)\]\s*(.*?)\s*$")
_PART = re.compile(r"^([A-Za-z_][A-Za-z0-9_\-]*)(?:\[([^\]]+)\])?(?:\[(\d+)\])?$")


# -- key paths ------------------------------------------------------------------------------

def _locate(data: dict, key: str):
    """(container, index-or-key, component) for a key path like ``spring[pad11].at[0]``.
    A spring's key that comes from its ``[spring_type]`` template is copied into the spring
    first, so that one pad can be changed alone (``spring[pad11].kz.scale``)."""
    parts = key.split(".")
    cur = data
    for k, part in enumerate(parts):
        m = _PART.match(part)
        if not m:
            raise SsstackError(f"parameter key '{key}': cannot read '{part}'")
        name, sel, comp = m.group(1), m.group(2), m.group(3)
        last = k == len(parts) - 1
        if isinstance(cur, dict) and name not in cur and "type" in cur:
            tmpl = data.get("spring_type", {}).get(cur["type"], {})
            if name in tmpl:
                cur[name] = copy.deepcopy(tmpl[name])
        if not isinstance(cur, dict) or name not in cur:
            raise SsstackError(f"parameter key '{key}': no '{name}' in the stack file")
        nxt = cur[name]
        if sel is not None and not sel.isdigit():
            if not isinstance(nxt, list):
                raise SsstackError(f"parameter key '{key}': '{name}' is not an array of tables")
            hits = [t for t in nxt if isinstance(t, dict) and t.get("name") == sel]
            if not hits:
                known = ", ".join(str(t.get("name")) for t in nxt if isinstance(t, dict))
                raise SsstackError(f"parameter key '{key}': no {name} named '{sel}' ({known})")
            nxt = hits[0]
            if last:
                raise SsstackError(f"parameter key '{key}': names a table, not a value")
            cur = nxt
            continue
        if sel is not None:          # a plain index
            comp = sel
        if last:
            return cur, name, (None if comp is None else int(comp))
        if comp is not None:
            raise SsstackError(f"parameter key '{key}': an index only on the last part")
        cur = nxt
    raise SsstackError(f"parameter key '{key}': empty")


def _read_value(v, key):
    """(numbers, unit, is_vector) of a stack-file value: 1.5, "2 in", "[1, 2, 3] in", [1, 2, 3]."""
    if isinstance(v, bool):
        raise SsstackError(f"parameter key '{key}': not a number")
    if isinstance(v, (int, float)):
        return [float(v)], "", False
    if isinstance(v, list) and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
        return [float(x) for x in v], "", True
    if isinstance(v, str):
        m = _VEC.match(v)
        if m:
            try:
                return [float(x) for x in m.group(1).split(",")], m.group(2), True
            except ValueError:
                pass
        m = _NUM.match(v)
        if m and _is_unit(m.group(2)):
            return [float(m.group(1))], m.group(2), False
    raise SsstackError(f"parameter key '{key}': {v!r} is not a number, quantity or vector")


def _is_unit(u: str) -> bool:
    if not u:
        return True
    try:
        units.registry().parse_units(u.replace("^", "**"))
        return True
    except Exception:
        return False


def _write_value(nums, unit, is_vec):
    if is_vec:
        body = ", ".join(repr(x) for x in nums)
        return f"[{body}] {unit}".strip() if unit else [float(x) for x in nums]
    return f"{nums[0]!r} {unit}".strip() if unit else float(nums[0])


def _to_file_unit(value, unit, key):
    """A spec value (number in SI or a quantity string) in the file's ``unit``."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        si = float(value)
    else:
        m = _NUM.match(str(value))
        if not m:
            raise SsstackError(f"parameter '{key}': {value!r} is not a number or quantity")
        ureg = units.registry()
        try:
            si = float(ureg.Quantity(float(m.group(1)), m.group(2) or "").to_base_units().magnitude)
        except Exception:
            raise SsstackError(f"parameter '{key}': unknown unit in {value!r}") from None
    if not unit:
        return si
    ureg = units.registry()
    try:
        return float((si * ureg.Quantity(1.0, unit).to_base_units().units).to(unit).magnitude)
    except Exception:
        raise SsstackError(f"parameter '{key}': cannot convert to the file's unit {unit!r}") from None


def apply_change(data: dict, key: str, how: str, value) -> None:
    """Change the stack-file data in place: ``how`` is scale, offset or set."""
    cont, name, comp = _locate(data, key)
    nums, unit, is_vec = _read_value(cont[name], key)
    idx = range(len(nums)) if comp is None else [comp]
    if comp is not None and not (is_vec and comp < len(nums)):
        raise SsstackError(f"parameter key '{key}': index {comp} out of range")
    for i in idx:
        if how == "scale":
            nums[i] *= float(value)
        elif how == "offset":
            nums[i] += _to_file_unit(value, unit, key) if unit else float(_to_file_unit(value, "", key))
        elif how == "set":
            nums[i] = _to_file_unit(value, unit, key)
        else:
            raise SsstackError(f"parameter '{key}': expected scale, offset or set")
    cont[name] = _write_value(nums, unit, is_vec)


# -- the spec ------------------------------------------------------------------------------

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
    """A sweep or optimization spec (see the module docstring)."""

    parameters: tuple
    metrics: tuple
    freq_hz: np.ndarray
    samples: int = 0
    seed: int = 0
    chunk: int = 50
    objective: dict | None = None
    source: str = ""


def _si(v, key):
    return _to_file_unit(v, "", key)


def read_spec(path_or_name) -> Spec:
    """A spec file, or the name of a bundled spec (``pad-tolerance``, ``pad-layout``)."""
    p = Path(str(path_or_name))
    if not p.exists():
        bundled = resources.files("ssstack").joinpath(f"data/specs/{path_or_name}.toml")
        if not bundled.is_file():
            names = sorted(x.name[:-5] for x in resources.files("ssstack").joinpath("data/specs").iterdir()
                           if x.name.endswith(".toml") and not x.name.startswith("active"))   # not design specs
            raise SsstackError(f"{path_or_name}: no such spec file (bundled specs: {', '.join(names)})")
        text, src = bundled.read_text(encoding="utf-8"), f"specs/{path_or_name}.toml"
    else:
        text, src = p.read_text(encoding="utf-8"), str(p)
    try:
        d = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SsstackError(f"{src}: not valid TOML: {exc}") from None
    head = d.get("sweep", {})
    fr = head.get("freq_hz", {"fmin": 1.0, "fmax": 100.0, "n": 200})
    try:
        f = np.geomspace(float(fr["fmin"]), float(fr["fmax"]), int(fr["n"]))
    except (KeyError, TypeError, ValueError):
        raise SsstackError(f"{src}: sweep.freq_hz must be {{fmin, fmax, n}}") from None
    params = []
    for i, pd in enumerate(d.get("parameter", [])):
        where = f"{src}: parameter[{i}]"
        if "key" not in pd:
            raise SsstackError(f"{where}: missing key")
        hows = [h for h in ("scale", "offset", "set") if h in pd]
        if len(hows) != 1:
            raise SsstackError(f"{where}: give one of scale, offset or set")
        how = hows[0]
        v = pd[how]
        if isinstance(pd["key"], list):
            pd = {**pd, "key": tuple(pd["key"])}
        name = pd.get("name", f"{pd['key']}:{how}" if isinstance(pd["key"], str) else f"{pd['key'][0]}+:{how}")
        if isinstance(v, dict):
            if "grid" in v:
                params.append(Parameter(pd["key"], how, grid=tuple(v["grid"]), name=name))
            elif v.get("distribution") == "normal":
                params.append(Parameter(pd["key"], how, distribution="normal", a=_si(v.get("sd", 0.0), where),
                                        name=name))
            elif v.get("distribution") == "uniform":
                params.append(Parameter(pd["key"], how, distribution="uniform", a=_si(v["low"], where),
                                        b=_si(v["high"], where), name=name))
            elif "bounds" in v:
                lo, hi = (_si(x, where) for x in v["bounds"])
                params.append(Parameter(pd["key"], how, fixed=_si(v.get("start", 0.5 * (lo + hi)), where),
                                        distribution="bounds", a=lo, b=hi, name=name))
            else:
                raise SsstackError(f"{where}: expected grid, a normal or uniform distribution, or bounds")
        else:
            params.append(Parameter(pd["key"], how, fixed=v, name=name))
    metrics = tuple(d.get("metric", []))
    for i, m in enumerate(metrics):
        if "name" not in m or m.get("kind") not in METRICS:
            raise SsstackError(f"{src}: metric[{i}] needs a name and a kind in {', '.join(METRICS)}")
    return Spec(tuple(params), metrics, f, int(head.get("samples", 0)), int(head.get("seed", 0)),
                int(head.get("chunk", 50)), d.get("objective"), src)


def variants(spec: Spec) -> list:
    """Every variant's parameter values (grids crossed, then ``samples`` draws per grid point)."""
    grids = [p for p in spec.parameters if p.grid]
    rand = [p for p in spec.parameters if p.distribution in ("normal", "uniform")]
    rng = np.random.default_rng(spec.seed)
    out = []
    for combo in itertools.product(*[p.grid for p in grids]) if grids else [()]:
        n = spec.samples if rand else 1
        draws = {}
        for p in rand:
            if p.distribution == "normal":
                base = 0.0 if p.how != "scale" else 1.0
                draws[p.name] = base + p.a * rng.standard_normal(n)
            else:
                draws[p.name] = rng.uniform(p.a, p.b, n)
        for k in range(max(n, 1)):
            v = {p.name: g for p, g in zip(grids, combo)}
            for p in rand:
                v[p.name] = float(draws[p.name][k])
            for p in spec.parameters:
                if not p.grid and p.distribution not in ("normal", "uniform"):
                    v[p.name] = p.fixed
            out.append(v)
    return out


# -- metrics -------------------------------------------------------------------------------

def _m_mode(stack, m, f, cache):
    from ..frequency.modes import modes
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
    from ..frequency.solve import frequency_response
    if "frf" not in cache:
        cache["frf"] = frequency_response(stack, f)
    return cache["frf"]


def _m_tf(stack, m, f, cache):
    from ..frequency.solve import frequency_response
    return float(np.abs(frequency_response(stack, [float(m["at_hz"])]).tf(m["tf"])[0]))


def _block(stack, m, f, cache):
    frf = _frf(stack, f, cache)
    ii = [frf.inputs.index(x) for x in m["inputs"]]
    oo = [frf.outputs.index(x) for x in m["outputs"]]
    return frf.values[:, oo][:, :, ii]


def _m_worst(stack, m, f, cache):
    band = m.get("band", [f[0], f[-1]])
    sel = (f >= band[0]) & (f <= band[1])
    s = np.linalg.svd(_block(stack, m, f, cache)[sel], compute_uv=False)[:, 0]
    return float(s.max())


def _m_hinf(stack, m, f, cache):
    from scipy.optimize import minimize_scalar

    from ..frequency.solve import frequency_response
    s = np.linalg.svd(_block(stack, m, f, cache), compute_uv=False)[:, 0]
    k = int(np.argmax(s))
    lo, hi = f[max(k - 1, 0)], f[min(k + 1, len(f) - 1)]

    def neg(x):
        fr = frequency_response(stack, [x])
        ii = [fr.inputs.index(a) for a in m["inputs"]]
        oo = [fr.outputs.index(a) for a in m["outputs"]]
        return -np.linalg.svd(fr.values[0][np.ix_(oo, ii)], compute_uv=False)[0]
    if hi > lo:
        r = minimize_scalar(neg, bounds=(lo, hi), method="bounded", options={"xatol": 1e-6 * lo})
        return float(max(s[k], -r.fun))
    return float(s[k])


def _m_noise(stack, m, f, cache):
    from ..frequency.noise import noise_budget
    fn = f[(f >= float(m.get("fmin", f[0]))) & (f <= min(f[-1], 10.0 if m.get("ground", "nlnm") in ("nlnm", "nhnm") else f[-1]))]
    nb = noise_budget(stack, fn, m.get("ground", "nlnm"))
    return nb.rms(m["sensor"])


METRICS = {"mode_frequency": _m_mode, "tf_magnitude": _m_tf, "worst_case": _m_worst, "hinf": _m_hinf,
           "noise_rms": _m_noise}


def evaluate_chunk(base_data: dict, params: tuple, metrics: tuple, f: np.ndarray, chunk: list) -> list:
    """Metrics of each variant in ``chunk`` (a list of parameter dicts): a plain function of
    its arguments, so it runs the same in process, in a pool or on a Dask worker."""
    from ..io.stackfile import stack_from_dict

    stacks = []
    for v in chunk:
        data = copy.deepcopy(base_data)
        for p in params:
            val = v[p.name]
            if val is not None:
                for key in (p.key if isinstance(p.key, (list, tuple)) else [p.key]):
                    apply_change(data, key, p.how, val)
        try:
            stacks.append(stack_from_dict(data, "variant"))
        except SsstackError as exc:
            raise SsstackError(f"variant {v}: {exc}") from None
    caches = [{} for _ in stacks]
    if any(m["kind"] in ("worst_case", "hinf") for m in metrics):
        for c, frf in zip(caches, batched_frf(stacks, f)):
            c["frf"] = frf
    return [{m["name"]: METRICS[m["kind"]](st, m, f, c) for m in metrics} for st, c in zip(stacks, caches)]


def batched_frf(stacks, f_hz):
    """Direct-solve FRFs of many variants at once: the variants' dynamic stiffness matrices
    (same number of DOFs) are stacked and solved in one batched LAPACK call."""
    from ..frequency.assembly import assemble
    from ..frequency.frf import FRF
    from ..frequency.solve import _units

    f = np.asarray(f_hz, float)
    asms = [assemble(s) for s in stacks]
    n = {a.n for a in asms}
    if len(n) != 1 or {a.exc_names for a in asms}.__len__() != 1:
        from ..frequency.solve import frequency_response
        return [frequency_response(s, f, assembly=a) for s, a in zip(stacks, asms)]
    Z = np.concatenate([a.dynamic_stiffness(f) for a in asms])
    R = np.concatenate([a.excitation_force(f) for a in asms])
    X = np.linalg.solve(Z, R).reshape(len(asms), len(f), Z.shape[1], R.shape[2])
    iw = 2j * np.pi * f
    out = []
    for s, a, x in zip(stacks, asms, X):
        Y = np.einsum("sn,fne->fse", a.S, x) * iw[:, None, None] ** a.sensor_power[None, :, None]
        ou, iu = _units(s)
        out.append(FRF(f, a.sensor_names, a.exc_names, Y, s.name, tuple((t.name, t.sensor, t.excitation)
                                                                         for t in s.tfs), ou, iu))
    return out


# -- running ---------------------------------------------------------------------------------

def _base_data(stack_name: str) -> dict:
    from ..io.examples import example_names, example_path
    p = Path(stack_name)
    if p.exists():
        return tomllib.loads(p.read_text(encoding="utf-8"))
    if stack_name in example_names():
        return tomllib.loads(example_path(stack_name).read_text(encoding="utf-8"))
    raise SsstackError(f"{stack_name}: no such stack file or bundled example")


def sweep(stack_name: str, spec: Spec, *, workers: int = 0, scheduler: str | None = None, progress: bool = False):
    """Run the sweep; returns a pandas DataFrame (one row per variant: parameters, metrics).

    Parameters
    ----------
    workers : int
        0 in process; N > 0 a local process pool of N workers.
    scheduler : str, optional
        A Dask scheduler address (``tcp://host:port``): chunks are submitted with
        ``dask.distributed.Client``.
    """
    import pandas as pd

    base = _base_data(stack_name)
    vs = variants(spec)
    chunks = [vs[i:i + spec.chunk] for i in range(0, len(vs), spec.chunk)]
    args = (base, spec.parameters, spec.metrics, spec.freq_hz)
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(vs), unit="variant")
    results = []
    if scheduler:
        from dask.distributed import Client, as_completed
        with Client(scheduler) as client:
            fut = [client.submit(evaluate_chunk, *args, c, pure=False) for c in chunks]
            done = {}
            for f_ in as_completed(fut):
                done[fut.index(f_)] = f_.result()
                if bar:
                    bar.update(len(done[fut.index(f_)]))
            results = [done[i] for i in range(len(chunks))]
    elif workers and workers > 0:
        from concurrent.futures import ProcessPoolExecutor
        with ProcessPoolExecutor(max_workers=workers) as ex:
            futs = [ex.submit(evaluate_chunk, *args, c) for c in chunks]
            for fu in futs:
                results.append(fu.result())
                if bar:
                    bar.update(len(results[-1]))
    else:
        for c in chunks:
            results.append(evaluate_chunk(*args, c))
            if bar:
                bar.update(len(c))
    if bar:
        bar.close()
    rows = [r for chunk in results for r in chunk]
    table = pd.DataFrame([{**{k: v[k] for k in v}, **r} for v, r in zip(vs, rows)])
    table.attrs["stack"] = stack_name
    return table


def write_table(table, path) -> None:
    """CSV, or Parquet for ``.parquet``; never a partial file."""
    import io as _io

    from ..io.atomic import atomic_write
    path = Path(path)
    if path.suffix == ".parquet":
        buf = _io.BytesIO()
        table.to_parquet(buf, index=False)
        with atomic_write(path, "wb") as fh:
            fh.write(buf.getvalue())
    else:
        with atomic_write(path, encoding="utf-8", newline="") as fh:
            table.to_csv(fh, index=False)


def trend_plot(table, parameter: str, metric: str):
    """A metric against a parameter, one dot per variant."""
    from ..app.plots import _plt
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(table[parameter], table[metric], ".", ms=3)
    ax.set_xlabel(parameter)
    ax.set_ylabel(metric)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig


# -- optimization ------------------------------------------------------------------------------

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


def optimize(stack_name: str, spec: Spec) -> Optimum:
    """Minimise ``[objective].minimize`` (a metric) over the parameters with ``bounds``,
    keeping each ``[objective].no_higher_than`` metric at or below its value for the
    original stack (e.g. the vertical resonances), by SLSQP on the log of the objective."""
    from scipy.optimize import minimize

    obj = spec.objective or {}
    if "minimize" not in obj:
        raise SsstackError(f"{spec.source}: an optimization spec needs [objective] minimize = METRIC")
    free = [p for p in spec.parameters if p.distribution == "bounds"]
    if not free:
        raise SsstackError(f"{spec.source}: no parameter has bounds")
    names = {m["name"] for m in spec.metrics}
    for n in [obj["minimize"], *obj.get("no_higher_than", [])]:
        if n not in names:
            raise SsstackError(f"{spec.source}: objective names an unknown metric '{n}'")
    base = _base_data(stack_name)
    fixed = {p.name: p.fixed for p in spec.parameters if p.distribution != "bounds"}
    count = [0]
    memo = {}

    def metrics_at(x):
        key = tuple(np.round(x, 12))
        if key not in memo:
            v = dict(fixed)
            v.update({p.name: float(xi) for p, xi in zip(free, x)})
            count[0] += 1
            memo[key] = evaluate_chunk(base, spec.parameters, spec.metrics, spec.freq_hz, [v])[0]
        return memo[key]

    x0 = np.array([p.fixed for p in free], float)
    ref = evaluate_chunk(base, tuple(p for p in spec.parameters if p.distribution != "bounds"),
                         spec.metrics, spec.freq_hz, [fixed])[0]
    before = metrics_at(x0)
    scale = np.array([max(abs(p.b - p.a), 1e-12) for p in free])
    cons = [{"type": "ineq", "fun": (lambda z, n=n: 1.0 - metrics_at(x0 + z * scale)[n] / ref[n])}
            for n in obj.get("no_higher_than", [])]
    bounds = [((p.a - x) / s, (p.b - x) / s) for p, x, s in zip(free, x0, scale)]
    res = minimize(lambda z: math.log(max(metrics_at(x0 + z * scale)[obj["minimize"]], 1e-300)), np.zeros(len(free)),
                   method="SLSQP", bounds=bounds, constraints=cons,
                   options={"maxiter": int(obj.get("maxiter", 30)), "eps": 1e-3, "ftol": 1e-6})
    xbest = x0 + res.x * scale
    after = metrics_at(xbest)
    ok = all(after[n] <= ref[n] * (1 + 1e-6) for n in obj.get("no_higher_than", []))
    if not ok:
        raise SsstackError("the optimizer did not satisfy the constraints (a metric rose above the original's)")
    return Optimum({p.name: float(x) for p, x in zip(free, xbest)}, obj["minimize"], before, after, count[0],
                   bool(res.success) and ok)
