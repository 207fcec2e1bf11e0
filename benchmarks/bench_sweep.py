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
default the largest N). The naive loop and the rebuild are timed on up to 1000 variants (their
rate does not depend on N); rows up to 1000 variants are medians of 3 repeats. Then compiled/naive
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


def main():
    import argparse
    ap = argparse.ArgumentParser()
    ap.add_argument("n", type=int, nargs="*", default=[1000, 10000, 100000])
    ap.add_argument("--dask-max", type=int, default=None)
    ap.add_argument("--pad", type=int, default=None)
    args = ap.parse_args()
    ns = args.n
    dask_max = max(ns) if args.dask_max is None else args.dask_max
    from distributed import LocalCluster
    clusters = {w: LocalCluster(n_workers=w, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=logging.ERROR)
                for w in (1, 2)}
    try:
        sweep("40m-cubes", spec(16))              # warm up: unit registry, imports, first solves
        naive(spec(2))
        for c in clusters.values():
            sweep("40m-cubes", spec(16), scheduler=c.scheduler_address)
        small = spec(min(1000, max(ns)))
        ref, t_n = timed(lambda: naive(small))
        rate_n = len(ref) / t_n
        rb, t_r = timed(lambda: sweep("40m-cubes", small, path="rebuild"))
        rate_r = len(ref) / t_r
        assert np.allclose(rb["xz_worst"].to_numpy(), ref, rtol=1e-12)
        assert np.allclose(sweep("40m-cubes", small)["xz_worst"].to_numpy(), ref, rtol=1e-12)
        engine = (f"numba kernel, tiles of {tile_width(len(F), 19, 19)} frequencies (L2 {l2_cache_bytes() // 1024} KiB)"
                  if kernel() is not None else "numpy LAPACK solve (numba not installed)")
        print(f"40m-cubes, 200 frequencies, 24 parameters; variants/s; compiled responses by the {engine}, 1 thread")
        print(f"{'variants':>9} {'compiled':>9} {'rebuild':>8} {'naive':>7} {'compiled/naive':>14} "
              f"{'dask 1 w':>8} {'dask 2 w':>8} {'2w/1w':>6}")
        for n in ns:
            sp = spec(n)
            reps = 3 if n <= 1000 else 1
            tab, t_c = timed(lambda: sweep("40m-cubes", sp), reps)
            assert tab.attrs["path"] == "compiled"
            t1 = t2 = float("nan")
            if n <= dask_max:
                d1, t1 = timed(lambda: sweep("40m-cubes", sp, scheduler=clusters[1].scheduler_address), reps)
                d2, t2 = timed(lambda: sweep("40m-cubes", sp, scheduler=clusters[2].scheduler_address), reps)
                assert d1.equals(tab) and d2.equals(tab)
            print(f"{n:9d} {n / t_c:9.0f} {rate_r:8.1f} {rate_n:7.1f} {n / t_c / rate_n:14.1f} {n / t1:8.0f} "
                  f"{n / t2:8.0f} {t1 / t2:6.2f}", flush=True)
        print(f"(naive and rebuild timed on {len(ref)} variants and equal to the compiled table to 1e-12; the Dask tables "
              "equal the in-process one exactly)")
        paired(small)
        if kernel() is not None:
            paired(small, threads=2)
        pt = dataclasses.replace(read_spec("pad-tolerance"), samples=args.pad or max(ns))
        tab, t_p = timed(lambda: sweep("40m-cubes", pt))
        print(f"pad-tolerance, {len(tab)} variants ({len(pt.parameters)} parameters, {len(pt.metrics)} metrics), "
              f"in process: {t_p:.1f} s ({len(tab) / t_p:.0f} variants/s), path {tab.attrs['path']}, "
              f"largest relative difference from the rebuild on each chunk's first variant "
              f"{tab.attrs['compiled_check']:.1e}")
    finally:
        for c in clusters.values():
            c.close()


if __name__ == "__main__":
    main()
