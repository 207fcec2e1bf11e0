"""Sweeps: variants per second of 40m-cubes at 200 frequencies, in one run (issue #23).

* in process, compiled (each parameter compiled once into an update of the assembled
  matrices; a chunk built as nominal + updates, its responses ``S Z^-1 R`` by bordered
  elimination in the numba kernel of ``reduction.bordered``, or batched LAPACK solves without
  numba), and the rebuild path (every variant's stack file rebuilt, assembled and solved);
* a naive loop of single-variant direct solves (file data changed, stack read, solved);
* on a local Dask cluster with 1 and 2 workers (started here), compiled.

The variants are a Monte Carlo over every pad's compression stiffness (5%) and position
(+-1 mm) (24 parameters); the metric is the SVD worst case of x_cm/z_g over 1-100 Hz. Then
the bundled `pad-tolerance` study (48 parameters; modes, worst case, |TF| at 10 Hz, noise RMS)
with 10^5 variants, in process.

Run: ``python benchmarks/bench_sweep.py [N ...] [--dask-max N] [--pad N]`` (default 1000 10000
100000; Dask up to ``--dask-max`` variants, default all; ``--pad`` variants of pad-tolerance,
default the largest N; ``--repeats R``, default 3). The naive loop and the rebuild are timed on
up to 1000 variants (their rate does not depend on N); rows up to 10^4 variants are medians of R
repeats (3R up to 10^3), 1- and 2-worker Dask runs interleaved repeat by repeat (:func:`dask_times`), with the
worker processes' CPU time beside each wall time. Then compiled/naive
side by side (alternating slices), single-threaded (the headline) and with the kernel on 2
threads in process (``sweep(..., threads=2)``).
"""

from __future__ import annotations

import copy
import logging
import dataclasses
import statistics
import sys
import time
import tomllib

import numpy as np

from ssstack.frequency.solve import frequency_response
from ssstack.io.examples import example_path
from ssstack.io.stackfile import stack_from_dict
from reduction.bordered import kernel, l2_cache_bytes, tile_width
from ssstack.studies.sweep import Parameter, Spec, apply_change, read_spec, sweep, variants

F = np.geomspace(1, 100, 200)


def spec(n):
    params = []
    for s in (1, 2, 3):
        for k in (1, 2, 3, 4):
            p = f"pad{s}{k}"
            params.append(Parameter(f"spring[{p}].kz.scale", "scale", distribution="normal", a=0.05, name=f"{p}.kz"))
            params.append(Parameter(f"spring[{p}].at[0]", "offset", distribution="uniform", a=-1e-3, b=1e-3,
                                    name=f"{p}.x"))
    metrics = ({"name": "xz_worst", "kind": "worst_case", "inputs": ["z_g"], "outputs": ["x_cm"], "band": [1, 100]},)
    return Spec(tuple(params), metrics, F, samples=n, seed=1)


def naive(sp):
    base = tomllib.loads(example_path("40m-cubes").read_text())
    out = []
    for v in variants(sp):
        d = copy.deepcopy(base)
        for p in sp.parameters:
            apply_change(d, p.key, p.how, v[p.name])
        frf = frequency_response(stack_from_dict(d), F)
        H = frf.tf("x_cm/z_g")
        out.append(float(np.abs(H).max()))
    return out


def timed(fn, repeats=1):
    ts, r = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        r = fn()
        ts.append(time.perf_counter() - t)
    return r, statistics.median(ts)


def paired(small, pairs=5, threads=1):
    """compiled/naive measured side by side: ``pairs`` alternations of the naive loop on 100
    variants and the compiled sweep on 2000 (its kernel on ``threads`` threads), the median (and
    range) of the pairs' ratios (the machine's load changes by the minute; a ratio of
    back-to-back slices does not)."""
    few = dataclasses.replace(small, samples=100)
    many = dataclasses.replace(small, samples=2000)
    ratios = []
    for _ in range(pairs):
        _, tn = timed(lambda: naive(few))
        _, tc = timed(lambda: sweep("40m-cubes", many, threads=threads))
        ratios.append((2000 / tc) / (100 / tn))
    print(f"compiled ({threads} thread{'s' if threads > 1 else ''})/naive side by side ({pairs} pairs of 100 naive, "
          f"2000 compiled variants): median {statistics.median(ratios):.1f}x (range {min(ratios):.1f}-"
          f"{max(ratios):.1f})", flush=True)


def dask_times(tables, reps, dask_max):
    """{(n, workers): [seconds]} and {(n, workers): [(worker CPU s, client CPU s)]} of the sweeps
    of ``tables`` ({n: in-process table}) on local Dask clusters of 1 and 2 workers. Repeat by
    repeat the two clusters take turns (1, 2 then 2, 1), one at a time so that an idle cluster
    never shares the cores; each is started, warmed on every worker (one chunk per worker at
    least: imports, the numba kernel's cache, the compiled sweep, each once per worker process,
    as a long-lived cluster has them), used for every n, closed. Each table must equal the
    in-process one exactly. The sweeps share one client per cluster (``sweep(scheduler=client)``),
    as a session of several sweeps would; ``--scheduler ADDRESS`` connects once per sweep
    (about 25 ms more)."""
    import collections
    import os

    import psutil
    from distributed import Client, LocalCluster
    times, cpu = collections.defaultdict(list), collections.defaultdict(list)
    me = psutil.Process()
    for r in range(max(reps.values(), default=0)):
        for w in ((1, 2) if r % 2 == 0 else (2, 1)):
            with LocalCluster(n_workers=w, threads_per_worker=1, processes=True, dashboard_address=None,
                              silence_logs=logging.ERROR) as cl, Client(cl, set_as_default=False) as c:
                procs = [psutil.Process(pid) for pid in c.run(os.getpid).values()]
                sweep("40m-cubes", spec(500 * w), scheduler=c)      # 2 chunks per worker
                for n, tab in tables.items():
                    if n > dask_max or r >= reps[n]:
                        continue
                    w0, c0 = sum(sum(p.cpu_times()[:2]) for p in procs), sum(me.cpu_times()[:2])
                    d, t = timed(lambda: sweep("40m-cubes", spec(n), scheduler=c))
                    cpu[n, w].append((sum(sum(p.cpu_times()[:2]) for p in procs) - w0, sum(me.cpu_times()[:2]) - c0))
                    assert d.equals(tab)
                    times[n, w].append(t)
    return times, cpu


def print_dask(times, cpu):
    """The Dask rows' spread and where the CPU time went."""
    print("Dask, medians of the repeats (1- and 2-worker runs interleaved); worker CPU: the worker processes' "
          "CPU time during the sweep; client CPU: this process's (the client, the scheduler and the nannies)")
    for n in sorted({n for n, _ in times}):
        r = [a / b for a, b in zip(times[n, 1], times[n, 2])]
        cells = []
        for w in (1, 2):
            wc = statistics.median(x[0] for x in cpu[n, w])
            cc = statistics.median(x[1] for x in cpu[n, w])
            t = statistics.median(times[n, w])
            cells.append(f"{w} w: {t:.3f} s wall, worker CPU {wc:.3f} s, client CPU {cc:.3f} s")
        print(f"  {n:7d}: {'; '.join(cells)}; 2w/1w of each repeat {', '.join(f'{x:.2f}' for x in r)}")


def main():
    import argparse
    ap = argparse.ArgumentParser()
    ap.add_argument("n", type=int, nargs="*", default=[1000, 10000, 100000])
    ap.add_argument("--dask-max", type=int, default=None)
    ap.add_argument("--pad", type=int, default=None)
    ap.add_argument("--repeats", type=int, default=3, help="repeats of each row up to 10^4 variants (above: 1)")
    args = ap.parse_args()
    ns = args.n
    dask_max = max(ns) if args.dask_max is None else args.dask_max
    # a 10^3-variant sweep is half a second, and one repeat of its 2w/1w ratio moves by 0.1-0.4:
    # three times the repeats there (as long as one 10^4 repeat), one above 10^4
    reps = {n: 3 * args.repeats if n <= 1000 else args.repeats if n <= 10000 else 1 for n in ns}
    sweep("40m-cubes", spec(16))              # warm up: unit registry, imports, first solves
    naive(spec(2))
    small = spec(min(1000, max(ns)))
    ref, t_n = timed(lambda: naive(small))
    rate_n = len(ref) / t_n
    rb, t_r = timed(lambda: sweep("40m-cubes", small, path="rebuild"))
    rate_r = len(ref) / t_r
    assert np.allclose(rb["xz_worst"].to_numpy(), ref, rtol=1e-12)
    assert np.allclose(sweep("40m-cubes", small)["xz_worst"].to_numpy(), ref, rtol=1e-12)
    tables, t_in = {}, {}
    for n in ns:
        tables[n], t_in[n] = timed(lambda: sweep("40m-cubes", spec(n)), reps[n])
        assert tables[n].attrs["path"] == "compiled"
    times, cpu = dask_times(tables, reps, dask_max)
    engine = (f"numba kernel, tiles of {tile_width(len(F), 19, 19)} frequencies (L2 {l2_cache_bytes() // 1024} KiB)"
              if kernel() is not None else "numpy LAPACK solve (numba not installed)")
    print(f"40m-cubes, 200 frequencies, 24 parameters; variants/s; compiled responses by the {engine}, 1 thread")
    print(f"{'variants':>9} {'compiled':>9} {'rebuild':>8} {'naive':>7} {'compiled/naive':>14} "
          f"{'dask 1 w':>8} {'dask 2 w':>8} {'2w/1w':>6}")
    nan = [float("nan")]
    for n in ns:
        t1, t2 = (statistics.median(times.get((n, w), nan)) for w in (1, 2))
        print(f"{n:9d} {n / t_in[n]:9.0f} {rate_r:8.1f} {rate_n:7.1f} {n / t_in[n] / rate_n:14.1f} {n / t1:8.0f} "
              f"{n / t2:8.0f} {t1 / t2:6.2f}", flush=True)
    print(f"(naive and rebuild timed on {len(ref)} variants and equal to the compiled table to 1e-12; the Dask tables "
          "equal the in-process one exactly)")
    print_dask(times, cpu)
    paired(small)
    if kernel() is not None:
        paired(small, threads=2)
    pt = dataclasses.replace(read_spec("pad-tolerance"), samples=args.pad or max(ns))
    tab, t_p = timed(lambda: sweep("40m-cubes", pt))
    print(f"pad-tolerance, {len(tab)} variants ({len(pt.parameters)} parameters, {len(pt.metrics)} metrics), "
          f"in process: {t_p:.1f} s ({len(tab) / t_p:.0f} variants/s), path {tab.attrs['path']}, "
          f"largest relative difference from the rebuild on each chunk's first variant "
          f"{tab.attrs['compiled_check']:.1e}")


if __name__ == "__main__":
    main()
