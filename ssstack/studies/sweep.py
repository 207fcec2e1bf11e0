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
dominant motion, e.g. ``"z"``; ``nth`` of those, default 0; or ``index``), ``tf_magnitude`` (``tf``, ``at_hz``;
``measured = true``: as a measurement shows it, the stack's ``[[measurement]]`` effects applied),
``worst_case`` (sigma_max of ``inputs`` -> ``outputs`` over ``band``), ``hinf`` (the
H-infinity norm of that block by the direct solve on the sweep's grid, refined at its peak),
``noise_rms`` (``sensor``, ``ground``, ``fmin``).

Execution: variants are evaluated in chunks by :func:`evaluate_chunk` — in process by
default, on a local process pool (``workers``), or on a Dask cluster (``scheduler``
address, ``dask.distributed.Client``). Each chunk is evaluated by the same code wherever it
runs, so every backend gives the same table, bit for bit. The parameters are compiled once
into updates of the nominal stack's assembled matrices (:mod:`.compile`,
:mod:`ssstack.frequency.parametric`) and a chunk's metrics computed in batches
(:mod:`.batch`), its first variant checked against its rebuild from file data; what the
compiled path cannot express is rebuilt from file data for every variant, with one
:class:`SweepFallback` warning.

The parts: :mod:`.keypaths` (key paths and changes), :mod:`.spec` (the spec and its
variants), :mod:`.compile` and :mod:`.batch` (the compiled path), :mod:`.metrics` (metrics and
chunk evaluation), :mod:`.backends` (where chunks
run), :mod:`.optimize` (SLSQP optimization); this module runs a sweep and writes its table.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..frequency.solve import frequency_responses as batched_frf
from .backends import Job, chunks_of, run_chunks
from .batch import ENGINES
from .keypaths import apply_change, stack_data
from ..model.errors import SsstackError
from .metrics import METRICS, check_metrics, compiled_sweep, evaluate_chunk
from .optimize import Optimum, optimize
from .spec import Parameter, Spec, n_variants, read_spec, variant_columns, variants

__all__ = ["METRICS", "Optimum", "Parameter", "Spec", "SweepFallback", "apply_change", "batched_frf", "chunk_size",
           "evaluate_chunk", "optimize", "read_spec", "sweep", "variants", "write_table"]


class SweepFallback(UserWarning):
    """The compiled path cannot express a sweep: every variant is rebuilt from its file data."""


def chunk_size(spec: Spec, n_variants: int, compiled: bool) -> int:
    """Variants per chunk: the spec's ``chunk``, or (``chunk = 0``, the default) an eighth of
    the variants (so that a few workers share them evenly), at most 2000 for the compiled path
    (about a second of work) and 50 for the rebuild; at least 250 for the compiled path (its
    check rebuilds one variant per chunk, the work of some 20 compiled ones)."""
    if spec.chunk > 0:
        return spec.chunk
    eighth = -(-n_variants // 8)
    return max(1, min(2000, max(250, eighth)) if compiled else min(50, eighth))


def sweep(stack_name: str, spec: Spec, *, workers: int = 0, scheduler=None, progress: bool = False,
          path: str = "auto", threads: int = 1, engine: str = "auto"):
    """Run the sweep; returns a pandas DataFrame (one row per variant: parameters, metrics).

    Parameters
    ----------
    stack_name : str
        A stack file or a bundled example.
    spec : Spec
        The sweep spec (:func:`read_spec`).
    workers, scheduler, progress
        Where the chunks run (in process by default, a pool of ``workers``, a Dask
        ``scheduler``: an address or a ``distributed.Client``) and a progress bar:
        :func:`ssstack.studies.backends.run_chunks`.
    path : {"auto", "rebuild"}
        ``"auto"`` compiles the parameters into updates of the assembled matrices
        (:mod:`ssstack.studies.compile`) where it can, warning once (:class:`SweepFallback`)
        where it cannot; ``"rebuild"`` rebuilds every variant from its file data.
    threads : int
        The compiled path's kernel threads over a batch's variants, in each process that
        evaluates chunks (it releases the GIL; the same table bit for bit); 1 by default.
    engine : {"auto", "kernel", "lapack"}
        The compiled path's responses: the bordered-elimination kernel (numba) or numpy's
        LAPACK solve; ``"auto"``: the kernel when numba is installed.

    Returns
    -------
    pandas.DataFrame
        ``attrs``: ``stack``, ``path`` (``compiled``, ``rebuilt`` or ``mixed``),
        ``fallback`` (why the sweep is not compiled, if it is not) and ``compiled_check``
        (the largest relative difference of a metric between the compiled path and the
        rebuild, over the first variant of every chunk).
    """
    import warnings

    import pandas as pd

    if path not in ("auto", "rebuild"):
        raise SsstackError(f"path must be 'auto' or 'rebuild', got {path!r}")
    if engine not in ENGINES:
        raise SsstackError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    if not isinstance(threads, int) or threads < 1:
        raise SsstackError(f"threads must be a whole number >= 1, got {threads!r}")
    base = stack_data(stack_name)
    check_metrics(base, spec, stack_name)
    cols = variant_columns(spec)
    n = n_variants(cols)
    reason = compiled_sweep(base, spec.parameters, spec.metrics, spec.freq_hz) if path == "auto" else "asked to"
    if isinstance(reason, str) and path == "auto":
        warnings.warn(f"{stack_name}: every variant is rebuilt from its file data: {reason}", SweepFallback,
                      stacklevel=2)
        path = "rebuild"
    size = chunk_size(spec, n, path == "auto")
    job = Job(base, spec.parameters, spec.metrics, spec.freq_hz, path, engine, threads)
    results = run_chunks(job, chunks_of(cols, n, size), workers=workers, scheduler=scheduler, progress=progress)
    table = pd.DataFrame({**(cols if n else {}),
                          **{m["name"]: np.concatenate([r.columns[m["name"]] for r in results]) if results
                             else np.zeros(0) for m in spec.metrics}})
    table.attrs["stack"] = stack_name
    paths = {r.path for r in results}
    table.attrs["path"] = paths.pop() if len(paths) == 1 else "mixed"
    table.attrs["fallback"] = reason if isinstance(reason, str) else ""
    checks = [r.check for r in results if r.path == "compiled"]
    table.attrs["compiled_check"] = max(checks) if checks else float("nan")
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
