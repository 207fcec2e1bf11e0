"""Balanced truncation: ssstack against slycot AB09AD, in one run.

Realizations of chains of four-pole stages (72, 288, 600 states), all ground inputs
to all outputs, reduced to 20 states. Time (median of repeats), the a-priori bound and the
achieved H-infinity error of each (errors measured by the same hinf_norm on the error
system), and pyMOR's BTReductor (default solvers, dense or sparse as pyMOR chooses) when
pyMOR is installed (``pip install pymor``; it is not a dependency). Our time includes
computing the achieved error; the column "ours w/o err" is the reduction alone.

Run: ``python benchmarks/bench_reduction.py``
"""

from __future__ import annotations

import numpy as np

from _common import chain, median_time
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


def pymor_bt(sys_, order):
    import scipy.sparse as sp
    from pymor.models.iosys import LTIModel
    from pymor.reductors.bt import BTReductor

    fom = LTIModel.from_matrices(sp.csc_matrix(sys_.A), np.array(sys_.B), np.array(sys_.C), np.array(sys_.D),
                                 sp.csc_matrix(sys_.E))
    rom = BTReductor(fom).reduce(r=order)
    A, B, C, D, E = rom.to_matrices()
    E = np.eye(A.shape[0]) if E is None else E
    return DescriptorSystem(E, A, B, C, sys_.D, None, sys_.inputs, sys_.outputs)


def pymor_error(sys_, red):
    try:
        if not red.is_stable():
            return "unstable"
        return f"{hinf_norm(error_system(sys_, red))[0]:.4g}"
    except Exception as exc:      # report, do not hide
        return f"failed ({type(exc).__name__})"


def main():
    r = 20
    print(f"reduction to {r} states")
    try:
        from pymor.core.logger import set_log_levels
        set_log_levels({"pymor": "WARNING"})       # its warnings (e.g. ADI not converged) still print
        have_pymor = True
    except ImportError:
        have_pymor = False
    print(f"{'states':>6} {'ours (s)':>9} {'w/o err':>8} {'AB09AD (s)':>10} {'AB09AD/ours':>11} "
          f"{'pyMOR (s)':>9} {'pyMOR/ours':>10} {'bound':>10} {'err ours':>10} {'err AB09AD':>10} {'err pyMOR':>16}")
    import reduction.balanced as rb
    for sys_ in (realize(example("40m-cubes")), realize(chain(12)), realize(chain(25)), realize(chain(50))):
        reps = 3 if sys_.order < 500 else 1
        res, t = median_time(lambda: balanced_truncation(sys_, order=r), reps)
        real_hinf = rb.hinf_norm
        rb.hinf_norm = lambda *a, **k: (0.0, 0.0)       # time the reduction alone
        try:
            _, t0 = median_time(lambda: balanced_truncation(sys_, order=r), reps)
        finally:
            rb.hinf_norm = real_hinf
        (red2, _), t2 = median_time(lambda: ab09ad(sys_, r), reps)
        e2 = hinf_norm(error_system(sys_, red2))[0]
        tp, ep = float("nan"), "-"
        if have_pymor:
            red3, tp = median_time(lambda: pymor_bt(sys_, r), 1)    # its warnings print above the row
            ep = pymor_error(sys_, red3)
        print(f"{sys_.order:6d} {t:9.3f} {t0:8.3f} {t2:10.3f} {t2 / t:11.2f} {tp:9.2f} {tp / t:10.1f} "
              f"{res.bound:10.4g} {res.achieved_error:10.4g} {e2:10.4g} {ep:>16}")
    print("ours includes computing the achieved error (one H-infinity norm of the error system); "
          "'w/o err' is the reduction alone")


if __name__ == "__main__":
    main()
