"""Balanced truncation: ssstack against slycot AB09AD, in one run.

Realizations of chains of four-pole stages (72, 288, 600 states), all ground inputs
to all outputs, reduced to 20 states. Time (median of repeats), the a-priori bound and the
achieved H-infinity error of each (errors measured by the same hinf_norm on the error
system). pyMOR is not installed on the test machine; its BTReductor is not compared here.

Run: ``python benchmarks/reduction.py``
"""

from __future__ import annotations

import runpy
import sys
from pathlib import Path

# benchmarks/reduction.py would shadow the reduction package: keep this folder off the path
HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != HERE]

_c = runpy.run_path(str(HERE / "_common.py"))   # by path: this folder stays off sys.path
median_time, chain = _c["median_time"], _c["chain"]

import numpy as np

from reduction.balanced import balanced_truncation, error_system
from reduction.descriptor import DescriptorSystem
from reduction.norms import hinf_norm
from ssstack import example, realize


def ab09ad(sys_, order):
    import slycot

    A = np.linalg.solve(sys_.E, sys_.A)
    B = np.linalg.solve(sys_.E, sys_.B)
    n, m, p = sys_.order, sys_.B.shape[1], sys_.C.shape[0]
    Nr, Ar, Br, Cr, hsv = slycot.ab09ad("C", "B", "N", n, m, p, A, B, np.array(sys_.C), nr=order)
    return DescriptorSystem(np.eye(Nr), Ar[:Nr, :Nr], Br[:Nr], Cr[:, :Nr], np.array(sys_.D),
                            None, sys_.inputs, sys_.outputs), hsv


def main():
    r = 20
    print(f"reduction to {r} states")
    print(f"{'states':>6} {'ours (s)':>9} {'AB09AD (s)':>10} {'AB09AD/ours':>11} {'bound':>10} "
          f"{'err ours':>10} {'err AB09AD':>10}")
    for sys_ in (realize(example("40m-cubes")), realize(chain(12)), realize(chain(25))):
        reps = 3 if sys_.order < 500 else 1
        res, t = median_time(lambda: balanced_truncation(sys_, order=r), reps)
        (red2, _), t2 = median_time(lambda: ab09ad(sys_, r), reps)
        e2 = hinf_norm(error_system(sys_, red2))[0]
        print(f"{sys_.order:6d} {t:9.3f} {t2:10.3f} {t2 / t:11.2f} {res.bound:10.4g} "
              f"{res.achieved_error:10.4g} {e2:10.4g}")
    print("ours includes computing the achieved error (one H-infinity norm of the error system)")


if __name__ == "__main__":
    main()
