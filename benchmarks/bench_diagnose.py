"""Diagnosis over every bundled stack x every cause: named, parameter in tolerance, extra
findings, time per data set.

Each case hides one effect (:mod:`ssstack.diagnosis.hidden`: ranges proportional to the
stack, made by :mod:`ssstack.diagnosis.synthetic`, independent of the diagnosis's extension
code), 600 frequencies over the stack's band, its point sensors by its excitations (at most
8 TFs), noise 1-3%. A case is *named* when the hidden cause is among the findings, *in
tolerance* when its parameter is (frequencies 2%, factors and levels 10%, offsets 25% of the
part the finding reports), and *extra* counts the other findings. A case whose effect the
data cannot see (its held-out chi-square, computed by :func:`ssstack.diagnosis.hidden.visibility`,
below what a finding needs) is *named* and *in tolerance* when it gives no finding (``*`` after
its cause). Invisible effects (a floor 60 dB under the data, a mode four times above the band)
and clean data must give none.

Times per data set: wall, and CPU of this process and the diagnosis's worker processes
(:mod:`ssstack.diagnosis.parallel`; ``SSSTACK_WORKERS=1`` runs in process).

Run: ``python benchmarks/bench_diagnose.py [cases per cause, default 1] [stack ...] [causes=a,b]``
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

from ssstack import example
from ssstack.diagnosis import hidden
from ssstack.diagnosis.diagnose import diagnose
from ssstack.diagnosis.parallel import workers

STACKS = ("40m-cubes", "40m-cars", "single-stage-viton", "mit-stack-a")


def cpu_s() -> float:
    """CPU seconds of this process and of its finished children (the diagnosis's workers)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def run(st, c):
    t, w = cpu_s(), time.perf_counter()     # CPU time too: on a shared machine wall time is not this run's
    d = diagnose(st, c.data)
    dt, dw = cpu_s() - t, time.perf_counter() - w
    if c.cause is None:        # the data cannot see it (computed by the generator): right is no finding
        return not d.findings, not d.findings, len(d.findings), dt, dw
    hit = [f for f in d.findings if f.cause == c.cause]
    ok = bool(hit) and c.check(hit[0].parameters)
    extra = len(d.findings) - (1 if hit else 0)
    return bool(hit), ok, extra, dt, dw


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 1
    stacks = [a for a in sys.argv[2:] if "=" not in a] or STACKS
    only = [a.split("=", 1)[1].split(",") for a in sys.argv[2:] if a.startswith("causes=")]
    causes = only[0] if only else hidden.CAUSES
    print(f"diagnosis workers: {workers()} (SSSTACK_WORKERS), load average {os.getloadavg()[0]:.2f}")
    print(f"{'stack':20s} {'cause':22s} {'named':>6s} {'in tol':>6s} {'extra':>5s} {'wall (s)':>9s} {'cpu (s)':>9s}")
    times, walls = {}, {}
    for name in stacks:
        si = STACKS.index(name) if name in STACKS else len(STACKS)   # the seeds of the slow tests
        st = example(name)
        for cause in [c for c in causes if c in hidden.CAUSES]:
            ci = hidden.CAUSES.index(cause)
            tot, unseen = [0, 0, 0, [], []], ""
            for k in range(n):
                c = hidden.case(st, cause, 10000 * si + 100 * ci + k)
                unseen = unseen or ("*" if c.cause is None else "")
                named, ok, extra, dt, dw = run(st, c)
                tot[0] += named
                tot[1] += ok
                tot[2] += extra
                tot[3].append(dt)
                tot[4].append(dw)
            times.setdefault(name, []).extend(tot[3])
            walls.setdefault(name, []).extend(tot[4])
            print(f"{name:20s} {cause + unseen:22s} {tot[0]:>3d}/{n:<2d} {tot[1]:>3d}/{n:<2d} {tot[2]:>5d} "
                  f"{max(tot[4]):9.2f} {max(tot[3]):9.2f}", flush=True)
        for kind in ("deep floor", "mode above") if not only or "invisible" in causes else ():
            c = hidden.invisible_case(st, kind, 10000 * si + 99)
            _, _, extra, dt, dw = run(st, c)
            times.setdefault(name, []).append(dt)
            walls.setdefault(name, []).append(dw)
            seen = "" if c.truth["visibility"] < hidden.SEEN else "!"    # the data see it after all
            print(f"{name:20s} {'(' + kind + ')' + seen:22s} {'':>6s} {'':>6s} {extra:>5d} {dw:9.2f} {dt:9.2f}",
                  flush=True)
    for name, ts in times.items():
        print(f"{name}: per data set wall median {np.median(walls[name]):.2f} s, max {max(walls[name]):.2f} s; "
              f"CPU median {np.median(ts):.2f} s, max {max(ts):.2f} s")


if __name__ == "__main__":
    main()
