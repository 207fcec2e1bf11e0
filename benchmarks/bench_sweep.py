"""Sweeps: variants per second of 40m-cubes at 200 frequencies, in one run.

* in process, batched (a chunk of variants is assembled and its dynamic stiffness matrices
  solved in one batched LAPACK call), against a naive loop of single-variant direct solves;
* on a local Dask cluster with 1 and 2 workers (started here).

The variants are a Monte Carlo over every pad's compression stiffness (5%) and position
(+-1 mm); the metrics are the SVD worst case of x_cm/z_g over 1-100 Hz and |x_cm/x_g| at the
sweep's 10 Hz point (both from the same FRF).

Run: ``python benchmarks/bench_sweep.py [N ...]`` (default 10 1000 100000; the naive loop and the
Dask runs are timed up to 10000 variants and scaled beyond, as printed).
"""

from __future__ import annotations

import copy
import sys
import time
import tomllib

import numpy as np

from ssstack.io.examples import example_path
from ssstack.frequency.solve import frequency_response
from ssstack.io.stackfile import stack_from_dict
from ssstack.studies.sweep import Parameter, Spec, apply_change, sweep, variants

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
    return Spec(tuple(params), metrics, F, samples=n, seed=1, chunk=100)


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


def timed(fn):
    t = time.perf_counter()
    r = fn()
    return r, time.perf_counter() - t


def main():
    ns = [int(x) for x in sys.argv[1:]] or [10, 1000, 100000]
    from distributed import LocalCluster
    clusters = {w: LocalCluster(n_workers=w, threads_per_worker=1, processes=True, dashboard_address=None)
                for w in (1, 2)}
    try:
        sweep("40m-cubes", spec(2))           # warm up: unit registry, imports, first solves
        naive(spec(2))
        print(f"{'variants':>9} {'batched/s':>10} {'naive/s':>8} {'batched/naive':>13} {'dask 1 w/s':>10} "
              f"{'dask 2 w/s':>10} {'2w/1w':>6}")
        for n in ns:
            sp = spec(n)
            tab, t_b = timed(lambda: sweep("40m-cubes", sp))
            small = spec(min(n, 10000)) if n > 10000 else sp
            ref, t_n = timed(lambda: naive(small))
            if n <= 10000:
                assert np.allclose(tab["xz_worst"].to_numpy(), ref, rtol=1e-9)
            rate_n = len(ref) / t_n
            r1 = r2 = float("nan")
            if n <= 10000:
                _, t1 = timed(lambda: sweep("40m-cubes", sp, scheduler=clusters[1].scheduler_address))
                _, t2 = timed(lambda: sweep("40m-cubes", sp, scheduler=clusters[2].scheduler_address))
                r1, r2 = n / t1, n / t2
            print(f"{n:9d} {n / t_b:10.1f} {rate_n:8.1f} {n / t_b / rate_n:13.2f} {r1:10.1f} {r2:10.1f} "
                  f"{r2 / r1:6.2f}", flush=True)
        print("(naive: a loop of single-variant direct solves; beyond 10000 variants it is timed on 10000)")
    finally:
        for c in clusters.values():
            c.close()


if __name__ == "__main__":
    main()
