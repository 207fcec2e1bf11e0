"""H-infinity norms: ssstack's modal-grid search with exact values against slycot AB13DD.

Realizations of chains of 3, 12 and 50 four-pole stages (72, 288, 1200 states). AB13DD
runs without equilibration (with it, it declares E singular on these systems). The
relative difference is (ours - AB13DD) / AB13DD: ours is an exact evaluation of
sigma_max at the located peak, so a positive difference means AB13DD missed the peak.

Run: ``python benchmarks/bench_norms.py``
"""

from __future__ import annotations

from _common import chain, median_time
from reduction.norms import h2_norm, hinf_norm, hinf_norm_ab13dd
from ssstack import example, realize


def main():
    print(f"{'states':>6} {'ours (s)':>9} {'AB13DD (s)':>10} {'AB13DD/ours':>11} {'gamma ours':>14} "
          f"{'rel diff':>9} {'f_peak (Hz)':>12}")
    for sys_ in (realize(example("40m-cubes")), realize(chain(12)), realize(chain(50))):
        reps = 3 if sys_.order < 1000 else 1
        (g, f), t = median_time(lambda: hinf_norm(sys_), reps)
        (g2, f2), t2 = median_time(lambda: hinf_norm_ab13dd(sys_), reps)
        print(f"{sys_.order:6d} {t:9.3f} {t2:10.3f} {t2 / t:11.1f} {g:14.8g} {(g - g2) / g2:9.1e} {f:12.6g}")
    s = realize(example("40m-cubes"))
    print(f"H2 norm of 40m-cubes (all inputs to all outputs): {h2_norm(s):.6g}")


if __name__ == "__main__":
    main()
